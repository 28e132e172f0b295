"""The ``hit.v1`` function test: driven down, the hit part drives a peg into its hole."""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from prompt2craft.model.assembly import Assembly, HoleCut, PosedPart, Vec3
from prompt2craft.model.plan import Face
from prompt2craft.model.rules import Rule
from prompt2craft.stages.physics.functions.base import (
    FunctionTest,
    Outcome,
    function_tests,
)
from prompt2craft.stages.physics.simulation import Simulation

if TYPE_CHECKING:
    import mujoco

    from prompt2craft.stages.physics.mujoco_model import SpecParts


class HitTest(FunctionTest):
    """Peg and hole: the craft, held at its grip, is moved down so its hit parts drive pegs that
    are held above holes.

    Setup (craft scale, mm): every ``exec_function`` part is a hit part (none: the first part).
    Under each, at the point of its bottom face with the most room (no other part below it, away
    from the face's edges and from holes opening there), a peg of length ``peg_length_mm``
    (radius from that room, 2-10 mm) is held directly above a blind hole (radial clearance
    ``clearance_mm``, as deep as the peg) in a fixed pillar: the peg's bottom ``peg_above_mm``
    above the hole's mouth (not guided by it), its top ``gap_mm`` under the strike point,
    suspended without gravity. The craft is
    lifted so nothing else reaches the ground or a pillar, and held at its grip: the part
    farthest from the hit parts along the connections (ties: the farthest in space, then the
    first in the plan), like a hand holding a handle. Only the grip's rigid body is welded to a
    mocap driver; every other body hangs on it through its connections, so a loose part falls
    off (``physics.separated``). After ``settle_s`` the driver moves straight down (-Z) at
    ``speed_m_s`` (simulation scale) until the hit parts' bottoms are ``stop_mm`` above their
    pillars, then holds.
    Success: for every hit part, it is the first craft part to touch its peg, and the peg ends
    inside the hole at least ``min_insertion`` of its length deep.
    Failures (the first hit part that fails decides): ``physics.hit.missed`` (nothing, or
    another part, touched the peg first), ``physics.hit.peg_fell`` (the peg was knocked off the
    hole: its bottom more than 1 mm outside the hole's radius, or tilted over
    ``max_tilt_deg``), ``physics.hit.not_driven`` (struck but not driven in deep enough).
    """

    name = "hit"
    description = (
        "The craft, held at the part farthest from the parts with exec_function true (its "
        "handle), is moved straight down onto a peg held directly above a hole under the bottom "
        "face of each part with exec_function true; that part must be the first to touch its "
        "peg (its bottom face needs room with nothing below it, like a hammer head reaching past "
        "its handle) and drive the peg into the hole. Loose parts fall off."
    )

    def __init__(
        self,
        *,
        peg_length_mm: float = 40.0,
        clearance_mm: float = 0.5,
        gap_mm: float = 5.0,
        stop_mm: float = 1.0,
        speed_m_s: float = 0.5,
        min_insertion: float = 0.9,
        max_tilt_deg: float = 30.0,
        peg_above_mm: float = 10.0,
        settle_s: float = 0.3,
    ) -> None:
        self.peg_above_mm = peg_above_mm
        self.peg_length_mm = peg_length_mm
        self.clearance_mm = clearance_mm
        self.gap_mm = gap_mm
        self.stop_mm = stop_mm
        self.speed_m_s = speed_m_s
        self.min_insertion = min_insertion
        self.max_tilt_deg = max_tilt_deg
        self.settle_s = settle_s

    # ------------------------------------------------------------------ setup

    def rules(self, *, scale: float = 10.0) -> tuple[Rule, ...]:
        """The hit parts, the grip, the peg and the verdicts, with this test's options."""
        return (
            Rule(
                (),
                "Hit test: every part with exec_function true is a hit part (none: the first "
                "part). The craft is held at its grip: the part farthest from the hit parts "
                "along the connections (most connections in between; ties: the part whose "
                "centre is farthest from them, then the first in the plan), like a hand on a "
                "handle; every other part hangs on it through the connections. Under each hit "
                "part, at the point of its bottom face with the most room (nothing else below "
                "it, away from the face's edges and from holes opening there), a peg "
                f"{self.peg_length_mm:g} mm long (radius 40 % of that room, 2 to 10 mm) is held "
                f"without gravity {self.peg_above_mm:g} mm above a hole ({self.clearance_mm:g} "
                "mm radial clearance) in a fixed pillar, its top "
                f"{self.gap_mm:g} mm under the hit part. After {self.settle_s:g} s the grip is "
                f"moved straight down at {self.speed_m_s:g} m/s in simulation "
                f"({self.speed_m_s * 1000 / scale:g} mm of the craft per second) until the hit "
                f"parts' bottoms are {self.stop_mm:g} mm above their "
                "pillars. So a hit part's bottom face needs room with nothing below it, like a "
                "hammer head reaching past its handle.",
            ),
            Rule(
                ("physics.hit.missed",),
                "Hit: each hit part must be the first part to touch its peg (physics.hit.missed).",
            ),
            Rule(
                ("physics.hit.peg_fell", "physics.hit.not_driven"),
                "Hit: each peg must end in its hole, at least "
                f"{self.min_insertion:.0%} of its length deep (physics.hit.not_driven), not "
                "knocked off (its bottom more than 1 mm outside the hole, or tilted more than "
                f"{self.max_tilt_deg:g} degrees: physics.hit.peg_fell).",
            ),
        )

    def customize(self, spec: mujoco.MjSpec, parts: SpecParts) -> None:
        import mujoco

        from prompt2craft.stages.physics.decompose import convex_pieces

        assembly = parts.assembly
        hitters = [part for part in assembly if part.exec_function] or [assembly.parts[0]]
        self.hit_parts = [part.name for part in hitters]
        self.grip_part = grip_part(assembly, self.hit_parts)
        length = self.peg_length_mm
        travel = self.gap_mm + self.peg_above_mm + length - self.stop_mm
        self.pegs: dict[str, dict[str, Any]] = {}
        lift = max(0.0, travel + 10.0 - assembly.min_mm[2])
        for part in hitters:
            x, y, room = _strike_point(part, assembly.parts)
            radius = min(10.0, max(2.0, 0.4 * room))
            wall = max(1.0, radius / 2)
            top = part.min_mm[2] - self.gap_mm - length - self.peg_above_mm  # the pillar's top
            lift = max(lift, length + wall - top)
            self.pegs[part.name] = {"xy": (x, y), "radius": radius, "wall": wall, "top": top}
        self.travel_m = parts.to_m(travel)
        for body in parts.group_bodies.values():
            body.pos = [body.pos[0], body.pos[1], body.pos[2] + parts.to_m(lift)]

        friction = list(parts.settings.friction_vector)
        for index, (name, peg) in enumerate(self.pegs.items()):
            (x, y), radius, wall = peg["xy"], peg["radius"], peg["wall"]
            peg["top"] += lift
            top = peg["top"]
            half = radius + self.clearance_mm + wall
            hole = HoleCut(
                name="hole",
                axis=2,
                full=False,
                entry_face=Face.TOP,
                center_mm=(x, y, top - length / 2),
                length_mm=length,
                diameter_mm=2 * (radius + self.clearance_mm),
                inserted_part="peg",
            )
            pillar = PosedPart(
                name=f"pillar:{index}",
                object_name="pillar",
                shape="cuboid",
                center_mm=(x, y, top / 2),
                extents_mm=(2 * half, 2 * half, top),
                holes=(hole,),
            )
            for k, piece in enumerate(convex_pieces(pillar)):
                mesh = f"mesh:pillar:{index}:{k}"
                spec.add_mesh(
                    name=mesh, uservert=(piece * parts.settings.metres_per_mm).ravel().tolist()
                )
                spec.worldbody.add_geom(
                    name=f"pillar:{index}:{k}",
                    type=mujoco.mjtGeom.mjGEOM_MESH,
                    meshname=mesh,
                    friction=friction,
                    rgba=[0.6, 0.6, 0.6, 1],
                )
            body = spec.worldbody.add_body(
                name=f"peg:{name}",
                pos=parts.to_m_point((x, y, top + self.peg_above_mm + length / 2)),
                gravcomp=1.0,  # suspended without gravity
            )
            body.add_freejoint()
            body.add_geom(
                name=f"peg:{name}",
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[parts.to_m(radius), parts.to_m(length / 2), 0],
                mass=1.0,
                friction=friction,
                rgba=[0.9, 0.2, 0.2, 1],
            )
        grip = parts.bodies[self.grip_part]
        driver = spec.worldbody.add_body(name="driver", mocap=True, pos=list(grip.pos))
        driver.add_site(name="driver", size=[0.01, 0, 0])
        spec.add_equality(
            type=mujoco.mjtEq.mjEQ_WELD,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            name1="driver",
            name2=grip.name,
            data=[0.0] * 10 + [1.0, 0.0],
        )

    def initialize(self, sim: Simulation, rng: np.random.Generator) -> None:
        model = sim.model
        self.peg_bodies = {name: int(model.body(f"peg:{name}").id) for name in self.pegs}
        self.peg_geoms = {int(model.geom(f"peg:{name}").id): name for name in self.pegs}
        self.peg_geom_ids = np.array(sorted(self.peg_geoms))
        self.driver = int(model.body_mocapid[model.body("driver").id])
        self.start = np.array(sim.data.mocap_pos[self.driver])
        self.duration_s = self.settle_s + self.travel_m / self.speed_m_s + 0.5
        self.first_contact: dict[str, str | None] = dict.fromkeys(self.pegs)
        self.waiting = len(self.pegs)

    def before_step(self, sim: Simulation, rng: np.random.Generator) -> None:
        down = min(self.travel_m, max(0.0, sim.time_s - self.settle_s) * self.speed_m_s)
        sim.data.mocap_pos[self.driver] = self.start - np.array([0.0, 0.0, down])

    def after_step(self, sim: Simulation) -> None:
        if not self.waiting or not sim.data.ncon:
            return
        geoms = sim.data.contact.geom[: sim.data.ncon]
        hits = np.isin(geoms, self.peg_geom_ids)
        for row in np.flatnonzero(hits.any(axis=1)):
            first, second = (int(g) for g in geoms[row])
            peg_geom, other = (first, second) if hits[row, 0] else (second, first)
            peg = self.peg_geoms[peg_geom]
            names = sim.craft.part_names_of_geom(other)
            if names and self.first_contact[peg] is None:
                self.first_contact[peg] = names[0]
                self.waiting -= 1

    # ------------------------------------------------------------------ verdict

    def _measure(self, sim: Simulation, name: str) -> dict[str, Any]:
        peg = self.pegs[name]
        body = self.peg_bodies[name]
        centre = np.array(sim.data.xpos[body])
        axis = np.array(sim.data.xmat[body]).reshape(3, 3)[:, 2]
        half = sim.craft.to_m(self.peg_length_mm / 2)
        bottom = centre - axis * half * np.sign(axis[2] or 1.0)
        depth_mm = sim.craft.to_mm(sim.craft.to_m(peg["top"]) - float(bottom[2]))
        strike = np.array([sim.craft.to_m(v) for v in peg["xy"]])
        offset_mm = sim.craft.to_mm(float(np.linalg.norm(bottom[:2] - strike)))
        tilt = math.degrees(math.acos(min(1.0, abs(float(axis[2])))))
        return {
            "strike_point_mm": [round(v, 3) for v in peg["xy"]],
            "peg_radius_mm": round(peg["radius"], 3),
            "first_contact": self.first_contact[name],
            "peg_depth_mm": round(float(depth_mm), 3),
            "peg_offset_mm": round(offset_mm, 3),
            "peg_tilt_deg": round(tilt, 3),
        }

    def evaluate(self, sim: Simulation) -> Outcome:
        required = self.min_insertion * self.peg_length_mm
        pegs = {name: self._measure(sim, name) for name in self.pegs}
        verdicts = {name: self._verdict(name, pegs[name], required) for name in self.pegs}
        failing = [name for name, verdict in verdicts.items() if verdict is not None]
        decided = failing[0] if failing else self.hit_parts[0]
        measurements: dict[str, Any] = {
            "hit_part": decided,
            "hit_parts": list(self.hit_parts),
            "grip_part": self.grip_part,
            **pegs[decided],
            "required_depth_mm": round(required, 3),
            "pegs": pegs,
        }
        if not failing:
            return Outcome(ok=True, measurements=measurements)
        code, message = verdicts[decided]  # type: ignore[misc]
        return Outcome(ok=False, code=code, message=message, measurements=measurements)

    def _verdict(self, name: str, peg: dict[str, Any], required: float) -> tuple[str, str] | None:
        first = peg["first_contact"]
        if first != name:
            who = "nothing" if first is None else f"'{first}'"
            return (
                "physics.hit.missed",
                f"Held at '{self.grip_part}' and moved down onto the peg, the hit part '{name}' "
                f"did not strike it: {who} touched the peg first. Give '{name}' a free bottom "
                f"face with nothing below it, lower than every other part (e.g. a hammer head "
                f"reaching past its handle).",
            )
        hole_radius = peg["peg_radius_mm"] + self.clearance_mm
        if peg["peg_offset_mm"] > hole_radius + 1.0 or peg["peg_tilt_deg"] > self.max_tilt_deg:
            return (
                "physics.hit.peg_fell",
                f"'{name}' struck the peg but knocked it off the hole (its end "
                f"{peg['peg_offset_mm']:.1f} mm off the hole's axis, tilted "
                f"{peg['peg_tilt_deg']:.0f} degrees; at most {hole_radius + 1.0:.1f} mm off "
                f"and {self.max_tilt_deg:g} degrees passes). Give '{name}' a flat bottom face "
                f"that comes down level and square on the peg (not a curved side or an "
                f"edge).",
            )
        if peg["peg_depth_mm"] < required:
            return (
                "physics.hit.not_driven",
                f"'{name}' struck the peg but drove it only {peg['peg_depth_mm']:.1f} mm into "
                f"the hole (at least {required:.0f} mm needed): the hit part gave way or the "
                f"peg jammed. Attach the hit part rigidly (FIXED) and give it a flat bottom "
                f"face.",
            )
        return None


