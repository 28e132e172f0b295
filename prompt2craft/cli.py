"""The ``prompt2craft`` command line: plan and validate crafts; inspect categories and scenes."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from prompt2craft.errors import ConfigurationError, Prompt2CraftError, SceneError

if TYPE_CHECKING:  # the CLI imports the library lazily, inside each subcommand
    from prompt2craft.assembly import Assembly
    from prompt2craft.category import Category
    from prompt2craft.plan.models import CraftPlan
    from prompt2craft.reports import StageReport
    from prompt2craft.scene import Scene

PROG = "prompt2craft"
SCENE_HELP = "scene file (.toml or .json); the default scene if omitted"

EXIT_OK = 0
"""The command succeeded (``validate``: the plan passed every stage run)."""
EXIT_INVALID = 1
"""``validate``: the plan or answer failed validation (the report says why)."""
EXIT_USAGE = 2
"""Usage error: bad arguments, a missing or unreadable file, an invalid scene or category name."""


# ----------------------------------------------------------------------------------------- helpers


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("prompt2craft")
    except metadata.PackageNotFoundError:  # running from a source tree that was never installed
        return "unknown (not installed; run: pip install .)"


def _print_json(data: Any) -> None:
    print(json.dumps(data, indent=2, ensure_ascii=False, default=str))


def _load_scene(path: str | None) -> Scene:
    """The scene from ``--scene PATH``, or the default scene."""
    from prompt2craft.scene import default_scene, load_scene

    if path is None:
        return default_scene()
    try:
        return load_scene(path)
    except SceneError as error:
        raise SceneError(
            f"{error}\nFix the scene file (prompt2craft/data/default_scene.toml shows the "
            f"format), or leave out --scene to use the default scene."
        ) from None


def _get_category(name: str) -> Category:
    """The registered category; an unknown name raises ``UnknownComponentError`` (did you mean)."""
    from prompt2craft.registry import categories

    return categories.get(name)


def _read_input(path: str) -> bytes:
    try:
        return Path(path).read_bytes()
    except OSError as error:
        reason = error.strerror or str(error)
        raise ConfigurationError(
            f"cannot read {path!r}: {reason}. Give the path of a plan JSON file or a saved LLM "
            f"answer, e.g. examples/responses/hammer.md (write a template with "
            f"'{PROG} template hammer > hammer.json')."
        ) from None


def _write_output(text: str, path: str | None) -> None:
    if path is None:
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
        return
    try:
        Path(path).write_text(text if text.endswith("\n") else text + "\n", encoding="utf-8")
    except OSError as error:
        reason = error.strerror or str(error)
        raise ConfigurationError(
            f"cannot write {path!r}: {reason}. Choose a writable path for --out, or leave it "
            f"out to print to stdout."
        ) from None
    print(f"wrote {path}", file=sys.stderr)


# ----------------------------------------------------------------------------------------- validate


@dataclass
class Validation:
    """The state of one ``validate`` run, passed from step to step.

    Attributes:
        file: The path given on the command line.
        data: The file's bytes (a plan JSON or a raw LLM answer).
        scene: The available objects.
        plan: The parsed plan, set by the format step (None if it failed).
        assembly: The posed assembly, set by the position step (None if placement failed).
        reports: One report per step run, in order.
        options: Command-line options later steps read (e.g. ``function``).
    """

    file: str
    data: bytes
    scene: Scene
    plan: CraftPlan | None = None
    assembly: Assembly | None = None
    reports: list[StageReport] = field(default_factory=list)
    options: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when every step run passed."""
        return all(report.ok for report in self.reports)


ValidationStep = Callable[[Validation], "StageReport | None"]
"""One stage of ``validate``: reads the state (and may set ``plan``, …), returns its report, or
None when the stage is not asked for (e.g. physics without ``--function``)."""


def _format_step(state: Validation) -> StageReport:
    from prompt2craft.plan.parse import parse_plan

    result = parse_plan(state.data, scene=state.scene)
    state.plan = result.plan if result.ok else None
    return result.report


def _position_step(state: Validation) -> StageReport:
    from prompt2craft.position.stage import check_position

    assert state.plan is not None  # the format step passed
    result = check_position(state.plan, state.scene)
    state.assembly = result.assembly
    return result.report


