"""Benchmark shape_similarity at 100k points: similar and very different shapes, vs a baseline.

Baseline, measured in the same run on the same (already normalised) meshes: two
``trimesh.sample.sample_surface`` calls + for each direction one ``scipy.spatial.cKDTree`` build
with default options and one query with ``workers=1``. Prints median seconds, the ratio
ours / baseline, and both Chamfer distances (they agree: same samples, exact neighbours).

Pairs: (a) a table-like box assembly vs a slightly perturbed copy; (b) a long thin box vs a
sphere. ``--worst-case`` adds (c) a needle inside a ball: one surface deep inside a closed shell
whose points are all nearly equidistant, the hard case for kd-trees (the baseline takes tens of
seconds there, the tuned kd-tree ~4 s). In (b) and (c) ``shape_similarity`` answers the
needle → ball direction with the oriented-bounds search of ``prompt2craft.evaluation.nearest``
(chosen by timing samples of both methods; same distances, bit for bit).

Run: python benchmarks/metrics.py [--repeat N] [--points N] [--worst-case]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

import numpy as np
import trimesh
from scipy.spatial import cKDTree
from timing import run_recorded

from prompt2craft.evaluation.metrics import shape_similarity


def assembly() -> trimesh.Trimesh:
    """A table: a top, four legs and a cylinder on top, concatenated."""
    parts = [trimesh.creation.box((1.6, 0.8, 0.1)).apply_translation((0, 0, 0.75))]
    for x in (-0.7, 0.7):
        for y in (-0.3, 0.3):
            parts.append(trimesh.creation.box((0.1, 0.1, 0.7)).apply_translation((x, y, 0.35)))
    parts.append(trimesh.creation.cylinder(0.2, 0.5).apply_translation((0.3, 0, 1.05)))
    return trimesh.util.concatenate(parts)


def perturbed(mesh: trimesh.Trimesh, sigma: float = 0.01) -> trimesh.Trimesh:
    copy = mesh.copy()
    copy.vertices = copy.vertices + np.random.default_rng(5).normal(0, sigma, copy.vertices.shape)
    return copy


def normalised(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The "longest_side_2" normalisation, applied once, for the baseline."""
    low, high = mesh.bounds
    vertices = (mesh.vertices - (low + high) / 2) * (2 / (high - low).max())
    return trimesh.Trimesh(vertices, mesh.faces, process=False)


def baseline(craft: trimesh.Trimesh, reference: trimesh.Trimesh, n_points: int) -> float:
    """Sampling + one default cKDTree build and one single-threaded query per direction."""
    craft_seed, reference_seed = np.random.SeedSequence(0).spawn(2)
    a, _ = trimesh.sample.sample_surface(craft, n_points, seed=np.random.default_rng(craft_seed))
    b, _ = trimesh.sample.sample_surface(
        reference, n_points, seed=np.random.default_rng(reference_seed)
    )
    to_b, _ = cKDTree(b).query(a, workers=1)
    to_a, _ = cKDTree(a).query(b, workers=1)
    return float(to_b.mean() + to_a.mean())


def median_s(function: Callable[[], object], repeat: int) -> tuple[float, object]:
    times, value = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        value = function()
        times.append(time.perf_counter() - start)
    return statistics.median(times), value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--points", type=int, default=100_000)
    parser.add_argument("--worst-case", action="store_true", help="add (c), a needle in a ball")
    args = parser.parse_args()

    table = assembly()
    pairs = {
        "(a) assembly vs perturbed copy": (table, perturbed(table)),
        "(b) thin box 0.2x0.2x2 vs sphere": (
            trimesh.creation.box((0.2, 0.2, 2.0)),
            trimesh.creation.icosphere(4),
        ),
    }
    if args.worst_case:
        pairs["(c) needle 0.05x0.05x2 in a ball"] = (
            trimesh.creation.box((0.05, 0.05, 2.0)),
            trimesh.creation.icosphere(4),
        )
    shape_similarity(table, table, n_points=1_000)  # warm up imports

    print(f"{args.points} points per mesh, {os.cpu_count()} cores, median of {args.repeat}")
    header = ("pair", "ours s", "baseline s", "ratio", "chamfer", "base ch")
    print("{:<34} {:>7} {:>10} {:>6} {:>9} {:>9}".format(*header))
    for name, (craft, reference) in pairs.items():
        ours_s, result = median_s(
            lambda c=craft, r=reference: shape_similarity(c, r, n_points=args.points), args.repeat
        )
        craft_n, reference_n = normalised(craft), normalised(reference)
        base_s, base_chamfer = median_s(
            lambda c=craft_n, r=reference_n: baseline(c, r, args.points), args.repeat
        )
        print(
            f"{name:<34} {ours_s:>7.3f} {base_s:>10.3f} {ours_s / base_s:>6.2f} "
            f"{result.chamfer:>9.5f} {base_chamfer:>9.5f}"  # type: ignore[attr-defined]
        )


if __name__ == "__main__":
    run_recorded(main)
