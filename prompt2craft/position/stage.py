"""The position stage: placement, then every position validator (collision, connectivity, …)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

from pydantic import BaseModel, ConfigDict

from prompt2craft.assembly import Assembly
from prompt2craft.placement import PlacementSettings, place
from prompt2craft.plan.models import CraftPlan
from prompt2craft.registry import split_version
from prompt2craft.reports import StageReport
from prompt2craft.scene import Scene, default_scene
from prompt2craft.validation import ValidationContext, run_validators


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
    validators: Sequence[str] | None = None,
    kernel: Any = "manifold",
    options: dict[str, dict[str, Any]] | None = None,
) -> PositionResult:
    """Place a format-valid plan and run the position validators on the assembly.

    When placement fails (an inconsistent cycle, a hole that breaks out, …) only the
    connectivity check still runs (on the plan's graph), so the feedback lists every problem
    that can be known without positions.

    Args:
        plan: A plan that passed the format stage against ``scene``.
        scene: The available objects (default scene if None).
        settings: Placement clearance and tolerances.
        validators: Names of position validators to run (default: every registered one).
        kernel: Geometry kernel for holed parts (registered name or object).
        options: Per-validator options, e.g. ``{"collision": {"tolerance_mm": 0.1}}``.
    """
    start = time.perf_counter()
    scene = scene or default_scene()
    placed = place(plan, scene, settings)
    context = ValidationContext(
        plan=plan, scene=scene, assembly=placed.assembly, kernel=kernel, options=options or {}
    )
    if placed.assembly is None:
        wanted = validators if validators is not None else ["connectivity"]
        names = [name for name in wanted if split_version(name)[0] == "connectivity"]
        checked = run_validators(context, "position", names=names)
    else:
        checked = run_validators(context, "position", names=validators)
    report = StageReport(
        stage="position",
        failures=placed.report.failures + checked.failures,
        warnings=placed.report.warnings + checked.warnings,
        measurements={"placement": placed.report.measurements, **checked.measurements},
        duration_s=time.perf_counter() - start,
    )
    return PositionResult(assembly=placed.assembly, report=report)
