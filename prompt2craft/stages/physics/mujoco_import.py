"""Importing mujoco for simulation, so that an OpenGL setting meant for rendering cannot break it.

mujoco reads ``MUJOCO_GL`` when it is first imported (its GL context module is imported by
``import mujoco``) and raises ``RuntimeError`` on a value it does not know: ``MUJOCO_GL=bogus``
would make every model build fail, although simulation and MJCF export need no OpenGL at all.
``import_mujoco`` imports it as usual and, only when that fails on ``MUJOCO_GL``, imports it
again with GL disabled and puts the user's value back; rendering (``physics.gl``) then reloads
MuJoCo's GL context module with the value in effect and reports a bad one as a ``RenderError``.
No OpenGL library is looked for or loaded here.
"""

from __future__ import annotations

import importlib
import os
import sys
import threading
from types import ModuleType

_LOCK = threading.Lock()

_STATE: dict[str, str] = {}
"""``"gl"``: the (normalised) ``MUJOCO_GL`` MuJoCo's GL context module was last loaded with, set
only when prompt2craft made mujoco's first import (then ``physics.gl`` may reload that module)."""

_IMPORTED: list[ModuleType] = []
"""The fully imported ``mujoco`` module, once ``import_mujoco`` has returned it."""

DISABLED = "disable"
"""The ``MUJOCO_GL`` value under which mujoco imports without any OpenGL backend."""


def normalized_gl(value: str | None) -> str:
    """``MUJOCO_GL`` as mujoco reads it (lower case, stripped; unset is ``""``)."""
    return (value or "").strip().lower()


def import_mujoco() -> ModuleType:
    """The ``mujoco`` module, imported without letting a bad ``MUJOCO_GL`` break it.

    A process that already imported mujoco gets it as it is. Thread-safe; cheap after the first
    call (a ``sys.modules`` lookup).

    Raises:
        ImportError: mujoco is not installed (or broken for another reason than ``MUJOCO_GL``).
    """
    if _IMPORTED:
        return _IMPORTED[0]
    # Not ``sys.modules.get("mujoco")``: while one thread runs mujoco's import, sys.modules
    # already holds the partially initialised module, and a second thread handed that one fails
    # on a missing attribute (``MjSpec``). ``importlib.import_module`` waits for an import in
    # progress in another thread; the lock makes the MUJOCO_GL handling below run once.
    with _LOCK:
        if _IMPORTED:
            return _IMPORTED[0]
        already = "mujoco" in sys.modules
        wanted = normalized_gl(os.environ.get("MUJOCO_GL"))
        try:
            module = importlib.import_module("mujoco")
        except RuntimeError as error:
            if "MUJOCO_GL" not in str(error):
                raise
            module = _import_without_gl()
            _STATE["gl"] = DISABLED
        else:
            if not already:
                _STATE["gl"] = wanted
        _IMPORTED.append(module)
        return module


def _import_without_gl() -> ModuleType:
    # The failed import left mujoco's submodules in sys.modules without their package: start
    # from scratch so the package and its submodules are one consistent import.
    for name in [name for name in sys.modules if name == "mujoco" or name.startswith("mujoco.")]:
        del sys.modules[name]
    saved = os.environ.get("MUJOCO_GL")
    os.environ["MUJOCO_GL"] = DISABLED
    try:
        return importlib.import_module("mujoco")
    finally:
        if saved is None:
            os.environ.pop("MUJOCO_GL", None)
        else:
            os.environ["MUJOCO_GL"] = saved


def gl_loaded_with() -> str | None:
    """The ``MUJOCO_GL`` MuJoCo's GL context was loaded with, when prompt2craft imported mujoco
    first (None when mujoco was imported by someone else, or not yet)."""
    return _STATE.get("gl")


def record_gl(value: str) -> None:
    """Record that MuJoCo's GL context module was (re)loaded with ``MUJOCO_GL=value``."""
    _STATE["gl"] = normalized_gl(value)
