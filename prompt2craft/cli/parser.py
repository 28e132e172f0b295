"""The ``prompt2craft`` argument parser: every subcommand's arguments, the shared argument types."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from typing import Any

from prompt2craft.cli.output import (
    EXIT_INTERNAL,
    EXIT_INVALID,
    EXIT_LLM,
    EXIT_OK,
    EXIT_USAGE,
    PROG,
)
from prompt2craft.pipeline.repair_defaults import DEFAULT_BUDGET_S, DEFAULT_MAX_CANDIDATES

SCENE_HELP = "scene file (.toml or .json); the default scene if omitted"
OUT_HELP = "write to FILE instead of stdout (an existing file is replaced, its folder must exist)"

SAMPLES_HELP = (
    "best of N: independent chains per craft, the best one kept (the pipeline's samples; "
    "default: the config's, else 1)"
)
BACKEND_OPTIONS = (
    "llm",
    "backend",
    "responses",
    "api_base",
    "api_key_env",
    "reasoning_effort",
    "temperature",
    "timeout_s",
    "deadline_s",
    "structured_output",
)
"""The backend flags' destinations: the keywords of ``llm.spec.backend_spec`` (and of
``evaluation.sweep.evaluate``); ``add_backend_flags`` adds them, ``backend_options`` reads them."""


# ----------------------------------------------------------------------------------------- types


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("prompt2craft")
    except metadata.PackageNotFoundError:  # running from a source tree that was never installed
        return "unknown (not installed; run: pip install .)"


class _VersionAction(argparse.Action):
    """``--version``, read from the package metadata only when asked for (importlib.metadata
    costs ~25 ms, on every command otherwise)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> None:
        print(f"{parser.prog} {_version()}")
        parser.exit()


def whole(minimum: int) -> Callable[[str], int]:
    """An argparse type: a whole number >= ``minimum``."""

    def parse(value: str) -> int:
        try:
            number = int(value)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"must be a whole number >= {minimum}, got {value!r}"
            ) from None
        if number < minimum:
            raise argparse.ArgumentTypeError(f"must be a whole number >= {minimum}, got {value}")
        return number

    return parse


seed = whole(0)
"""``--seed``: a whole number >= 0."""
positive = whole(1)
"""A whole number >= 1 (``--samples``, ``--draws``, ``--points``, …)."""


def pixels(value: str) -> int:
    """``--width`` / ``--height``: 1 to ``MAX_RENDER_SIDE_PX`` pixels."""
    from prompt2craft.stages.physics.render import MAX_RENDER_SIDE_PX

    try:
        number = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be a whole number of pixels, got {value!r}"
        ) from None
    if not 1 <= number <= MAX_RENDER_SIDE_PX:
        raise argparse.ArgumentTypeError(f"must be 1 to {MAX_RENDER_SIDE_PX} pixels, got {value}")
    return number


def _finite(value: str, unit: str, *, zero: bool) -> float:
    """A finite number above 0 (or at least 0 with ``zero``), else argparse's usage error."""
    import math

    bound = f"a number of {unit} {'>= 0' if zero else '> 0'}"
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {bound}, got {value!r}") from None
    if not math.isfinite(number) or number < 0 or (number == 0 and not zero):
        raise argparse.ArgumentTypeError(f"must be {bound}, got {value}")
    return number


def dollars(value: str) -> float:
    """``evaluate --max-cost``: a finite number of US dollars >= 0."""
    return _finite(value, "US dollars", zero=True)


# ----------------------------------------------------------------------------------------- backend


def seconds(value: str) -> float:
    """``--timeout`` / ``--deadline``: a finite number of seconds > 0."""
    return _finite(value, "seconds", zero=False)


