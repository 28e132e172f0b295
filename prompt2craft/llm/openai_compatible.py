"""The openai_compatible backend: OpenAI's chat-completions protocol over httpx, without litellm.

For an explicit OpenAI-compatible endpoint (``--llm openai/MODEL --api-base URL``: vLLM,
llama.cpp, LM Studio, Ollama's ``/v1``, a proxy, OpenAI itself) a call costs the request, not
litellm's import (about 5 s of CPU and 260 MiB). It is the litellm backend's options, checks
and retry loop (it subclasses ``LiteLLMBackend``) with the HTTP request made here: the guarded
client of ``llm.transport`` (deadlines, size cap, no redirects, the guard on every hop), the
retry policy of ``llm.retry``, the redaction of ``llm.redact`` and the error codes of
``llm.litellm_errors``. What it cannot do without litellm: ``cost_usd`` (no price table: None)
and other providers' protocols (``anthropic/…``, ``gemini/…``: the litellm backend).
"""

from __future__ import annotations

import asyncio
import copy
import json
import logging
import os
import threading
import time
from typing import Any, ClassVar
from urllib.parse import urlsplit, urlunsplit

from prompt2craft.errors import LLMAuthenticationError, LLMError
from prompt2craft.llm.base import llm_backends
from prompt2craft.llm.guard import check_network_llm
from prompt2craft.llm.litellm_backend import (
    _ASYNC_GRACE_S,
    _OPTION_PARAMS,
    _RESERVED_PARAMS,
    NO_KEY_PLACEHOLDER,
    LiteLLMBackend,
    _Attempts,
    _is_openai_host,
)
from prompt2craft.llm.redact import filter_loggers, redact
from prompt2craft.llm.structured import openai_supports_response_schema, plan_response_format
from prompt2craft.llm.transport import guarded_client
from prompt2craft.model.exchange import LLMRequest, LLMResponse

logger = logging.getLogger(__name__)

OPENAI_BASE = "https://api.openai.com/v1"
"""Where a call goes without ``api_base`` and without ``OPENAI_BASE_URL``."""

PATH = "/chat/completions"
"""Appended to ``api_base`` (its path; its query, if any, is kept)."""

_LITELLM_PARAMS = ("drop_params", "custom_llm_provider", "metadata", "mock_response")

_filtered = False
_filter_lock = threading.Lock()


class _HTTPStatusFailure(Exception):
    """A non-2xx answer: ``status_code``, the answer's ``headers`` (``Retry-After``) and the
    server's error message (``error.message`` of an OpenAI-style body, else the start of it)."""

    def __init__(self, status_code: int, message: str, headers: dict[str, str]) -> None:
        super().__init__(message)
        self.status_code = status_code
        self.headers = headers


