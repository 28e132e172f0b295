"""Structured output: the plan's JSON Schema as ``response_format`` (``structured_output``)."""

from __future__ import annotations

import json
import logging
import socket
from collections.abc import Iterator
from pathlib import Path

import pytest
from loopback_llm import (  # noqa: F401  (the fixtures loopback_llm and loopback_server)
    LoopbackLLM,
    Received,
    Reply,
    loopback_llm_fixture,
    loopback_server_fixture,
)
from paths import REPO

import prompt2craft as p2c
from prompt2craft.cli.parser import backend_options, build_parser
from prompt2craft.errors import ConfigurationError, LLMBadRequestError
from prompt2craft.llm import LLMRequest, guard
from prompt2craft.llm.litellm_backend import LiteLLMBackend, _load_litellm
from prompt2craft.llm.spec import backend_spec
from prompt2craft.llm.structured import (
    WRAPPER_KEY,
    openai_supports_response_schema,
    plan_response_format,
    plan_response_schema,
    supports_response_schema,
)
from prompt2craft.model.plan import plan_json_schema

KEY = "sk-structured-test-123456"
SUPPORTED = "openai/gpt-4o-mini"  # litellm's table: supports_response_schema
REFUSAL = "Invalid parameter: 'response_format' of type 'json_schema' is not supported."


@pytest.fixture(autouse=True)
def loopback_only() -> Iterator[None]:
    with guard.network_llm_forbidden():
        yield


def request() -> LLMRequest:
    return LLMRequest(messages=({"role": "user", "content": "Build a hammer."},), category="hammer")


def made(
    backend_class: type[LiteLLMBackend],
    server: LoopbackLLM,
    model: str = SUPPORTED,
    **options: object,
) -> LiteLLMBackend:
    settings: dict[str, object] = {"api_base": server.url, "api_key": KEY, "max_retries": 0}
    settings.update(options)
    return backend_class(model, **settings)  # type: ignore[arg-type]


def sent_format(received: Received) -> object:
    assert received.body is not None
    return received.body.get("response_format")


# ----------------------------------------------------------------------------- the option


def test_the_option_is_validated_and_round_trips(
    backend_class: type[LiteLLMBackend],
) -> None:
    for bad in ("on", "AUTO", True, None, ""):
        with pytest.raises(ConfigurationError, match=r"structured_output must be 'auto'.*'off'"):
            backend_class(SUPPORTED, structured_output=bad)  # type: ignore[arg-type]
    assert "structured_output" not in backend_class(SUPPORTED).to_config()  # auto: the default
    off = backend_class(SUPPORTED, structured_output="off")
    config = off.to_config()
    assert config["structured_output"] == "off"
    assert p2c.llm_backends.build(config).to_config() == config


def test_the_paper_config_sends_no_schema() -> None:
    backend = p2c.Pipeline.from_config(REPO / "configs" / "paper.toml").to_config()["backend"]
    assert backend["structured_output"] == "off"


def test_the_backend_flag_and_spec() -> None:
    spec = backend_spec(llm=SUPPORTED, structured_output="off")
    assert spec == {"type": "litellm", "model": SUPPORTED, "structured_output": "off"}
    with pytest.raises(ConfigurationError, match="--structured-output, --timeout and --deadline"):
        backend_spec(structured_output="off")
    flags = ["--category", "hammer", "--out", "out", "--llm", SUPPORTED]
    args = build_parser().parse_args(
        ["generate", "photo.png", *flags, "--structured-output", "off"]
    )
    assert backend_options(args)["structured_output"] == "off"
    with pytest.raises(SystemExit):
        build_parser().parse_args(
            ["generate", "p.png", "--category", "hammer", "--out", "o", "--structured-output", "on"]
        )


def test_the_schema_wraps_the_plan_schema() -> None:
    schema = plan_response_schema()
    plan = plan_json_schema()
    definitions = plan.pop("$defs")
    assert schema["type"] == "object" and schema["required"] == [WRAPPER_KEY]
    assert schema["properties"] == {WRAPPER_KEY: plan}  # the plan's array schema, unchanged
    assert schema["$defs"] == definitions  # its "#/$defs/..." references resolve at the root
    assert schema["additionalProperties"] is False
    response_format = plan_response_format()
    assert response_format["type"] == "json_schema"
    assert response_format["json_schema"]["name"] == "craft_plan"
    assert response_format["json_schema"]["strict"] is False  # optional fields: not strict


def test_the_capability_check_is_litellm_s_and_local(monkeypatch: pytest.MonkeyPatch) -> None:
    litellm = _load_litellm()

    def no_network(*args: object) -> None:
        raise AssertionError(f"the capability check opened a connection: {args}")

    monkeypatch.setattr(socket.socket, "connect", no_network)
    monkeypatch.setattr(socket, "getaddrinfo", no_network)
    assert supports_response_schema(litellm, "openai/gpt-4o-mini")
    assert supports_response_schema(litellm, "anthropic/claude-sonnet-4-5")
    assert supports_response_schema(litellm, "gemini/gemini-2.5-pro")
    assert not supports_response_schema(litellm, "openai/loopback-model")  # not in the table
    # litellm would ask an Ollama server (localhost:11434, not api_base): not asked, no schema
    assert not supports_response_schema(litellm, "ollama/llama3.2-vision")
    assert not supports_response_schema(litellm, "no-such-provider/x")


