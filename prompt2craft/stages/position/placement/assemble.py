"""The posed ``Assembly`` in world coordinates: solved centres shifted, holes cut, groups apart."""

from __future__ import annotations

from prompt2craft.model.assembly import (
    Assembly,
    AssemblyConnection,
    HoleCut,
    PosedPart,
    Vec3,
    connected_groups,
)
from prompt2craft.model.plan import CraftPlan
from prompt2craft.model.scene import CuboidObject, Scene
from prompt2craft.stages.position.placement.constraints import Hole
from prompt2craft.stages.position.placement.frames import cylinder_axis, vec3
from prompt2craft.stages.position.placement.settings import PlacementSettings


def assemble(
    plan: CraftPlan,
    scene: Scene,
    extents: dict[str, Vec3],
    holes: dict[tuple[str, str], Hole],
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
                center_mm=vec3(center[i] + hole.offset[i] for i in range(3)),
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
                center_mm=vec3(center),
                extents_mm=extents[part.name],
                axis=cylinder_axis(part),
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
