"""Guarded HTTP for LLM calls: a wall-clock deadline, a size cap, no redirects, every hop checked.

``guarded_clients`` builds the httpx client of one try, which the litellm backend hands to the
openai SDK (through litellm's ``client=``). Its transport

* ends the try at its deadline: every connect, TLS handshake, read and write of the socket is
  given at most the time left (a server that drips its headers or body one byte a second is cut
  off at the deadline, not after every byte's silence);
* reads at most ``max_bytes`` of the answer, compressed and decompressed, while reading
  (``gzip``/``deflate`` are inflated here, by bounded steps; nothing over the cap is kept);
* follows no redirect (a 3xx ends the try: the prompt is never forwarded to another address);
* checks every request's URL with the network guard (``llm.guard``);
* refuses a 200 answer whose body is not a JSON object (an HTML page, invalid JSON).

What went wrong is recorded in the try's ``TryLimits`` (``failure``), so the backend classifies
it whatever litellm and the SDK wrap it in. httpx is imported when a client is built.
"""

from __future__ import annotations

import json
import threading
import time
import urllib.request
import zlib
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import urlsplit

from prompt2craft.errors import LLMError
from prompt2craft.llm.guard import check_network_llm

CONNECT_TIMEOUT_S = 15.0
"""The longest a TCP connect (and TLS handshake) may take, within the try's deadline (s)."""

_CHUNK = 64 * 1024
_LOOPBACK = ("127.0.0.1", "localhost", "::1")


class _TryEnded(Exception):
    """Raised inside the transport to end a try (the backend reads ``TryLimits.failure``)."""


@dataclass
class TryLimits:
    """The bounds of one try and what happened to it.

    Attributes:
        deadline: ``time.monotonic()`` by which the try must be over (connect to last byte).
        max_bytes: The most bytes of answer read, compressed and again decompressed.
        model: The model named in guard messages.
        failure: ``(kind, message)`` when the transport ended the try: kind is
            ``deadline``, ``response_too_large``, ``redirect`` or ``bad_response``.
        refused: A connection was refused (nothing listens at the address).
        bytes_read: Bytes of body read from the socket (compressed).
        bytes_decoded: Bytes of body after decompression.
        requests: How many requests the transport sent.
        guard_error: The guard's ``NetworkGuardError`` when it refused a request's URL.
        streams_open: Sockets opened and not yet closed.
    """

    deadline: float
    max_bytes: int
    model: str = "the model"
    failure: tuple[str, str] | None = None
    refused: bool = False
    bytes_read: int = 0
    bytes_decoded: int = 0
    requests: int = 0
    streams_open: int = 0
    guard_error: LLMError | None = None
    _start: float = field(default_factory=time.monotonic)

    def left(self, timeout: float | None) -> float:
        """The timeout for one socket operation: ``timeout`` cut to the time left.

        Raises:
            _TryEnded: the deadline has passed (recorded as ``deadline``).
        """
        remaining = self.deadline - time.monotonic()
        if remaining <= 0:
            self.fail("deadline", "the try's deadline passed while the answer was being read")
        return remaining if timeout is None else min(timeout, remaining)

    def fail(self, kind: str, message: str) -> Any:
        if self.failure is None:
            self.failure = (kind, message)
        raise _TryEnded(message)


# ----------------------------------------------------------------------------- network layer


