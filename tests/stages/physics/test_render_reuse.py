"""One OpenGL context per process, reused by every render; a result's display made once.

Behaviour only (which context, how many, which bytes), never speed: timings live in
``benchmarks/generate.py``.
"""

from __future__ import annotations

import io
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

import prompt2craft as p2c
from prompt2craft.errors import RenderError
from prompt2craft.model.category import get_category
from prompt2craft.stages.physics import render
from prompt2craft.stages.physics.gl import mujoco_for_rendering
from prompt2craft.stages.physics.mujoco_model import build_model
from prompt2craft.stages.position.placement import place


def _assembly(name: str) -> p2c.Assembly:
    assembly = place(get_category(name).template).assembly
    assert assembly is not None
    return assembly


@pytest.fixture
def gl() -> None:
    try:
        render.render_png(_assembly("table"), width=16, height=12)
    except RenderError as error:  # pragma: no cover - no OpenGL here
        pytest.skip(f"no offscreen OpenGL in this process: {error}")


def _mujoco_renderer_png(name: str, width: int, height: int) -> bytes:
    """The PNG ``mujoco.Renderer`` (a context of its own) draws, encoded as ``render_png`` does."""
    from PIL import Image

    mj = mujoco_for_rendering()
    craft = build_model(_assembly(name))
    model = craft.model
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    with mj.Renderer(model, height=height, width=width) as renderer:
        renderer.update_scene(craft.make_data(), camera=model.camera("iso").id)
        pixels = renderer.render()
    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, format="PNG")
    return buffer.getvalue()


def test_a_second_render_creates_no_new_context(gl: None) -> None:
    before = render._SHARED.created
    context = render._SHARED.context
    assert context is not None
    render.render_png(_assembly("hammer"), width=40, height=30)
    render.render_png(build_model(_assembly("truck")), width=32, height=24, camera="front")
    assert render._SHARED.created == before
    assert render._SHARED.context is context


def test_the_shared_context_draws_what_mujoco_renderer_draws(gl: None) -> None:
    """Byte for byte, after other crafts were drawn in the same context."""
    for name in ("truck", "hammer", "table"):
        render.render_png(_assembly("chair"), width=64, height=48)  # something else first
        assert render.render_png(_assembly(name), width=320, height=240) == (
            _mujoco_renderer_png(name, 320, 240)
        )


def test_the_context_is_current_only_during_a_render(gl: None) -> None:
    """So a render from another thread can make it current (and renders are serialised)."""
    results: dict[str, bytes] = {}
    errors: list[BaseException] = []

    def worker(name: str) -> None:
        try:
            results[name] = render.render_png(_assembly(name), width=48, height=36)
        except BaseException as error:  # pragma: no cover - reported below
            errors.append(error)

    threads = [threading.Thread(target=worker, args=(n,)) for n in ("truck", "bus", "table")]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors
    for name, png in results.items():  # the same bytes as on this thread
        assert png == render.render_png(_assembly(name), width=48, height=36)


def test_closing_the_context_makes_a_new_one_next_time(gl: None) -> None:
    first = render.render_png(_assembly("table"), width=32, height=24)
    created = render._SHARED.created
    render.close_shared_context()
    assert render._SHARED.context is None
    render.close_shared_context()  # harmless twice
    assert render.render_png(_assembly("table"), width=32, height=24) == first
    assert render._SHARED.created == created + 1


def test_warm_up_draws_in_the_shared_context_without_changing_a_render(gl: None) -> None:
    expected = render.render_png(_assembly("scooter"), width=64, height=48)
    render.close_shared_context()
    created = render._SHARED.created
    thread = render.warm_up()
    assert thread is not None
    thread.join(timeout=120)
    assert render._SHARED.created == created + 1
    assert render.render_png(_assembly("scooter"), width=64, height=48) == expected
    assert render._SHARED.created == created + 1  # the warmed context was used


def test_a_result_renders_once_per_size_and_camera(
    gl: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    result = p2c.Pipeline().run("table")
    calls: list[tuple[int, int]] = []
    real = render.render_png

    def counting(*args: object, **kwargs: object) -> bytes:
        calls.append((kwargs["width"], kwargs["height"]))  # type: ignore[arg-type]
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(render, "render_png", counting)
    html = result._repr_html_()
    assert "data:image/png;base64," in html
    assert result._repr_html_() == html and result._repr_html_() == html
    assert calls == [(320, 240)]  # the later displays drew nothing
    small = result.render(width=64, height=48)
    assert result.render(width=64, height=48) == small
    assert result.render(width=320, height=240) == real(result.assembly, width=320, height=240)
    assert calls == [(320, 240), (64, 48)]


def test_the_display_cache_is_not_part_of_the_result(gl: None) -> None:
    result = p2c.Pipeline().run("table")
    fresh = result.model_copy()
    result._repr_html_()
    assert result == p2c.CraftResult.model_validate(result.model_dump())
    assert result.model_dump() == fresh.model_dump()
    other = p2c.Pipeline().run("hammer")  # another craft: its own picture, not the table's
    changed = result.model_copy(update={"attempts": other.attempts, "chosen": other.chosen})
    assert changed.render(width=320, height=240) == other.render(width=320, height=240)
    assert changed.render(width=320, height=240) != result.render(width=320, height=240)


def test_a_display_without_opengl_is_tried_once(monkeypatch: pytest.MonkeyPatch) -> None:
    result = p2c.Pipeline().run("table")
    calls = []

    def fails(*args: object, **kwargs: object) -> bytes:
        calls.append(1)
        raise RenderError("offscreen rendering failed: no GL here")

    monkeypatch.setattr(render, "render_png", fails)
    html = result._repr_html_()
    assert "no picture: offscreen rendering failed: no GL here" in html
    assert result._repr_html_() == html and len(calls) == 1


GENERATE = """
import sys
from prompt2craft.cli import main
code = main(["generate", sys.argv[1], "--category", sys.argv[2], "--out", sys.argv[3], "--quiet"])
print(sorted(m for m in sys.modules if m.split(".")[0] == "glfw"))
raise SystemExit(code)
"""


def test_generate_writes_the_same_files_and_loads_no_glfw(tmp_path: Path) -> None:
    """The CLI (EGL or OSMesa chosen before mujoco's first import) writes what a process that
    simulated first and rendered afterwards writes; GLFW is never imported."""
    image = Path(__file__).parents[3] / "examples" / "images" / "truck.png"
    out = tmp_path / "cli"
    env = dict(os.environ)  # as a user runs it: no backend chosen yet (conftest chose one here)
    for name in ("MUJOCO_GL", "PYOPENGL_PLATFORM"):
        env.pop(name, None)
    done = subprocess.run(
        [sys.executable, "-c", GENERATE, str(image), "truck", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]"
    result = p2c.Pipeline().run("truck", image=image).save(tmp_path / "library")
    skipped = {name for name, what in result.files.items() if what.startswith("skipped")}
    for name in ("craft.json", "craft.glb", "craft.xml", "render.png"):
        if name in skipped:  # pragma: no cover - no OpenGL here
            continue
        assert (out / name).read_bytes() == (tmp_path / "library" / name).read_bytes(), name
