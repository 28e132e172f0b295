"""Placement: a format-valid ``CraftPlan`` and a ``Scene`` give a posed ``Assembly`` or failures.

Implements ``docs/template-format.md`` exactly: surface contacts flush and aligned, holes sized
from the part inserted into them plus a clearance, inserted parts coaxial (centred in a FULL hole,
against the floor of a HALF hole). The connection graph is walked from a root part; every other
connection (a cycle) must agree within a tolerance.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict

from prompt2craft.assembly import (
    AXES,
    Assembly,
    AssemblyConnection,
    HoleCut,
    PosedPart,
    Vec3,
    connected_groups,
)
from prompt2craft.errors import ConfigurationError
from prompt2craft.plan.models import (
    Connection,
    ContactType,
    CraftPlan,
    CylinderAxis,
    Modification,
    Part,
)
from prompt2craft.reports import Failure, StageReport
from prompt2craft.scene import CuboidObject, Scene, default_scene

_POSITIVE = {"FRONT", "LEFT", "TOP", "HIGH"}
_NEGATIVE = {"BACK", "RIGHT", "BOTTOM", "LOW"}


@dataclass(frozen=True)
class PlacementSettings:
    """Settings of placement (mm).

    Attributes:
        hole_clearance_mm: Radial clearance between a hole and the part inserted into it.
        cycle_tolerance_mm: How far two connections that close a cycle may disagree.
        group_gap_mm: Gap left between separate groups of parts (a plan whose connections do not
            join everything is still placed, so the connectivity check can name the groups).
    """

    hole_clearance_mm: float = 0.5
    cycle_tolerance_mm: float = 1e-3
    group_gap_mm: float = 50.0

    def __post_init__(self) -> None:
        for name in ("hole_clearance_mm", "cycle_tolerance_mm", "group_gap_mm"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ConfigurationError(f"PlacementSettings.{name} must be >= 0 mm, got {value!r}")


class PlacementResult(BaseModel):
    """The outcome of ``place``: an assembly exactly when the report has no failure."""

    model_config = ConfigDict(frozen=True)

    assembly: Assembly | None
    report: StageReport

    @property
    def ok(self) -> bool:
        """True when the plan was placed."""
        return self.assembly is not None


@dataclass
class _Hole:
    """A hole relative to its part's centre, sized from its inserted part."""

    modification: Modification
    offset: list[float]  # centre of the cut volume relative to the part centre
    length: float
    diameter: float | None
    section: tuple[float, float] | None
    inserted: str


def place(
    plan: CraftPlan, scene: Scene | None = None, settings: PlacementSettings | None = None
) -> PlacementResult:
    """Pose every part of a format-valid plan.

    Args:
        plan: A plan that passed the format stage against ``scene``.
        scene: The available objects (default: the default scene).
        settings: Clearance and tolerances.

    Returns:
        A ``PlacementResult``; its report (stage ``position``) lists ``position.insert_mismatch``,
        ``position.hole_breaks_out`` and ``position.inconsistent_cycle`` failures, each naming
        the parts and the size of the disagreement.

    Raises:
        ConfigurationError: the plan uses an object or orientation the scene does not have
            (run ``parse_plan(plan, scene)`` first).
    """
    start = time.perf_counter()
    scene = scene or default_scene()
    settings = settings or PlacementSettings()
    extents = _extents(plan, scene)
    failures: list[Failure] = []
    holes = _size_holes(plan, extents, settings, failures)
    centers = _walk(plan, extents, holes, settings, failures) if not failures else {}
    if failures:
        report = StageReport(
            stage="position", failures=tuple(failures), duration_s=time.perf_counter() - start
        )
        return PlacementResult(assembly=None, report=report)
    assembly = _build(plan, scene, extents, holes, centers, settings)
    report = StageReport(
        stage="position",
        measurements={"parts": len(assembly), "size_mm": list(assembly.size_mm)},
        duration_s=time.perf_counter() - start,
    )
    return PlacementResult(assembly=assembly, report=report)


