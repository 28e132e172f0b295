"""Offscreen PNG renders of a craft's MuJoCo model (EGL, else OSMesa; ``RenderError`` otherwise).

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` once, when ``mujoco`` is first imported.
``configure_gl`` sets it, if the user did not, before prompt2craft first imports mujoco: ``egl``
when ``libEGL`` loads, else ``osmesa`` when ``libOSMesa`` loads. A process that imported mujoco
earlier keeps its backend: rendering then tries it, and any failure becomes a ``RenderError``
that names the backend tried and the Debian packages to install. Rendering never crashes the
interpreter and importing this module does not import mujoco.
"""

from __future__ import annotations

import ctypes
import io
import os
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from prompt2craft.assembly import Assembly
from prompt2craft.errors import ConfigurationError, Prompt2CraftError

if TYPE_CHECKING:
    import mujoco

    from prompt2craft.physics.model import CraftModel

PACKAGES = {
    "egl": "libegl1 libegl-mesa0 libgl1-mesa-dri",
    "osmesa": "libosmesa6",
}
"""Debian/Ubuntu packages that provide each headless backend (Mesa's software renderer)."""

_LIBRARIES = {
    "egl": ("libEGL.so.1", "libEGL.so"),
    "osmesa": ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"),
}

_CHOSEN: dict[str, str] = {}  # what configure_gl decided, for error messages
_LATE = "mujoco was imported before prompt2craft could choose a backend"


class RenderError(Prompt2CraftError, RuntimeError):
    """No OpenGL backend could render offscreen (the message says what was tried and the fix)."""


def _loads(backend: str) -> bool:
    for name in _LIBRARIES[backend]:
        try:
            ctypes.CDLL(name)
        except OSError:
            continue
        return True
    return False


def configure_gl() -> str | None:
    """Choose MuJoCo's OpenGL backend before mujoco is first imported.

    Respects a ``MUJOCO_GL`` the user set. Otherwise, if mujoco is not imported yet, sets it to
    ``egl`` when ``libEGL`` loads, else ``osmesa`` when ``libOSMesa`` loads, else leaves it
    unset (simulation works; rendering will raise ``RenderError``). Cheap: a few ``dlopen``.

    Returns:
        The backend in effect (``MUJOCO_GL``), or None when unset.
    """
    current = os.environ.get("MUJOCO_GL")
    if current is not None or _CHOSEN:
        return current
    if "mujoco" in sys.modules:
        _CHOSEN["late"] = _LATE
        return None
    for backend in ("egl", "osmesa"):
        if _loads(backend):
            os.environ["MUJOCO_GL"] = backend
            _CHOSEN["backend"] = backend
            return backend
    _CHOSEN["backend"] = ""
    return None


def _backend_description() -> str:
    value = os.environ.get("MUJOCO_GL")
    if value is None:
        late = f"; {_LATE}" if _CHOSEN.get("late") else ""
        return f"MUJOCO_GL unset (MuJoCo's default GLFW backend, which needs a display{late})"
    origin = "chosen by prompt2craft" if _CHOSEN.get("backend") == value else "set in the process"
    return f"MUJOCO_GL={value!r} ({origin})"


def _render_error(what: str, error: BaseException) -> RenderError:
    packages = " ".join(PACKAGES.values())
    return RenderError(
        f"offscreen rendering failed: {what} with {_backend_description()}: "
        f"{type(error).__name__}: {str(error).strip().rstrip('.')}. "
        "Install Mesa's headless backends "
        f"(`apt-get install --no-install-recommends {packages}`) and set MUJOCO_GL=egl "
        f"(packages {PACKAGES['egl']}) or MUJOCO_GL=osmesa (package {PACKAGES['osmesa']}) "
        "before mujoco is first imported: a process that already imported mujoco cannot "
        "switch backends."
    )


def _import_mujoco() -> Any:
    configure_gl()
    try:
        import mujoco
    except Exception as error:  # an invalid MUJOCO_GL makes the import itself fail
        raise _render_error("importing mujoco", error) from error
    return mujoco


def render_png(
    craft: CraftModel | Assembly,
    path: str | Path | None = None,
    *,
    width: int = 640,
    height: int = 480,
    camera: str | int = "iso",
    data: mujoco.MjData | None = None,
) -> bytes:
    """Render a craft offscreen to PNG.

    Args:
        craft: A built ``CraftModel``, or an assembly (built with the default settings).
        path: Also write the PNG there (parent folders are created).
        width: Image width (pixels).
        height: Image height (pixels).
        camera: A camera name of the model (``iso``, ``front``, ``side``, ``top``, or one added
            by ``customize``) or a camera id; the built-in ones follow the centre of mass.
        data: The state to draw (default: the initial pose).

    Returns:
        The PNG file's bytes.

    Raises:
        ConfigurationError: a bad size or an unknown camera (the message lists the cameras).
        RenderError: no OpenGL backend could render (see the module docstring).
    """
    for name, value in (("width", width), ("height", height)):
        if not (isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= 8192):
            raise ConfigurationError(f"render_png {name} must be 1..8192 pixels, got {value!r}")
    mj = _import_mujoco()
    from PIL import Image

    from prompt2craft.physics.model import build_model

    model_of = build_model(craft) if isinstance(craft, Assembly) else craft
    model = model_of.model
    cameras = [model.camera(i).name for i in range(model.ncam)]
    if isinstance(camera, str):
        if camera not in cameras:
            raise ConfigurationError(
                f"unknown camera {camera!r}; cameras are: {', '.join(cameras) or 'none'}"
            )
        camera_id = cameras.index(camera)
    else:
        if not (isinstance(camera, int) and 0 <= camera < model.ncam):
            raise ConfigurationError(f"camera id must be 0..{model.ncam - 1}, got {camera!r}")
        camera_id = camera
    if data is None:
        data = model_of.make_data()
    # The offscreen buffer must hold the image; growing it only affects rendering.
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    try:
        with warnings.catch_warnings():  # GLFW warns before failing; the error says it all
            warnings.simplefilter("ignore")
            renderer = mj.Renderer(model, height=height, width=width)
    except Exception as error:
        raise _render_error("creating the OpenGL context", error) from error
    try:
        renderer.update_scene(data, camera=camera_id)
        pixels = renderer.render()
    except Exception as error:
        raise _render_error("rendering a frame", error) from error
    finally:
        renderer.close()
    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, format="PNG")
    png = buffer.getvalue()
    if path is not None:
        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(png)
    return png
