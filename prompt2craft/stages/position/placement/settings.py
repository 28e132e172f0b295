"""Placement's settings (clearance, tolerances) and its result (an assembly or a report)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pydantic import BaseModel, ConfigDict

from prompt2craft.errors import ConfigurationError
from prompt2craft.model.assembly import Assembly
from prompt2craft.model.reports import StageReport

if TYPE_CHECKING:
    from prompt2craft.model.rules import Rule


@dataclass(frozen=True)
class PlacementSettings:
    """Settings of placement (mm).

    Attributes:
        hole_clearance_mm: Radial clearance between a hole and the part inserted into it.
        cycle_tolerance_mm: How far two connections that close a cycle may disagree.
        group_gap_mm: Gap left between separate groups of parts (a plan whose connections do not
            join everything is still placed, so the connectivity check can name the groups).
    """

    hole_clearance_mm: float = 0.5
    cycle_tolerance_mm: float = 1e-3
    group_gap_mm: float = 50.0

    def __post_init__(self) -> None:
        for name in ("hole_clearance_mm", "cycle_tolerance_mm", "group_gap_mm"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ConfigurationError(f"PlacementSettings.{name} must be >= 0 mm, got {value!r}")

    def rules(self) -> tuple[Rule, ...]:
        """How placement positions parts and sizes holes, as the prompt states it."""
        from prompt2craft.model.rules import Rule

        clearance = self.hole_clearance_mm
        return (
            Rule(
                (),
                "Placement: every part's position follows from its connections (a Surface "
                "connection puts the two faces together, an Inserted one puts the part in its "
                "hole); then the whole craft is moved so that its lowest point is on the ground "
                "(z = 0): the parts at that height stand on the ground, every other part must be "
                "held up by the connections.",
            ),
            Rule(
                ("position.inconsistent_cycle",),
                "When connections form a loop (two chains of connections between the same two "
                "parts), the positions they give must agree to within "
                f"{self.cycle_tolerance_mm:g} mm along every axis, or the plan fails "
                "position.inconsistent_cycle (the feedback lists each connection of the loop and "
                "the millimetres it would need).",
            ),
            Rule(
                ("position.hole_breaks_out",),
                "Holes: a hole is cut to fit the part inserted into it, its cross-section that "
                f"part's cross-section plus {clearance:g} mm on every side (a cylinder of "
                f"diameter d needs a round hole of d + {2 * clearance:g} mm; a cuboid a "
                "rectangular one); a HALF hole goes half-way through its part. CENTER puts the "
                "hole's axis at the part's centre, any other position a quarter of the part's "
                "size off the centre, half-way to that face. A wall of material must remain all "
                "round (position.hole_breaks_out): across the hole the part must be thicker "
                f"than d + {2 * clearance:g} mm for a CENTER hole and than "
                f"2 x (d + {2 * clearance:g}) mm for an off-centre one (a 20 mm rod at LOW needs "
                f"a part more than {2 * (20 + 2 * clearance):g} mm tall); a hole in a cylinder "
                "along its axis must stay inside its circle.",
            ),
            Rule(
                (),
                "Inserted parts: in a HALF hole the part's end rests on the hole's floor. In a "
                "FULL hole the part lies along the hole's axis and may stick out on both sides: "
                "a shaft through the FULL holes of several parts is centred among them and must "
                "be long enough to pass through all of them; a holed part threaded on a shaft "
                "that no other connection places along it (a wheel on an axle) goes into the "
                "free length the shaft leaves between the parts it passes through (centred "
                "between two supports), or else to the shaft's free ends (two wheels on an "
                "axle through one body go to its two ends).",
            ),
            Rule(
                ("position.insert_mismatch",),
                "An inserted cylinder must lie along its hole's axis: its Orientation is the "
                "hole's direction (position.insert_mismatch).",
            ),
        )


class PlacementResult(BaseModel):
    """The outcome of ``place``: an assembly exactly when the report has no failure."""

    model_config = ConfigDict(frozen=True)

    assembly: Assembly | None
    report: StageReport

    @property
    def ok(self) -> bool:
        """True when the plan was placed."""
        return self.assembly is not None
