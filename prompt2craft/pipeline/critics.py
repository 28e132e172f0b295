"""Critics: changes to a passing craft, kept when they pass every stage and raise its IoU."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import string
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from prompt2craft.errors import ConfigurationError, EditError, LLMError, RegistryError
from prompt2craft.model.edits import (
    ALIGN_TOKENS,
    HOLE_POSITIONS,
    PlanEdit,
    PlanParts,
    RepeatPart,
    SetAlign,
    SetOrientation,
    SwapObject,
    apply_edits,
    next_free_name,
    plan_parts,
)
from prompt2craft.pipeline.result import Attempt, CriticRound, CriticStop, redact_messages
from prompt2craft.registry import Component, Registry, to_config

if TYPE_CHECKING:
    from prompt2craft.model.assembly import Assembly
    from prompt2craft.model.category import Category
    from prompt2craft.model.exchange import LLMRequest, LLMResponse
    from prompt2craft.model.plan import CraftPlan
    from prompt2craft.model.scene import Scene
    from prompt2craft.model.verdict import Verdict
    from prompt2craft.prompt.build import Prompt
    from prompt2craft.stages.judge import Judge

__all__ = [
    "DEFAULT_CRITIC_BUDGET_S",
    "DEFAULT_CRITIC_CANDIDATES",
    "DEFAULT_CRITIC_ROUNDS",
    "Candidate",
    "Critic",
    "CriticContext",
    "CriticCraft",
    "CriticRound",
    "LLMCritic",
    "Measured",
    "RoundOutcome",
    "SilhouetteCritic",
    "build_critic",
    "critic_name",
    "critics",
    "critique",
]

DEFAULT_CRITIC_ROUNDS = 3
"""Rounds a critic runs when ``Pipeline(critic=...)`` is given without ``critic_rounds``."""

DEFAULT_CRITIC_CANDIDATES = 60
"""The most candidates one round of the ``silhouette`` critic judges by default: the bound that
makes a round the same on every machine (the default table's whole neighbourhood is below it)."""

DEFAULT_CRITIC_BUDGET_S = 120.0
"""The wall-clock safety cap of one critic round (s), as ``repair``'s: there only for a round
gone wrong; a round it ends says so (``CriticRound.stopped == "budget_s"``)."""

EDIT_KINDS = ("swap", "add", "remove", "turn", "move")
"""The kinds of change the ``silhouette`` critic tries, in its order (``SilhouetteCritic``)."""

DEFAULT_MIN_GAIN = 1e-3
"""The least IoU gain a kept change must bring (a change within it is noise, not a match)."""

CRITIC_TEMPLATE = """\
Your plan passed every test: format, position and the physics test of the function '$function'. \
Now make the craft look more like the object in the photo.
Seen from the camera view that matches the photo best ($view), the craft's silhouette overlaps \
the object's outline in the photo with an IoU of $iou (intersection over union: 1.00 is a \
perfect match, 0.00 no overlap).$render
Revise the plan so that the craft's outline matches the object in the photo more closely: the \
proportions, the sizes of the parts, how many of each part and where they sit. Use only the \
available objects, keep every connection valid and keep the function working. Output the whole \
revised plan as one JSON list of parts in the same format, in a ```json fenced block (text \
around the block is ignored)."""
"""The user message of the ``llm`` critic's request (``string.Template``: ``$function``,
``$view``, ``$iou``, ``$render``; the feedback template's style), after the passing plan as the
assistant's answer."""

CRITIC_PLACEHOLDERS = frozenset({"function", "view", "iou", "render"})


def _check_critic(name: str, obj: Any) -> None:
    if not callable(obj):
        raise RegistryError(
            f"a critic is a Critic subclass or a factory returning a Critic; {name!r} is "
            f"{type(obj).__name__}"
        )


critics: Registry[Any] = Registry(
    "critics", builtin_modules=("prompt2craft.pipeline.critics",), check=_check_critic
)
"""Critics that improve a passing craft's likeness to the photo (``silhouette``, ``llm``).

A critic proposes candidate crafts (``Critic.propose``); the loop judges each one by every stage
(the pipeline's own ``Judge``: format and position first, physics only for a candidate whose
IoU beats the best so far) and keeps the candidate with the highest IoU, when it passes every
stage and raises the IoU by more than ``min_gain``. A round that keeps nothing ends the loop.
The IoU is ``fit_view(assembly, mask)`` of ``prompt2craft.pipeline.image_similarity``: the
best overlap of the craft's silhouette with the photo's object mask over a search of camera
views; the mask (``object_mask(image)``) is computed once per run.

========================  ===================================================================
registered name           what a round does
========================  ===================================================================
``silhouette.v1``         offline (no LLM): a bounded search over valid edits of the passing
                          plan: each group of like parts (same name stem and object) swapped
                          for the nearest objects of the same shape, one of a repeated part
                          (or an axle with its wheels) added or one removed (never below the
                          category's required parts), a
                          group's cuboids turned, a contact's ``align_*`` token or a hole moved;
                          at most ``max_candidates`` (60) judged per round
``llm.v1``                one request to the pipeline's backend: the photo, the craft rendered
                          from the fitted view and the IoU in words; the revised plan is judged
                          like any attempt and kept only when it passes and raises the IoU
========================  ===================================================================

Write your own by subclassing ``Critic`` and implementing ``propose`` (yield plans, parsed JSON,
answer texts or ``Candidate``\\ s), then register it::

    @critics.register("my_lab.wider_top.v1")
    class WiderTop(Critic):
        def propose(self, craft, context):
            for obj in context.scene.objects:
                if obj.shape == "cuboid" and obj.name.startswith("panel_"):
                    parts = [dict(part) for part in craft.parts]
                    top = parts[0]
                    top["Available_obj"] = obj.name
                    top["Orientation"] = oriented_dimensions(top["Orientation"], obj.dimensions)
                    yield Candidate(parts, (f"{top['Name']}: object -> {obj.name}",))
"""


# ----------------------------------------------------------------------------------- the data


@dataclass(frozen=True)
class Candidate:
    """One craft a critic proposes.

    Attributes:
        answer: What is judged: a ``CraftPlan``, paper JSON (a list of part dicts) or an
            answer text (untrusted, as an LLM's).
        edits: The change, in words (what ``CriticRound.edits`` records when it is kept).
        response: The LLM's response it came from (counted as a request), or None.
        messages: The messages of that request (redacted when recorded).
    """

    answer: Any
    edits: tuple[str, ...] = ()
    response: LLMResponse | None = None
    messages: tuple[dict[str, Any], ...] | None = None


@dataclass(frozen=True)
class Measured:
    """A craft's likeness to the photo, as a critic measured it.

    Attributes:
        iou: The silhouette IoU against the photo's object mask (0..1), or None when it could
            not be measured.
        view: The camera view it was measured from (the scorer's object; None when unknown).
        note: Why it could not be measured, or what else the scorer said.
        raw: What the scorer returned (an ``ImageSimilarity``, or a number).
    """

    iou: float | None
    view: Any = None
    note: str = ""
    raw: Any = None

    @property
    def view_words(self) -> str:
        """The view in words (``describe()`` of the view when it has one)."""
        return view_words(self.view)


@dataclass(frozen=True)
class CriticCraft:
    """The current (passing) craft, as a critic's ``propose`` sees it.

    Attributes:
        verdict: Its verdict: passed every stage.
        measured: Its likeness to the photo (``iou``, ``view``).
        round: The round about to run, from 1.
        attempt: The attempt it is (the passing one, or the last kept critic change).
    """

    verdict: Verdict
    measured: Measured
    round: int
    attempt: Attempt

    @property
    def plan(self) -> CraftPlan:
        """The craft's plan."""
        assert self.verdict.plan is not None  # a passing verdict has a plan
        return self.verdict.plan

    @property
    def parts(self) -> PlanParts:
        """The plan as paper JSON (a fresh list of part dicts: safe to change)."""
        return plan_parts(self.plan)

    @property
    def assembly(self) -> Assembly:
        """The posed craft."""
        assert self.verdict.assembly is not None  # a passing verdict has an assembly
        return self.verdict.assembly

    @property
    def iou(self) -> float:
        """The craft's IoU against the photo (measured before the round began)."""
        assert self.measured.iou is not None  # the loop never runs a round without one
        return self.measured.iou


@dataclass(frozen=True)
class CriticContext:
    """What a critic may use besides the craft: the judge, the photo, the LLM.

    Attributes:
        judge: The pipeline's judge (every stage; ``Pipeline.judge_for``).
        seed: The run's seed (the physics tests' and the requests').
        image: The photo as the run was given it (path, bytes, PIL image, array).
        mask: The photo's object mask (``object_mask(image)``: ``.mask``, ``.source``).
        category: The run's category (template, heuristics, ``required`` parts).
        prompt: The run's initial prompt (with the image), for a critic that asks the LLM.
        complete: Sends one request to the pipeline's backend (through its concurrency gate)
            and returns the response; None where no LLM is at hand.
        sample: The chain of the passing attempt (the requests' ``sample``).
    """

    judge: Judge
    seed: int
    image: Any
    mask: Any
    category: Category
    prompt: Prompt | None = None
    complete: Callable[[LLMRequest], LLMResponse] | None = None
    sample: int = 0

    @property
    def scene(self) -> Scene:
        """The available objects (the judge's scene)."""
        return self.judge.scene

    @property
    def required(self) -> dict[str, int]:
        """Role -> the fewest parts of it a craft of the category keeps (``Category.required``)."""
        return self.category.required


@dataclass(frozen=True)
class RoundOutcome:
    """What one round found (``Critic.run_round``).

    Attributes:
        verdict: The kept candidate's verdict (passed every stage), or None: nothing kept.
        measured: Its likeness (or the current craft's when nothing was kept).
        candidate: The kept candidate, or None.
        candidates: Candidates judged.
        requests: LLM requests made.
        cost_usd: Their known cost (None when unknown or none).
        usage: Their token counts, summed.
        stopped: Why the round ended early or kept nothing (``CriticStop``), or None.
        note: What a person should know about it.
        judge_s: Wall time of judging the kept candidate (s).
    """

    verdict: Verdict | None
    measured: Measured
    candidate: Candidate | None = None
    candidates: int = 0
    requests: int = 0
    cost_usd: float | None = None
    usage: dict[str, int] = field(default_factory=dict)
    stopped: CriticStop | None = None
    note: str = ""
    judge_s: float = 0.0


# ----------------------------------------------------------------------------------- the base


class Critic(Component):
    """Base class of critics: subclasses implement ``propose``; the rest is shared.

    ``run_round`` judges what ``propose`` yields, in order, by every stage (format and position
    for each; physics only for a candidate whose IoU beats the best so far) and keeps the
    candidate with the highest IoU that passes every stage and beats the current craft's by
    more than ``min_gain``. It stops at ``max_candidates`` judged (None: all that ``propose``
    yields) or when the wall-clock safety cap ``budget_s`` fires (reported as such). The IoU is
    ``similarity(assembly, mask)``, ``fit_view`` of ``prompt2craft.pipeline.image_similarity``
    unless a subclass overrides it (or a built-in critic is given ``score=``).

    Attributes:
        max_candidates: The most candidates judged per round (None: no count).
        budget_s: The wall-clock safety cap of a round (s; None: none).
        min_gain: The least IoU gain a kept change brings.
    """

    max_candidates: int | None = None
    budget_s: float | None = DEFAULT_CRITIC_BUDGET_S
    min_gain: float = DEFAULT_MIN_GAIN
    asks_llm: bool = False
    """True for a critic whose ``propose`` makes LLM requests (``context.complete``): sweeps run
    only critics that do not (their requests would escape the run log's accounting)."""

    def propose(self, craft: CriticCraft, context: CriticContext) -> Iterable[Any]:
        """The candidates of one round, best guesses first: ``Candidate``\\ s, or plans, paper
        JSON or answer texts (a pair ``(answer, "edit in words")`` names the change)."""
        raise NotImplementedError

    def similarity(self, assembly: Assembly, mask: Any) -> Any:
        """The craft's likeness to the photo: an ``ImageSimilarity`` (``.iou``, ``.view``,
        ``.note``) or a number (the IoU); ``fit_view(assembly, mask)`` by default."""
        score = getattr(self, "_score", None)
        if score is not None:
            return score(assembly, mask)
        from prompt2craft.pipeline.image_similarity import fit_view

        return fit_view(assembly, mask)

    def object_mask(self, image: Any) -> Any:
        """The photo's object mask (``.mask``, ``.source``, ``.reason``): ``object_mask(image)``
        by default; computed once per run."""
        masker = getattr(self, "_mask", None)
        if masker is not None:
            return masker(image)
        from prompt2craft.pipeline.image_similarity import object_mask

        return object_mask(image)

    def screen(self, assembly: Assembly, mask: Any, current: Measured) -> Measured:
        """A quick likeness of a candidate, to pass over the ones that are not better: with
        the built-in measure (``similarity`` not overridden, no ``score=``), ``fit_view``
        started from the current craft's view (``near=``: a candidate differs from it by one
        change, so its best view is close; several times faster than the full search);
        otherwise ``measure``. A candidate whose quick IoU beats the current craft's is then
        measured in full (``measure``) and judged by that, so every IoU a round records is the
        one ``image_similarity`` gives the craft."""
        if not self._quick(current):
            return self.measure(assembly, mask)
        from prompt2craft.pipeline.image_similarity import fit_view

        return _measured(fit_view(assembly, mask, near=current.view), type(self).__name__)

    def _quick(self, current: Measured) -> bool:
        """True when ``screen`` starts ``fit_view`` from the current view (see there)."""
        builtin = type(self).similarity is Critic.similarity
        return builtin and getattr(self, "_score", None) is None and current.view is not None

    def measure(self, assembly: Assembly, mask: Any) -> Measured:
        """``similarity`` as a ``Measured`` (a number or an object with ``.iou``).

        Raises:
            ConfigurationError: the scorer returned something else, or an IoU outside 0..1.
        """
        return _measured(self.similarity(assembly, mask), type(self).__name__)

    def run_round(self, craft: CriticCraft, context: CriticContext) -> RoundOutcome:
        """One round: ``propose``'s candidates judged and the best kept (see the class).

        Raises:
            InternalError: judging a candidate failed inside prompt2craft (kernel, MuJoCo): a
                candidate that could not be judged is neither a pass nor a failure.
        """
        start = time.perf_counter()
        judge = context.judge
        cheap = dataclasses.replace(judge, function_test=None)  # format and position only
        best: tuple[Measured, Verdict, Candidate, float] | None = None
        floor = craft.iou + self.min_gain
        seen = {_key(craft.parts)}
        judged = requests = improved = 0
        costs: list[float] = []
        usage: dict[str, int] = {}
        stopped: CriticStop | None = None
        notes: list[str] = []
        proposals = iter(self.propose(craft, context))
        while True:
            if self.budget_s is not None and time.perf_counter() - start > self.budget_s:
                stopped = "budget_s"
                notes.append(
                    f"the wall-clock safety cap (budget_s = {self.budget_s:g} s) ended the round "
                    f"after {judged} candidate(s): this result depends on the machine's speed"
                )
                break
            try:
                proposal = next(proposals, None)
            except LLMError as error:  # the critic's request failed: the craft before it stands
                stopped = "llm_error"
                notes.append(f"the critic's request failed: {str(error).splitlines()[0]}")
                break
            if proposal is None:
                break
            candidate = as_candidate(proposal)
            if candidate.response is not None:
                requests += 1
                if candidate.response.cost_usd is not None:
                    costs.append(candidate.response.cost_usd)
                for key, value in candidate.response.usage.items():
                    usage[key] = usage.get(key, 0) + int(value)
            identity = _key(candidate.answer)
            if identity is not None:
                if identity in seen:
                    continue
                seen.add(identity)
            if self.max_candidates is not None and judged >= self.max_candidates:
                stopped = "max_candidates"
                break
            judged += 1
            began = time.perf_counter()
            verdict = judge.llm_failure(candidate.response) if candidate.response else None
            if verdict is None:
                verdict = cheap(candidate.answer, seed=context.seed)
            if not verdict.ok or verdict.assembly is None:
                if candidate.response is not None:
                    notes.append(f"the proposal {verdict.summary()}")
                continue
            measured = self.screen(verdict.assembly, context.mask, craft.measured)
            if measured.iou is not None and measured.iou > floor and self._quick(craft.measured):
                measured = self.measure(verdict.assembly, context.mask)  # the whole view search
            if measured.iou is None or measured.iou <= floor:
                if candidate.response is not None:
                    notes.append(_not_better(measured, craft.iou, self.min_gain))
                continue
            if best is not None and measured.iou <= best[0].iou:  # type: ignore[operator]
                continue
            improved += 1
            if judge.function_test is not None:
                verdict = judge(candidate.answer, seed=context.seed)  # every stage, again
            if not verdict.ok:
                if candidate.response is not None:
                    notes.append(f"the proposal {verdict.summary()}")
                continue
            best = (measured, verdict, candidate, time.perf_counter() - began)
        cost = sum(costs) if costs else None
        if best is None:
            asked = judged > 0 and requests >= judged
            if stopped is None:
                stopped = "rejected" if asked else "no_gain"
            if not asked and stopped != "llm_error":
                notes.append(
                    f"none of {judged} candidate(s) passed every stage with an IoU above "
                    f"{craft.iou:.3f} + {self.min_gain:g} ({improved} with a higher IoU failed "
                    f"the physics test)"
                )
            return RoundOutcome(
                None, craft.measured, None, judged, requests, cost, usage, stopped,
                "; ".join(notes),
            )  # fmt: skip
        measured, verdict, candidate, judge_s = best
        return RoundOutcome(
            verdict, measured, candidate, judged, requests, cost, usage, stopped,
            "; ".join(notes), judge_s,
        )  # fmt: skip

    def __repr__(self) -> str:
        options = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if not k.startswith("_"))
        return f"{type(self).__name__}({options})"


