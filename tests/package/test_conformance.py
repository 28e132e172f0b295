"""Conformance: every registered component of every registry passes the same checks."""

from __future__ import annotations

from typing import Any

import pytest
from loopback_llm import LoopbackLLM, Reply, loopback_server_fixture
from parts import box, position_context
from paths import REPO

import prompt2craft as p2c
from prompt2craft.llm.base import LLMBackend
from prompt2craft.model.assembly import Assembly, AssemblyConnection, HoleCut, PosedPart
from prompt2craft.model.category import FUNCTIONS
from prompt2craft.model.exchange import LLMRequest, LLMResponse
from prompt2craft.model.plan import ContactType, Face
from prompt2craft.registry import PLAIN_NAME, VERSIONED_NAME, Registry
from prompt2craft.stages.position.placement import place
from prompt2craft.stages.validation import ValidationContext

REGISTRY_NAMES = (
    "llm_backends",
    "geometry_kernels",
    "validators",
    "function_tests",
    "strategies",
    "critics",
    "categories",
    "part_generators",
)
ALL_REGISTRIES: tuple[Registry[object], ...] = tuple(getattr(p2c, name) for name in REGISTRY_NAMES)

ALL_ENTRIES = [
    pytest.param(registry, name, id=f"{registry.kind}:{name}")
    for registry in ALL_REGISTRIES
    for name in registry.names()
]

__all__ = ["loopback_server_fixture"]  # the fixture, used by name

HAMMER = p2c.get_category("hammer").template_json()

# Options a backend needs to be constructed offline; others are built without arguments.
BACKEND_OPTIONS: dict[str, dict[str, Any]] = {
    "replay.v1": {"responses": [HAMMER]},
    "scripted.v1": {"script": [HAMMER]},
}
NETWORK_BACKENDS = {"litellm.v1", "openai_compatible.v1"}
"""Backends that talk HTTP: built against the loopback server (``api_base``), never a provider."""


def entries(registry: Registry) -> list[Any]:
    return [pytest.param(name, id=name) for name in registry.names()]


@pytest.mark.parametrize(("registry", "name"), ALL_ENTRIES)
def test_every_component_is_named_described_and_retrievable(registry: Registry, name: str) -> None:
    pattern = VERSIONED_NAME if registry.versioned else PLAIN_NAME
    assert pattern.match(name)
    entry = registry.entry(name)
    assert entry.summary, f"{name} needs a docstring or description"
    assert entry.origin
    assert registry.get(name) is entry.obj
    assert registry.get(entry.base) is registry.entry(entry.base).obj  # latest version resolves


@pytest.mark.parametrize("name", entries(p2c.llm_backends))
def test_llm_backend_answers_a_request(
    name: str, loopback_server: LoopbackLLM, monkeypatch: pytest.MonkeyPatch
) -> None:
    options = dict(BACKEND_OPTIONS.get(name, {}))
    if name in NETWORK_BACKENDS:
        monkeypatch.setenv("PROMPT2CRAFT_FORBID_NETWORK_LLM", "1")
        loopback_server.reset()
        loopback_server.default = Reply(text=HAMMER)
        options.update(model="openai/loopback", api_base=loopback_server.url, api_key="sk-x")
    backend = p2c.llm_backends.build({"type": name, **options})
    assert isinstance(backend, LLMBackend)
    prompt = p2c.build_prompt("hammer")
    response = backend.complete(
        LLMRequest(messages=prompt.messages, category="hammer", function="hit")
    )
    assert isinstance(response, LLMResponse) and isinstance(response.text, str)
    assert response.finish_reason in ("stop", "length", "content_filter", "error", "other")


FAILURE_DOCS = (REPO / "docs" / "failure-codes.md").read_text()


def _template_context(category: str) -> ValidationContext:
    template = p2c.get_category(category).template
    assembly = place(template).assembly
    return ValidationContext(plan=template, scene=p2c.default_scene(), assembly=assembly)


def _broken_format_context() -> ValidationContext:
    """A plan broken in every way the format validators can see."""
    plan = p2c.CraftPlan.model_validate(
        [
            {"Name": "A_1", "Available_obj": "no_such_object", "Orientation": "TOP_BOTTOM",
             "Modifications": [{"Name": "H", "Align_x": "CENTER", "Align_y": "CENTER",
                                "Align_z": "HIGH_LOW_FULL"}],
             "Connections": [{"to_part": "A_1", "contact_type": "Surface", "type": "FIXED",
                              "to_face": "TOP", "align_x": "CENTER", "align_y": "CENTER"}]},
            {"Name": "A_1", "Available_obj": "block_100x30x30", "Orientation": [1, 2, 3],
             "Connections": [{"to_part": "Z_9", "contact_type": "Inserted", "type": "FIXED",
                              "to_modification": "Q"}]},
        ]
    )  # fmt: skip
    return ValidationContext(plan=plan, scene=p2c.default_scene())


