"""Sweeps: every pipeline (strategy) over every image of a dataset, logged and resumable.

``sweep(pipelines, dataset, out=RUN_DIR)`` runs one *trial* per (pipeline, image, draw): the
pipeline's strategy object drives the chain of attempts exactly as ``Pipeline.run`` does
(``strategy.next_prompt(history)`` with ``Turn(prompt, answer, verdict)``), but the driver owns
the loop so that

- LLM calls of all trials run concurrently in one asyncio loop (``concurrency`` in flight,
  optional ``rate_limit`` per second);
- the stages run on an executor: local processes by default, threads, any
  ``concurrent.futures.Executor`` or Dask's distributed client (``executor="dask[:ADDRESS]"``);
- an attempt is keyed by what was sent (pipeline settings other than the strategy, image,
  draw, attempt index and a digest of the messages), so a request that several pipelines
  make is requested and judged once: the first attempt of every strategy, the re-prompts that
  ``resample`` and ``repair+resample`` send after a failed repair, the feedback that
  ``feedback_presim`` and ``feedback`` send after a failure before physics;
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
  the ``InternalError`` (every record is kept).
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import functools
import hashlib
import json
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from prompt2craft.errors import (
    ConfigurationError,
    InternalError,
    LLMError,
    RunLogError,
    SweepAborted,
)
from prompt2craft.evaluation.dataset import Dataset, Sample, load_dataset
from prompt2craft.evaluation.runlog import FORMAT, RunLog, latest, read_records

if TYPE_CHECKING:
    from prompt2craft.model.verdict import Verdict
    from prompt2craft.pipeline.pipeline import Pipeline
    from prompt2craft.pipeline.repair import RepairResult
    from prompt2craft.prompt.build import Prompt
    from prompt2craft.stages.judge import Judge

PAPER_STRATEGIES = ("none", "resample", "feedback_presim", "feedback")
"""The paper's four strategies, in the order of Table I's columns."""

# settings that do not change what one request gets or how it is judged
_CHAIN_SETTINGS = ("strategy", "samples", "select", "concurrency", "cache")


@dataclass
class SweepResult:
    """What one call of ``sweep`` did.

    Attributes:
        out: The run folder.
        trials: Trials of the sweep (pipelines x images x draws).
        ok: Trials that ended with a craft passing every stage.
        errors: Trials that ended with an ``LLMError``.
        internal_errors: Trials that ended with an ``InternalError`` (status ``error``): not
            judged, so neither a success nor a failure; a resumed sweep judges them again.
        requested: LLM requests made by this call.
        reused: Attempts and repair searches taken from the run log (an earlier call).
        shared: Attempts and repair searches shared between pipelines (the same request).
        repaired: Trials that ended with a craft from a repair search.
        wall_s: Wall time of this call (s).
    """

    out: Path
    trials: int = 0
    ok: int = 0
    errors: int = 0
    internal_errors: int = 0
    requested: int = 0
    reused: int = 0
    shared: int = 0
    repaired: int = 0
    wall_s: float = 0.0
    names: list[str] = field(default_factory=list)

    def __str__(self) -> str:
        repaired = f", {self.repaired} by repair" if self.repaired else ""
        internal = (
            f", {self.internal_errors} internal errors (prompt2craft's, not judged)"
            if self.internal_errors
            else ""
        )
        return (
            f"{self.ok}/{self.trials} trials ok{repaired} ({self.errors} LLM errors{internal}) "
            f"over {', '.join(self.names)}; {self.requested} requests, {self.reused} reused "
            f"from the log, {self.shared} shared; {self.wall_s:.1f} s -> {self.out}"
        )


def strategy_name(pipe: Pipeline) -> str:
    """A pipeline's short name in tables: its strategy's type without the version, and a
    composed strategy's ``then`` after a ``+`` (``repair+resample``)."""
    from prompt2craft.registry import to_config

    return _spec_name(to_config(pipe.strategy))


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


def trial_seed(seed: int, sample: Sample) -> int:
    """The seed of every trial of ``sample``: the sweep's seed plus a number from its id."""
    digest = hashlib.sha256(sample.id.encode("utf-8")).hexdigest()
    return (seed + int(digest[:7], 16)) % 2**31


