"""contacts.v1: declared Surface contacts touch, declared insertions sit in their holes."""

from __future__ import annotations

import math

import pytest
from parts import Vec, box, position_context, rod

from prompt2craft.model.assembly import Assembly, AssemblyConnection, HoleCut, PosedPart
from prompt2craft.model.category import categories, get_category
from prompt2craft.model.plan import ContactType, CraftPlan, Face
from prompt2craft.model.reports import StageReport
from prompt2craft.model.scene import default_scene
from prompt2craft.stages.position.contacts import ContactsCheck
from prompt2craft.stages.position.placement import place
from prompt2craft.stages.validation import ValidationContext, validators


def pin(
    name: str, center: Vec, axis: int = 2, diameter: float = 10, length: float = 40
) -> PosedPart:
    return rod(name, center, diameter, length, axis)


def surface(part: str, to_part: str, face: Face) -> AssemblyConnection:
    return AssemblyConnection(
        part=part, to_part=to_part, contact_type=ContactType.SURFACE, fixed=True, to_face=face
    )


def inserted(part: str, to_part: str, hole: str = "Hole_1") -> AssemblyConnection:
    return AssemblyConnection(
        part=part, to_part=to_part, contact_type=ContactType.INSERTED, fixed=False,
        to_modification=hole,
    )  # fmt: skip


def z_hole(center: Vec = (0, 0, 0), diameter: float = 11, length: float = 20) -> HoleCut:
    return HoleCut(
        name="Hole_1", axis=2, full=True, entry_face=Face.TOP, center_mm=center,
        length_mm=length, diameter_mm=diameter, inserted_part="Pin_1",
    )  # fmt: skip


def check(
    parts: list[PosedPart] | Assembly,
    connections: tuple[AssemblyConnection, ...] = (),
    tolerance: float | None = None,
) -> StageReport:
    if isinstance(parts, Assembly):
        assembly = parts
    else:
        assembly = Assembly(parts=tuple(parts), connections=connections)
    validator = ContactsCheck() if tolerance is None else ContactsCheck(tolerance_mm=tolerance)
    report = validator.check(position_context(assembly))
    assert report.stage == "position"
    assert not report.warnings, report.warnings
    return report


def test_registered() -> None:
    assert validators.get("contacts.v1") is ContactsCheck


@pytest.mark.parametrize("name", categories.names())
def test_every_template_keeps_its_contacts(name: str) -> None:
    template = get_category(name).template
    report = check(place(template).assembly)
    assert report.ok, report
    measured = report.measurements
    assert measured["surface_contacts"] + measured["insertions"] == sum(1 for _ in template.edges())
    assert measured["max_gap_mm"] <= 1e-6


def _side_by_side(big: str, small: str) -> Assembly:
    """Two upright cylinders, the small one right of the big one, flush front and bottom."""
    plan = CraftPlan.model_validate(
        [
            {"Name": "Big_1", "Available_obj": big, "Orientation": "TOP_BOTTOM",
             "exec_function": True},
            {"Name": "Small_1", "Available_obj": small, "Orientation": "TOP_BOTTOM",
             "Connections": [{"to_part": "Big_1", "contact_type": "Surface", "type": "FIXED",
                              "to_face": "LEFT", "align_x": "FRONT", "align_z": "BOTTOM"}]},
        ]
    )  # fmt: skip
    assembly = place(plan).assembly
    assert assembly is not None
    return assembly


def test_cylinders_of_different_diameters_flush_front_do_not_touch() -> None:
    report = check(_side_by_side("rod_d30_l200", "rod_d20_l200"))
    assert report.codes == ["position.contact_gap"]
    # axes 5 mm apart along X (flush front: (30 - 20) / 2) and 25 mm along Y (radii 15 + 10)
    expected = math.hypot(5, 25) - 25
    failure = report.failures[0]
    assert failure.details["gap_mm"] == pytest.approx(expected, abs=1e-4)
    assert failure.details["boxes_touch"] is True
    assert failure.location == "part 'Small_1' > Connections[0]"
    assert f"{expected:.2f} mm apart" in failure.message and "CENTER" in failure.message
    assert report.measurements["max_gap_mm"] == pytest.approx(expected, abs=1e-4)
    assert check(_side_by_side("rod_d20_l200", "rod_d20_l200")).ok  # same diameter: tangent


def test_a_gap_larger_than_the_tolerance_is_reported() -> None:
    parts = [box("A", (0, 0, 0)), box("B", (0, 0, 20.1))]
    connections = (surface("B", "A", Face.BOTTOM),)
    failure = check(parts, connections).failures[0]
    assert failure.code == "position.contact_gap"
    assert failure.details["gap_mm"] == pytest.approx(0.1, abs=1e-6)
    assert failure.details["axis"] == "Z" and failure.details["boxes_touch"] is False
    assert check(parts, connections, tolerance=0.2).ok