def _physics_step(state: Validation) -> StageReport | None:
    from prompt2craft.physics.simulation import run_function_test

    function = state.options.get("function")
    if not function:
        return None
    assert state.assembly is not None  # the position step passed
    result = run_function_test(function, state.assembly, seed=state.options.get("seed", 0))
    return result.report


VALIDATION_STEPS: list[tuple[str, ValidationStep]] = [
    ("format", _format_step),
    ("position", _position_step),
    ("physics", _physics_step),
]
"""The steps of ``validate`` in order; the run stops after the first step that fails.

Every stage shows up in the same JSON shape: its name in ``stages``, its failures in
``failures``; physics runs only when a function test is named (``--function``).
"""


def run_validation(file: str, data: bytes, scene: Scene, **options: Any) -> Validation:
    """Run ``VALIDATION_STEPS`` on one input until a step fails.

    Args:
        file: Name of the input, for reports.
        data: The input's bytes (plan JSON or raw LLM answer).
        scene: The available objects.
        **options: Settings for later steps, kept in ``Validation.options``.

    Returns:
        The final state, with one report per step run.
    """
    state = Validation(file=file, data=data, scene=scene, options=options)
    for _name, step in VALIDATION_STEPS:
        report = step(state)
        if report is None:
            continue
        state.reports.append(report)
        if not report.ok:
            break
    return state


def validation_json(state: Validation) -> dict[str, Any]:
    """The machine-readable result of ``validate --json``.

    Keys: ``ok``, ``file``, ``scene``, ``stages`` (names of the steps run), ``parts`` (count or
    None), ``failures`` (``code``, ``message``, ``location``, ``stage``, ``details``),
    ``warnings`` (``stage``, ``message``), ``plan`` (paper JSON, or None when invalid) and
    ``duration_s`` per stage.
    """
    failures = [
        {
            "code": failure.code,
            "message": failure.message,
            "location": failure.location,
            "stage": report.stage,
            "details": failure.details,
        }
        for report in state.reports
        for failure in report.failures
    ]
    warnings = [
        {"stage": report.stage, "message": warning}
        for report in state.reports
        for warning in report.warnings
    ]
    plan = json.loads(state.plan.to_json()) if state.plan is not None else None
    assembly = json.loads(state.assembly.to_json()) if state.assembly is not None else None
    return {
        "ok": state.ok,
        "file": state.file,
        "scene": state.scene.name,
        "stages": [report.stage for report in state.reports],
        "parts": len(state.plan) if state.plan is not None else None,
        "failures": failures,
        "warnings": warnings,
        "plan": plan,
        "assembly": assembly,
        "duration_s": {report.stage: round(report.duration_s, 6) for report in state.reports},
    }


def _validation_text(state: Validation) -> str:
    lines: list[str] = []
    if state.ok:
        count = len(state.plan) if state.plan is not None else 0
        stages = ", ".join(report.stage for report in state.reports)
        lines.append(
            f"ok: {count} parts, valid against scene '{state.scene.name}' (stages: {stages})"
        )
        physics = next((r for r in state.reports if r.stage == "physics"), None)
        if physics is not None:
            lines.append(f"  physics: {json.dumps(physics.measurements, default=str)}")
    else:
        failed = next(report for report in state.reports if not report.ok)
        lines.append(
            f"invalid: {state.file} failed the {failed.stage} stage against scene "
            f"'{state.scene.name}' with {len(failed.failures)} failure(s):"
        )
        for failure in failed.failures:
            # Messages usually start with their location already (they are LLM feedback).
            where = failure.location
            prefix = f"{where}: " if where and not failure.message.startswith(where) else ""
            lines.append(f"  [{failure.code}] {prefix}{failure.message}")
    for report in state.reports:
        lines += [f"  warning ({report.stage}): {warning}" for warning in report.warnings]
    return "\n".join(lines)


def _function_name(name: str | None) -> str | None:
    """A registered function test name, checked before any work (did-you-mean on a typo)."""
    if name is None:
        return None
    from prompt2craft.registry import function_tests

    return function_tests.entry(name).name


