"""litellm's exceptions mapped to prompt2craft's LLM errors: kind, HTTP status and the message.

The error classes are in ``prompt2craft.errors``; which kinds are retried is ``llm.retry``'s.
"""

from __future__ import annotations

import re
import sys
from typing import Any

from prompt2craft.errors import (
    LLMAuthenticationError,
    LLMBadRequestError,
    LLMConnectionError,
    LLMError,
    LLMRateLimitError,
    LLMServerError,
    LLMTimeoutError,
)
from prompt2craft.llm.redact import redact
from prompt2craft.llm.retry import error_chain


def classify(error: BaseException, litellm: Any = None) -> tuple[str, int | None]:
    """``(kind, HTTP status)``: kind is auth, bad_request, rate_limit, timeout, server,
    connection or other. ``litellm``: the imported module, whose exception classes count too."""
    import httpx

    # the openai SDK's classes count only where it is loaded (litellm loads it; the
    # openai_compatible backend never does, and importing it here would cost 0.7 s)
    openai = sys.modules.get("openai")
    chain = list(error_chain(error))
    status = status_of(error)
    timeouts: tuple[type[BaseException], ...] = (TimeoutError, httpx.TimeoutException)
    connection: tuple[type[BaseException], ...] = (ConnectionError, httpx.TransportError)
    if openai is not None:
        timeouts += (openai.APITimeoutError,)
        connection += (openai.APIConnectionError,)
    if any(isinstance(e, timeouts) for e in chain) or _is(litellm, error, "Timeout"):
        return "timeout", status
    if any(isinstance(e, connection) for e in chain) or _is(litellm, error, "APIConnectionError"):
        return "connection", status
    for link in chain:  # the client refused before sending (e.g. no key at all)
        if openai is None:
            break
        if isinstance(link, openai.OpenAIError) and not isinstance(link, openai.APIError):
            text = str(link).lower()
            if "api_key" in text or "credential" in text:
                return "auth", None
            return "other", None
    if status is not None:
        if status in (401, 403):
            return "auth", status
        if status == 408:
            return "timeout", status
        if status == 429:
            return "rate_limit", status
        if status >= 500:
            return "server", status
        if 400 <= status < 500:
            return "bad_request", status
    if _is(litellm, error, "AuthenticationError") or _is(litellm, error, "PermissionDeniedError"):
        return "auth", status
    if _is(litellm, error, "RateLimitError"):
        return "rate_limit", status
    if _is(litellm, error, "BadRequestError") or _is(litellm, error, "NotFoundError"):
        return "bad_request", status
    return "other", status


def _is(litellm: Any, error: BaseException, name: str) -> bool:
    cls = getattr(litellm, name, None) if litellm is not None else None
    return isinstance(cls, type) and isinstance(error, cls)


def status_of(error: BaseException) -> int | None:
    """The HTTP status of a failed call, if it has one."""
    status = getattr(error, "status_code", None)
    if isinstance(status, int) and not isinstance(status, bool):
        return status
    response_status = getattr(getattr(error, "response", None), "status_code", None)
    return response_status if isinstance(response_status, int) else None


_CLASS_PREFIX = re.compile(r"^(?:litellm\.)?[A-Za-z]*(?:Error|Timeout):\s*")


def message_of(error: BaseException) -> str:
    """The provider's message without litellm's repeated class-name prefixes or a final period,
    every secret form redacted before it is cut to 1,000 characters (a cut could split a key)."""
    text = redact(str(error).strip())
    for _ in range(3):
        text = _CLASS_PREFIX.sub("", text)
    text = text.rstrip(" .") or type(error).__name__
    return text if len(text) <= 1000 else text[:1000] + " ..."


CODES: dict[str, str] = {
    "auth": "llm.auth",
    "bad_request": "llm.bad_request",
    "rate_limit": "llm.rate_limit",
    "timeout": "llm.timeout",
    "deadline": "llm.deadline",
    "connection": "llm.connection",
    "server": "llm.server",
    "response_too_large": "llm.response_too_large",
    "redirect": "llm.redirect",
    "bad_response": "llm.bad_response",
    "other": "llm.error",
}
"""The stable code of each kind of failure: the raised error's ``code`` attribute, also at the
start of its message (``[llm.response_too_large] ...``)."""


