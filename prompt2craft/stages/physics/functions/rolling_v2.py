"""The ``rolling.v2`` function test: pushed forward, it rolls straight all the way, on its wheels.

A stricter test than the paper's ``rolling.v1``, which looks only at the pushed part's sideways
offset at the end (a craft that swerves and comes back passes) and lets any part that touched
the ground at the start drag along it. Here the heading and the sideways offset are watched
along the whole path, and only the wheels (the ``exec_function`` parts) may touch the ground
while the craft rolls.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from prompt2craft.model.rules import Rule
from prompt2craft.stages.physics.functions.base import (
    FunctionTest,
    Outcome,
    function_tests,
)
from prompt2craft.stages.physics.functions.rolling_common import rolling_rules, turning_failure
from prompt2craft.stages.physics.simulation import Simulation


class RollingPathTest(FunctionTest):
    """Push the most-connected part forward (+X): the wheels must turn, the craft must travel
    straight along the whole path, and only the wheels may touch the ground.

    Setup: as ``rolling.v1``: the craft stands on flat ground; after ``settle_s`` a constant
    forward force of ``force_per_kg_n`` newtons per kilogram of craft acts at the centre of mass
    of the body holding the most-connected part (the part with the most connections, declared
    by it or naming it; ties: the first in the plan), for the rest of ``duration_s``.
    Success: every ``exec_function`` part turns at least ``min_turns`` full rotations about its
    own axis (a cylinder's axis; Y for a cuboid); the pushed part travels at least
    ``min_distance_m`` forward (simulation scale); sampled every 50 ms along the whole path,
    the pushed part's sideways offset from where the push began stays within ``max_veer``
    times the forward distance it travelled in the end (0.2: about 11 degrees), and the heading
    of its body (the yaw of its left-right axis, which an axle spinning as it rolls keeps)
    within ``max_heading_deg`` of the start; and from the moment the push begins no part other
    than an ``exec_function`` part touches the ground.
    Failures, in this order: ``physics.rolling.dragged`` (a part that is not a wheel touched the
    ground while rolling: it drags, or the craft leans on it),
    ``physics.rolling.not_enough_rotation`` and ``physics.rolling.not_enough_distance`` (as in
    v1), ``physics.rolling.swerved`` (the path or the
    heading left the straight line at some point, even if it came back).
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
    ) -> None:
        self.force_per_kg_n = force_per_kg_n
        self.duration_s = duration_s
        self.settle_s = settle_s
        self.min_turns = min_turns
        self.min_distance_m = min_distance_m
        self.max_veer = max_veer
        self.max_heading_deg = max_heading_deg

    def describe(self) -> str:
        """The prompt's sentence, with this test's rotations, distance and heading."""
        turns = "one full rotation" if self.min_turns == 1 else f"{self.min_turns:g} full rotations"
        return (
            "A forward (+X) force pushes the part with the most connections; every part with "
            f"exec_function true must turn at least {turns}, the craft must travel at least "
            f"{self.min_distance_m:g} m forward (in simulation, where the craft is scaled x10) "
            f"and stay straight all the way (heading within {self.max_heading_deg:g} degrees, "
            "no swerving, even if it comes back), and only the parts with exec_function true "
            "(the wheels) may touch the ground."
        )

    def rules(self, *, scale: float = 10.0) -> tuple[Rule, ...]:
        """The pushed part, the wheels on the ground, the rotations, the distance and the
        straight path, with this test's options."""
        push, rotation, distance = rolling_rules(self, scale)
        return (
            push,
            Rule(
                ("physics.rolling.dragged",),
                "Rolling: from the moment the push begins, only parts with exec_function true "
                "(the wheels) may touch the ground (physics.rolling.dragged).",
            ),
            rotation,
            distance,
            Rule(
                ("physics.rolling.swerved",),
                "Rolling, sampled every 50 ms along the whole path: the pushed part's sideways "
                f"offset from where the push began at most {self.max_veer:g} x the forward "
                "distance travelled in the end, and its heading (the yaw of its left-right "
                f"axis) within {self.max_heading_deg:g} degrees of the start "
                "(physics.rolling.swerved, even if it comes back).",
            ),
        )

    def initialize(self, sim: Simulation, rng: np.random.Generator) -> None:
        assembly = sim.craft.assembly
        self.pushed = max(
            assembly.names, key=lambda name: (assembly.degree(name), -assembly.names.index(name))
        )
        self.wheels = [part.name for part in assembly if part.exec_function]
        self.axes = {
            name: np.eye(3)[assembly.part(name).axis if assembly.part(name).axis is not None else 1]
            for name in self.wheels
        }
        self.angles = dict.fromkeys(self.wheels, 0.0)
        self.previous = {name: sim.rotation_matrix(name) for name in self.wheels}
        self.force = self.force_per_kg_n * float(np.sum(sim.model.body_mass))
        self.start: np.ndarray | None = None
        self.start_yaw = 0.0
        self.max_offset = 0.0
        self.max_heading = 0.0
        self.path: list[tuple[float, float, float]] = []
        # geom -> is it a non-wheel part's (the floor and added geoms are not)
        self.others = np.zeros(sim.model.ngeom + 1, dtype=bool)
        for name, geoms in sim.craft.floor_geoms.items():
            self.others[geoms] = name not in self.wheels
        self.floor = sim.craft.floor_geom_id
        self.dragged: tuple[str, float] | None = None

    def before_step(self, sim: Simulation, rng: np.random.Generator) -> None:
        if self.start is None and sim.time_s >= self.settle_s:
            self.start = sim.position(self.pushed)
            self.start_yaw = _yaw(sim.rotation_matrix(self.pushed))
            sim.hold_force(self.pushed, (self.force, 0.0, 0.0))

    def after_step(self, sim: Simulation) -> None:
        if sim.steps % sim.limits.check_every:
            return
        for name in self.wheels:
            now = sim.rotation_matrix(name)
            delta = now @ self.previous[name].T
            self.previous[name] = now
            if self.start is not None:
                self.angles[name] += float(_rotation_vector(delta) @ (now @ self.axes[name]))
        if self.start is None:
            return
        moved = sim.position(self.pushed) - self.start
        heading = math.degrees(_wrap(_yaw(sim.rotation_matrix(self.pushed)) - self.start_yaw))
        self.path.append((round(float(moved[0]), 4), round(float(moved[1]), 4), round(heading, 3)))
        self.max_offset = max(self.max_offset, abs(float(moved[1])))
        self.max_heading = max(self.max_heading, abs(heading))
        if self.dragged is None and sim.data.ncon:
            pairs = sim.data.contact.geom[: sim.data.ncon]
            active = sim.data.contact.exclude[: sim.data.ncon] == 0
            for first, second in pairs[active]:
                other = second if first == self.floor else first if second == self.floor else -1
                if other >= 0 and self.others[other]:
                    part = sim.craft.part_names_of_geom(int(other))[0]
                    self.dragged = (part, sim.time_s)
                    break

    def evaluate(self, sim: Simulation) -> Outcome:
        start = self.start if self.start is not None else sim.position(self.pushed)
        moved = sim.position(self.pushed) - start
        forward, drift = float(moved[0]), float(abs(moved[1]))
        turns = {name: abs(angle) / (2 * math.pi) for name, angle in self.angles.items()}
        measurements: dict[str, Any] = {
            "pushed_part": self.pushed,
            "force_n": round(self.force, 3),
            "forward_m": round(forward, 4),
            "drift_m": round(drift, 4),
            "max_offset_m": round(self.max_offset, 4),
            "max_heading_deg": round(self.max_heading, 3),
            "turns": {name: round(value, 3) for name, value in turns.items()},
            "dragged": None if self.dragged is None else self.dragged[0],
            "path": self.path[:: max(1, len(self.path) // 12)],
        }
        if self.dragged is not None:
            part, time_s = self.dragged
            return Outcome(
                ok=False,
                code="physics.rolling.dragged",
                message=(
                    f"'{part}', which is not a wheel (exec_function false), touched the ground "
                    f"at t = {time_s:.2f} s while the craft rolled: only the wheels may. Raise "
                    f"the body clear of the ground on wheels large enough, and keep every other "
                    f"part above the wheels' lowest point."
                ),
                measurements=measurements,
            )
        failed = turning_failure(self, turns, forward, measurements)
        if failed is not None:
            return failed
        if self.max_offset > self.max_veer * forward or self.max_heading > self.max_heading_deg:
            return Outcome(
                ok=False,
                code="physics.rolling.swerved",
                message=(
                    f"The craft did not roll straight: along its {forward:.2f} m path it went up "
                    f"to {self.max_offset:.2f} m sideways (at most {self.max_veer:g} x the "
                    f"distance) and turned up to {self.max_heading:.1f} degrees (at most "
                    f"{self.max_heading_deg:g}), ending {drift:.2f} m off. Make the wheels "
                    f"{', '.join(repr(n) for n in turns)} and their axles the same size and "
                    f"symmetric left-right, aligned with the FRONT_BACK direction, and the craft "
                    f"balanced between them."
                ),
                measurements=measurements,
            )
        return Outcome(ok=True, measurements=measurements)


def _yaw(rotation: np.ndarray) -> float:
    """Heading (rad) of a body in the ground plane, from its left-right (Y) axis: the axis a
    rolling axle or wheel turns about, so it is the heading of a spinning body too."""
    return math.atan2(-float(rotation[0, 1]), float(rotation[1, 1]))


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _rotation_vector(rotation: np.ndarray) -> np.ndarray:
    """The axis-angle vector (rad) of a 3 x 3 rotation matrix (angle below pi); a copy of
    ``rolling.v1``'s helper, kept here so that v2 does not change when v1 does."""
    cosine = (float(rotation[0, 0] + rotation[1, 1] + rotation[2, 2]) - 1.0) / 2.0
    angle = math.acos(min(max(cosine, -1.0), 1.0))
    if angle < 1e-12:
        return np.zeros(3)
    axis = np.array(
        [
            rotation[2, 1] - rotation[1, 2],
            rotation[0, 2] - rotation[2, 0],
            rotation[1, 0] - rotation[0, 1],
        ]
    ) / (2.0 * math.sin(angle))
    return axis * angle


RollingPathTest.description = RollingPathTest().describe()  # with the default options

function_tests.register("rolling.v2", RollingPathTest)
