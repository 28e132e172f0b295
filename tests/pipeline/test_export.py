"""Exports of every shipped template: names, volumes, frames, colours, metadata and safe writes."""

from __future__ import annotations

import base64
import importlib.util
import json
import os
import struct
import subprocess
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest
import trimesh
from paths import REPO

from prompt2craft import files
from prompt2craft.errors import ConfigurationError
from prompt2craft.model.assembly import Assembly, PosedPart
from prompt2craft.model.category import categories, get_category
from prompt2craft.pipeline.export import (
    EXPORT_FORMATS,
    FUNCTION_COLOR,
    export_assembly,
    file_transform,
    load_exported,
    part_colors,
    part_type,
)
from prompt2craft.stages.position.manifold_kernel import ManifoldKernel
from prompt2craft.stages.position.placement import place

CATEGORIES = categories.names()
KERNEL = ManifoldKernel()


@cache
def assembly_of(category: str) -> Assembly:
    result = place(get_category(category).template)
    assert result.assembly is not None, result.report
    return result.assembly


@cache
def part_volumes(category: str) -> dict[str, float]:
    return {part.name: KERNEL.part_mesh(part).volume for part in assembly_of(category)}


def y_up(corner: tuple[float, float, float], scale: float) -> np.ndarray:
    """Craft (X front, Y left, Z up) to glTF (X left, Y up, Z front), written out by hand."""
    x, y, z = corner
    return np.array([y, z, x]) * scale


def gltf_header(path: Path) -> dict:
    data = path.read_bytes()
    if data[:4] == b"glTF":
        length = int.from_bytes(data[12:16], "little")
        return json.loads(data[20 : 20 + length])
    return json.loads(data)


def test_every_category_has_a_template() -> None:
    assert len(CATEGORIES) == 8


@pytest.mark.parametrize("fmt", ["glb", "gltf", "obj"])
@pytest.mark.parametrize("category", CATEGORIES)
def test_viewer_formats_load_back_as_named_parts(tmp_path: Path, category: str, fmt: str) -> None:
    assembly = assembly_of(category)
    path = export_assembly(assembly, tmp_path / f"craft.{fmt}")
    meshes = load_exported(path)
    assert list(meshes) == assembly.names
    volumes = part_volumes(category)
    for part in assembly:
        mesh = meshes[part.name]
        # default units are metres: volumes scale by 1e-9
        assert mesh.volume * 1e9 == pytest.approx(volumes[part.name], rel=1e-6)
        np.testing.assert_allclose(mesh.bounds[0], y_up(part.min_mm, 1e-3), atol=1e-7)
        np.testing.assert_allclose(mesh.bounds[1], y_up(part.max_mm, 1e-3), atol=1e-7)


@pytest.mark.parametrize("fmt", ["glb", "obj"])
def test_viewer_formats_in_millimetres(tmp_path: Path, fmt: str) -> None:
    assembly = assembly_of("bus")
    meshes = load_exported(export_assembly(assembly, tmp_path / f"bus.{fmt}", units="mm"))
    volumes = part_volumes("bus")
    for part in assembly:
        mesh = meshes[part.name]
        assert mesh.volume == pytest.approx(volumes[part.name], rel=1e-6)
        np.testing.assert_allclose(mesh.bounds[0], y_up(part.min_mm, 1.0), atol=1e-4)
        np.testing.assert_allclose(mesh.bounds[1], y_up(part.max_mm, 1.0), atol=1e-4)
    # the craft stands on glTF's ground (y = 0), its up axis is file Y
    lowest = min(mesh.bounds[0][1] for mesh in meshes.values())
    assert lowest == pytest.approx(0.0, abs=1e-6)


def test_file_transform_maps_axes_and_units() -> None:
    point = np.array([1.0, 2.0, 3.0, 1.0])  # 1 mm front, 2 mm left, 3 mm up
    np.testing.assert_allclose((file_transform("glb") @ point)[:3], [0.002, 0.003, 0.001])
    np.testing.assert_allclose((file_transform("obj", "mm") @ point)[:3], [2.0, 3.0, 1.0])
    np.testing.assert_allclose((file_transform("stl") @ point)[:3], [1.0, 2.0, 3.0])
    np.testing.assert_allclose((file_transform("stl", "m") @ point)[:3], [0.001, 0.002, 0.003])
    # a rotation, not a mirror: faces keep pointing outwards
    assert np.linalg.det(file_transform("gltf", "mm")[:3, :3]) == pytest.approx(1.0)


