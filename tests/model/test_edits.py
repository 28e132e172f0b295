"""The plan-edit vocabulary: each edit's effect, its text, its JSON round trip, its errors."""

from __future__ import annotations

import copy
import json
from typing import Any

import pytest

import prompt2craft as p2c
from prompt2craft.errors import EditError
from prompt2craft.model.edits import (
    EDITS,
    Connect,
    DropField,
    DropPart,
    FlipConnection,
    MoveHole,
    PlanEdit,
    PlanParts,
    ReorderParts,
    RepeatPart,
    SetAlign,
    SetFace,
    SetJoint,
    SetOrientation,
    SwapObject,
    TurnAxis,
    align_key,
    apply_edits,
    edit_from_dict,
    edit_plan,
    face_token,
    next_free_name,
    oriented_dimensions,
    plan_parts,
)


def parts(category: str) -> PlanParts:
    return plan_parts(p2c.get_category(category).template)


def part(plan: PlanParts, name: str) -> dict[str, Any]:
    return next(p for p in plan if p["Name"] == name)


# One example of every kind, on the template it fits, with its text.
EXAMPLES: list[tuple[str, PlanEdit, str]] = [
    (
        "table",
        SetFace("Leg_1", 0, "Tabletop_1", "TOP", "FRONT"),
        "Leg_1: to_face of its contact with Tabletop_1 TOP -> FRONT",
    ),
    (
        "table",
        SetAlign("Leg_1", 0, "Tabletop_1", "align_x", "FRONT", "CENTER", reason="as its siblings"),
        "Leg_1: align_x of its contact with Tabletop_1 FRONT -> CENTER (as its siblings)",
    ),
    (
        "bus",
        SetJoint("Wheel_1", 0, "Axle_1", "FIXED", "NON_FIXED"),
        "Wheel_1: joint with Axle_1 FIXED -> NON_FIXED",
    ),
    (
        "table",
        FlipConnection("Leg_1", 0, "Tabletop_1"),
        "Leg_1 -> Tabletop_1 declared on Tabletop_1",
    ),
    (
        "table",
        Connect("Leg_1", "Leg_2", "RIGHT", align_x="CENTER", align_z="TOP"),
        "Leg_1: RIGHT against Leg_2 (FIXED)",
    ),
    (
        "table",
        SwapObject("Leg_1", "beam_150x20x20", "beam_120x20x20", (120.0, 20.0, 20.0)),
        "Leg_1: object beam_150x20x20 -> beam_120x20x20",
    ),
    (
        "table",
        SetOrientation("Leg_1", [20, 20, 150], [150, 20, 20]),
        "Leg_1: orientation [20, 20, 150] -> [150, 20, 20]",
    ),
    (
        "hammer",
        TurnAxis("Handle_1", "TOP_BOTTOM", "LEFT_RIGHT", reason="along its hole"),
        "Handle_1: axis TOP_BOTTOM -> LEFT_RIGHT (along its hole)",
    ),
    (
        "bus",
        MoveHole("Body_1", 0, "Hole_1", "Align_z", "LOW", "CENTER"),
        "Body_1: Align_z of Hole_1 LOW -> CENTER",
    ),
    (
        "bus",
        DropPart("Wheel_1", reason="not a function part"),
        "drop Wheel_1 (not a function part)",
    ),
    ("table", RepeatPart("Leg_1", "Leg_5"), "Leg_1 repeated as Leg_5"),
    (
        "table",
        DropField("Leg_1", "align_y", 0, "Tabletop_1"),
        "Leg_1 -> Tabletop_1: dropped align_y",
    ),
    (
        "table",
        ReorderParts((1, 0, 2, 3, 4), ("Leg_1", "Tabletop_1", "Leg_2", "Leg_3", "Leg_4")),
        "parts in the order Leg_1, Tabletop_1, Leg_2, Leg_3, Leg_4",
    ),
]


def test_every_kind_has_an_example() -> None:
    assert {edit.kind for _, edit, _ in EXAMPLES} == set(EDITS)


@pytest.mark.parametrize(
    ("category", "edit", "text"), EXAMPLES, ids=lambda x: getattr(x, "kind", None)
)
def test_text_json_round_trip_and_a_pure_apply(category: str, edit: PlanEdit, text: str) -> None:
    assert edit.describe() == str(edit) == text
    data = json.loads(json.dumps(edit.to_dict()))
    assert data["edit"] == edit.kind
    again = edit_from_dict(data)
    assert again == edit and again.describe() == text
    before = parts(category)
    kept = copy.deepcopy(before)
    after = edit.apply(before)
    assert before == kept and after != before  # a new plan; the input is left alone
    assert again.apply(before) == after


