"""Frames: the signs of position tokens, part extents (bounding boxes), cylinder axes, vectors."""

from __future__ import annotations

from collections.abc import Iterable

from prompt2craft.errors import ConfigurationError
from prompt2craft.model.assembly import Vec3
from prompt2craft.model.plan import CraftPlan, CylinderAxis, Part
from prompt2craft.model.scene import Scene

POSITIVE = {"FRONT", "LEFT", "TOP", "HIGH"}
"""Tokens on the positive side of their axis (+X, +Y, +Z)."""
NEGATIVE = {"BACK", "RIGHT", "BOTTOM", "LOW"}
"""Tokens on the negative side of their axis; ``CENTER`` is in neither."""


def part_extents(plan: CraftPlan, scene: Scene) -> dict[str, Vec3]:
    """Every part's bounding-box extents (mm) from its object and orientation."""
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


def cylinder_axis(part: Part) -> int | None:
    """The axis (0, 1, 2) a cylinder lies along; None for a cuboid."""
    return part.orientation.axis if isinstance(part.orientation, CylinderAxis) else None


def vec3(values: Iterable[float]) -> Vec3:
    """A position rounded to 1e-9 mm (no float noise, no -0.0)."""
    x, y, z = (round(value, 9) + 0.0 for value in values)
    return (x, y, z)
