"""parse_plan: JSON extraction, the paper's preprocessing, limits, and every format code."""

from __future__ import annotations

import json
import re
from typing import Any

import pytest
from paths import REPO

from prompt2craft.errors import ConfigurationError, UnknownComponentError
from prompt2craft.model.category import categories
from prompt2craft.model.plan import CraftPlan
from prompt2craft.model.reports import StageReport
from prompt2craft.model.scene import Scene
from prompt2craft.stages.format.limits import DEFAULT_LIMITS, ParseLimits
from prompt2craft.stages.format.parse import FORMAT_CODES, PlanResult, parse_plan

CORPUS = REPO / "tests" / "corpus" / "format"
EXPECTED: dict[str, list[str]] = json.loads((CORPUS / "expected.json").read_text("utf-8"))


def template(name: str) -> CraftPlan:
    return categories.get(name).template


def data(name: str = "hammer") -> list[dict[str, Any]]:
    """A template as parsed JSON (paper spelling), safe to mutate."""
    return json.loads(template(name).to_json())


def parse(answer: Any, **kwargs: Any) -> PlanResult:
    result = parse_plan(answer, **kwargs)
    assert result.ok == (result.plan is not None) == (not result.failures)
    assert all(code in FORMAT_CODES for code in result.codes), result.codes
    return result


def only(result: PlanResult, code: str) -> Any:
    """The single failure of ``result``, which must have ``code``."""
    assert result.codes == [code], str(result)
    return result.failures[0]


# ----------------------------------------------------------------------------------- round trip


@pytest.mark.parametrize("name", categories.names())
def test_every_template_round_trips(name: str) -> None:
    plan = template(name)
    result = parse(plan.to_json())
    assert result.ok, str(result)
    assert result.plan == plan
    assert result.report.stage == "format" and result.report.warnings == ()
    assert result.source_json == plan.to_json()
    assert parse(plan).plan == plan  # a CraftPlan is re-checked as it is
    assert parse(json.loads(plan.to_json())).plan == plan  # parsed JSON
    assert parse(plan.to_json(indent=None).encode()).plan == plan  # UTF-8 bytes


# ----------------------------------------------------------------------------------- extraction

HAMMER = template("hammer")
TEXT = HAMMER.to_json()


@pytest.mark.parametrize(
    "answer",
    [
        f"Here is the plan:\n```json\n{TEXT}\n```\nThe head sits on the handle.",
        f"```\n{TEXT}\n```",
        f"```JSON {HAMMER.to_json(indent=None)}```",
        f"I looked at the image {{a hammer}} [see below].\n\n{TEXT}\n\nHope that helps!",
        f"\ufeff  {TEXT}  \n",
        f"```python\nprint('hi')\n```\nand the plan: {TEXT}",
    ],
    ids=["fence-tag", "fence-no-tag", "fence-inline", "prose", "bom", "code-fence-then-json"],
)
def test_plan_found_in_text(answer: str) -> None:
    result = parse(answer)
    assert result.plan == HAMMER, str(result)
    assert result.report.warnings == ()


@pytest.mark.parametrize("key", ["parts", "Plan", "CRAFT", "assembly", "components", "template"])
def test_object_holding_the_part_list(key: str) -> None:
    assert parse({key: data(), "notes": "x"}).plan == HAMMER
    assert parse(json.dumps({"object": "hammer", key: data()})).plan == HAMMER


def test_other_wrappers() -> None:
    assert parse({"plan": {"parts": data()}}).plan == HAMMER  # nested wrapper
    assert parse({"my_craft_design": data(), "score": 3}).plan == HAMMER  # the only list
    single = data()[0]
    single["Modifications"] = []
    result = parse(json.dumps(single))  # one part object on its own
    assert result.ok and result.plan is not None and result.plan.names == ["Head_1"]


def test_several_plans_use_the_last_with_a_warning() -> None:
    draft = data()
    draft[0]["Available_obj"] = "hammer_head"
    answer = f"Draft:\n```json\n{json.dumps(draft)}\n```\nFixed:\n```json\n{TEXT}\n```"
    result = parse(answer)
    assert result.plan == HAMMER
    (warning,) = result.report.warnings
    assert "2 JSON plans" in warning and "last one was used" in warning


def test_a_list_plan_wins_over_a_later_single_part_object() -> None:
    answer = f"{TEXT}\nNote that the head is {json.dumps(data()[0])}."
    assert parse(answer).plan == HAMMER


