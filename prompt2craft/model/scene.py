"""The available objects: cuboids and cylinders (mm), the default 41-object scene, scene files."""

from __future__ import annotations

import json
import math
import numbers
import re
import tomllib
from collections.abc import Iterator, Sequence
from functools import lru_cache
from importlib import resources
from itertools import accumulate
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from prompt2craft.errors import SceneError
from prompt2craft.files import MiB, read_bounded
from prompt2craft.model.plan import MAX_DIMENSION_MM, CylinderAxis

if TYPE_CHECKING:
    import pandas as pd

DEFAULT_SCENE_RESOURCE = "default_scene.toml"
"""The packaged default scene, ``prompt2craft/data/default_scene.toml``."""

MAX_SCENE_FILE_BYTES = 4 * MiB
"""Largest scene file (or text) read; the size is checked before a byte is read."""

MAX_SCENE_DEPTH = 32
"""Deepest nesting of ``[``/``{`` and longest dotted TOML key (``a.b.c``: 3) in a scene file,
checked by a scan before the TOML/JSON parser runs (a scene needs 4 and 1)."""

MAX_SCENE_OBJECTS = 10_000
"""Most objects in a scene (counted before parsing, from the tables that could hold one)."""

MIN_DIMENSION_MM = 0.001
"""Smallest size of an object (mm): one micrometre."""

_ALLOWED = (
    "each object needs a name and shape = 'cuboid' with size_mm = [x, y, z], or "
    "shape = 'cylinder' with diameter_mm and length_mm (numbers in mm, from "
    f"{MIN_DIMENSION_MM:g} to {MAX_DIMENSION_MM:g})"
)


def object_key(name: str) -> str:
    """The lookup key of an object name: case-insensitive, ``-`` and spaces equal to ``_``."""
    return re.sub(r"[\s\-]+", "_", name.strip()).lower()


def _check_dimension(value: float) -> float:
    if not math.isfinite(value) or not MIN_DIMENSION_MM <= value <= MAX_DIMENSION_MM:
        raise ValueError(
            f"must be finite, > 0 and from {MIN_DIMENSION_MM:g} mm (1 micrometre) to "
            f"{MAX_DIMENSION_MM:g} mm, got {value}"
        )
    return value


