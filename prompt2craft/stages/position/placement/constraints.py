"""What placement solves: sized holes, and each connection as constraints on two part centres."""

from __future__ import annotations

from dataclasses import dataclass

from prompt2craft.model.assembly import Vec3
from prompt2craft.model.plan import Connection, ContactType, Modification, Part
from prompt2craft.stages.position.placement.frames import NEGATIVE, POSITIVE


@dataclass
class Hole:
    """A hole relative to its part's centre, sized from its inserted part."""

    modification: Modification
    offset: list[float]  # centre of the cut volume relative to the part centre
    length: float
    diameter: float | None
    section: tuple[float, float] | None
    inserted: str


@dataclass(frozen=True)
class Edge:
    """One connection as placement constraints: ``P - Q = offset`` on every axis but
    ``slide_axis``, where ``-slack <= P - Q <= slack`` (a part in a FULL hole can slide).

    ``P`` is the part that declares the connection, ``Q`` its ``to_part`` (centres, mm).
    """

    part: Part
    connection: Connection
    offset: tuple[float, float, float]
    slide_axis: int | None = None
    slack: float = 0.0

    @property
    def names(self) -> tuple[str, str]:
        return self.part.name, self.connection.to_part


def edge_of(
    part: Part,
    connection: Connection,
    extents: dict[str, Vec3],
    holes: dict[tuple[str, str], Hole],
) -> Edge:
    """The constraints of one connection, by the rules of ``docs/template-format.md``."""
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
                slack if align.value in POSITIVE else -slack if align.value in NEGATIVE else 0
            )
        return Edge(part, connection, (offset[0], offset[1], offset[2]))
    hole = holes[(connection.to_part, connection.to_modification or "")]
    offset = list(hole.offset)
    axis = hole.modification.axis
    if hole.modification.full:
        # Along a through hole the part may slide while it still passes through the whole hole
        # (or, when shorter than the hole, stays inside it).
        offset[axis] = 0.0
        return Edge(
            part,
            connection,
            (offset[0], offset[1], offset[2]),
            axis,
            abs(own[axis] - hole.length) / 2,
        )
    # A HALF hole: the part's end on the hole's floor (the host's centre plane), out through
    # the opening.
    offset[axis] = hole.modification.entry_face.sign * own[axis] / 2
    return Edge(part, connection, (offset[0], offset[1], offset[2]))
