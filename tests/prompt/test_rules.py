"""No hidden rule: every code a judge can decide and every threshold it uses has a prompt sentence,
generated from the judge's own settings (issue 21, item 1)."""

from __future__ import annotations

import dataclasses
import inspect
import re
from pathlib import Path

import pytest

import prompt2craft as p2c
from prompt2craft.model.rules import Rule
from prompt2craft.prompt.build import build_prompt, render_rules
from prompt2craft.stages.judge import Judge
from prompt2craft.stages.physics.functions.base import FunctionTest, function_tests
from prompt2craft.stages.physics.settings import PhysicsSettings
from prompt2craft.stages.physics.simulation import FailureLimits
from prompt2craft.stages.position.clearance import ClearanceCheck
from prompt2craft.stages.position.collision import CollisionCheck
from prompt2craft.stages.position.contacts import ContactsCheck
from prompt2craft.stages.position.placement.settings import PlacementSettings

PACKAGE = Path(p2c.__file__).parent
CODE = re.compile(r'"((?:position|physics)\.[a-z_]+(?:\.[a-z_]+)?)"')
BUILTIN_TESTS = sorted(name for name in function_tests.names() if name.split(".")[0] in
                       {"hit", "support", "rolling"})  # fmt: skip

SHARED = {"physics.separated", "physics.ground_contact", "physics.unstable"}
"""The conditions every test shares (``FailureLimits.rules``)."""

NOT_A_PLAN_RULE = {
    "physics.model_error": "only an assembly without parts, which the format stage never passes",
}
"""Codes no plan that passed the earlier stages can get, so no rule states them."""

UNSTATED_OPTIONS = {
    PlacementSettings: {"group_gap_mm": "spaces the groups of a disconnected plan for feedback"},
    FailureLimits: {"check_every": "how often the shared conditions are sampled, not a bound"},
    PhysicsSettings: {
        name: "a numerical setting of the solver, not a property of the craft"
        for name in (
            "torsional_friction",
            "rolling_friction",
            "timestep_s",
            "condim",
            "hole_segments",
            "integrator",
            "solver",
            "cone",
            "impratio",
            "iterations",
            "ls_iterations",
            "tolerance",
            "margin_m",
            "solref_timeconst_s",
            "solref_dampratio",
            "noslip_iterations",
        )
    },
}
"""Settings that change no verdict a plan can aim at, with the reason they are not stated."""


def codes_in(*paths: Path) -> set[str]:
    return {code for path in paths for code in CODE.findall(path.read_text("utf-8"))}


def helper_modules(module: Path) -> list[Path]:
    """The modules of the functions package that ``module`` imports and that register no test
    (shared code such as ``rolling_common``): their codes are the importer's."""
    found = re.findall(
        r"from prompt2craft\.stages\.physics\.functions\.(\w+) import", module.read_text()
    )
    paths = [module.parent / f"{name}.py" for name in found if name != "base"]
    return [path for path in paths if "function_tests.register(" not in path.read_text()]


def covered(rules: tuple[Rule, ...]) -> set[str]:
    return {code for rule in rules for code in rule.codes}


def test_every_test_code_has_a_rule() -> None:
    """Each code literal in a built-in test's module (and the modules it inherits from) is
    decided by one of its rules: a new failure without a sentence fails here."""
    assert len(BUILTIN_TESTS) == 9
    for name in BUILTIN_TESTS:
        test_class = function_tests.entry(name).obj
        modules = [
            Path(inspect.getfile(cls))
            for cls in test_class.__mro__
            if isinstance(cls, type) and issubclass(cls, FunctionTest) and cls is not FunctionTest
        ]
        modules += [helper for module in modules for helper in helper_modules(module)]
        emitted = codes_in(*modules) - SHARED  # a test may rename a shared failure
        rules = test_class().rules()
        assert emitted, name
        assert emitted <= covered(rules), f"{name}: no rule for {sorted(emitted - covered(rules))}"
        assert covered(rules) <= emitted, f"{name}: rules name codes it never emits"


