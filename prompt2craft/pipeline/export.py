"""Exports of a posed assembly: GLB/glTF and OBJ (named, coloured parts), STL (exterior), JSON.

Viewer formats (GLB, glTF, OBJ) use glTF's frame: +Y up, +Z front, +X left, metres by default, so
the craft stands upright, faces the viewer and has the right size in Blender and three.js. STL
keeps the craft frame (X front, Y left, Z up) in millimetres, as slicers expect. JSON is the
``Assembly`` itself (mm). See ``docs/exports.md``.

GLB, glTF and OBJ are written here with numpy, json and struct from the kernel's plain arrays
(``part_arrays``), without importing trimesh (0.5-1 s on 2 cores, mostly SciPy: the largest
share of a ``prompt2craft generate`` run, which writes ``craft.glb``); only STL and
``load_exported`` use trimesh.
"""

from __future__ import annotations

import base64
import json
import re
import struct
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from prompt2craft.errors import ConfigurationError
from prompt2craft.files import write_atomic

if TYPE_CHECKING:
    import numpy as np
    import trimesh

    from prompt2craft.model.assembly import Assembly, PosedPart
    from prompt2craft.stages.position.kernel import GeometryKernel

Units = Literal["mm", "m"]
RGB = tuple[int, int, int]

EXPORT_FORMATS: tuple[str, ...] = ("glb", "gltf", "stl", "obj", "json")
"""Formats ``export_assembly`` writes (the file suffix, lower case)."""

SUFFIX_FORMATS: dict[str, str] = {
    "glb": "glb",
    "gltf": "gltf",
    "stl": "stl",
    "obj": "obj",
    "json": "json",
    "xml": "mjcf",
    "mjcf": "mjcf",
}
"""File suffixes (lower case, no dot) that name a format; a file named so must be written in
that format (``export_format``). ``mjcf`` is the MuJoCo model, written by the command line."""

DEFAULT_UNITS: dict[str, Units] = {"glb": "m", "gltf": "m", "obj": "m", "stl": "mm", "json": "mm"}
"""Units used when ``units`` is not given, per format."""

FUNCTION_COLOR: RGB = (228, 87, 86)
"""sRGB colour of every part that performs the target function (``exec_function``): red."""

PALETTE: tuple[RGB, ...] = (
    (76, 120, 168),  # blue
    (84, 162, 75),  # green
    (238, 202, 59),  # yellow
    (178, 121, 162),  # purple
    (114, 183, 178),  # teal
    (157, 117, 93),  # brown
    (255, 157, 166),  # pink
    (186, 176, 172),  # grey
)
"""sRGB colours of the other parts: one per part type, in order of first appearance (cycling)."""

_Y_UP_FORMATS = ("glb", "gltf", "obj")
_SCALE = {"mm": 1.0, "m": 0.001}
# Craft axis (0 = X front, 1 = Y left, 2 = Z up) that each file axis reads, in Y-up files.
_Y_UP_AXES = (1, 2, 0)
_FRAME_NOTE = {
    "y_up": "+Y up, +Z front, +X left (glTF); craft frame is X front, Y left, Z up",
    "z_up": "X front, Y left, Z up (the craft frame)",
}


def part_type(name: str) -> str:
    """A part's type: its name without the trailing number (``Wheel_1`` -> ``Wheel``)."""
    return re.sub(r"[_\s-]*\d+$", "", name) or name


def part_colors(assembly: Assembly) -> dict[str, RGB]:
    """The sRGB colour (0-255) of every part, by part name.

    Function parts get ``FUNCTION_COLOR``; every other part gets its type's colour from
    ``PALETTE``, types numbered in order of first appearance among non-function parts, so all
    wheels share a colour and the same assembly always gets the same colours.
    """
    by_type: dict[str, RGB] = {}
    colors: dict[str, RGB] = {}
    for part in assembly:
        if part.exec_function:
            colors[part.name] = FUNCTION_COLOR
            continue
        kind = part_type(part.name)
        if kind not in by_type:
            by_type[kind] = PALETTE[len(by_type) % len(PALETTE)]
        colors[part.name] = by_type[kind]
    return colors


