"""Validator protocol and runner: what a format- or position-stage check receives and returns."""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from prompt2craft.errors import ConfigurationError, RegistryError
from prompt2craft.model.assembly import Assembly
from prompt2craft.model.plan import CraftPlan
from prompt2craft.model.reports import Failure, StageReport
from prompt2craft.model.scene import Scene
from prompt2craft.registry import Component, Registry


def _check_validator(name: str, obj: object) -> None:
    if not isinstance(obj, type):
        raise RegistryError(
            f"register the validator's class, not an instance: {name!r} is a "
            f"{type(obj).__name__} object. The class's keyword __init__ parameters are its "
            f"options (validators.build({{'type': {name!r}, ...}}))."
        )
    stage = getattr(obj, "stage", None)
    if stage not in ("format", "position") or not callable(getattr(obj, "check", None)):
        raise RegistryError(
            f"a validator needs a 'stage' of 'format' or 'position' and a check(context) -> "
            f"StageReport method; {name!r} has stage={stage!r}"
        )


validators: Registry[type[Validator]] = Registry(
    "validators",
    builtin_modules=(
        "prompt2craft.stages.format.checks",
        "prompt2craft.stages.position.connectivity",
        "prompt2craft.stages.position.collision",
        "prompt2craft.stages.position.contacts",
        "prompt2craft.stages.position.clearance",
    ),
    check=_check_validator,
)
"""Validators: objects with ``stage`` (``format``/``position``) and ``check(context)``."""

_REGISTRY = validators  # ``validators`` is also a parameter name below


ValidatorStage = Literal["format", "position"]

DEFAULT_VALIDATORS: dict[str, tuple[str, ...]] = {
    "format": ("references.v1", "scene_fit.v1", "function_parts.v1"),
    "position": ("connectivity.v1", "collision.v1", "contacts.v1"),
}
"""The validators each stage runs when the caller names none: the built-ins, pinned to a version.

Registering a validator never changes what runs: name it (``validators=[..., "lab.mine.v1"]``).
"""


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
    """

    plan: CraftPlan
    scene: Scene
    unparsed_parts: frozenset[str] = frozenset()
    assembly: Assembly | None = None
    kernel: Any = "manifold"


class Validator(Component):
    """Base class of registered validators.

    Subclasses set ``stage`` and implement ``check``, returning a ``StageReport`` whose failure
    codes start with ``<stage>.``; their keyword ``__init__`` parameters are their options.
    Register the class: ``prompt2craft.validators.register("name.v1", MyValidator)``, then name
    it where it should run (``validators=[*DEFAULT_VALIDATORS["format"], "name.v1"]``).
    """

    stage: ClassVar[ValidatorStage]

    def check(self, context: ValidationContext) -> StageReport:
        """Examine the context and report every problem found."""
        raise NotImplementedError


ValidatorSpec = Any
"""A validator as a caller names it: a registered name, a spec ``{"type": name, **options}`` or a
built object (anything with ``stage`` and ``check``)."""


def build_validators(
    stage: ValidatorStage, validators: Iterable[ValidatorSpec] | None = None
) -> list[Any]:
    """The validators of one stage, built: ``None`` gives ``DEFAULT_VALIDATORS[stage]``.

    Validators of the other stage in the list are skipped, so one list can name both stages.

    Raises:
        UnknownComponentError: a name is not registered.
        ConfigurationError: a spec with bad options, or an object that is not a validator.
    """

    if isinstance(validators, str | dict):
        validators = [validators]
    specs = DEFAULT_VALIDATORS[stage] if validators is None else validators
    built = []
    for spec in specs:
        validator = _REGISTRY.build(spec)
        own = getattr(validator, "stage", None)
        if own not in ("format", "position") or not callable(getattr(validator, "check", None)):
            raise ConfigurationError(
                f"{validator!r} is not a validator: it needs a 'stage' of 'format' or 'position' "
                f"and a check(context) -> StageReport method"
            )
        if own == stage:
            built.append(validator)
    return built


def validator_name(validator: object) -> str:
    """The registered name a validator was built from, else its class name."""
    spec = getattr(validator, "_p2c_spec", None)
    return spec["type"] if isinstance(spec, dict) else type(validator).__name__


def run_validators(
    context: ValidationContext,
    stage: ValidatorStage,
    validators: Iterable[ValidatorSpec] | None = None,
) -> StageReport:
    """Run one stage's validators (default: ``DEFAULT_VALIDATORS[stage]``) and merge reports.

    Args:
        context: What the validators read.
        stage: ``"format"`` or ``"position"``.
        validators: Names, specs or built validators (see ``build_validators``).

    Measurements are keyed by validator name; ``duration_s`` is the total wall time.
    """
    start = time.perf_counter()
    failures: list[Failure] = []
    warnings: list[str] = []
    measurements: dict[str, Any] = {}
    for validator in build_validators(stage, validators):
        report = validator.check(context)
        failures += report.failures
        warnings += report.warnings
        if report.measurements:
            measurements[validator_name(validator)] = report.measurements
    return StageReport(
        stage=stage,
        failures=tuple(failures),
        warnings=tuple(warnings),
        measurements=measurements,
        duration_s=time.perf_counter() - start,
    )
