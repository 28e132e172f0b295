"""``support.v3``: the top surfaces are found from the geometry, must be raised on supports that
reach the ground, and carry ``support.v2``'s walking edge load. Sound crafts pass; a board on the
floor, an upside-down table, a chair on its seat, a flagged foot under a top, a top on one thin
pole and a hung board fail with their own codes (the first four pass ``support.v2``)."""

from __future__ import annotations

import json
from typing import Any

import pytest
from plans import template_parts as template

import prompt2craft as p2c
from prompt2craft.llm import get_backend
from prompt2craft.model.exchange import LLMRequest
from prompt2craft.stages.physics.functions.base import function_tests

CENTRED = {"align_x": "CENTER", "align_y": "CENTER"}


def under(to_part: str, face: str = "TOP", **align: str) -> dict[str, Any]:
    return {"to_part": to_part, "contact_type": "Surface", "type": "FIXED", "to_face": face,
            **(align or CENTRED)}  # fmt: skip


def posed(parts: list[dict[str, Any]]) -> p2c.Assembly:
    """The craft's assembly; every craft here passes the position stage."""
    position = p2c.check_position(p2c.parse_plan(json.dumps(parts)).plan)
    assert position.ok, position.report
    return position.assembly


def run(parts: list[dict[str, Any]], test: Any = "support.v3", seed: int = 0) -> p2c.FunctionResult:
    return p2c.run_function_test(test, posed(parts), seed=seed)


# ---------------------------------------------------------------- the crafts


def board_on_floor() -> list[dict[str, Any]]:
    return [{"Name": "Board_1", "Available_obj": "panel_250x150x15", "Orientation": [150, 250, 15],
             "Connections": [], "exec_function": True}]  # fmt: skip


def upside_down_table() -> list[dict[str, Any]]:
    parts = template("table")
    for leg in parts[1:]:
        leg["Connections"][0]["to_face"] = "BOTTOM"  # the leg's bottom on the top: legs up
    return parts


def chair_on_its_seat() -> list[dict[str, Any]]:
    return [part for part in template("chair") if not part["Name"].startswith("Leg")]


def flagged_foot_under_a_top() -> list[dict[str, Any]]:
    top = template("table")[0] | {"exec_function": False}
    foot = {"Name": "Foot_1", "Available_obj": "block_40x40x20", "Orientation": [40, 40, 20],
            "Connections": [under("Tabletop_1")], "exec_function": True}  # fmt: skip
    return [top, foot]


def top_on_a_thin_pole() -> list[dict[str, Any]]:
    pole = {"Name": "Pole_1", "Available_obj": "rod_d10_l120", "Orientation": "TOP_BOTTOM",
            "Connections": [under("Tabletop_1")], "exec_function": False}  # fmt: skip
    return [template("table")[0], pole]


def hung_board() -> list[dict[str, Any]]:
    """A board hung under a crossbar on two posts, touching neither post: held from above."""
    bar = {"Name": "Crossbar_1", "Available_obj": "beam_150x20x20", "Orientation": [20, 150, 20],
           "Connections": [], "exec_function": False}  # fmt: skip
    posts = [
        {"Name": f"Post_{i}", "Available_obj": "beam_150x20x20", "Orientation": [20, 20, 150],
         "Connections": [under("Crossbar_1", align_x="CENTER", align_y=side)],
         "exec_function": False}
        for i, side in ((1, "LEFT"), (2, "RIGHT"))
    ]  # fmt: skip
    board = {"Name": "Board_1", "Available_obj": "board_100x100x10", "Orientation": [100, 100, 10],
             "Connections": [under("Crossbar_1")], "exec_function": True}  # fmt: skip
    return [bar, *posts, board]


# ---------------------------------------------------------------- registry


def test_v3_is_registered_and_describes_its_bounds() -> None:
    assert function_tests.entry("support").name == "support.v1"  # unversioned: the paper's
    test = function_tests.build("support.v3", min_raise_mm=80)
    assert test.to_config() == {"type": "support.v3", "min_raise_mm": 80}
    assert "raised at least 80 mm" in test.describe() and "edges" in test.describe()


# ---------------------------------------------------------------- sound crafts pass


@pytest.mark.parametrize(
    ("name", "surface", "clearance"),
    [("table", "Tabletop_1", 150.0), ("chair", "Seat_1", 120.0), ("bookshelf", "Shelf_3", 240.0)],
)
def test_templates_pass_with_their_surface_found_from_the_geometry(
    name: str, surface: str, clearance: float
) -> None:
    result = run(template(name))
    assert result.ok, result.report
    measured = result.report.measurements
    assert measured["surfaces"] == [surface]  # the chair's backrest top (10 mm) is not a surface
    assert measured["clearance_mm"] == {surface: clearance}
    assert measured["supports"][surface]  # a leg or side panel, down to the ground
    assert surface in measured["loaded_parts"]
    assert len(measured["load_points_mm"][surface]) == 9
    assert measured["max_displacement_m"] < 0.001


