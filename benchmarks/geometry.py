"""Benchmark the geometry stage per craft: placement, collision.v1, contacts.v1, connectivity.

Second way, measured in the same run: the same broad phase (``collision.candidate_pairs``: the
pairs whose bounding boxes overlap by more than ``tolerance_mm`` on every axis), then the
manifold kernel's ``intersection_volume`` as the narrow phase instead of coal, colliding when
the shared volume exceeds a layer ``tolerance_mm`` thick over the cross-section of the pair's
bounding-box overlap. So the two ways differ in the narrow phase only (an exact mesh boolean
against coal's penetration depth), a real alternative. Both must give the same colliding pairs
on every craft: the shipped templates, a synthetic 10-part craft without holes, and broken
variants (disagreements are printed and make the exit status 1). Prints median milliseconds
(fresh geometry on every run, meshes of holed parts included), the pairs past the broad phase,
and the ratio coal / manifold.

Targets (2 cores): a 10-part craft's collision check under 5 ms without holes, under 20 ms with.

Scaling (issue 9): the collision check of 10 to 200 parts (a tower of cubes face on face, and a
random heap of cubes and rods with overlaps), with the broad phase (``collision.candidate_pairs``:
numpy sort-and-sweep on bounding boxes) against the old all-pairs Python loop kept here
(``all_pairs_verdicts``), verdicts compared; target <= 5 ms for 200 parts without holes. And the
did-you-mean suggestions (``suggest.close_matches``): 200 unknown names against a 10,000-object
scene, target < 1 s (difflib alone: ~18 s).

Run: python benchmarks/geometry.py [--repeat N] [--scaling-only]
"""

from __future__ import annotations

import argparse
import importlib
import json
import statistics
from collections.abc import Callable
from typing import Any

from timing import median_ms, run_recorded

import prompt2craft as p2c
from prompt2craft.model.assembly import Assembly, PosedPart
from prompt2craft.model.plan import CraftPlan
from prompt2craft.stages.position import collision as collision_module
from prompt2craft.stages.position.collision import CollisionCheck
from prompt2craft.stages.position.contacts import ContactsCheck
from prompt2craft.stages.position.kernel import get_kernel
from prompt2craft.stages.position.placement import place
from prompt2craft.stages.position.shapes import PartShapes, aabb_overlap
from prompt2craft.stages.validation import ValidationContext

TOLERANCE_MM = 0.05
TARGET_MS = {False: 5.0, True: 20.0}
"""Collision-check target per 10-part craft, without and with holes (ms)."""


def _variant(category: str, change: Callable[[dict[str, dict[str, Any]]], None]) -> CraftPlan:
    plan = json.loads(p2c.get_category(category).template.model_dump_json(by_alias=True))
    change({part["Name"]: part for part in plan})
    return CraftPlan.model_validate(plan)


def _tower(parts: int = 10) -> CraftPlan:
    """Blocks of two sizes stacked face on face, flush front: touching pairs only."""
    plan = [{"Name": "Block_1", "Available_obj": "block_60x60x60", "Orientation": [60, 60, 60]}]
    for i in range(2, parts + 1):
        plan.append(
            {
                "Name": f"Block_{i}",
                "Available_obj": "block_40x40x20" if i % 2 else "block_60x60x60",
                "Orientation": [40, 40, 20] if i % 2 else [60, 60, 60],
                "Connections": [
                    {
                        "to_part": f"Block_{i - 1}",
                        "contact_type": "Surface",
                        "type": "FIXED",
                        "to_face": "BOTTOM",
                        "align_x": "FRONT",
                        "align_y": "CENTER",
                    }
                ],
            }
        )
    plan[-1]["exec_function"] = True
    return CraftPlan.model_validate(plan)


def crafts() -> dict[str, CraftPlan]:
    """The benchmarked plans: templates, a synthetic 10-part craft and broken variants."""
    plans = {name: p2c.get_category(name).template for name in p2c.categories.names()}
    plans["tower10 (synthetic)"] = _tower()

    def swap_wheel(parts: dict[str, dict[str, Any]]) -> None:
        parts["Wheel_1"]["Connections"][0]["to_face"] = "LEFT"

    def short_axles(parts: dict[str, dict[str, Any]]) -> None:
        for name in ("Axle_1", "Axle_2"):
            parts[name]["Available_obj"] = "rod_d10_l40"

    def big_wheels(parts: dict[str, dict[str, Any]]) -> None:
        for name in ("Wheel_1", "Wheel_2"):
            parts[name]["Available_obj"] = "disc_d120_l20"  # holed wheels 5 mm into the deck

    plans["bus, wheel on wrong end (broken)"] = _variant("bus", swap_wheel)
    plans["bus, short axles (broken)"] = _variant("bus", short_axles)
    plans["scooter, big wheels (broken)"] = _variant("scooter", big_wheels)
    return plans