@pytest.mark.parametrize("category", CATEGORIES)
def test_stl_is_the_watertight_exterior(tmp_path: Path, category: str) -> None:
    assembly = assembly_of(category)
    meshes = load_exported(export_assembly(assembly, tmp_path / "craft.stl"))
    assert list(meshes) == ["exterior"]
    mesh = meshes["exterior"]
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(KERNEL.exterior_mesh(assembly).volume, rel=1e-6)
    np.testing.assert_allclose(mesh.bounds, [assembly.min_mm, assembly.max_mm], atol=1e-4)
    assert (tmp_path / "craft.stl").read_bytes()[:5] != b"solid"  # binary, not ASCII


def test_stl_in_metres(tmp_path: Path) -> None:
    assembly = assembly_of("table")
    mesh = load_exported(export_assembly(assembly, tmp_path / "t.stl", units="m"))["exterior"]
    low, high = np.array(assembly.min_mm) / 1000, np.array(assembly.max_mm) / 1000
    np.testing.assert_allclose(mesh.bounds, [low, high], atol=1e-7)


@pytest.mark.parametrize("category", CATEGORIES)
def test_json_round_trips(tmp_path: Path, category: str) -> None:
    assembly = assembly_of(category)
    path = export_assembly(assembly, tmp_path / "craft.json")
    assert Assembly.model_validate_json(path.read_text("utf-8")) == assembly


@pytest.mark.parametrize("category", CATEGORIES)
def test_colours_mark_function_and_part_types(category: str) -> None:
    assembly = assembly_of(category)
    colors = part_colors(assembly)
    function = [part for part in assembly if part.exec_function]
    others = [part for part in assembly if not part.exec_function]
    assert function, "every template has a function part"
    assert all(colors[part.name] == FUNCTION_COLOR for part in function)
    assert all(colors[part.name] != FUNCTION_COLOR for part in others)
    by_type: dict[str, set] = {}
    for part in others:
        by_type.setdefault(part_type(part.name), set()).add(colors[part.name])
    assert all(len(shades) == 1 for shades in by_type.values())
    # distinct types get distinct colours (no template has more types than the palette)
    assert len({shades.pop() for shades in by_type.values()}) == len(by_type)


def test_exported_colours_follow_the_palette(tmp_path: Path) -> None:
    assembly = assembly_of("bus")  # wheels are the function parts; body and axles are not
    colors = part_colors(assembly)
    assert colors["Wheel_1"] == colors["Wheel_4"] == FUNCTION_COLOR
    assert colors["Axle_1"] == colors["Axle_2"] != colors["Body_1"]
    obj = load_exported(export_assembly(assembly, tmp_path / "bus.obj"))
    for name, rgb in colors.items():
        assert tuple(obj[name].visual.material.diffuse[:3]) == rgb  # MTL holds sRGB
    glb = load_exported(export_assembly(assembly, tmp_path / "bus.glb"))
    factors = {name: tuple(mesh.visual.material.baseColorFactor) for name, mesh in glb.items()}
    assert factors["Wheel_1"] == factors["Wheel_3"] != factors["Axle_1"] == factors["Axle_2"]
    assert factors["Body_1"] != factors["Axle_1"]
    # glTF holds linear colour: sRGB (228, 87, 86) is about (0.78, 0.10, 0.09) linear
    np.testing.assert_allclose(np.array(factors["Wheel_1"]) / 255, [0.78, 0.10, 0.09, 1], atol=0.01)


def test_obj_writes_a_material_library(tmp_path: Path) -> None:
    path = export_assembly(assembly_of("bus"), tmp_path / "bus.obj")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bus.mtl", "bus.obj"]
    text = path.read_text("utf-8")
    assert text.startswith("mtllib bus.mtl\n")
    assert "o Wheel_1\nusemtl exec_function\n" in text
    library = (tmp_path / "bus.mtl").read_text("utf-8")
    assert library.count("newmtl ") == 3  # Body, Axle, exec_function


@pytest.mark.parametrize("fmt", ["glb", "gltf"])
def test_gltf_metadata(tmp_path: Path, fmt: str) -> None:
    assembly = assembly_of("hammer")
    header = gltf_header(export_assembly(assembly, tmp_path / f"h.{fmt}"))
    assert "prompt2craft" in header["asset"]["generator"]
    extras = header["scenes"][0]["extras"]
    assert extras["units"] == "m"
    assert extras["scene"] == assembly.scene and extras["source"] == assembly.source
    assert extras["parts"] == len(assembly)
    assert "+Y up" in extras["frame"]
    nodes = {node["name"]: node for node in header["nodes"]}
    assert sorted(nodes) == sorted(assembly.names)
    assert {mesh["name"] for mesh in header["meshes"]} == set(assembly.names)
    for part in assembly:
        node = nodes[part.name]
        assert "matrix" not in node and "scale" not in node  # vertices are already converted
        assert node["extras"]["exec_function"] == part.exec_function
        assert node["extras"]["object"] == part.object_name
        assert node["extras"]["center_mm"] == list(part.center_mm)
    if fmt == "gltf":  # one self-contained file
        assert header["buffers"][0]["uri"].startswith("data:")
        assert list(tmp_path.iterdir()) == [tmp_path / "h.gltf"]


