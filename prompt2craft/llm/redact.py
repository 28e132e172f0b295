"""API keys never shown: known keys and key-shaped text redacted, a key holder, a log filter."""

from __future__ import annotations

import logging
import os
import re
import threading
from collections.abc import Iterable

REDACTED = "***"
"""What a redacted key is replaced with."""

PROVIDER_KEY_VARIABLES: dict[str, str] = {
    "openai": "OPENAI_API_KEY",
    "anthropic": "ANTHROPIC_API_KEY",
    "gemini": "GEMINI_API_KEY",
    "mistral": "MISTRAL_API_KEY",
    "groq": "GROQ_API_KEY",
    "deepseek": "DEEPSEEK_API_KEY",
    "xai": "XAI_API_KEY",
    "openrouter": "OPENROUTER_API_KEY",
    "together_ai": "TOGETHERAI_API_KEY",
    "cohere": "COHERE_API_KEY",
    "azure": "AZURE_API_KEY",
    "fireworks_ai": "FIREWORKS_AI_API_KEY",
    "perplexity": "PERPLEXITYAI_API_KEY",
}
"""The environment variable litellm reads each provider's key from (the first hint we give)."""

_secrets: set[str] = set()
_secrets_lock = threading.Lock()

_PATTERNS: tuple[tuple[re.Pattern[str], str], ...] = (
    (re.compile(r"\bsk-[A-Za-z0-9_\-*.]{4,}"), REDACTED),  # OpenAI / Anthropic style keys
    (re.compile(r"\bAIza[0-9A-Za-z_\-]{20,}"), REDACTED),  # Google API keys
    (re.compile(r"(?i)(\bbearer\s+)[^\s\"',;]+"), r"\1" + REDACTED),
    (
        re.compile(
            r"(?i)(\b(?:api[_-]?key|x-api-key|x-goog-api-key|authorization)[\"']?\s*[:=]\s*[\"']?)"
            r"(?!bearer\b)[^\s\"',&}]+"
        ),
        r"\1" + REDACTED,
    ),
    (re.compile(r"([?&](?:key|api_key|token)=)[^&\s\"']+"), r"\1" + REDACTED),
    (re.compile(r"(://)[^/\s:@]+:[^/\s@]+@"), r"\1" + REDACTED + "@"),  # user:password@host
)


def remember_secret(secret: str | None) -> None:
    """Hide ``secret`` (a key given to a backend) in every later ``redact``."""
    if secret and len(secret) >= 6:
        with _secrets_lock:
            _secrets.add(secret)


def _current_secrets(extra: Iterable[str] = ()) -> list[str]:
    with _secrets_lock:
        found = set(_secrets)
    for name in PROVIDER_KEY_VARIABLES.values():
        value = os.environ.get(name)
        if value and len(value) >= 6:
            found.add(value)
    found.update(s for s in extra if s and len(s) >= 6)
    return sorted(found, key=len, reverse=True)  # longest first: no partial leftovers


def redact(text: str, secrets: Iterable[str] = (), *, patterns: bool = True) -> str:
    """``text`` with every known API key (and anything shaped like one) replaced by ``***``.

    Args:
        text: Any message, exception text or log line.
        secrets: Further exact strings to hide (keys given to backends and the values of the
            providers' key variables are always hidden).
        patterns: Also hide key-shaped text (``sk-...``, ``Bearer ...``, ``api_key=...``);
            False hides only exact known keys (used for model answers).
    """
    if not isinstance(text, str):
        text = str(text)
    for secret in _current_secrets(secrets):
        text = text.replace(secret, REDACTED)
    if patterns:
        for pattern, replacement in _PATTERNS:
            text = pattern.sub(replacement, text)
    return text


class RedactingFilter(logging.Filter):
    """Redacts keys from every record of the logger it is attached to (message and traceback)."""

    def filter(self, record: logging.LogRecord) -> bool:
        try:
            message = record.getMessage()
        except Exception:  # a malformed record is not ours to fix
            return True
        cleaned = redact(message)
        if cleaned != message:
            record.msg, record.args = cleaned, None
        if record.exc_info:
            record.exc_text = redact(logging.Formatter().formatException(record.exc_info))
            record.exc_info = None
        elif record.exc_text:
            record.exc_text = redact(record.exc_text)
        return True


FILTERED_LOGGERS = ("LiteLLM", "LiteLLM Router", "LiteLLM Proxy", "litellm", "httpx", "openai")
"""The loggers of litellm and its HTTP stack; the backend puts ``REDACTING_FILTER`` on them."""

REDACTING_FILTER = RedactingFilter()
"""The one filter instance (attached once per logger)."""


class Secret:
    """Holds a key; its repr and str are ``***`` (so ``vars(backend)`` dumps do not show it)."""

    __slots__ = ("value",)

    def __init__(self, value: str) -> None:
        self.value = value

    def __repr__(self) -> str:
        return REDACTED

    __str__ = __repr__
