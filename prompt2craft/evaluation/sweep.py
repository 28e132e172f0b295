"""Sweeps: every pipeline (strategy) over every image of a dataset, logged and resumable.

``sweep(pipelines, dataset, out=RUN_DIR, draws=N)`` runs one *trial* per (pipeline, image,
draw). A trial is what ``Pipeline.run`` does for that image, through the same attempt loop
(``prompt2craft.pipeline.chain``): the pipeline's ``samples`` chains (best of N), its
``select``, its strategy's repair step and re-prompts, its backend (and answer ``cache``), its
stages and function versions. The driver (``driver.py``) gives that loop its hooks:

- LLM calls of all trials run concurrently in one asyncio loop (``concurrency`` in flight,
  optional ``rate_limit`` per second);
- the stages run on an executor (``executors.py``): local processes by default, threads, any
  ``concurrent.futures.Executor`` or Dask's distributed client (``executor="dask[:ADDRESS]"``);
- an attempt is keyed by what was sent (pipeline settings other than the strategy, image,
  the request's sample index, attempt index and a digest of the messages), so a request that
  several pipelines make is requested and judged once: the first attempt of every strategy,
  the re-prompts that ``resample`` and ``repair+resample`` send after a failed repair, the
  feedback that ``feedback_presim`` and ``feedback`` send after a failure before physics;
- strategies that repair first (``repair+resample``, …) run the repair search on the executor
  too, once per failed attempt and set of repair options, logged like the attempts;
- every attempt and every finished trial is appended to the run log (``runlog.py``), and a
  sweep started again with the same arguments reuses them: no completed attempt is requested
  again;
- an ``InternalError`` while judging (prompt2craft's failure: kernel, coal, decomposition,
  MuJoCo) is never a verdict: the attempt is logged with its answer and ``internal_error``
  instead of a verdict, its trial ends with status ``error`` (not ``llm_error``, never a
  failure of the LLM or the strategy), and the sweep goes on with the other trials; a resumed
  sweep judges that answer again without requesting it again. When more than
  ``max_error_rate`` of the first ``error_window`` trials end so, the sweep stops by raising
  the ``InternalError`` (every record is kept);
- a row whose input cannot be used (an image that cannot be read or decoded) ends its trials
  with status ``input_error`` (no request made), and the sweep goes on; a resumed sweep tries
  the row again; ``report`` lists those rows and counts them in no table;
- the run folder is locked for the whole sweep (``runlog.lock_run``: ``RUN_DIR/.lock``): a
  second sweep on the same folder is refused at once with the holder's pid;
- the trials of at most ``max(2 * concurrency, concurrency + 4)`` rows run at once (manifest
  order; the pipelines of a row share its prompt and first requests), and a
  prompt (the decoded and encoded image) is built when its first trial starts and dropped when
  its last one ends, so memory does not grow with the manifest;
- every LLM answer is logged (an ``answer`` record) the moment it arrives, before judging, so
  a sweep killed while judging never pays for an answer twice: the resume judges it again;
- ``limit=N`` runs the trials of the first N images only (manifest order; a later call with
  a larger N continues the same run log); ``max_cost=USD`` stops making new requests when the
  spend of the run log (every session's) plus the mean cost of a request for the next one
  and each in flight would exceed it (``SweepResult.stopped == "budget"``).
"""

from __future__ import annotations

import concurrent.futures
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from prompt2craft.errors import ConfigurationError
from prompt2craft.evaluation.dataset import Dataset, load_dataset
from prompt2craft.evaluation.driver import Driver, Tally, trial_seed

if TYPE_CHECKING:
    from prompt2craft.pipeline.pipeline import Pipeline

__all__ = [
    "PAPER_STRATEGIES",
    "SweepResult",
    "evaluate",
    "evaluation_pipelines",
    "pipeline_name",
    "strategy_name",
    "sweep",
    "trial_seed",
]

PAPER_STRATEGIES = ("none", "resample", "feedback_presim", "feedback")
"""The paper's four strategies, in the order of Table I's columns."""


