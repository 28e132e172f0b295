"""Validator protocol and runner: what a format- or position-stage check receives and returns."""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

from prompt2craft.assembly import Assembly
from prompt2craft.plan.models import CraftPlan
from prompt2craft.reports import Failure, StageReport
from prompt2craft.scene import Scene

ValidatorStage = Literal["format", "position"]


@dataclass(frozen=True)
class ValidationContext:
    """Everything a validator may read.

    Attributes:
        plan: The plan (for the format stage: only the parts that passed the schema).
        scene: The available objects.
        unparsed_parts: Names of parts that failed the schema; references to them are not
            dangling, so reference checks skip them instead of reporting twice.
        assembly: The posed assembly (position stage; set by placement).
        kernel: The geometry kernel for solids with holes: a registered name or an object.
        options: Per-run settings keyed by the validator's base name, e.g.
            ``{"collision": {"tolerance_mm": 0.1}}``; each validator documents its keys.
    """

    plan: CraftPlan
    scene: Scene
    unparsed_parts: frozenset[str] = frozenset()
    assembly: Assembly | None = None
    kernel: Any = "manifold"
    options: dict[str, dict[str, Any]] = field(default_factory=dict)

    def options_for(self, name: str) -> dict[str, Any]:
        """The per-run options of one validator (by base name, e.g. ``collision``)."""
        return dict(self.options.get(name, {}))


class Validator:
    """Base class of registered validators.

    Subclasses set ``stage`` and implement ``check``, returning a ``StageReport`` whose failure
    codes start with ``<stage>.``. Register with ``prompt2craft.validators.register("name.v1",
    MyValidator())``.
    """

    stage: ClassVar[ValidatorStage]

    def check(self, context: ValidationContext) -> StageReport:
        """Examine the context and report every problem found."""
        raise NotImplementedError


def run_validators(
    context: ValidationContext, stage: ValidatorStage, names: Iterable[str] | None = None
) -> StageReport:
    """Run the named validators (default: every registered one of ``stage``) and merge reports.

    Measurements are keyed by validator name; ``duration_s`` is the total wall time.
    """
    from prompt2craft.registry import validators

    start = time.perf_counter()
    selected = (
        [validators.entry(name) for name in names]
        if names is not None
        else [entry for entry in validators.latest() if getattr(entry.obj, "stage", None) == stage]
    )
    failures: list[Failure] = []
    warnings: list[str] = []
    measurements: dict[str, Any] = {}
    for entry in selected:
        report = entry.obj.check(context)
        failures += report.failures
        warnings += report.warnings
        if report.measurements:
            measurements[entry.name] = report.measurements
    return StageReport(
        stage=stage,
        failures=tuple(failures),
        warnings=tuple(warnings),
        measurements=measurements,
        duration_s=time.perf_counter() - start,
    )
