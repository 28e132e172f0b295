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
"""Options that only a litellm model takes (``--api-base``, ``--api-key-env``,
``--reasoning-effort``, ``--timeout`` = ``timeout_s``, ``--deadline`` = ``deadline_s``,
``--structured-output``)."""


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
    said the same way everywhere: ``llm`` is a litellm model string (``openai/o4-mini``, or a bare
    name with ``api_base``), ``backend`` a registered backend name (``offline``, ``replay`` with
    ``responses``). ``temperature`` alone changes the ``configured`` backend (a config's, or the
    offline planner's). ``timeout_s`` (one try) and ``deadline_s`` (the whole call, retries
    included) are wall-clock limits of a litellm model (None: its defaults);
    ``structured_output`` (``auto`` / ``off``) whether it gets the plan's JSON Schema.

    Raises:
        ConfigurationError: both ``llm`` and ``backend``; a litellm-only option without ``llm``;
            ``responses`` without ``backend="replay"``; a ``backend`` that is a model string.
    """
    if llm and backend:
        raise ConfigurationError(
            "give either --llm MODEL (a provider model through litellm) or --backend NAME (a "
            "registered backend), not both"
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
        spec = {"type": "litellm", "model": llm}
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
