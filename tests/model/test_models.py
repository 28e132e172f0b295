"""The plan format models: fields as in Appendix A, normalisation, round-trip, JSON Schema."""

from __future__ import annotations

import json

import pytest
from pydantic import ValidationError

from prompt2craft.model.plan import (
    Connection,
    CraftPlan,
    CylinderAxis,
    Face,
    JointType,
    Modification,
    Part,
    plan_json_schema,
)

HAMMER = [
    {
        "Name": "Head_1",
        "Available_obj": "block_100x30x30",
        "Orientation": [100, 30, 30],
        "Modifications": [
            {
                "Name": "Hole_1",
                "Type": "HOLE",
                "Align_x": "CENTER",
                "Align_y": "CENTER",
                "Align_z": "LOW_HIGH_HALF",
            }
        ],
        "Connections": [],
        "exec_function": True,
    },
    {
        "Name": "Handle_1",
        "Available_obj": "rod_d20_l200",
        "Orientation": "TOP_BOTTOM",
        "Connections": [
            {
                "to_part": "Head_1",
                "contact_type": "Inserted",
                "type": "FIXED",
                "to_modification": "Hole_1",
            }
        ],
    },
]


def codes(error: ValidationError) -> list[str]:
    return [item["type"] for item in error.errors()]


def test_paper_fields_parse_and_serialise_with_paper_spelling() -> None:
    plan = CraftPlan.model_validate(HAMMER)
    head, handle = plan.parts
    assert head.orientation == (100, 30, 30) and handle.orientation is CylinderAxis.TOP_BOTTOM
    assert handle.modifications == () and handle.exec_function is False
    dumped = json.loads(plan.to_json())
    assert list(dumped[0]) == [
        "Name",
        "Available_obj",
        "Orientation",
        "Modifications",
        "Connections",
        "exec_function",
    ]
    assert dumped[1]["Connections"][0] == {
        "to_part": "Head_1",
        "contact_type": "Inserted",
        "type": "FIXED",
        "to_modification": "Hole_1",
    }
    assert CraftPlan.model_validate(dumped) == plan
    assert CraftPlan.model_validate_json(plan.to_json(indent=None)) == plan


def test_keys_and_enum_values_are_normalised_as_the_paper_preprocesses() -> None:
    part = Part.model_validate(
        {
            "name": "Wheel_1",
            "AVAILABLE-OBJ": "disc_d50_l20",
            "orientation": "right-left",
            "MODIFICATIONS": [
                {
                    "NAME": "Hole_1",
                    "type": "hole",
                    "align-x": "centre",
                    "ALIGN_Y": "left-right-full",
                    "Align_Z": "center",
                }
            ],
            "connections": [
                {
                    "TO-PART": "Axle_1",
                    "Contact_Type": "surface",
                    "TYPE": "non-fixed",
                    "To_Face": "right",
                    "align_x": "Center",
                    "align_z": "center",
                }
            ],
            "EXEC_FUNCTION": "true",
        }
    )
    assert part.orientation is CylinderAxis.LEFT_RIGHT
    hole = part.modifications[0]
    assert (hole.axis, hole.full, hole.position(0), hole.position(2)) == (
        1,
        True,
        "CENTER",
        "CENTER",
    )
    assert hole.align_y.value == "RIGHT_LEFT_FULL"
    connection = part.connections[0]
    assert connection.type is JointType.NON_FIXED and not connection.fixed
    assert connection.to_face is Face.RIGHT and connection.align_y is None
    assert part.exec_function is True and part.part_type == "Wheel"


def test_half_hole_direction_and_entry_face() -> None:
    hole = Modification.model_validate(
        {"Name": "H", "Align_x": "CENTER", "Align_y": "CENTER", "Align_z": "HIGH_LOW_HALF"}
    )
    assert (hole.axis, hole.full, hole.entry_face) == (2, False, Face.TOP)
    with pytest.raises(ValueError, match="own axis"):
        hole.position(2)


@pytest.mark.parametrize(
    "aligns",
    [
        ("CENTER", "CENTER", "CENTER"),
        ("FRONT_BACK_FULL", "CENTER", "HIGH_LOW_HALF"),
    ],
)
def test_a_hole_runs_along_exactly_one_axis(aligns: tuple[str, str, str]) -> None:
    with pytest.raises(ValidationError) as info:
        Modification.model_validate(
            dict(zip(["Name", "Align_x", "Align_y", "Align_z"], ["H", *aligns], strict=True))
        )
    assert codes(info.value) == ["format.bad_modification"]
    assert "exactly one" in str(info.value)


def test_direction_tokens_are_bound_to_their_axis() -> None:
    with pytest.raises(ValidationError) as info:
        Modification.model_validate(
            {"Name": "H", "Align_x": "RIGHT_LEFT_FULL", "Align_y": "CENTER", "Align_z": "CENTER"}
        )
    assert codes(info.value) == ["format.bad_enum"]
    assert "FRONT_BACK_FULL" in str(info.value)