def add_backend_flags(parser: argparse.ArgumentParser) -> None:
    """Add the backend flags (``BACKEND_OPTIONS``) to a subcommand, as a group of their own.

    ``generate`` and ``evaluate`` both take exactly these; ``backend_options`` reads them for
    ``llm.spec.backend_spec``, so a backend is named the same way in both commands.
    """
    group = parser.add_argument_group(
        "backend",
        "Which LLM answers (default: the config's backend, else the offline template planner). "
        "--llm and --backend exclude each other (but --backend litellm or openai_compatible "
        "picks how --llm is called); --temperature alone changes the default one.",
    )
    group.add_argument(
        "--llm",
        metavar="MODEL",
        help="model, e.g. openai/o4-mini-2025-04-16: called through litellm, or with "
        "--api-base and a bare or openai/ name through the light openai_compatible backend",
    )
    group.add_argument("--backend", metavar="NAME", help="registered backend (offline, replay…)")
    group.add_argument(
        "--responses", metavar="FILE_OR_DIR", help="recorded answers for --backend replay"
    )
    group.add_argument(
        "--api-base", metavar="URL", help="OpenAI-compatible server URL (with --llm)"
    )
    group.add_argument(
        "--api-key-env",
        metavar="VAR",
        help="environment variable holding the API key (with --llm)",
    )
    group.add_argument(
        "--reasoning-effort",
        metavar="LEVEL",
        help="for reasoning models, e.g. low, medium or high (with --llm)",
    )
    group.add_argument(
        "--temperature", type=float, metavar="T", help="sampling temperature of the backend"
    )
    group.add_argument(
        "--timeout",
        dest="timeout_s",
        type=seconds,
        metavar="S",
        help="wall-clock limit of one request try, connect to last byte (with --llm; default 300)",
    )
    group.add_argument(
        "--deadline",
        dest="deadline_s",
        type=seconds,
        metavar="S",
        help="wall-clock limit of one call, retries and waits included (with --llm; default 900)",
    )
    group.add_argument(
        "--structured-output",
        dest="structured_output",
        choices=("auto", "off"),
        help="send the plan's JSON Schema as response_format where the model supports it "
        "(auto, the default: litellm's model table) or never (off) (with --llm)",
    )


def backend_options(args: argparse.Namespace) -> dict[str, Any]:
    """The backend flags' values, as keywords of ``llm.spec.backend_spec``."""
    return {name: getattr(args, name) for name in BACKEND_OPTIONS}