@dataclass
class SweepResult(Tally):
    """What one call of ``sweep`` did.

    Attributes:
        out: The run folder.
        trials: Trials of the sweep (pipelines x images x draws).
        ok: Trials that ended with a craft passing every stage.
        errors: Trials that ended with an ``LLMError``.
        internal_errors: Trials that ended with an ``InternalError`` (status ``error``): not
            judged, so neither a success nor a failure; a resumed sweep judges them again.
        input_errors: Trials whose row could not be used (status ``input_error``: an image
            that cannot be read); no request made; a resumed sweep tries them again.
        requested: LLM requests made by this call.
        reused: Attempts and repair searches taken from the run log (an earlier call).
        shared: Attempts and repair searches shared between pipelines (the same request).
        repaired: Trials that ended with a craft from a repair search.
        wall_s: Wall time of this call (s).
        unfinished: Trials not run because the budget stopped their requests (a later call
            with a larger ``max_cost`` runs them).
        stopped: ``"budget"`` when ``max_cost`` stopped new requests, else None.
        stop_reason: Why, in words (spend, budget, mean cost; or answers of unknown cost).
        spent_usd: Known cost of every answer of the run log, all sessions (what the budget
            counts); answers of unknown cost are not in it (``unknown_cost``).
        session_usd: Known cost of this call's answers.
        answers: Answers paid for in the run log (all sessions; not answers from a cache).
        unknown_cost: Answers among them whose cost is unknown (``cost_usd`` None).
        prompt_tokens: Prompt tokens of those answers (``completion_tokens``,
            ``total_tokens`` likewise); ``unknown_tokens``: answers that reported no token
            counts.
        max_cost: The budget of this call (None: none).
        limit: The image limit of this call (None: every image).
        names: The pipelines' short names (``pipeline_name``), in order.
    """

    out: Path = field(kw_only=True)
    names: list[str] = field(default_factory=list)

    def __str__(self) -> str:
        repaired = f", {self.repaired} by repair" if self.repaired else ""
        internal = (
            f", {self.internal_errors} internal errors (prompt2craft's, not judged)"
            if self.internal_errors
            else ""
        )
        unfinished = f", {self.unfinished} not run (budget)" if self.unfinished else ""
        if self.input_errors:
            unfinished += f", {self.input_errors} bad input rows"
        return (
            f"{self.ok}/{self.trials} trials ok{repaired} ({self.errors} LLM errors{internal}"
            f"{unfinished}) over {', '.join(self.names)}; {self.requested} requests, "
            f"{self.reused} reused from the log, {self.shared} shared; {self.cost_line()}; "
            f"{self.wall_s:.1f} s -> {self.out}"
        )

    def cost_line(self) -> str:
        """``spent $0.0123 (this call $0.0040), 1234 tokens`` (all sessions), with the answers
        of unknown cost when there are some."""
        unknown = (
            f", cost unknown for {self.unknown_cost} of {self.answers} answers"
            if self.unknown_cost
            else ""
        )
        budget = f" of ${self.max_cost:g}" if self.max_cost is not None else ""
        tokens = f"{self.total_tokens} tokens"
        if self.unknown_tokens:
            tokens += f" (unknown for {self.unknown_tokens} of {self.answers} answers)"
        return (
            f"spent ${self.spent_usd:.4f}{budget} (this call ${self.session_usd:.4f}"
            f"{unknown}), {tokens}"
        )


def strategy_name(pipe: Pipeline) -> str:
    """A pipeline's short name in tables: its strategy's type without the version, and a
    composed strategy's ``then`` after a ``+`` (``repair+resample``)."""
    from prompt2craft.registry import to_config

    return _spec_name(to_config(pipe.strategy))


def pipeline_name(pipe: Pipeline) -> str:
    """A pipeline's name in a sweep's tables: ``strategy_name``, ``@<prompt set>`` when it
    does not use the default prompts (``resample@paper``), and ``~<critic>`` when a critic runs
    after its craft passed (``resample~silhouette``), so one sweep can compare them."""
    name = strategy_name(pipe)
    if pipe.prompt_set != "default":
        name = f"{name}@{pipe.prompt_set}"
    if pipe.critic is not None:
        from prompt2craft.pipeline.critics import critic_name

        critic = critic_name(pipe.critic)  # silhouette.v1 -> silhouette
        base, _, version = critic.rpartition(".")
        name = f"{name}~{base if base and version.startswith('v') else critic}"
    return name


