"""The litellm backend: any provider (OpenAI, Anthropic, Gemini, Ollama, …) by one model string.

litellm is imported on the first call. Keys are redacted by ``llm.redact``, failed tries retried
by the ``llm.retry`` policy, and litellm's exceptions mapped to our errors by
``llm.litellm_errors``.
"""

from __future__ import annotations

import asyncio
import copy
import logging
import math
import os
import re
import threading
import time
import warnings
from typing import Any, ClassVar

from prompt2craft.errors import ConfigurationError, LLMAuthenticationError, LLMError
from prompt2craft.llm.base import llm_backends
from prompt2craft.llm.guard import check_network_llm, host_of, is_local_host
from prompt2craft.llm.litellm_errors import classify, message_of, to_llm_error
from prompt2craft.llm.redact import (
    PROVIDER_KEY_VARIABLES,
    REDACTED,
    Secret,
    filter_loggers,
    redact,
    remember_secret,
)
from prompt2craft.llm.retry import RetryPolicy, retry_after
from prompt2craft.llm.structured import (
    STRUCTURED_OUTPUT_MODES,
    is_schema_refusal,
    plan_response_format,
    supports_response_schema,
)
from prompt2craft.llm.transport import TryLimits
from prompt2craft.model.exchange import FinishReason, LLMRequest, LLMResponse

logger = logging.getLogger(__name__)

REASONING_EFFORTS = ("none", "minimal", "low", "medium", "high", "xhigh")
"""Allowed ``reasoning_effort`` values (others can still be sent through ``params``)."""

DEFAULT_TIMEOUT_S = 300.0
"""Wall-clock limit of one try (connect, send, wait, headers and body), s: 5 minutes, enough for
a reasoning model's non-streamed answer at high effort."""

DEFAULT_DEADLINE_S = 900.0
"""Wall-clock limit of one call, every try and wait between tries together, s: 15 minutes (three
full tries): a server that accepts and never answers costs at most this much."""

DEFAULT_MAX_RESPONSE_BYTES = 16 * 1024 * 1024
"""The most bytes of one answer read, compressed and again decompressed (16 MiB: a plan's answer
is some kB; the largest output budgets are under 1 MB of JSON)."""

_ASYNC_GRACE_S = 2.0
"""How long past a try's deadline ``acomplete`` waits for litellm before cancelling it (s)."""

_KEY_VARIABLES: dict[str, tuple[str, ...]] = {
    "openai": ("OPENAI_API_KEY",),
    "anthropic": ("ANTHROPIC_API_KEY",),
    "gemini": ("GEMINI_API_KEY", "GOOGLE_API_KEY"),
    "mistral": ("MISTRAL_API_KEY",),
    "groq": ("GROQ_API_KEY",),
    "deepseek": ("DEEPSEEK_API_KEY",),
    "xai": ("XAI_API_KEY",),
    "openrouter": ("OPENROUTER_API_KEY", "OR_API_KEY"),
}
"""Providers that need a key, and the variables litellm reads it from (checked before import)."""

NO_KEY_PLACEHOLDER = "no-key"
"""Sent as the key to an OpenAI-compatible ``api_base`` when no key is configured at all."""

_DEFAULTS: dict[str, Any] = {
    "api_base": None,
    "api_key_env": None,
    "timeout_s": 300.0,
    "deadline_s": 900.0,
    "max_response_bytes": 16 * 1024 * 1024,
    "max_retries": 4,
    "backoff_s": 1.0,
    "max_backoff_s": 60.0,
    "max_tokens": None,
    "temperature": None,
    "reasoning_effort": None,
    "send_seed": False,
    "structured_output": "auto",
    "params": None,
}

_RESERVED_PARAMS: dict[str, str] = {
    "model": "it is the backend's model option",
    "messages": "they come from the request",
    "api_key": "give the api_key or api_key_env option (keys never belong in params)",
    "api_base": "give the api_base option",
    "base_url": "give the api_base option",
    "timeout": "give the timeout_s option",
    "request_timeout": "give the timeout_s option",
    "max_retries": "give the max_retries option (the backend retries itself)",
    "num_retries": "give the max_retries option (the backend retries itself)",
    "stream": "the backend needs the whole answer (streaming is not supported)",
}

