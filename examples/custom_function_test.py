"""A custom physics function test in a few lines: does the table hold a load at its edge?

A plain function registered with the decorator; its keyword parameters after ``(sim, rng)`` are
the test's options (here the load's mass), given in a spec.

Run: python examples/custom_function_test.py
"""

from __future__ import annotations

import numpy as np

import prompt2craft as p2c
from prompt2craft.stages.physics.simulation import Simulation


@p2c.function_tests.register("lab.edge_load.v1")
def edge_load(sim: Simulation, rng: np.random.Generator, *, mass_kg: float = 2.0) -> p2c.Outcome:
    """A weight on the front edge of the top for 1 s; the top must move less than 5 mm."""
    top = "Tabletop_1"
    edge = sim.part_point(top, (70, 0, 7.5))  # near the front edge of the top face, mm
    start = sim.position(top)
    sim.run(1.0, lambda s: s.apply_force(top, (0, 0, -9.81 * mass_kg), edge))
    moved = float(((sim.position(top) - start) ** 2).sum() ** 0.5)
    return p2c.Outcome(ok=moved < 0.005, measurements={"moved_m": round(moved, 6)})


def main() -> p2c.StageReport:
    assembly = p2c.check_position(p2c.get_category("table").template).assembly
    result = p2c.run_function_test({"type": "lab.edge_load", "mass_kg": 2.0}, assembly, seed=0)
    print(result.test, "ok" if result.ok else "failed")
    print(result.report)
    print(result.measurements)
    return result.report


if __name__ == "__main__":
    main()
