"""The ``support.v3`` function test: the craft's top surfaces, found from its geometry, are raised,
stand on supports, and carry ``support.v2``'s walking edge load.

``support.v1`` and ``support.v2`` load whatever parts the plan flags (``exec_function``), so a
board lying on the floor, an upside-down table or a flagged foot under an unloaded top pass. Here
the loaded surfaces come from the posed assembly (t = 0, craft mm):

- a part's top face is a **surface** when it is flat (a cuboid, or a cylinder standing on its
  axis) and both its horizontal extents are at least ``min_surface_mm``: a leg's end, a
  backrest's top edge or a rod are not surfaces;
- the **top surfaces** are the surfaces whose uncovered area (nothing over it in plan view) is
  at least ``min_area_fraction`` of the largest uncovered one, at any height (a knob glued
  above a board on the floor does not hide the board; a shelf under the top shelf is covered);
- each top surface must be **raised**: the clearance under it (its part's bottom above the
  ground) at least ``min_raise_mm`` and at least ``min_raise_fraction`` of the craft's height
  (``physics.support.not_raised``);
- and **supported**: a part under it, or beside it reaching lower, touches it (bounding boxes
  within ``touch_mm``) and leads, through touching parts, down to one on the ground
  (``physics.support.unsupported``).

The loaded parts are the top surfaces and the flagged parts (a bookshelf's bottom shelf may lie
on the floor; it is loaded, not required to be raised), loaded as ``support.v2`` loads its flagged
parts: the centre, then the edge midpoints and corners, with an outward push.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from prompt2craft.model.assembly import Assembly, PosedPart
from prompt2craft.model.rules import Rule
from prompt2craft.stages.physics.functions.base import Outcome, function_tests
from prompt2craft.stages.physics.functions.support_v2 import SupportEdgeTest
from prompt2craft.stages.physics.simulation import Simulation


def surface_width_mm(part: PosedPart) -> float:
    """The smaller horizontal extent of the part's flat top face (0: no flat top, a lying rod)."""
    if part.shape == "cylinder" and part.axis != 2:
        return 0.0
    return float(min(part.extents_mm[0], part.extents_mm[1]))


def box_gap_mm(first: PosedPart, second: PosedPart) -> float:
    """The distance between two parts' bounding boxes (0 when they touch or overlap)."""
    gaps = [
        max(0.0, first.min_mm[i] - second.max_mm[i], second.min_mm[i] - first.max_mm[i])
        for i in range(3)
    ]
    return math.sqrt(sum(gap * gap for gap in gaps))


def exposed_area_mm2(assembly: Assembly, part: PosedPart, *, touch_mm: float = 1.0) -> float:
    """The area (mm²) of ``part``'s top face that no other part lies over, in plan view: a
    16 x 16 grid of points on the face, a point covered by any part whose bottom is at or above
    the face's top (within ``touch_mm``) and that spans it."""
    top = part.max_mm[2]
    steps = (np.arange(16) + 0.5) / 16
    xs = part.min_mm[0] + steps * (part.max_mm[0] - part.min_mm[0])
    ys = part.min_mm[1] + steps * (part.max_mm[1] - part.min_mm[1])
    x, y = np.meshgrid(xs, ys)
    covered = np.zeros(x.shape, dtype=bool)
    for other in assembly:
        if other.name != part.name and other.min_mm[2] >= top - touch_mm:
            covered |= (
                (x > other.min_mm[0])
                & (x < other.max_mm[0])
                & (y > other.min_mm[1])
                & (y < other.max_mm[1])
            )
    area = float((part.max_mm[0] - part.min_mm[0]) * (part.max_mm[1] - part.min_mm[1]))
    return area * float(np.count_nonzero(~covered)) / covered.size


def top_surfaces(
    assembly: Assembly, *, min_surface_mm: float, min_area_fraction: float
) -> list[str]:
    """The parts whose flat top face is a top surface (plan order): a surface (flat, at least
    ``min_surface_mm`` wide) with nothing over at least ``min_area_fraction`` of the largest
    uncovered top area, at whatever height: a board on the floor stays a top surface under a
    knob glued higher up; a shelf under the top shelf is covered and is not one."""
    exposed = {
        part.name: exposed_area_mm2(assembly, part)
        for part in assembly
        if surface_width_mm(part) >= min_surface_mm
    }
    largest = max(exposed.values(), default=0.0)
    if largest <= 0:
        return []
    return [name for name, area in exposed.items() if area >= min_area_fraction * largest]


