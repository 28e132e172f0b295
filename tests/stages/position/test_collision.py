"""collision.v1: templates and touching parts are clean; overlaps of every kind are found."""

from __future__ import annotations

import json
import math
from typing import Any

import pytest
from parts import Vec, box, position_context, rod

from prompt2craft.errors import ConfigurationError, InternalError
from prompt2craft.model.assembly import Assembly, HoleCut, PosedPart
from prompt2craft.model.category import categories, get_category
from prompt2craft.model.plan import CraftPlan, Face
from prompt2craft.model.reports import StageReport
from prompt2craft.model.scene import default_scene
from prompt2craft.stages.position import collision
from prompt2craft.stages.position.collision import CollisionCheck
from prompt2craft.stages.position.placement import place
from prompt2craft.stages.validation import ValidationContext, validators

SQRT2 = math.sqrt(2)


def hole(
    center: Vec, axis: int, length: float, *, diameter: float | None = None,
    section: tuple[float, float] | None = None, full: bool = True, entry: Face = Face.TOP,
    inserted: str = "Rod_1",
) -> HoleCut:  # fmt: skip
    return HoleCut(
        name="Hole_1", axis=axis, full=full, entry_face=entry, center_mm=center, length_mm=length,
        diameter_mm=diameter, section_mm=section, inserted_part=inserted,
    )  # fmt: skip


def check(parts: list[PosedPart] | Assembly, tolerance: float | None = None) -> StageReport:
    assembly = parts if isinstance(parts, Assembly) else Assembly(parts=tuple(parts))
    validator = CollisionCheck() if tolerance is None else CollisionCheck(tolerance_mm=tolerance)
    report = validator.check(position_context(assembly))
    assert report.stage == "position"
    assert not report.warnings, report.warnings
    return report


def only(report: StageReport) -> dict[str, Any]:
    assert report.codes == ["position.collision"], report
    return report.failures[0].details


def test_registered() -> None:
    assert validators.get("collision.v1") is CollisionCheck
    assert validators.get("collision").stage == "position"


@pytest.mark.parametrize("name", categories.names())
def test_every_template_is_collision_free(name: str) -> None:
    report = check(place(get_category(name).template).assembly)
    assert report.ok, report
    parts = len(get_category(name).template.parts)
    assert report.measurements["pairs"] == parts * (parts - 1) // 2
    assert report.measurements["colliding_pairs"] == 0


@pytest.mark.parametrize(
    "parts",
    [
        [box("A", (0, 0, 0)), box("B", (0, 0, 20))],  # shared face
        [box("A", (0, 0, 0)), box("B", (7, -3, 12.5), (10, 10, 5))],  # partly shared face
        [box("A", (0, 0, 0)), box("B", (20, 20, 0))],  # shared edge
        [box("A", (0, 0, 0)), rod("Rod_1", (0, 0, 15), 10, 40, 0)],  # rod lying on the top face
        [box("A", (0, 0, 0)), rod("Rod_1", (0, 15, 3), 10, 40, 2)],  # upright rod at a side face
        [rod("Axle_1", (0, 0, 0), 10, 120, 1), rod("Wheel_1", (0, 70, 0), 80, 20, 1)],  # wheel end
        [rod("A", (0, 0, 0), 20, 50, 2), rod("B", (20, 0, 0), 20, 50, 2)],  # two tangent rods
        # tangent with overlapping bounding boxes, so coal decides: rods side by side diagonally,
        # a rod along X resting on a box's edge
        [rod("A", (0, 0, 0), 20, 50, 2), rod("B", (20 / SQRT2, 20 / SQRT2, 5), 20, 50, 2)],
        [box("A", (0, 0, 0)), rod("Rod_1", (0, 10 + 5 / SQRT2, 10 + 5 / SQRT2), 10, 40, 0)],
        # an axle in a FULL hole with 0.5 mm radial clearance
        [box("Body_1", (0, 0, 0), holes=(hole((0, 0, 0), 1, 20, diameter=11),)),
         rod("Rod_1", (0, 0, 0), 10, 40, 1)],
        # a handle's end on the floor of a HALF hole opening at the bottom (15 mm deep)
        [box("Head_1", (0, 0, 0), (100, 30, 30), (hole((0, 0, -7.5), 2, 15, diameter=21,
              full=False, entry=Face.BOTTOM),)),
         rod("Rod_1", (0, 0, -100), 20, 200, 2)],
        # a cuboid peg in a rectangular hole
        [box("Block_1", (0, 0, 0), holes=(hole((0, 0, 0), 0, 20, section=(9, 7)),)),
         box("Rod_1", (0, 0, 0), (40, 8, 6))],
        # two holed parts sharing a face
        [box("A", (0, 0, 0), holes=(hole((0, 0, 0), 2, 20, diameter=11),)),
         box("B", (0, 0, 20), holes=(hole((0, 0, 20), 2, 20, diameter=11),))],
    ],
)  # fmt: skip
def test_touching_parts_do_not_collide(parts: list[PosedPart]) -> None:
    assert check(parts).ok


