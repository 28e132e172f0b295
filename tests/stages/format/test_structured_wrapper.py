"""The structured-output wrapper ``{"parts": [...]}`` is read as the plan, prose around or not."""

from __future__ import annotations

import json
from typing import Any

import pytest

from prompt2craft.llm.structured import WRAPPER_KEY, plan_response_schema
from prompt2craft.model.category import categories
from prompt2craft.model.plan import normalize_token
from prompt2craft.stages.format.parse import PLAN_KEYS, parse_plan


def parts(name: str = "hammer") -> list[dict[str, Any]]:
    return json.loads(categories.get(name).template.to_json())


def test_the_wrapper_key_is_a_plan_key() -> None:
    assert normalize_token(WRAPPER_KEY) in PLAN_KEYS
    assert plan_response_schema()["required"] == [WRAPPER_KEY]


@pytest.mark.parametrize("category", ["hammer", "truck"])
@pytest.mark.parametrize(
    "layout",
    [
        "{}",  # the bare object, as a provider answers under a response schema
        "Here is the plan:\n{}\nIt should roll.",  # prose around it
        "Sure.\n```json\n{}\n```\n",  # in a fence
    ],
)
def test_the_wrapped_plan_is_the_plan(category: str, layout: str) -> None:
    bare = parse_plan(json.dumps(parts(category)))
    wrapped = parse_plan(layout.replace("{}", json.dumps({WRAPPER_KEY: parts(category)}, indent=2)))
    assert bare.ok and wrapped.ok, wrapped.codes
    assert wrapped.plan == bare.plan
    assert not wrapped.report.warnings


def test_the_wrapper_as_parsed_json_is_the_plan() -> None:
    assert parse_plan({WRAPPER_KEY: parts()}).plan == parse_plan(parts()).plan


@pytest.mark.parametrize("inside", [[], "none", [1, 2], {}])
def test_a_wrapper_without_parts_is_no_plan(inside: object) -> None:
    result = parse_plan(json.dumps({WRAPPER_KEY: inside}))
    assert not result.ok
    assert result.codes == ["format.no_parts"]