def as_candidate(proposal: Any) -> Candidate:
    """A ``propose`` item as a ``Candidate``: itself, ``(answer, edit)`` / ``(answer, edits)``,
    or an answer alone."""
    if isinstance(proposal, Candidate):
        return proposal
    if isinstance(proposal, tuple) and len(proposal) == 2:
        answer, edits = proposal
        return Candidate(answer, (edits,) if isinstance(edits, str) else tuple(edits))
    return Candidate(proposal, ("proposed plan",))


def _measured(value: Any, who: str) -> Measured:
    if isinstance(value, Measured):
        return value
    if isinstance(value, int | float) and not isinstance(value, bool):
        iou, view, note = float(value), None, ""
    elif hasattr(value, "iou"):
        iou = value.iou
        view, note = getattr(value, "view", None), str(getattr(value, "note", "") or "")
    else:
        raise ConfigurationError(
            f"{who}.similarity must return an ImageSimilarity (with .iou) or a number, got "
            f"{type(value).__name__}"
        )
    if iou is not None and (
        isinstance(iou, bool)
        or not isinstance(iou, int | float)
        or not math.isfinite(iou)
        or not 0 <= iou <= 1
    ):
        raise ConfigurationError(f"{who}: an IoU is a number from 0 to 1 or None, got {iou!r}")
    return Measured(None if iou is None else float(iou), view, note, value)


