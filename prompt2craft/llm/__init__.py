"""LLM backends: the request/response contract, and making a backend from a name or model string."""

from __future__ import annotations

from typing import Any

from prompt2craft.llm.base import LLMBackend
from prompt2craft.model.exchange import LLMRequest, LLMResponse

__all__ = ["LLMBackend", "LLMRequest", "LLMResponse", "get_backend"]


def get_backend(spec: Any = "offline", **options: Any) -> Any:
    """A backend from a registered name, a spec dict, a live object, or a litellm model string.

    A string with a ``/`` is a litellm model (``"openai/o4-mini-2025-04-16"``,
    ``"anthropic/claude-…"``, ``"ollama/llama3.2-vision"``): registered names never contain one.
    Otherwise this is ``llm_backends.build(spec, **options)``.

    Raises:
        UnknownComponentError: the name is not registered (lists the registered backends).
        ConfigurationError: an option the backend does not take, or a bad value.
    """
    from prompt2craft.llm.base import llm_backends

    if isinstance(spec, str) and "/" in spec:
        spec = {"type": "litellm", "model": spec}
    backend = llm_backends.build(spec, **options)
    if not callable(getattr(backend, "complete", None)):
        from prompt2craft.errors import ConfigurationError

        raise ConfigurationError(
            f"{backend!r} is not an LLM backend: it needs complete(request) -> LLMResponse"
        )
    return backend
