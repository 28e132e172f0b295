"""The stricter function tests ``hit.v2``, ``support.v2`` and ``rolling.v2``: every template passes
its own; the crafts the paper's v1 tests let through fail for the stated reason; every failure
code fires; runs are deterministic; registering v2 changes no unversioned name."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from paths import REPO
from plans import judged
from plans import template_parts as template

import prompt2craft as p2c
from prompt2craft.stages.physics.functions.base import function_tests
from prompt2craft.stages.physics.functions.rolling_v2 import RollingPathTest

CATEGORIES = sorted(p2c.categories.names())
CENTRED_UNDER = {"contact_type": "Surface", "type": "FIXED", "to_face": "TOP",
                 "align_x": "CENTER", "align_y": "CENTER"}  # fmt: skip


def codes(parts: list[dict[str, Any]], test: Any) -> list[str]:
    return judged(parts, test).report.codes


# ---------------------------------------------------------------- registry


def test_unversioned_names_still_mean_the_paper_tests() -> None:
    for base in ("hit", "support", "rolling"):
        assert function_tests.entry(base).name == f"{base}.v1"
        assert function_tests.entry(f"{base}.v2").name == f"{base}.v2"
    result = p2c.judge(p2c.get_category("hammer").template_json(), function="hit")
    assert result.function_result is not None and result.function_result.test == "hit.v1"


def test_v2_tests_describe_themselves_for_the_prompt() -> None:
    for name in ("hit.v2", "support.v2", "rolling.v2"):
        test = function_tests.build(name)
        assert len(test.describe()) > 80 and test.name == name.split(".")[0]
    assert "swung" in function_tests.build("hit.v2").describe()
    assert "edges" in function_tests.build("support.v2").describe()


# ---------------------------------------------------------------- every template passes its own


@pytest.mark.parametrize("name", CATEGORIES)
def test_every_template_passes_its_own_v2_test(name: str) -> None:
    category = p2c.get_category(name)
    result = judged(category.template_json(), f"{category.function}.v2")
    assert result.ok, result.report
    assert result.test == f"{category.function}.v2"
    # bounded work, not time (benchmarks/physics.py times it): at most 3 simulated s, 1,500 steps
    assert result.simulated_s <= 3.0 + 1e-9 and result.report.measurements["steps"] <= 1500


# ---------------------------------------------------------------- hit.v2


def test_hammer_strikes_square_with_enough_momentum() -> None:
    measured = judged(template("hammer"), "hit.v2").report.measurements
    assert (measured["handle"], measured["strike_face"]) == ("Handle_1", "+X")
    assert measured["first_contact"] == "Head_1"
    assert measured["glance_deg"] < 20
    assert measured["swing_energy_j"] > 2 * measured["drive_energy_j"]
    assert measured["peg_depth_mm"] >= measured["required_depth_mm"]


@pytest.mark.parametrize("name", ["table", "chair", "bookshelf"])
def test_furniture_used_as_a_hammer_glances_off(name: str) -> None:
    result = judged(template(name), "hit.v2")
    assert result.report.codes == ["physics.hit.glancing_blow"]
    assert result.report.measurements["glance_deg"] > 25


def test_part_covering_the_strike_face_strikes_first() -> None:
    hammer = template("hammer")
    hammer.append(
        {"Name": "Cap_1", "Available_obj": "tile_50x50x10", "Orientation": [10, 50, 50],
         "Connections": [{"to_part": "Head_1", "contact_type": "Surface", "type": "FIXED",
                          "to_face": "BACK", "align_y": "CENTER", "align_z": "CENTER"}]}
    )  # fmt: skip
    result = judged(hammer, "hit.v2")
    assert result.report.codes == ["physics.hit.swing_missed"]
    assert result.report.measurements["first_contact"] == "Cap_1"


def test_small_hammer_strikes_too_weakly() -> None:
    hammer = template("hammer")
    hammer[0].update({"Available_obj": "block_30x30x30", "Orientation": [30, 30, 30]})
    hammer[1]["Available_obj"] = "rod_d10_l100"
    result = judged(hammer, "hit.v2")
    assert result.report.codes == ["physics.hit.weak_blow"]
    measured = result.report.measurements
    assert measured["first_contact"] == "Head_1" and measured["glance_deg"] < 25
    assert measured["swing_energy_j"] < measured["drive_energy_j"]
    # the same swing, faster, drives the peg in
    assert judged(hammer, {"type": "hit.v2", "swing_speed_rad_s": 6.0}).ok


def test_a_head_alone_has_no_handle() -> None:
    head = [{"Name": "Head_1", "Available_obj": "block_100x30x30", "Orientation": [100, 30, 30],
             "Connections": [], "exec_function": True}]  # fmt: skip
    assert codes(head, "hit.v2") == ["physics.hit.no_handle"]


# ---------------------------------------------------------------- support.v2


def single_leg_table() -> list[dict[str, Any]]:
    table = [part for part in template("table") if part["Name"] in ("Tabletop_1", "Leg_1")]
    table[1]["Connections"] = [{"to_part": "Tabletop_1", **CENTRED_UNDER}]
    return table


def test_table_on_one_central_leg_tips_under_an_edge_load() -> None:
    for seed in range(3):
        result = judged(single_leg_table(), "support.v2", seed=seed)
        assert result.report.codes == ["physics.support.tipped"], seed
        assert result.report.measurements["worst_part"] == "Tabletop_1"


def test_hammer_standing_on_its_handle_tips() -> None:
    assert codes(template("hammer"), "support.v2") == ["physics.support.tipped"]


def test_four_legged_table_hardly_moves_under_every_load_point() -> None:
    measured = judged(template("table"), "support.v2").report.measurements
    assert len(measured["load_points_mm"]["Tabletop_1"]) == 9
    xs = [point[0] for point in measured["load_points_mm"]["Tabletop_1"]]
    assert max(xs) > 55 and min(xs) < -55  # near the edges, 10 % in
    assert measured["max_displacement_m"] < 0.001


def test_board_pushed_hard_sideways_slides() -> None:
    board = [{"Name": "Board_1", "Available_obj": "panel_250x150x15", "Orientation": [150, 250, 15],
              "Connections": [], "exec_function": True}]  # fmt: skip
    assert codes(board, "support.v2") == []
    assert codes(board, {"type": "support.v2", "lateral": 1.0}) == ["physics.support.slid"]


def test_loose_shelf_drops_and_gives_way() -> None:
    shelf = template("bookshelf")
    for connection in shelf[3]["Connections"]:  # Shelf_2, held only by friction
        connection["type"] = "NON_FIXED"
    result = judged(shelf, "support.v2")
    assert result.report.codes == ["physics.support.gave_way"]
    assert result.report.measurements["worst_part"] == "Shelf_2"
    assert result.report.measurements["load_point"] == -1  # while settling: from the start


# ---------------------------------------------------------------- rolling.v2


class SwerveAndReturn(RollingPathTest):
    """``rolling.v2`` with a yaw couple on the pushed part: left, right, left again."""

    def before_step(self, sim: Any, rng: np.random.Generator) -> None:
        super().before_step(sim, rng)
        t = sim.time_s
        turn = 1.0 if 0.2 <= t < 0.7 else -1.0 if 0.7 <= t < 1.7 else 1.0 if 1.7 <= t < 2.2 else 0
        if turn:
            centre = sim.body_position(self.pushed)
            for side in (1.0, -1.0):
                sim.apply_force(
                    self.pushed,
                    (0.0, side * turn * 200.0, 0.0),
                    centre + np.array([side, 0.0, 0.0]),
                )


def test_craft_that_swerves_and_comes_back_fails() -> None:
    result = judged(template("truck"), SwerveAndReturn())
    assert result.report.codes == ["physics.rolling.swerved"]
    measured = result.report.measurements
    assert measured["drift_m"] <= 0.2 * measured["forward_m"]  # v1's end-only check would pass
    assert measured["max_heading_deg"] > 20


def test_body_dragging_on_the_ground_fails() -> None:
    bus = template("bus")
    bus.append(
        {"Name": "Skid_1", "Available_obj": "beam_120x15x15", "Orientation": [120, 15, 15],
         "Connections": [{"to_part": "Body_1", **CENTRED_UNDER}]}
    )  # fmt: skip
    result = judged(bus, "rolling.v2")
    assert result.report.codes == ["physics.rolling.dragged"]
    assert result.report.measurements["dragged"] == "Skid_1"


def test_glued_wheels_do_not_turn() -> None:
    bus = template("bus")
    for part in bus:
        for connection in part["Connections"]:
            connection["type"] = "FIXED"
    assert codes(bus, "rolling.v2") == ["physics.rolling.not_enough_rotation"]


def test_too_short_a_roll_fails() -> None:
    spec = {"type": "rolling.v2", "min_distance_m": 100.0}
    assert codes(template("truck"), spec) == ["physics.rolling.not_enough_distance"]


def test_rolling_measures_the_whole_path() -> None:
    measured = judged(template("truck"), "rolling.v2").report.measurements
    assert len(measured["path"]) >= 10
    assert measured["max_heading_deg"] < 1 and measured["dragged"] is None


# ---------------------------------------------------------------- determinism


@pytest.mark.parametrize(
    ("name", "test"), [("hammer", "hit.v2"), ("table", "support.v2"), ("bus", "rolling.v2")]
)
def test_same_seed_same_measurements_and_every_seed_the_same_verdict(name: str, test: str) -> None:
    first = judged(template(name), test, seed=3)
    again = judged(template(name), test, seed=3)
    assert first.report.measurements == again.report.measurements
    assert all(judged(template(name), test, seed=seed).ok for seed in (0, 1, 2))


def test_strict_config_runs_the_v2_test_named_for_the_run() -> None:

    config = REPO / "configs" / "strict.toml"
    result = p2c.Pipeline.from_config(config).run("hammer", function="hit.v2")
    assert result.ok and result.function_test == "hit.v2"
