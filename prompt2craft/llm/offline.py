"""Offline backends: the template planner (no LLM, no key), replay of recorded answers, and a
scripted backend driven by a Python function or list (for tests and experiments).

None of them is an LLM. ``offline.v1`` answers with the category's template (temperature 0) or
seeded variations of it; ``replay.v1`` returns recorded answers; ``scripted.v1`` returns
whatever the user's script returns. See ``docs/llm-backends.md``, "Offline backends".
"""

from __future__ import annotations

import asyncio
import copy
import hashlib
import inspect
import json
import math
import os
import stat
import threading
from collections.abc import Awaitable, Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, get_args

from prompt2craft.errors import ConfigurationError, LLMError
from prompt2craft.llm.base import llm_backends
from prompt2craft.model.exchange import FinishReason, LLMRequest, LLMResponse

MAX_TEMPERATURE = 2.0
"""Highest temperature the template planner accepts."""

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

MAX_REPLAY_FILE_BYTES = 16 * 1024 * 1024
"""Largest file (bytes) the replay backend reads; a larger one is refused before reading."""

MAX_REPLAY_FILES = 100_000
"""Most answer files the replay backend reads from one folder."""

ANSWER_SUFFIXES = (".txt", ".md")
"""Files of a replay folder that hold one answer each (sorted by name)."""

_FINISH_REASONS: tuple[str, ...] = get_args(FinishReason)


# --------------------------------------------------------------------------- template planner


@dataclass(frozen=True)
class Variation:
    """One proposal of the template planner.

    Attributes:
        plan_json: The plan's JSON text (may be invalid on purpose at temperature > 0).
        changes: What was changed from the template, one line each (empty at temperature 0).
    """

    plan_json: str
    changes: tuple[str, ...] = ()


class TemplatePlanner:
    """Offline template planner, not an LLM: answers with the category's template (temperature 0)
    or seeded variations of it.

    It ignores the image and the feedback. At temperature 0 (the default) every answer is the
    category's working template: a deterministic baseline that lets the whole pipeline run
    offline. At temperature ``t > 0`` each answer is a variation of the template, seeded by
    ``(request.seed, request.sample, request.attempt, category)``: the same request always gets
    the same answer, while re-prompts and independent samples get different ones. Each kind of
    variation is applied with probability ``min(1, rate * t)`` (``VARIATION_RATES``), at least
    one per answer: the parts reordered, a Surface connection declared on the other part, an
    object swapped for a scene object of the same kind and similar size, a Surface connection's
    ``align_*`` changed, a part's orientation changed, a field dropped or duplicated. Some
    variations fail a stage (format, position or physics), many pass: a mix to exercise
    re-prompt and best-of-N strategies without an LLM (pass rates: ``docs/llm-backends.md``).

    Args:
        fenced: Wrap the JSON in a markdown fence with a line of prose, as chat models answer.
        temperature: 0 (template) to 2 (``ConfigurationError`` otherwise).
    """

    name = "offline"
    description = (
        "offline template planner, not an LLM: answers with the category's template "
        "(temperature 0) or seeded variations of it"
    )

    def __init__(self, *, fenced: bool = True, temperature: float = 0.0) -> None:
        if isinstance(temperature, bool) or not isinstance(temperature, int | float):
            raise ConfigurationError(
                f"the offline planner's temperature must be a number from 0 to "
                f"{MAX_TEMPERATURE:g}, got {type(temperature).__name__}"
            )
        if not math.isfinite(temperature) or not 0 <= temperature <= MAX_TEMPERATURE:
            raise ConfigurationError(
                f"the offline planner's temperature must be from 0 (the template) to "
                f"{MAX_TEMPERATURE:g}, got {temperature!r}"
            )
        self.fenced = bool(fenced)
        self.temperature = float(temperature)

    def describe(self) -> str:
        """What this backend is, in one line."""
        return f"{self.description} (temperature {self.temperature:g})"

    def __repr__(self) -> str:
        return (
            f"<TemplatePlanner temperature={self.temperature:g} fenced={self.fenced}: "
            f"{self.description}>"
        )

    def to_config(self) -> dict[str, Any]:
        """``{"type": "offline.v1", ...}`` with the options that differ from the defaults."""
        config: dict[str, Any] = {"type": "offline.v1"}
        if not self.fenced:
            config["fenced"] = False
        if self.temperature != 0:
            config["temperature"] = self.temperature
        return config

    @property
    def model(self) -> str:
        """The ``LLMResponse.model`` of its answers (names the temperature)."""
        return f"offline-template-planner (temperature {self.temperature:g})"

    def variation(self, request: LLMRequest) -> Variation:
        """The plan JSON this planner answers ``request`` with, and what differs from the template.

        Raises:
            LLMError: the request names no category, or an unknown one.
        """
        from prompt2craft.errors import UnknownComponentError
        from prompt2craft.model.category import get_category

        if request.category is None:
            raise LLMError(
                "the offline planner needs the request's category (e.g. 'hammer') to answer; "
                "build the request with build_prompt(category, ...)"
            )
        try:
            category = get_category(request.category)
        except UnknownComponentError as error:
            raise LLMError(f"the offline planner cannot plan this category: {error}") from None
        template = _shown_template(request) or category.template
        if self.temperature == 0:
            return Variation(template.to_json(indent=2))
        rng = _request_rng(request, category.name)
        return _vary(template, rng, self.temperature)

    def complete(self, request: LLMRequest) -> LLMResponse:
        """Answer with the template of ``request.category`` or a seeded variation of it.

        Raises:
            LLMError: the request names no category, or an unknown one.
        """
        plan_json = self.variation(request).plan_json
        if not self.fenced:
            text = plan_json
        elif self.temperature == 0:
            text = (
                f"Here is a craft plan for the {request.category}:\n\n```json\n{plan_json}\n```\n"
            )
        else:
            rng = _request_rng(request, f"prose:{request.category}")
            line = _PROSE[int(rng.integers(len(_PROSE)))].format(category=request.category)
            text = f"{line}\n\n```json\n{plan_json}\n```\n"
        return LLMResponse(text=text, finish_reason="stop", model=self.model)

    async def acomplete(self, request: LLMRequest) -> LLMResponse:
        """``complete`` for async callers (it does no I/O)."""
        return self.complete(request)