OPENAI_NAMES = (
    "gpt-4o", "gpt-4o-2024-08-06", "gpt-4o-2024-05-13", "gpt-4o-mini", "gpt-4o-mini-2024-07-18",
    "gpt-4.1", "gpt-4.1-mini", "gpt-4.1-nano-2025-04-14", "gpt-5", "gpt-5-mini", "gpt-5-nano",
    "gpt-5.1", "o1", "o3", "o3-mini", "o4-mini", "o4-mini-2025-04-16", "gpt-4", "gpt-4-turbo",
    "gpt-3.5-turbo", "gpt-4o-audio-preview-2024-12-17",
)  # fmt: skip


@pytest.mark.parametrize("name", OPENAI_NAMES)
def test_the_openai_compatible_table_agrees_with_litellm_s(name: str) -> None:
    """Without litellm, ``auto`` decides by ``OPENAI_SCHEMA_MODELS``: the same answer as
    litellm's table for OpenAI's model names (and no schema for names it does not know)."""
    expected = supports_response_schema(_load_litellm(), f"openai/{name}")
    assert openai_supports_response_schema(name) is expected
    assert openai_supports_response_schema(f"openai/{name}") is expected
    assert not openai_supports_response_schema("qwen2.5-vl")
    assert not openai_supports_response_schema("loopback-model")


# ----------------------------------------------------------------------------- requests


def test_auto_sends_the_plan_schema_when_the_model_supports_it(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM
) -> None:
    response = made(backend_class, loopback_llm).complete(request())
    (received,) = loopback_llm.requests
    assert sent_format(received) == plan_response_format()
    assert response.structured_output is True


@pytest.mark.parametrize(
    ("model", "mode"), [(SUPPORTED, "off"), ("loopback-model", "auto"), ("qwen2.5-vl", "auto")]
)
def test_off_or_unsupported_sends_no_schema(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM, model: str, mode: str
) -> None:
    response = made(backend_class, loopback_llm, model, structured_output=mode).complete(request())
    (received,) = loopback_llm.requests
    assert sent_format(received) is None
    assert response.structured_output is False


def test_a_response_format_in_params_is_sent_as_given(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM
) -> None:
    own = {"type": "json_object"}
    response = made(backend_class, loopback_llm, params={"response_format": own}).complete(
        request()
    )
    assert sent_format(loopback_llm.requests[0]) == own
    assert response.structured_output is False  # not the plan's schema


def test_a_refused_schema_is_sent_again_without_it(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM, caplog: pytest.LogCaptureFixture
) -> None:
    loopback_llm.script(Reply(status=400, error_message=REFUSAL))
    backend = made(backend_class, loopback_llm)
    with caplog.at_level(logging.WARNING, logger=backend_class._logger.name):
        response = backend.complete(request())
    assert [sent_format(r) is not None for r in loopback_llm.requests] == [True, False]
    assert response.structured_output is False and response.retries == 1
    (warning,) = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert 'structured_output = "off"' in warning.getMessage()
    assert "response_format" in warning.getMessage()
    backend.complete(request())  # the backend remembers: no refused request again
    assert [sent_format(r) is not None for r in loopback_llm.requests] == [True, False, False]


def test_another_bad_request_still_fails_at_once(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM
) -> None:
    loopback_llm.default = Reply(status=400, error_message="unknown parameter 'foo'")
    with pytest.raises(LLMBadRequestError, match="unknown parameter 'foo'"):
        made(backend_class, loopback_llm).complete(request())
    assert loopback_llm.count == 1


def test_async_calls_send_and_record_it_too(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM
) -> None:
    import asyncio

    response = asyncio.run(made(backend_class, loopback_llm).acomplete(request()))
    assert sent_format(loopback_llm.requests[0]) == plan_response_format()
    assert response.structured_output is True


# ----------------------------------------------------------------------------- the pipeline


def test_the_wrapped_answer_passes_the_whole_pipeline(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM, tmp_path: Path
) -> None:
    template = json.loads(p2c.get_category("hammer").template_json())
    loopback_llm.default = Reply(text=json.dumps({WRAPPER_KEY: template}))
    spec = {"type": backend_class._type, "model": SUPPORTED, "api_base": loopback_llm.url,
            "api_key": KEY}  # fmt: skip
    result = p2c.Pipeline(spec, strategy="none").run("hammer")
    assert result.ok, result.attempts[-1].verdict.summary()
    (attempt,) = result.attempts
    assert attempt.response.structured_output is True
    assert sent_format(loopback_llm.requests[0]) == plan_response_format()
    result.save(tmp_path / "out")
    saved = json.loads((tmp_path / "out" / "attempts.json").read_text(encoding="utf-8"))
    assert saved["attempts"][0]["response"]["structured_output"] is True
    assert p2c.CraftResult.load(tmp_path / "out").attempts[0].response.structured_output
