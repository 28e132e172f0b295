"""The geometry-kernel contract: posed parts to solids and triangle meshes (mm), the exterior."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    import trimesh

    from prompt2craft.assembly import Assembly, PosedPart


@runtime_checkable
class GeometryKernel(Protocol):
    """What a geometry kernel provides (meshes in the world frame, mm).

    ``part_mesh`` is the part with its holes cut (a watertight, possibly non-convex mesh);
    ``exterior_mesh`` is the union of all parts, so faces inside the craft or where parts touch
    are gone (the surface the visual metrics sample).
    """

    def part_mesh(self, part: PosedPart) -> trimesh.Trimesh:
        """One part, holes cut."""
        ...

    def exterior_mesh(self, assembly: Assembly) -> trimesh.Trimesh:
        """The union of every part of the assembly."""
        ...

    def intersection_volume(self, first: PosedPart, second: PosedPart) -> float:
        """Volume (mm³) shared by two parts, holes cut."""
        ...


def get_kernel(spec: str | GeometryKernel = "manifold", **options: Any) -> GeometryKernel:
    """A kernel from a registered name (``"manifold"``) or a live object."""
    if not isinstance(spec, str):
        return spec
    from prompt2craft.registry import geometry_kernels

    return geometry_kernels.get(spec)(**options)