def _wrap_stream(stream: Any, limits: TryLimits, asynchronous: bool) -> Any:
    import httpcore

    if asynchronous:

        class AsyncStream(httpcore.AsyncNetworkStream):
            async def read(self, max_bytes: int, timeout: float | None = None) -> bytes:
                return await _timed(stream.read(max_bytes, limits.left(timeout)), limits)

            async def write(self, buffer: bytes, timeout: float | None = None) -> None:
                await _timed(stream.write(buffer, limits.left(timeout)), limits)

            async def aclose(self) -> None:
                limits.streams_open -= 1
                await stream.aclose()

            async def start_tls(
                self,
                ssl_context: Any,
                server_hostname: str | None = None,
                timeout: float | None = None,
            ) -> Any:
                tls = await stream.start_tls(ssl_context, server_hostname, limits.left(timeout))
                limits.streams_open += 1
                return _wrap_stream(tls, limits, True)

            def get_extra_info(self, info: str) -> Any:
                return stream.get_extra_info(info)

        return AsyncStream()

    class SyncStream(httpcore.NetworkStream):
        def read(self, max_bytes: int, timeout: float | None = None) -> bytes:
            return _timed_sync(lambda: stream.read(max_bytes, limits.left(timeout)), limits)

        def write(self, buffer: bytes, timeout: float | None = None) -> None:
            _timed_sync(lambda: stream.write(buffer, limits.left(timeout)), limits)

        def close(self) -> None:
            limits.streams_open -= 1
            stream.close()

        def start_tls(
            self, ssl_context: Any, server_hostname: str | None = None, timeout: float | None = None
        ) -> Any:
            tls = stream.start_tls(ssl_context, server_hostname, limits.left(timeout))
            limits.streams_open += 1
            return _wrap_stream(tls, limits, False)

        def get_extra_info(self, info: str) -> Any:
            return stream.get_extra_info(info)

    return SyncStream()


def _expired(limits: TryLimits) -> bool:
    return limits.deadline - time.monotonic() <= 0.02


def _timed_sync(operation: Any, limits: TryLimits) -> Any:
    import httpcore

    try:
        return operation()
    except httpcore.TimeoutException:
        if _expired(limits):
            limits.fail("deadline", "the try's deadline passed while the answer was being read")
        raise


async def _timed(operation: Any, limits: TryLimits) -> Any:
    import httpcore

    try:
        return await operation
    except httpcore.TimeoutException:
        if _expired(limits):
            limits.fail("deadline", "the try's deadline passed while the answer was being read")
        raise


def _refused(error: BaseException) -> bool:
    seen = 0
    current: BaseException | None = error
    while current is not None and seen < 20:
        if (
            isinstance(current, ConnectionRefusedError)
            or "connection refused" in str(current).lower()
        ):
            return True
        current = current.__cause__ or current.__context__
        seen += 1
    return False


def _network_backend(inner: Any, limits: TryLimits, asynchronous: bool) -> Any:
    import httpcore

    if asynchronous:

        class AsyncBackend(httpcore.AsyncNetworkBackend):
            async def connect_tcp(
                self,
                host: str,
                port: int,
                timeout: float | None = None,
                local_address: str | None = None,
                socket_options: Any = None,
            ) -> Any:
                wait = min(limits.left(timeout), CONNECT_TIMEOUT_S)
                try:
                    stream = await inner.connect_tcp(
                        host, port, wait, local_address, socket_options
                    )
                except httpcore.ConnectError as error:
                    limits.refused = limits.refused or _refused(error)
                    raise
                limits.streams_open += 1
                return _wrap_stream(stream, limits, True)

            async def connect_unix_socket(
                self, path: str, timeout: float | None = None, socket_options: Any = None
            ) -> Any:
                stream = await inner.connect_unix_socket(path, limits.left(timeout), socket_options)
                limits.streams_open += 1
                return _wrap_stream(stream, limits, True)

            async def sleep(self, seconds: float) -> None:
                await inner.sleep(seconds)

        return AsyncBackend()

    class SyncBackend(httpcore.NetworkBackend):
        def connect_tcp(
            self,
            host: str,
            port: int,
            timeout: float | None = None,
            local_address: str | None = None,
            socket_options: Any = None,
        ) -> Any:
            wait = min(limits.left(timeout), CONNECT_TIMEOUT_S)
            try:
                stream = inner.connect_tcp(host, port, wait, local_address, socket_options)
            except httpcore.ConnectError as error:
                limits.refused = limits.refused or _refused(error)
                raise
            limits.streams_open += 1
            return _wrap_stream(stream, limits, False)

        def connect_unix_socket(
            self, path: str, timeout: float | None = None, socket_options: Any = None
        ) -> Any:
            stream = inner.connect_unix_socket(path, limits.left(timeout), socket_options)
            limits.streams_open += 1
            return _wrap_stream(stream, limits, False)

        def sleep(self, seconds: float) -> None:
            inner.sleep(seconds)

    return SyncBackend()


