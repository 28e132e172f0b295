"""The sweep's driver: each trial through the shared chain, every request once, logged, resumable.

A trial is one (pipeline, image, draw): the pipeline's ``samples`` chains, run by
``prompt2craft.pipeline.chain.Chain`` as in ``Pipeline.run``. The driver gives the chain its
hooks: ``_answer`` (an attempt keyed by what was sent, so a request several pipelines make is
requested and judged once; taken from the run log on resume; judged on the executor) and
``_search`` (repair searches on the executor, once per failed attempt and set of options). An
``LLMError`` ends the trial with status ``llm_error``, an ``InternalError`` with ``error``.
Every answer is logged (an ``answer`` record) the moment it arrives, before judging, so a kill
never loses a paid answer; ``max_cost`` stops new requests (``_afford``), ``limit`` the images.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import functools
import hashlib
import json
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from prompt2craft.errors import (
    ConfigurationError,
    ImageError,
    InternalError,
    LLMError,
    RunLogError,
    SweepAborted,
)
from prompt2craft.evaluation import executors
from prompt2craft.evaluation.dataset import Dataset, Sample
from prompt2craft.evaluation.runlog import FORMAT, RunLog, Spend, latest, read_records, spend
from prompt2craft.pipeline.chain import Chain, make_attempt
from prompt2craft.pipeline.strategies import RepairOptions, repair_step

if TYPE_CHECKING:
    from prompt2craft.model.exchange import LLMRequest, LLMResponse
    from prompt2craft.model.verdict import Verdict
    from prompt2craft.pipeline.pipeline import Pipeline
    from prompt2craft.pipeline.repair import RepairResult
    from prompt2craft.pipeline.result import Attempt
    from prompt2craft.prompt.build import Prompt
    from prompt2craft.stages.judge import Judge

CHAIN_SETTINGS = (
    "strategy",
    "samples",
    "select",
    "concurrency",
    "cache",
    "critic",
    "critic_rounds",
)
"""Pipeline settings that do not change what one request gets or how it is judged (a critic
runs after a craft passed: ``resample`` and ``resample~silhouette`` share every request)."""


def trial_seed(seed: int, sample: Sample) -> int:
    """The seed of every trial of ``sample``: the sweep's seed plus a number from its id."""
    digest = hashlib.sha256(sample.id.encode("utf-8")).hexdigest()
    return (seed + int(digest[:7], 16)) % 2**31


def request_sample(chain: int, draw: int, draws: int) -> int:
    """The sample index of the requests of chain ``chain`` of draw ``draw``: ``chain * draws +
    draw``, so chain 0 of every draw sends what a pipeline with ``samples=1`` sends (the same
    request, asked once) and no two chains of a sweep share an index."""
    return chain * draws + draw


def _digest(value: Any) -> str:
    text = json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:12]


@dataclass
class Tally:
    """What the driver counted (``SweepResult`` holds the same numbers)."""

    trials: int = 0
    ok: int = 0
    errors: int = 0
    internal_errors: int = 0
    input_errors: int = 0
    requested: int = 0
    reused: int = 0
    shared: int = 0
    repaired: int = 0
    wall_s: float = 0.0
    unfinished: int = 0
    stopped: str | None = None
    stop_reason: str = ""
    spent_usd: float = 0.0
    session_usd: float = 0.0
    answers: int = 0
    unknown_cost: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    total_tokens: int = 0
    unknown_tokens: int = 0
    max_cost: float | None = None
    limit: int | None = None


class _OverBudget(Exception):
    """Raised instead of making a request the budget (``max_cost``) does not allow: the trial
    ends without a record (a later call with a larger budget runs it)."""


class _Ended(Exception):
    """Raised by a hook to end a trial's chains: its status and the logged error."""

    def __init__(self, status: str, error: dict[str, Any], sample: int) -> None:
        super().__init__(status)
        self.status, self.error, self.sample = status, error, sample


@dataclass
class _Shared:
    """A record being made, and how many chains wait for it."""

    task: asyncio.Task[dict[str, Any]]
    waiters: int = 0


@dataclass
class _Trial:
    """One trial's state, as its chains go: the keys of each chain and of its searches."""

    name: str
    sample: Sample
    draw: int
    seed: int
    judge: Judge
    gate: asyncio.Semaphore
    keys: dict[int, list[str]] = field(default_factory=dict)
    repairs: list[str] = field(default_factory=list)
    records: dict[tuple[int, int], tuple[str, dict[str, Any]]] = field(default_factory=dict)


