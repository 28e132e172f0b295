"""Benchmark the physics function tests: wall time per test per template, and our overhead.

Baselines, measured in the same run:
- ``bare``: a bare ``mujoco.mj_step`` loop over the same compiled model (the test's own, with its
  pegs and drivers) for the same number of steps, nothing applied: the craft stands still, so
  MuJoCo itself does less work than under the test's pushes;
- ``steps``: the time spent inside ``mj_step`` during our own run (same trajectory).
``loop`` is the test's run (its hooks and every step, ``FunctionResult.loop_s``); ``overhead`` =
loop / bare and ``own`` = loop / steps: the cost of the hooks and the shared failure checks.
Model building (``build``) and the rest of a run (``run`` = the whole call) are shown apart.

Run: python benchmarks/physics.py [--repeat N]
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import time
from collections.abc import Iterator

import prompt2craft as p2c
from prompt2craft.physics.model import build_model
from prompt2craft.physics.simulation import Simulation
from prompt2craft.physics.stage import run_function_test


def bare_loop_s(category: str, steps: int) -> float:
    """Seconds of a bare loop of ``steps`` steps over the function test's own model."""
    import mujoco

    test = p2c.function_tests.build(p2c.get_category(category).function)
    assembly = p2c.place(p2c.get_category(category).template).assembly
    craft = build_model(assembly, customize=test.customize)
    data = craft.make_data()
    Simulation(craft, data)  # same initial state as a real run
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(craft.model, data)
    return time.perf_counter() - start


@contextlib.contextmanager
def timed_steps() -> Iterator[list[float]]:
    """Time every ``mujoco.mj_step`` call made inside the block (seconds, summed)."""
    import mujoco

    original, spent = mujoco.mj_step, [0.0]

    def step(model: object, data: object) -> None:
        start = time.perf_counter()
        original(model, data)
        spent[0] += time.perf_counter() - start

    mujoco.mj_step = step
    try:
        yield spent
    finally:
        mujoco.mj_step = original


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    warm = p2c.place(p2c.get_category("hammer").template).assembly
    run_function_test("hit", warm)  # imports and first compile outside the timings
    print(f"median of {args.repeat} runs; times in seconds")
    print(
        f"{'template':<11} {'test':<8} {'free':>4} {'steps':>5} {'run':>6} {'build':>6} "
        f"{'loop':>6} {'bare':>6} {'steps':>6} {'overhead':>8} {'own':>5}  verdict"
    )
    for name in p2c.categories.names():
        category = p2c.get_category(name)
        assembly = p2c.place(category.template).assembly
        free = len(assembly.groups(fixed_only=True)) > 1
        runs, builds, loops, bares, inside = [], [], [], [], []
        for _ in range(args.repeat):
            result = run_function_test(category.function, assembly)
            with timed_steps() as spent:  # a second run: the wrapper would slow the first
                run_function_test(category.function, assembly)
            runs.append(result.wall_s)
            builds.append(result.build_s)
            loops.append(result.loop_s)
            inside.append(spent[0])
            bares.append(bare_loop_s(name, result.measurements["steps"]))
        run, build, loop, bare, steps = (
            statistics.median(v) for v in (runs, builds, loops, bares, inside)
        )
        print(
            f"{name:<11} {category.function:<8} {'yes' if free else 'no':>4} "
            f"{result.measurements['steps']:>5} {run:>6.3f} {build:>6.3f} {loop:>6.3f} "
            f"{bare:>6.3f} {steps:>6.3f} {loop / bare:>8.2f} {loop / steps:>5.2f}  "
            f"{'pass' if result.ok else result.report.codes}"
        )
    print("targets: run < 0.5 s without interlocked free parts, < 1 s with; overhead <= 1.5")


if __name__ == "__main__":
    main()