_PROSE = (
    "Here is a craft plan for the {category}:",
    "Here is a {category} built from the available objects:",
    "This plan builds the {category}:",
    "A possible {category}, as a list of parts:",
)


def _request_rng(request: LLMRequest, salt: str) -> Any:
    """A numpy Generator seeded from a stable hash (never ``hash()``, which is salted)."""
    import numpy as np

    key = json.dumps(
        ["prompt2craft.offline.v1", request.seed, request.sample, request.attempt, salt]
    )
    digest = hashlib.sha256(key.encode("utf-8")).digest()
    return np.random.default_rng(int.from_bytes(digest[:16], "big"))


def _vary(template: Any, rng: Any, temperature: float) -> Variation:
    """Apply seeded variations to a template plan; at least one, more as temperature grows."""
    from prompt2craft.model.scene import default_scene

    scene = default_scene()
    parts: list[dict[str, Any]] = template.model_dump(mode="json", by_alias=True, exclude_none=True)
    kinds = list(VARIATION_RATES)
    draws = rng.random(len(kinds))
    limits = [min(1.0, VARIATION_RATES[kind] * temperature) for kind in kinds]
    chosen = [kind for kind, draw, limit in zip(kinds, draws, limits, strict=True) if draw < limit]
    changes: list[str] = []
    duplicates: list[tuple[int, str, Any]] = []

    def apply(kind: str) -> None:
        if kind == "reorder":
            change = _reorder(parts, rng)
        elif kind == "flip":
            change = _flip_declaration(parts, rng)
        elif kind == "swap":
            change = _swap_object(parts, rng, scene)
        elif kind == "align":
            change = _change_align(parts, rng)
        elif kind == "orientation":
            change = _change_orientation(parts, rng)
        else:
            change = _drop_or_duplicate(parts, rng, duplicates)
        if change is not None:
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
    return Variation(_format_parts(parts, duplicates), tuple(changes))


