"""The position stage: placement, then every position validator (collision, connectivity, …)."""

from __future__ import annotations

import time
from collections.abc import Sequence

from pydantic import BaseModel, ConfigDict

from prompt2craft.model.assembly import Assembly
from prompt2craft.model.plan import CraftPlan
from prompt2craft.model.reports import Failure, StageReport
from prompt2craft.model.scene import Scene, default_scene
from prompt2craft.stages.position.kernel import KernelSpec
from prompt2craft.stages.position.placement import PlacementSettings, place
from prompt2craft.stages.validation import (
    ValidationContext,
    ValidatorSpec,
    build_validators,
    run_validators,
    validator_name,
)

MAX_FAILURES_PER_CODE = 20
"""Most failures of one code the position stage reports (``check_position``); the rest are
counted in a warning and in ``measurements["omitted_failures"]`` (code -> count). The format
stage caps its failures at ``ParseLimits.max_failures`` (50) the same way. 199 parts placed on one
spot collide in 19,701 pairs: listing them all made 13.5 MB of JSON and 6.7 MB of feedback."""


def bounded(
    failures: Sequence[Failure], limit: int = MAX_FAILURES_PER_CODE
) -> tuple[tuple[Failure, ...], dict[str, int]]:
    """The first ``limit`` failures of each code, in order, and how many of each were left out."""
    kept: list[Failure] = []
    seen: dict[str, int] = {}
    omitted: dict[str, int] = {}
    for failure in failures:
        seen[failure.code] = seen.get(failure.code, 0) + 1
        if seen[failure.code] <= limit:
            kept.append(failure)
        else:
            omitted[failure.code] = omitted.get(failure.code, 0) + 1
    return tuple(kept), omitted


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
    validators: Sequence[ValidatorSpec] | None = None,
    kernel: KernelSpec = "manifold",
) -> PositionResult:
    """Place a format-valid plan and run the position validators on the assembly.

    When placement fails (an inconsistent cycle, a hole that breaks out, …) only the
    connectivity check still runs (on the plan's graph), so the feedback lists every problem
    that can be known without positions. At most ``MAX_FAILURES_PER_CODE`` (20) failures of
    each code are listed; the others are counted in a warning and in
    ``measurements["omitted_failures"]`` (the verdict and the validators' own measurements, e.g.
    ``collision.v1``'s ``colliding_pairs``, still count them all).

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
    failures, omitted = bounded(placed.report.failures + checked.failures)
    warnings = placed.report.warnings + checked.warnings
    measurements = {"placement": placed.report.measurements, **checked.measurements}
    if omitted:
        listed = ", ".join(f"{count} more {code}" for code, count in omitted.items())
        warnings += (
            f"{sum(omitted.values())} more failure(s) not listed ({listed}; at most "
            f"{MAX_FAILURES_PER_CODE} of each code are reported); fix the listed ones first.",
        )
        measurements["omitted_failures"] = omitted
    report = StageReport(
        stage="position",
        failures=failures,
        warnings=warnings,
        measurements=measurements,
        duration_s=time.perf_counter() - start,
    )
    return PositionResult(assembly=placed.assembly, report=report)
