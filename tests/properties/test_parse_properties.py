"""Property tests: parse_plan never raises, and its result is always well formed."""

from __future__ import annotations

import json
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from prompt2craft.model.category import categories
from prompt2craft.stages.format.parse import FORMAT_CODES, PlanResult, parse_plan

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

TEMPLATES = {
    name: json.loads(categories.get(name).template.to_json()) for name in categories.names()
}


def well_formed(result: PlanResult) -> None:
    """What every caller relies on, whatever the input."""
    assert isinstance(result, PlanResult)
    assert result.ok == (result.plan is not None) == (not result.failures)
    assert result.report.stage == "format"
    for failure in result.failures:
        assert failure.code in FORMAT_CODES, failure.code
        assert isinstance(failure.message, str) and failure.message.strip()
    assert all(isinstance(warning, str) and warning for warning in result.report.warnings)
    json.loads(result.model_dump_json())  # always exportable


# ----------------------------------------------------------------------------------- strategies

scalars = (
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=20)
    | st.sampled_from(["Name", "HOLE", "Inserted", "TOP_BOTTOM", "block_100x30x30", "Head_1"])
)
json_values = st.recursive(
    scalars,
    lambda children: (
        st.lists(children, max_size=5)
        | st.dictionaries(
            st.text(max_size=10) | st.sampled_from(["Name", "parts", "Orientation", "Connections"]),
            children,
            max_size=5,
        )
    ),
    max_leaves=25,
)
prose = st.text(max_size=40)


@st.composite
def wrapped_json(draw: st.DrawFn) -> str:
    text = json.dumps(draw(json_values), allow_nan=True, indent=draw(st.sampled_from([None, 2])))
    style = draw(st.sampled_from(["bare", "prose", "fence", "fence-tag", "cut"]))
    if style == "prose":
        return f"{draw(prose)} {text} {draw(prose)}"
    if style == "fence":
        return f"{draw(prose)}\n```\n{text}\n```\n{draw(prose)}"
    if style == "fence-tag":
        return f"```json\n{text}\n```"
    if style == "cut":
        return text[: draw(st.integers(0, len(text)))]
    return text


def paths(value: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path to a value inside nested dicts and lists."""
    found = [prefix] if prefix else []
    if isinstance(value, dict):
        for key, child in value.items():
            found += paths(child, (*prefix, key))
    elif isinstance(value, list):
        for index, child in enumerate(value):
            found += paths(child, (*prefix, index))
    return found


def container(value: Any, path: tuple[Any, ...]) -> Any:
    for step in path[:-1]:
        value = value[step]
    return value


@st.composite
def mutated_template(draw: st.DrawFn) -> tuple[str, list[dict[str, Any]]]:
    """A template with one structured mutation, and the mutation's name."""
    plan = json.loads(json.dumps(TEMPLATES[draw(st.sampled_from(sorted(TEMPLATES)))]))
    kind = draw(st.sampled_from(["delete", "replace", "enum", "duplicate", "drop", "rename"]))
    index = draw(st.integers(0, len(plan) - 1))
    if kind in ("delete", "replace", "enum"):
        choices = paths(plan[index])
        if kind == "enum":
            choices = [p for p in choices if isinstance(container(plan[index], p)[p[-1]], str)]
        path = draw(st.sampled_from(choices))
        parent = container(plan[index], path)
        if kind == "delete":
            del parent[path[-1]]
        elif kind == "replace":
            parent[path[-1]] = draw(json_values)
        else:
            parent[path[-1]] = draw(st.text(max_size=12))
    elif kind == "duplicate":
        plan.append(json.loads(json.dumps(plan[index])))
    elif kind == "drop":
        del plan[index]
    else:
        plan[index]["Name"] = draw(st.from_regex(r"[A-Z][a-z]{2,6}_[0-9]", fullmatch=True))
    return kind, plan


# ----------------------------------------------------------------------------------- properties


@SETTINGS
@given(st.text(max_size=300))
def test_any_text(text: str) -> None:
    well_formed(parse_plan(text))


@SETTINGS
@given(st.binary(max_size=300))
def test_any_bytes(data: bytes) -> None:
    well_formed(parse_plan(data))


@SETTINGS
@given(wrapped_json())
def test_any_json_value_in_prose_or_fences(text: str) -> None:
    well_formed(parse_plan(text))


@SETTINGS
@given(json_values)
def test_any_parsed_json_value(value: Any) -> None:
    if isinstance(value, list | dict):
        well_formed(parse_plan(value))


@SETTINGS
@given(mutated_template(), st.booleans())
def test_mutated_templates(mutation: tuple[str, list[dict[str, Any]]], as_text: bool) -> None:
    kind, plan = mutation
    result = parse_plan(json.dumps(plan, allow_nan=True) if as_text else plan)
    well_formed(result)
    if kind == "duplicate":
        assert "format.duplicate_name" in result.codes
    if kind == "delete" and not result.ok:
        assert result.failures[0].message


@SETTINGS
@given(st.sampled_from(sorted(TEMPLATES)), st.data())
def test_dropping_a_referenced_part_is_reported(name: str, data: st.DataObject) -> None:
    plan = TEMPLATES[name]
    referenced = sorted({c["to_part"] for part in plan for c in part.get("Connections", [])})
    dropped = data.draw(st.sampled_from(referenced))
    result = parse_plan([part for part in plan if part["Name"] != dropped])
    well_formed(result)
    assert "format.dangling_reference" in result.codes
    assert any(f"'{dropped}'" in failure.message for failure in result.failures)


# ----------------------------------------------------------------------------------- pathological


@pytest.mark.parametrize(
    ("answer", "code"),
    [
        ("[" * 200_000, "format.too_deep"),
        ('{"a":' * 40_000, "format.too_deep"),
        ('[{"a":' * 40_000, "format.too_deep"),
        ("[{" * 100_000, "format.bad_json"),
        ("{ we need braces " * 10_000, "format.no_json"),
        ('"' * 200_000, "format.no_json"),
        ("[]" * 100_000, "format.no_parts"),
        ("x" * 300_000, "format.too_large"),
        ('["' + "a" * 250_000, "format.bad_json"),
        ("[" + ' "["' * 60_000, "format.bad_json"),  # brackets inside strings are not starts
        ("```" * 60_000, "format.no_json"),
    ],
    ids=[
        "brackets",
        "objects",
        "mixed",
        "invalid",
        "prose-braces",
        "quotes",
        "empty-lists",
        "huge",
        "string",
        "bracket-strings",
        "fences",
    ],
)
def test_pathological_inputs_get_the_right_code(answer: str, code: str) -> None:
    result = parse_plan(answer)
    well_formed(result)
    assert result.codes == [code]
