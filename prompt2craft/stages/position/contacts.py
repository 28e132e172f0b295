"""The ``contacts.v1`` validator: every declared contact holds in the posed geometry (coal, mm).

Surface connections: the two real shapes (holes cut) are at most ``tolerance_mm`` apart (default
0.05 mm, option ``{"type": "contacts", "tolerance_mm": ...}``), measured with ``coal.distance``; two
cuboids must also meet on a face, not only along an edge or at a corner. Inserted connections:
the inserted part lies in its hole, on the hole's axis and reaching into it along the axis.
A coal query or a kernel call that raises is an ``InternalError``, never a skipped contact.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, ClassVar

from prompt2craft.errors import internal_errors
from prompt2craft.model.assembly import AXES, Assembly, AssemblyConnection, HoleCut, PosedPart
from prompt2craft.model.plan import ContactType
from prompt2craft.model.reports import Failure, StageReport
from prompt2craft.stages.position.kernel import KernelSpec
from prompt2craft.stages.position.shapes import (
    AXIS_WORDS,
    PartShape,
    PartShapes,
    aabb_overlap,
    inside_solid,
    tolerance_option,
    unit_vector,
)
from prompt2craft.stages.validation import ValidationContext, Validator, ValidatorStage, validators

DEFAULT_TOLERANCE_MM = 0.05
"""Largest gap (mm) between two parts that still counts as touching."""

if TYPE_CHECKING:
    from prompt2craft.model.rules import Rule


def distance(
    first: PartShape, second: PartShape, shapes: PartShapes
) -> tuple[float, tuple[float, float, float]]:
    """The gap (mm, 0 when they touch or overlap) between two real shapes, and its direction.

    The direction is a unit vector from ``first`` towards ``second``. A shape buried in a holed
    part's material (no surface crossed, so coal measures to the surface) counts as overlapping.
    """
    import coal

    geometry_a, transform_a = first.geometry
    geometry_b, transform_b = second.geometry
    request = coal.DistanceRequest()
    result = coal.DistanceResult()
    with internal_errors(
        "coal measuring a distance", first.part.name, second.part.name, library="coal"
    ):
        gap = float(
            coal.distance(geometry_a, transform_a, geometry_b, transform_b, request, result)
        )
    direction = unit_vector(result.normal)
    if gap <= 0 or not (first.holed or second.holed):
        return max(gap, 0.0), direction
    # Only gaps are double-checked: a part inside the other's material is not apart from it.
    if not second.holed and inside_solid(first.part, second.part.center_mm):
        return 0.0, direction
    if not first.holed and inside_solid(second.part, first.part.center_mm):
        return 0.0, direction
    if first.holed and second.holed:
        overlap = min(aabb_overlap(first.part, second.part))
        if overlap > 0 and shapes.intersection_volume(first.part, second.part) > 0:
            return 0.0, direction
    return gap, direction


class ContactsCheck(Validator):
    """Declared Surface contacts touch and declared insertions sit in their holes.

    Failures: ``position.contact_gap`` (a Surface pair more than ``tolerance_mm`` apart;
    ``details.gap_mm``), ``position.contact_edge_only`` (two cuboids that meet only along an edge
    or at a corner, so the contact has no area; ``details.overlap_mm``) and
    ``position.insert_outside_hole`` (an Inserted part off its hole's axis, along another axis,
    or not reaching into the hole; ``details.axis_offset_mm``, ``details.along_gap_mm``).
    Measurements: ``surface_contacts``, ``insertions``, ``max_gap_mm``, ``tolerance_mm``.
    Option: ``tolerance_mm`` (``{"type": "contacts", "tolerance_mm": 0.1}``).
    """

    stage: ClassVar[ValidatorStage] = "position"

    def __init__(self, *, tolerance_mm: float = DEFAULT_TOLERANCE_MM) -> None:
        self.tolerance_mm = tolerance_option(tolerance_mm, "contacts")

    def rules(self) -> tuple[Rule, ...]:
        """The contact rules, with this check's tolerance."""
        from prompt2craft.model.rules import Rule

        tolerance = f"{self.tolerance_mm:g} mm"
        return (
            Rule(
                ("position.contact_gap", "position.contact_edge_only"),
                "Surface connections must really touch once placed: at most "
                f"{tolerance} apart (position.contact_gap), and two cuboids must share an "
                "area of their faces, not only an edge or a corner "
                "(position.contact_edge_only).",
            ),
            Rule(
                ("position.insert_outside_hole",),
                "Inserted connections: the part must sit in its hole once placed, its centre on "
                f"the hole's axis (within {tolerance}) and reaching into the hole along the "
                "axis (position.insert_outside_hole).",
            ),
        )

    def check(self, context: ValidationContext) -> StageReport:
        """Check every connection of ``context.assembly``."""
        tolerance = self.tolerance_mm
        if context.assembly is None:
            return StageReport(
                stage="position", warnings=("contacts.v1: no assembly to check (not placed)",)
            )
        return check_contacts(context.assembly, tolerance, context.kernel)