def file_transform(format: str, units: Units | None = None) -> np.ndarray:
    """The 4x4 matrix from craft coordinates (mm) to a format's file coordinates.

    Args:
        format: One of ``EXPORT_FORMATS``.
        units: ``mm`` or ``m``; None for the format's default (``DEFAULT_UNITS``).

    Returns:
        A rotation (Y-up formats) times a scale (1 for mm, 0.001 for m); apply its inverse to a
        loaded mesh to get craft coordinates in mm back.
    """
    import numpy as np

    fmt = _check_format(format)
    scale = _SCALE[_check_units(fmt, units)]
    matrix = np.eye(4)
    if fmt in _Y_UP_FORMATS:
        matrix[:3, :3] = 0.0
        for row, axis in enumerate(_Y_UP_AXES):
            matrix[row, axis] = 1.0
    matrix[:3, :3] *= scale
    return matrix


def export_assembly(
    assembly: Assembly,
    path: str | PathLike[str],
    *,
    format: str | None = None,
    kernel: str | GeometryKernel = "manifold",
    units: Units | None = None,
) -> Path:
    """Write an assembly to a file; nothing is left behind if it fails.

    The file is first written next to the target under a hidden temporary name, then renamed
    over it, so a failed export never leaves a half-written file (an existing file stays as it
    was).

    Args:
        assembly: The posed craft (mm).
        path: The file to write. An OBJ also writes its materials to the same name with the
            suffix ``.mtl``.
        format: One of ``EXPORT_FORMATS``; None takes it from the file suffix.
        kernel: Geometry kernel (registered name or object) that cuts the holes and unions the
            exterior.
        units: ``mm`` or ``m``; None for the format's default: metres for GLB, glTF and OBJ,
            millimetres for STL. JSON is always millimetres.

    Returns:
        The path written.

    Raises:
        ConfigurationError: Unknown or missing format, a suffix that names another format
            (``a.stl`` with ``format="glb"``), bad units, an assembly without parts, or a path
            that cannot be written (a folder, a symlink, a special file, a missing folder: see
            ``files.write_atomic``; an existing regular file is replaced).
    """
    target = Path(path)
    fmt = export_format(target, format)
    chosen = _check_units(fmt, units)
    if len(assembly) == 0:
        raise ConfigurationError("the assembly has no parts; there is nothing to export")
    if fmt == "json":
        files = {target: assembly.to_json().encode("utf-8")}
    elif fmt == "stl":
        files = {target: _stl_bytes(assembly, kernel, chosen)}
    elif fmt == "obj":
        files = _obj_files(assembly, kernel, chosen, target)
    else:
        files = {target: _gltf_bytes(assembly, kernel, chosen, binary=fmt == "glb")}
    write_atomic(files)
    return target


def load_exported(
    path: str | PathLike[str], *, format: str | None = None
) -> dict[str, trimesh.Trimesh]:
    """Read meshes back from an exported file, in file coordinates and units.

    Args:
        path: A GLB, glTF, OBJ or STL file.
        format: The format; None takes it from the file suffix.

    Returns:
        Part name to mesh in file order (GLB, glTF, OBJ: node transforms applied, the material in
        ``mesh.visual.material``), or ``{"exterior": mesh}`` for an STL (vertices merged). Use
        ``file_transform`` to get back to the craft frame in mm.

    Raises:
        ConfigurationError: Unknown format, a JSON file (read it with
            ``Assembly.model_validate_json``) or a missing file.
    """
    import trimesh

    source = Path(path)
    fmt = _check_format(format if format is not None else source.suffix, path=source)
    if fmt == "json":
        raise ConfigurationError(
            f"{source} is a JSON assembly, not meshes; read it with "
            "Assembly.model_validate_json(Path(path).read_text())"
        )
    if not source.is_file():
        raise ConfigurationError(f"no file at {source}; export it first with export_assembly")
    if fmt == "stl":
        return {"exterior": trimesh.load(source, file_type="stl", force="mesh")}  # type: ignore[dict-item]
    options: dict[str, Any] = {"process": False}
    if fmt == "obj":
        options.update(split_objects=True, group_material=False, maintain_order=True)
    scene: Any = trimesh.load(source, file_type=fmt, force="scene", **options)
    meshes: dict[str, trimesh.Trimesh] = {}
    for node in scene.graph.nodes_geometry:
        transform, geometry = scene.graph[node]
        mesh = scene.geometry[geometry].copy()
        mesh.apply_transform(transform)
        meshes[str(node)] = mesh
    if fmt == "obj":
        text = source.read_text("utf-8")
        order = [name.strip() for name in re.findall(r"^o (.+)$", text, flags=re.MULTILINE)]
    else:
        order = list(scene.geometry)
    rank = {name: index for index, name in enumerate(order)}
    return dict(sorted(meshes.items(), key=lambda item: rank.get(item[0], len(rank))))