def test_surface_needs_to_face_and_the_two_tangential_alignments() -> None:
    with pytest.raises(ValidationError) as info:
        Connection.model_validate(
            {
                "to_part": "Q",
                "contact_type": "Surface",
                "type": "FIXED",
                "to_face": "TOP",
                "align_z": "TOP",
            }
        )
    assert codes(info.value) == ["format.missing_field"]
    assert "align_x and align_y" in str(info.value)
    with pytest.raises(ValidationError, match="needs to_face"):
        Connection.model_validate({"to_part": "Q", "contact_type": "Surface", "type": "FIXED"})
    ok = Connection.model_validate(
        {
            "to_part": "Q",
            "contact_type": "Surface",
            "type": "FIXED",
            "to_face": "LEFT",
            "align_x": "BACK",
            "align_z": "TOP",
        }
    )
    assert ok.alignments[1] is None  # the normal axis may be omitted


def test_inserted_needs_to_modification() -> None:
    with pytest.raises(ValidationError) as info:
        Connection.model_validate(
            {
                "to_part": "Body_1",
                "contact_type": "Inserted",
                "type": "NON_FIXED",
                "to_modification": "none",
            }
        )
    assert codes(info.value) == ["format.missing_field"]
    assert "HOLE on 'Body_1'" in str(info.value)


@pytest.mark.parametrize(
    ("orientation", "code"),
    [
        ([100, 30], "format.bad_orientation"),
        ([100, "thirty", 30], "format.bad_orientation"),
        ([100, float("nan"), 30], "format.bad_number"),
        ([100, float("inf"), 30], "format.bad_number"),
        ([100, -30, 30], "format.bad_number"),
        ([1e9, 30, 30], "format.bad_number"),
        ([True, 30, 30], "format.bad_orientation"),
        ("UP_DOWN", "format.bad_orientation"),
        ({"x": 1}, "format.bad_orientation"),
    ],
)
def test_bad_orientations(orientation: object, code: str) -> None:
    with pytest.raises(ValidationError) as info:
        Part.model_validate({"Name": "P_1", "Available_obj": "x", "Orientation": orientation})
    assert codes(info.value) == [code]


def test_unknown_fields_are_rejected_not_ignored() -> None:
    with pytest.raises(ValidationError) as info:
        Part.model_validate(
            {"Name": "P_1", "Available_obj": "x", "Orientation": "TOP_BOTTOM", "Conections": []}
        )
    assert codes(info.value) == ["extra_forbidden"]


def test_bad_enum_message_lists_allowed_values() -> None:
    with pytest.raises(ValidationError) as info:
        Connection.model_validate(
            {
                "to_part": "Q",
                "contact_type": "Glued",
                "type": "FIXED",
                "to_face": "TOP",
                "align_x": "CENTER",
                "align_y": "CENTER",
            }
        )
    assert codes(info.value) == ["format.bad_enum"]
    assert "'Glued' is not allowed; use one of Surface, Inserted" in str(info.value)


def test_names_are_checked() -> None:
    with pytest.raises(ValidationError) as info:
        Part.model_validate({"Name": "  ", "Available_obj": "x", "Orientation": "TOP_BOTTOM"})
    assert codes(info.value) == ["format.bad_name"]
    assert (
        Part.model_validate(
            {"Name": " Leg_1 ", "Available_obj": "x", "Orientation": "TOP_BOTTOM"}
        ).name
        == "Leg_1"
    )


def test_plan_helpers() -> None:
    plan = CraftPlan.model_validate(HAMMER)
    assert plan.names == ["Head_1", "Handle_1"]
    assert [p.name for p in plan.function_parts] == ["Head_1"]
    assert plan.part("Handle_1").available_obj == "rod_d20_l200"
    with pytest.raises(KeyError, match="parts are: Head_1, Handle_1"):
        plan.part("Nope")
    assert plan.degree("Head_1") == 1 and plan.degree("Handle_1") == 1
    assert [(p.name, c.to_part) for p, c in plan.edges()] == [("Handle_1", "Head_1")]
    text = str(plan)
    assert "Head_1: block_100x30x30 (100x30x30)  [function]" in text
    assert "-> Head_1 (Inserted, FIXED, hole Hole_1)" in text


def test_plans_are_immutable() -> None:
    plan = CraftPlan.model_validate(HAMMER)
    with pytest.raises(ValidationError):
        plan.parts[0].name = "Other"  # type: ignore[misc]


def test_json_schema_describes_the_format() -> None:
    schema = plan_json_schema()
    assert schema["type"] == "array"
    part = schema["$defs"]["Part"]
    assert set(part["properties"]) == {
        "Name",
        "Available_obj",
        "Orientation",
        "Modifications",
        "Connections",
        "exec_function",
    }
    assert set(part["required"]) == {"Name", "Available_obj", "Orientation"}
    connection = schema["$defs"]["Connection"]["properties"]
    assert {
        "to_part",
        "contact_type",
        "type",
        "to_face",
        "align_x",
        "align_y",
        "align_z",
        "to_modification",
    } == set(connection)
    assert schema["$defs"]["ContactType"]["enum"] == ["Surface", "Inserted"]
    json.dumps(schema)  # serialisable
    assert plan_json_schema() == schema