def _number(value: object, field: str) -> object:
    """A size as given, refused unless it is a real number (``true`` is not 1 mm, "10" is not
    10 mm)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        shown = json.dumps(value) if isinstance(value, bool | str) else repr(value)
        raise ValueError(f"{field} must be a number (mm), got {shown[:40]}")
    return value


def _numbers(value: object) -> object:
    if isinstance(value, list | tuple):
        return tuple(_number(d, f"size_mm[{i}]") for i, d in enumerate(value))
    return value


class _SceneObjectBase(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9][A-Za-z0-9_\-. ]*$")


class CuboidObject(_SceneObjectBase):
    """A box with three edge lengths (mm). A part may orient it as any permutation of them."""

    shape: Literal["cuboid"] = "cuboid"
    size_mm: tuple[float, float, float]

    _numeric = field_validator("size_mm", mode="before")(lambda cls, v: _numbers(v))
    _check = field_validator("size_mm")(lambda cls, v: tuple(_check_dimension(d) for d in v))

    @property
    def dimensions(self) -> tuple[float, ...]:
        """The edge lengths, largest first (mm)."""
        return tuple(sorted(self.size_mm, reverse=True))

    def extents(
        self, orientation: CylinderAxis | str | Sequence[float]
    ) -> tuple[float, float, float] | None:
        """The (x, y, z) extents (mm) of this object placed with ``orientation``, or None if the
        orientation is not a permutation of its dimensions (within 1e-6 mm)."""
        if isinstance(orientation, CylinderAxis | str) or len(orientation) != 3:
            return None
        given = sorted(float(d) for d in orientation)
        if all(abs(a - b) <= 1e-6 for a, b in zip(given, sorted(self.size_mm), strict=True)):
            x, y, z = (float(d) for d in orientation)
            return (x, y, z)
        return None

    def describe(self) -> str:
        """One line for the prompt."""
        a, b, c = (f"{d:g}" for d in self.size_mm)
        return f"{self.name}: cuboid, {a} x {b} x {c} mm"


class CylinderObject(_SceneObjectBase):
    """A solid cylinder with a diameter and a length along its axis (mm)."""

    shape: Literal["cylinder"] = "cylinder"
    diameter_mm: float
    length_mm: float

    _numeric = field_validator("diameter_mm", "length_mm", mode="before")(
        lambda cls, v, info: _number(v, info.field_name)
    )
    _check = field_validator("diameter_mm", "length_mm")(lambda cls, v: _check_dimension(v))

    @property
    def dimensions(self) -> tuple[float, ...]:
        """``(diameter, length)`` in mm."""
        return (self.diameter_mm, self.length_mm)

    def extents(
        self, orientation: CylinderAxis | str | Sequence[float]
    ) -> tuple[float, float, float] | None:
        """The (x, y, z) bounding-box extents (mm) with the axis along ``orientation``, or None if
        the orientation is not a cylinder axis."""
        if not isinstance(orientation, CylinderAxis):
            return None
        extents = [self.diameter_mm] * 3
        extents[orientation.axis] = self.length_mm
        return (extents[0], extents[1], extents[2])

    def describe(self) -> str:
        """One line for the prompt."""
        return (
            f"{self.name}: cylinder, diameter {self.diameter_mm:g} mm, length {self.length_mm:g} mm"
        )


SceneObject = Annotated[CuboidObject | CylinderObject, Field(discriminator="shape")]
"""An available object: a ``CuboidObject`` or a ``CylinderObject``."""


class Scene(BaseModel):
    """The available object types (unlimited quantity of each).

    Look objects up with ``scene[name]`` or ``scene.get(name)``: names match case-insensitively and
    with ``-``/space equal to ``_``.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = "custom"
    description: str = ""
    units: Literal["mm"] = "mm"
    objects: tuple[SceneObject, ...] = Field(min_length=1)

    @field_validator("objects")
    @classmethod
    def _unique_names(
        cls, objects: tuple[CuboidObject | CylinderObject, ...]
    ) -> tuple[CuboidObject | CylinderObject, ...]:
        seen: dict[str, str] = {}
        for obj in objects:
            key = object_key(obj.name)
            if key in seen:
                raise ValueError(
                    f"object names must be unique (ignoring case, '-' and '_'): {obj.name!r} "
                    f"repeats {seen[key]!r}"
                )
            seen[key] = obj.name
        return objects

    def get(self, name: str) -> CuboidObject | CylinderObject | None:
        """The object of that name (case-insensitive, ``-`` = ``_``), or None."""
        return self._index().get(object_key(name))

    def __getitem__(self, name: str) -> CuboidObject | CylinderObject:
        obj = self.get(name)
        if obj is None:
            raise KeyError(f"no object {name!r} in scene {self.name!r}")
        return obj

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and self.get(name) is not None

    def __iter__(self) -> Iterator[CuboidObject | CylinderObject]:  # type: ignore[override]
        return iter(self.objects)

    def __len__(self) -> int:
        return len(self.objects)

    @property
    def names(self) -> list[str]:
        """The object names, in file order."""
        return [obj.name for obj in self.objects]

    def _index(self) -> dict[str, CuboidObject | CylinderObject]:
        index = self.__dict__.get("_index_cache")
        if index is None:
            index = {object_key(obj.name): obj for obj in self.objects}
            object.__setattr__(self, "_index_cache", index)  # frozen model: cache outside fields
        return index

    def describe(self) -> str:
        """The objects as prompt text, one per line."""
        return "\n".join(f"- {obj.describe()}" for obj in self.objects)

    def to_records(self) -> list[dict[str, Any]]:
        """One flat dict per object (name, shape, dims in mm), for tables."""
        records: list[dict[str, Any]] = []
        for obj in self.objects:
            if isinstance(obj, CuboidObject):
                x, y, z = obj.size_mm
                records.append({"name": obj.name, "shape": "cuboid", "size_mm": [x, y, z]})
            else:
                records.append(
                    {
                        "name": obj.name,
                        "shape": "cylinder",
                        "diameter_mm": obj.diameter_mm,
                        "length_mm": obj.length_mm,
                    }
                )
        return records

    def to_pandas(self) -> pd.DataFrame:
        """The objects as a ``pandas.DataFrame`` (pandas is imported only here)."""
        import pandas as pd  # a dependency, imported only here

        return pd.DataFrame(self.to_records())

    def __str__(self) -> str:
        return f"Scene {self.name!r} with {len(self)} objects:\n{self.describe()}"


