"""The craft-plan format (paper, Appendix A) as pydantic models: parts, holes and connections.

Frame and units: X is FRONT(+)/BACK(-), Y is LEFT(+)/RIGHT(-), Z is TOP(+)/BOTTOM(-), millimetres.
The exact placement meaning of every field is in ``docs/template-format.md``.

Field names are accepted in any case and with ``-`` for ``_`` (the paper's preprocessing); enum
values likewise. Models serialise (``by_alias=True``) with the paper's spelling.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Iterator, Mapping, Sequence
from enum import Enum
from typing import Annotated, Any, TypeVar

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    RootModel,
    field_serializer,
    model_validator,
)
from pydantic_core import PydanticCustomError

MAX_DIMENSION_MM = 10_000.0
"""Largest dimension (mm) accepted anywhere in a plan; larger numbers are ``format.bad_number``."""

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_\-. ]{0,63}$"
"""Part and modification names: 1-64 letters, digits, ``_``, ``-``, ``.`` or spaces."""

NULL_TOKENS = frozenset({"", "NONE", "NULL", "N/A", "NA", "-"})
"""Values that mean "not given" for optional fields (after upper-casing)."""


def normalize_token(value: str) -> str:
    """The paper's preprocessing of a key or enum value: trim, upper-case, ``-``/space to ``_``."""
    return re.sub(r"[\s\-]+", "_", value.strip()).upper()


# ----------------------------------------------------------------------------------------- enums


class Face(str, Enum):
    """A face of a part's axis-aligned bounding box (``to_face``)."""

    TOP = "TOP"
    BOTTOM = "BOTTOM"
    RIGHT = "RIGHT"
    LEFT = "LEFT"
    FRONT = "FRONT"
    BACK = "BACK"

    @property
    def axis(self) -> int:
        """Index of the face's normal axis: 0 = X, 1 = Y, 2 = Z."""
        return _FACE_AXIS[self]

    @property
    def sign(self) -> int:
        """+1 for FRONT, LEFT, TOP (the positive side of the axis), -1 otherwise."""
        return 1 if self in (Face.FRONT, Face.LEFT, Face.TOP) else -1

    @property
    def opposite(self) -> Face:
        """The face on the other side of the same axis."""
        return _FACE_OPPOSITE[self]

    @classmethod
    def on(cls, axis: int, sign: int) -> Face:
        """The face on the ``sign`` side (+1 or -1) of ``axis`` (0 = X, 1 = Y, 2 = Z)."""
        return next(face for face in cls if face.axis == axis and face.sign == sign)


_FACE_AXIS = {Face.FRONT: 0, Face.BACK: 0, Face.LEFT: 1, Face.RIGHT: 1, Face.TOP: 2, Face.BOTTOM: 2}
_FACE_OPPOSITE = {
    Face.FRONT: Face.BACK,
    Face.BACK: Face.FRONT,
    Face.LEFT: Face.RIGHT,
    Face.RIGHT: Face.LEFT,
    Face.TOP: Face.BOTTOM,
    Face.BOTTOM: Face.TOP,
}


class AlignX(str, Enum):
    """Where a surface-contact part sits along X: flush with the front or back edge, or centred."""

    FRONT = "FRONT"
    CENTER = "CENTER"
    BACK = "BACK"


class AlignY(str, Enum):
    """Where a surface-contact part sits along Y: flush with the right or left edge, or centred."""

    RIGHT = "RIGHT"
    CENTER = "CENTER"
    LEFT = "LEFT"


class AlignZ(str, Enum):
    """Where a surface-contact part sits along Z: flush with the top or bottom edge, or centred."""

    TOP = "TOP"
    CENTER = "CENTER"
    BOTTOM = "BOTTOM"


