"""Benchmark the physics function tests: wall time per test per template, and our overhead.

Baselines, measured in the same run:
- ``bare``: a bare ``mujoco.mj_step`` loop over the same compiled model (the test's own, with its
  pegs and drivers) for the same number of steps, nothing applied: the craft stands still, so
  MuJoCo itself does less work than under the test's pushes;
- ``steps``: the time spent inside ``mj_step`` during our own run (same trajectory).
``overhead`` = our loop / bare; ``own`` = our loop / steps: the cost of the test's hooks and the
shared failure checks on the same motion. Model building is reported separately.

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
from prompt2craft.physics.simulation import Simulation, run_function_test


def bare_loop_s(category: str, steps: int) -> tuple[float, float]:
    """(build s, bare loop s) for the function test's own model and ``steps`` steps."""
    import copy

    import mujoco

    test = copy.copy(p2c.function_tests.get(p2c.get_category(category).function))
    assembly = p2c.place(p2c.get_category(category).template).assembly
    start = time.perf_counter()
    craft = build_model(assembly, customize=test.customize)
    built = time.perf_counter() - start
    data = craft.make_data()
    Simulation(craft, data)  # same initial state as a real run
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(craft.model, data)
    return built, time.perf_counter() - start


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
        runs, builds, bares, inside = [], [], [], []
        for _ in range(args.repeat):
            with timed_steps() as spent:
                result = run_function_test(category.function, assembly)
            runs.append(result.wall_s)
            inside.append(spent[0])
            built, bare = bare_loop_s(name, result.measurements["steps"])
            builds.append(built)
            bares.append(bare)
        run, build, bare, steps = (statistics.median(v) for v in (runs, builds, bares, inside))
        loop = run - build
        print(
            f"{name:<11} {category.function:<8} {'yes' if free else 'no':>4} "
            f"{result.measurements['steps']:>5} {run:>6.3f} {build:>6.3f} {loop:>6.3f} "
            f"{bare:>6.3f} {steps:>6.3f} {loop / bare:>8.2f} {loop / steps:>5.2f}  "
            f"{'pass' if result.success else result.report.codes}"
        )
    print("targets: run < 0.5 s without interlocked free parts, < 1 s with; overhead <= 1.5")


if __name__ == "__main__":
    main()
