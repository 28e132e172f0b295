"""API keys never shown: every secret form redacted, a key holder, a log filter.

``redact`` is the one place secrets are hidden, in every form they take:

- known keys (given to a backend, read from the variable ``api_key_env`` names, the values of
  the providers' key variables and of any variable named like a key), also without their
  provider prefix (``sk-``, ``sk-proj-``, ``sk-ant-api03-``, …: each suffix after a ``-`` or
  ``_`` of the first ``PREFIX_CHARS`` characters, ``MIN_FRAGMENT`` characters or longer),
  URL-encoded and JSON-escaped;
- key-shaped text: ``sk-…`` and other providers' key prefixes, ``Bearer …``,
  ``api_key=…`` / ``"api_key": "…"`` / ``x-api-key: …``;
- URL userinfo (``https://user:pass@host/v1`` → ``https://***@host/v1``) and query parameters
  named like keys (``?api_key=``, ``key=``, ``token=``, ``access_token=``, ``sig=``, …), also
  URL-encoded. A password, token or query key seen this way is remembered, so a later echo of
  it alone is hidden too.

``redact_data`` applies it to every string of a JSON-like value, ``public_spec`` to a
component's spec (secret-named options dropped).
"""

from __future__ import annotations

import functools
import json
import logging
import os
import re
import threading
from collections.abc import Collection, Iterable
from typing import Any
from urllib.parse import quote, quote_plus, unquote_plus

REDACTED = "***"
"""What a redacted key is replaced with."""

MIN_SECRET = 6
"""The shortest key remembered (shorter strings would redact ordinary words)."""

MIN_FRAGMENT = 8
"""The shortest part of a key (its suffix without the provider prefix) that is redacted."""

PREFIX_CHARS = 24
"""A key's suffixes after each ``-`` or ``_`` in its first characters are redacted too."""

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

KEY_VARIABLES: tuple[str, ...] = (
    *PROVIDER_KEY_VARIABLES.values(),
    "AZURE_OPENAI_API_KEY",
    "GOOGLE_API_KEY",
    "HF_TOKEN",
    "HUGGINGFACE_API_KEY",
    "REPLICATE_API_KEY",
    "REPLICATE_API_TOKEN",
    "TOGETHER_API_KEY",
    "PERPLEXITY_API_KEY",
    "FIREWORKS_API_KEY",
    "NVIDIA_NIM_API_KEY",
    "CEREBRAS_API_KEY",
    "DEEPINFRA_API_KEY",
    "VOYAGE_API_KEY",
    "CODESTRAL_API_KEY",
    "DATABRICKS_TOKEN",
    "WATSONX_APIKEY",
    "AWS_SECRET_ACCESS_KEY",
    "AWS_SESSION_TOKEN",
    "LITELLM_API_KEY",
    "LITELLM_MASTER_KEY",
)
"""Variables whose values are always hidden (litellm's usual provider variables); any other
variable named like a key (``KEY_VARIABLE_NAME``) is hidden too when its value looks like one."""

KEY_VARIABLE_NAME = re.compile(r"(?i)(?:KEY|TOKEN|SECRET|PASSWORD|PASSWD|CREDENTIALS?)$")
"""Names of environment variables that hold keys (``MY_SERVER_KEY``, ``GITHUB_TOKEN``, …)."""

SECRET_KEYS = frozenset({"api_key", "key", "token", "password", "secret", "authorization"})
"""Option names never written into a config, a cache entry or its key (``public_spec``)."""

_secrets: set[str] = set()
_secrets_lock = threading.Lock()

_QUERY_NAMES = (
    r"api[_-]?key|apikey|x-api-key|key|token|access[_-]?token|refresh[_-]?token|id[_-]?token|"
    r"auth|auth[_-]?token|authorization|sig|signature|x-amz-signature|x-amz-security-token|"
    r"password|passwd|secret|client[_-]?secret"
)
_PREFIXED_KEYS = (
    r"\bsk-[A-Za-z0-9_\-*.]{4,}"  # OpenAI / Anthropic / OpenRouter / DeepSeek style keys
    r"|\bAIza[0-9A-Za-z_\-]{20,}"  # Google API keys
    r"|\b(?:gsk|hf|r8|fw|ghp|gho|ghs|github_pat|glpat|xoxb|xoxp)_[A-Za-z0-9_]{16,}"
    r"|\b(?:xai|pplx|nvapi|csk)-[A-Za-z0-9_\-]{16,}"
    r"|\bAKIA[0-9A-Z]{16}\b"  # AWS access key ids
)