class CylinderAxis(str, Enum):
    """Direction of a cylinder's principal axis (``Orientation`` of a cylinder)."""

    FRONT_BACK = "FRONT_BACK"
    LEFT_RIGHT = "LEFT_RIGHT"
    TOP_BOTTOM = "TOP_BOTTOM"

    @property
    def axis(self) -> int:
        """Index of the axis: 0 = X, 1 = Y, 2 = Z."""
        return {"FRONT_BACK": 0, "LEFT_RIGHT": 1, "TOP_BOTTOM": 2}[self.value]

    @classmethod
    def along(cls, axis: int) -> CylinderAxis:
        """The direction along ``axis`` (0 = X, 1 = Y, 2 = Z)."""
        return next(direction for direction in cls if direction.axis == axis)


class ContactType(str, Enum):
    """How a connection is made: face against face, or one part inserted into another's hole."""

    SURFACE = "Surface"
    INSERTED = "Inserted"


class JointType(str, Enum):
    """Whether connected parts are attached (one rigid body) or free, held only by geometry."""

    FIXED = "FIXED"
    NON_FIXED = "NON_FIXED"


class ModificationType(str, Enum):
    """Boolean operations on a part; only holes exist (as in the paper)."""

    HOLE = "HOLE"


class HoleAlignX(str, Enum):
    """A hole's X token: a position (FRONT/CENTER/BACK) or, for a hole along X, its direction."""

    FRONT = "FRONT"
    CENTER = "CENTER"
    BACK = "BACK"
    FRONT_BACK_FULL = "FRONT_BACK_FULL"
    FRONT_BACK_HALF = "FRONT_BACK_HALF"
    BACK_FRONT_HALF = "BACK_FRONT_HALF"


class HoleAlignY(str, Enum):
    """A hole's Y token: a position (RIGHT/CENTER/LEFT) or, for a hole along Y, its direction."""

    RIGHT = "RIGHT"
    CENTER = "CENTER"
    LEFT = "LEFT"
    RIGHT_LEFT_FULL = "RIGHT_LEFT_FULL"
    RIGHT_LEFT_HALF = "RIGHT_LEFT_HALF"
    LEFT_RIGHT_HALF = "LEFT_RIGHT_HALF"


class HoleAlignZ(str, Enum):
    """A hole's Z token: a position (HIGH/CENTER/LOW) or, for a hole along Z, its direction."""

    HIGH = "HIGH"
    CENTER = "CENTER"
    LOW = "LOW"
    HIGH_LOW_FULL = "HIGH_LOW_FULL"
    HIGH_LOW_HALF = "HIGH_LOW_HALF"
    LOW_HIGH_HALF = "LOW_HIGH_HALF"


ENUM_ALIASES: dict[type[Enum], dict[str, str]] = {
    CylinderAxis: {
        "RIGHT_LEFT": "LEFT_RIGHT",
        "BACK_FRONT": "FRONT_BACK",
        "BOTTOM_TOP": "TOP_BOTTOM",
    },
    HoleAlignX: {"BACK_FRONT_FULL": "FRONT_BACK_FULL"},
    HoleAlignY: {"LEFT_RIGHT_FULL": "RIGHT_LEFT_FULL"},
    HoleAlignZ: {"LOW_HIGH_FULL": "HIGH_LOW_FULL"},
    JointType: {"NONFIXED": "NON_FIXED", "NOT_FIXED": "NON_FIXED"},
}
"""Unambiguous alternative spellings, accepted and normalised (documented in template-format.md).

``CENTRE`` is accepted for ``CENTER`` in every enum that has it.
"""

E = TypeVar("E", bound=Enum)


def allowed_values(enum: type[Enum]) -> list[str]:
    """The canonical spellings of an enum's values, in declaration order."""
    return [member.value for member in enum]  # type: ignore[misc]


