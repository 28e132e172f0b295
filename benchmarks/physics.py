"""Benchmark the physics function tests: wall time per test per template, and our overhead.

Baselines, measured in the same run, over the same compiled model (the test's own, with its pegs
and drivers) from the same initial state:
- ``replay``: bare ``mujoco.mj_step`` fed the same inputs as our run (the applied forces
  ``xfrc_applied``/``qfrc_applied`` and mocap targets, recorded from our run and written only
  before the steps where they change; the steps between run as one ``mj_step(m, d, n)`` call):
  the same trajectory, so the same MuJoCo work, with no Python per step;
- ``bare``: the same number of steps with nothing applied (the craft stands still); ``bare /
  replay`` is printed (``push``): how much more work MuJoCo does under the test's push;
- ``steps``: the time spent inside ``mj_step`` during our own run (same trajectory).
``loop`` is the test's run (its hooks and every step, ``FunctionResult.loop_s``); ``build`` the
model build and compile (``FunctionResult.build_s``); ``overhead`` = loop / replay (targets:
support <= 1.3, every test <= 1.5), ``+build`` = (build + loop) / replay (what a judge pays for
physics against MuJoCo's steps alone) and ``own`` = loop / steps: the cost of the hooks and the
shared failure checks. ``run`` is the whole call.

Where the per-step Python time went (pyinstrument, truck, before the changes of issue 20): 10 % of
the loop in ``Simulation._check_separation`` (every ``mj_geomDistance`` between the geoms of every
NON_FIXED pair, wheels being 24 convex pieces, and a Python set of frozensets of the contacts), 5 %
in ``RollingTest.after_step`` (``np.trace``/``np.clip`` on scalars), 2 % in ``_check_stable``
(enum look-ups, ``np.max``) and 2 % in ``Simulation.step`` itself. Since issue 22 the built-in
tests run through ``FunctionTest.step_through``: the steps between two samples, checks or load
changes run as one ``mj_step(m, d, n)`` call (bit-identical states, tests/stages/physics/
test_step_through.py), so the Python loop costs per sample, not per step.

Then each template's function test in every version (v1, v2, v3) in the same run: the median
wall time of a run (model building included), v3 against its v1 (target <= 2x),
target < 1 s (``tests/stages/physics/test_judges_v2.py`` and ``test_rolling_v3.py`` bound their
simulated time and steps instead).

Run: python benchmarks/physics.py [--repeat N]
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import time
from collections.abc import Iterator

from timing import run_recorded

import prompt2craft as p2c
from prompt2craft.stages.physics.mujoco_model import build_model
from prompt2craft.stages.physics.simulation import Simulation
from prompt2craft.stages.physics.stage import run_function_test
from prompt2craft.stages.position.placement import place


def _craft_and_data(category: str) -> tuple[object, object]:
    """The function test's own compiled model and data, in the state a real run starts from."""
    test = p2c.function_tests.build(p2c.get_category(category).function)
    assembly = place(p2c.get_category(category).template).assembly
    craft = build_model(assembly, customize=test.customize)
    data = craft.make_data()
    Simulation(craft, data)  # same initial state as a real run
    return craft, data


def bare_loop_s(category: str, steps: int) -> float:
    """Seconds of ``steps`` bare steps (one C call) over the function test's own model."""
    import mujoco

    craft, data = _craft_and_data(category)
    start = time.perf_counter()
    mujoco.mj_step(craft.model, data, steps)
    return time.perf_counter() - start


Inputs = list[tuple[int, object, object, object]]
"""Recorded inputs: (step index, xfrc_applied, qfrc_applied, mocap_pos) where they change."""


def replay_loop_s(category: str, inputs: Inputs, steps: int) -> float:
    """Seconds of bare ``mj_step`` fed ``inputs`` (the same trajectory as the run): the steps
    between two changes of the inputs run as one C call."""
    import mujoco

    craft, data = _craft_and_data(category)
    model = craft.model
    marks = [index for index, *_ in inputs if index < steps] + [steps]
    start = time.perf_counter()
    for (index, xfrc, qfrc, mocap), following in zip(inputs, marks[1:], strict=False):
        data.xfrc_applied[:], data.qfrc_applied[:], data.mocap_pos[:] = xfrc, qfrc, mocap
        if following > index:
            mujoco.mj_step(model, data, following - index)
    return time.perf_counter() - start


@contextlib.contextmanager
def recorded_inputs() -> Iterator[Inputs]:
    """Record the inputs of every ``mujoco.mj_step`` call made inside the block (a call of
    ``nstep`` steps keeps its inputs for all of them)."""
    import mujoco
    import numpy as np

    original, inputs = mujoco.mj_step, []
    state = {"index": 0, "last": None}

    def step(model: object, data: object, nstep: int = 1) -> None:
        now = (data.xfrc_applied, data.qfrc_applied, data.mocap_pos)
        last = state["last"]
        if last is None or not all(np.array_equal(a, b) for a, b in zip(now, last, strict=True)):
            state["last"] = tuple(np.array(a) for a in now)
            inputs.append((state["index"], *state["last"]))
        state["index"] += nstep
        original(model, data, nstep)

    mujoco.mj_step = step
    try:
        yield inputs
    finally:
        mujoco.mj_step = original


