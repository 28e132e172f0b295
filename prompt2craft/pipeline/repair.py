"""``repair``: a failure-guided local search for a few small edits that make a failed plan pass.

The stages are the oracle (format, position, then physics for candidates that get that far). The
failures point at what to edit: the colliding pair, the part of an inconsistent cycle, the hole
that breaks out, the part that touched the ground, the joint that separated, the wheels that did
not turn. Before those, a part that differs from all its siblings (same name stem) is made like
them (the same kinds of edit: an object swap, a reorientation, a contact or hole token).
Candidates are judged breadth-first by number of edits (fewest first), in the order the edits are
generated (odd parts out, then failure by failure as reported, then part name, then field; the
part deletions of a node last), the cheap stages for all candidates of a node before physics on
those that pass position, so the result is deterministic. The edits are the plan-edit vocabulary
of ``prompt2craft.model.edits``.

The craft stays what it is: a part is never deleted when that leaves fewer parts of a role than
the category requires (``Category.required``: a table keeps its four legs, a chair its backrest),
and a candidate that passes with a deletion is kept only as a fallback while the search goes on
for one that keeps every part; a deletion that remains is reported (``RepairResult.deleted_parts``).

The search is bounded by a count of candidates judged (``max_candidates``, default
``DEFAULT_MAX_CANDIDATES``), so its result depends on the options only, never on the machine's
speed or load; the wall-clock ``budget_s`` (default ``DEFAULT_BUDGET_S``) is only a safety cap,
and when it fires the result says so (``RepairResult.stopped == "budget_s"``, also in a sweep's
run log): that result may differ on another machine.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections import Counter
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ConfigDict

from prompt2craft.errors import ConfigurationError
from prompt2craft.model.category import count_roles, guess_required_parts, part_role
from prompt2craft.model.edits import (
    ALIGN_TOKENS,
    CYLINDER_AXES,
    EDITS,
    FACE_AXIS,
    FACES,
    HOLE_POSITIONS,
    DropPart,
    MoveHole,
    PlanEdit,
    PlanParts,
    SetAlign,
    SetFace,
    SetJoint,
    SetOrientation,
    SwapObject,
    TurnAxis,
    plan_parts,
)
from prompt2craft.model.plan import CraftPlan
from prompt2craft.model.verdict import Verdict
from prompt2craft.pipeline.repair_defaults import DEFAULT_BUDGET_S, DEFAULT_MAX_CANDIDATES
from prompt2craft.stages.judge import Judge

Parts = PlanParts
SIBLINGS = "as its siblings"
Path = tuple[PlanEdit, ...]

STOPPED = ("max_candidates", "budget_s")
"""``RepairResult.stopped``: the bound that ended a search before its neighbourhood was done."""


class RepairResult(BaseModel):
    """What ``repair`` found.

    Attributes:
        ok: True when the returned plan passes every stage.
        outcome: ``"passed already"``, ``"repaired"``, ``"no repair within budget"`` (none
            found: ``stopped`` says whether a bound ended the search or every candidate within
            ``max_edits`` was judged) or ``"nothing to repair"`` (the answer holds no plan:
            format failures are re-prompted, not repaired).
        plan: The repaired plan (or the original when it passed already); None otherwise.
        edits: The edits, in words, in the order applied.
        candidates: Candidate plans judged.
        elapsed_s: Wall time of the search (s).
        stopped: What ended the search before its whole neighbourhood was judged:
            ``"max_candidates"`` (the count: the same on every machine), ``"budget_s"`` (the
            wall-clock safety cap fired: this result depends on the machine's speed and load),
            or None (a repair was found, or every candidate was judged). A repair found before
            either bound is None.
        verdict: The verdict of ``plan`` (or of the original answer when nothing was found).
        partial: When nothing was found: the fewest edits of the candidate that got furthest
            past the original's failed stage (empty when no candidate got further); a feedback
            re-prompt of the ``repair`` strategy sends them as a hint.
        partial_failed_stage: The stage where that candidate failed in turn.
        edit_kinds: The kind of each edit of ``edits`` (``set_align``, ``drop_part``, ...; the
            ``kind`` of ``prompt2craft.model.edits``), in the same order.
        deleted_parts: The parts the edits delete (``drop_part``): never one a required role
            needs, and only when no candidate keeping every part passed; empty otherwise.
        required_parts: Role -> the fewest parts of it the search kept (a deletion below it is
            never tried): the category's ``required`` parts, or as guessed from the plan's part
            names, or as given.
        required_from: Where ``required_parts`` came from: ``"category table"``, ``"guessed:
            table"`` (the category was not given; ``guess_required_parts``), ``"given"``, or
            None (no requirement: any part may be deleted).
    """

    model_config = ConfigDict(frozen=True)

    ok: bool
    outcome: str
    plan: CraftPlan | None
    edits: tuple[str, ...] = ()
    candidates: int = 0
    elapsed_s: float = 0.0
    stopped: str | None = None
    verdict: Verdict
    partial: tuple[str, ...] = ()
    partial_failed_stage: str | None = None
    edit_kinds: tuple[str, ...] = ()
    deleted_parts: tuple[str, ...] = ()
    required_parts: dict[str, int] = {}
    required_from: str | None = None

    @property
    def timed_out(self) -> bool:
        """True when the wall-clock safety cap ended the search (``stopped == "budget_s"``)."""
        return self.stopped == "budget_s"

    def summary(self) -> str:
        """One line: the outcome, the edit kinds (counted), the deleted parts, and the
        wall-clock cap when it fired."""
        kinds = ", ".join(f"{kind} x{n}" for kind, n in Counter(self.edit_kinds).items())
        text = f"{self.outcome}" + (f" by {kinds}" if kinds else "")
        if self.deleted_parts:
            text += f"; deleted (not required): {', '.join(self.deleted_parts)}"
        if self.timed_out:
            text += "; stopped by the wall-clock cap (budget_s)"
        return text

    def __str__(self) -> str:
        head = f"{self.outcome}: {len(self.edits)} edit(s), {self.candidates} candidate(s) judged"
        lines = [f"{head} in {self.elapsed_s:.2f} s"]
        lines += [f"  - {edit}" for edit in self.edits]
        if self.timed_out:
            lines.append(
                f"  stopped by the wall-clock safety cap (budget_s) after {self.candidates} "
                f"candidate(s): this result depends on the machine's speed; raise budget_s or "
                f"lower max_candidates for one that does not"
            )
        elif self.stopped == "max_candidates":
            lines.append(f"  stopped at max_candidates ({self.candidates} judged)")
        if self.deleted_parts:
            lines.append(
                f"  deleted {', '.join(self.deleted_parts)} (not required; no candidate that "
                f"kept every part passed)"
            )
        if not self.ok:
            lines.append(f"  {self.verdict.summary()}")
        if self.partial:
            lines.append(f"  closest: past the {self.verdict.failed_stage} stage with")
            lines += [f"  - {edit}" for edit in self.partial]
            lines.append(f"    then failing in {self.partial_failed_stage}")
        return "\n".join(lines)


def repair(
    answer: Any,
    *,
    category: Any = None,
    function: str | None = None,
    function_test: Any = None,
    scene: Any = None,
    validators: Any = None,
    budget_s: float | None = DEFAULT_BUDGET_S,
    max_edits: int = 2,
    max_candidates: int | None = DEFAULT_MAX_CANDIDATES,
    seed: int = 0,
    judge: Judge | None = None,
    required_parts: Mapping[str, int] | None = None,
) -> RepairResult:
    """Search the neighbourhood of a failed plan for a few edits that make it pass.

    Args:
        answer: A raw answer, parsed JSON or a ``CraftPlan`` (as ``judge`` takes).
        category, function, function_test, scene, validators: As for ``judge``.
        budget_s: The wall-clock safety cap of the search (s; None: none). Not the bound a
            search is meant to meet (``max_candidates`` is): when it fires, the result says so
            (``stopped == "budget_s"``) and may differ on another machine or under load.
        max_edits: The most edits combined in one candidate.
        max_candidates: The most candidates judged (None: no count; the neighbourhood within
            ``max_edits`` is finite). The bound that makes a result independent of the
            machine's speed: same options, same candidates in the same order, same result.
        seed: The physics tests' seed.
        judge: An already built ``Judge`` (a pipeline's) instead of the arguments above; a
            ``category`` given with it still sets the required parts, else the judge's own
            ``category`` does (``Pipeline.judge_for`` sets it, so pipelines and sweeps use the
            real category, never a guess).
        required_parts: Role -> the fewest parts of it a candidate keeps (``{}``: none). None:
            the ``category``'s ``required`` parts, or, without a category, those of the
            registered categories the plan's part names match best (``guess_required_parts``).

    Edits (each guided by a failure, never blind enumeration): a Surface connection's
    ``to_face`` or one ``align_*`` token; a cuboid's orientation permuted or a cylinder's axis
    turned; an object swapped for the nearest one of the same shape in the scene (or for the one
    all the part's siblings use); a hole moved
    to the CENTER of its face; a joint toggled between FIXED and NON_FIXED where the failure
    points at it; a part dropped that is not an ``exec_function`` part and whose removal keeps
    the plan connected and no required role short (tried last, and taken only when no candidate
    that keeps every part passes).

    Raises:
        ConfigurationError: a bad ``budget_s``, ``max_edits`` or ``max_candidates``.
        InternalError: judging the original or a candidate failed inside prompt2craft (kernel,
            coal, decomposition, MuJoCo): the search ends by raising it, since a candidate that
            could not be judged is neither a pass nor a failure.
    """
    number = isinstance(budget_s, int | float) and not isinstance(budget_s, bool)
    if budget_s is not None and (not number or not 0 < budget_s < float("inf")):
        raise ConfigurationError(
            f"repair budget_s must be a number of seconds > 0 (the wall-clock safety cap) or "
            f"None, got {budget_s!r}"
        )
    if isinstance(max_edits, bool) or not isinstance(max_edits, int) or max_edits < 1:
        raise ConfigurationError(f"repair max_edits must be a whole number >= 1, got {max_edits!r}")
    whole = isinstance(max_candidates, int) and not isinstance(max_candidates, bool)
    if max_candidates is not None and (not whole or max_candidates < 1):
        raise ConfigurationError(
            f"repair max_candidates must be a whole number >= 1 or None, got {max_candidates!r}"
        )
    start = time.perf_counter()
    judge = judge or Judge.create(
        category=category,
        function=function,
        function_test=function_test,
        scene=scene,
        validators=validators,
    )
    original = judge(answer, seed=seed)
    if original.ok:
        return RepairResult(
            ok=True, outcome="passed already", plan=original.plan, verdict=original,
            elapsed_s=time.perf_counter() - start,
        )  # fmt: skip
    if original.plan is None:
        return RepairResult(
            ok=False, outcome="nothing to repair", plan=None, verdict=original,
            elapsed_s=time.perf_counter() - start,
        )  # fmt: skip
    parts = plan_parts(original.plan)
    if category is None and judge is not None:
        category = judge.category  # a pipeline's or a sweep's judge knows its category
    required, source = _required(required_parts, category, parts)
    cheap = dataclasses.replace(judge, function_test=None)  # format and position only
    seen = {_key(parts)}
    frontier: list[tuple[Parts, Path, Verdict]] = [(parts, (), original)]
    search = _Search(original, start, budget_s, max_candidates, required, source)
    for _depth in range(max_edits):
        following: list[tuple[Parts, Path, Verdict]] = []
        for current, done, verdict in frontier:
            # Cheap stages first for every candidate of this node, physics only on the ones that
            # pass position, in generation order (the most likely edits first, deletions last).
            physics: list[tuple[Parts, Path]] = []
            for edit in _ordered_edits(current, verdict, judge, required):
                if search.exhausted("cheap"):
                    return search.result()
                candidate = edit.apply(current)
                key = _key(candidate)
                if key in seen:
                    continue
                seen.add(key)
                search.judged += 1
                began = time.perf_counter()
                result = cheap(candidate, seed=seed)
                search.took("cheap", began)
                edits = (*done, edit)
                if result.ok and judge.function_test is not None:
                    physics.append((candidate, edits))
                    continue
                if result.ok:
                    if search.passed(judge(candidate, seed=seed), edits):
                        return search.result()
                    continue
                search.note(result, edits)
                if result.plan is not None and _score(result) >= _score(verdict):
                    following.append((candidate, edits, result))
            for candidate, edits in physics:
                if search.exhausted("physics"):
                    return search.result()
                began = time.perf_counter()
                result = judge(candidate, seed=seed)
                search.took("physics", began)
                if result.ok:
                    if search.passed(result, edits):
                        return search.result()
                    continue
                search.note(result, edits)
                if result.plan is not None and _score(result) >= _score(verdict):
                    following.append((candidate, edits, result))
        # the furthest first; on a tie, the fewer deletions (stable otherwise)
        following.sort(key=lambda item: (_score(item[2]), -_deletions(item[1])), reverse=True)
        frontier = following[:8]
    return search.result()  # every candidate within max_edits was judged: stopped is None


def _required(
    given: Mapping[str, int] | None, category: Any, parts: Parts
) -> tuple[dict[str, int], str | None]:
    """The required parts of a search and where they come from (``RepairResult``)."""
    if given is not None:
        good = isinstance(given, Mapping) and all(
            isinstance(role, str) and isinstance(n, int) and not isinstance(n, bool) and n >= 0
            for role, n in given.items()
        )
        if not good:
            raise ConfigurationError(
                f"repair required_parts must map part roles (name stems) to whole numbers >= 0, "
                f"got {given!r}"
            )
        return dict(given), "given"
    if category is not None:
        from prompt2craft.model.category import get_category

        found = get_category(category) if isinstance(category, str) else category
        return found.required, f"category {found.name}"
    guessed, names = guess_required_parts(part["Name"] for part in parts)
    return (guessed, f"guessed: {', '.join(names)}") if names else ({}, None)


def _deletions(edits: Path) -> int:
    return sum(edit.deletes_part for edit in edits)


def repairs_by_kind(records: Iterable[Any]) -> dict[str, int]:
    """How many successful repairs used each edit kind (a repair counts once per kind it used).

    ``records``: a sweep's run-log ``repair`` records (``{"type": "repair", "repair": {...}}``),
    ``RepairResult`` dicts (``model_dump()``) or ``RepairResult`` objects, mixed; other records
    and failed searches are skipped. The kinds come from ``edit_kinds``, or for a record written
    before it existed from the edit texts. Keys in the vocabulary's order (``EDITS``), then
    ``"unknown"``; a kind no repair used is left out. ``drop_part`` counts the repairs that
    deleted a part.
    """
    counts: Counter[str] = Counter()
    for record in records:
        found: Any = record.model_dump() if isinstance(record, RepairResult) else record
        if not isinstance(found, Mapping):
            continue
        if found.get("type") == "repair" or isinstance(found.get("repair"), Mapping):
            found = found.get("repair")
        if not isinstance(found, Mapping) or not found.get("ok") or not found.get("edits"):
            continue
        kinds = found.get("edit_kinds") or [_kind_of_text(text) for text in found["edits"]]
        counts.update(set(kinds))
    order = [*EDITS, "unknown"]
    order += sorted(set(counts) - set(order))
    return {kind: counts[kind] for kind in order if counts[kind]}


_TEXT_KINDS = (
    ("drop ", "drop_part"),
    (": to_face of its contact with ", "set_face"),
    (" of its contact with ", "set_align"),
    (": joint with ", "set_joint"),
    (": object ", "swap_object"),
    (": orientation ", "set_orientation"),
    (": axis ", "turn_axis"),
    (" declared on ", "flip_connection"),
    (" repeated as ", "repeat_part"),
    (": dropped ", "drop_field"),
    ("parts in the order ", "reorder_parts"),
)


def _kind_of_text(text: str) -> str:
    """The edit kind of an edit's text (``describe()``), for records without ``edit_kinds``."""
    if not isinstance(text, str):
        return "unknown"
    if text.startswith("drop "):
        return "drop_part"
    for marker, kind in _TEXT_KINDS[1:]:
        if marker in text:
            return kind
    if " against " in text:
        return "connect"
    rest = text.partition(": ")[2]
    if rest.startswith(("Align_x ", "Align_y ", "Align_z ")) and " of " in rest:
        return "move_hole"
    return "unknown"


@dataclass
class _Search:
    """The bookkeeping of one search: budget, candidates judged, the closest miss."""

    original: Verdict
    start: float
    budget_s: float | None
    max_candidates: int | None
    required: dict[str, int] = dataclasses.field(default_factory=dict)
    required_from: str | None = None
    judged: int = 0
    closest: tuple[tuple[int, int], tuple[str, ...], str | None] | None = None
    longest: dict[str, float] = dataclasses.field(default_factory=dict)
    fallback: tuple[Verdict, Path] | None = None
    """The first passing candidate that deletes a part, kept while the search goes on for one
    that keeps every part."""
    winner: tuple[Verdict, Path] | None = None
    stopped: str | None = None
    """The bound that ended the search (``RepairResult.stopped``)."""

    def exhausted(self, kind: str) -> bool:
        """True when no new candidate may be judged (``max_candidates`` reached; those already
        judged still get their physics run) or the next judging of ``kind`` (``cheap`` or
        ``physics``) would end past the wall-clock cap, if it took as long as the longest of
        its kind so far. Records which bound fired."""
        limit = self.max_candidates
        if kind == "cheap" and limit is not None and self.judged >= limit:
            self.stopped = "max_candidates"
            return True
        if self.budget_s is None:
            return False
        expected = self.longest.get(kind, 0.0)
        if time.perf_counter() - self.start + expected > self.budget_s:
            self.stopped = "budget_s"
            return True
        return False

    def took(self, kind: str, began: float) -> None:
        self.longest[kind] = max(self.longest.get(kind, 0.0), time.perf_counter() - began)

    def note(self, result: Verdict, edits: Path) -> None:
        """Keep the first candidate (fewest edits) of the best score past the original."""
        score = _score(result)
        if result.stage_reached <= self.original.stage_reached:
            return
        if self.closest is None or score > self.closest[0]:
            self.closest = (score, tuple(e.describe() for e in edits), result.failed_stage)

    def passed(self, result: Verdict, edits: Path) -> bool:
        """A candidate passed: True when the search ends with it (it keeps every part); one
        that deletes a part is kept as the fallback (the first such) and the search goes on."""
        if _deletions(edits):
            if self.fallback is None:
                self.fallback = (result, edits)
            return False
        self.winner = (result, edits)
        return True

    def result(self) -> RepairResult:
        """The winner, else the fallback, else no repair (with the closest miss)."""
        found = self.winner or self.fallback
        common: dict[str, Any] = {
            "candidates": self.judged,
            "stopped": None if self.winner is not None else self.stopped,
            "elapsed_s": time.perf_counter() - self.start,
            "required_parts": self.required,
            "required_from": self.required_from,
        }
        if found is not None:
            verdict, edits = found
            return RepairResult(
                ok=True, outcome="repaired", plan=verdict.plan, verdict=verdict,
                edits=tuple(e.describe() for e in edits),
                edit_kinds=tuple(e.kind for e in edits),
                deleted_parts=tuple(e.part for e in edits if isinstance(e, DropPart)),
                **common,
            )  # fmt: skip
        partial, stage = (self.closest[1], self.closest[2]) if self.closest else ((), None)
        return RepairResult(
            ok=False, outcome="no repair within budget", plan=None, verdict=self.original,
            partial=partial, partial_failed_stage=stage, **common,
        )  # fmt: skip


def _key(parts: Parts) -> str:
    return json.dumps(parts, sort_keys=True)


def _score(verdict: Verdict) -> tuple[int, int]:
    return verdict.stage_reached, -len(verdict.failures)


# ----------------------------------------------------------------------------------------- edits


def _ordered_edits(
    parts: Parts, verdict: Verdict, judge: Judge, required: Mapping[str, int]
) -> Iterator[PlanEdit]:
    """The edits that make a part like all its siblings first, then the failure-guided ones,
    then the part deletions (none that leaves a required role short)."""
    yield from _conform(parts, judge)
    deletions: list[PlanEdit] = []
    for edit in _edits(parts, verdict, judge, required):
        if edit.deletes_part:
            deletions.append(edit)
        else:
            yield edit
    yield from deletions


def _stem(name: str) -> str:
    head, _, tail = name.rpartition("_")
    return head if head and tail.isdigit() else name


def _conform(parts: Parts, judge: Judge) -> Iterator[PlanEdit]:
    """A part that differs from all its siblings (same name stem, at least two others, all of
    them agreeing) in its object, orientation, a Surface contact's ``to_face``/``align_*`` token
    or a hole's position token is made like them: the symmetric plans of the templates (wheels,
    legs, shelves) are broken by one odd part far more often than by a whole group."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for part in parts:
        groups.setdefault(_stem(part["Name"]), []).append(part)
    for _stem_name, group in sorted(groups.items()):
        if len(group) < 3:
            continue
        for part in sorted(group, key=lambda p: p["Name"]):
            others = [p for p in group if p is not part]
            name = part["Name"]
            value = _agreed([p.get("Available_obj") for p in others])
            obj = judge.scene.get(value) if isinstance(value, str) else None
            current = judge.scene.get(part.get("Available_obj", ""))
            if (
                obj is not None
                and current is not None
                and obj.shape == current.shape
                and value != part["Available_obj"]
            ):
                yield _swap_to(name, part["Available_obj"], obj, current.shape, SIBLINGS)
            value = _agreed([p.get("Orientation") for p in others])
            if _permutation(part["Orientation"], value):
                yield SetOrientation(name, part["Orientation"], value, reason=SIBLINGS)
            for index, connection in enumerate(part.get("Connections", [])):
                if connection.get("contact_type") != "Surface":
                    continue
                mates = [_nth(p.get("Connections", []), index) for p in others]
                if any(m is None or m.get("contact_type") != "Surface" for m in mates):
                    continue
                target = connection.get("to_part")
                face = _agreed([m.get("to_face") for m in mates if m is not None])
                if face in FACE_AXIS and face != connection.get("to_face"):
                    old = connection.get("to_face")
                    yield SetFace(name, index, target, old, face, reason=SIBLINGS)
                for field, tokens in ALIGN_TOKENS.items():
                    token = _agreed([m.get(field) for m in mates if m is not None])
                    if field in connection and token in tokens and token != connection[field]:
                        old = connection[field]
                        yield SetAlign(name, index, target, field, old, token, reason=SIBLINGS)
            for index, modification in enumerate(part.get("Modifications", [])):
                mods = [_nth(p.get("Modifications", []), index) for p in others]
                if any(m is None for m in mods):
                    continue
                for key, tokens in HOLE_POSITIONS.items():
                    token = _agreed([m.get(key) for m in mods if m is not None])
                    if token in tokens and token != modification.get(key):
                        hole, old = modification.get("Name"), modification.get(key)
                        yield MoveHole(name, index, hole, key, old, token, reason=SIBLINGS)


def _permutation(old: Any, new: Any) -> bool:
    """``new`` is another axis of a cylinder or another permutation of a cuboid's dimensions."""
    if new is None or new == old or isinstance(new, str) != isinstance(old, str):
        return False
    return isinstance(new, str) or (isinstance(new, list) and sorted(new) == sorted(old))


def _nth(items: list[Any], index: int) -> Any:
    return items[index] if index < len(items) and isinstance(items[index], dict) else None


def _agreed(values: list[Any]) -> Any:
    """The value all of ``values`` share (None when they differ or there are none)."""
    if not values or any(v != values[0] for v in values[1:]):
        return None
    return values[0]


def _edits(
    parts: Parts, verdict: Verdict, judge: Judge, required: Mapping[str, int]
) -> Iterator[PlanEdit]:
    """Edits guided by the verdict's failures, in the order the failures were reported."""
    by_name = {part["Name"]: part for part in parts}
    exec_parts = sorted(name for name, part in by_name.items() if part.get("exec_function"))
    for failure in verdict.failures:
        details = failure.details
        named = [n for n in _names(details) if n in by_name]
        code = failure.code
        if code == "position.insert_mismatch" and details.get("part") in by_name:
            yield from _turn_cylinder(by_name[details["part"]], details.get("hole_axis"))
        if code == "position.hole_breaks_out":
            yield from _center_hole(by_name.get(details.get("host", "")), details.get("hole"))
        if code == "physics.separated":
            yield from _toggle_between(named, by_name, to_fixed=True)
        if code == "physics.rolling.not_enough_rotation":
            yield from _free_wheels(exec_parts, by_name)
        for name in sorted(named):
            yield from _move(by_name[name])
            yield from _move_holes(by_name[name])
            yield from _move_host_holes(by_name[name], by_name)
            yield from _swap(by_name[name], judge)
            yield from _reorient(by_name[name])
        for name in sorted(named):
            if name not in exec_parts:
                yield from _drop(name, parts, required)


def _names(details: dict[str, Any]) -> list[str]:
    names = list(details.get("parts") or [])
    for key in ("part", "to_part", "host"):
        if isinstance(details.get(key), str):
            names.append(details[key])
    turns = details.get("turns")
    if isinstance(turns, dict) and turns:  # the wheels that hardly turned
        most = max((abs(t) for t in turns.values() if isinstance(t, int | float)), default=0.0)
        names += sorted(
            w for w, t in turns.items() if isinstance(t, int | float) and abs(t) < 0.5 * most
        )
    return [n for n in names if isinstance(n, str)]


def _move(part: dict[str, Any]) -> Iterator[PlanEdit]:
    """Each other ``to_face`` and ``align_*`` token of each of its Surface connections."""
    name = part["Name"]
    for index, connection in enumerate(part.get("Connections", [])):
        if connection.get("contact_type") != "Surface":
            continue
        target = connection.get("to_part")
        for field, tokens in ALIGN_TOKENS.items():
            if field not in connection:
                continue
            for token in tokens:
                if token != connection[field]:
                    yield SetAlign(name, index, target, field, connection[field], token)
        for face in FACES:
            if face != connection.get("to_face"):
                yield SetFace(name, index, target, connection["to_face"], face)


def _swap(part: dict[str, Any], judge: Judge) -> Iterator[PlanEdit]:
    """The four nearest objects of the same shape (log-ratio of sorted dimensions)."""
    scene = judge.scene
    current = scene.get(part["Available_obj"])
    if current is None:
        return
    dims = sorted(current.dimensions, reverse=True)
    same = [obj for obj in scene.objects if obj.shape == current.shape and obj.name != current.name]

    def distance(obj: Any) -> float:
        other = sorted(obj.dimensions, reverse=True)
        return sum(abs(math.log(a / b)) for a, b in zip(dims, other, strict=True))

    for obj in sorted(same, key=lambda o: (distance(o), o.name))[:4]:
        yield _swap_to(part["Name"], current.name, obj, current.shape)


def _swap_to(name: str, old: str, obj: Any, shape: str, reason: str = "") -> SwapObject:
    """The object swapped; a cuboid keeps its axis order (the longest edge where it was)."""
    dimensions = tuple(obj.dimensions) if shape == "cuboid" else None
    return SwapObject(name, old, obj.name, dimensions, reason=reason)


def _reorient(part: dict[str, Any]) -> Iterator[PlanEdit]:
    orientation = part["Orientation"]
    name = part["Name"]
    if isinstance(orientation, str):
        for axis in CYLINDER_AXES:
            if axis != orientation:
                yield TurnAxis(name, orientation, axis)
        return
    a, b, c = orientation
    for permuted in ([a, c, b], [b, a, c], [c, b, a]):
        if permuted != list(orientation):
            yield SetOrientation(name, list(orientation), permuted)


def _turn_cylinder(part: dict[str, Any], hole_axis: Any) -> Iterator[PlanEdit]:
    index = "XYZ".index(hole_axis) if hole_axis in ("X", "Y", "Z") else None
    if index is not None and isinstance(part["Orientation"], str):
        axis = CYLINDER_AXES[index]
        yield TurnAxis(part["Name"], part["Orientation"], axis, reason="along its hole")


def _move_holes(part: dict[str, Any], only: Any = None) -> Iterator[PlanEdit]:
    """Each other position token of each of the part's holes (a hole in the wrong place), or of
    the hole named ``only``."""
    for index, modification in enumerate(part.get("Modifications", [])):
        if only is not None and modification.get("Name") != only:
            continue
        for key, tokens in HOLE_POSITIONS.items():
            value = modification.get(key, "")
            if "_" in value:  # the direction token: the hole's axis
                continue
            hole = modification.get("Name")
            for token in tokens:
                if token != value:
                    yield MoveHole(part["Name"], index, hole, key, modification.get(key), token)


def _move_host_holes(part: dict[str, Any], by_name: dict[str, Any]) -> Iterator[PlanEdit]:
    """The holes the part is inserted into, moved (an axle placed by a hole in the wrong place:
    the failure names the axle, not the part with the hole)."""
    for connection in part.get("Connections", []):
        host = by_name.get(connection.get("to_part"))
        if connection.get("contact_type") == "Inserted" and host is not None:
            yield from _move_holes(host, only=connection.get("to_modification"))


def _center_hole(host: dict[str, Any] | None, hole: Any) -> Iterator[PlanEdit]:
    if host is None:
        return
    for index, modification in enumerate(host.get("Modifications", [])):
        if modification.get("Name") != hole:
            continue
        for key in ("Align_x", "Align_y", "Align_z"):
            value = modification.get(key, "")
            if "_" not in value and value != "CENTER":
                yield MoveHole(host["Name"], index, hole, key, modification.get(key), "CENTER")


def _toggle_between(
    names: list[str], by_name: dict[str, Any], *, to_fixed: bool
) -> Iterator[PlanEdit]:
    wanted = "FIXED" if to_fixed else "NON_FIXED"
    for name in sorted(names):
        for index, connection in enumerate(by_name[name].get("Connections", [])):
            if connection.get("to_part") in names and connection.get("type") != wanted:
                target, old = connection["to_part"], connection.get("type")
                yield SetJoint(name, index, target, old, wanted)


def _free_wheels(wheels: list[str], by_name: dict[str, Any]) -> Iterator[PlanEdit]:
    """FIXED connections of the wheels and of the parts fixed to them, made NON_FIXED (one at a
    time): a wheel glued to the body cannot turn."""
    group = set(wheels)
    for name, part in by_name.items():
        for connection in part.get("Connections", []):
            if connection.get("type") == "FIXED" and (
                name in wheels or connection.get("to_part") in wheels
            ):
                group |= {name, connection.get("to_part")}
    for name in sorted(n for n in group if n in by_name):
        for index, connection in enumerate(by_name[name].get("Connections", [])):
            if connection.get("type") == "FIXED" and (
                connection.get("contact_type") == "Inserted" or name in wheels
            ):
                yield SetJoint(name, index, connection["to_part"], "FIXED", "NON_FIXED")


def _drop(name: str, parts: Parts, required: Mapping[str, int]) -> Iterator[PlanEdit]:
    """The part deleted, when that keeps every required role at its count and the rest of the
    plan connected."""
    others = [p for p in parts if p["Name"] != name]
    if not others:
        return
    role = part_role(name, required)
    if (
        role is not None
        and count_roles((p["Name"] for p in others), required)[role] < required[role]
    ):
        return  # a table keeps its legs, a chair its backrest
    links = {
        frozenset((p["Name"], c.get("to_part")))
        for p in others
        for c in p.get("Connections", [])
        if c.get("to_part") != name
    }
    names = {p["Name"] for p in others}
    reached, queue = {next(iter(sorted(names)))}, [next(iter(sorted(names)))]
    while queue:
        current = queue.pop()
        for link in links:
            if current in link:
                for other in link - {current}:
                    if other in names and other not in reached:
                        reached.add(other)
                        queue.append(other)
    if reached != names:
        return
    yield DropPart(name, reason="not a function part; the rest stays connected")
