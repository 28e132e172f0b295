"""The geometry-kernel contract: posed parts to solids and triangle meshes (mm), the exterior."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    import trimesh

    from prompt2craft.model.assembly import Assembly, PosedPart
from prompt2craft.registry import Registry

geometry_kernels: Registry[Callable[..., GeometryKernel]] = Registry(
    "geometry_kernels", builtin_modules=("prompt2craft.stages.position.manifold_kernel",)
)
"""Geometry kernels: factories of objects with ``part_mesh``, ``exterior_mesh``, …"""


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


KernelSpec = str | dict[str, Any] | GeometryKernel
"""A kernel as a caller names it: a registered name (``"manifold"``), a spec
``{"type": name, **options}``, or a kernel object."""


# Optional: ``part_arrays(part) -> (vertices (n, 3) mm, faces (m, 3))``, the part's mesh as plain
# arrays. The position validators use it when a kernel has it, so validation never has to import
# trimesh (see ``ManifoldKernel.part_arrays``).


def get_kernel(spec: KernelSpec = "manifold", **options: Any) -> GeometryKernel:
    """A kernel from a registered name (``"manifold"``), a spec dict or a live object."""

    return geometry_kernels.build(spec, **options)  # type: ignore[no-any-return]
