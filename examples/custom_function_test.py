"""A custom physics function test in a few lines: does the table hold a 2 kg load at its edge?

Run: python examples/custom_function_test.py
"""

from __future__ import annotations

import prompt2craft as p2c
from prompt2craft.physics.simulation import Outcome, Simulation, function_test


@function_test("lab.edge_load.v1")
def edge_load(sim: Simulation, rng) -> Outcome:  # type: ignore[no-untyped-def]
    """A 2 kg weight (19.6 N) on the front edge of the top for 1 s; the top moves < 5 mm."""
    top = "Tabletop_1"
    edge = sim.part_point(top, (70, 0, 7.5))  # near the front edge of the top face, mm
    start = sim.position(top)
    sim.run(1.0, lambda s: s.apply_force(top, (0, 0, -19.6), edge))
    moved = float(((sim.position(top) - start) ** 2).sum() ** 0.5)
    return Outcome(success=moved < 0.005, measurements={"moved_m": round(moved, 6)})


def main() -> p2c.StageReport:
    assembly = p2c.check_position(p2c.get_category("table").template).assembly
    result = p2c.run_function_test("lab.edge_load", assembly, seed=0)
    print(result.report)
    print(result.measurements)
    return result.report


if __name__ == "__main__":
    main()
