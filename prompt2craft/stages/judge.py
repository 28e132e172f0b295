"""``judge``: one pass of the stages over one answer (format → position → physics) → ``Verdict``."""

from __future__ import annotations

import dataclasses
import inspect
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from prompt2craft.errors import ConfigurationError
from prompt2craft.model.reports import Failure, StageReport
from prompt2craft.model.rules import Rule
from prompt2craft.model.scene import Scene
from prompt2craft.model.verdict import Verdict

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

    from prompt2craft.model.category import Category
    from prompt2craft.model.exchange import LLMResponse
    from prompt2craft.model.reports import Stage
    from prompt2craft.stages.format.parse import Answer
    from prompt2craft.stages.physics.functions.base import FunctionTest
    from prompt2craft.stages.physics.settings import PhysicsSettings
    from prompt2craft.stages.physics.simulation import FailureLimits
    from prompt2craft.stages.physics.stage import TestSpec
    from prompt2craft.stages.position.kernel import KernelSpec
    from prompt2craft.stages.position.placement import PlacementSettings

    S = TypeVar("S", bound=DataclassInstance)


@dataclass(frozen=True)
class Judge:
    """The stages with their components built once: call it on answers to get ``Verdict``s.

    Build it with ``Judge.create(...)`` (names, specs or objects); a ``Pipeline`` holds one, so
    registering a validator later never changes what an existing pipeline judges.

    Attributes:
        scene: The available objects.
        validators: Built format and position validators, run in this order.
        function_test: The physics function test as a spec (``{"type": "rolling.v1", ...}``) or
            a live object; None runs no physics.
        function_test_name: Its registered name (``rolling.v1``), for reports.
        physics: MuJoCo settings (paper defaults).
        limits: Thresholds of the shared physics failures.
        placement: Placement clearance and tolerances.
        kernel: Geometry kernel for holed parts (name, spec or object).
        category: The name of the category judged for (``Pipeline.judge_for`` sets it), or
            None; the stages never read it: a repair search does (the parts it must keep).
    """

    scene: Scene
    validators: tuple[Any, ...]
    function_test: dict[str, Any] | FunctionTest | None = None
    function_test_name: str | None = None
    physics: PhysicsSettings | None = None
    limits: FailureLimits | None = None
    placement: PlacementSettings | None = None
    kernel: KernelSpec = "manifold"
    category: str | None = None
    _format: tuple[Any, ...] = field(default=(), repr=False)
    _position: tuple[Any, ...] = field(default=(), repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "_format", tuple(v for v in self.validators if v.stage == "format")
        )
        object.__setattr__(
            self, "_position", tuple(v for v in self.validators if v.stage == "position")
        )

    @classmethod
    def create(
        cls,
        *,
        category: Category | str | None = None,
        function: str | None = None,
        function_test: TestSpec | None = None,
        scene: Scene | str | os.PathLike[str] | None = None,
        validators: Any = None,
        physics: PhysicsSettings | dict[str, Any] | None = None,
        limits: FailureLimits | dict[str, Any] | None = None,
        placement: PlacementSettings | dict[str, Any] | None = None,
        kernel: KernelSpec = "manifold",
    ) -> Judge:
        """Build the stages' components (see ``judge`` for the arguments)."""
        from prompt2craft.stages.physics.settings import PhysicsSettings
        from prompt2craft.stages.physics.simulation import FailureLimits
        from prompt2craft.stages.position.placement import PlacementSettings
        from prompt2craft.stages.validation import build_validators

        built = [*build_validators("format", validators), *build_validators("position", validators)]
        test, name = resolve_function_test(function_test, function=function, category=category)
        return cls(
            scene=resolve_scene(scene),
            validators=tuple(built),
            function_test=test,
            function_test_name=name,
            physics=settings_of(PhysicsSettings, physics, "physics"),
            limits=settings_of(FailureLimits, limits, "limits"),
            placement=settings_of(PlacementSettings, placement, "placement"),
            kernel=kernel,
        )

    def __call__(self, answer: Answer, *, seed: int = 0) -> Verdict:
        """Judge one answer: a raw LLM answer (text or bytes), parsed JSON or a ``CraftPlan``.

        Stops at the first failing stage. Never raises on the answer's content: every problem
        is a failure in the verdict.

        Args:
            answer: What the LLM said (untrusted), or a plan.
            seed: Seed of the physics function test's random state.

        Raises:
            InternalError: a component of prompt2craft failed while judging (the geometry
                kernel, coal, the convex decomposition, MuJoCo's model build): the answer was
                not judged, so there is no verdict and nothing to tell the LLM. A user's
                validator or function test raises its own exceptions unchanged.
        """
        from prompt2craft.stages.format.parse import parse_plan
        from prompt2craft.stages.position.stage import check_position

        reports: list[StageReport] = []
        parsed = parse_plan(answer, self.scene, validators=self._format)
        reports.append(parsed.report)
        if not parsed.ok or parsed.plan is None:
            return self._verdict(reports, failed="format")
        plan = parsed.plan
        position = check_position(
            plan, self.scene, settings=self.placement, validators=self._position, kernel=self.kernel
        )
        reports.append(position.report)
        if not position.ok or position.assembly is None:
            return self._verdict(reports, plan=plan, assembly=position.assembly, failed="position")
        if self.function_test is None:
            return self._verdict(reports, plan=plan, assembly=position.assembly)
        from prompt2craft.stages.physics.stage import run_function_test

        result = run_function_test(
            self.function_test,
            position.assembly,
            settings=self.physics,
            limits=self.limits,
            seed=seed,
        )
        reports.append(result.report)
        return self._verdict(
            reports,
            plan=plan,
            assembly=position.assembly,
            function_result=result,
            failed=None if result.ok else "physics",
        )

    def llm_failure(self, response: LLMResponse) -> Verdict | None:
        """The verdict for an answer that is not worth parsing (cut off, filtered), else None.

        ``llm.truncated``: the answer is empty or stopped at the output limit
        (``finish_reason == "length"``); ``llm.content_filter``: the provider withheld it.
        """
        if response.finish_reason == "length" or not response.text.strip():
            reason = (
                "stopped at the output token limit"
                if response.finish_reason == "length"
                else "was empty"
            )
            failure = Failure(
                code="llm.truncated",
                message=(
                    f"Your answer {reason}, so it holds no complete plan. Answer again with the "
                    f"complete JSON plan, keeping any reasoning or explanation short."
                ),
                details={"finish_reason": response.finish_reason, "chars": len(response.text)},
            )
        elif response.finish_reason == "content_filter":
            failure = Failure(
                code="llm.content_filter",
                message=(
                    "Your answer was withheld by the provider's content filter. Answer again "
                    "with only the JSON plan of the craft."
                ),
                details={"finish_reason": response.finish_reason},
            )
        else:
            return None
        report = StageReport(stage="llm", failures=(failure,))
        return self._verdict([report], failed="llm")

    def _verdict(
        self, reports: list[StageReport], *, failed: Stage | None = None, **values: Any
    ) -> Verdict:
        return Verdict(
            reports=tuple(reports),
            function_test=self.function_test_name,
            scene=self.scene.name,
            ok=failed is None,
            failed_stage=failed,
            **values,
        )

    def rules(self) -> tuple[Rule, ...]:
        """Every rule this judge applies, in the order its stages run: the answer's size,
        placement, the position validators, then (with a function test) the physics settings,
        the shared failures and the function test's rules. A component of one's own states
        its rules with a ``rules()`` method (a validator's takes no argument, a function
        test's may take ``scale``); one without it states none."""
        from prompt2craft.stages.format.limits import DEFAULT_LIMITS
        from prompt2craft.stages.physics.functions.base import function_tests
        from prompt2craft.stages.physics.settings import PhysicsSettings
        from prompt2craft.stages.physics.simulation import FailureLimits
        from prompt2craft.stages.position.placement.settings import PlacementSettings

        found: list[Rule] = [*DEFAULT_LIMITS.rules()]
        found += (self.placement or PlacementSettings()).rules()
        for validator in self.validators:
            method = getattr(validator, "rules", None)
            found += _checked_rules(validator, method() if callable(method) else ())
        if self.function_test is not None:
            physics = self.physics or PhysicsSettings()
            found += physics.rules()
            found += (self.limits or FailureLimits()).rules()
            test = function_tests.build(self.function_test)
            takes_scale = "scale" in inspect.signature(test.rules).parameters
            found += _checked_rules(
                test, test.rules(scale=physics.scale) if takes_scale else test.rules()
            )
        return tuple(found)

    def describe_function(self) -> str | None:
        """The sentence that tells the LLM what the function test checks (None: no test)."""
        if self.function_test is None:
            return None
        from prompt2craft.stages.physics.functions.base import function_tests

        test = function_tests.build(self.function_test)
        describe = getattr(test, "describe", None)
        return str(describe()) if callable(describe) else str(getattr(test, "description", ""))


