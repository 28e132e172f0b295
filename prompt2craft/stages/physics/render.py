"""Offscreen PNG renders of a craft's MuJoCo model (EGL, else OSMesa; ``RenderError`` otherwise).

The OpenGL backend is chosen here, when rendering, and nowhere else (``physics.gl``): unless the
user set ``MUJOCO_GL``, ``egl`` when ``libEGL`` loads, else ``osmesa`` when ``libOSMesa`` loads.
Loading the backend or creating the OpenGL context fails with a ``RenderError`` that names the
backend tried and the Debian packages to install (a setup problem: CLI exit 2). A frame that
fails to render once the context exists is ``RenderInternalError``, both a ``RenderError`` and an
``InternalError`` (prompt2craft's or the driver's failure, not the setup's: CLI exit 70).
Rendering never crashes the interpreter and importing this module does not import mujoco.

One OpenGL context per process: the first render creates it and every later render reuses it
(creating one, and the first use of textures in it, costs Mesa's software renderer about 0.2 s
of JIT compilation; a later render in the same context about 0.02 s plus the frame). Each render
makes it current for its own duration only (``as_current``), under a lock, so renders from worker
threads are serialised and never find it current elsewhere; it is freed at exit (``atexit``),
and a forked child or a change of backend gets a fresh one. The per-model part (MuJoCo's
``MjrContext``: textures, meshes, the offscreen framebuffer) is made for each render and freed
after it. ``close_shared_context`` frees the context earlier.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import os
import threading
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
    "close_shared_context",
    "configure_gl",
    "render_png",
    "warm_up",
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
    helper = _RENDER_PROCESS if _RENDER_PROCESS is not None and _RENDER_PROCESS.running() else None
    mj = None if helper is not None else _import_mujoco()  # a render process has its own context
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
    with _SHARED.lock:  # one render at a time in the shared context (see the module docstring)
        png = None if helper is None else helper.render(model, data, camera_id, width, height)
        if png is None:  # no render process, or it could not serve: draw here
            mj = mj or _import_mujoco()
            png = encode_png(_render_frame(mj, model, data, camera_id, width, height))
    if target is not None:
        from prompt2craft.files import write_atomic

        write_atomic({target: png})
    return png


_RENDER_PROCESS: Any = None
"""The forked render process that draws this process's frames (``render_process``, which sets
it with ``use_render_process``), or None: frames are drawn here."""


def use_render_process(helper: Any) -> None:
    """Let ``helper`` draw the frames of ``render_png``: an object with ``running() -> bool``
    and ``render(model, data, camera_id, width, height) -> bytes | None`` (None: draw here)."""
    global _RENDER_PROCESS
    _RENDER_PROCESS = helper


def encode_png(pixels: Any) -> bytes:
    """The PNG file of an RGB frame (H x W x 3 ``uint8``)."""
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, format="PNG")
    return buffer.getvalue()


class _Shared:
    """The process's one OpenGL context for rendering, and the lock that serialises its use."""

    def __init__(self) -> None:
        self.lock = threading.RLock()
        self.context: Any = None
        self.kind: Any = None  # the GLContext class it was made with (a backend change: remade)
        self.size = (0, 0)
        self.pid = 0
        self.created = 0  # contexts made by this process (tests check that renders reuse one)
        self.registered = False
        self.warm = 0  # the pid whose context ``warm_up`` drew in


_SHARED = _Shared()

_MIN_SIZE = (640, 480)
"""The smallest context made (OSMesa allocates a buffer this size: 4.9 MB), so that the usual
sizes (``render``'s 640 x 480, ``save``'s 320 x 240) never need a bigger one."""


def _shared_context(mj: Any, width: int, height: int) -> Any:
    """The shared context, made on first use, or again after a fork, a backend change or a
    bigger size than it was made for (OSMesa's buffer has a size; EGL's ignores it). Called
    with ``_SHARED.lock`` held."""
    kind = _context_class(mj)
    shared = _SHARED
    sized = kind is not None and not kind.__module__.startswith("mujoco.egl")  # EGL: unused
    if shared.context is not None and (
        shared.pid != os.getpid()
        or shared.kind is not kind
        or (sized and (width > shared.size[0] or height > shared.size[1]))
    ):
        if shared.pid == os.getpid():
            _free(shared.context)
        shared.context = None  # a forked child never frees its parent's context
    if shared.context is None:
        if kind is None:
            raise RuntimeError("MuJoCo has no OpenGL context class (MUJOCO_GL disables it)")
        size = (max(width, shared.size[0], _MIN_SIZE[0]), max(height, shared.size[1], _MIN_SIZE[1]))
        with warnings.catch_warnings():  # GLFW warns before failing; the error says it all
            warnings.simplefilter("ignore")
            shared.context = kind(*size)
        shared.kind, shared.size, shared.pid = kind, size, os.getpid()
        shared.created += 1
        if not shared.registered:
            # registered after mujoco.egl registers its display's teardown: runs before it
            atexit.register(close_shared_context)
            shared.registered = True
    return shared.context


def _context_class(mj: Any) -> Any:
    from prompt2craft.stages.physics.gl import gl_context_class

    return gl_context_class(mj)


def _free(context: Any) -> None:
    with contextlib.suppress(Exception):  # at exit or after a driver failure: nothing to do
        context.free()


def close_shared_context() -> None:
    """Free the process's shared OpenGL context (the next render makes a new one). Called at
    exit; harmless when there is none."""
    with _SHARED.lock:
        if _SHARED.context is not None and _SHARED.pid == os.getpid():
            _free(_SHARED.context)
        _SHARED.context = None
        _SHARED.size = (0, 0)