def _reorder(parts: list[dict[str, Any]], rng: Any) -> str | None:
    """Write the parts in another order (placement does not depend on it)."""
    if len(parts) < 2:
        return None
    order = list(range(len(parts)))
    while order == sorted(order):
        order = [int(i) for i in rng.permutation(len(parts))]
    parts[:] = [parts[i] for i in order]
    return "parts in the order " + ", ".join(part["Name"] for part in parts)


_OPPOSITE = {
    "FRONT": "BACK",
    "BACK": "FRONT",
    "LEFT": "RIGHT",
    "RIGHT": "LEFT",
    "TOP": "BOTTOM",
    "BOTTOM": "TOP",
}


def _flip_declaration(parts: list[dict[str, Any]], rng: Any) -> str | None:
    """Declare one Surface connection on the other part (opposite face, same align values)."""
    index = {part["Name"]: i for i, part in enumerate(parts)}
    candidates = []
    for i, part in enumerate(parts):
        for j, connection in enumerate(part.get("Connections", [])):
            target = index.get(connection.get("to_part"))
            if connection.get("contact_type") != "Surface" or target is None:
                continue
            if connection.get("to_face") not in _OPPOSITE:
                continue
            if any(c.get("to_part") == part["Name"] for c in parts[target].get("Connections", [])):
                continue
            candidates.append((i, j, target))
    if not candidates:
        return None
    i, j, target = candidates[int(rng.integers(len(candidates)))]
    connection = parts[i]["Connections"].pop(j)
    flipped = {
        **connection,
        "to_part": parts[i]["Name"],
        "to_face": _OPPOSITE[connection["to_face"]],
    }
    parts[target].setdefault("Connections", []).append(flipped)
    return f"{parts[i]['Name']} -> {parts[target]['Name']} declared on {parts[target]['Name']}"


def _similar(original: Any, other: Any) -> bool:
    if other.shape != original.shape or other.name == original.name:
        return False
    if original.shape == "cuboid":
        pairs = zip(sorted(original.size_mm), sorted(other.size_mm), strict=True)
    else:
        pairs = zip(original.dimensions, other.dimensions, strict=True)
    return all(abs(a - b) / max(a, b) <= SIMILAR_SIZE for a, b in pairs)


def _swap_object(parts: list[dict[str, Any]], rng: Any, scene: Any) -> str | None:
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
    for index in users:
        part = parts[index]
        part["Available_obj"] = new.name
        if new.shape == "cuboid":
            # the new dimensions in the same rank order as the old ones (largest where largest)
            current = [float(d) for d in part["Orientation"]]
            ranks = sorted(range(3), key=lambda axis: (current[axis], axis))
            sizes = sorted(new.size_mm)
            oriented = [0.0, 0.0, 0.0]
            for rank, axis in enumerate(ranks):
                oriented[axis] = sizes[rank]
            part["Orientation"] = [int(d) if float(d).is_integer() else d for d in oriented]
    names = ", ".join(parts[i]["Name"] for i in users)
    return f"swapped {old.name} for {new.name} in {names}"


_ALIGN_VALUES = (
    ("FRONT", "CENTER", "BACK"),
    ("LEFT", "CENTER", "RIGHT"),
    ("TOP", "CENTER", "BOTTOM"),
)
_FACE_AXIS = {"FRONT": 0, "BACK": 0, "LEFT": 1, "RIGHT": 1, "TOP": 2, "BOTTOM": 2}


def _change_align(parts: list[dict[str, Any]], rng: Any) -> str | None:
    """Change one tangential ``align_*`` of one Surface connection."""
    surfaces = [
        (i, j)
        for i, part in enumerate(parts)
        for j, connection in enumerate(part.get("Connections", []))
        if connection.get("contact_type") == "Surface" and connection.get("to_face") in _FACE_AXIS
    ]
    if not surfaces:
        return None
    i, j = surfaces[int(rng.integers(len(surfaces)))]
    connection = parts[i]["Connections"][j]
    axes = [axis for axis in range(3) if axis != _FACE_AXIS[connection["to_face"]]]
    axis = axes[int(rng.integers(len(axes)))]
    key = f"align_{'xyz'[axis]}"
    old = connection.get(key)
    values = [value for value in _ALIGN_VALUES[axis] if value != old]
    connection[key] = values[int(rng.integers(len(values)))]
    return f"{parts[i]['Name']} -> {connection['to_part']}: {key} {old} -> {connection[key]}"