_USERINFO = re.compile(r"(?i)\b([a-z][a-z0-9+.\-]*://)([^/\s@?#\"'<>\\]+)@")
_USERINFO_ENCODED = re.compile(r"(?i)(%3A%2F%2F)((?:(?!%2F|%3F|%23)[^\s/?#&\"'@\\])+)%40")
_QUERY = re.compile(rf"(?i)((?:[?&;]|%3F|%26)(?:{_QUERY_NAMES})(?:=|%3D))([^&;\s\"'#<>\\]+)")
_PATTERNS: tuple[tuple[re.Pattern[str], str], ...] = (
    (re.compile(_PREFIXED_KEYS), REDACTED),
    (re.compile(r"(?i)(\bbearer\s+)[^\s\"',;\\]+"), r"\1" + REDACTED),
    (
        re.compile(
            r"(?i)(\b(?:api[_-]?key|apikey|x-api-key|x-goog-api-key|authorization|"
            r"access[_-]?token|client[_-]?secret)(?:\\?[\"'])?\s*[:=]\s*(?:\\?[\"'])?)"
            r"(?!bearer\b)(?!\*\*\*)[^\s\"',&}\\]+"
        ),
        r"\1" + REDACTED,
    ),
)


def remember_secret(secret: str | None) -> None:
    """Hide ``secret`` (a key given to a backend) in every later ``redact``."""
    if isinstance(secret, str):
        secret = secret.strip()
        if len(secret) >= MIN_SECRET and secret != REDACTED:
            with _secrets_lock:
                _secrets.add(secret)


def _learn(value: str) -> None:
    """Remember a secret seen in a URL (a password, a token, a query key), decoded too."""
    for form in {value, unquote_plus(value)}:
        if len(form) >= MIN_FRAGMENT and REDACTED not in form:
            remember_secret(form)


def _looks_like_key(value: str) -> bool:
    """A variable named like a key holds one: long enough, not a path or an ordinary word."""
    if len(value) < MIN_FRAGMENT or value.startswith(("/", "~", "./", "../")):
        return False
    if re.match(r"^[A-Za-z]:[\\/]", value) or "://" in value:  # a Windows path, a URL
        return False
    return not value.isalpha() or len(value) >= 16


def _environment_secrets() -> set[str]:
    found: set[str] = set()
    for name in KEY_VARIABLES:
        value = os.environ.get(name, "").strip()
        if len(value) >= MIN_SECRET:
            found.add(value)
    for name, value in os.environ.items():
        if KEY_VARIABLE_NAME.search(name):
            value = value.strip()
            if _looks_like_key(value):
                found.add(value)
    return found


@functools.lru_cache(maxsize=1024)
def secret_forms(secret: str) -> frozenset[str]:
    """Every form of ``secret`` that is hidden: itself, its suffixes without the provider
    prefix (``MIN_FRAGMENT`` characters or longer), URL-encoded and JSON-escaped."""
    forms = {secret}
    for match in re.finditer(r"[-_]", secret[:PREFIX_CHARS]):
        rest = secret[match.end() :]
        if len(rest) >= MIN_FRAGMENT:
            forms.add(rest)
    for form in list(forms):
        forms.add(quote(form, safe=""))
        forms.add(quote_plus(form, safe=""))
        forms.add(json.dumps(form)[1:-1])
    return frozenset(f for f in forms if f)


def _current_secrets(extra: Iterable[str] = (), environment: set[str] | None = None) -> list[str]:
    with _secrets_lock:
        found = set(_secrets)
    found |= _environment_secrets() if environment is None else environment
    found.update(s for s in extra if isinstance(s, str) and len(s) >= MIN_SECRET)
    forms: set[str] = set()
    for secret in found:
        forms |= secret_forms(secret)
    return sorted(forms, key=len, reverse=True)  # longest first: no partial leftovers


def _userinfo(match: re.Match[str]) -> str:
    user, _, password = match.group(2).partition(":")
    _learn(password or user)
    return match.group(1) + REDACTED + ("@" if match.re is _USERINFO else "%40")


def _query(match: re.Match[str]) -> str:
    if match.group(2) != REDACTED:
        _learn(match.group(2))
    return match.group(1) + REDACTED