class Driver:
    """Runs a sweep's trials (see the module); ``sweep`` makes it and reads its ``Tally``."""

    def __init__(
        self, named: dict[str, Pipeline], data: Dataset, out: Path, **options: Any
    ) -> None:
        """``options``: ``sweep``'s ``draws``, ``seed``, ``concurrency``, ``rate_limit``,
        ``progress``, ``max_error_rate``, ``error_window``, ``on_trial``, ``limit`` and
        ``max_cost`` (the last two optional)."""
        self.named, self.data, self.out = named, data, out
        self.draws: int = options["draws"]
        self.seed: int = options["seed"]
        self.concurrency: int = options["concurrency"]
        self.rate_limit: float | None = options["rate_limit"]
        self.progress: bool | None = options["progress"]
        self.max_error_rate: float = options["max_error_rate"]
        self.error_window: int = options["error_window"]
        self.on_trial: Callable[[dict[str, Any]], None] | None = options["on_trial"]
        self.limit: int | None = options.get("limit")
        self.max_cost: float | None = options.get("max_cost")
        self.executor: concurrent.futures.Executor | None = None
        self.configs: dict[str, dict[str, Any]] = {}
        self.groups: dict[str, str] = {}
        for name, pipe in named.items():
            try:
                config = pipe.to_config()
            except ConfigurationError as error:
                raise ConfigurationError(
                    f"pipeline {name!r} cannot be swept: {error} (a run log needs its config)"
                ) from None
            self.configs[name] = config
            shared = {k: v for k, v in config.items() if k not in CHAIN_SETTINGS}
            self.groups[name] = _digest(shared)
        self.judges: dict[tuple[str, str, str | None], Judge] = {}
        # prompts being used: built when a trial needs one, dropped when its last trial ends
        self.prompts: dict[tuple[str, str], asyncio.Future[Prompt]] = {}
        self.prompt_users: dict[tuple[str, str], int] = {}
        # the rows whose trials hold a place in ``window`` (trials running per row, and a lock
        # so that the trials of one row take one place between them)
        self.row_trials: dict[tuple[str, str], int] = {}
        self.row_locks: dict[tuple[str, str], asyncio.Lock] = {}
        self._built_first = False
        self.inflight: dict[str, _Shared] = {}
        self.orphans: set[asyncio.Task[dict[str, Any]]] = set()
        self.repairs: dict[str, dict[str, Any]] = {}
        self.critiques: dict[str, dict[str, Any]] = {}
        self.verdicts: dict[str, Verdict] = {}
        self.tally = Tally(max_cost=self.max_cost, limit=self.limit)
        self.spend = Spend()  # every answer of the log, earlier sessions' included
        self.session_spend = Spend()  # this call's
        self.pending = 0  # requests in flight (the budget counts them at the mean cost)
        self._next_start = 0.0

    # ------------------------------------------------------------------ the log

    def _header(self) -> dict[str, Any]:
        header = {
            "type": "sweep",
            "format": FORMAT,
            "pipelines": self.configs,
            "names": list(self.named),
            "groups": self.groups,
            "dataset": {
                "source": str(self.data.source) if self.data.source else None,
                "samples": self.data.to_records(),
            },
            "draws": self.draws,
            "seed": self.seed,
            "strategies": {n: self.configs[n].get("strategy") for n in self.named},
        }
        # Only with best-of-N pipelines: a log of a sweep that ignored their samples (before
        # sweeps honoured it) is then another sweep, never resumed with other semantics.
        best_of = {n: p.samples for n, p in self.named.items() if p.samples > 1}
        if best_of:
            header["best_of"] = best_of
        return header

    def _open_log(self) -> RunLog:
        from prompt2craft.pipeline.result import check_folder

        check_folder(self.out)
        self.out.mkdir(exist_ok=True)
        header = self._header()
        log = RunLog(self.out)  # cuts a torn last line (a kill), never another one
        try:
            records = read_records(self.out)  # damage elsewhere: refused, with the way out
        except RunLogError:
            log.close()
            raise
        if records:
            first = records[0]
            if first.get("type") == "sweep" and first.get("format") != FORMAT:
                log.close()
                raise RunLogError(
                    f"{self.out} holds a sweep log of format {first.get('format')!r}; this "
                    f"version resumes only {FORMAT!r} logs: give a new --out folder (`report` "
                    f"still reads the old one)"
                )
            if first.get("type") != "sweep" or _digest(first) != _digest(header):
                log.close()
                raise RunLogError(
                    f"{self.out} holds the log of another sweep (other pipelines, dataset, "
                    f"draws or seed); give a new --out folder, or the same arguments to resume"
                )
        else:
            log.write(header)
        logged = latest(records, "attempt")
        self.attempts = {
            k: r for k, r in logged.items() if "error" not in r and "internal_error" not in r
        }
        # answers whose judging failed inside prompt2craft: judged again, never requested again
        self.unjudged = {k: r for k, r in logged.items() if "internal_error" in r}
        # answers logged on arrival whose judging never finished (killed): judged, not asked
        for key, answer in latest(records, "answer").items():
            if key not in self.attempts and key not in self.unjudged:
                self.unjudged[key] = answer
        self.spend = spend(records)
        self.repairs = latest(records, "repair")
        self.critiques = {
            k: r for k, r in latest(records, "critic").items() if "internal_error" not in r
        }
        self.trials = {  # internal and input errors are tried again
            k: r
            for k, r in latest(records, "trial").items()
            if r.get("status") not in ("error", "input_error")
        }
        self.logged = set(self.attempts) | set(self.repairs) | set(self.critiques)  # earlier
        log.session()
        return log

    # ------------------------------------------------------------------ running

    async def run(self) -> Tally:
        """Every trial not yet in the log; the counts of this call."""
        start = time.perf_counter()
        self.log = self._open_log()
        self.gate = asyncio.Semaphore(self.concurrency)
        self.rate_lock = asyncio.Lock()
        self.finished = 0
        samples = list(self.data)
        if self.limit is not None:  # the first N images in manifest order (resumable)
            samples = samples[: self.limit]
        jobs = [
            (name, sample, draw)
            for sample in samples
            for draw in range(self.draws)
            for name in self.named
        ]
        self.tally.trials = len(jobs)
        # Trials of at most ``window`` rows (prompts) run at a time (in manifest order), so only
        # their prompts (a decoded and encoded image each, MBs for a photo) are alive, whatever
        # the size of the manifest; enough of them to keep ``concurrency`` requests in flight
        # while others are judged. Counted in rows, not trials: the pipelines of a group share a
        # row's prompt and its first requests, so a window of ``2 x concurrency`` trials of the
        # paper's four strategies held half of ``concurrency`` requests in flight.
        self.window = asyncio.Semaphore(max(2 * self.concurrency, self.concurrency + 4))
        for name, sample, draw in jobs:
            if f"{name}:{sample.id}:{draw}" in self.trials:
                continue
            key = (self.groups[name], sample.id)
            self.prompt_users[key] = self.prompt_users.get(key, 0) + 1
        bar = self._bar(len(jobs))
        self.bar = bar
        try:
            tasks = [asyncio.create_task(self._trial(*job)) for job in jobs]
            try:
                for finished in asyncio.as_completed(tasks):
                    record = await finished
                    self._count(record)
            finally:
                for task in tasks:
                    task.cancel()
                await asyncio.gather(*tasks, return_exceptions=True)
                # requests no chain waits for any more: those already sent log their answer
                await asyncio.gather(*self.orphans, return_exceptions=True)
        finally:
            if bar is not None:
                bar.close()
            self.log.close()
        self._spent()
        self.tally.wall_s = time.perf_counter() - start
        return self.tally

    def _spent(self) -> None:
        """Copy the spend into the tally."""
        tally, total = self.tally, self.spend
        tally.spent_usd, tally.session_usd = total.usd, self.session_spend.usd
        tally.answers, tally.unknown_cost = total.answers, total.unknown
        tally.prompt_tokens, tally.completion_tokens = total.prompt_tokens, total.completion_tokens
        tally.total_tokens, tally.unknown_tokens = total.total_tokens, total.unknown_tokens

    def _postfix(self) -> None:
        """The progress bar's counts: successes, errors, the running cost (all sessions)."""
        if self.bar is None:
            return
        tally, total = self.tally, self.spend
        cost = f"${total.usd:.4f}" + (f"+{total.unknown}?" if total.unknown else "")
        self.bar.set_postfix(ok=tally.ok, errors=tally.errors, cost=cost, refresh=False)

    def _bar(self, total: int) -> Any:
        show = self.progress
        if show is None:
            import sys

            show = sys.stderr.isatty()
        if not show:
            return None
        try:
            from tqdm import tqdm
        except ImportError:  # pragma: no cover - tqdm comes with litellm
            return None
        return tqdm(total=total, desc="sweep", unit="trial", dynamic_ncols=True)

    def _count(self, record: dict[str, Any]) -> None:
        tally = self.tally
        if record["status"] == "budget":  # not run: the budget stopped its requests
            tally.unfinished += 1
            if self.bar is not None:
                self.bar.update(1)
            return
        self.finished += 1
        tally.ok += bool(record["ok"])
        tally.repaired += record.get("source") == "repair"
        tally.errors += record["status"] == "llm_error"
        tally.internal_errors += record["status"] == "error"
        tally.input_errors += record["status"] == "input_error"
        if self.bar is not None:
            self.bar.update(1)
            self._postfix()
        if self.finished < min(self.error_window, tally.trials):
            return
        limit = self.max_error_rate * self.finished
        if tally.errors and tally.errors > limit:
            raise SweepAborted(
                f"{tally.errors} of the first {self.finished} trials failed with an LLM "
                f"error (more than {self.max_error_rate:.0%}); the sweep stopped. Last error: "
                f"{record.get('error')}. Fix the provider and run the same command to resume."
            )
        if tally.internal_errors and tally.internal_errors > limit:
            last = record.get("error") or {}
            raise InternalError(
                f"{tally.internal_errors} of the first {self.finished} trials ended in an "
                f"internal error (more than {self.max_error_rate:.0%}): prompt2craft cannot "
                f"judge these answers, so the sweep stopped. Last error: {last.get('message')} "
                f"Fix it (or report it) and run the same command to resume: those answers are "
                f"judged again, not requested again.",
                component=last.get("component") or "sweep",
            )

    def _judge(self, name: str, sample: Sample) -> Judge:
        key = (name, sample.category, sample.function)
        judge = self.judges.get(key)
        if judge is None:
            judge = self.named[name].judge_for(sample.category, sample.function)
            self.judges[key] = judge
        return judge

    async def _prompt(self, name: str, sample: Sample, judge: Judge) -> Prompt:
        """The sample's prompt: built by its first trial to run, shared by the trials that run
        with it (same settings), dropped by ``_drop_prompt`` when the last of them ends."""
        key = (self.groups[name], sample.id)
        pending = self.prompts.get(key)
        if pending is None:
            pending = self._build(name, sample, judge)
            self.prompts[key] = pending
        return await asyncio.shield(pending)

    def _drop_prompt(self, name: str, sample: Sample) -> None:
        """One trial that needed the sample's prompt ended: forget it after the last one."""
        key = (self.groups[name], sample.id)
        users = self.prompt_users.get(key, 0) - 1
        if users > 0:
            self.prompt_users[key] = users
            return
        self.prompt_users.pop(key, None)
        self.prompts.pop(key, None)

    def _build(self, name: str, sample: Sample, judge: Judge) -> asyncio.Future[Prompt]:
        """Build a sample's prompt (image decoding and encoding) off the loop (the first one on
        it: ``executors.off_the_loop``)."""
        pipe = self.named[name]
        build = functools.partial(
            pipe.build_prompt, sample.category, sample.image, function=sample.function, judge=judge
        )
        first, self._built_first = not self._built_first, True
        return executors.off_the_loop(build, first=first)

    async def _trial(self, name: str, sample: Sample, draw: int) -> dict[str, Any]:
        tkey = f"{name}:{sample.id}:{draw}"
        done = self.trials.get(tkey)
        if done is not None:
            return done
        try:
            async with self._row_place((self.groups[name], sample.id)):
                return await self._run_trial(tkey, name, sample, draw)
        finally:
            self._drop_prompt(name, sample)

    @contextlib.asynccontextmanager
    async def _row_place(self, key: tuple[str, str]) -> AsyncIterator[None]:
        """A place in ``window`` for a trial of row ``key``: taken by the row's first running
        trial, shared by the others, given back when the last one ends."""
        async with self.row_locks.setdefault(key, asyncio.Lock()):  # one row, one place
            if key not in self.row_trials:
                await self.window.acquire()
                self.row_trials[key] = 0
            self.row_trials[key] += 1
        try:
            yield
        finally:
            self.row_trials[key] -= 1
            if not self.row_trials[key]:
                del self.row_trials[key]
                self.window.release()

    def _input_error(
        self, tkey: str, name: str, sample: Sample, draw: int, error: Exception
    ) -> dict[str, Any]:
        """The record of a trial whose input (the row's image) cannot be used: no request was
        made; the sweep goes on (a resume tries the row again)."""
        record: dict[str, Any] = {
            "type": "trial",
            "key": tkey,
            "name": name,
            "sample": sample.id,
            "category": sample.category,
            "draw": draw,
            "seed": trial_seed(self.seed, sample),
            "ok": False,
            "status": "input_error",
            "source": "llm",
            "attempts": [],
            "error": {
                "type": type(error).__name__,
                "message": f"{sample.row or sample.id} ({sample.image}): {error}",
            },
        }
        self.log.write(record)
        self.trials[tkey] = record
        if self.on_trial is not None:
            self.on_trial(record)
        return record

    async def _run_trial(self, tkey: str, name: str, sample: Sample, draw: int) -> dict[str, Any]:
        pipe = self.named[name]
        seed = trial_seed(self.seed, sample)
        judge = self._judge(name, sample)
        try:
            prompt = await self._prompt(name, sample, judge)
        except (ImageError, OSError) as problem:  # a bad row: recorded, the sweep goes on
            return self._input_error(tkey, name, sample, draw, problem)
        trial = _Trial(name, sample, draw, seed, judge, asyncio.Semaphore(pipe.concurrency))
        chain = Chain(
            strategy=pipe.strategy,
            seed=seed,
            answer=functools.partial(self._answer, trial),
            search=functools.partial(self._search, trial),
        )
        chains = [request_sample(c, draw, self.draws) for c in range(pipe.samples)]
        status, error, source, last = "failed", None, "llm", chains[0]
        try:
            _, best = await chain.best_of(prompt, chains, pipe.select)
        except _OverBudget:  # no record: a later call with a larger budget runs it
            return {"type": "trial", "key": tkey, "ok": False, "status": "budget"}
        except _Ended as ended:
            status, error, last = ended.status, ended.error, ended.sample
        else:  # the trial's result: the best attempt of its chains (Pipeline's score)
            last = best.sample if best is not None else last
            if best is not None and best.ok:
                status, source = "ok", best.source
        critique = None
        if status == "ok" and pipe.critic is not None and best is not None:
            critique = await self._critic(trial, best, trial.keys[last][-1])
            if "internal_error" in critique:  # ours, never a verdict: the trial is tried again
                status, error = "error", critique["internal_error"]
            elif "verdict" in critique:  # a change was kept: the trial's craft is the critic's
                trial.keys[last].append(critique["key"])
        # the keys of every chain, the chain of the trial's result last (with samples=1: the
        # chain's attempts in order, a successful repair's key last; the report reads the
        # first and the last key)
        order = sorted(trial.keys, key=lambda s: (s == last, s))
        trial_record: dict[str, Any] = {
            "type": "trial",
            "key": tkey,
            "name": name,
            "sample": sample.id,
            "category": sample.category,
            "draw": draw,
            "seed": seed,
            "ok": status == "ok",
            "status": status,
            "source": source,
            "attempts": [key for s in order for key in trial.keys[s]],
        }
        if pipe.samples > 1:
            trial_record["chains"] = [trial.keys.get(s, []) for s in chains]  # by sample index
        if repair_step(pipe.strategy) is not None:
            trial_record["repairs"] = trial.repairs
        if critique is not None and "internal_error" not in critique:
            rounds = critique["rounds"]
            trial_record["critic"] = {
                "key": critique["key"],
                "rounds": len(rounds),
                "kept": sum(bool(r["accepted"]) for r in rounds),
                "iou_before": rounds[0]["iou_before"] if rounds else None,
                "iou_after": rounds[-1]["iou_after"] if rounds else None,
            }
        if error is not None:
            trial_record["error"] = error
        self.log.write(trial_record)
        self.trials[tkey] = trial_record
        if self.on_trial is not None:
            self.on_trial(trial_record)
        return trial_record

    # ------------------------------------------------------------------ the chain's hooks

    async def _answer(self, trial: _Trial, prompt: Prompt, request: LLMRequest) -> Attempt:
        """The ``Answer`` hook: the attempt's record (logged, shared or made now) as an
        ``Attempt``; an LLM or internal error ends the trial."""
        from prompt2craft.model.exchange import LLMResponse
        from prompt2craft.model.verdict import Verdict

        digest = _digest([prompt.messages, prompt.template])
        group = self.groups[trial.name]
        akey = f"{group}:{trial.sample.id}:{request.sample}:{prompt.attempt}:{digest}"
        record = await self._once(
            akey, self.attempts, functools.partial(self._request, akey, trial, prompt, request)
        )
        trial.keys.setdefault(request.sample, []).append(akey)
        if "error" in record:
            raise _Ended("llm_error", record["error"], request.sample)
        if "internal_error" in record:  # not judged: no verdict, nothing for the strategy
            raise _Ended("error", record["internal_error"], request.sample)
        verdict = self.verdicts.get(akey)
        if verdict is None:
            verdict = Verdict.model_validate(record["verdict"])
            self.verdicts[akey] = verdict
        trial.records[(request.sample, prompt.attempt)] = (akey, record)
        response = LLMResponse.model_validate(record["response"])
        judge_s = float(record.get("judge_s", 0.0))
        return make_attempt(prompt, request, response, verdict, judge_s, record["messages"])

    async def _search(
        self, trial: _Trial, attempt: Attempt, options: RepairOptions
    ) -> RepairResult:
        """The ``Search`` hook: the repair search of a failed attempt (logged, shared or run on
        the executor now); an internal error ends the trial."""
        akey, record = trial.records[(attempt.sample, attempt.index)]
        settings = options.as_dict()
        rkey = f"{akey}:repair:{_digest(settings)}"
        found = await self._once(
            rkey,
            self.repairs,
            functools.partial(
                self._repair, rkey, record, attempt.answer, trial.seed, trial.judge, settings
            ),
        )
        trial.repairs.append(rkey)
        if "internal_error" in found:  # the search could not judge a candidate
            raise _Ended("error", found["internal_error"], attempt.sample)
        searched = _searched(found, attempt.verdict)
        if searched.ok:
            trial.keys.setdefault(attempt.sample, []).append(rkey)
        return searched

    async def _once(
        self, key: str, done: dict[str, Any], make: Callable[[], Any]
    ) -> dict[str, Any]:
        """The record of ``key``: from the log, from the task already making it, or made now.

        A task that no chain waits for any more (every one was cancelled: another chain of
        the trial won) is cancelled, as ``Pipeline.run`` drops a request in flight: before its
        request is sent it logs nothing (a later chain asking for the key makes it again);
        once sent, the request finishes and its answer is logged and counted, unjudged (paid
        for: a later chain asking for the key judges it, a resumed sweep too).
        """
        record = done.get(key)
        if record is not None:
            self.tally.reused += key in self.logged
            self.tally.shared += key not in self.logged
            return record
        entry = self.inflight.get(key)
        self.tally.shared += entry is not None
        if entry is None:
            entry = self.inflight[key] = _Shared(asyncio.create_task(make()))
        entry.waiters += 1
        try:
            return await asyncio.shield(entry.task)
        finally:
            entry.waiters -= 1
            if not entry.task.done() and entry.waiters == 0:
                entry.task.cancel()
                self.orphans.add(entry.task)
            if (entry.task.done() or entry.waiters == 0) and self.inflight.get(key) is entry:
                del self.inflight[key]

    async def _request(
        self, akey: str, trial: _Trial, prompt: Prompt, request: LLMRequest
    ) -> dict[str, Any]:
        from prompt2craft.llm.redact import redact, redact_data
        from prompt2craft.pipeline.result import redact_messages

        sample = trial.sample
        record: dict[str, Any] = {
            "type": "attempt",
            "key": akey,
            "sample": sample.id,
            "category": sample.category,
            "function": sample.function,
            "draw": trial.draw,
            "chain": "first" if prompt.attempt == 0 else trial.name,
            "index": prompt.attempt,
            "feedback_given": prompt.feedback_given,
            "seed": trial.seed,
            "messages": redact_messages(prompt.messages),
        }
        earlier = self.unjudged.get(akey)  # dropped once judged (a cancelled judging keeps it)
        if earlier is not None:  # an earlier call (or task) got the answer, never judged it
            from prompt2craft.model.exchange import LLMResponse

            response = LLMResponse.model_validate(earlier["response"])
            self.tally.reused += 1
        else:
            try:
                async with trial.gate, self.gate:
                    await self._pace()
                    self._afford()
                    self.pending += 1
                    try:
                        response = await _paid(self.named[trial.name].acomplete(request))
                    except _Dropped as dropped:  # sent, then no chain wanted it: paid, so kept
                        response = dropped.response
                        cancelled = True
                    else:
                        cancelled = False
                    finally:
                        self.pending -= 1
            except LLMError as error:
                status = getattr(error, "status", None) or getattr(error, "status_code", None)
                record["error"] = {
                    "type": type(error).__name__,
                    "message": redact(str(error)),
                    "status": status,
                }
                self.log.write(record)
                self.attempts[akey] = record  # this call reuses it; a resumed sweep asks again
                return record
            self.tally.requested += 1
            answer = {  # paid for: logged before judging, so a kill never loses it
                "type": "answer",
                "key": akey,
                "sample": sample.id,
                "draw": trial.draw,
                "index": prompt.attempt,
                "messages": record["messages"],
                "response": redact_data(response.model_dump(mode="json"), answers=("text",)),
            }
            self.log.write(answer)
            self.unjudged[akey] = answer  # a cancelled judging leaves it for the next asker
            self.spend.add(answer["response"])
            self.session_spend.add(answer["response"])
            self._postfix()
            if cancelled:  # logged and counted; judged when a chain asks for it again
                raise asyncio.CancelledError
        record["response"] = redact_data(response.model_dump(mode="json"), answers=("text",))
        verdict = trial.judge.llm_failure(response)
        if verdict is not None:
            record["verdict"] = verdict.model_dump(mode="json")
            record["judge_s"] = 0.0
            self.verdicts[akey] = verdict
        else:
            loop = asyncio.get_running_loop()
            try:
                text, judge_s = await loop.run_in_executor(
                    self.executor, executors._judge_job, trial.judge, response.text, trial.seed
                )
            except InternalError as error:  # the answer is kept, the verdict is missing
                record["internal_error"] = _internal_record(error)
            else:
                record["verdict"] = json.loads(text)
                record["judge_s"] = judge_s
        self.log.write(record)
        self.attempts[akey] = record
        self.unjudged.pop(akey, None)
        return record

    def _afford(self) -> None:
        """Raise ``_OverBudget`` unless ``max_cost`` allows one more request: the spend so far
        (every session's) plus the mean cost of an answer for this request and each one in
        flight must stay within it; an answer of unknown cost stops new requests (the budget
        cannot be kept)."""
        budget = self.max_cost
        if budget is None:
            return
        if self.tally.stopped is None:
            total = self.spend
            mean = total.mean_usd or 0.0
            if total.unknown:
                self.tally.stopped = "budget"
                self.tally.stop_reason = (
                    f"{total.unknown} answer(s) came without a known cost (no price for the "
                    f"model; the openai_compatible backend knows no prices: --backend litellm "
                    f"does, for the models it prices), so a budget of ${budget:g} cannot be "
                    f"kept; no new request was made"
                )
            elif total.usd >= budget or total.usd + mean * (self.pending + 1) > budget:
                self.tally.stopped = "budget"
                self.tally.stop_reason = (
                    f"spent ${total.usd:.4f} of ${budget:g}; one more request (at the mean "
                    f"${mean:.4f}, {self.pending} in flight) would exceed it"
                )
        if self.tally.stopped is not None:
            raise _OverBudget()

    async def _repair(
        self,
        rkey: str,
        attempt: dict[str, Any],
        answer: str,
        seed: int,
        judge: Judge,
        options: dict[str, Any],
    ) -> dict[str, Any]:
        loop = asyncio.get_running_loop()
        try:
            text = await loop.run_in_executor(
                self.executor, executors._repair_job, judge, answer, seed, options
            )
        except InternalError as error:  # no search result: not logged, a resume searches again
            failed = {"type": "repair", "key": rkey, "internal_error": _internal_record(error)}
            self.repairs[rkey] = failed
            return failed
        found = json.loads(text)
        verdict = found.pop("verdict")
        found.pop("plan", None)
        record: dict[str, Any] = {
            "type": "repair",
            "key": rkey,
            "attempt": attempt["key"],
            "sample": attempt["sample"],
            "category": attempt["category"],
            "draw": attempt["draw"],
            "seed": seed,
            "options": options,
            "repair": found,
        }
        if found["ok"]:
            record["verdict"] = verdict  # the repaired craft's (the plan is in it)
        self.log.write(record)
        self.repairs[rkey] = record
        return record

    async def _critic(self, trial: _Trial, best: Attempt, akey: str) -> dict[str, Any]:
        """The critic's rounds on the trial's passing craft (``akey``'s): logged, shared (the
        same craft, critic and rounds: one search) or run on the executor now."""
        config = self.configs[trial.name]
        ckey = f"{akey}:critic:{_digest([config['critic'], config['critic_rounds']])}"
        return await self._once(
            ckey, self.critiques, functools.partial(self._critique, ckey, akey, trial, best)
        )

    async def _critique(self, ckey: str, akey: str, trial: _Trial, best: Attempt) -> dict[str, Any]:
        from prompt2craft.model.category import get_category

        pipe = self.named[trial.name]
        sample = trial.sample
        loop = asyncio.get_running_loop()
        try:
            text = await loop.run_in_executor(
                self.executor,
                executors._critic_job,
                pipe.critic,
                pipe.critic_rounds,
                best,
                trial.judge,
                trial.seed,
                str(sample.image),
                get_category(sample.category),  # resolved here: a notebook's own category too
            )
        except InternalError as error:  # no rounds: not logged, a resume runs the critic again
            failed = {"type": "critic", "key": ckey, "internal_error": _internal_record(error)}
            self.critiques[ckey] = failed
            return failed
        found = json.loads(text)
        record: dict[str, Any] = {
            "type": "critic",
            "key": ckey,
            "attempt": akey,
            "sample": sample.id,
            "category": sample.category,
            "draw": trial.draw,
            "seed": trial.seed,
            "critic": self.configs[trial.name]["critic"],
            "rounds": found["rounds"],
        }
        if found["attempts"]:  # the last kept change's craft (the plan is in its verdict)
            final = found["attempts"][-1]
            record["verdict"] = final["verdict"]
            record["edits"] = final["edits"]
        self.log.write(record)
        self.critiques[ckey] = record
        return record

    async def _pace(self) -> None:
        if not self.rate_limit:
            return
        async with self.rate_lock:
            now = time.monotonic()
            wait = self._next_start - now
            self._next_start = max(now, self._next_start) + 1.0 / self.rate_limit
        if wait > 0:
            await asyncio.sleep(wait)


