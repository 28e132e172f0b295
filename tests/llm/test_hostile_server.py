"""The network backends against a hostile OpenAI-compatible server on 127.0.0.1 (issue 20);
each test that takes ``backend_class`` runs against litellm's and the openai_compatible one.

One threaded stdlib server, one mode per attack: drip headers, drip body, endless chunks, a gzip
bomb, redirects (302, 307, a loop), garbage 200s (HTML, invalid JSON), a refused connection.
Each test asserts the documented bound (the time by a generous guard, the memory by the cap:
the bytes read), the classified code and the number of tries.
"""

from __future__ import annotations

import asyncio
import logging
import re
import threading
import time
import zlib
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import pytest
from loopback_llm import closed_port_url

from prompt2craft.errors import LLMConnectionError, LLMError, LLMTimeoutError
from prompt2craft.llm import LLMRequest, guard
from prompt2craft.llm.litellm_backend import LiteLLMBackend
from prompt2craft.llm.spec import backend_spec

CAP = 1024 * 1024
MARGIN_S = 3.0  # generous: only says the call did not run on past its deadline
GOOD = (
    b'{"id": "x", "object": "chat.completion", "created": 1, "model": "m", "choices": [{"index":'
    b' 0, "message": {"role": "assistant", "content": "ok"}, "finish_reason": "stop"}]}'
)


def _bomb(megabytes: int) -> bytes:
    packer = zlib.compressobj(9, zlib.DEFLATED, zlib.MAX_WBITS | 16)
    block = b"\0" * (1024 * 1024)
    return b"".join(packer.compress(block) for _ in range(megabytes)) + packer.flush()


BOMB = _bomb(64)  # ~64 KB on the wire, 64 MiB inflated


class Hostile:
    """The server: ``mode`` picks the attack; ``requests`` counts requests, ``open`` the
    connections not yet closed by the client, ``sent`` the body bytes written."""

    def __init__(self) -> None:
        self.mode = "good"
        self.location = ""
        self.requests = 0
        self.open = 0
        self.sent = 0
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.server = ThreadingHTTPServer(("127.0.0.1", 0), _handler(self))
        self.server.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/v1"
        self.thread = threading.Thread(target=self.server.serve_forever, args=(0.05,), daemon=True)
        self.thread.start()

    def reset(self, mode: str, location: str = "") -> None:
        with self.lock:
            self.mode, self.location, self.requests, self.sent = mode, location, 0, 0

    def wait_closed(self, within_s: float = 2.0) -> int:
        """Connections still open after ``within_s`` (the client closes its own at once)."""
        end = time.monotonic() + within_s
        while time.monotonic() < end and self.open:
            time.sleep(0.02)
        return self.open

    def close(self) -> None:
        self.stop.set()
        self.server.shutdown()
        self.server.server_close()


def _handler(state: Hostile) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.1"

        def log_message(self, format: str, *args: Any) -> None:
            pass

        def do_POST(self) -> None:
            self.rfile.read(int(self.headers.get("Content-Length") or 0))
            with state.lock:
                state.requests += 1
                state.open += 1
                mode = state.mode
            try:
                getattr(self, "mode_" + mode)()
            except OSError:  # the client closed the connection: what the tests want
                pass
            finally:
                with state.lock:
                    state.open -= 1
                self.close_connection = True

        def write(self, data: bytes) -> None:
            self.wfile.write(data)
            self.wfile.flush()
            with state.lock:
                state.sent += len(data)

        def head(self, status: int, **headers: str) -> None:
            self.send_response(status)
            for name, value in headers.items():
                self.send_header(name.replace("_", "-"), value)
            self.end_headers()

        def mode_good(self) -> None:
            self.head(200, Content_Type="application/json", Content_Length=str(len(GOOD)))
            self.write(GOOD)

        def mode_drip_headers(self) -> None:
            self.wfile.write(b"HTTP/1.1 200 OK\r\nX-Drip: ")
            while not state.stop.is_set():
                self.write(b"a")
                time.sleep(0.05)

        def mode_huge_length(self) -> None:
            self.head(200, Content_Type="application/json", Content_Length="10000000")
            self.write(b"{")

        def mode_drip_body(self) -> None:
            self.head(200, Content_Type="application/json", Content_Length="100000")
            self.write(b'{"id": "')
            while not state.stop.is_set():
                self.write(b"a")
                time.sleep(0.05)

        def mode_endless_chunks(self) -> None:
            self.head(200, Content_Type="application/json", Transfer_Encoding="chunked")
            chunk = b"a" * 65536
            frame = b"%x\r\n" % len(chunk) + chunk + b"\r\n"
            self.write(b'5\r\n{"a":\r\n')
            while not state.stop.is_set():
                self.write(frame)

        def mode_gzip_bomb(self) -> None:
            self.head(
                200,
                Content_Type="application/json",
                Content_Encoding="gzip",
                Content_Length=str(len(BOMB)),
            )
            self.write(BOMB)

        def mode_redirect_302(self) -> None:
            self.head(302, Location=state.location, Content_Length="0")

        def mode_redirect_307(self) -> None:
            self.head(307, Location=state.location, Content_Length="0")

        def mode_html(self) -> None:
            page = b"<html><body>Welcome to nginx!</body></html>"
            self.head(200, Content_Type="text/html", Content_Length=str(len(page)))
            self.write(page)

        def mode_bad_json(self) -> None:
            text = b'{"id": "x", "choices": [{'
            self.head(200, Content_Type="application/json", Content_Length=str(len(text)))
            self.write(text)

    return Handler


