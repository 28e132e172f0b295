"""The ``prompt2craft`` command line: a thin shell over the library (generate, validate, …)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from prompt2craft.errors import (
    ConfigurationError,
    InternalError,
    LLMError,
    Prompt2CraftError,
    SceneError,
)

if TYPE_CHECKING:  # the CLI imports the library lazily, inside each subcommand
    from prompt2craft.model.category import Category
    from prompt2craft.model.scene import Scene
    from prompt2craft.model.verdict import Verdict
    from prompt2craft.pipeline.pipeline import Pipeline
    from prompt2craft.pipeline.result import Attempt, CraftResult

PROG = "prompt2craft"
SCENE_HELP = "scene file (.toml or .json); the default scene if omitted"
OUT_HELP = "write to FILE instead of stdout (an existing file is replaced, its folder must exist)"

EXIT_OK = 0
"""The command succeeded (``validate``/``generate``: the craft passed every stage run)."""
EXIT_INVALID = 1
"""The plan or answer failed validation; ``generate``: no attempt gave a craft that passed."""
EXIT_USAGE = 2
"""Usage or configuration error: bad arguments, an unreadable file, an invalid scene or name."""
EXIT_LLM = 3
"""``generate``: the LLM provider failed (authentication, unreachable, retries exhausted)."""
EXIT_INTERNAL = 70
"""An internal error: an ``InternalError`` (prompt2craft could not judge: a kernel, coal, the
decomposition or MuJoCo failed; never a verdict) or an unexpected exception (a bug); ``--debug``
shows the traceback. ``evaluate``: some trials ended in an internal error (logged, resumable)."""


# ----------------------------------------------------------------------------------------- helpers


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


def _print_json(data: Any) -> None:
    print(json.dumps(data, indent=2, ensure_ascii=False, default=str))


def _load_scene(path: str | None) -> Scene:
    """The scene from ``--scene PATH``, or the default scene."""
    from prompt2craft.model.scene import default_scene, load_scene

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
    from prompt2craft.model.category import categories

    return categories.get(name)


def _read_input(path: str) -> bytes:
    """A plan or answer file, read within ``MAX_PLAN_FILE_BYTES`` (FIFOs and devices refused)."""
    from prompt2craft.files import MAX_PLAN_FILE_BYTES, read_bounded

    try:
        return read_bounded(path, MAX_PLAN_FILE_BYTES, "plan or answer file")
    except ConfigurationError as error:
        raise ConfigurationError(
            f"{error}. A plan JSON file or a saved LLM answer is expected, e.g. "
            f"examples/responses/hammer.md (write a template with "
            f"'{PROG} template hammer > hammer.json')."
        ) from None


def _write_output(text: str, path: str | None) -> None:
    """Print ``text``, or write it to ``path`` atomically (see ``files.write_atomic``)."""
    if path is None:
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
        return
    from prompt2craft.files import write_text_atomic

    try:
        write_text_atomic(path, text if text.endswith("\n") else text + "\n")
    except ConfigurationError as error:
        raise ConfigurationError(
            f"{error}. Choose a writable path for --out, or leave it out to print to stdout."
        ) from None
    print(f"wrote {path}", file=sys.stderr)


def _whole(minimum: int) -> Callable[[str], int]:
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


_seed = _whole(0)
"""``--seed``: a whole number >= 0."""
_positive = _whole(1)
"""A whole number >= 1 (``--samples``, ``--points``, …)."""


def _pixels(value: str) -> int:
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


# ----------------------------------------------------------------------------------------- validate


def _judge_file(args: argparse.Namespace, *, function: str | None = None) -> Verdict:
    """Read ``args.file`` and judge it (format, position, and physics when a test is named)."""
    from prompt2craft.stages.judge import judge

    test = _function_name(function)
    data = _read_input(args.file)
    scene = _load_scene(args.scene)
    return judge(data, function_test=test, scene=scene, seed=getattr(args, "seed", 0))


def validation_json(verdict: Verdict, file: str) -> dict[str, Any]:
    """The machine-readable result of ``validate --json``.

    Keys: ``ok``, ``file``, ``scene``, ``stages`` (names of the stages run), ``failed_stage``,
    ``parts`` (count or None), ``failures`` (``code``, ``message``, ``location``, ``stage``,
    ``details``), ``warnings`` (``stage``, ``message``), ``plan`` (paper JSON, or None when
    invalid), ``assembly``, ``measurements`` (physics) and ``duration_s`` per stage.
    """
    failures = [
        {
            "code": failure.code,
            "message": failure.message,
            "location": failure.location,
            "stage": report.stage,
            "details": failure.details,
        }
        for report in verdict.reports
        for failure in report.failures
    ]
    warnings = [
        {"stage": report.stage, "message": warning}
        for report in verdict.reports
        for warning in report.warnings
    ]
    plan = json.loads(verdict.plan.to_json()) if verdict.plan is not None else None
    assembly = json.loads(verdict.assembly.to_json()) if verdict.assembly is not None else None
    physics = next((r for r in verdict.reports if r.stage == "physics"), None)
    return {
        "ok": verdict.ok,
        "file": file,
        "scene": verdict.scene,
        "stages": verdict.stages,
        "failed_stage": verdict.failed_stage,
        "parts": len(verdict.plan) if verdict.plan is not None else None,
        "failures": failures,
        "warnings": warnings,
        "plan": plan,
        "assembly": assembly,
        "measurements": physics.measurements if physics is not None else None,
        "duration_s": {report.stage: round(report.duration_s, 6) for report in verdict.reports},
    }


def _verdict_text(verdict: Verdict, file: str) -> str:
    lines: list[str] = []
    if verdict.ok:
        count = len(verdict.plan) if verdict.plan is not None else 0
        stages = ", ".join(verdict.stages)
        lines.append(f"ok: {count} parts, valid against scene '{verdict.scene}' (stages: {stages})")
        physics = next((r for r in verdict.reports if r.stage == "physics"), None)
        if physics is not None:
            lines.append(f"  physics: {json.dumps(physics.measurements, default=str)}")
    else:
        failed = verdict.failed_report
        assert failed is not None
        lines.append(
            f"invalid: {file} failed the {failed.stage} stage against scene "
            f"'{verdict.scene}' with {len(failed.failures)} failure(s):"
        )
        for failure in failed.failures:
            # Messages usually start with their location already (they are LLM feedback).
            where = failure.location
            prefix = f"{where}: " if where and not failure.message.startswith(where) else ""
            lines.append(f"  [{failure.code}] {prefix}{failure.message}")
    for report in verdict.reports:
        lines += [f"  warning ({report.stage}): {warning}" for warning in report.warnings]
    return "\n".join(lines)


def _function_name(name: str | None) -> str | None:
    """A registered function test name, checked before any work (did-you-mean on a typo)."""
    if name is None:
        return None
    from prompt2craft.stages.physics.functions.base import function_tests

    return function_tests.entry(name).name


def cmd_validate(args: argparse.Namespace) -> int:
    """``prompt2craft validate`` (and ``simulate``, which requires ``--function``)."""
    verdict = _judge_file(args, function=args.function)
    if args.json:
        _print_json(validation_json(verdict, args.file))
    else:
        print(_verdict_text(verdict, args.file))
        physics = next((r for r in verdict.reports if r.stage == "physics"), None)
        if physics is not None and getattr(args, "show_measurements", False):
            print(json.dumps(physics.measurements, indent=2, default=str))
    return EXIT_OK if verdict.ok else EXIT_INVALID


def cmd_render(args: argparse.Namespace) -> int:
    """``prompt2craft render``: validate, place and draw the craft to a PNG (offscreen)."""
    from prompt2craft.files import write_atomic
    from prompt2craft.stages.physics.render import check_png_target, check_render_size, render_png

    out = Path(args.out)
    check_render_size(args.width, args.height)  # before any work: a bad --out or size fails fast
    check_png_target(out)
    verdict = _judge_file(args)
    if verdict.assembly is None:
        print(_verdict_text(verdict, args.file))
        print(f"nothing rendered: {args.file} could not be placed", file=sys.stderr)
        return EXIT_INVALID
    png = render_png(verdict.assembly, width=args.width, height=args.height, camera=args.camera)
    write_atomic({out: png})
    print(f"wrote {args.out}" + ("" if verdict.ok else " (the craft has failures: see validate)"))
    return EXIT_OK if verdict.ok else EXIT_INVALID


# ----------------------------------------------------------------------------------------- generate


def _backend_spec(args: argparse.Namespace, configured: dict[str, Any]) -> Any:
    """The backend the shared backend flags name (``llm.spec.backend_spec``), or None."""
    from prompt2craft.llm.spec import backend_spec

    return backend_spec(
        llm=args.llm,
        backend=args.backend,
        responses=args.responses,
        api_base=args.api_base,
        api_key_env=args.api_key_env,
        reasoning_effort=args.reasoning_effort,
        temperature=args.temperature,
        configured=configured,
    )


def _pipeline(args: argparse.Namespace) -> Pipeline:
    from prompt2craft.pipeline.pipeline import Pipeline

    base = Pipeline.from_config(args.config) if args.config is not None else None
    configured = base.to_config()["backend"] if base is not None else {"type": "offline"}
    changes: dict[str, Any] = {}
    backend = _backend_spec(args, configured)
    if backend is not None:
        changes["backend"] = backend
    for option in ("strategy", "samples", "scene", "cache"):
        value = getattr(args, option)
        if value is not None:
            changes[option] = value
    return base.replace(**changes) if base is not None else Pipeline(**changes)


def _generate_json(result: CraftResult, out: str) -> dict[str, Any]:
    final = result.final
    return {
        "ok": result.ok,
        "category": result.category,
        "function": result.function,
        "function_test": result.function_test,
        "out": out,
        "files": result.files,
        "chosen": list(result.chosen) if result.chosen else None,
        "attempts": [
            {
                "sample": a.sample,
                "attempt": a.index,
                "ok": a.ok,
                "failed_stage": a.verdict.failed_stage,
                "codes": a.verdict.codes,
                "source": a.source,
                "edits": list(a.edits),
                "cached": a.response.cached,
                "latency_s": round(a.response.latency_s, 4),
                "judge_s": round(a.judge_s, 4),
                "usage": a.response.usage,
                "cost_usd": a.response.cost_usd,
            }
            for a in result.attempts
        ],
        "verdict": final.verdict.summary() if final is not None else None,
        "wall_s": round(result.wall_s, 4),
    }


def cmd_generate(args: argparse.Namespace) -> int:
    """``prompt2craft generate``: image → LLM → validated craft, re-prompted by a strategy."""
    from prompt2craft.pipeline.result import check_folder

    category = _get_category(args.category)  # unknown names fail first, with "did you mean"
    function = _function_name(args.function)
    try:
        check_folder(Path(args.out))  # before any LLM call
    except OSError as error:  # e.g. a name too long
        raise ConfigurationError(
            f"cannot save into {args.out}: {error.strerror or error}; choose another --out"
        ) from None
    pipe = _pipeline(args)
    image = Path(args.image) if args.image else None
    if not args.quiet:
        print(f"generating a {category.name} with {pipe!r}", file=sys.stderr)

    def report(attempt: Attempt) -> None:
        if not args.quiet:
            print(f"  {attempt.line()}", file=sys.stderr)

    result = pipe.run(category, image=image, function=function, seed=args.seed, on_attempt=report)
    result = result.save(args.out)
    if args.json:
        _print_json(_generate_json(result, args.out))
    else:
        verdict = result.verdict
        head = "ok" if result.ok else "no craft passed every stage"
        print(f"{head}: {category.name} after {result.requests} attempt(s), {result.wall_s:.2f} s")
        if verdict is not None and not result.ok:
            print(_verdict_text(verdict, "the best attempt"))
        written = ", ".join(name for name, what in result.files.items() if "skipped" not in what)
        print(f"wrote {args.out}/: {written}")
        for name, what in result.files.items():
            if what.startswith("skipped"):
                print(f"  {name} {what}", file=sys.stderr)
    return EXIT_OK if result.ok else EXIT_INVALID


def cmd_export(args: argparse.Namespace) -> int:
    """``prompt2craft export``: validate a plan or answer, then write its assembly to a file."""
    from prompt2craft.files import check_target
    from prompt2craft.pipeline.export import export_assembly, export_format

    out = Path(args.out)
    check_target(out)  # before any work: a bad --out fails fast
    fmt = export_format(out, args.format, mjcf=True)
    if fmt == "mjcf" and args.units is not None:
        raise ConfigurationError(
            "--units does not apply to MJCF (.xml): the MuJoCo model has its own units"
        )
    if fmt == "obj":
        check_target(out.with_suffix(".mtl"))
    verdict = _judge_file(args)
    text = _verdict_text(verdict, args.file)
    print(text, file=sys.stderr if verdict.assembly is not None else sys.stdout)
    if verdict.assembly is None:
        print(f"nothing exported: {args.file} could not be placed", file=sys.stderr)
        return EXIT_INVALID
    if fmt == "mjcf":
        from prompt2craft.files import write_text_atomic
        from prompt2craft.stages.physics.mujoco_model import build_model

        path = write_text_atomic(out, build_model(verdict.assembly).to_xml())
    else:
        path = export_assembly(verdict.assembly, out, format=fmt, units=args.units)
    print(f"wrote {path}" + ("" if verdict.ok else " (the craft has failures, see above)"))
    return EXIT_OK if verdict.ok else EXIT_INVALID


def cmd_baseline(args: argparse.Namespace) -> int:
    """``prompt2craft baseline``: the mesh-fitting baseline on a part-segmented mesh."""
    from prompt2craft.evaluation.baseline import baseline

    result = baseline(
        args.parts, category=args.category, scene=args.scene, frame=args.frame, scale=args.scale
    )
    written = result.save(args.out)
    verdict = result.verdict
    status = "passed" if verdict is not None and verdict.ok else "failed"
    codes = ", ".join(verdict.codes) if verdict is not None and verdict.codes else "none"
    print(
        f"{len(result.primitives)} parts, scale {result.scale_mm_per_unit:g} mm/unit; "
        f"craft {status} (failures: {codes}); wrote {', '.join(map(str, written.values()))}"
    )
    return EXIT_OK if verdict is not None and verdict.ok else EXIT_INVALID


def cmd_repair(args: argparse.Namespace) -> int:
    """``prompt2craft repair``: a failure-guided search for a few edits that make a plan pass."""
    from prompt2craft.pipeline.repair import repair

    test = _function_name(args.function)
    found = repair(
        _read_input(args.file),
        function_test=test,
        scene=_load_scene(args.scene),
        budget_s=args.budget,
        max_edits=args.max_edits,
        max_candidates=args.max_candidates,
        seed=args.seed,
    )
    if args.out is not None and found.plan is not None:
        _write_output(found.plan.to_json(), args.out)
    if args.json:
        _print_json(
            found.model_dump(mode="json", exclude={"verdict"})
            | {"verdict": validation_json(found.verdict, args.file)}
        )
    else:
        print(found)
    return EXIT_OK if found.ok else EXIT_INVALID


def cmd_similarity(args: argparse.Namespace) -> int:
    """``prompt2craft similarity``: Chamfer, Hausdorff and F-score against a reference mesh."""
    from prompt2craft.evaluation.similarity import similarity

    measured = similarity(
        args.craft,
        args.reference,
        align=args.align,
        scene=_load_scene(args.scene) if args.scene else None,
        n_points=args.points,
        seed=args.seed,
    )
    if args.json:
        _print_json(measured.model_dump(mode="json"))
    else:
        print(measured)
    return EXIT_OK


# ----------------------------------------------------------------------------------------- others


def cmd_categories(args: argparse.Namespace) -> int:
    """``prompt2craft categories``."""
    from prompt2craft.model.category import categories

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
    from prompt2craft.model.plan import plan_json_schema

    _write_output(json.dumps(plan_json_schema(), indent=2), args.out)
    return EXIT_OK


def cmd_prompt(args: argparse.Namespace) -> int:
    """``prompt2craft prompt``."""
    category = _get_category(args.category)  # unknown names fail first, with "did you mean"
    from prompt2craft.prompt.build import build_prompt

    scene = _load_scene(args.scene) if args.scene is not None else None
    image = Path(args.image) if args.image is not None else None
    prompt = build_prompt(category, image, scene=scene)
    if args.json:
        _print_json(list(prompt.messages))
    else:
        print(prompt.text)
    return EXIT_OK


# ----------------------------------------------------------------------------------------- evaluate


def cmd_evaluate(args: argparse.Namespace) -> int:
    from prompt2craft.evaluation.sweep import evaluate

    result = evaluate(
        args.manifest,
        out=args.out,
        config=args.config,
        llm=args.llm,
        api_base=args.api_base,
        temperature=args.temperature,
        strategies=args.strategy or (),
        samples=args.samples,
        seed=args.seed,
        concurrency=args.concurrency,
        executor=args.executor,
        progress=False if args.quiet else None,
    )
    print(result)
    if result.internal_errors:
        print(
            f"{PROG} {args.command}: internal error: {result.internal_errors} of "
            f"{result.trials} trials could not be judged (prompt2craft's failure, not the "
            f"LLM's; logged with status 'error', not counted in the report). Fix it and run "
            f"the same command to judge them again.",
            file=sys.stderr,
        )
        return EXIT_INTERNAL
    return EXIT_OK


def cmd_report(args: argparse.Namespace) -> int:
    from prompt2craft.evaluation.report import default_report_folder, report

    result = report(args.run)
    out = Path(args.out) if args.out is not None else default_report_folder(args.run)
    written = result.write(out)
    for warning in result.warnings:  # mixed versions, or not the lock's: also atop report.md
        print(f"{PROG} report: warning: {warning}", file=sys.stderr)
    if args.json:
        tables = {"table1": result.table1, "table2": result.table2, "table3": result.table3}
        _print_json(
            {
                "out": str(out),
                "files": sorted(written),
                "names": result.names,
                **{
                    name: None if frame is None else json.loads(frame.to_json(orient="records"))
                    for name, frame in tables.items()
                },
                "notes": result.notes,
                "internal_errors": result.internal_errors,
                "versions": result.versions,
                "warnings": result.warnings,
            }
        )
    else:
        print(result.markdown())
        print(f"wrote {out}/: {', '.join(sorted(written))}")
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
        "--llm", metavar="MODEL", help="litellm model string, e.g. openai/o4-mini-2025-04-16"
    )
    generate.add_argument("--api-base", metavar="URL", help="OpenAI-compatible server URL")
    generate.add_argument(
        "--api-key-env", metavar="VAR", help="environment variable holding the API key"
    )
    generate.add_argument(
        "--reasoning-effort", choices=("low", "medium", "high"), help="for reasoning models"
    )
    generate.add_argument("--backend", metavar="NAME", help="registered backend (offline, replay…)")
    generate.add_argument(
        "--responses", metavar="FILE_OR_DIR", help="recorded answers for --backend replay"
    )
    generate.add_argument("--temperature", type=float, help="sampling temperature of the backend")
    generate.add_argument(
        "--strategy",
        help="none, resample (default), feedback-presim, feedback, repair+resample, "
        "repair+feedback or registered",
    )
    generate.add_argument(
        "--samples", type=_positive, help="independent chains, best of N (default 1)"
    )
    generate.add_argument("--config", metavar="FILE", help="pipeline config (TOML); flags win")
    generate.add_argument("--cache", metavar="DIR", help="cache LLM answers in DIR")
    generate.add_argument("--seed", type=_seed, default=0, help="run seed, >= 0 (default 0)")
    generate.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    generate.add_argument("--out", metavar="DIR", required=True, help="folder for the results")
    generate.add_argument("--json", action="store_true", help="print one JSON object")
    generate.add_argument("--quiet", action="store_true", help="no line per attempt on stderr")
    generate.set_defaults(handler=cmd_generate)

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
    validate.add_argument("--seed", type=_seed, default=0, help="seed of the function test (>= 0)")
    validate.set_defaults(handler=cmd_validate)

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
    simulate.add_argument("--seed", type=_seed, default=0, help="seed of the function test (>= 0)")
    simulate.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    simulate.add_argument("--json", action="store_true", help="print one JSON object")
    simulate.set_defaults(handler=cmd_validate, show_measurements=True)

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
        "--width", type=_pixels, default=640, help="pixels (default 640, at most 4096)"
    )
    render.add_argument(
        "--height", type=_pixels, default=480, help="pixels (default 480, at most 4096)"
    )
    render.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    render.set_defaults(handler=cmd_render)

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
            "file to write, e.g. bus.glb (an existing file is replaced, its folder must exist; "
            "the suffix must agree with --format)"
        ),
    )
    export.add_argument("--format", choices=("glb", "gltf", "stl", "obj", "json", "mjcf"))
    export.add_argument("--units", choices=("mm", "m"), help="override the format's own units")
    export.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    export.set_defaults(handler=cmd_export)

    cats = commands.add_parser(
        "categories",
        parents=[common],
        help="list the registered categories with their function and template size",
        description="List every registered category: its function test and template part count.",
    )
    cats.add_argument("--json", action="store_true", help="print a JSON list")
    cats.set_defaults(handler=cmd_categories)

    template = commands.add_parser(
        "template",
        parents=[common],
        help="print a category's template plan (paper JSON)",
        description="Print a category's template plan as the paper's JSON (a list of parts).",
    )
    template.add_argument("category", metavar="CATEGORY", help="category name, e.g. hammer")
    template.add_argument("--out", metavar="FILE", help=OUT_HELP)
    template.set_defaults(handler=cmd_template)

    scene = commands.add_parser(
        "scene",
        parents=[common],
        help="list the available objects of a scene",
        description="List the available objects (cuboids and cylinders, mm) of a scene.",
    )
    scene.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    scene.add_argument("--json", action="store_true", help="print one JSON object")
    scene.set_defaults(handler=cmd_scene)

    schema = commands.add_parser(
        "schema",
        parents=[common],
        help="print the JSON Schema of the plan format",
        description="Print the JSON Schema of the plan format (what the LLM must output).",
    )
    schema.add_argument("--out", metavar="FILE", help=OUT_HELP)
    schema.set_defaults(handler=cmd_schema)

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
    prompt.set_defaults(handler=cmd_prompt)

    evaluate = commands.add_parser(
        "evaluate",
        parents=[common],
        help="sweep strategies over a dataset (resumable run log)",
        description=(
            "Run every strategy over every image of MANIFEST (CSV or JSON manifest, or a folder "
            "CATEGORY/*.png), logging every request, answer and verdict to RUN_DIR/run.jsonl. "
            "Run the same command again to resume an interrupted sweep. Tables: "
            "`prompt2craft report RUN_DIR`."
        ),
    )
    evaluate.add_argument("manifest", metavar="MANIFEST", help="manifest or dataset folder")
    evaluate.add_argument("--out", metavar="RUN_DIR", required=True, help="run folder")
    evaluate.add_argument("--config", metavar="FILE", help="pipeline config (TOML)")
    evaluate.add_argument("--llm", metavar="MODEL", help="litellm model string")
    evaluate.add_argument("--api-base", metavar="URL", help="OpenAI-compatible server URL")
    evaluate.add_argument("--temperature", type=float, help="sampling temperature")
    evaluate.add_argument(
        "--strategy",
        action="append",
        help="a strategy, e.g. resample or repair+resample (repeat; default: the paper's four)",
    )
    evaluate.add_argument("--samples", type=_positive, default=1, help="draws per image")
    evaluate.add_argument("--seed", type=_seed, default=0, help="sweep seed (default 0)")
    evaluate.add_argument(
        "--concurrency", type=_positive, default=8, help="LLM requests in flight (default 8)"
    )
    evaluate.add_argument(
        "--executor", default="local", help="local (processes), thread, dask or dask:ADDRESS"
    )
    evaluate.add_argument("--quiet", action="store_true", help="no progress bar")
    evaluate.set_defaults(handler=cmd_evaluate)

    report = commands.add_parser(
        "report",
        parents=[common],
        help="write the paper's tables from a run log",
        description=(
            "Read RUN_DIR/run.jsonl and write table1.csv, table2.csv (with references), "
            "table3.csv, trials.csv, success.png, failures.png and report.md to --out "
            "(default RUN_DIR/report)."
        ),
    )
    report.add_argument("run", metavar="RUN_DIR", help="run folder of `prompt2craft evaluate`")
    report.add_argument("--out", metavar="DIR", help="output folder (default RUN_DIR/report)")
    report.add_argument(
        "--json", action="store_true", help="print the tables, files and notes as JSON"
    )
    report.set_defaults(handler=cmd_report)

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
    base.add_argument("--out", metavar="DIR", required=True, help="output folder")
    base.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    base.add_argument("--frame", choices=("auto", "craft", "gltf"), default="auto")
    base.add_argument("--scale", type=float, help="mm per mesh unit (default: chosen)")
    base.set_defaults(handler=cmd_baseline)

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
    mend.add_argument("--budget", type=float, default=2.0, help="search time budget, s (2)")
    mend.add_argument("--max-edits", type=_positive, default=2, help="edits combined (2)")
    mend.add_argument(
        "--max-candidates",
        type=_positive,
        metavar="N",
        help="the most candidates judged, >= 1 (default: no limit, only --budget); with a "
        "--budget never reached, the search does not depend on the machine's speed",
    )
    mend.add_argument("--seed", type=_seed, default=0, help="seed of the function test (>= 0)")
    mend.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    mend.add_argument("--out", metavar="FILE", help="write the repaired plan (paper JSON)")
    mend.add_argument("--json", action="store_true", help="print one JSON object")
    mend.set_defaults(handler=cmd_repair)

    similar = commands.add_parser(
        "similarity",
        parents=[common],
        help="Chamfer, Hausdorff and F-score@0.1 of a craft against a reference mesh",
        description=(
            "Compare a craft (a plan JSON or raw LLM answer, placed; or a mesh file: GLB, glTF, "
            "OBJ, STL, PLY, OFF) with a reference mesh as the paper does: each mesh scaled so "
            "its longest side is 2 about its bounding-box centre, surface samples on each, "
            "nearest neighbours both ways. See docs/metrics.md."
        ),
    )
    similar.add_argument("craft", metavar="CRAFT_OR_MESH", help="plan, LLM answer or mesh file")
    similar.add_argument("reference", metavar="REFERENCE_MESH", help="reference mesh file")
    similar.add_argument(
        "--align",
        choices=("none", "yaw4"),
        default="none",
        help="none: as placed (the paper); yaw4: best of four quarter turns about Z",
    )
    similar.add_argument(
        "--points", type=_positive, default=100_000, help="samples per surface (default 100000)"
    )
    similar.add_argument("--seed", type=_seed, default=0, help="sampling seed (>= 0)")
    similar.add_argument("--scene", metavar="FILE", help=SCENE_HELP)
    similar.add_argument("--json", action="store_true", help="print one JSON object")
    similar.set_defaults(handler=cmd_similarity)

    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Args:
        argv: Arguments without the program name; ``None`` reads ``sys.argv[1:]``.

    Returns:
        The exit code: 0 ok, 1 invalid, 2 usage error, 3 LLM provider failed, 70 internal error
        (an ``InternalError`` or a bug: one line on stderr, the traceback only with --debug).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(handler(args))
    except InternalError as error:  # prompt2craft could not judge: not a verdict, not usage
        if args.debug:
            import traceback

            traceback.print_exc()
        hint = "" if args.debug else " (run again with --debug for the traceback)"
        line = " ".join(str(error).split())  # one line, whatever the message held
        print(f"{PROG} {args.command}: internal error: {line}{hint}", file=sys.stderr)
        return EXIT_INTERNAL
    except LLMError as error:
        print(f"{PROG} {args.command}: LLM error: {error}", file=sys.stderr)
        return EXIT_LLM
    except Prompt2CraftError as error:
        print(f"{PROG} {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # e.g. `prompt2craft schema | head`: the reader left, not an error
        _silence_stdout()
        return EXIT_OK
    except OSError as error:  # a path the library did not classify (a name too long, …)
        if args.debug:
            import traceback

            traceback.print_exc()
        where = f" {error.filename}" if error.filename else ""
        print(
            f"{PROG} {args.command}: error: cannot use{where}: {error.strerror or error}",
            file=sys.stderr,
        )
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{PROG} {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as error:  # a bug: a short message, the traceback only with --debug
        if args.debug:
            import traceback

            traceback.print_exc()
        print(
            f"{PROG} {args.command}: internal error: {type(error).__name__}: {error}. This is a "
            f"bug in prompt2craft; run again with --debug for the traceback and report it.",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush does not fail again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # stdout without a file descriptor (e.g. captured in tests)
        pass