def check_contacts(
    assembly: Assembly, tolerance_mm: float, kernel: KernelSpec = "manifold"
) -> StageReport:
    """The contacts report of an assembly (what ``ContactsCheck.check`` returns).

    Raises:
        InternalError: a contact could not be measured (the kernel or coal failed): never a
            warning that skips it, never a failure.
    """
    shapes = PartShapes(assembly, kernel)
    parts = {part.name: part for part in assembly.parts}
    failures: list[Failure] = []
    warnings: list[str] = []
    counts = {"surface": 0, "inserted": 0}
    max_gap = 0.0
    declared: dict[str, int] = {}
    for connection in assembly.connections:
        index = declared.get(connection.part, 0)
        declared[connection.part] = index + 1
        where = f"part '{connection.part}' > Connections[{index}]"
        part, other = parts.get(connection.part), parts.get(connection.to_part)
        if part is None or other is None:
            missing = connection.part if part is None else connection.to_part
            warnings.append(f"contacts.v1: {where} names no part of the assembly ('{missing}')")
            continue
        if connection.contact_type is ContactType.INSERTED:
            counts["inserted"] += 1
            failure = _insertion(part, other, connection, where, tolerance_mm)
        else:
            counts["surface"] += 1
            gap, failure = _surface(part, other, connection, where, tolerance_mm, shapes)
            max_gap = max(max_gap, gap)
        if failure is not None:
            failures.append(failure)
    measurements = {
        "surface_contacts": counts["surface"],
        "insertions": counts["inserted"],
        "max_gap_mm": round(max_gap, 6),
        "tolerance_mm": tolerance_mm,
    }
    return StageReport(
        stage="position",
        failures=tuple(failures),
        warnings=tuple(warnings),
        measurements=measurements,
    )


def _declared(part: PosedPart, other: PosedPart, connection: AssemblyConnection) -> str:
    face = connection.to_face
    if face is None:
        return f"in Surface contact with '{other.name}'"
    return (
        f"in Surface contact with '{other.name}' (to_face {face.value}: its {face.value} face "
        f"against the {face.opposite.value} face of '{other.name}')"
    )


def _surface(
    part: PosedPart,
    other: PosedPart,
    connection: AssemblyConnection,
    where: str,
    tolerance_mm: float,
    shapes: PartShapes,
) -> tuple[float, Failure | None]:
    """The gap (mm) of a Surface connection and its failure, if any."""
    gap, direction = distance(shapes.get(part), shapes.get(other), shapes)
    overlap = aabb_overlap(part, other)
    details: dict[str, Any] = {
        "part": part.name,
        "to_part": other.name,
        "to_face": connection.to_face.value if connection.to_face is not None else None,
    }
    if gap > tolerance_mm:
        axis = max(range(3), key=lambda i: abs(direction[i]))
        boxes_touch = min(overlap) >= -tolerance_mm
        if boxes_touch:
            hint = _shape_hint(part, other)
        else:
            hint = (
                f" The gap runs along {AXIS_WORDS[axis]}. A Surface connection puts the two "
                f"faces flush against each other: check the other connections of both parts, "
                f"which place them apart."
            )
        message = (
            f"{where}: '{part.name}' is declared {_declared(part, other, connection)}, but the "
            f"two parts do not touch: they are {gap:.2f} mm apart.{hint}"
        )
        details.update(
            gap_mm=round(gap, 6),
            axis=AXES[axis],
            boxes_touch=boxes_touch,
            direction=[round(v, 6) + 0.0 for v in direction],
        )
        return gap, Failure(
            code="position.contact_gap", message=message, location=where, details=details
        )
    if part.axis is None and other.axis is None:
        touching = [i for i in range(3) if overlap[i] <= tolerance_mm]
        if len(touching) >= 2:
            kind = "an edge" if len(touching) == 2 else "a corner"
            spans = [i for i in range(3) if i not in touching]
            along = f" along {AXIS_WORDS[spans[0]]}" if spans else ""
            message = (
                f"{where}: '{part.name}' is declared {_declared(part, other, connection)}, but "
                f"the two parts meet only at {kind}{along}, so the contact has no area. Two faces "
                f"in Surface contact must overlap: choose align_* values that put '{part.name}' "
                f"on '{other.name}', not beside it."
            )
            details.update(
                gap_mm=round(gap, 6),
                overlap_mm={AXES[i]: round(max(overlap[i], 0.0), 6) + 0.0 for i in range(3)},
            )
            return gap, Failure(
                code="position.contact_edge_only", message=message, location=where, details=details
            )
    return gap, None


