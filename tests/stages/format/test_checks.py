"""The built-in format validators (references, scene fit, function parts) on hand-made plans."""

from __future__ import annotations

from typing import Any

import pytest

from prompt2craft.model.plan import CraftPlan
from prompt2craft.model.reports import StageReport
from prompt2craft.model.scene import Scene, default_scene, object_key
from prompt2craft.stages.format.checks import FunctionPartsCheck, ReferencesCheck, SceneFitCheck
from prompt2craft.stages.format.parse import FORMAT_CODES
from prompt2craft.stages.validation import ValidationContext, Validator, run_validators, validators
from prompt2craft.suggest import close_matches

BUILTIN = ("references.v1", "scene_fit.v1", "function_parts.v1")

HOLE = {"Name": "Hole_1", "Align_x": "CENTER", "Align_y": "CENTER", "Align_z": "LOW_HIGH_HALF"}


def part(name: str, obj: str = "block_100x30x30", orientation: Any = None, **fields: Any) -> dict:
    """A part in paper spelling; the orientation defaults to the object's natural one."""
    if orientation is None:
        orientation = "TOP_BOTTOM" if obj.startswith(("rod", "disc")) else [100, 30, 30]
    return {"Name": name, "Available_obj": obj, "Orientation": orientation, **fields}


def inserted(to_part: str, hole: str = "Hole_1", **fields: Any) -> dict:
    connection = {"to_part": to_part, "contact_type": "Inserted", "type": "FIXED"}
    return {**connection, "to_modification": hole, **fields}


def surface(to_part: str, **fields: Any) -> dict:
    connection = {
        "to_part": to_part,
        "contact_type": "Surface",
        "type": "FIXED",
        "to_face": "BOTTOM",
        "align_x": "CENTER",
        "align_y": "CENTER",
    }
    return {**connection, **fields}


def hammer(**head_fields: Any) -> list[dict]:
    """A valid two-part hammer: the handle goes into the head's blind hole."""
    head = {**part("Head_1", Modifications=[HOLE], exec_function=True), **head_fields}
    handle = part("Handle_1", "rod_d20_l200", Connections=[inserted("Head_1")])
    return [head, handle]


def check(
    validator: Validator, parts: list[dict], unparsed: frozenset[str] = frozenset()
) -> StageReport:
    plan = CraftPlan.model_validate(parts)
    return validator.check(
        ValidationContext(plan=plan, scene=default_scene(), unparsed_parts=unparsed)
    )


# ----------------------------------------------------------------------------------- registry


@pytest.mark.parametrize("name", BUILTIN)
def test_builtin_validators_are_registered_for_the_format_stage(name: str) -> None:
    factory = validators.get(name)
    assert issubclass(factory, Validator)
    assert factory.stage == "format"
    assert validators.entry(name).source == "builtin"
    assert validators.get(name.removesuffix(".v1")) is factory  # latest version by base name
    assert isinstance(validators.build(name), factory)


@pytest.mark.parametrize("name", BUILTIN)
def test_each_validator_passes_a_valid_plan_and_emits_only_known_codes(name: str) -> None:
    report = check(validators.build(name), hammer())
    assert report.ok and report.stage == "format" and report.warnings == ()
    broken = hammer(Available_obj="nothing", exec_function=False, Name="Handle_1")
    for failure in check(validators.build(name), broken).failures:
        assert failure.code in FORMAT_CODES


def test_run_validators_runs_every_builtin_format_validator() -> None:
    plan = CraftPlan.model_validate(hammer(Available_obj="nothing", exec_function=False))
    report = run_validators(ValidationContext(plan=plan, scene=default_scene()), "format")
    assert {"format.unknown_object", "format.no_function_part"} <= set(report.codes)


# ----------------------------------------------------------------------------------- references


def test_duplicate_part_names() -> None:
    parts = [*hammer(), part("Handle_1", "rod_d20_l200")]
    report = check(ReferencesCheck(), parts)
    assert report.codes == ["format.duplicate_name"]
    failure = report.failures[0]
    assert "'Handle_1' is used by 2 parts" in failure.message
    assert failure.location == "part 'Handle_1'"


