"""``backend_spec``: the one mapping of backend options (CLI flags, keywords) to a backend spec."""

from __future__ import annotations

from typing import Any

from prompt2craft.errors import ConfigurationError

LITELLM_ONLY = (
    "api_base",
    "api_key_env",
    "reasoning_effort",
    "timeout_s",
    "deadline_s",
    "structured_output",
)
"""Options that only a model (``--llm``) takes (``--api-base``, ``--api-key-env``,
``--reasoning-effort``, ``--timeout`` = ``timeout_s``, ``--deadline`` = ``deadline_s``,
``--structured-output``): the litellm and openai_compatible backends."""

MODEL_BACKENDS = ("litellm", "litellm.v1", "openai_compatible", "openai_compatible.v1")
"""The backends that take ``--llm MODEL``: ``--backend`` may name one of them with ``--llm`` to
choose how the model is reached (otherwise ``model_backend`` chooses)."""


def model_backend(model: str, api_base: str | None) -> str:
    """Which backend reaches ``model``: ``openai_compatible`` for an explicit OpenAI-compatible
    endpoint (``api_base`` given, and the model a bare name or ``openai/…``), else ``litellm``
    (a provider string without ``api_base``, or another provider's prefix: ``anthropic/…``,
    ``ollama/…``, ``meta-llama/…``). No import: nothing heavy is loaded to decide."""
    name = model.strip()
    if api_base and ("/" not in name or name.startswith("openai/")):
        return "openai_compatible"
    return "litellm"


def backend_spec(
    *,
    llm: str | None = None,
    backend: str | None = None,
    responses: str | None = None,
    api_base: str | None = None,
    api_key_env: str | None = None,
    reasoning_effort: str | None = None,
    temperature: float | None = None,
    configured: dict[str, Any] | None = None,
    timeout_s: float | None = None,
    deadline_s: float | None = None,
    structured_output: str | None = None,
) -> dict[str, Any] | None:
    """The backend spec that the backend options name, or None when they name none.

    ``generate`` and ``evaluate`` (CLI and Python) both go through this function, so a backend is
    said the same way everywhere: ``llm`` is a model string (``openai/o4-mini``, or a bare name
    with ``api_base``), reached by ``model_backend``'s choice (``openai_compatible`` for a bare
    or ``openai/`` name with ``api_base``, else ``litellm``) unless ``backend`` names one of
    ``MODEL_BACKENDS``; otherwise ``backend`` is a registered backend name (``offline``,
    ``replay`` with ``responses``). ``temperature`` alone changes the ``configured`` backend (a
    config's, or the offline planner's). ``timeout_s`` (one try) and ``deadline_s`` (the whole
    call, retries included) are wall-clock limits of a model (None: its defaults);
    ``structured_output`` (``auto`` / ``off``) whether it gets the plan's JSON Schema.

    Raises:
        ConfigurationError: both ``llm`` and a ``backend`` that is not one of
            ``MODEL_BACKENDS``; a model-only option without ``llm``;
            ``responses`` without ``backend="replay"``; a ``backend`` that is a model string.
    """
    if llm and backend and backend.strip().lower().replace("-", "_") not in MODEL_BACKENDS:
        raise ConfigurationError(
            "give either --llm MODEL (a provider model) or --backend NAME (a registered "
            "backend), not both; only --backend litellm or --backend openai_compatible go with "
            "--llm (they choose how the model is reached)"
        )
    litellm_options = {
        "api_base": api_base,
        "api_key_env": api_key_env,
        "reasoning_effort": reasoning_effort,
        "timeout_s": timeout_s,
        "deadline_s": deadline_s,
        "structured_output": structured_output,
    }
    spec: dict[str, Any] | None = None
    if llm:
        kind = backend.strip().lower().replace("-", "_") if backend else None
        spec = {"type": kind or model_backend(llm, api_base), "model": llm}
        spec.update({key: value for key, value in litellm_options.items() if value})
    elif backend:
        if ":" in backend or "/" in backend:
            raise ConfigurationError(
                f"--backend takes a registered backend name, not {backend!r}: for recorded "
                f"answers use --backend replay --responses FILE_OR_DIR; for a provider model use "
                f"--llm MODEL (e.g. --llm openai/o4-mini-2025-04-16)"
            )
        spec = {"type": backend}
        if responses:
            spec["path"] = responses
    elif any(litellm_options.values()):
        raise ConfigurationError(
            "--api-base, --api-key-env, --reasoning-effort, --structured-output, --timeout "
            "and --deadline need --llm MODEL"
        )
    if responses and (spec is None or "path" not in spec):
        raise ConfigurationError("--responses FILE_OR_DIR goes with --backend replay")
    if temperature is not None:
        spec = {**(spec or configured or {"type": "offline"}), "temperature": temperature}
    return spec