def _shape_hint(part: PosedPart, other: PosedPart) -> str:
    """Why shapes whose bounding boxes touch may not: curved sides and holes."""
    reasons = []
    cylinders = [p.name for p in (part, other) if p.axis is not None]
    if cylinders:
        reasons.append(
            "a cylinder's curved side reaches its bounding box only along one line, so two "
            "cylinders of different diameters side by side, or a cylinder placed flush with an "
            "edge, leave a gap: align it CENTER, or use parts of the same diameter"
        )
    holed = [p.name for p in (part, other) if p.holes]
    if holed:
        reasons.append(
            f"a hole in {' and '.join(repr(n) for n in holed)} removes the material where the "
            f"faces meet: move the contact (or the hole) so they touch on solid material"
        )
    if not reasons:
        return ""
    return " Their bounding boxes touch but their shapes do not: " + "; ".join(reasons) + "."


def _insertion(
    part: PosedPart,
    host: PosedPart,
    connection: AssemblyConnection,
    where: str,
    tolerance_mm: float,
) -> Failure | None:
    """The failure of an Inserted connection whose part is not in its hole, if any."""
    name = connection.to_modification or ""
    hole = host.hole(name)
    details: dict[str, Any] = {"part": part.name, "host": host.name, "hole": name}
    intro = f"{where}: '{part.name}' is declared Inserted into hole '{name}' of '{host.name}'"
    fix = (
        f" An inserted part must lie along its hole, centred on the hole's axis, and reach into "
        f"it; check the hole's Align_* tokens and the other connections of '{part.name}', which "
        f"may place it elsewhere."
    )
    if hole is None:
        holes = ", ".join(f"'{h.name}'" for h in host.holes) or "none"
        details["reason"] = "no_such_hole"
        return Failure(
            code="position.insert_outside_hole",
            message=f"{intro}, but '{host.name}' has no such hole (its holes: {holes}).{fix}",
            location=where,
            details=details,
        )
    problems = _misplacement(part, hole, tolerance_mm, details)
    if not problems:
        return None
    return Failure(
        code="position.insert_outside_hole",
        message=f"{intro}, but is not in it: {'; '.join(problems)}.{fix}",
        location=where,
        details=details,
    )


def _misplacement(
    part: PosedPart, hole: HoleCut, tolerance_mm: float, details: dict[str, Any]
) -> list[str]:
    """What keeps ``part`` out of ``hole`` (sentences); fills ``details`` with the measures."""
    problems = []
    axis = hole.axis
    if part.axis is not None and part.axis != axis:
        problems.append(
            f"it lies along {AXES[part.axis]} but the hole runs along {AXIS_WORDS[axis]}"
        )
    first, second = hole.cross_axes
    offsets = {AXES[i]: part.center_mm[i] - hole.center_mm[i] for i in (first, second)}
    axis_offset = math.hypot(*offsets.values())
    if axis_offset > tolerance_mm:
        apart = " and ".join(
            f"{abs(value):.2f} mm along {AXIS_WORDS[AXES.index(key)]}"
            for key, value in offsets.items()
            if abs(value) > 1e-9
        )
        problems.append(f"its centre is {axis_offset:.2f} mm off the hole's axis ({apart})")
    hole_low = hole.center_mm[axis] - hole.length_mm / 2
    hole_high = hole.center_mm[axis] + hole.length_mm / 2
    inside = min(part.max_mm[axis], hole_high) - max(part.min_mm[axis], hole_low)
    if inside <= tolerance_mm:
        problems.append(
            f"along the hole's axis {AXIS_WORDS[axis]} it does not reach into the hole "
            f"({max(-inside, 0.0):.2f} mm short of it)"
        )
    details.update(
        part_axis=AXES[part.axis] if part.axis is not None else None,
        hole_axis=AXES[axis],
        axis_offset_mm=round(axis_offset, 6),
        offset_mm={key: round(value, 6) + 0.0 for key, value in offsets.items()},
        along_overlap_mm=round(inside, 6),
        along_gap_mm=round(max(-inside, 0.0), 6),
    )
    return problems


validators.register("contacts.v1", ContactsCheck)
