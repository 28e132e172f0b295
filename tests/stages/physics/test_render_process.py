"""The forked render process: the same PNG as a render in the program, and never a lost render.

Each case runs in a fresh interpreter (a render process is forked at most once per process and
only from a single-threaded one, which the test runner is not). Behaviour only: what it draws,
when it serves, what happens when it cannot; its time saving is in ``benchmarks/generate.py``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]

PRELUDE = """
import json, os, signal, sys, threading
from prompt2craft.stages.physics.gl import choose_before_simulating
choose_before_simulating()
from prompt2craft.stages.physics import render, render_process
from prompt2craft.model.category import get_category
from prompt2craft.stages.position.placement import place
assembly = place(get_category("hammer").template).assembly
out = {}
"""


def _run(body: str) -> dict:
    """Run ``PRELUDE + body`` in a fresh interpreter; the JSON it prints last."""
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    done = subprocess.run(
        [sys.executable, "-c", PRELUDE + body + "\nprint(json.dumps(out))"],
        capture_output=True,
        text=True,
        cwd=REPO,
        env=env,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    found = json.loads(done.stdout.strip().splitlines()[-1])
    if found.get("no_gl"):
        pytest.skip(f"no offscreen OpenGL here: {found['no_gl']}")
    return found


CHECK_GL = """
try:
    render.render_png(assembly, width=16, height=12)
except render.RenderError as error:
    out["no_gl"] = str(error)
    print(json.dumps(out)); sys.exit(0)
render.close_shared_context()
"""


def test_the_render_process_draws_what_the_program_draws() -> None:
    found = _run(
        """
out["started"] = render_process.start()
png = render.render_png(assembly, width=96, height=72)
out["served"] = render_process.served()
render_process.stop()
"""
        + CHECK_GL
        + """
out["same"] = render.render_png(assembly, width=96, height=72) == png
out["png"] = png[:8].hex()
"""
    )
    assert found["started"] is True
    assert found["served"] == 1
    assert found["same"] is True
    assert found["png"] == b"\x89PNG\r\n\x1a\n".hex()


def test_a_dead_render_process_costs_nothing_but_time() -> None:
    found = _run(
        """
assert render_process.start()
os.kill(render_process._CHILD.pid, signal.SIGKILL)
os.waitpid(render_process._CHILD.pid, 0)
png = render.render_png(assembly, width=64, height=48)
out["running"] = render_process.running()
out["served"] = render_process.served()
"""
        + CHECK_GL
        + """
out["same"] = render.render_png(assembly, width=64, height=48) == png
"""
    )
    assert found == {"running": False, "served": 0, "same": True}


def test_a_render_the_process_fails_is_drawn_by_the_program() -> None:
    found = _run(
        """
real = render_process._draw
def broken(*args):
    raise RuntimeError("driver lost")
render_process._draw = broken  # only the forked child draws with it
assert render_process.start()
render_process._draw = real
png = render.render_png(assembly, width=64, height=48)
out["running"] = render_process.running()
out["served"] = render_process.served()
render_process.stop()
"""
        + CHECK_GL
        + """
out["same"] = render.render_png(assembly, width=64, height=48) == png
"""
    )
    assert found == {"running": True, "served": 0, "same": True}


def test_no_fork_from_a_threaded_process_or_without_a_headless_backend() -> None:
    found = _run(
        """
stop = threading.Event()
worker = threading.Thread(target=stop.wait)
worker.start()
out["threaded"] = render_process.start()
stop.set(); worker.join()
os.environ["MUJOCO_GL"] = "glfw"
out["glfw"] = render_process.start()
"""
    )
    assert found == {"threaded": False, "glfw": False}


def test_the_child_holds_no_stream_of_the_program_and_exits_with_it() -> None:
    found = _run(
        """
assert render_process.start()
pid = render_process._CHILD.pid
out["pid"] = pid
import time
for _ in range(200):  # the child redirects its streams first thing
    links = [os.readlink(f"/proc/{pid}/fd/{fd}") for fd in (0, 1, 2)]
    if all(link == os.devnull for link in links):
        break
    time.sleep(0.01)
out["streams"] = links
"""
    )
    assert found["streams"] == [os.devnull] * 3
    for _ in range(500):  # the program exited: its pipe closed, so the child ends too
        status = Path(f"/proc/{found['pid']}/status")
        if not status.exists() or "zombie" in status.read_text():
            break
        time.sleep(0.01)
    else:
        pytest.fail(f"render process {found['pid']} outlived its program")


def test_generate_renders_through_it(tmp_path: Path) -> None:
    body = f"""
from prompt2craft.cli import main
served = []
real = render_process.render
def counted(*args):
    png = real(*args)
    served.append(png is not None)
    return png
render_process.render = counted
code = main(["generate", "examples/images/hammer.png", "--category", "hammer",
             "--out", {str(tmp_path / "craft")!r}, "--quiet"])
out["code"] = code
out["served"] = served
"""
    found = _run(body)
    assert found["code"] == 0
    assert found["served"] in ([True], [False])  # [False]: no OpenGL for the child either
    if found["served"] == [True]:
        reference = _run(
            CHECK_GL
            + f"""
from prompt2craft.pipeline.result import CraftResult
result = CraftResult.load({str(tmp_path / "craft")!r})
out["same"] = result.render(width=320, height=240) == open(
    {str(tmp_path / "craft" / "render.png")!r}, "rb").read()
"""
        )
        assert reference == {"same": True}
