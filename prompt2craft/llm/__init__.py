"""LLM backends: the request/response contract, and resolving a backend from a name."""

from __future__ import annotations

from typing import Any

from prompt2craft.llm.base import LLMBackend, LLMRequest, LLMResponse

__all__ = ["LLMBackend", "LLMRequest", "LLMResponse", "get_backend"]


def get_backend(spec: str | LLMBackend, **options: Any) -> LLMBackend:
    """A backend from a registered name (``"offline"``, ``"replay.v1"``) or a live object.

    ``"name:model"`` passes ``model=...`` to the backend's factory (for provider backends).

    Raises:
        UnknownComponentError: the name is not registered (lists the registered backends).
    """
    if not isinstance(spec, str):
        return spec
    from prompt2craft.registry import llm_backends

    name, _, model = spec.partition(":")
    if model:
        options = {"model": model, **options}
    return llm_backends.get(name)(**options)