def _extents(plan: CraftPlan, scene: Scene) -> dict[str, Vec3]:
    extents = {}
    for part in plan:
        obj = scene.get(part.available_obj)
        size = obj.extents(part.orientation) if obj is not None else None
        if size is None:
            raise ConfigurationError(
                f"part {part.name!r}: object {part.available_obj!r} with orientation "
                f"{part.orientation!r} is not in scene {scene.name!r}; run "
                f"parse_plan(plan, scene) before placing (it reports this as a format failure)"
            )
        extents[part.name] = size
    return extents


def _cylinder_axis(part: Part) -> int | None:
    return part.orientation.axis if isinstance(part.orientation, CylinderAxis) else None


def _size_holes(
    plan: CraftPlan,
    extents: dict[str, Vec3],
    settings: PlacementSettings,
    failures: list[Failure],
) -> dict[tuple[str, str], _Hole]:
    """Size and position every hole from the part inserted into it; check that it fits."""
    holes: dict[tuple[str, str], _Hole] = {}
    clearance = settings.hole_clearance_mm
    for part, connection in plan.edges():
        if connection.contact_type is not ContactType.INSERTED:
            continue
        host = plan.part(connection.to_part)
        modification = host.modification(connection.to_modification or "")
        assert modification is not None  # guaranteed by the format stage
        axis = modification.axis
        cross = [i for i in range(3) if i != axis]
        inserted_axis = _cylinder_axis(part)
        where = f"part '{part.name}' in hole '{modification.name}' of '{host.name}'"
        if inserted_axis is not None and inserted_axis != axis:
            failures.append(
                Failure(
                    code="position.insert_mismatch",
                    message=(
                        f"{where}: the cylinder '{part.name}' lies along {AXES[inserted_axis]} "
                        f"but the hole runs along {AXES[axis]}; an inserted cylinder must lie "
                        f"along its hole. Give '{part.name}' the orientation "
                        f"{list(CylinderAxis)[axis].value} or make the hole run along "
                        f"{AXES[inserted_axis]}."
                    ),
                    location=where,
                    details={
                        "part": part.name,
                        "host": host.name,
                        "hole": modification.name,
                        "part_axis": AXES[inserted_axis],
                        "hole_axis": AXES[axis],
                    },
                )
            )
            continue
        size = extents[part.name]
        host_size = extents[host.name]
        offset = [0.0, 0.0, 0.0]
        for i in cross:
            token = modification.position(i)
            offset[i] = (
                host_size[i] / 4 * (1 if token in _POSITIVE else -1 if token in _NEGATIVE else 0)
            )
        if modification.full:
            length = host_size[axis]
        else:
            length = host_size[axis] / 2
            offset[axis] = modification.entry_face.sign * host_size[axis] / 4
        if inserted_axis is not None:
            diameter: float | None = size[cross[0]] + 2 * clearance
            section = None
        else:
            diameter, section = (
                None,
                (size[cross[0]] + 2 * clearance, size[cross[1]] + 2 * clearance),
            )
        wall = _wall(plan.part(host.name), host_size, axis, offset, diameter, section)
        if wall <= 1e-9:
            failures.append(
                Failure(
                    code="position.hole_breaks_out",
                    message=(
                        f"{where}: the hole ({_hole_text(diameter, section)} for '{part.name}' "
                        f"with {clearance:g} mm clearance) does not fit inside '{host.name}' "
                        f"({' x '.join(f'{d:g}' for d in host_size)} mm): it breaks out by "
                        f"{-wall:.2f} mm. Use a larger part for '{host.name}', a thinner part "
                        f"to insert, or move the hole towards the CENTER."
                    ),
                    location=where,
                    details={
                        "part": part.name,
                        "host": host.name,
                        "hole": modification.name,
                        "breakout_mm": round(-wall, 6),
                    },
                )
            )
            continue
        holes[(host.name, modification.name)] = _Hole(
            modification, offset, length, diameter, section, part.name
        )
    return holes