def test_every_shared_and_position_code_has_a_rule() -> None:
    shared = codes_in(PACKAGE / "stages/physics/simulation.py", PACKAGE / "stages/physics/stage.py")
    assert shared - set(NOT_A_PLAN_RULE) == SHARED == covered(FailureLimits().rules())
    position = codes_in(*sorted((PACKAGE / "stages/position").rglob("*.py")))
    clearance = {"type": "clearance", "fail": True}
    judge = Judge.create(validators=[*p2c.DEFAULT_VALIDATORS["position"], clearance])
    rules = judge.rules()
    assert position <= covered(rules), sorted(position - covered(rules))


@pytest.mark.parametrize("name", BUILTIN_TESTS)
def test_every_rule_of_the_judge_is_in_the_prompt(name: str) -> None:
    """The prompt states every rule of the judge that will judge the answer, in full."""
    category = {"hit": "hammer", "support": "table", "rolling": "truck"}[name.split(".")[0]]
    pipe = p2c.Pipeline(function_test=name)
    prompt = pipe.build_prompt(category)
    judge = pipe.judge_for(category)
    rules = judge.rules()
    text = prompt.text
    for rule in rules:
        assert rule.text in text, rule.text
    assert render_rules(rules) in text
    assert function_tests.entry(name).obj().rules()[-1].text in text


def _changed(value: object) -> object:
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 3
    return value * 1.7 + 0.3  # type: ignore[operator]


def _numeric_options(factory: type) -> dict[str, object]:
    parameters = inspect.signature(factory).parameters.values()
    return {
        p.name: p.default
        for p in parameters
        if isinstance(p.default, int | float) and not isinstance(p.default, bool)
    }


@pytest.mark.parametrize("name", BUILTIN_TESTS)
def test_every_option_of_a_test_changes_its_rules(name: str) -> None:
    """Rules are generated from the options: change any option and its sentence changes (so the
    thresholds the prompt states are the ones the test applies)."""
    factory = function_tests.entry(name).obj
    default = render_rules(factory().rules())
    options = _numeric_options(factory)
    assert options
    for option, value in options.items():
        changed = render_rules(factory(**{option: _changed(value)}).rules())
        assert changed != default, f"{name}: option {option} is not stated in its rules"


@pytest.mark.parametrize("settings", [PlacementSettings, FailureLimits, PhysicsSettings])
def test_every_verdict_setting_changes_the_rules(settings: type) -> None:
    default = render_rules(settings().rules())
    unstated = UNSTATED_OPTIONS.get(settings, {})
    for item in dataclasses.fields(settings):
        value = getattr(settings(), item.name)
        if item.name in unstated or not isinstance(value, int | float) or isinstance(value, bool):
            continue
        kwargs = {item.name: _changed(value)}
        if item.name == "timestep_s":
            continue
        changed = render_rules(settings(**kwargs).rules())
        assert changed != default, f"{settings.__name__}.{item.name} is not stated in its rules"


def test_validator_options_are_stated() -> None:
    assert "0.2 mm" in render_rules(CollisionCheck(tolerance_mm=0.2).rules())
    assert "0.3 mm" in render_rules(ContactsCheck(tolerance_mm=0.3).rules())
    assert ClearanceCheck().rules() == ()  # advisory: it decides no verdict
    assert "4 mm apart" in render_rules(ClearanceCheck(min_gap_mm=4, fail=True).rules())


def test_a_pipeline_prompt_states_its_own_settings() -> None:
    """The prompt a pipeline sends states the thresholds of that pipeline's judge."""
    pipe = p2c.Pipeline(
        validators=[*p2c.DEFAULT_VALIDATORS["format"], {"type": "collision", "tolerance_mm": 0.25},
                    "contacts", "connectivity"],
        placement={"hole_clearance_mm": 1.5},
        limits={"ground_mm": 3.0},
        physics={"scale": 20.0},
        function_test={"type": "rolling.v3", "min_stance_mm": 7.0},
    )  # fmt: skip
    text = pipe.build_prompt("truck").text
    assert "overlap by more than 0.25 mm" in text
    assert "plus 1.5 mm on every side" in text
    assert "farther than 3 mm from the ground" in text
    assert "scaled x20" in text and "1 m in simulation (50 mm of the craft)" in text
    assert "at least 7 mm inside the area" in text