_OPTION_PARAMS = ("max_tokens", "temperature", "reasoning_effort")

_FINISH_REASONS: dict[str, FinishReason] = {
    "stop": "stop",
    "end_turn": "stop",
    "length": "length",
    "max_tokens": "length",
    "content_filter": "content_filter",
    "error": "error",
}

_ENV_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

# ----------------------------------------------------------------------------- lazy import

_litellm: Any = None
_import_lock = threading.Lock()

_LOCAL_ONLY_ENV: dict[str, str] = {
    "LITELLM_LOCAL_MODEL_COST_MAP": "True",  # the price table, read at import
    "LITELLM_LOCAL_ANTHROPIC_BETA_HEADERS": "True",  # anthropic/: beta headers, at each call
    "LITELLM_OFFLINE_MODE": "true",  # every other catalog or tokenizer litellm fetches itself
}
"""Set (unless already set) before litellm's first import: litellm then reads its bundled
copies instead of fetching them from GitHub, Hugging Face, the ECB, … at import or call time."""


def _load_litellm() -> Any:
    """Import litellm once (a few seconds), offline, quiet, with key redaction on its loggers."""
    global _litellm
    if _litellm is not None:
        return _litellm
    with _import_lock:
        if _litellm is None:
            # nothing but the provider is ever asked: litellm's own fetches read its bundled
            # copies (a value the user set wins; docs/llm-backends.md, "No network but the
            # provider's")
            for variable, value in _LOCAL_ONLY_ENV.items():
                os.environ.setdefault(variable, value)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # pydantic warnings at import
                import litellm
            # pydantic's "ReadOnly" UserWarnings that some litellm releases emit on first call
            warnings.filterwarnings("ignore", message=r".*ReadOnly.*", category=UserWarning)
            litellm.suppress_debug_info = True  # no "Give Feedback / Get Help" banner on stdout
            if hasattr(litellm, "telemetry"):
                litellm.telemetry = False
            filter_loggers(__name__)  # litellm imported openai, httpx and httpcore: children too
            _litellm = litellm
    return _litellm


# ----------------------------------------------------------------------------- the backend


