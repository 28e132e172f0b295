"""Offscreen PNG renders of a craft's MuJoCo model (EGL, else OSMesa; ``RenderError`` otherwise).

The OpenGL backend is chosen here, when rendering, and nowhere else (``physics.gl``): unless the
user set ``MUJOCO_GL``, ``egl`` when ``libEGL`` loads, else ``osmesa`` when ``libOSMesa`` loads.
Loading the backend or creating the OpenGL context fails with a ``RenderError`` that names the
backend tried and the Debian packages to install (a setup problem: CLI exit 2). A frame that
fails to render once the context exists is ``RenderInternalError``, both a ``RenderError`` and an
``InternalError`` (prompt2craft's or the driver's failure, not the setup's: CLI exit 70).
Rendering never crashes the interpreter and importing this module does not import mujoco.
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from prompt2craft.errors import ConfigurationError, RenderError, RenderInternalError, internal_error
from prompt2craft.model.assembly import Assembly
from prompt2craft.stages.physics.gl import (
    PACKAGES,
    configure_gl,
    describe_backend,
    mujoco_for_rendering,
)

if TYPE_CHECKING:
    import mujoco

    from prompt2craft.stages.physics.mujoco_model import CraftModel

__all__ = [
    "MAX_RENDER_PIXELS",
    "MAX_RENDER_SIDE_PX",
    "PACKAGES",
    "RenderError",
    "RenderInternalError",
    "check_png_target",
    "check_render_size",
    "configure_gl",
    "render_png",
]

MAX_RENDER_SIDE_PX = 4096
"""Widest and tallest render (pixels)."""

MAX_RENDER_PIXELS = 16_000_000
"""Most pixels in one render (16 Mpx, e.g. 4096 x 3906): a render's memory grows with its
pixels (measured: 2048 x 2048 peaks near 0.55 GB, 4096 x 4096 near 1.4 GB, 8192 x 8192 near
4.7 GB), so a size over the cap is refused before anything is allocated."""


def _render_error(what: str, error: BaseException) -> RenderError:
    packages = " ".join(PACKAGES.values())
    return RenderError(
        f"offscreen rendering failed: {what} with {describe_backend()}: "
        f"{type(error).__name__}: {str(error).strip().rstrip('.')}. "
        "Install Mesa's headless backends "
        f"(`apt-get install --no-install-recommends {packages}`) and set MUJOCO_GL=egl "
        f"(packages {PACKAGES['egl']}) or MUJOCO_GL=osmesa (package {PACKAGES['osmesa']}) "
        "before mujoco is first imported: a process whose own code imported mujoco first "
        "cannot switch backends."
    )


def check_render_size(width: Any, height: Any) -> None:
    """Refuse a render size that is not 1..``MAX_RENDER_SIDE_PX`` a side and at most
    ``MAX_RENDER_PIXELS`` in all.

    Raises:
        ConfigurationError: which limit, and the size asked for.
    """
    for name, value in (("width", width), ("height", height)):
        if not (
            isinstance(value, int)
            and not isinstance(value, bool)
            and 1 <= value <= MAX_RENDER_SIDE_PX
        ):
            raise ConfigurationError(
                f"render {name} must be 1..{MAX_RENDER_SIDE_PX} pixels, got {value!r}"
            )
    if width * height > MAX_RENDER_PIXELS:
        raise ConfigurationError(
            f"a {width} x {height} render has {width * height:,} pixels, more than the limit of "
            f"{MAX_RENDER_PIXELS:,} (16 Mpx) that bounds a render's memory (about "
            f"{width * height * 85 / 1e9:.1f} GB at this size); choose a smaller size"
        )


def check_png_target(path: str | Path) -> Path:
    """Refuse a render target whose suffix is not ``.png`` (renders are PNG data), or that
    ``files.check_target`` refuses (a folder, a symlink, a special file, a missing folder).

    Raises:
        ConfigurationError: what is wrong and how to fix it.
    """
    from prompt2craft.files import check_target

    target = Path(path)
    if target.suffix.lower() != ".png":
        suggestion = target.with_suffix(".png") if target.name else Path("render.png")
        raise ConfigurationError(
            f"cannot write {target}: renders are PNG images, so the file name must end in .png "
            f"(got {target.suffix or 'no suffix'!r}); use e.g. {suggestion}"
        )
    check_target(target)
    return target


def _import_mujoco() -> Any:
    try:
        return mujoco_for_rendering()
    except Exception as error:  # e.g. an invalid MUJOCO_GL makes loading the GL context fail
        raise _render_error("loading MuJoCo's OpenGL backend", error) from error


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
        path: Also write the PNG there (a ``.png`` name; parent folders are created, an
            existing file is replaced atomically, a symlink or special file is refused).
        width: Image width (pixels).
        height: Image height (pixels).
        camera: A camera name of the model (``iso``, ``front``, ``side``, ``top``, or one added
            by ``customize``) or a camera id; the built-in ones follow the centre of mass.
        data: The state to draw (default: the initial pose).

    Returns:
        The PNG file's bytes.

    Raises:
        ConfigurationError: a bad size (over ``MAX_RENDER_SIDE_PX`` a side or
            ``MAX_RENDER_PIXELS`` in all), an unknown camera (the message lists the cameras), or
            a ``path`` that cannot be written.
        RenderError: no OpenGL backend could render (see the module docstring).
    """
    check_render_size(width, height)
    target = None if path is None else Path(path)
    if target is not None:
        if target.suffix.lower() != ".png":
            check_png_target(target)  # raises: the suffix is wrong
        check_png_target(target)  # the folder must exist: nothing is created silently
    mj = _import_mujoco()
    from PIL import Image

    from prompt2craft.stages.physics.mujoco_model import build_model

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
        found = internal_error(
            f"MuJoCo rendering a frame with {describe_backend()}",
            error,
            library="mujoco",
            outcome="nothing was rendered",
        )
        raise RenderInternalError(str(found), component=found.component) from error
    finally:
        renderer.close()
    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, format="PNG")
    png = buffer.getvalue()
    if target is not None:
        from prompt2craft.files import write_atomic

        write_atomic({target: png})
    return png
