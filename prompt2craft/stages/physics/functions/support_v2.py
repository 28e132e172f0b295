"""The ``support.v2`` function test: loads in turn over the whole top face, edges included.

A stricter test than the paper's ``support.v1`` (one load near the centre of each function
part's top, so a craft balanced on one central leg, or a hammer standing on its handle, passes).
Here the load walks over the top face: its centre, then points near its edges and corners, each
with a small outward push, as people lean on a table's edge.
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
    in_simulation,
)
from prompt2craft.stages.physics.simulation import Simulation

# Load points as fractions of the half extents (x, y): the centre, then around the rim.
_POINTS = ((0, 0), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))


class SupportEdgeTest(FunctionTest):
    """Edge loads: a force walks over the top face of every function part; nothing may move.

    Setup: the craft stands on flat ground; for ``settle_s`` nothing pushes. Then a force of
    ``force_n`` newtons down plus ``lateral`` times that sideways acts on the top face of every
    ``exec_function`` part, at one point at a time, each for ``hold_s``: the face's centre, then
    the eight points near its edges and corners, ``inset`` (10 %) of the face's size in from
    each edge (the midpoints of the four edges and the four corners, going round). At an edge
    or corner point the sideways push points outwards (away from the face's centre); at the
    centre, in a seeded random direction. Each point is moved by a seeded random offset of up to
    ``jitter_mm`` (craft scale) in X and Y. Loaded parts are loaded at the same time, each at
    its own point of the same index.
    Success: from the first step (settling included), every part stays within
    ``max_displacement_m`` (simulation scale: 1 cm) of where it started; positions are sampled
    every 10 ms and the run stops at the first part that moved too far.
    Failures, by what the part that moved most did: ``physics.support.tipped`` (its body turned
    more than ``max_tilt_deg`` away from upright: the craft tips over an edge or a narrow base),
    ``physics.support.slid`` (it moved mostly sideways without tipping: it slides on the ground
    or off its support), ``physics.support.gave_way`` (it moved mostly down: a part that is not
    held drops or sinks).
    """

    name = "support"

    def __init__(
        self,
        *,
        force_n: float = 500.0,
        lateral: float = 0.1,
        inset: float = 0.1,
        settle_s: float = 0.2,
        hold_s: float = 0.25,
        max_displacement_m: float = 0.01,
        max_tilt_deg: float = 0.2,
        jitter_mm: float = 2.0,
    ) -> None:
        self.force_n = force_n
        self.lateral = lateral
        self.inset = inset
        self.settle_s = settle_s
        self.hold_s = hold_s
        self.max_displacement_m = max_displacement_m
        self.max_tilt_deg = max_tilt_deg
        self.jitter_mm = jitter_mm
        self.duration_s = settle_s + hold_s * len(_POINTS)

    def describe(self) -> str:
        """The prompt's sentence, with this test's force and displacement limit."""
        return (
            f"A downward force of {self.force_n:g} N, with a small sideways push, is moved over "
            "the top surfaces of the parts with exec_function true: their centres, then points "
            "near their edges and corners; every part must move less than "
            f"{self.max_displacement_m * 100:g} cm (in simulation, where the craft is scaled "
            "x10), so the supports (legs, panels) must reach out under the corners, not stand "
            "only in the middle."
        )

    def rules(self, *, scale: float = 10.0) -> tuple[Rule, ...]:
        """The walking edge load and the displacement limit, with this test's options."""
        return (
            Rule(
                (),
                f"Support test: the craft stands on the ground; after {self.settle_s:g} s a "
                f"force of {self.force_n:g} N down plus {self.lateral:g} x that sideways "
                "pushes on the top face of every loaded part, at one point at a time for "
                f"{self.hold_s:g} s each: the centre, then the four edge midpoints and the four "
                f"corners, {self.inset:.0%} of the face's size in from its edges (sideways "
                f"outwards), each moved by a random offset of up to {self.jitter_mm:g} mm. The "
                "supports (legs, panels) must reach out under the corners.",
            ),
            Rule(
                ("physics.support.tipped", "physics.support.slid", "physics.support.gave_way"),
                "Support: every part must stay within "
                f"{in_simulation(self.max_displacement_m, scale)} of where it was at the "
                "start, settling included; the part that moved most names the failure: "
                f"physics.support.tipped (it turned more than {self.max_tilt_deg:g} degrees), "
                "physics.support.slid (mostly sideways), physics.support.gave_way (mostly "
                "down).",
            ),
        )

    def loaded_parts(self, sim: Simulation) -> list[str]:
        """The parts loaded, in plan order: those with ``exec_function`` true. A stricter version
        overrides this rule."""
        return [part.name for part in sim.craft.assembly if part.exec_function]

    def initialize(self, sim: Simulation, rng: np.random.Generator) -> None:
        assembly = sim.craft.assembly
        self.loaded = self.loaded_parts(sim)
        self.loads: dict[str, list[tuple[tuple[float, float, float], np.ndarray]]] = {}
        for name in self.loaded:
            ex, ey, ez = assembly.part(name).extents_mm
            reach_x, reach_y = ex / 2 * (1 - 2 * self.inset), ey / 2 * (1 - 2 * self.inset)
            angle = float(rng.uniform(0.0, 2 * math.pi))
            points = []
            for fx, fy in _POINTS:
                dx, dy = rng.uniform(-1.0, 1.0, 2) * self.jitter_mm
                x = float(np.clip(fx * reach_x + dx, -ex / 2, ex / 2))
                y = float(np.clip(fy * reach_y + dy, -ey / 2, ey / 2))
                side = np.array([fx, fy], dtype=float)
                side = (
                    side / np.linalg.norm(side)
                    if side.any()
                    else np.array([math.cos(angle), math.sin(angle)])
                )
                force = np.array([*(self.lateral * self.force_n * side), -self.force_n])
                points.append(((x, y, ez / 2), force))
            self.loads[name] = points
        self.names = assembly.names
        self.start = sim.positions(self.names)
        self.start_up = {name: sim.rotation_matrix(name)[:, 2].copy() for name in self.names}
        self.worst = np.zeros(len(self.names))
        self.worst_move = np.zeros((len(self.names), 3))
        self.phase = -1
        self.failed_at: float | None = None

    def before_step(self, sim: Simulation, rng: np.random.Generator) -> None:
        phase = (
            int((sim.time_s - self.settle_s) // self.hold_s) if sim.time_s >= self.settle_s else -1
        )
        phase = min(phase, len(_POINTS) - 1)
        if phase != self.phase:
            self.phase = phase
            sim.release_forces()
            if phase >= 0:
                for name in self.loaded:
                    point, force = self.loads[name][phase]
                    sim.hold_force(name, force, point)

    def after_step(self, sim: Simulation) -> None:
        if sim.steps % 5:  # every 10 ms at 500 Hz
            return
        moves = sim.positions(self.names) - self.start
        lengths = np.linalg.norm(moves, axis=1)
        grew = lengths > self.worst
        self.worst[grew] = lengths[grew]
        self.worst_move[grew] = moves[grew]
        if self.failed_at is None and float(self.worst.max()) >= self.max_displacement_m:
            self.failed_at = sim.time_s
            self.failed_phase = self.phase

    def run(self, sim: Simulation, rng: np.random.Generator) -> Outcome:
        """The hooks in order, stopping at the first part that moved too far (before a tipping
        craft reaches the ground, so the verdict names the tipping, not the fall)."""
        self.initialize(sim, rng)
        for _ in range(max(0, round(self.duration_s / sim.model.opt.timestep))):
            self.before_step(sim, rng)
            sim.step()
            self.after_step(sim)
            if self.failed_at is not None:
                break
        return self.evaluate(sim)

    def evaluate(self, sim: Simulation) -> Outcome:
        index = int(np.argmax(self.worst))
        part = self.names[index]
        moved = float(self.worst[index])
        up = sim.rotation_matrix(part)[:, 2]
        tilt = math.degrees(math.acos(min(1.0, max(-1.0, float(up @ self.start_up[part])))))
        move = self.worst_move[index]
        measurements: dict[str, Any] = {
            "force_n": self.force_n,
            "lateral_n": round(self.lateral * self.force_n, 3),
            "loaded_parts": self.loaded,
            "load_points_mm": {
                name: [[round(v, 3) for v in point] for point, _ in loads]
                for name, loads in self.loads.items()
            },
            "max_displacement_m": round(moved, 5),
            "worst_part": part,
            "tilt_deg": round(tilt, 4),
            "displacement_m": {
                name: round(float(value), 5)
                for name, value in zip(self.names, self.worst, strict=True)
            },
        }
        if self.failed_at is None:
            return Outcome(ok=True, measurements=measurements)
        phase = getattr(self, "failed_phase", -1)
        where = (
            "while it settled, before any load"
            if phase < 0
            else "with the load at the centre of the top"
            if phase == 0
            else f"with the load near the {_where(*_POINTS[phase])} of the top"
        )
        measurements["failed_at_s"] = round(self.failed_at, 3)
        measurements["load_point"] = phase
        lead = (
            f"Under {self.force_n:g} N pushed down on "
            f"{', '.join(repr(n) for n in self.loaded)} {where}, '{part}' moved "
            f"{moved * 100:.1f} cm (at most {self.max_displacement_m * 100:g} cm allowed)"
        )
        if tilt > self.max_tilt_deg:
            code, advice = (
                "physics.support.tipped",
                f" and tilted {tilt:.1f} degrees: the craft tips over. Spread the supports "
                f"(legs, panels) out to under the corners of the loaded parts; a single central "
                f"support or a narrow base cannot carry a load near an edge.",
            )
        elif math.hypot(move[0], move[1]) >= abs(move[2]):
            code, advice = (
                "physics.support.slid",
                ": it slid sideways. Stand the craft on its supports, not on a loose part, and "
                "fix resting parts (FIXED).",
            )
        else:
            code, advice = (
                "physics.support.gave_way",
                ": it dropped or sank. Put a support under it or fix it (FIXED) to the parts it "
                "rests against.",
            )
        return Outcome(ok=False, code=code, message=lead + advice, measurements=measurements)


def _where(fx: int, fy: int) -> str:
    names = {(1, 0): "front edge", (-1, 0): "back edge", (0, 1): "left edge", (0, -1): "right edge"}
    if (fx, fy) in names:
        return names[(fx, fy)]
    return f"{'front' if fx > 0 else 'back'}-{'left' if fy > 0 else 'right'} corner"


SupportEdgeTest.description = SupportEdgeTest().describe()  # with the default options

function_tests.register("support.v2", SupportEdgeTest)
