"""Placement's settings (clearance, tolerances) and its result (an assembly or a report)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict

from prompt2craft.errors import ConfigurationError
from prompt2craft.model.assembly import Assembly
from prompt2craft.model.reports import StageReport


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


class PlacementResult(BaseModel):
    """The outcome of ``place``: an assembly exactly when the report has no failure."""

    model_config = ConfigDict(frozen=True)

    assembly: Assembly | None
    report: StageReport

    @property
    def ok(self) -> bool:
        """True when the plan was placed."""
        return self.assembly is not None