def test_duplicate_modification_names_within_a_part() -> None:
    parts = hammer(Modifications=[HOLE, {**HOLE, "Align_z": "HIGH_LOW_HALF"}])
    codes = check(ReferencesCheck(), parts).codes
    assert "format.duplicate_name" in codes
    failure = next(
        f for f in check(ReferencesCheck(), parts).failures if "modifications" in f.message
    )
    assert "'Head_1' has 2 modifications named 'Hole_1'" in failure.message


def test_dangling_part_reference_suggests_the_closest_name_and_lists_parts() -> None:
    parts = hammer()
    parts[1]["Connections"] = [inserted("Head1")]
    report = check(ReferencesCheck(), parts)
    assert report.codes == ["format.dangling_reference", "format.unused_hole"]
    failure = report.failures[0]
    assert failure.code == "format.dangling_reference"
    assert failure.location == "part 'Handle_1' > Connections[0] > to_part"
    assert "Did you mean 'Head_1'" in failure.message  # the best match comes first
    assert failure.details["close_matches"][0] == "Head_1"
    assert "parts are: 'Head_1', 'Handle_1'" in failure.message


def test_references_to_parts_that_failed_the_schema_are_skipped() -> None:
    parts = [part("Head_1", exec_function=True), part("Leg_1", Connections=[surface("Seat_1")])]
    report = check(ReferencesCheck(), parts, unparsed=frozenset({"Seat_1"}))
    assert report.ok
    report = check(ReferencesCheck(), parts)
    assert report.codes == ["format.dangling_reference"]


def test_self_connection() -> None:
    parts = hammer()
    parts[1]["Connections"] = [surface("Handle_1")]
    (failure,) = [f for f in check(ReferencesCheck(), parts).failures if "itself" in f.message]
    assert failure.code == "format.self_connection"
    assert "'Handle_1' connects to itself" in failure.message


def test_inserted_into_a_hole_the_target_does_not_have() -> None:
    parts = hammer()
    parts[1]["Connections"] = [inserted("Head_1", "Hole_2")]
    failure = check(ReferencesCheck(), parts).failures[0]
    assert failure.code == "format.dangling_reference"
    assert failure.location == "part 'Handle_1' > Connections[0] > to_modification"
    assert "'Hole_2' is not a hole of part 'Head_1'" in failure.message
    assert "Did you mean 'Hole_1'?" in failure.message


def test_inserted_into_a_part_without_holes_says_how_to_add_one() -> None:
    parts = hammer(Modifications=[])
    (failure,) = check(ReferencesCheck(), parts).failures
    assert failure.code == "format.dangling_reference"
    assert "'Head_1' has no holes" in failure.message
    assert '"Type": "HOLE"' in failure.message


def test_unused_hole() -> None:
    parts = hammer()
    parts[1]["Connections"] = [surface("Head_1")]
    (failure,) = check(ReferencesCheck(), parts).failures
    assert failure.code == "format.unused_hole"
    assert failure.location == "part 'Head_1' > Modifications[0]"
    assert "hole 'Hole_1'" in failure.message and "size" in failure.message


def test_unused_hole_is_not_reported_while_a_part_failed_the_schema() -> None:
    parts = hammer()
    parts[1]["Connections"] = []
    assert check(ReferencesCheck(), parts, unparsed=frozenset({"Handle_2"})).ok
    assert check(ReferencesCheck(), parts).codes == ["format.unused_hole"]


def test_hole_reused() -> None:
    parts = [*hammer(), part("Handle_2", "rod_d20_l200", Connections=[inserted("Head_1")])]
    (failure,) = check(ReferencesCheck(), parts).failures
    assert failure.code == "format.hole_reused"
    assert "receives 2 parts ('Handle_1', 'Handle_2')" in failure.message


def test_a_pair_declared_both_fixed_and_non_fixed() -> None:
    parts = hammer(Connections=[surface("Handle_1", type="NON_FIXED")])
    (failure,) = check(ReferencesCheck(), parts).failures
    assert failure.code == "format.conflicting_connections"
    assert failure.message.startswith(
        "Parts 'Handle_1' and 'Head_1' are connected both FIXED and NON_FIXED (FIXED in part "
        "'Handle_1' > Connections[0]; NON_FIXED in part 'Head_1' > Connections[0])."
    )
    agreeing = hammer(Connections=[surface("Handle_1")])
    assert check(ReferencesCheck(), agreeing).ok