def test_part_type() -> None:
    assert part_type("Wheel_1") == "Wheel"
    assert part_type("Side_Panel_12") == "Side_Panel"
    assert part_type("Leg 3") == "Leg"
    assert part_type("Body") == "Body"
    assert part_type("7") == "7"


def test_format_from_argument_overrides_suffix(tmp_path: Path) -> None:
    path = export_assembly(assembly_of("hammer"), tmp_path / "craft.bin", format=".GLB")
    assert path.read_bytes()[:4] == b"glTF"


@pytest.mark.parametrize(
    ("name", "fmt"), [("craft.ply", None), ("craft", None), ("craft.glb", "fbx")]
)
def test_bad_format_lists_the_allowed_ones(tmp_path: Path, name: str, fmt: str | None) -> None:
    with pytest.raises(ConfigurationError) as caught:
        export_assembly(assembly_of("hammer"), tmp_path / name, format=fmt)
    assert all(allowed in str(caught.value) for allowed in EXPORT_FORMATS)
    assert list(tmp_path.iterdir()) == []


def test_bad_units(tmp_path: Path) -> None:
    with pytest.raises(ConfigurationError, match="'mm' or 'm'"):
        export_assembly(assembly_of("hammer"), tmp_path / "h.glb", units="cm")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="always in mm"):
        export_assembly(assembly_of("hammer"), tmp_path / "h.json", units="m")


def test_load_exported_refuses_json_and_missing_files(tmp_path: Path) -> None:
    path = export_assembly(assembly_of("hammer"), tmp_path / "h.json")
    with pytest.raises(ConfigurationError, match="model_validate_json"):
        load_exported(path)
    with pytest.raises(ConfigurationError, match="no file"):
        load_exported(tmp_path / "missing.glb")


def test_missing_folder(tmp_path: Path) -> None:
    with pytest.raises(ConfigurationError, match=r"does not exist.*mkdir -p"):
        export_assembly(assembly_of("hammer"), tmp_path / "nowhere" / "h.glb")
    assert list(tmp_path.iterdir()) == []