class OpenAICompatibleBackend(LiteLLMBackend):
    """A model behind an OpenAI-compatible ``/chat/completions`` endpoint, spoken to directly.

    The options are ``LiteLLMBackend``'s, meaning the same (``model``, ``api_base``, ``api_key``,
    ``api_key_env``, ``timeout_s``, ``deadline_s``, ``max_response_bytes``, ``max_retries``,
    ``backoff_s``, ``max_backoff_s``, ``max_tokens``, ``temperature``, ``reasoning_effort``,
    ``send_seed``, ``structured_output``, ``params``), except:

    - ``model``: sent as given, without an ``openai/`` prefix (``openai/qwen2.5-vl`` and
      ``qwen2.5-vl`` both send ``qwen2.5-vl``).
    - ``api_base``: the endpoint (``http://127.0.0.1:8000/v1``; the request goes to
      ``<api_base>/chat/completions``); None: ``OPENAI_BASE_URL``, else OpenAI's.
    - ``structured_output="auto"``: the plan's schema goes to the OpenAI models known to take a
      ``json_schema`` response format (``structured.OPENAI_SCHEMA_MODELS``; litellm's table is
      not loaded), not to other names; a refusal is handled as by litellm's backend.
    - ``params``: fields added to the request body unchanged (``top_p``, ``stop``,
      ``response_format``, ``max_completion_tokens``, ...); ``extra_headers`` (a dict) are sent
      as HTTP headers. litellm's own arguments (``drop_params``, ...) are refused.
    - ``LLMResponse.cost_usd`` is None: there is no price table without litellm.

    Raises:
        ConfigurationError: an option is not allowed (the message says what is).
    """

    name = "openai_compatible"
    _label = "openai_compatible"
    _type = "openai_compatible.v1"
    _reserved: ClassVar[dict[str, str]] = {
        **_RESERVED_PARAMS,
        **{
            name: "it is an argument of litellm, not of the OpenAI protocol (use the litellm "
            "backend for it)"
            for name in _LITELLM_PARAMS
        },
    }
    _logger = logger

    # ------------------------------------------------------------------ calls

    def complete(self, request: LLMRequest) -> LLMResponse:
        """Answer one request with a POST to ``<api_base>/chat/completions``; the same bounds,
        retries and errors as ``LiteLLMBackend.complete``."""
        body, headers = self._request(request, self._before_call())
        attempts = _Attempts(self, None, body)
        while True:
            limits = attempts.next_try()
            client = guarded_client(self._url(), limits, asynchronous=False)
            try:
                response = client.post(self._endpoint(), content=_encode(body), headers=headers)
                raw = _read(response)
            except Exception as error:
                outcome = attempts.failed(error, limits)
            else:
                return self._response(raw, attempts, None)
            finally:
                client.close()
            if isinstance(outcome, LLMError):
                raise outcome from None
            time.sleep(outcome)

    async def acomplete(self, request: LLMRequest) -> LLMResponse:
        """Answer one request asynchronously; see ``complete`` (same errors)."""
        body, headers = self._request(request, self._before_call())
        attempts = _Attempts(self, None, body)
        while True:
            limits = attempts.next_try()
            client = guarded_client(self._url(), limits, asynchronous=True)
            wait = max(limits.deadline - time.monotonic(), 0.0) + _ASYNC_GRACE_S
            try:
                raw = await asyncio.wait_for(self._apost(client, body, headers), wait)
            except Exception as error:
                if isinstance(error, (asyncio.TimeoutError, TimeoutError)) and not limits.failure:
                    limits.failure = ("deadline", "the try's deadline passed (cancelled)")
                outcome = attempts.failed(error, limits)
            else:
                return self._response(raw, attempts, None)
            finally:
                await client.aclose()
            if isinstance(outcome, LLMError):
                raise outcome from None
            await asyncio.sleep(outcome)

    async def _apost(self, client: Any, body: dict[str, Any], headers: dict[str, str]) -> Any:
        response = await client.post(self._endpoint(), content=_encode(body), headers=headers)
        return _read(response)

    # ------------------------------------------------------------------ the request

    def _before_call(self) -> str | None:
        """The guard's check and the key (nothing is sent when either fails)."""
        _filter_http_loggers()
        check_network_llm(self.model, self._sent_to())
        key = self._key()
        if key is None and self._sent_to() is None and not _env("OPENAI_API_KEY"):
            raise LLMAuthenticationError(
                f"{self._where()}: no API key: set OPENAI_API_KEY to the provider's key, or give "
                f"api_key_env=NAME of the variable holding it (nothing was sent)"
            )
        return key

    def _sent_to(self) -> str | None:
        """The base URL the guard judges: ``api_base``, else ``OPENAI_BASE_URL``, else None
        (OpenAI's cloud)."""
        return self.api_base or _env("OPENAI_BASE_URL") or None

    def _url(self) -> str:
        return self._sent_to() or OPENAI_BASE

    def _endpoint(self) -> str:
        """``<api_base>/chat/completions``, the query of ``api_base`` kept."""
        parts = urlsplit(self._url())
        path = parts.path.rstrip("/") + PATH
        return urlunsplit((parts.scheme, parts.netloc, path, parts.query, ""))

    def _sent_model(self) -> str:
        return self.model.removeprefix("openai/")

    def _request(
        self, request: LLMRequest, key: str | None
    ) -> tuple[dict[str, Any], dict[str, str]]:
        """The JSON body and the headers of one call."""
        if key is None:
            key = _env("OPENAI_API_KEY") or None
            if key is None:
                key = NO_KEY_PLACEHOLDER  # local OpenAI-compatible servers often need none
            elif (
                self.api_base is not None
                and not self._warned_key
                and not _is_openai_host(self.api_base)
            ):
                self._warned_key = True
                logger.warning(
                    "%s: sending OPENAI_API_KEY to this custom api_base; give api_key_env "
                    "(--api-key-env) to choose the key it gets",
                    self._where(),
                )
        body: dict[str, Any] = {
            "model": self._sent_model(),
            "messages": copy.deepcopy(list(request.messages)),
        }
        for option in _OPTION_PARAMS:
            value = getattr(self, option)
            if value is not None:
                body[option] = value
        if self.send_seed and request.sampling_seed is not None:
            body["seed"] = request.sampling_seed
        params = copy.deepcopy(self.params)
        extra = params.pop("extra_headers", None) or {}
        body.update(params)
        if "response_format" not in body and self._sends_plan_schema():
            body["response_format"] = plan_response_format()
        headers = {str(name): str(value) for name, value in dict(extra).items()}
        headers.update(
            {
                "Authorization": f"Bearer {key}",
                "Content-Type": "application/json",
                "Accept": "application/json",
                "User-Agent": "prompt2craft",
            }
        )
        return body, headers

    def _sends_plan_schema(self) -> bool:
        if self.structured_output == "off" or self._schema_refused:
            return False
        if self._schema_supported is None:
            self._schema_supported = openai_supports_response_schema(self.model)
        return self._schema_supported

    def _provider_variable(self) -> str:
        return "OPENAI_API_KEY"