def test_ignored_fields_are_warnings_not_failures() -> None:
    parts = hammer()
    parts[1]["Connections"] = [{**inserted("Head_1"), "to_face": "TOP", "align_x": "CENTER"}]
    report = check(ReferencesCheck(), parts)
    assert report.ok
    assert report.warnings == (
        "part 'Handle_1' > Connections[0]: an Inserted connection ignores to_face, align_x "
        "(the hole places the part); leave them out.",
    )
    parts[1]["Connections"] = [inserted("Head_1")]
    parts.append(part("Box_1", Connections=[surface("Head_1", to_modification="Hole_1")]))
    report = check(ReferencesCheck(), parts)
    assert report.ok
    assert "Surface connection ignores to_modification ('Hole_1')" in report.warnings[0]


# ----------------------------------------------------------------------------------- scene fit


def test_unknown_object_suggests_close_scene_names() -> None:
    (failure,) = check(SceneFitCheck(), hammer(Available_obj="block_100x30")).failures
    assert failure.code == "format.unknown_object"
    assert failure.location == "part 'Head_1' > Available_obj"
    assert "'block_100x30' is not an available object" in failure.message
    assert "'block_100x30x30'" in failure.message
    assert "list of available objects in the prompt" in failure.message


def test_object_names_match_case_insensitively() -> None:
    assert check(SceneFitCheck(), hammer(Available_obj="Block-100x30x30")).ok


def test_cylinder_with_a_list_orientation() -> None:
    parts = hammer()
    parts[1]["Orientation"] = [20, 20, 200]
    (failure,) = check(SceneFitCheck(), parts).failures
    assert failure.code == "format.bad_orientation"
    assert "'rod_d20_l200' is a cylinder" in failure.message
    assert "FRONT_BACK, LEFT_RIGHT, TOP_BOTTOM" in failure.message


def test_cuboid_with_an_axis_orientation() -> None:
    (failure,) = check(SceneFitCheck(), hammer(Orientation="TOP_BOTTOM")).failures
    assert failure.code == "format.bad_orientation"
    assert "'block_100x30x30' is a cuboid" in failure.message
    assert "[100, 30, 30] in any order" in failure.message


@pytest.mark.parametrize("orientation", [[30, 100, 30], [30, 30, 100], [100, 30, 30]])
def test_any_permutation_of_the_dimensions_fits(orientation: list[int]) -> None:
    assert check(SceneFitCheck(), hammer(Orientation=orientation)).ok


def test_cuboid_orientation_that_is_not_a_permutation_shows_the_dimensions() -> None:
    parts = [part("Deck_1", "plank_250x60x10", [250, 60, 20], exec_function=True)]
    (failure,) = check(SceneFitCheck(), parts).failures
    assert failure.code == "format.bad_orientation"
    assert "[250, 60, 10] in any order" in failure.message
    assert failure.details["dimensions_mm"] == [250, 60, 10]


def test_scene_fit_uses_the_context_scene() -> None:
    scene = Scene.model_validate(
        {"objects": [{"name": "Crate", "shape": "cuboid", "size_mm": [100, 30, 30]}]}
    )
    plan = CraftPlan.model_validate([part("Box_1", "crate", exec_function=True)])
    assert SceneFitCheck().check(ValidationContext(plan=plan, scene=scene)).ok
    plan = CraftPlan.model_validate([part("Box_1", exec_function=True)])
    report = SceneFitCheck().check(ValidationContext(plan=plan, scene=scene))
    assert report.codes == ["format.unknown_object"]


# ----------------------------------------------------------------------------------- function parts


def test_no_function_part() -> None:
    (failure,) = check(FunctionPartsCheck(), hammer(exec_function=False)).failures
    assert failure.code == "format.no_function_part"
    assert "exec_function: true" in failure.message


def test_no_function_part_is_not_reported_while_a_part_failed_the_schema() -> None:
    assert check(FunctionPartsCheck(), hammer(exec_function=False), frozenset({"Head_2"})).ok


# ----------------------------------------------------------------------------------- helpers


def test_close_matches_compares_after_the_key() -> None:
    assert close_matches("HEAD_1", ["Head_1", "Tabletop_1"]) == ["Head_1"]
    assert close_matches("Block-100X30x30", ["block_100x30x30"], key=object_key) == [
        "block_100x30x30"
    ]
    assert close_matches("zzz", ["Head_1"]) == []