class LiteLLMBackend:
    """Any LLM litellm can reach, named by one model string, with retries and key redaction.

    Args:
        model: A litellm model string: ``openai/o4-mini-2025-04-16``, ``anthropic/claude-...``,
            ``gemini/gemini-2.5-pro``, ``ollama/llama3.2``. With ``api_base``, a bare name (or
            one whose prefix is not a litellm provider) is sent as ``openai/<name>`` to that
            OpenAI-compatible server.
        api_base: Base URL of the server (``http://127.0.0.1:8000/v1``); None: the provider's.
        api_key: The key itself (never shown in ``to_config``, ``repr``, messages or logs).
        api_key_env: Name of the environment variable holding the key (read at each call).
            Without either, litellm reads the provider's variable (``OPENAI_API_KEY``, ...).
        timeout_s: Wall-clock limit of one try, from connect to the answer's last byte (s);
            reasoning models can need minutes.
        deadline_s: Wall-clock limit of the whole call, every retry and wait included (s).
        max_response_bytes: The most bytes of an answer read, compressed and decompressed; a
            larger answer fails the call (``llm.response_too_large``, not retried).
        max_retries: Further tries after a 429, 5xx, timeout or dropped connection.
        backoff_s: Wait before the first retry (s); doubled for each further retry.
        max_backoff_s: Longest wait between tries, ``Retry-After`` included (s).
        max_tokens: Output token budget, reasoning included for reasoning models (None: the
            provider's default).
        temperature: Sampling temperature from 0 to 2 (None: the provider's default).
        reasoning_effort: One of ``REASONING_EFFORTS`` for reasoning models (None: default).
        send_seed: Send the request's ``sampling_seed`` as ``seed`` (where the provider supports
            it): the run's seed, varied per sample and attempt.
        structured_output: ``"auto"``: send the plan's JSON Schema as ``response_format`` when
            litellm's local model table says the model supports a response schema (a provider
            that refuses it gets the request again without it, once per backend); ``"off"``:
            never. ``LLMResponse.structured_output`` records whether it was sent.
        params: Further litellm arguments, passed unchanged (``top_p``, ``response_format``,
            ``drop_params``, ...).

    Raises:
        ConfigurationError: an option is not allowed (the message says what is).
    """

    name = "litellm"
    _label = "litellm"
    """How messages name the backend (``litellm timeout_s must be …``, ``litellm model …``)."""
    _type = "litellm.v1"
    """The registered name ``to_config`` writes."""
    _reserved: ClassVar[dict[str, str]] = _RESERVED_PARAMS
    """What ``params`` may not set, and why."""
    _logger = logger
    """Where retries and warnings are logged."""

    def __init__(
        self,
        model: str,
        *,
        api_base: str | None = None,
        api_key: str | None = None,
        api_key_env: str | None = None,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        deadline_s: float = DEFAULT_DEADLINE_S,
        max_response_bytes: int = DEFAULT_MAX_RESPONSE_BYTES,
        max_retries: int = 4,
        backoff_s: float = 1.0,
        max_backoff_s: float = 60.0,
        max_tokens: int | None = None,
        temperature: float | None = None,
        reasoning_effort: str | None = None,
        send_seed: bool = False,
        structured_output: str = "auto",
        params: dict[str, Any] | None = None,
    ) -> None:
        if not isinstance(model, str) or not model.strip() or any(c.isspace() for c in model):
            raise ConfigurationError(
                f"{self._label} model must be a non-empty model string without spaces, such as "
                f"'openai/gpt-4o' or 'anthropic/claude-sonnet-4-5'; got {model!r}"
            )
        if api_base is not None and (
            not isinstance(api_base, str) or not re.match(r"^https?://[^/\s]+", api_base.strip())
        ):
            shown = redact(api_base) if isinstance(api_base, str) else repr(api_base)
            raise ConfigurationError(
                f"{self._label} api_base must be an http:// or https:// URL such as "
                f"'http://127.0.0.1:8000/v1'; got {shown!r}"
            )
        if api_key is not None and (not isinstance(api_key, str) or not api_key.strip()):
            raise ConfigurationError(f"{self._label} api_key must be a non-empty string (or None)")
        if api_key_env is not None and (
            not isinstance(api_key_env, str) or not _ENV_NAME.match(api_key_env)
        ):
            raise ConfigurationError(
                f"{self._label} api_key_env must be the NAME of an environment variable (letters, "
                f"digits, '_'), such as 'OPENAI_API_KEY'; got {redact(str(api_key_env))!r}"
            )
        if api_key is not None and api_key_env is not None:
            raise ConfigurationError(
                f"{self._label} takes api_key or api_key_env, not both: give the key itself or the "
                "name of the variable holding it"
            )
        self.model = model.strip()
        self.api_base = api_base.strip().rstrip("/") if api_base is not None else None
        self._api_key = Secret(api_key) if api_key is not None else None
        remember_secret(api_key)
        self.api_key_env = api_key_env
        self.timeout_s = _number(self._label, "timeout_s", timeout_s, minimum=0.0, exclusive=True)
        self.deadline_s = _number(
            self._label, "deadline_s", deadline_s, minimum=0.0, exclusive=True
        )
        self.max_response_bytes = _integer(
            self._label, "max_response_bytes", max_response_bytes, 1024
        )
        self._warned_key = False
        self.max_retries = _integer(self._label, "max_retries", max_retries, minimum=0)
        self.backoff_s = _number(self._label, "backoff_s", backoff_s, minimum=0.0)
        self.max_backoff_s = _number(self._label, "max_backoff_s", max_backoff_s, minimum=0.0)
        self.max_tokens = (
            None if max_tokens is None else _integer(self._label, "max_tokens", max_tokens, 1)
        )
        self.temperature = (
            None
            if temperature is None
            else _number(self._label, "temperature", temperature, minimum=0.0, maximum=2.0)
        )
        if reasoning_effort is not None and reasoning_effort not in REASONING_EFFORTS:
            raise ConfigurationError(
                f"{self._label} reasoning_effort must be one of {', '.join(REASONING_EFFORTS)} (or "
                f"None for the provider's default); got {reasoning_effort!r}. Other values can "
                f"be sent with params={{'reasoning_effort': ...}}"
            )
        self.reasoning_effort = reasoning_effort
        if not isinstance(send_seed, bool):
            raise ConfigurationError(
                f"{self._label} send_seed must be True or False; got {send_seed!r}"
            )
        self.send_seed = send_seed
        if structured_output not in STRUCTURED_OUTPUT_MODES:
            raise ConfigurationError(
                f"{self._label} structured_output must be 'auto' (send the plan's JSON Schema as "
                f"response_format where litellm says the model supports it) or 'off' (never); "
                f"got {structured_output!r}"
            )
        self.structured_output = structured_output
        self.params = self._check_params(params)
        self._resolved_model: str | None = None
        self._schema_supported: bool | None = None  # litellm's answer, asked once
        self._schema_refused = False  # the provider refused the schema once: not sent again

    def _check_params(self, params: dict[str, Any] | None) -> dict[str, Any]:
        if params is None:
            return {}
        if not isinstance(params, dict) or not all(isinstance(k, str) for k in params):
            raise ConfigurationError(
                f"{self._label} params must be a dict of litellm argument names to values, such as "
                f"{{'top_p': 0.9}}; got {type(params).__name__}"
            )
        for key in params:
            if key in self._reserved:
                raise ConfigurationError(
                    f"{self._label} params may not set {key!r}: {self._reserved[key]}"
                )
        for key in _OPTION_PARAMS:
            if key in params and getattr(self, key) is not None:
                raise ConfigurationError(
                    f"{self._label} {key} is given twice (as the option and in params): give one"
                )
        if "seed" in params and self.send_seed:
            raise ConfigurationError(
                f"{self._label} params sets 'seed' and send_seed=True sends the request's seed: "
                f"choose one"
            )
        return dict(params)

    # ------------------------------------------------------------------ description

    def to_config(self) -> dict[str, Any]:
        """``{"type": "litellm.v1", "model": ..., <every non-default option>}``, never the key."""
        config: dict[str, Any] = {"type": self._type, "model": self.model}
        for option, default in _DEFAULTS.items():
            value = self.params if option == "params" else getattr(self, option)
            if option == "params":
                if value:
                    config["params"] = copy.deepcopy(value)
            elif value != default:
                config[option] = value
        return config

    def __repr__(self) -> str:
        options = {k: v for k, v in self.to_config().items() if k != "type"}
        if self._api_key is not None:
            options["api_key"] = REDACTED
        text = ", ".join(f"{name}={value!r}" for name, value in options.items())
        return redact(f"{type(self).__name__}({text})")

    # ------------------------------------------------------------------ calls

    def complete(self, request: LLMRequest) -> LLMResponse:
        """Answer one request with ``litellm.completion`` (retrying 429, 5xx, timeouts).

        Each try ends by ``timeout_s``, the call by ``deadline_s`` (wall clock); an answer
        over ``max_response_bytes``, a redirect or a 200 that is not JSON ends it at once.

        Raises:
            NetworkGuardError: the network guard refuses this call (nothing was sent).
            LLMAuthenticationError: the key is missing or refused (not retried).
            LLMBadRequestError: the provider refused the request, e.g. the model name or a
                parameter (not retried).
            LLMConnectionError, LLMTimeoutError, LLMRateLimitError, LLMServerError: still
                failing after ``max_retries`` retries (or at ``deadline_s``).
            LLMError: any other failure (``code`` says which, e.g. ``llm.response_too_large``).
        """
        key = self._before_call()
        litellm = _load_litellm()
        kwargs = self._prepare(request, litellm, key)
        attempts = _Attempts(self, litellm, kwargs)
        while True:
            limits = attempts.next_try()
            client = self._client(limits, kwargs, asynchronous=False)
            try:
                raw = litellm.completion(**kwargs, **self._per_try(limits, client))
            except Exception as error:
                outcome = attempts.failed(error, limits)
            else:
                return self._response(raw, attempts, litellm)
            finally:
                if client is not None:
                    client.close()
            if isinstance(outcome, LLMError):
                raise outcome from None  # outside the handler: litellm's exception is dropped
            time.sleep(outcome)

    async def acomplete(self, request: LLMRequest) -> LLMResponse:
        """Answer one request with ``litellm.acompletion``; see ``complete`` (same errors)."""
        key = self._before_call()
        litellm = _litellm if _litellm is not None else await asyncio.to_thread(_load_litellm)
        kwargs = self._prepare(request, litellm, key)
        attempts = _Attempts(self, litellm, kwargs)
        while True:
            limits = attempts.next_try()
            client = self._client(limits, kwargs, asynchronous=True)
            wait = max(limits.deadline - time.monotonic(), 0.0) + _ASYNC_GRACE_S
            try:
                raw = await asyncio.wait_for(
                    litellm.acompletion(**kwargs, **self._per_try(limits, client)), wait
                )
            except Exception as error:
                if isinstance(error, (asyncio.TimeoutError, TimeoutError)) and not limits.failure:
                    limits.failure = ("deadline", "the try's deadline passed (cancelled)")
                outcome = attempts.failed(error, limits)
            else:
                return self._response(raw, attempts, litellm)
            finally:
                if client is not None:
                    await client.close()
            if isinstance(outcome, LLMError):
                raise outcome from None
            await asyncio.sleep(outcome)

    def _before_call(self) -> str | None:
        """The guard's check and the key, before litellm is even imported (nothing is sent).

        Raises:
            NetworkGuardError: the guard refuses the call.
            LLMAuthenticationError: ``api_key_env`` names an unset variable, or the provider
                needs a key and none is set.
        """
        check_network_llm(self.model, self._sent_to())
        key = self._key()
        if key is None and self.api_base is None and "/" in self.model:
            variables = _KEY_VARIABLES.get(self.model.partition("/")[0], ())
            if variables and not any(os.environ.get(name, "").strip() for name in variables):
                raise LLMAuthenticationError(
                    f"{self._where()}: no API key: set {variables[0]} to the provider's key, or "
                    f"give api_key_env=NAME of the variable holding it (nothing was sent)"
                )
        return key

    def _sent_to(self) -> str | None:
        """The base URL the guard judges: ``api_base``, else ``OPENAI_BASE_URL`` for an
        ``openai/`` model (``_client`` sends there), else None (the provider's cloud)."""
        if self.api_base is not None:
            return self.api_base
        if self.model.startswith("openai/"):
            return os.environ.get("OPENAI_BASE_URL") or None
        return None

    def _per_try(self, limits: TryLimits, client: Any) -> dict[str, Any]:
        """litellm's arguments that change per try: the time left, and our client."""
        left = max(limits.deadline - time.monotonic(), 0.001)
        extra: dict[str, Any] = {"timeout": left}
        if client is not None:
            extra["client"] = client
        return extra

    def _client(self, limits: TryLimits, kwargs: dict[str, Any], *, asynchronous: bool) -> Any:
        """The openai SDK client of one try over the guarded transport (``llm.transport``), for
        the models litellm sends through the openai SDK; None for the others."""
        if not str(kwargs["model"]).startswith("openai/"):
            return None
        import openai

        from prompt2craft.llm.transport import guarded_client

        url = self.api_base or os.environ.get("OPENAI_BASE_URL") or "https://api.openai.com/v1"
        http = guarded_client(url, limits, asynchronous=asynchronous)
        key = kwargs.get("api_key") or os.environ.get("OPENAI_API_KEY") or NO_KEY_PLACEHOLDER
        sdk = openai.AsyncOpenAI if asynchronous else openai.OpenAI
        return sdk(api_key=key, base_url=url, http_client=http, max_retries=0)

    def _prepare(self, request: LLMRequest, litellm: Any, key: str | None) -> dict[str, Any]:
        """litellm's keyword arguments for one request."""
        model = self._litellm_model(litellm)
        kwargs: dict[str, Any] = {
            "model": model,
            "messages": copy.deepcopy(list(request.messages)),
            "max_retries": 0,  # the backend's own loop retries; litellm's needs tenacity
        }
        if self.api_base is not None:
            kwargs["api_base"] = self.api_base
        if key is None and self.api_base is not None and model.startswith("openai/"):
            if not os.environ.get("OPENAI_API_KEY"):
                key = NO_KEY_PLACEHOLDER  # local OpenAI-compatible servers often need none
            elif not self._warned_key and not _is_openai_host(self.api_base):
                self._warned_key = True
                logger.warning(
                    "%s: sending OPENAI_API_KEY to this custom api_base; give api_key_env "
                    "(--api-key-env) to choose the key it gets",
                    self._where(),
                )
        if key is not None:
            kwargs["api_key"] = key
        for option in _OPTION_PARAMS:
            value = getattr(self, option)
            if value is not None:
                kwargs[option] = value
        if self.send_seed and request.sampling_seed is not None:
            kwargs["seed"] = request.sampling_seed
        kwargs.update(copy.deepcopy(self.params))
        if "response_format" not in kwargs and self._sends_schema(litellm, model):
            kwargs["response_format"] = plan_response_format()
        return kwargs

    def _sends_schema(self, litellm: Any, model: str) -> bool:
        """Whether this call carries the plan's schema (``structured_output``, litellm's check)."""
        if self.structured_output == "off" or self._schema_refused:
            return False
        if self._schema_supported is None:
            self._schema_supported = supports_response_schema(litellm, model)
        return self._schema_supported

    def _litellm_model(self, litellm: Any) -> str:
        if self._resolved_model is None:
            model = self.model
            if self.api_base is not None:
                provider, _, rest = model.partition("/")
                if not rest or provider not in litellm.provider_list:
                    model = f"openai/{model}"
            self._resolved_model = model
        return self._resolved_model

    def _key(self) -> str | None:
        if self._api_key is not None:
            return self._api_key.value
        if self.api_key_env is not None:
            value = os.environ.get(self.api_key_env, "").strip()
            if not value:
                raise LLMAuthenticationError(
                    f"{self._where()}: api_key_env={self.api_key_env!r} names an environment "
                    f"variable that is not set or empty: set {self.api_key_env} to the key "
                    f"(nothing was sent)"
                )
            remember_secret(value)
            return value
        return None

    def _response(self, raw: Any, attempts: _Attempts, litellm: Any) -> LLMResponse:
        """The answer of the try that succeeded, as an ``LLMResponse``."""
        try:
            choices = _get(raw, "choices") or []
            choice = choices[0] if choices else None
            message = _get(choice, "message")
            content = _get(message, "content")
            text = (
                content if isinstance(content, str) else ("" if content is None else str(content))
            )
            finish = _finish_reason(_get(choice, "finish_reason")) if choice else "other"
            usage = _usage(_get(raw, "usage"))
            model = _get(raw, "model")
        except Exception as error:
            raise LLMError(
                f"{self._where()}: the answer could not be read ({type(error).__name__}: "
                f"{redact(str(error))})"
            ) from None
        return LLMResponse(
            text=redact(text, patterns=False),
            finish_reason=finish,
            model=str(model) if model else self.model,
            usage=usage,
            latency_s=time.perf_counter() - attempts.start,
            cost_usd=_cost(litellm, raw) if litellm is not None else None,
            cached=False,
            retries=attempts.failures,
            structured_output=attempts.schema_sent,
        )

    # ------------------------------------------------------------------ retries and errors

    @property
    def retry_policy(self) -> RetryPolicy:
        """How failed tries are retried: ``max_retries``, ``backoff_s``, ``max_backoff_s``."""
        return RetryPolicy(self.max_retries, self.backoff_s, self.max_backoff_s)

    def _where(self) -> str:
        target = f"{self._label} model {self.model!r}"
        return target + (f" at {redact(self.api_base)}" if self.api_base else "")

    def _key_hint(self) -> str:
        variable = self._provider_variable()
        if self._api_key is not None:
            return (
                f"check the api_key given, or drop it and set {variable} (or give "
                f"api_key_env=NAME of the variable holding the key)"
            )
        if self.api_key_env is not None:
            return f"check the key in the environment variable {self.api_key_env}"
        return f"set {variable} or give api_key_env=NAME of the variable holding the key"

    def _provider_variable(self) -> str:
        model = self._resolved_model or self.model
        provider = model.partition("/")[0] if "/" in model else "openai"
        return PROVIDER_KEY_VARIABLES.get(provider, f"{provider.upper()}_API_KEY")

    def _error(
        self, kind: str, error: BaseException, tries: int, status: int | None, detail: str | None
    ) -> LLMError:
        return to_llm_error(
            kind, error, tries, status, where=self._where(), key_hint=self._key_hint(),
            timeout_s=self.timeout_s, api_base=self.api_base, detail=detail,
            deadline_s=self.deadline_s, max_response_bytes=self.max_response_bytes,
        )  # fmt: skip