def cmd_validate(args: argparse.Namespace) -> int:
    """``prompt2craft validate`` (and ``simulate``, which requires ``--function``)."""
    function = _function_name(args.function)
    data = _read_input(args.file)
    scene = _load_scene(args.scene)
    state = run_validation(args.file, data, scene, function=function, seed=args.seed)
    if args.json:
        _print_json(validation_json(state))
    else:
        print(_validation_text(state))
        physics = next((r for r in state.reports if r.stage == "physics"), None)
        if physics is not None and getattr(args, "show_measurements", False):
            print(json.dumps(physics.measurements, indent=2, default=str))
    return EXIT_OK if state.ok else EXIT_INVALID


def cmd_render(args: argparse.Namespace) -> int:
    """``prompt2craft render``: validate, place and draw the craft to a PNG (offscreen)."""
    from prompt2craft.physics.render import render_png

    data = _read_input(args.file)
    scene = _load_scene(args.scene)
    state = run_validation(args.file, data, scene)
    if state.assembly is None:
        print(_validation_text(state))
        print(f"nothing rendered: {args.file} could not be placed", file=sys.stderr)
        return EXIT_INVALID
    render_png(state.assembly, args.out, width=args.width, height=args.height, camera=args.camera)
    print(f"wrote {args.out}" + ("" if state.ok else " (the craft has failures: see validate)"))
    return EXIT_OK if state.ok else EXIT_INVALID


def cmd_plan(args: argparse.Namespace) -> int:
    """``prompt2craft plan``: prompt a backend for a category, then validate its answer."""
    category = _get_category(args.category)  # unknown names fail first, with "did you mean"
    from prompt2craft.llm import get_backend
    from prompt2craft.prompt import build_prompt

    scene = _load_scene(args.scene)
    prompt = build_prompt(category, Path(args.image) if args.image else None, scene=scene)
    backend = get_backend(args.backend)
    answer = backend.complete(prompt.to_request(seed=args.seed))
    function = None if args.no_physics else category.function
    state = run_validation(
        f"{args.backend} answer", answer.text.encode("utf-8"), scene, function=function
    )
    if args.out is not None and state.plan is not None and state.ok:
        _write_output(state.plan.to_json(), args.out)
    if args.json:
        report = validation_json(state)
        report.update(
            category=category.name,
            backend=args.backend,
            finish_reason=answer.finish_reason,
            answer=answer.text,
        )
        _print_json(report)
    else:
        print(f"{category.name} (function {category.function!r}) planned by {args.backend!r}")
        print(_validation_text(state))
        if state.ok and args.out is None:
            print(state.assembly or state.plan)
    return EXIT_OK if state.ok else EXIT_INVALID


def cmd_export(args: argparse.Namespace) -> int:
    """``prompt2craft export``: validate a plan or answer, then write its assembly to a file."""
    from prompt2craft.geometry.export import export_assembly

    data = _read_input(args.file)
    scene = _load_scene(args.scene)
    state = run_validation(args.file, data, scene)
    print(_validation_text(state), file=sys.stderr if state.assembly is not None else sys.stdout)
    if state.assembly is None:
        print(f"nothing exported: {args.file} could not be placed", file=sys.stderr)
        return EXIT_INVALID
    if (args.format or Path(args.out).suffix.lstrip(".")).lower() in ("xml", "mjcf"):
        from prompt2craft.physics.model import export_mjcf

        path = export_mjcf(state.assembly, args.out)
    else:
        path = export_assembly(state.assembly, args.out, format=args.format, units=args.units)
    print(f"wrote {path}" + ("" if state.ok else " (the craft has failures, see above)"))
    return EXIT_OK if state.ok else EXIT_INVALID


# ----------------------------------------------------------------------------------------- others