def _spec_name(spec: Mapping[str, Any]) -> str:
    kind = str(spec.get("type", "strategy"))
    base, _, version = kind.rpartition(".")
    name = base if base and version.startswith("v") else kind
    then = spec.get("then")
    if isinstance(then, Mapping):
        name += "+" + _spec_name(then)
    elif isinstance(then, str):
        name += "+" + _spec_name({"type": then})
    return name


def sweep(
    pipelines: Pipeline | Sequence[Pipeline] | Mapping[str, Pipeline],
    dataset: Dataset | str | os.PathLike[str],
    *,
    out: str | os.PathLike[str],
    draws: int = 1,
    seed: int = 0,
    concurrency: int = 8,
    rate_limit: float | None = None,
    executor: str | concurrent.futures.Executor | None = "local",
    workers: int | None = None,
    progress: bool | None = None,
    max_error_rate: float = 0.5,
    error_window: int = 20,
    on_trial: Callable[[dict[str, Any]], None] | None = None,
    samples: None = None,
    limit: int | None = None,
    max_cost: float | None = None,
) -> SweepResult:
    """Run every pipeline over every image of ``dataset``; log everything under ``out``.

    Args:
        pipelines: One pipeline, a list (named by strategy: ``none``, ``resample``, …) or a
            dict name -> pipeline. Each trial runs as the pipeline's ``run`` would: its
            ``samples`` chains (best of N), its ``select``, its strategy (repair first when it
            says so), backend, cache, stages and function versions.
        dataset: A ``Dataset`` or a manifest / folder (``load_dataset``).
        out: The run folder (created; its ``run.jsonl`` is the log). Starting a sweep on a
            folder that holds a log of the same sweep resumes it; a different sweep is an error.
        draws: Independent draws per image: each a trial of its own. Chain ``c`` of draw
            ``d`` sends the sample index ``c * draws + d`` in its requests (so the offline
            planner and the cache tell them apart; chain 0 of draw ``d`` sends what a
            one-chain pipeline sends).
        seed: The sweep's seed; each image's trials use ``trial_seed(seed, sample)``.
        concurrency: LLM requests in flight at once (a pipeline's own ``concurrency`` bounds
            those of one trial too).
        rate_limit: At most this many requests started per second (None: no limit).
        executor: Where the stages run: ``"local"`` (processes), ``"thread"``, ``"dask"``
            (a ``LocalCluster``), ``"dask:ADDRESS"`` (a running scheduler), or an Executor.
        workers: Processes/threads of a local executor (default: CPU count, at most 8).
        progress: Show a tqdm progress bar (default: when stderr is a terminal).
        max_error_rate: Stop (``SweepAborted``) when more than this fraction of the first
            ``error_window`` finished trials ended with an ``LLMError``; stop (raising the
            ``InternalError``) when more than this fraction ended in an internal error.
        error_window: See ``max_error_rate``.
        on_trial: Called with each trial record as it is written.
        limit: Run only the trials of the first ``limit`` images (manifest order; None:
            all). The run log is the whole dataset's: a later call with a larger limit (or
            none) continues it, one with the same limit does nothing new.
        max_cost: A budget in US dollars for the run log's answers (every session's, from
            litellm's ``cost_usd`` of each logged answer; None: no budget). Before each new
            request the driver checks that the spend plus the mean cost of an answer so far,
            for this request and each one in flight, stays within it; else no new request is
            made (requests in flight finish and are logged), the trials that needed one end
            without a record (``unfinished``) and ``stopped`` is ``"budget"``. An answer of
            unknown cost (``cost_usd`` None) stops new requests too: the budget cannot be
            kept. The first request is always allowed when the spend is below the budget.
        samples: Not a sweep option (it was the draws per image): raises
            ``ConfigurationError``. Draws are ``draws=N``; best of N is the pipeline's
            ``Pipeline(samples=N)`` (or ``evaluate(samples=N)``).

    Returns:
        A ``SweepResult``; tables come from ``report(out)``.

    Raises:
        ConfigurationError: a pipeline without a config (live objects), duplicate names, a log
            of another sweep in ``out``, a bad dataset, ``samples=``.
        RunLogError: another sweep holds the run folder (its pid is in the message), the run
            folder cannot be written, or its log is damaged (the message gives the line and the
            way out: ``repair_log``).
        SweepAborted: the error threshold was crossed (the log keeps every record).
        InternalError: the threshold was crossed by trials that prompt2craft could not judge
            (below it they are recorded with status ``error`` and the sweep goes on).
    """
    if samples is not None:
        raise ConfigurationError(
            f"sweep() takes no samples={samples!r}: independent draws per image are now "
            f"draws={samples!r}; samples is the pipeline's best of N (Pipeline(samples=N), or "
            f"evaluate(samples=N) for every pipeline)"
        )
    named = _named(pipelines)
    data = load_dataset(dataset)
    if isinstance(draws, bool) or not isinstance(draws, int) or draws < 1:
        raise ConfigurationError(f"draws must be a whole number >= 1, got {draws!r}")
    if isinstance(concurrency, bool) or not isinstance(concurrency, int) or concurrency < 1:
        raise ConfigurationError(f"concurrency must be a whole number >= 1, got {concurrency!r}")
    check_limits(limit, max_cost)
    driver = Driver(
        named,
        data,
        Path(out),
        draws=draws,
        seed=seed,
        concurrency=concurrency,
        rate_limit=rate_limit,
        progress=progress,
        max_error_rate=max_error_rate,
        error_window=error_window,
        on_trial=on_trial,
        limit=limit,
        max_cost=None if max_cost is None else float(max_cost),
    )
    from prompt2craft.evaluation.executors import _executor
    from prompt2craft.evaluation.runlog import lock_run
    from prompt2craft.pipeline.pipeline import run_coroutine

    with lock_run(Path(out)):  # one writer: held until every record is written
        pool, close = _executor(executor, workers)
        try:
            driver.executor = pool
            tally = run_coroutine(driver.run())
        finally:
            close()
    return SweepResult(out=Path(out), names=list(named), **asdict(tally))


