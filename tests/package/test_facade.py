"""The public API: the ``p2c`` facade, its deprecated names, packages that hide none of their
modules, and one exception hierarchy (docs/registries.md, "The public API")."""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import warnings
from pathlib import Path
from types import ModuleType

import pytest

import prompt2craft as p2c
from prompt2craft.errors import Prompt2CraftError

PACKAGE_DIR = Path(p2c.__file__).parent

NAMES_BEFORE_THE_FACADE = [
    "Assembly", "Attempt", "BaselineResult", "CachedBackend", "Category", "CategoryError",
    "ConfigurationError", "Connection", "ContactType", "CraftModelError", "CraftPlan",
    "CraftResult", "CuboidObject", "CylinderAxis", "CylinderObject", "DEFAULT_LIMITS",
    "DEFAULT_VALIDATORS", "Dataset", "DuplicateRegistrationError", "EncodedImage", "FORMAT_CODES",
    "Face", "Failure", "FailureLimits", "FunctionResult", "FunctionTest", "GeometryKernel",
    "Heuristics", "HoleCut", "ImageError", "JointType", "Judge", "LLMBackend", "LLMError",
    "LLMRequest", "LLMResponse", "MeshError", "Modification", "Outcome", "ParseLimits", "Part",
    "Pipeline", "PlacementResult", "PlacementSettings", "PlanResult", "PosedPart",
    "PositionResult", "PhysicsSettings", "Prompt", "Prompt2CraftError", "PromptTemplates",
    "Registry", "RegistryError", "RenderError", "RepairResult", "Report", "Scene", "SceneError",
    "SimilarityResult", "Simulation", "StageReport", "Strategy", "SweepResult", "Turn",
    "UnknownComponentError", "ValidationContext", "Validator", "Verdict", "baseline",
    "build_model", "build_prompt", "categories", "check_position", "craft_similarity",
    "default_scene", "encode_image", "export_assembly", "export_mjcf", "function_test",
    "function_tests", "geometry_kernels", "get_backend", "get_category", "get_kernel", "judge",
    "llm_backends", "load_category", "load_dataset", "load_exported", "load_mesh", "load_scene",
    "parse_plan", "part_generators", "place", "plan_json_schema", "register_category",
    "render_png", "repair", "report", "run_function_test", "run_validators", "shape_similarity",
    "strategies", "sweep", "to_config", "validators",
]  # fmt: skip
"""Every name ``p2c`` exported before it became a facade: each must still resolve."""


def _modules() -> tuple[list[str], list[str]]:
    """Every module and every package of prompt2craft (``__main__`` aside: importing it runs
    the command line)."""
    modules, packages = ["prompt2craft"], ["prompt2craft"]
    for info in pkgutil.walk_packages(p2c.__path__, "prompt2craft."):
        if info.name.rsplit(".", 1)[-1] != "__main__":
            modules.append(info.name)
            if info.ispkg:
                packages.append(info.name)
    return sorted(modules), sorted(packages)


MODULES, PACKAGES = _modules()


# ---------------------------------------------------------------------------- the facade


def _type_checking_imports() -> dict[str, str]:
    """``{name: module}`` of the imports in ``prompt2craft/__init__.py``'s TYPE_CHECKING block."""
    tree = ast.parse((PACKAGE_DIR / "__init__.py").read_text())
    blocks = [
        node
        for node in tree.body
        if isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING"
    ]
    assert len(blocks) == 1
    found: dict[str, str] = {}
    for node in ast.walk(blocks[0]):
        if isinstance(node, ast.ImportFrom):
            for alias in node.names:
                name = alias.asname or alias.name
                assert name not in found, f"{name} imported twice"
                assert node.module is not None
                found[name] = node.module
    return found


def test_the_type_checking_block_imports_exactly_the_facade() -> None:
    imports = _type_checking_imports()
    assert set(imports) == set(p2c.__all__) - {"__version__"}
    assert imports == p2c._EXPORTS  # each from the module the lazy loader uses


def test_the_facade_is_small_sorted_and_listed_by_dir() -> None:
    assert 40 <= len(p2c.__all__) <= 70
    assert p2c.__all__ == ["__version__", *sorted(p2c._EXPORTS)]
    assert dir(p2c) == sorted(p2c.__all__)
    assert not set(p2c._EXPORTS) & set(p2c._DEPRECATED)


