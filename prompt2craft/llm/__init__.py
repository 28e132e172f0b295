"""LLM backends: the request/response contract, and making a backend from a name or model string."""

from __future__ import annotations

import warnings
from typing import Any

from prompt2craft.llm.base import LLMBackend
from prompt2craft.model.exchange import LLMRequest, LLMResponse

__all__ = ["LLMBackend", "LLMRequest", "LLMResponse", "get_backend"]


def get_backend(spec: Any = "offline", **options: Any) -> Any:
    """A backend from a registered name, a spec dict, a live object, or a litellm model string.

    A string names, in this order:

    - a registered backend (``"offline"``, ``"replay"``, ``"litellm"``, a plugin's);
    - with a ``/``, a litellm model (``"openai/o4-mini-2025-04-16"``, ``"anthropic/claude-…"``,
      ``"ollama/llama3.2-vision"``): registered names never contain one;
    - otherwise a model when ``api_base`` is given (any name an OpenAI-compatible server
      serves, ``"qwen2.5-vl"``) or when litellm knows the bare name (``"gpt-4o"``: litellm's
      ``get_llm_provider``; litellm is imported on this path only, a few seconds).

    A model with ``api_base`` and a bare or ``openai/`` name is an ``openai_compatible``
    backend (``llm.spec.model_backend``), any other a ``litellm`` one. So
    ``get_backend("gpt-4o")`` and ``Pipeline("gpt-4o")`` mean what ``--llm gpt-4o`` means.
    Anything else is ``llm_backends.build(spec, **options)``. Nothing is sent: the backend is only
    constructed.

    Raises:
        UnknownComponentError: a string that is neither a registered backend (the message lists
            them, with close matches) nor a model string litellm knows.
        ConfigurationError: an option the backend does not take, or a bad value.
    """
    from prompt2craft.llm.base import llm_backends

    if isinstance(spec, str):
        spec = _named(spec, options)
    backend = llm_backends.build(spec, **options)
    if not callable(getattr(backend, "complete", None)):
        from prompt2craft.errors import ConfigurationError

        raise ConfigurationError(
            f"{backend!r} is not an LLM backend: it needs complete(request) -> LLMResponse"
        )
    return backend


def _named(name: str, options: dict[str, Any]) -> str | dict[str, Any]:
    """What a string names: a registered backend (the name), or a litellm model (a spec)."""
    from prompt2craft.errors import UnknownComponentError
    from prompt2craft.llm.base import llm_backends
    from prompt2craft.llm.spec import model_backend

    model = {"type": model_backend(name, options.get("api_base")), "model": name}
    if "/" in name:
        return model
    try:
        llm_backends.entry(name)
    except UnknownComponentError as unknown:
        if options.get("api_base") is not None or _litellm_knows(name.strip()):
            return model
        raise UnknownComponentError(
            f"{name!r} is neither a registered backend nor a model litellm knows. {unknown} For "
            f"a model, give a litellm model string 'provider/model' (e.g. 'openai/gpt-4o', "
            f"'anthropic/claude-sonnet-4-5'), or pass api_base='http://HOST:PORT/v1' for a model "
            f"served by an OpenAI-compatible server (any name works there)."
        ) from None
    return name


def _litellm_knows(model: str) -> bool:
    """Whether litellm can tell the provider of a bare model name (no request is sent)."""
    try:
        from prompt2craft.llm.litellm_backend import _load_litellm

        litellm = _load_litellm()  # offline price table, quiet, redacting loggers
    except ImportError:  # litellm is not installed: no model is known
        return False
    try:
        with warnings.catch_warnings():  # pydantic's "ReadOnly" warnings on litellm's first use
            warnings.simplefilter("ignore", UserWarning)
            litellm.get_llm_provider(model)
    except Exception:  # litellm.BadRequestError: "LLM Provider NOT provided"
        return False
    return True