def parse_enum(enum: type[E], value: Any) -> E:
    """Normalise ``value`` (paper preprocessing + aliases) and return the enum member.

    Raises:
        PydanticCustomError: ``format.bad_enum`` naming the value and the allowed values.
    """
    if isinstance(value, enum):
        return value
    if isinstance(value, str):
        token = normalize_token(value)
        token = ENUM_ALIASES.get(enum, {}).get(token, token)
        if token == "CENTRE":
            token = "CENTER"
        for member in enum:
            if normalize_token(member.value) == token:
                return member
    plain = isinstance(value, str | int | float | bool) or value is None
    shown = value if plain else type(value).__name__
    raise PydanticCustomError(
        "format.bad_enum",
        "'{value}' is not allowed; use one of {allowed}",
        {"value": shown, "allowed": ", ".join(allowed_values(enum))},
    )


def _enum(enum: type[E]) -> Any:
    return Annotated[enum, BeforeValidator(lambda value: parse_enum(enum, value))]


def _optional_enum(enum: type[E]) -> Any:
    def validate(value: Any) -> E | None:
        if _is_null(value):
            return None
        return parse_enum(enum, value)

    return Annotated[enum | None, BeforeValidator(validate)]


def _is_null(value: Any) -> bool:
    return value is None or (isinstance(value, str) and value.strip().upper() in NULL_TOKENS)


def _name(value: Any) -> str:
    if not isinstance(value, str):
        raise PydanticCustomError(
            "format.bad_type", "a name must be a string, got {got}", {"got": type(value).__name__}
        )
    name = value.strip()
    if not re.match(NAME_PATTERN, name):
        raise PydanticCustomError(
            "format.bad_name",
            "'{value}' is not a valid name; use 1-64 letters, digits, '_', '-', '.' or spaces, "
            "starting with a letter or digit, such as 'Leg_1'",
            {"value": value[:80]},
        )
    return name


def _optional_name(value: Any) -> str | None:
    return None if _is_null(value) else _name(value)


Name = Annotated[str, BeforeValidator(_name)]
OptionalName = Annotated[str | None, BeforeValidator(_optional_name)]


def _dimension(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise PydanticCustomError(
            "format.bad_orientation",
            "a cuboid dimension must be a number in mm, got {got}",
            {"got": type(value).__name__},
        )
    try:
        number = float(value)
    except (ValueError, OverflowError):
        raise PydanticCustomError(
            "format.bad_orientation",
            "a cuboid dimension must be a number in mm, got '{value}'",
            {"value": str(value)[:40]},
        ) from None
    if not math.isfinite(number) or not 0 < number <= MAX_DIMENSION_MM:
        raise PydanticCustomError(
            "format.bad_number",
            "dimension {value} mm is out of range; dimensions are finite, > 0 and <= {max} mm",
            {"value": str(value)[:40], "max": f"{MAX_DIMENSION_MM:g}"},
        )
    return number


def _orientation(value: Any) -> CylinderAxis | tuple[float, float, float]:
    if isinstance(value, str | CylinderAxis):
        try:
            return parse_enum(CylinderAxis, value)
        except PydanticCustomError:
            raise PydanticCustomError(
                "format.bad_orientation",
                "orientation '{value}' is not allowed; a cylinder's orientation is one of "
                "FRONT_BACK, LEFT_RIGHT, TOP_BOTTOM and a cuboid's is [dim_x, dim_y, dim_z] in mm",
                {"value": str(value)[:80]},
            ) from None
    if isinstance(value, list | tuple):
        if len(value) != 3:
            raise PydanticCustomError(
                "format.bad_orientation",
                "a cuboid orientation has exactly 3 dimensions [dim_x, dim_y, dim_z], got {n}",
                {"n": len(value)},
            )
        x, y, z = (_dimension(item) for item in value)
        return (x, y, z)
    raise PydanticCustomError(
        "format.bad_orientation",
        "orientation must be [dim_x, dim_y, dim_z] (cuboid) or one of FRONT_BACK, LEFT_RIGHT, "
        "TOP_BOTTOM (cylinder), got {got}",
        {"got": type(value).__name__},
    )


Orientation = Annotated[CylinderAxis | tuple[float, float, float], BeforeValidator(_orientation)]
"""A cuboid's ``[dim_x, dim_y, dim_z]`` (mm, a permutation of its object's dimensions) or a
cylinder's axis direction."""


def _bool(value: Any) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and normalize_token(value) in ("TRUE", "FALSE"):
        return normalize_token(value) == "TRUE"
    raise PydanticCustomError(
        "format.bad_type", "expected true or false, got '{value}'", {"value": str(value)[:40]}
    )


Flag = Annotated[bool, BeforeValidator(_bool)]


# ----------------------------------------------------------------------------------------- models


class _PlanModel(BaseModel):
    """Shared config: frozen, unknown keys rejected, keys normalised as the paper preprocesses."""

    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True)

    @model_validator(mode="before")
    @classmethod
    def _normalize_keys(cls, data: Any) -> Any:
        if not isinstance(data, Mapping):
            return data
        fields = cls.model_fields.items()
        by_token = {normalize_token(field.alias or name): name for name, field in fields}
        normalized: dict[str, Any] = {}
        for key, value in data.items():
            target = by_token.get(normalize_token(key), key) if isinstance(key, str) else key
            normalized[target] = value
        return normalized