@pytest.mark.parametrize("name", sorted(p2c._EXPORTS))
def test_every_facade_name_resolves_without_a_warning(name: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        value = getattr(p2c, name)
    assert value is getattr(importlib.import_module(p2c._EXPORTS[name]), name)


@pytest.mark.parametrize("name", sorted(p2c._DEPRECATED))
def test_a_deprecated_name_warns_with_its_new_import_and_is_the_same_object(name: str) -> None:
    module = p2c._DEPRECATED[name]
    with pytest.warns(DeprecationWarning, match=rf"use `from {module} import {name}`") as caught:
        value = getattr(p2c, name)
    assert caught[0].filename == __file__  # the warning points at the caller
    assert value is getattr(importlib.import_module(module), name)
    assert name not in p2c.__all__ and name not in dir(p2c)
    with pytest.warns(DeprecationWarning):  # warns every time: never cached on the module
        getattr(p2c, name)


def test_from_import_of_a_deprecated_name_warns() -> None:
    with pytest.warns(DeprecationWarning, match="prompt2craft.place is deprecated"):
        from prompt2craft import place
    from prompt2craft.stages.position.placement import place as placement_place

    assert place is placement_place


def test_every_name_of_the_old_namespace_still_resolves() -> None:
    assert set(NAMES_BEFORE_THE_FACADE) <= set(p2c._EXPORTS) | set(p2c._DEPRECATED)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        for name in NAMES_BEFORE_THE_FACADE:
            assert getattr(p2c, name) is not None


def test_an_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        p2c.no_such_name  # noqa: B018


# ---------------------------------------------------------------------------- the packages


@pytest.mark.parametrize("name", PACKAGES)
def test_no_package_exports_a_name_that_hides_one_of_its_modules(name: str) -> None:
    """``from prompt2craft.evaluation import report`` must not be able to mean a function while
    ``prompt2craft.evaluation.report`` is a module: a package's names are its modules or other
    names, never both."""
    package = importlib.import_module(name)
    modules = {info.name for info in pkgutil.iter_modules(package.__path__)}
    exported = set(getattr(package, "__all__", ())) | {
        attr for attr in vars(package) if not attr.startswith("_")
    }
    for attr in sorted(exported & modules):
        value = getattr(package, attr)
        assert isinstance(value, ModuleType) and value.__name__ == f"{name}.{attr}", (
            f"{name}.{attr} is a module, but {name} exports {attr} = {value!r}"
        )


# ---------------------------------------------------------------------------- the exceptions


def _is_exception(node: ast.ClassDef) -> bool:
    names = {ast.unparse(base).rsplit(".", 1)[-1] for base in node.bases}
    return any(n.endswith(("Error", "Exception", "Exit", "Interrupt", "Aborted")) for n in names)


@pytest.mark.parametrize("name", MODULES)
def test_every_exception_is_in_errors_and_derives_from_prompt2craft_error(name: str) -> None:
    """Public exceptions live in ``prompt2craft/errors.py`` and derive from
    ``Prompt2CraftError``; elsewhere only private control-flow exceptions (``_Stop`` of
    ``stages/physics/simulation.py``, caught by the physics stage), which never reach a caller."""
    module = importlib.import_module(name)
    defined = [
        value
        for value in vars(module).values()
        if inspect.isclass(value)
        and issubclass(value, BaseException)
        and value.__module__ == module.__name__
    ]
    for cls in defined:
        if name == "prompt2craft.errors":
            assert issubclass(cls, Prompt2CraftError), f"{cls.__name__} is no Prompt2CraftError"
        else:
            assert cls.__name__.startswith("_"), (
                f"{name}.{cls.__name__}: a public exception belongs in prompt2craft/errors.py"
            )
    source = inspect.getsource(module)
    nested = [
        node.name
        for top in ast.parse(source).body
        if not isinstance(top, ast.ClassDef)
        for node in ast.walk(top)
        if isinstance(node, ast.ClassDef) and _is_exception(node)
    ]
    assert all(n.startswith("_") for n in nested), f"{name}: exceptions defined inside {nested}"


def test_the_exception_walk_sees_every_module() -> None:
    files = {
        ".".join(("prompt2craft", *path.relative_to(PACKAGE_DIR).with_suffix("").parts))
        for path in PACKAGE_DIR.rglob("*.py")
        if path.name != "__main__.py"
    }
    assert {name.removesuffix(".__init__") for name in files} == set(MODULES)