@pytest.fixture(scope="module")
def servers() -> Iterator[tuple[Hostile, Hostile]]:
    main, other = Hostile(), Hostile()
    try:
        yield main, other
    finally:
        main.close()
        other.close()


@pytest.fixture
def hostile(servers: tuple[Hostile, Hostile]) -> Hostile:
    guard.reset_network_llm_guard()
    servers[0].reset("good")
    servers[1].reset("good")
    return servers[0]


def request() -> LLMRequest:
    return LLMRequest(messages=({"role": "user", "content": "Build a hammer."},))


def make(backend_class: type[LiteLLMBackend], url: str, **options: Any) -> LiteLLMBackend:
    settings: dict[str, Any] = {
        "api_base": url,
        "api_key": "sk-hostile-canary-1",
        "backoff_s": 0.01,
        "max_retries": 4,
        "timeout_s": 1.0,
        "deadline_s": 2.5,
        "max_response_bytes": CAP,
    }
    settings.update(options)
    return backend_class("m", **settings)


def timed(made: LiteLLMBackend, asynchronous: bool = False) -> tuple[LLMError, float]:
    started = time.monotonic()
    with pytest.raises(LLMError) as caught:
        if asynchronous:
            asyncio.run(made.acomplete(request()))
        else:
            made.complete(request())
    return caught.value, time.monotonic() - started


def test_a_good_answer_still_comes_back(
    backend_class: type[LiteLLMBackend], hostile: Hostile
) -> None:
    assert make(backend_class, hostile.url).complete(request()).text == "ok"
    assert asyncio.run(make(backend_class, hostile.url).acomplete(request())).text == "ok"
    assert hostile.wait_closed() == 0


@pytest.mark.parametrize("mode", ["drip_headers", "drip_body"])
@pytest.mark.parametrize("asynchronous", [False, True], ids=["sync", "async"])
def test_a_drip_ends_at_the_deadline(
    backend_class: type[LiteLLMBackend], hostile: Hostile, mode: str, asynchronous: bool
) -> None:
    # a byte every 0.05 s: never silent for timeout_s, so only a wall-clock deadline ends it
    hostile.reset(mode)
    error, took = timed(make(backend_class, hostile.url), asynchronous)
    assert isinstance(error, LLMTimeoutError)
    assert getattr(error, "code", None) == "llm.deadline"
    assert "deadline_s=2.5 s" in str(error)
    assert took < 2.5 + MARGIN_S
    assert 2 <= hostile.requests <= 3  # tries of timeout_s=1 within deadline_s=2.5
    assert hostile.wait_closed() == 0  # the client closed every connection


def test_one_try_ends_at_timeout_s(backend_class: type[LiteLLMBackend], hostile: Hostile) -> None:
    hostile.reset("drip_body")
    error, took = timed(make(backend_class, hostile.url, max_retries=0, deadline_s=60))
    assert getattr(error, "code", None) == "llm.timeout"
    assert "timeout_s=1 s, after 1 try" in str(error)
    assert took < 1.0 + MARGIN_S
    assert hostile.requests == 1