def load_scene(path: str | Path) -> Scene:
    """Load a scene file (``.toml`` or ``.json``; see ``prompt2craft/data/default_scene.toml``).

    Scene files are untrusted input: at most ``MAX_SCENE_FILE_BYTES`` (checked before reading;
    a FIFO or device is refused without blocking), nested at most ``MAX_SCENE_DEPTH`` deep, at
    most ``MAX_SCENE_OBJECTS`` objects, sizes real numbers from ``MIN_DIMENSION_MM`` to
    ``MAX_DIMENSION_MM``.

    Raises:
        SceneError: the file is missing, not a regular file, too large, not valid UTF-8
            TOML/JSON, too deep, or an object is malformed; the message names the file, the
            line where it is known, and what is allowed.
    """
    path = Path(path)
    data = read_bounded(path, MAX_SCENE_FILE_BYTES, "scene file", error=SceneError)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise SceneError(
            f"cannot read scene file {str(path)!r}: it is not UTF-8 text ({error}); a scene is "
            f"a TOML or JSON file"
        ) from None
    return parse_scene(text, source=str(path), fmt="json" if path.suffix == ".json" else "toml")


def parse_scene(
    text: str, *, source: str = "<scene>", fmt: Literal["toml", "json"] = "toml"
) -> Scene:
    """Parse a scene from TOML or JSON text; ``source`` names it in error messages.

    The text is bounded before it is parsed (see ``load_scene``): its size, its nesting depth
    and dotted-key length (a cheap scan, so hostile nesting never reaches the recursive
    parsers) and the number of tables that could be objects.

    Raises:
        SceneError: naming ``source``, the line where it is known, and what is allowed.
    """
    if len(text) > MAX_SCENE_FILE_BYTES:
        raise SceneError(
            f"{source}: the scene is {len(text):,} characters, more than the limit of "
            f"{MAX_SCENE_FILE_BYTES:,}"
        )
    _prescan(text, source, fmt)
    try:
        data = json.loads(text) if fmt == "json" else tomllib.loads(text)
    except (ValueError, tomllib.TOMLDecodeError) as error:
        raise SceneError(f"{source}: not valid {fmt.upper()}: {error}") from None
    except RecursionError:  # pragma: no cover - the scan refuses such nesting first
        raise SceneError(f"{source}: nested too deeply to be a scene ({_ALLOWED})") from None
    if not isinstance(data, dict):
        raise SceneError(
            f"{source}: a scene is a table with an 'objects' list, got {type(data).__name__}"
        )
    raw_objects = data.get("objects")
    if isinstance(raw_objects, list) and len(raw_objects) > MAX_SCENE_OBJECTS:
        raise SceneError(
            f"{source}: {len(raw_objects):,} objects, more than the limit of "
            f"{MAX_SCENE_OBJECTS:,} per scene"
        )
    try:
        return Scene.model_validate(data)
    except RecursionError:  # pragma: no cover - the scan refuses such nesting first
        raise SceneError(f"{source}: nested too deeply to be a scene ({_ALLOWED})") from None
    except ValidationError as error:
        lines = _object_lines(text)
        objects: list[Any] = raw_objects if isinstance(raw_objects, list) else []
        problems = []
        items = error.errors()
        if any(len(item["loc"]) >= 2 for item in items):  # pydantic adds "objects: too short"
            items = [
                i for i in items if not (i["loc"] == ("objects",) and i["type"] == "too_short")
            ]
        for item in items[:50]:
            loc = item["loc"]
            if len(loc) >= 2 and loc[0] == "objects" and isinstance(loc[1], int):
                index = loc[1]
                entry = objects[index] if index < len(objects) else None
                name = entry.get("name") if isinstance(entry, dict) else None
                field = ".".join(str(p) for p in loc[2:] if p not in ("cuboid", "cylinder"))
                where = f"line {lines[index]}: " if index < len(lines) else ""
                where += f"objects[{index}]" + (f" ({name!r})" if isinstance(name, str) else "")
                where += f" {field}" if field else ""
            else:
                where = ".".join(str(part) for part in loc) or "scene"
            problems.append(f"  {where}: {item['msg']}")
        if len(items) > 50:
            problems.append(f"  ... and {len(items) - 50} more")
        raise SceneError(
            f"{source}: invalid scene:\n" + "\n".join(problems) + f"\n({_ALLOWED})"
        ) from None


