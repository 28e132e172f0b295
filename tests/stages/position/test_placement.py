"""Placement: plans become posed assemblies exactly as docs/template-format.md says."""

from __future__ import annotations

import copy

import pytest
from plans import template_parts as template

import prompt2craft as p2c
from prompt2craft.errors import ConfigurationError
from prompt2craft.model.assembly import Assembly
from prompt2craft.model.plan import CraftPlan, Face
from prompt2craft.stages.position.placement import PlacementSettings, place
from prompt2craft.stages.position.stage import check_position

CATEGORIES = sorted(p2c.categories.names())


def placed(parts: list[dict], **settings: float) -> Assembly:
    plan = p2c.parse_plan(parts)
    assert plan.ok, plan.report
    result = place(plan.plan, settings=PlacementSettings(**settings))
    assert result.ok, result.report
    assert result.assembly is not None
    return result.assembly


def failures(parts: list[dict]) -> list[p2c.Failure]:
    plan = p2c.parse_plan(parts)
    assert plan.ok, plan.report
    result = place(plan.plan)
    assert result.assembly is None
    return list(result.report.failures)


@pytest.mark.parametrize("name", CATEGORIES)
def test_every_template_places_on_the_ground_centred(name: str) -> None:
    assembly = placed(template(name))
    low, high = assembly.min_mm, assembly.max_mm
    assert low[2] == 0
    assert low[0] == -high[0] and low[1] == -high[1]
    assert assembly.names == p2c.get_category(name).template.names


@pytest.mark.parametrize("name", CATEGORIES)
def test_every_template_passes_the_position_stage(name: str) -> None:
    result = check_position(p2c.get_category(name).template)
    assert result.ok, result.report


@pytest.mark.parametrize("name", CATEGORIES)
def test_the_result_does_not_depend_on_part_order(name: str) -> None:
    forward = placed(template(name))
    backward = placed(template(name)[::-1])
    assert {p.name: p.center_mm for p in forward} == {p.name: p.center_mm for p in backward}


def test_surface_contact_flush_and_aligned_table_leg() -> None:
    """The worked example of docs/template-format.md: the leg under the front-left corner."""
    table = placed(template("table"))
    top, leg = table.part("Tabletop_1"), table.part("Leg_1")
    assert leg.max_mm[2] == top.min_mm[2]  # leg's TOP face against the tabletop's bottom
    assert leg.max_mm[0] == top.max_mm[0]  # flush FRONT
    assert leg.max_mm[1] == top.max_mm[1]  # flush LEFT
    assert (leg.min_mm, leg.max_mm) == ((55, 105, 0), (75, 125, 150))


def test_wheel_on_axle_end_is_coaxial() -> None:
    bus = placed(template("bus"))
    axle, wheel_1, wheel_2 = bus.part("Axle_1"), bus.part("Wheel_1"), bus.part("Wheel_2")
    assert wheel_1.min_mm[1] == axle.max_mm[1] and wheel_2.max_mm[1] == axle.min_mm[1]
    for wheel in (wheel_1, wheel_2):
        assert (wheel.center_mm[0], wheel.center_mm[2]) == (axle.center_mm[0], axle.center_mm[2])


def test_full_hole_position_size_and_centred_axle() -> None:
    bus = placed(template("bus"))
    body, axle = bus.part("Body_1"), bus.part("Axle_1")
    hole = body.hole("Hole_1")
    assert hole is not None and hole.full and hole.axis == 1
    assert hole.diameter_mm == 11  # 10 mm axle + 2 x 0.5 mm clearance
    assert hole.length_mm == 80
    assert hole.center_mm[0] - body.center_mm[0] == 250 / 4  # FRONT: +e/4
    assert hole.center_mm[2] - body.center_mm[2] == -40 / 4  # LOW: -e/4
    assert axle.center_mm == hole.center_mm  # coaxial and centred in a FULL hole
    assert hole.inserted_part == "Axle_1"


def test_half_hole_puts_the_part_against_its_floor() -> None:
    hammer = placed(template("hammer"))
    head, handle = hammer.part("Head_1"), hammer.part("Handle_1")
    hole = head.hole("Hole_1")
    assert hole is not None and not hole.full and hole.entry_face is Face.BOTTOM
    assert hole.length_mm == 15 and hole.diameter_mm == 21
    assert handle.max_mm[2] == head.center_mm[2] == head.min_mm[2] + 15  # top end on the floor
    assert hole.center_mm[2] == head.min_mm[2] + 7.5


def test_clearance_is_a_setting() -> None:
    hammer = placed(template("hammer"), hole_clearance_mm=0.1)
    hole = hammer.part("Head_1").hole("Hole_1")
    assert hole is not None and hole.diameter_mm == pytest.approx(20.2)
    assert hammer.hole_clearance_mm == 0.1


def test_cuboid_in_a_rectangular_hole() -> None:
    parts = [
        {"Name": "Block_1", "Available_obj": "block_60x60x60", "Orientation": [60, 60, 60],
         "Modifications": [{"Name": "Hole_1", "Align_x": "CENTER", "Align_y": "CENTER",
                            "Align_z": "HIGH_LOW_HALF"}], "exec_function": True},
        {"Name": "Post_1", "Available_obj": "beam_150x20x20", "Orientation": [20, 20, 150],
         "Connections": [{"to_part": "Block_1", "contact_type": "Inserted", "type": "FIXED",
                          "to_modification": "Hole_1"}]},
    ]  # fmt: skip
    assembly = placed(parts)
    block, post = assembly.part("Block_1"), assembly.part("Post_1")
    hole = block.hole("Hole_1")
    assert hole is not None and hole.section_mm == (21, 21) and hole.diameter_mm is None
    assert post.min_mm[2] == block.center_mm[2]  # the post's bottom on the floor of the HALF hole
    assert post.max_mm[2] == block.center_mm[2] + 150