def _checked_rules(component: Any, rules: Any) -> tuple[Rule, ...]:
    found = tuple(rules)
    for rule in found:
        if not isinstance(rule, Rule):
            raise ConfigurationError(
                f"{type(component).__name__}.rules() returned a {type(rule).__name__}; it must "
                f"return Rule objects (prompt2craft.model.rules.Rule(codes, text))"
            )
    return found


def resolve_function_test(
    spec: TestSpec | None, *, function: str | None = None, category: Category | str | None = None
) -> tuple[dict[str, Any] | FunctionTest | None, str | None]:
    """The function test to run, as a spec or live object, and its registered name.

    ``spec`` wins; else the test registered under ``function``; else the category's function;
    else no physics (``(None, None)``). A name is resolved now to its exact version, so a test
    registered later never changes what runs.
    """
    from prompt2craft.registry import to_config
    from prompt2craft.stages.physics.functions.base import function_tests

    if spec is None:
        if function is None and category is not None:
            from prompt2craft.model.category import get_category

            function = (get_category(category) if isinstance(category, str) else category).function
        if function is None:
            return None, None
        spec = function
    if isinstance(spec, str):
        spec = {"type": function_tests.entry(spec).name}
    if isinstance(spec, dict):
        test = function_tests.build(spec)  # checks the options now, not at the first run
        spec = to_config(test)
        return spec, spec["type"]
    built = function_tests.build(spec)
    spec_of = getattr(built, "_p2c_spec", None)
    name = spec_of["type"] if isinstance(spec_of, dict) else getattr(built, "name", None)
    return built, name