def test_connection_edits() -> None:
    table = parts("table")
    moved = SetFace("Leg_1", 0, "Tabletop_1", "TOP", "FRONT").apply(table)
    # the align key on the new face's axis (x) moves to the old face's axis (z): CENTER
    assert part(moved, "Leg_1")["Connections"][0] == {
        "to_part": "Tabletop_1", "contact_type": "Surface", "type": "FIXED", "to_face": "FRONT",
        "align_y": "LEFT", "align_z": "CENTER",
    }  # fmt: skip
    aligned = SetAlign("Leg_1", 0, "Tabletop_1", "align_y", "LEFT", "CENTER").apply(table)
    assert part(aligned, "Leg_1")["Connections"][0]["align_y"] == "CENTER"
    flipped = FlipConnection("Leg_1", 0, "Tabletop_1").apply(table)
    assert part(flipped, "Leg_1")["Connections"] == []
    assert part(flipped, "Tabletop_1")["Connections"] == [
        {"to_part": "Leg_1", "contact_type": "Surface", "type": "FIXED", "to_face": "BOTTOM",
         "align_x": "FRONT", "align_y": "LEFT"}
    ]  # fmt: skip
    assert p2c.check_position(p2c.CraftPlan.model_validate(flipped)).ok  # the same contact
    joined = Connect("Leg_1", "Leg_2", "RIGHT", align_x="CENTER", align_z="TOP").apply(table)
    assert part(joined, "Leg_1")["Connections"][-1] == {
        "to_part": "Leg_2", "contact_type": "Surface", "type": "FIXED", "to_face": "RIGHT",
        "align_x": "CENTER", "align_z": "TOP",
    }  # fmt: skip
    bus = SetJoint("Axle_1", 0, "Body_1", "NON_FIXED", "FIXED").apply(parts("bus"))
    assert part(bus, "Axle_1")["Connections"][0]["type"] == "FIXED"


def test_part_edits() -> None:
    table = parts("table")
    swapped = SwapObject("Leg_1", "BEAM_150x20x20", "beam_120x20x20", (120.0, 20.0, 20.0))
    assert part(swapped.apply(table), "Leg_1")["Available_obj"] == "beam_120x20x20"  # any case
    assert part(swapped.apply(table), "Leg_1")["Orientation"] == [20.0, 20.0, 120.0]  # longest up
    wheel = SwapObject("Wheel_1", "disc_d50_l20", "disc_d120_l20").apply(parts("bus"))
    assert part(wheel, "Wheel_1")["Orientation"] == "LEFT_RIGHT"  # a cylinder keeps its axis
    turned = SetOrientation("Leg_1", [20, 20, 150], [20, 150, 20]).apply(table)
    assert part(turned, "Leg_1")["Orientation"] == [20, 150, 20]
    hammer = TurnAxis("Handle_1", "TOP_BOTTOM", "FRONT_BACK").apply(parts("hammer"))
    assert part(hammer, "Handle_1")["Orientation"] == "FRONT_BACK"
    holes = MoveHole("Body_1", 1, "Hole_2", "Align_x", "BACK", "CENTER").apply(parts("bus"))
    assert part(holes, "Body_1")["Modifications"][1]["Align_x"] == "CENTER"


def test_structure_edits() -> None:
    bus = DropPart("Axle_1").apply(parts("bus"))
    assert "Axle_1" not in [p["Name"] for p in bus]
    assert part(bus, "Wheel_1")["Connections"] == []  # its contacts go with it
    assert [h["Name"] for h in part(bus, "Body_1")["Modifications"]] == ["Hole_2"]  # its hole too
    table = parts("table")
    twice = RepeatPart("Leg_2").apply(table)
    assert [p["Name"] for p in twice][2:4] == ["Leg_2", "Leg_2"] and twice[2] == twice[3]
    reordered = ReorderParts.of(table, [4, 3, 2, 1, 0])
    assert reordered.names == ("Leg_4", "Leg_3", "Leg_2", "Leg_1", "Tabletop_1")
    assert reordered.apply(table) == table[::-1]
    dropped = DropField("Leg_1", "Orientation").apply(table)
    assert "Orientation" not in part(dropped, "Leg_1")


