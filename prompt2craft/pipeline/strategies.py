"""Re-prompt strategies: after a failed attempt, the next prompt (or None to stop).

The paper's four variants (Section III-E, Table I), each registered:

========================  ====================  ===============================================
registered name           paper (Table I)       after a failed attempt
========================  ====================  ===============================================
``none.v1``               w/o Re-prompt         stop: one attempt
``resample.v1``           Re-prompt             the initial input again, no feedback; at most
                                                ``max_reprompts`` (2) re-prompts
``feedback_presim.v1``    + Collision           history + the failing stage's report, once, for
                                                a failure before physics (llm, format, position)
``feedback.v1``           + Collision           as ``feedback_presim``, plus once more for a
                          + Simulation          failure in physics; never more than 2 re-prompts
``repair.v1``             (beyond the paper)    repair the failed plan locally first; else as
                                                its ``then`` strategy (default ``resample``)
========================  ====================  ===============================================

A strategy sees the chain's history (every prompt sent, the answer and its verdict) and returns
the next ``Prompt``; write your own by subclassing ``Strategy`` and registering the class. A
strategy that repairs first says so with ``Strategy.repair()`` (``RepairOptions``, checked when
the strategy is built); the attempt loop (``prompt2craft.pipeline.chain``) runs the search.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from prompt2craft.errors import ConfigurationError, RegistryError
from prompt2craft.pipeline.repair_defaults import DEFAULT_BUDGET_S, DEFAULT_MAX_CANDIDATES
from prompt2craft.registry import Component, Registry

if TYPE_CHECKING:
    from prompt2craft.model.verdict import Verdict
    from prompt2craft.pipeline.repair import RepairResult
    from prompt2craft.prompt.build import Prompt


def _check_strategy(name: str, obj: Any) -> None:
    if not callable(obj):
        raise RegistryError(
            f"a strategy is a class or factory returning an object with next_prompt(history) -> "
            f"Prompt | None; {name!r} is {type(obj).__name__}"
        )


strategies: Registry[Any] = Registry(
    "strategies", builtin_modules=("prompt2craft.pipeline.strategies",), check=_check_strategy
)
"""Re-prompt strategies (the paper's ``none``, ``resample``, ``feedback_presim``, ``feedback``)."""


@dataclass(frozen=True)
class Turn:
    """One attempt of a chain, as a strategy sees it.

    Attributes:
        prompt: The prompt that was sent.
        answer: The raw answer text.
        verdict: What the stages decided about it.
        repair: The repair search tried on it (strategies that repair first), else None.
    """

    prompt: Prompt
    answer: str
    verdict: Verdict
    repair: RepairResult | None = None


@dataclass(frozen=True)
class RepairOptions:
    """The options of the repair search a strategy runs on each failed attempt (``repair``).

    The bounds are those of ``prompt2craft.pipeline.repair.repair``, checked when the options
    (so the strategy) are made, never mid-run. A search is bounded by ``max_candidates`` (the
    same result on any machine); ``budget_s`` is only its wall-clock safety cap, reported when
    it fires (``RepairResult.stopped``, in a sweep's ``repair`` records too).

    Attributes:
        budget_s: Wall-clock safety cap of each search (s): a number > 0, finite (default
            ``DEFAULT_BUDGET_S``, 120).
        max_edits: The most edits combined in one candidate: a whole number >= 1.
        max_candidates: The most candidates one search judges: a whole number >= 1 (default
            ``DEFAULT_MAX_CANDIDATES``, 300), or None (no count: only ``max_edits`` and the
            cap bound a search).

    Raises:
        ConfigurationError: a value out of these bounds (the message says what is allowed).
    """

    budget_s: float = DEFAULT_BUDGET_S
    max_edits: int = 2
    max_candidates: int | None = DEFAULT_MAX_CANDIDATES

    def __post_init__(self) -> None:
        budget = self.budget_s
        number = isinstance(budget, int | float) and not isinstance(budget, bool)
        if not number or not 0 < budget < float("inf"):
            raise ConfigurationError(
                f"repair budget_s must be a number of seconds > 0 (finite; the wall-clock "
                f"safety cap), got {budget!r}"
            )
        if _whole(self.max_edits) is None or self.max_edits < 1:
            raise ConfigurationError(
                f"repair max_edits must be a whole number >= 1 (the most edits combined in one "
                f"candidate), got {self.max_edits!r}"
            )
        limit = self.max_candidates
        if limit is not None and (_whole(limit) is None or limit < 1):
            raise ConfigurationError(
                f"repair max_candidates must be a whole number >= 1 or None (no limit), got "
                f"{limit!r}"
            )

    def as_dict(self) -> dict[str, Any]:
        """The keyword arguments of ``repair(...)`` (also what a sweep logs as ``options``)."""
        return {
            "budget_s": self.budget_s,
            "max_edits": self.max_edits,
            "max_candidates": self.max_candidates,
        }


def _whole(value: object) -> int | None:
    return value if isinstance(value, int) and not isinstance(value, bool) else None


class Strategy(Component):
    """Base class of re-prompt strategies.

    Subclasses implement ``next_prompt``; their keyword ``__init__`` parameters are their
    options (``{"type": "resample", "max_reprompts": 3}``). A strategy that repairs each failed
    attempt before re-prompting overrides ``repair`` too (``RepairFirst`` does).

    The attempt loop (``prompt2craft.pipeline.chain``, shared by ``Pipeline`` and sweeps) asks a
    strategy two things after a failed attempt, in this order:

    1. ``repair()``: the options of a local repair search, or None (the default) for none; a
       repaired craft ends the chain;
    2. ``next_prompt(history)``: the next prompt, or None to stop.

    A registered factory may return any object with ``next_prompt(history)``; only a
    ``Strategy`` can repair first.
    """

    max_reprompts: int = 0

    def next_prompt(self, history: Sequence[Turn]) -> Prompt | None:
        """The prompt of the next attempt after ``history[-1]`` failed, or None to stop."""
        raise NotImplementedError

    def repair(self) -> RepairOptions | None:
        """The repair search to run on each failed attempt (with a plan) before
        ``next_prompt``, or None (the default): this strategy does not repair first."""
        return None

    def max_attempts(self) -> int:
        """The most attempts one chain can make (1 + re-prompts)."""
        return 1 + self.max_reprompts

    def __repr__(self) -> str:
        options = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if not k.startswith("_"))
        return f"{type(self).__name__}({options})"


