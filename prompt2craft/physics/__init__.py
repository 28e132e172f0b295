"""Physics: the MuJoCo model of an assembly, its settings, MJCF export and offscreen renders.

The function tests and the physics stage are in ``function_test``, ``simulation`` and ``stage``
(imported on use: ``prompt2craft.run_function_test``).
"""

from __future__ import annotations

from prompt2craft.physics.gl import configure_gl
from prompt2craft.physics.model import (
    CAMERA_NAMES,
    CraftModel,
    CraftModelError,
    SpecParts,
    build_model,
    export_mjcf,
)
from prompt2craft.physics.render import RenderError, render_png
from prompt2craft.physics.settings import PhysicsSettings

__all__ = [
    "CAMERA_NAMES",
    "CraftModel",
    "CraftModelError",
    "PhysicsSettings",
    "RenderError",
    "SpecParts",
    "build_model",
    "configure_gl",
    "export_mjcf",
    "render_png",
]