def test_bookshelf_loads_its_flagged_bottom_shelf_without_requiring_it_raised() -> None:
    measured = run(template("bookshelf")).report.measurements
    assert measured["loaded_parts"] == ["Shelf_1", "Shelf_2", "Shelf_3"]
    assert measured["surfaces"] == ["Shelf_3"]


def test_flags_on_a_leg_still_load_the_top() -> None:
    table = template("table")
    table[0]["exec_function"], table[1]["exec_function"] = False, True
    result = run(table)
    assert result.ok, result.report
    assert result.report.measurements["loaded_parts"] == ["Tabletop_1", "Leg_1"]


@pytest.mark.parametrize("category", ["table", "chair", "bookshelf"])
def test_offline_variations_at_seed_0_get_the_v2_verdict(category: str) -> None:
    """Variations that pass the position stage: v3 adds no failure to a craft v2 passes (the ones
    v2 fails have a short leg and tip under the edge load, in v3 too)."""
    backend = get_backend("offline", temperature=1.0, fenced=False)
    judged = 0
    for sample in range(6):
        request = LLMRequest(
            messages=({"role": "user", "content": "x"},), category=category, seed=0, sample=sample
        )
        plan = p2c.parse_plan(backend.variation(request).plan_json)
        position = p2c.check_position(plan.plan) if plan.ok else None
        if position is None or not position.ok:
            continue
        v2 = p2c.run_function_test("support.v2", position.assembly)
        v3 = p2c.run_function_test("support.v3", position.assembly)
        assert v3.report.codes == v2.report.codes, (sample, v3.report)
        judged += 1
    assert judged >= 1


# ---------------------------------------------------------------- adversarial crafts fail


@pytest.mark.parametrize(
    ("craft", "surface", "clearance"),
    [
        (board_on_floor, "Board_1", 0.0),
        (upside_down_table, "Tabletop_1", 0.0),  # the legs' ends (20 mm) are not surfaces
        (chair_on_its_seat, "Seat_1", 0.0),
        (flagged_foot_under_a_top, "Tabletop_1", 20.0),
    ],
)
def test_surface_on_or_near_the_floor_is_not_raised(
    craft: Any, surface: str, clearance: float
) -> None:
    assert run(craft(), "support.v2").ok  # the flags let it through v2
    result = run(craft())
    assert result.report.codes == ["physics.support.not_raised"]
    measured = result.report.measurements
    assert measured["surfaces"] == [surface]
    assert measured["clearance_mm"] == {surface: clearance}
    assert measured["required_clearance_mm"] == 50.0
    assert measured["steps"] == 0  # decided from the geometry, nothing simulated
    message = result.report.failures[0].message
    assert f"only {clearance:g} mm above the ground" in message and "at least 50 mm" in message


def test_not_raised_bound_is_an_option() -> None:
    result = run(flagged_foot_under_a_top(), {"type": "support.v3", "min_raise_mm": 15})
    assert "physics.support.not_raised" not in result.report.codes
    # a fraction of the craft's height: 25 % of the table's 165 mm is 41.25 mm
    measured = run(template("table"), {"type": "support.v3", "min_raise_fraction": 0.95})
    assert measured.report.codes == ["physics.support.not_raised"]
    assert measured.report.measurements["required_clearance_mm"] == 156.75


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_top_on_one_thin_central_pole_tips(seed: int) -> None:
    result = run(top_on_a_thin_pole(), seed=seed)
    assert result.report.codes == ["physics.support.tipped"], seed
    measured = result.report.measurements
    assert measured["supports"] == {"Tabletop_1": ["Pole_1"]}  # raised and supported: it tips
    xs = [point[0] for point in measured["load_points_mm"]["Tabletop_1"]]
    assert max(xs) > 55 and min(xs) < -55  # loads near the edges, not only the centre


def test_board_hung_from_above_is_unsupported() -> None:
    result = run(hung_board())
    assert result.report.codes == ["physics.support.unsupported"]
    measured = result.report.measurements
    assert measured["surfaces"] == ["Board_1"] and measured["clearance_mm"] == {"Board_1": 140.0}
    assert measured["supports"] == {"Board_1": None}
    assert "nothing holds it from below" in result.report.failures[0].message


def test_craft_without_a_flat_top_has_no_surface() -> None:
    rod = [{"Name": "Rod_1", "Available_obj": "rod_d20_l200", "Orientation": "FRONT_BACK",
            "Connections": [], "exec_function": True}]  # fmt: skip
    result = run(rod)
    assert result.report.codes == ["physics.support.no_surface"]
    assert result.report.measurements["surfaces"] == []


def test_same_craft_and_seed_give_the_same_measurements() -> None:
    first, second = run(top_on_a_thin_pole(), seed=1), run(top_on_a_thin_pole(), seed=1)
    assert first.report.measurements == second.report.measurements
