"""The ``hit.v1`` function test: driven down, the hit part drives a peg into its hole."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from prompt2craft.assembly import HoleCut, PosedPart, Vec3
from prompt2craft.physics.function_test import FunctionTest, Outcome
from prompt2craft.physics.simulation import Simulation
from prompt2craft.plan.models import Face
from prompt2craft.registry import function_tests


class HitTest(FunctionTest):
    """Peg and hole: the craft is driven down onto a peg held above a hole by its hit part.

    Setup (craft scale, mm): the strike point is the point of the hit part's bottom face (the
    first ``exec_function`` part) with the most room around it: no other part below it, away
    from the face's edges and from holes opening there. A peg of length ``peg_length_mm``
    (radius from that room, 2-10 mm) stands ``peg_exposed`` of its length out of a blind hole
    (radial clearance ``clearance_mm``) in a fixed pillar, held without gravity, its top
    ``gap_mm`` under the strike point; the craft is lifted so nothing else touches the ground or
    the pillar. The craft is welded to a mocap driver that moves straight down (−Z) at
    ``speed_m_s`` (simulation scale) until the hit part's bottom is ``stop_mm`` above the
    pillar's top, then holds.
    Success: the hit part is the first craft part to touch the peg, and the peg ends inside the
    hole at least ``min_insertion`` of its length deep.
    Failures: ``physics.hit.missed`` (nothing, or another part, struck the peg),
    ``physics.hit.peg_fell`` (the peg left the hole), ``physics.hit.not_driven`` (struck but not
    driven in deep enough).
    """

    name = "hit"
    description = (
        "The craft is driven straight down onto a peg that stands in a hole under the bottom face "
        "of the part with exec_function true; that part must be the first to strike the peg "
        "(its bottom face needs room with nothing below it, like a hammer head reaching past "
        "its handle) and drive the peg into the hole."
    )

    def __init__(
        self,
        *,
        peg_length_mm: float = 40.0,
        peg_exposed: float = 0.75,
        clearance_mm: float = 0.5,
        gap_mm: float = 5.0,
        stop_mm: float = 1.0,
        speed_m_s: float = 0.5,
        min_insertion: float = 0.9,
        settle_s: float = 0.3,
    ) -> None:
        self.peg_length_mm = peg_length_mm
        self.peg_exposed = peg_exposed
        self.clearance_mm = clearance_mm
        self.gap_mm = gap_mm
        self.stop_mm = stop_mm
        self.speed_m_s = speed_m_s
        self.min_insertion = min_insertion
        self.settle_s = settle_s

    # ------------------------------------------------------------------ setup

    def customize(self, spec: Any, parts: Any) -> None:
        import mujoco

        from prompt2craft.physics.decompose import convex_pieces

        assembly = parts.assembly
        hitters = [part for part in assembly if part.exec_function] or list(assembly)
        self.hit_part = hitters[0].name
        x, y, room = _strike_point(hitters[0], assembly.parts)
        self.radius_mm = min(10.0, max(2.0, 0.4 * room))
        self.strike_xy_mm = (x, y)
        exposed = self.peg_length_mm * self.peg_exposed
        travel = self.gap_mm + exposed - self.stop_mm
        wall = max(1.0, self.radius_mm / 2)
        pillar_top = hitters[0].min_mm[2] - self.gap_mm - exposed
        lift = max(self.peg_length_mm + wall - pillar_top, travel + 10.0 - assembly.min_mm[2], 0.0)
        self.pillar_top_mm = pillar_top + lift
        self.travel_m = parts.to_m(travel)
        for body in parts.group_bodies.values():
            body.pos = [body.pos[0], body.pos[1], body.pos[2] + parts.to_m(lift)]

        half = self.radius_mm + self.clearance_mm + wall
        hole = HoleCut(
            name="hole",
            axis=2,
            full=False,
            entry_face=Face.TOP,
            center_mm=(x, y, self.pillar_top_mm - self.peg_length_mm / 2),
            length_mm=self.peg_length_mm,
            diameter_mm=2 * (self.radius_mm + self.clearance_mm),
            inserted_part="peg",
        )
        pillar = PosedPart(
            name="pillar",
            object_name="pillar",
            shape="cuboid",
            center_mm=(x, y, self.pillar_top_mm / 2),
            extents_mm=(2 * half, 2 * half, self.pillar_top_mm),
            holes=(hole,),
        )
        for index, piece in enumerate(convex_pieces(pillar)):
            name = f"mesh:pillar:{index}"
            spec.add_mesh(
                name=name, uservert=(piece * parts.settings.metres_per_mm).ravel().tolist()
            )
            spec.worldbody.add_geom(
                name=f"pillar:{index}",
                type=mujoco.mjtGeom.mjGEOM_MESH,
                meshname=name,
                friction=list(parts.settings.friction_vector),
                rgba=[0.6, 0.6, 0.6, 1],
            )
        inserted = self.peg_length_mm - exposed
        peg = spec.worldbody.add_body(
            name="peg",
            pos=parts.to_m_point((x, y, self.pillar_top_mm - inserted + self.peg_length_mm / 2)),
            gravcomp=1.0,
        )
        peg.add_freejoint()
        peg.add_geom(
            name="peg",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[parts.to_m(self.radius_mm), parts.to_m(self.peg_length_mm / 2), 0],
            mass=1.0,
            friction=list(parts.settings.friction_vector),
            rgba=[0.9, 0.2, 0.2, 1],
        )
        body = parts.bodies[self.hit_part]
        self.driven_body = body.name
        driver = spec.worldbody.add_body(name="driver", mocap=True, pos=list(body.pos))
        driver.add_site(name="driver", size=[0.01, 0, 0])
        spec.add_equality(
            type=mujoco.mjtEq.mjEQ_WELD,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            name1="driver",
            name2=body.name,
            data=[0.0] * 10 + [1.0, 0.0],
        )

    def initialize(self, sim: Simulation, rng: np.random.Generator) -> None:
        model = sim.model
        self.peg_body = int(model.body("peg").id)
        self.peg_geom = int(model.geom("peg").id)
        self.driver = int(model.body_mocapid[model.body("driver").id])
        self.start = np.array(sim.data.mocap_pos[self.driver])
        self.duration_s = self.settle_s + self.travel_m / self.speed_m_s + 0.5
        self.first_hitter: str | None = None

    def before_step(self, sim: Simulation, rng: np.random.Generator) -> None:
        down = min(self.travel_m, max(0.0, sim.time_s - self.settle_s) * self.speed_m_s)
        sim.data.mocap_pos[self.driver] = self.start - np.array([0.0, 0.0, down])

    def after_step(self, sim: Simulation) -> None:
        if self.first_hitter is not None:
            return
        for first, second in sim.data.contact.geom[: sim.data.ncon]:
            other = second if first == self.peg_geom else first if second == self.peg_geom else None
            if other is not None:
                names = sim.craft.part_names_of_geom(int(other))
                if names:
                    self.first_hitter = names[0]
                    return

    # ------------------------------------------------------------------ verdict

    def evaluate(self, sim: Simulation) -> Outcome:
        peg = np.array(sim.data.xpos[self.peg_body])
        axis = np.array(sim.data.xmat[self.peg_body]).reshape(3, 3)[:, 2]
        half = sim.craft.to_m(self.peg_length_mm / 2)
        bottom = peg - axis * half * np.sign(axis[2] or 1.0)
        top_m = sim.craft.to_m(self.pillar_top_mm)
        depth_mm = sim.craft.to_mm(top_m - bottom[2])
        strike = np.array([sim.craft.to_m(v) for v in self.strike_xy_mm])
        offset_mm = sim.craft.to_mm(float(np.linalg.norm(peg[:2] - strike)))
        measurements: dict[str, Any] = {
            "hit_part": self.hit_part,
            "strike_point_mm": [round(v, 3) for v in self.strike_xy_mm],
            "peg_radius_mm": round(self.radius_mm, 3),
            "first_contact": self.first_hitter,
            "peg_depth_mm": round(float(depth_mm), 3),
            "peg_offset_mm": round(offset_mm, 3),
            "required_depth_mm": round(self.min_insertion * self.peg_length_mm, 3),
        }
        if self.first_hitter is None or self.first_hitter != self.hit_part:
            who = "nothing" if self.first_hitter is None else f"'{self.first_hitter}'"
            return Outcome(
                ok=False,
                code="physics.hit.missed",
                message=(
                    f"Driven down onto the peg, the hit part '{self.hit_part}' did not strike "
                    f"it: {who} touched the peg first. The hit part needs a free bottom face "
                    f"with nothing below it (e.g. a hammer head reaching past its handle)."
                ),
                measurements=measurements,
            )
        hole_radius = self.radius_mm + self.clearance_mm
        if depth_mm <= 0 or offset_mm > hole_radius + 1.0:
            return Outcome(
                ok=False,
                code="physics.hit.peg_fell",
                message=(
                    f"'{self.hit_part}' struck the peg but knocked it out of the hole (it ended "
                    f"{offset_mm:.1f} mm off the hole's axis). The hit part should come down "
                    f"flat and square on the peg."
                ),
                measurements=measurements,
            )
        if depth_mm < self.min_insertion * self.peg_length_mm:
            return Outcome(
                ok=False,
                code="physics.hit.not_driven",
                message=(
                    f"'{self.hit_part}' struck the peg but drove it only {depth_mm:.1f} mm into "
                    f"the hole (at least {self.min_insertion * self.peg_length_mm:.0f} mm "
                    f"needed): the hit part gave way. Attach it rigidly (FIXED) to the handle."
                ),
                measurements=measurements,
            )
        return Outcome(ok=True, measurements=measurements)


def _strike_point(part: PosedPart, parts: tuple[PosedPart, ...]) -> tuple[float, float, float]:
    """The point (x, y, mm) of ``part``'s bottom face with the most room, and that room (mm).

    Room = distance to the nearest obstacle (the footprint of another part below the face, or a
    hole opening on it), at most the distance to the face's edge. With no free point the face's
    centre is returned with room 0 (another part will strike first: a miss).
    """
    low, high = part.min_mm, part.max_mm
    bottom = low[2]
    obstacles = [
        (other.min_mm, other.max_mm)
        for other in parts
        if other.name != part.name and other.max_mm[2] <= bottom + 1e-6
    ]
    obstacles += [
        (hole_low, hole_high)
        for hole in part.holes
        if hole.axis == 2 and (hole.full or hole.entry_face is Face.BOTTOM)
        for hole_low, hole_high in [_box(hole)]
    ]
    best = ((low[0] + high[0]) / 2, (low[1] + high[1]) / 2, 0.0)
    steps = 20
    for i, j in itertools.product(range(1, steps), repeat=2):
        x = low[0] + (high[0] - low[0]) * i / steps
        y = low[1] + (high[1] - low[1]) * j / steps
        edge = min(x - low[0], high[0] - x, y - low[1], high[1] - y)
        room = min([edge, *(_distance(x, y, lo, hi) for lo, hi in obstacles)])
        if room > best[2] + 1e-9:
            best = (x, y, room)
    return best


def _box(hole: HoleCut) -> tuple[Vec3, Vec3]:
    (x, y, z), (ex, ey, ez) = hole.center_mm, hole.extents_mm
    return (x - ex / 2, y - ey / 2, z - ez / 2), (x + ex / 2, y + ey / 2, z + ez / 2)


def _distance(x: float, y: float, low: Any, high: Any) -> float:
    """Distance (mm) from (x, y) to a footprint rectangle; 0 inside it."""
    dx = max(low[0] - x, 0.0, x - high[0])
    dy = max(low[1] - y, 0.0, y - high[1])
    return math.hypot(dx, dy)


function_tests.register("hit.v1", HitTest)
