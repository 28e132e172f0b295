"""The template planner's seeded variations of a template, made of the plan-edit vocabulary.

Each kind (``VARIATION_RATES``) draws one edit from a numpy Generator: the parts reordered, a
Surface connection declared on the other part, an object swapped for a similar one, an
``align_*`` token or an orientation changed, a field dropped or written twice, a part repeated.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from prompt2craft.model.edits import (
    ALIGN_TOKENS,
    CYLINDER_AXES,
    FACE_AXIS,
    OPPOSITE_FACE,
    DropField,
    FlipConnection,
    PlanEdit,
    PlanParts,
    ReorderParts,
    RepeatPart,
    SetAlign,
    SetOrientation,
    SwapObject,
    align_key,
    next_free_name,
    plan_parts,
)
from prompt2craft.model.plan import compact_number, plan_json_text

SIMILAR_SIZE = 0.3
"""An object swap picks a scene object of the same kind whose every dimension is within this
relative difference (``|a - b| / max(a, b)``) of the original's."""

VARIATION_RATES: dict[str, float] = {
    "reorder": 0.4,
    "flip": 0.4,
    "swap": 0.5,
    "align": 0.45,
    "orientation": 0.3,
    "field": 0.2,
}
"""Per kind of variation, its probability per answer at temperature ``t`` is
``min(1, rate * t)``; at ``t > 0`` an answer always has at least one variation."""


@dataclass(frozen=True)
class Variation:
    """One proposal of the template planner.

    Attributes:
        plan_json: The plan's JSON text (may be invalid on purpose at temperature > 0).
        changes: What was changed from the template, one line each (empty at temperature 0).
    """

    plan_json: str
    changes: tuple[str, ...] = ()


Repeated = list[tuple[int, str, Any]]
"""Fields written twice: (part index, key, value), added when the plan is written out."""


def vary(template: Any, rng: Any, temperature: float) -> Variation:
    """Apply seeded variations to a template plan; at least one, more as temperature grows."""
    from prompt2craft.model.scene import default_scene

    scene = default_scene()
    parts = plan_parts(template)
    kinds = list(VARIATION_RATES)
    draws = rng.random(len(kinds))
    limits = [min(1.0, VARIATION_RATES[kind] * temperature) for kind in kinds]
    chosen = [kind for kind, draw, limit in zip(kinds, draws, limits, strict=True) if draw < limit]
    changes: list[str] = []
    repeated: Repeated = []

    def apply(kind: str) -> None:
        nonlocal parts
        if kind == "reorder":
            drawn = _reorder(parts, rng)
        elif kind == "flip":
            drawn = _flip_declaration(parts, rng)
        elif kind == "swap":
            drawn = _swap_object(parts, rng, scene)
        elif kind == "align":
            drawn = _change_align(parts, rng)
        elif kind == "orientation":
            drawn = _change_orientation(parts, rng)
        else:
            drawn = _drop_or_duplicate(parts, rng, repeated)
        if drawn is not None:
            edits, change = drawn
            for edit in edits:
                parts = edit.apply(parts)
            changes.append(change)

    for kind in chosen:
        apply(kind)
    if not changes:  # at least one variation: try the kinds in a random, rate-weighted order
        weights = [VARIATION_RATES[kind] for kind in kinds]
        total = sum(weights)
        order = rng.choice(
            len(kinds), size=len(kinds), replace=False, p=[w / total for w in weights]
        )
        for position in order:
            apply(kinds[int(position)])
            if changes:
                break
    return Variation(_format_parts(parts, repeated), tuple(changes))


Drawn = tuple[Sequence[PlanEdit], str] | None
"""The edits drawn and the change in words, or None when the plan offers nothing to vary."""


def _reorder(parts: PlanParts, rng: Any) -> Drawn:
    """Write the parts in another order (placement does not depend on it)."""
    if len(parts) < 2:
        return None
    order = list(range(len(parts)))
    while order == sorted(order):
        order = [int(i) for i in rng.permutation(len(parts))]
    edit = ReorderParts.of(parts, order)
    return [edit], edit.describe()


def _flip_declaration(parts: PlanParts, rng: Any) -> Drawn:
    """Declare one Surface connection on the other part (opposite face, same align values)."""
    index = {part["Name"]: i for i, part in enumerate(parts)}
    candidates = []
    for i, part in enumerate(parts):
        for j, connection in enumerate(part.get("Connections", [])):
            target = index.get(connection.get("to_part"))
            if connection.get("contact_type") != "Surface" or target is None:
                continue
            if connection.get("to_face") not in OPPOSITE_FACE:
                continue
            if any(c.get("to_part") == part["Name"] for c in parts[target].get("Connections", [])):
                continue
            candidates.append((i, j, target))
    if not candidates:
        return None
    i, j, target = candidates[int(rng.integers(len(candidates)))]
    edit = FlipConnection(parts[i]["Name"], j, parts[target]["Name"])
    return [edit], edit.describe()


def _similar(original: Any, other: Any) -> bool:
    if other.shape != original.shape or other.name == original.name:
        return False
    if original.shape == "cuboid":
        pairs = zip(sorted(original.size_mm), sorted(other.size_mm), strict=True)
    else:
        pairs = zip(original.dimensions, other.dimensions, strict=True)
    return all(abs(a - b) / max(a, b) <= SIMILAR_SIZE for a, b in pairs)