class Modification(_PlanModel):
    """A HOLE cut through (FULL) or half-way into (HALF) a part.

    Exactly one of ``align_x/y/z`` is a direction token (``*_FULL`` / ``*_HALF``, on its own axis);
    the other two are position tokens that place the hole's axis on the part's cross-section.
    """

    name: Name = Field(alias="Name", description="Unique within the part, e.g. 'Hole_1'.")
    type: _enum(ModificationType) = Field(  # type: ignore[valid-type]
        default=ModificationType.HOLE, alias="Type", description="Only HOLE exists."
    )
    align_x: _enum(HoleAlignX) = Field(alias="Align_x")  # type: ignore[valid-type]
    align_y: _enum(HoleAlignY) = Field(alias="Align_y")  # type: ignore[valid-type]
    align_z: _enum(HoleAlignZ) = Field(alias="Align_z")  # type: ignore[valid-type]

    @model_validator(mode="after")
    def _one_direction(self) -> Modification:
        directions = [
            axis for axis, token in zip("xyz", self._tokens, strict=True) if "_" in token.value
        ]
        if len(directions) != 1:
            raise PydanticCustomError(
                "format.bad_modification",
                "a hole runs along exactly one axis: exactly one of Align_x/Align_y/Align_z must "
                "be a direction token (e.g. Align_z = HIGH_LOW_FULL) and the other two positions "
                "(FRONT/CENTER/BACK, RIGHT/CENTER/LEFT, HIGH/CENTER/LOW); got {got}",
                {
                    "got": ", ".join(
                        f"Align_{a}={t.value}" for a, t in zip("xyz", self._tokens, strict=True)
                    )
                },
            )
        return self

    @property
    def _tokens(self) -> tuple[Enum, Enum, Enum]:
        return (self.align_x, self.align_y, self.align_z)

    @property
    def axis(self) -> int:
        """Index of the hole's axis: 0 = X, 1 = Y, 2 = Z."""
        return next(i for i, token in enumerate(self._tokens) if "_" in token.value)

    @property
    def full(self) -> bool:
        """True for a through hole (``*_FULL``), False for a blind half-depth hole (``*_HALF``)."""
        return self._tokens[self.axis].value.endswith("_FULL")

    @property
    def entry_face(self) -> Face:
        """The face the hole opens on (a FULL hole opens on both: this is the first one named)."""
        first = self._tokens[self.axis].value.split("_")[0]
        return {"HIGH": Face.TOP, "LOW": Face.BOTTOM}.get(first) or Face(first)

    def position(self, axis: int) -> str:
        """The position token (e.g. ``FRONT``, ``CENTER``, ``LOW``) on one of the two cross axes."""
        if axis == self.axis:
            raise ValueError(f"axis {axis} is the hole's own axis; it has no position token")
        return self._tokens[axis].value