def _change_orientation(parts: list[dict[str, Any]], rng: Any) -> str | None:
    """Turn one part: another permutation of a cuboid's dimensions, another axis of a cylinder."""
    candidates: list[tuple[int, list[Any]]] = []
    for index, part in enumerate(parts):
        orientation = part["Orientation"]
        others: list[Any]
        if isinstance(orientation, str):
            others = [
                axis for axis in ("FRONT_BACK", "LEFT_RIGHT", "TOP_BOTTOM") if axis != orientation
            ]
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
    old = part["Orientation"]
    part["Orientation"] = others[int(rng.integers(len(others)))]
    return f"{part['Name']}: Orientation {old} -> {part['Orientation']}"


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


def _drop_or_duplicate(
    parts: list[dict[str, Any]], rng: Any, duplicates: list[tuple[int, str, Any]]
) -> str | None:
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
        del parts[i][key]
        return f"{parts[i]['Name']}: dropped {key}"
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
        connection = parts[i]["Connections"][j]
        del connection[key]
        return f"{parts[i]['Name']} -> {connection['to_part']}: dropped {key}"
    if choice == 2:  # a part field written twice
        i = int(rng.integers(len(parts)))
        key = ("Orientation", "exec_function", "Available_obj")[int(rng.integers(3))]
        if key not in parts[i]:
            key = "Name"
        duplicates.append((i, key, parts[i][key]))
        return f"{parts[i]['Name']}: {key} written twice"
    # a part written twice: renamed with the next numeral (3 in 4) or under the same name
    i = int(rng.integers(len(parts)))
    twin = copy.deepcopy(parts[i])
    original = twin["Name"]
    if rng.random() < 0.75:
        stem = original.rstrip("0123456789").rstrip("_") or original
        taken = {part["Name"] for part in parts}
        number = 1
        while f"{stem}_{number}" in taken:
            number += 1
        twin["Name"] = f"{stem}_{number}"
    parts.insert(i + 1, twin)
    return f"{original} repeated as {twin['Name']}"


def _format_parts(
    parts: list[dict[str, Any]], duplicates: Sequence[tuple[int, str, Any]] = ()
) -> str:
    """The parts as JSON in the layout of ``CraftPlan.to_json()``; ``duplicates`` repeats fields."""
    pad, inner = "  ", "    "
    blocks = []
    for index, part in enumerate(parts):
        items = list(part.items())
        for where, key, value in duplicates:
            if where == index:
                items.append((key, value))
        fields = []
        for key, value in items:
            if isinstance(value, list) and value and isinstance(value[0], dict):
                rows = ",\n".join(f"{inner}{pad}{json.dumps(item)}" for item in value)
                fields.append(f"{inner}{json.dumps(key)}: [\n{rows}\n{inner}]")
            else:
                fields.append(f"{inner}{json.dumps(key)}: {json.dumps(value)}")
        blocks.append(f"{pad}{{\n" + ",\n".join(fields) + f"\n{pad}}}")
    return "[\n" + ",\n".join(blocks) + "\n]"


# ------------------------------------------------------------------------------------- replay


