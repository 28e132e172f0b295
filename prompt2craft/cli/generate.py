"""``prompt2craft generate``: image → LLM → judged craft, re-prompted by a strategy."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from prompt2craft.cli.inputs import function_name, get_category
from prompt2craft.cli.output import EXIT_INVALID, EXIT_OK, print_json
from prompt2craft.cli.parser import backend_options
from prompt2craft.errors import ConfigurationError

if TYPE_CHECKING:  # the CLI imports the library lazily, inside each subcommand
    from prompt2craft.pipeline.pipeline import Pipeline
    from prompt2craft.pipeline.result import Attempt, CraftResult, CriticRound


def _pipeline(args: argparse.Namespace) -> Pipeline:
    """The pipeline of ``--config`` (or the default one) with the flags' changes."""
    from prompt2craft.llm.spec import backend_spec
    from prompt2craft.pipeline.pipeline import Pipeline

    base = Pipeline.from_config(args.config) if args.config is not None else None
    configured = base.to_config()["backend"] if base is not None else {"type": "offline"}
    changes: dict[str, Any] = {}
    backend = backend_spec(**backend_options(args), configured=configured)
    if backend is not None:
        changes["backend"] = backend
    for option in ("strategy", "samples", "scene", "cache", "critic", "critic_rounds"):
        value = getattr(args, option, None)
        if value is not None:
            changes[option] = value
    return base.replace(**changes) if base is not None else Pipeline(**changes)


def critic_summary(result: CraftResult) -> str:
    """The critic's line of the summary: the IoU before the first round and after the last."""
    rounds = result.critic
    kept = sum(entry.accepted for entry in rounds)
    before, after = rounds[0].iou_before, rounds[-1].iou_after
    if before is None:
        return f"critic {rounds[0].critic}: nothing changed: {rounds[0].note}"
    shown = "n/a" if after is None else f"{after:.3f}"
    return (
        f"critic {rounds[0].critic}: silhouette IoU {before:.3f} -> {shown} "
        f"({kept} of {len(rounds)} round(s) kept a change)"
    )


def generate_json(result: CraftResult, out: str) -> dict[str, Any]:
    """The machine-readable result of ``generate --json``."""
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
                "structured_output": a.response.structured_output,
            }
            for a in result.attempts
        ],
        "verdict": final.verdict.summary() if final is not None else None,
        "wall_s": round(result.wall_s, 4),
        **({"critic": [r.model_dump(mode="json") for r in result.critic]} if result.critic else {}),
    }


def cmd_generate(args: argparse.Namespace) -> int:
    """``prompt2craft generate``: image → LLM → validated craft, re-prompted by a strategy."""
    from prompt2craft.pipeline.result import check_folder

    category = get_category(args.category)  # unknown names fail first, with "did you mean"
    function = function_name(args.function)
    try:
        check_folder(Path(args.out))  # before any LLM call
    except OSError as error:  # e.g. a name too long
        raise ConfigurationError(
            f"cannot save into {args.out}: {error.strerror or error}; choose another --out"
        ) from None
    # generate renders render.png after simulating: choose the OpenGL backend before mujoco's
    # first import, so that it loads EGL/OSMesa directly (not GLFW, then a reload)
    from prompt2craft.stages.physics.gl import choose_before_simulating

    choose_before_simulating()
    # the render process makes the OpenGL context and warms it on the other core meanwhile
    # (a thread cannot: MuJoCo holds the GIL while it does; see physics.render_process)
    from prompt2craft.stages.physics import render_process

    render_process.start()
    pipe = _pipeline(args)
    image = Path(args.image) if args.image else None
    if not args.quiet:
        print(f"generating a {category.name} with {pipe!r}", file=sys.stderr)

    def report(attempt: Attempt) -> None:
        if not args.quiet:
            print(f"  {attempt.line()}", file=sys.stderr)

    def report_round(entry: CriticRound) -> None:
        if not args.quiet:
            print(f"  {entry.line()}", file=sys.stderr)

    result = pipe.run(
        category,
        image=image,
        function=function,
        seed=args.seed,
        on_attempt=report,
        on_critic_round=report_round,
    )
    result = result.save(args.out)
    if args.json:
        print_json(generate_json(result, args.out))
    else:
        verdict = result.verdict
        head = "ok" if result.ok else "no craft passed every stage"
        print(f"{head}: {category.name} after {result.requests} attempt(s), {result.wall_s:.2f} s")
        if result.critic:
            print(critic_summary(result))
        if verdict is not None and not result.ok:
            print(verdict.describe("the best attempt"))
        written = ", ".join(name for name, what in result.files.items() if "skipped" not in what)
        print(f"wrote {args.out}/: {written}")
        for name, what in result.files.items():
            if what.startswith("skipped"):
                print(f"  {name} {what}", file=sys.stderr)
    return EXIT_OK if result.ok else EXIT_INVALID
