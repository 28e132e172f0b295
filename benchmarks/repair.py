"""Benchmark ``repair`` on a seeded corpus of broken plans made from the eight templates.

Mutations, the errors the paper reports (Section IV, "Failure cases"): a wrong orientation (a
cuboid's dimensions permuted or a cylinder turned), a misaligned part (one ``align_*`` token of a
Surface contact changed), a part placed into another (a contact moved to the opposite face), a
hole moved off its place (a position token of a modification changed), a wheel that touches the
body (a wheel swapped for a larger disc). Only mutants that parse but fail a later stage are kept
(format failures are re-prompted, not repaired). Reported: the share repaired, median and
95th-percentile repair time, edits per repair. Target: >= 70 % repaired, median <= 0.5 s on 2
cores.

Reproducibility (issue 22 item 4): a search is bounded by a count of candidates
(``max_candidates``, default 300), the wall clock only caps it (``budget_s``, default 120 s), so
the corpus is repaired twice, as the machine is and then beside ``--hogs`` (3) CPU-bound
processes (busy loops), and the two runs must give the same result for every case (ok, edits,
candidates judged, what stopped the search); the script exits 1 when they differ or a
wall-clock cap fired.

Run: python benchmarks/repair.py [--seeds N] [--max-candidates N] [--budget S] [--hogs N]
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import subprocess
import sys
import time
from typing import Any

from timing import run_recorded

import prompt2craft as p2c
from prompt2craft.pipeline.repair_defaults import DEFAULT_BUDGET_S, DEFAULT_MAX_CANDIDATES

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


def run_corpus(
    cases: list[tuple[str, str, str]], budget: float | None, max_candidates: int | None
) -> tuple[list[tuple[Any, ...]], list[float]]:
    """Repair every case: (category, kind, ok, edits, candidates, stopped) each, and the times."""
    outcomes, times = [], []
    for category, kind, text in cases:
        start = time.perf_counter()
        result = p2c.repair(text, category=category, budget_s=budget, max_candidates=max_candidates)
        times.append(time.perf_counter() - start)
        if result.ok:
            assert p2c.judge(result.plan.to_json(), category=category).ok  # from scratch
        outcomes.append(
            (category, kind, result.ok, result.edits, result.candidates, result.stopped,
             ",".join(result.verdict.codes))
        )  # fmt: skip
    return outcomes, times


def report(label: str, outcomes: list[tuple[Any, ...]], times: list[float]) -> None:
    per_kind: dict[str, list[int]] = {kind: [0, 0] for kind in KINDS}
    for _category, kind, ok, *_ in outcomes:
        per_kind[kind][0] += ok
        per_kind[kind][1] += 1
    repaired = sum(o[2] for o in outcomes)
    edits = [len(o[3]) for o in outcomes if o[2]]
    ordered = sorted(times)
    p95 = ordered[min(len(ordered) - 1, round(0.95 * (len(ordered) - 1)))] if ordered else 0.0
    capped = sum(o[5] == "budget_s" for o in outcomes)
    counted = sum(o[5] == "max_candidates" for o in outcomes)
    print(f"{label}:")
    print("  " + ", ".join(f"{kind} {ok}/{total}" for kind, (ok, total) in per_kind.items()))
    share = repaired / len(outcomes) if outcomes else 0.0
    print(
        f"  repaired {repaired}/{len(outcomes)} = {share:.0%} (target >= 70 %); time median "
        f"{statistics.median(times):.3f} s (target <= 0.5 s), p95 {p95:.3f} s, max "
        f"{max(times):.3f} s; edits per repair {statistics.mean(edits) if edits else 0:.2f}; "
        f"stopped by max_candidates {counted}, by the wall-clock cap {capped}"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="mutants per template and kind")
    parser.add_argument(
        "--max-candidates", type=int, default=DEFAULT_MAX_CANDIDATES,
        help=f"candidates judged per search ({DEFAULT_MAX_CANDIDATES})",
    )  # fmt: skip
    parser.add_argument(
        "--budget", type=float, default=DEFAULT_BUDGET_S,
        help=f"wall-clock safety cap per search, s ({DEFAULT_BUDGET_S:g})",
    )  # fmt: skip
    parser.add_argument("--hogs", type=int, default=3, help="CPU-bound processes beside (3)")
    args = parser.parse_args()
    cases = corpus(args.seeds)
    print(
        f"corpus: {len(cases)} broken plans ({args.seeds} seeds x {len(KINDS)} kinds x 8); "
        f"max_candidates {args.max_candidates}, wall-clock cap {args.budget:g} s"
    )
    idle, idle_times = run_corpus(cases, args.budget, args.max_candidates)
    report("as the machine is", idle, idle_times)
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.hogs)]
    try:
        loaded, loaded_times = run_corpus(cases, args.budget, args.max_candidates)
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    report(f"beside {args.hogs} CPU hogs (busy loops)", loaded, loaded_times)
    failed = [o for o in idle if not o[2]]
    if failed:
        print("not repaired (original failure codes, candidates judged, what stopped it):")
        for category, kind, _ok, _edits, candidates, stopped, codes in failed:
            why = stopped or "whole neighbourhood judged"
            print(f"  {category:<10} {kind:<13} {codes}: {candidates} candidate(s), {why}")
    differ = [(a, b) for a, b in zip(idle, loaded, strict=True) if a != b]
    capped = any(o[5] == "budget_s" for o in idle + loaded)
    slower = statistics.median(loaded_times) / max(statistics.median(idle_times), 1e-9)
    print(
        f"same result for every case beside {args.hogs} hogs: {'yes' if not differ else 'NO'} "
        f"({len(idle) - len(differ)}/{len(idle)} identical: ok, edits, candidates, stopped; "
        f"median time x{slower:.2f} under load)"
    )
    for a, b in differ:
        print(f"  differs: {a[:2]}: {a[2:6]} vs {b[2:6]}")
    return 1 if differ or capped else 0


if __name__ == "__main__":
    sys.exit(run_recorded(main))
