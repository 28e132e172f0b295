"""Scene objects, the default 41-object scene and scene files with located errors."""

from __future__ import annotations

from pathlib import Path

import pytest

import prompt2craft as p2c
from prompt2craft.errors import SceneError
from prompt2craft.model.plan import CylinderAxis
from prompt2craft.model.scene import CuboidObject, CylinderObject, load_scene, parse_scene


def test_default_scene_has_41_objects_within_10_to_250_mm() -> None:
    scene = p2c.default_scene()
    assert len(scene) == 41
    shapes = {obj.shape for obj in scene}
    assert shapes == {"cuboid", "cylinder"}
    for obj in scene:
        assert all(10 <= d <= 250 for d in obj.dimensions), obj


def test_default_scene_has_varied_proportions() -> None:
    """Flat, bulky and long cuboids; long and short cylinders (enough to build all categories)."""
    scene = p2c.default_scene()
    ratios = [max(o.dimensions) / min(o.dimensions) for o in scene if isinstance(o, CuboidObject)]
    assert min(ratios) == 1 and max(ratios) >= 20
    cylinders = [o for o in scene if isinstance(o, CylinderObject)]
    assert any(o.length_mm / o.diameter_mm >= 10 for o in cylinders)  # rods
    assert any(o.length_mm / o.diameter_mm <= 0.25 for o in cylinders)  # discs


def test_lookup_is_case_and_separator_insensitive() -> None:
    scene = p2c.default_scene()
    assert scene.get("ROD-D10-L40") is scene["rod_d10_l40"]
    assert "Disc d50 l20" in scene
    assert scene.get("nothing") is None
    with pytest.raises(KeyError, match="no object 'nothing'"):
        scene["nothing"]


def test_extents_for_orientations() -> None:
    block = CuboidObject(name="b", size_mm=(100, 30, 20))
    assert block.extents([30, 20, 100]) == (30, 20, 100)
    assert block.extents([30, 30, 100]) is None
    assert block.extents(CylinderAxis.TOP_BOTTOM) is None
    rod = CylinderObject(name="r", diameter_mm=10, length_mm=120)
    assert rod.extents(CylinderAxis.LEFT_RIGHT) == (10, 120, 10)
    assert rod.extents([10, 10, 120]) is None


def test_describe_lists_every_object() -> None:
    scene = p2c.default_scene()
    lines = scene.describe().splitlines()
    assert len(lines) == 41
    assert "- block_100x30x30: cuboid, 100 x 30 x 30 mm" in lines
    assert "- rod_d20_l200: cylinder, diameter 20 mm, length 200 mm" in lines


def test_records_round_trip_through_a_json_scene_file(tmp_path: Path) -> None:
    scene = p2c.default_scene()
    import json

    path = tmp_path / "scene.json"
    path.write_text(json.dumps({"name": "copy", "objects": scene.to_records()}))
    loaded = load_scene(path)
    assert loaded.objects == scene.objects and loaded.name == "copy"


def test_user_toml_scene(tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text(
        'name = "mine"\n\n[[objects]]\nname = "lego_brick"\nshape = "cuboid"\n'
        "size_mm = [32, 16, 10]\n"
        '\n[[objects]]\nname = "dowel"\nshape = "cylinder"\ndiameter_mm = 8\nlength_mm = 150\n'
    )
    scene = load_scene(path)
    assert scene.names == ["lego_brick", "dowel"]


def test_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text(
        'name = "x"\nobjects = [\n  { name = "a", shape = "cuboid", size_mm = [1, 2, 3] \n]\n'
    )
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert str(path) in str(info.value) and "not valid TOML" in str(info.value)
    assert "line" in str(info.value)


def test_invalid_object_names_file_line_object_and_rule(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(
        'name = "bad"\nobjects = [\n'
        '  { name = "ok", shape = "cuboid", size_mm = [10, 20, 30] },\n'
        '  { name = "flat", shape = "cylinder", diameter_mm = -5, length_mm = 10 },\n'
        "]\n"
    )
    with pytest.raises(SceneError) as info:
        load_scene(path)
    message = str(info.value)
    assert message.startswith(f"{path}: invalid scene:")
    assert "line 4: objects[1] ('flat') diameter_mm" in message
    assert "> 0" in message


def test_table_style_error_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(
        '[[objects]]\nname = "a"\nshape = "cuboid"\nsize_mm = [10, 20, 30]\n\n'
        '[[objects]]\nname = "b"\nshape = "sphere"\nsize_mm = [1, 1, 1]\n'
    )
    with pytest.raises(SceneError, match=r"line 6: objects\[1\] \('b'\)"):
        load_scene(path)


def test_duplicate_names_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match="unique"):
        parse_scene(
            'objects = [{ name = "a", shape = "cuboid", size_mm = [1, 2, 3] },'
            ' { name = "A", shape = "cuboid", size_mm = [1, 2, 3] }]'
        )
    with pytest.raises(SceneError, match="cannot read scene file"):
        load_scene(tmp_path / "missing.toml")
    with pytest.raises(SceneError, match="at least 1"):
        parse_scene("objects = []")
