"""Offscreen PNG renders of a craft, and the error when no OpenGL backend can render."""

from __future__ import annotations

import functools
import io
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest

from prompt2craft.errors import ConfigurationError, Prompt2CraftError, RenderError
from prompt2craft.model.category import get_category
from prompt2craft.stages.physics.gl import configure_gl
from prompt2craft.stages.physics.mujoco_model import CraftModel, build_model
from prompt2craft.stages.physics.render import render_png
from prompt2craft.stages.position.placement import place

configure_gl()  # not needed by prompt2craft (render_png does it), harmless: the same choice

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
    target = tmp_path / "bus.png"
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
        from prompt2craft.model.category import get_category
        from prompt2craft.stages.physics.render import render_png
        from prompt2craft.errors import RenderError
        from prompt2craft.stages.position.placement import place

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


# ------------------------------------------------------------------ OpenGL only when rendering

_SIMULATE_THEN_RENDER = """
import json, os, sys
from pathlib import Path
from prompt2craft import get_category, run_function_test
from prompt2craft.stages.physics.mujoco_model import export_mjcf
from prompt2craft.stages.position.placement import place
from prompt2craft.stages.physics.render import render_png
from prompt2craft.errors import RenderError

out = {}
truck = place(get_category("truck").template).assembly
out["rolling_ok"] = run_function_test("rolling", truck).ok
xml = export_mjcf(truck, Path(sys.argv[1]) / "truck.xml")
import mujoco
out["mjcf_bodies"] = mujoco.MjModel.from_xml_path(str(xml)).nbody
out["gl_after_simulating"] = os.environ.get("MUJOCO_GL")
maps = Path("/proc/self/maps")
libraries = maps.read_text() if maps.exists() else ""
out["gl_libraries_loaded"] = "libEGL" in libraries or "libOSMesa" in libraries
gl_modules = ("OpenGL", "mujoco.egl", "mujoco.osmesa")
out["gl_modules_loaded"] = sorted(m for m in sys.modules if m in gl_modules)
try:
    out["png"] = len(render_png(truck, width=32, height=24)) > 0
except RenderError as error:
    out["render_error"] = str(error)
out["gl_after_rendering"] = os.environ.get("MUJOCO_GL")
print(json.dumps(out))
"""


def _simulate_then_render(tmp_path: Path, **environment: str | None) -> dict[str, Any]:
    env = {key: value for key, value in os.environ.items() if key not in ("MUJOCO_GL",)}
    env.update({key: value for key, value in environment.items() if value is not None})
    done = subprocess.run(
        [sys.executable, "-c", _SIMULATE_THEN_RENDER, str(tmp_path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr  # never a crash
    return json.loads(done.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def test_a_bad_mujoco_gl_breaks_only_rendering(tmp_path: Path) -> None:
    """MUJOCO_GL=bogus: simulation and MJCF export work; rendering is a RenderError naming it."""
    out = _simulate_then_render(tmp_path, MUJOCO_GL="bogus")
    assert out["rolling_ok"] is True and out["mjcf_bodies"] == 4
    assert out["gl_after_simulating"] == "bogus"  # the user's value, put back
    assert not out["gl_modules_loaded"]
    message = out["render_error"]
    assert message.startswith("offscreen rendering failed") and "MUJOCO_GL='bogus'" in message
    assert "invalid value for environment variable MUJOCO_GL" in message
    assert out["gl_after_rendering"] == "bogus"


@pytest.mark.parametrize("value", [None, ""], ids=["unset", "empty"])
def test_simulating_never_touches_opengl_and_rendering_after_it_works(
    gl: None, tmp_path: Path, value: str | None
) -> None:
    """Unset or empty MUJOCO_GL: simulating loads no GL library and chooses no backend; a render
    afterwards chooses one, as in a process that rendered first (an empty value is unset)."""
    out = _simulate_then_render(tmp_path, MUJOCO_GL=value)
    assert out["rolling_ok"] is True and out["mjcf_bodies"] == 4
    assert out["gl_after_simulating"] == value
    assert not out["gl_libraries_loaded"] and not out["gl_modules_loaded"]
    assert out.get("png") is True, out.get("render_error")
    assert out["gl_after_rendering"] in ("egl", "osmesa")


def test_the_model_does_not_import_the_renderer() -> None:
    import ast

    import prompt2craft.stages.physics.mujoco_model as model

    tree = ast.parse(Path(model.__file__).read_text(encoding="utf-8"))
    imported = {
        node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module
    }
    assert not imported & {"prompt2craft.stages.physics.render", "prompt2craft.stages.physics.gl"}
