"""The physics function tests: every template passes its own; broken crafts fail for the right
reason; runs are deterministic; divergence is its own outcome; custom tests in a few lines."""

from __future__ import annotations

import json
from typing import Any

import pytest

import prompt2craft as p2c
from prompt2craft.physics.simulation import (
    FunctionTest,
    Outcome,
    Simulation,
    function_test,
    run_function_test,
)

CATEGORIES = sorted(p2c.categories.names())


def template(name: str) -> list[dict[str, Any]]:
    return json.loads(p2c.get_category(name).template_json())


def assembly_of(parts: list[dict[str, Any]]) -> p2c.Assembly:
    plan = p2c.parse_plan(parts)
    assert plan.ok, plan.report
    position = p2c.check_position(plan.plan)
    assert position.ok, position.report
    assert position.assembly is not None
    return position.assembly


def run(parts: list[dict[str, Any]], test: str, **options: Any) -> p2c.StageReport:
    return run_function_test(test, assembly_of(parts), **options).report


@pytest.mark.parametrize("name", CATEGORIES)
def test_every_template_passes_its_own_function_test(name: str) -> None:
    category = p2c.get_category(name)
    result = run_function_test(category.function, assembly_of(template(name)))
    assert result.success, result.report
    assert result.test == f"{category.function}.v1"


def test_rolling_measures_turns_distance_and_drift() -> None:
    report = run(template("truck"), "rolling")
    measured = report.measurements
    assert measured["pushed_part"] == "Chassis_1"  # the most-connected part
    assert measured["forward_m"] >= 1.0 and measured["drift_m"] <= 0.2 * measured["forward_m"]
    assert all(turns >= 1.0 for turns in measured["turns"].values())


def test_wheels_that_do_not_touch_the_ground_do_not_turn() -> None:
    bus = template("bus")
    for part in bus:
        if part["Name"].startswith("Wheel"):
            part["Available_obj"] = "disc_d30_l10"  # radius 15 < the axle's 25 mm height
    report = run(bus, "rolling")
    assert report.codes == ["physics.rolling.not_enough_rotation"]
    assert "'Wheel_1' 0.0" in report.failures[0].message


def test_wheels_that_cannot_turn_fail() -> None:
    bus = template("bus")
    for part in bus:
        for connection in part["Connections"]:
            if connection["contact_type"] == "Inserted":
                connection["type"] = "FIXED"  # axles glued into the body
    report = run(bus, "rolling")
    assert report.codes == ["physics.rolling.not_enough_rotation"]
    assert report.failures[0].details["forward_m"] < 0.1


def test_table_with_its_legs_under_one_side_tips() -> None:
    table = [part for part in template("table") if part["Name"] not in ("Leg_3", "Leg_4")]
    report = run(table, "support")
    assert report.codes == ["physics.ground_contact"]
    assert "'Tabletop_1' did not touch the ground at the start" in report.failures[0].message


def test_loose_board_balanced_on_a_rod_slides_off_under_the_push() -> None:
    table = template("table")
    table[0]["exec_function"] = False
    on_top = {
        "contact_type": "Surface",
        "to_face": "BOTTOM",
        "align_x": "CENTER",
        "align_y": "CENTER",
    }
    table.append(
        {"Name": "Rod_1", "Available_obj": "rod_d25_l150", "Orientation": "LEFT_RIGHT",
         "Connections": [{"to_part": "Tabletop_1", "type": "FIXED", **on_top}]}
    )  # fmt: skip
    table.append(
        {"Name": "Board_1", "Available_obj": "plank_250x60x10", "Orientation": [250, 60, 10],
         "exec_function": True,
         "Connections": [{"to_part": "Rod_1", "type": "NON_FIXED", **on_top}]}
    )  # fmt: skip
    report = run(table, "support")
    assert report.codes[0] in ("physics.support.moved", "physics.separated")
    assert "'Board_1'" in report.failures[0].message