def _not_better(measured: Measured, current: float, gain: float) -> str:
    if measured.iou is None:
        return f"the proposal passed but its IoU could not be measured ({measured.note})"
    return (
        f"the proposal passed but its IoU {measured.iou:.3f} does not beat {current:.3f} by more "
        f"than {gain:g}"
    )


def _key(answer: Any) -> str | None:
    """A candidate's identity, for skipping duplicates (None for an answer text)."""
    if isinstance(answer, list):
        return json.dumps(answer, sort_keys=True, default=str)
    if hasattr(answer, "model_dump"):
        return _key(plan_parts(answer))
    return None


def view_words(view: Any) -> str:
    """A camera view in words: its ``describe()``, else ``str``; ``"unknown view"`` for None."""
    if view is None:
        return "unknown view"
    describe = getattr(view, "describe", None)
    if callable(describe):
        return str(describe())
    return str(view)


def _options(
    max_candidates: int | None, budget_s: float | None, min_gain: float, who: str
) -> tuple[int | None, float | None, float]:
    whole = isinstance(max_candidates, int) and not isinstance(max_candidates, bool)
    if max_candidates is not None and (not whole or max_candidates < 1):
        raise ConfigurationError(
            f"{who} max_candidates must be a whole number >= 1 (candidates judged per round) or "
            f"None (no count), got {max_candidates!r}"
        )
    number = isinstance(budget_s, int | float) and not isinstance(budget_s, bool)
    if budget_s is not None and (not number or not 0 < budget_s < float("inf")):
        raise ConfigurationError(
            f"{who} budget_s must be a number of seconds > 0 (the wall-clock safety cap of a "
            f"round) or None, got {budget_s!r}"
        )
    number = isinstance(min_gain, int | float) and not isinstance(min_gain, bool)
    if not number or not 0 <= min_gain < 1:
        raise ConfigurationError(
            f"{who} min_gain must be a number from 0 to 1 (the least IoU gain kept), got "
            f"{min_gain!r}"
        )
    return max_candidates, budget_s, float(min_gain)


