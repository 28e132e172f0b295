"""The ``hit.v2`` function test: gripped at its handle and swung, the hit part drives a peg in.

A stricter test than the paper's ``hit.v1`` (which drives the craft straight down, so any craft
whose function part has a free underside passes). Here the craft is held like a hammer: by the
end of its handle, and swung about that end onto a peg standing in a hole. The blow must be
made by the hit part, square enough not to glance off, and with enough momentum to drive the
peg fully in against a constant resistance.
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from prompt2craft.model.assembly import Assembly, HoleCut, PosedPart, Vec3
from prompt2craft.model.plan import Face
from prompt2craft.model.rules import Rule
from prompt2craft.stages.physics.functions.base import FunctionTest, Outcome, function_tests
from prompt2craft.stages.physics.simulation import Simulation

if TYPE_CHECKING:
    import mujoco

    from prompt2craft.stages.physics.mujoco_model import SpecParts

# The strike directions tried, in order of preference on a tie: +X, -X, +Y, -Y, +Z, -Z.
_DIRECTIONS = ((0, 1), (0, -1), (1, 1), (1, -1), (2, 1), (2, -1))
_FACES = {
    (0, 1): Face.FRONT,
    (0, -1): Face.BACK,
    (1, 1): Face.LEFT,
    (1, -1): Face.RIGHT,
    (2, 1): Face.TOP,
    (2, -1): Face.BOTTOM,
}
_LABELS = {(0, 1): "+X", (0, -1): "-X", (1, 1): "+Y", (1, -1): "-Y", (2, 1): "+Z", (2, -1): "-Z"}


class HitSwingTest(FunctionTest):
    """Hammer swing: gripped at the end of its handle, the craft is swung onto a peg in a hole.

    Setup (craft scale, mm, unless stated): the hit part is the first ``exec_function`` part;
    the handle is the part farthest from it along the connections (graph distance; ties: the
    part whose centre is farthest from the hit part's, then the first name in alphabetical
    order). The lever axis is the handle's long axis (a cylinder's
    axis, else its longest extent), pointing towards the hit part; the pivot is the centre of
    the handle's end face away from the hit part (the grip end, where a hand holds a hammer).
    The strike face is the face of the hit part that reaches farthest from the lever axis, at
    right angles to it (a hammer head's end, which overhangs its handle), and the strike point
    the point of that face with the most room (away from its edges, from holes opening there
    and from other parts reaching as far). The craft is turned so that, at the moment of the
    blow, the lever is horizontal and the strike face faces straight down onto the top of a peg
    (length ``peg_length_mm``, radius 40 % of the room, 2-10 mm) standing ``peg_exposed`` of its
    length out of a blind hole (radial clearance ``clearance_mm``) in a fixed pillar. The peg
    slides only along its axis, against a dry-friction resistance of ``resistance_n`` newtons
    (a nail in wood), until it bottoms out. The craft starts ``swing_angle_deg`` before the
    blow, turning about a horizontal hinge at the pivot (a hand, welded to the handle's body) at
    ``swing_speed_rad_s``; from then on nothing drives it: the blow has the swing's momentum
    only (gravity is compensated, as the hand carries the weight). It runs ``follow_s`` seconds
    past the moment of the blow.
    Success: the hit part is the first craft part to touch the peg; at that moment it moves at
    most ``max_glance_deg`` off the peg's axis (a square blow: a hit part reaching far from the
    lever relative to its distance along it slides across the peg); and the peg ends at least
    ``min_insertion`` of its length inside the hole.
    Failures: ``physics.hit.no_handle`` (the hit part is connected to nothing: no handle to
    hold), ``physics.hit.swing_missed`` (another part, or nothing, struck the peg first),
    ``physics.hit.glancing_blow`` (the hit part struck the peg at an angle),
    ``physics.hit.weak_blow`` (struck squarely but did not drive the peg in far enough).
    """

    name = "hit"
    description = (
        "The craft is gripped at the far end of its handle (the part farthest from the part "
        "with exec_function true) and swung about that end like a hammer onto a peg; the part "
        "with exec_function true must strike the peg first, squarely with its end face (a head "
        "at the end of a long handle, reaching past it to the side), and drive the peg fully "
        "into its hole."
    )

    def __init__(
        self,
        *,
        swing_speed_rad_s: float = 3.0,
        swing_angle_deg: float = 20.0,
        follow_s: float = 0.4,
        peg_length_mm: float = 40.0,
        peg_exposed: float = 0.75,
        clearance_mm: float = 0.5,
        resistance_n: float = 400.0,
        min_insertion: float = 0.9,
        max_glance_deg: float = 25.0,
    ) -> None:
        self.swing_speed_rad_s = swing_speed_rad_s
        self.swing_angle_deg = swing_angle_deg
        self.follow_s = follow_s
        self.peg_length_mm = peg_length_mm
        self.peg_exposed = peg_exposed
        self.clearance_mm = clearance_mm
        self.resistance_n = resistance_n
        self.min_insertion = min_insertion
        self.max_glance_deg = max_glance_deg

    # ------------------------------------------------------------------ setup

    def handle_rule(self) -> str:
        """Which part is the handle, as the prompt states it (``_handle_of``)."""
        return (
            "the handle is the part farthest from the hit part along the connections (most "
            "connections in between; ties: the part whose centre is farthest from the hit "
            "part's, then the first name in alphabetical order)"
        )

    def resistance_rule(self) -> str:
        """What the peg resists with, as the prompt states it."""
        return f"a resistance of {self.resistance_n:g} N (a nail in wood)"

    def rules(self, *, scale: float = 10.0) -> tuple[Rule, ...]:
        """The handle, the swing, the peg and the verdicts, with this test's options."""
        return (
            Rule(
                (),
                "Hit test: the hit part is the first part with exec_function true; "
                f"{self.handle_rule()}. The pivot is the centre of the handle's end face away "
                "from the hit part (where a hand holds a hammer); the strike face is the face "
                "of the hit part reaching farthest from the handle's long axis, at right angles "
                "to it, struck at its point with the most room. The craft turns about a "
                f"horizontal hinge at the pivot, starting {self.swing_angle_deg:g} degrees "
                f"before the blow at {self.swing_speed_rad_s:g} rad/s, then nothing drives it "
                "(gravity compensated); the strike face comes down onto a peg "
                f"{self.peg_length_mm:g} mm long standing {self.peg_exposed:.0%} of its length "
                f"out of a hole ({self.clearance_mm:g} mm radial clearance) against "
                f"{self.resistance_rule()}; the test ends {self.follow_s:g} s after the blow.",
            ),
            Rule(
                ("physics.hit.no_handle",),
                "Hit: the hit part must be connected to a handle (physics.hit.no_handle).",
            ),
            Rule(
                ("physics.hit.swing_missed",),
                "Hit: the hit part must be the first part to touch the peg "
                "(physics.hit.swing_missed).",
            ),
            Rule(
                ("physics.hit.glancing_blow",),
                "Hit: at the blow the hit part must move at most "
                f"{self.max_glance_deg:g} degrees off the peg's axis, a square blow "
                "(physics.hit.glancing_blow): a head that reaches far from the handle's axis "
                "compared with its distance along it glances off.",
            ),
            Rule(
                ("physics.hit.weak_blow",),
                "Hit: the peg must end at least "
                f"{self.min_insertion:.0%} of its length inside the hole "
                "(physics.hit.weak_blow).",
            ),
        )

    def handle_of(self, assembly: Assembly, hit: str) -> str | None:
        """The part gripped as the handle: the part farthest from ``hit`` along the connections
        (None: ``hit`` is alone). A stricter version overrides this rule."""
        return _handle_of(assembly, hit)

    def customize(self, spec: mujoco.MjSpec, parts: SpecParts) -> None:
        import mujoco

        from prompt2craft.stages.physics.decompose import convex_pieces

        assembly = parts.assembly
        hitters = [part for part in assembly if part.exec_function] or list(assembly)
        hit = hitters[0]
        self.hit_part = hit.name
        self.handle = self.handle_of(assembly, hit.name)
        if self.handle is None:
            return
        handle = assembly.part(self.handle)
        axis = handle.axis if handle.axis is not None else int(np.argmax(handle.extents_mm))
        towards = float(np.asarray(hit.center_mm)[axis] - np.asarray(handle.center_mm)[axis])
        u = np.eye(3)[axis] * (1.0 if towards >= 0 else -1.0)
        pivot = np.asarray(handle.center_mm, dtype=float) - u * handle.extents_mm[axis] / 2
        self.pivot_mm = pivot

        # the strike face: the hit part's face reaching farthest from the lever, square to it
        low, high = np.asarray(hit.min_mm, dtype=float), np.asarray(hit.max_mm, dtype=float)
        best: tuple[float, tuple[int, int]] | None = None
        for k, sign in _DIRECTIONS:
            if k == axis:
                continue
            reach = sign * ((high if sign > 0 else low)[k] - pivot[k])
            if best is None or reach > best[0] + 1e-9:
                best = (reach, (k, sign))
        assert best is not None
        k, sign = best[1]
        self.face = _LABELS[(k, sign)]
        d = np.eye(3)[k] * sign
        strike, room = _strike_point(hit, assembly.parts, k, sign)
        self.strike_mm = strike
        self.radius_mm = min(10.0, max(2.0, 0.4 * room))
        self.lever_mm = float(u @ (strike - pivot))
        self.reach_mm = float(d @ (strike - pivot))

        # the pose at the blow (lever along +X, strike face down) and before it (swung back)
        w = np.cross(u, d)
        turn = (
            np.column_stack([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]) @ np.column_stack([u, d, w]).T
        )
        start = _rotation_y(-math.radians(self.swing_angle_deg)) @ turn
        corners = [
            np.array(corner, dtype=float)
            for part in assembly
            for corner in itertools.product(*zip(part.min_mm, part.max_mm, strict=True))
        ]
        radius = max(float(np.linalg.norm(c - pivot)) for c in corners)
        exposed = self.peg_length_mm * self.peg_exposed
        wall = max(1.0, self.radius_mm / 2)
        height = max(radius + 10.0, self.reach_mm + exposed + self.peg_length_mm + wall + 5.0)
        self.pivot_world_mm = np.array([0.0, 0.0, height])
        peg_top = self.pivot_world_mm + turn @ (strike - pivot)
        self.pillar_top_mm = float(peg_top[2] - exposed)
        x, y = float(peg_top[0]), float(peg_top[1])
        self.peg_xy_mm = (x, y)

        quat = _quaternion(start)
        for body in parts.group_bodies.values():
            centre = np.array([parts.settings.to_mm(v) for v in body.pos])
            moved = self.pivot_world_mm + start @ (centre - pivot)
            body.pos = parts.to_m_point(moved)
            body.quat = quat
            body.gravcomp = 1.0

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
        friction = list(parts.settings.friction_vector)
        for index, piece in enumerate(convex_pieces(pillar)):
            name = f"mesh:pillar:{index}"
            spec.add_mesh(
                name=name, uservert=(piece * parts.settings.metres_per_mm).ravel().tolist()
            )
            spec.worldbody.add_geom(
                name=f"pillar:{index}",
                type=mujoco.mjtGeom.mjGEOM_MESH,
                meshname=name,
                friction=friction,
                rgba=[0.6, 0.6, 0.6, 1],
            )
        peg = spec.worldbody.add_body(
            name="peg",
            pos=parts.to_m_point((x, y, float(peg_top[2]) - self.peg_length_mm / 2)),
            gravcomp=1.0,
        )
        peg.add_joint(
            name="peg",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0.0, 0.0, 1.0],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            range=[-parts.to_m(exposed), 0.0],
            frictionloss=self.resistance_n,
        )
        peg.add_geom(
            name="peg",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[parts.to_m(self.radius_mm), parts.to_m(self.peg_length_mm / 2), 0],
            mass=1.0,
            friction=friction,
            rgba=[0.9, 0.2, 0.2, 1],
        )
        spec.add_exclude(bodyname1="world", bodyname2="peg")  # it slides in its hole's axis

        hand = spec.worldbody.add_body(name="hand", pos=parts.to_m_point(self.pivot_world_mm))
        hand.add_joint(name="swing", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 1.0, 0.0])
        hand.add_geom(
            name="hand",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[parts.to_m(5.0), 0, 0],
            mass=0.1,
            contype=0,
            conaffinity=0,
            rgba=[0.9, 0.8, 0.6, 0.5],
        )
        body = parts.bodies[self.handle]
        spec.add_equality(
            type=mujoco.mjtEq.mjEQ_WELD,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            name1="hand",
            name2=body.name,
            data=[0.0] * 10 + [1.0, 0.0],
            solref=[4 * parts.settings.timestep_s, 1.0],
        )

    def initialize(self, sim: Simulation, rng: np.random.Generator) -> None:
        import mujoco

        self.first_hitter: str | None = None
        self.glance_deg: float | None = None
        self.impact_speed: float | None = None
        self.swing_energy_j = 0.0
        if self.handle is None:
            self.duration_s = 0.0
            return
        model, data = sim.model, sim.data
        self.peg_geom = int(model.geom("peg").id)
        self.peg_qpos = int(model.jnt_qposadr[model.joint("peg").id])
        omega = np.array([0.0, self.swing_speed_rad_s, 0.0])
        pivot = np.array([sim.craft.to_m(v) for v in self.pivot_world_mm])
        self.pivot_m = pivot
        for name in sim.craft.body_names:
            body = model.body(name)
            joint = int(model.body_jntadr[body.id])
            adr = int(model.jnt_dofadr[joint])
            rotation = np.array(data.xmat[body.id]).reshape(3, 3)
            data.qvel[adr : adr + 3] = np.cross(omega, np.array(data.xpos[body.id]) - pivot)
            data.qvel[adr + 3 : adr + 6] = rotation.T @ omega
            # kinetic energy of the swing: ½ m v² + ½ ωᵀ I ω of each body
            inertia_frame = np.array(data.ximat[body.id]).reshape(3, 3)
            inertia = inertia_frame @ np.diag(model.body_inertia[body.id]) @ inertia_frame.T
            velocity = np.cross(omega, np.array(data.xipos[body.id]) - pivot)
            self.swing_energy_j += 0.5 * float(model.body_mass[body.id]) * float(
                velocity @ velocity
            ) + 0.5 * float(omega @ inertia @ omega)
        hinge = model.joint("swing")
        data.qvel[model.jnt_dofadr[hinge.id]] = self.swing_speed_rad_s
        mujoco.mj_forward(model, data)
        self.duration_s = (
            math.radians(self.swing_angle_deg) / self.swing_speed_rad_s + self.follow_s
        )

    def after_step(self, sim: Simulation) -> None:
        if self.handle is None or self.first_hitter is not None:
            return
        data = sim.data
        for index in range(data.ncon):
            contact = data.contact[index]
            first, second = int(contact.geom[0]), int(contact.geom[1])
            other = second if first == self.peg_geom else first if second == self.peg_geom else -1
            names = sim.craft.part_names_of_geom(other) if other >= 0 else []
            if names:
                self.first_hitter = names[0]
                velocity = _point_velocity(sim, names[0], np.array(contact.pos))
                speed = float(np.linalg.norm(velocity))
                self.impact_speed = speed
                cosine = -velocity[2] / speed if speed > 0 else 1.0
                self.glance_deg = math.degrees(math.acos(min(1.0, max(-1.0, cosine))))
                return

    # ------------------------------------------------------------------ verdict

    def evaluate(self, sim: Simulation) -> Outcome:
        if self.handle is None:
            return Outcome(
                ok=False,
                code="physics.hit.no_handle",
                message=(
                    f"The hit part '{self.hit_part}' is connected to no other part, so there is "
                    f"no handle to grip and swing it by. Attach a long handle (a rod or beam) "
                    f"FIXED to it, the hit part at the handle's far end."
                ),
                measurements={"hit_part": self.hit_part, "handle": None},
            )
        exposed = self.peg_length_mm * self.peg_exposed
        driven_mm = -sim.craft.to_mm(float(sim.data.qpos[self.peg_qpos]))
        depth_mm = self.peg_length_mm - exposed + driven_mm
        required = self.min_insertion * self.peg_length_mm
        need_j = self.resistance_n * sim.craft.to_m(
            max(0.0, required - (self.peg_length_mm - exposed))
        )
        measurements: dict[str, Any] = {
            "hit_part": self.hit_part,
            "handle": self.handle,
            "pivot_mm": [round(float(v), 3) for v in self.pivot_mm],
            "strike_face": self.face,
            "strike_point_mm": [round(float(v), 3) for v in self.strike_mm],
            "lever_mm": round(self.lever_mm, 3),
            "reach_mm": round(self.reach_mm, 3),
            "peg_radius_mm": round(self.radius_mm, 3),
            "swing_energy_j": round(self.swing_energy_j, 3),
            "drive_energy_j": round(need_j, 3),
            "first_contact": self.first_hitter,
            "glance_deg": None if self.glance_deg is None else round(self.glance_deg, 3),
            "impact_speed_m_s": None if self.impact_speed is None else round(self.impact_speed, 4),
            "peg_depth_mm": round(depth_mm, 3),
            "required_depth_mm": round(required, 3),
        }
        if self.first_hitter != self.hit_part:
            who = "nothing" if self.first_hitter is None else f"'{self.first_hitter}'"
            return Outcome(
                ok=False,
                code="physics.hit.swing_missed",
                message=(
                    f"Gripped at the end of '{self.handle}' and swung like a hammer, the hit part "
                    f"'{self.hit_part}' did not strike the peg: {who} touched it first. The hit "
                    f"part must be at the far end of the handle and reach past every other part "
                    f"on its striking side ({self.face})."
                ),
                measurements=measurements,
            )
        assert self.glance_deg is not None
        if self.glance_deg > self.max_glance_deg:
            return Outcome(
                ok=False,
                code="physics.hit.glancing_blow",
                message=(
                    f"Swung by '{self.handle}', '{self.hit_part}' struck the peg "
                    f"{self.glance_deg:.1f} degrees off its axis (at most "
                    f"{self.max_glance_deg:g} allowed): its striking face is "
                    f"{self.reach_mm:.0f} mm to the side of the handle but only "
                    f"{self.lever_mm:.0f} mm along it, so it slides across the peg. Make the "
                    f"handle long and put the hit part at its far end, like a hammer head."
                ),
                measurements=measurements,
            )
        if depth_mm < required:
            return Outcome(
                ok=False,
                code="physics.hit.weak_blow",
                message=(
                    f"'{self.hit_part}' struck the peg squarely but drove it only "
                    f"{depth_mm:.1f} mm into the hole (at least {required:.0f} mm needed): the "
                    f"swing carried {self.swing_energy_j:.0f} J, about {need_j:.0f} J are needed. "
                    f"A longer handle or a heavier head strikes harder; fix the head rigidly "
                    f"(FIXED) to the handle."
                ),
                measurements=measurements,
            )
        return Outcome(ok=True, measurements=measurements)


