"""What goes to an LLM and what comes back: ``LLMRequest`` in, ``LLMResponse`` (raw text) out."""

from __future__ import annotations

from typing import Any, Literal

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
        sample: Index of the independent chain (best-of-N) this request belongs to, 0..N-1
            (part of any cache key).
        template: The category's template plan as the prompt shows it (paper JSON; adapted to
            the scene when it lacks the template's objects); offline planners answer with it,
            real LLMs read it in the prompt text.
        seed: Sampling seed, forwarded where the provider supports it.
    """

    model_config = ConfigDict(frozen=True)

    messages: tuple[dict[str, Any], ...]
    category: str | None = None
    function: str | None = None
    attempt: int = 0
    sample: int = 0
    seed: int | None = None
    template: str | None = None

    @property
    def sampling_seed(self) -> int | None:
        """The seed to send to a provider: ``seed`` for the first attempt of sample 0, and a
        different one for every other (sample, attempt), so a re-prompt without feedback or
        another best-of-N chain is not the same draw on providers that honour a seed."""
        if self.seed is None:
            return None
        return (self.seed + 7919 * self.sample + 104729 * self.attempt) % 2**31


class LLMResponse(BaseModel):
    """What a backend returns: the raw text (untrusted) and why generation stopped.

    Attributes:
        text: The answer's text, untrusted (empty when the model produced nothing).
        finish_reason: ``"length"`` means the answer was cut off (truncation: ``llm.truncated``).
        model: The model that answered, as the provider names it.
        usage: Token counts where known (``prompt_tokens``, ``completion_tokens``,
            ``total_tokens``, ``reasoning_tokens``).
        latency_s: Wall time of the call, retries included (s).
        cost_usd: Cost of the call in US dollars where the provider's price is known, else None.
        cached: True when the answer came from a cache, not from the backend.
        retries: How many times the call was retried (429 / 5xx / timeouts).
        structured_output: True when the request carried the plan's JSON Schema as
            ``response_format`` (the litellm backend's ``structured_output``), on the try that
            answered; False for every other backend.
    """

    model_config = ConfigDict(frozen=True)

    text: str
    finish_reason: FinishReason = "stop"
    model: str = ""
    usage: dict[str, int] = Field(default_factory=dict)
    latency_s: float = 0.0
    cost_usd: float | None = None
    cached: bool = False
    retries: int = 0
    structured_output: bool = False
