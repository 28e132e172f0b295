"""The ``rolling.v3`` function test: ``rolling.v2``, with the body upright and the wheels turning
on it.

A spool, a log, a box glued between two wheels or a drum passes ``rolling.v1`` and ``rolling.v2``
(1.5 to 2.2 turns, about 5.5 m): the whole craft tumbles with its wheels, and v1/v2 count the
wheels' turns in the world frame. Here the body must stay upright (pitch and roll from its
initial orientation), the wheels' turns are counted relative to that body (about their axles, in
the body's frame), the body never touches the ground, and, as in v2 but from t = 0, no part
other than a wheel does.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from prompt2craft.model.assembly import Assembly, PosedPart
from prompt2craft.model.rules import Rule
from prompt2craft.stages.physics.functions.base import Outcome, function_tests
from prompt2craft.stages.physics.functions.rolling_v2 import RollingPathTest, _rotation_vector
from prompt2craft.stages.physics.simulation import Simulation


def enclosed_fraction(part: PosedPart, others: Sequence[PosedPart]) -> float:
    """The fraction of ``part``'s bounding box inside the bounding boxes of ``others`` (t = 0,
    a 6 x 6 x 6 grid of points): 1 for a core inside a spool's bore, 0 for a chassis beside
    its wheels."""
    steps = (np.arange(6) + 0.5) / 6
    low, high = np.asarray(part.min_mm), np.asarray(part.max_mm)
    grid = np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), axis=-1).reshape(-1, 3)
    points = low + grid * (high - low)
    inside = np.zeros(len(points), dtype=bool)
    for other in others:
        inside |= np.all((points >= other.min_mm) & (points <= other.max_mm), axis=1)
    return float(inside.mean())


def ground_footprint_mm(part: PosedPart) -> list[tuple[float, float]]:
    """Plan-view points (mm) where a part standing on the ground touches it: a lying
    cylinder's bottom line (its two ends), a standing cylinder's disc (four rim points), a
    cuboid's bottom corners."""
    (x0, y0, _), (x1, y1, _) = part.min_mm, part.max_mm
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    if part.shape == "cylinder" and part.axis == 0:
        return [(x0, cy), (x1, cy)]
    if part.shape == "cylinder" and part.axis == 1:
        return [(cx, y0), (cx, y1)]
    if part.shape == "cylinder":
        return [(x0, cy), (x1, cy), (cx, y0), (cx, y1)]
    return [(x0, y0), (x0, y1), (x1, y0), (x1, y1)]


def inside_margin_mm(point: tuple[float, float], points: Sequence[tuple[float, float]]) -> float:
    """How far ``point`` lies inside the convex hull of ``points`` (mm; <= 0 outside, on the
    edge or when the hull has no area: points on one line)."""
    ordered = sorted(set(points))
    chains: list[list[tuple[float, float]]] = []
    for sequence in (ordered, ordered[::-1]):  # Andrew's monotone chain: lower, then upper
        chain: list[tuple[float, float]] = []
        for p in sequence:
            while len(chain) >= 2 and _cross(chain[-2], chain[-1], p) <= 0:
                chain.pop()
            chain.append(p)
        chains.append(chain[:-1])
    hull = chains[0] + chains[1]  # counter-clockwise
    if len(hull) < 3:
        return 0.0
    margins = []
    for a, b in itertools.pairwise([*hull, hull[0]]):
        length = math.dist(a, b)
        margins.append(_cross(a, b, point) / length)
    return min(margins)


def _cross(a: tuple[float, float], b: tuple[float, float], c: tuple[float, float]) -> float:
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