def test_two_boxes_overlapping_one_millimetre() -> None:
    details = only(check([box("A", (0, 0, 0)), box("B", (4, 19, -3))]))
    assert details["parts"] == ["A", "B"]
    assert details["axis"] == "Y"
    assert details["depth_mm"] == pytest.approx(1.0, abs=1e-6)
    assert details["normal"][1] == pytest.approx(1.0)  # from A towards B
    report = check([box("A", (0, 0, 0)), box("B", (4, 19, -3))])
    message = report.failures[0].message
    assert "'A'" in message and "'B'" in message and "1.00 mm" in message
    assert "Y (LEFT/RIGHT)" in message and "LEFT" in message
    assert report.measurements["max_depth_mm"] == pytest.approx(1.0)


def test_the_tolerance_decides_a_shallow_overlap() -> None:
    parts = [box("A", (0, 0, 0)), box("B", (0, 0, 19.98))]  # 0.02 mm
    assert check(parts).ok
    details = only(check(parts, tolerance=0.01))
    assert details["axis"] == "Z" and details["depth_mm"] == pytest.approx(0.02, abs=1e-6)
    assert only(check([box("A", (0, 0, 0)), box("B", (0, 0, 19.9))]))["depth_mm"] == (
        pytest.approx(0.1, abs=1e-6)
    )


@pytest.mark.parametrize("value", [-0.1, "0.05", float("nan"), True])
def test_a_bad_tolerance_is_a_configuration_error(value: Any) -> None:
    with pytest.raises(ConfigurationError, match="tolerance_mm"):
        check([box("A", (0, 0, 0))], tolerance=value)


def test_an_axle_thicker_than_its_hole_collides() -> None:
    body = box("Body_1", (0, 0, 0), holes=(hole((0, 0, 0), 1, 20, diameter=11),))
    details = only(check([body, rod("Rod_1", (0, 0, 0), 12, 40, 1)]))
    assert details["method"] == "mesh"
    assert details["depth_mm"] == pytest.approx(0.5, abs=0.05)  # radial interference
    assert details["axis"] in ("X", "Z")
    message = check([body, rod("Rod_1", (0, 0, 0), 12, 40, 1)]).failures[0].message
    assert "hole 'Hole_1'" in message and "thinner than the hole" in message


def test_an_axle_off_its_hole_axis_collides() -> None:
    body = box("Body_1", (0, 0, 0), holes=(hole((0, 0, 0), 1, 20, diameter=11),))
    details = only(check([body, rod("Rod_1", (1.5, 0, 0), 10, 40, 1)]))
    assert details["axis"] == "X" and details["depth_mm"] == pytest.approx(1.0, abs=0.05)


def test_a_rod_past_a_half_hole_floor_collides() -> None:
    head = box(
        "Head_1", (0, 0, 0), (100, 30, 30),
        (hole((0, 0, -7.5), 2, 15, diameter=21, full=False, entry=Face.BOTTOM),),
    )  # fmt: skip
    report = check([head, rod("Rod_1", (0, 0, -99), 20, 200, 2)])
    details = only(report)
    assert details["axis"] == "Z" and details["depth_mm"] == pytest.approx(1.0, abs=1e-3)
    assert "HALF hole" in report.failures[0].message


def test_a_rod_through_a_solid_box_collides() -> None:
    report = check([box("Box_1", (0, 0, 0)), rod("Rod_1", (0, 0, 0), 10, 40, 1)])
    details = only(report)
    assert details["method"] == "primitive"
    assert details["depth_mm"] == pytest.approx(15.0, abs=1e-3)  # rod radius + half the box
    assert details["axis"] in ("X", "Z")
    assert "add a HOLE along Y to 'Box_1'" in report.failures[0].message


def test_two_holed_parts_overlapping_collide_by_volume() -> None:
    first = box("A", (0, 0, 0), holes=(hole((0, 0, 0), 2, 20, diameter=11),))
    second = box("B", (3, 0, 19), holes=(hole((3, 0, 19), 2, 20, diameter=11),))
    details = only(check([first, second]))
    assert details["method"] == "volume"
    assert details["axis"] == "Z" and details["depth_mm"] == pytest.approx(1.0, abs=1e-3)
    assert details["volume_mm3"] > 100


