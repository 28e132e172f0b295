"""The ``hit.v3`` function test: ``hit.v2``'s hammer swing, by a real handle, with a real head.

``hit.v2`` (``HitSwingTest``) lets through crafts no user would take for a hammer: a 10 mm tile
as the head, a 250 mm head on a 40 mm stub, a club or a stick with a knob (a head that does not
reach past its handle), a head sliding along its handle in a through hole. It takes the handle
as the part farthest along the connections (once a 10 mm end cap), counts the head's own height
as lever, never asks the head to overhang the handle, and the shared separation check leaves
out sliding along a hole's axis. It also rejects real hammers: a short one, whose swing carries
less than the fixed 104 J, and the paper's own head at mid-handle (25.3° against 25°).

``hit.v3`` (``HitStrictTest``, a subclass of ``HitSwingTest``) swings the craft as v2 does,
with these changes (craft mm, posed assembly at t = 0):

- **the grip part** (the handle) is, among the parts connected to the hit part (directly or
  not, any connection type), the one with the longest own length (a cylinder's length, else its
  longest extent); ties: the farthest along the connections, then the centre farthest from the
  hit part's, then the first name. An end cap or a wedge never outranks a rod. The pivot, lever
  axis and strike face follow from it as in v2;
- **the grip** (the handle's free length: from the pivot to the nearest point of the head,
  along the lever) must be at least the larger of ``min_grip_mm`` and ``min_grip_ratio`` × the
  head's length (its longest extent): ``physics.hit.short_handle``;
- **the strike face** must be at least ``min_face_mm`` on its smaller side
  (``physics.hit.thin_head``: a tile's edge);
- **the overhang**: the strike face must lie at least ``min_overhang_mm`` beyond the handle's
  side in the striking direction (``physics.hit.no_overhang``: a club, a knob on a stick);
- **a flat face**: a cylinder head strikes with its flat end, not its round side
  (``physics.hit.round_face``: a can or drum in line with its handle, a disc on its rim);
- **a head across the handle**: the head (the hit part and what is FIXED to it directly, not
  the handle) reaches at least as far in the striking direction as along the handle
  (``physics.hit.head_along_handle``: a block standing in line on a stick);
- these are decided before anything is simulated (no step is run);
- **the head stays put**: the hit part's centre, in the handle's frame, may move at most
  ``max_slip_mm`` from where it was at t = 0 during the swing, in any direction, along a hole's
  axis included (``physics.hit.head_slid``; a head rigidly fixed to the handle is one body and
  never slides);
- **the energy scales with the craft**: the peg's resistance is ``resistance_n`` ×
  (``lever_mm`` / ``reference_lever_mm``)² (the strike point's distance from the pivot, the
  template's 200 mm for the reference): swung at a fixed angular speed, the craft's energy
  grows with the square of its lever, so the energy needed does too and a short hammer is asked
  what the template is asked;
- **the glance bound** ``max_glance_deg`` is 30° (v2: 25°), so a head at mid-handle (25.3°)
  passes; furniture swung by a leg still glances (38-57°).
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING, Any

import numpy as np

from prompt2craft.model.assembly import Assembly, PosedPart
from prompt2craft.model.rules import Rule
from prompt2craft.stages.physics.functions.base import Outcome, function_tests
from prompt2craft.stages.physics.functions.hit_v2 import _LABELS, HitSwingTest
from prompt2craft.stages.physics.simulation import Simulation

if TYPE_CHECKING:
    import mujoco

    from prompt2craft.stages.physics.mujoco_model import SpecParts

_DIRECTION_OF = {label: key for key, label in _LABELS.items()}


def own_length_mm(part: PosedPart) -> float:
    """A part's own length: a cylinder's length along its axis, else its longest extent."""
    length = part.length_mm
    return float(length if length is not None else max(part.extents_mm))


def grip_part(assembly: Assembly, hit: str) -> str | None:
    """The handle: the part connected to ``hit`` (directly or through others) with the longest
    own length; ties: the farthest along the connections, then the centre farthest from
    ``hit``'s, then the first name. None when ``hit`` is connected to nothing."""
    distance = assembly.hops(hit)
    centre = np.asarray(assembly.part(hit).center_mm, dtype=float)
    ranked = [
        (
            -round(own_length_mm(assembly.part(name)), 6),
            -steps,
            -round(float(np.linalg.norm(np.asarray(assembly.part(name).center_mm) - centre)), 6),
            name,
        )
        for name, steps in distance.items()
        if name != hit
    ]
    return min(ranked)[3] if ranked else None


def _corners(part: PosedPart) -> np.ndarray:
    return np.array(list(itertools.product(*zip(part.min_mm, part.max_mm, strict=True))))


