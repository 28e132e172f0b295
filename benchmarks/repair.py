"""Benchmark ``repair`` on a seeded corpus of broken plans made from the eight templates.

Mutations, the errors the paper reports (Section IV, "Failure cases"): a wrong orientation (a
cuboid's dimensions permuted or a cylinder turned), a misaligned part (one ``align_*`` token of a
Surface contact changed), a part placed into another (a contact moved to the opposite face), a
hole moved off its place (a position token of a modification changed), a wheel that touches the
body (a wheel swapped for a larger disc). Only mutants that parse but fail a later stage are kept
(format failures are re-prompted, not repaired). Reported: the share repaired within the budget,
median and 95th-percentile repair time, edits per repair. Target: >= 70 % repaired, median <=
0.5 s, each within a 2 s budget on 2 cores.

Run: python benchmarks/repair.py [--seeds N] [--budget S]
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import time
from typing import Any

from timing import run_recorded

import prompt2craft as p2c

OTHER = {"TOP": "BOTTOM", "BOTTOM": "TOP", "LEFT": "RIGHT", "RIGHT": "LEFT", "FRONT": "BACK",
         "BACK": "FRONT"}  # fmt: skip
ALIGN = {
    "align_x": ("FRONT", "CENTER", "BACK"),
    "align_y": ("LEFT", "CENTER", "RIGHT"),
    "align_z": ("TOP", "CENTER", "BOTTOM"),
}


def mutate(parts: list[dict[str, Any]], kind: str, rng: random.Random) -> bool:
    """Apply one mutation in place; False when the plan offers nothing to mutate."""
    if kind == "orientation":
        part = rng.choice(parts)
        if isinstance(part["Orientation"], str):
            axes = ["FRONT_BACK", "LEFT_RIGHT", "TOP_BOTTOM"]
            axes.remove(part["Orientation"])
            part["Orientation"] = rng.choice(axes)
        else:
            a, b, c = part["Orientation"]
            part["Orientation"] = rng.choice([[b, a, c], [a, c, b], [c, b, a]])
        return True
    surfaces = [(p, c) for p in parts for c in p["Connections"] if c["contact_type"] == "Surface"]
    if kind in ("misaligned", "into_another") and surfaces:
        _, connection = rng.choice(surfaces)
        if kind == "into_another":
            connection["to_face"] = OTHER[connection["to_face"]]
            return True
        keys = [k for k in ALIGN if k in connection]
        key = rng.choice(keys)
        connection[key] = rng.choice([t for t in ALIGN[key] if t != connection[key]])
        return True
    holes = [m for p in parts for m in p["Modifications"]]
    if kind == "hole" and holes:
        hole = rng.choice(holes)
        keys = [k for k in ("Align_x", "Align_y", "Align_z") if "_" not in hole[k]]
        key = rng.choice(keys)
        tokens = {"Align_x": ALIGN["align_x"], "Align_y": ALIGN["align_y"],
                  "Align_z": ("HIGH", "CENTER", "LOW")}[key]  # fmt: skip
        hole[key] = rng.choice([t for t in tokens if t != hole[key]])
        return True
    wheels = [p for p in parts if p["Name"].startswith("Wheel")]
    if kind == "big_wheel" and wheels:
        rng.choice(wheels)["Available_obj"] = "disc_d120_l20"
        return True
    return False


KINDS = ("orientation", "misaligned", "into_another", "hole", "big_wheel")


def corpus(seeds: int) -> list[tuple[str, str, str]]:
    """(category, mutation, plan JSON) for every mutant that parses and then fails."""
    cases = []
    for category in sorted(p2c.categories.names()):
        template = json.loads(p2c.get_category(category).template_json())
        for kind in KINDS:
            for seed in range(seeds):
                parts = json.loads(json.dumps(template))
                if not mutate(parts, kind, random.Random(f"{category}:{kind}:{seed}")):
                    continue
                text = json.dumps(parts)
                verdict = p2c.judge(text, category=category)
                if verdict.plan is not None and not verdict.ok:
                    cases.append((category, kind, text))
    return cases


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="mutants per template and kind")
    parser.add_argument("--budget", type=float, default=2.0, help="repair budget (s)")
    args = parser.parse_args()
    cases = corpus(args.seeds)
    times, edits, repaired = [], [], 0
    per_kind: dict[str, list[int]] = {kind: [0, 0] for kind in KINDS}
    failed: list[str] = []
    for category, kind, text in cases:
        start = time.perf_counter()
        result = p2c.repair(text, category=category, budget_s=args.budget)
        times.append(time.perf_counter() - start)
        per_kind[kind][1] += 1
        if result.ok:
            assert p2c.judge(result.plan.to_json(), category=category).ok  # from scratch
            repaired += 1
            per_kind[kind][0] += 1
            edits.append(len(result.edits))
        else:
            failed.append(
                f"  {category:<10} {kind:<13} {','.join(result.verdict.codes)}: "
                f"{result.candidates} candidate(s) judged in {times[-1]:.2f} s"
            )
    times.sort()
    p95 = times[min(len(times) - 1, round(0.95 * (len(times) - 1)))] if times else 0.0
    print(f"corpus: {len(cases)} broken plans ({args.seeds} seeds x {len(KINDS)} kinds x 8)")
    for kind, (ok, total) in per_kind.items():
        print(f"  {kind:<13} {ok:>3}/{total:<3} repaired")
    if failed:
        print("not repaired (original failure codes, candidates judged before giving up):")
        print("\n".join(failed))
    share = repaired / len(cases) if cases else 0.0
    print(
        f"repaired {repaired}/{len(cases)} = {share:.0%} (target >= 70 %); time median "
        f"{statistics.median(times):.3f} s (target <= 0.5 s), p95 {p95:.3f} s, max "
        f"{max(times):.3f} s (budget {args.budget:g} s); edits per repair "
        f"{statistics.mean(edits) if edits else 0:.2f}"
    )


if __name__ == "__main__":
    run_recorded(main)