def grip_part(assembly: Assembly, hit_parts: list[str]) -> str:
    """Where the craft is held in the hit test: the part farthest from the hit parts along the
    connections (hops), then the farthest from them in space (centre to centre), then the first
    in the plan; with one part, the hit part itself."""
    hops = assembly.hops(*hit_parts)
    centres = {part.name: np.array(part.center_mm) for part in assembly}

    def key(name: str) -> tuple[float, float, int]:
        space = min(float(np.linalg.norm(centres[name] - centres[hit])) for hit in hit_parts)
        return (hops.get(name, -1), space, -assembly.names.index(name))

    return max(assembly.names, key=key)


def _strike_point(part: PosedPart, parts: tuple[PosedPart, ...]) -> tuple[float, float, float]:
    """The point (x, y, mm) of ``part``'s bottom face with the most room, and that room (mm).

    Room = distance to the nearest obstacle (the footprint of another part below the face, or a
    hole opening on it), at most the distance to the face's edge. The face is the part's real
    lowest surface: a cuboid's bottom rectangle; a vertical cylinder's bottom disc (edge
    distance = radius - distance from the axis); a horizontal cylinder's lowest line (the line
    under its axis: only points on it are candidates, the edge distance is the distance to the
    line's ends along the axis and the cylinder's radius across it, so the peg's top, 40 % of the
    room in radius, lies well inside the cylinder's silhouette and is touched through its
    centre). Candidates are a 20 x 20 grid over the footprint (19 points along a line). With no
    free point the face's centre is returned with room 0 (another part will strike first: a
    miss); a horizontal cylinder whose lowest line has no free point falls back to the grid over
    its footprint, i.e. a point on its curved side (the only part of it that can reach the peg
    first; the peg is struck off-centre and tilts: ``physics.hit.peg_fell``).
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
    steps = 20
    if part.shape == "cylinder" and part.axis in (0, 1):
        best = _best_on_lowest_line(part, obstacles, steps)
        if best[2] > 0.0:
            return best
    disc = part.shape == "cylinder" and part.axis == 2
    cx, cy = (low[0] + high[0]) / 2, (low[1] + high[1]) / 2
    radius = (high[0] - low[0]) / 2
    best = (cx, cy, 0.0)
    for i, j in itertools.product(range(1, steps), repeat=2):
        x = low[0] + (high[0] - low[0]) * i / steps
        y = low[1] + (high[1] - low[1]) * j / steps
        if disc:
            edge = radius - math.hypot(x - cx, y - cy)
        else:
            edge = min(x - low[0], high[0] - x, y - low[1], high[1] - y)
        room = min([edge, *(_distance(x, y, lo, hi) for lo, hi in obstacles)])
        if room > best[2] + 1e-9:
            best = (x, y, room)
    return best


def _best_on_lowest_line(
    part: PosedPart, obstacles: list[tuple[Vec3, Vec3]], steps: int
) -> tuple[float, float, float]:
    """The point of a horizontal cylinder's lowest line (under its axis) with the most room:
    along the line, the distance to its ends and to obstacles; across it, at most the radius."""
    low, high = part.min_mm, part.max_mm
    along = part.axis
    assert along in (0, 1)
    across = 1 - along
    middle = (low[across] + high[across]) / 2
    radius = (high[across] - low[across]) / 2
    best = ((low[0] + high[0]) / 2, (low[1] + high[1]) / 2, 0.0)
    for i in range(1, steps):
        t = low[along] + (high[along] - low[along]) * i / steps
        x, y = (t, middle) if along == 0 else (middle, t)
        edge = min(t - low[along], high[along] - t, radius)
        room = min([edge, *(_distance(x, y, lo, hi) for lo, hi in obstacles)])
        if room > best[2] + 1e-9:
            best = (x, y, room)
    return best


def _box(hole: HoleCut) -> tuple[Vec3, Vec3]:
    (x, y, z), (ex, ey, ez) = hole.center_mm, hole.extents_mm
    return (x - ex / 2, y - ey / 2, z - ez / 2), (x + ex / 2, y + ey / 2, z + ez / 2)


def _distance(x: float, y: float, low: Vec3, high: Vec3) -> float:
    """Distance (mm) from (x, y) to a footprint rectangle; 0 inside it."""
    dx = max(low[0] - x, 0.0, x - high[0])
    dy = max(low[1] - y, 0.0, y - high[1])
    return math.hypot(dx, dy)


function_tests.register("hit.v1", HitTest)
