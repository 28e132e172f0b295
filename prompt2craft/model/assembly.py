"""The posed assembly every later stage reads: axis-aligned parts, their holes and connections (mm).

World frame: X is FRONT(+), Y is LEFT(+), Z is TOP(+); millimetres. Parts are never rotated: a
cuboid is its bounding box, a cylinder's axis runs along X, Y or Z. Holes are axis-aligned cuts
(a cylinder or a box) in world coordinates.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from prompt2craft.model.plan import ContactType, Face

if TYPE_CHECKING:
    import pandas as pd

Vec3 = tuple[float, float, float]
AXES = "XYZ"


def connected_groups(names: Iterable[str], pairs: Iterable[tuple[str, str]]) -> list[list[str]]:
    """The connected components of a graph, each in ``names`` order, in order of first member.

    Pairs naming unknown nodes are ignored.
    """
    parent = {name: name for name in names}

    def root(name: str) -> str:
        while parent[name] != name:
            parent[name] = parent[parent[name]]
            name = parent[name]
        return name

    for first, second in pairs:
        if first in parent and second in parent:
            parent[root(first)] = root(second)
    grouped: dict[str, list[str]] = {}
    for name in parent:
        grouped.setdefault(root(name), []).append(name)
    return list(grouped.values())


class HoleCut(BaseModel):
    """A hole cut into a posed part (world frame, mm).

    Attributes:
        name: The modification's name (unique within its part).
        axis: 0 = X, 1 = Y, 2 = Z.
        full: True for a through hole, False for a blind (HALF) hole.
        entry_face: The face the hole opens on (a FULL hole opens on it and its opposite).
        center_mm: Centre of the cut volume.
        length_mm: Length of the cut along ``axis``.
        diameter_mm: Diameter of a circular cut (a cylinder was inserted), else None.
        section_mm: Extents of a rectangular cut on the two other axes, in axis order (a cuboid
            was inserted), else None.
        inserted_part: Name of the part inserted into the hole.
    """

    model_config = ConfigDict(frozen=True)

    name: str
    axis: int = Field(ge=0, le=2)
    full: bool
    entry_face: Face
    center_mm: Vec3
    length_mm: float
    diameter_mm: float | None = None
    section_mm: tuple[float, float] | None = None
    inserted_part: str

    @property
    def cross_axes(self) -> tuple[int, int]:
        """The two axes across the hole, in order."""
        first, second = (axis for axis in range(3) if axis != self.axis)
        return first, second

    @property
    def extents_mm(self) -> Vec3:
        """Extents of the cut's bounding box."""
        extents = [0.0, 0.0, 0.0]
        extents[self.axis] = self.length_mm
        first, second = self.cross_axes
        if self.diameter_mm is not None:
            extents[first] = extents[second] = self.diameter_mm
        else:
            assert self.section_mm is not None
            extents[first], extents[second] = self.section_mm
        return (extents[0], extents[1], extents[2])


class PosedPart(BaseModel):
    """One part placed in the world (mm).

    Attributes:
        name: The part's name in the plan.
        object_name: The scene object it is made of.
        shape: ``cuboid`` or ``cylinder``.
        center_mm: Centre of its bounding box.
        extents_mm: Size of its bounding box along X, Y, Z.
        axis: A cylinder's axis (0 = X, 1 = Y, 2 = Z); None for a cuboid.
        holes: The holes cut into it.
        exec_function: Whether it performs the target function.
    """

    model_config = ConfigDict(frozen=True)

    name: str
    object_name: str
    shape: Literal["cuboid", "cylinder"]
    center_mm: Vec3
    extents_mm: Vec3
    axis: int | None = Field(default=None, ge=0, le=2)
    holes: tuple[HoleCut, ...] = ()
    exec_function: bool = False

    @property
    def min_mm(self) -> Vec3:
        """The bounding box's lowest corner."""
        c, e = self.center_mm, self.extents_mm
        return (c[0] - e[0] / 2, c[1] - e[1] / 2, c[2] - e[2] / 2)

    @property
    def max_mm(self) -> Vec3:
        """The bounding box's highest corner."""
        c, e = self.center_mm, self.extents_mm
        return (c[0] + e[0] / 2, c[1] + e[1] / 2, c[2] + e[2] / 2)

    @property
    def diameter_mm(self) -> float | None:
        """A cylinder's diameter (None for a cuboid)."""
        if self.axis is None:
            return None
        return self.extents_mm[(self.axis + 1) % 3]

    @property
    def length_mm(self) -> float | None:
        """A cylinder's length along its axis (None for a cuboid)."""
        return None if self.axis is None else self.extents_mm[self.axis]

    def hole(self, name: str) -> HoleCut | None:
        """The hole of that name, or None."""
        return next((hole for hole in self.holes if hole.name == name), None)


class AssemblyConnection(BaseModel):
    """A declared connection, kept for validators and physics (declared on ``part``)."""

    model_config = ConfigDict(frozen=True)

    part: str
    to_part: str
    contact_type: ContactType
    fixed: bool
    to_face: Face | None = None
    to_modification: str | None = None