def _handle_of(assembly: Assembly, hit: str) -> str | None:
    """The part farthest from ``hit`` along the connections (graph distance; ties: the part
    whose centre is farthest from ``hit``'s, then the first name); None when ``hit`` is
    connected to nothing."""
    distance = assembly.hops(hit)
    centre = np.asarray(assembly.part(hit).center_mm, dtype=float)
    others = [
        (-steps, -round(float(np.linalg.norm(assembly.part(name).center_mm - centre)), 6), name)
        for name, steps in distance.items()
        if name != hit
    ]
    return min(others)[2] if others else None


def _strike_point(
    part: PosedPart, parts: tuple[PosedPart, ...], axis: int, sign: int
) -> tuple[np.ndarray, float]:
    """The point (mm) of ``part``'s face on side ``sign`` of ``axis`` with the most room, and
    that room (mm): the distance to the face's edges, to holes opening on it, and to the
    footprints of other parts reaching as far as the face's plane or beyond."""
    low, high = np.asarray(part.min_mm, dtype=float), np.asarray(part.max_mm, dtype=float)
    level = high[axis] if sign > 0 else low[axis]
    a, b = (i for i in range(3) if i != axis)
    obstacles = [
        (other.min_mm, other.max_mm)
        for other in parts
        if other.name != part.name
        and sign * ((other.max_mm if sign > 0 else other.min_mm)[axis] - level) >= -1e-6
    ]
    face = _FACES[(axis, sign)]
    obstacles += [
        _box(hole)
        for hole in part.holes
        if hole.axis == axis and (hole.full or hole.entry_face is face)
    ]
    centre = (low + high) / 2
    best_point = np.array(centre)
    best_point[axis] = level
    best = (0.0, 0.0)  # (room, -distance from the face's centre): the most room, then central
    steps = 20
    for i, j in itertools.product(range(1, steps), repeat=2):
        p = low[a] + (high[a] - low[a]) * i / steps
        q = low[b] + (high[b] - low[b]) * j / steps
        edge = min(p - low[a], high[a] - p, q - low[b], high[b] - q)
        room = min([edge, *(_distance(p, q, lo[a], hi[a], lo[b], hi[b]) for lo, hi in obstacles)])
        key = (round(room, 6), -round(math.hypot(p - centre[a], q - centre[b]), 6))
        if room > 0 and key > best:
            best = key
            best_point = np.array(best_point)
            best_point[a], best_point[b] = p, q
    return best_point, best[0]