def test_unreadable_json_after_the_plan_is_a_warning() -> None:
    result = parse(f"{TEXT}\nOr, shorter: {TEXT[:40]}")
    assert result.plan == HAMMER
    assert "could not be read" in result.report.warnings[0]


def test_an_intact_part_inside_a_broken_list_is_not_taken_for_the_plan() -> None:
    broken = TEXT.rstrip()[:-1].rstrip() + ",\n]"  # a trailing comma
    assert only(parse(broken), "format.bad_json")


def test_measurements_say_where_the_plan_came_from() -> None:
    assert parse(f"```json\n{TEXT}\n```").report.measurements["source"] == "fence"
    assert parse(TEXT).report.measurements["source"] == "text"
    assert parse(data()).report.measurements["source"] == "python"
    assert parse(data()).report.measurements["parsed_parts"] == 2


# ----------------------------------------------------------------------------------- preprocessing


def test_keys_and_enum_values_in_any_case_with_hyphens() -> None:
    text = TEXT
    for old, new in [
        ('"Name"', '"name"'),
        ('"Available_obj"', '"AVAILABLE-OBJ"'),
        ('"Orientation"', '"orientation"'),
        ('"Modifications"', '"modifications"'),
        ('"Align_z"', '"align-z"'),
        ('"Connections"', '"CONNECTIONS"'),
        ('"contact_type"', '"Contact-Type"'),
        ('"to_modification"', '"TO-MODIFICATION"'),
        ('"exec_function"', '"Exec-Function"'),
        ('"LOW_HIGH_HALF"', '"low-high-half"'),
        ('"TOP_BOTTOM"', '"top bottom"'),
        ('"Inserted"', '"INSERTED"'),
        ('"FIXED"', '"fixed"'),
        ('"CENTER"', '"centre"'),
    ]:
        assert old in text
        text = text.replace(old, new)
    result = parse(text)
    assert result.plan == HAMMER, str(result)


def test_non_fixed_spelled_with_a_hyphen() -> None:
    plan = data()
    plan[1]["Connections"][0]["type"] = "non-fixed"
    result = parse(plan)
    assert result.ok and result.plan is not None
    assert result.plan.part("Handle_1").connections[0].fixed is False


# ----------------------------------------------------------------------------------- limits


def test_default_limits() -> None:
    assert ParseLimits() == DEFAULT_LIMITS
    assert (DEFAULT_LIMITS.max_bytes, DEFAULT_LIMITS.max_parts, DEFAULT_LIMITS.max_depth) == (
        262_144,
        200,
        32,
    )
    assert (DEFAULT_LIMITS.max_string_chars, DEFAULT_LIMITS.max_list_items) == (1000, 100)
    assert DEFAULT_LIMITS.max_candidates == 64


@pytest.mark.parametrize("field", ["max_bytes", "max_depth", "max_candidates"])
@pytest.mark.parametrize("value", [0, -1, 2.5, True, "10"])
def test_limits_must_be_positive_integers(field: str, value: Any) -> None:
    with pytest.raises(ConfigurationError, match=field):
        ParseLimits(**{field: value})


def test_too_large_is_checked_before_anything_else() -> None:
    limits = ParseLimits(max_bytes=len(TEXT.encode()) - 1)
    failure = only(parse(TEXT, limits=limits), "format.too_large")
    assert f"at most {limits.max_bytes:,} bytes" in failure.message
    only(parse(TEXT.encode(), limits=limits), "format.too_large")
    assert parse(TEXT, limits=ParseLimits(max_bytes=len(TEXT.encode()))).ok
    only(parse("é" * 200, limits=ParseLimits(max_bytes=300)), "format.too_large")  # UTF-8 bytes


def test_too_many_parts() -> None:
    plan = data("table")
    failure = only(parse(plan, limits=ParseLimits(max_parts=4)), "format.too_many_parts")
    assert "5 parts; at most 4" in failure.message
    assert parse(plan, limits=ParseLimits(max_parts=5)).ok


def test_too_deep_in_text_and_in_python_values() -> None:
    failure = only(parse("[" * 40 + "]" * 40), "format.too_deep")
    assert "more than 32 levels" in failure.message
    assert parse(TEXT, limits=ParseLimits(max_depth=4)).ok  # a plan nests 4 levels
    only(parse(TEXT, limits=ParseLimits(max_depth=3)), "format.too_deep")
    only(parse(data(), limits=ParseLimits(max_depth=3)), "format.too_deep")
    loop: list[Any] = []
    loop.append(loop)
    only(parse(loop), "format.too_deep")


