"""Raw LLM answer -> ``CraftPlan`` or classified format failures; ``parse_plan`` never raises."""

from __future__ import annotations

import json
import math
import re
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from functools import cache
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError, computed_field, model_validator

from prompt2craft.errors import ConfigurationError
from prompt2craft.plan.models import (
    AlignX,
    AlignY,
    AlignZ,
    Connection,
    ContactType,
    CraftPlan,
    CylinderAxis,
    Face,
    HoleAlignX,
    HoleAlignY,
    HoleAlignZ,
    JointType,
    Modification,
    Part,
    allowed_values,
    normalize_token,
)
from prompt2craft.reports import Failure, StageReport
from prompt2craft.scene import Scene, default_scene
from prompt2craft.suggest import close_matches, did_you_mean
from prompt2craft.validation import ValidationContext, run_validators

FORMAT_CODES: dict[str, str] = {
    # the answer as a whole (parse.py)
    "format.too_large": "the answer is longer than ParseLimits.max_bytes",
    "format.bad_encoding": "the answer, or a string in it, is not valid UTF-8 / Unicode",
    "format.no_json": "the answer holds no JSON value",
    "format.bad_json": "JSON-looking text that does not decode (quotes, commas, comments, cut off)",
    "format.too_deep": "JSON nested deeper than ParseLimits.max_depth",
    "format.no_parts": "the JSON holds no non-empty list of part objects",
    "format.too_many_parts": "more parts than ParseLimits.max_parts",
    # one part (parse.py and the models)
    "format.bad_type": "a value of the wrong JSON type (e.g. a part that is not an object)",
    "format.bad_number": "NaN, Infinity, an overflowing or over-long number, or one out of range",
    "format.too_long": "a string longer than ParseLimits.max_string_chars",
    "format.too_many_items": "a list in a part longer than ParseLimits.max_list_items",
    "format.duplicate_field": "one field given twice in an object (also after case/'-' folding)",
    "format.missing_field": "a required field is missing",
    "format.unknown_field": "a field the format does not have (misspelt or invented)",
    "format.bad_enum": "a value outside the field's closed list of allowed values",
    "format.bad_orientation": "an Orientation that is malformed or does not suit its object",
    "format.bad_name": "a part or modification name that breaks the naming rule",
    "format.bad_modification": "a hole without exactly one direction token",
    "format.bad_value": "any other invalid value",
    # across parts (checks.py)
    "format.duplicate_name": "two parts, or two holes of one part, share a name",
    "format.dangling_reference": "to_part or to_modification names no part / hole",
    "format.self_connection": "a connection whose to_part is the part itself",
    "format.unused_hole": "a hole with no part inserted into it",
    "format.hole_reused": "a hole with more than one part inserted into it",
    "format.conflicting_connections": "two parts connected both FIXED and NON_FIXED",
    "format.unknown_object": "Available_obj is not an object of the scene",
    "format.no_function_part": "no part has exec_function: true",
}
"""Every code ``parse_plan`` (and the built-in format validators) can emit -> its meaning."""

PLAN_KEYS = frozenset({"PARTS", "PLAN", "CRAFT", "ASSEMBLY", "COMPONENTS", "TEMPLATE"})
"""Keys (after ``normalize_token``) under which an object may hold the part list."""

MAX_INT_DIGITS = 64
"""Integers with more digits are ``format.bad_number`` (no plan value comes near; parsing stays
linear)."""

PART_OBJECT = (
    '{"Name": "Head_1", "Available_obj": "block_100x30x30", "Orientation": [100, 30, 30], '
    '"Modifications": [], "Connections": [], "exec_function": true}'
)
"""The shape of a part, quoted in messages that ask the LLM for one."""

PART_EXAMPLE = f"[{PART_OBJECT}, ...]"
"""The shape of a plan, quoted in messages that ask the LLM to output one."""

_JSON_RULES = (
    "Write strict JSON: keys and strings in double quotes, no trailing commas, no comments, "
    "no NaN or Infinity."
)


@dataclass(frozen=True)
class ParseLimits:
    """Bounds on what ``parse_plan`` reads; anything beyond one is a format failure, not an error.

    Attributes:
        max_bytes: Longest answer, in UTF-8 bytes (``format.too_large``).
        max_parts: Most parts in a plan (``format.too_many_parts``).
        max_depth: Deepest JSON nesting, counting every ``[`` and ``{`` (``format.too_deep``);
            a plan needs 4.
        max_string_chars: Longest string (or key) inside a part (``format.too_long``).
        max_list_items: Longest list inside a part, e.g. its Connections
            (``format.too_many_items``).
        max_candidates: Most ``[``/``{`` positions tried as JSON starts per scan of the text.
        max_failures: Most failures reported; the rest are counted in a warning.
    """

    max_bytes: int = 262_144
    max_parts: int = 200
    max_depth: int = 32
    max_string_chars: int = 1000
    max_list_items: int = 100
    max_candidates: int = 64
    max_failures: int = 50

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigurationError(
                    f"ParseLimits.{item.name} must be a positive integer, got {value!r}"
                )


