"""Does the critic make the craft look like the photo? Measured against the object's own mesh.

For each seeded piece of furniture or vehicle (``reference_shapes``: proportions and variants
drawn from the seed, so the pieces are not a list anybody tuned to), render it offscreen from a
seeded three-quarter view as the input photo (a 45-degree perspective camera, or with
``--orthographic`` the fit's own camera model; even seeds: RGBA, the object opaque; odd seeds:
RGB on a uniform light grey, so the border background model is used), then ``generate`` it
offline (the template planner: the category's template whatever the photo shows) without and
with ``--critic silhouette`` (3 rounds). Reported per piece: the silhouette IoU against the
photo's mask and the Chamfer distance and F-score against the piece's mesh
(``similarity(..., align="yaw4")``: both normalised to a longest side of 2, the best of four
quarter turns about Z), before and after; the critic's rounds, kept edits and time per round;
and that the final craft passes every stage (re-judged from its plan). Targets: the critic
lowers Chamfer on most pieces and never returns a craft that fails a stage.

    python benchmarks/critic.py [--seeds 100 101 ...] [--categories table chair ...]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from timing import run_recorded

sys.path.insert(0, str(Path(__file__).parent))

import reference_shapes as shapes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(1000, 1008)))
    parser.add_argument("--categories", nargs="+", default=sorted(shapes.GENERATORS))
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--samples", type=int, default=6000, help="surface samples per mesh")
    parser.add_argument("--kinds", nargs="+", help="the silhouette critic's edit kinds")
    parser.add_argument(
        "--orthographic", action="store_true", help="orthographic photos (the fit's own camera)"
    )
    parser.add_argument(
        "--pictures", type=Path, help="write the photo, before and after of the first table here"
    )
    args = parser.parse_args()

    import prompt2craft as p2c
    from prompt2craft.evaluation.similarity import similarity

    plain = p2c.Pipeline()
    spec = {"type": "silhouette", **({"kinds": args.kinds} if args.kinds else {})}
    critic = p2c.Pipeline(critic=spec, critic_rounds=args.rounds)
    camera = "orthographic" if args.orthographic else "perspective (45 degrees)"
    print(f"critic {spec}, {args.rounds} rounds; {camera} photos, seeds {args.seeds}")
    print(_load("before"))
    print(
        f"{'piece':16} {'mask':6} {'IoU':>11} {'Chamfer':>13} {'F-score':>11} {'kept':>4} "
        f"{'s/round':>7}  passes"
    )
    rows = []
    work = Path(tempfile.mkdtemp(prefix="p2c-critic-bench-"))
    for category in args.categories:
        for seed in args.seeds:
            mesh = shapes.piece(category, seed)
            azimuth, elevation = shapes.view(seed)
            grey = (235, 235, 235) if seed % 2 else None
            image = work / f"{category}-{seed}.png"
            photo = shapes.photo(
                mesh, azimuth, elevation, background=grey, orthographic=args.orthographic
            )
            photo.save(image)
            before = plain.run(category, image=image)
            after = critic.run(category, image=image)
            if not (before.ok and after.ok):
                raise SystemExit(f"{category} {seed}: a run failed ({before.ok}, {after.ok})")
            fit0 = p2c.image_similarity(before, image)
            fit1 = p2c.image_similarity(after, image)
            iou0, iou1 = fit0.iou, fit1.iou
            if args.pictures is not None and category == "table" and seed == args.seeds[0]:
                _pictures(args.pictures, image, before, fit0, after, fit1)
            shape0 = similarity(before.assembly, mesh, align="yaw4", n_points=args.samples).result
            shape1 = similarity(after.assembly, mesh, align="yaw4", n_points=args.samples).result
            passes = p2c.judge(after.final.verdict.plan.to_json(), category=category).ok
            rounds = after.critic
            kept = sum(r.accepted for r in rounds)
            per_round = statistics.mean(r.wall_s for r in rounds) if rounds else 0.0
            mask = rounds[0].mask_source if rounds else "?"
            rows.append((shape1.chamfer < shape0.chamfer, iou1 >= iou0, passes, per_round))
            print(
                f"{category + ' ' + str(seed):16} {mask:6} {iou0:5.3f}>{iou1:5.3f} "
                f"{shape0.chamfer:6.3f}>{shape1.chamfer:6.3f} {shape0.fscore:5.3f}>"
                f"{shape1.fscore:5.3f} {kept:4d} {per_round:7.2f}  {'yes' if passes else 'NO'}"
            )
    lower = sum(row[0] for row in rows)
    print(_load("after"))
    print(
        f"Chamfer lowered on {lower} of {len(rows)} pieces (target: most); IoU never lowered: "
        f"{all(row[1] for row in rows)}; every final craft passes every stage: "
        f"{all(row[2] for row in rows)}; mean time per round "
        f"{statistics.mean(row[3] for row in rows):.2f} s"
    )


def _pictures(folder: Path, image: Path, before, fit0, after, fit1) -> None:  # type: ignore[no-untyped-def]
    """The photo, and the craft before and after the critic from the view fitted to each."""
    import shutil

    from prompt2craft.pipeline.image_similarity import render_view_png

    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(image, folder / "critic-photo.png")
    for name, result, fit in (("before", before, fit0), ("after", after, fit1)):
        png = render_view_png(result.assembly, fit.view, width=320, height=240)
        (folder / f"critic-{name}.png").write_bytes(png)


def _load(when: str) -> str:
    values = " ".join(f"{value:.2f}" for value in os.getloadavg())
    return f"load average {values} ({when}); {os.cpu_count()} CPUs; {time.strftime('%H:%M')}"


if __name__ == "__main__":
    run_recorded(main)