def test_too_long_string() -> None:
    plan = data()
    plan[0]["Available_obj"] = "x" * 1001
    failure = only(parse(plan), "format.too_long")
    assert failure.location == "part 'Head_1' (#1) > Available_obj"
    assert "1001 characters; at most 1000" in failure.message
    plan[0]["Available_obj"] = "block_100x30x30"
    plan[0]["x" * 2000] = 1
    assert "format.too_long" in parse(plan).codes  # keys too


def test_too_many_items() -> None:
    plan = data()
    plan[1]["Connections"] = plan[1]["Connections"] * 4
    failure = only(parse(plan, limits=ParseLimits(max_list_items=3)), "format.too_many_items")
    assert failure.location == "part 'Handle_1' (#2) > Connections"
    assert "4 entries; at most 3" in failure.message


def test_max_candidates_bounds_the_scan_of_prose() -> None:
    answer = "Use {braces} well. " * 10 + TEXT
    assert parse(answer).ok
    failure = only(parse(answer, limits=ParseLimits(max_candidates=5)), "format.no_json")
    assert "only the first 5" in failure.message
    assert parse(f"```json\n{TEXT}\n```" + answer, limits=ParseLimits(max_candidates=5)).ok


def test_max_failures_counts_the_rest_in_a_warning() -> None:
    plan = [dict(part, Available_obj=1) for part in data("scooter")]
    result = parse(plan, limits=ParseLimits(max_failures=3))
    assert len(result.failures) == 3
    assert result.report.warnings[-1].startswith(f"{len(plan) - 3} more failure(s) not listed")


# ----------------------------------------------------------------------------------- answer codes


def test_bad_encoding() -> None:
    failure = only(parse(b"[\xff]"), "format.bad_encoding")
    assert "byte 0xff at offset 1" in failure.message
    only(parse("[\ud800]"), "format.bad_encoding")
    plan = TEXT.replace('"Head_1"', '"Head\\ud800"', 1)
    assert "format.bad_encoding" in parse(plan).codes
    parse(plan).model_dump_json()  # messages stay encodable


@pytest.mark.parametrize("answer", ["", "   \n", "I cannot help with that.", "<p>{{plan}}</p>"])
def test_no_json(answer: str) -> None:
    failure = only(parse(answer), "format.no_json")
    assert '"Available_obj"' in failure.message  # shows the expected shape


