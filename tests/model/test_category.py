"""The eight shipped categories (templates + heuristics) and user categories from files."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest

import prompt2craft as p2c
from prompt2craft.errors import CategoryError, DuplicateRegistrationError
from prompt2craft.model.category import load_category, register_category

PAPER_FUNCTIONS = {
    "hammer": "hit",
    "table": "support",
    "chair": "support",
    "bookshelf": "support",
    "truck": "rolling",
    "bus": "rolling",
    "skateboard": "rolling",
    "scooter": "rolling",
}

PAPER_MINIMAL_PARTS = {  # Appendix B, Fig. "List of minimal set of parts" (no truck there)
    "hammer": {"Head": 1, "Handle": 1},
    "bookshelf": {"Side_Panel": 2, "Shelf": 3},
    "chair": {"Seat": 1, "Leg": 4},
    "table": {"Tabletop": 1, "Leg": 4},
    "bus": {"Body": 1, "Wheel": 4, "Axle": 2},
    "scooter": {"Deck": 1, "Stem": 1, "Handlebar": 1, "Support": 4, "Wheel": 2, "Axle": 2},
    "skateboard": {"Deck": 1, "Support": 2, "Wheel": 4, "Axle": 2},
}


@pytest.mark.parametrize("name", sorted(PAPER_FUNCTIONS))
def test_function_labels_are_the_papers(name: str) -> None:
    assert p2c.get_category(name).function == PAPER_FUNCTIONS[name]


@pytest.mark.parametrize("name", sorted(PAPER_FUNCTIONS))
def test_template_is_valid_against_the_default_scene(name: str) -> None:
    category = p2c.get_category(name)
    result = p2c.parse_plan(category.template_json(), p2c.default_scene())
    assert result.ok, result.report
    assert result.plan == category.template
    assert not result.report.warnings


@pytest.mark.parametrize("name", sorted(PAPER_FUNCTIONS))
def test_template_contains_its_minimal_parts(name: str) -> None:
    category = p2c.get_category(name)
    counts = Counter(part.part_type for part in category.template)
    for part_type, count in category.heuristics.minimal_parts.items():
        assert counts[part_type] >= count, (part_type, counts)
    if name in PAPER_MINIMAL_PARTS:
        assert category.heuristics.minimal_parts == PAPER_MINIMAL_PARTS[name]


def test_truck_minimal_parts_are_our_documented_choice() -> None:
    truck = p2c.get_category("truck")
    assert truck.heuristics.minimal_parts == {
        "Chassis": 1,
        "Cabin": 1,
        "Cargo": 1,
        "Wheel": 4,
        "Axle": 2,
    }
    assert "does not list the truck's minimal parts" in truck.notes


def test_constraints_are_the_papers() -> None:
    assert p2c.get_category("bookshelf").heuristics.constraint == (
        "Each SHELF must be connected to two side panels."
    )
    assert (
        "The HEAD is typically placed towards the top"
        in p2c.get_category("hammer").heuristics.constraint
    )
    assert "must not collide with the DECK" in p2c.get_category("skateboard").heuristics.constraint


def test_rolling_templates_have_turning_function_parts() -> None:
    """Every rolling craft's function parts are wheels, held by a NON_FIXED insertion somewhere."""
    for name, function in PAPER_FUNCTIONS.items():
        template = p2c.get_category(name).template
        assert template.function_parts, name
        if function == "rolling":
            assert all(p.part_type == "Wheel" for p in template.function_parts)
            assert any(
                c.contact_type.value == "Inserted" and not c.fixed for _, c in template.edges()
            )


def _category_dict(name: str = "mug") -> dict:
    return {
        "name": name,
        "function": "support",
        "description": "A can with a handle.",
        "heuristics": {"minimal_parts": {"Body": 1}, "constraint": "Keep it upright."},
        "template": [
            {
                "Name": "Body_1",
                "Available_obj": "can_d60_l120",
                "Orientation": "TOP_BOTTOM",
                "exec_function": True,
            }
        ],
    }


def test_user_adds_a_category_with_one_file(tmp_path: Path) -> None:
    path = tmp_path / "mug.json"
    path.write_text(json.dumps(_category_dict()))
    try:
        category = register_category(path)
        assert p2c.get_category("mug") is category
        register_category(path)  # re-running the same cell: quietly replaced
        assert p2c.parse_plan(category.template_json()).ok
    finally:
        p2c.categories.unregister("mug")


def test_user_category_cannot_silently_replace_a_builtin(tmp_path: Path) -> None:
    path = tmp_path / "hammer.json"
    path.write_text(json.dumps(_category_dict("hammer")))
    with pytest.raises(DuplicateRegistrationError, match="override=True"):
        register_category(path)
    assert p2c.get_category("hammer").function == "hit"


def test_bad_category_file_names_file_and_fields(tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    data = _category_dict()
    del data["heuristics"]["constraint"]
    data["template"][0]["Orientation"] = "SIDEWAYS"
    path.write_text(json.dumps(data))
    with pytest.raises(CategoryError) as info:
        load_category(path)
    message = str(info.value)
    assert str(path) in message
    assert "heuristics.constraint" in message and "template.0.orientation" in message
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(CategoryError, match="not valid JSON"):
        load_category(tmp_path / "broken.json")


def test_adapt_template_rule() -> None:
    from prompt2craft.errors import ConfigurationError
    from prompt2craft.model.category import adapt_template, dimension_distance, nearest_object
    from prompt2craft.model.scene import CuboidObject, CylinderObject, Scene, default_scene

    block = default_scene()["block_100x30x30"]
    near = CuboidObject(name="near", size_mm=(30, 100, 30))  # same dimensions, permuted
    far = CuboidObject(name="far", size_mm=(50, 15, 15))
    assert dimension_distance(block, near) == 0.0
    assert dimension_distance(block, CylinderObject(name="c", diameter_mm=30, length_mm=100)) == (
        float("inf")
    )
    scene = Scene(
        name="s", objects=(far, near, CylinderObject(name="c", diameter_mm=5, length_mm=5))
    )
    assert nearest_object(block, scene) is near
    template = p2c.get_category("hammer").template
    adapted = adapt_template(template, scene)
    assert adapted.replacements == {"block_100x30x30": "near", "rod_d20_l200": "c"}
    assert adapted.plan.part("Head_1").orientation == (100.0, 30.0, 30.0)
    assert adapt_template(template, default_scene()).plan is template
    with pytest.raises(ConfigurationError, match="has no cylinder"):
        adapt_template(template, Scene(name="only_boxes", objects=(near,)))
