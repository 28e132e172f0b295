"""Benchmark the geometry stage per craft: placement, collision.v1, contacts.v1, connectivity.

Second way, measured in the same run: the collision verdict of every pair of parts from the
manifold kernel's ``intersection_volume`` alone (no bounding-box filter, no coal), colliding when
the shared volume exceeds a layer ``tolerance_mm`` thick over the cross-section of the pair's
bounding-box overlap. Both ways must give the same colliding pairs on every craft: the shipped
templates, a synthetic 10-part craft without holes, and broken variants (disagreements are
printed and make the exit status 1). Prints median milliseconds (fresh geometry on every run,
meshes of holed parts included) and the ratio coal / manifold.

Targets (2 cores): a 10-part craft's collision check under 5 ms without holes, under 20 ms with.

Run: python benchmarks/geometry.py [--repeat N]
"""

from __future__ import annotations

import argparse
import importlib
import json
import statistics
import sys
from collections.abc import Callable
from typing import Any

from timing import median_ms

import prompt2craft as p2c
from prompt2craft.assembly import Assembly, PosedPart
from prompt2craft.geometry import get_kernel
from prompt2craft.placement import place
from prompt2craft.plan.models import CraftPlan
from prompt2craft.position.collision import CollisionCheck
from prompt2craft.position.contacts import ContactsCheck
from prompt2craft.position.shapes import aabb_overlap
from prompt2craft.validation import ValidationContext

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
    """Colliding pairs from intersection volumes alone (every pair, mm³ against a tol layer)."""
    colliding = set()
    parts = list(assembly.parts)
    for i, first in enumerate(parts):
        for second in parts[i + 1 :]:
            volume = kernel.intersection_volume(first, second)
            overlap = sorted(max(v, 0.0) for v in aabb_overlap(first, second))
            layer = TOLERANCE_MM * overlap[1] * overlap[2]  # tol x the overlap's largest face
            if volume > max(layer, TOLERANCE_MM**3):
                colliding.add((first.name, second.name))
    return colliding


def main() -> int:
    """Measure and print; return 1 if the two ways disagree on any craft."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=30)
    args = parser.parse_args()
    scene = p2c.default_scene()
    kernel = get_kernel("manifold")
    collision, contacts = CollisionCheck(), ContactsCheck()
    try:
        importlib.import_module("prompt2craft.position.connectivity")
        connectivity = p2c.validators.build("connectivity")
    except (ImportError, LookupError):
        connectivity = None

    header = (
        f"{'craft':<34} {'parts':>5} {'holed':>5} {'place':>7} {'collide':>8} {'contacts':>8} "
        f"{'connect':>8} {'manifold':>9} {'ratio':>6}  verdicts (coal = manifold)"
    )
    print(f"median ms over {args.repeat} runs (manifold way: fewer), tolerance {TOLERANCE_MM} mm")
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
        manifold_ms = median_ms(
            lambda a=assembly: manifold_verdicts(a, kernel), max(3, args.repeat // 10)
        )
        holed = sum(1 for part in assembly.parts if _holed(part))
        agree = ours == theirs
        disagreements += not agree
        verdict = (
            f"{len(ours)} colliding, agree" if agree else f"DISAGREE coal {ours} manifold {theirs}"
        )
        print(
            f"{label:<34} {len(assembly):>5} {holed:>5} {place_ms:>7.3f} {collide_ms:>8.3f} "
            f"{contacts_ms:>8.3f} {connect_ms:>8.3f} {manifold_ms:>9.2f} "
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
        print("connectivity: prompt2craft.position.connectivity not available, skipped")
    if disagreements:
        print(f"{disagreements} craft(s) where coal and manifold disagree")
        return 1
    print("coal and manifold verdicts agree on every craft")
    return 0


def _holed(part: PosedPart) -> bool:
    return bool(part.holes)


if __name__ == "__main__":
    sys.exit(main())