def export_format(
    path: str | PathLike[str], format: str | None = None, *, mjcf: bool = False
) -> str:
    """The format a file is written in: ``format``, else the one its suffix names.

    Args:
        path: The file to write.
        format: The format asked for, or None to take it from the suffix.
        mjcf: Also accept ``mjcf`` (suffix ``.xml``), the MuJoCo model the command line writes.

    Returns:
        One of ``EXPORT_FORMATS`` (or ``"mjcf"``).

    Raises:
        ConfigurationError: an unknown or missing format, or a suffix that names a different
            format than ``format`` (``a.stl`` with ``format="glb"`` would put GLB bytes in a
            file every tool reads as STL). A suffix that names no format is allowed with
            ``format``.
    """
    target = Path(path)
    suffix = target.suffix.lower().lstrip(".")
    allowed = (*EXPORT_FORMATS, "mjcf") if mjcf else EXPORT_FORMATS
    if format is None:
        named = SUFFIX_FORMATS.get(suffix, suffix)
        if named in allowed:
            return named
        return _check_format(target.suffix, path=target)  # raises: names the allowed formats
    fmt = str(format).lower().lstrip(".")
    fmt = SUFFIX_FORMATS.get(fmt, fmt) if mjcf else fmt
    if fmt not in allowed:
        _check_format(str(format), path=target)  # raises
        raise ConfigurationError(f"unknown export format {format!r}")  # pragma: no cover
    says = SUFFIX_FORMATS.get(suffix)
    if says is not None and says != fmt:
        proper = target.with_suffix("." + ("xml" if fmt == "mjcf" else fmt))
        raise ConfigurationError(
            f"cannot write {target} as {fmt.upper()}: its suffix {target.suffix!r} says "
            f"{says.upper()}; name it {proper}, or leave out the format to write {says.upper()}"
        )
    return fmt


def _check_format(value: str, *, path: Path | None = None) -> str:
    fmt = value.lower().lstrip(".")
    if fmt in EXPORT_FORMATS:
        return fmt
    allowed = ", ".join(EXPORT_FORMATS)
    if not fmt:
        where = f" and {path} has no suffix" if path is not None else ""
        raise ConfigurationError(
            f"no export format given{where}; pass format= or use a suffix, one of: {allowed}"
        )
    raise ConfigurationError(f"unknown export format {value!r}; allowed formats: {allowed}")


def _check_units(fmt: str, units: str | None) -> Units:
    if units is None:
        return DEFAULT_UNITS[fmt]
    if units not in _SCALE:
        raise ConfigurationError(
            f"units must be 'mm' or 'm' (or None for the default), got {units!r}"
        )
    if fmt == "json" and units != "mm":
        raise ConfigurationError("a JSON export is the Assembly itself, always in mm; drop units=")
    return units  # type: ignore[return-value]


def _part_arrays(
    assembly: Assembly, kernel: str | GeometryKernel, units: Units, fmt: str
) -> list[tuple[PosedPart, np.ndarray, np.ndarray]]:
    """Every part's ``(vertices (n, 3) float64, faces (m, 3))``, holes cut, in file coordinates.

    Plain arrays from the kernel's ``part_arrays`` when it has one (no trimesh import), else from
    its ``part_mesh``; the vertices are transformed as ``trimesh.Trimesh.apply_transform`` did.
    """
    import numpy as np

    from prompt2craft.stages.position.kernel import get_kernel
    from prompt2craft.stages.position.shapes import part_arrays

    solver = get_kernel(kernel)
    transform = file_transform(fmt, units)
    linear, offset = transform[:3, :3].T, transform[:3, 3]
    parts = []
    for part in assembly:
        vertices, faces = part_arrays(solver, part)
        vertices = np.dot(np.asarray(vertices, dtype=np.float64).reshape(-1, 3), linear) + offset
        parts.append((part, vertices, np.asarray(faces).reshape(-1, 3)))
    return parts


def _stl_bytes(assembly: Assembly, kernel: str | GeometryKernel, units: Units) -> bytes:
    from prompt2craft.stages.position.kernel import get_kernel

    mesh = get_kernel(kernel).exterior_mesh(assembly).copy()
    mesh.apply_transform(file_transform("stl", units))
    return bytes(mesh.export(file_type="stl"))  # type: ignore[arg-type]


def _srgb_to_linear(channel: int) -> float:
    value = channel / 255
    return value / 12.92 if value <= 0.04045 else ((value + 0.055) / 1.055) ** 2.4


def _material_names(assembly: Assembly) -> dict[str, str]:
    """Material name by part name: ``exec_function`` or the part type (spaces as ``_``)."""
    return {
        part.name: "exec_function"
        if part.exec_function
        else re.sub(r"\s+", "_", part_type(part.name))
        for part in assembly
    }


