"""``place``: a format-valid plan and a scene in, a ``PlacementResult`` out (the entry point)."""

from __future__ import annotations

import time

from prompt2craft.model.plan import CraftPlan
from prompt2craft.model.reports import Failure, StageReport
from prompt2craft.model.scene import Scene, default_scene
from prompt2craft.stages.position.placement.assemble import assemble
from prompt2craft.stages.position.placement.frames import part_extents
from prompt2craft.stages.position.placement.holes import size_holes
from prompt2craft.stages.position.placement.settings import PlacementResult, PlacementSettings
from prompt2craft.stages.position.placement.solve import solve_centers


def place(
    plan: CraftPlan, scene: Scene | None = None, settings: PlacementSettings | None = None
) -> PlacementResult:
    """Pose every part of a format-valid plan.

    Args:
        plan: A plan that passed the format stage against ``scene``.
        scene: The available objects (default: the default scene).
        settings: Clearance and tolerances.

    Returns:
        A ``PlacementResult``; its report (stage ``position``) lists ``position.insert_mismatch``,
        ``position.hole_breaks_out`` and ``position.inconsistent_cycle`` failures, each naming
        the parts and the size of the disagreement.

    Raises:
        TypeError: ``plan`` is not a ``CraftPlan`` (e.g. the answer's text: parse it first) or
            ``scene`` is not a ``Scene``.
        ConfigurationError: the plan uses an object or orientation the scene does not have
            (run ``parse_plan(plan, scene)`` first).
    """
    if not isinstance(plan, CraftPlan):
        hint = (
            "parse it first: parse_plan(answer, scene).plan"
            if isinstance(plan, str | bytes | list | dict)
            else "get one from parse_plan(answer, scene).plan"
        )
        raise TypeError(f"place() expects a CraftPlan, got {type(plan).__name__}; {hint}")
    if scene is not None and not isinstance(scene, Scene):
        raise TypeError(
            f"place() expects a Scene (or None for the default scene), got "
            f"{type(scene).__name__}; load a scene file with load_scene(path)"
        )
    start = time.perf_counter()
    scene = scene or default_scene()
    settings = settings or PlacementSettings()
    extents = part_extents(plan, scene)
    failures: list[Failure] = []
    holes = size_holes(plan, extents, settings, failures)
    centers = solve_centers(plan, extents, holes, settings, failures) if not failures else {}
    if failures:
        report = StageReport(
            stage="position", failures=tuple(failures), duration_s=time.perf_counter() - start
        )
        return PlacementResult(assembly=None, report=report)
    assembly = assemble(plan, scene, extents, holes, centers, settings)
    report = StageReport(
        stage="position",
        measurements={"parts": len(assembly), "size_mm": list(assembly.size_mm)},
        duration_s=time.perf_counter() - start,
    )
    return PlacementResult(assembly=assembly, report=report)
