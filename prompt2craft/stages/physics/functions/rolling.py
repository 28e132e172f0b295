"""The ``rolling.v1`` function test: pushed forward, the wheels turn and the craft travels."""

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


class RollingTest(FunctionTest):
    """Push the most-connected part forward (+X); every function part must turn and the craft
    must travel forward without veering.

    Setup: the craft stands on flat ground under gravity from t = 0; after ``settle_s`` a
    constant forward force of ``force_per_kg_n`` newtons per kilogram of craft is applied at the
    centre of mass of the body holding the most-connected part (the part with the most
    connections, declared by it or naming it; ties: the first in the plan). Rotations and the
    distance are measured from t = 0.
    Success: every ``exec_function`` part turns at least ``min_turns`` full rotations about its
    own axis (a cylinder's axis; Y for a cuboid), the pushed part travels at least
    ``min_distance_m`` forward (simulation scale, m), and its sideways drift is at most
    ``max_veer`` times the forward distance (default 0.05: about 3 degrees off straight).
    Failures: ``physics.rolling.not_enough_rotation``, ``physics.rolling.not_enough_distance``,
    ``physics.rolling.veered``.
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
        max_veer: float = 0.05,
    ) -> None:
        self.force_per_kg_n = force_per_kg_n
        self.duration_s = duration_s
        self.settle_s = settle_s
        self.min_turns = min_turns
        self.min_distance_m = min_distance_m
        self.max_veer = max_veer

    def describe(self) -> str:
        """The prompt's sentence, with this test's rotations and distance."""
        turns = "one full rotation" if self.min_turns == 1 else f"{self.min_turns:g} full rotations"
        return (
            "A forward (+X) force pushes the part with the most connections; every part with "
            f"exec_function true must turn at least {turns}, and the craft must travel at "
            f"least {self.min_distance_m:g} m forward (in simulation, where the craft is scaled "
            "x10) without veering to the side."
        )

    def rules(self, *, scale: float = 10.0) -> tuple[Rule, ...]:
        """The pushed part, the rotations, the distance and the straightness, with this test's
        options."""
        return (
            *rolling_rules(self, scale),
            Rule(
                ("physics.rolling.veered",),
                "Rolling: at the end its sideways drift may be at most "
                f"{self.max_veer:g} x the forward distance (physics.rolling.veered).",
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
        self.start = sim.position(self.pushed)  # t = 0
        self.pushing = False

    def before_step(self, sim: Simulation, rng: np.random.Generator) -> None:
        if not self.pushing and sim.time_s >= self.settle_s:
            self.pushing = True
            sim.hold_force(self.pushed, (self.force, 0.0, 0.0))

    def after_step(self, sim: Simulation) -> None:
        # Every few steps, add the rotation since the last sample about each wheel's own axis
        # (exact for any rotation under half a turn between samples: 20 ms at 500 Hz).
        if sim.steps % sim.limits.check_every:
            return
        for name in self.wheels:
            now = sim.rotation_matrix(name)
            delta = now @ self.previous[name].T
            self.previous[name] = now
            self.angles[name] += float(_rotation_vector(delta) @ (now @ self.axes[name]))

    def evaluate(self, sim: Simulation) -> Outcome:
        moved = sim.position(self.pushed) - self.start
        forward, drift = float(moved[0]), float(abs(moved[1]))
        turns = {name: abs(angle) / (2 * math.pi) for name, angle in self.angles.items()}
        measurements: dict[str, Any] = {
            "pushed_part": self.pushed,
            "force_n": round(self.force, 3),
            "forward_m": round(forward, 4),
            "drift_m": round(drift, 4),
            "turns": {name: round(value, 3) for name, value in turns.items()},
        }
        failed = turning_failure(self, turns, forward, measurements)
        if failed is not None:
            return failed
        if drift > self.max_veer * forward:
            return Outcome(
                ok=False,
                code="physics.rolling.veered",
                message=(
                    f"The craft veered: {drift:.2f} m sideways over {forward:.2f} m forward "
                    f"(at most {self.max_veer:g} x the distance passes). Make the wheels "
                    f"{', '.join(repr(n) for n in turns)} and their axles symmetric left-right "
                    f"and aligned with the FRONT_BACK direction, and keep every other part off "
                    f"the ground."
                ),
                measurements=measurements,
            )
        return Outcome(ok=True, measurements=measurements)


def _rotation_vector(rotation: np.ndarray) -> np.ndarray:
    """The axis-angle vector (rad) of a 3 x 3 rotation matrix (angle below pi)."""
    # Scalar arithmetic, not np.trace/np.clip (same values, a fraction of the per-sample cost).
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


RollingTest.description = RollingTest().describe()  # with the default options

function_tests.register("rolling.v1", RollingTest)