def _box(hole: HoleCut) -> tuple[Vec3, Vec3]:
    (x, y, z), (ex, ey, ez) = hole.center_mm, hole.extents_mm
    return (x - ex / 2, y - ey / 2, z - ez / 2), (x + ex / 2, y + ey / 2, z + ez / 2)


def _distance(
    p: float, q: float, low_p: float, high_p: float, low_q: float, high_q: float
) -> float:
    """Distance (mm) from (p, q) to a rectangle; 0 inside it."""
    return math.hypot(max(low_p - p, 0.0, p - high_p), max(low_q - q, 0.0, q - high_q))


def _rotation_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _quaternion(rotation: np.ndarray) -> list[float]:
    import mujoco

    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=float).ravel())
    return quat.tolist()


def _point_velocity(sim: Simulation, part: str, point: np.ndarray) -> np.ndarray:
    """World velocity (m/s) of a point (world, m) moving with the body of ``part``."""
    import mujoco

    body = sim.body_id(part)
    velocity = np.zeros(6)  # (angular, linear) at the body's centre of mass, world orientation
    mujoco.mj_objectVelocity(sim.model, sim.data, mujoco.mjtObj.mjOBJ_BODY, body, velocity, 0)
    return velocity[3:] + np.cross(velocity[:3], point - np.array(sim.data.xipos[body]))


function_tests.register("hit.v2", HitSwingTest)
