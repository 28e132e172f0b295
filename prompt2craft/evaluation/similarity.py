"""Similarity of a craft (plan, answer, assembly or mesh) to a reference mesh, maybe aligned."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from pydantic import BaseModel, ConfigDict

from prompt2craft.errors import ConfigurationError
from prompt2craft.evaluation.metrics import SimilarityResult, load_mesh, shape_similarity
from prompt2craft.files import MESH_SUFFIXES

if TYPE_CHECKING:
    import trimesh

    from prompt2craft.model.assembly import Assembly
    from prompt2craft.model.scene import Scene

Align = Literal["none", "yaw4"]


class AlignedSimilarity(BaseModel):
    """A ``SimilarityResult`` and how the craft was turned to get it.

    Attributes:
        result: The metrics at the chosen rotation.
        align: ``"none"`` (the paper's: as placed) or ``"yaw4"`` (the best of four quarter
            turns about Z, by Chamfer distance; ties: the smallest angle).
        rotation_deg: The craft's rotation about Z (degrees, counter-clockwise seen from above).
        chamfer_by_rotation: Chamfer distance at each rotation tried.
    """

    model_config = ConfigDict(frozen=True)

    result: SimilarityResult
    align: Align
    rotation_deg: int
    chamfer_by_rotation: dict[int, float]

    def __str__(self) -> str:
        turned = f", craft turned {self.rotation_deg} deg about Z" if self.align == "yaw4" else ""
        return f"{self.result}{turned}"


def craft_mesh(
    craft: Any, *, scene: Scene | str | os.PathLike[str] | None = None
) -> trimesh.Trimesh:
    """The exterior surface (mm) of a craft given as an ``Assembly``, a mesh, or a file.

    A file with a mesh suffix (``MESH_SUFFIXES``) is loaded as a mesh, into the craft frame by
    the rule of ``prompt2craft.evaluation.mesh_frames`` (``load_mesh``); any other file is a plan
    JSON or a raw LLM answer, judged (format and position) and placed.

    Raises:
        ConfigurationError: the plan or answer cannot be placed (the message lists why), or the
            craft has an unsupported type.
    """
    import trimesh

    from prompt2craft.model.assembly import Assembly

    if isinstance(craft, trimesh.Trimesh):
        return craft
    if isinstance(craft, Assembly):
        return _exterior(craft)
    if not isinstance(craft, str | os.PathLike):
        raise ConfigurationError(
            f"a craft is an Assembly, a trimesh.Trimesh or a file path; got {type(craft).__name__}"
        )
    path = Path(craft)
    if path.suffix.lower() in MESH_SUFFIXES:
        return load_mesh(path)
    from prompt2craft.files import MAX_PLAN_FILE_BYTES, read_bounded
    from prompt2craft.stages.judge import judge

    verdict = judge(read_bounded(path, MAX_PLAN_FILE_BYTES, "plan or answer file"), scene=scene)
    if verdict.assembly is None:
        raise ConfigurationError(
            f"{path} cannot be placed, so it has no shape to compare: {verdict.summary()} "
            f"({'; '.join(f.message for f in verdict.failures[:3])})"
        )
    return _exterior(verdict.assembly)


def _exterior(assembly: Assembly) -> trimesh.Trimesh:
    from prompt2craft.stages.position.kernel import get_kernel

    return get_kernel("manifold").exterior_mesh(assembly)


def similarity(
    craft: Any,
    reference: trimesh.Trimesh | str | os.PathLike[str],
    *,
    align: Align = "none",
    scene: Scene | str | os.PathLike[str] | None = None,
    frame: str = "auto",
    units: str | float = "auto",
    **options: Any,
) -> AlignedSimilarity:
    """Chamfer, Hausdorff and F-score of ``craft`` against ``reference`` (``shape_similarity``).

    Args:
        craft: An ``Assembly``, a mesh, a mesh file, or a plan / answer file (see ``craft_mesh``).
        reference: The reference mesh or its file (a ``.json`` file: an exported ``Assembly``);
            a file is read into the craft frame and mm (``load_mesh``, ``frame``, ``units``).
        align: ``"none"`` compares as placed (the paper); ``"yaw4"`` also tries the craft turned
            by 90, 180 and 270 degrees about Z and keeps the lowest Chamfer distance, since a
            reference's frame rarely matches ours.
        scene: The scene a plan file is judged against (default scene if None).
        frame: How the reference's coordinates map to the craft frame: ``"auto"`` (by suffix:
            GLB, glTF, OBJ are Y-up glTF, others the craft frame), ``"craft"`` or ``"gltf"``
            (``prompt2craft.evaluation.mesh_frames``; a ``trimesh.Trimesh`` under ``"auto"`` is
            taken as it is). A craft mesh file is read by the same rule with ``"auto"``.
        units: The reference's units: ``"auto"`` (recorded by our exports, else metres for
            GLB/glTF, mm otherwise), a unit name (``mm``, ``cm``, ``m``, ``inch``, …) or mm per
            file unit.
        **options: Options of ``shape_similarity`` (``n_points``, ``threshold``, ``seed``, …).
    """
    import numpy as np
    import trimesh

    if align not in ("none", "yaw4"):
        raise ConfigurationError(f"align must be 'none' or 'yaw4', got {align!r}")
    from prompt2craft.evaluation.mesh_frames import in_memory, to_craft

    if isinstance(reference, str | os.PathLike):
        target = load_mesh(reference, frame=frame, units=units)
    else:
        how = in_memory(frame=frame, units=units)
        moved = how.frame != "craft" or how.mm_per_unit != 1.0
        target = to_craft(reference.copy(), how) if moved else reference
    mesh = craft_mesh(craft, scene=scene)
    results: dict[int, SimilarityResult] = {}
    for degrees in (0, 90, 180, 270) if align == "yaw4" else (0,):
        turned = mesh.copy()
        if degrees:
            turned.apply_transform(
                trimesh.transformations.rotation_matrix(np.radians(degrees), [0, 0, 1])
            )
        results[degrees] = shape_similarity(turned, target, **options)
    best = min(results, key=lambda d: (results[d].chamfer, d))
    return AlignedSimilarity(
        result=results[best],
        align=align,
        rotation_deg=best,
        chamfer_by_rotation={d: r.chamfer for d, r in results.items()},
    )
