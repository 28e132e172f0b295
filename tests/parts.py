"""Hand-made posed parts for the position and physics tests (world frame, mm)."""

from __future__ import annotations

from typing import Any

from prompt2craft.model.assembly import Assembly, HoleCut, PosedPart
from prompt2craft.model.category import get_category
from prompt2craft.model.plan import Face
from prompt2craft.model.scene import default_scene
from prompt2craft.stages.validation import ValidationContext

Vec = tuple[float, float, float]


def box(
    name: str, center: Vec, size: Vec = (20, 20, 20), holes: tuple[HoleCut, ...] = ()
) -> PosedPart:
    """A cuboid part."""
    return PosedPart(
        name=name, object_name="block", shape="cuboid", center_mm=center, extents_mm=size,
        holes=holes,
    )  # fmt: skip


def rod(
    name: str, center: Vec, diameter: float, length: float, axis: int, **extra: Any
) -> PosedPart:
    """A cylinder part along ``axis`` (0 = X, 1 = Y, 2 = Z)."""
    extents = [diameter, diameter, diameter]
    extents[axis] = length
    return PosedPart(
        name=name, object_name="rod", shape="cylinder", center_mm=center,
        extents_mm=(extents[0], extents[1], extents[2]), axis=axis, **extra,
    )  # fmt: skip


def position_context(assembly: Assembly) -> ValidationContext:
    """A position-stage context for a hand-made assembly (the plan is unused by those checks)."""
    return ValidationContext(
        plan=get_category("hammer").template, scene=default_scene(), assembly=assembly
    )


def cut_hole(
    axis: int,
    centre: Vec,
    length: float,
    *,
    full: bool = True,
    entry: Face | None = None,
    **size: Any,
) -> HoleCut:
    """A hole along ``axis`` (0 X, 1 Y, 2 Z) centred at ``centre``, with a peg inserted;
    ``size``: ``diameter_mm`` (round) or the box's sizes."""
    faces = {0: Face.BACK, 1: Face.RIGHT, 2: Face.BOTTOM}
    return HoleCut(
        name=f"Hole_{axis}_{centre}",
        axis=axis,
        full=full,
        entry_face=entry or faces[axis],
        center_mm=centre,
        length_mm=length,
        inserted_part="Peg_1",
        **size,
    )