def test_the_rules_answer_the_questions_of_the_real_trial() -> None:
    """What a real LLM could not find in the prompt (issue 21): grip and hit part, pushed part,
    ground placement, the scale of support's 1 cm, hole sizes and sliding."""
    hit = build_prompt("hammer").text
    assert "every part with exec_function true is a hit part" in hit
    assert "the part farthest from the hit parts along the connections" in hit
    rolling = build_prompt("skateboard").text
    assert "the part named in the most connections" in rolling
    assert "a connection written on both parts counts twice" in rolling
    assert "its lowest point is on the ground (z = 0)" in rolling
    support = build_prompt("table").text
    assert "0.01 m in simulation (1 mm of the craft)" in support
    assert "plus 0.5 mm on every side" in support and "more than 42 mm tall" in support
    assert "slides along the hole's axis" in support


def test_a_user_test_without_rules_is_described_once() -> None:
    @function_tests.register("lab.tilt.v1")
    def tilt(sim: object, rng: object, *, max_deg: float = 5.0) -> bool:
        """The craft is tilted; it must not fall."""
        return True

    try:
        text = build_prompt("chair", function="lab.tilt").text
        assert text.count("The craft is tilted; it must not fall.") == 1
        assert "physics.separated" in text  # the shared rules still apply to it
    finally:
        function_tests.unregister("lab.tilt.v1")


def test_the_paper_prompt_set_states_no_rule() -> None:
    """The paper's prompt holds only the paper's inputs: no rules, no test description."""
    paper = p2c.Pipeline(prompts="paper").build_prompt("truck")
    assert "physics.separated" not in paper.text and "Rules" not in paper.text
    assert paper.messages[0]["role"] == "user"  # the paper sends no system message


def test_user_components_state_their_rules() -> None:
    """A validator or a test of one's own states its rules through ``rules()``; anything but
    ``Rule`` objects is a configuration error that names the component."""
    from prompt2craft.errors import ConfigurationError
    from prompt2craft.stages.validation import Validator

    class Level(Validator):
        stage = "position"

        def check(self, context: object) -> p2c.StageReport:
            return p2c.StageReport(stage="position")

        def rules(self) -> tuple[Rule, ...]:
            return (Rule(("position.level",), "The deck must be level (position.level)."),)

    class Tilt(FunctionTest):
        name = "lab.tilt"
        description = "Tilted, it must stay up."

        def evaluate(self, sim: object) -> p2c.Outcome:
            return p2c.Outcome(ok=True)

        def rules(self) -> tuple[Rule, ...]:  # no scale keyword: still called
            return (Rule(("physics.lab.tilt.fell",), "Tilted by 10 degrees, it must not fall."),)

    judge = Judge.create(validators=[*p2c.DEFAULT_VALIDATORS["position"], Level()],
                         function_test=Tilt())  # fmt: skip
    text = render_rules(judge.rules())
    assert "The deck must be level" in text and "Tilted by 10 degrees" in text

    class Bad(Level):
        def rules(self) -> tuple[Rule, ...]:
            return ("a plain string",)  # type: ignore[return-value]

    with pytest.raises(ConfigurationError, match=r"Bad.rules\(\) returned a str"):
        Judge.create(validators=[Bad()]).rules()


def test_docs_list_the_rules_the_code_states() -> None:
    """docs/prompts.md lists every rule as the code states it with the default settings."""
    docs = (PACKAGE.parent / "docs" / "prompts.md").read_text("utf-8")
    rules = [*Judge.create(function_test="rolling.v1").rules()]
    for name in ("hit.v1", "support.v1", "hit.v3", "support.v3", "rolling.v3"):
        rules += function_tests.build(name).rules()
    for rule in rules:
        assert f"| {rule.text} |" in docs, f"docs/prompts.md lacks: {rule.text[:80]}"