DEFAULT_LIMITS = ParseLimits()
"""The limits ``parse_plan`` uses unless told otherwise."""


class PlanResult(BaseModel):
    """The outcome of ``parse_plan``: a plan exactly when the format stage found no failure.

    Attributes:
        plan: The validated plan, or None when ``report`` has failures.
        report: The format stage's report (failures, warnings, measurements, duration).
        source_json: The JSON text the plan was read from (None for Python input or no JSON).
    """

    model_config = ConfigDict(frozen=True)

    plan: CraftPlan | None = None
    report: StageReport
    source_json: str | None = None

    @model_validator(mode="after")
    def _plan_iff_ok(self) -> PlanResult:
        if (self.plan is None) == self.report.ok:
            raise ValueError("a PlanResult has a plan exactly when its report has no failures")
        return self

    @computed_field  # type: ignore[prop-decorator]
    @property
    def ok(self) -> bool:
        """True when the answer is a valid plan (``plan`` is set)."""
        return self.report.ok and self.plan is not None

    @property
    def failures(self) -> tuple[Failure, ...]:
        """The format failures, in the order found."""
        return self.report.failures

    @property
    def codes(self) -> list[str]:
        """The failure codes, in order."""
        return self.report.codes

    def feedback(self) -> str:
        """The failures as one text for the LLM (empty when ``ok``)."""
        return self.report.feedback()

    def __str__(self) -> str:
        lines = [str(self.report)]
        lines += [f"  warning: {warning}" for warning in self.report.warnings]
        if self.plan is not None:
            lines.append(str(self.plan))
        return "\n".join(lines)


# ----------------------------------------------------------------------------------- entry point


def parse_plan(
    answer: str | bytes | list[Any] | dict[str, Any] | CraftPlan,
    scene: Scene | None = None,
    *,
    limits: ParseLimits = DEFAULT_LIMITS,
    validators: Sequence[str] | None = None,
) -> PlanResult:
    """Read a plan from an LLM answer and run the format stage on it.

    The JSON is taken from fenced code blocks first, else from anywhere in the text (the last
    plan-like value wins, with a warning). Keys and enum values are normalised as the paper does
    (any case, ``-`` for ``_``). Every part is validated on its own, so the report lists the
    problems of all parts; then the cross-part validators run on the parts that passed.

    Args:
        answer: The raw answer (text or UTF-8 bytes), already-parsed JSON (a list of parts or an
            object holding one), or a ``CraftPlan`` (re-checked against ``scene``).
        scene: The available objects; ``None`` means ``default_scene()``.
        limits: Size bounds (see ``ParseLimits``).
        validators: Names of the format validators to run; ``None`` runs every registered one.

    Returns:
        A ``PlanResult``. Problems in the answer never raise: each becomes a ``Failure`` whose
        message can be sent back to the LLM (codes in ``FORMAT_CODES``).

    Raises:
        ConfigurationError: ``answer``, ``scene`` or ``limits`` has an unsupported type.
        UnknownComponentError: a name in ``validators`` is not registered.

    Example:
        >>> result = parse_plan(category.template_json())  # doctest: +SKIP
        >>> result.ok, result.plan.names                   # doctest: +SKIP
        (True, ['Head_1', 'Handle_1'])
    """
    start = time.perf_counter()
    if scene is None:
        scene = default_scene()
    if not isinstance(scene, Scene):
        raise ConfigurationError(f"scene must be a prompt2craft Scene, got {type(scene).__name__}")
    if not isinstance(limits, ParseLimits):
        raise ConfigurationError(f"limits must be a ParseLimits, got {type(limits).__name__}")
    if isinstance(validators, str):
        validators = [validators]
    run = _Run(limits)
    parts, source_json = _extract(answer, run)
    plan = _validate_parts(parts, scene, run, validators) if parts is not None else None
    report = run.report(time.perf_counter() - start)
    return PlanResult(plan=plan if report.ok else None, report=report, source_json=source_json)


# ----------------------------------------------------------------------------------- collection


class _Run:
    """Failures, warnings and measurements of one ``parse_plan`` call."""

    def __init__(self, limits: ParseLimits) -> None:
        self.limits = limits
        self.failures: list[Failure] = []
        self.warnings: list[str] = []
        self.measurements: dict[str, Any] = {}
        self.omitted = 0

    def fail(self, code: str, message: str, location: str | None = None, **details: Any) -> None:
        """Record a failure (cleaned so it always encodes as UTF-8 and JSON)."""
        if len(self.failures) >= self.limits.max_failures:
            self.omitted += 1
            return
        self.failures.append(
            Failure(
                code=code,
                message=_clean(message),
                location=_clean(location) if location is not None else None,
                details={key: _shown(value) for key, value in details.items()},
            )
        )

    def warn(self, message: str) -> None:
        """Record a warning."""
        self.warnings.append(_clean(message))

    def merge(self, report: StageReport) -> None:
        """Add a validator report's failures and warnings."""
        for failure in report.failures:
            if len(self.failures) >= self.limits.max_failures:
                self.omitted += 1
            else:
                self.failures.append(failure)
        self.warnings += report.warnings
        self.measurements.update(report.measurements)

    def report(self, duration_s: float) -> StageReport:
        """The format stage's report."""
        warnings = list(self.warnings)
        if self.omitted:
            warnings.append(
                f"{self.omitted} more failure(s) not listed (at most {self.limits.max_failures} "
                f"are reported); fix the listed ones first."
            )
        return StageReport(
            stage="format",
            failures=tuple(self.failures),
            warnings=tuple(warnings),
            measurements=self.measurements,
            duration_s=duration_s,
        )