class Assembly(BaseModel):
    """A craft as posed geometry: the truth that collision, physics and metrics read.

    The assembly stands on the ground (lowest point at z = 0) with its bounding box centred at
    x = y = 0. ``source`` names the producer (``plan`` for placement from a craft plan).
    """

    model_config = ConfigDict(frozen=True)

    parts: tuple[PosedPart, ...]
    connections: tuple[AssemblyConnection, ...] = ()
    scene: str = ""
    source: str = "plan"
    hole_clearance_mm: float = 0.5

    def part(self, name: str) -> PosedPart:
        """The part of that name (``KeyError`` lists the parts)."""
        for part in self.parts:
            if part.name == name:
                return part
        raise KeyError(f"no part named {name!r}; parts are: {', '.join(self.names)}")

    @property
    def names(self) -> list[str]:
        """Part names, in plan order."""
        return [part.name for part in self.parts]

    def __iter__(self) -> Iterator[PosedPart]:  # type: ignore[override]
        return iter(self.parts)

    def __len__(self) -> int:
        return len(self.parts)

    @property
    def min_mm(self) -> Vec3:
        """Lowest corner of the whole assembly's bounding box."""
        lows = [part.min_mm for part in self.parts]
        return (min(p[0] for p in lows), min(p[1] for p in lows), min(p[2] for p in lows))

    @property
    def max_mm(self) -> Vec3:
        """Highest corner of the whole assembly's bounding box."""
        highs = [part.max_mm for part in self.parts]
        return (max(p[0] for p in highs), max(p[1] for p in highs), max(p[2] for p in highs))

    @property
    def size_mm(self) -> Vec3:
        """Size of the whole assembly's bounding box."""
        low, high = self.min_mm, self.max_mm
        return (high[0] - low[0], high[1] - low[1], high[2] - low[2])

    def groups(self, *, fixed_only: bool = False) -> list[list[str]]:
        """Connected groups of part names (plan order), over all or only FIXED connections.

        ``groups(fixed_only=True)`` gives the rigid bodies physics builds.
        """
        pairs = [(c.part, c.to_part) for c in self.connections if c.fixed or not fixed_only]
        return connected_groups(self.names, pairs)

    def hops(self, *start: str) -> dict[str, int]:
        """Connections between each part and the nearest of ``start`` (0 for those), over every
        connection in either direction; parts not connected to them are left out."""
        neighbours: dict[str, set[str]] = {name: set() for name in self.names}
        for connection in self.connections:
            neighbours[connection.part].add(connection.to_part)
            neighbours[connection.to_part].add(connection.part)
        hops = dict.fromkeys(start, 0)
        frontier = list(start)
        while frontier:
            following = []
            for name in frontier:
                for other in sorted(neighbours[name]):
                    if other not in hops:
                        hops[other] = hops[name] + 1
                        following.append(other)
            frontier = following
        return hops

    def degree(self, name: str) -> int:
        """Number of connections naming the part, declared by it or by another part."""
        return sum((c.part == name) + (c.to_part == name) for c in self.connections)

    def to_json(self, indent: int | None = 2) -> str:
        """The assembly as JSON (``Assembly.model_validate_json`` reads it back)."""
        return self.model_dump_json(indent=indent)

    def to_records(self) -> list[dict[str, Any]]:
        """One flat dict per part (name, object, shape, centre and extents in mm, holes)."""
        return [
            {
                "name": part.name,
                "object": part.object_name,
                "shape": part.shape,
                **{f"center_{a.lower()}_mm": part.center_mm[i] for i, a in enumerate(AXES)},
                **{f"size_{a.lower()}_mm": part.extents_mm[i] for i, a in enumerate(AXES)},
                "holes": len(part.holes),
                "exec_function": part.exec_function,
            }
            for part in self.parts
        ]

    def to_pandas(self) -> pd.DataFrame:
        """The parts as a ``pandas.DataFrame`` (pandas is imported only here)."""
        import pandas as pd  # a dependency, imported only here

        return pd.DataFrame(self.to_records())

    def __str__(self) -> str:
        size = " x ".join(f"{d:g}" for d in self.size_mm)
        lines = [f"Assembly of {len(self)} parts, {size} mm (X x Y x Z):"]
        for part in self.parts:
            low, high = part.min_mm, part.max_mm
            box = "  ".join(f"{AXES[i]} {low[i]:g}..{high[i]:g}" for i in range(3))
            holes = f"  holes: {', '.join(h.name for h in part.holes)}" if part.holes else ""
            lines.append(f"  {part.name:<14} {box}{holes}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        size = " x ".join(f"{d:g}" for d in self.size_mm) if self.parts else "0"
        names = ", ".join(self.names[:6]) + (", ..." if len(self) > 6 else "")
        return (
            f"Assembly({len(self)} parts: {names}; {size} mm; "
            f"{len(self.connections)} connections; scene={self.scene!r})"
        )

    def _repr_html_(self) -> str:
        import html

        rows = "".join(
            f"<tr><td>{html.escape(part.name)}</td><td>{html.escape(part.object_name)}</td>"
            f"<td>{part.shape}</td><td>{', '.join(f'{v:g}' for v in part.center_mm)}</td>"
            f"<td>{' x '.join(f'{v:g}' for v in part.extents_mm)}</td><td>{len(part.holes)}</td>"
            f"<td>{'yes' if part.exec_function else ''}</td></tr>"
            for part in self.parts
        )
        return (
            f"<b>Assembly</b> of {len(self)} parts, "
            f"{' x '.join(f'{d:g}' for d in self.size_mm) if self.parts else '0'} mm"
            "<table><tr><th>part</th><th>object</th><th>shape</th><th>centre mm</th>"
            f"<th>size mm</th><th>holes</th><th>function</th></tr>{rows}</table>"
        )
