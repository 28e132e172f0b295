"""What the commands read: plan or answer files, scenes, categories and function test names."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from prompt2craft.cli.output import PROG
from prompt2craft.errors import ConfigurationError, SceneError

if TYPE_CHECKING:  # the CLI imports the library lazily, inside each subcommand
    from prompt2craft.model.category import Category
    from prompt2craft.model.scene import Scene
    from prompt2craft.model.verdict import Verdict


def load_scene(path: str | None) -> Scene:
    """The scene from ``--scene PATH``, or the default scene."""
    from prompt2craft.model.scene import default_scene, load_scene

    if path is None:
        return default_scene()
    try:
        return load_scene(path)
    except SceneError as error:
        raise SceneError(
            f"{error}\nFix the scene file (prompt2craft/data/default_scene.toml shows the "
            f"format), or leave out --scene to use the default scene."
        ) from None


def get_category(name: str) -> Category:
    """The registered category; an unknown name raises ``UnknownComponentError`` (did you mean)."""
    from prompt2craft.model.category import categories

    return categories.get(name)


def function_name(name: str | None) -> str | None:
    """A registered function test name, checked before any work (did-you-mean on a typo)."""
    if name is None:
        return None
    from prompt2craft.stages.physics.functions.base import function_tests

    return function_tests.entry(name).name


def read_input(path: str) -> bytes:
    """A plan or answer file, read within ``MAX_PLAN_FILE_BYTES`` (FIFOs and devices refused)."""
    from prompt2craft.files import MAX_PLAN_FILE_BYTES, read_bounded

    try:
        return read_bounded(path, MAX_PLAN_FILE_BYTES, "plan or answer file")
    except ConfigurationError as error:
        raise ConfigurationError(
            f"{error}. A plan JSON file or a saved LLM answer is expected, e.g. "
            f"examples/responses/hammer.md (write a template with "
            f"'{PROG} template hammer > hammer.json')."
        ) from None


def judge_file(args: argparse.Namespace, *, function: str | None = None) -> Verdict:
    """Read ``args.file`` and judge it (format, position, and physics when a test is named)."""
    from prompt2craft.stages.judge import judge

    test = function_name(function)
    data = read_input(args.file)
    scene = load_scene(args.scene)
    return judge(data, function_test=test, scene=scene, seed=getattr(args, "seed", 0))