def _hole_text(diameter: float | None, section: tuple[float, float] | None) -> str:
    if diameter is not None:
        return f"diameter {diameter:g} mm"
    assert section is not None
    return f"{section[0]:g} x {section[1]:g} mm"


def _wall(
    host: Part,
    host_size: Vec3,
    axis: int,
    offset: list[float],
    diameter: float | None,
    section: tuple[float, float] | None,
) -> float:
    """The thinnest wall (mm) left around a hole in its host's cross-section; <= 0 breaks out."""
    cross = [i for i in range(3) if i != axis]
    half = [diameter / 2, diameter / 2] if diameter is not None else [s / 2 for s in section or ()]
    if _cylinder_axis(host) == axis:  # a hole along a cylinder's own axis: a circular section
        radius = host_size[cross[0]] / 2
        if diameter is not None:
            return radius - (math.hypot(offset[cross[0]], offset[cross[1]]) + half[0])
        corner = math.hypot(abs(offset[cross[0]]) + half[0], abs(offset[cross[1]]) + half[1])
        return radius - corner
    return min(host_size[i] / 2 - (abs(offset[i]) + half[k]) for k, i in enumerate(cross))


def _offset(
    part: Part,
    connection: Connection,
    extents: dict[str, Vec3],
    holes: dict[tuple[str, str], _Hole],
) -> list[float]:
    """Centre of ``part`` minus centre of ``connection.to_part``, by the connection's rules."""
    own, other = extents[part.name], extents[connection.to_part]
    if connection.contact_type is ContactType.SURFACE:
        face = connection.to_face
        assert face is not None  # guaranteed by the model
        offset = [0.0, 0.0, 0.0]
        offset[face.axis] = -face.sign * (own[face.axis] + other[face.axis]) / 2
        for axis, align in enumerate(connection.alignments):
            if axis == face.axis:
                continue
            assert align is not None  # guaranteed by the model
            slack = (other[axis] - own[axis]) / 2
            offset[axis] = (
                slack if align.value in _POSITIVE else -slack if align.value in _NEGATIVE else 0
            )
        return offset
    hole = holes[(connection.to_part, connection.to_modification or "")]
    offset = list(hole.offset)
    axis = hole.modification.axis
    if hole.modification.full:
        offset[axis] = 0.0
    else:  # the part's end on the hole's floor (the host's centre plane), out through the opening
        offset[axis] = hole.modification.entry_face.sign * own[axis] / 2
    return offset


def _walk(
    plan: CraftPlan,
    extents: dict[str, Vec3],
    holes: dict[tuple[str, str], _Hole],
    settings: PlacementSettings,
    failures: list[Failure],
) -> dict[str, list[float]]:
    """Centres of all parts, group by group; cycles that disagree become failures."""
    neighbours: dict[str, list[tuple[str, list[float], Part, Connection]]] = {
        n: [] for n in plan.names
    }
    for part, connection in plan.edges():
        offset = _offset(part, connection, extents, holes)  # part = to_part + offset
        neighbours[connection.to_part].append((part.name, offset, part, connection))
        neighbours[part.name].append((connection.to_part, [-d for d in offset], part, connection))
    centers: dict[str, list[float]] = {}
    checked: set[int] = set()
    for root in plan.names:
        if root in centers:
            continue
        centers[root] = [0.0, 0.0, 0.0]
        queue = deque([root])
        while queue:
            current = queue.popleft()
            for other, offset, part, connection in neighbours[current]:
                expected = [centers[current][i] + offset[i] for i in range(3)]
                if other not in centers:
                    centers[other] = expected
                    queue.append(other)
                    checked.add(id(connection))
                elif id(connection) not in checked:
                    checked.add(id(connection))
                    errors = [centers[other][i] - expected[i] for i in range(3)]
                    worst = max(range(3), key=lambda i: abs(errors[i]))
                    if abs(errors[worst]) > settings.cycle_tolerance_mm:
                        failures.append(_cycle_failure(part, connection, worst, errors[worst]))
    return centers