@pytest.mark.parametrize(
    ("answer", "hint"),
    [
        ("[{'Name': 'Head_1'}]", "double quotes"),
        ('[{"Name": "Head_1",}]', "trailing comma"),
        ('[{"Name": "Head_1", // the head\n}]', "no comments"),
        ('[{Name: "Head_1"}]', "key in double quotes"),
        (TEXT[: len(TEXT) // 2], "cut off"),
        ('```json\n[{"Name": "Head_1", "Available_obj": "x"', "cut off"),
    ],
    ids=["single-quotes", "trailing-comma", "comment", "unquoted-key", "truncated", "fence-cut"],
)
def test_bad_json_names_the_position_and_the_fix(answer: str, hint: str) -> None:
    failure = only(parse(answer), "format.bad_json")
    assert re.match(r"line \d+, column \d+$", failure.location or "")
    assert failure.location in failure.message
    assert hint in failure.message


@pytest.mark.parametrize(
    ("answer", "found"),
    [
        ("[]", "an empty list"),
        ('{"parts": []}', "an object whose part list is an empty list"),
        ('["Head_1", "Handle_1"]', "a list of 2 item(s) (string)"),
        ('{"object": "hammer"}', "an object with keys 'object'"),
    ],
)
def test_no_parts(answer: str, found: str) -> None:
    failure = only(parse(answer), "format.no_parts")
    assert found in failure.message


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity", "1e999", "9" * 5000])
def test_bad_number_literals(literal: str) -> None:
    text = TEXT.replace("100,", f"{literal},", 1)
    failure = only(parse(text), "format.bad_number")
    assert failure.location == "part 'Head_1' (#1) > Orientation[0]"
    assert "finite number in mm" in failure.message


def test_bad_number_out_of_range_and_python_floats() -> None:
    plan = data()
    plan[0]["Orientation"] = [-100, 30, 30]
    assert "out of range" in only(parse(plan), "format.bad_number").message
    plan[0]["Orientation"] = [float("inf"), 30, 30]
    only(parse(plan), "format.bad_number")


# ----------------------------------------------------------------------------------- part codes


def test_bad_enum_names_the_part_the_value_and_the_allowed_values() -> None:
    plan = data("table")
    plan[1]["Connections"][0]["to_face"] = "UP"
    failure = only(parse(plan), "format.bad_enum")
    assert failure.location == "part 'Leg_1' (#2) > Connections[0] > to_face"
    assert failure.message.startswith(failure.location)
    assert "'UP'" in failure.message
    assert "TOP, BOTTOM, RIGHT, LEFT, FRONT, BACK" in failure.message


def test_every_part_is_checked_so_all_problems_are_listed() -> None:
    plan = data("table")
    plan[1]["Connections"][0]["type"] = "GLUED"
    plan[3]["Orientation"] = "diagonal"
    del plan[4]["Available_obj"]
    result = parse(plan)
    assert result.codes == ["format.bad_enum", "format.bad_orientation", "format.missing_field"]
    assert [f.location.split(" > ")[0] for f in result.failures if f.location] == [
        "part 'Leg_1' (#2)",
        "part 'Leg_3' (#4)",
        "part 'Leg_4' (#5)",
    ]


def test_missing_field_uses_the_paper_spelling_and_says_what_it_holds() -> None:
    plan = data()
    del plan[0]["Available_obj"]
    failure = only(parse(plan), "format.missing_field")
    assert failure.location == "part 'Head_1' (#1) > Available_obj"
    assert "missing field 'Available_obj'" in failure.message
    assert "available objects" in failure.message
    plan = data()
    del plan[1]["Connections"][0]["type"]
    failure = only(parse(plan), "format.missing_field")
    assert failure.location == "part 'Handle_1' (#2) > Connections[0] > type"
    assert "FIXED, NON_FIXED" in failure.message


def test_missing_name_labels_the_part_by_number() -> None:
    plan = data()
    del plan[1]["Name"]
    failure = only(parse(plan), "format.missing_field")
    assert failure.location == "part #2 > Name"


@pytest.mark.parametrize(
    ("contact", "needs"),
    [("Surface", "needs to_face"), ("Inserted", "needs to_modification")],
)
def test_missing_fields_of_a_contact_type(contact: str, needs: str) -> None:
    plan = data()
    connection = plan[1]["Connections"][0]
    connection["contact_type"] = contact
    del connection["to_modification"]
    failure = parse(plan).failures[0]
    assert failure.code == "format.missing_field"
    assert needs in failure.message


def test_unknown_field_suggests_the_allowed_key() -> None:
    plan = data()
    plan[0]["Orientaton"] = plan[0].pop("Orientation")
    result = parse(plan)
    failure = next(f for f in result.failures if f.code == "format.unknown_field")
    assert "Did you mean 'Orientation'?" in failure.message
    assert "Allowed fields: Name, Available_obj, Orientation" in failure.message
    plan = data()
    plan[1]["Connections"][0]["toface"] = "TOP"
    failure = only(parse(plan), "format.unknown_field")
    assert failure.location == "part 'Handle_1' (#2) > Connections[0] > toface"
    assert "Did you mean 'to_face'?" in failure.message


def test_bad_type() -> None:
    plan = data()
    plan[1]["Connections"] = "Head_1"
    failure = only(parse(plan), "format.bad_type")
    assert failure.location == "part 'Handle_1' (#2) > Connections"
    assert "Connections must be a list of connections" in failure.message
    plan = data()
    plan[1]["Connections"] = [5]
    failure = only(parse(plan), "format.bad_type")
    assert "each entry must be an object (a connection), got a number" in failure.message
    plan = data()
    plan[0]["exec_function"] = "yes"
    assert "true or false" in only(parse(plan), "format.bad_type").message


def test_a_part_that_is_not_an_object() -> None:
    plan: list[Any] = data()
    plan.append("Handle_2")
    failure = only(parse(plan), "format.bad_type")
    assert failure.location == "part #3"
    assert "got a string" in failure.message


def test_bad_orientation_and_bad_name_and_bad_modification_from_the_schema() -> None:
    plan = data()
    plan[0]["Orientation"] = [100, 30]
    assert "exactly 3" in only(parse(plan), "format.bad_orientation").message
    plan = data()
    plan[0]["Name"] = "Head #1!"
    result = parse(plan)
    assert result.codes[0] == "format.bad_name"
    assert result.failures[0].location == "part 'Head #1!' (#1) > Name"
    plan = data()
    plan[0]["Modifications"][0]["Align_z"] = "CENTER"
    failure = only(parse(plan), "format.bad_modification")
    assert failure.location == "part 'Head_1' (#1) > Modifications[0]"


def test_duplicate_field() -> None:
    text = TEXT.replace('"Name": "Head_1",', '"Name": "Head_1", "Name": "Head_1",', 1)
    failure = only(parse(text), "format.duplicate_field")
    assert "'Name' is given more than once" in failure.message
    plan = data()
    plan[0]["name"] = "Head_2"
    assert "'Name' and 'name'" in only(parse(plan), "format.duplicate_field").message


def test_bad_value_for_odd_python_input() -> None:
    plan: list[Any] = data()
    plan[0][3] = 4  # a non-string key
    assert "format.bad_value" in parse(plan).codes


# ----------------------------------------------------------------------------------- checks


def test_cross_part_checks_run_against_the_given_scene() -> None:
    plan = data()
    plan[0]["Available_obj"] = "block_100x30"
    failure = only(parse(plan), "format.unknown_object")
    assert "Did you mean 'block_100x30x30'" in failure.message
    scene = Scene.model_validate(
        {
            "objects": [
                {"name": "block_100x30", "shape": "cuboid", "size_mm": [100, 30, 30]},
                {"name": "rod_d20_l200", "shape": "cylinder", "diameter_mm": 20, "length_mm": 200},
            ]
        }
    )
    assert parse(plan, scene=scene).ok


def test_a_part_that_failed_is_not_reported_again_by_the_checks() -> None:
    plan = data()
    plan[0]["Orientation"] = "sideways"  # Head_1 fails the schema ...
    result = parse(plan)
    # ... so the handle's reference to it is not dangling and no function part is missing
    assert result.codes == ["format.bad_orientation"]


def test_validators_selects_which_checks_run() -> None:
    plan = data()
    plan[0]["Available_obj"] = "nothing"
    plan[0]["exec_function"] = False
    assert parse(plan, validators=["function_parts.v1"]).codes == ["format.no_function_part"]
    assert parse(plan, validators="scene_fit.v1").codes == ["format.unknown_object"]
    assert parse(plan, validators=[]).ok
    with pytest.raises(UnknownComponentError):
        parse_plan(plan, validators=["nope.v1"])


# ----------------------------------------------------------------------------------- result


def test_result_is_frozen_printable_and_json_exportable() -> None:
    good = parse(TEXT)
    bad = parse("[]")
    assert json.loads(good.model_dump_json())["ok"] is True
    exported = json.loads(bad.model_dump_json())
    assert exported["ok"] is False and exported["plan"] is None
    assert exported["report"]["failures"][0]["code"] == "format.no_parts"
    assert "format: ok" in str(good) and "Head_1" in str(good)
    assert "[format.no_parts]" in str(bad)
    assert bad.feedback().startswith("- The JSON holds no parts")
    with pytest.raises(Exception, match="frozen"):
        good.plan = None  # type: ignore[misc]


def test_result_has_a_plan_exactly_when_ok() -> None:
    with pytest.raises(ValueError, match="exactly when"):
        PlanResult(plan=None, report=StageReport(stage="format"))
    with pytest.raises(ValueError, match="exactly when"):
        PlanResult(plan=HAMMER, report=parse("[]").report)


def test_programmer_errors_raise() -> None:
    with pytest.raises(ConfigurationError, match="Scene"):
        parse_plan(TEXT, scene="default")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="ParseLimits"):
        parse_plan(TEXT, limits={"max_bytes": 10})  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="got int"):
        parse_plan(42)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------ codes and corpus