# ----------------------------------------------------------------------------- HTTP layer


class _Body:
    """Counts and inflates the answer's body within the cap, chunk by chunk."""

    def __init__(self, limits: TryLimits, encoding: str) -> None:
        self.limits = limits
        self.parts: list[bytes] = []
        if encoding in ("", "identity"):
            self.inflater: Any = None
        elif encoding in ("gzip", "x-gzip"):
            self.inflater = zlib.decompressobj(zlib.MAX_WBITS | 16)
        elif encoding == "deflate":
            self.inflater = zlib.decompressobj(zlib.MAX_WBITS | 32)  # zlib or gzip header
        else:
            limits.fail(
                "bad_response",
                f"the answer uses Content-Encoding {encoding!r}; only gzip and deflate are read",
            )

    def feed(self, chunk: bytes) -> None:
        limits = self.limits
        limits.bytes_read += len(chunk)
        if limits.bytes_read > limits.max_bytes:
            self._too_large("compressed" if self.inflater is not None else "")
        if self.inflater is None:
            self._keep(chunk)
            return
        data = chunk
        while data:
            room = limits.max_bytes - limits.bytes_decoded + 1
            try:
                out = self.inflater.decompress(data, room)
            except zlib.error as error:
                limits.fail("bad_response", f"the compressed answer cannot be inflated: {error}")
            self._keep(out)
            data = self.inflater.unconsumed_tail

    def _keep(self, data: bytes) -> None:
        limits = self.limits
        limits.bytes_decoded += len(data)
        if limits.bytes_decoded > limits.max_bytes:
            self.parts.clear()
            self._too_large("decompressed" if self.inflater is not None else "")
        self.parts.append(data)

    def _too_large(self, which: str) -> None:
        self.parts.clear()
        label = f" ({which})" if which else ""
        limits = self.limits
        limits.fail(
            "response_too_large",
            f"the answer is larger than max_response_bytes={limits.max_bytes}{label}: reading "
            f"stopped after {limits.bytes_read} bytes read, {limits.bytes_decoded} decoded",
        )

    def content(self) -> bytes:
        return b"".join(self.parts)


def _check_request(request: Any, limits: TryLimits) -> None:
    from prompt2craft.errors import NetworkGuardError

    limits.requests += 1
    try:
        check_network_llm(limits.model, str(request.url))
    except NetworkGuardError as error:
        limits.guard_error = error
        raise
    limits.left(None)
    request.headers["Accept-Encoding"] = "gzip, deflate"


def _check_head(response: Any, limits: TryLimits) -> str:
    status = response.status_code
    if 300 <= status < 400:
        where = response.headers.get("location", "")
        target = f" to {_shown(where)}" if where else ""
        limits.fail(
            "redirect",
            f"the server answered HTTP {status} (a redirect{target}); redirects are not "
            f"followed: point api_base at the address that answers",
        )
    length = response.headers.get("content-length")
    if length is not None and length.strip().isdigit() and int(length) > limits.max_bytes:
        limits.fail(
            "response_too_large",
            f"the answer announces {int(length)} bytes (Content-Length), more than "
            f"max_response_bytes={limits.max_bytes}: not read",
        )
    return str(response.headers.get("content-encoding", "")).strip().lower()