def redact(text: str, secrets: Iterable[str] = (), *, patterns: bool = True) -> str:
    """``text`` with every known API key (and anything shaped like one) replaced by ``***``.

    Args:
        text: Any message, exception text, traceback, URL or log line.
        secrets: Further exact strings to hide (keys given to backends, the value of the
            variable ``api_key_env`` names and the values of the providers' key variables are
            always hidden, with and without their prefix).
        patterns: Also hide key-shaped text (``sk-...``, ``Bearer ...``, ``api_key=...``, URL
            userinfo, key-named query parameters); False hides only known keys (used for
            model answers).
    """
    return _redact(text, secrets, patterns, None)


def _redact(text: str, secrets: Iterable[str], patterns: bool, environment: set[str] | None) -> str:
    """``redact``, with the environment's secrets read once by the caller (``redact_data``
    redacts hundreds of strings: reading ``os.environ`` for each was most of its time)."""
    if not isinstance(text, str):
        text = str(text)
    if patterns:  # first: the secrets they reveal are then hidden wherever else they occur
        text = _USERINFO.sub(_userinfo, text)
        text = _USERINFO_ENCODED.sub(_userinfo, text)
        text = _QUERY.sub(_query, text)
    for secret in _current_secrets(secrets, environment):
        if secret in text:
            text = text.replace(secret, REDACTED)
    if patterns:
        for pattern, replacement in _PATTERNS:
            text = pattern.sub(replacement, text)
    return text


def redact_data(
    value: Any,
    secrets: Iterable[str] = (),
    *,
    patterns: bool = True,
    answers: Collection[str] = (),
) -> Any:
    """A copy of a JSON-like ``value`` (dicts, lists, strings, numbers) with every string
    redacted (``redact``); the strings under a key in ``answers`` (e.g. ``"text"``, a model's
    answer) only of known keys. Dict keys, non-strings and the containers' types are kept."""
    secrets = tuple(secrets)
    environment = _environment_secrets()

    def walk(item: Any, exact: bool) -> Any:
        if isinstance(item, str):
            return _redact(item, secrets, patterns and not exact, environment)
        if isinstance(item, dict):
            return {k: walk(v, exact or k in answers) for k, v in item.items()}
        if isinstance(item, list):
            return [walk(v, exact) for v in item]
        if isinstance(item, tuple):
            return tuple(walk(v, exact) for v in item)
        return item

    return walk(value, False)


def public_spec(spec: Any) -> Any:
    """``spec`` without secrets, recursively: secret-named options (``SECRET_KEYS``) dropped,
    every string redacted (an ``api_base``'s userinfo and key-named query parameters become
    ``***``; its host and path are kept). The value of the variable an ``api_key_env`` names
    is remembered, so it is hidden everywhere from now on."""
    if isinstance(spec, dict):
        name = spec.get("api_key_env")
        if isinstance(name, str) and name:
            remember_secret(os.environ.get(name))
        return {
            key: public_spec(value)
            for key, value in spec.items()
            if str(key).lower() not in SECRET_KEYS
        }
    if isinstance(spec, list | tuple):
        return [public_spec(value) for value in spec]
    if isinstance(spec, str):
        return redact(spec)
    return spec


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


FILTERED_LOGGERS = (
    "LiteLLM",
    "LiteLLM Router",
    "LiteLLM Proxy",
    "litellm",
    "httpx",
    "httpcore",
    "openai",
)
"""The loggers of litellm and its HTTP stack, and their children (``openai._base_client``,
``httpcore.http11``…); the backend puts ``REDACTING_FILTER`` on them (``filter_loggers``)."""

REDACTING_FILTER = RedactingFilter()
"""The one filter instance (attached once per logger)."""


def filter_loggers(*extra: str) -> None:
    """Put ``REDACTING_FILTER`` on ``FILTERED_LOGGERS``, ``extra`` and every existing child of
    them: a logger's filters see only the records made on it, not those its children
    propagate (``openai._base_client`` logs each request's URL at DEBUG)."""
    names = (*FILTERED_LOGGERS, *extra)
    children = [n for n in list(logging.Logger.manager.loggerDict) if n.startswith(names)]
    for name in {*names, *children}:
        log = logging.getLogger(name)
        if REDACTING_FILTER not in log.filters:
            log.addFilter(REDACTING_FILTER)


class Secret:
    """Holds a key; its repr and str are ``***`` (so ``vars(backend)`` dumps do not show it)."""

    __slots__ = ("value",)

    def __init__(self, value: str) -> None:
        self.value = value

    def __repr__(self) -> str:
        return REDACTED

    __str__ = __repr__