def manifold_verdicts(assembly: Assembly, kernel: Any) -> set[tuple[str, str]]:
    """Colliding pairs: the shipped broad phase, then intersection volumes (mm³ against a
    ``tolerance_mm`` layer) as the narrow phase."""
    colliding = set()
    parts = list(assembly.parts)
    for i, j in collision_module.candidate_pairs(parts, TOLERANCE_MM):
        first, second = parts[i], parts[j]
        volume = kernel.intersection_volume(first, second)
        overlap = sorted(max(v, 0.0) for v in aabb_overlap(first, second))
        layer = TOLERANCE_MM * overlap[1] * overlap[2]  # tol x the overlap's largest face
        if volume > max(layer, TOLERANCE_MM**3):
            colliding.add((first.name, second.name))
    return colliding


def all_pairs_verdicts(assembly: Assembly) -> list[tuple[str, str, float]]:
    """The old collision loop: every pair in Python, the same narrow phase (the reference)."""
    shapes = PartShapes(assembly)
    parts, found = list(assembly.parts), []
    for i, first in enumerate(parts):
        for second in parts[i + 1 :]:
            if min(aabb_overlap(first, second)) <= TOLERANCE_MM:
                continue
            hit = collision_module.penetration(
                shapes.get(first), shapes.get(second), TOLERANCE_MM, shapes
            )
            if hit is not None:
                found.append((first.name, second.name, round(hit.depth_mm, 6)))
    return found


def broad_phase_verdicts(assembly: Assembly) -> list[tuple[str, str, float]]:
    """The collision check as shipped (broad phase, then the narrow phase)."""
    report = collision_module.check_assembly(assembly, TOLERANCE_MM)
    return [(*f.details["parts"], f.details["depth_mm"]) for f in report.failures]


def _heap(count: int, seed: int = 0) -> Assembly:
    """``count`` cubes and rods at random on a coarse grid (touching and overlapping pairs)."""
    import random

    rng = random.Random(seed)
    side = 30.0 * round(count ** (1 / 3) + 1)
    parts = []
    for i in range(count):
        center = tuple(float(rng.randrange(0, int(side), 10)) for _ in range(3))
        if i % 3:
            size = (20.0, 20.0, 20.0)
            parts.append(PosedPart(name=f"P{i}", object_name="block", shape="cuboid",
                                   center_mm=center, extents_mm=size))  # fmt: skip
        else:
            axis = i % 2
            extents = [10.0, 10.0, 10.0]
            extents[axis] = 40.0
            parts.append(PosedPart(name=f"P{i}", object_name="rod", shape="cylinder",
                                   center_mm=center, extents_mm=tuple(extents),
                                   axis=axis))  # fmt: skip
    return Assembly(parts=tuple(parts))