def test_format_codes_include_every_code_the_models_raise() -> None:
    models = REPO / "prompt2craft" / "model" / "plan.py"
    raised = set(re.findall(r'"(format\.[a-z_]+)"', models.read_text("utf-8")))
    assert raised and raised <= set(FORMAT_CODES)
    assert all(code.startswith("format.") and meaning for code, meaning in FORMAT_CODES.items())


def test_corpus_is_complete() -> None:
    files = {path.name for path in CORPUS.iterdir()} - {"expected.json"}
    assert files == set(EXPECTED)
    assert len(EXPECTED) >= 30
    assert sum(1 for codes in EXPECTED.values() if not codes) >= 3


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_corpus(name: str) -> None:
    result = parse((CORPUS / name).read_bytes())
    expected = EXPECTED[name]
    if expected:
        assert set(expected) <= set(result.codes), str(result)
        for failure in result.failures:
            assert failure.message and failure.message == failure.message.strip()
    else:
        assert result.ok, str(result)
        assert result.plan is not None and result.plan.function_parts


def test_messages_name_the_offending_part() -> None:
    for name in EXPECTED:
        for failure in parse((CORPUS / name).read_bytes()).failures:
            part = re.match(r"part ('[^']*'|#\d+)", failure.location or "")
            if part:
                assert part.group(1) in failure.message, name
