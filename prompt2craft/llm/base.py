"""The LLM backend contract: ``complete(LLMRequest) -> LLMResponse``; the llm_backends registry."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

from prompt2craft.errors import RegistryError
from prompt2craft.model.exchange import LLMRequest, LLMResponse
from prompt2craft.registry import Registry


def _check_llm_backend(name: str, obj: Any) -> None:
    if not callable(obj):
        raise RegistryError(
            f"an LLM backend must be a class or factory returning an object with "
            f"complete(request) -> LLMResponse; {name!r} is {type(obj).__name__}"
        )


llm_backends: Registry[Callable[..., LLMBackend]] = Registry(
    "llm_backends",
    builtin_modules=(
        "prompt2craft.llm.offline.planner",
        "prompt2craft.llm.offline.replay",
        "prompt2craft.llm.offline.scripted",
        "prompt2craft.llm.litellm_backend",
        "prompt2craft.llm.openai_compatible",
    ),
    check=_check_llm_backend,
)
"""LLM backends: factories taking keyword options and returning an object with ``complete``."""


__all__ = ["LLMBackend", "LLMRequest", "LLMResponse", "llm_backends"]


@runtime_checkable
class LLMBackend(Protocol):
    """A backend: ``complete(request)`` returns the model's answer."""

    def complete(self, request: LLMRequest) -> LLMResponse:
        """Answer one request."""
        ...
