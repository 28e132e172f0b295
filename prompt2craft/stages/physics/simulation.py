"""The simulation of a craft under a function test, and the failure conditions every test shares.

Every function test runs through ``Simulation.step``, which watches the conditions shared by all
tests (paper, "Physics simulation"), in this order of precedence:

1. ``physics.unstable``: the simulation diverged (MuJoCo's bad-qacc/qpos/qvel warnings,
   non-finite state, or a speed above ``FailureLimits.max_speed_m_s``). Automatic reset is
   disabled in the model, so divergence is never silently hidden; it is never a pass and never
   an ordinary functional failure.
2. ``physics.separated``: two parts joined by a NON_FIXED connection (fixed ones are one rigid
   body) are farther apart than ``FailureLimits.separation_mm`` (craft scale) at a check (the
   distance between their real geoms; contacts count as 0), or one has moved relative to the
   other by more than ``FailureLimits.slide_mm``: a part sliding along its partner's face stays
   at distance 0, so the gap alone never sees it. Relative motion is measured from the pose at
   t = 0, in the partner's frame (see ``_check_separation``).
3. ``physics.ground_contact``: a part that was not touching the ground at the start (farther
   than ``FailureLimits.ground_mm``) touches it later.

Every reference is taken at t = 0 (which parts touch the ground, where each connected part sits
relative to its partner), before the first step, so settling is watched like the rest of the
run. The conditions are checked after the first step and then every
``FailureLimits.check_every`` steps (50 ms at 500 Hz): a
divergence is caught within a few steps, a part that tips or falls stays on the ground far
longer than that. A shared failure ends the run (``_Stop``); the physics stage
(``physics.stage.run_function_test``) turns it into the result. The tests themselves are
``physics.function_test.FunctionTest`` subclasses or plain functions that drive a ``Simulation``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from prompt2craft.model.reports import Failure

if TYPE_CHECKING:
    import mujoco
    from numpy.typing import ArrayLike

    from prompt2craft.model.rules import Rule
    from prompt2craft.stages.physics.mujoco_model import CraftModel


@dataclass(frozen=True)
class FailureLimits:
    """Thresholds of the shared failure conditions.

    Attributes:
        separation_mm: Two NON_FIXED-connected parts farther apart than this (craft scale, mm)
            have separated.
        slide_mm: Two NON_FIXED-connected parts whose relative position moved more than this
            since t = 0 (craft scale, mm) have separated, even while touching: the smaller of
            the two centre displacements, each part's centre in its partner's frame, so a wheel
            or an axle turning about its own axis does not count, sliding along a face does.
            For a part inserted in a hole, motion along the hole's axis is left out (an axle
            slides between its wheels; leaving the hole is the gap's to see). Above the hole
            clearance (0.5 mm): the templates' axles settle by at most 0.71 mm.
        ground_mm: A part within this distance of the ground at the start touches it (mm,
            craft scale).
        max_speed_m_s: Any body faster than this (simulation scale) means divergence.
        check_every: Steps between checks of the shared conditions (25 steps = 50 ms at
            500 Hz); held forces are re-aimed and tests sample at the same rate.
    """

    separation_mm: float = 2.0
    slide_mm: float = 2.0
    ground_mm: float = 0.5
    max_speed_m_s: float = 100.0
    check_every: int = 25

    def rules(self) -> tuple[Rule, ...]:
        """The failure conditions every function test shares, with these thresholds."""
        from prompt2craft.model.rules import Rule

        return (
            Rule(
                ("physics.separated",),
                "In every test, measured from the start: two parts joined by a NON_FIXED "
                f"connection must stay within {self.separation_mm:g} mm of each other and "
                f"neither may move more than {self.slide_mm:g} mm relative to the other (turning "
                "about its own axis and sliding along its hole's axis excepted), or they have "
                "separated (physics.separated).",
            ),
            Rule(
                ("physics.ground_contact",),
                f"In every test: a part farther than {self.ground_mm:g} mm from the ground at "
                "the start must never touch it (physics.ground_contact).",
            ),
            Rule(
                ("physics.unstable",),
                "A simulation that diverges (a part faster than "
                f"{self.max_speed_m_s:g} m/s in simulation) fails physics.unstable: avoid "
                "parts wedged into each other and tiny parts between heavy ones.",
            ),
        )


class _Stop(Exception):
    """Raised inside ``Simulation.step`` to end a run on a shared failure."""

    def __init__(self, failure: Failure) -> None:
        super().__init__(failure.message)
        self.failure = failure


@dataclass
class Simulation:
    """A compiled craft model, its state and the shared failure monitors.

    Lengths in the API are in simulation metres unless a name ends in ``_mm`` (craft scale).
    """

    craft: CraftModel
    data: mujoco.MjData
    limits: FailureLimits = field(default_factory=FailureLimits)
    steps: int = 0
    _grounded: dict[str, bool] = field(default_factory=dict)
    _offsets: dict[str, np.ndarray] = field(default_factory=dict)
    _pairs: list[tuple[str, str]] = field(default_factory=list)
    _part_of_geom: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    _part_names: list[str] = field(default_factory=list)
    _ungrounded: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    _held: list[tuple[str, np.ndarray, np.ndarray | None]] = field(default_factory=list)
    _body_ids: dict[str, int] = field(default_factory=dict)
    _positions_of: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]] = field(
        default_factory=dict, repr=False
    )
    _pushed: bool = False
    _floor_id: int = -1
    _late_geom: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool), repr=False)
    # Per-step fast paths, set in __post_init__ (see ``step``; no behaviour of their own).
    _mj_step: Any = field(default=None, repr=False)
    _model: Any = field(default=None, repr=False)
    _warning_kinds: tuple[tuple[str, int], ...] = field(default=(), repr=False)
    _pair_checks: list[tuple[str, str, int, list[tuple[int, int]]]] = field(
        default_factory=list, repr=False
    )
    _pair_rest: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 3)), repr=False)
    _pair_free: np.ndarray = field(default_factory=lambda: np.zeros((0, 1, 3)), repr=False)

    def __post_init__(self) -> None:
        import mujoco

        from prompt2craft.stages.physics.mujoco_model import group_center_mm

        assembly = self.craft.assembly
        for group in self.craft.groups:  # a body sits at its group's bounding-box centre
            center = group_center_mm([assembly.part(name) for name in group])
            for name in group:
                offset_mm = np.array(assembly.part(name).center_mm) - center
                self._offsets[name] = np.array([self.craft.to_m(v) for v in offset_mm])
        floor = self.craft.floor_geom_id
        ground_m = self.craft.to_m(self.limits.ground_mm)
        for part, geoms in self.craft.floor_geoms.items():
            distance = min(
                mujoco.mj_geomDistance(self.craft.model, self.data, g, floor, 1.0, None)
                for g in geoms
            )
            self._grounded[part] = distance <= ground_m
        # geom id -> index of its part (-1: floor, pegs, …), for vectorised contact checks
        self._part_names = list(self.craft.part_geoms)
        self._part_of_geom = np.full(self.model.ngeom, -1, dtype=int)
        for index, part in enumerate(self._part_names):
            self._part_of_geom[self.craft.part_geoms[part]] = index
            self._part_of_geom[self.craft.floor_geoms[part]] = index
        self._ungrounded = np.array([not self._grounded[p] for p in self._part_names] + [False])
        self._floor_id = floor
        # geom id -> it belongs to a part that was not on the ground at t = 0 (the floor: no)
        self._late_geom = self._ungrounded[self._part_of_geom]
        self._late_geom[floor] = False
        bodies = {part: self.craft.body_of_part[part] for part in self.craft.part_geoms}
        self._pairs = sorted(
            {
                (c.part, c.to_part)
                for c in self.craft.assembly.connections
                if not c.fixed and bodies.get(c.part) != bodies.get(c.to_part)
            }
        )
        # Fast paths of ``step`` and the checks, computed once (the per-step Python time is what
        # the physics benchmark's overhead measures): the step function and model without a
        # per-step import or property, the warning indices, and for each NON_FIXED pair its
        # key in the contact test and every (geom, geom) pair to measure.
        self._mj_step = mujoco.mj_step
        self._model = self.craft.model
        self._warning_kinds = tuple(
            (name, int(kind))
            for name, kind in (
                ("acceleration", mujoco.mjtWarning.mjWARN_BADQACC),
                ("position", mujoco.mjtWarning.mjWARN_BADQPOS),
                ("velocity", mujoco.mjtWarning.mjWARN_BADQVEL),
            )
        )
        count = len(self._part_names) + 1
        self._pair_checks = []
        for first, second in self._pairs:
            i, j = self._part_names.index(first), self._part_names.index(second)
            geom_pairs = [
                (a, b) for a in self.craft.part_geoms[first] for b in self.craft.part_geoms[second]
            ]
            self._pair_checks.append((first, second, min(i, j) * count + max(i, j), geom_pairs))
        # An INSERTED pair may slide along its hole's axis (an axle between its wheels): that
        # component is left out of the relative motion; leaving the hole is the gap check's.
        inserted = {}
        for c in self.craft.assembly.connections:
            if c.fixed or str(c.contact_type.value) != "Inserted":
                continue
            for holder, other in ((c.to_part, c.part), (c.part, c.to_part)):
                for hole in assembly.part(holder).holes:
                    if hole.inserted_part == other:
                        inserted[tuple(sorted((c.part, c.to_part)))] = hole.axis
        self._pair_free = np.ones((len(self._pairs), 1, 3))
        for index, pair in enumerate(self._pairs):
            axis = inserted.get(tuple(sorted(pair)))
            if axis is not None:
                self._pair_free[index, 0, axis] = 0.0  # bodies start aligned with the world
        self._pair_rest = self._relative_centres()

    # ------------------------------------------------------------------ reading the state

    @property
    def model(self) -> mujoco.MjModel:
        """The compiled MuJoCo model."""
        return self.craft.model

    @property
    def time_s(self) -> float:
        """Simulated time (s)."""
        return float(self.data.time)

    def body_id(self, part: str) -> int:
        """The MuJoCo body id of the rigid body that holds ``part``."""
        body = self._body_ids.get(part)
        if body is None:
            body = self._body_ids[part] = self.craft.body_id(part)
        return body

    def position(self, part: str) -> np.ndarray:
        """World position (m) of the centre of ``part``'s bounding box, as it moves."""
        body = self.body_id(part)
        return np.array(self.data.xpos[body]) + self.rotation_matrix(part) @ self._offsets[part]

    def positions(self, parts: list[str]) -> np.ndarray:
        """World positions (m, one row per part) of the centres of ``parts``, vectorised."""
        key = tuple(parts)
        found = self._positions_of.get(key)
        if found is None:  # the body ids and offsets of a list of parts, found once
            bodies = np.array([self.body_id(part) for part in parts], dtype=int)
            offsets = np.array([self._offsets[part] for part in parts]).reshape(-1, 3)
            found = self._positions_of[key] = (bodies, offsets)
        bodies, offsets = found
        rotations = self.data.xmat[bodies].reshape(-1, 3, 3)
        # einsum, not matmul: matmul sums in another order (not bit-identical)
        return self.data.xpos[bodies] + np.einsum("nij,nj->ni", rotations, offsets)

    def part_point(self, part: str, local_mm: Iterable[float]) -> np.ndarray:
        """World position (m) of a point given relative to ``part``'s centre at the start
        (craft frame, mm), as the part moves; e.g. ``(0, 0, ez / 2)`` is its top face centre."""
        return self.part_point_m(part, np.array([self.craft.to_m(v) for v in local_mm]))

    def body_position(self, part: str) -> np.ndarray:
        """World position (m) of the centre of mass of the body holding ``part``."""
        return np.array(self.data.xipos[self.body_id(part)])

    def angular_velocity(self, part: str) -> np.ndarray:
        """World-frame angular velocity (rad/s) of the body holding ``part``."""
        import mujoco

        velocity = np.zeros(6)
        mujoco.mj_objectVelocity(
            self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, self.body_id(part), velocity, 0
        )
        return velocity[:3]

    def rotation_matrix(self, part: str) -> np.ndarray:
        """World orientation (3 x 3) of the body holding ``part``."""
        return np.array(self.data.xmat[self.body_id(part)]).reshape(3, 3)

    # ------------------------------------------------------------------ acting

    def apply_force(self, part: str, force_n: ArrayLike, point_m: ArrayLike | None = None) -> None:
        """Add a world-frame force (N) on the body of ``part`` at ``point_m`` (default: its
        centre of mass) for the next step only (call it before every step to keep pushing; see
        ``hold_force`` for a cheaper constant push)."""
        import mujoco

        body = self.body_id(part)
        point = self.data.xipos[body] if point_m is None else np.asarray(point_m, dtype=float)
        mujoco.mj_applyFT(
            self.model,
            self.data,
            np.asarray(force_n, dtype=float),
            np.zeros(3),
            point,
            body,
            self.data.qfrc_applied,
        )
        self._pushed = True

    def hold_force(
        self, part: str, force_n: ArrayLike, local_mm: Iterable[float] | None = None
    ) -> None:
        """Push the body of ``part`` with a constant world-frame force (N) from now on, at a
        point fixed to the part (``local_mm`` from its centre at the start, craft mm; default:
        its body's centre of mass). The point follows the part; it is re-aimed every
        ``FailureLimits.check_every`` steps. ``release_forces`` stops every held force."""
        local = None if local_mm is None else np.array([self.craft.to_m(v) for v in local_mm])
        self._held.append((part, np.asarray(force_n, dtype=float), local))
        self._aim_held_forces()

    def release_forces(self) -> None:
        """Stop every force started with ``hold_force``."""
        self._held.clear()
        self.data.xfrc_applied[:] = 0.0

    def _aim_held_forces(self) -> None:
        self.data.xfrc_applied[:] = 0.0
        for part, force, local in self._held:
            body = self.body_id(part)
            torque = np.zeros(3)
            if local is not None:
                # part_point_m(part, local), with the rotation read once (the same arithmetic)
                rotation = self.data.xmat[body].reshape(3, 3)
                point = self.data.xpos[body] + rotation @ self._offsets[part] + rotation @ local
                x, y, z = point - self.data.xipos[body]
                fx, fy, fz = force  # r x F, written out: numpy.cross costs more than the step
                torque = np.array([y * fz - z * fy, z * fx - x * fz, x * fy - y * fx])
            self.data.xfrc_applied[body, :3] += force
            self.data.xfrc_applied[body, 3:] += torque

    def part_point_m(self, part: str, local_m: np.ndarray) -> np.ndarray:
        """World position (m) of a point given in metres relative to ``part``'s centre at the
        start, as the part moves."""
        return self.position(part) + self.rotation_matrix(part) @ local_m

    def step(self) -> None:
        """Advance one timestep; every ``check_every`` steps check the shared failure
        conditions and re-aim held forces.

        Raises:
            _Stop: internally, on a shared failure (the runner turns it into the result).
        """
        self._mj_step(self._model, self.data)
        if self._pushed:
            self.data.qfrc_applied[:] = 0.0
            self._pushed = False
        self.steps += 1
        if self.steps % self.limits.check_every == 0 or self.steps == 1:
            self._check_stable()
            self._check_ground()
            self._check_separation()
            if self._held:
                self._aim_held_forces()

    def run(self, seconds: float, each_step: Callable[[Simulation], None] | None = None) -> None:
        """Step for ``seconds`` of simulated time, calling ``each_step(sim)`` before each step."""
        for _ in range(max(0, round(seconds / self.model.opt.timestep))):
            if each_step is not None:
                each_step(self)
            self.step()

    # ------------------------------------------------------------------ shared failures

    def _check_stable(self) -> None:
        counts = self.data.warning.number
        bad = [name for name, kind in self._warning_kinds if counts[kind] > 0]
        speed = float(np.abs(self.data.qvel).max()) if self._model.nv else 0.0
        if bad or not np.isfinite(self.data.qpos).all() or speed > self.limits.max_speed_m_s:
            reason = (
                f"MuJoCo reported a bad {' and '.join(bad)}"
                if bad
                else f"a speed of {speed:.3g} m/s (limit {self.limits.max_speed_m_s:g})"
                if math.isfinite(speed)
                else "non-finite positions"
            )
            part = self._fastest_part()
            fastest = f"; fastest: '{part}'" if part is not None else ""
            suspects = (
                f"'{part}' and the parts inserted into or pressed against it"
                if part is not None
                else "parts inserted or pressed together"
            )
            raise _Stop(
                Failure(
                    code="physics.unstable",
                    message=(
                        f"The simulation became unstable at t = {self.time_s:.3f} s ({reason}"
                        f"{fastest}): the craft could not be judged. This usually means parts "
                        f"were placed interpenetrating or jammed; check the sizes and clearances "
                        f"of {suspects}."
                    ),
                    location=f"part '{part}'" if part is not None else None,
                    details={"time_s": self.time_s, "reason": reason, "part": part},
                )
            )

    def _fastest_part(self) -> str | None:
        """The part whose body moves fastest now (one with a non-finite position or speed
        first): where a divergence shows, named in ``physics.unstable``."""
        if not self._part_names:
            return None
        bodies = [self.body_id(part) for part in self._part_names]
        speeds = np.linalg.norm(self.data.cvel[bodies, 3:], axis=1)
        finite = np.isfinite(self.data.xpos[bodies]).all(axis=1) & np.isfinite(speeds)
        return self._part_names[int(np.argmax(np.where(finite, speeds, np.inf)))]

    def _check_ground(self) -> None:
        ncon = self.data.ncon
        if not ncon:
            return
        contacts = self.data.contact
        pairs = contacts.geom[:ncon]
        floor, late = self._floor_id, self._late_geom
        # contacts of the floor with a geom of a part that was clear of the ground at t = 0,
        # in contact order; the exclusion flags (in a gap, no force) only read when one is
        hit = ((pairs[:, 0] == floor) & late[pairs[:, 1]]) | (
            (pairs[:, 1] == floor) & late[pairs[:, 0]]
        )
        if not hit.any():
            return
        hit &= contacts.exclude[:ncon] == 0
        found = np.flatnonzero(hit)
        if found.size:
            first, second = pairs[int(found[0])]
            other = int(second if first == floor else first)
            part = self._part_names[int(self._part_of_geom[other])]
            raise _Stop(
                Failure(
                    code="physics.ground_contact",
                    message=(
                        f"'{part}' did not touch the ground at the start but touched it at "
                        f"t = {self.time_s:.2f} s: the craft sagged, tipped or fell apart. "
                        f"Only the parts meant to stand on the ground (legs, wheels, the "
                        f"bottom of the craft) may touch it: make the supports long enough to "
                        f"hold '{part}' clear, put them under the craft's weight, and make the "
                        f"parts that hang from others FIXED."
                    ),
                    location=f"part '{part}'",
                    details={"part": part, "time_s": self.time_s},
                )
            )

    def _relative_centres(self) -> np.ndarray:
        """For each NON_FIXED pair (first, second): first's centre in second's body frame and
        second's centre in first's body frame (m), shape (pairs, 2, 3)."""
        if not self._pairs:
            return np.zeros((0, 2, 3))
        rows = []
        for first, second in self._pairs:
            a, b = self.position(first), self.position(second)
            ra, rb = self.rotation_matrix(first), self.rotation_matrix(second)
            pa, pb = self.data.xpos[self.body_id(first)], self.data.xpos[self.body_id(second)]
            rows.append((rb.T @ (a - pb), ra.T @ (b - pa)))
        return np.array(rows)

    def _relative_moves(self) -> np.ndarray:
        shifts = (self._relative_centres() - self._pair_rest) * self._pair_free
        return np.linalg.norm(shifts, axis=2).min(axis=1)

    def relative_motion_mm(self) -> dict[tuple[str, str], float]:
        """How far (craft mm) each NON_FIXED pair has moved relative to each other since t = 0:
        the smaller of the two centre displacements, each in the partner's frame (for a part
        inserted in a hole, not counting motion along the hole's axis)."""
        moved = self._relative_moves()
        return {
            pair: float(self.craft.to_mm(float(value)))
            for pair, value in zip(self._pairs, moved, strict=True)
        }

    def _check_separation(self) -> None:
        import mujoco

        if not self._pairs:
            return
        slide = self.craft.to_m(self.limits.slide_mm)
        moved = self._relative_moves()
        worst = int(np.argmax(moved))
        if moved[worst] > slide:
            first, second = self._pairs[worst]
            moved_mm = self.craft.to_mm(float(moved[worst]))
            raise _Stop(
                Failure(
                    code="physics.separated",
                    message=(
                        f"'{first}' moved {moved_mm:.1f} mm relative to '{second}' by "
                        f"t = {self.time_s:.2f} s (more than {self.limits.slide_mm:g} mm at "
                        f"craft scale; they slid apart even if still touching): a NON_FIXED "
                        f"connection only holds by shape. Make the joint FIXED, or hold the "
                        f"part in a hole or between other parts so it cannot slide off."
                    ),
                    location=f"parts '{first}' and '{second}'",
                    details={
                        "parts": [first, second],
                        "relative_motion_mm": round(moved_mm, 3),
                        "time_s": self.time_s,
                    },
                )
            )
        ncon = self.data.ncon
        contacts = self.data.contact
        touching: set[int] = set()
        if ncon:
            active = contacts.exclude[:ncon] == 0
            parts = self._part_of_geom[contacts.geom[:ncon][active]]  # -1: floor, pegs, ...
            low, high = np.minimum(parts[:, 0], parts[:, 1]), np.maximum(parts[:, 0], parts[:, 1])
            touching = set((low * (len(self._part_names) + 1) + high)[low >= 0].tolist())
        limit = self.craft.to_m(self.limits.separation_mm)
        for first, second, key, geoms in self._pair_checks:
            if key in touching:
                continue
            # Any geom pair within the limit clears the pair: stop there, trying first the pair
            # that cleared it last time (the smallest distance is only needed for a failure).
            distance = math.inf
            for position, (a, b) in enumerate(geoms):
                gap = mujoco.mj_geomDistance(self._model, self.data, a, b, limit * 1.01, None)
                distance = min(distance, gap)
                if gap <= limit:
                    if position:
                        geoms.insert(0, geoms.pop(position))
                    break
            if distance > limit:
                gap_mm = self.craft.to_mm(distance)
                raise _Stop(
                    Failure(
                        code="physics.separated",
                        message=(
                            f"'{first}' separated from '{second}' at t = {self.time_s:.2f} s "
                            f"(more than {self.limits.separation_mm:g} mm apart at craft scale): "
                            f"a NON_FIXED connection only holds by shape. Make the joint FIXED, "
                            f"or hold the part in a hole so it cannot come off."
                        ),
                        location=f"parts '{first}' and '{second}'",
                        details={
                            "parts": [first, second],
                            "gap_mm": round(gap_mm, 3),
                            "time_s": self.time_s,
                        },
                    )
                )
