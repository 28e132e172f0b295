"""``backend_class``: the reliability tests run against every network backend (issue 22).

A test that takes ``backend_class`` runs once with ``LiteLLMBackend`` (litellm, provider strings)
and once with ``OpenAICompatibleBackend`` (the OpenAI protocol over httpx, for an explicit
``api_base``): the same options, bounds, retries, errors, redaction and guard, the same tests.
"""

from __future__ import annotations

import pytest

from prompt2craft.llm.litellm_backend import LiteLLMBackend
from prompt2craft.llm.openai_compatible import OpenAICompatibleBackend

BACKENDS: dict[str, type[LiteLLMBackend]] = {
    "litellm": LiteLLMBackend,
    "openai_compatible": OpenAICompatibleBackend,
}


@pytest.fixture(params=list(BACKENDS))
def backend_class(request: pytest.FixtureRequest) -> type[LiteLLMBackend]:
    """Each network backend's class in turn."""
    return BACKENDS[request.param]