def _scorer(value: Any, name: str, who: str) -> Any:
    if value is not None and not callable(value):
        raise ConfigurationError(
            f"{who} {name} must be a function (or None for the default), got {type(value).__name__}"
        )
    return value


# ----------------------------------------------------------------------------------- silhouette


class SilhouetteCritic(Critic):
    """Offline: a bounded search over valid edits of the passing plan for a higher IoU.

    Each round (a greedy hill-climb step) proposes, in this order:

    1. each group of like parts (same name stem, same object: the four legs) swapped together
       for each of the ``swaps`` nearest objects of the same shape (``dimension_distance``),
       nearest first; a cuboid keeps its axis order (the longest edge where it was);
    2. one part added to a repeated group (a copy of a member with one ``align_*`` token of
       its contact changed, named ``{stem}_{n}``); one more of a repeated part that sits in a
       hole with the parts attached to it (an axle with its wheels: the hole copied to another
       position token); or one part removed (never an ``exec_function`` part, never below the
       category's required parts, never one that disconnects the plan);
    3. a group of cuboids turned (their dimensions permuted together);
    4. one part's contact moved (another ``align_*`` token) or one hole moved (another position
       token).

    Duplicates are skipped; at most ``max_candidates`` are judged (the count that makes a round
    the same on every machine); ``budget_s`` is only a safety cap.

    Args:
        max_candidates: Candidates judged per round (default ``DEFAULT_CRITIC_CANDIDATES``).
        budget_s: Wall-clock safety cap of a round (s; None: none).
        swaps: Nearest objects tried per group.
        kinds: The kinds of change tried, in the order above: ``"swap"``, ``"add"``,
            ``"remove"``, ``"turn"``, ``"move"`` (default: all; e.g. leave ``"move"`` out to
            keep every part where the plan put it).
        min_gain: The least IoU gain kept.
        score: ``score(assembly, mask)`` instead of ``fit_view`` (tests, other measures).
        mask: ``mask(image)`` instead of ``object_mask``.
    """

    def __init__(
        self,
        *,
        max_candidates: int | None = DEFAULT_CRITIC_CANDIDATES,
        budget_s: float | None = DEFAULT_CRITIC_BUDGET_S,
        swaps: int = 6,
        kinds: Sequence[str] = EDIT_KINDS,
        min_gain: float = DEFAULT_MIN_GAIN,
        score: Callable[[Assembly, Any], Any] | None = None,
        mask: Callable[[Any], Any] | None = None,
    ) -> None:
        who = "the silhouette critic's"
        chosen = [kinds] if isinstance(kinds, str) else list(kinds)
        unknown = [kind for kind in chosen if kind not in EDIT_KINDS]
        if unknown or not chosen:
            raise ConfigurationError(
                f"{who} kinds must name some of {', '.join(EDIT_KINDS)}; got {kinds!r}"
            )
        self.kinds = [kind for kind in EDIT_KINDS if kind in chosen]
        self.max_candidates, self.budget_s, self.min_gain = _options(
            max_candidates, budget_s, min_gain, who
        )
        if isinstance(swaps, bool) or not isinstance(swaps, int) or swaps < 0:
            raise ConfigurationError(
                f"{who} swaps must be a whole number >= 0 (nearest objects tried per group), "
                f"got {swaps!r}"
            )
        self.swaps = swaps
        self._score = _scorer(score, "score", who)
        self._mask = _scorer(mask, "mask", who)

    def propose(self, craft: CriticCraft, context: CriticContext) -> Iterator[Candidate]:
        """The edits of the class docstring, in its order, as candidates."""
        parts = craft.parts
        edits = silhouette_edits(
            parts, context.scene, context.required, swaps=self.swaps, kinds=self.kinds
        )
        for item in edits:
            if isinstance(item, Candidate):
                yield item
                continue
            try:
                changed = apply_edits(parts, item)
            except EditError:  # an edit that does not fit this plan: not a candidate
                continue
            yield Candidate(changed, edit_words(item))