def test_insert_mismatch_names_the_parts_and_axes() -> None:
    parts = template("bus")
    parts[1]["Orientation"] = "FRONT_BACK"  # Axle_1 lies along X, its hole runs along Y
    (failure,) = failures(parts)
    assert failure.code == "position.insert_mismatch"
    assert "'Axle_1' lies along X but the hole runs along Y" in failure.message
    assert failure.details["host"] == "Body_1"


def test_hole_breaks_out_of_a_cuboid_by_a_known_amount() -> None:
    parts = template("skateboard")
    assert parts[3]["Name"] == "Axle_1" and parts[1]["Modifications"][0]["Align_z"] == "LOW"
    parts[3]["Available_obj"] = "rod_d15_l120"  # LOW: 30/4 = 7.5 mm under centre, r = 8 mm
    (failure,) = failures(parts)
    assert failure.code == "position.hole_breaks_out"
    assert failure.details["breakout_mm"] == pytest.approx(0.5)  # 7.5 + 8 - 30 / 2
    assert "breaks out by 0.50 mm" in failure.message and "'Support_1'" in failure.message


def test_hole_along_a_cylinder_axis_uses_the_circular_section() -> None:
    parts = template("scooter")
    wheel = next(p for p in parts if p["Name"] == "Wheel_1")
    wheel["Modifications"][0]["Align_x"] = "FRONT"  # 12.5 mm off the axis of a 50 mm disc
    assert placed(parts)  # 12.5 + 5.5 < 25: fits in the circle
    wheel["Available_obj"] = "disc_d30_l10"  # 7.5 + 5.5 < 15 still fits
    assert placed(parts)
    axle = next(p for p in parts if p["Name"] == "Axle_1")
    axle["Available_obj"], wheel["Modifications"][0]["Align_z"] = "rod_d10_l40", "HIGH"
    (failure,) = failures(parts)  # hypot(7.5, 7.5) + 5.5 = 16.1 > 15
    assert failure.code == "position.hole_breaks_out"
    assert failure.details["breakout_mm"] == pytest.approx(2**0.5 * 7.5 + 5.5 - 15)


def test_inconsistent_cycle_reports_parts_axis_and_size() -> None:
    parts = template("bookshelf")
    shelf = next(p for p in parts if p["Name"] == "Shelf_2")
    shelf["Available_obj"], shelf["Orientation"] = "plank_200x40x10", [40, 200, 10]
    (failure,) = failures(parts)
    assert failure.code == "position.inconsistent_cycle"
    assert failure.details["axis"] == "Y"
    assert abs(failure.details["disagreement_mm"]) == pytest.approx(20)  # 200 vs the 180 gap
    assert "'Shelf_2'" in failure.message and "20.00 mm" in failure.message


def test_cycles_within_tolerance_are_accepted() -> None:
    parts = template("bookshelf")
    assert placed(parts, cycle_tolerance_mm=0.0)


def test_disconnected_groups_are_placed_apart_and_reported() -> None:
    parts = template("table")
    parts[4]["Connections"] = []  # Leg_4 floats alone
    assembly = placed(parts)
    groups = assembly.groups()
    assert groups == [["Tabletop_1", "Leg_1", "Leg_2", "Leg_3"], ["Leg_4"]]
    leg, others = assembly.part("Leg_4"), [assembly.part(n) for n in groups[0]]
    assert leg.min_mm[1] == max(p.max_mm[1] for p in others) + 50  # laid out to the left
    result = check_position(CraftPlan.model_validate(parts))
    assert [f.code for f in result.report.failures] == ["position.disconnected"]
    message = result.report.failures[0].message
    assert "2 separate groups" in message and "['Leg_4']" in message


def test_connectivity_still_runs_when_placement_fails() -> None:
    parts = template("bookshelf")
    shelf = next(p for p in parts if p["Name"] == "Shelf_2")
    shelf["Available_obj"], shelf["Orientation"] = "plank_200x40x10", [40, 200, 10]
    parts.append(copy.deepcopy(parts[0]) | {"Name": "Loose_1"})
    result = check_position(CraftPlan.model_validate(parts))
    assert result.assembly is None
    assert [f.code for f in result.report.failures] == [
        "position.inconsistent_cycle",
        "position.disconnected",
    ]


def test_fixed_groups_are_the_rigid_bodies() -> None:
    bus = placed(template("bus"))
    assert sorted(map(sorted, bus.groups(fixed_only=True))) == [
        ["Axle_1", "Wheel_1", "Wheel_2"],
        ["Axle_2", "Wheel_3", "Wheel_4"],
        ["Body_1", "Body_2"],
    ]


def test_unvalidated_plan_is_a_usage_error() -> None:
    plan = CraftPlan.model_validate(
        [{"Name": "A_1", "Available_obj": "no_such_thing", "Orientation": "TOP_BOTTOM"}]
    )
    with pytest.raises(ConfigurationError, match="run parse_plan"):
        place(plan)


def test_assembly_json_round_trip_and_table() -> None:
    bus = placed(template("bus"))
    assert Assembly.model_validate_json(bus.to_json()) == bus
    assert len(bus.to_records()) == 8 and bus.to_records()[0]["holes"] == 2
    assert str(bus).startswith("Assembly of 8 parts, 250 x 140 x 95 mm")
