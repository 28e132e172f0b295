"""A forked render process for a short-lived program: it warms OpenGL while the program works.

A process's first render pays one-time costs that no later render pays: creating the OpenGL
context and Mesa's first texture uploads (about 0.3 s with the software renderer, holding the
GIL, so a thread cannot hide it). A program that renders once, near its end (the CLI's
``generate``), calls ``start()`` at its beginning: a child forked then makes the context and
draws a warm-up frame (``render.warm_up``) on the other core while the program imports, asks the
LLM and judges; ``render.render_png`` then hands its model to the child, which draws the frame
with the same code and returns the PNG (byte-identical to a render in the program).

The child is only a faster way to the same picture: whenever it cannot serve (not started, it
died, it answered with an error or not within ``REPLY_TIMEOUT_S``), ``render_png`` draws in the
program itself, so a missing library or a bad ``MUJOCO_GL`` is reported exactly as without the
child. ``start()`` forks only on Linux, with the EGL or OSMesa backend chosen, from a process
with a single thread (forking a multi-threaded process can deadlock the child), and only
once per process. The child's standard streams are ``/dev/null`` (a caller reading the program's
output never waits for the child); it exits when the program closes its end of the pipe, at
exit or at ``stop()``, and never runs the program's exit handlers.
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import os
import pickle
import select
import signal
import struct
import sys
import threading
from typing import Any

__all__ = ["REPLY_TIMEOUT_S", "running", "served", "start", "stop"]

REPLY_TIMEOUT_S = 120.0
"""Longest wait for the child's answer to one render (s): a 4096 x 3906 frame under Mesa takes
a few seconds; past this the child is stopped and the program renders itself."""

_HEADER = struct.Struct("!Q")  # each message: its length (8 bytes), then the pickled payload
_LOG = logging.getLogger(__name__)


class _Child:
    """The program's view of its render process."""

    def __init__(self, pid: int, requests: int, replies: int) -> None:
        self.pid = pid
        self.requests = requests  # write end: the program's requests
        self.replies = replies  # read end: the child's answers
        self.owner = os.getpid()  # a process forked from the program never uses it
        self.served = 0
        self.lock = threading.Lock()


_CHILD: _Child | None = None
_STARTED_IN: set[int] = set()  # pids that already started one (at most one per process)


def start() -> bool:
    """Fork the render process now, if this process may (see the module docstring).

    Returns:
        True when a render process is running for this process (started now or before).
    """
    if running():
        return True
    if not sys.platform.startswith("linux") or os.getpid() in _STARTED_IN:
        return False
    if os.environ.get("MUJOCO_GL", "").strip().lower() not in ("egl", "osmesa"):
        return False  # choose the headless backend first (``gl.choose_before_simulating``)
    if _threads() != 1:
        return False
    _STARTED_IN.add(os.getpid())
    to_child_r, to_child_w = os.pipe()
    to_parent_r, to_parent_w = os.pipe()
    for stream in (sys.stdout, sys.stderr):  # nothing buffered is written twice
        with contextlib.suppress(Exception):
            stream.flush()
    pid = os.fork()
    if pid == 0:  # the child: never returns
        os.close(to_child_w)
        os.close(to_parent_r)
        _serve(to_child_r, to_parent_w)
    os.close(to_child_r)
    os.close(to_parent_w)
    global _CHILD
    _CHILD = _Child(pid, to_child_w, to_parent_r)
    atexit.register(stop)
    from prompt2craft.stages.physics import render as rendering  # after the fork: it loads numpy

    rendering.use_render_process(sys.modules[__name__])
    return True


def running() -> bool:
    """True when this process has a render process it started and that has not failed."""
    return _CHILD is not None and _CHILD.owner == os.getpid()


def served() -> int:
    """How many renders the render process answered for this process (tests use it)."""
    return _CHILD.served if running() and _CHILD is not None else 0


def stop() -> None:
    """Stop the render process (it exits once its pipe is closed); harmless without one."""
    global _CHILD
    child, _CHILD = _CHILD, None
    if child is None or child.owner != os.getpid():
        return
    for fd in (child.requests, child.replies):
        with contextlib.suppress(OSError):
            os.close(fd)
    with contextlib.suppress(OSError):
        if os.waitpid(child.pid, os.WNOHANG) == (0, 0):  # still running: it may be mid-frame
            os.kill(child.pid, signal.SIGKILL)
            os.waitpid(child.pid, 0)


def render(model: Any, data: Any, camera_id: int, width: int, height: int) -> bytes | None:
    """The PNG of one frame drawn by the render process, or None when it cannot serve (the
    caller then renders itself; why is logged at debug level)."""
    child = _CHILD
    if child is None or child.owner != os.getpid():
        return None
    with child.lock:
        try:
            _send(child.requests, pickle.dumps((model, data, camera_id, width, height)))
            kind, payload = pickle.loads(_receive(child.replies, REPLY_TIMEOUT_S))
        except Exception as error:  # died, timed out, a broken pipe: render here instead
            _LOG.debug("render process %d stopped: %s", child.pid, error)
            stop()
            return None
        if kind != "png":
            _LOG.debug("render process %d could not render: %s", child.pid, payload)
            return None
        child.served += 1
        return bytes(payload)


def _threads() -> int:
    """The number of this process's threads (the OS's count: native ones too)."""
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:
        return 2  # unknown: treat as threaded


def _send(fd: int, payload: bytes) -> None:
    view = memoryview(_HEADER.pack(len(payload)) + payload)
    while view:
        view = view[os.write(fd, view) :]


def _receive(fd: int, timeout_s: float | None) -> bytes:
    """One message; ``EOFError`` at the end of the pipe, ``TimeoutError`` past ``timeout_s``."""
    header = _read_exactly(fd, _HEADER.size, timeout_s)
    return _read_exactly(fd, _HEADER.unpack(header)[0], timeout_s)


def _read_exactly(fd: int, size: int, timeout_s: float | None) -> bytes:
    chunks: list[bytes] = []
    left = size
    while left:
        if timeout_s is not None and not select.select([fd], [], [], timeout_s)[0]:
            raise TimeoutError(f"no answer within {timeout_s:g} s")
        chunk = os.read(fd, min(left, 1 << 20))
        if not chunk:
            raise EOFError("the pipe was closed")
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def _serve(requests: int, replies: int) -> None:
    """The child's whole life: warm up, answer renders until the pipe closes, exit."""
    code = 0
    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)  # Ctrl-C ends it quietly with the program
        devnull = os.open(os.devnull, os.O_RDWR)
        for fd in (0, 1, 2):
            os.dup2(devnull, fd)
        from prompt2craft.stages.physics import render as rendering

        rendering.warm_up(background=False)
        while True:
            try:
                request = _receive(requests, None)
            except EOFError:
                break
            try:
                reply: tuple[str, Any] = ("png", _draw(rendering, *pickle.loads(request)))
            except Exception as error:
                reply = ("error", f"{type(error).__name__}: {error}")
            _send(replies, pickle.dumps(reply))
    except BaseException:
        code = 1
    finally:
        os._exit(code)  # never the program's atexit handlers, buffers or finalisers


def _draw(rendering: Any, model: Any, data: Any, camera_id: int, width: int, height: int) -> bytes:
    mj = rendering.mujoco_for_rendering()
    with rendering._SHARED.lock:
        pixels = rendering._render_frame(mj, model, data, camera_id, width, height)
    return rendering.encode_png(pixels)