class ReplayBackend:
    """Replays recorded answers in order, one per call (for tests and for re-scoring old runs).

    Args:
        responses: The answers in the order they will be returned: strings, or objects
            ``{"text": ..., "finish_reason": ...}`` (``finish_reason`` optional, default
            ``"stop"``).
        path: Alternatively, a JSON file holding such a list, a ``.txt`` / ``.md`` file holding
            one answer, or a folder whose ``*.txt`` / ``*.md`` files (sorted by name) are the
            answers. Only regular files are read, each at most ``MAX_REPLAY_FILE_BYTES``.
        cycle: Start again from the first answer when all were used (default: raise).
        by_attempt: Answer with the recorded answer of index ``request.attempt`` instead of the
            next one, so that every best-of-N chain (``request.sample``) replays the same
            sequence: attempt 0 gets answer 0, the first re-prompt answer 1, and so on.

    Calls are thread-safe (a lock guards the call counter).
    """

    name = "replay"

    def __init__(
        self,
        responses: Iterable[str | dict[str, Any]] | None = None,
        *,
        path: str | Path | None = None,
        cycle: bool = False,
        by_attempt: bool = False,
    ) -> None:
        if (responses is None) == (path is None):
            raise ConfigurationError(
                "ReplayBackend needs exactly one of responses=[...] or path=FILE_OR_FOLDER"
            )
        if responses is not None:
            if isinstance(responses, str | bytes | dict):
                raise ConfigurationError(
                    "ReplayBackend responses must be a list of answers (strings or "
                    "{'text': ..., 'finish_reason': ...} objects), not a single "
                    f"{type(responses).__name__}"
                )
            self.responses: list[Any] = list(responses)
            self.path: str | None = None
            self._answers = [
                _answer(item, f"ReplayBackend responses[{index}]")
                for index, item in enumerate(self.responses)
            ]
        else:
            self.path = str(path)
            self._answers = _read_answers(Path(self.path))
            self.responses = [text for text, _ in self._answers]
            if not self._answers:
                raise ConfigurationError(
                    f"no recorded answers in {self.path!r}: give a JSON list of answers, a .txt "
                    f"or .md file, or a folder of them"
                )
        self.cycle = bool(cycle)
        self.by_attempt = bool(by_attempt)
        self.calls = 0
        self._lock = threading.Lock()

    def to_config(self) -> dict[str, Any]:
        """``{"type": "replay.v1", "path": ...}`` (or the ``responses`` list) plus options."""
        config: dict[str, Any] = {"type": "replay.v1"}
        if self.path is not None:
            config["path"] = self.path
        else:
            config["responses"] = copy.deepcopy(self.responses)
        if self.cycle:
            config["cycle"] = True
        if self.by_attempt:
            config["by_attempt"] = True
        return config

    def complete(self, request: LLMRequest) -> LLMResponse:
        """Return the next recorded answer (or, with ``by_attempt``, that of the attempt).

        Raises:
            LLMError: all answers were used (or the attempt has none) and ``cycle`` is False.
        """
        count = len(self._answers)
        with self._lock:
            index = request.attempt if self.by_attempt else self.calls
            if index >= count and not self.cycle:
                if self.by_attempt:
                    raise LLMError(
                        f"the replay backend has {count} recorded answer(s) and this is attempt "
                        f"{request.attempt} (by_attempt=True answers attempt i with answer i); "
                        f"record more or pass cycle=True"
                    )
                raise LLMError(
                    f"the replay backend has {count} recorded answer(s) and all were "
                    f"used; record more or pass cycle=True"
                )
            self.calls += 1
        text, finish_reason = self._answers[index % count] if count else ("", "stop")
        return LLMResponse(text=text, finish_reason=finish_reason, model="replay")  # type: ignore[arg-type]

    async def acomplete(self, request: LLMRequest) -> LLMResponse:
        """``complete`` for async callers."""
        return self.complete(request)


def _shown_template(request: LLMRequest) -> Any:
    """The template the request's prompt shows (adapted to the user's scene), if it carries one."""
    if request.template is None:
        return None
    from prompt2craft.stages.format.parse import parse_plan

    parsed = parse_plan(request.template, validators=())
    return parsed.plan if parsed.ok else None


def _answer(item: Any, where: str) -> tuple[str, str]:
    """A recorded answer: a string, or ``{"text": str, "finish_reason": one of ...}``."""
    allowed = (
        "a string, or an object {'text': str, 'finish_reason': "
        + "/".join(_FINISH_REASONS)
        + " (optional)}"
    )
    if isinstance(item, str):
        return item, "stop"
    if isinstance(item, LLMResponse):
        return item.text, item.finish_reason
    if not isinstance(item, dict):
        raise ConfigurationError(f"{where}: an answer must be {allowed}; got {type(item).__name__}")
    unknown = sorted(str(key) for key in item if key not in ("text", "finish_reason"))
    if unknown:
        raise ConfigurationError(
            f"{where}: unknown key(s) {', '.join(unknown)}; an answer is {allowed}"
        )
    text, finish_reason = item.get("text"), item.get("finish_reason", "stop")
    if not isinstance(text, str):
        raise ConfigurationError(f"{where}: 'text' must be a string; an answer is {allowed}")
    if finish_reason not in _FINISH_REASONS:
        raise ConfigurationError(
            f"{where}: finish_reason {finish_reason!r} is not one of {', '.join(_FINISH_REASONS)}"
        )
    return text, finish_reason