# Strings and comments, blanked (newlines kept) before the structure scan: brackets or dots
# inside them are text, not nesting.
_TOML_TEXT = re.compile(
    r'"""[\s\S]*?"""|\'\'\'[\s\S]*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*'
)
_JSON_TEXT = re.compile(r'"(?:[^"\\\n]|\\.)*"')
_NOT_NEWLINE = re.compile(r"[^\n]")
_DOTTED = re.compile(r"[^\n=,{}\[\].]*\.[^\n=,{}\[\]]*")  # a key or value with a dot
_NOT_BRACKET = re.compile(r"[^\[\]{}]+")
_STEP = {"[": 1, "{": 1, "]": -1, "}": -1}


def _prescan(text: str, source: str, fmt: str) -> None:
    """Refuse nesting deeper than ``MAX_SCENE_DEPTH`` (brackets, or a dotted TOML key) and more
    tables than ``MAX_SCENE_OBJECTS`` before the recursive parsers see the text."""
    pattern = _JSON_TEXT if fmt == "json" else _TOML_TEXT
    bare = pattern.sub(lambda match: _NOT_NEWLINE.sub("s", match.group()), text)

    def line_at(position: int) -> int:
        return bare.count("\n", 0, position) + 1

    brackets = _NOT_BRACKET.sub("", bare)
    if max(accumulate(map(_STEP.__getitem__, brackets)), default=0) > MAX_SCENE_DEPTH:
        depth = 0  # find the line (slow, only on the way to the error)
        for match in re.finditer(r"[\[\]{}]", bare):
            depth += _STEP[match.group()]
            if depth > MAX_SCENE_DEPTH:
                raise SceneError(
                    f"{source}: line {line_at(match.start())}: nested more than "
                    f"{MAX_SCENE_DEPTH} levels deep ('[' and '{{'); a scene needs 4 ({_ALLOWED})"
                )
    if fmt != "json" and bare.count(".") >= MAX_SCENE_DEPTH:
        for match in _DOTTED.finditer(bare):
            if match.group().count(".") >= MAX_SCENE_DEPTH:
                raise SceneError(
                    f"{source}: line {line_at(match.start())}: a dotted key of more than "
                    f"{MAX_SCENE_DEPTH} parts (a.b.c...); scene keys are plain names "
                    f"({_ALLOWED})"
                )
    tables = bare.count("{") + len(re.findall(r"^[ \t]*\[\[", bare, flags=re.MULTILINE))
    if tables > MAX_SCENE_OBJECTS + 1:
        raise SceneError(
            f"{source}: {tables:,} tables, more than the limit of {MAX_SCENE_OBJECTS:,} "
            f"objects per scene"
        )


def _object_lines(text: str) -> list[int]:
    """1-based line numbers where each entry of ``objects`` starts (TOML tables or inline/JSON)."""
    lines = text.splitlines()
    headers = [i + 1 for i, line in enumerate(lines) if line.strip().startswith("[[objects]]")]
    if headers:
        return headers
    start = next(
        (i for i, line in enumerate(lines) if re.match(r"\s*[\"']?objects[\"']?\s*[=:]", line)), 0
    )
    return [
        i + 1
        for i, line in enumerate(lines)
        if i >= start and re.search(r"[\"']?name[\"']?\s*[=:]", line)
    ]


@lru_cache(maxsize=1)
def default_scene() -> Scene:
    """The packaged default scene: 41 object types, 10-250 mm (cached; scenes are immutable)."""
    text = (resources.files("prompt2craft") / "data" / DEFAULT_SCENE_RESOURCE).read_text("utf-8")
    return parse_scene(text, source=f"prompt2craft/data/{DEFAULT_SCENE_RESOURCE}")
