"""The mesh-fitting baseline (the paper's PartCrafter* after the generator): a part-segmented mesh
-> axis-aligned cuboids and cylinders -> scene objects -> a posed plan in our format, judged.

Read the parts (a GLB/glTF node or a mesh file each, size-bounded, into the craft frame), filter
and split them, fit each to a box or an axis-aligned cylinder, choose one scale and each part's
object, connect them by a spanning tree of FIXED Surface contacts (built with the plan-edit
vocabulary, ``prompt2craft.model.edits``) and choose the ``exec_function`` parts by the
category's function. Every rule is in ``docs/baseline.md``.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from prompt2craft.errors import ConfigurationError, MeshError
from prompt2craft.model.edits import (
    CYLINDER_AXES,
    Connect,
    align_key,
    apply_edits,
    face_token,
    next_free_name,
    oriented_dimensions,
)
from prompt2craft.model.plan import compact_number

if TYPE_CHECKING:  # pragma: no cover
    import trimesh

    from prompt2craft.model.scene import Scene
    from prompt2craft.model.verdict import Verdict
from prompt2craft.evaluation.part_meshes import (
    MAX_PARTS,
    Frame,
    filter_parts,
    load_parts,
    part_volume,
    split_parts,
)
from prompt2craft.registry import Registry

PartGenerator = Callable[[str | os.PathLike[str]], str | os.PathLike[str]]
"""An image-to-parts model: ``generator(image_path) -> path`` of a part-segmented mesh."""

part_generators: Registry[Callable[..., PartGenerator]] = Registry(
    "part_generators", builtin_modules=("prompt2craft.evaluation.baseline",)
)
"""Part generators (image-to-parts models in front of the mesh-fitting baseline): factories of
callables ``generator(image_path) -> path`` of a part-segmented mesh (GLB/glTF or a folder)."""


_FIT_SAMPLES = 2000


@dataclass
class Primitive:
    """A fitted part, in the mesh's units and the craft frame (X front, Y left, Z up).

    ``shape`` is ``cuboid`` or ``cylinder``; ``axis`` the cylinder's axis (0, 1, 2; None for a
    cuboid); ``center`` and ``extents`` its axis-aligned box; ``errors`` the fitting error of
    every candidate (``box``, ``cylinder_x``, ``cylinder_y``, ``cylinder_z``).
    """

    name: str
    source: str
    shape: str
    axis: int | None
    center: tuple[float, float, float]
    extents: tuple[float, float, float]
    error: float
    errors: dict[str, float] = field(default_factory=dict)
    volume: float = 0.0

    @property
    def dimensions(self) -> tuple[float, ...]:
        """Cuboid: the sorted extents, largest first; cylinder: ``(diameter, length)``."""
        if self.axis is None:
            return tuple(sorted(self.extents, reverse=True))
        cross = [self.extents[i] for i in range(3) if i != self.axis]
        return ((cross[0] + cross[1]) / 2, self.extents[self.axis])


@dataclass
class BaselineResult:
    """What the baseline made: the primitives, the objects chosen, the plan and its verdict."""

    category: str
    function: str | None
    plan: list[dict[str, Any]]
    primitives: list[Primitive]
    objects: dict[str, str]
    costs: dict[str, float]
    scale_mm_per_unit: float
    dropped: list[dict[str, Any]]
    verdict: Verdict | None = None

    @property
    def plan_json(self) -> str:
        """The plan in our format (JSON text)."""
        return json.dumps(self.plan, indent=2)

    def summary(self) -> dict[str, Any]:
        """A JSON-friendly record: primitives, objects, scale, dropped parts, verdict."""
        verdict = self.verdict
        return {
            "category": self.category,
            "function": self.function,
            "scale_mm_per_unit": self.scale_mm_per_unit,
            "primitives": [asdict(p) for p in self.primitives],
            "objects": self.objects,
            "object_costs": self.costs,
            "dropped": self.dropped,
            "verdict": None
            if verdict is None
            else {
                "ok": verdict.ok,
                "failed_stage": verdict.failed_stage,
                "stages": list(verdict.stages),
                "codes": list(verdict.codes),
            },
        }

    def save(self, out_dir: str | os.PathLike[str]) -> dict[str, Path]:
        """Write ``craft.json``, ``baseline.json`` and (when placement succeeded) ``craft.glb``."""
        from prompt2craft.files import write_atomic

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        written = {"craft.json": out / "craft.json", "baseline.json": out / "baseline.json"}
        write_atomic(
            {
                written["craft.json"]: (self.plan_json + "\n").encode(),
                written["baseline.json"]: (json.dumps(self.summary(), indent=2) + "\n").encode(),
            }
        )
        if self.verdict is not None and self.verdict.assembly is not None:
            from prompt2craft.pipeline.export import export_assembly

            written["craft.glb"] = export_assembly(self.verdict.assembly, out / "craft.glb")
        return written


# -- fitting ---------------------------------------------------------------------------------


def _candidate(shape: str, axis: int | None, center: np.ndarray, extents: np.ndarray) -> Any:
    import trimesh

    if axis is None:
        return trimesh.creation.box(extents).apply_translation(center)
    cross = [extents[i] for i in range(3) if i != axis]
    cylinder = trimesh.creation.cylinder(
        radius=max(sum(cross) / 4, 1e-12), height=max(extents[axis], 1e-12), sections=64
    )
    if axis != 2:  # trimesh cylinders lie along Z
        direction = np.zeros(3)
        direction[axis] = 1.0
        cylinder.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], direction))
    return cylinder.apply_translation(center)


def fit_primitive(name: str, source: str, mesh: trimesh.Trimesh, seed: int = 0) -> Primitive:
    """Fit one part: its bounding box as a box or a cylinder along X, Y or Z; the candidate with
    the smallest symmetric Chamfer distance (``_FIT_SAMPLES`` surface samples each, mean of the
    two directions' mean nearest distances) divided by the box diagonal wins; ties go to the box."""
    import trimesh
    from scipy.spatial import cKDTree

    low, high = mesh.bounds
    center, extents = (low + high) / 2, np.maximum(high - low, 1e-12)
    diagonal = float(np.linalg.norm(extents))
    rng = np.random.default_rng(seed)
    points, _ = trimesh.sample.sample_surface(mesh, _FIT_SAMPLES, seed=rng)
    tree = cKDTree(points)
    errors: dict[str, float] = {}
    for label, axis in (("box", None), ("cylinder_x", 0), ("cylinder_y", 1), ("cylinder_z", 2)):
        primitive = _candidate("cuboid" if axis is None else "cylinder", axis, center, extents)
        samples, _ = trimesh.sample.sample_surface(primitive, _FIT_SAMPLES, seed=rng)
        to_mesh, _ = tree.query(samples)
        to_primitive, _ = cKDTree(samples).query(points)
        errors[label] = float((to_mesh.mean() + to_primitive.mean()) / 2 / diagonal)
    best = min(errors, key=lambda k: (round(errors[k], 12), k != "box"))
    axis = None if best == "box" else "xyz".index(best[-1])
    return Primitive(
        name=name,
        source=source,
        shape="cuboid" if axis is None else "cylinder",
        axis=axis,
        center=tuple(float(v) for v in center),  # type: ignore[arg-type]
        extents=tuple(float(v) for v in extents),  # type: ignore[arg-type]
        error=errors[best],
        errors=errors,
        volume=part_volume(mesh),
    )


# -- objects ------------------------------------------------------------------------------------


def object_distance(primitive: Primitive, obj: Any, scale: float) -> float:
    """Log-ratio distance of a scaled primitive to an object of the same shape: cuboids,
    ``sum_i |log(s a_i / b_i)|`` over sorted dimensions; cylinders, ``2 |log(s d / D)| +
    |log(s l / L)|`` (the diameter counts for both cross axes). Other shapes: ``inf``."""
    if obj.shape != primitive.shape:
        return math.inf
    mine, theirs = primitive.dimensions, tuple(obj.dimensions)
    weights = (1.0, 1.0, 1.0) if primitive.axis is None else (2.0, 1.0)
    return float(
        sum(w * abs(math.log(scale * a / b)) for w, a, b in zip(weights, mine, theirs, strict=True))
    )


def choose_scale(primitives: list[Primitive], scene: Scene) -> float:
    """The scale (mm per mesh unit) minimising ``sum over parts of min over objects`` of
    ``object_distance``; candidates map each part's largest dimension onto each object's largest
    one; ties go to the smaller scale."""
    objects = list(scene)
    shapes = {p.shape for p in primitives}
    candidates = sorted(
        {
            max(o.dimensions) / max(p.dimensions)
            for p in primitives
            for o in objects
            if o.shape in shapes and max(p.dimensions) > 0
        }
    )
    if not candidates:
        raise ConfigurationError("the scene has no object of the fitted shapes")

    def cost(scale: float) -> float:
        total = 0.0
        for p in primitives:
            best = min(object_distance(p, o, scale) for o in objects)
            total += best if math.isfinite(best) else 1e6
        return total

    return min(candidates, key=lambda s: (round(cost(s), 9), s))


def _orientation(primitive: Primitive, obj: Any) -> Any:
    """A cylinder's fitted axis; a cuboid's object dimensions in the order of its extents."""
    if primitive.axis is not None:
        return CYLINDER_AXES[primitive.axis]
    return oriented_dimensions(primitive.extents, [compact_number(d) for d in obj.size_mm])


# -- plan ---------------------------------------------------------------------------------------


def _plan_name(source: str, used: set[str]) -> str:
    stem = re.sub(r"[^A-Za-z0-9]+", "_", source).strip("_")[:40] or "Part"
    stem = stem[0].upper() + stem[1:] if stem[0].isalpha() else f"Part_{stem}"
    name = next_free_name(re.sub(r"_[0-9]+$", "", stem) or "Part", used)
    used.add(name)
    return name


def _separation(low_p: Any, high_p: Any, low_q: Any, high_q: Any) -> tuple[float, int, int]:
    """Signed box separation of P from Q: the largest of the six face gaps (negative: the boxes
    overlap, by at least that much along that axis) with its axis and the sign of P's face."""
    best = (-math.inf, 0, 1)
    for axis in range(3):
        for sign, gap in ((1, low_q[axis] - high_p[axis]), (-1, low_p[axis] - high_q[axis])):
            if gap > best[0]:
                best = (float(gap), axis, sign)
    return best


def _exec_parts(
    function: str | None,
    names: list[str],
    shapes: dict[str, Primitive],
    centers: dict[str, np.ndarray],
    extents: dict[str, np.ndarray],
    tolerance_mm: float,
) -> set[str]:
    low = {n: centers[n] - extents[n] / 2 for n in names}
    high = {n: centers[n] + extents[n] / 2 for n in names}
    volume = {n: float(np.prod(extents[n])) for n in names}
    chosen: set[str] = set()
    if function == "rolling":
        ground = min(low[n][2] for n in names)
        chosen = {
            n for n in names if shapes[n].axis in (0, 1) and low[n][2] <= ground + tolerance_mm
        }
        if not chosen:
            horizontal = [n for n in names if shapes[n].axis in (0, 1)]
            pool = horizontal or names
            lowest = min(low[n][2] for n in pool)
            chosen = {n for n in pool if low[n][2] <= lowest + tolerance_mm}
    elif function == "support":
        area = {n: float(extents[n][0] * extents[n][1]) for n in names}
        large = [n for n in names if area[n] >= 0.25 * max(area.values())]
        top = max(high[n][2] for n in large)
        chosen = {n for n in large if high[n][2] >= top - tolerance_mm}
    elif function == "hit":
        mass = sum(volume.values())
        centroid = np.sum([centers[n] * volume[n] for n in names], axis=0) / mass
        span = np.max([high[n] for n in names], axis=0) - np.min([low[n] for n in names], axis=0)
        axis = int(np.argmax(span))
        chosen = {max(names, key=lambda n: (abs(centers[n][axis] - centroid[axis]), n))}
    if not chosen:
        chosen = {max(names, key=lambda n: (volume[n], n))}
    return chosen


def build_plan(
    primitives: list[Primitive],
    objects: dict[str, Any],
    scale: float,
    function: str | None,
    tolerance: float = 0.02,
) -> list[dict[str, Any]]:
    """The posed plan: a spanning tree of FIXED Surface contacts (``docs/baseline.md``, rule 7)."""
    names = [p.name for p in primitives]
    by_name = {p.name: p for p in primitives}
    fitted_low = {
        p.name: scale * (np.array(p.center) - np.array(p.extents) / 2) for p in primitives
    }
    fitted_high = {
        p.name: scale * (np.array(p.center) + np.array(p.extents) / 2) for p in primitives
    }
    size = max(float(np.max(fitted_high[n] - fitted_low[n])) for n in names)
    span = np.max(list(fitted_high.values()), axis=0) - np.min(list(fitted_low.values()), axis=0)
    tolerance_mm = tolerance * float(np.max(span)) if len(names) > 1 else tolerance * size
    extents: dict[str, np.ndarray] = {}
    for p in primitives:
        obj = objects[p.name]
        if p.axis is None:
            extents[p.name] = np.array(_orientation(p, obj), dtype=float)
        else:
            e = np.full(3, obj.diameter_mm)
            e[p.axis] = obj.length_mm
            extents[p.name] = e
    root = max(names, key=lambda n: (by_name[n].volume * scale**3, n))
    centers = {root: scale * np.array(by_name[root].center)}
    connections: list[Connect] = []
    while len(centers) < len(names):
        best_key, best = None, None
        for name_p in names:
            if name_p in centers:
                continue
            for name_q in centers:
                sep, axis, sign = _separation(
                    fitted_low[name_p], fitted_high[name_p], fitted_low[name_q], fitted_high[name_q]
                )
                key = (sep > tolerance_mm, abs(sep), -by_name[name_q].volume, name_p, name_q)
                if best_key is None or key < best_key:
                    best_key, best = key, (name_p, name_q, axis, sign)
        assert best is not None
        name_p, name_q, axis, sign = best
        eP, eQ, cq = extents[name_p], extents[name_q], centers[name_q]
        center = np.zeros(3)
        center[axis] = cq[axis] + sign * (eP[axis] + eQ[axis]) / 2
        aligns: dict[str, str] = {}
        offset = scale * (np.array(by_name[name_p].center) - np.array(by_name[name_q].center))
        for i in range(3):
            if i == axis:
                continue
            target = cq[i] + offset[i]
            options = [
                ("CENTER", cq[i]),
                (face_token(i, 1), cq[i] + (eQ[i] - eP[i]) / 2),
                (face_token(i, -1), cq[i] - (eQ[i] - eP[i]) / 2),
            ]
            token, value = min(options, key=lambda o: abs(o[1] - target))
            aligns[align_key(i)] = token
            center[i] = value
        centers[name_p] = center
        connections.append(Connect(name_p, name_q, face_token(axis, sign), **aligns))
    exec_parts = _exec_parts(function, names, by_name, centers, extents, tolerance_mm)
    plan = [
        {
            "Name": p.name,
            "Available_obj": objects[p.name].name,
            "Orientation": _orientation(p, objects[p.name]),
            "Modifications": [],
            "Connections": [],
            "exec_function": p.name in exec_parts,
        }
        for p in primitives
    ]
    return apply_edits(plan, connections)


def baseline(
    parts: str | os.PathLike[str] | Sequence[trimesh.Trimesh],
    *,
    category: str,
    scene: Scene | str | os.PathLike[str] | None = None,
    function: str | None = None,
    frame: Frame = "auto",
    scale: float | None = None,
    tolerance: float = 0.02,
    judge: bool = True,
    seed: int = 0,
) -> BaselineResult:
    """Turn a part-segmented mesh into a craft plan and judge it.

    Args:
        parts: A GLB/glTF scene (a node per part), a folder of part meshes, one mesh file, or a
            list of meshes (see ``load_parts``).
        category: The category (its function picks the exec_function rule and the physics test).
        scene: The available objects (default: the default scene).
        function: Overrides the category's function.
        frame: How file coordinates map to the craft frame (``load_parts``).
        scale: Millimetres per mesh unit; None chooses it (``choose_scale``).
        tolerance: Contact tolerance, a fraction of the craft's largest extent.
        judge: Run ``prompt2craft.judge`` (format, position, physics) on the plan.
        seed: Seed of the fitting samples and of the function test.

    Raises:
        MeshError: unreadable parts, or nothing left to fit.
        ConfigurationError: unknown category, bad scale or tolerance.
    """
    from prompt2craft.model.category import get_category
    from prompt2craft.model.scene import Scene, default_scene, load_scene

    cat = get_category(category)
    function = function or cat.function
    number = isinstance(scale, (int, float)) and math.isfinite(scale)
    if scale is not None and not (number and scale > 0):
        raise ConfigurationError(f"scale must be a positive number (mm per unit), got {scale!r}")
    if not (isinstance(tolerance, (int, float)) and 0 <= tolerance < 1):
        raise ConfigurationError(f"tolerance must be in [0, 1), got {tolerance!r}")
    if scene is None:
        scene = default_scene()
    elif not isinstance(scene, Scene):
        scene = load_scene(Path(scene))
    loaded = load_parts(parts, frame=frame)
    if not loaded:
        raise MeshError("no parts to fit")
    vertices = np.concatenate([np.asarray(m.vertices) for _, m in loaded if len(m.vertices)])
    if not np.isfinite(vertices).all():
        raise MeshError("the part meshes have non-finite vertex coordinates")
    box_volume = float(np.prod(np.maximum(np.ptp(vertices, axis=0), 1e-12)))
    kept, dropped = filter_parts(loaded, box_volume)
    pieces, dropped_pieces = filter_parts(split_parts(kept), box_volume)
    dropped += dropped_pieces
    if not pieces:
        raise MeshError("every part was filtered out; nothing to fit")
    if len(pieces) > MAX_PARTS:
        raise MeshError(f"{len(pieces)} parts after splitting, more than {MAX_PARTS}")
    used: set[str] = set()
    primitives = [
        fit_primitive(_plan_name(name, used), name, mesh, seed=seed + i)
        for i, (name, mesh) in enumerate(pieces)
    ]
    scale = float(scale) if scale is not None else choose_scale(primitives, scene)
    objects: dict[str, Any] = {}
    costs: dict[str, float] = {}
    for p in primitives:
        pool = [o for o in scene if o.shape == p.shape] or list(scene)
        if pool and pool[0].shape != p.shape:  # no object of that shape: use the other
            p.shape, p.axis = pool[0].shape, None if pool[0].shape == "cuboid" else 2
        obj = min(pool, key=lambda o: (object_distance(p, o, scale), o.name))
        objects[p.name], costs[p.name] = obj, object_distance(p, obj, scale)
    plan = build_plan(primitives, objects, scale, function, tolerance)
    verdict = None
    if judge:
        from prompt2craft.stages.judge import judge as run_judge

        verdict = run_judge(plan, category=cat, function=function, scene=scene, seed=seed)
    return BaselineResult(
        category=cat.name,
        function=function,
        plan=plan,
        primitives=primitives,
        objects={name: obj.name for name, obj in objects.items()},
        costs=costs,
        scale_mm_per_unit=scale,
        dropped=dropped,
        verdict=verdict,
    )


# -- part generators ----------------------------------------------------------------------------


class FileParts:
    """Reads the part-segmented mesh given next to the image: ``IMAGE_STEM.glb`` / ``.gltf`` /
    ``.obj`` / ``.stl``, or a folder ``IMAGE_STEM_parts/`` (no model, no download)."""

    def __init__(self, suffixes: Sequence[str] = (".glb", ".gltf", ".obj", ".stl")) -> None:
        self.suffixes = tuple(suffixes)

    def __call__(self, image: str | os.PathLike[str]) -> Path:
        path = Path(image)
        for candidate in [path.with_suffix(s) for s in self.suffixes] + [
            path.with_name(f"{path.stem}_parts")
        ]:
            if candidate.exists():
                return candidate
        raise MeshError(
            f"no part mesh next to {str(path)!r}: expected {path.stem}.glb (or "
            f"{', '.join(self.suffixes[1:])}) or a folder {path.stem}_parts/"
        )


part_generators.register("file.v1", FileParts)
