"""The ``support.v1`` function test: under a downward push on its top, nothing moves."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from prompt2craft.model.reports import Failure
from prompt2craft.model.rules import Rule
from prompt2craft.stages.physics.functions.base import (
    FunctionTest,
    Outcome,
    function_tests,
    in_simulation,
)
from prompt2craft.stages.physics.simulation import Simulation, _Stop


class SupportTest(FunctionTest):
    """A continuous downward force on the top surfaces of the function parts; nothing may move.

    Setup: the craft stands on flat ground under gravity from t = 0; after ``settle_s`` a
    downward force of ``force_n`` newtons is applied on the top face of every ``exec_function``
    part for the rest of ``duration_s``, at the face's centre moved by a seeded random offset of
    up to ``jitter_mm`` (craft scale) in X and Y: a real load is never exactly centred, so a part
    balanced on an edge or a curved side does not pass by symmetry alone.
    Success: every part and the whole craft (the mean of the part centres) stay within
    ``max_displacement_m`` (simulation scale: 1 cm) of their initial pose (t = 0) for the whole
    run, settling included: settling delays the load, never the start of the measurement, so a
    part that falls during settling and then rests fails.
    Failure: ``physics.support.moved`` naming the part that moved most and by how much. A
    failure is named by what happened: when a loaded part's up axis has turned more than
    ``max_tilt_deg`` from its initial direction (t = 0) by the time the run fails, the code is
    ``physics.support.tipped`` instead, both for ``physics.support.moved`` and for the shared
    ``physics.ground_contact`` (a tipping craft usually reaches the ground before the end).
    Only the code and message change: the verdict (pass or fail) is the same as without it.
    """

    name = "support"

    def __init__(
        self,
        *,
        force_n: float = 500.0,
        duration_s: float = 2.0,
        settle_s: float = 0.3,
        max_displacement_m: float = 0.01,
        jitter_mm: float = 5.0,
        max_tilt_deg: float = 10.0,
    ) -> None:
        self.force_n = force_n
        self.max_tilt_deg = max_tilt_deg
        self.jitter_mm = jitter_mm
        self.duration_s = duration_s
        self.settle_s = settle_s
        self.max_displacement_m = max_displacement_m

    def describe(self) -> str:
        """The prompt's sentence, with this test's displacement limit."""
        return (
            "A downward force is pushed continuously on the top surfaces of the parts with "
            "exec_function true; every part and the whole craft must move less than "
            f"{self.max_displacement_m * 100:g} cm from where it starts (in simulation, where "
            "the craft is scaled x10), settling included."
        )

    def rules(self, *, scale: float = 10.0) -> tuple[Rule, ...]:
        """The load and the displacement limit, with this test's options."""
        return (
            Rule(
                (),
                "Support test: the craft stands on the ground under gravity; after "
                f"{self.settle_s:g} s a downward force of {self.force_n:g} N pushes on the top "
                "face of every part with exec_function true, at its centre moved by a random "
                f"offset of up to {self.jitter_mm:g} mm, until the test ends at "
                f"{self.duration_s:g} s.",
            ),
            Rule(
                ("physics.support.moved", "physics.support.tipped"),
                "Support: every part and the whole craft must stay within "
                f"{in_simulation(self.max_displacement_m, scale)} of where it was at the "
                "start, settling included (physics.support.moved; physics.support.tipped when "
                f"a loaded part also turned more than {self.max_tilt_deg:g} degrees).",
            ),
        )

    def initialize(self, sim: Simulation, rng: np.random.Generator) -> None:
        assembly = sim.craft.assembly
        self.loaded = [part.name for part in assembly if part.exec_function]
        self.tops = {}
        for name in self.loaded:
            extents = assembly.part(name).extents_mm
            dx, dy = rng.uniform(-1.0, 1.0, 2) * self.jitter_mm
            dx = float(np.clip(dx, -extents[0] / 2, extents[0] / 2))
            dy = float(np.clip(dy, -extents[1] / 2, extents[1] / 2))
            self.tops[name] = (dx, dy, extents[2] / 2)
        self.names = assembly.names
        self.initial = sim.positions(self.names)  # t = 0: every displacement is from here
        self.start_up = {name: sim.rotation_matrix(name)[:, 2].copy() for name in self.loaded}
        self.tilts = dict.fromkeys(self.loaded, 0.0)
        self.loading = False
        self.worst = np.zeros(len(self.names))
        self.craft_worst = 0.0

    def before_step(self, sim: Simulation, rng: np.random.Generator) -> None:
        if not self.loading and sim.time_s >= self.settle_s:
            self.loading = True
            for name in self.loaded:
                sim.hold_force(name, (0.0, 0.0, -self.force_n), self.tops[name])

    def after_step(self, sim: Simulation) -> None:
        # sampled after the first step and every few steps (50 ms at 500 Hz), from t = 0 on
        if sim.steps % sim.limits.check_every and sim.steps != 1:
            return
        moves = sim.positions(self.names) - self.initial
        np.maximum(self.worst, np.linalg.norm(moves, axis=1), out=self.worst)
        self.craft_worst = max(self.craft_worst, float(np.linalg.norm(moves.mean(axis=0))))
        self._sample_tilts(sim)

    def _sample_tilts(self, sim: Simulation) -> None:
        for name, start in self.start_up.items():
            cosine = float(np.clip(sim.rotation_matrix(name)[:, 2] @ start, -1.0, 1.0))
            self.tilts[name] = max(self.tilts[name], math.degrees(math.acos(cosine)))

    def _tipped(self) -> tuple[str, float] | None:
        """The loaded part that turned most, and by how much (degrees), if beyond the bound."""
        if not self.tilts:
            return None
        name = max(self.tilts, key=lambda part: self.tilts[part])
        return (name, self.tilts[name]) if self.tilts[name] > self.max_tilt_deg else None

    def run(self, sim: Simulation, rng: np.random.Generator) -> Outcome:
        """The hooks in order; a shared ground contact of a craft whose loaded part tipped is
        renamed ``physics.support.tipped`` (it fails either way)."""
        try:
            return super().run(sim, rng)
        except _Stop as stop:
            if stop.failure.code != "physics.ground_contact":
                raise
            self._sample_tilts(sim)
            tipped = self._tipped()
            if tipped is None:
                raise
            part, tilt = tipped
            failure = stop.failure
            touched = failure.details.get("part")
            raise _Stop(
                Failure(
                    code="physics.support.tipped",
                    message=(
                        f"Under {self.force_n:g} N pushed down on the top of "
                        f"{', '.join(repr(n) for n in self.loaded)}, '{part}' tilted "
                        f"{tilt:.0f} degrees (more than {self.max_tilt_deg:g}) and '{touched}' "
                        f"touched the ground at t = {sim.time_s:.2f} s: the craft tipped over. "
                        f"Spread the supports (legs, panels) out under the loaded parts, to "
                        f"their corners; a single support off the centre or a narrow base "
                        f"cannot carry the load."
                    ),
                    location=failure.location,
                    details={
                        **failure.details,
                        "shared_code": failure.code,
                        "tipped_part": part,
                        "tilt_deg": round(tilt, 3),
                    },
                )
            ) from None

    def evaluate(self, sim: Simulation) -> Outcome:
        if sim.steps % sim.limits.check_every:  # the final pose, when it was not sampled
            moves = sim.positions(self.names) - self.initial
            np.maximum(self.worst, np.linalg.norm(moves, axis=1), out=self.worst)
            self.craft_worst = max(self.craft_worst, float(np.linalg.norm(moves.mean(axis=0))))
            self._sample_tilts(sim)
        worst_index = int(np.argmax(self.worst))
        worst_part = self.names[worst_index]
        measurements: dict[str, Any] = {
            "force_n": self.force_n,
            "loaded_parts": self.loaded,
            "load_points_mm": {name: [round(v, 3) for v in top] for name, top in self.tops.items()},
            "max_displacement_m": round(float(self.worst[worst_index]), 5),
            "craft_displacement_m": round(self.craft_worst, 5),
            "displacement_m": {
                name: round(float(value), 5)
                for name, value in zip(self.names, self.worst, strict=True)
            },
        }
        moved = float(self.worst[worst_index])
        if moved >= self.max_displacement_m or self.craft_worst >= self.max_displacement_m:
            tipped = self._tipped()
            if tipped is not None:
                part, tilt = tipped
                return Outcome(
                    ok=False,
                    code="physics.support.tipped",
                    message=(
                        f"Under {self.force_n:g} N pushed down on the top of "
                        f"{', '.join(repr(n) for n in self.loaded)}, '{part}' tilted "
                        f"{tilt:.0f} degrees (more than {self.max_tilt_deg:g}) and "
                        f"'{worst_part}' moved {moved * 100:.1f} cm (at most "
                        f"{self.max_displacement_m * 100:g} cm allowed): the craft tipped over. "
                        f"Spread the supports (legs, panels) out under the loaded parts, to "
                        f"their corners; a single support off the centre or a narrow base "
                        f"cannot carry the load."
                    ),
                    measurements={**measurements, "tipped_part": part, "tilt_deg": round(tilt, 3)},
                )
            return Outcome(
                ok=False,
                code="physics.support.moved",
                message=(
                    f"Under {self.force_n:g} N pushed down on the top of "
                    f"{', '.join(repr(n) for n in self.loaded)}, '{worst_part}' moved "
                    f"{moved * 100:.1f} cm (the craft {self.craft_worst * 100:.1f} cm; at most "
                    f"{self.max_displacement_m * 100:g} cm allowed): the craft tips, slides or "
                    f"gives way. Put supports (legs, panels) under the loaded parts, spread them "
                    f"to the corners, and fix loose parts (FIXED)."
                ),
                measurements=measurements,
            )
        return Outcome(ok=True, measurements=measurements)


SupportTest.description = SupportTest().describe()  # with the default options

function_tests.register("support.v1", SupportTest)