def _scene_extras(assembly: Assembly, units: Units, frame: str) -> dict[str, Any]:
    from prompt2craft.versions import PROMPT2CRAFT_VERSION

    colors = part_colors(assembly)
    materials = _material_names(assembly)
    palette = {materials[name]: "#{:02x}{:02x}{:02x}".format(*rgb) for name, rgb in colors.items()}
    return {
        "generator": f"prompt2craft {PROMPT2CRAFT_VERSION}",
        "scene": assembly.scene,
        "source": assembly.source,
        "parts": len(assembly),
        "units": units,
        "frame": _FRAME_NOTE[frame],
        "size_mm": list(assembly.size_mm),
        "hole_clearance_mm": assembly.hole_clearance_mm,
        "palette_srgb": palette,
    }


def _part_extras(part: PosedPart) -> dict[str, Any]:
    return {
        "part_type": part_type(part.name),
        "object": part.object_name,
        "shape": part.shape,
        "axis": None if part.axis is None else "XYZ"[part.axis],
        "exec_function": part.exec_function,
        "holes": [hole.name for hole in part.holes],
        "center_mm": list(part.center_mm),
        "extents_mm": list(part.extents_mm),
    }


# glTF 2.0 constants (https://registry.khronos.org/glTF/specs/2.0/glTF-2.0.html).
_FLOAT, _UNSIGNED_INT = 5126, 5125  # accessor componentType
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963  # bufferView target
_TRIANGLES = 4  # primitive mode
_GLB_MAGIC, _GLB_VERSION = b"glTF", 2
_CHUNK_JSON, _CHUNK_BIN = 0x4E4F534A, 0x004E4942
_DATA_URI = "data:application/octet-stream;base64,"


def _gltf_bytes(
    assembly: Assembly, kernel: str | GeometryKernel, units: Units, *, binary: bool
) -> bytes:
    """The GLB file, or the ``.gltf`` JSON with its buffer embedded as a base64 data URI."""
    tree, blob = _gltf_tree(assembly, kernel, units, "glb" if binary else "gltf")
    if binary:
        return _glb(tree, blob)
    if blob:
        tree["buffers"][0]["uri"] = _DATA_URI + base64.b64encode(blob).decode("ascii")
    return _json_bytes(tree)


def _gltf_tree(
    assembly: Assembly, kernel: str | GeometryKernel, units: Units, fmt: str
) -> tuple[dict[str, Any], bytes]:
    """The glTF JSON tree and its binary buffer: one node and mesh per part, in assembly order.

    Per part one triangle primitive: an UNSIGNED_INT index accessor and a float32 POSITION
    accessor (with min/max), each with its own 4-byte-aligned bufferView in the single buffer;
    parts with the same triangles (all wheels of a craft) share one index accessor. No
    normals: viewers compute flat normals, which suit the crafts' flat faces. One PBR material per
    material name (part type or ``exec_function``), in order of first appearance.
    """
    import numpy as np

    colors = part_colors(assembly)
    names = _material_names(assembly)
    extras = _scene_extras(assembly, units, "y_up")
    materials: dict[str, int] = {}
    tree: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": extras["generator"]},
        "scene": 0,
        "scenes": [{"nodes": list(range(len(assembly))), "extras": extras}],
        "nodes": [],
        "meshes": [],
        "materials": [],
        "accessors": [],
        "bufferViews": [],
    }
    chunks: list[bytes] = []
    length = 0
    shared: dict[bytes, int] = {}  # accessor by its data: parts of one topology share indices

    def accessor(data: np.ndarray, kind: str, component: int, target: int) -> int:
        nonlocal length
        raw = data.tobytes()
        key = b"%d," % target + raw
        if key in shared:
            return shared[key]
        tree["bufferViews"].append(
            {"buffer": 0, "byteOffset": length, "byteLength": len(raw), "target": target}
        )
        padding = -len(raw) % 4
        chunks.append(raw + b"\0" * padding)
        length += len(raw) + padding
        entry: dict[str, Any] = {
            "bufferView": len(tree["bufferViews"]) - 1,
            "componentType": component,
            "count": len(data),
            "type": kind,
        }
        if kind == "SCALAR":
            entry.update(min=[int(data.min())], max=[int(data.max())])
        else:
            entry.update(min=data.min(axis=0).tolist(), max=data.max(axis=0).tolist())
        tree["accessors"].append(entry)
        shared[key] = len(tree["accessors"]) - 1
        return shared[key]

    for part, vertices, faces in _part_arrays(assembly, kernel, units, fmt):
        node: dict[str, Any] = {"name": part.name, "extras": _part_extras(part)}
        tree["nodes"].append(node)
        if len(faces) == 0:  # nothing left of the part (an empty accessor is invalid glTF)
            continue
        name = names[part.name]
        if name not in materials:
            materials[name] = len(tree["materials"])
            tree["materials"].append(_pbr_material(name, colors[part.name]))
        indices = np.ascontiguousarray(faces, dtype="<u4").reshape(-1)
        positions = np.ascontiguousarray(vertices, dtype="<f4")
        index_accessor = accessor(indices, "SCALAR", _UNSIGNED_INT, _ELEMENT_ARRAY_BUFFER)
        position_accessor = accessor(positions, "VEC3", _FLOAT, _ARRAY_BUFFER)
        primitive = {
            "attributes": {"POSITION": position_accessor},
            "indices": index_accessor,
            "material": materials[name],
            "mode": _TRIANGLES,
        }
        node["mesh"] = len(tree["meshes"])
        tree["meshes"].append({"name": part.name, "primitives": [primitive]})
    if length:
        tree["buffers"] = [{"byteLength": length}]
    for key in ("meshes", "materials", "accessors", "bufferViews"):
        if not tree[key]:  # glTF arrays must not be empty when present
            del tree[key]
    return tree, b"".join(chunks)