class _Attempts:
    """The retry state of one call, shared by ``complete`` and ``acomplete``."""

    def __init__(self, backend: LiteLLMBackend, litellm: Any, kwargs: dict[str, Any]) -> None:
        # litellm: the imported module (None for the openai_compatible backend); kwargs: the
        # call's arguments, litellm's or the request body
        self.backend = backend
        self.litellm = litellm
        self.kwargs = kwargs  # the call's litellm arguments (a schema refusal drops one)
        self.schema_sent = kwargs.get("response_format") is not None and (
            "response_format" not in backend.params
        )
        self.policy = backend.retry_policy
        self.failures = 0
        self.start = time.perf_counter()
        self.deadline = time.monotonic() + backend.deadline_s
        self.last: TryLimits | None = None

    def next_try(self) -> TryLimits:
        """The bounds of the next try: ``timeout_s`` from now, at most the call's deadline."""
        backend = self.backend
        deadline = min(time.monotonic() + backend.timeout_s, self.deadline)
        self.last = TryLimits(
            deadline=deadline, max_bytes=backend.max_response_bytes, model=backend.model
        )
        return self.last

    def failed(self, error: BaseException, limits: TryLimits | None = None) -> float | LLMError:
        """Count a failed try: the seconds to wait before the next, or the error to raise."""
        self.failures += 1
        backend = self.backend
        detail: str | None = None
        if limits is not None and limits.guard_error is not None:
            return limits.guard_error
        if limits is not None and limits.failure is not None:
            kind, detail = limits.failure
            kind = "timeout" if kind == "deadline" else kind
            status = None
        else:
            kind, status = classify(error, self.litellm)
        if kind == "bad_request" and self.schema_sent and is_schema_refusal(message_of(error)):
            return self._without_schema(error)
        local_refused = (
            kind == "connection"
            and limits is not None
            and limits.refused
            and is_local_host(host_of(backend.api_base or "") or "")
        )
        if self.policy.retries(kind, self.failures, local_refused=local_refused):
            delay = self.policy.delay(self.failures - 1, retry_after(error))
            if time.monotonic() + delay < self.deadline - 0.05:
                backend._logger.info(
                    "%s: %s (%s); retry %d of %d in %.2f s",
                    backend._where(),
                    kind.replace("_", " "),
                    redact(detail or message_of(error))[:300],
                    self.failures,
                    backend.max_retries,
                    delay,
                )
                return delay
            if kind == "timeout":
                kind = "deadline"
        elif kind == "timeout" and time.monotonic() >= self.deadline - 0.05:
            kind = "deadline"
        return backend._error(kind, error, self.failures, status, detail)

    def _without_schema(self, error: BaseException) -> float | LLMError:
        """The provider refused the plan's schema: try again at once without it (this call
        and the backend's later ones), unless the deadline has passed."""
        backend = self.backend
        self.kwargs.pop("response_format", None)
        self.schema_sent = False
        backend._schema_refused = True
        backend._logger.warning(
            "%s: the provider refused the plan's JSON Schema as response_format (%s); sending "
            'without it from now on. Set structured_output = "off" (--structured-output off) '
            "to skip the refused request",
            backend._where(),
            redact(message_of(error))[:300],
        )
        if time.monotonic() < self.deadline - 0.05:
            return 0.0
        return backend._error("deadline", error, self.failures, None, None)


