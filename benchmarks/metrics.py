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

``--directions`` adds, in the same run, one row per direction of the pairs above and of four
more — (d) a cross of three rods (three 0.05 × 0.05 × 2 boxes along x, y, z) vs a ball, (e) a
plate 2 × 2 × 0.05 vs a ball, (f) a cylinder (radius 0.5, height 2) vs a torus (major radius 1,
minor 0.3) — with the median seconds of ``nearest_distances`` with ``method="kdtree"``,
``"grouped"`` and ``"auto"`` on the samples and trees ``shape_similarity`` uses (queries in the
other tree's leaf order, ``workers=-1``), and the median seconds of sampling and normalising
each mesh, over ``--direction-repeat`` runs (default 1, to keep the run short; the baseline of
(b) and (c) is most of it). Each row checks that the three methods return the same distances,
bit for bit. The load average is printed before and after (other jobs slow every figure down).

Run: python benchmarks/metrics.py [--repeat N] [--points N] [--worst-case] [--directions]
[--direction-repeat N]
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

from prompt2craft.evaluation.metrics import (  # private: the exact steps of shape_similarity
    _TREE_OPTIONS,
    _normalised_samples,
    shape_similarity,
)
from prompt2craft.evaluation.nearest import nearest_distances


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


SHORT_NAMES = {
    "(a)": ("assembly", "perturbed copy"),
    "(b)": ("thin box", "sphere"),
    "(c)": ("needle", "ball"),
    "(d)": ("cross", "ball"),
    "(e)": ("plate", "ball"),
    "(f)": ("cylinder", "torus"),
}
"""The two meshes of each pair, as the per-direction rows name them."""


def extra_pairs() -> dict[str, tuple[trimesh.Trimesh, trimesh.Trimesh]]:
    """The pairs of ``--directions`` only: (d) cross of rods, (e) plate, (f) cylinder, torus."""
    rod = trimesh.creation.box((0.05, 0.05, 2.0))
    turn = trimesh.transformations.rotation_matrix
    rods = [rod, rod.copy().apply_transform(turn(np.pi / 2, (1, 0, 0)))]
    rods.append(rod.copy().apply_transform(turn(np.pi / 2, (0, 1, 0))))
    return {
        "(d) cross of three rods vs ball": (
            trimesh.util.concatenate(rods),
            trimesh.creation.icosphere(4),
        ),
        "(e) plate 2x2x0.05 vs ball": (
            trimesh.creation.box((2.0, 2.0, 0.05)),
            trimesh.creation.icosphere(4),
        ),
        "(f) cylinder vs torus": (
            trimesh.creation.cylinder(0.5, 2.0),
            trimesh.creation.torus(1.0, 0.3),
        ),
    }


def directions(
    pairs: dict[str, tuple[trimesh.Trimesh, trimesh.Trimesh]], n_points: int, repeat: int
) -> None:
    """Per direction: sampling time of the query mesh and kd-tree / grouped / auto times."""
    print()
    print(
        f"Per direction, {n_points} points per mesh, {os.cpu_count()} cores, median of {repeat}: "
        "sampling = sample_surface + normalisation of the query mesh; kd-tree / grouped / auto = "
        "nearest_distances(method=...), workers=-1 (the grouped search uses one thread)"
    )
    header = ("direction", "sample s", "kd-tree s", "grouped s", "auto s", "kd us/q", "gr us/q")
    print("{:<40} {:>8} {:>9} {:>9} {:>7} {:>7} {:>7}".format(*header))
    craft_seed, reference_seed = np.random.SeedSequence(0).spawn(2)
    for name, (craft, reference) in pairs.items():
        label = name.split()[0]
        craft_name, reference_name = SHORT_NAMES[label]
        sampled = []
        for mesh, seed in ((craft, craft_seed), (reference, reference_seed)):
            sample_s, (points, _) = median_s(
                lambda m=mesh, s=seed: _normalised_samples(
                    m, n_points, s, "longest_side_2", "mesh"
                ),
                repeat,
            )
            sampled.append((sample_s, points, cKDTree(points, **_TREE_OPTIONS)))
        for (sample_s, points, tree), (_, _, other_tree), arrow in (
            (sampled[0], sampled[1], f"{craft_name} -> {reference_name}"),
            (sampled[1], sampled[0], f"{reference_name} -> {craft_name}"),
        ):
            queries = points[tree.indices]
            times, results = [], []
            for method in ("kdtree", "grouped", "auto"):
                seconds, distances = median_s(
                    lambda m=method, q=queries, t=other_tree: nearest_distances(q, t, method=m),
                    repeat,
                )
                times.append(seconds)
                results.append(distances)
            same = all(np.array_equal(results[0], other) for other in results[1:])
            assert same, f"{arrow}: the methods disagree"
            print(
                f"{label + ' ' + arrow:<40} {sample_s:>8.3f} {times[0]:>9.3f} {times[1]:>9.3f} "
                f"{times[2]:>7.3f} {times[0] / n_points * 1e6:>7.1f} "
                f"{times[1] / n_points * 1e6:>7.1f}"
            )
    print("(the three methods returned the same distances, bit for bit, in every row)")


def load_average() -> str:
    return " ".join(f"{load:.2f}" for load in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--points", type=int, default=100_000)
    parser.add_argument("--worst-case", action="store_true", help="add (c), a needle in a ball")
    parser.add_argument(
        "--directions",
        action="store_true",
        help="add per-direction kd-tree / grouped / auto and sampling times, with pairs (d)-(f)",
    )
    parser.add_argument(
        "--direction-repeat", type=int, default=1, help="runs per --directions time"
    )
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

    print(f"load average (1, 5, 15 min) before: {load_average()}")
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
    if args.directions:
        directions({**pairs, **extra_pairs()}, args.points, args.direction_repeat)
    print(f"load average (1, 5, 15 min) after: {load_average()}")


if __name__ == "__main__":
    run_recorded(main)