def resolve_scene(scene: Scene | str | os.PathLike[str] | None) -> Scene:
    """A ``Scene`` object, the path of a scene file, or None / ``"default"`` for the default."""
    from prompt2craft.model.scene import default_scene, load_scene

    if scene is None or scene == "default":
        return default_scene()
    if isinstance(scene, Scene):
        return scene
    if isinstance(scene, str | os.PathLike):
        return load_scene(Path(scene))
    raise ConfigurationError(
        f"scene must be a Scene, the path of a scene file (.toml or .json) or 'default'; got "
        f"{type(scene).__name__}"
    )


def settings_of(kind: type[S], value: S | dict[str, Any] | None, what: str) -> S | None:
    """A settings dataclass from itself, a dict of its fields, or None (the defaults)."""
    if value is None or isinstance(value, kind):
        return value
    if isinstance(value, dict):
        names = {f.name for f in dataclasses.fields(kind)}
        unknown = sorted(set(value) - names)
        if unknown:
            raise ConfigurationError(
                f"{what} has no setting {', '.join(map(repr, unknown))}; the settings of "
                f"{kind.__name__} are: {', '.join(sorted(names))}"
            )
        try:
            return kind(**value)
        except TypeError as error:
            raise ConfigurationError(f"bad {what} settings: {error}") from None
    raise ConfigurationError(
        f"{what} must be a {kind.__name__} or a dict of its settings; got {type(value).__name__}"
    )


def judge(
    answer: Answer,
    *,
    category: Category | str | None = None,
    function: str | None = None,
    function_test: TestSpec | None = None,
    scene: Scene | str | os.PathLike[str] | None = None,
    validators: Any = None,
    physics: PhysicsSettings | dict[str, Any] | None = None,
    limits: FailureLimits | dict[str, Any] | None = None,
    placement: PlacementSettings | dict[str, Any] | None = None,
    kernel: KernelSpec = "manifold",
    seed: int = 0,
) -> Verdict:
    """Run format → position → physics on one answer; stop at the first failing stage.

    Args:
        answer: A raw LLM answer (text or bytes; JSON anywhere in it), parsed JSON, or a
            ``CraftPlan``. Untrusted: problems become failures, never exceptions.
        category: Its function is the default physics test.
        function: The target function (``hit``, ``support``, ``rolling`` or a registered
            test's name); overrides the category's.
        function_test: The function test itself (name, spec dict or ``FunctionTest``);
            overrides ``function``. With none of the three, no physics runs.
        scene: The available objects (a ``Scene``, a scene file, or the default).
        validators: Format and position validators to run (names, specs or objects; default
            ``DEFAULT_VALIDATORS`` of each stage; only those named run).
        physics: ``PhysicsSettings`` (or a dict of them); paper defaults.
        limits: ``FailureLimits`` of the shared physics failures (or a dict).
        placement: ``PlacementSettings`` (or a dict).
        kernel: Geometry kernel for holed parts.
        seed: Seed of the function test's random state.

    Returns:
        A ``Verdict``: the plan, the assembly, every ``StageReport``, the function result,
        ``ok`` and ``failed_stage``.

    Raises:
        UnknownComponentError, ConfigurationError: a component or setting named by the caller
            does not exist or is malformed (never for problems in the answer).
        InternalError: prompt2craft itself failed while judging (kernel, coal, decomposition,
            MuJoCo): no verdict, since none was reached; see ``Judge.__call__``.

    Example:
        >>> verdict = judge(open("answer.md").read(), function="hit")  # doctest: +SKIP
        >>> verdict.ok, verdict.failed_stage                           # doctest: +SKIP
        (False, 'position')
    """
    built = Judge.create(
        category=category,
        function=function,
        function_test=function_test,
        scene=scene,
        validators=validators,
        physics=physics,
        limits=limits,
        placement=placement,
        kernel=kernel,
    )
    return built(answer, seed=seed)
