"""The LLM backend contract: a request (chat messages + context) in, a response (raw text) out."""

from __future__ import annotations

from typing import Any, Literal, Protocol, runtime_checkable

from pydantic import BaseModel, ConfigDict, Field

FinishReason = Literal["stop", "length", "content_filter", "error", "other"]


class LLMRequest(BaseModel):
    """What a backend receives.

    Attributes:
        messages: OpenAI-style chat messages; user content is a list of parts
            (``{"type": "text", ...}`` and ``{"type": "image_url", ...}``).
        category: The object category asked for (offline planners use it; real LLMs see it
            in the prompt text).
        function: The target function (``hit``, ``support``, ``rolling``).
        attempt: 0 for the first attempt, 1.. for re-prompts (part of any cache key).
        seed: Sampling seed, forwarded where the provider supports it.
    """

    model_config = ConfigDict(frozen=True)

    messages: tuple[dict[str, Any], ...]
    category: str | None = None
    function: str | None = None
    attempt: int = 0
    seed: int | None = None


class LLMResponse(BaseModel):
    """What a backend returns: the raw text (untrusted) and why generation stopped."""

    model_config = ConfigDict(frozen=True)

    text: str
    finish_reason: FinishReason = "stop"
    model: str = ""
    usage: dict[str, int] = Field(default_factory=dict)


@runtime_checkable
class LLMBackend(Protocol):
    """A backend: ``complete(request)`` returns the model's answer."""

    def complete(self, request: LLMRequest) -> LLMResponse:
        """Answer one request."""
        ...