def _bytes_read(error: LLMError) -> tuple[int, int]:
    found = re.search(r"after (\d+) bytes read, (\d+) decoded", str(error))
    assert found, str(error)
    return int(found.group(1)), int(found.group(2))


@pytest.mark.parametrize("asynchronous", [False, True], ids=["sync", "async"])
def test_endless_chunks_stop_at_the_cap(
    backend_class: type[LiteLLMBackend], hostile: Hostile, asynchronous: bool
) -> None:
    hostile.reset("endless_chunks")
    error, took = timed(make(backend_class, hostile.url, deadline_s=30), asynchronous)
    assert getattr(error, "code", None) == "llm.response_too_large"
    assert f"max_response_bytes={CAP}" in str(error)
    read, decoded = _bytes_read(error)
    assert CAP < read <= CAP + 65536 and decoded <= CAP + 65536
    assert hostile.requests == 1  # not retried
    assert took < 10
    assert hostile.wait_closed() == 0


def test_a_gzip_bomb_stops_at_the_cap_while_inflating(
    backend_class: type[LiteLLMBackend], hostile: Hostile
) -> None:
    hostile.reset("gzip_bomb")
    error, _ = timed(make(backend_class, hostile.url))
    assert getattr(error, "code", None) == "llm.response_too_large"
    assert "(decompressed)" in str(error)
    read, decoded = _bytes_read(error)
    assert read <= len(BOMB) and decoded <= CAP + 1
    assert hostile.requests == 1


def test_a_content_length_over_the_cap_is_not_read(
    backend_class: type[LiteLLMBackend], hostile: Hostile
) -> None:
    hostile.reset("huge_length")  # announces 10,000,000 bytes
    error, took = timed(make(backend_class, hostile.url))
    assert getattr(error, "code", None) == "llm.response_too_large"
    assert "Content-Length" in str(error)
    assert hostile.requests == 1 and took < 2


@pytest.mark.parametrize("mode", ["redirect_302", "redirect_307"])
def test_redirects_are_not_followed(
    backend_class: type[LiteLLMBackend],
    servers: tuple[Hostile, Hostile],
    hostile: Hostile,
    mode: str,
) -> None:
    other = servers[1]
    hostile.reset(mode, location=other.url + "/chat/completions")
    error, _ = timed(make(backend_class, hostile.url))
    assert getattr(error, "code", None) == "llm.redirect"
    assert str(mode[-3:]) in str(error)
    assert hostile.requests == 1
    assert other.requests == 0  # the prompt never went to the other port


def test_a_redirect_loop_is_one_request(
    backend_class: type[LiteLLMBackend], hostile: Hostile
) -> None:
    hostile.reset("redirect_307", location=hostile.url + "/chat/completions")
    error, _ = timed(make(backend_class, hostile.url))
    assert getattr(error, "code", None) == "llm.redirect"
    assert hostile.requests == 1


@pytest.mark.parametrize("mode", ["html", "bad_json"])
def test_garbage_200_is_a_bad_response_not_retried(
    backend_class: type[LiteLLMBackend], hostile: Hostile, mode: str
) -> None:
    hostile.reset(mode)
    error, _ = timed(make(backend_class, hostile.url))
    assert getattr(error, "code", None) == "llm.bad_response"
    assert "HTTP 500" not in str(error)
    assert hostile.requests == 1


def test_a_refused_loopback_connection_is_retried_once(
    backend_class: type[LiteLLMBackend],
) -> None:
    made = make(backend_class, closed_port_url(), backoff_s=1.0, deadline_s=60)
    error, took = timed(made)
    assert isinstance(error, LLMConnectionError)
    assert getattr(error, "code", None) == "llm.connection"
    assert "after 2 tries" in str(error)
    assert took < 1.1 * 1.0 + MARGIN_S  # one backoff of ~1 s