def _answer(response: Any, body: _Body, limits: TryLimits) -> Any:
    import httpx

    content = body.content()
    if response.status_code == 200:
        try:
            parsed = json.loads(content)
        except ValueError:
            parsed = None
        if not isinstance(parsed, dict):
            kind = str(response.headers.get("content-type", "")).split(";")[0] or "no type"
            limits.fail(
                "bad_response",
                f"the server answered HTTP 200 with a body that is not a JSON object "
                f"({kind}, {len(content)} bytes, starting {content[:40]!r})",
            )
    headers = [
        (name, value)
        for name, value in response.headers.raw
        if name.lower() not in (b"content-encoding", b"content-length", b"transfer-encoding")
    ]
    return httpx.Response(
        status_code=response.status_code,
        headers=headers,
        content=content,
        extensions={k: v for k, v in response.extensions.items() if k != "network_stream"},
    )


def _shown(url: str) -> str:
    from prompt2craft.llm.guard import shown_url

    return shown_url(url) if "://" in url else "a relative path"


def _proxy_for(url: str) -> str | None:
    host = (urlsplit(url).hostname or "").lower()
    if not host or host in _LOOPBACK or urllib.request.proxy_bypass(host):
        return None
    return urllib.request.getproxies().get(urlsplit(url).scheme)


_ssl_context: Any = None
_ssl_lock = threading.Lock()


def ssl_context() -> Any:
    """The TLS context of every try, made once per process: httpx makes one per transport by
    default, and loading the CA bundle into it (``load_verify_locations``) costs about 50 ms,
    most of a loopback call. The same settings as httpx's default (certifi's bundle, or
    ``SSL_CERT_FILE`` / ``SSL_CERT_DIR`` as set at the first call); an ``SSLContext`` is safe to
    share between threads."""
    global _ssl_context
    if _ssl_context is None:
        with _ssl_lock:
            if _ssl_context is None:
                import httpx

                _ssl_context = httpx.create_ssl_context()
    return _ssl_context


def guarded_client(url: str, limits: TryLimits, *, asynchronous: bool) -> Any:
    """The httpx client of one try to ``url`` (``api_base``), bounded by ``limits``.

    Close it after the try: that closes its connection.
    """
    import httpx

    proxy = _proxy_for(url)
    timeout = httpx.Timeout(max(limits.deadline - time.monotonic(), 0.001))
    if asynchronous:
        inner_async = httpx.AsyncHTTPTransport(proxy=proxy, verify=ssl_context())
        apool = inner_async._pool
        apool._network_backend = _network_backend(apool._network_backend, limits, True)

        class AsyncGuarded(httpx.AsyncBaseTransport):
            async def handle_async_request(self, request: httpx.Request) -> httpx.Response:
                _check_request(request, limits)
                response = await inner_async.handle_async_request(request)
                try:
                    body = _Body(limits, _check_head(response, limits))
                    async for chunk in response.aiter_raw(_CHUNK):
                        body.feed(chunk)
                finally:
                    await response.aclose()
                return _answer(response, body, limits)

            async def aclose(self) -> None:
                await inner_async.aclose()

        return httpx.AsyncClient(
            transport=AsyncGuarded(), timeout=timeout, follow_redirects=False, trust_env=False
        )
    inner = httpx.HTTPTransport(proxy=proxy, verify=ssl_context())
    pool = inner._pool
    pool._network_backend = _network_backend(pool._network_backend, limits, False)

    class Guarded(httpx.BaseTransport):
        def handle_request(self, request: httpx.Request) -> httpx.Response:
            _check_request(request, limits)
            response = inner.handle_request(request)
            try:
                body = _Body(limits, _check_head(response, limits))
                for chunk in response.iter_raw(_CHUNK):
                    body.feed(chunk)
            finally:
                response.close()
            return _answer(response, body, limits)

        def close(self) -> None:
            inner.close()

    return httpx.Client(
        transport=Guarded(), timeout=timeout, follow_redirects=False, trust_env=False
    )
