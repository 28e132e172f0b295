"""prompt2craft: functional craft assemblies from an image with LLMs (`import prompt2craft as p2c`).

Names are loaded on first use, so ``import prompt2craft`` stays light (no litellm, mujoco, coal,
manifold3d, trimesh or Pillow).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_EXPORTS: dict[str, str] = {
    # errors
    "Prompt2CraftError": "prompt2craft.errors",
    "ConfigurationError": "prompt2craft.errors",
    "SceneError": "prompt2craft.errors",
    "CategoryError": "prompt2craft.errors",
    "ImageError": "prompt2craft.errors",
    "LLMError": "prompt2craft.errors",
    "RegistryError": "prompt2craft.errors",
    "DuplicateRegistrationError": "prompt2craft.errors",
    "UnknownComponentError": "prompt2craft.errors",
    # reports
    "Failure": "prompt2craft.reports",
    "StageReport": "prompt2craft.reports",
    # plan format
    "CraftPlan": "prompt2craft.plan.models",
    "Part": "prompt2craft.plan.models",
    "Connection": "prompt2craft.plan.models",
    "Modification": "prompt2craft.plan.models",
    "Face": "prompt2craft.plan.models",
    "CylinderAxis": "prompt2craft.plan.models",
    "ContactType": "prompt2craft.plan.models",
    "JointType": "prompt2craft.plan.models",
    "plan_json_schema": "prompt2craft.plan.models",
    "parse_plan": "prompt2craft.plan.parse",
    "PlanResult": "prompt2craft.plan.parse",
    "ParseLimits": "prompt2craft.plan.parse",
    "DEFAULT_LIMITS": "prompt2craft.plan.parse",
    "FORMAT_CODES": "prompt2craft.plan.parse",
    # placement and the position stage
    "Assembly": "prompt2craft.assembly",
    "PosedPart": "prompt2craft.assembly",
    "HoleCut": "prompt2craft.assembly",
    "place": "prompt2craft.placement",
    "PlacementSettings": "prompt2craft.placement",
    "PlacementResult": "prompt2craft.placement",
    "check_position": "prompt2craft.position.stage",
    "PositionResult": "prompt2craft.position.stage",
    "get_kernel": "prompt2craft.geometry.kernel",
    "export_assembly": "prompt2craft.geometry.export",
    "load_exported": "prompt2craft.geometry.export",
    "GeometryKernel": "prompt2craft.geometry.kernel",
    # physics
    "PhysicsSettings": "prompt2craft.physics.settings",
    "build_model": "prompt2craft.physics.model",
    "export_mjcf": "prompt2craft.physics.model",
    "render_png": "prompt2craft.physics.render",
    "RenderError": "prompt2craft.physics.render",
    "CraftModelError": "prompt2craft.physics.model",
    "FunctionTest": "prompt2craft.physics.function_test",
    "FunctionResult": "prompt2craft.physics.stage",
    "Outcome": "prompt2craft.physics.function_test",
    "Simulation": "prompt2craft.physics.simulation",
    "FailureLimits": "prompt2craft.physics.simulation",
    "function_test": "prompt2craft.physics.function_test",
    "run_function_test": "prompt2craft.physics.stage",
    # evaluation
    "shape_similarity": "prompt2craft.evaluation.metrics",
    "craft_similarity": "prompt2craft.evaluation.metrics",
    "SimilarityResult": "prompt2craft.evaluation.metrics",
    "load_mesh": "prompt2craft.evaluation.metrics",
    "load_dataset": "prompt2craft.evaluation.dataset",
    "Dataset": "prompt2craft.evaluation.dataset",
    "sweep": "prompt2craft.evaluation.sweep",
    "SweepResult": "prompt2craft.evaluation.sweep",
    "report": "prompt2craft.evaluation.report",
    "Report": "prompt2craft.evaluation.report",
    "MeshError": "prompt2craft.evaluation.metrics",
    # scene and categories
    "Scene": "prompt2craft.scene",
    "CuboidObject": "prompt2craft.scene",
    "CylinderObject": "prompt2craft.scene",
    "default_scene": "prompt2craft.scene",
    "load_scene": "prompt2craft.scene",
    "Category": "prompt2craft.category",
    "Heuristics": "prompt2craft.category",
    "get_category": "prompt2craft.category",
    "load_category": "prompt2craft.category",
    "register_category": "prompt2craft.category",
    # prompts and LLM backends
    "build_prompt": "prompt2craft.prompt",
    "Prompt": "prompt2craft.prompt",
    "PromptTemplates": "prompt2craft.prompt",
    "encode_image": "prompt2craft.image",
    "EncodedImage": "prompt2craft.image",
    "LLMRequest": "prompt2craft.llm.base",
    "LLMResponse": "prompt2craft.llm.base",
    "LLMBackend": "prompt2craft.llm.base",
    "get_backend": "prompt2craft.llm",
    # the pipeline
    "Pipeline": "prompt2craft.pipeline.pipeline",
    "CraftResult": "prompt2craft.pipeline.result",
    "Attempt": "prompt2craft.pipeline.result",
    "Verdict": "prompt2craft.pipeline.verdict",
    "Judge": "prompt2craft.pipeline.judge",
    "judge": "prompt2craft.pipeline.judge",
    "Strategy": "prompt2craft.pipeline.strategies",
    "Turn": "prompt2craft.pipeline.strategies",
    "CachedBackend": "prompt2craft.pipeline.cache",
    "repair": "prompt2craft.pipeline.repair",
    "RepairResult": "prompt2craft.pipeline.repair",
    # validation and registries
    "Validator": "prompt2craft.validation",
    "ValidationContext": "prompt2craft.validation",
    "run_validators": "prompt2craft.validation",
    "DEFAULT_VALIDATORS": "prompt2craft.validation",
    "to_config": "prompt2craft.registry",
    "Registry": "prompt2craft.registry",
    "llm_backends": "prompt2craft.registry",
    "geometry_kernels": "prompt2craft.registry",
    "validators": "prompt2craft.registry",
    "function_tests": "prompt2craft.registry",
    "strategies": "prompt2craft.registry",
    "categories": "prompt2craft.registry",
    "part_generators": "prompt2craft.registry",
    "baseline": "prompt2craft.evaluation.baseline",
    "BaselineResult": "prompt2craft.evaluation.baseline",
}

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'prompt2craft' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__


if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from prompt2craft.assembly import Assembly, HoleCut, PosedPart
    from prompt2craft.category import (
        Category,
        Heuristics,
        get_category,
        load_category,
        register_category,
    )
    from prompt2craft.errors import (
        CategoryError,
        ConfigurationError,
        DuplicateRegistrationError,
        ImageError,
        LLMError,
        Prompt2CraftError,
        RegistryError,
        SceneError,
        UnknownComponentError,
    )
    from prompt2craft.evaluation.metrics import (
        MeshError,
        SimilarityResult,
        craft_similarity,
        load_mesh,
        shape_similarity,
    )
    from prompt2craft.geometry.export import export_assembly, load_exported
    from prompt2craft.geometry.kernel import GeometryKernel, get_kernel
    from prompt2craft.image import EncodedImage, encode_image
    from prompt2craft.llm import get_backend
    from prompt2craft.llm.base import LLMBackend, LLMRequest, LLMResponse
    from prompt2craft.physics.function_test import FunctionTest, Outcome, function_test
    from prompt2craft.physics.model import CraftModelError, build_model, export_mjcf
    from prompt2craft.physics.render import RenderError, render_png
    from prompt2craft.physics.settings import PhysicsSettings
    from prompt2craft.physics.simulation import FailureLimits, Simulation
    from prompt2craft.physics.stage import FunctionResult, run_function_test
    from prompt2craft.pipeline.cache import CachedBackend
    from prompt2craft.pipeline.judge import Judge, judge
    from prompt2craft.pipeline.pipeline import Pipeline
    from prompt2craft.pipeline.repair import RepairResult, repair
    from prompt2craft.pipeline.result import Attempt, CraftResult
    from prompt2craft.pipeline.strategies import Strategy, Turn
    from prompt2craft.pipeline.verdict import Verdict
    from prompt2craft.placement import PlacementResult, PlacementSettings, place
    from prompt2craft.plan.models import (
        Connection,
        ContactType,
        CraftPlan,
        CylinderAxis,
        Face,
        JointType,
        Modification,
        Part,
        plan_json_schema,
    )
    from prompt2craft.plan.parse import (
        DEFAULT_LIMITS,
        FORMAT_CODES,
        ParseLimits,
        PlanResult,
        parse_plan,
    )
    from prompt2craft.position.stage import PositionResult, check_position
    from prompt2craft.prompt import Prompt, PromptTemplates, build_prompt
    from prompt2craft.registry import (
        Registry,
        categories,
        function_tests,
        geometry_kernels,
        llm_backends,
        strategies,
        to_config,
        validators,
    )
    from prompt2craft.reports import Failure, StageReport
    from prompt2craft.scene import CuboidObject, CylinderObject, Scene, default_scene, load_scene
    from prompt2craft.validation import (
        DEFAULT_VALIDATORS,
        ValidationContext,
        Validator,
        run_validators,
    )
