"""Coal collision geometry of posed parts (mm), shared by the collision and contacts validators.

Everything is in the assembly's units, millimetres (coal is unit-agnostic), world frame. A part
without holes is an exact coal primitive (``Box``, or a ``Cylinder`` turned onto its axis); a
holed part is a ``BVHModelOBBRSS`` of the kernel's watertight mesh (holes cut, vertices already in
world coordinates, so its transform is the identity). ``PartShapes`` builds each part's geometry
once per check: create one per ``check`` call, never keep it between assemblies.

A kernel or coal call that raises is prompt2craft's failure, never the plan's: it is raised as
``InternalError`` (naming the kernel or coal, the part(s), the original exception and the
library's version), never turned into a warning or a failure (``errors.internal_errors``).

coal is imported inside the functions: importing this module stays light.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from prompt2craft.errors import internal_errors
from prompt2craft.model.assembly import Assembly, PosedPart

if TYPE_CHECKING:
    import coal
    from numpy.typing import ArrayLike

    from prompt2craft.stages.position.kernel import GeometryKernel, KernelSpec

AXIS_WORDS = ("X (FRONT/BACK)", "Y (LEFT/RIGHT)", "Z (TOP/BOTTOM)")
"""Each world axis with the face words of its two directions, for messages."""

POSITIVE_WORDS = ("FRONT", "LEFT", "TOP")
"""The word of each axis' positive direction."""

NEGATIVE_WORDS = ("BACK", "RIGHT", "BOTTOM")
"""The word of each axis' negative direction."""

# Rotations taking coal's cylinder axis (local z) onto world X, Y, Z (rows of 3x3 matrices).
_TO_AXIS = (
    ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (-1.0, 0.0, 0.0)),
    ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, -1.0, 0.0)),
    ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
)


def direction_word(axis: int, sign: float) -> str:
    """The face word of a direction along ``axis`` (``FRONT`` for +X, ``RIGHT`` for -Y, …)."""
    return POSITIVE_WORDS[axis] if sign >= 0 else NEGATIVE_WORDS[axis]


@dataclass
class PartShape:
    """A part's coal geometry.

    Attributes:
        part: The posed part.
        primitive: Its solid bounding primitive (a box or cylinder, holes ignored), mm.
        primitive_transform: Pose of ``primitive`` (translation = the part's centre, mm).
        mesh_model: The holed part as a BVH mesh (world coordinates), or None without holes.
        triangles: Number of triangles of ``mesh_model`` (0 without holes).
    """

    part: PosedPart
    primitive: Any
    primitive_transform: Any
    mesh_model: Any = None
    triangles: int = 0

    @property
    def holed(self) -> bool:
        """True when the part is represented by its holed mesh."""
        return self.mesh_model is not None

    @property
    def geometry(self) -> tuple[Any, Any]:
        """The real shape: ``(geometry, transform)``, the mesh for a holed part."""
        if self.mesh_model is not None:
            return self.mesh_model, identity()
        return self.primitive, self.primitive_transform


def unit_vector(vector: Sequence[float]) -> tuple[float, float, float]:
    """``vector`` scaled to length 1 (+Z for a zero or non-finite vector)."""
    x, y, z = (float(v) for v in vector)
    norm = math.sqrt(x * x + y * y + z * z)
    if not math.isfinite(norm) or norm < 1e-12:
        return (0.0, 0.0, 1.0)
    return (x / norm + 0.0, y / norm + 0.0, z / norm + 0.0)


def identity() -> coal.Transform3s:
    """The identity transform."""
    import coal

    return coal.Transform3s()


def primitive(part: PosedPart) -> tuple[coal.ShapeBase, coal.Transform3s]:
    """The part's solid primitive (holes ignored) and its pose, in mm.

    Raises:
        ValueError: an extent is not a positive finite number.
    """
    import coal
    import numpy as np

    extents = part.extents_mm
    if not all(math.isfinite(e) and e > 0 for e in extents):
        raise ValueError(f"part '{part.name}' has extents {list(extents)} mm; all must be > 0")
    if not all(math.isfinite(c) for c in part.center_mm):
        raise ValueError(f"part '{part.name}' has a non-finite centre {list(part.center_mm)}")
    translation = np.array(part.center_mm, dtype=float)
    if part.axis is None:
        return coal.Box(*extents), coal.Transform3s(np.eye(3), translation)
    cross = (part.axis + 1) % 3
    shape = coal.Cylinder(extents[cross] / 2, extents[part.axis])
    return shape, coal.Transform3s(np.array(_TO_AXIS[part.axis]), translation)


def mesh_model(vertices: ArrayLike, faces: ArrayLike) -> coal.BVHModelOBBRSS:
    """A coal BVH model of a triangle mesh (vertices in mm, world frame)."""
    import coal
    import numpy as np

    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    model = coal.BVHModelOBBRSS()
    model.beginModel(len(faces), len(vertices))
    model.addVertices(vertices)
    model.addTriangles(faces)
    model.endModel()
    return model