def edit_words(edits: Sequence[PlanEdit]) -> tuple[str, ...]:
    """The edits in words, a group's like edits in one line (``Leg_1, Leg_2: object a -> b``)."""
    lines: dict[tuple[Any, ...], tuple[list[str], str]] = {}
    for edit in edits:
        if isinstance(edit, SwapObject | SetOrientation):
            key: tuple[Any, ...] = (edit.kind, str(edit.old), str(edit.new))
            text = edit.describe().split(": ", 1)[1]
        else:
            key, text = (edit.kind, id(edit)), ""
        names, _ = lines.setdefault(key, ([], text or edit.describe()))
        if text:
            names.append(edit.part)  # type: ignore[attr-defined]
    return tuple(f"{', '.join(names)}: {text}" if names else text for names, text in lines.values())


def _extra_axles(parts: PlanParts, groups: list[list[dict[str, Any]]]) -> Iterator[Candidate]:
    """One more of a repeated part inserted into a hole (an axle) with the parts attached to it
    (its wheels): the host's hole copied to another position token, the axle and its wheels
    copied onto it (``{stem}_{n}`` names)."""
    by_name = {part["Name"]: part for part in parts}
    for group in groups:
        if len(group) < 2:
            continue
        member = group[0]
        inserted = [c for c in member.get("Connections", []) if c.get("contact_type") == "Inserted"]
        attached = [
            p
            for p in parts
            if any(c.get("to_part") == member["Name"] for c in p.get("Connections", []))
        ]
        if len(inserted) != 1 or not attached or inserted[0].get("to_part") not in by_name:
            continue
        host = by_name[inserted[0]["to_part"]]
        holes = [
            m
            for m in host.get("Modifications", [])
            if m.get("Name") == inserted[0].get("to_modification")
        ]
        if len(holes) != 1:
            continue
        hole = holes[0]
        taken = {m.get("Name") for m in host.get("Modifications", [])}
        for key, tokens in HOLE_POSITIONS.items():
            value = hole.get(key, "")
            if "_" in value:  # the hole's direction, not a position
                continue
            for token in tokens:
                if token == value:
                    continue
                changed = copy.deepcopy(parts)
                names = [p["Name"] for p in changed]
                new_hole = next_free_name(_stem(str(hole.get("Name", "Hole"))), taken)
                new_host = next(p for p in changed if p["Name"] == host["Name"])
                new_host.setdefault("Modifications", []).append(
                    {**copy.deepcopy(hole), "Name": new_hole, key: token}
                )
                axle = copy.deepcopy(member)
                axle["Name"] = next_free_name(_stem(member["Name"]), names)
                names.append(axle["Name"])
                for connection in axle.get("Connections", []):
                    if connection.get("contact_type") == "Inserted":
                        connection["to_modification"] = new_hole
                copies = [axle]
                for part in attached:
                    twin = copy.deepcopy(part)
                    twin["Name"] = next_free_name(_stem(part["Name"]), names)
                    names.append(twin["Name"])
                    for connection in twin.get("Connections", []):
                        if connection.get("to_part") == member["Name"]:
                            connection["to_part"] = axle["Name"]
                    copies.append(twin)
                changed += copies
                wheels = ", ".join(p["Name"] for p in copies[1:])
                words = (
                    f"{axle['Name']} with {wheels} added (copies of {member['Name']} and its "
                    f"parts) in {new_hole} of {host['Name']} ({key} {token})"
                )
                yield Candidate(changed, (words,))


