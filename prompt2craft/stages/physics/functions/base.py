"""Function tests: the ``FunctionTest`` base, its ``Outcome``, and the factories the registry holds.

A function test is registered as a factory whose keyword parameters are its options, in one of
two forms (both with ``function_tests.register(name, obj)`` or the decorator
``@function_tests.register(name)``):

- a ``FunctionTest`` subclass, whose keyword ``__init__`` parameters are its options
  (``function_tests.register("rolling.v1", RollingTest)``);
- a plain function ``fn(sim, rng, **options) -> Outcome | bool`` that drives the ``Simulation``
  itself; ``as_test_factory`` wraps it as a generated ``FunctionTest`` subclass whose options are
  the function's keyword parameters after ``sim`` and ``rng``.

``function_tests.build("rolling", min_turns=2)`` or ``build({"type": "lab.tips", "max_tilt_deg":
5})`` then makes one test object, for one run. Each test carries the sentence that tells the LLM
what it checks (``description``, or ``describe()`` when it depends on the options; a plain
function's docstring's first paragraph). Importing this module does not import mujoco.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

from pydantic import BaseModel, ConfigDict, Field, field_validator

from prompt2craft.errors import ConfigurationError, RegistryError
from prompt2craft.registry import SPEC_ATTRIBUTE, Component, split_version

if TYPE_CHECKING:
    import mujoco
    import numpy as np

    from prompt2craft.model.rules import Rule
    from prompt2craft.stages.physics.mujoco_model import SpecParts
    from prompt2craft.stages.physics.simulation import Simulation
from prompt2craft.registry import Registry


def _check_function_test(name: str, obj: object) -> type[FunctionTest]:
    """A ``FunctionTest`` subclass is stored as it is; a plain function ``fn(sim, rng, **options)``
    is wrapped as a ``FunctionTest`` class (see ``prompt2craft.stages.physics.functions.base``)."""
    return as_test_factory(name, obj)


function_tests: Registry[type[FunctionTest]] = Registry(
    "function_tests",
    builtin_modules=(
        "prompt2craft.stages.physics.functions.hit",
        "prompt2craft.stages.physics.functions.rolling",
        "prompt2craft.stages.physics.functions.support",
        "prompt2craft.stages.physics.functions.hit_v2",
        "prompt2craft.stages.physics.functions.hit_v3",
        "prompt2craft.stages.physics.functions.support_v2",
        "prompt2craft.stages.physics.functions.support_v3",
        "prompt2craft.stages.physics.functions.rolling_v2",
        "prompt2craft.stages.physics.functions.rolling_v3",
    ),
    check=_check_function_test,
    defaults={"hit": "hit.v1", "support": "support.v1", "rolling": "rolling.v1"},
)
"""Physics function tests (``hit``, ``support``, ``rolling`` and users' own).

The unversioned names of the paper's tests always mean the paper's version (``hit`` is
``hit.v1``), whatever newer versions are registered: every category's function, config and the
paper configuration keep their meaning. Ask for a newer one by its full name (``hit.v2``).
"""


T = TypeVar("T")


def in_simulation(metres: float, scale: float) -> str:
    """A simulation length as the rules state it: ``1 m in simulation (100 mm of the craft)``."""
    return f"{metres:g} m in simulation ({metres * 1000 / scale:g} mm of the craft)"


class Outcome(BaseModel):
    """What a function test decided.

    Attributes:
        ok: True when the craft performed the function.
        code: The failure code, ``physics.<test>.<reason>`` (default when not ``ok``:
            ``physics.<test>.failed``).
        message: What went wrong, as feedback for the LLM (default: "The craft failed the
            <test> test.").
        measurements: What the test measured (JSON-serialisable values), pass or fail.
    """

    model_config = ConfigDict(frozen=True)

    ok: bool
    code: str = ""
    message: str = ""
    measurements: dict[str, Any] = Field(default_factory=dict)

    @field_validator("ok", mode="before")
    @classmethod
    def _numpy_bool(cls, value: object) -> object:
        """A numpy bool (what ``moved < 0.005`` gives on numpy numbers) as a Python bool:
        pydantic would read it through ``__index__``, which numpy deprecates."""
        kind = type(value)
        if kind.__module__ == "numpy" and kind.__name__ in ("bool", "bool_"):
            return bool(value)
        return value


class FunctionTest(Component):
    """Base class of physics function tests; register the subclass (its options are its keyword
    ``__init__`` parameters): ``function_tests.register("lab.tips.v1", TipsTest)``.

    Hooks, in the order they are called (override what you need):

    1. ``customize(spec, parts)`` — before compiling: add bodies, sites, a mocap driver.
    2. ``initialize(sim, rng)`` — after compiling, at t = 0.
    3. per step: ``before_step(sim, rng)`` (apply forces), the step, ``after_step(sim)``.
    4. ``evaluate(sim) -> Outcome`` — after ``duration_s`` of simulated time.

    Every run gets its own object (``physics.stage.run_function_test``), so hooks may keep the
    run's state on ``self``.

    Attributes:
        name: Base name of the test (``rolling``); codes are ``physics.<name>.<reason>``.
        description: The sentence that tells the LLM what the test checks (the prompt's
            ``$function_description``); ``describe()`` returns it unless overridden.
        duration_s: Simulated time (s).
    """

    name: ClassVar[str] = "custom"
    description: ClassVar[str] = ""
    duration_s: float = 2.0

    def describe(self) -> str:
        """What this test checks, for the LLM; override when it depends on the options."""
        return type(self).description

    def rules(self, *, scale: float = 10.0) -> tuple[Rule, ...]:
        """Every rule of this test that decides a verdict, stated for the prompt's ``$rules``.

        The default states none: the prompt already gives ``describe()`` (its
        ``$function_description``). The built-in tests override it with one rule per failure
        code, generated from their options (``tests/prompt/test_rules.py`` fails when one of
        their codes or options has no sentence); override it in your own test to state its
        thresholds the same way.

        Args:
            scale: The simulation's scale factor (``PhysicsSettings.scale``), so thresholds in
                simulation metres are also stated at craft scale (mm).
        """
        return ()

    def customize(self, spec: mujoco.MjSpec, parts: SpecParts) -> None:
        """Add to the model before it is compiled (default: nothing)."""

    def initialize(self, sim: Simulation, rng: np.random.Generator) -> None:
        """Prepare at t = 0 (default: nothing)."""

    def before_step(self, sim: Simulation, rng: np.random.Generator) -> None:
        """Act before each step, e.g. apply forces (default: nothing)."""

    def after_step(self, sim: Simulation) -> None:
        """Measure after each step (default: nothing)."""

    def evaluate(self, sim: Simulation) -> Outcome:
        """Decide at the end whether the craft performed the function."""
        raise NotImplementedError

    def run(self, sim: Simulation, rng: np.random.Generator) -> Outcome:
        """Call the hooks in order (the runner calls this after ``customize``)."""
        self.initialize(sim, rng)
        for _ in range(max(0, round(self.duration_s / sim.model.opt.timestep))):
            self.before_step(sim, rng)
            sim.step()
            self.after_step(sim)
        return self.evaluate(sim)


class FunctionStyleTest(FunctionTest):
    """Base of the classes ``as_test_factory`` generates for plain functions.

    The function receives ``(sim, rng, **options)`` after the model is built, drives the
    simulation itself (``sim.apply_force``, ``sim.step``, ``sim.run``) and returns an
    ``Outcome`` or a bool. The shared failure conditions are checked on every step as for
    class-based tests.

    Attributes:
        function: The wrapped function.
        options: This test's options, defaults included.
    """

    function: ClassVar[Callable[..., Any]]
    registered_name: ClassVar[str]
    __signature__: ClassVar[inspect.Signature] = inspect.Signature()

    def __init__(self, **options: Any) -> None:
        try:
            bound = type(self).__signature__.bind(**options)
        except TypeError as error:
            accepted = ", ".join(type(self).__signature__.parameters) or "(none)"
            raise ConfigurationError(
                f"function test {self.name!r}: {error}; accepted options: {accepted}"
            ) from None
        bound.apply_defaults()
        values: dict[str, Any] = {}
        for key, value in bound.arguments.items():
            kind = type(self).__signature__.parameters[key].kind
            values.update(value if kind is inspect.Parameter.VAR_KEYWORD else {key: value})
        self.options = values

    def __reduce__(self) -> tuple[Any, ...]:
        # The generated class cannot be found by its name; pickle (and copy) rebuild it from the
        # function, which pickles by reference when it is defined at a module's top level.
        spec = getattr(self, SPEC_ATTRIBUTE, None)
        return (_remake, (type(self).registered_name, type(self).function, self.options, spec))

    def run(self, sim: Simulation, rng: np.random.Generator) -> Outcome:
        result = type(self).function(sim, rng, **self.options)
        if isinstance(result, Outcome):
            return result
        if isinstance(result, bool):
            return Outcome(ok=result, code="" if result else f"physics.{self.name}.failed")
        raise ConfigurationError(
            f"function test {self.name!r} returned {type(result).__name__}; return an Outcome "
            f"or a bool"
        )


def as_test_factory(name: str, obj: object) -> type[FunctionTest]:
    """The factory ``function_tests`` stores for ``obj`` registered under ``name``.

    Args:
        name: The registered name (``lab.tips.v1``); a plain function's test takes its base name
            (``lab.tips``), so its codes are ``physics.lab.tips.<reason>``.
        obj: A ``FunctionTest`` subclass (returned as it is) or a plain function
            ``fn(sim, rng, **options)`` (wrapped as a generated subclass whose keyword
            ``__init__`` parameters are the function's keyword parameters after the first two,
            and whose ``description`` is the first paragraph of its docstring).

    Raises:
        RegistryError: anything else (an instance, a class that is not a ``FunctionTest``, a
            non-callable, a function without ``(sim, rng)``), saying what may be registered.
    """
    if isinstance(obj, type):
        if not issubclass(obj, FunctionTest):
            raise _refused(name, f"the class {obj.__qualname__} is not a FunctionTest subclass")
        if obj.run is FunctionTest.run and obj.evaluate is FunctionTest.evaluate:
            raise _refused(name, f"{obj.__qualname__} implements neither evaluate(sim) nor run")
        return obj
    if isinstance(obj, FunctionTest):
        raise _refused(
            name,
            f"it is a {type(obj).__name__} instance; register the class, not an instance "
            f"(function_tests.register({name!r}, {type(obj).__name__})): every run builds its "
            f"own object from the class and the options of its spec",
        )
    if not callable(obj):
        raise _refused(name, f"it is a {type(obj).__name__}, not a class or a function")
    return _wrap_function(name, obj)


def _refused(name: str, why: str) -> RegistryError:
    return RegistryError(
        f"cannot register {name!r} as a function test: {why}. Register a FunctionTest subclass "
        f"(its keyword __init__ parameters are its options) or a plain function "
        f"fn(sim, rng, **options) -> Outcome | bool, e.g. @p2c.function_tests.register({name!r})"
    )


def _wrap_function(name: str, function: Callable[..., Any]) -> type[FunctionTest]:
    try:
        parameters = list(inspect.signature(function).parameters.values())
    except (TypeError, ValueError) as error:
        raise _refused(name, f"its signature cannot be read ({error})") from None
    positional = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    leading = [p for p in parameters[:2] if p.kind in positional]
    if len(leading) < 2:
        shown = ", ".join(p.name for p in parameters) or "nothing"
        raise _refused(name, f"a function test takes (sim, rng, ...) first; it takes ({shown})")
    options = []
    for parameter in parameters[2:]:
        if parameter.kind is inspect.Parameter.VAR_POSITIONAL:
            continue  # nothing is passed positionally after (sim, rng)
        if parameter.kind is inspect.Parameter.POSITIONAL_ONLY:
            raise _refused(name, f"its option {parameter.name!r} is positional-only")
        if parameter.kind is inspect.Parameter.POSITIONAL_OR_KEYWORD:
            parameter = parameter.replace(kind=inspect.Parameter.KEYWORD_ONLY)
        options.append(parameter)
    doc = inspect.getdoc(function) or ""
    namespace = {
        "function": staticmethod(function),
        "registered_name": name,
        "name": split_version(name)[0],
        "description": " ".join(doc.split("\n\n")[0].split()),
        "__signature__": inspect.Signature(options),
        "__doc__": function.__doc__,
        "__module__": getattr(function, "__module__", __name__),
        "__qualname__": getattr(function, "__qualname__", type(function).__qualname__),
    }
    class_name = getattr(function, "__name__", type(function).__name__)
    return type(class_name, (FunctionStyleTest,), namespace)


def _remake(
    name: str, function: Callable[..., Any], options: dict[str, Any], spec: object
) -> FunctionTest:
    test = _wrap_function(name, function)(**options)
    if isinstance(spec, dict):
        object.__setattr__(test, SPEC_ATTRIBUTE, spec)
    return test


def function_test(name: str, *, override: bool = False) -> Callable[[T], T]:
    """Register a function test with a decorator: ``@function_test("lab.tips.v1")``.

    The same as ``@prompt2craft.function_tests.register(name)``: it takes a ``FunctionTest``
    subclass or a plain function ``fn(sim, rng, **options)`` and returns it unchanged.
    """
    decorator: Callable[[T], T] = function_tests.register(name, override=override)
    return decorator
