"""Structured output: the plan's JSON Schema sent as ``response_format`` where litellm says the
model supports it (the litellm backend's ``structured_output = "auto" | "off"``).

A plan is a JSON list, and OpenAI's ``json_schema`` response format needs an object at the root,
so the schema sent is a wrapper object ``{"parts": [<the plan's parts>]}`` (``WRAPPER_KEY``),
which the format stage reads as the plan (an object's ``parts`` list is its part list).

The schema is sent **non-strict** (``"strict": false``): OpenAI's strict mode needs every
property of every object required and no ``default``, while the plan format has optional fields
(``Modifications``, a connection's ``to_face``/``align_*``), so the plan schema is not a strict
schema. Non-strict, the provider uses the schema as guidance and the stages still judge the
answer (they would anyway: a schema cannot say that two parts touch).
"""

from __future__ import annotations

import copy
import re
from functools import lru_cache
from typing import Any

STRUCTURED_OUTPUT_MODES = ("auto", "off")
"""``auto``: send the schema when litellm says the model supports a response schema; ``off``:
never (the paper sent none)."""

SCHEMA_NAME = "craft_plan"
"""The ``json_schema.name`` sent (letters, digits, ``_`` and ``-``, as OpenAI requires)."""

WRAPPER_KEY = "parts"
"""The wrapper object's one key: ``{"parts": [...]}`` (a ``PLAN_KEYS`` key of the format stage)."""

RUNTIME_INFO_PROVIDERS = frozenset({"ollama", "ollama_chat", "lemonade", "huggingface"})
"""litellm providers whose model capabilities litellm looks up from a server (Ollama's
``/api/show`` at ``OLLAMA_API_BASE`` or ``localhost:11434``, not the backend's ``api_base``;
Hugging Face's hub) rather than from its local table: ``auto`` sends them no schema, without
asking (the capability check stays local)."""

OPENAI_SCHEMA_MODELS = re.compile(
    r"^(?:openai/)?(?:ft:)?(?:"
    r"gpt-4o(?:-mini)?(?:-search-preview)?(?:-(?!2024-05-13)\d{4}-\d{2}-\d{2})?"
    r"|gpt-4\.1(?:-mini|-nano)?(?:-\d{4}-\d{2}-\d{2})?"
    r"|gpt-[56](?:\.\d+)?(?:-(?:mini|nano|chat|chat-latest|pro))?(?:-\d{4}-\d{2}-\d{2})?"
    r"|o1(?:-\d{4}-\d{2}-\d{2})?"
    r"|o3(?:-mini|-pro)?(?:-\d{4}-\d{2}-\d{2})?"
    r"|o4-mini(?:-\d{4}-\d{2}-\d{2})?"
    r")(?::.*)?$"
)
"""OpenAI's models that take a ``json_schema`` response format (structured outputs), by name:
what ``structured_output = "auto"`` of the ``openai_compatible`` backend sends the schema to,
without litellm's table (``tests/llm/test_structured_output.py`` checks it agrees with that
table on OpenAI's model names). Any other name (a local server's model) gets no schema."""

_REFUSAL = re.compile(
    r"response_format|json_schema|response_schema|structured output|structured_output", re.I
)


@lru_cache(maxsize=1)
def _schema() -> dict[str, Any]:
    from prompt2craft.model.plan import plan_json_schema

    plan = plan_json_schema()
    definitions = plan.pop("$defs", {})
    schema: dict[str, Any] = {
        "type": "object",
        "description": (
            "The craft plan: the list of parts under 'parts' (the plan format's JSON list, "
            "wrapped in an object because a response schema needs an object at its root)."
        ),
        "properties": {WRAPPER_KEY: plan},
        "required": [WRAPPER_KEY],
        "additionalProperties": False,
    }
    if definitions:
        schema["$defs"] = definitions  # the plan's "#/$defs/..." references stay valid
    return schema


def plan_response_schema() -> dict[str, Any]:
    """The JSON Schema of the wrapper object ``{"parts": [...]}`` (a fresh copy)."""
    return copy.deepcopy(_schema())


def plan_response_format() -> dict[str, Any]:
    """The ``response_format`` argument litellm gets: the wrapper schema, non-strict."""
    return {
        "type": "json_schema",
        "json_schema": {"name": SCHEMA_NAME, "schema": plan_response_schema(), "strict": False},
    }


def supports_response_schema(litellm: Any, model: str) -> bool:
    """True when litellm's local model table says ``model`` takes a response schema.

    ``litellm.supports_response_schema`` reads the model cost map (local: the backend sets
    ``LITELLM_LOCAL_MODEL_COST_MAP``); ``get_supported_openai_params`` is not used: it lists
    ``response_format`` for a whole provider, also for models that refuse a schema. Providers
    whose capabilities litellm would fetch from a server (``RUNTIME_INFO_PROVIDERS``) and any
    failure of the check count as unsupported.
    """
    try:
        _, provider, _, _ = litellm.get_llm_provider(model=model)
        if provider in RUNTIME_INFO_PROVIDERS:
            return False
        return bool(litellm.supports_response_schema(model=model, custom_llm_provider=provider))
    except Exception:  # an unknown model or provider: no schema, never a failed call
        return False


def openai_supports_response_schema(model: str) -> bool:
    """True when ``model`` (with or without ``openai/``) is one of ``OPENAI_SCHEMA_MODELS``."""
    return bool(OPENAI_SCHEMA_MODELS.match(model.strip().lower()))


def is_schema_refusal(message: str) -> bool:
    """True when a provider's bad-request message is about ``response_format`` / the schema."""
    return bool(_REFUSAL.search(message))
