"""Exports of a posed assembly: GLB/glTF and OBJ (named, coloured parts), STL (exterior), JSON.

Viewer formats (GLB, glTF, OBJ) use glTF's frame: +Y up, +Z front, +X left, metres by default, so
the craft stands upright, faces the viewer and has the right size in Blender and three.js. STL
keeps the craft frame (X front, Y left, Z up) in millimetres, as slicers expect. JSON is the
``Assembly`` itself (mm). See ``docs/exports.md``.
"""

from __future__ import annotations

import os
import re
import uuid
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from prompt2craft.errors import ConfigurationError

if TYPE_CHECKING:
    import numpy as np
    import trimesh

    from prompt2craft.assembly import Assembly, PosedPart
    from prompt2craft.geometry.kernel import GeometryKernel

Units = Literal["mm", "m"]
RGB = tuple[int, int, int]

EXPORT_FORMATS: tuple[str, ...] = ("glb", "gltf", "stl", "obj", "json")
"""Formats ``export_assembly`` writes (the file suffix, lower case)."""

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
        ConfigurationError: Unknown or missing format, bad units, an assembly without parts, or a
            path that cannot be written.
    """
    target = Path(path)
    fmt = _check_format(format if format is not None else target.suffix, path=target)
    chosen = _check_units(fmt, units)
    if len(assembly) == 0:
        raise ConfigurationError("the assembly has no parts; there is nothing to export")
    _check_target(target)
    if fmt == "json":
        files = {target: assembly.to_json().encode("utf-8")}
    elif fmt == "stl":
        files = {target: _stl_bytes(assembly, kernel, chosen)}
    elif fmt == "obj":
        files = _obj_files(assembly, kernel, chosen, target)
    else:
        files = {target: _gltf_bytes(assembly, kernel, chosen, binary=fmt == "glb")}
    _write_atomic(files)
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


def _check_target(target: Path) -> None:
    folder = target.parent
    if target.is_dir():
        raise ConfigurationError(
            f"{target} is a folder; give a file name inside it, such as {target / 'craft.glb'}"
        )
    if not folder.exists():
        raise ConfigurationError(
            f"cannot write {target}: the folder {folder} does not exist; create it first "
            f"(mkdir -p {folder}) or choose another path"
        )
    if not folder.is_dir():
        raise ConfigurationError(f"cannot write {target}: {folder} is a file, not a folder")


def _write_atomic(files: dict[Path, bytes]) -> None:
    """Write every file under a temporary name in its folder, then rename them into place."""
    written: list[tuple[Path, Path]] = []
    try:
        for target, data in files.items():
            temporary = target.with_name(f".{target.name}.{uuid.uuid4().hex[:8]}.tmp")
            descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            written.append((temporary, target))
            with os.fdopen(descriptor, "wb") as handle:
                handle.write(data)
        for temporary, target in written:
            os.replace(temporary, target)
    except BaseException as error:
        for temporary, _ in written:
            temporary.unlink(missing_ok=True)
        if isinstance(error, OSError):
            target = next(iter(files))
            raise ConfigurationError(
                f"cannot write {target}: {error.strerror or error}; choose a folder you can "
                "write to (check its permissions and free space)"
            ) from error
        raise


def _part_meshes(
    assembly: Assembly, kernel: str | GeometryKernel, units: Units, fmt: str
) -> list[tuple[PosedPart, trimesh.Trimesh]]:
    """Every part's mesh, holes cut, in the format's file coordinates."""
    from prompt2craft.geometry.kernel import get_kernel

    solver = get_kernel(kernel)
    transform = file_transform(fmt, units)
    meshes = []
    for part in assembly:
        mesh = solver.part_mesh(part).copy()
        mesh.apply_transform(transform)
        meshes.append((part, mesh))
    return meshes


def _stl_bytes(assembly: Assembly, kernel: str | GeometryKernel, units: Units) -> bytes:
    from prompt2craft.geometry.kernel import get_kernel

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
    from prompt2craft import __version__

    colors = part_colors(assembly)
    materials = _material_names(assembly)
    palette = {materials[name]: "#{:02x}{:02x}{:02x}".format(*rgb) for name, rgb in colors.items()}
    return {
        "generator": f"prompt2craft {__version__}",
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


def _gltf_bytes(
    assembly: Assembly, kernel: str | GeometryKernel, units: Units, *, binary: bool
) -> bytes:
    import trimesh
    from trimesh.exchange.gltf import export_glb, export_gltf
    from trimesh.visual.material import PBRMaterial

    fmt = "glb" if binary else "gltf"
    colors = part_colors(assembly)
    names = _material_names(assembly)
    materials: dict[str, PBRMaterial] = {}
    scene = trimesh.Scene()
    scene.metadata.update(_scene_extras(assembly, units, "y_up"))
    for part, mesh in _part_meshes(assembly, kernel, units, fmt):
        name = names[part.name]
        if name not in materials:
            linear = [_srgb_to_linear(channel) for channel in colors[part.name]]
            materials[name] = PBRMaterial(
                name=name,
                baseColorFactor=[*linear, 1.0],
                metallicFactor=0.0,
                roughnessFactor=0.7,
            )
        mesh.visual = trimesh.visual.TextureVisuals(material=materials[name])
        scene.add_geometry(
            mesh, node_name=part.name, geom_name=part.name, metadata=_part_extras(part)
        )
    generator = f"{scene.metadata['generator']} (trimesh)"

    def name_generator(tree: dict[str, Any]) -> None:
        tree["asset"]["generator"] = generator

    if binary:
        return bytes(export_glb(scene, include_normals=False, tree_postprocessor=name_generator))
    files = export_gltf(
        scene,
        include_normals=False,
        merge_buffers=True,
        embed_buffers=True,
        tree_postprocessor=name_generator,
    )
    return bytes(files["model.gltf"])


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
    for part, mesh in _part_meshes(assembly, kernel, units, "obj"):
        lines += [f"o {part.name}", f"usemtl {names[part.name]}"]
        lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in mesh.vertices.tolist()]
        lines += [f"f {a + offset} {b + offset} {c + offset}" for a, b, c in mesh.faces.tolist()]
        offset += len(mesh.vertices)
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
