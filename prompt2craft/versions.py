"""Versions of Python and of the packages a verdict depends on, from ``importlib.metadata`` only."""

from __future__ import annotations

import platform
from collections.abc import Iterable, Mapping
from importlib import metadata

PROMPT2CRAFT_VERSION = "0.1.0"
"""This release (``prompt2craft.__version__``; the same as ``version`` in pyproject.toml)."""

PACKAGES = ("prompt2craft", "mujoco", "manifold3d", "coal", "numpy", "trimesh", "litellm")
"""The packages ``versions()`` reports: the library and the engines behind a verdict (a physics
verdict can change with MuJoCo, a collision or a hole with coal and manifold3d)."""

LOCK_FILE = "lock.toml"
"""The package data file (``prompt2craft/data/``) with the versions ``requirements/lock.txt``
pins for ``PACKAGES`` (written by ``tools/lock.py``)."""


def versions(extra: Iterable[str] = ()) -> dict[str, str | None]:
    """``{"python": "3.11.7", "prompt2craft": "0.1.0", "mujoco": ..., ...}``: the running
    Python and the installed version of each of ``PACKAGES`` (and of ``extra``); None for a
    package that is not installed."""
    found: dict[str, str | None] = {"python": platform.python_version()}
    for name in (*PACKAGES, *extra):
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = None
    return found


def locked() -> dict[str, str]:
    """The versions ``requirements/lock.txt`` pins for ``PACKAGES`` (``python``: the
    ``major.minor`` it was resolved for), from the package data ``data/lock.toml``; empty when
    the file is missing (a source tree without it)."""
    from importlib import resources

    try:
        text = (
            resources.files("prompt2craft").joinpath("data").joinpath(LOCK_FILE).read_text("utf-8")
        )
    except (FileNotFoundError, OSError):
        return {}
    return parse_lock_toml(text)


def parse_lock_toml(text: str) -> dict[str, str]:
    """The ``[versions]`` table of a ``lock.toml`` as ``{name: version}``."""
    import tomllib

    table = tomllib.loads(text).get("versions", {})
    return {str(name): str(version) for name, version in table.items()}


def differences(
    recorded: Mapping[str, str | None], reference: Mapping[str, str | None]
) -> dict[str, tuple[str | None, str | None]]:
    """``{name: (recorded, reference)}`` for each package both name whose versions differ;
    ``python`` compares only ``major.minor`` when either side gives no more."""
    found: dict[str, tuple[str | None, str | None]] = {}
    for name in sorted(set(recorded) & set(reference)):
        mine, theirs = recorded[name], reference[name]
        if name == "python" and mine is not None and theirs is not None:
            depth = min(mine.count("."), theirs.count(".")) + 1
            if mine.split(".")[:depth] == theirs.split(".")[:depth]:
                continue
        if mine != theirs:
            found[name] = (mine, theirs)
    return found
