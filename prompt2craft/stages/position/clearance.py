"""The ``clearance.v1`` validator: parts that are not connected keep a minimum gap (coal, mm)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, ClassVar

from prompt2craft.errors import ConfigurationError
from prompt2craft.model.reports import Failure, StageReport
from prompt2craft.stages.position.contacts import distance
from prompt2craft.stages.position.shapes import PartShapes, aabb_overlap
from prompt2craft.stages.validation import ValidationContext, Validator, ValidatorStage, validators

if TYPE_CHECKING:
    from prompt2craft.model.rules import Rule

MAX_LISTED = 20
"""Pairs listed by name (closest first); the rest are counted."""


class ClearanceCheck(Validator):
    """Parts that no connection joins stay at least ``min_gap_mm`` apart (default 1 mm).

    The paper's future work asks for "a validation module for clearance between non-connected
    parts": free parts that brush past each other (a wheel against the deck) pass the collision
    check, yet rub or jam in physics. The gap is the real distance between the two shapes, holes
    cut (``coal.distance``, as ``contacts.v1`` measures it); touching unconnected parts have a
    gap of 0. Advisory by default: each close pair is a warning; with ``fail=True`` each is a
    ``position.clearance`` failure. Not in ``DEFAULT_VALIDATORS``: name it to run it.

    Measurements: ``pairs_checked`` (unconnected pairs whose boxes come within the minimum),
    ``close_pairs``, ``smallest_gap_mm`` (None when no pair was checked), ``min_gap_mm``.
    """

    stage: ClassVar[ValidatorStage] = "position"
    advisory: ClassVar[bool] = True

    def __init__(self, *, min_gap_mm: float = 1.0, fail: bool = False) -> None:
        if isinstance(min_gap_mm, bool) or not isinstance(min_gap_mm, int | float):
            raise ConfigurationError(
                f"clearance min_gap_mm must be a number of mm, got {min_gap_mm!r}"
            )
        if not math.isfinite(min_gap_mm) or min_gap_mm <= 0:
            raise ConfigurationError(f"clearance min_gap_mm must be > 0 mm, got {min_gap_mm!r}")
        self.min_gap_mm = float(min_gap_mm)
        self.fail = bool(fail)

    def rules(self) -> tuple[Rule, ...]:
        """The clearance rule when it fails a plan (advisory: a warning only, no rule)."""
        from prompt2craft.model.rules import Rule

        if not self.fail:
            return ()
        return (
            Rule(
                ("position.clearance",),
                f"Clearance: parts that no connection joins must stay at least "
                f"{self.min_gap_mm:g} mm apart (position.clearance), e.g. a wheel and the body.",
            ),
        )

    def check(self, context: ValidationContext) -> StageReport:
        """Measure every unconnected pair that comes within ``min_gap_mm``."""
        assembly = context.assembly
        if assembly is None:
            return StageReport(
                stage="position", warnings=("clearance.v1: no assembly to check (not placed)",)
            )
        joined = {frozenset((c.part, c.to_part)) for c in assembly.connections}
        shapes = PartShapes(assembly, context.kernel)
        parts = list(assembly)
        close: list[tuple[float, str, str]] = []
        checked = 0
        smallest: float | None = None
        for i, first in enumerate(parts):
            for second in parts[i + 1 :]:
                if frozenset((first.name, second.name)) in joined:
                    continue
                if -min(aabb_overlap(first, second)) >= self.min_gap_mm:
                    continue  # the boxes are already that far apart on some axis
                checked += 1
                gap, _ = distance(shapes.get(first), shapes.get(second), shapes)
                smallest = gap if smallest is None else min(smallest, gap)
                if gap < self.min_gap_mm:
                    close.append((gap, first.name, second.name))
        close.sort()
        measurements: dict[str, Any] = {
            "pairs_checked": checked,
            "close_pairs": len(close),
            "smallest_gap_mm": None if smallest is None else round(smallest, 6),
            "min_gap_mm": self.min_gap_mm,
        }
        notes = [_sentence(gap, a, b, self.min_gap_mm) for gap, a, b in close[:MAX_LISTED]]
        if len(close) > MAX_LISTED:
            notes.append(f"{len(close) - MAX_LISTED} more close pair(s) not listed")
        warnings: list[str] = []
        if not self.fail:
            return StageReport(
                stage="position",
                warnings=tuple(warnings + [f"clearance.v1: {n}" for n in notes]),
                measurements=measurements,
            )
        failures = tuple(
            Failure(
                code="position.clearance",
                message=_sentence(gap, a, b, self.min_gap_mm),
                location=f"parts '{a}' and '{b}'",
                details={"parts": [a, b], "gap_mm": round(gap, 6), "min_gap_mm": self.min_gap_mm},
            )
            for gap, a, b in close[:MAX_LISTED]
        )
        return StageReport(
            stage="position", failures=failures, warnings=tuple(warnings), measurements=measurements
        )


def _sentence(gap: float, first: str, second: str, minimum: float) -> str:
    how = "touch" if gap <= 1e-9 else f"are only {gap:.2f} mm apart"
    return (
        f"'{first}' and '{second}' are not connected but {how} (keep at least {minimum:g} mm "
        f"between parts that are not connected, or they rub or jam when the craft moves): move "
        f"one of them, choose a smaller object, or connect them if they belong together."
    )


validators.register("clearance.v1", ClearanceCheck)
