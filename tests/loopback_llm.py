"""A loopback OpenAI-compatible chat-completions server (stdlib only) for LLM backend tests.

It also speaks the native protocols of the other providers docs/llm-backends.md names, chosen by
the request's path (any prefix): Anthropic's ``…/v1/messages``, Gemini's
``…/models/MODEL:generateContent`` and Ollama's ``…/api/generate`` / ``…/api/chat`` (and
``…/api/show``, answered ``{}`` without using the script), so ``anthropic/…``, ``gemini/…`` and
``ollama/…`` models can be pointed at it with ``api_base``.

Use the fixtures by importing them into a test module or conftest (their names, as requested by
tests, are ``loopback_server``, ``loopback_llm`` and ``forbid_network_llm``)::

    from loopback_llm import loopback_llm_fixture, loopback_server_fixture  # noqa: F401
"""

from __future__ import annotations

import json
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import pytest

HOLD_LIMIT_S = 60.0
"""The longest an answer held by ``Reply.hold_until_in_flight`` waits (s): only a hang guard, so
a client that never sends the requests awaited fails its test instead of hanging the suite."""


class _Server(ThreadingHTTPServer):
    """A threaded HTTP server with a listen backlog for many concurrent clients (the default of
    5 makes a burst of 16 connections wait ~1 s for a TCP retry: not the client's fault)."""

    request_queue_size = 128


@dataclass
class Reply:
    """One scripted answer of the server.

    Attributes:
        text: The answer's message content (None sends ``"content": null``).
        finish_reason: The choice's ``finish_reason`` (None sends null).
        status: HTTP status code; anything but 200 sends an OpenAI-style error body.
        retry_after: Value of a ``Retry-After`` header (s), or None for no header.
        delay_s: Wait before answering (s), e.g. longer than the client's timeout; ``reset()``
            (between tests) and ``stop()`` cut it short.
        hold_until_in_flight: Hold the answer until this many requests have been in flight at
            once (since the last ``reset()``): a barrier, so which requests overlap is fixed by
            the test, not by the machine's speed; at most ``HOLD_LIMIT_S``; 0 answers at once.
        usage: The ``usage`` object (default: 11 prompt, 7 completion, 18 total tokens).
        error_message: The error body's message for a non-200 status.
        model: The ``model`` the answer names.
        headers: Further response headers.
    """

    text: str | None = "hello from loopback"
    finish_reason: str | None = "stop"
    status: int = 200
    retry_after: float | None = None
    delay_s: float = 0.0
    hold_until_in_flight: int = 0
    usage: dict[str, Any] | None = None
    error_message: str = "scripted error"
    model: str = "loopback-model"
    headers: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Received:
    """One request as the server received it.

    Attributes:
        path: The request path (``/v1/chat/completions``).
        headers: The request headers, names lowercased.
        body: The JSON body, parsed (None when it was not JSON).
        time: ``time.perf_counter()`` when the request arrived (s).
    """

    path: str
    headers: dict[str, str]
    body: dict[str, Any] | None
    time: float


DEFAULT_USAGE = {"prompt_tokens": 11, "completion_tokens": 7, "total_tokens": 18}


