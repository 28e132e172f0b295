"""The available objects: cuboids and cylinders (mm), the default 41-object scene, scene files."""

from __future__ import annotations

import json
import math
import re
import sys
from collections.abc import Iterator
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from prompt2craft.errors import SceneError
from prompt2craft.plan.models import MAX_DIMENSION_MM, CylinderAxis

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

DEFAULT_SCENE_RESOURCE = "default_scene.toml"
"""The packaged default scene, ``prompt2craft/data/default_scene.toml``."""


def object_key(name: str) -> str:
    """The lookup key of an object name: case-insensitive, ``-`` and spaces equal to ``_``."""
    return re.sub(r"[\s\-]+", "_", name.strip()).lower()


def _check_dimension(value: float) -> float:
    if not math.isfinite(value) or not 0 < value <= MAX_DIMENSION_MM:
        raise ValueError(f"must be finite, > 0 and <= {MAX_DIMENSION_MM:g} mm, got {value}")
    return value


class _SceneObjectBase(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9][A-Za-z0-9_\-. ]*$")


class CuboidObject(_SceneObjectBase):
    """A box with three edge lengths (mm). A part may orient it as any permutation of them."""

    shape: Literal["cuboid"] = "cuboid"
    size_mm: tuple[float, float, float]

    _check = field_validator("size_mm")(lambda cls, v: tuple(_check_dimension(d) for d in v))

    @property
    def dimensions(self) -> tuple[float, ...]:
        """The edge lengths, largest first (mm)."""
        return tuple(sorted(self.size_mm, reverse=True))

    def extents(self, orientation: Any) -> tuple[float, float, float] | None:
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

    _check = field_validator("diameter_mm", "length_mm")(lambda cls, v: _check_dimension(v))

    @property
    def dimensions(self) -> tuple[float, ...]:
        """``(diameter, length)`` in mm."""
        return (self.diameter_mm, self.length_mm)

    def extents(self, orientation: Any) -> tuple[float, float, float] | None:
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
    def _unique_names(cls, objects: tuple[Any, ...]) -> tuple[Any, ...]:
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

    def to_pandas(self) -> Any:
        """The objects as a ``pandas.DataFrame`` (needs pandas installed)."""
        try:
            import pandas as pd
        except ImportError:  # pragma: no cover - depends on the environment
            raise ImportError("Scene.to_pandas() needs pandas: pip install pandas") from None
        return pd.DataFrame(self.to_records())

    def __str__(self) -> str:
        return f"Scene {self.name!r} with {len(self)} objects:\n{self.describe()}"


def load_scene(path: str | Path) -> Scene:
    """Load a scene file (``.toml`` or ``.json``; see ``prompt2craft/data/default_scene.toml``).

    Raises:
        SceneError: the file is missing, not valid TOML/JSON, or an object is malformed; the
            message names the file, the line where it is known, and what is allowed.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise SceneError(f"cannot read scene file {str(path)!r}: {error}") from None
    return parse_scene(text, source=str(path), fmt="json" if path.suffix == ".json" else "toml")


def parse_scene(
    text: str, *, source: str = "<scene>", fmt: Literal["toml", "json"] = "toml"
) -> Scene:
    """Parse a scene from TOML or JSON text; ``source`` names it in error messages."""
    try:
        data = json.loads(text) if fmt == "json" else tomllib.loads(text)
    except (ValueError, tomllib.TOMLDecodeError) as error:
        raise SceneError(f"{source}: not valid {fmt.upper()}: {error}") from None
    if not isinstance(data, dict):
        raise SceneError(
            f"{source}: a scene is a table with an 'objects' list, got {type(data).__name__}"
        )
    try:
        return Scene.model_validate(data)
    except ValidationError as error:
        lines = _object_lines(text)
        raw_objects = data.get("objects")
        objects: list[Any] = raw_objects if isinstance(raw_objects, list) else []
        problems = []
        for item in error.errors():
            loc = item["loc"]
            if len(loc) >= 2 and loc[0] == "objects" and isinstance(loc[1], int):
                index = loc[1]
                entry = objects[index] if index < len(objects) else None
                name = entry.get("name") if isinstance(entry, dict) else None
                field = ".".join(str(p) for p in loc[2:] if p not in ("cuboid", "cylinder"))
                where = f"line {lines[index]}: " if index < len(lines) else ""
                where += f"objects[{index}]" + (f" ({name!r})" if name else "")
                where += f" {field}" if field else ""
            else:
                where = ".".join(str(part) for part in loc) or "scene"
            problems.append(f"  {where}: {item['msg']}")
        allowed = (
            "each object needs a name and shape = 'cuboid' with size_mm = [x, y, z], or "
            "shape = 'cylinder' with diameter_mm and length_mm (mm, > 0)"
        )
        raise SceneError(
            f"{source}: invalid scene:\n" + "\n".join(problems) + f"\n({allowed})"
        ) from None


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