def _stem(name: str) -> str:
    head, _, tail = name.rpartition("_")
    return head if head and tail.isdigit() else name


def _groups(parts: PlanParts) -> list[list[dict[str, Any]]]:
    """Like parts (same stem and object), each sorted by name; groups in the plan's order."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for part in parts:
        groups.setdefault((_stem(part["Name"]), str(part.get("Available_obj"))), []).append(part)
    return [sorted(group, key=lambda p: p["Name"]) for group in groups.values()]


def silhouette_edits(
    parts: PlanParts,
    scene: Scene,
    required: Mapping[str, int],
    *,
    swaps: int = 6,
    kinds: Sequence[str] = EDIT_KINDS,
) -> Iterator[tuple[PlanEdit, ...] | Candidate]:
    """The ``silhouette`` critic's edit sets of a plan, in its order (see ``SilhouetteCritic``);
    an extra axle with its wheels is a ``Candidate`` of its own (it adds a hole, which no
    ``PlanEdit`` does)."""
    from prompt2craft.model.category import dimension_distance

    groups = _groups(parts)
    for group in groups if "swap" in kinds else ():  # 1. swaps, group by group, nearest first
        current = scene.get(group[0].get("Available_obj", ""))
        if current is None:
            continue
        others = [o for o in scene.objects if o.shape == current.shape and o.name != current.name]
        nearest = sorted(others, key=lambda o: (dimension_distance(current, o), o.name))[:swaps]
        for obj in nearest:
            dims = tuple(obj.dimensions) if obj.shape == "cuboid" else None
            yield tuple(SwapObject(p["Name"], current.name, obj.name, dims) for p in group)
    names = [p["Name"] for p in parts]
    for group in groups if "add" in kinds else ():  # 2. one more of a repeated part
        if len(group) < 2:
            continue
        name = next_free_name(_stem(group[0]["Name"]), names)
        for member in group:
            for index, connection in enumerate(member.get("Connections", [])):
                if connection.get("contact_type") != "Surface":
                    continue
                for key, tokens in ALIGN_TOKENS.items():
                    if key not in connection:
                        continue
                    for token in tokens:
                        if token != connection[key]:
                            target, old = connection.get("to_part"), connection[key]
                            yield (
                                RepeatPart(member["Name"], name=name),
                                SetAlign(name, index, target, key, old, token),
                            )
    if "add" in kinds:  # ... or one more axle with its wheels
        yield from _extra_axles(parts, groups)
    from prompt2craft.pipeline.repair import _drop

    for group in groups if "remove" in kinds else ():  # ... or one fewer
        if len(group) < 2:
            continue
        for member in group:
            if not member.get("exec_function"):
                for edit in _drop(member["Name"], parts, required):
                    yield (edit,)
    for group in groups if "turn" in kinds else ():  # 3. a group of cuboids turned
        orientation = group[0].get("Orientation")
        if not isinstance(orientation, list) or len(orientation) != 3:
            continue
        if any(p.get("Orientation") != orientation for p in group):
            continue
        a, b, c = orientation
        for turned in ([a, c, b], [b, a, c], [c, b, a]):
            if turned != orientation:
                yield tuple(SetOrientation(p["Name"], orientation, turned) for p in group)
    from prompt2craft.pipeline.repair import _move_holes

    for part in parts if "move" in kinds else ():  # 4. one contact or one hole moved
        for index, connection in enumerate(part.get("Connections", [])):
            if connection.get("contact_type") != "Surface":
                continue
            for key, tokens in ALIGN_TOKENS.items():
                if key in connection:
                    for token in tokens:
                        if token != connection[key]:
                            target, old = connection.get("to_part"), connection[key]
                            yield (SetAlign(part["Name"], index, target, key, old, token),)
        for edit in _move_holes(part):
            yield (edit,)


# ----------------------------------------------------------------------------------- llm


class LLMCritic(Critic):
    """One request per round to the pipeline's backend for a plan that looks more like the photo.

    The request is the run's initial prompt (with the photo), the passing plan as the
    assistant's answer, and a user message (``template``, ``CRITIC_TEMPLATE`` by default) with
    the IoU and the fitted view in words and the craft rendered from that view
    (``render_view_png``; left out, with a sentence, where no OpenGL is available). The answer is
    judged like any attempt (a malformed one is a rejected round, never an error) and kept only
    when it passes every stage and raises the IoU. Each request is counted in its round
    (``requests``, ``cost_usd``, ``usage``).

    Args:
        min_gain: The least IoU gain kept.
        budget_s: Wall-clock safety cap of a round (s; None: none).
        template: The user message (``$function``, ``$view``, ``$iou``, ``$render``).
        render_px: Width and height of the render sent (pixels).
        score: ``score(assembly, mask)`` instead of ``fit_view``.
        mask: ``mask(image)`` instead of ``object_mask``.
        render: ``render(assembly, view, width=, height=) -> PNG bytes`` instead of
            ``render_view_png``.
    """

    max_candidates = 1

    asks_llm = True

    def __init__(
        self,
        *,
        min_gain: float = DEFAULT_MIN_GAIN,
        budget_s: float | None = DEFAULT_CRITIC_BUDGET_S,
        template: str | None = None,
        render_px: Sequence[int] = (320, 240),
        score: Callable[[Assembly, Any], Any] | None = None,
        mask: Callable[[Any], Any] | None = None,
        render: Callable[..., bytes] | None = None,
    ) -> None:
        who = "the llm critic's"
        _, self.budget_s, self.min_gain = _options(1, budget_s, min_gain, who)
        self.template = CRITIC_TEMPLATE if template is None else template
        _check_template(self.template)
        size = list(render_px) if isinstance(render_px, list | tuple) else []
        if len(size) != 2 or not all(
            isinstance(n, int) and not isinstance(n, bool) and 16 <= n <= 2048 for n in size
        ):
            raise ConfigurationError(
                f"{who} render_px must be [width, height], each 16 to 2048 pixels, got "
                f"{render_px!r}"
            )
        self.render_px = size
        self._score = _scorer(score, "score", who)
        self._mask = _scorer(mask, "mask", who)
        self._render = _scorer(render, "render", who)

    def propose(self, craft: CriticCraft, context: CriticContext) -> Iterator[Candidate]:
        """One candidate: the backend's answer to the critic's request.

        Raises:
            ConfigurationError: the context has no LLM (``complete``) or no prompt.
            LLMError: the request failed (the loop records it as an ``llm_error`` round).
        """
        if context.complete is None or context.prompt is None:
            raise ConfigurationError(
                "the llm critic needs the pipeline's backend and prompt: run it through "
                "Pipeline(critic='llm'), or give CriticContext a complete and a prompt"
            )
        messages = self.messages(craft, context)
        request = context.prompt.to_request(seed=context.seed).model_copy(
            update={
                "messages": messages,
                "sample": context.sample,
                "attempt": craft.attempt.index + craft.round,
            }
        )
        response = context.complete(request)
        edits = (f"revised plan from the llm critic (round {craft.round})",)
        yield Candidate(response.text, edits, response, redact_tuple(messages))

    def messages(self, craft: CriticCraft, context: CriticContext) -> tuple[dict[str, Any], ...]:
        """The critic's request: the initial prompt, the plan as the answer, the critique."""
        assert context.prompt is not None
        width, height = self.render_px
        picture: bytes | None = None
        render_note = ""
        try:
            picture = self._render_png(craft, width, height)
        except Exception as error:  # no OpenGL, or no view: the text still says the IoU
            render_note = f" (No render of the craft could be made: {str(error).splitlines()[0]})"
        if picture is not None:
            render_note = " The second image is the craft rendered from that view."
        text = string.Template(self.template).substitute(
            function=context.prompt.function,
            view=craft.measured.view_words,
            iou=f"{craft.iou:.2f}",
            render=render_note,
        )
        content: list[dict[str, Any]] = [{"type": "text", "text": text}]
        if picture is not None:
            import base64

            data = base64.b64encode(picture).decode("ascii")
            url = f"data:image/png;base64,{data}"
            content.append({"type": "image_url", "image_url": {"url": url}})
        answer = {"role": "assistant", "content": f"```json\n{craft.plan.to_json(indent=2)}\n```"}
        return (*context.prompt.messages, answer, {"role": "user", "content": content})

    def _render_png(self, craft: CriticCraft, width: int, height: int) -> bytes:
        view = craft.measured.view
        if self._render is not None:
            return bytes(self._render(craft.assembly, view, width=width, height=height))
        if view is None:
            raise ConfigurationError("the IoU was measured without a camera view")
        from prompt2craft.pipeline.image_similarity import render_view_png

        return render_view_png(craft.assembly, view, width=width, height=height)


