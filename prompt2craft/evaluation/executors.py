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


def off_the_loop(build: Callable[[], T], *, first: bool) -> asyncio.Future[T]:
    """``build()`` (a prompt: image decoding and encoding) on a thread, off the event loop.

    The ``first`` one runs on the loop's thread, after importing Pillow and every image plugin
    there: lazy imports in threads are not safe, and it fills the prompt caches. An error is
    raised to whoever awaits the future.
    """
    if not first:
        return asyncio.ensure_future(asyncio.to_thread(build))
    from PIL import Image, ImageOps  # noqa: F401

    Image.init()
    future: asyncio.Future[T] = asyncio.get_running_loop().create_future()
    try:
        future.set_result(build())
    except Exception as error:  # raised to the trial that awaits it
        future.set_exception(error)
    return future