def _swap_object(parts: PlanParts, rng: Any, scene: Any) -> Drawn:
    """Swap an object for a similar one: in every part using it (3 in 4) or in one part."""
    options: list[tuple[str, list[Any]]] = []
    for name in sorted({part["Available_obj"] for part in parts}):
        original = scene.get(name)
        if original is None:
            continue
        similar = [obj for obj in scene if _similar(original, obj)]
        if similar:
            options.append((name, similar))
    if not options:
        return None
    name, similar = options[int(rng.integers(len(options)))]
    new = similar[int(rng.integers(len(similar)))]
    users = [i for i, part in enumerate(parts) if part["Available_obj"] == name]
    if len(users) > 1 and rng.random() < 0.25:
        users = [users[int(rng.integers(len(users)))]]
    old = scene[name]
    # a cuboid gets the new dimensions in the rank order of the old ones (largest where largest)
    sizes = tuple(compact_number(d) for d in new.size_mm) if new.shape == "cuboid" else None
    edits = [
        SwapObject(parts[i]["Name"], name, new.name, sizes, ties="smaller_first") for i in users
    ]
    names = ", ".join(parts[i]["Name"] for i in users)
    return edits, f"swapped {old.name} for {new.name} in {names}"


def _change_align(parts: PlanParts, rng: Any) -> Drawn:
    """Change one tangential ``align_*`` of one Surface connection."""
    surfaces = [
        (i, j)
        for i, part in enumerate(parts)
        for j, connection in enumerate(part.get("Connections", []))
        if connection.get("contact_type") == "Surface" and connection.get("to_face") in FACE_AXIS
    ]
    if not surfaces:
        return None
    i, j = surfaces[int(rng.integers(len(surfaces)))]
    connection = parts[i]["Connections"][j]
    axes = [axis for axis in range(3) if axis != FACE_AXIS[connection["to_face"]]]
    axis = axes[int(rng.integers(len(axes)))]
    key = align_key(axis)
    old = connection.get(key)
    values = [value for value in ALIGN_TOKENS[key] if value != old]
    new = values[int(rng.integers(len(values)))]
    edit = SetAlign(parts[i]["Name"], j, connection["to_part"], key, old, new)
    return [edit], f"{parts[i]['Name']} -> {connection['to_part']}: {key} {old} -> {new}"


def _change_orientation(parts: PlanParts, rng: Any) -> Drawn:
    """Turn one part: another permutation of a cuboid's dimensions, another axis of a cylinder."""
    candidates: list[tuple[int, list[Any]]] = []
    for index, part in enumerate(parts):
        orientation = part["Orientation"]
        others: list[Any]
        if isinstance(orientation, str):
            others = [axis for axis in CYLINDER_AXES if axis != orientation]
        else:
            a, b, c = orientation
            permutations = {(a, b, c), (a, c, b), (b, a, c), (b, c, a), (c, a, b), (c, b, a)}
            others = sorted([list(p) for p in permutations if list(p) != list(orientation)])
        if others:
            candidates.append((index, others))
    if not candidates:
        return None
    index, others = candidates[int(rng.integers(len(candidates)))]
    part = parts[index]
    old, new = part["Orientation"], others[int(rng.integers(len(others)))]
    return [SetOrientation(part["Name"], old, new)], f"{part['Name']}: Orientation {old} -> {new}"


_DROPPABLE_PART_FIELDS = (
    "Available_obj",
    "Orientation",
    "Connections",
    "Modifications",
    "exec_function",
)
_DROPPABLE_CONNECTION_FIELDS = (
    "to_face",
    "align_x",
    "align_y",
    "align_z",
    "to_modification",
    "type",
)


def _drop_or_duplicate(parts: PlanParts, rng: Any, repeated: Repeated) -> Drawn:
    """Drop a field, repeat a field, or repeat a whole part (renamed, or under the same name)."""
    choice = int(rng.integers(4))
    if choice == 0:  # drop a field of a part (only fields it has, non-empty)
        fields = [
            (i, key)
            for i, part in enumerate(parts)
            for key in _DROPPABLE_PART_FIELDS
            if key in part and part[key] not in ([], False)
        ]
        i, key = fields[int(rng.integers(len(fields)))]
        edit = DropField(parts[i]["Name"], key)
        return [edit], edit.describe()
    if choice == 1:  # drop a field of a connection
        fields2 = [
            (i, j, key)
            for i, part in enumerate(parts)
            for j, connection in enumerate(part.get("Connections", []))
            for key in _DROPPABLE_CONNECTION_FIELDS
            if key in connection
        ]
        if not fields2:
            return None
        i, j, key = fields2[int(rng.integers(len(fields2)))]
        edit = DropField(parts[i]["Name"], key, j, parts[i]["Connections"][j]["to_part"])
        return [edit], edit.describe()
    if choice == 2:  # a part field written twice (when the plan is written out)
        i = int(rng.integers(len(parts)))
        key = ("Orientation", "exec_function", "Available_obj")[int(rng.integers(3))]
        if key not in parts[i]:
            key = "Name"
        repeated.append((i, key, parts[i][key]))
        return [], f"{parts[i]['Name']}: {key} written twice"
    # a part written twice: renamed with the next numeral (3 in 4) or under the same name
    i = int(rng.integers(len(parts)))
    original = parts[i]["Name"]
    name = None
    if rng.random() < 0.75:
        stem = original.rstrip("0123456789").rstrip("_") or original
        name = next_free_name(stem, (part["Name"] for part in parts))
    twin = RepeatPart(original, name)
    return [twin], twin.describe()


def _format_parts(parts: PlanParts, repeated: Sequence[tuple[int, str, Any]] = ()) -> str:
    """The parts as JSON in the layout of ``CraftPlan.to_json()``; ``repeated`` fields twice."""
    rows = []
    for index, part in enumerate(parts):
        items = list(part.items())
        items += [(key, value) for where, key, value in repeated if where == index]
        rows.append(items)
    return plan_json_text(rows)
