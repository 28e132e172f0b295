"""Commands that measure: ``evaluate`` (a sweep), ``report`` (and ``repair-log``), ``baseline``
and ``similarity``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from prompt2craft.cli.inputs import load_scene
from prompt2craft.cli.output import (
    EXIT_BUDGET,
    EXIT_INTERNAL,
    EXIT_INVALID,
    EXIT_OK,
    EXIT_USAGE,
    PROG,
    error,
    print_json,
)
from prompt2craft.cli.parser import backend_options


def cmd_evaluate(args: argparse.Namespace) -> int:
    """``prompt2craft evaluate``: every strategy over every image, logged to a run folder."""
    from prompt2craft.evaluation.sweep import evaluate

    options = _sweep_options(args)
    if args.dry_run:
        return _dry_run(args, options)
    if args.latency is not None or args.output_tokens is not None:
        error(args.command, "--latency and --output-tokens only apply to --dry-run")
        return EXIT_USAGE
    if args.out is None:
        error(args.command, "--out RUN_DIR is required (but with --dry-run)")
        return EXIT_USAGE
    result = evaluate(
        args.manifest,
        out=args.out,
        seed=args.seed,
        executor=args.executor,
        progress=False if args.quiet else None,
        max_cost=args.max_cost,
        **options,
    )
    print(result)
    if result.internal_errors:
        error(
            args.command,
            f"internal error: {result.internal_errors} of {result.trials} trials could not be "
            f"judged (prompt2craft's failure, not the LLM's; logged with status 'error', not "
            f"counted in the report). Fix it and run the same command to judge them again.",
        )
        return EXIT_INTERNAL
    if result.input_errors:
        error(
            args.command,
            f"bad input: {result.input_errors} of {result.trials} trials could not use their "
            f"row (an image that cannot be read or decoded; logged with status 'input_error', "
            f"listed by `prompt2craft report`, counted in no table); the other trials ran. Fix "
            f"those rows and run the same command to try them again.",
        )
        return EXIT_USAGE
    if result.stopped == "budget":
        error(
            args.command,
            f"stopped on the budget: {result.stop_reason}; {result.unfinished} of "
            f"{result.trials} trials not run. Run again with a larger --max-cost to go on.",
        )
        return EXIT_BUDGET
    return EXIT_OK


def _sweep_options(args: argparse.Namespace) -> dict[str, Any]:
    """What ``evaluate`` and its ``--dry-run`` estimate both take from the flags: the same
    pipelines over the same images, so the estimate is of the sweep the command would run."""
    options: dict[str, Any] = {
        "config": args.config,
        **backend_options(args),
        "strategies": args.strategy or (),
        "prompts": args.prompts or (),
        "critics": args.critic or (),
        "critic_rounds": args.critic_rounds,
        "draws": args.draws,
        "concurrency": args.concurrency,
        "limit": args.limit,
    }
    if args.samples is not None:  # else each pipeline keeps its own (the config's, or 1)
        options["samples"] = args.samples
    return options


def _dry_run(args: argparse.Namespace, options: dict[str, Any]) -> int:
    """``evaluate --dry-run``: the sweep's estimate; no request, nothing written."""
    from prompt2craft.evaluation.estimate import estimate_evaluate

    if args.output_tokens is not None:
        options["output_tokens"] = args.output_tokens
    estimate = estimate_evaluate(args.manifest, latency_s=args.latency, **options)
    print(estimate)
    return EXIT_OK


def cmd_report(args: argparse.Namespace) -> int:
    """``prompt2craft report``: the paper's tables and plots from a run log."""
    from prompt2craft.evaluation.report import default_report_folder, report

    result = report(args.run, skip_damaged=getattr(args, "skip_damaged", False))
    out = Path(args.out) if args.out is not None else default_report_folder(args.run)
    written = result.write(out, renders=args.renders)
    for warning in result.warnings:  # mixed versions, or not the lock's: also atop report.md
        print(f"{PROG} report: warning: {warning}", file=sys.stderr)
    if args.json:
        tables = {
            "table1": result.table1,
            "table2": result.table2,
            "table3": result.table3,
            "costs": result.costs,
        }
        print_json(
            {
                "out": str(out),
                "files": sorted(written),
                "names": result.names,
                **{
                    name: None if frame is None else json.loads(frame.to_json(orient="records"))
                    for name, frame in tables.items()
                },
                "overall": {  # Table I's aggregates: the paper's (mean of classes), and pooled
                    "mean_of_classes": result.overall(),
                    "pooled": result.overall(pooled=True),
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


def cmd_repair_log(args: argparse.Namespace) -> int:
    """``prompt2craft repair-log``: keep every valid record of a run log, move the damaged
    lines to RUN_DIR/run.damaged.jsonl."""
    from prompt2craft.evaluation.runlog import repair_log

    print(repair_log(args.run))
    return EXIT_OK


def cmd_baseline(args: argparse.Namespace) -> int:
    """``prompt2craft baseline``: the mesh-fitting baseline on a part-segmented mesh."""
    from prompt2craft.evaluation.baseline import baseline

    result = baseline(
        args.parts,
        category=args.category,
        scene=args.scene,
        frame=args.frame,
        orient=getattr(args, "orient", "auto"),
        num_parts=getattr(args, "num_parts", None),
        part_types=getattr(args, "part_types", None) or None,
        scale=args.scale,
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


IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".webp", ".bmp")
"""A ``similarity`` reference with one of these suffixes is a photo: silhouette IoU."""


def cmd_similarity(args: argparse.Namespace) -> int:
    """``prompt2craft similarity``: Chamfer, Hausdorff and F-score against a reference mesh, or
    the silhouette IoU against a photo (a reference with an image suffix)."""
    if Path(args.reference).suffix.lower() in IMAGE_SUFFIXES:
        return _image_similarity(args)
    from prompt2craft.evaluation.similarity import similarity

    measured = similarity(
        args.craft,
        args.reference,
        align=args.align,
        scene=load_scene(args.scene) if args.scene else None,
        n_points=args.points,
        seed=args.seed,
        frame=args.frame,
        units=args.units,
    )
    if args.json:
        print_json(measured.model_dump(mode="json"))
    else:
        print(measured)
    return EXIT_OK


def _image_similarity(args: argparse.Namespace) -> int:
    """``prompt2craft similarity CRAFT IMAGE``: the silhouette IoU; no mask: ``EXIT_INVALID``."""
    from prompt2craft.pipeline.image_similarity import image_similarity

    mesh_only = [
        flag
        for flag, value, default in (
            ("--align", args.align, "none"),
            ("--points", args.points, 100_000),
            ("--frame", args.frame, "auto"),
            ("--units", args.units, "auto"),
        )
        if value != default
    ]
    if mesh_only:
        one = len(mesh_only) == 1
        error(
            args.command,
            f"{', '.join(mesh_only)} only appl{'ies' if one else 'y'} to a reference mesh; "
            f"{args.reference} is an image (silhouette IoU): leave {'it' if one else 'them'} out",
        )
        return EXIT_USAGE
    measured = image_similarity(
        args.craft, args.reference, scene=load_scene(args.scene) if args.scene else None
    )
    if args.json:
        print_json(measured.to_dict())
    else:
        print(measured)
    return EXIT_INVALID if measured.iou is None else EXIT_OK
