"""Offscreen PNG renders of a craft, and the error when no OpenGL backend can render."""

from __future__ import annotations

import functools
import io
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from prompt2craft.category import get_category
from prompt2craft.errors import ConfigurationError, Prompt2CraftError
from prompt2craft.physics import CraftModel, RenderError, build_model, configure_gl, render_png
from prompt2craft.placement import place

configure_gl()  # before the first import of mujoco in this process

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@functools.cache
def craft_of(name: str) -> CraftModel:
    """The default model of a template."""
    assembly = place(get_category(name).template).assembly
    assert assembly is not None
    return build_model(assembly)


@functools.cache
def _backend_problem() -> str | None:
    try:
        render_png(craft_of("table"), width=32, height=24)
    except RenderError as error:
        return str(error)
    return None


@pytest.fixture
def gl() -> None:
    """Skip (with the reason) when this process cannot render offscreen."""
    problem = _backend_problem()
    if problem is not None:
        pytest.skip(f"no OpenGL backend in this process: {problem}")


def _pixels(png: bytes) -> object:
    import numpy as np
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def test_render_a_template(gl: None, tmp_path: Path) -> None:
    target = tmp_path / "renders" / "bus.png"
    png = render_png(craft_of("bus"), target, width=320, height=240)
    assert png.startswith(PNG_MAGIC)
    assert target.read_bytes() == png
    pixels = _pixels(png)
    assert pixels.shape == (240, 320, 3)  # type: ignore[attr-defined]
    assert pixels.std() > 10  # type: ignore[attr-defined]  # not a uniform image
    # the craft is in the middle of the frame: the centre differs from the sky and floor corners
    centre = pixels[120, 160].astype(int)  # type: ignore[index]
    corner = pixels[2, 2].astype(int)  # type: ignore[index]
    assert abs(centre - corner).sum() > 30


def test_cameras_give_different_views(gl: None) -> None:
    craft = craft_of("table")
    top = _pixels(render_png(craft, width=160, height=120, camera="top"))
    front = _pixels(render_png(craft, width=160, height=120, camera="front"))
    assert abs(top.astype(int) - front.astype(int)).mean() > 5  # type: ignore[attr-defined]


def test_render_an_assembly_directly(gl: None) -> None:
    assembly = place(get_category("hammer").template).assembly
    assert assembly is not None
    png = render_png(assembly, width=64, height=48, camera="side")
    assert _pixels(png).shape == (48, 64, 3)  # type: ignore[attr-defined]


def test_bad_arguments_are_configuration_errors() -> None:
    craft = craft_of("table")
    with pytest.raises(ConfigurationError, match="iso, front, side, top"):
        render_png(craft, camera="bird")
    with pytest.raises(ConfigurationError, match="width"):
        render_png(craft, width=0)


def _render_in_subprocess(environment: dict[str, str]) -> subprocess.CompletedProcess[str]:
    code = textwrap.dedent(
        """
        from prompt2craft.category import get_category
        from prompt2craft.physics.render import RenderError, render_png
        from prompt2craft.placement import place

        assembly = place(get_category("table").template).assembly
        try:
            render_png(assembly, width=32, height=24)
        except RenderError as error:
            print("RenderError:", error)
        else:
            print("rendered")
        """
    )
    env = {key: value for key, value in os.environ.items() if key != "PYOPENGL_PLATFORM"}
    env.update(environment)
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )


@pytest.mark.parametrize(
    ("environment", "named"),
    [
        ({"MUJOCO_GL": "no-such-backend"}, "'no-such-backend'"),
        # a valid backend that cannot load: OSMesa while PyOpenGL is pinned to EGL
        ({"MUJOCO_GL": "osmesa", "PYOPENGL_PLATFORM": "egl"}, "'osmesa'"),
    ],
)
def test_no_backend_is_a_render_error(environment: dict[str, str], named: str) -> None:
    done = _render_in_subprocess(environment)
    assert done.returncode == 0, done.stderr  # never a crash
    out = done.stdout.strip()
    assert out.startswith("RenderError: offscreen rendering failed"), out
    assert named in out
    assert "libegl1 libegl-mesa0 libgl1-mesa-dri" in out and "libosmesa6" in out
    assert "before mujoco is first imported" in out


def test_render_error_is_a_library_error() -> None:
    assert issubclass(RenderError, Prompt2CraftError) and issubclass(RenderError, RuntimeError)