def _read_bounded(path: Path) -> str:
    """Read a regular file of at most ``MAX_REPLAY_FILE_BYTES`` as UTF-8, without blocking.

    The file is opened non-blocking and checked on its descriptor, so a FIFO or device (even one
    swapped in after a check) is refused, not waited on, and a too-large file is refused before
    it is read.
    """
    allowed = (
        f"replay reads regular files (a JSON list of answers, or .txt/.md answers) of at most "
        f"{MAX_REPLAY_FILE_BYTES} bytes, or a folder of .txt/.md files"
    )
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        descriptor = os.open(path, flags)
    except OSError as error:
        raise ConfigurationError(
            f"cannot read replay answers from {str(path)!r}: {error}"
        ) from None
    try:
        info = os.fstat(descriptor)
        if not stat.S_ISREG(info.st_mode):
            raise ConfigurationError(
                f"{str(path)!r} is not a regular file (a folder, FIFO, socket or device); {allowed}"
            )
        if info.st_size > MAX_REPLAY_FILE_BYTES:
            raise ConfigurationError(
                f"{str(path)!r} is {info.st_size} bytes, over the limit; {allowed}"
            )
        chunks, size = [], 0
        while size <= MAX_REPLAY_FILE_BYTES:
            chunk = os.read(descriptor, min(1 << 20, MAX_REPLAY_FILE_BYTES + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as error:
        raise ConfigurationError(
            f"cannot read replay answers from {str(path)!r}: {error}"
        ) from None
    finally:
        os.close(descriptor)
    if size > MAX_REPLAY_FILE_BYTES:
        raise ConfigurationError(f"{str(path)!r} grew over the limit while read; {allowed}")
    try:
        return b"".join(chunks).decode("utf-8")
    except UnicodeDecodeError as error:
        raise ConfigurationError(f"{str(path)!r} is not UTF-8 text: {error}") from None


def _read_answers(path: Path) -> list[tuple[str, str]]:
    try:
        is_dir = path.is_dir()
    except OSError:  # e.g. a name too long: _read_bounded says why
        is_dir = False
    if is_dir:
        try:
            files = sorted(p for p in path.iterdir() if p.suffix in ANSWER_SUFFIXES)
        except OSError as error:
            raise ConfigurationError(f"cannot list replay folder {str(path)!r}: {error}") from None
        if len(files) > MAX_REPLAY_FILES:
            raise ConfigurationError(
                f"replay folder {str(path)!r} holds {len(files)} answer files; at most "
                f"{MAX_REPLAY_FILES} are read"
            )
        return [(_read_bounded(file), "stop") for file in files]
    text = _read_bounded(path)
    if path.suffix in ANSWER_SUFFIXES:
        return [(text, "stop")]
    try:
        data = json.loads(text)
    except ValueError as error:
        raise ConfigurationError(
            f"cannot read replay answers from {str(path)!r}: {error}; give a JSON list of "
            f"answers (strings or {{'text', 'finish_reason'}} objects), a .txt/.md answer or a "
            f"folder of .txt/.md files"
        ) from None
    if not isinstance(data, list):
        raise ConfigurationError(
            f"{str(path)!r} must hold a JSON list of answers (strings or "
            f"{{'text': ..., 'finish_reason': ...}} objects), got {type(data).__name__}"
        )
    return [_answer(item, f"{str(path)!r}, answer {index}") for index, item in enumerate(data)]


# ------------------------------------------------------------------------------------ scripted

Script = Callable[[LLMRequest], "str | LLMResponse | Awaitable[str | LLMResponse]"]


class ScriptedBackend:
    """Answers with a user script: a Python function of the request, or a list of answers.

    Not an LLM: for tests and experiments (a fake model that fails the first attempt, answers by
    category, raises ``LLMError`` to simulate an outage, ...).

    Args:
        script: A callable ``(request: LLMRequest) -> str | LLMResponse``, sync or ``async``;
            or a list of answers (strings or ``LLMResponse``) returned in order, one per call.
        cycle: With a list, start again from the first answer when all were used (default:
            raise ``LLMError``).

    Every request received is appended to ``self.requests`` (thread-safe). An async script is
    awaited by ``acomplete``; ``complete`` runs it with ``asyncio.run`` when no event loop is
    running in the thread (inside a running loop, use ``await backend.acomplete(request)``).
    A scripted backend cannot be written to a config file (``to_config`` raises).
    """

    name = "scripted"

    def __init__(
        self, script: Script | Sequence[str | LLMResponse], *, cycle: bool = False
    ) -> None:
        if callable(script):
            self.script: Any = script
            self.answers: list[str | LLMResponse] | None = None
        elif isinstance(script, str | bytes | dict) or not isinstance(script, Iterable):
            raise ConfigurationError(
                f"ScriptedBackend needs a callable (request) -> str | LLMResponse, or a list of "
                f"answers (strings or LLMResponse); got {type(script).__name__}"
            )
        else:
            self.script = None
            self.answers = list(script)
            for index, answer in enumerate(self.answers):
                if not isinstance(answer, str | LLMResponse):
                    raise ConfigurationError(
                        f"ScriptedBackend answers[{index}] is {type(answer).__name__}; each "
                        f"answer must be a str or an LLMResponse"
                    )
        self.cycle = bool(cycle)
        self.requests: list[LLMRequest] = []
        self.calls = 0
        self._lock = threading.Lock()

    def to_config(self) -> dict[str, Any]:
        """Always raises: a script is Python code, not configuration.

        Raises:
            ConfigurationError: always.
        """
        raise ConfigurationError(
            "a scripted backend holds a Python callable and cannot be written to a config file; "
            "record its answers and use replay.v1 (a JSON list of answers), or register a "
            "factory under a name of your own (llm_backends.register('my_lab.fake.v1', factory))"
        )

    def _record(self, request: LLMRequest) -> str | LLMResponse | None:
        """Record the request; in list mode also take the next answer."""
        with self._lock:
            self.requests.append(request)
            if self.answers is None:
                return None
            count = len(self.answers)
            if self.calls >= count and not (self.cycle and count):
                raise LLMError(
                    f"the scripted backend has {count} answer(s) and all were used; give more "
                    f"or pass cycle=True"
                )
            answer = self.answers[self.calls % count]
            self.calls += 1
            return answer

    def complete(self, request: LLMRequest) -> LLMResponse:
        """Answer with the script's result for ``request`` (or the next answer of the list).

        Raises:
            LLMError: the script returned something other than a str or LLMResponse; the list is
                used up; an async script was called from inside a running event loop.
        """
        answer = self._record(request)
        if answer is not None:
            return _response(answer)
        result = self.script(request)
        if inspect.isawaitable(result):
            try:
                asyncio.get_running_loop()
            except RuntimeError:
                result = asyncio.run(_await(result))
            else:
                if inspect.iscoroutine(result):
                    result.close()
                raise LLMError(
                    "the scripted backend's script is async and an event loop is running in this "
                    "thread; call 'await backend.acomplete(request)' instead of complete()"
                )
        return _response(result)

    async def acomplete(self, request: LLMRequest) -> LLMResponse:
        """Async ``complete``: awaits an async script (a sync one is called directly)."""
        answer = self._record(request)
        if answer is not None:
            return _response(answer)
        result = self.script(request)
        if inspect.isawaitable(result):
            result = await result
        return _response(result)


async def _await(awaitable: Awaitable[Any]) -> Any:
    return await awaitable


def _response(result: Any) -> LLMResponse:
    if isinstance(result, LLMResponse):
        return result
    if isinstance(result, str):
        return LLMResponse(text=result, finish_reason="stop", model="scripted")
    raise LLMError(
        f"the scripted backend's script returned {type(result).__name__}; it must return a str "
        f"(the answer's text) or an LLMResponse"
    )


llm_backends.register("offline.v1", TemplatePlanner)
llm_backends.register("replay.v1", ReplayBackend)
llm_backends.register("scripted.v1", ScriptedBackend)