@contextlib.contextmanager
def timed_steps() -> Iterator[list[float]]:
    """Time every ``mujoco.mj_step`` call made inside the block (seconds, summed)."""
    import mujoco

    original, spent = mujoco.mj_step, [0.0]

    def step(model: object, data: object, nstep: int = 1) -> None:
        start = time.perf_counter()
        original(model, data, nstep)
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
    warm = place(p2c.get_category("hammer").template).assembly
    run_function_test("hit", warm)  # imports and first compile outside the timings
    print(f"median of {args.repeat} runs; times in seconds")
    print(
        f"{'template':<11} {'test':<8} {'free':>4} {'steps':>5} {'run':>6} {'build':>6} "
        f"{'loop':>6} {'replay':>6} {'bare':>6} {'steps':>6} {'overhead':>8} {'+build':>6} "
        f"{'push':>5} {'own':>5}  verdict"
    )
    worst, worst_support = 0.0, 0.0
    for name in p2c.categories.names():
        category = p2c.get_category(name)
        assembly = place(category.template).assembly
        free = len(assembly.groups(fixed_only=True)) > 1
        with recorded_inputs() as inputs:
            run_function_test(category.function, assembly)
        runs, builds, loops, bares, replays, inside = [], [], [], [], [], []
        for _ in range(args.repeat):
            result = run_function_test(category.function, assembly)
            with timed_steps() as spent:  # a second run: the wrapper would slow the first
                run_function_test(category.function, assembly)
            runs.append(result.wall_s)
            builds.append(result.build_s)
            loops.append(result.loop_s)
            inside.append(spent[0])
            bares.append(bare_loop_s(name, result.measurements["steps"]))
            replays.append(replay_loop_s(name, inputs, result.measurements["steps"]))
        run, build, loop, bare, replay, steps = (
            statistics.median(v) for v in (runs, builds, loops, bares, replays, inside)
        )
        worst = max(worst, loop / replay)
        if category.function == "support":
            worst_support = max(worst_support, loop / replay)
        print(
            f"{name:<11} {category.function:<8} {'yes' if free else 'no':>4} "
            f"{result.measurements['steps']:>5} {run:>6.3f} {build:>6.3f} {loop:>6.3f} "
            f"{replay:>6.3f} {bare:>6.3f} {steps:>6.3f} {loop / replay:>8.2f} "
            f"{(build + loop) / replay:>6.2f} {bare / replay:>5.2f} {loop / steps:>5.2f}  "
            f"{'pass' if result.ok else result.report.codes}"
        )
    print(
        f"targets: run < 0.5 s without interlocked free parts, < 1 s with; overhead (loop / "
        f"replay) <= 1.3 for support: worst {worst_support:.2f}, "
        f"{'ok' if worst_support <= 1.3 else 'MISSED'}; <= 1.5 for every test: worst "
        f"{worst:.2f}, {'ok' if worst <= 1.5 else 'MISSED'}"
    )
    v2_runs(args.repeat)


def v2_runs(repeat: int) -> None:
    """Median wall time of each template's function test in every version (v1, v2, v3), model
    building included, in the same run; targets: each strict run < 1 s, v3 <= 2x its v1."""
    print(f"\n{'template':<11} {'test':<11} {'steps':>5} {'run':>6} {'/ v1':>5}  verdict")
    slowest, worst = 0.0, 0.0
    for name in p2c.categories.names():
        category = p2c.get_category(name)
        assembly = place(category.template).assembly
        v1_run = 0.0
        for version in ("v1", "v2", "v3"):
            test = f"{category.function}.{version}"
            results = [run_function_test(test, assembly) for _ in range(repeat)]
            run = statistics.median(result.wall_s for result in results)
            v1_run = run if version == "v1" else v1_run
            if version != "v1":
                slowest = max(slowest, run)
            if version == "v3":
                worst = max(worst, run / v1_run)
            result = results[-1]
            print(
                f"{name:<11} {test:<11} {result.measurements['steps']:>5} {run:>6.3f} "
                f"{run / v1_run:>5.2f}  {'pass' if result.ok else result.report.codes}"
            )
    status = "ok" if slowest < 1 else "MISSED"
    print(f"target: each strict (v2, v3) run < 1 s: slowest {slowest:.3f} s, {status}")
    ratio = "ok" if worst <= 2 else "MISSED"
    print(f"target: v3 <= 2x its v1 (same run): worst {worst:.2f}x, {ratio}")


if __name__ == "__main__":
    run_recorded(main)