# ----------------------------------------------------------------------------------------- parser


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``prompt2craft`` with every subcommand."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description=(
            "Turn an image of an object into a craft of cuboids and cylinders: plan crafts with "
            "an LLM backend, validate plans and LLM answers (format, placement and collisions, "
            "physics), simulate, render and export crafts, inspect categories, scenes, prompts "
            "and the plan schema."
        ),
        epilog=(
            f"Exit codes: {EXIT_OK} ok, {EXIT_INVALID} invalid (no craft passed), {EXIT_USAGE} "
            f"usage error, {EXIT_LLM} LLM provider failed, {EXIT_INTERNAL} internal error. Run "
            f"'{PROG} COMMAND --help' for a command's options."
        ),
    )
    parser.add_argument("--version", action=_VersionAction, help="show the version and exit")
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of an internal error"
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--debug",
        action="store_true",
        default=argparse.SUPPRESS,
        help="show the traceback of an internal error",
    )

    generate = commands.add_parser(
        "generate",
        parents=[common],
        help="generate a craft from an image with an LLM (default: the offline planner)",
        description=(
            "The paper's method end to end: build the prompt from the image, the category's "
            "template and the scene; ask the LLM backend for a plan; judge it (format, "
            "position, the category's physics function test); re-prompt as the strategy says. "
            "Writes craft.json, attempts.json, craft.glb, craft.xml and render.png to --out "
            "(existing files there are replaced). The default backend is the offline template "
            "planner: no API key needed. API keys are read from the environment only."
        ),
        epilog=(
            f"Exit codes: {EXIT_OK} a craft passed every stage, {EXIT_INVALID} the attempts ended "
            f"without one, {EXIT_USAGE} usage or configuration error, {EXIT_LLM} the LLM provider "
            f"failed, {EXIT_INTERNAL} internal error."
        ),
    )
    generate.add_argument("image", metavar="IMAGE", nargs="?", help="photo (PNG, JPEG or WebP)")
    generate.add_argument("--category", required=True, help="category name, e.g. hammer")
    generate.add_argument("--function", metavar="TEST", help="function test (default: category's)")
    generate.add_argument(
        "--strategy",
        help="none, resample (default), feedback-presim, feedback, repair+resample, "
        "repair+feedback or registered",
    )
    generate.add_argument("--samples", type=positive, metavar="N", help=SAMPLES_HELP)
    generate.add_argument("--config", metavar="FILE", help="pipeline config (TOML); flags win")
    generate.add_argument("--cache", metavar="DIR", help="cache LLM answers in DIR")
    generate.add_argument("--seed", type=seed, default=0, help="run seed, >= 0 (default 0)")
    generate.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    generate.add_argument(
        "--out", metavar="DIR", required=True, help="folder for the results (files are replaced)"
    )
    generate.add_argument(
        "--critic",
        metavar="NAME",
        help="after a craft passes, make it look more like the photo: silhouette (offline edits), "
        "llm (ask the backend) or a registered critic; each change is kept only when it passes "
        "every stage and raises the silhouette IoU (default: none)",
    )
    generate.add_argument(
        "--critic-rounds",
        type=positive,
        metavar="N",
        help="the most critic rounds (default 3; needs --critic or a config's critic)",
    )
    generate.add_argument("--json", action="store_true", help="print one JSON object")
    generate.add_argument(
        "--quiet", action="store_true", help="no line per attempt or critic round on stderr"
    )
    add_backend_flags(generate)
    generate.set_defaults(handler="cmd_generate")

    validate = commands.add_parser(
        "validate",
        parents=[common],
        help="check a plan JSON or a raw LLM answer; exit 0 valid, 1 invalid, 2 usage error",
        description=(
            "Check a plan JSON file or a raw LLM answer (markdown or prose around the JSON) "
            "against a scene. Prints a verdict, or every failure with its code and location."
        ),
    )
    validate.add_argument("file", metavar="PLAN_OR_RESPONSE_FILE", help="plan JSON or LLM answer")
    validate.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    validate.add_argument("--json", action="store_true", help="print one JSON object")
    validate.add_argument(
        "--function",
        metavar="TEST",
        help="also run this physics function test (hit, support, rolling, or a registered one)",
    )
    validate.add_argument("--seed", type=seed, default=0, help="seed of the function test (>= 0)")
    validate.set_defaults(handler="cmd_validate")

    simulate = commands.add_parser(
        "simulate",
        parents=[common],
        help="validate a plan or answer and run a physics function test; print its measurements",
        description=(
            "Validate, place and simulate a craft in MuJoCo under a function test (hit, "
            "support, rolling, or a registered one). Exit 0 when it performs the function."
        ),
    )
    simulate.add_argument("file", metavar="PLAN_OR_RESPONSE_FILE", help="plan JSON or LLM answer")
    simulate.add_argument("--function", metavar="TEST", required=True, help="function test name")
    simulate.add_argument("--seed", type=seed, default=0, help="seed of the function test (>= 0)")
    simulate.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    simulate.add_argument("--json", action="store_true", help="print one JSON object")
    simulate.set_defaults(handler="cmd_validate", show_measurements=True)

    render = commands.add_parser(
        "render",
        parents=[common],
        help="validate a plan or answer and render its craft to a PNG (offscreen OpenGL)",
        description=(
            "Validate and place a craft and draw it offscreen with MuJoCo (EGL, or OSMesa). "
            "Without a working OpenGL backend it says which packages to install."
        ),
    )
    render.add_argument("file", metavar="PLAN_OR_RESPONSE_FILE", help="plan JSON or LLM answer")
    render.add_argument(
        "--out",
        metavar="FILE",
        required=True,
        help="PNG file to write (.png; an existing file is replaced, its folder must exist)",
    )
    render.add_argument("--camera", default="iso", choices=("iso", "front", "side", "top"))
    render.add_argument(
        "--width", type=pixels, default=640, help="pixels (default 640, at most 4096)"
    )
    render.add_argument(
        "--height", type=pixels, default=480, help="pixels (default 480, at most 4096)"
    )
    render.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    render.set_defaults(handler="cmd_render")

    export = commands.add_parser(
        "export",
        parents=[common],
        help="write a validated craft as GLB, glTF, STL, OBJ, JSON or MJCF (.xml)",
        description=(
            "Validate a plan or raw LLM answer, place it and write the assembly to a file "
            "(format from the suffix or --format; .xml is the MuJoCo model, MJCF). A craft that "
            "places but fails a check is still written, with exit code 1. See docs/exports.md."
        ),
    )
    export.add_argument("file", metavar="PLAN_OR_RESPONSE_FILE", help="plan JSON or LLM answer")
    export.add_argument(
        "--out",
        metavar="FILE",
        required=True,
        help=(
            "file to write, e.g. bus.glb (an existing file is replaced, but never the input "
            "file: that is refused; its folder must exist; the suffix must agree with --format)"
        ),
    )
    export.add_argument("--format", choices=("glb", "gltf", "stl", "obj", "json", "mjcf"))
    export.add_argument("--units", choices=("mm", "m"), help="override the format's own units")
    export.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    export.set_defaults(handler="cmd_export")

    cats = commands.add_parser(
        "categories",
        parents=[common],
        help="list the registered categories with their function and template size",
        description="List every registered category: its function test and template part count.",
    )
    cats.add_argument("--json", action="store_true", help="print a JSON list")
    cats.set_defaults(handler="cmd_categories")

    template = commands.add_parser(
        "template",
        parents=[common],
        help="print a category's template plan (paper JSON)",
        description="Print a category's template plan as the paper's JSON (a list of parts).",
    )
    template.add_argument("category", metavar="CATEGORY", help="category name, e.g. hammer")
    template.add_argument("--out", metavar="FILE", help=OUT_HELP)
    template.set_defaults(handler="cmd_template")

    scene = commands.add_parser(
        "scene",
        parents=[common],
        help="list the available objects of a scene",
        description="List the available objects (cuboids and cylinders, mm) of a scene.",
    )
    scene.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    scene.add_argument("--json", action="store_true", help="print one JSON object")
    scene.set_defaults(handler="cmd_scene")

    schema = commands.add_parser(
        "schema",
        parents=[common],
        help="print the JSON Schema of the plan format",
        description="Print the JSON Schema of the plan format (what the LLM must output).",
    )
    schema.add_argument("--out", metavar="FILE", help=OUT_HELP)
    schema.set_defaults(handler="cmd_schema")

    prompt = commands.add_parser(
        "prompt",
        parents=[common],
        help="print the initial prompt for a category, for inspection",
        description="Print the initial prompt the LLM receives for a category (text or messages).",
    )
    prompt.add_argument("category", metavar="CATEGORY", help="category name, e.g. hammer")
    prompt.add_argument("--image", metavar="FILE", help="input image (PNG, JPEG or WebP)")
    prompt.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    prompt.add_argument("--json", action="store_true", help="print the chat messages as JSON")
    prompt.set_defaults(handler="cmd_prompt")

    evaluate = commands.add_parser(
        "evaluate",
        parents=[common],
        help="sweep strategies over a dataset (resumable run log)",
        description=(
            "Run every strategy over every image of MANIFEST (CSV or JSON manifest, or a folder "
            "CATEGORY/*.png), logging every request, answer and verdict to RUN_DIR/run.jsonl. "
            "Each image gets --draws independent trials per strategy; --samples makes each trial "
            "a best of N (as for generate). Run the same command again to resume an interrupted "
            "sweep; one sweep at a time per RUN_DIR (it is locked: RUN_DIR/.lock). A row whose "
            "image cannot be used is logged as an input_error and the sweep goes on (exit 2 at "
            "the end). Tables: `prompt2craft report RUN_DIR`."
        ),
    )
    evaluate.add_argument("manifest", metavar="MANIFEST", help="manifest or dataset folder")
    evaluate.add_argument(
        "--out",
        metavar="RUN_DIR",
        help="run folder (an existing run log is resumed and appended to, never replaced); "
        "required but with --dry-run",
    )
    evaluate.add_argument("--config", metavar="FILE", help="pipeline config (TOML)")
    evaluate.add_argument(
        "--strategy",
        action="append",
        help="a strategy, e.g. resample or repair+resample (repeat; default: the paper's four)",
    )
    evaluate.add_argument(
        "--prompts",
        action="append",
        metavar="SET",
        help=(
            "a prompt set: default (ours), paper (only what the paper's prompt holds) or a "
            "folder of prompt texts; repeat to compare sets in one run (--prompts default "
            "--prompts paper: columns resample and resample@paper); default: the config's"
        ),
    )
    evaluate.add_argument(
        "--critic",
        action="append",
        metavar="NAME",
        help=(
            "after a trial's craft passes, an offline critic makes it look more like the photo "
            "(silhouette, or a registered critic that asks no LLM); none for without; repeat to "
            "compare in one run (--critic none --critic silhouette: columns resample and "
            "resample~silhouette, sharing every request); default: the config's"
        ),
    )
    evaluate.add_argument(
        "--critic-rounds",
        type=positive,
        metavar="N",
        help="the most critic rounds (default 3; needs --critic or a config's critic)",
    )
    evaluate.add_argument("--samples", type=positive, metavar="N", help=SAMPLES_HELP)
    evaluate.add_argument(
        "--draws",
        type=positive,
        default=1,
        metavar="N",
        help="independent trials per image, each logged and counted (default 1)",
    )
    evaluate.add_argument("--seed", type=seed, default=0, help="sweep seed (default 0)")
    evaluate.add_argument(
        "--concurrency", type=positive, default=8, help="LLM requests in flight (default 8)"
    )
    evaluate.add_argument(
        "--executor", default="local", help="local (processes), thread, dask or dask:ADDRESS"
    )
    evaluate.add_argument(
        "--limit",
        type=positive,
        metavar="N",
        help="only the first N images of MANIFEST (resumable: a larger N continues the run)",
    )
    evaluate.add_argument(
        "--max-cost",
        type=dollars,
        metavar="USD",
        help=(
            "stop making requests before the run's spend (all sessions) would exceed USD "
            "(litellm's cost figures; exit 4 when it stopped the sweep)"
        ),
    )
    evaluate.add_argument("--quiet", action="store_true", help="no progress bar")
    evaluate.add_argument(
        "--dry-run",
        action="store_true",
        help="make no request and write nothing: print the requests (at least and at most), "
        "the expected wall time and the estimated cost of the sweep",
    )
    evaluate.add_argument(
        "--latency",
        type=lambda value: _finite(value, "seconds", zero=True),
        metavar="S",
        help="--dry-run: seconds assumed per request (default 20 for a model, 0 offline)",
    )
    evaluate.add_argument(
        "--output-tokens",
        type=seed,
        metavar="N",
        help="--dry-run: tokens assumed per answer (default 1500)",
    )
    add_backend_flags(evaluate)
    evaluate.set_defaults(handler="cmd_evaluate")

    report = commands.add_parser(
        "report",
        parents=[common],
        help="write the paper's tables from a run log",
        description=(
            "Read RUN_DIR/run.jsonl and write table1.csv, table2.csv (with references), "
            "table3.csv, trials.csv, costs.csv, success.png, failures.png, report.md and "
            "report.html (every trial with its input image and the render of its final craft; "
            "renders cached in renders/) to --out (default RUN_DIR/report)."
        ),
    )
    report.add_argument("run", metavar="RUN_DIR", help="run folder of `prompt2craft evaluate`")
    report.add_argument(
        "--out",
        metavar="DIR",
        help="output folder (default RUN_DIR/report; existing files there are replaced)",
    )
    report.add_argument(
        "--json", action="store_true", help="print the tables, files and notes as JSON"
    )
    report.add_argument(
        "--no-renders",
        dest="renders",
        action="store_false",
        help="do not render the final crafts for report.html (placeholders instead; faster)",
    )
    report.add_argument(
        "--skip-damaged",
        action="store_true",
        help="read around damaged lines of the log (a warning lists them) instead of refusing it",
    )
    report.set_defaults(handler="cmd_report")

    mend_log = commands.add_parser(
        "repair-log",
        parents=[common],
        help="keep every valid record of a damaged run log",
        description=(
            "Rewrite RUN_DIR/run.jsonl with its valid records only, moving every damaged line "
            "(and a torn last line) to RUN_DIR/run.damaged.jsonl (appended); both files are "
            "written atomically. Refused while a sweep holds the run folder."
        ),
    )
    mend_log.add_argument("run", metavar="RUN_DIR", help="run folder of `prompt2craft evaluate`")
    mend_log.set_defaults(handler="cmd_repair_log")

    base = commands.add_parser(
        "baseline",
        parents=[common],
        help="fit a part-segmented mesh to scene objects (the paper's PartCrafter* baseline)",
        description=(
            "Read a GLB/glTF with a node per part or a folder of part meshes, fit each part to "
            "a cuboid or cylinder, choose scene objects, infer connections, judge the plan and "
            "write craft.json, craft.glb and baseline.json to --out. See docs/baseline.md."
        ),
    )
    base.add_argument("parts", metavar="PARTS", help="GLB/glTF scene or folder of part meshes")
    base.add_argument("--category", required=True, help="category (its function is tested)")
    base.add_argument(
        "--out", metavar="DIR", required=True, help="output folder (existing files are replaced)"
    )
    base.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    base.add_argument("--frame", choices=("auto", "craft", "gltf"), default="auto")
    base.add_argument("--scale", type=float, help="mm per mesh unit (default: chosen)")
    base.add_argument(
        "--orient",
        choices=("auto", "none"),
        default="auto",
        help="auto: turn the parts into the category's canonical pose (default); none: as read",
    )
    base.add_argument(
        "--num-parts",
        type=positive,
        metavar="N",
        help="parts the generator was asked for (the LLM's distinct part types); more are merged",
    )
    base.add_argument(
        "--part-types",
        metavar="NAMES",
        type=lambda text: [name for name in text.split(",") if name.strip()],
        help="comma-separated part names of the LLM's plan; their distinct types (names without "
        "the _k suffix) give --num-parts",
    )
    base.set_defaults(handler="cmd_baseline")

    mend = commands.add_parser(
        "repair",
        parents=[common],
        help="search for a few small edits that make a failed plan pass every stage",
        description=(
            "Repair a plan or raw LLM answer locally, before any re-prompt: a search over small "
            "edits (a contact face or alignment, an orientation, the nearest object, a hole "
            "moved to the centre, a joint type, a dropped part) guided by the failures, with "
            "the stages as the judge. Exit 0 when the returned plan passes, 1 when no repair "
            "was found within the budget. --out writes the repaired plan (replaced if it exists)."
        ),
    )
    mend.add_argument("file", metavar="PLAN_OR_RESPONSE_FILE", help="plan JSON or LLM answer")
    mend.add_argument("--function", metavar="TEST", help="physics function test (default: none)")
    mend.add_argument(
        "--budget",
        type=float,
        default=DEFAULT_BUDGET_S,
        help=f"wall-clock safety cap of the search, s ({DEFAULT_BUDGET_S:g}); reported when it "
        "ends a search, whose result then depends on the machine",
    )
    mend.add_argument("--max-edits", type=positive, default=2, help="edits combined (2)")
    mend.add_argument(
        "--max-candidates",
        type=positive,
        default=DEFAULT_MAX_CANDIDATES,
        metavar="N",
        help=f"the most candidates judged, >= 1 ({DEFAULT_MAX_CANDIDATES}): the bound that "
        "makes the search the same on every machine",
    )
    mend.add_argument("--seed", type=seed, default=0, help="seed of the function test (>= 0)")
    mend.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    mend.add_argument(
        "--out", metavar="FILE", help="write the repaired plan (paper JSON; a file is replaced)"
    )
    mend.add_argument("--json", action="store_true", help="print one JSON object")
    mend.set_defaults(handler="cmd_repair")

    similar = commands.add_parser(
        "similarity",
        parents=[common],
        help="Chamfer, Hausdorff and F-score@0.1 of a craft against a reference mesh, or its "
        "silhouette IoU against a photo",
        description=(
            "Compare a craft (a plan JSON or raw LLM answer, placed; or a mesh file: GLB, glTF, "
            "OBJ, STL, PLY, OFF) with a reference mesh as the paper does: each mesh scaled so "
            "its longest side is 2 about its bounding-box centre, surface samples on each, "
            "nearest neighbours both ways. See docs/metrics.md. When REFERENCE is an image "
            "(.png, .jpg, .jpeg, .webp, .bmp), the craft (a plan or answer file, a saved result "
            "folder or an Assembly JSON) is compared with the photo instead: the object's mask "
            "from the alpha channel or a plain background, the best silhouette IoU over camera "
            "views, and the view (docs/critic.md); exit 1 when the photo gives no mask (the "
            "reason is printed)."
        ),
    )
    similar.add_argument(
        "craft",
        metavar="CRAFT_OR_MESH",
        help="plan, LLM answer or mesh file (against an image: a plan, answer, saved result "
        "folder or Assembly JSON)",
    )
    similar.add_argument(
        "reference",
        metavar="REFERENCE",
        help="reference mesh file (or an exported Assembly JSON), read into the craft frame; "
        "or a photo of the object (PNG, JPEG or WebP): silhouette IoU",
    )
    similar.add_argument(
        "--align",
        choices=("none", "yaw4"),
        default="none",
        help="none: as placed (the paper); yaw4: best of four quarter turns about Z",
    )
    similar.add_argument(
        "--points", type=positive, default=100_000, help="samples per surface (default 100000)"
    )
    similar.add_argument("--seed", type=seed, default=0, help="sampling seed (>= 0)")
    similar.add_argument(
        "--frame",
        default="auto",
        help=(
            "how the reference's coordinates are read: auto (default: .glb/.gltf/.obj are glTF's "
            "Y up, others the craft frame), craft (X front, Y left, Z up, as written) or gltf"
        ),
    )
    similar.add_argument(
        "--units",
        default="auto",
        help=(
            "the reference's units: auto (default: as our exports record, else m for GLB/glTF, "
            "mm otherwise), mm, cm, dm, m, inch, in, ft, or mm per file unit (a number)"
        ),
    )
    similar.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    similar.add_argument("--json", action="store_true", help="print one JSON object")
    similar.set_defaults(handler="cmd_similarity")

    return parser