class HitStrictTest(HitSwingTest):
    """A hammer swing (``hit.v2``) by a real handle with a head that overhangs it and stays put.

    Setup as ``hit.v2`` (``HitSwingTest``), but the handle is the grip part (the longest part
    connected to the hit part, see ``grip_part``) and the peg's resistance scales with the
    lever's square (``resistance_n`` × (``lever_mm`` / ``reference_lever_mm``)²). Before
    simulating: the grip (pivot to the head along the lever) at least ``min_grip_mm`` and
    ``min_grip_ratio`` × the head's longest extent (``physics.hit.short_handle``); the strike
    face at least ``min_face_mm`` on its smaller side (``physics.hit.thin_head``); the strike
    face at least ``min_overhang_mm`` beyond the handle's side (``physics.hit.no_overhang``).
    During the swing the hit part may move at most ``max_slip_mm`` relative to the handle
    (``physics.hit.head_slid``). Then v2's verdicts with ``max_glance_deg`` = 30 by default:
    ``physics.hit.no_handle``, ``swing_missed``, ``glancing_blow``, ``weak_blow``.
    """

    name = "hit"

    def __init__(
        self,
        *,
        min_grip_mm: float = 60.0,
        min_grip_ratio: float = 0.5,
        min_face_mm: float = 20.0,
        min_overhang_mm: float = 25.0,
        max_slip_mm: float = 2.0,
        reference_lever_mm: float = 200.0,
        swing_speed_rad_s: float = 3.0,
        swing_angle_deg: float = 20.0,
        follow_s: float = 0.4,
        peg_length_mm: float = 40.0,
        peg_exposed: float = 0.75,
        clearance_mm: float = 0.5,
        resistance_n: float = 400.0,
        min_insertion: float = 0.9,
        max_glance_deg: float = 30.0,
    ) -> None:
        super().__init__(
            swing_speed_rad_s=swing_speed_rad_s,
            swing_angle_deg=swing_angle_deg,
            follow_s=follow_s,
            peg_length_mm=peg_length_mm,
            peg_exposed=peg_exposed,
            clearance_mm=clearance_mm,
            resistance_n=resistance_n,
            min_insertion=min_insertion,
            max_glance_deg=max_glance_deg,
        )
        self.min_grip_mm = min_grip_mm
        self.min_grip_ratio = min_grip_ratio
        self.min_face_mm = min_face_mm
        self.min_overhang_mm = min_overhang_mm
        self.max_slip_mm = max_slip_mm
        self.reference_lever_mm = reference_lever_mm
        self.reference_resistance_n = resistance_n
        self.geometry_failure: Outcome | None = None
        self.geometry_measurements: dict[str, Any] = {}

    def describe(self) -> str:
        """The prompt's sentence, with this test's bounds."""
        return (
            "The craft is gripped at the far end of its handle (the longest part connected to "
            "the part with exec_function true) and swung about that end like a hammer onto a "
            "peg. The handle must be free for at least "
            f"{self.min_grip_mm:g} mm (and {self.min_grip_ratio:g} times the head's length) "
            "before the head; the part with exec_function true is the head: its striking face "
            f"at least {self.min_face_mm:g} mm on each side, flat (a cylinder head strikes with "
            "its end, not its round side), the head longer across the handle than along it and "
            f"reaching at least {self.min_overhang_mm:g} mm past the handle's side, like a hammer "
            "head across the end of its handle. It must strike the peg first, squarely, "
            f"without sliding on the handle (at most {self.max_slip_mm:g} mm), and drive the peg "
            "fully into its hole."
        )

    # ------------------------------------------------------------------ setup

    def handle_rule(self) -> str:
        """Which part is the handle (``grip_part``), as the prompt states it."""
        return (
            "the handle is the longest part (a cylinder's length, else its longest extent) "
            "connected to the hit part, directly or through other parts (ties: the farthest "
            "along the connections, then the centre farthest from the hit part's, then the "
            "first name in alphabetical order)"
        )

    def resistance_rule(self) -> str:
        """The peg's resistance, scaled with the lever's square."""
        return (
            f"a resistance of {self.reference_resistance_n:g} N x (lever / "
            f"{self.reference_lever_mm:g} mm) squared, the lever being the strike point's "
            "distance from the pivot (the swing's energy grows with it)"
        )

    def rules(self, *, scale: float = 10.0) -> tuple[Rule, ...]:
        """v2's rules with the handle, head and slip bounds of this test."""
        return (
            *super().rules(scale=scale)[:1],
            Rule(
                ("physics.hit.short_handle",),
                "Hit, before simulating: the handle's free length (from the pivot to the "
                f"nearest point of the head, along the handle) at least {self.min_grip_mm:g} mm "
                f"and {self.min_grip_ratio:g} x the head's longest extent "
                "(physics.hit.short_handle).",
            ),
            Rule(
                ("physics.hit.thin_head", "physics.hit.round_face"),
                f"Hit, before simulating: the strike face at least {self.min_face_mm:g} mm on "
                "its smaller side (physics.hit.thin_head) and flat: a cylinder head strikes "
                "with its flat end, not its round side (physics.hit.round_face).",
            ),
            Rule(
                ("physics.hit.no_overhang", "physics.hit.head_along_handle"),
                "Hit, before simulating: the strike face at least "
                f"{self.min_overhang_mm:g} mm beyond the handle's side in the striking direction "
                "(physics.hit.no_overhang), and the head (the hit part and the parts FIXED to it "
                "directly, not the handle) reaching at least as far in the striking direction "
                "as along the handle: a head across the end of its handle "
                "(physics.hit.head_along_handle).",
            ),
            Rule(
                ("physics.hit.head_slid",),
                "Hit: during the swing the hit part may move at most "
                f"{self.max_slip_mm:g} mm relative to the handle, along a hole's axis too "
                "(physics.hit.head_slid): fix the head to the handle.",
            ),
            *super().rules(scale=scale)[1:],
        )

    def handle_of(self, assembly: Assembly, hit: str) -> str | None:
        """The handle is the longest part connected to the head (``grip_part``), not the
        farthest one (a 10 mm end cap is not a handle)."""
        return grip_part(assembly, hit)

    def customize(self, spec: mujoco.MjSpec, parts: SpecParts) -> None:
        assembly = parts.assembly
        super().customize(spec, parts)
        if self.handle is None:
            return
        scale = (self.lever_mm / self.reference_lever_mm) ** 2
        self.resistance_n = self.reference_resistance_n * max(0.0, scale)
        spec.joint("peg").frictionloss = self.resistance_n
        self.geometry_failure = self.geometry(assembly)

    def geometry(self, assembly: Assembly) -> Outcome | None:
        """Measure the grip, the strike face and the overhang (after v2's setup found the
        handle, pivot and strike face); a failing ``Outcome``, or None when they pass."""
        assert self.handle is not None
        hit, handle = assembly.part(self.hit_part), assembly.part(self.handle)
        axis = handle.axis if handle.axis is not None else int(np.argmax(handle.extents_mm))
        towards = float(np.asarray(hit.center_mm)[axis] - np.asarray(handle.center_mm)[axis])
        u = np.eye(3)[axis] * (1.0 if towards >= 0 else -1.0)
        k, sign = _DIRECTION_OF[self.face]
        d = np.eye(3)[k] * sign
        head_length = float(max(hit.extents_mm))
        grip = float((_corners(hit) - self.pivot_mm).dot(u).min())
        required_grip = max(self.min_grip_mm, self.min_grip_ratio * head_length)
        face = float(min(hit.extents_mm[i] for i in range(3) if i != k))
        overhang = float(d @ self.strike_mm - (_corners(handle) @ d).max())
        # the head: the hit part and what is FIXED to it directly (a claw, a face plate), not
        # the handle
        fixed = {c.to_part if c.part == hit.name else c.part for c in assembly.connections
                 if c.fixed and hit.name in (c.part, c.to_part)}  # fmt: skip
        head = [hit, *(assembly.part(n) for n in sorted(fixed - {handle.name}))]
        low = np.min([p.min_mm for p in head], axis=0)
        high = np.max([p.max_mm for p in head], axis=0)
        across, along = float(high[k] - low[k]), float(high[axis] - low[axis])
        round_face = hit.shape == "cylinder" and hit.axis != k
        self.geometry_measurements = {
            "grip_part": self.handle,
            "handle_length_mm": round(float(handle.extents_mm[axis]), 3),
            "grip_mm": round(grip, 3),
            "required_grip_mm": round(required_grip, 3),
            "head_length_mm": round(head_length, 3),
            "face_mm": round(face, 3),
            "required_face_mm": self.min_face_mm,
            "overhang_mm": round(overhang, 3),
            "required_overhang_mm": self.min_overhang_mm,
            "round_face": round_face,
            "head_across_mm": round(across, 3),
            "head_along_handle_mm": round(along, 3),
            "resistance_n": round(self.resistance_n, 3),
        }
        measured = {
            "hit_part": self.hit_part,
            "handle": self.handle,
            "strike_face": self.face,
            "lever_mm": round(self.lever_mm, 3),
            **self.geometry_measurements,
        }
        if grip < required_grip:
            return Outcome(
                ok=False,
                code="physics.hit.short_handle",
                message=(
                    f"The handle '{self.handle}' ({handle.extents_mm[axis]:g} mm long) leaves "
                    f"only {grip:.0f} mm to grip before the head '{self.hit_part}' "
                    f"({head_length:g} mm long); at least {required_grip:.0f} mm is needed (the "
                    f"larger of {self.min_grip_mm:g} mm and {self.min_grip_ratio:g} times the "
                    f"head's length). Use a longer handle, or a smaller head."
                ),
                measurements=measured,
            )
        if face < self.min_face_mm:
            return Outcome(
                ok=False,
                code="physics.hit.thin_head",
                message=(
                    f"The striking face ({self.face}) of '{self.hit_part}' is only {face:g} mm "
                    f"across; at least {self.min_face_mm:g} mm on each side is needed to strike "
                    f"with. Use a block as the head, not a tile or a plate on its edge."
                ),
                measurements=measured,
            )
        if round_face:
            return Outcome(
                ok=False,
                code="physics.hit.round_face",
                message=(
                    f"'{self.hit_part}' would strike ({self.face}) with the round side of a "
                    f"cylinder: a curved side glances off a nail. A cylinder head strikes with "
                    f"its flat end: turn its axis to the striking direction (across the "
                    f"handle), or use a block."
                ),
                measurements=measured,
            )
        if along > across:
            return Outcome(
                ok=False,
                code="physics.hit.head_along_handle",
                message=(
                    f"The head '{self.hit_part}' runs along the handle '{self.handle}' "
                    f"({along:g} mm along it, {across:g} mm in the striking direction): a club, "
                    f"not a hammer. A hammer head is longer across the handle than along it: "
                    f"turn it across the handle's end."
                ),
                measurements=measured,
            )
        if overhang < self.min_overhang_mm:
            return Outcome(
                ok=False,
                code="physics.hit.no_overhang",
                message=(
                    f"The striking face ({self.face}) of '{self.hit_part}' reaches only "
                    f"{overhang:.0f} mm past the side of the handle '{self.handle}'; at least "
                    f"{self.min_overhang_mm:g} mm is needed, like a hammer head across the end "
                    f"of its handle. A head in line with the handle (a club, a knob on a stick) "
                    f"does not hit with a face: put a long head across the handle's end."
                ),
                measurements=measured,
            )
        return None

    def run(self, sim: Simulation, rng: np.random.Generator) -> Outcome:
        """The geometry first (nothing is simulated when it fails); then v2's swing."""
        if self.geometry_failure is not None:
            return self.geometry_failure
        return super().run(sim, rng)

    def initialize(self, sim: Simulation, rng: np.random.Generator) -> None:
        super().initialize(sim, rng)
        self.max_slip = 0.0
        self.slip_at_s: float | None = None
        self.watch_slip = self.handle is not None and sim.body_id(self.hit_part) != sim.body_id(
            self.handle
        )
        if self.watch_slip:
            self.slip_rest = self._head_in_handle(sim)

    def _head_in_handle(self, sim: Simulation) -> np.ndarray:
        assert self.handle is not None
        rotation = sim.rotation_matrix(self.handle)
        return rotation.T @ (sim.position(self.hit_part) - sim.position(self.handle))

    def after_step(self, sim: Simulation) -> None:
        super().after_step(sim)
        if not self.watch_slip:
            return
        moved = sim.craft.to_mm(float(np.linalg.norm(self._head_in_handle(sim) - self.slip_rest)))
        if moved > self.max_slip:
            self.max_slip = moved
            if moved > self.max_slip_mm and self.slip_at_s is None:
                self.slip_at_s = sim.time_s

    # ------------------------------------------------------------------ verdict

    def evaluate(self, sim: Simulation) -> Outcome:
        outcome = super().evaluate(sim)
        if self.handle is None:
            return outcome
        measurements = {
            **outcome.measurements,
            **self.geometry_measurements,
            "head_slip_mm": round(self.max_slip, 3),
            "max_slip_mm": self.max_slip_mm,
        }
        if self.max_slip > self.max_slip_mm:
            assert self.slip_at_s is not None
            return Outcome(
                ok=False,
                code="physics.hit.head_slid",
                message=(
                    f"During the swing the head '{self.hit_part}' slid {self.max_slip:.1f} mm "
                    f"along or on the handle '{self.handle}' (more than {self.max_slip_mm:g} mm "
                    f"from t = {self.slip_at_s:.2f} s): a head that moves on its handle does not "
                    f"deliver the blow. Fix the head to the handle (FIXED)."
                ),
                measurements=measurements,
            )
        return outcome.model_copy(update={"measurements": measurements})


HitStrictTest.description = HitStrictTest().describe()  # with the default options

function_tests.register("hit.v3", HitStrictTest)