def test_edits_compose_and_edit_plan_validates() -> None:
    plan = p2c.get_category("table").template
    edits = [
        SetAlign("Leg_1", 0, "Tabletop_1", "align_x", "FRONT", "CENTER"),
        SetAlign("Leg_1", 0, "Tabletop_1", "align_x", "CENTER", "BACK"),  # sees the first
    ]
    edited = edit_plan(plan, edits)
    assert (
        isinstance(edited, p2c.CraftPlan)
        and edited.part("Leg_1").connections[0].align_x.value == "BACK"
    )
    assert apply_edits(plan_parts(plan), edits) == plan_parts(edited)
    with pytest.raises(EditError, match="not a valid plan"):
        edit_plan(plan, [DropField("Leg_1", "Orientation")])


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: SetFace("Leg_1", 0, "Tabletop_1", "TOP", "UP"), r"new face 'UP'.*TOP, BOTTOM"),
        (lambda: SetAlign("Leg_1", 0, "T", "align_x", "FRONT", "LEFT"), r"FRONT, CENTER, BACK"),
        (lambda: SetAlign("Leg_1", 0, "T", "align_w", "FRONT", "BACK"), r"key 'align_w'"),
        (lambda: SetJoint("Leg_1", 0, "T", "FIXED", "GLUED"), r"FIXED, NON_FIXED"),
        (lambda: SetJoint("Leg_1", -1, "T", "FIXED", "NON_FIXED"), r"index -1"),
        (lambda: TurnAxis("Leg_1", "TOP_BOTTOM", "UP_DOWN"), r"FRONT_BACK, LEFT_RIGHT"),
        (lambda: SetOrientation("Leg_1", [1, 2, 3], [1, 2]), r"3 dimensions or an axis"),
        (lambda: SwapObject("Leg_1", "a", "b", (1.0, -2.0, 3.0)), r"dimensions"),
        (lambda: MoveHole("Body_1", 0, "Hole_1", "Align_z", "LOW", "TOP"), r"HIGH, CENTER, LOW"),
        (lambda: Connect("Leg_1", "Leg_2", "TOP", align_x="CENTER"), r"align_y None"),
        (lambda: ReorderParts((0, 0), ("a", "b")), r"a permutation"),
        (lambda: DropPart(""), r"part ''"),
    ],
)
def test_malformed_edits_are_refused_when_made(make: Any, message: str) -> None:
    with pytest.raises(EditError, match=message):
        make()


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (DropPart("Leg_9"), r"no part named 'Leg_9'; parts are: Tabletop_1, Leg_1"),
        (SetFace("Leg_1", 3, "Tabletop_1", "TOP", "LEFT"), r"1 connection\(s\), no connection 3"),
        (SetFace("Leg_1", 0, "Leg_2", "TOP", "LEFT"), r"is with Tabletop_1, not Leg_2"),
        (SetAlign("Leg_1", 0, "Tabletop_1", "align_x", "BACK", "CENTER"), r"has FRONT there"),
        (SwapObject("Leg_1", "panel_250x150x15", "beam_120x20x20"), r"object is beam_150x20x20"),
        (TurnAxis("Leg_1", "TOP_BOTTOM", "LEFT_RIGHT"), r"has \[20, 20, 150\] there"),
        (MoveHole("Leg_1", 0, "Hole_1", "Align_x", "FRONT", "BACK"), r"0 hole\(s\)"),
        (ReorderParts((1, 0), ("Leg_1", "Tabletop_1")), r"5 parts, not 2"),
        (DropField("Leg_1", "to_modification", 0, "Tabletop_1"), r"no to_modification to drop"),
        (FlipConnection("Leg_1", 0, "Tabletop_1"), None),  # fits: the control case
    ],
)
def test_an_edit_for_another_plan_is_refused(edit: PlanEdit, message: str | None) -> None:
    table = parts("table")
    if message is None:
        edit.apply(table)
        return
    with pytest.raises(EditError, match=message):
        edit.apply(table)


def test_bad_json_is_refused_clearly() -> None:
    with pytest.raises(EditError, match=r"unknown edit 'resize'; edits are set_face, set_align"):
        edit_from_dict({"edit": "resize", "part": "Leg_1"})
    with pytest.raises(EditError, match=r"unknown field\(s\) colour; missing field\(s\) new"):
        edit_from_dict({"edit": "turn_axis", "part": "Leg_1", "old": "X", "colour": "red"})
    with pytest.raises(EditError, match="unknown edit"):
        edit_from_dict(["set_face"])  # type: ignore[arg-type]


def test_helpers() -> None:
    # equal reference sizes: the lower axis gets the larger dimension, or the smaller
    assert oriented_dimensions([20, 20, 150], [30, 25, 160]) == [30, 25, 160]
    assert oriented_dimensions([20, 20, 150], [30, 25, 160], ties="smaller_first") == [25, 30, 160]
    assert oriented_dimensions([250, 80, 40], [10, 300, 90]) == [300, 90, 10]
    with pytest.raises(EditError, match="3 dimensions"):
        oriented_dimensions([1, 2], [1, 2, 3])
    assert next_free_name("Leg", ["Leg_1", "Leg_2", "Leg_4"]) == "Leg_3"
    assert face_token(2, 1) == "TOP" and face_token(1, -1) == "RIGHT" and align_key(0) == "align_x"
