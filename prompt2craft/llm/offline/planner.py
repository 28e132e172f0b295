"""``offline.v1``, the template planner (not an LLM): the category's template or variations.

It answers with the category's template (temperature 0) or seeded variations of it
(``prompt2craft.llm.offline.variations``). See ``docs/llm-backends.md``, "Offline backends".
"""

from __future__ import annotations

import hashlib
import json
import math
from typing import Any

from prompt2craft.errors import ConfigurationError, LLMError
from prompt2craft.llm.base import llm_backends
from prompt2craft.llm.offline.variations import Variation, vary
from prompt2craft.model.exchange import LLMRequest, LLMResponse

MAX_TEMPERATURE = 2.0
"""Highest temperature the template planner accepts."""


class TemplatePlanner:
    """Offline template planner, not an LLM: answers with the category's template (temperature 0)
    or seeded variations of it.

    It ignores the image and the feedback. At temperature 0 (the default) every answer is the
    category's working template: a deterministic baseline that lets the whole pipeline run
    offline. At temperature ``t > 0`` each answer is a variation of the template, seeded by
    ``(request.seed, request.sample, request.attempt, category)``: the same request always gets
    the same answer, while re-prompts and independent samples get different ones. Each kind of
    variation is applied with probability ``min(1, rate * t)`` (``VARIATION_RATES``), at least
    one per answer: the parts reordered, a Surface connection declared on the other part, an
    object swapped for a scene object of the same kind and similar size, a Surface connection's
    ``align_*`` changed, a part's orientation changed, a field dropped or duplicated. Some
    variations fail a stage (format, position or physics), many pass: a mix to exercise
    re-prompt and best-of-N strategies without an LLM (pass rates: ``docs/llm-backends.md``).

    Args:
        fenced: Wrap the JSON in a markdown fence with a line of prose, as chat models answer.
        temperature: 0 (template) to 2 (``ConfigurationError`` otherwise).
    """

    name = "offline"
    description = (
        "offline template planner, not an LLM: answers with the category's template "
        "(temperature 0) or seeded variations of it"
    )

    def __init__(self, *, fenced: bool = True, temperature: float = 0.0) -> None:
        if isinstance(temperature, bool) or not isinstance(temperature, int | float):
            raise ConfigurationError(
                f"the offline planner's temperature must be a number from 0 to "
                f"{MAX_TEMPERATURE:g}, got {type(temperature).__name__}"
            )
        if not math.isfinite(temperature) or not 0 <= temperature <= MAX_TEMPERATURE:
            raise ConfigurationError(
                f"the offline planner's temperature must be from 0 (the template) to "
                f"{MAX_TEMPERATURE:g}, got {temperature!r}"
            )
        self.fenced = bool(fenced)
        self.temperature = float(temperature)

    def describe(self) -> str:
        """What this backend is, in one line."""
        return f"{self.description} (temperature {self.temperature:g})"

    def __repr__(self) -> str:
        return (
            f"<TemplatePlanner temperature={self.temperature:g} fenced={self.fenced}: "
            f"{self.description}>"
        )

    def to_config(self) -> dict[str, Any]:
        """``{"type": "offline.v1", ...}`` with the options that differ from the defaults."""
        config: dict[str, Any] = {"type": "offline.v1"}
        if not self.fenced:
            config["fenced"] = False
        if self.temperature != 0:
            config["temperature"] = self.temperature
        return config

    @property
    def model(self) -> str:
        """The ``LLMResponse.model`` of its answers (names the temperature)."""
        return f"offline-template-planner (temperature {self.temperature:g})"

    def variation(self, request: LLMRequest) -> Variation:
        """The plan JSON this planner answers ``request`` with, and what differs from the template.

        Raises:
            LLMError: the request names no category, or an unknown one.
        """
        from prompt2craft.errors import UnknownComponentError
        from prompt2craft.model.category import get_category

        if request.category is None:
            raise LLMError(
                "the offline planner needs the request's category (e.g. 'hammer') to answer; "
                "build the request with build_prompt(category, ...)"
            )
        try:
            category = get_category(request.category)
        except UnknownComponentError as error:
            raise LLMError(f"the offline planner cannot plan this category: {error}") from None
        template = _shown_template(request) or category.template
        if self.temperature == 0:
            return Variation(template.to_json(indent=2))
        rng = _request_rng(request, category.name)
        return vary(template, rng, self.temperature)

    def complete(self, request: LLMRequest) -> LLMResponse:
        """Answer with the template of ``request.category`` or a seeded variation of it.

        Raises:
            LLMError: the request names no category, or an unknown one.
        """
        plan_json = self.variation(request).plan_json
        if not self.fenced:
            text = plan_json
        elif self.temperature == 0:
            text = (
                f"Here is a craft plan for the {request.category}:\n\n```json\n{plan_json}\n```\n"
            )
        else:
            rng = _request_rng(request, f"prose:{request.category}")
            line = _PROSE[int(rng.integers(len(_PROSE)))].format(category=request.category)
            text = f"{line}\n\n```json\n{plan_json}\n```\n"
        return LLMResponse(text=text, finish_reason="stop", model=self.model)

    async def acomplete(self, request: LLMRequest) -> LLMResponse:
        """``complete`` for async callers (it does no I/O)."""
        return self.complete(request)


_PROSE = (
    "Here is a craft plan for the {category}:",
    "Here is a {category} built from the available objects:",
    "This plan builds the {category}:",
    "A possible {category}, as a list of parts:",
)


def _request_rng(request: LLMRequest, salt: str) -> Any:
    """A numpy Generator seeded from a stable hash (never ``hash()``, which is salted)."""
    import numpy as np

    key = json.dumps(
        ["prompt2craft.offline.v1", request.seed, request.sample, request.attempt, salt]
    )
    digest = hashlib.sha256(key.encode("utf-8")).digest()
    return np.random.default_rng(int.from_bytes(digest[:16], "big"))


def _shown_template(request: LLMRequest) -> Any:
    """The template the request's prompt shows (adapted to the user's scene), if it carries one."""
    if request.template is None:
        return None
    from prompt2craft.stages.format.parse import parse_plan

    parsed = parse_plan(request.template, validators=())
    return parsed.plan if parsed.ok else None


llm_backends.register("offline.v1", TemplatePlanner)