class RollingUprightTest(RollingPathTest):
    """``rolling.v2`` (straight all the way, only the wheels on the ground) with the body
    upright and the wheels turning relative to it.

    Setup: as ``rolling.v2``: after ``settle_s`` a constant forward force of ``force_per_kg_n``
    newtons per kilogram of craft acts at the centre of mass of the body of the most-connected
    part (the pushed part), for the rest of ``duration_s``.
    The body: the most-connected part whose rigid body holds no ``exec_function`` part and
    that is not hidden in the wheels (at most ``max_enclosed`` of its bounding box inside the
    bounding boxes of the parts of the wheels' rigid bodies: a free core in a spool's bore
    turns with nothing and is no body) (ties: the first in the plan); the pushed part itself
    when there is none (a spool, a log). Usually the pushed part; on the skateboard, whose
    most-connected part is an axle that spins with its wheels, the deck.
    Success: v2's conditions, and, measured from t = 0 (the initial state, settling included):
    the body's tilt (the angle between its initial up direction and the vertical: pitch and roll
    together, yaw left out) stays within ``max_tilt_deg`` at every step; every
    ``exec_function`` part turns at least ``min_turns`` full rotations relative to the body
    (about its own axle axis, in the body's frame, sampled every 50 ms); the body never touches
    the ground; and no part other than an ``exec_function`` part touches the ground (v2 watches
    this from the push on, v3 from the first step).
    Before anything is simulated, the stance: the craft's centre of mass (its parts weigh
    the same) at least ``min_stance_mm`` inside the plan-view convex hull of the ground
    contacts at t = 0 (a lying cylinder's bottom line, a cuboid's bottom face); a spool, a log
    or a box on one axle touches the ground along one line and fails
    ``physics.rolling.no_stance``.
    Failures, in this order: ``physics.rolling.no_stance``, ``physics.rolling.body_grounded``
    (the body touched the ground), ``physics.rolling.dragged`` (as v2, settling included),
    ``physics.rolling.tipped`` (the body pitched or rolled beyond ``max_tilt_deg``: it tumbles
    with its wheels),
    ``physics.rolling.not_enough_rotation`` (as v2: the wheels hardly turn at all),
    ``physics.rolling.turns_with_body`` (the wheels turn in the world but not relative to the
    body), ``physics.rolling.not_enough_distance`` and ``physics.rolling.swerved`` (as v2).
    """

    name = "rolling"

    def __init__(
        self,
        *,
        force_per_kg_n: float = 2.0,
        duration_s: float = 3.0,
        settle_s: float = 0.2,
        min_turns: float = 1.0,
        min_distance_m: float = 1.0,
        max_veer: float = 0.2,
        max_heading_deg: float = 10.0,
        max_tilt_deg: float = 10.0,
        max_enclosed: float = 0.5,
        min_stance_mm: float = 2.0,
    ) -> None:
        super().__init__(
            force_per_kg_n=force_per_kg_n,
            duration_s=duration_s,
            settle_s=settle_s,
            min_turns=min_turns,
            min_distance_m=min_distance_m,
            max_veer=max_veer,
            max_heading_deg=max_heading_deg,
        )
        self.max_tilt_deg = max_tilt_deg
        self.max_enclosed = max_enclosed
        self.min_stance_mm = min_stance_mm
        self.stance_measurements: dict[str, Any] = {}

    def describe(self) -> str:
        """v2's sentence, with the body upright and the wheels turning relative to it."""
        turns = "one full rotation" if self.min_turns == 1 else f"{self.min_turns:g} full rotations"
        return (
            super().describe()
            + " The body (the part with the most connections that does not turn with a wheel) "
            f"must stay upright (tilted at most {self.max_tilt_deg:g} degrees) and never touch "
            f"the ground, and each wheel must turn {turns} relative to the body: a craft that "
            "tumbles with its wheels does not roll. At rest it must stand on its wheels, its "
            "centre of mass inside the area their ground contacts span (wheels at the front and "
            "at the back, not one axle)."
        )

    def rules(self, *, scale: float = 10.0) -> tuple[Rule, ...]:
        """v2's rules with the stance, the body and its tilt, and turns relative to the body."""
        inherited = {rule.codes: rule for rule in super().rules(scale=scale)}
        return (
            inherited[()],
            Rule(
                ("physics.rolling.no_stance",),
                "Rolling, before simulating: at rest the craft's centre of mass (every part "
                f"weighs the same) must lie at least {self.min_stance_mm:g} mm inside the area, "
                "seen from above, that its ground contacts span (a lying cylinder touches along "
                "a line, a cuboid with its bottom face): wheels at the front and at the back, "
                "not one axle, a spool or a log (physics.rolling.no_stance).",
            ),
            Rule(
                ("physics.rolling.body_grounded", "physics.rolling.tipped"),
                "Rolling: the body is the part with the most connections (counted as for the "
                "pushed part) that does not turn with a wheel (its rigid body holds no part "
                "with exec_function true) and is not hidden in the wheels (at most "
                f"{self.max_enclosed:.0%} of its bounding box inside the wheels' bodies); the "
                "pushed part when there is none. From the start, the body must never touch the "
                "ground (physics.rolling.body_grounded) and must stay upright, its tilt "
                f"(pitch and roll) at most {self.max_tilt_deg:g} degrees "
                "(physics.rolling.tipped).",
            ),
            Rule(
                ("physics.rolling.dragged",),
                "Rolling: from the start, only parts with exec_function true (the wheels) may "
                "touch the ground (physics.rolling.dragged).",
            ),
            Rule(
                ("physics.rolling.not_enough_rotation", "physics.rolling.turns_with_body"),
                "Rolling: every part with exec_function true must turn at least "
                f"{self.min_turns:g} full rotation(s) about its own axis "
                "(physics.rolling.not_enough_rotation), relative to the body, not only with it "
                "(physics.rolling.turns_with_body).",
            ),
            inherited[("physics.rolling.not_enough_distance",)],
            inherited[("physics.rolling.swerved",)],
        )

    def stance(self, assembly: Assembly, ground_mm: float) -> Outcome | None:
        """At rest (t = 0) the craft's centre of mass must lie at least ``min_stance_mm``
        inside the plan-view hull of its ground contacts; a failing ``Outcome`` or None."""
        grounded = [part for part in assembly if part.min_mm[2] <= ground_mm]
        points = [point for part in grounded for point in ground_footprint_mm(part)]
        centre = np.mean([part.center_mm for part in assembly], axis=0)  # equal masses
        margin = inside_margin_mm((float(centre[0]), float(centre[1])), points) if points else 0.0
        xs, ys = [p[0] for p in points] or [0.0], [p[1] for p in points] or [0.0]
        extent = (max(xs) - min(xs), max(ys) - min(ys))
        self.stance_measurements = {
            "grounded_parts": [part.name for part in grounded],
            "stance_extent_mm": [round(extent[0], 3), round(extent[1], 3)],
            "stance_margin_mm": round(margin, 3),
            "min_stance_mm": self.min_stance_mm,
        }
        if margin >= self.min_stance_mm:
            return None
        return Outcome(
            ok=False,
            code="physics.rolling.no_stance",
            message=(
                f"At rest the craft does not stand on its wheels: its centre of mass is "
                f"{margin:.1f} mm inside the area its ground contacts ("
                f"{', '.join(repr(part.name) for part in grounded) or 'none'}) span ("
                f"{extent[0]:.0f} mm front to back, {extent[1]:.0f} mm across; at least "
                f"{self.min_stance_mm:g} mm inside is needed), so it stays up only by balance, "
                f"like a single axle or a lone drum. Put wheels at the front and at the back "
                f"(and on both sides) so the body rests level on them."
            ),
            measurements=dict(self.stance_measurements),
        )

    def run(self, sim: Simulation, rng: np.random.Generator) -> Outcome:
        """The stance first (nothing is simulated when it fails); then the run."""
        failure = self.stance(sim.craft.assembly, sim.limits.ground_mm)
        if failure is not None:
            return failure
        return super().run(sim, rng)

    def initialize(self, sim: Simulation, rng: np.random.Generator) -> None:
        super().initialize(sim, rng)
        assembly = sim.craft.assembly
        # The body: the most-connected part whose rigid body holds no wheel (the skateboard's
        # most-connected part, the one v2 pushes, is an axle spinning with its wheels) and that
        # is not hidden inside the wheels' bodies (a free core in a spool's bore); when there is
        # none (a spool, a log), the pushed part.
        wheel_bodies = {sim.body_id(name) for name in self.wheels}
        turning = [part for part in assembly if sim.body_id(part.name) in wheel_bodies]
        riders = [
            part.name
            for part in assembly
            if sim.body_id(part.name) not in wheel_bodies
            and enclosed_fraction(part, turning) <= self.max_enclosed
        ]
        self.body = max(
            riders or [self.pushed],
            key=lambda name: (assembly.degree(name), -assembly.names.index(name)),
        )
        # the body's up direction at t = 0, in its body's frame
        self.up = sim.rotation_matrix(self.body)[2, :].copy()
        self.tilt = 0.0
        self.max_tilt = 0.0
        self.tipped_at: float | None = None
        body = sim.rotation_matrix(self.body)
        self.previous_relative = {name: body.T @ sim.rotation_matrix(name) for name in self.wheels}
        self.relative_angles = dict.fromkeys(self.wheels, 0.0)
        self.body_geoms = np.zeros(sim.model.ngeom + 1, dtype=bool)
        self.body_geoms[list(sim.craft.floor_geoms[self.body])] = True
        self.grounded: float | None = None

    def after_step(self, sim: Simulation) -> None:
        super().after_step(sim)
        body = sim.data.xmat[sim.body_id(self.body)]  # row-major 3 x 3: its last row is z
        cosine = float(body[6] * self.up[0] + body[7] * self.up[1] + body[8] * self.up[2])
        self.tilt = math.degrees(math.acos(min(max(cosine, -1.0), 1.0)))
        if self.tilt > self.max_tilt:
            self.max_tilt = self.tilt
            if self.tipped_at is None and self.tilt > self.max_tilt_deg:
                self.tipped_at = sim.time_s
        if sim.steps % sim.limits.check_every:
            return
        rotation = sim.rotation_matrix(self.body)
        for name in self.wheels:
            now = rotation.T @ sim.rotation_matrix(name)
            delta = now @ self.previous_relative[name].T
            self.previous_relative[name] = now
            self.relative_angles[name] += float(_rotation_vector(delta) @ (now @ self.axes[name]))
        for geom in self._floor_geoms(sim):
            if self.grounded is None and self.body_geoms[geom]:
                self.grounded = sim.time_s
            if self.dragged is None and self.start is None and self.others[geom]:
                # v2 watches from the push on; v3 from the first step
                self.dragged = (sim.craft.part_names_of_geom(geom)[0], sim.time_s)

    def _floor_geoms(self, sim: Simulation) -> list[int]:
        """The geoms in active contact with the floor now."""
        count = sim.data.ncon
        if not count:
            return []
        pairs = sim.data.contact.geom[:count][sim.data.contact.exclude[:count] == 0]
        firsts, seconds = pairs[:, 0], pairs[:, 1]
        touching = np.concatenate([seconds[firsts == self.floor], firsts[seconds == self.floor]])
        return [int(geom) for geom in touching]

    def evaluate(self, sim: Simulation) -> Outcome:
        verdict = super().evaluate(sim)
        relative = {
            name: abs(angle) / (2 * math.pi) for name, angle in self.relative_angles.items()
        }
        measurements: dict[str, Any] = {
            **verdict.measurements,
            "body_part": self.body,
            "max_tilt_deg": round(self.max_tilt, 3),
            "final_tilt_deg": round(self.tilt, 3),
            "relative_turns": {name: round(value, 3) for name, value in relative.items()},
            "body_grounded": self.grounded is not None,
            **self.stance_measurements,
        }

        def failed(code: str, message: str) -> Outcome:
            return Outcome(ok=False, code=code, message=message, measurements=measurements)

        if self.grounded is not None:
            return failed(
                "physics.rolling.body_grounded",
                f"The body '{self.body}' (the part with the most connections that does not turn "
                f"with a wheel) touched the ground at t = {self.grounded:.2f} s: it must ride on "
                f"the wheels, clear of the ground all the way (0 contacts with the ground would "
                f"pass). Give it separate wheels (exec_function true) on axles, large enough to "
                f"lift it.",
            )
        if verdict.code == "physics.rolling.dragged":
            return verdict.model_copy(update={"measurements": measurements})
        if self.tipped_at is not None:
            return failed(
                "physics.rolling.tipped",
                f"The body '{self.body}' did not stay upright: it tilted (pitch and roll) up to "
                f"{self.max_tilt:.1f} degrees from its starting orientation, first beyond the "
                f"bound at t = {self.tipped_at:.2f} s (at most {self.max_tilt_deg:g} degrees "
                f"passes). The craft tumbles with its wheels instead of rolling on them: mount "
                f"the wheels on axles that turn relative to the body (NON_FIXED, in holes), with "
                f"wheels at the front and at the back so the body rests level on them.",
            )
        if not verdict.ok and verdict.code == "physics.rolling.not_enough_rotation":
            return verdict.model_copy(update={"measurements": measurements})
        slow = [name for name, value in relative.items() if value < self.min_turns]
        if slow:
            listed = ", ".join(f"'{name}' {relative[name]:.2f}" for name in slow)
            return failed(
                "physics.rolling.turns_with_body",
                f"The wheels did not turn relative to the body '{self.body}': {listed} "
                f"rotation(s) about their axles in the body's frame, at least "
                f"{self.min_turns:g} needed; the body turned with them. A wheel glued to the body "
                f"rolls only when the whole craft tumbles: let the wheels turn on their axles "
                f"(NON_FIXED, in holes of the body).",
            )
        if not verdict.ok:
            return verdict.model_copy(update={"measurements": measurements})
        return Outcome(ok=True, measurements=measurements)


RollingUprightTest.description = RollingUprightTest().describe()  # with the default options

function_tests.register("rolling.v3", RollingUprightTest)