def _internal_record(error: InternalError) -> dict[str, Any]:
    """What the log keeps of an ``InternalError``: type, message (redacted) and component."""
    from prompt2craft.llm.redact import redact

    return {
        "type": type(error).__name__,
        "message": redact(str(error)),
        "component": getattr(error, "component", None),
    }


def _searched(record: dict[str, Any], original: Verdict) -> RepairResult:
    """A logged repair search as a ``RepairResult`` (a failed one keeps the original verdict)."""
    from prompt2craft.model.verdict import Verdict
    from prompt2craft.pipeline.repair import RepairResult

    found = dict(record["repair"])
    verdict = Verdict.model_validate(record["verdict"]) if found["ok"] else original
    return RepairResult.model_validate(
        {**found, "verdict": verdict, "plan": verdict.plan if found["ok"] else None}
    )


class _Dropped(Exception):
    """A request that was sent and then cancelled (no chain waits for it any more): its
    ``response``, which the provider answered and bills, so the sweep still logs it."""

    def __init__(self, response: LLMResponse) -> None:
        super().__init__("a dropped request's answer")
        self.response = response


async def _paid(call: Awaitable[LLMResponse]) -> LLMResponse:
    """``await call``, except that a cancellation once the request is sent lets it finish:
    the answer is paid for whether or not a chain still wants it, so it is kept
    (``_Dropped``) rather than thrown away (the sweep waits for these at its end)."""
    task = asyncio.ensure_future(call)
    try:
        return await asyncio.shield(task)
    except asyncio.CancelledError:
        try:
            response = await task
        except Exception:  # the call failed after all: nothing was answered, nothing kept
            raise asyncio.CancelledError from None
        raise _Dropped(response) from None
