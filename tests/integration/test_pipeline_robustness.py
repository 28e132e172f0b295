"""Untrusted plans through every stage: no format-valid plan makes placement, the validators or
the physics raise; each problem is a classified failure."""

from __future__ import annotations

import json
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from plans import hole_across_a_rod

import prompt2craft as p2c
from prompt2craft.stages.physics.stage import run_function_test

SCENE = p2c.default_scene()
OBJECTS = SCENE.names
FACES = ["TOP", "BOTTOM", "LEFT", "RIGHT", "FRONT", "BACK"]
X, Y, Z = ["FRONT", "CENTER", "BACK"], ["LEFT", "CENTER", "RIGHT"], ["TOP", "CENTER", "BOTTOM"]


def natural_orientation(name: str) -> Any:
    obj = SCENE[name]
    return list(obj.size_mm) if obj.shape == "cuboid" else "LEFT_RIGHT"


@st.composite
def mutated_plans(draw: st.DrawFn) -> tuple[str, list[dict[str, Any]]]:
    """A template with some objects, faces, alignments and joint types changed."""
    category = draw(st.sampled_from(sorted(p2c.categories.names())))
    parts = json.loads(p2c.get_category(category).template_json())
    for part in parts:
        if draw(st.integers(0, 4)) == 0:
            part["Available_obj"] = draw(st.sampled_from(OBJECTS))
            part["Orientation"] = natural_orientation(part["Available_obj"])
        for connection in part["Connections"]:
            if connection["contact_type"] == "Surface" and draw(st.integers(0, 3)) == 0:
                connection["to_face"] = draw(st.sampled_from(FACES))
                connection["align_x"] = draw(st.sampled_from(X))
                connection["align_y"] = draw(st.sampled_from(Y))
                connection["align_z"] = draw(st.sampled_from(Z))
            if draw(st.integers(0, 5)) == 0:
                connection["type"] = draw(st.sampled_from(["FIXED", "NON_FIXED"]))
    return category, parts


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_plans())
def test_no_plan_escapes_the_classified_failures(case: tuple[str, list[dict[str, Any]]]) -> None:
    category, parts = case
    parsed = p2c.parse_plan(parts)
    if not parsed.ok:
        assert all(code.startswith("format.") for code in parsed.codes)
        return
    position = p2c.check_position(parsed.plan)
    assert all(code.startswith("position.") for code in position.report.codes)
    if position.assembly is None:
        assert not position.ok
        return
    result = run_function_test(p2c.get_category(category).function, position.assembly)
    assert result.ok == (not result.report.failures)
    assert all(code.startswith("physics.") for code in result.report.codes)
    verdict = p2c.judge(parts, category=category)  # the same stages, chained
    if position.ok:
        assert verdict.ok == result.ok and verdict.codes == result.report.codes
    else:
        assert verdict.failed_stage == "position" and verdict.codes == position.report.codes


def test_a_hole_across_a_rod_places_and_is_simulated() -> None:
    """A rod with a hole across its axis places, validates and is simulated (its convex pieces:
    tests/stages/physics/test_cross_holes.py); it used to be physics.model_error."""
    position = p2c.check_position(p2c.parse_plan(hole_across_a_rod()).plan)
    assert position.ok, position.report
    result = run_function_test("hit", position.assembly)
    assert "physics.model_error" not in result.report.codes and result.simulated_s > 0