# ----------------------------------------------------------------------------- helpers


def _number(
    label: str,
    name: str,
    value: Any,
    minimum: float,
    maximum: float | None = None,
    *,
    exclusive: bool = False,
) -> float:
    allowed = (
        f"a number {'above' if exclusive else 'at least'} {minimum:g}"
        + (f" and at most {maximum:g}" if maximum is not None else "")
        + (" (s)" if name.endswith("_s") else "")
    )
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigurationError(f"{label} {name} must be {allowed}; got {value!r}")
    too_low = value <= minimum if exclusive else value < minimum
    if too_low or (maximum is not None and value > maximum):
        raise ConfigurationError(f"{label} {name} must be {allowed}; got {value!r}")
    return float(value)


def _integer(label: str, name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigurationError(
            f"{label} {name} must be a whole number ≥ {minimum}; got {value!r}"
        )
    return value


def _get(obj: Any, name: str) -> Any:
    if obj is None:
        return None
    if isinstance(obj, dict):
        return obj.get(name)
    return getattr(obj, name, None)


def _finish_reason(value: Any) -> FinishReason:
    return _FINISH_REASONS.get(str(value).lower(), "other") if value is not None else "other"


def _count(value: Any) -> int | None:
    return value if isinstance(value, int) and not isinstance(value, bool) and value >= 0 else None


def _usage(usage: Any) -> dict[str, int]:
    counts: dict[str, int] = {}
    for name in ("prompt_tokens", "completion_tokens", "total_tokens"):
        value = _count(_get(usage, name))
        if value is not None:
            counts[name] = value
    reasoning = _count(_get(_get(usage, "completion_tokens_details"), "reasoning_tokens"))
    if reasoning is None:
        reasoning = _count(_get(usage, "reasoning_tokens"))
    if reasoning is not None:
        counts["reasoning_tokens"] = reasoning
    return counts


def _cost(litellm: Any, raw: Any) -> float | None:
    try:
        cost = litellm.completion_cost(completion_response=raw)
    except Exception:  # unknown model or price: no cost, never a failed call
        return None
    if isinstance(cost, (int, float)) and not isinstance(cost, bool) and math.isfinite(cost):
        return float(cost) if cost >= 0 else None
    return None


def _is_openai_host(api_base: str) -> bool:
    from prompt2craft.llm.guard import host_of

    host = host_of(api_base) or ""
    return host == "openai.com" or host.endswith(".openai.com")


def _spec_attribute() -> str:
    from prompt2craft import registry

    return str(getattr(registry, "SPEC_ATTRIBUTE", "_p2c_spec"))


# Registry.build records the options a component was built from, api_key included: for this
# backend the recorded spec is to_config() (no key), and the options given are not kept.
setattr(
    LiteLLMBackend,
    _spec_attribute(),
    property(lambda self: self.to_config(), lambda self, value: None),
)

llm_backends.register("litellm.v1", LiteLLMBackend)
