"""Placement failures: their codes and messages, and the worst one kept per connection."""

from __future__ import annotations

from prompt2craft.model.assembly import AXES, Vec3
from prompt2craft.model.plan import ContactType, CylinderAxis, Modification, Part
from prompt2craft.model.reports import Failure
from prompt2craft.stages.position.placement.constraints import Edge


def _in_hole(part: Part, host: Part, modification: Modification) -> str:
    return f"part '{part.name}' in hole '{modification.name}' of '{host.name}'"


def insert_mismatch(part: Part, host: Part, modification: Modification, part_axis: int) -> Failure:
    """``position.insert_mismatch``: a cylinder inserted across its hole's axis."""
    axis = modification.axis
    where = _in_hole(part, host, modification)
    return Failure(
        code="position.insert_mismatch",
        message=(
            f"{where}: the cylinder '{part.name}' lies along {AXES[part_axis]} "
            f"but the hole runs along {AXES[axis]}; an inserted cylinder must lie "
            f"along its hole. Give '{part.name}' the orientation "
            f"{list(CylinderAxis)[axis].value} or make the hole run along "
            f"{AXES[part_axis]}."
        ),
        location=where,
        details={
            "part": part.name,
            "host": host.name,
            "hole": modification.name,
            "part_axis": AXES[part_axis],
            "hole_axis": AXES[axis],
        },
    )


def hole_breaks_out(
    part: Part,
    host: Part,
    modification: Modification,
    host_size: Vec3,
    diameter: float | None,
    section: tuple[float, float] | None,
    clearance: float,
    wall: float,
) -> Failure:
    """``position.hole_breaks_out``: a hole (``wall`` <= 0 mm thick) that leaves its host."""
    where = _in_hole(part, host, modification)
    return Failure(
        code="position.hole_breaks_out",
        message=(
            f"{where}: the hole ({hole_text(diameter, section)} for '{part.name}' "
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


def hole_text(diameter: float | None, section: tuple[float, float] | None) -> str:
    """A hole's size in words: its diameter, or its section."""
    if diameter is not None:
        return f"diameter {diameter:g} mm"
    assert section is not None
    return f"{section[0]:g} x {section[1]:g} mm"


def slide_failure(edge: Edge, axis: int, missing: float, other: Edge | None = None) -> Failure:
    """A part in a FULL hole that cannot pass through it (or stay in it), along ``axis``;
    ``other`` is the constraint it conflicts with, when one does."""
    part, connection = edge.part, edge.connection
    where = f"part '{part.name}' > connection to '{connection.to_part}'"
    hole = f"hole '{connection.to_modification}' of '{connection.to_part}'"
    if other is None or other is edge:
        conflict = f"'{part.name}' is not through {hole}"
    elif other.connection.contact_type is ContactType.INSERTED:
        conflict = (
            f"no position along {AXES[axis]} lets '{part.name}' pass through {hole} while "
            f"'{other.part.name}' passes through hole '{other.connection.to_modification}' of "
            f"'{other.connection.to_part}'"
        )
    else:
        conflict = (
            f"no position along {AXES[axis]} lets '{part.name}' pass through {hole} while "
            f"'{other.part.name}' keeps its Surface contact with '{other.connection.to_part}'"
        )
    return Failure(
        code="position.inconsistent_cycle",
        message=(
            f"{where}: {conflict}: {missing:.2f} mm are missing along {AXES[axis]}. A part in a "
            f"FULL (through) hole may slide along the hole but must pass through all of it (or "
            f"stay inside it when shorter): use a longer shaft, move the holed parts "
            f"{missing:.2f} mm closer together, or change the other connections."
        ),
        location=where,
        details={
            "part": part.name,
            "to_part": connection.to_part,
            "axis": AXES[axis],
            "disagreement_mm": round(missing, 6),
            "missing_mm": round(missing, 6),
        },
    )


def cycle_failure(edge: Edge, axis: int, error: float) -> Failure:
    """Two exact connections that disagree by ``error`` mm along ``axis``."""
    part, connection = edge.part, edge.connection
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


class Problems:
    """The worst disagreement found for each connection (one failure per connection)."""

    def __init__(self) -> None:
        self.worst: dict[int, tuple[float, int, Failure]] = {}

    def add(self, edge: Edge, size_mm: float, failure: Failure) -> None:
        key = id(edge.connection)
        if key not in self.worst or size_mm > self.worst[key][0]:
            order = self.worst[key][1] if key in self.worst else len(self.worst)
            self.worst[key] = (size_mm, order, failure)

    def failures(self) -> list[Failure]:
        return [failure for _, _, failure in sorted(self.worst.values(), key=lambda w: w[1])]