def test_a_provider_key_sent_to_a_custom_server_is_named(
    backend_class: type[LiteLLMBackend],
    hostile: Hostile,
    monkeypatch: pytest.MonkeyPatch,
    caplog: pytest.LogCaptureFixture,
) -> None:
    monkeypatch.setenv("OPENAI_API_KEY", "sk-provider-canary-77")
    made = backend_class("m", api_base=hostile.url, max_retries=0)
    with caplog.at_level(logging.WARNING, logger=backend_class._logger.name):
        made.complete(request())
        made.complete(request())
    warned = [r.getMessage() for r in caplog.records if "OPENAI_API_KEY" in r.getMessage()]
    assert len(warned) == 1 and "--api-key-env" in warned[0]
    assert "sk-provider-canary-77" not in caplog.text


def test_a_missing_provider_key_is_found_before_litellm(monkeypatch: pytest.MonkeyPatch) -> None:
    import socket

    def no_network(*args: object) -> None:
        raise AssertionError("a call without a key reached the network")

    monkeypatch.delenv("ANTHROPIC_API_KEY", raising=False)
    monkeypatch.setattr(socket.socket, "connect", no_network)
    guard.allow_network_llm()
    try:
        started = time.monotonic()
        with pytest.raises(LLMError, match=r"set ANTHROPIC_API_KEY.*nothing was sent"):
            LiteLLMBackend("anthropic/claude-sonnet-4-5").complete(request())
        assert time.monotonic() - started < 1.0
    finally:
        guard.reset_network_llm_guard()


def test_deadlines_and_cap_are_options_of_the_spec() -> None:
    spec = backend_spec(llm="openai/o4-mini", timeout_s=120, deadline_s=600)
    assert spec == {
        "type": "litellm",
        "model": "openai/o4-mini",
        "timeout_s": 120,
        "deadline_s": 600,
    }
    made = LiteLLMBackend("openai/o4-mini", timeout_s=120, deadline_s=600, max_response_bytes=2048)
    assert made.to_config() == {
        "type": "litellm.v1",
        "model": "openai/o4-mini",
        "timeout_s": 120.0,
        "deadline_s": 600.0,
        "max_response_bytes": 2048,
    }


@pytest.mark.parametrize("kind", ["litellm", "openai_compatible"])
def test_the_cli_takes_timeout_and_deadline(
    hostile: Hostile, tmp_path: Any, monkeypatch: pytest.MonkeyPatch, capsys: Any, kind: str
) -> None:
    """``generate --timeout 1 --deadline 2.5`` against a dripping server: an LLM error (exit 3)
    at the deadline, one line naming it; a bad value is a usage error (exit 2). ``--backend``
    forces either backend (without it, ``--llm m --api-base`` is openai_compatible)."""
    from prompt2craft.cli import main

    monkeypatch.setenv("HOSTILE_KEY", "sk-hostile-canary-2")
    hostile.reset("drip_body")
    flags = ["--llm", "m", "--api-base", hostile.url, "--api-key-env", "HOSTILE_KEY"]
    flags += ["--backend", kind]
    started = time.monotonic()
    code = main(["generate", "--category", "hammer", *flags, "--timeout", "1", "--deadline",
                 "2.5", "--out", str(tmp_path / "out")])  # fmt: skip
    took = time.monotonic() - started
    err = capsys.readouterr().err
    assert code == 3 and took < 2.5 + MARGIN_S + 5, (code, took, err)  # + the CLI's start
    assert "llm.deadline" in err and "sk-hostile-canary-2" not in err
    with pytest.raises(SystemExit) as bad:  # argparse's usage error
        main(["generate", "--category", "hammer", *flags, "--timeout", "0"])
    assert bad.value.code == 2
    assert "must be a number of seconds > 0" in capsys.readouterr().err
    offline = ["generate", "--category", "hammer", "--timeout", "5", "--out", str(tmp_path / "o")]
    assert main(offline) == 2  # the offline planner: no --llm
    assert "--timeout and --deadline need --llm MODEL" in capsys.readouterr().err


def test_the_tls_context_is_made_once_and_verifies() -> None:
    """One ``SSLContext`` for every try (loading the CA bundle per try cost ~50 ms a call), with
    httpx's default checks: certificates required, host names checked."""
    import ssl

    from prompt2craft.llm.transport import ssl_context

    context = ssl_context()
    assert context is ssl_context()
    assert isinstance(context, ssl.SSLContext)
    assert context.verify_mode == ssl.CERT_REQUIRED and context.check_hostname
