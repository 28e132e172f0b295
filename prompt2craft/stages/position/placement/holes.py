"""Holes: each sized and positioned from the part inserted into it, and checked to fit its host."""

from __future__ import annotations

import math

from prompt2craft.model.assembly import Vec3
from prompt2craft.model.plan import ContactType, CraftPlan, Part
from prompt2craft.model.reports import Failure
from prompt2craft.stages.position.placement.constraints import Hole
from prompt2craft.stages.position.placement.failures import hole_breaks_out, insert_mismatch
from prompt2craft.stages.position.placement.frames import NEGATIVE, POSITIVE, cylinder_axis
from prompt2craft.stages.position.placement.settings import PlacementSettings


def size_holes(
    plan: CraftPlan,
    extents: dict[str, Vec3],
    settings: PlacementSettings,
    failures: list[Failure],
) -> dict[tuple[str, str], Hole]:
    """Size and position every hole from the part inserted into it; check that it fits."""
    holes: dict[tuple[str, str], Hole] = {}
    clearance = settings.hole_clearance_mm
    for part, connection in plan.edges():
        if connection.contact_type is not ContactType.INSERTED:
            continue
        host = plan.part(connection.to_part)
        modification = host.modification(connection.to_modification or "")
        assert modification is not None  # guaranteed by the format stage
        axis = modification.axis
        cross = [i for i in range(3) if i != axis]
        inserted_axis = cylinder_axis(part)
        if inserted_axis is not None and inserted_axis != axis:
            failures.append(insert_mismatch(part, host, modification, inserted_axis))
            continue
        size = extents[part.name]
        host_size = extents[host.name]
        offset = [0.0, 0.0, 0.0]
        for i in cross:
            token = modification.position(i)
            offset[i] = (
                host_size[i] / 4 * (1 if token in POSITIVE else -1 if token in NEGATIVE else 0)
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
                hole_breaks_out(
                    part, host, modification, host_size, diameter, section, clearance, wall
                )
            )
            continue
        holes[(host.name, modification.name)] = Hole(
            modification, offset, length, diameter, section, part.name
        )
    return holes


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
    if cylinder_axis(host) == axis:  # a hole along a cylinder's own axis: a circular section
        radius = host_size[cross[0]] / 2
        if diameter is not None:
            return radius - (math.hypot(offset[cross[0]], offset[cross[1]]) + half[0])
        corner = math.hypot(abs(offset[cross[0]]) + half[0], abs(offset[cross[1]]) + half[1])
        return radius - corner
    return min(host_size[i] / 2 - (abs(offset[i]) + half[k]) for k, i in enumerate(cross))