def redact_tuple(messages: Sequence[dict[str, Any]]) -> tuple[dict[str, Any], ...]:
    """``redact_messages`` as a tuple (images as digests, secrets redacted)."""
    return tuple(redact_messages(messages))


def _check_template(text: Any) -> None:
    if not isinstance(text, str) or not text.strip():
        raise ConfigurationError("the llm critic's template must be a non-empty text")
    for match in string.Template.pattern.finditer(text):
        name = match.group("named") or match.group("braced")
        if match.group("invalid") is not None or (
            name is not None and name not in CRITIC_PLACEHOLDERS
        ):
            shown = ", ".join(f"${p}" for p in sorted(CRITIC_PLACEHOLDERS))
            raise ConfigurationError(
                f"the llm critic's template uses {match.group(0)!r}, which is not one of its "
                f"placeholders ({shown}; write $$ for a literal '$')"
            )


critics.register("silhouette.v1", SilhouetteCritic)
critics.register("llm.v1", LLMCritic)


# ----------------------------------------------------------------------------------- the loop


def build_critic(value: Any) -> Critic:
    """A critic from a name (``"silhouette"``), a spec ``{"type": name, **options}`` or a
    ``Critic`` object, checked now rather than mid-run.

    Raises:
        UnknownComponentError: no critic of that name (the message lists the names).
        ConfigurationError: bad options, or an object that is not a ``Critic``.
    """
    critic = critics.build(value)
    if not isinstance(critic, Critic):
        raise ConfigurationError(
            f"a critic must be a Critic (subclass prompt2craft.pipeline.critics.Critic and "
            f"implement propose), got {type(critic).__name__}; registered critics: "
            f"{', '.join(critics.names())}"
        )
    return critic