def test_folder_that_is_a_file_or_target_that_is_a_folder(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(ConfigurationError, match="is a file"):
        export_assembly(assembly_of("hammer"), tmp_path / "file" / "h.stl")
    (tmp_path / "out.glb").mkdir()
    with pytest.raises(ConfigurationError, match="is a folder"):
        export_assembly(assembly_of("hammer"), tmp_path / "out.glb")


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root ignores permissions")
def test_read_only_folder(tmp_path: Path) -> None:
    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(ConfigurationError, match="cannot write"):
            export_assembly(assembly_of("hammer"), folder / "h.glb")
        assert list(folder.iterdir()) == []
    finally:
        folder.chmod(0o700)


def test_permission_denied_says_how_to_fix(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def deny(*args: object) -> int:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(files.os, "open", deny)
    with pytest.raises(ConfigurationError, match="Permission denied; choose a folder you can"):
        export_assembly(assembly_of("hammer"), tmp_path / "h.glb")
    assert list(tmp_path.iterdir()) == []


class FailingKernel:
    """Cuts the first part, then fails: an export that breaks half-way."""

    def __init__(self) -> None:
        self.calls = 0

    def part_mesh(self, part: PosedPart) -> trimesh.Trimesh:
        self.calls += 1
        if self.calls > 1:
            raise RuntimeError("kernel failed")
        return KERNEL.part_mesh(part)

    def exterior_mesh(self, assembly: Assembly) -> trimesh.Trimesh:
        raise RuntimeError("kernel failed")


@pytest.mark.parametrize("fmt", ["glb", "obj", "stl"])
def test_failed_export_leaves_nothing_and_keeps_the_old_file(tmp_path: Path, fmt: str) -> None:
    target = tmp_path / f"craft.{fmt}"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError, match="kernel failed"):
        export_assembly(assembly_of("bus"), target, kernel=FailingKernel())
    assert sorted(tmp_path.iterdir()) == [target]
    assert target.read_bytes() == b"old"


def test_failed_rename_removes_temporary_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def refuse(source: object, destination: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(files.os, "replace", refuse)
    with pytest.raises(ConfigurationError, match="No space left on device"):
        export_assembly(assembly_of("bus"), tmp_path / "bus.obj")
    assert list(tmp_path.iterdir()) == []


def test_written_file_has_ordinary_permissions(tmp_path: Path) -> None:
    path = export_assembly(assembly_of("hammer"), tmp_path / "h.stl")
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_module_import_is_light() -> None:
    code = (
        "import sys, prompt2craft.pipeline.export\n"
        "print(sorted(m for m in ('trimesh', 'manifold3d', 'numpy') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# --- the glTF writer (numpy + json + struct, no trimesh) ---------------------------------------

GLB_HEADER, CHUNK_HEADER = struct.Struct("<4sII"), struct.Struct("<II")
COMPONENTS = {"SCALAR": 1, "VEC3": 3}
COMPONENT_BYTES = {5125: 4, 5126: 4}


@cache
def bench_export():
    """``benchmarks/export.py``: its ``trimesh_glb_bytes`` writes the GLB the old way."""
    spec = importlib.util.spec_from_file_location("bench_export", REPO / "benchmarks/export.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def glb_parts(data: bytes, *, pad: int = 3) -> tuple[dict, bytes]:
    """Check a GLB's container (header, chunk types, lengths, at most ``pad`` spaces after the
    JSON); its JSON and BIN."""
    magic, version, total = GLB_HEADER.unpack_from(data, 0)
    assert magic == b"glTF" and version == 2 and total == len(data)
    json_length, json_type = CHUNK_HEADER.unpack_from(data, 12)
    assert json_type == 0x4E4F534A and json_length % 4 == 0
    text = data[20 : 20 + json_length]
    body = text.rstrip(b" ")
    assert body.endswith(b"}") and len(text) - len(body) <= pad  # spaces only
    tree = json.loads(text)
    start = 20 + json_length
    bin_length, bin_type = CHUNK_HEADER.unpack_from(data, start)
    assert bin_type == 0x004E4942 and bin_length % 4 == 0
    assert start + 8 + bin_length == total  # nothing after the BIN chunk
    blob = data[start + 8 :]
    assert tree["buffers"][0]["byteLength"] <= bin_length < tree["buffers"][0]["byteLength"] + 4
    assert blob[tree["buffers"][0]["byteLength"] :] == b"\0" * (-bin_length % 4)
    return tree, blob


def check_gltf_tree(tree: dict, blob: bytes, part_count: int) -> None:
    """The glTF 2.0 rules the writer relies on, with every accessor checked against its data."""
    assert tree["asset"]["version"] == "2.0"
    assert len(tree["buffers"]) == 1 and tree["buffers"][0]["byteLength"] == len(blob)
    views, accessors = tree["bufferViews"], tree["accessors"]
    for view in views:
        assert view["buffer"] == 0 and view["byteOffset"] % 4 == 0
        assert view["byteOffset"] + view["byteLength"] <= len(blob)
        assert view["target"] in (34962, 34963)
    for accessor in accessors:
        view = views[accessor["bufferView"]]
        size = COMPONENTS[accessor["type"]] * COMPONENT_BYTES[accessor["componentType"]]
        assert accessor.get("byteOffset", 0) == 0
        assert accessor["count"] * size == view["byteLength"]
    assert len(tree["nodes"]) == part_count == len(tree["meshes"])
    assert tree["scenes"][tree["scene"]]["nodes"] == list(range(part_count))
    for node in tree["nodes"]:
        (primitive,) = tree["meshes"][node["mesh"]]["primitives"]
        assert primitive["mode"] == 4 and 0 <= primitive["material"] < len(tree["materials"])
        assert set(primitive["attributes"]) == {"POSITION"}  # no normals, as before
        index, position = (
            accessors[primitive["indices"]],
            accessors[primitive["attributes"]["POSITION"]],
        )
        assert (index["componentType"], index["type"]) == (5125, "SCALAR")
        assert (position["componentType"], position["type"]) == (5126, "VEC3")
        assert views[index["bufferView"]]["target"] == 34963
        assert views[position["bufferView"]]["target"] == 34962
        start = views[position["bufferView"]]["byteOffset"]
        points = np.frombuffer(blob, "<f4", position["count"] * 3, start).reshape(-1, 3)
        assert position["min"] == points.min(axis=0).tolist()
        assert position["max"] == points.max(axis=0).tolist()
        start = views[index["bufferView"]]["byteOffset"]
        faces = np.frombuffer(blob, "<u4", index["count"], start)
        assert index["count"] % 3 == 0 and int(faces.max()) < position["count"]
        assert [int(faces.min())] == index["min"] and [int(faces.max())] == index["max"]


@pytest.mark.parametrize("category", CATEGORIES)
def test_glb_is_valid_gltf(tmp_path: Path, category: str) -> None:
    assembly = assembly_of(category)
    tree, blob = glb_parts(export_assembly(assembly, tmp_path / "craft.glb").read_bytes())
    check_gltf_tree(tree, blob, len(assembly))
    # the .gltf is the same tree, its buffer embedded as a base64 data URI
    text = json.loads(export_assembly(assembly, tmp_path / "craft.gltf").read_bytes())
    prefix = "data:application/octet-stream;base64,"
    uri = text["buffers"][0].pop("uri")
    assert uri.startswith(prefix) and base64.b64decode(uri[len(prefix) :]) == blob
    assert text == tree


@pytest.mark.parametrize("units", ["m", "mm"])
@pytest.mark.parametrize("category", CATEGORIES)
def test_glb_matches_the_trimesh_exporter(tmp_path: Path, category: str, units: str) -> None:
    """The same nodes, triangles, vertices, colours and metadata as trimesh wrote them."""
    assembly = assembly_of(category)
    ours = export_assembly(assembly, tmp_path / "ours.glb", units=units)  # type: ignore[arg-type]
    theirs = tmp_path / "theirs.glb"
    theirs.write_bytes(bench_export().trimesh_glb_bytes(assembly, units=units))
    new, old = load_exported(ours), load_exported(theirs)
    assert list(new) == list(old) == assembly.names
    for name, mesh in new.items():
        np.testing.assert_array_equal(mesh.faces, old[name].faces)
        np.testing.assert_array_equal(mesh.vertices, old[name].vertices)
        np.testing.assert_allclose(mesh.bounds, old[name].bounds, atol=1e-6)
        material, before = mesh.visual.material, old[name].visual.material
        assert material.name == before.name
        np.testing.assert_array_equal(material.baseColorFactor, before.baseColorFactor)
        assert (material.metallicFactor, material.roughnessFactor) == (0.0, 0.7)
    (new_tree, new_blob), (old_tree, old_blob) = (
        glb_parts(ours.read_bytes()),
        glb_parts(theirs.read_bytes(), pad=4),  # trimesh pads aligned JSON with 4 spaces
    )
    assert new_blob == old_blob  # byte for byte the same buffer
    assert new_tree["scenes"] == old_tree["scenes"] and new_tree["nodes"] == old_tree["nodes"]
    assert new_tree["materials"] == old_tree["materials"]
    # the same accessors and meshes, less defaults trimesh spelled out (byteOffset 0, no extras)
    assert new_tree["accessors"] == [
        {key: value for key, value in accessor.items() if key != "byteOffset"}
        for accessor in old_tree["accessors"]
    ]
    assert new_tree["meshes"] == [
        {key: value for key, value in mesh.items() if key != "extras"}
        for mesh in old_tree["meshes"]
    ]
    assert trimesh.load(ours).metadata == trimesh.load(theirs).metadata


def test_glb_export_does_not_import_trimesh(tmp_path: Path) -> None:
    source = tmp_path / "bus.json"
    source.write_text(assembly_of("bus").to_json(), "utf-8")
    code = (
        "import sys\nfrom pathlib import Path\n"
        "from prompt2craft.model.assembly import Assembly\n"
        "from prompt2craft.pipeline.export import export_assembly\n"
        f"assembly = Assembly.model_validate_json(Path({str(source)!r}).read_text())\n"
        f"for name in ('x.glb', 'x.gltf', 'x.obj'):\n"
        f"    export_assembly(assembly, Path({str(tmp_path)!r}) / name)\n"
        "print('trimesh' in sys.modules, 'manifold3d' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True"]
    assert (tmp_path / "x.glb").read_bytes()[:4] == b"glTF"


class MeshOnlyKernel:
    """A kernel without ``part_arrays``: the writer falls back to ``part_mesh``."""

    def part_mesh(self, part: PosedPart) -> trimesh.Trimesh:
        return KERNEL.part_mesh(part)

    def exterior_mesh(self, assembly: Assembly) -> trimesh.Trimesh:
        return KERNEL.exterior_mesh(assembly)


def test_kernel_without_part_arrays(tmp_path: Path) -> None:
    assembly = assembly_of("bus")
    fallback = export_assembly(assembly, tmp_path / "a.glb", kernel=MeshOnlyKernel())
    assert fallback.read_bytes() == export_assembly(assembly, tmp_path / "b.glb").read_bytes()