def _broken_position_context() -> ValidationContext:
    """An assembly broken in every way the position validators can see: overlapping parts, a
    declared contact with a gap, a part outside its hole, a part connected to nothing, and
    unconnected parts 0.5 mm apart."""
    hole = HoleCut(
        name="Hole_1", axis=2, full=True, entry_face=Face.TOP, center_mm=(100, 0, 10),
        length_mm=20, diameter_mm=11, inserted_part="Pin_1",
    )  # fmt: skip
    pin = PosedPart(
        name="Pin_1", object_name="rod_d10_l40", shape="cylinder", center_mm=(130, 0, 10),
        extents_mm=(10, 10, 40), axis=2,
    )  # fmt: skip
    parts = (
        box("A_1", (0, 0, 10)),
        box("B_1", (10, 0, 10)),  # overlaps A_1 by 10 mm
        box("C_1", (0, 40, 10)),  # declared on A_1's left face, but 20 mm away
        box("Host_1", (100, 0, 10), holes=(hole,)),
        pin,  # 30 mm beside its hole
        box("Alone_1", (0, -200, 10)),
        box("Near_1", (0, -200, 30.5)),  # 0.5 mm above Alone_1, connected to nothing
    )
    surface = {"contact_type": ContactType.SURFACE, "fixed": True}
    connections = (
        AssemblyConnection(part="B_1", to_part="A_1", to_face=Face.BACK, **surface),
        AssemblyConnection(part="C_1", to_part="A_1", to_face=Face.RIGHT, **surface),
        AssemblyConnection(part="Host_1", to_part="B_1", to_face=Face.BACK, **surface),
        AssemblyConnection(
            part="Pin_1", to_part="Host_1", contact_type=ContactType.INSERTED, fixed=False,
            to_modification="Hole_1",
        ),
    )  # fmt: skip
    assembly = Assembly(parts=parts, connections=connections)
    return position_context(assembly)


@pytest.mark.parametrize("name", entries(p2c.validators))
def test_validator_passes_every_shipped_template(name: str) -> None:
    validator = p2c.validators.build(name)
    assert validator.stage in ("format", "position")
    for category in p2c.categories.names():
        report = validator.check(_template_context(category))
        assert report.stage == validator.stage
        assert report.ok, (category, report)


@pytest.mark.parametrize("name", entries(p2c.validators))
def test_validator_codes_belong_to_its_stage_and_are_documented(name: str) -> None:
    from prompt2craft.stages.format.parse import FORMAT_CODES

    # an advisory validator (warnings by default) is judged in its failing mode
    advisory = getattr(p2c.validators.get(name), "advisory", False)
    validator = p2c.validators.build({"type": name, "fail": True} if advisory else name)
    if validator.stage == "format":
        context = _broken_format_context()
    else:
        context = _broken_position_context()
    report = validator.check(context)
    assert not report.ok, f"{name} found nothing wrong in a craft broken in every way"
    for failure in report.failures:
        assert failure.code.startswith(f"{validator.stage}.")
        if validator.stage == "format":
            assert failure.code in FORMAT_CODES
        assert f"`{failure.code}`" in FAILURE_DOCS, f"{failure.code} is not in failure-codes.md"
        assert failure.message


@pytest.mark.parametrize("name", entries(p2c.function_tests))
def test_function_test_is_complete_and_passes_its_templates(name: str) -> None:
    from prompt2craft.registry import split_version
    from prompt2craft.stages.physics.functions.base import FunctionTest
    from prompt2craft.stages.physics.stage import run_function_test

    test = p2c.function_tests.build(name)
    assert isinstance(test, FunctionTest) and issubclass(p2c.function_tests.get(name), FunctionTest)
    assert test.describe(), f"{name} needs a description for the prompt"
    base = split_version(name)[0]
    for category in p2c.categories.names():
        if p2c.get_category(category).function == base:
            result = run_function_test(name, place(p2c.get_category(category).template).assembly)
            assert result.ok, (category, result.report)
            assert result.report.stage == "physics"
    if p2c.function_tests.entry(name).source == "builtin":  # its codes are documented
        assert f"`physics.{base}." in FAILURE_DOCS


@pytest.mark.parametrize("name", entries(p2c.categories))
def test_category_is_complete(name: str) -> None:
    category = p2c.get_category(name)
    assert category.name == name
    assert category.function in FUNCTIONS or category.function in p2c.function_tests
    assert category.heuristics.minimal_parts and category.heuristics.constraint
    assert p2c.parse_plan(category.template_json()).ok
    assert p2c.build_prompt(name).messages


@pytest.mark.parametrize("name", entries(p2c.strategies))
def test_strategy_stops_within_its_budget(name: str) -> None:
    """Fed failure after failure, a strategy re-prompts with prompts that follow the first, then
    stops; ``max_attempts()`` bounds the chain and a passing attempt is never re-prompted."""
    from prompt2craft.pipeline.strategies import Turn

    strategy = p2c.strategies.build(name)
    first = p2c.build_prompt("hammer")
    failed = p2c.judge("no plan here")
    history = [Turn(first, "no plan here", failed)]
    while (following := strategy.next_prompt(history)) is not None:
        assert following.attempt == history[-1].prompt.attempt + 1
        assert following.messages[:2] == first.messages[:2]
        history.append(Turn(following, "no plan here", failed))
        assert len(history) <= strategy.max_attempts() <= 10
    assert p2c.to_config(strategy)["type"] == p2c.strategies.entry(name).name


@pytest.mark.parametrize("name", entries(p2c.critics))
def test_critic_builds_from_its_name_and_its_config(name: str) -> None:
    critic = p2c.critics.build(name)
    assert isinstance(critic, p2c.Critic)
    spec = p2c.to_config(critic)
    assert spec["type"] == p2c.critics.entry(name).name
    assert p2c.to_config(p2c.critics.build(spec)) == spec