def cmd_categories(args: argparse.Namespace) -> int:
    """``prompt2craft categories``."""
    from prompt2craft.registry import categories

    rows = [
        {
            "name": entry.name,
            "function": entry.obj.function,
            "parts": len(entry.obj.template),
            "description": entry.obj.description,
            "source": entry.source,
            "origin": entry.origin,
        }
        for entry in categories.entries()
    ]
    if args.json:
        _print_json(rows)
        return EXIT_OK
    if not rows:
        print("no categories registered")
        return EXIT_OK
    name_width = max(4, *(len(row["name"]) for row in rows))
    function_width = max(8, *(len(row["function"]) for row in rows))
    print(f"{'name':<{name_width}}  {'function':<{function_width}}  parts  description")
    for row in rows:
        print(
            f"{row['name']:<{name_width}}  {row['function']:<{function_width}}  "
            f"{row['parts']:>5}  {row['description']}"
        )
    return EXIT_OK


def cmd_template(args: argparse.Namespace) -> int:
    """``prompt2craft template``."""
    category = _get_category(args.category)
    _write_output(category.template_json(), args.out)
    return EXIT_OK


def cmd_scene(args: argparse.Namespace) -> int:
    """``prompt2craft scene``."""
    scene = _load_scene(args.scene)
    if args.json:
        _print_json(
            {
                "name": scene.name,
                "description": scene.description,
                "units": scene.units,
                "objects": scene.to_records(),
            }
        )
    else:
        print(scene)
    return EXIT_OK


def cmd_schema(args: argparse.Namespace) -> int:
    """``prompt2craft schema``."""
    from prompt2craft.plan.models import plan_json_schema

    _write_output(json.dumps(plan_json_schema(), indent=2), args.out)
    return EXIT_OK


