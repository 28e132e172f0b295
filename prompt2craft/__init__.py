"""prompt2craft: functional craft assemblies from an image with LLMs (`import prompt2craft as p2c`).

The facade: ``__all__`` holds what a notebook user calls, subclasses, reads back or catches (about
fifty names, grouped below); everything else is imported from the module that defines it
(docs/registries.md, "The public API"). Names are loaded on first use, so ``import prompt2craft``
stays light (no litellm, mujoco, coal, manifold3d, trimesh or Pillow).

The names that left the facade in 0.1 (``_DEPRECATED``) still resolve as ``p2c.<name>`` for one
release, each access with a ``DeprecationWarning`` that names the import to use instead.
"""

from __future__ import annotations

import importlib
import warnings
from typing import TYPE_CHECKING, Any

from prompt2craft.versions import PROMPT2CRAFT_VERSION as __version__

_EXPORTS: dict[str, str] = {
    # run the method: generate, judge, repair
    "Pipeline": "prompt2craft.pipeline.pipeline",
    "CraftResult": "prompt2craft.pipeline.result",
    "Attempt": "prompt2craft.pipeline.result",
    "Verdict": "prompt2craft.model.verdict",
    "judge": "prompt2craft.stages.judge",
    "Judge": "prompt2craft.stages.judge",
    "repair": "prompt2craft.pipeline.repair",
    "RepairResult": "prompt2craft.pipeline.repair",
    "CriticRound": "prompt2craft.pipeline.result",
    # the stages one by one (the README's walk-through)
    "build_prompt": "prompt2craft.prompt.build",
    "PromptTemplates": "prompt2craft.prompt.build",
    "parse_plan": "prompt2craft.stages.format.parse",
    "PlanResult": "prompt2craft.stages.format.parse",
    "check_position": "prompt2craft.stages.position.stage",
    "run_function_test": "prompt2craft.stages.physics.stage",
    # plans, scenes, categories
    "CraftPlan": "prompt2craft.model.plan",
    "Part": "prompt2craft.model.plan",
    "Connection": "prompt2craft.model.plan",
    "Scene": "prompt2craft.model.scene",
    "default_scene": "prompt2craft.model.scene",
    "load_scene": "prompt2craft.model.scene",
    "Category": "prompt2craft.model.category",
    "get_category": "prompt2craft.model.category",
    "register_category": "prompt2craft.model.category",
    # what a stage found
    "Failure": "prompt2craft.model.reports",
    "StageReport": "prompt2craft.model.reports",
    "Rule": "prompt2craft.model.rules",
    "FunctionResult": "prompt2craft.model.reports",
    # extending: base classes, the registries, specs
    "Validator": "prompt2craft.stages.validation",
    "DEFAULT_VALIDATORS": "prompt2craft.stages.validation",
    "FunctionTest": "prompt2craft.stages.physics.functions.base",
    "Outcome": "prompt2craft.stages.physics.functions.base",
    "function_test": "prompt2craft.stages.physics.functions.base",
    "Strategy": "prompt2craft.pipeline.strategies",
    "Critic": "prompt2craft.pipeline.critics",
    "llm_backends": "prompt2craft.llm.base",
    "validators": "prompt2craft.stages.validation",
    "function_tests": "prompt2craft.stages.physics.functions.base",
    "strategies": "prompt2craft.pipeline.strategies",
    "critics": "prompt2craft.pipeline.critics",
    "categories": "prompt2craft.model.category",
    "geometry_kernels": "prompt2craft.stages.position.kernel",
    "part_generators": "prompt2craft.evaluation.baseline",
    "to_config": "prompt2craft.registry",
    # LLM backends and settings
    "get_backend": "prompt2craft.llm",
    "LLMRequest": "prompt2craft.model.exchange",
    "LLMResponse": "prompt2craft.model.exchange",
    "PhysicsSettings": "prompt2craft.stages.physics.settings",
    # evaluation
    "sweep": "prompt2craft.evaluation.sweep",
    "evaluate": "prompt2craft.evaluation.sweep",
    "estimate_sweep": "prompt2craft.evaluation.estimate",
    "estimate_evaluate": "prompt2craft.evaluation.estimate",
    "SweepEstimate": "prompt2craft.evaluation.estimate",
    "SweepResult": "prompt2craft.evaluation.sweep",
    "report": "prompt2craft.evaluation.report",
    "Report": "prompt2craft.evaluation.report",
    "load_dataset": "prompt2craft.evaluation.dataset",
    "shape_similarity": "prompt2craft.evaluation.metrics",
    "image_similarity": "prompt2craft.pipeline.image_similarity",
    "ImageSimilarity": "prompt2craft.pipeline.image_similarity",
    "object_mask": "prompt2craft.pipeline.image_similarity",
    "ObjectMask": "prompt2craft.pipeline.image_similarity",
    # errors (the rest of the hierarchy: prompt2craft.errors)
    "Prompt2CraftError": "prompt2craft.errors",
    "ConfigurationError": "prompt2craft.errors",
    "InternalError": "prompt2craft.errors",
    "LLMError": "prompt2craft.errors",
}
"""The facade: name -> the module that defines it."""