def _render_frame(
    mj: Any, model: mujoco.MjModel, data: mujoco.MjData, camera_id: int, width: int, height: int
) -> Any:
    """The RGB pixels of one frame, drawn in the shared context by MuJoCo's own ``Renderer``
    code (``_context_renderer``), so the image is the one ``mujoco.Renderer`` draws."""
    try:
        context = _shared_context(mj, width, height)
        current = context.as_current()
        current.__enter__()
    except Exception as error:
        raise _render_error("creating the OpenGL context", error) from error
    try:
        try:
            renderer = _context_renderer(mj, model, context, width, height)
        except Exception as error:
            raise _render_error("creating the OpenGL context", error) from error
        try:
            renderer.update_scene(data, camera=camera_id)
            return renderer.render()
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
    finally:
        current.__exit__(None, None, None)  # not current in this thread any more


def _context_renderer_class(mj: Any) -> type:
    """``mujoco.Renderer`` drawing into a given context: its ``update_scene`` and ``render``
    as they are (same scene, camera and read-back, so the same pixels), with a model's
    ``MjrContext`` made in that context and freed by ``close`` while the context stays."""
    base = mj.Renderer

    class ContextRenderer(base):  # type: ignore[misc, valid-type]
        def __init__(self, model: Any, context: Any, width: int, height: int) -> None:
            self._gl_context = None
            self._mjr_context = None
            self._width, self._height, self._model = width, height, model
            self._scene = mj.MjvScene(model=model, maxgeom=10000)
            self._scene_option = mj.MjvOption()
            self._rect = mj.MjrRect(0, 0, width, height)
            self._depth_rendering = False
            self._segmentation_rendering = False
            quality = model.vis.quality
            shadowsize = int(quality.shadowsize)
            if not any(model.light_castshadow):  # no shadow is drawn: skip the 4096² map
                quality.shadowsize = 0  # (about 40 ms under Mesa; the image is the same)
            try:
                self._mjr_context = mj.MjrContext(model, mj.mjtFontScale.mjFONTSCALE_150.value)
            finally:
                quality.shadowsize = shadowsize
            mj.mjr_setBuffer(mj.mjtFramebuffer.mjFB_OFFSCREEN.value, self._mjr_context)
            self._mjr_context.readDepthMap = mj.mjtDepthMap.mjDEPTH_ZEROFAR
            self._gl_context = context  # truthy: render() makes it current and flips rows

        def close(self) -> None:  # frees the model's MjrContext; the shared context stays
            if self._mjr_context is not None:
                self._mjr_context.free()
            self._mjr_context = None
            self._gl_context = None

    return ContextRenderer


_RENDERER_CLASSES: dict[Any, type] = {}


def _context_renderer(mj: Any, model: Any, context: Any, width: int, height: int) -> Any:
    cls = _RENDERER_CLASSES.get(mj.Renderer)
    if cls is None:
        cls = _RENDERER_CLASSES[mj.Renderer] = _context_renderer_class(mj)
    return cls(model, context, width, height)


_WARM_MJCF = """<mujoco>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1=".95 .97 1" rgb2=".6 .7 .82"
             width="256" height="1536"/>
    <texture name="grid" type="2d" builtin="checker" rgb1=".82 .84 .86" rgb2=".7 .72 .75"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="1 1" texuniform="true"/>
    <mesh name="piece" vertex="0 0 0  .1 0 0  0 .1 0  0 0 .1"/>
  </asset>
  <worldbody>
    <light directional="true" pos="0 0 2" dir="-.3 .4 -1" castshadow="false"/>
    <light directional="true" pos="1 -1 1" dir="-1 1 -.5" specular="0 0 0" castshadow="false"/>
    <camera name="iso" pos="1 -1 1" xyaxes="1 1 0 -.4 .4 .8"/>
    <geom type="plane" size="0 0 1" material="floor"/>
    <geom type="box" size=".1 .1 .1" pos="0 0 .1" rgba=".8 .3 .2 1"/>
    <geom type="cylinder" size=".05 .1" pos=".3 0 .1" rgba=".2 .3 .8 1"/>
    <geom type="mesh" mesh="piece" pos="0 .3 0" rgba=".2 .8 .3 1"/>
  </worldbody>
</mujoco>"""
"""A small scene with what a craft's model draws (the sky and floor textures, lit boxes,
cylinders and meshes), for ``warm_up``."""


def warm_up(*, background: bool = True) -> threading.Thread | None:
    """Make the shared OpenGL context and draw one small frame in it, so that the first real
    render skips the one-time costs (context creation, Mesa compiling its texture and shader
    code: about 0.2-0.3 s with the software renderer). For a process that will render later
    and waits meanwhile (a notebook between cells, a server at start-up): MuJoCo holds the GIL
    while it makes the context, so the thread does not run beside busy Python code (the CLI
    forks ``render_process`` instead). The image of a later render is the same. Any failure is
    silent: the real render reports it.

    Returns:
        The thread (``background=True``), else None once done.
    """
    if background:
        thread = threading.Thread(target=_warm, name="prompt2craft-gl-warm-up", daemon=True)
        thread.start()
        return thread
    _warm()
    return None


def _warm() -> None:
    try:
        from prompt2craft.stages.physics.mujoco_import import import_mujoco

        import_mujoco()  # the simulation's import (safe whatever MUJOCO_GL is), if not done yet
        mj = mujoco_for_rendering()
        with _SHARED.lock:
            if _SHARED.warm == os.getpid() and _SHARED.context is not None:
                return
            model = mj.MjModel.from_xml_string(_WARM_MJCF)
            data = mj.MjData(model)
            mj.mj_forward(model, data)
            _render_frame(mj, model, data, 0, 64, 48)
            _SHARED.warm = os.getpid()
    except Exception:  # no GL here: the real render raises the RenderError
        pass