def support_path(
    assembly: Assembly, surface: str, *, touch_mm: float, ground_mm: float
) -> list[str] | None:
    """A chain of touching parts from a support of ``surface`` down to a part on the ground
    (the support first), or None.

    A support touches the surface and reaches lower than its bottom (a leg under a top, a side
    panel beside a shelf); from it the chain may go through any touching part but the surface.
    """
    top = assembly.part(surface)
    bottom = top.min_mm[2]
    others = [part for part in assembly if part.name != surface]
    starts = [
        part
        for part in others
        if part.min_mm[2] < bottom - touch_mm and box_gap_mm(part, top) <= touch_mm
    ]
    seen = {part.name: [part.name] for part in starts}
    queue = list(starts)
    while queue:
        part = queue.pop(0)
        if part.min_mm[2] <= ground_mm:
            return seen[part.name]
        for other in others:
            if other.name not in seen and box_gap_mm(part, other) <= touch_mm:
                seen[other.name] = [*seen[part.name], other.name]
                queue.append(other)
    return None


class SupportRaisedTest(SupportEdgeTest):
    """The top surfaces (from the geometry) must be raised on supports and carry an edge load.

    Setup and success as ``support.v2`` (``SupportEdgeTest``), with the loaded parts found from
    the posed assembly: its top surfaces (see the module) and the ``exec_function`` parts.
    Before anything is simulated, each top surface must be raised (``min_raise_mm``,
    ``min_raise_fraction`` of the craft's height) and supported (a touching part reaching lower,
    leading to the ground); else ``physics.support.not_raised`` or
    ``physics.support.unsupported`` (no step is simulated). Then ``support.v2``'s walking load
    decides (``physics.support.tipped``, ``slid``, ``gave_way``).
    Without any surface (no flat top at least ``min_surface_mm`` wide):
    ``physics.support.no_surface``.
    """

    name = "support"

    def __init__(
        self,
        *,
        min_surface_mm: float = 30.0,
        min_area_fraction: float = 0.25,
        min_raise_mm: float = 50.0,
        min_raise_fraction: float = 0.25,
        touch_mm: float = 1.0,
        force_n: float = 500.0,
        lateral: float = 0.1,
        inset: float = 0.1,
        settle_s: float = 0.2,
        hold_s: float = 0.25,
        max_displacement_m: float = 0.01,
        max_tilt_deg: float = 0.2,
        jitter_mm: float = 2.0,
    ) -> None:
        super().__init__(
            force_n=force_n,
            lateral=lateral,
            inset=inset,
            settle_s=settle_s,
            hold_s=hold_s,
            max_displacement_m=max_displacement_m,
            max_tilt_deg=max_tilt_deg,
            jitter_mm=jitter_mm,
        )
        self.min_surface_mm = min_surface_mm
        self.min_area_fraction = min_area_fraction
        self.min_raise_mm = min_raise_mm
        self.min_raise_fraction = min_raise_fraction
        self.touch_mm = touch_mm

    def describe(self) -> str:
        """The prompt's sentence, with this test's bounds."""
        return (
            "The craft's top surfaces (its flat top faces with nothing over them, found from "
            f"the geometry, at least {self.min_surface_mm:g} mm wide, whatever is flagged) "
            f"must be raised at least "
            f"{self.min_raise_mm:g} mm above the ground (and {self.min_raise_fraction:.0%} of "
            "the craft's height) on supports that stand on the ground; then "
            + super().describe()[0].lower()
            + super()
            .describe()[1:]
            .replace(
                "the top surfaces of the parts with exec_function true",
                "that surface and the parts with exec_function true",
            )
        )

    def rules(self, *, scale: float = 10.0) -> tuple[Rule, ...]:
        """v2's load on the top surfaces found from the geometry, raised and supported."""
        return (
            Rule(
                ("physics.support.no_surface",),
                "Support, before simulating: the loaded surfaces are found from the geometry, "
                "whatever is flagged: a part's flat top face (a cuboid, or a cylinder standing "
                f"on its axis) at least {self.min_surface_mm:g} mm wide both ways is a surface; "
                "the top surfaces are those whose uncovered area (nothing over it seen from "
                f"above) is at least {self.min_area_fraction:.0%} of the largest uncovered one, "
                "at any height (physics.support.no_surface without any). The top surfaces and "
                "the parts with exec_function true are loaded.",
            ),
            Rule(
                ("physics.support.not_raised", "physics.support.unsupported"),
                "Support, before simulating: each top surface's part must have its bottom at "
                f"least {self.min_raise_mm:g} mm and {self.min_raise_fraction:.0%} of the "
                "craft's height above the ground (physics.support.not_raised), and a part under "
                f"it or beside it reaching lower must touch it (within {self.touch_mm:g} mm) and "
                "lead, through touching parts, to one on the ground "
                "(physics.support.unsupported).",
            ),
            *super().rules(scale=scale),
        )

    def geometry(self, assembly: Assembly, ground_mm: float) -> Outcome | None:
        """Find the top surfaces and check them; a failing ``Outcome``, or None when they pass
        (``self.surfaces``, ``self.geometry_measurements`` are set either way)."""
        self.surfaces = top_surfaces(
            assembly, min_surface_mm=self.min_surface_mm, min_area_fraction=self.min_area_fraction
        )
        height = assembly.size_mm[2]
        required = max(self.min_raise_mm, self.min_raise_fraction * height)
        clearances = {name: round(assembly.part(name).min_mm[2], 3) for name in self.surfaces}
        paths = {
            name: support_path(assembly, name, touch_mm=self.touch_mm, ground_mm=ground_mm)
            for name in self.surfaces
        }
        self.geometry_measurements: dict[str, Any] = {
            "surfaces": self.surfaces,
            "surface_top_mm": {n: round(assembly.part(n).max_mm[2], 3) for n in self.surfaces},
            "clearance_mm": clearances,
            "required_clearance_mm": round(required, 3),
            "craft_height_mm": round(height, 3),
            "supports": dict(paths),
        }
        measured = self.geometry_measurements
        if not self.surfaces:
            widest = max(assembly, key=surface_width_mm)
            return Outcome(
                ok=False,
                code="physics.support.no_surface",
                message=(
                    f"The craft has no flat top surface to load: its widest flat top face "
                    f"('{widest.name}') is {surface_width_mm(widest):g} mm wide, at least "
                    f"{self.min_surface_mm:g} mm is needed. Put a board or panel on top."
                ),
                measurements=measured,
            )
        for name in self.surfaces:
            if clearances[name] < required:
                return Outcome(
                    ok=False,
                    code="physics.support.not_raised",
                    message=(
                        f"The craft's top surface '{name}' (top at "
                        f"{assembly.part(name).max_mm[2]:g} mm) is only {clearances[name]:g} mm "
                        f"above the ground; it must be raised at least {required:g} mm "
                        f"(the larger of {self.min_raise_mm:g} mm and "
                        f"{self.min_raise_fraction:.0%} of the craft's {height:g} mm height) on "
                        "supports (legs, side panels) that stand on the ground, the right way up."
                    ),
                    measurements=measured,
                )
        for name in self.surfaces:
            if paths[name] is None:
                return Outcome(
                    ok=False,
                    code="physics.support.unsupported",
                    message=(
                        f"The craft's top surface '{name}' is raised {clearances[name]:g} mm, "
                        "but nothing holds it from below: no part that touches it reaches lower "
                        f"than its bottom ({clearances[name]:g} mm) and leads down to the ground. "
                        "Stand it on legs or panels under it or beside it down to the ground."
                    ),
                    measurements=measured,
                )
        return None

    def loaded_parts(self, sim: Simulation) -> list[str]:
        """The top surfaces found from the geometry and the ``exec_function`` parts, in plan
        order."""
        assembly = sim.craft.assembly
        if not hasattr(self, "surfaces"):  # called without run: find them now
            self.geometry(assembly, sim.limits.ground_mm)
        loaded = set(self.surfaces) | {part.name for part in assembly if part.exec_function}
        return [part.name for part in assembly if part.name in loaded]

    def run(self, sim: Simulation, rng: np.random.Generator) -> Outcome:
        """The geometry first; then ``support.v2``'s run on the loaded parts."""
        failure = self.geometry(sim.craft.assembly, sim.limits.ground_mm)
        if failure is not None:
            return failure
        return super().run(sim, rng)

    def evaluate(self, sim: Simulation) -> Outcome:
        outcome = super().evaluate(sim)
        return outcome.model_copy(
            update={"measurements": {**self.geometry_measurements, **outcome.measurements}}
        )


SupportRaisedTest.description = SupportRaisedTest().describe()  # with the default options

function_tests.register("support.v3", SupportRaisedTest)
