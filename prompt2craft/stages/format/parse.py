"""Raw LLM answer -> ``CraftPlan`` or classified format failures; ``parse_plan`` never raises.

The format stage's API. The work is in three modules: ``plan.extract`` finds and decodes the
JSON in the answer, ``plan.part_errors`` validates the parts one by one and turns pydantic's
errors into failures, ``plan.collect`` gathers what one call found; then the cross-part format
validators run (``validation.run_validators``).
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import Any

from pydantic import BaseModel, ConfigDict, computed_field, model_validator

from prompt2craft.errors import ConfigurationError
from prompt2craft.model.plan import CraftPlan
from prompt2craft.model.reports import Failure, StageReport
from prompt2craft.model.scene import Scene, default_scene
from prompt2craft.stages.format.collect import PART_EXAMPLE, PART_OBJECT, ParseRun
from prompt2craft.stages.format.extract import MAX_INT_DIGITS, PLAN_KEYS, extract_parts
from prompt2craft.stages.format.limits import DEFAULT_LIMITS, ParseLimits
from prompt2craft.stages.format.part_errors import validate_parts
from prompt2craft.stages.validation import ValidationContext, ValidatorSpec, run_validators

__all__ = [
    "DEFAULT_LIMITS",
    "FORMAT_CODES",
    "MAX_INT_DIGITS",
    "PART_EXAMPLE",
    "PART_OBJECT",
    "PLAN_KEYS",
    "ParseLimits",
    "PlanResult",
    "parse_plan",
]

Answer = str | bytes | list[Any] | dict[str, Any] | CraftPlan
"""What the format stage reads: an LLM's raw answer (text or bytes), parsed JSON, or a plan."""

FORMAT_CODES: dict[str, str] = {
    # the answer as a whole (extract.py)
    "format.too_large": "the answer is longer than ParseLimits.max_bytes",
    "format.bad_encoding": "the answer, or a string in it, is not valid UTF-8 / Unicode",
    "format.no_json": "the answer holds no JSON value",
    "format.bad_json": "JSON-looking text that does not decode (quotes, commas, comments, cut off)",
    "format.too_deep": "JSON nested deeper than ParseLimits.max_depth",
    "format.no_parts": "the JSON holds no non-empty list of part objects",
    "format.too_many_parts": "more parts than ParseLimits.max_parts",
    # one part (part_errors.py and the models)
    "format.bad_type": "a value of the wrong JSON type (e.g. a part that is not an object)",
    "format.bad_number": "NaN, Infinity, an overflowing or over-long number, or one out of range",
    "format.too_long": "a string longer than ParseLimits.max_string_chars",
    "format.too_many_items": "a list in a part longer than ParseLimits.max_list_items",
    "format.duplicate_field": "one field given twice in an object (also after case/'-' folding)",
    "format.missing_field": "a required field is missing",
    "format.unknown_field": "a field the format does not have (misspelt or invented)",
    "format.bad_enum": "a value outside the field's closed list of allowed values",
    "format.bad_orientation": "an Orientation that is malformed or does not suit its object",
    "format.bad_name": "a part or modification name that breaks the naming rule",
    "format.bad_modification": "a hole without exactly one direction token",
    "format.bad_value": "any other invalid value",
    # across parts (checks.py)
    "format.duplicate_name": "two parts, or two holes of one part, share a name",
    "format.dangling_reference": "to_part or to_modification names no part / hole",
    "format.self_connection": "a connection whose to_part is the part itself",
    "format.unused_hole": "a hole with no part inserted into it",
    "format.hole_reused": "a hole with more than one part inserted into it",
    "format.conflicting_connections": "two parts connected both FIXED and NON_FIXED",
    "format.unknown_object": "Available_obj is not an object of the scene",
    "format.no_function_part": "no part has exec_function: true",
}
"""Every code ``parse_plan`` (and the built-in format validators) can emit -> its meaning."""