def sweep(
    pipelines: Pipeline | Sequence[Pipeline] | Mapping[str, Pipeline],
    dataset: Dataset | str | os.PathLike[str],
    *,
    out: str | os.PathLike[str],
    samples: int = 1,
    seed: int = 0,
    concurrency: int = 8,
    rate_limit: float | None = None,
    executor: str | concurrent.futures.Executor | None = "local",
    workers: int | None = None,
    progress: bool | None = None,
    max_error_rate: float = 0.5,
    error_window: int = 20,
    on_trial: Callable[[dict[str, Any]], None] | None = None,
) -> SweepResult:
    """Run every pipeline over every image of ``dataset``; log everything under ``out``.

    Args:
        pipelines: One pipeline, a list (named by strategy: ``none``, ``resample``, …) or a
            dict name -> pipeline. Their ``samples``/``select`` settings are not used: see
            ``samples``.
        dataset: A ``Dataset`` or a manifest / folder (``load_dataset``).
        out: The run folder (created; its ``run.jsonl`` is the log). Starting a sweep on a
            folder that holds a log of the same sweep resumes it; a different sweep is an error.
        samples: Independent draws per image (each a trial of its own, with its ``sample``
            index in the requests).
        seed: The sweep's seed; each image's trials use ``trial_seed(seed, sample)``.
        concurrency: LLM requests in flight at once.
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

    Returns:
        A ``SweepResult``; tables come from ``report(out)``.

    Raises:
        ConfigurationError: a pipeline without a config (live objects), duplicate names, a log
            of another sweep in ``out``, a bad dataset.
        SweepAborted: the error threshold was crossed (the log keeps every record).
        InternalError: the threshold was crossed by trials that prompt2craft could not judge
            (below it they are recorded with status ``error`` and the sweep goes on).
    """
    named = _named(pipelines)
    data = load_dataset(dataset)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ConfigurationError(f"samples must be a whole number >= 1, got {samples!r}")
    if isinstance(concurrency, bool) or not isinstance(concurrency, int) or concurrency < 1:
        raise ConfigurationError(f"concurrency must be a whole number >= 1, got {concurrency!r}")
    driver = _Driver(
        named,
        data,
        Path(out),
        samples=samples,
        seed=seed,
        concurrency=concurrency,
        rate_limit=rate_limit,
        progress=progress,
        max_error_rate=max_error_rate,
        error_window=error_window,
        on_trial=on_trial,
    )
    from prompt2craft.pipeline.pipeline import run_coroutine

    pool, close = _executor(executor, workers)
    try:
        driver.executor = pool
        return run_coroutine(driver.run())
    finally:
        close()


def _named(pipelines: Any) -> dict[str, Pipeline]:
    from prompt2craft.pipeline.pipeline import Pipeline

    if isinstance(pipelines, Pipeline):
        pipelines = [pipelines]
    if isinstance(pipelines, Mapping):
        named = dict(pipelines)
    else:
        named = {}
        for pipe in pipelines:
            name = strategy_name(pipe)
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
    return named


def _executor(
    executor: Any, workers: int | None
) -> tuple[concurrent.futures.Executor, Callable[[], None]]:
    """The executor to judge on, and what closes it after the sweep (nothing for the caller's
    own executor; only a standard library pool takes ``cancel_futures``)."""
    count = workers or min(os.cpu_count() or 1, 8)
    if isinstance(executor, concurrent.futures.Executor):
        warm_up()  # it may run the stages on threads of this process
        return executor, lambda: None
    pool: concurrent.futures.Executor
    if executor in (None, "local", "process", "processes"):
        import multiprocessing

        context = multiprocessing.get_context("spawn")  # never fork a process with threads
        pool = concurrent.futures.ProcessPoolExecutor(count, mp_context=context)
        return pool, functools.partial(pool.shutdown, wait=True, cancel_futures=True)
    if executor in ("thread", "threads"):
        warm_up()
        pool = concurrent.futures.ThreadPoolExecutor(count)
        return pool, functools.partial(pool.shutdown, wait=True, cancel_futures=True)
    if isinstance(executor, str) and (executor == "dask" or executor.startswith("dask:")):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise ConfigurationError(
                'the dask executor needs dask: pip install "prompt2craft[dask]"'
            ) from None
        address = executor.partition(":")[2]
        if address:
            client = Client(address)
            cluster = None
        else:
            cluster = LocalCluster(n_workers=count, threads_per_worker=1, processes=True)
            client = Client(cluster)

        pool = client.get_executor()

        def close() -> None:  # distributed's ClientExecutor.shutdown takes no cancel_futures
            pool.shutdown(wait=True)
            client.close()
            if cluster is not None:
                cluster.close()

        return pool, close
    raise ConfigurationError(
        f"unknown executor {executor!r}: use local, thread, dask, dask:ADDRESS or an Executor"
    )