def check_limits(limit: object, max_cost: object) -> None:
    """Raise ``ConfigurationError`` unless ``limit`` is None or a whole number >= 1 and
    ``max_cost`` None or a finite number of dollars >= 0."""
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int) or limit < 1):
        raise ConfigurationError(f"limit must be a whole number >= 1 (images), got {limit!r}")
    if max_cost is not None and (
        isinstance(max_cost, bool)
        or not isinstance(max_cost, (int, float))
        or not math.isfinite(max_cost)
        or max_cost < 0
    ):
        raise ConfigurationError(f"max_cost must be a number of US dollars >= 0, got {max_cost!r}")


def _named(pipelines: Any) -> dict[str, Pipeline]:
    from prompt2craft.pipeline.pipeline import Pipeline

    if isinstance(pipelines, Pipeline):
        pipelines = [pipelines]
    if isinstance(pipelines, Mapping):
        named = dict(pipelines)
    else:
        named = {}
        for pipe in pipelines:
            name = pipeline_name(pipe)
            if name in named:
                raise ConfigurationError(
                    f"two pipelines are both named {name!r}: pass a dict name -> pipeline"
                )
            named[name] = pipe
    if not named:
        raise ConfigurationError("a sweep needs at least one pipeline")
    for name, pipe in named.items():
        if not isinstance(pipe, Pipeline):
            raise ConfigurationError(f"{name!r} is a {type(pipe).__name__}, not a Pipeline")
        if not name or "/" in name or ":" in name:
            raise ConfigurationError(f"bad pipeline name {name!r} (no '/' or ':')")
        if pipe.critic is not None and getattr(pipe.critic, "asks_llm", False):
            from prompt2craft.pipeline.critics import critic_name

            raise ConfigurationError(
                f"pipeline {name!r} has a critic that asks the LLM "
                f"({critic_name(pipe.critic)}); sweeps run "
                f"offline critics only (e.g. critic='silhouette'): the requests of an LLM critic "
                f"are not yet logged, shared and budgeted like attempts. Run it per image with "
                f"Pipeline.run, or sweep pipe.replace(critic='silhouette')"
            )
    return named