def scaling(repeat: int) -> int:
    """The collision check from 10 to 200 parts, broad phase vs all pairs; 1 on a mismatch."""
    import math

    sizes = (10, 25, 50, 100, 200)
    print("collision check scaling, median ms (tolerance 0.05 mm, no holes)")
    print(f"{'craft':<16} {'parts':>5} {'pairs':>6} {'tested':>6} {'colliding':>9} "
          f"{'broad':>8} {'all-pairs':>9} {'speed-up':>8}  verdicts")  # fmt: skip
    mismatches, curve = 0, {}
    for kind in ("tower", "heap"):
        for count in sizes:
            assembly = place(_tower(count)).assembly if kind == "tower" else _heap(count)
            assert assembly is not None
            same = broad_phase_verdicts(assembly) == all_pairs_verdicts(assembly)
            mismatches += not same
            report = collision_module.check_assembly(assembly, TOLERANCE_MM)
            broad = median_ms(lambda a=assembly: broad_phase_verdicts(a), repeat)
            old = median_ms(lambda a=assembly: all_pairs_verdicts(a), max(3, repeat // 5))
            curve[kind, count] = (broad, old)
            m = report.measurements
            print(f"{kind:<16} {count:>5} {m['pairs']:>6} {m['pairs_tested']:>6} "
                  f"{m['colliding_pairs']:>9} {broad:>8.3f} {old:>9.3f} {old / broad:>7.1f}x  "
                  f"{'identical' if same else 'DIFFERENT'}")  # fmt: skip
    for kind in ("tower", "heap"):
        (b10, o10), (b200, o200) = curve[kind, 10], curve[kind, 200]
        slope = math.log(b200 / b10) / math.log(20)
        old_slope = math.log(o200 / o10) / math.log(20)
        print(f"{kind}: growth exponent 10 -> 200 parts: broad phase {slope:.2f}, all pairs "
              f"{old_slope:.2f}")  # fmt: skip
    tower = curve["tower", 200][0]
    status = "ok" if tower <= 5.0 else "MISSED"
    print(f"200-part tower (no holes): {tower:.3f} ms, target <= 5 ms: {status}")
    print("broad phase verdicts identical to all pairs" if not mismatches else
          f"{mismatches} craft(s) with different verdicts")  # fmt: skip
    return 1 if mismatches else 0


def suggestions() -> None:
    """200 unknown names against a 10,000-object scene (did-you-mean)."""
    import random
    import time

    from prompt2craft.model.scene import object_key
    from prompt2craft.suggest import close_matches

    rng = random.Random(0)
    names = [
        f"block_{rng.randint(10, 250)}x{rng.randint(10, 250)}x{rng.randint(10, 250)}_{i}"
        if i % 2
        else f"rod_d{rng.randint(5, 60)}_l{rng.randint(10, 250)}_{i}"
        for i in range(10_000)
    ]
    unknown = [name[:-1] + "q" for name in rng.sample(names, 150)] + [
        f"wheel_{i}" for i in range(50)
    ]
    start = time.perf_counter()
    for value in unknown:
        close_matches(value, names, key=object_key)
    elapsed = time.perf_counter() - start
    status = "ok" if elapsed < 1.0 else "MISSED"
    print(f"did-you-mean: 200 unknown names against 10,000 objects: {elapsed:.2f} s "
          f"(target < 1 s: {status})")  # fmt: skip


def main() -> int:
    """Measure and print; return 1 if the two ways disagree on any craft."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=30)
    parser.add_argument("--scaling-only", action="store_true")
    args = parser.parse_args()
    failed = scaling(args.repeat)
    suggestions()
    print()
    if args.scaling_only:
        return failed
    scene = p2c.default_scene()
    kernel = get_kernel("manifold")
    collision, contacts = CollisionCheck(), ContactsCheck()
    try:
        importlib.import_module("prompt2craft.stages.position.connectivity")
        connectivity = p2c.validators.build("connectivity")
    except (ImportError, LookupError):
        connectivity = None

    header = (
        f"{'craft':<34} {'parts':>5} {'holed':>5} {'pairs':>5} {'place':>7} {'collide':>8} "
        f"{'contacts':>8} {'connect':>8} {'manifold':>9} {'ratio':>6}  verdicts (coal = manifold)"
    )
    print(
        f"median ms over {args.repeat} runs, tolerance {TOLERANCE_MM} mm; pairs: past the broad "
        f"phase (both ways); collide: broad phase + coal, manifold: broad phase + "
        f"intersection volumes; ratio collide / manifold"
    )
    print(header)
    disagreements = 0
    rows = []
    for label, plan in crafts().items():
        placed = place(plan, scene).assembly
        assert placed is not None, label
        assembly: Assembly = placed
        context = ValidationContext(plan=plan, scene=scene, assembly=assembly, kernel=kernel)
        report = collision.check(context)  # warm up (imports, first manifold calls)
        ours = {tuple(f.details["parts"]) for f in report.failures}
        theirs = manifold_verdicts(assembly, kernel)
        place_ms = median_ms(lambda p=plan: place(p, scene), args.repeat)
        collide_ms = median_ms(lambda c=context: collision.check(c), args.repeat)
        contacts_ms = median_ms(lambda c=context: contacts.check(c), args.repeat)
        connect_ms = (
            median_ms(lambda c=context: connectivity.check(c), args.repeat)
            if connectivity is not None
            else float("nan")
        )
        manifold_ms = median_ms(lambda a=assembly: manifold_verdicts(a, kernel), args.repeat)
        pairs = len(collision_module.candidate_pairs(list(assembly.parts), TOLERANCE_MM))
        holed = sum(1 for part in assembly.parts if _holed(part))
        agree = ours == theirs
        disagreements += not agree
        verdict = (
            f"{len(ours)} colliding, agree" if agree else f"DISAGREE coal {ours} manifold {theirs}"
        )
        print(
            f"{label:<34} {len(assembly):>5} {holed:>5} {pairs:>5} {place_ms:>7.3f} "
            f"{collide_ms:>8.3f} {contacts_ms:>8.3f} {connect_ms:>8.3f} {manifold_ms:>9.2f} "
            f"{collide_ms / manifold_ms:>6.3f}  {verdict}"
        )
        rows.append((label, len(assembly), holed > 0, collide_ms, contacts_ms))

    print()
    for with_holes in (False, True):
        group = [row for row in rows if row[2] is with_holes and "broken" not in row[0]]
        kind = "with holes" if with_holes else "without holes"
        collide = statistics.median(row[3] for row in group)
        both = statistics.median(row[3] + row[4] for row in group)
        largest = max(group, key=lambda row: row[1])
        status = "ok" if largest[3] < TARGET_MS[with_holes] else "MISSED"
        print(
            f"crafts {kind:<13}: median collision {collide:.3f} ms, collision+contacts "
            f"{both:.3f} ms; largest ({largest[0]}, {largest[1]} parts) collision "
            f"{largest[3]:.3f} ms, target < {TARGET_MS[with_holes]:g} ms: {status}"
        )
    if connectivity is None:
        print("connectivity: prompt2craft.stages.position.connectivity not available, skipped")
    if disagreements:
        print(f"{disagreements} craft(s) where coal and manifold disagree")
        return 1
    print("coal and manifold verdicts agree on every craft")
    return failed


def _holed(part: PosedPart) -> bool:
    return bool(part.holes)


if __name__ == "__main__":
    raise SystemExit(run_recorded(main))