class PartShapes:
    """Coal geometry of an assembly's parts, each built on first use (one check's lifetime).

    Args:
        assembly: The posed assembly.
        kernel: The geometry kernel (registered name or object) meshing holed parts; resolved
            only when a holed part is first needed.
    """

    def __init__(self, assembly: Assembly, kernel: KernelSpec = "manifold") -> None:
        self.assembly = assembly
        self._kernel_spec = kernel
        self._kernel: GeometryKernel | None = None
        self._shapes: dict[int, PartShape] = {}

    @property
    def kernel(self) -> GeometryKernel:
        """The geometry kernel (resolved on first use)."""
        if self._kernel is None:
            from prompt2craft.stages.position.kernel import get_kernel

            self._kernel = get_kernel(self._kernel_spec)
        return self._kernel

    def get(self, part: PosedPart) -> PartShape:
        """The part's geometry (built once per ``PartShapes``).

        Raises:
            InternalError: the part's extents or centre are not usable numbers (no plan gives
                them: the assembly's producer is wrong), or the kernel or coal failed to make
                its geometry. Never a fallback to the solid without holes: that would judge
                another craft.
        """
        key = id(part)
        shape = self._shapes.get(key)
        if shape is None:
            # ValueError: NaN or <= 0 sizes; or coal itself failed
            with internal_errors("the coal shape of a posed part", part.name, library="coal"):
                geometry, transform = primitive(part)
            shape = PartShape(part, geometry, transform)
            if part.holes:
                kernel = self.kernel  # a bad kernel name or spec is the caller's: not wrapped
                with internal_errors(  # the kernel is ours (or a plugin): never the plan's
                    f"geometry kernel {kernel_label(kernel)} meshing a holed part",
                    part.name,
                    library=kernel_library(kernel),
                ):
                    vertices, faces = part_arrays(kernel, part)
                with internal_errors(
                    "coal building the BVH mesh of a holed part", part.name, library="coal"
                ):
                    shape.mesh_model = mesh_model(vertices, faces)
                shape.triangles = len(faces)
            self._shapes[key] = shape
        return shape

    def intersection_volume(self, first: PosedPart, second: PosedPart) -> float:
        """The kernel's volume (mm³) shared by two parts, holes cut.

        Raises:
            InternalError: the kernel failed (or gave no finite number).
        """
        kernel = self.kernel
        with internal_errors(
            f"geometry kernel {kernel_label(kernel)} computing an intersection volume",
            first.name,
            second.name,
            library=kernel_library(kernel),
        ):
            volume = float(kernel.intersection_volume(first, second))
            if not math.isfinite(volume):
                raise ValueError(f"the intersection volume is {volume!r} mm³")
        return volume


def kernel_label(kernel: object) -> str:
    """A kernel's name for messages: its registered spec's type, else its ``name``."""
    from prompt2craft.registry import SPEC_ATTRIBUTE

    spec = getattr(kernel, SPEC_ATTRIBUTE, None)
    name = spec.get("type") if isinstance(spec, dict) else None
    return repr(name or getattr(kernel, "name", None) or type(kernel).__name__)


def kernel_library(kernel: object) -> str | None:
    """The distribution a kernel's geometry comes from (for the version in an error): its
    ``library`` attribute, ``manifold3d`` for the manifold kernel and its subclasses, else
    the distribution that holds its class's module (None when unknown)."""
    library = getattr(kernel, "library", None)
    if isinstance(library, str):
        return library
    for kind in type(kernel).__mro__:
        if kind.__module__ == "prompt2craft.stages.position.manifold_kernel":
            return "manifold3d"
    from importlib import metadata

    top = type(kernel).__module__.partition(".")[0]
    found = metadata.packages_distributions().get(top)
    return found[0] if found else None


def part_arrays(kernel: GeometryKernel, part: PosedPart) -> tuple[Any, Any]:
    """A holed part's ``(vertices, faces)``: the kernel's ``part_arrays`` when it has one (no
    trimesh import), else from its ``part_mesh``."""
    arrays = getattr(kernel, "part_arrays", None)
    if callable(arrays):
        return arrays(part)  # type: ignore[no-any-return]
    mesh = kernel.part_mesh(part)
    return mesh.vertices, mesh.faces


def aabb_overlap(first: PosedPart, second: PosedPart) -> tuple[float, float, float]:
    """Overlap (mm) of two parts' bounding boxes along X, Y, Z; negative values are gaps."""
    low_a, high_a, low_b, high_b = first.min_mm, first.max_mm, second.min_mm, second.max_mm
    x, y, z = (min(high_a[i], high_b[i]) - max(low_a[i], low_b[i]) for i in range(3))
    return (x, y, z)


def inside_solid(part: PosedPart, point: Sequence[float], margin_mm: float = 0.0) -> bool:
    """Whether a point lies in the part's material (holes cut), at least ``margin_mm`` deep.

    Exact for the ideal shapes (a hole's circle, not the kernel's polygon).
    """
    if not _inside_primitive(part.center_mm, part.extents_mm, part.axis, point, margin_mm):
        return False
    for hole in part.holes:
        axis = hole.axis if hole.diameter_mm is not None else None
        if _inside_primitive(hole.center_mm, hole.extents_mm, axis, point, -margin_mm):
            return False
    return True


def _inside_primitive(
    center: Sequence[float],
    extents: Sequence[float],
    axis: int | None,
    point: Sequence[float],
    margin_mm: float,
) -> bool:
    """Whether a point lies inside a box or cylinder shrunk by ``margin_mm`` (grown if < 0)."""
    offset = [point[i] - center[i] for i in range(3)]
    along = range(3) if axis is None else (axis,)
    if any(abs(offset[i]) > extents[i] / 2 - margin_mm for i in along):
        return False
    if axis is None:
        return True
    first, second = (i for i in range(3) if i != axis)
    return math.hypot(offset[first], offset[second]) <= extents[first] / 2 - margin_mm


def tolerance_option(value: object, validator: str) -> float:
    """The ``tolerance_mm`` option of a validator (mm), checked.

    Raises:
        ConfigurationError: the value is not a finite number >= 0.
    """
    from prompt2craft.errors import ConfigurationError

    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigurationError(
            f"option {validator}.tolerance_mm must be a number of mm >= 0, got {value!r}"
        )
    if value < 0:
        raise ConfigurationError(f"option {validator}.tolerance_mm must be >= 0 mm, got {value!r}")
    return float(value)