def evaluate(
    dataset: Dataset | str | os.PathLike[str],
    *,
    out: str | os.PathLike[str],
    config: str | os.PathLike[str] | None = None,
    llm: str | None = None,
    backend: str | None = None,
    responses: str | None = None,
    api_base: str | None = None,
    api_key_env: str | None = None,
    reasoning_effort: str | None = None,
    temperature: float | None = None,
    timeout_s: float | None = None,
    deadline_s: float | None = None,
    structured_output: str | None = None,
    strategies: Sequence[str] = (),
    prompts: Sequence[str] = (),
    critics: Sequence[str | None] = (),
    critic_rounds: int | None = None,
    draws: int = 1,
    samples: int | None = None,
    **options: Any,
) -> SweepResult:
    """``sweep`` with pipelines made from a config file and the backend options (the CLI's
    ``evaluate``): one pipeline per strategy (default: the paper's four) and prompt set
    (``prompts``: names such as ``("default", "paper")`` or folders; default: the config's, a
    set other than ``"default"`` naming its pipelines ``resample@paper``) and critic (``critics``:
    names such as ``(None, "silhouette")``, ``None`` or ``"none"`` for none, to compare with and
    without in one table: ``resample`` and ``resample~silhouette``; default: the config's;
    ``critic_rounds`` for each); the backend options mean
    what they mean for ``generate`` (``llm.spec.backend_spec``); ``draws`` (independent draws
    per image) and ``options`` go to ``sweep``; ``samples`` sets every pipeline's best of N
    (None: the config's, or 1). ``prompt2craft.evaluation.estimate.estimate_evaluate`` takes
    the same arguments and says what this would request, take and cost (``--dry-run``)."""
    pipes = evaluation_pipelines(
        config=config,
        llm=llm,
        backend=backend,
        responses=responses,
        api_base=api_base,
        api_key_env=api_key_env,
        reasoning_effort=reasoning_effort,
        temperature=temperature,
        timeout_s=timeout_s,
        deadline_s=deadline_s,
        structured_output=structured_output,
        strategies=strategies,
        prompts=prompts,
        critics=critics,
        critic_rounds=critic_rounds,
        samples=samples,
    )
    return sweep(pipes, dataset, out=out, draws=draws, **options)


def evaluation_pipelines(
    *,
    config: str | os.PathLike[str] | None = None,
    strategies: Sequence[str] = (),
    prompts: Sequence[str] = (),
    critics: Sequence[str | None] = (),
    critic_rounds: int | None = None,
    samples: int | None = None,
    **backend_options: Any,
) -> list[Pipeline]:
    """The pipelines of ``evaluate``: the config's (or the default) pipeline with the backend
    options (``llm``, ``backend``, ``responses``, ...: ``llm.spec.backend_spec``), one per prompt
    set, critic (``None``/``"none"``: without) and strategy (default: the paper's four),
    ``samples`` each (None: the config's) and ``critic_rounds`` (None: the config's, else 3)."""
    from prompt2craft.llm.spec import backend_spec
    from prompt2craft.pipeline.pipeline import Pipeline

    if config is not None and backend_options.get("llm") is not None:
        raise ConfigurationError("give either --config FILE or --llm MODEL, not both")
    base = Pipeline.from_config(config) if config is not None else Pipeline()
    spec = backend_spec(**backend_options, configured=base.to_config()["backend"])
    if spec is not None:
        base = base.replace(backend=spec)
    if samples is not None:
        base = base.replace(samples=samples)
    names = list(strategies) or list(PAPER_STRATEGIES)
    bases = [base.replace(prompts=chosen) for chosen in dict.fromkeys(prompts)] or [base]
    if critic_rounds is not None and not critics and base.critic is None:
        raise ConfigurationError(
            "critic_rounds (--critic-rounds) needs a critic: give critics (--critic silhouette)"
        )
    if critics:
        chosen = [None if c in (None, "none") else c for c in dict.fromkeys(critics)]
        bases = [_with_critic(one, critic, critic_rounds) for one in bases for critic in chosen]
    elif critic_rounds is not None:
        bases = [one.replace(critic_rounds=critic_rounds) for one in bases]
    return [one.replace(strategy=name) for one in bases for name in names]


def _with_critic(pipe: Pipeline, critic: str | None, rounds: int | None) -> Pipeline:
    if critic is None:
        return pipe.replace(critic=None)
    return pipe.replace(critic=critic, critic_rounds=rounds or pipe.critic_rounds or None)
