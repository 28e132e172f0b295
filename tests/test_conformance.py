"""Conformance: every registered component of every registry passes the same checks."""

from __future__ import annotations

from typing import Any

import pytest

import prompt2craft as p2c
from prompt2craft.category import FUNCTIONS
from prompt2craft.llm.base import LLMBackend, LLMRequest, LLMResponse
from prompt2craft.registry import ALL_REGISTRIES, PLAIN_NAME, VERSIONED_NAME, Registry
from prompt2craft.validation import ValidationContext

ALL_ENTRIES = [
    pytest.param(registry, name, id=f"{registry.kind}:{name}")
    for registry in ALL_REGISTRIES
    for name in registry.names()
]

# Options a backend needs to be constructed offline; others are built without arguments.
BACKEND_OPTIONS: dict[str, dict[str, Any]] = {
    "replay.v1": {"responses": [p2c.get_category("hammer").template_json()]},
}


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
def test_llm_backend_answers_a_request(name: str) -> None:
    backend = p2c.llm_backends.get(name)(**BACKEND_OPTIONS.get(name, {}))
    assert isinstance(backend, LLMBackend)
    prompt = p2c.build_prompt("hammer")
    response = backend.complete(
        LLMRequest(messages=prompt.messages, category="hammer", function="hit")
    )
    assert isinstance(response, LLMResponse) and isinstance(response.text, str)
    assert response.finish_reason in ("stop", "length", "content_filter", "error", "other")


@pytest.mark.parametrize("name", entries(p2c.validators))
def test_validator_passes_every_shipped_template(name: str) -> None:
    validator = p2c.validators.get(name)
    assert validator.stage in ("format", "position")
    if validator.stage != "format":
        pytest.skip("position validators need an assembly (placement)")
    for category in p2c.categories.names():
        template = p2c.get_category(category).template
        report = validator.check(ValidationContext(plan=template, scene=p2c.default_scene()))
        assert report.stage == "format"
        assert report.ok, (category, report)


@pytest.mark.parametrize("name", entries(p2c.validators))
def test_validator_codes_belong_to_its_stage_and_are_documented(name: str) -> None:
    from prompt2craft.plan.parse import FORMAT_CODES

    validator = p2c.validators.get(name)
    broken = p2c.CraftPlan.model_validate(
        [
            {
                "Name": "A_1",
                "Available_obj": "no_such_object",
                "Orientation": "TOP_BOTTOM",
                "Modifications": [
                    {
                        "Name": "H",
                        "Align_x": "CENTER",
                        "Align_y": "CENTER",
                        "Align_z": "HIGH_LOW_FULL",
                    }
                ],
                "Connections": [
                    {
                        "to_part": "A_1",
                        "contact_type": "Surface",
                        "type": "FIXED",
                        "to_face": "TOP",
                        "align_x": "CENTER",
                        "align_y": "CENTER",
                    }
                ],
            },
            {
                "Name": "A_1",
                "Available_obj": "block_100x30x30",
                "Orientation": [1, 2, 3],
                "Connections": [
                    {
                        "to_part": "Z_9",
                        "contact_type": "Inserted",
                        "type": "FIXED",
                        "to_modification": "Q",
                    }
                ],
            },
        ]
    )
    report = validator.check(ValidationContext(plan=broken, scene=p2c.default_scene()))
    assert not report.ok, f"{name} found nothing wrong in a plan broken in every way"
    for failure in report.failures:
        assert failure.code.startswith(f"{validator.stage}.")
        if validator.stage == "format":
            assert failure.code in FORMAT_CODES
        assert failure.message


@pytest.mark.parametrize("name", entries(p2c.categories))
def test_category_is_complete(name: str) -> None:
    category = p2c.get_category(name)
    assert category.name == name
    assert category.function in FUNCTIONS or category.function in p2c.function_tests
    assert category.heuristics.minimal_parts and category.heuristics.constraint
    assert p2c.parse_plan(category.template_json()).ok
    assert p2c.build_prompt(name).messages