def test_hammer_whose_head_is_covered_misses_the_peg() -> None:
    hammer = template("hammer")
    hammer[0]["Modifications"] = []
    centred = {"contact_type": "Surface", "type": "FIXED", "to_face": "TOP", "align_x": "CENTER",
               "align_y": "CENTER"}  # fmt: skip
    hammer[1]["Connections"] = [{"to_part": "Plate_1", **centred}]
    hammer.append(
        {"Name": "Plate_1", "Available_obj": "panel_150x120x10", "Orientation": [150, 120, 10],
         "Connections": [{"to_part": "Head_1", **centred}]}
    )  # fmt: skip
    report = run(hammer, "hit")
    assert report.codes == ["physics.hit.missed"]
    assert report.failures[0].details["first_contact"] == "Handle_1"


def test_loose_hammer_head_separates() -> None:
    hammer = template("hammer")
    hammer[1]["Connections"][0]["type"] = "NON_FIXED"
    report = run(hammer, "hit")
    assert report.codes == ["physics.separated"]


def test_hit_measures_the_peg() -> None:
    measured = run(template("hammer"), "hit").measurements
    assert measured["first_contact"] == "Head_1"
    assert measured["peg_depth_mm"] >= measured["required_depth_mm"]


@pytest.mark.parametrize("test", ["rolling", "support"])
def test_same_input_same_verdict_and_measurements(test: str) -> None:
    name = "skateboard" if test == "rolling" else "chair"
    first = run(template(name), test, seed=3)
    second = run(template(name), test, seed=3)
    assert first.codes == second.codes
    assert first.measurements == second.measurements


def test_divergence_is_physics_unstable_not_a_pass() -> None:
    """A test that kicks the craft with an absurd force makes the simulation blow up: the verdict
    is physics.unstable, neither a pass nor the test's own failure."""

    class Kick(FunctionTest):
        """Kicks the tabletop with 1e15 N and would otherwise pass."""

        name = "kick"
        duration_s = 0.5

        def before_step(self, sim: Simulation, rng: Any) -> None:
            sim.apply_force("Tabletop_1", (1e15, 0.0, 1e15))

        def evaluate(self, sim: Simulation) -> Outcome:
            return Outcome(success=True)

    result = run_function_test(Kick(), assembly_of(template("table")))
    assert not result.success
    assert result.report.codes == ["physics.unstable"]
    assert result.simulated_s < 0.5  # stopped at the divergence, not reset and run on


def test_custom_function_test_in_a_notebook_cell() -> None:
    """The ~10-line function-style test of docs/function-tests.md."""

    @function_test("lab.stands_still.v1")
    def stands_still(sim: Simulation, rng: Any) -> Outcome:
        """The craft stays put for a second under gravity alone."""
        start = sim.position("Tabletop_1")
        sim.run(1.0)
        moved = float(((sim.position("Tabletop_1") - start) ** 2).sum() ** 0.5)
        return Outcome(success=moved < 0.001, measurements={"moved_m": moved})

    try:
        result = run_function_test("lab.stands_still", assembly_of(template("table")))
        assert result.success and result.measurements["moved_m"] < 0.001
        assert result.simulated_s == pytest.approx(1.0)
    finally:
        p2c.function_tests.unregister("lab.stands_still.v1")


def test_custom_class_test_with_hooks_in_order() -> None:
    calls: list[str] = []

    class SidePush(FunctionTest):
        """Pushed sideways, the table slides but does not tip."""

        name = "side_push"
        duration_s = 0.2

        def initialize(self, sim: Simulation, rng: Any) -> None:
            calls.append("initialize")

        def before_step(self, sim: Simulation, rng: Any) -> None:
            if calls[-1] != "before":
                calls.append("before")
            sim.apply_force("Tabletop_1", (0.0, 300.0, 0.0))

        def evaluate(self, sim: Simulation) -> Outcome:
            calls.append("evaluate")
            return Outcome(success=True)

    result = run_function_test(SidePush(), assembly_of(template("table")))
    assert result.success and calls == ["initialize", "before", "evaluate"]