class LoopbackLLM:
    """A threaded HTTP server on 127.0.0.1 (a free port) answering ``POST .../chat/completions``.

    Script answers with ``script(Reply(...), ...)``: each request takes the next scripted reply,
    then ``responder(received)`` when set, else ``default``, once the script is used up. Every
    request is recorded in ``requests``.

    Attributes:
        url: The base URL to give as ``api_base`` (``http://127.0.0.1:PORT/v1``).
        default: The reply once the script is used up.
        responder: Answers a request from its content (e.g. a reply that depends only on the
            messages, the same in every run), or None.
        requests: Every request received, in order of arrival.
        in_flight: Requests received and not yet answered (counted from the request's arrival
            until its answer starts to be sent).
        max_in_flight: The most requests in flight at once since the last ``reset()``.
    """

    def __init__(self) -> None:
        self.default = Reply()
        self.responder: Callable[[Received], Reply] | None = None
        self.requests: list[Received] = []
        self._script: deque[Reply] = deque()
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)  # notified when in_flight changes
        self._release = threading.Event()  # set to cut short the waits of the current test
        self.in_flight = 0
        self.max_in_flight = 0
        self._server = _Server(("127.0.0.1", 0), _make_handler(self))
        self._server.daemon_threads = True
        self.port = self._server.server_address[1]
        self.url = f"http://127.0.0.1:{self.port}/v1"
        self._thread = threading.Thread(
            target=self._server.serve_forever, args=(0.05,), daemon=True
        )

    def start(self) -> LoopbackLLM:
        """Start serving in a background thread."""
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving, cut short any delayed answer and close the socket."""
        with self._lock:
            self._release.set()
            self._changed.notify_all()
        self._server.shutdown()
        self._server.server_close()
        self._thread.join(timeout=5)

    def script(self, *replies: Reply) -> None:
        """Queue replies for the next requests (after any still queued)."""
        with self._lock:
            self._script.extend(replies)

    def reset(self) -> None:
        """Forget the script, the recorded requests, the counts in flight and the default reply;
        answers still delayed or held (a test's client gave up on them) are sent at once."""
        with self._lock:
            self._script.clear()
            self.requests.clear()
            self.default = Reply()
            self.responder = None
            self._release.set()  # the waiting handlers answer now, into closed connections
            self._release = threading.Event()
            self.in_flight = 0
            self.max_in_flight = 0
            self._changed.notify_all()

    @property
    def count(self) -> int:
        """How many requests arrived."""
        return len(self.requests)

    def _next(self, received: Received) -> tuple[Reply, threading.Event]:
        """The reply to ``received`` (now in flight) and the event that cuts its waits short."""
        with self._lock:
            self.requests.append(received)
            self.in_flight += 1
            self.max_in_flight = max(self.max_in_flight, self.in_flight)
            self._changed.notify_all()
            release = self._release
            if self._script:
                return self._script.popleft(), release
            responder = self.responder
        return (responder(received) if responder is not None else self.default), release

    def _hold(self, count: int, release: threading.Event) -> None:
        """Wait until ``count`` requests have been in flight at once (or the test ended, or
        HOLD_LIMIT_S): every request held for the same count goes once the last one came."""
        with self._changed:
            self._changed.wait_for(
                lambda: self.max_in_flight >= count or release.is_set(), timeout=HOLD_LIMIT_S
            )

    def _answered(self, release: threading.Event) -> None:
        """A request stops being in flight (unless ``reset()`` already forgot it)."""
        with self._lock:
            if not release.is_set():
                self.in_flight -= 1
                self._changed.notify_all()


def _make_handler(server: LoopbackLLM) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        # the head and the body go in two writes: without TCP_NODELAY the body waits for the
        # client's delayed ACK (~40 ms a request on Linux), which no real server adds
        disable_nagle_algorithm = True

        def log_message(self, format: str, *args: Any) -> None:  # quiet
            pass

        def do_GET(self) -> None:
            self._send(404, {"error": {"message": "only POST /chat/completions", "type": "x"}})

        def do_POST(self) -> None:
            if self.path.split("?")[0].endswith("/api/show"):  # Ollama's model info lookup
                self._send(200, {})
                return
            length = int(self.headers.get("Content-Length") or 0)
            raw = self.rfile.read(length) if length else b""
            try:
                body = json.loads(raw) if raw else None
            except ValueError:
                body = None
            received = Received(
                path=self.path,
                headers={name.lower(): value for name, value in self.headers.items()},
                body=body,
                time=time.perf_counter(),
            )
            reply, release = server._next(received)
            try:
                if reply.hold_until_in_flight > 0:
                    server._hold(reply.hold_until_in_flight, release)
                if reply.delay_s > 0:
                    release.wait(reply.delay_s)
            finally:
                server._answered(release)  # before the answer: the next request may follow it
            headers = dict(reply.headers)
            if reply.retry_after is not None:
                headers["Retry-After"] = f"{reply.retry_after:g}"
            if reply.status != 200:
                error = {"message": reply.error_message, "type": "scripted", "code": reply.status}
                self._send(reply.status, {"error": error}, headers)
                return
            dialect = _dialect(self.path)
            if dialect != "openai":
                self._send(200, _native_answer(dialect, reply), headers)
                return
            answer = {
                "id": f"chatcmpl-loopback-{len(server.requests)}",
                "object": "chat.completion",
                "created": int(time.time()),
                "model": reply.model,
                "choices": [
                    {
                        "index": 0,
                        "message": {"role": "assistant", "content": reply.text},
                        "finish_reason": reply.finish_reason,
                    }
                ],
                "usage": reply.usage if reply.usage is not None else DEFAULT_USAGE,
                # as OpenAI's and Groq's answers carry it (litellm 1.101's groq path reads it)
                "service_tier": "default",
            }
            self._send(200, answer, headers)

        def _send(
            self, status: int, payload: dict[str, Any], headers: dict[str, str] | None = None
        ) -> None:
            data = json.dumps(payload).encode()
            try:
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                for name, value in (headers or {}).items():
                    self.send_header(name, value)
                self.end_headers()
                self.wfile.write(data)
            except OSError:  # the client gave up (timeout) and closed the connection
                pass

    return Handler


def _dialect(path: str) -> str:
    """Which provider's protocol a request path speaks (``openai`` unless it is another's)."""
    path = path.split("?")[0]
    if path.endswith("/messages"):
        return "anthropic"
    if path.endswith(":generateContent"):
        return "gemini"
    if path.endswith(("/api/generate", "/api/chat")):
        return "ollama_chat" if path.endswith("/api/chat") else "ollama"
    return "openai"


def _native_answer(dialect: str, reply: Reply) -> dict[str, Any]:
    """A 200 answer in the provider's own protocol, with the reply's text and usage."""
    usage = reply.usage if reply.usage is not None else DEFAULT_USAGE
    prompt, completion = usage.get("prompt_tokens", 0), usage.get("completion_tokens", 0)
    text = reply.text or ""
    stop = reply.finish_reason or "stop"
    if dialect == "anthropic":
        return {
            "id": "msg_loopback",
            "type": "message",
            "role": "assistant",
            "model": reply.model,
            "content": [{"type": "text", "text": text}],
            "stop_reason": {"stop": "end_turn", "length": "max_tokens"}.get(stop, stop),
            "stop_sequence": None,
            "usage": {"input_tokens": prompt, "output_tokens": completion},
        }
    if dialect == "gemini":
        return {
            "candidates": [
                {
                    "content": {"parts": [{"text": text}], "role": "model"},
                    "finishReason": {"stop": "STOP", "length": "MAX_TOKENS"}.get(stop, stop),
                    "index": 0,
                }
            ],
            "usageMetadata": {
                "promptTokenCount": prompt,
                "candidatesTokenCount": completion,
                "totalTokenCount": prompt + completion,
            },
            "modelVersion": reply.model,
        }
    answer: dict[str, Any] = {
        "model": reply.model,
        "created_at": "2025-01-01T00:00:00Z",
        "done": True,
        "done_reason": stop,
        "prompt_eval_count": prompt,
        "eval_count": completion,
    }
    if dialect == "ollama_chat":
        answer["message"] = {"role": "assistant", "content": text}
    else:
        answer["response"] = text
    return answer


@pytest.fixture(scope="module", name="loopback_server")
def loopback_server_fixture() -> Iterator[LoopbackLLM]:
    """One loopback server for a test module (``reset()`` it per test, see ``loopback_llm``)."""
    server = LoopbackLLM().start()
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture(name="loopback_llm")
def loopback_llm_fixture(loopback_server: LoopbackLLM) -> Iterator[LoopbackLLM]:
    """The module's loopback server, reset (empty script, no recorded requests) for this test."""
    loopback_server.reset()
    yield loopback_server
    loopback_server.reset()


@pytest.fixture(name="forbid_network_llm")
def forbid_network_llm_fixture(monkeypatch: pytest.MonkeyPatch) -> None:
    """Set ``PROMPT2CRAFT_FORBID_NETWORK_LLM=1`` for this test (only loopback LLM calls allowed)."""
    monkeypatch.setenv("PROMPT2CRAFT_FORBID_NETWORK_LLM", "1")


def closed_port_url() -> str:
    """A ``http://127.0.0.1:PORT/v1`` URL where nothing listens (connection refused)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    return f"http://127.0.0.1:{port}/v1"