# ----------------------------------------------------------------------------------- values


class _BadNumber:
    """Stands in for a JSON number Python cannot hold (NaN, Infinity, 1e999, 5000 digits)."""

    __slots__ = ("text",)

    def __init__(self, text: str) -> None:
        self.text = text

    def describe(self) -> str:
        digits = sum(ch.isdigit() for ch in self.text)
        return f"a number with {digits} digits" if digits > 20 else self.text

    def __repr__(self) -> str:
        return f"<invalid number {self.describe()}>"


class _JsonObject(dict):  # type: ignore[type-arg]
    """A decoded JSON object that remembers keys given more than once."""

    duplicates: tuple[str, ...] = ()


def _parse_float(text: str) -> float | _BadNumber:
    value = float(text)
    return value if math.isfinite(value) else _BadNumber(text)


def _parse_int(text: str) -> int | _BadNumber:
    return int(text) if len(text.lstrip("-")) <= MAX_INT_DIGITS else _BadNumber(text)


def _object_pairs(pairs: list[tuple[str, Any]]) -> _JsonObject:
    obj = _JsonObject(pairs)
    if len(obj) < len(pairs):
        obj.duplicates = tuple(key for key, n in Counter(k for k, _ in pairs).items() if n > 1)
    return obj


_DECODER = json.JSONDecoder(
    parse_float=_parse_float,
    parse_int=_parse_int,
    parse_constant=_BadNumber,
    object_pairs_hook=_object_pairs,
)


def _clean(text: str) -> str:
    """``text`` with lone surrogates escaped, so it always encodes as UTF-8."""
    return text.encode("utf-8", "backslashreplace").decode("utf-8")


def _truncate(text: str, limit: int = 80) -> str:
    return text if len(text) <= limit else text[:limit] + "…"