class PlanResult(BaseModel):
    """The outcome of ``parse_plan``: a plan exactly when the format stage found no failure.

    Attributes:
        plan: The validated plan, or None when ``report`` has failures.
        report: The format stage's report (failures, warnings, measurements, duration).
        source_json: The JSON text the plan was read from (None for Python input or no JSON).
    """

    model_config = ConfigDict(frozen=True)

    plan: CraftPlan | None = None
    report: StageReport
    source_json: str | None = None

    @model_validator(mode="after")
    def _plan_iff_ok(self) -> PlanResult:
        if (self.plan is None) == self.report.ok:
            raise ValueError("a PlanResult has a plan exactly when its report has no failures")
        return self

    @computed_field  # type: ignore[prop-decorator]
    @property
    def ok(self) -> bool:
        """True when the answer is a valid plan (``plan`` is set)."""
        return self.report.ok and self.plan is not None

    @property
    def failures(self) -> tuple[Failure, ...]:
        """The format failures, in the order found."""
        return self.report.failures

    @property
    def codes(self) -> list[str]:
        """The failure codes, in order."""
        return self.report.codes

    def feedback(self) -> str:
        """The failures as one text for the LLM (empty when ``ok``)."""
        return self.report.feedback()

    def __str__(self) -> str:
        lines = [str(self.report)]
        lines += [f"  warning: {warning}" for warning in self.report.warnings]
        if self.plan is not None:
            lines.append(str(self.plan))
        return "\n".join(lines)


# ----------------------------------------------------------------------------------- entry point


def parse_plan(
    answer: Answer,
    scene: Scene | None = None,
    *,
    limits: ParseLimits = DEFAULT_LIMITS,
    validators: Iterable[ValidatorSpec] | ValidatorSpec | None = None,
) -> PlanResult:
    """Read a plan from an LLM answer and run the format stage on it.

    The JSON is taken from fenced code blocks first, else from anywhere in the text (the last
    plan-like value wins, with a warning). Keys and enum values are normalised as the paper does
    (any case, ``-`` for ``_``). Every part is validated on its own, so the report lists the
    problems of all parts; then the cross-part validators run on the parts that passed.

    Args:
        answer: The raw answer (text or UTF-8 bytes), already-parsed JSON (a list of parts or an
            object holding one), or a ``CraftPlan`` (re-checked against ``scene``).
        scene: The available objects; ``None`` means ``default_scene()``.
        limits: Size bounds (see ``ParseLimits``).
        validators: The format validators to run: names, specs ``{"type": name, **options}`` or
            validator objects (one alone is allowed); ``None`` runs the built-in default list
            ``validation.DEFAULT_VALIDATORS["format"]`` (registering a validator never changes
            it: name yours to run it). Position validators in the list are skipped.

    Returns:
        A ``PlanResult``. Problems in the answer never raise: each becomes a ``Failure`` whose
        message can be sent back to the LLM (codes in ``FORMAT_CODES``).

    Raises:
        ConfigurationError: ``answer``, ``scene`` or ``limits`` has an unsupported type.
        UnknownComponentError: a name in ``validators`` is not registered.
        ConfigurationError: a validator spec with bad options, or an object that is no validator.

    Example:
        >>> result = parse_plan(category.template_json())  # doctest: +SKIP
        >>> result.ok, result.plan.names                   # doctest: +SKIP
        (True, ['Head_1', 'Handle_1'])
    """
    start = time.perf_counter()
    if scene is None:
        scene = default_scene()
    if not isinstance(scene, Scene):
        raise ConfigurationError(f"scene must be a prompt2craft Scene, got {type(scene).__name__}")
    if not isinstance(limits, ParseLimits):
        raise ConfigurationError(f"limits must be a ParseLimits, got {type(limits).__name__}")
    run = ParseRun(limits)
    parts, source_json = extract_parts(answer, run)
    plan = None
    if parts is not None:
        parsed, unparsed = validate_parts(parts, run)
        plan = CraftPlan(tuple(parsed))
        context = ValidationContext(plan=plan, scene=scene, unparsed_parts=unparsed)
        run.merge(run_validators(context, "format", validators))
    report = run.report(time.perf_counter() - start)
    return PlanResult(plan=plan if report.ok else None, report=report, source_json=source_json)
