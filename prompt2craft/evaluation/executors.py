"""Where a sweep's work runs: judging on processes, threads, an Executor or Dask; prompts."""

from __future__ import annotations

import asyncio
import concurrent.futures
import functools
import os
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

from prompt2craft.errors import ConfigurationError

if TYPE_CHECKING:
    from prompt2craft.model.category import Category
    from prompt2craft.stages.judge import Judge

T = TypeVar("T")


def _executor(
    executor: Any, workers: int | None
) -> tuple[concurrent.futures.Executor, Callable[[], None]]:
    """The executor to judge on, and what closes it after the sweep (nothing for the caller's
    own executor; only a standard library pool takes ``cancel_futures``).

    Args:
        executor: ``"local"`` (a spawn-context process pool; also None, ``"process"``,
            ``"processes"``), ``"thread"``, ``"dask"`` (a ``LocalCluster``), ``"dask:ADDRESS"``
            (a running scheduler), or a ``concurrent.futures.Executor``.
        workers: Processes/threads of a local executor (default: CPU count, at most 8).

    Raises:
        ConfigurationError: an unknown executor, or Dask asked for but not installed.
    """
    count = workers or min(os.cpu_count() or 1, 8)
    if isinstance(executor, concurrent.futures.Executor):
        warm_up()  # it may run the stages on threads of this process
        return executor, lambda: None
    pool: concurrent.futures.Executor
    if executor in (None, "local", "process", "processes"):
        import multiprocessing

        context = multiprocessing.get_context("spawn")  # never fork a process with threads
        pool = concurrent.futures.ProcessPoolExecutor(
            count,
            mp_context=context,
            initializer=watch_parent,  # a worker ends when the sweep's process dies (kill -9)
            initargs=(os.getpid(),),
        )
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


PARENT_POLL_S = 0.5
"""How often a local worker checks that the sweep's process is still alive (seconds)."""


def watch_parent(parent: int) -> None:
    """Run in each local worker: end it (``os._exit``) as soon as the process that started it
    (``parent``, the sweep) is gone, even when that one was killed with ``kill -9`` and never
    shut its pool down. A daemon thread polls ``os.getppid()`` every ``PARENT_POLL_S``: the
    worker is re-parented when its parent dies. (``PR_SET_PDEATHSIG`` is not used: it fires when
    the *thread* that started the worker ends, which may be a short-lived one.) With no worker
    left, the multiprocessing resource tracker sees the end of its pipe and exits too."""
    import threading

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    if os.getppid() != parent:  # the parent died while this worker was starting
        os._exit(1)
    threading.Thread(target=watch, name="prompt2craft-parent-watch", daemon=True).start()


def warm_up() -> None:
    """Import the stages' engines on this thread (lazy imports race when threads judge first):
    only what judging uses (coal, manifold3d, mujoco and the stages; not trimesh, Pillow or
    litellm: tests/evaluation/test_worker_imports.py)."""
    import coal  # noqa: F401
    import manifold3d  # noqa: F401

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


def _critic_job(
    critic: Any,
    rounds: int,
    attempt: Any,
    judge: Judge,
    seed: int,
    image: str,
    category: Category,
) -> str:
    """Run on the executor: an offline critic's rounds on one passing attempt, as JSON
    (``{"attempts": [...], "rounds": [...]}``: the kept changes and every round)."""
    import json

    from prompt2craft.pipeline.critics import critique

    kept, records = critique(
        critic,
        rounds,
        attempt,
        judge=judge,
        seed=seed,
        image=image,
        category=category,
    )
    return json.dumps(
        {
            "attempts": [a.model_dump(mode="json", exclude={"messages"}) for a in kept],
            "rounds": [r.model_dump(mode="json") for r in records],
        }
    )


PROMPT_THREADS = 2
"""Threads that build prompts, in the order asked (first come, first built): the first rows'
prompts are ready first, so the first requests leave soon after a sweep starts (the loop's
default executor ran up to 6 at once, each slowed by the others, so the first request waited
for about as long as the first 16 prompts took)."""

_BUILDER: dict[int, concurrent.futures.ThreadPoolExecutor] = {}  # per pid: a fork has no threads


def _prompt_builder() -> concurrent.futures.ThreadPoolExecutor:
    builder = _BUILDER.get(os.getpid())
    if builder is None:
        builder = concurrent.futures.ThreadPoolExecutor(
            PROMPT_THREADS, thread_name_prefix="p2c-prompt"
        )
        _BUILDER.clear()
        _BUILDER[os.getpid()] = builder
    return builder


def off_the_loop(build: Callable[[], T], *, first: bool) -> asyncio.Future[T]:
    """``build()`` (a prompt: image decoding and encoding) on a thread, off the event loop
    (``PROMPT_THREADS`` of them, in the order asked).

    The ``first`` one runs on the loop's thread, after importing Pillow and every image plugin
    there: lazy imports in threads are not safe, and it fills the prompt caches. An error is
    raised to whoever awaits the future.
    """
    if not first:
        loop = asyncio.get_running_loop()
        return asyncio.ensure_future(loop.run_in_executor(_prompt_builder(), build))
    from PIL import Image, ImageOps  # noqa: F401

    Image.init()
    future: asyncio.Future[T] = asyncio.get_running_loop().create_future()
    try:
        future.set_result(build())
    except Exception as error:  # raised to the trial that awaits it
        future.set_exception(error)
    return future
