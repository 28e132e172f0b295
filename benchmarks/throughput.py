"""Validation throughput of the sweep's executors: crafts judged per second, per worker.

The work is what a sweep sends to its executor: ``_judge_job(judge, answer, seed)`` for each
answer (the pickled ``Judge`` travels with every task, the verdict comes back as JSON). The
answers are the offline planner's at temperature 0.8 for the eight categories (seeded, so each
run judges the same crafts: some pass, some fail in format, position or physics). Baseline,
measured in the same run: the same jobs called one after another in this process. Every pool is
started and warmed up (each worker imports the engines and judges one craft) before timing, so
the figures are steady-state throughput; the start-up is printed apart.

    python benchmarks/throughput.py [--crafts 96] [--workers 2] [--executors serial,process,dask]

Per-worker efficiency = (crafts/s of the executor / workers) / (crafts/s of the baseline):
1.0 means the executor adds nothing per craft; on a machine with fewer free cores than workers
it falls accordingly. The serial baseline is CPU time (``time.process_time``), the best of
``--repeat`` runs: a wall-time median on a busy 2-core box is noisy enough to put a worker above
the serial rate.

First, the cost of judging with physics: the eight templates (every one passes its function
test), judged ``--repeat`` times each with seeds 0, 1, ..., as crafts judged per CPU-second
(best of the repeats), against the same run with the per-step loop of issue 22's
``FunctionTest.step_through`` put back (target: >= 30 crafts per CPU-second).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import multiprocessing
import os
import statistics
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from timing import run_recorded

import prompt2craft as p2c
from prompt2craft.evaluation.executors import _judge_job, warm_up
from prompt2craft.llm.offline.planner import TemplatePlanner

Job = tuple[Any, str, int]


def jobs(count: int) -> list[Job]:
    """``count`` (judge, answer, seed) triples over the eight categories, seeded."""
    categories = sorted(p2c.categories.names())
    pipe = p2c.Pipeline({"type": "offline", "temperature": 0.8})
    judges = {name: pipe.judge_for(name) for name in categories}
    planner = TemplatePlanner(temperature=0.8)
    made = []
    for index in range(count):
        category = categories[index % len(categories)]
        prompt = p2c.build_prompt(category)
        request = prompt.to_request(seed=index).model_copy(update={"sample": index})
        made.append((judges[category], planner.complete(request).text, index))
    return made


def run_serial(work: list[Job]) -> float:
    """CPU seconds of judging ``work`` one after another in this process."""
    start = time.process_time()
    for judge, answer, seed in work:
        _judge_job(judge, answer, seed)
    return time.process_time() - start


def _per_step(self, sim, rng, total, *, every, changes=(), stop=None):  # type: ignore[no-untyped-def]
    """``FunctionTest.step_through`` before issue 22: every step through Python."""
    for _ in range(total):
        self.before_step(sim, rng)
        sim.step()
        self.after_step(sim)
        if stop is not None and stop():
            return


def template_rates(repeat: int) -> None:
    """Crafts judged per CPU-second over the eight templates, now and with the per-step loop."""
    from prompt2craft.stages.physics.functions.base import FunctionTest

    pipe = p2c.Pipeline({"type": "offline"})
    work = [
        (pipe.judge_for(name), p2c.get_category(name).template_json(), seed)
        for seed in range(2)
        for name in sorted(p2c.categories.names())
    ]
    assert all(judge(answer, seed=seed).ok for judge, answer, seed in work)
    fast_loop = FunctionTest.step_through
    rates = {}
    for label, loop in (("per-step loop (before)", _per_step), ("step_through (now)", fast_loop)):
        FunctionTest.step_through = loop  # type: ignore[method-assign]
        try:
            best = min(run_serial(work) for _ in range(repeat))
        finally:
            FunctionTest.step_through = fast_loop  # type: ignore[method-assign]
        rates[label] = len(work) / best
        print(f"templates, {label}: {len(work)} crafts in {best:.3f} CPU-s, "
              f"{rates[label]:.1f} crafts per CPU-second")  # fmt: skip
    now, before = rates["step_through (now)"], rates["per-step loop (before)"]
    status = "ok" if now >= 30 else "MISSED"
    print(f"target >= 30 crafts per CPU-second with physics: {now:.1f} ({now / before:.2f}x the "
          f"per-step loop), {status}\n")  # fmt: skip


def run_pool(pool: concurrent.futures.Executor, work: list[Job]) -> float:
    start = time.perf_counter()
    futures = [pool.submit(_judge_job, *job) for job in work]
    for future in futures:
        future.result()
    return time.perf_counter() - start


@contextmanager
def process_pool(workers: int) -> Iterator[concurrent.futures.Executor]:
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(workers, mp_context=context) as pool:
        yield pool


@contextmanager
def dask_pool(workers: int) -> Iterator[concurrent.futures.Executor]:
    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client.get_executor()


POOLS: dict[str, Callable[[int], Any]] = {"process": process_pool, "dask": dask_pool}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--crafts", type=int, default=96)
    parser.add_argument("--workers", type=int, default=min(os.cpu_count() or 1, 8))
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--executors", default="serial,process,dask")
    args = parser.parse_args()
    names = [name.strip() for name in args.executors.split(",") if name.strip()]
    warm_up()
    template_rates(args.repeat)
    work = jobs(args.crafts)
    passing = sum(judge(answer, seed=seed).ok for judge, answer, seed in work)
    print(
        f"{len(work)} crafts ({passing} pass every stage), "
        f"{args.workers} workers, {os.cpu_count()} CPUs, median of {args.repeat}"
    )
    serial = min(run_serial(work) for _ in range(args.repeat))
    base_rate = len(work) / serial
    print(f"serial (baseline, best CPU time of {args.repeat}): {serial:.2f} s, "
          f"{base_rate:.1f} crafts/s")  # fmt: skip
    for name in names:
        if name == "serial":
            continue
        start = time.perf_counter()
        with POOLS[name](args.workers) as pool:
            run_pool(pool, work[: args.workers * 2])  # every worker imports and judges once
            started = time.perf_counter() - start
            wall = statistics.median(run_pool(pool, work) for _ in range(args.repeat))
        rate = len(work) / wall
        per_worker = rate / args.workers
        print(
            f"{name}: start-up {started:.1f} s; {wall:.2f} s, {rate:.1f} crafts/s, "
            f"{per_worker:.1f} per worker, speed-up {rate / base_rate:.2f}x, "
            f"per-worker efficiency {per_worker / base_rate:.2f}"
        )


if __name__ == "__main__":
    run_recorded(main)