def critic_name(critic: Any) -> str:
    """The critic's registered name (``silhouette.v1``), else its class name."""
    try:
        return str(to_config(critic)["type"])
    except (ConfigurationError, KeyError, TypeError):
        return type(critic).__name__


def critique(
    critic: Critic,
    rounds: int,
    attempt: Attempt,
    *,
    judge: Judge,
    seed: int,
    image: Any,
    category: Category,
    prompt: Prompt | None = None,
    complete: Callable[[LLMRequest], LLMResponse] | None = None,
    on_round: Callable[[CriticRound], None] | None = None,
) -> tuple[list[Attempt], list[CriticRound]]:
    """Run ``critic`` for up to ``rounds`` rounds on the passing ``attempt``.

    Without an image, or when the photo's mask has ``source == "none"``, or when the passing
    craft's IoU cannot be measured: one round that says why, nothing changed. Otherwise each
    round starts from the latest kept craft; a round that keeps nothing ends the loop.

    Returns:
        The attempts of the kept changes (``source == "critic"``, each with the edits so far
        and its verdict; the last is the improved craft) and every round's record.

    Raises:
        ConfigurationError: ``attempt`` did not pass, or the scorer is broken.
        InternalError: judging a candidate failed inside prompt2craft.
    """
    if not attempt.ok or attempt.verdict.assembly is None:
        raise ConfigurationError("a critic improves a passing craft; this attempt did not pass")
    name = critic_name(critic)
    records: list[CriticRound] = []

    def record(entry: CriticRound) -> None:
        records.append(entry)
        if on_round is not None:
            on_round(entry)

    start = time.perf_counter()

    def unjudged(stopped: CriticStop, note: str, source: str | None = None) -> None:
        """The one round of a run that cannot judge the likeness: why, nothing changed."""
        record(
            CriticRound(
                round=1,
                critic=name,
                stopped=stopped,
                mask_source=source,
                note=note,
                wall_s=time.perf_counter() - start,
            )
        )

    if image is None:
        unjudged(
            "no_image", "the run has no photo to compare the craft with: give run(..., image=...)"
        )
        return [], records
    mask = critic.object_mask(image)
    source = str(getattr(mask, "source", "") or "") or None
    if source == "none" or getattr(mask, "mask", True) is None:
        reason = str(getattr(mask, "reason", "") or "no object outline found in the photo")
        unjudged("no_mask", f"cannot judge the likeness: {reason}", source)
        return [], records
    current = attempt
    measured = critic.measure(attempt.verdict.assembly, mask)
    if measured.iou is None:
        why = measured.note or "no view fits"
        unjudged("no_score", f"the craft's IoU could not be measured: {why}", source)
        return [], records
    context = CriticContext(
        judge=judge, seed=seed, image=image, mask=mask, category=category, prompt=prompt,
        complete=complete, sample=attempt.sample,
    )  # fmt: skip
    kept: list[Attempt] = []
    edits: tuple[str, ...] = attempt.edits
    for number in range(1, rounds + 1):
        began = time.perf_counter()
        craft = CriticCraft(current.verdict, measured, number, current)
        outcome = critic.run_round(craft, context)
        accepted = outcome.verdict is not None and outcome.candidate is not None
        after = outcome.measured if accepted else measured
        record(
            CriticRound(
                round=number,
                critic=name,
                iou_before=measured.iou,
                iou_after=after.iou,
                accepted=accepted,
                edits=outcome.candidate.edits if outcome.candidate is not None else (),
                candidates=outcome.candidates,
                requests=outcome.requests,
                cost_usd=outcome.cost_usd,
                usage=outcome.usage,
                wall_s=time.perf_counter() - began,
                stopped=outcome.stopped,
                note=outcome.note,
                view=after.view_words if after.view is not None else None,
                mask_source=source,
            )
        )
        if not accepted:
            break
        assert outcome.verdict is not None and outcome.candidate is not None
        edits = (*edits, *outcome.candidate.edits)
        update: dict[str, Any] = {
            "source": "critic",
            "edits": edits,
            "verdict": outcome.verdict,
            "judge_s": outcome.judge_s,
        }
        if outcome.candidate.response is not None:
            update["response"] = outcome.candidate.response
        if outcome.candidate.messages is not None:
            update["messages"] = list(outcome.candidate.messages)
            update["feedback_given"] = True
        current = attempt.model_copy(update=update)
        kept.append(current)
        measured = outcome.measured
    return kept, records