def _env(name: str) -> str:
    return os.environ.get(name, "").strip()


def _encode(body: dict[str, Any]) -> bytes:
    return json.dumps(body, ensure_ascii=False).encode("utf-8")


def _read(response: Any) -> Any:
    """The parsed answer of a 2xx (the transport has checked that a 200 is a JSON object), or
    ``_HTTPStatusFailure`` with the server's message."""
    status = int(response.status_code)
    headers = {str(k): str(v) for k, v in response.headers.items()}
    content = response.content
    if 200 <= status < 300:
        try:
            return json.loads(content)
        except ValueError:
            raise _HTTPStatusFailure(
                status, f"HTTP {status} whose body is not JSON: {content[:200]!r}", headers
            ) from None
    raise _HTTPStatusFailure(status, _error_message(content, status), headers)


def _error_message(content: bytes, status: int) -> str:
    """``error.message`` (or ``error``, ``detail``, ``message``) of an error body, else its
    start."""
    try:
        parsed = json.loads(content)
    except ValueError:
        parsed = None
    if isinstance(parsed, dict):
        error = parsed.get("error")
        if isinstance(error, dict) and error.get("message"):
            return str(error["message"])
        for value in (error, parsed.get("detail"), parsed.get("message")):
            if value:
                return value if isinstance(value, str) else json.dumps(value)[:1000]
    text = content[:1000].decode("utf-8", "replace").strip()
    return redact(text) or f"HTTP {status} with an empty body"


def _filter_http_loggers() -> None:
    """The redacting filter on httpx's and httpcore's loggers (and ours), once."""
    global _filtered
    if not _filtered:
        with _filter_lock:
            import httpx  # noqa: F401  (its loggers, and httpcore's, exist from here on)

            filter_loggers(__name__)
            _filtered = True


llm_backends.register("openai_compatible.v1", OpenAICompatibleBackend)