def test_a_face_whose_contact_area_is_a_hole_does_not_touch() -> None:
    """A 10 mm block centred over a 16 mm through hole rests on nothing."""
    host = box("Host_1", (0, 0, 0), holes=(z_hole(diameter=16),))
    parts = [host, box("Block_1", (0, 0, 15), (10, 10, 10))]
    failure = check(parts, (surface("Block_1", "Host_1", Face.BOTTOM),)).failures[0]
    assert failure.code == "position.contact_gap"
    # the block's corners (radius 5√2) to the hole's rim (radius 8, polygon circumscribed)
    assert failure.details["gap_mm"] == pytest.approx(8 - 5 * math.sqrt(2), abs=0.02)
    assert "'Host_1'" in failure.message and "hole" in failure.message
    wide = [host, box("Block_1", (0, 0, 15), (18, 18, 10))]  # covers the rim: touches
    assert check(wide, (surface("Block_1", "Host_1", Face.BOTTOM),)).ok


def test_touching_overlapping_and_inserted_parts_count_as_in_contact() -> None:
    host = box("Host_1", (0, 0, 0), holes=(z_hole(),))
    parts = [host, pin("Pin_1", (0, 0, 20)), box("Lid_1", (0, 0, 15), (30, 30, 10))]
    connections = (surface("Lid_1", "Host_1", Face.BOTTOM), inserted("Pin_1", "Host_1"))
    assert check(parts, connections).ok  # the lid overlaps the pin: collision.v1's business


def test_cuboids_meeting_only_along_an_edge_have_no_contact_area() -> None:
    report = check([box("A", (0, 0, 0)), box("B", (20, 20, 0))], (surface("B", "A", Face.BACK),))
    assert report.codes == ["position.contact_edge_only"]
    assert report.failures[0].details["overlap_mm"] == {"X": 0.0, "Y": 0.0, "Z": 20.0}
    assert "edge along Z" in report.failures[0].message
    corner = check([box("A", (0, 0, 0)), box("B", (20, 20, 20))], (surface("B", "A", Face.BACK),))
    assert corner.codes == ["position.contact_edge_only"]
    assert "corner" in corner.failures[0].message
    face = check([box("A", (0, 0, 0)), box("B", (20, 19, 0))], (surface("B", "A", Face.BACK),))
    assert face.ok  # a 1 mm wide strip is an area


def test_an_inserted_part_off_its_hole_axis_is_outside_the_hole() -> None:
    host = box("Host_1", (0, 0, 0), holes=(z_hole(),))
    report = check([host, pin("Pin_1", (2, -1.5, 0))], (inserted("Pin_1", "Host_1"),))
    assert report.codes == ["position.insert_outside_hole"]
    details = report.failures[0].details
    assert details["axis_offset_mm"] == pytest.approx(2.5)
    assert details["offset_mm"] == {"X": 2.0, "Y": -1.5}
    assert "2.50 mm off the hole's axis" in report.failures[0].message
    assert check([host, pin("Pin_1", (0.03, 0, 0))], (inserted("Pin_1", "Host_1"),)).ok


def test_an_inserted_part_beside_or_across_its_hole_is_outside_it() -> None:
    host = box("Host_1", (0, 0, 0), holes=(z_hole(),))
    above = check([host, pin("Pin_1", (0, 0, 35))], (inserted("Pin_1", "Host_1"),))
    assert above.codes == ["position.insert_outside_hole"]
    assert above.failures[0].details["along_gap_mm"] == pytest.approx(5.0)  # 15 .. 55 vs -10 .. 10
    across = check([host, pin("Pin_1", (0, 0, 0), axis=0)], (inserted("Pin_1", "Host_1"),))
    assert across.codes == ["position.insert_outside_hole"]
    assert "lies along X" in across.failures[0].message


def test_an_insertion_into_a_missing_hole_is_reported() -> None:
    host = box("Host_1", (0, 0, 0), holes=(z_hole(),))
    report = check([host, pin("Pin_1", (0, 0, 0))], (inserted("Pin_1", "Host_1", "Hole_9"),))
    assert report.codes == ["position.insert_outside_hole"]
    assert report.failures[0].details["reason"] == "no_such_hole"
    assert "'Hole_1'" in report.failures[0].message


def test_every_broken_connection_is_reported_with_its_location() -> None:
    parts = [box("A", (0, 0, 0)), box("B", (0, 0, 25)), box("C", (0, 30, 0))]
    connections = (surface("B", "A", Face.BOTTOM), surface("B", "C", Face.BOTTOM),
                   surface("C", "A", Face.RIGHT))  # fmt: skip
    report = check(parts, connections)
    assert [f.location for f in report.failures] == [
        "part 'B' > Connections[0]", "part 'B' > Connections[1]", "part 'C' > Connections[0]"
    ]  # fmt: skip
    assert [f.details["gap_mm"] for f in report.failures] == pytest.approx(
        [5.0, math.hypot(10, 5), 10.0]
    )


def test_connections_to_unknown_parts_are_warnings() -> None:
    context = ValidationContext(
        plan=get_category("hammer").template, scene=default_scene(),
        assembly=Assembly(parts=(box("A", (0, 0, 0)),), connections=(surface("A", "Z", Face.TOP),)),
    )  # fmt: skip
    report = ContactsCheck().check(context)
    assert report.ok and "'Z'" in report.warnings[0]