def to_llm_error(
    kind: str,
    error: BaseException,
    tries: int,
    status: int | None,
    *,
    where: str,
    key_hint: str,
    timeout_s: float,
    api_base: str | None,
    detail: str | None = None,
    deadline_s: float | None = None,
    max_response_bytes: int | None = None,
) -> LLMError:
    """The error to raise for a failed call: its class by ``kind``, the provider's message
    (redacted), the tries made and what to do. ``where`` names the model (and server);
    ``detail``, when given, replaces the provider's message (what our transport saw). The
    error's ``code`` attribute is ``CODES[kind]``."""
    made = _make(
        kind, error, tries, status, where=where, key_hint=key_hint, timeout_s=timeout_s,
        api_base=api_base, detail=redact(detail if detail else message_of(error)),
        deadline_s=deadline_s, max_response_bytes=max_response_bytes,
    )  # fmt: skip
    code = CODES.get(kind, "llm.error")
    made.args = (f"[{code}] {made.args[0]}",)
    made.code = code  # type: ignore[attr-defined]
    return made


def _make(
    kind: str,
    error: BaseException,
    tries: int,
    status: int | None,
    *,
    where: str,
    key_hint: str,
    timeout_s: float,
    api_base: str | None,
    detail: str,
    deadline_s: float | None,
    max_response_bytes: int | None,
) -> LLMError:
    tried = f"{tries} {'try' if tries == 1 else 'tries'}"
    http = f"HTTP {status}" if status else "no HTTP status"
    if kind == "auth":
        return LLMAuthenticationError(
            f"{where}: the credentials were refused or missing ({http}) after {tried}, not "
            f"retried: {detail}. To fix: {key_hint}."
        )
    if kind == "bad_request":
        return LLMBadRequestError(
            f"{where}: the provider refused the request ({http}) after {tried}, not "
            f"retried: {detail}. Check the model name (a litellm model string such as "
            f"'openai/gpt-4o', 'anthropic/claude-sonnet-4-5', 'gemini/gemini-2.5-pro') and the "
            f"parameters (max_tokens, temperature, reasoning_effort, params; "
            f"params={{'drop_params': True}} lets litellm drop unsupported ones)."
        )
    if kind == "rate_limit":
        return LLMRateLimitError(
            f"{where}: still rate-limited (HTTP 429) after {tried}: {detail}. Lower the "
            f"request rate or concurrency, raise max_retries / max_backoff_s, or check the "
            f"account's quota."
        )
    if kind == "timeout":
        return LLMTimeoutError(
            f"{where}: no answer within timeout_s={timeout_s:g} s, after {tried}: "
            f"{detail}. Raise timeout_s (reasoning models can need minutes) or check that "
            f"the server is not overloaded."
        )
    if kind == "deadline":
        limit = f"deadline_s={deadline_s:g} s" if deadline_s is not None else "the deadline"
        return LLMTimeoutError(
            f"{where}: no answer within the call's {limit} (each try at most "
            f"timeout_s={timeout_s:g} s), after {tried}: {detail}. Raise deadline_s / "
            f"timeout_s (reasoning models can need minutes) or check that the server answers."
        )
    if kind == "connection":
        url = redact(api_base) if api_base else "the provider's endpoint"
        fix = (
            f"check the URL (api_base={url}) and that the server is running"
            if api_base
            else "check the network, proxy and the provider's status"
        )
        return LLMConnectionError(
            f"{where}: cannot connect to {url} after {tried}: {detail}. To fix: {fix}."
        )
    if kind == "server":
        return LLMServerError(
            f"{where}: the provider kept failing ({http}) after {tried}: {detail}. Try again "
            f"later or raise max_retries."
        )
    if kind == "response_too_large":
        return LLMError(
            f"{where}: the answer is too large, after {tried}, not retried: {detail}. Lower "
            f"max_tokens, or raise max_response_bytes (now {max_response_bytes}) if the "
            f"answer is meant to be this large."
        )
    if kind == "redirect":
        return LLMError(
            f"{where}: the server redirected the request, after {tried}, not retried: {detail}."
        )
    if kind == "bad_response":
        return LLMError(
            f"{where}: the server's answer is not a chat completion, after {tried}, not "
            f"retried: {detail}. Check that api_base is the OpenAI-compatible endpoint "
            f"(usually ending in /v1), not a web page or proxy."
        )
    return LLMError(f"{where}: the call failed after {tried} ({type(error).__name__}): {detail}")
