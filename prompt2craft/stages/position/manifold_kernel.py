"""The ``manifold`` geometry kernel: parts and holes as manifold3d solids, meshes via trimesh."""

from __future__ import annotations

import functools
import math
from importlib.metadata import version as _version
from typing import TYPE_CHECKING

import numpy as np

from prompt2craft.errors import ConfigurationError, InternalError
from prompt2craft.stages.position.kernel import geometry_kernels

if TYPE_CHECKING:
    import manifold3d
    import trimesh

    from prompt2craft.model.assembly import Assembly, HoleCut, PosedPart

# Euler rotations (degrees) that turn manifold3d's z-axis cylinder onto each world axis.
_ROTATE_TO_AXIS = ((0.0, 90.0, 0.0), (-90.0, 0.0, 0.0), (0.0, 0.0, 0.0))


class ManifoldKernel:
    """Solids with real holes by manifold3d booleans; the exterior as the union of all parts.

    Curved surfaces are polygons of ``circular_segments`` sides. A solid cylinder's vertices lie
    on its radius (the polygon is inscribed: never larger than the part); a hole's polygon is
    circumscribed about the hole's radius (never smaller than the hole), so an inserted part
    always keeps at least its clearance.

    Args:
        circular_segments: Sides of every circle (set explicitly: manifold3d's default gives
            small radii 4 sides).
    """

    name = "manifold"

    def __init__(self, *, circular_segments: int = 48) -> None:
        if not isinstance(circular_segments, int) or circular_segments < 8:
            raise ConfigurationError(
                f"circular_segments must be an integer >= 8, got {circular_segments!r}"
            )
        self.circular_segments = circular_segments

    def part_solid(self, part: PosedPart) -> manifold3d.Manifold:
        """The part as a manifold3d solid (world frame, mm), holes cut."""
        from manifold3d import Manifold, OpType

        if part.axis is None:
            solid = Manifold.cube(part.extents_mm, center=True)
        else:
            solid = self._cylinder(part.diameter_mm or 0.0, part.length_mm or 0.0, part.axis)
        solid = solid.translate(part.center_mm)
        if part.holes:
            cuts = [self._cut(hole) for hole in part.holes]
            solid = Manifold.batch_boolean([solid, *cuts], OpType.Subtract)
        return solid

    def part_mesh(self, part: PosedPart) -> trimesh.Trimesh:
        """The part as a watertight triangle mesh (world frame, mm), holes cut."""
        return to_trimesh(self.part_solid(part))

    def part_arrays(self, part: PosedPart) -> tuple[np.ndarray, np.ndarray]:
        """The part's mesh as ``(vertices (n, 3) mm, faces (m, 3))`` arrays, holes cut.

        The same triangles as ``part_mesh`` without importing trimesh (which costs ~1 s, mostly
        SciPy's optimiser): the validation path uses this.
        """
        mesh = self.part_solid(part).to_mesh()
        return np.asarray(mesh.vert_properties[:, :3]), np.asarray(mesh.tri_verts)

    def exterior_mesh(self, assembly: Assembly) -> trimesh.Trimesh:
        """The union of all parts: faces inside the craft and where parts touch disappear."""
        from manifold3d import Manifold, OpType

        solids = [self.part_solid(part) for part in assembly]
        return to_trimesh(Manifold.batch_boolean(solids, OpType.Add))

    def intersection_volume(self, first: PosedPart, second: PosedPart) -> float:
        """Volume (mm³) shared by two parts, holes cut."""
        from manifold3d import Manifold, OpType

        shared = Manifold.batch_boolean(
            [self.part_solid(first), self.part_solid(second)], OpType.Intersect
        )
        return float(shared.volume())

    def _cylinder(self, diameter: float, length: float, axis: int) -> manifold3d.Manifold:
        from manifold3d import Manifold

        solid = Manifold.cylinder(length, diameter / 2, center=True, **self._segments())
        return solid.rotate(_ROTATE_TO_AXIS[axis])

    def _segments(self) -> dict[str, int]:
        """``Manifold.cylinder``'s keyword for the number of sides, with ours."""
        return {cylinder_segments_keyword(): self.circular_segments}

    def _cut(self, hole: HoleCut) -> manifold3d.Manifold:
        from manifold3d import Manifold

        # A cut 2 mm longer than the hole, so a FULL hole's faces never coincide with the part's.
        # A HALF hole is extended only outwards, through its opening: its floor stays exact.
        extra = 2.0
        length = hole.length_mm + (2 * extra if hole.full else extra)
        shift = [0.0, 0.0, 0.0]
        if not hole.full:
            shift[hole.axis] = hole.entry_face.sign * extra / 2
        if hole.diameter_mm is not None:
            radius = hole.diameter_mm / 2 / math.cos(math.pi / self.circular_segments)
            cut = Manifold.cylinder(length, radius, center=True, **self._segments()).rotate(
                _ROTATE_TO_AXIS[hole.axis]
            )
        else:
            size = list(hole.extents_mm)
            size[hole.axis] = length
            cut = Manifold.cube(size, center=True)
        center = [hole.center_mm[i] + shift[i] for i in range(3)]
        return cut.translate(center)


@functools.cache
def cylinder_segments_keyword() -> str:
    """The keyword of ``Manifold.cylinder`` that sets its number of sides, read once from the
    installed manifold3d's signature: ``circular_segments`` up to 3.x, ``quality`` from 4.0 (an
    int there means the same polygon: same sides, same phase; measured in
    ``tests/stages/position/test_geometry_kernel.py``).

    Raises:
        InternalError: the installed manifold3d takes neither (a version we do not support).
    """
    from manifold3d import Manifold

    signature = (Manifold.cylinder.__doc__ or "").split("\n", 1)[0]
    for keyword in ("quality", "circular_segments"):
        if f"{keyword}:" in signature:
            return keyword
    raise InternalError(
        f"manifold3d {_version('manifold3d')}: Manifold.cylinder takes neither quality= nor "
        f"circular_segments= ({signature or 'no signature'}); prompt2craft supports the "
        f"manifold3d versions pyproject.toml allows: install one of them"
    )


def to_trimesh(solid: manifold3d.Manifold) -> trimesh.Trimesh:
    """A manifold3d solid as a ``trimesh.Trimesh`` (vertices in mm, not re-processed)."""
    import trimesh

    mesh = solid.to_mesh()
    return trimesh.Trimesh(
        vertices=mesh.vert_properties[:, :3], faces=mesh.tri_verts, process=False
    )


geometry_kernels.register("manifold.v1", ManifoldKernel)
