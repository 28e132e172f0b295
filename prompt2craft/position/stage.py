"""The position stage: placement, then every position validator (collision, connectivity, …)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

from pydantic import BaseModel, ConfigDict

from prompt2craft.assembly import Assembly
from prompt2craft.placement import PlacementSettings, place
from prompt2craft.plan.models import CraftPlan
from prompt2craft.reports import StageReport
from prompt2craft.scene import Scene, default_scene
from prompt2craft.validation import (
    ValidationContext,
    build_validators,
    run_validators,
    validator_name,
)


class PositionResult(BaseModel):
    """The outcome of the position stage: the assembly (None if placement failed) and the report.

    ``ok`` only when placement succeeded and no position validator found a problem.
    """

    model_config = ConfigDict(frozen=True)

    assembly: Assembly | None
    report: StageReport

    @property
    def ok(self) -> bool:
        """True when the craft was placed and passed every position check."""
        return self.assembly is not None and self.report.ok


def check_position(
    plan: CraftPlan,
    scene: Scene | None = None,
    *,
    settings: PlacementSettings | None = None,
    validators: Sequence[Any] | None = None,
    kernel: Any = "manifold",
) -> PositionResult:
    """Place a format-valid plan and run the position validators on the assembly.

    When placement fails (an inconsistent cycle, a hole that breaks out, …) only the
    connectivity check still runs (on the plan's graph), so the feedback lists every problem
    that can be known without positions.

    Args:
        plan: A plan that passed the format stage against ``scene``.
        scene: The available objects (default scene if None).
        settings: Placement clearance and tolerances.
        validators: The position validators to run: names, specs (``{"type": "collision",
            "tolerance_mm": 0.1}``) or built objects; default ``DEFAULT_VALIDATORS["position"]``.
            Format validators in the list are skipped.
        kernel: Geometry kernel for holed parts (registered name, spec or object).
    """
    start = time.perf_counter()
    scene = scene or default_scene()
    placed = place(plan, scene, settings)
    context = ValidationContext(plan=plan, scene=scene, assembly=placed.assembly, kernel=kernel)
    built = build_validators("position", validators)
    if placed.assembly is None:  # only the graph can be checked without positions
        built = [v for v in built if validator_name(v).startswith("connectivity.")]
    checked = run_validators(context, "position", built)
    report = StageReport(
        stage="position",
        failures=placed.report.failures + checked.failures,
        warnings=placed.report.warnings + checked.warnings,
        measurements={"placement": placed.report.measurements, **checked.measurements},
        duration_s=time.perf_counter() - start,
    )
    return PositionResult(assembly=placed.assembly, report=report)