def cmd_prompt(args: argparse.Namespace) -> int:
    """``prompt2craft prompt``."""
    category = _get_category(args.category)  # unknown names fail first, with "did you mean"
    from prompt2craft.prompt import build_prompt

    scene = _load_scene(args.scene) if args.scene is not None else None
    image = Path(args.image) if args.image is not None else None
    prompt = build_prompt(category, image, scene=scene)
    if args.json:
        _print_json(list(prompt.messages))
    else:
        print(prompt.text)
    return EXIT_OK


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
            f"Exit codes: {EXIT_OK} ok, {EXIT_INVALID} plan invalid (validate), {EXIT_USAGE} usage "
            f"error. Run '{PROG} COMMAND --help' for a command's options."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")

    plan = commands.add_parser(
        "plan",
        help="plan a craft for a category with an LLM backend (default: offline) and test it",
        description=(
            "Build the prompt for a category (and image), ask an LLM backend for a plan and run "
            "every stage on its answer: format, position (placement, collisions), and the "
            "category's physics function test. The default backend is the offline template "
            "planner: no API key needed."
        ),
    )
    plan.add_argument("category", metavar="CATEGORY", help="category name, e.g. hammer")
    plan.add_argument("--image", metavar="FILE", help="input image (PNG, JPEG or WebP)")
    plan.add_argument(
        "--backend", default="offline", help="registered LLM backend name (default: offline)"
    )
    plan.add_argument("--seed", type=int, default=None, help="sampling seed for the backend")
    plan.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    plan.add_argument("--out", metavar="FILE", help="write the valid plan (paper JSON) to FILE")
    plan.add_argument("--json", action="store_true", help="print one JSON object")
    plan.add_argument(
        "--no-physics", action="store_true", help="skip the category's physics function test"
    )
    plan.set_defaults(handler=cmd_plan)

    validate = commands.add_parser(
        "validate",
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
    validate.add_argument("--seed", type=int, default=0, help="seed of the function test")
    validate.set_defaults(handler=cmd_validate)

    simulate = commands.add_parser(
        "simulate",
        help="validate a plan or answer and run a physics function test; print its measurements",
        description=(
            "Validate, place and simulate a craft in MuJoCo under a function test (hit, "
            "support, rolling, or a registered one). Exit 0 when it performs the function."
        ),
    )
    simulate.add_argument("file", metavar="PLAN_OR_RESPONSE_FILE", help="plan JSON or LLM answer")
    simulate.add_argument("--function", metavar="TEST", required=True, help="function test name")
    simulate.add_argument("--seed", type=int, default=0, help="seed of the function test")
    simulate.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    simulate.add_argument("--json", action="store_true", help="print one JSON object")
    simulate.set_defaults(handler=cmd_validate, show_measurements=True)

    render = commands.add_parser(
        "render",
        help="validate a plan or answer and render its craft to a PNG (offscreen OpenGL)",
        description=(
            "Validate and place a craft and draw it offscreen with MuJoCo (EGL, or OSMesa). "
            "Without a working OpenGL backend it says which packages to install."
        ),
    )
    render.add_argument("file", metavar="PLAN_OR_RESPONSE_FILE", help="plan JSON or LLM answer")
    render.add_argument("--out", metavar="FILE", required=True, help="PNG file to write")
    render.add_argument("--camera", default="iso", choices=("iso", "front", "side", "top"))
    render.add_argument("--width", type=int, default=640, help="pixels")
    render.add_argument("--height", type=int, default=480, help="pixels")
    render.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    render.set_defaults(handler=cmd_render)

    export = commands.add_parser(
        "export",
        help="write a validated craft as GLB, glTF, STL, OBJ, JSON or MJCF (.xml)",
        description=(
            "Validate a plan or raw LLM answer, place it and write the assembly to a file "
            "(format from the suffix or --format; .xml is the MuJoCo model, MJCF). A craft that "
            "places but fails a check is still written, with exit code 1. See docs/exports.md."
        ),
    )
    export.add_argument("file", metavar="PLAN_OR_RESPONSE_FILE", help="plan JSON or LLM answer")
    export.add_argument("--out", metavar="FILE", required=True, help="file to write, e.g. bus.glb")
    export.add_argument("--format", choices=("glb", "gltf", "stl", "obj", "json", "mjcf"))
    export.add_argument("--units", choices=("mm", "m"), help="override the format's own units")
    export.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    export.set_defaults(handler=cmd_export)

    cats = commands.add_parser(
        "categories",
        help="list the registered categories with their function and template size",
        description="List every registered category: its function test and template part count.",
    )
    cats.add_argument("--json", action="store_true", help="print a JSON list")
    cats.set_defaults(handler=cmd_categories)

    template = commands.add_parser(
        "template",
        help="print a category's template plan (paper JSON)",
        description="Print a category's template plan as the paper's JSON (a list of parts).",
    )
    template.add_argument("category", metavar="CATEGORY", help="category name, e.g. hammer")
    template.add_argument("--out", metavar="FILE", help="write to FILE instead of stdout")
    template.set_defaults(handler=cmd_template)

    scene = commands.add_parser(
        "scene",
        help="list the available objects of a scene",
        description="List the available objects (cuboids and cylinders, mm) of a scene.",
    )
    scene.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    scene.add_argument("--json", action="store_true", help="print one JSON object")
    scene.set_defaults(handler=cmd_scene)

    schema = commands.add_parser(
        "schema",
        help="print the JSON Schema of the plan format",
        description="Print the JSON Schema of the plan format (what the LLM must output).",
    )
    schema.add_argument("--out", metavar="FILE", help="write to FILE instead of stdout")
    schema.set_defaults(handler=cmd_schema)

    prompt = commands.add_parser(
        "prompt",
        help="print the initial prompt for a category, for inspection",
        description="Print the initial prompt the LLM receives for a category (text or messages).",
    )
    prompt.add_argument("category", metavar="CATEGORY", help="category name, e.g. hammer")
    prompt.add_argument("--image", metavar="FILE", help="input image (PNG, JPEG or WebP)")
    prompt.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    prompt.add_argument("--json", action="store_true", help="print the chat messages as JSON")
    prompt.set_defaults(handler=cmd_prompt)

    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Args:
        argv: Arguments without the program name; ``None`` reads ``sys.argv[1:]``.

    Returns:
        The exit code: 0 ok, 1 validation failed, 2 usage error (message on stderr).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(handler(args))
    except Prompt2CraftError as error:
        print(f"{PROG} {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # e.g. `prompt2craft schema | head`: the reader left, not an error
        _silence_stdout()
        return EXIT_OK
    except KeyboardInterrupt:
        print(f"{PROG} {args.command}: interrupted", file=sys.stderr)
        return 130


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush does not fail again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # stdout without a file descriptor (e.g. captured in tests)
        pass