def _json_type(value: Any) -> str:
    """What a value is, in JSON words ("a string", "an object", "null", ...)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, _BadNumber):
        return f"the invalid number {value.describe()}"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, Mapping):
        return "an object"
    if isinstance(value, list | tuple):
        return "a list"
    return f"a {type(value).__name__}"


def _shown(value: Any) -> Any:
    """A JSON-safe, short form of an offending value for messages and ``details``."""
    if value is None or isinstance(value, bool):
        return value
    if isinstance(value, int):
        return value if value.bit_length() < 63 else "a very large integer"
    if isinstance(value, float):
        return value if math.isfinite(value) else str(value)
    if isinstance(value, str):
        return _clean(_truncate(value))
    if isinstance(value, list | tuple) and all(isinstance(v, str) for v in value):
        return [_clean(_truncate(v)) for v in value[:50]]
    if isinstance(value, _BadNumber):
        return value.describe()
    return _json_type(value)


def _value_text(value: Any) -> str:
    """An offending value for a message: quoted text, a number, or its JSON type."""
    if isinstance(value, str):
        return repr(_clean(_truncate(value)))
    if isinstance(value, int | float) and not isinstance(value, bool):
        return str(_shown(value))
    return _json_type(value)


def _line_col(text: str, pos: int) -> tuple[int, int]:
    line = text.count("\n", 0, pos) + 1
    return line, pos - (text.rfind("\n", 0, pos) + 1) + 1


# ----------------------------------------------------------------------------------- extraction

_FENCE = re.compile(r"```[ \t]*[\w+.\-]*[ \t]*\n?(.*?)(?:```|\Z)", re.DOTALL)
_START = re.compile(r"[\[{]")
_SCAN_TOKEN = re.compile(
    r'"[^"\\]*(?:\\.[^"\\]*)*"'  # a string
    r"|'[^'\\\n]*(?:\\.[^'\\\n]*)*'"  # a single-quoted string (not JSON, but part of the value)
    r"|//[^\n]*|/\*.*?\*/"  # a comment (not JSON either)
    r"|[\[\]{}]"
    r"|-?\d[\d.eE+\-]*|-"  # a number (or the sign of -Infinity)
    r"|[A-Za-z_]\w*(?:\s*:)?"  # a literal, or an unquoted key
    r"|[^\s,:]",  # anything else ends the value
    re.DOTALL,
)
_WORDS = frozenset({"true", "false", "null", "NaN", "Infinity", "True", "False", "None"})
_OBJECT_OPEN = re.compile(r"""\s*(?:["'}/]|[A-Za-z_]\w*\s*:)""")
_NON_SPACE = re.compile(r"\S")
_LOOKS_LIKE_JSON = re.compile(r"""['"]|[A-Za-z_]\w*\s*:""")  # a string, or an unquoted key


@dataclass
class _Candidate:
    """One attempt to decode JSON at ``start``: a value, or why it failed."""

    start: int
    end: int
    value: Any = None
    failure: tuple[str, str, str | None] | None = None  # (code, message, location)
    significant: bool = True  # a failure that looks like an attempt at JSON (not a prose brace)


def _extract(answer: Any, run: _Run) -> tuple[list[Any] | None, str | None]:
    """The raw part list and the JSON text it came from; records failures when there is none."""
    if isinstance(answer, CraftPlan):
        answer = answer.model_dump(mode="json", by_alias=True, exclude_none=True)
    if isinstance(answer, Mapping | list | tuple):
        run.measurements["source"] = "python"
        return _from_value(answer, run), None
    if isinstance(answer, bytes | bytearray | memoryview):
        data = bytes(answer)
        if len(data) > run.limits.max_bytes:
            _too_large(run, f"{len(data):,} bytes")
            return None, None
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError as error:
            run.fail(
                "format.bad_encoding",
                f"The answer is not UTF-8 text (byte 0x{data[error.start]:02x} at offset "
                f"{error.start} is invalid). Output plain text with the plan as JSON.",
                f"byte {error.start}",
                offset=error.start,
            )
            return None, None
        return _from_text(text, run)
    if isinstance(answer, str):
        if len(answer) > run.limits.max_bytes:
            _too_large(run, f"{len(answer):,} characters")
            return None, None
        try:
            size = len(answer.encode("utf-8"))
        except UnicodeEncodeError as error:
            run.fail(
                "format.bad_encoding",
                f"The answer holds invalid Unicode (a lone surrogate at character {error.start}). "
                f"Output plain text with the plan as JSON.",
                f"character {error.start}",
                offset=error.start,
            )
            return None, None
        if size > run.limits.max_bytes:
            _too_large(run, f"{size:,} bytes")
            return None, None
        return _from_text(answer.lstrip("\ufeff"), run)
    raise ConfigurationError(
        f"parse_plan reads text, bytes, a list or dict of parsed JSON, or a CraftPlan; got "
        f"{type(answer).__name__}"
    )


def _too_large(run: _Run, size: str) -> None:
    run.fail(
        "format.too_large",
        f"The answer is {size} long; at most {run.limits.max_bytes:,} bytes are read. Output "
        f"only the plan (one JSON list of parts) without repeating it or long explanations.",
        size=size,
        max_bytes=run.limits.max_bytes,
    )


def _from_value(value: Any, run: _Run) -> list[Any] | None:
    """The part list inside already-parsed JSON."""
    if _nesting_exceeds(value, run.limits.max_depth):
        run.fail(
            "format.too_deep",
            f"The plan is nested more than {run.limits.max_depth} levels deep (or refers to "
            f"itself). A plan is a list of part objects whose Modifications and Connections are "
            f"lists of flat objects.",
            max_depth=run.limits.max_depth,
        )
        return None
    found = _locate(value)
    if found is None or not _plan_like(found[0]):
        _no_parts(run, value)
        return None
    return _check_part_count(found[0], run)


def _nesting_exceeds(value: Any, limit: int) -> bool:
    stack: list[tuple[Any, int]] = [(value, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, Mapping):
            children: Any = node.values()
        elif isinstance(node, list | tuple):
            children = node
        else:
            continue
        if depth > limit:
            return True
        stack += [(child, depth + 1) for child in children]
    return False


def _from_text(text: str, run: _Run) -> tuple[list[Any] | None, str | None]:
    """Find the plan's JSON in the text: fenced blocks first, then the whole text."""
    if not text.strip():
        run.fail("format.no_json", f"The answer is empty. Output the plan as JSON: {PART_EXAMPLE}")
        return None, None
    fences = [match.span(1) for match in _FENCE.finditer(text)]
    fences = [span for span in fences if _START.search(text, *span)]
    passes: list[tuple[str, list[tuple[int, int]]]] = [("fence", fences)] if fences else []
    passes.append(("text", [(0, len(text))]))
    candidates: list[_Candidate] = []
    exhausted = False
    for source, regions in passes:
        candidates, exhausted = _scan(text, regions, run.limits)
        chosen = _choose(text, candidates, run)
        if chosen is not None:
            run.measurements["source"] = source
            parts = _locate(chosen.value)
            assert parts is not None  # _choose only returns plan-like candidates
            return _check_part_count(parts[0], run), text[chosen.start : chosen.end]
    _report_no_plan(text, candidates, exhausted, run)
    return None, None


def _scan(
    text: str, regions: list[tuple[int, int]], limits: ParseLimits
) -> tuple[list[_Candidate], bool]:
    """Decode JSON at each ``[``/``{`` in ``regions`` (at most ``max_candidates``).

    A position inside a value already decoded, or inside text that failed as JSON, is not
    tried again: an intact part inside a broken list is not taken for the plan.
    """
    candidates: list[_Candidate] = []
    resume = 0
    for low, high in regions:
        for match in _START.finditer(text, low, high):
            start = match.start()
            if start < resume:
                continue
            if len(candidates) >= limits.max_candidates:
                return candidates, True
            candidate = _decode_at(text, start, limits)
            candidates.append(candidate)
            if candidate.failure is None or candidate.significant:
                resume = candidate.end
    return candidates, False


def _decode_at(text: str, start: int, limits: ParseLimits) -> _Candidate:
    depth, stop, closed = _extent_at(text, start)
    line, column = _line_col(text, start)
    if depth > limits.max_depth:
        return _Candidate(start, max(stop, start + 1), failure=_too_deep(line, column, limits))
    try:
        value, end = _DECODER.raw_decode(text, start)
    except json.JSONDecodeError as error:
        significant = closed or bool(
            _NON_SPACE.search(text, start + 1, error.pos) or _LOOKS_LIKE_JSON.match(text, error.pos)
        )
        end = max(error.pos, stop, start + 1)  # skip what the value spans, to its brackets
        return _Candidate(start, end, failure=_bad_json(text, error), significant=significant)
    except RecursionError:  # defensive: the extent scan should have caught it
        return _Candidate(start, max(stop, start + 1), failure=_too_deep(line, column, limits))
    except ValueError as error:  # defensive: e.g. a number Python cannot convert
        message = (
            f"A number in the JSON starting at line {line} cannot be read ({error}). Use plain "
            f"numbers in mm, such as 120 or 12.5."
        )
        failure = ("format.bad_number", message, f"line {line}")
        return _Candidate(start, max(stop, start + 1), failure=failure)
    return _Candidate(start, end, value=value)


def _extent_at(text: str, start: int) -> tuple[int, int, bool]:
    """How deep the JSON-looking value at ``start`` nests, where it ends, and if it closes.

    A linear scan over tokens, done before decoding so deep nesting never reaches the
    decoder's recursion. It is lenient where LLMs are (single quotes, comments, unquoted keys,
    Python literals), so a broken value still spans its brackets, and stops at text that cannot
    be part of a value (a prose word, ``<``), so prose braces do not count.
    """
    depth = deepest = 0
    for match in _SCAN_TOKEN.finditer(text, start):
        token = match.group()
        head = token[0]
        if head in "[{":
            depth += 1
            deepest = max(deepest, depth)
            if head == "{" and not _OBJECT_OPEN.match(text, match.end()):
                return deepest, match.end(), False
        elif head in "]}":
            depth -= 1
            if depth <= 0:
                return deepest, match.end(), True
        elif head in "\"'/":
            if len(token) == 1:  # an unclosed string or comment, or a lone '/'
                return deepest, match.start(), False
        elif head.isalpha() or head == "_":
            if token not in _WORDS and not token.endswith(":"):  # a prose word
                return deepest, match.start(), False
        elif not (head == "-" or head.isdigit()):
            return deepest, match.start(), False
    return deepest, len(text), False


def _too_deep(line: int, column: int, limits: ParseLimits) -> tuple[str, str, str | None]:
    message = (
        f"The JSON starting at line {line}, column {column} is nested more than "
        f"{limits.max_depth} levels deep. A plan is a list of part objects whose Modifications "
        f"and Connections are lists of flat objects (4 levels)."
    )
    return ("format.too_deep", message, f"line {line}, column {column}")


def _bad_json(text: str, error: json.JSONDecodeError) -> tuple[str, str, str | None]:
    pos = error.pos
    near = text[max(0, pos - 30) : pos + 30]
    following = text[pos : pos + 1]
    before = text[:pos].rstrip()[-1:]
    rest = text[pos:].strip()
    if not rest or rest.startswith("```") or error.msg.startswith("Unterminated string"):
        hint = "The JSON is cut off: output the complete plan, closing every [ and {."
    elif following == "'":
        hint = 'Use double quotes (") for keys and strings, not single quotes.'
    elif following in "/#":
        hint = "JSON has no comments: remove them."
    elif following in "]}" and before == ",":
        hint = "Remove the trailing comma before this bracket."
    elif error.msg.startswith("Invalid control character"):
        hint = "A string holds a raw line break or tab: keep each string on one line."
    elif error.msg.startswith("Expecting property name") and _LOOKS_LIKE_JSON.match(text, pos):
        hint = 'Put every key in double quotes, e.g. "Name".'
    else:
        hint = _JSON_RULES
    reason = re.sub(r"\s+at$", "", error.msg)
    message = (
        f"The JSON could not be read: {reason} at line {error.lineno}, column {error.colno} "
        f"(near {near!r}). {hint}"
    )
    if hint != _JSON_RULES:
        message += f" {_JSON_RULES}"
    return ("format.bad_json", message, f"line {error.lineno}, column {error.colno}")


def _locate(value: Any, depth: int = 0) -> tuple[list[Any], bool] | None:
    """The part list inside a JSON value and whether it was a single part object, or None.

    A list is taken as it is. An object gives the list under a key named like PARTS / PLAN /
    CRAFT / ASSEMBLY / COMPONENTS / TEMPLATE (looking inside an object found there); else it is
    a single part if it has a Name; else its only non-empty list of objects.
    """
    if isinstance(value, list | tuple):
        return list(value), False
    if not isinstance(value, Mapping) or depth > 3:
        return None
    for key, child in value.items():
        if isinstance(key, str) and normalize_token(key) in PLAN_KEYS:
            if isinstance(child, list | tuple):
                return list(child), False
            found = _locate(child, depth + 1) if isinstance(child, Mapping) else None
            if found is not None and _plan_like(found[0]):
                return found
    if any(isinstance(key, str) and normalize_token(key) == "NAME" for key in value):
        return [value], True
    lists = [
        child
        for child in value.values()
        if isinstance(child, list | tuple)
        and child
        and all(isinstance(item, Mapping) for item in child)
    ]
    return (list(lists[0]), False) if len(lists) == 1 else None


def _plan_like(parts: list[Any]) -> bool:
    return any(isinstance(item, Mapping) for item in parts)


def _choose(text: str, candidates: list[_Candidate], run: _Run) -> _Candidate | None:
    """The last plan-like candidate (a list before a lone part object), with warnings."""
    plans: list[tuple[_Candidate, bool]] = []
    for candidate in candidates:
        if candidate.failure is None:
            found = _locate(candidate.value)
            if found is not None and _plan_like(found[0]):
                plans.append((candidate, found[1]))
    if not plans:
        return None
    pool = [candidate for candidate, single in plans if not single] or [c for c, _ in plans]
    chosen = pool[-1]
    if len(pool) > 1:
        lines = ", ".join(str(_line_col(text, c.start)[0]) for c in pool)
        run.warn(
            f"The answer holds {len(pool)} JSON plans (starting at lines {lines}); the last one "
            f"was used. Output exactly one plan."
        )
    for candidate in candidates:
        later = candidate.start > chosen.start
        if candidate.failure is not None and candidate.significant and later:
            run.warn(
                f"JSON-looking text after the plan was ignored because it could not be read: "
                f"{candidate.failure[1]}"
            )
    return chosen


def _report_no_plan(text: str, candidates: list[_Candidate], exhausted: bool, run: _Run) -> None:
    """No plan-like JSON: report the most substantial attempt (the longest), or no JSON."""
    options = [c for c in candidates if c.failure is None or c.significant]
    if not options:
        tried = (
            f" (only the first {run.limits.max_candidates} '[' and '{{' were tried as JSON starts)"
            if exhausted
            else ""
        )
        run.fail(
            "format.no_json",
            f"No JSON was found in the answer{tried}. Output the plan as one JSON list of parts, "
            f"best in a ```json fenced block: {PART_EXAMPLE}",
        )
        return
    best = max(options, key=lambda c: c.end - c.start)
    if best.failure is not None:
        code, message, location = best.failure
        run.fail(code, message, location)
    else:
        _no_parts(run, best.value, f"line {_line_col(text, best.start)[0]}")


def _no_parts(run: _Run, value: Any, location: str | None = None) -> None:
    run.fail(
        "format.no_parts",
        f"The JSON holds no parts: it is {_describe(value)}. Output the plan as a JSON list of "
        f"part objects: {PART_EXAMPLE}",
        location,
    )


def _describe(value: Any) -> str:
    if isinstance(value, list | tuple):
        if not value:
            return "an empty list"
        kinds = sorted({_json_type(item).split(" ")[-1] for item in value})
        return f"a list of {len(value)} item(s) ({', '.join(kinds)}), not of part objects"
    if isinstance(value, Mapping):
        found = _locate(value)
        if found is not None:
            return f"an object whose part list is {_describe(found[0])}"
        keys = [repr(_truncate(str(key), 40)) for key in list(value)[:8]]
        return f"an object with keys {', '.join(keys)}" if keys else "an empty object"
    return _json_type(value)


def _check_part_count(parts: list[Any], run: _Run) -> list[Any] | None:
    if len(parts) > run.limits.max_parts:
        run.fail(
            "format.too_many_parts",
            f"The plan has {len(parts)} parts; at most {run.limits.max_parts} are allowed. Use "
            f"fewer parts (larger objects).",
            parts=len(parts),
            max_parts=run.limits.max_parts,
        )
        return None
    return parts


# ----------------------------------------------------------------------------------- parts

_CHILD_MODELS: dict[tuple[type[BaseModel], str], type[BaseModel]] = {
    (Part, "Modifications"): Modification,
    (Part, "Connections"): Connection,
}


def _one_of(enum: type[Any]) -> str:
    return "one of " + ", ".join(allowed_values(enum))


_FIELD_HELP: dict[tuple[type[BaseModel], str], str] = {
    (Part, "Name"): "a unique name: the part type, '_' and a numeral, e.g. 'Leg_1'",
    (Part, "Available_obj"): "the name of one of the available objects, e.g. 'beam_150x20x20'",
    (Part, "Orientation"): (
        "[dim_x, dim_y, dim_z] in mm for a cuboid (its dimensions in any order), or the "
        f"direction of a cylinder's axis, {_one_of(CylinderAxis)}"
    ),
    (Part, "Modifications"): (
        'a list of holes, each {"Name", "Type": "HOLE", "Align_x", "Align_y", "Align_z"} '
        "(may be empty: [])"
    ),
    (Part, "Connections"): (
        'a list of connections, each {"to_part", "contact_type", "type", ...} (may be empty: [])'
    ),
    (Part, "exec_function"): "true or false",
    (Modification, "Name"): "a name unique within the part, e.g. 'Hole_1'",
    (Modification, "Type"): "HOLE",
    (Modification, "Align_x"): _one_of(HoleAlignX),
    (Modification, "Align_y"): _one_of(HoleAlignY),
    (Modification, "Align_z"): _one_of(HoleAlignZ),
    (Connection, "to_part"): "the Name of the part this part connects to",
    (Connection, "contact_type"): _one_of(ContactType),
    (Connection, "type"): _one_of(JointType),
    (Connection, "to_face"): _one_of(Face) + " (a face of this part)",
    (Connection, "align_x"): _one_of(AlignX),
    (Connection, "align_y"): _one_of(AlignY),
    (Connection, "align_z"): _one_of(AlignZ),
    (Connection, "to_modification"): "the Name of the HOLE of to_part that this part goes into",
}
"""What each field holds, in the paper's spelling, for missing-field and wrong-type messages."""

_ENTRY_NAMES = {Modification: "a hole", Connection: "a connection", Part: "a part"}


@cache
def _paper_fields(model: type[BaseModel]) -> dict[str, str]:
    """``normalize_token(field name or alias)`` -> the field's spelling in the paper."""
    spelled: dict[str, str] = {}
    for name, info in model.model_fields.items():
        paper = info.alias or name
        spelled[normalize_token(name)] = paper
        spelled[normalize_token(paper)] = paper
    return spelled


def _field(model: type[BaseModel] | None, key: Any) -> tuple[str, type[BaseModel] | None]:
    """A key's paper spelling in ``model`` (or the key itself) and the model of its items."""
    if model is None or not isinstance(key, str):
        return (key if isinstance(key, str) else repr(key)), None
    paper = _paper_fields(model).get(normalize_token(key))
    if paper is None:
        return key, None
    return paper, _CHILD_MODELS.get((model, paper))


def _raw_name(raw: Any) -> str | None:
    """The part's Name as written, if it is a short printable string."""
    if isinstance(raw, Mapping):
        for key, value in raw.items():
            if isinstance(key, str) and normalize_token(key) == "NAME" and isinstance(value, str):
                name = value.strip()
                if 0 < len(name) <= 64 and name.isprintable():
                    return name
    return None


def _validate_parts(
    parts: list[Any], scene: Scene, run: _Run, validators: Sequence[str] | None
) -> CraftPlan:
    """Validate each part alone, then run the cross-part validators on those that passed."""
    parsed: list[Part] = []
    unparsed: set[str] = set()
    for number, raw in enumerate(parts, start=1):
        name = _raw_name(raw)
        label = f"part '{name}' (#{number})" if name else f"part #{number}"
        if not isinstance(raw, Mapping):
            unparsed.add(f"#{number}")
            run.fail(
                "format.bad_type",
                f"{label}: each part must be a JSON object like {PART_OBJECT}; got "
                f"{_json_type(raw)}.",
                label,
                value=raw,
            )
            continue
        part = _validate_part(raw, label, run) if _check_structure(raw, label, run) else None
        if part is not None:
            parsed.append(part)
        else:  # "#n" stands for a failed part without a readable name (never a valid Name)
            unparsed.add(name or f"#{number}")
    run.measurements.update(parts=len(parts), parsed_parts=len(parsed))
    plan = CraftPlan(tuple(parsed))
    context = ValidationContext(plan=plan, scene=scene, unparsed_parts=frozenset(unparsed))
    run.merge(run_validators(context, "format", names=validators))
    return plan


def _check_structure(raw: Mapping[Any, Any], label: str, run: _Run) -> bool:
    """Check the limits and the values JSON cannot hold in one part; True when none is broken."""
    limits = run.limits
    before = len(run.failures) + run.omitted
    stack: list[tuple[Any, str, type[BaseModel] | None]] = [(raw, label, Part)]
    while stack:
        node, where, model = stack.pop()
        if isinstance(node, _BadNumber) or (isinstance(node, float) and not math.isfinite(node)):
            shown = node.describe() if isinstance(node, _BadNumber) else str(node)
            run.fail(
                "format.bad_number",
                f"{where}: {shown} is not a usable number; write a finite number in mm such as "
                f"120 or 12.5 (no NaN or Infinity, at most {MAX_INT_DIGITS} digits).",
                where,
                value=shown,
            )
        elif isinstance(node, int) and not isinstance(node, bool) and node.bit_length() > 212:
            run.fail(
                "format.bad_number",
                f"{where}: a number with more than {MAX_INT_DIGITS} digits is not usable; write "
                f"a number in mm such as 120.",
                where,
            )
        elif isinstance(node, str):
            _check_string(node, where, "", run)
        elif isinstance(node, Mapping):
            _check_keys(node, where, model, run)
            children = []
            for key, child in node.items():
                name, child_model = _field(model, key)
                children.append((child, f"{where} > {_truncate(name, 40)}", child_model))
            stack += reversed(children)
        elif isinstance(node, list | tuple):
            if len(node) > limits.max_list_items:
                run.fail(
                    "format.too_many_items",
                    f"{where} has {len(node)} entries; at most {limits.max_list_items} are "
                    f"allowed. Keep only the entries the craft needs.",
                    where,
                    items=len(node),
                    max_items=limits.max_list_items,
                )
            items = [(item, f"{where}[{i}]", model) for i, item in enumerate(node)]
            stack += reversed(items[: limits.max_list_items])
    return len(run.failures) + run.omitted == before


def _check_string(text: str, where: str, what: str, run: _Run) -> None:
    if len(text) > run.limits.max_string_chars:
        run.fail(
            "format.too_long",
            f"{where}: a {what}string of {len(text)} characters; at most "
            f"{run.limits.max_string_chars} are allowed. Names are short, e.g. 'Leg_1'.",
            where,
            chars=len(text),
            max_chars=run.limits.max_string_chars,
        )
    elif any("\ud800" <= ch <= "\udfff" for ch in text):
        run.fail(
            "format.bad_encoding",
            f"{where}: a {what}string holds an invalid escape (a lone surrogate such as "
            f"\\ud800); use plain text.",
            where,
        )


def _check_keys(
    node: Mapping[Any, Any], where: str, model: type[BaseModel] | None, run: _Run
) -> None:
    for key in node:
        if isinstance(key, str):
            _check_string(key, where, "key ", run)
    if model is None:
        return
    repeated = [[key] for key in getattr(node, "duplicates", ())]
    groups: dict[str, list[str]] = {}
    for key in node:
        if isinstance(key, str):
            groups.setdefault(normalize_token(key), []).append(key)
    repeated += [keys for keys in groups.values() if len(keys) > 1]
    for keys in repeated:
        shown = " and ".join(repr(_truncate(key, 40)) for key in keys)
        verb = "give the same field" if len(keys) > 1 else "is given"
        run.fail(
            "format.duplicate_field",
            f"{where}: {shown} {verb} more than once (field names ignore case and '-'); give "
            f"each field once.",
            where,
            fields=keys,
        )


def _validate_part(raw: Mapping[Any, Any], label: str, run: _Run) -> Part | None:
    """``Part.model_validate`` with each pydantic error turned into a located failure."""
    try:
        return Part.model_validate(raw)
    except ValidationError as error:
        items = error.errors(include_url=False)
    except (TypeError, ValueError, RecursionError) as error:  # defensive: odd Python input
        run.fail("format.bad_value", f"{label}: the part cannot be read ({error}).", label)
        return None
    for item in items:
        _report_error(item, label, run)
    return None


def _report_error(item: Mapping[str, Any], label: str, run: _Run) -> None:
    kind: str = item["type"]
    value = item.get("input")
    owner: type[BaseModel] = Part
    model: type[BaseModel] | None = Part
    field: str | None = None
    path = label
    for element in item["loc"]:
        if isinstance(element, int):
            path += f"[{element}]"
            continue
        owner = model or owner
        field, model = _field(model, element)
        path += f" > {_truncate(field, 40)}"
    entry = bool(item["loc"]) and isinstance(item["loc"][-1], int)  # an entry of a list
    details: dict[str, Any] = {"field": field, "value": value, "error": kind}
    if kind.startswith("format."):
        code, body = kind, item["msg"]
        details.update({k: v for k, v in (item.get("ctx") or {}).items() if k != "value"})
    elif kind == "missing":
        code = "format.missing_field"
        holds = _FIELD_HELP.get((owner, field or ""), "a value")
        body = f"missing field '{field}': it holds {holds}"
    elif kind == "extra_forbidden":
        code = "format.unknown_field"
        allowed = list(dict.fromkeys(_paper_fields(owner).values()))
        matches = close_matches(str(field), allowed, key=normalize_token, n=1)
        body = (
            f"unknown field '{_truncate(str(field), 40)}' in {_ENTRY_NAMES[owner]}."
            f"{did_you_mean(matches)} Allowed fields: {', '.join(allowed)}."
        )
        details.update(allowed=allowed, close_matches=matches)
    elif kind.endswith("_type"):
        code = "format.bad_type"
        if entry and model is not None:
            body = f"each entry must be an object ({_ENTRY_NAMES[model]}), got {_json_type(value)}"
        else:
            expected = _FIELD_HELP.get((owner, field or ""), item["msg"].lower())
            body = f"{field} must be {expected}; got {_value_text(value)}"
    else:
        code, body = "format.bad_value", f"{item['msg']} (got {_value_text(value)})"
    run.fail(code, f"{path}: {body}", path, **details)