def test_interlocked_holed_parts_whose_material_does_not_meet_are_clean() -> None:
    """Each part's solid primitive reaches into the other's material; only the holes overlap."""
    ring = box("A", (0, 0, 0), (40, 10, 40), (hole((0, 0, 0), 1, 10, section=(20, 20)),))
    link = box("B", (0, 0, -15), (10, 24, 24), (hole((0, 0, -15), 0, 10, section=(12, 12)),))
    shapes = collision.PartShapes(Assembly(parts=(ring, link)))
    solid_hit = collision.collide_primitives(shapes.get(ring), shapes.get(link), 0.05)
    assert solid_hit is not None
    assert collision.collide_mesh(shapes.get(ring), shapes.get(link), 0.05, solid_hit)
    assert collision.collide_mesh(shapes.get(link), shapes.get(ring), 0.05, solid_hit.flipped())
    assert check([ring, link]).ok


def test_a_part_buried_in_a_holed_part_collides() -> None:
    """No triangle of the holed block crosses the small block; its centre is in the material."""
    block = box("Block_1", (0, 0, 0), (60, 60, 60), (hole((20, 0, 0), 2, 60, diameter=11),))
    details = only(check([block, box("Small_1", (-10, 0, 25), (10, 10, 10))]))
    assert details["method"] == "contained"
    assert details["depth_mm"] == pytest.approx(10.0, abs=1e-3)  # to the top face it is flush with


def test_a_holed_part_inside_a_solid_part_collides() -> None:
    inner = box("Inner_1", (0, 0, 0), holes=(hole((0, 0, 0), 2, 20, diameter=5),))
    assert only(check([box("Outer_1", (0, 0, 0), (100, 100, 100)), inner]))["depth_mm"] > 10


def test_every_colliding_pair_is_reported() -> None:
    report = check([box("A", (0, 0, 0)), box("B", (5, 0, 0)), box("C", (0, 5, 0))])
    assert report.codes == ["position.collision"] * 3
    pairs = [failure.details["parts"] for failure in report.failures]
    assert pairs == [["A", "B"], ["A", "C"], ["B", "C"]]
    assert report.measurements["colliding_pairs"] == 3


def _bus(change: Any) -> Assembly:
    plan = json.loads(get_category("bus").template.model_dump_json(by_alias=True))
    change({part["Name"]: part for part in plan})
    assembly = place(CraftPlan.model_validate(plan)).assembly
    assert assembly is not None
    return assembly


def test_bus_with_a_wheel_on_the_wrong_axle_end_collides() -> None:
    def swap(parts: dict[str, Any]) -> None:
        parts["Wheel_1"]["Connections"][0]["to_face"] = "LEFT"  # onto Wheel_2's axle end

    report = check(_bus(swap))
    details = only(report)
    assert details["parts"] == ["Wheel_1", "Wheel_2"]
    assert details["axis"] == "Y" and details["depth_mm"] == pytest.approx(20.0, abs=1e-3)


def test_bus_with_short_axles_has_its_wheels_in_the_body() -> None:
    def shorten(parts: dict[str, Any]) -> None:
        for name in ("Axle_1", "Axle_2"):
            parts[name]["Available_obj"] = "rod_d10_l40"  # wheels at |y| 20..40, body |y| <= 40

    report = check(_bus(shorten))
    assert [failure.details["parts"] for failure in report.failures] == [
        ["Body_1", f"Wheel_{i}"] for i in range(1, 5)
    ]
    for failure in report.failures:
        # 20 mm deep along Y (40 - 20); the mesh method may find an equally short way out along
        # another axis (19.5 mm), so only the depth is asserted, not its axis
        assert failure.details["depth_mm"] == pytest.approx(20.0, abs=0.5 + 1e-3)


def test_bus_with_axles_as_long_as_the_body_has_wheels_touching_it() -> None:
    def fit(parts: dict[str, Any]) -> None:
        for name in ("Axle_1", "Axle_2"):
            parts[name]["Available_obj"] = "rod_d10_l100"  # wheel faces on the body's sides

    assert check(_bus(fit)).ok


def test_no_assembly_is_a_warning_not_an_error() -> None:
    context = ValidationContext(plan=get_category("hammer").template, scene=default_scene())
    report = CollisionCheck().check(context)
    assert report.ok and report.warnings


def test_unusable_geometry_is_an_internal_error() -> None:
    """No plan gives a NaN centre: the pair is not skipped with a warning (a pass), it is
    prompt2craft's error (tests/hardening/test_internal_errors.py has the rest)."""
    context = ValidationContext(
        plan=get_category("hammer").template,
        scene=default_scene(),
        assembly=Assembly(parts=(box("A", (float("nan"), 0, 0)), box("B", (1, 0, 0)))),
    )
    with pytest.raises(InternalError, match="part 'A' has a non-finite centre"):
        CollisionCheck().check(context)