class Connection(_PlanModel):
    """A connection of the part that declares it (P) to ``to_part`` (Q).

    Surface: P's face ``to_face`` touches Q's opposite face; the two ``align_*`` values tangential
    to that face say where P sits on Q (flush with an edge, or centred). The ``align_*`` on the
    face's normal axis is implied by the contact and may be omitted.
    Inserted: P passes into Q's hole ``to_modification``, coaxial with it.
    """

    to_part: Name = Field(description="Name of the part this part connects to.")
    contact_type: _enum(ContactType)  # type: ignore[valid-type]
    type: _enum(JointType) = Field(  # type: ignore[valid-type]
        description="FIXED: attached, one rigid body. NON_FIXED: free, held only by geometry."
    )
    to_face: _optional_enum(Face) = None  # type: ignore[valid-type]
    align_x: _optional_enum(AlignX) = None  # type: ignore[valid-type]
    align_y: _optional_enum(AlignY) = None  # type: ignore[valid-type]
    align_z: _optional_enum(AlignZ) = None  # type: ignore[valid-type]
    to_modification: OptionalName = None

    @model_validator(mode="after")
    def _fields_for_contact_type(self) -> Connection:
        if self.contact_type is ContactType.SURFACE:
            missing = [] if self.to_face is not None else ["to_face"]
            if self.to_face is not None:
                missing += [
                    f"align_{axis}"
                    for index, axis in enumerate("xyz")
                    if index != self.to_face.axis and self.alignments[index] is None
                ]
            if missing:
                raise PydanticCustomError(
                    "format.missing_field",
                    "a Surface connection needs {missing} (to_face: TOP/BOTTOM/RIGHT/LEFT/FRONT/"
                    "BACK; the two align_* values along the face)",
                    {"missing": " and ".join(missing)},
                )
        elif self.to_modification is None:
            raise PydanticCustomError(
                "format.missing_field",
                "an Inserted connection needs to_modification: the name of the HOLE on "
                "'{to_part}' that this part goes into",
                {"to_part": self.to_part},
            )
        return self

    @property
    def alignments(self) -> tuple[AlignX | None, AlignY | None, AlignZ | None]:
        """``(align_x, align_y, align_z)``."""
        return (self.align_x, self.align_y, self.align_z)

    @property
    def fixed(self) -> bool:
        """True for a FIXED connection."""
        return self.type is JointType.FIXED


class Part(_PlanModel):
    """One part of a craft: a scene object, its orientation, holes, connections and role."""

    name: Name = Field(alias="Name", description="Part type + '_' + numeral, e.g. 'Leg_1'.")
    available_obj: Name = Field(alias="Available_obj", description="A scene object's name.")
    orientation: Orientation = Field(alias="Orientation")
    modifications: tuple[Modification, ...] = Field(default=(), alias="Modifications")
    connections: tuple[Connection, ...] = Field(default=(), alias="Connections")
    exec_function: Flag = Field(
        default=False, description="True for the parts that perform the target function."
    )

    @field_serializer("orientation")
    def _compact_orientation(self, orientation: Any) -> Any:
        if isinstance(orientation, CylinderAxis):
            return orientation.value
        return [compact_number(d) for d in orientation]

    @property
    def part_type(self) -> str:
        """The name without its trailing numeral: ``'Leg_1'`` -> ``'Leg'``."""
        return re.sub(r"[_\- ]*\d+$", "", self.name) or self.name

    def modification(self, name: str) -> Modification | None:
        """The modification of that name, or None."""
        return next((mod for mod in self.modifications if mod.name == name), None)