def _pbr_material(name: str, rgb: RGB) -> dict[str, Any]:
    """A glTF PBR material of an sRGB colour: ``baseColorFactor`` is linear (as glTF requires),
    rounded to 1/255 as the trimesh-written files had it; metallic 0, roughness 0.7."""
    linear = [round(_srgb_to_linear(channel) * 255) / 255 for channel in rgb]
    return {
        "name": name,
        "pbrMetallicRoughness": {
            "baseColorFactor": [*linear, 1.0],
            "metallicFactor": 0.0,
            "roughnessFactor": 0.7,
        },
        "doubleSided": False,
    }


def _json_bytes(tree: dict[str, Any]) -> bytes:
    return json.dumps(tree, separators=(",", ":"), allow_nan=False).encode("utf-8")


def _glb(tree: dict[str, Any], blob: bytes) -> bytes:
    """A GLB: 12-byte header, the JSON chunk (padded with spaces), the BIN chunk (zeros)."""
    text = _json_bytes(tree)
    text += b" " * (-len(text) % 4)
    chunks = [struct.pack("<II", len(text), _CHUNK_JSON), text]
    if blob:
        blob += b"\0" * (-len(blob) % 4)
        chunks += [struct.pack("<II", len(blob), _CHUNK_BIN), blob]
    total = 12 + sum(len(chunk) for chunk in chunks)
    return b"".join([struct.pack("<4sII", _GLB_MAGIC, _GLB_VERSION, total), *chunks])


def _obj_files(
    assembly: Assembly, kernel: str | GeometryKernel, units: Units, target: Path
) -> dict[Path, bytes]:
    """The OBJ text (one object per part) and its material library (one material per colour)."""
    colors = part_colors(assembly)
    names = _material_names(assembly)
    library = target.with_suffix(".mtl")
    extras = _scene_extras(assembly, units, "y_up")
    lines = [
        f"mtllib {library.name}",
        f"# {extras['generator']}: {len(assembly)} parts, scene {assembly.scene!r}, "
        f"source {assembly.source!r}",
        f"# units: {units}; axes: {extras['frame']}",
    ]
    offset = 1
    for part, vertices, faces in _part_arrays(assembly, kernel, units, "obj"):
        lines += [f"o {part.name}", f"usemtl {names[part.name]}"]
        lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices.tolist()]
        lines += [f"f {a + offset} {b + offset} {c + offset}" for a, b, c in faces.tolist()]
        offset += len(vertices)
    materials = [f"# {extras['generator']}: one material per part colour (sRGB)"]
    for material, rgb in {names[name]: colors[name] for name in names}.items():
        red, green, blue = (channel / 255 for channel in rgb)
        materials += [
            f"newmtl {material}",
            f"Kd {red:.6f} {green:.6f} {blue:.6f}",
            "Ka 0.000000 0.000000 0.000000",
            "Ks 0.000000 0.000000 0.000000",
            "d 1.0",
            "illum 1",
        ]
    return {
        library: ("\n".join(materials) + "\n").encode("utf-8"),
        target: ("\n".join(lines) + "\n").encode("utf-8"),
    }
