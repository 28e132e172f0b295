"""Choosing MuJoCo's OpenGL backend, for rendering only (EGL, else OSMesa).

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when its GL context module is loaded, which
``import mujoco`` does. Only rendering needs a backend, so only ``render_png`` calls this module:
building a model, running a function test or exporting MJCF never looks at OpenGL (an invalid
``MUJOCO_GL`` cannot break them, see ``physics.mujoco_import``). ``configure_gl`` sets
``MUJOCO_GL``, if the user did not (an empty value counts as unset): ``egl`` when ``libEGL``
loads, else ``osmesa`` when ``libOSMesa`` loads. If prompt2craft itself imported mujoco earlier
(to simulate), ``mujoco_for_rendering`` reloads MuJoCo's GL context module so the choice takes
effect; a process whose own code imported mujoco first keeps the backend it had. Importing this
module does not import mujoco.
"""

from __future__ import annotations

import ctypes
import importlib
import os
import sys
import threading
from types import ModuleType

from prompt2craft.stages.physics.mujoco_import import gl_loaded_with, normalized_gl, record_gl

PACKAGES = {
    "egl": "libegl1 libegl-mesa0 libgl1-mesa-dri",
    "osmesa": "libosmesa6",
}
"""Debian/Ubuntu packages that provide each headless backend (Mesa's software renderer)."""

_LIBRARIES = {
    "egl": ("libEGL.so.1", "libEGL.so"),
    "osmesa": ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"),
}

_GL_CONTEXT_MODULES = ("mujoco.rendering.classic.gl_context", "mujoco.gl_context")
"""Where MuJoCo keeps its chosen ``GLContext`` (4.x; 3.x and 4.x's compatibility wrapper)."""

_CHOSEN: dict[str, str] = {}  # what configure_gl decided, for error messages
_LOCK = threading.Lock()
_LATE = "mujoco was imported before prompt2craft could choose a backend"


def _loads(backend: str) -> bool:
    for name in _LIBRARIES[backend]:
        try:
            ctypes.CDLL(name)
        except OSError:
            continue
        return True
    return False


def _user_value() -> str | None:
    """``MUJOCO_GL`` as set in the process; an empty value is the same as unset."""
    return os.environ.get("MUJOCO_GL") or None


def configure_gl() -> str | None:
    """Choose MuJoCo's OpenGL backend for rendering.

    Respects a ``MUJOCO_GL`` the user set (non-empty). Otherwise sets it to ``egl`` when
    ``libEGL`` loads, else ``osmesa`` when ``libOSMesa`` loads, else leaves it unset (rendering
    will raise ``RenderError``); unless the process's own code imported mujoco before
    prompt2craft did, since its backend cannot be changed then. Cheap: a few ``dlopen``, once.

    Returns:
        The backend in effect (``MUJOCO_GL``), or None when unset.
    """
    current = _user_value()
    if current is not None or _CHOSEN:
        return current
    if "mujoco" in sys.modules and gl_loaded_with() is None:
        _CHOSEN["late"] = _LATE
        return None
    for backend in ("egl", "osmesa"):
        if _loads(backend):
            os.environ["MUJOCO_GL"] = backend
            _CHOSEN["backend"] = backend
            return backend
    _CHOSEN["backend"] = ""
    return None


def describe_backend() -> str:
    """The backend in effect, and who chose it, for error messages."""
    value = _user_value()
    if value is None:
        late = f"; {_LATE}" if _CHOSEN.get("late") else ""
        return f"MUJOCO_GL unset (MuJoCo's default GLFW backend, which needs a display{late})"
    origin = "chosen by prompt2craft" if _CHOSEN.get("backend") == value else "set in the process"
    return f"MUJOCO_GL={value!r} ({origin})"


def mujoco_for_rendering() -> ModuleType:
    """``mujoco``, with its OpenGL context following the backend in effect (``configure_gl``).

    Raises:
        Exception: whatever mujoco raises for a bad backend (e.g. ``RuntimeError`` for an
            invalid ``MUJOCO_GL``); ``render_png`` turns it into a ``RenderError``.
    """
    with _LOCK:  # one thread chooses and (re)loads the backend; the others then see it
        return _mujoco_for_rendering()


def _mujoco_for_rendering() -> ModuleType:
    configure_gl()
    wanted = normalized_gl(os.environ.get("MUJOCO_GL"))
    if "mujoco" not in sys.modules:
        module = importlib.import_module("mujoco")  # loads the GL context with ``wanted``
        record_gl(wanted)
        return module
    module = sys.modules["mujoco"]
    loaded = gl_loaded_with()
    if loaded is not None and loaded != wanted:  # prompt2craft imported mujoco to simulate
        for name in _GL_CONTEXT_MODULES:
            context = sys.modules.get(name)
            if context is not None:
                importlib.reload(context)  # reads MUJOCO_GL again; raises on a bad value
        new = sys.modules.get(_GL_CONTEXT_MODULES[0]) or sys.modules.get(_GL_CONTEXT_MODULES[1])
        if new is not None and hasattr(new, "GLContext"):
            module.GLContext = new.GLContext  # type: ignore[attr-defined]
        record_gl(wanted)
    return module


def gl_context_class(module: ModuleType) -> type | None:
    """The ``GLContext`` class MuJoCo's renderer would use now (after ``mujoco_for_rendering``),
    or None when MuJoCo has none (``MUJOCO_GL`` disables OpenGL)."""
    for name in _GL_CONTEXT_MODULES:
        context = sys.modules.get(name)
        if context is not None:
            found = getattr(context, "GLContext", None)
            return found if isinstance(found, type) else None
    found = getattr(module, "GLContext", None)
    return found if isinstance(found, type) else None


def choose_before_simulating() -> str | None:
    """``configure_gl`` now, for a process that will render after simulating (the CLI's
    ``generate``): mujoco's first import then loads the chosen backend's GL context at once,
    instead of GLFW's (MuJoCo's default, about 50 ms, which rendering never uses) and a reload
    of it when rendering. Does nothing once mujoco is imported. Cheap: a few ``dlopen``.

    Returns:
        The backend in effect (``MUJOCO_GL``), or None when unset.
    """
    with _LOCK:
        if "mujoco" in sys.modules:
            return _user_value()
        return configure_gl()
