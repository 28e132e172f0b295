"""prompt2craft: functional craft assemblies from an image with LLMs (`import prompt2craft as p2c`).

Names are loaded on first use, so ``import prompt2craft`` stays light (no litellm, mujoco, coal,
manifold3d, trimesh or Pillow).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from prompt2craft.versions import PROMPT2CRAFT_VERSION as __version__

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
    "Failure": "prompt2craft.model.reports",
    "StageReport": "prompt2craft.model.reports",
    # plan format
    "CraftPlan": "prompt2craft.model.plan",
    "Part": "prompt2craft.model.plan",
    "Connection": "prompt2craft.model.plan",
    "Modification": "prompt2craft.model.plan",
    "Face": "prompt2craft.model.plan",
    "CylinderAxis": "prompt2craft.model.plan",
    "ContactType": "prompt2craft.model.plan",
    "JointType": "prompt2craft.model.plan",
    "plan_json_schema": "prompt2craft.model.plan",
    "parse_plan": "prompt2craft.stages.format.parse",
    "PlanResult": "prompt2craft.stages.format.parse",
    "ParseLimits": "prompt2craft.stages.format.limits",
    "DEFAULT_LIMITS": "prompt2craft.stages.format.limits",
    "FORMAT_CODES": "prompt2craft.stages.format.parse",
    # placement and the position stage
    "Assembly": "prompt2craft.model.assembly",
    "PosedPart": "prompt2craft.model.assembly",
    "HoleCut": "prompt2craft.model.assembly",
    "place": "prompt2craft.stages.position.placement",
    "PlacementSettings": "prompt2craft.stages.position.placement",
    "PlacementResult": "prompt2craft.stages.position.placement",
    "check_position": "prompt2craft.stages.position.stage",
    "PositionResult": "prompt2craft.stages.position.stage",
    "get_kernel": "prompt2craft.stages.position.kernel",
    "export_assembly": "prompt2craft.pipeline.export",
    "load_exported": "prompt2craft.pipeline.export",
    "GeometryKernel": "prompt2craft.stages.position.kernel",
    # physics
    "PhysicsSettings": "prompt2craft.stages.physics.settings",
    "build_model": "prompt2craft.stages.physics.mujoco_model",
    "export_mjcf": "prompt2craft.stages.physics.mujoco_model",
    "render_png": "prompt2craft.stages.physics.render",
    "RenderError": "prompt2craft.errors",
    "CraftModelError": "prompt2craft.errors",
    "FunctionTest": "prompt2craft.stages.physics.functions.base",
    "FunctionResult": "prompt2craft.model.reports",
    "Outcome": "prompt2craft.stages.physics.functions.base",
    "Simulation": "prompt2craft.stages.physics.simulation",
    "FailureLimits": "prompt2craft.stages.physics.simulation",
    "function_test": "prompt2craft.stages.physics.functions.base",
    "run_function_test": "prompt2craft.stages.physics.stage",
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
    "MeshError": "prompt2craft.errors",
    # scene and categories
    "Scene": "prompt2craft.model.scene",
    "CuboidObject": "prompt2craft.model.scene",
    "CylinderObject": "prompt2craft.model.scene",
    "default_scene": "prompt2craft.model.scene",
    "load_scene": "prompt2craft.model.scene",
    "Category": "prompt2craft.model.category",
    "Heuristics": "prompt2craft.model.category",
    "get_category": "prompt2craft.model.category",
    "load_category": "prompt2craft.model.category",
    "register_category": "prompt2craft.model.category",
    # prompts and LLM backends
    "build_prompt": "prompt2craft.prompt.build",
    "Prompt": "prompt2craft.prompt.build",
    "PromptTemplates": "prompt2craft.prompt.build",
    "encode_image": "prompt2craft.prompt.image",
    "EncodedImage": "prompt2craft.prompt.image",
    "LLMRequest": "prompt2craft.model.exchange",
    "LLMResponse": "prompt2craft.model.exchange",
    "LLMBackend": "prompt2craft.llm.base",
    "get_backend": "prompt2craft.llm",
    # the pipeline
    "Pipeline": "prompt2craft.pipeline.pipeline",
    "CraftResult": "prompt2craft.pipeline.result",
    "Attempt": "prompt2craft.pipeline.result",
    "Verdict": "prompt2craft.model.verdict",
    "Judge": "prompt2craft.stages.judge",
    "judge": "prompt2craft.stages.judge",
    "Strategy": "prompt2craft.pipeline.strategies",
    "Turn": "prompt2craft.pipeline.strategies",
    "CachedBackend": "prompt2craft.pipeline.cache",
    "repair": "prompt2craft.pipeline.repair",
    "RepairResult": "prompt2craft.pipeline.repair",
    # validation and registries
    "Validator": "prompt2craft.stages.validation",
    "ValidationContext": "prompt2craft.stages.validation",
    "run_validators": "prompt2craft.stages.validation",
    "DEFAULT_VALIDATORS": "prompt2craft.stages.validation",
    "to_config": "prompt2craft.registry",
    "Registry": "prompt2craft.registry",
    "llm_backends": "prompt2craft.llm.base",
    "geometry_kernels": "prompt2craft.stages.position.kernel",
    "validators": "prompt2craft.stages.validation",
    "function_tests": "prompt2craft.stages.physics.functions.base",
    "strategies": "prompt2craft.pipeline.strategies",
    "categories": "prompt2craft.model.category",
    "part_generators": "prompt2craft.evaluation.baseline",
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
    from prompt2craft.errors import (
        CategoryError,
        ConfigurationError,
        CraftModelError,
        DuplicateRegistrationError,
        ImageError,
        LLMError,
        MeshError,
        Prompt2CraftError,
        RegistryError,
        RenderError,
        SceneError,
        UnknownComponentError,
    )
    from prompt2craft.evaluation.metrics import (
        SimilarityResult,
        craft_similarity,
        load_mesh,
        shape_similarity,
    )
    from prompt2craft.llm import get_backend
    from prompt2craft.llm.base import LLMBackend, llm_backends
    from prompt2craft.model.assembly import Assembly, HoleCut, PosedPart
    from prompt2craft.model.category import (
        Category,
        Heuristics,
        categories,
        get_category,
        load_category,
        register_category,
    )
    from prompt2craft.model.exchange import LLMRequest, LLMResponse
    from prompt2craft.model.plan import (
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
    from prompt2craft.model.reports import Failure, FunctionResult, StageReport
    from prompt2craft.model.scene import (
        CuboidObject,
        CylinderObject,
        Scene,
        default_scene,
        load_scene,
    )
    from prompt2craft.model.verdict import Verdict
    from prompt2craft.pipeline.cache import CachedBackend
    from prompt2craft.pipeline.export import export_assembly, load_exported
    from prompt2craft.pipeline.pipeline import Pipeline
    from prompt2craft.pipeline.repair import RepairResult, repair
    from prompt2craft.pipeline.result import Attempt, CraftResult
    from prompt2craft.pipeline.strategies import Strategy, Turn, strategies
    from prompt2craft.prompt.build import Prompt, PromptTemplates, build_prompt
    from prompt2craft.prompt.image import EncodedImage, encode_image
    from prompt2craft.registry import Registry, to_config
    from prompt2craft.stages.format.limits import DEFAULT_LIMITS, ParseLimits
    from prompt2craft.stages.format.parse import FORMAT_CODES, PlanResult, parse_plan
    from prompt2craft.stages.judge import Judge, judge
    from prompt2craft.stages.physics.functions.base import (
        FunctionTest,
        Outcome,
        function_test,
        function_tests,
    )
    from prompt2craft.stages.physics.mujoco_model import build_model, export_mjcf
    from prompt2craft.stages.physics.render import render_png
    from prompt2craft.stages.physics.settings import PhysicsSettings
    from prompt2craft.stages.physics.simulation import FailureLimits, Simulation
    from prompt2craft.stages.physics.stage import run_function_test
    from prompt2craft.stages.position.kernel import GeometryKernel, geometry_kernels, get_kernel
    from prompt2craft.stages.position.placement import PlacementResult, PlacementSettings, place
    from prompt2craft.stages.position.stage import PositionResult, check_position
    from prompt2craft.stages.validation import (
        DEFAULT_VALIDATORS,
        ValidationContext,
        Validator,
        run_validators,
        validators,
    )
