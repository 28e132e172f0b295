"""Part-segmented meshes for the baseline: files, folders and GLB nodes read; filtered, split."""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from prompt2craft.errors import MeshError
from prompt2craft.evaluation.mesh_frames import Frame as Frame  # re-exported (public name)
from prompt2craft.evaluation.mesh_frames import check_frame, frame_matrix, resolve_frame
from prompt2craft.files import MESH_SUFFIXES, MiB, read_bounded

if TYPE_CHECKING:
    import trimesh

MAX_PART_FILE_BYTES = 256 * MiB
"""Largest part-mesh file read (checked before reading)."""

MAX_PARTS = 256
"""Most parts (after splitting into connected components) the baseline fits."""

MIN_VOLUME_FRACTION = 1e-5
"""Parts below this fraction of the whole mesh's bounding-box volume are dropped."""

MIN_VERTICES_FALLBACK = 100
"""When the volume filter removes every part, parts with at least this many vertices are kept."""


# -- reading -----------------------------------------------------------------------------------


def load_parts(
    source: str | os.PathLike[str] | Sequence[trimesh.Trimesh], *, frame: Frame = "auto"
) -> list[tuple[str, trimesh.Trimesh]]:
    """The parts of a part-segmented mesh as ``(name, mesh)`` in the craft frame.

    ``source``: a GLB/glTF file (a part per node, node transforms applied), a folder of part
    meshes (a part per file, sorted by name), a single mesh file (one part) or a list of
    ``trimesh.Trimesh``. ``frame``: the rule of ``prompt2craft.evaluation.mesh_frames``:
    ``gltf`` rotates Y-up glTF coordinates ``(a, b, c)`` into the craft frame ``(c, a, b)`` (the
    inverse of ``pipeline.export.file_transform``); ``craft`` uses them as they are; ``auto`` is
    ``gltf`` for ``.glb``/``.gltf``/``.obj`` files and ``craft`` otherwise. Units are kept (the
    baseline chooses its own scale, mm per mesh unit).
    """
    import trimesh

    check_frame(frame)
    if not isinstance(source, (str, os.PathLike)):
        parts = [(f"part{i + 1}", m.copy()) for i, m in enumerate(source)]
        for _, mesh in parts:
            if not isinstance(mesh, trimesh.Trimesh):
                raise MeshError(f"parts must be trimesh.Trimesh, got {type(mesh).__name__}")
        return parts
    path = Path(source)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in MESH_SUFFIXES)
        if not files:
            raise MeshError(
                f"folder {str(path)!r} holds no part meshes ({', '.join(MESH_SUFFIXES)})"
            )
        parts = []
        for file in files:
            for name, mesh in _read_file(file, frame):
                parts.append((file.stem if name == "" else f"{file.stem}_{name}", mesh))
        return parts
    return [(name or path.stem, mesh) for name, mesh in _read_file(path, frame)]


def _read_file(path: Path, frame: Frame) -> list[tuple[str, trimesh.Trimesh]]:
    import trimesh

    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise MeshError(f"{str(path)!r}: unknown part-mesh format; use {', '.join(MESH_SUFFIXES)}")
    data = read_bounded(path, MAX_PART_FILE_BYTES, "part-mesh file", error=MeshError)
    try:
        loaded = trimesh.load(io.BytesIO(data), file_type=suffix[1:], process=True)
    except Exception as error:
        raise MeshError(f"part-mesh file {str(path)!r} could not be read: {error}") from error
    meshes: list[tuple[str, trimesh.Trimesh]] = []
    if isinstance(loaded, trimesh.Scene):
        for node in sorted(loaded.graph.nodes_geometry):
            transform, geometry = loaded.graph[node]
            mesh = loaded.geometry[geometry]
            if isinstance(mesh, trimesh.Trimesh) and len(mesh.faces):
                meshes.append((str(node), mesh.copy().apply_transform(transform)))
    elif isinstance(loaded, trimesh.Trimesh):
        meshes.append(("", loaded))
    if not meshes:
        raise MeshError(f"part-mesh file {str(path)!r} holds no triangle mesh")
    if resolve_frame(suffix, frame) == "gltf":
        for _, mesh in meshes:
            mesh.apply_transform(frame_matrix("gltf"))
    return meshes


# -- filtering, splitting, fitting ---------------------------------------------------------------


def part_volume(mesh: trimesh.Trimesh) -> float:
    """``|volume|`` of a watertight mesh, else its convex hull's volume (0 if degenerate)."""
    try:
        if mesh.is_watertight:
            return abs(float(mesh.volume))
        return float(mesh.convex_hull.volume)
    except Exception:  # degenerate (flat) pieces have no hull
        return 0.0


def filter_parts(
    parts: list[tuple[str, trimesh.Trimesh]], total_box_volume: float
) -> tuple[list[tuple[str, trimesh.Trimesh]], list[dict[str, Any]]]:
    """Keep parts of at least ``MIN_VOLUME_FRACTION`` of ``total_box_volume``; if none, those
    with at least ``MIN_VERTICES_FALLBACK`` vertices. Returns the kept and the dropped (each
    with its ``rule``: ``volume`` or ``vertices``, the fallback)."""
    limit = MIN_VOLUME_FRACTION * total_box_volume
    volumes = [part_volume(mesh) for _, mesh in parts]
    keep = [v >= limit for v in volumes]
    reason = f"volume below {MIN_VOLUME_FRACTION:g} of the bounding box"
    rule = "volume"
    if parts and not any(keep):
        keep = [len(mesh.vertices) >= MIN_VERTICES_FALLBACK for _, mesh in parts]
        reason = f"fewer than {MIN_VERTICES_FALLBACK} vertices (every part was below the volume)"
        rule = "vertices"
    kept = [part for part, k in zip(parts, keep, strict=True) if k]
    dropped = [
        {
            "name": name,
            "volume": volume,
            "vertices": len(mesh.vertices),
            "reason": reason,
            "rule": rule,
        }
        for (name, mesh), volume, k in zip(parts, volumes, keep, strict=True)
        if not k
    ]
    return kept, dropped


def split_parts(parts: list[tuple[str, trimesh.Trimesh]]) -> list[tuple[str, trimesh.Trimesh]]:
    """Every connected component (vertices merged first) becomes its own part
    (``name``, then ``name.2``, ``name.3``… by decreasing volume)."""
    result = []
    for name, mesh in parts:
        mesh = mesh.copy()
        mesh.merge_vertices()
        pieces = [p for p in mesh.split(only_watertight=False) if len(p.faces)] or [mesh]
        pieces.sort(key=lambda p: -part_volume(p))
        for index, piece in enumerate(pieces):
            result.append((name if index == 0 else f"{name}.{index + 1}", piece))
    return result