class CraftPlan(RootModel[tuple[Part, ...]]):
    """A craft: the list of parts, exactly as the LLM writes it (a JSON array).

    ``CraftPlan.model_validate(parts)`` validates one structure; ``prompt2craft.parse_plan`` also
    extracts the JSON from raw text and runs the cross-part checks against a scene.
    """

    model_config = ConfigDict(frozen=True)

    @property
    def parts(self) -> tuple[Part, ...]:
        """The parts, in the order written."""
        return self.root

    @property
    def names(self) -> list[str]:
        """The part names, in order."""
        return [part.name for part in self.root]

    @property
    def function_parts(self) -> list[Part]:
        """The parts with ``exec_function`` set."""
        return [part for part in self.root if part.exec_function]

    def part(self, name: str) -> Part:
        """The part of that name.

        Raises:
            KeyError: naming the parts that exist.
        """
        for part in self.root:
            if part.name == name:
                return part
        raise KeyError(f"no part named {name!r}; parts are: {', '.join(self.names)}")

    def edges(self) -> Iterator[tuple[Part, Connection]]:
        """Every declared connection with the part that declares it."""
        for part in self.root:
            for connection in part.connections:
                yield part, connection

    def degree(self, name: str) -> int:
        """Number of connections naming the part, declared by it or by another part."""
        return sum(
            (part.name == name) + (connection.to_part == name) for part, connection in self.edges()
        )

    def to_json(self, indent: int | None = 2) -> str:
        """The plan as the paper's JSON (a list of parts, paper field spelling, no null fields).

        With ``indent``, one field per line and one hole or connection per line, as in the
        shipped templates; ``indent=None`` gives a single line.
        """
        parts = self.model_dump(mode="json", by_alias=True, exclude_none=True)
        if indent is None:
            return json.dumps(parts)
        return plan_json_text(parts, indent)

    def __len__(self) -> int:
        return len(self.root)

    def __iter__(self) -> Iterator[Part]:  # type: ignore[override]
        return iter(self.root)

    def __str__(self) -> str:
        lines = [f"CraftPlan with {len(self)} parts:"]
        for part in self.root:
            flag = "  [function]" if part.exec_function else ""
            orientation = (
                part.orientation.value
                if isinstance(part.orientation, CylinderAxis)
                else "x".join(f"{d:g}" for d in part.orientation)
            )
            lines.append(f"  {part.name}: {part.available_obj} ({orientation}){flag}")
            for connection in part.connections:
                where = (
                    f"face {connection.to_face.value}"
                    if connection.to_face is not None
                    else f"hole {connection.to_modification}"
                )
                lines.append(
                    f"    -> {connection.to_part} ({connection.contact_type.value}, "
                    f"{connection.type.value}, {where})"
                )
        return "\n".join(lines)


def compact_number(value: float) -> float:
    """A dimension as the templates write it: ``120.0`` -> ``120`` (whole mm as integers)."""
    return int(value) if float(value).is_integer() else value


def plan_json_text(
    parts: Iterable[Mapping[str, Any] | Sequence[tuple[str, Any]]], indent: int = 2
) -> str:
    """Paper-JSON parts in the layout of ``CraftPlan.to_json()``: one field per line, one hole or
    connection per line. A part may be given as ``(key, value)`` pairs (a key may repeat)."""
    pad, inner = " " * indent, " " * (2 * indent)
    blocks = []
    for part in parts:
        fields = []
        for key, value in part.items() if isinstance(part, Mapping) else part:
            if isinstance(value, list) and value and isinstance(value[0], dict):
                items = ",\n".join(f"{inner}{pad}{json.dumps(item)}" for item in value)
                fields.append(f"{inner}{json.dumps(key)}: [\n{items}\n{inner}]")
            else:
                fields.append(f"{inner}{json.dumps(key)}: {json.dumps(value)}")
        blocks.append(f"{pad}{{\n" + ",\n".join(fields) + f"\n{pad}}}")
    return "[\n" + ",\n".join(blocks) + "\n]"


def plan_json_schema() -> dict[str, Any]:
    """The JSON Schema of the plan format (what the LLM must output), paper field spelling."""
    return CraftPlan.model_json_schema(by_alias=True)