_DEPRECATED: dict[str, str] = {
    "SceneError": "prompt2craft.errors",
    "CategoryError": "prompt2craft.errors",
    "ImageError": "prompt2craft.errors",
    "RegistryError": "prompt2craft.errors",
    "DuplicateRegistrationError": "prompt2craft.errors",
    "UnknownComponentError": "prompt2craft.errors",
    "MeshError": "prompt2craft.errors",
    "RenderError": "prompt2craft.errors",
    "CraftModelError": "prompt2craft.errors",
    "Modification": "prompt2craft.model.plan",
    "Face": "prompt2craft.model.plan",
    "CylinderAxis": "prompt2craft.model.plan",
    "ContactType": "prompt2craft.model.plan",
    "JointType": "prompt2craft.model.plan",
    "plan_json_schema": "prompt2craft.model.plan",
    "ParseLimits": "prompt2craft.stages.format.limits",
    "DEFAULT_LIMITS": "prompt2craft.stages.format.limits",
    "FORMAT_CODES": "prompt2craft.stages.format.parse",
    "Assembly": "prompt2craft.model.assembly",
    "PosedPart": "prompt2craft.model.assembly",
    "HoleCut": "prompt2craft.model.assembly",
    "place": "prompt2craft.stages.position.placement",
    "PlacementSettings": "prompt2craft.stages.position.placement",
    "PlacementResult": "prompt2craft.stages.position.placement",
    "PositionResult": "prompt2craft.stages.position.stage",
    "get_kernel": "prompt2craft.stages.position.kernel",
    "GeometryKernel": "prompt2craft.stages.position.kernel",
    "ValidationContext": "prompt2craft.stages.validation",
    "run_validators": "prompt2craft.stages.validation",
    "build_model": "prompt2craft.stages.physics.mujoco_model",
    "export_mjcf": "prompt2craft.stages.physics.mujoco_model",
    "render_png": "prompt2craft.stages.physics.render",
    "Simulation": "prompt2craft.stages.physics.simulation",
    "FailureLimits": "prompt2craft.stages.physics.simulation",
    "CuboidObject": "prompt2craft.model.scene",
    "CylinderObject": "prompt2craft.model.scene",
    "Heuristics": "prompt2craft.model.category",
    "load_category": "prompt2craft.model.category",
    "Prompt": "prompt2craft.prompt.build",
    "encode_image": "prompt2craft.prompt.image",
    "EncodedImage": "prompt2craft.prompt.image",
    "LLMBackend": "prompt2craft.llm.base",
    "Turn": "prompt2craft.pipeline.strategies",
    "CachedBackend": "prompt2craft.pipeline.cache",
    "export_assembly": "prompt2craft.pipeline.export",
    "load_exported": "prompt2craft.pipeline.export",
    "Registry": "prompt2craft.registry",
    "craft_similarity": "prompt2craft.evaluation.metrics",
    "SimilarityResult": "prompt2craft.evaluation.metrics",
    "load_mesh": "prompt2craft.evaluation.metrics",
    "Dataset": "prompt2craft.evaluation.dataset",
    "baseline": "prompt2craft.evaluation.baseline",
    "BaselineResult": "prompt2craft.evaluation.baseline",
}
"""Names that left the facade in 0.1 -> the module to import them from; removed in 0.2."""

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is not None:
        value = getattr(importlib.import_module(module), name)
        globals()[name] = value
        return value
    module = _DEPRECATED.get(name)
    if module is not None:  # not cached: every access warns
        warnings.warn(
            f"prompt2craft.{name} is deprecated and leaves the top-level namespace in 0.2: "
            f"use `from {module} import {name}`",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(importlib.import_module(module), name)
    raise AttributeError(f"module 'prompt2craft' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__


if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs: exactly the names of _EXPORTS
    from prompt2craft.errors import ConfigurationError, InternalError, LLMError, Prompt2CraftError
    from prompt2craft.evaluation.baseline import part_generators
    from prompt2craft.evaluation.dataset import load_dataset
    from prompt2craft.evaluation.estimate import SweepEstimate, estimate_evaluate, estimate_sweep
    from prompt2craft.evaluation.metrics import shape_similarity
    from prompt2craft.evaluation.report import Report, report
    from prompt2craft.evaluation.sweep import SweepResult, evaluate, sweep
    from prompt2craft.llm import get_backend
    from prompt2craft.llm.base import llm_backends
    from prompt2craft.model.category import Category, categories, get_category, register_category
    from prompt2craft.model.exchange import LLMRequest, LLMResponse
    from prompt2craft.model.plan import Connection, CraftPlan, Part
    from prompt2craft.model.reports import Failure, FunctionResult, StageReport
    from prompt2craft.model.rules import Rule
    from prompt2craft.model.scene import Scene, default_scene, load_scene
    from prompt2craft.model.verdict import Verdict
    from prompt2craft.pipeline.critics import Critic, critics
    from prompt2craft.pipeline.image_similarity import (
        ImageSimilarity,
        ObjectMask,
        image_similarity,
        object_mask,
    )
    from prompt2craft.pipeline.pipeline import Pipeline
    from prompt2craft.pipeline.repair import RepairResult, repair
    from prompt2craft.pipeline.result import Attempt, CraftResult, CriticRound
    from prompt2craft.pipeline.strategies import Strategy, strategies
    from prompt2craft.prompt.build import PromptTemplates, build_prompt
    from prompt2craft.registry import to_config
    from prompt2craft.stages.format.parse import PlanResult, parse_plan
    from prompt2craft.stages.judge import Judge, judge
    from prompt2craft.stages.physics.functions.base import (
        FunctionTest,
        Outcome,
        function_test,
        function_tests,
    )
    from prompt2craft.stages.physics.settings import PhysicsSettings
    from prompt2craft.stages.physics.stage import run_function_test
    from prompt2craft.stages.position.kernel import geometry_kernels
    from prompt2craft.stages.position.stage import check_position
    from prompt2craft.stages.validation import DEFAULT_VALIDATORS, Validator, validators