def _cycle_failure(part: Part, connection: Connection, axis: int, error: float) -> Failure:
    where = f"part '{part.name}' > connection to '{connection.to_part}'"
    how = (
        f"{connection.contact_type.value} on face {connection.to_face.value}"
        if connection.to_face is not None
        else f"Inserted in hole '{connection.to_modification}'"
    )
    return Failure(
        code="position.inconsistent_cycle",
        message=(
            f"{where} ({how}) contradicts the positions the other connections give: along "
            f"{AXES[axis]} the two parts would have to be {abs(error):.2f} mm further "
            f"{'apart' if error > 0 else 'together'} than the rest of the craft allows. Change the "
            f"sizes, faces or alignments so that every chain of connections between them agrees, "
            f"or remove one of the connections."
        ),
        location=where,
        details={
            "part": part.name,
            "to_part": connection.to_part,
            "axis": AXES[axis],
            "disagreement_mm": round(error, 6),
        },
    )


def _build(
    plan: CraftPlan,
    scene: Scene,
    extents: dict[str, Vec3],
    holes: dict[tuple[str, str], _Hole],
    centers: dict[str, list[float]],
    settings: PlacementSettings,
) -> Assembly:
    """Posed parts in world coordinates: groups side by side along +Y, on the ground, centred."""
    groups = connected_groups(plan.names, [(p.name, c.to_part) for p, c in plan.edges()])
    shift: dict[str, tuple[float, float, float]] = {}
    cursor_y = 0.0  # the left (+Y) edge of the groups placed so far
    for index, group in enumerate(groups):
        low = [min(centers[n][i] - extents[n][i] / 2 for n in group) for i in range(3)]
        high = [max(centers[n][i] + extents[n][i] / 2 for n in group) for i in range(3)]
        dy = -(low[1] + high[1]) / 2 if index == 0 else cursor_y + settings.group_gap_mm - low[1]
        cursor_y = high[1] + dy
        for name in group:
            shift[name] = (-(low[0] + high[0]) / 2, dy, -low[2])
    posed = []
    for part in plan:
        center = [centers[part.name][i] + shift[part.name][i] for i in range(3)]
        cuts = tuple(
            HoleCut(
                name=hole.modification.name,
                axis=hole.modification.axis,
                full=hole.modification.full,
                entry_face=hole.modification.entry_face,
                center_mm=_vec(center[i] + hole.offset[i] for i in range(3)),
                length_mm=hole.length,
                diameter_mm=hole.diameter,
                section_mm=hole.section,
                inserted_part=hole.inserted,
            )
            for (host, _), hole in holes.items()
            if host == part.name
        )
        obj = scene[part.available_obj]
        posed.append(
            PosedPart(
                name=part.name,
                object_name=obj.name,
                shape="cuboid" if isinstance(obj, CuboidObject) else "cylinder",
                center_mm=_vec(center),
                extents_mm=extents[part.name],
                axis=_cylinder_axis(part),
                holes=cuts,
                exec_function=part.exec_function,
            )
        )
    connections = tuple(
        AssemblyConnection(
            part=part.name,
            to_part=connection.to_part,
            contact_type=connection.contact_type,
            fixed=connection.fixed,
            to_face=connection.to_face,
            to_modification=connection.to_modification,
        )
        for part, connection in plan.edges()
    )
    return Assembly(
        parts=tuple(posed),
        connections=connections,
        scene=scene.name,
        hole_clearance_mm=settings.hole_clearance_mm,
    )


def _vec(values: Iterable[float]) -> Vec3:
    """A position rounded to 1e-9 mm (no float noise, no -0.0)."""
    x, y, z = (round(value, 9) + 0.0 for value in values)
    return (x, y, z)