def _count(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ConfigurationError(f"{name} must be a whole number >= 0, got {value!r}")
    return value


class NoReprompt(Strategy):
    """One attempt, no re-prompt (the paper's "w/o Re-prompt")."""

    def next_prompt(self, history: Sequence[Turn]) -> Prompt | None:
        """Always stop."""
        return None


class Resample(Strategy):
    """Re-invoke with the same initial input and no feedback (the paper's "Re-prompt").

    Args:
        max_reprompts: Re-prompts after the first attempt (paper: 2).
    """

    def __init__(self, *, max_reprompts: int = 2) -> None:
        self.max_reprompts = _count(max_reprompts, "max_reprompts")

    def next_prompt(self, history: Sequence[Turn]) -> Prompt | None:
        """The initial messages again (attempt + 1), while re-prompts remain."""
        if len(history) > self.max_reprompts:
            return None
        return history[-1].prompt.again()


class Feedback(Strategy):
    """Keep the history and send the failing stage's report (the paper's "w/ feedback").

    The budget is counted per kind of failure, as in the paper: ``presim_reprompts`` for a
    failure before physics (``llm``, ``format``, ``position``: "+Collision") and
    ``physics_reprompts`` for a failure in physics ("+Simulation"), never more than
    ``max_reprompts`` in all. A failure whose kind has used its budget ends the chain, even if
    the other kind has some left: "if it failed to generate a collision-free proposal after the
    first re-prompt, it would not be re-prompted in the second one".

    Args:
        presim_reprompts: Re-prompts for failures before physics (paper: 1).
        physics_reprompts: Re-prompts for failures in physics (paper: 1 for ``feedback``, 0 for
            ``feedback_presim``).
        max_reprompts: Re-prompts in all (paper: 2).
    """

    def __init__(
        self, *, presim_reprompts: int = 1, physics_reprompts: int = 1, max_reprompts: int = 2
    ) -> None:
        self.presim_reprompts = _count(presim_reprompts, "presim_reprompts")
        self.physics_reprompts = _count(physics_reprompts, "physics_reprompts")
        self.max_reprompts = min(
            _count(max_reprompts, "max_reprompts"), self.presim_reprompts + self.physics_reprompts
        )

    def next_prompt(self, history: Sequence[Turn]) -> Prompt | None:
        """The history, the failed answer and its report, while the budget allows."""
        if len(history) > self.max_reprompts:
            return None
        kinds = [_kind(turn.verdict) for turn in history]
        budget = {"presim": self.presim_reprompts, "physics": self.physics_reprompts}
        if kinds[:-1].count(kinds[-1]) >= budget[kinds[-1]]:
            return None
        last = history[-1]
        report = last.verdict.failed_report
        if report is None:  # a passing attempt is never re-prompted
            return None
        return last.prompt.with_feedback(last.answer, report)


def _kind(verdict: Verdict) -> str:
    return "physics" if verdict.failed_stage == "physics" else "presim"


class RepairFirst(Strategy):
    """Repair a failed answer locally before re-prompting (beyond the paper).

    After each failed attempt the pipeline runs ``repair`` on it (a search over small edits
    guided by the failures, with the stages as the judge); a repaired craft is recorded as an
    attempt of its own (``source == "repair"``, with its ``edits``) and ends the chain. When no
    repair is found (within ``max_candidates``), the ``then`` strategy decides the next prompt, so
    ``repair`` composes with every other strategy (``then="resample"``, ``"feedback"``, …;
    the string ``"repair+feedback"`` names the same). When that prompt carries feedback and
    the search came closer (edits that got the plan past its failed stage), the edits are
    added to the feedback as a hint (``hints``).

    Args:
        then: The strategy used when repair finds nothing (name, spec or object).
        budget_s: Wall-clock safety cap of each repair search (s); when it fires the search's
            result says so (``RepairResult.stopped``) and the run log keeps it.
        max_edits: The most edits combined in one repair.
        max_candidates: The most candidates one search judges (the bound that makes a search
            independent of the machine's speed; None: no count).
        hints: Add the closest repair's edits to a feedback re-prompt.
    """

    def __init__(
        self,
        *,
        then: Any = "resample",
        budget_s: float = DEFAULT_BUDGET_S,
        max_edits: int = 2,
        max_candidates: int | None = DEFAULT_MAX_CANDIDATES,
        hints: bool = True,
    ) -> None:
        self.then = build_strategy(then)
        if repair_step(self.then) is not None:
            raise ConfigurationError(
                "repair's then is the strategy that re-prompts when no repair is found (resample, "
                "feedback, feedback_presim, none, ...); it cannot repair first itself"
            )
        self._options = RepairOptions(
            budget_s=budget_s, max_edits=max_edits, max_candidates=max_candidates
        )
        self.budget_s = budget_s
        self.max_edits = max_edits
        self.max_candidates = max_candidates
        if not isinstance(hints, bool):
            raise ConfigurationError(f"hints must be true or false, got {hints!r}")
        self.hints = hints
        self.max_reprompts = getattr(self.then, "max_reprompts", 0)

    def to_config(self) -> dict[str, Any]:
        """The full spec, with ``then`` as its own (versioned) spec."""
        from prompt2craft.registry import to_config

        spec: dict[str, Any] = {"type": "repair.v1", "then": to_config(self.then)}
        spec.update(budget_s=self.budget_s, max_edits=self.max_edits, hints=self.hints)
        spec["max_candidates"] = self.max_candidates  # None (no count) is left out of TOML
        return spec

    def repair(self) -> RepairOptions:
        """The options of each repair search (validated when the strategy was built)."""
        return self._options

    def next_prompt(self, history: Sequence[Turn]) -> Prompt | None:
        """As ``then`` says (repair has been tried on ``history[-1]`` already), with the
        closest repair's edits added to a feedback re-prompt."""
        following = self.then.next_prompt(history)
        searched = history[-1].repair if history else None
        if (
            following is None
            or not following.feedback_given
            or not self.hints
            or searched is None
            or not searched.partial
        ):
            return following
        return following.with_note(repair_hint(searched))

    def max_attempts(self) -> int:
        """The most attempts of one chain: the ``then`` strategy's, each possibly repaired."""
        if isinstance(self.then, Strategy):
            return 2 * int(self.then.max_attempts())
        return 2 * (1 + self.max_reprompts)


def repair_hint(searched: RepairResult) -> str:
    """The feedback hint from a repair search that came closer: its edits, in words."""
    from prompt2craft.prompt.build import STAGE_WORDS

    failed = searched.verdict.failed_stage or "format"
    then = searched.partial_failed_stage
    after = f" (it then failed in the {STAGE_WORDS.get(then, then)} step)" if then else ""
    edits = "\n".join(f"- {edit}" for edit in searched.partial)
    return (
        f"Hint: a search of small edits to your plan found that these changes get it past the "
        f"{STAGE_WORDS.get(failed, failed)} step{after}:\n{edits}"
    )


def parse_strategy(value: Any) -> Any:
    """A strategy's name, spec or object; ``"A+B"`` is ``{"type": "A", "then": "B"}`` (a
    strategy that composes with another, like ``repair+feedback``)."""
    if isinstance(value, str) and "+" in value:
        first, _, rest = value.partition("+")
        if not first or not rest:
            raise ConfigurationError(
                f"bad strategy {value!r}: write FIRST+THEN, e.g. repair+feedback"
            )
        return {"type": first, "then": rest}
    return value


def build_strategy(value: Any) -> Any:
    """A strategy from a name, ``"A+B"``, a spec or an object, checked now rather than mid-run:
    it has ``next_prompt(history)``, and a ``Strategy``'s ``repair()`` gives valid options.

    Raises:
        ConfigurationError: an unknown name, bad options (e.g. ``{"type": "repair",
            "max_edits": 0}``), an object without ``next_prompt``, or a ``repair()`` that
            returns something other than ``RepairOptions`` or None.
    """
    strategy = strategies.build(parse_strategy(value))
    if not callable(getattr(strategy, "next_prompt", None)):
        raise ConfigurationError(
            f"strategy {strategy!r} has no next_prompt(history) method; subclass "
            f"prompt2craft.pipeline.strategies.Strategy"
        )
    repair_step(strategy)
    return strategy


def repair_step(strategy: Any) -> RepairOptions | None:
    """The repair search a built strategy asks for before each re-prompt: ``repair()`` of a
    ``Strategy``; None for any other object (one with only ``next_prompt`` never repairs).

    Raises:
        ConfigurationError: ``repair()`` returned something other than ``RepairOptions`` or None.
    """
    if not isinstance(strategy, Strategy):
        return None
    options = strategy.repair()
    if options is not None and not isinstance(options, RepairOptions):
        raise ConfigurationError(
            f"{type(strategy).__name__}.repair() must return RepairOptions or None, got "
            f"{type(options).__name__}"
        )
    return options


def feedback_presim(*, presim_reprompts: int = 1, max_reprompts: int = 1) -> Feedback:
    """Feedback once for a failure before physics, none for physics (the paper's "+Collision")."""
    return Feedback(
        presim_reprompts=presim_reprompts, physics_reprompts=0, max_reprompts=max_reprompts
    )


strategies.register("none.v1", NoReprompt)
strategies.register("resample.v1", Resample)
strategies.register("feedback_presim.v1", feedback_presim)
strategies.register("feedback.v1", Feedback)
strategies.register("repair.v1", RepairFirst)
