"""The mesh-fitting baseline on synthetic part meshes whose primitives are known."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import trimesh

import prompt2craft as p2c
from prompt2craft.evaluation.baseline import baseline, load_parts


def table_parts() -> list[trimesh.Trimesh]:
    """The table template's geometry: a 150 x 250 x 15 top on four 20 x 20 x 150 legs (mm)."""
    parts = [trimesh.creation.box((150, 250, 15)).apply_translation((0, 0, 157.5))]
    for x in (65, -65):
        for y in (115, -115):
            parts.append(trimesh.creation.box((20, 20, 150)).apply_translation((x, y, 75)))
    return parts


def wheel(x: float, y: float) -> trimesh.Trimesh:
    c = trimesh.creation.cylinder(radius=40, height=20, sections=48)
    c.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, (1, 0, 0)))
    return c.apply_translation((x, y, 40))


def test_table_gives_four_legs_and_a_top_that_supports() -> None:
    result = baseline(table_parts(), category="table")
    objects = sorted(result.objects.values())
    assert objects == ["beam_150x20x20"] * 4 + ["panel_250x150x15"]
    assert all(p.shape == "cuboid" for p in result.primitives)
    assert result.scale_mm_per_unit == pytest.approx(1.0)
    assert p2c.parse_plan(result.plan_json).ok
    assert result.verdict is not None and result.verdict.ok, result.verdict.codes
    assert result.verdict.stages == ["format", "position", "physics"]
    top = [part for part in result.plan if part["Available_obj"] == "panel_250x150x15"]
    assert top[0]["exec_function"] and sum(part["exec_function"] for part in result.plan) == 1
    faces = {c["to_face"] for part in result.plan for c in part["Connections"]}
    assert faces == {"TOP"}


def test_scale_is_found_for_a_table_in_metres() -> None:
    parts = [part.apply_scale(0.001) for part in table_parts()]
    result = baseline(parts, category="table")
    assert result.scale_mm_per_unit == pytest.approx(1000.0)
    assert result.verdict is not None and result.verdict.ok


def test_tiny_floating_fragment_is_filtered() -> None:
    parts = table_parts()
    fragment = trimesh.creation.box((2, 2, 2)).apply_translation((0, 0, 300))
    parts[0] = trimesh.util.concatenate([parts[0], fragment])
    result = baseline(parts, category="table", judge=False)
    assert len(result.primitives) == 5
    assert len(result.dropped) == 1 and result.dropped[0]["volume"] == pytest.approx(8.0)


def test_two_disconnected_boxes_in_one_node_become_two_parts() -> None:
    a = trimesh.creation.box((100, 30, 30))
    b = trimesh.creation.box((100, 30, 30)).apply_translation((0, 0, 100))
    result = baseline([trimesh.util.concatenate([a, b])], category="table", judge=False)
    assert len(result.primitives) == 2
    assert {p.source for p in result.primitives} == {"part1", "part1.2"}
    assert all(p.shape == "cuboid" for p in result.primitives)


def test_cart_gets_cylinder_wheels_that_are_the_rolling_parts() -> None:
    body = trimesh.creation.box((250, 100, 100)).apply_translation((0, 0, 90))
    parts = [body] + [wheel(x, y) for x in (80, -80) for y in (60, -60)]
    result = baseline(parts, category="truck")
    wheels = [p for p in result.primitives if p.shape == "cylinder"]
    assert len(wheels) == 4 and all(p.axis == 1 for p in wheels)
    rolling = {part["Name"] for part in result.plan if part["exec_function"]}
    assert rolling == {p.name for p in wheels}
    assert set(result.objects[p.name] for p in wheels) == {"disc_d80_l20"}
    assert result.verdict is not None and result.verdict.failed_stage in (None, "physics")


def test_glb_scene_with_a_node_per_part_and_the_outputs(tmp_path: Path) -> None:
    scene = trimesh.Scene()
    for index, part in enumerate(table_parts()):
        part = part.copy()
        part.vertices = part.vertices[:, [1, 2, 0]]  # craft (x, y, z) -> glTF (y, z, x)
        scene.add_geometry(part, node_name="top" if index == 0 else f"leg{index}")
    path = tmp_path / "table.glb"
    scene.export(path)
    assert sorted(name for name, _ in load_parts(path)) == ["leg1", "leg2", "leg3", "leg4", "top"]
    result = baseline(path, category="table")
    assert result.verdict is not None and result.verdict.ok
    written = result.save(tmp_path / "out")
    assert set(written) == {"craft.json", "baseline.json", "craft.glb"}
    summary = json.loads((tmp_path / "out" / "baseline.json").read_text())
    assert summary["verdict"]["ok"] and len(summary["primitives"]) == 5
    assert p2c.judge((tmp_path / "out" / "craft.json").read_text(), category="table").ok


def test_folder_of_part_meshes_and_the_file_generator(tmp_path: Path) -> None:
    folder = tmp_path / "photo_parts"
    folder.mkdir()
    for index, part in enumerate(table_parts()):
        part.export(folder / f"part{index}.stl")
    assert len(load_parts(folder)) == 5
    (tmp_path / "photo.png").write_bytes(b"")
    generator = p2c.part_generators.build("file")
    assert generator(tmp_path / "photo.png") == folder
    assert baseline(folder, category="table").verdict.ok  # type: ignore[union-attr]


def test_cli_baseline_writes_the_three_files(tmp_path: Path) -> None:
    from prompt2craft.cli import main

    folder = tmp_path / "parts"
    folder.mkdir()
    for index, part in enumerate(table_parts()):
        part.export(folder / f"part{index}.stl")
    out = tmp_path / "out"
    assert main(["baseline", str(folder), "--category", "table", "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == {"craft.json", "craft.glb", "baseline.json"}
