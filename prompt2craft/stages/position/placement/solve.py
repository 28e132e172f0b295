"""The centres of all parts: the three axes solved, threaded parts placed, slides checked."""

from __future__ import annotations

from prompt2craft.model.assembly import Vec3
from prompt2craft.model.plan import CraftPlan
from prompt2craft.model.reports import Failure
from prompt2craft.stages.position.placement.axis import AxisSolver
from prompt2craft.stages.position.placement.constraints import Hole, edge_of
from prompt2craft.stages.position.placement.failures import Problems
from prompt2craft.stages.position.placement.settings import PlacementSettings
from prompt2craft.stages.position.placement.threaded import thread


def solve_centers(
    plan: CraftPlan,
    extents: dict[str, Vec3],
    holes: dict[tuple[str, str], Hole],
    settings: PlacementSettings,
    failures: list[Failure],
) -> dict[str, list[float]]:
    """Centres of all parts, axis by axis; constraints no position satisfies become failures.

    Each axis is solved on its own (``AxisSolver``): first every part but the holed parts
    threaded on a shaft, then (once all three axes are known, so it is clear which parts lie on
    a shaft's line) the threaded parts in the gaps their shaft leaves (``threaded.thread``).
    """
    edges = [edge_of(part, connection, extents, holes) for part, connection in plan.edges()]
    degree = dict.fromkeys(plan.names, 0)
    for edge in edges:
        for name in edge.names:
            degree[name] += 1
    problems = Problems()
    tolerance = settings.cycle_tolerance_mm
    solvers = [
        AxisSolver(axis, plan, extents, edges, degree, tolerance, problems) for axis in range(3)
    ]
    centers = {name: [0.0, 0.0, 0.0] for name in plan.names}

    def update() -> None:
        for solver in solvers:
            for name, value in solver.positions().items():
                centers[name][solver.axis] = value

    update()
    for solver in solvers:
        thread(solver, centers)
    update()
    for solver in solvers:
        solver.check_slides()
    failures.extend(problems.failures())
    return centers