def warm_up() -> None:
    """Import the stages' engines on this thread (lazy imports race when threads judge first)."""
    import coal  # noqa: F401
    import manifold3d  # noqa: F401
    import trimesh  # noqa: F401

    import prompt2craft.stages.format.parse
    import prompt2craft.stages.physics.stage
    import prompt2craft.stages.position.stage  # noqa: F401
    from prompt2craft.stages.physics.mujoco_import import import_mujoco

    import_mujoco()


def _judge_job(judge: Judge, answer: str, seed: int) -> tuple[str, float]:
    """Run on the executor: judge one answer, return the verdict as JSON and the time taken."""
    start = time.perf_counter()
    verdict = judge(answer, seed=seed)
    return verdict.model_dump_json(), time.perf_counter() - start


def _repair_job(judge: Judge, answer: str, seed: int, options: dict[str, Any]) -> str:
    """Run on the executor: the repair search of one failed answer, as JSON."""
    from prompt2craft.pipeline.repair import repair

    return repair(answer, judge=judge, seed=seed, **options).model_dump_json()


def _digest(value: Any) -> str:
    text = json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:12]


class _Driver:
    def __init__(
        self,
        named: dict[str, Pipeline],
        data: Dataset,
        out: Path,
        **options: Any,
    ) -> None:
        self.named = named
        self.data = data
        self.out = out
        self.samples: int = options["samples"]
        self.seed: int = options["seed"]
        self.concurrency: int = options["concurrency"]
        self.rate_limit: float | None = options["rate_limit"]
        self.progress = options["progress"]
        self.max_error_rate: float = options["max_error_rate"]
        self.error_window: int = options["error_window"]
        self.on_trial = options["on_trial"]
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
            shared = {k: v for k, v in config.items() if k not in _CHAIN_SETTINGS}
            self.groups[name] = _digest(shared)
        self.judges: dict[tuple[str, str, str | None], Judge] = {}
        self.prompts: dict[tuple[str, str], asyncio.Future[Prompt]] = {}
        self.inflight: dict[str, asyncio.Task[dict[str, Any]]] = {}
        self.repairs: dict[str, dict[str, Any]] = {}
        self.verdicts: dict[str, Any] = {}
        self.result = SweepResult(out=out, names=list(named))
        self._next_start = 0.0

    # ------------------------------------------------------------------ the log

    def _header(self) -> dict[str, Any]:
        return {
            "type": "sweep",
            "format": FORMAT,
            "pipelines": self.configs,
            "names": list(self.named),
            "groups": self.groups,
            "dataset": {
                "source": str(self.data.source) if self.data.source else None,
                "samples": self.data.to_records(),
            },
            "draws": self.samples,
            "seed": self.seed,
            "strategies": {n: self.configs[n].get("strategy") for n in self.named},
        }

    def _open_log(self) -> RunLog:
        from prompt2craft.pipeline.result import check_folder

        check_folder(self.out)
        self.out.mkdir(exist_ok=True)
        header = self._header()
        log = RunLog(self.out)
        try:
            records = read_records(self.out)
        except RunLogError:
            records = []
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
        self.repairs = latest(records, "repair")
        self.trials = {
            k: r for k, r in latest(records, "trial").items() if r.get("status") != "error"
        }
        self.logged = set(self.attempts) | set(self.repairs)  # from earlier calls
        log.session()
        return log

    # ------------------------------------------------------------------ running

    async def run(self) -> SweepResult:
        start = time.perf_counter()
        self.log = self._open_log()
        self.gate = asyncio.Semaphore(self.concurrency)
        self.rate_lock = asyncio.Lock()
        self.finished = 0
        self.failed_llm = 0
        self.failed_internal = 0
        jobs = [
            (name, sample, draw)
            for sample in self.data
            for draw in range(self.samples)
            for name in self.named
        ]
        self.result.trials = len(jobs)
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
        finally:
            if bar is not None:
                bar.close()
            self.log.close()
        self.result.wall_s = time.perf_counter() - start
        return self.result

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
        self.finished += 1
        self.result.ok += bool(record["ok"])
        self.result.repaired += record.get("source") == "repair"
        if record["status"] == "llm_error":
            self.result.errors += 1
            self.failed_llm += 1
        if record["status"] == "error":
            self.result.internal_errors += 1
            self.failed_internal += 1
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(ok=self.result.ok, errors=self.result.errors, refresh=False)
        if (
            self.failed_llm
            and self.finished >= min(self.error_window, self.result.trials)
            and self.failed_llm > self.max_error_rate * self.finished
        ):
            raise SweepAborted(
                f"{self.failed_llm} of the first {self.finished} trials failed with an LLM "
                f"error (more than {self.max_error_rate:.0%}); the sweep stopped. Last error: "
                f"{record.get('error')}. Fix the provider and run the same command to resume."
            )
        if (
            self.failed_internal
            and self.finished >= min(self.error_window, self.result.trials)
            and self.failed_internal > self.max_error_rate * self.finished
        ):
            last = record.get("error") or {}
            raise InternalError(
                f"{self.failed_internal} of the first {self.finished} trials ended in an "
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
        key = (self.groups[name], sample.id)
        pending = self.prompts.get(key)
        if pending is None:
            pending = self._build(name, sample, judge)
            self.prompts[key] = pending
        return await asyncio.shield(pending)

    def _build(self, name: str, sample: Sample, judge: Judge) -> asyncio.Future[Prompt]:
        """Build a sample's prompt (image decoding and encoding) on a thread, off the loop.

        The first one is built on the loop's thread, after importing Pillow and every image
        plugin there: lazy imports in threads are not safe, and it fills the prompt caches.
        """
        from prompt2craft.model.category import get_category
        from prompt2craft.prompt.build import build_prompt

        pipe = self.named[name]
        category = get_category(sample.category)
        build = functools.partial(
            build_prompt,
            category,
            sample.image,
            scene=pipe.scene,
            function=sample.function or category.function,
            templates=pipe.prompts,
            max_side_px=pipe.max_image_side_px,
            function_description=judge.describe_function(),  # on the loop: may build a test
        )
        if self.prompts:
            return asyncio.ensure_future(asyncio.to_thread(build))
        from PIL import Image, ImageOps  # noqa: F401

        Image.init()
        future: asyncio.Future[Prompt] = asyncio.get_running_loop().create_future()
        try:
            future.set_result(build())
        except Exception as error:  # raised to the trial that awaits it
            future.set_exception(error)
        return future

    async def _trial(self, name: str, sample: Sample, draw: int) -> dict[str, Any]:
        from prompt2craft.model.verdict import Verdict
        from prompt2craft.pipeline.strategies import Turn

        tkey = f"{name}:{sample.id}:{draw}"
        done = self.trials.get(tkey)
        if done is not None:
            return done
        pipe = self.named[name]
        repair_options = getattr(pipe.strategy, "repair_options", None)
        seed = trial_seed(self.seed, sample)
        judge = self._judge(name, sample)
        current = await self._prompt(name, sample, judge)
        history: list[Turn] = []
        keys: list[str] = []
        repairs: list[str] = []
        status, error, source = "failed", None, "llm"
        while True:
            digest = _digest([current.messages, current.template])
            akey = f"{self.groups[name]}:{sample.id}:{draw}:{current.attempt}:{digest}"
            record = await self._once(
                akey,
                self.attempts,
                functools.partial(self._request, akey, name, sample, draw, seed, current, judge),
            )
            keys.append(akey)
            if "error" in record:
                status, error = "llm_error", record["error"]
                break
            if "internal_error" in record:  # not judged: no verdict, nothing for the strategy
                status, error = "error", record["internal_error"]
                break
            verdict = self.verdicts.get(akey)
            if verdict is None:
                verdict = Verdict.model_validate(record["verdict"])
                self.verdicts[akey] = verdict
            if verdict.ok:
                status = "ok"
                break
            answer = record["response"]["text"]
            searched = None
            if callable(repair_options) and verdict.plan is not None:
                options = repair_options()
                rkey = f"{akey}:repair:{_digest(options)}"
                repaired = await self._once(
                    rkey,
                    self.repairs,
                    functools.partial(self._repair, rkey, record, answer, seed, judge, options),
                )
                repairs.append(rkey)
                if "internal_error" in repaired:  # the search could not judge a candidate
                    status, error = "error", repaired["internal_error"]
                    break
                searched = _searched(repaired, verdict)
                if searched.ok:
                    keys.append(rkey)
                    status, source = "ok", "repair"
                    break
            history.append(Turn(current, answer, verdict, searched))
            following = pipe.strategy.next_prompt(history)
            if following is None:
                break
            current = following
        trial = {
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
            "attempts": keys,
        }
        if callable(repair_options):
            trial["repairs"] = repairs
        if error is not None:
            trial["error"] = error
        self.log.write(trial)
        self.trials[tkey] = trial
        if self.on_trial is not None:
            self.on_trial(trial)
        return trial

    async def _once(
        self,
        key: str,
        done: dict[str, dict[str, Any]],
        make: Callable[[], Any],
    ) -> dict[str, Any]:
        """The record of ``key``: from the log, from the task already making it, or made now."""
        record = done.get(key)
        if record is not None:
            if key in self.logged:
                self.result.reused += 1
            else:
                self.result.shared += 1
            return record
        task = self.inflight.get(key)
        if task is not None:
            self.result.shared += 1
            return await asyncio.shield(task)
        task = asyncio.create_task(make())
        self.inflight[key] = task
        try:
            return await asyncio.shield(task)
        finally:
            if task.done():
                self.inflight.pop(key, None)

    async def _request(
        self,
        akey: str,
        name: str,
        sample: Sample,
        draw: int,
        seed: int,
        prompt: Prompt,
        judge: Judge,
    ) -> dict[str, Any]:
        from prompt2craft.pipeline.result import redact_messages

        request = prompt.to_request(seed=seed).model_copy(update={"sample": draw})
        record: dict[str, Any] = {
            "type": "attempt",
            "key": akey,
            "sample": sample.id,
            "category": sample.category,
            "function": sample.function,
            "draw": draw,
            "chain": "first" if prompt.attempt == 0 else name,
            "index": prompt.attempt,
            "feedback_given": prompt.feedback_given,
            "seed": seed,
            "messages": redact_messages(prompt.messages),
        }
        earlier = self.unjudged.pop(akey, None)
        if earlier is not None:  # an earlier call got the answer but could not judge it
            from prompt2craft.model.exchange import LLMResponse

            response = LLMResponse.model_validate(earlier["response"])
            self.result.reused += 1
        else:
            try:
                async with self.gate:
                    await self._pace()
                    response = await self.named[name].acomplete(request)
            except LLMError as error:
                status = getattr(error, "status", None) or getattr(error, "status_code", None)
                record["error"] = {
                    "type": type(error).__name__,
                    "message": str(error),
                    "status": status,
                }
                self.log.write(record)
                self.attempts[akey] = record  # this call reuses it; a resumed sweep asks again
                return record
            self.result.requested += 1
        record["response"] = response.model_dump(mode="json")
        verdict = judge.llm_failure(response)
        if verdict is not None:
            record["verdict"] = verdict.model_dump(mode="json")
            record["judge_s"] = 0.0
            self.verdicts[akey] = verdict
        else:
            loop = asyncio.get_running_loop()
            try:
                text, judge_s = await loop.run_in_executor(
                    self.executor, _judge_job, judge, response.text, seed
                )
            except InternalError as error:  # the answer is kept, the verdict is missing
                record["internal_error"] = _internal_record(error)
            else:
                record["verdict"] = json.loads(text)
                record["judge_s"] = judge_s
        self.log.write(record)
        self.attempts[akey] = record
        return record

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
                self.executor, _repair_job, judge, answer, seed, options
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
    """What the log keeps of an ``InternalError``: type, message and component."""
    return {
        "type": type(error).__name__,
        "message": str(error),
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
    strategies: Sequence[str] = (),
    **options: Any,
) -> SweepResult:
    """``sweep`` with pipelines made from a config file and the backend options (the CLI's
    ``evaluate``): one pipeline per strategy (default: the paper's four); the backend options mean
    what they mean for ``generate`` (``llm.spec.backend_spec``); ``options`` go to ``sweep``."""
    from prompt2craft.llm.spec import backend_spec
    from prompt2craft.pipeline.pipeline import Pipeline

    if config is not None and llm is not None:
        raise ConfigurationError("give either --config FILE or --llm MODEL, not both")
    base = Pipeline.from_config(config) if config is not None else Pipeline()
    spec = backend_spec(
        llm=llm,
        backend=backend,
        responses=responses,
        api_base=api_base,
        api_key_env=api_key_env,
        reasoning_effort=reasoning_effort,
        temperature=temperature,
        configured=base.to_config()["backend"],
    )
    if spec is not None:
        base = base.replace(backend=spec)
    names = list(strategies) or list(PAPER_STRATEGIES)
    return sweep([base.replace(strategy=name) for name in names], dataset, out=out, **options)
