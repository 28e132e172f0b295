"""What is particular to the openai_compatible backend (its reliability is tested with litellm's,
by the tests that take ``backend_class``): when it is chosen, what it sends, and that a call
never imports litellm or the openai SDK (issue 22, item 2)."""

from __future__ import annotations

import subprocess
import sys

import pytest
from loopback_llm import (  # noqa: F401  (the fixtures loopback_llm and loopback_server)
    LoopbackLLM,
    Reply,
    loopback_llm_fixture,
    loopback_server_fixture,
)
from paths import REPO

import prompt2craft as p2c
from prompt2craft.errors import ConfigurationError
from prompt2craft.llm import LLMRequest
from prompt2craft.llm.litellm_backend import LiteLLMBackend
from prompt2craft.llm.openai_compatible import OpenAICompatibleBackend
from prompt2craft.llm.spec import backend_spec, model_backend

URL = "http://127.0.0.1:9/v1"


def request() -> LLMRequest:
    return LLMRequest(messages=({"role": "user", "content": "Build a hammer."},))


@pytest.mark.parametrize(
    ("model", "api_base", "chosen"),
    [
        ("openai/qwen2.5-vl", URL, "openai_compatible"),
        ("qwen2.5-vl", URL, "openai_compatible"),
        ("openai/o4-mini", None, "litellm"),  # a provider string: litellm, as configs/paper.toml
        ("anthropic/claude-sonnet-4-5", URL, "litellm"),  # another provider's protocol
        ("ollama/llama3.2-vision", URL, "litellm"),
        ("meta-llama/Llama-3.1-8B", URL, "litellm"),  # litellm's routing of non-provider prefixes
    ],
)
def test_which_backend_a_model_gets(model: str, api_base: str | None, chosen: str) -> None:
    assert model_backend(model, api_base) == chosen
    assert backend_spec(llm=model, api_base=api_base)["type"] == chosen  # type: ignore[index]


def test_backend_forces_either_and_the_paper_config_is_unchanged() -> None:
    for kind in ("litellm", "openai_compatible", "openai-compatible", "litellm.v1"):
        spec = backend_spec(llm="openai/m", api_base=URL, backend=kind)
        assert spec is not None and spec["type"] == kind.replace("-", "_")
    with pytest.raises(ConfigurationError, match="not both"):
        backend_spec(llm="openai/m", backend="offline")
    paper = p2c.Pipeline.from_config(REPO / "configs" / "paper.toml").to_config()["backend"]
    assert paper["type"] == "litellm.v1" and "api_base" not in paper
    assert type(p2c.llm_backends.build(paper)) is LiteLLMBackend


def test_what_is_sent(loopback_llm: LoopbackLLM) -> None:
    url = loopback_llm.url + "?api-version=2024-10-21"
    made = OpenAICompatibleBackend(
        "openai/qwen2.5-vl",
        api_base=url,
        api_key="sk-compatible-123456",
        params={"top_p": 0.5, "extra_headers": {"X-Team": "craft"}},
    )
    response = made.complete(request())
    (received,) = loopback_llm.requests
    assert received.path == "/v1/chat/completions?api-version=2024-10-21"  # the query is kept
    assert received.body is not None and received.body["model"] == "qwen2.5-vl"  # no openai/
    assert received.body["top_p"] == 0.5 and "extra_headers" not in received.body
    assert received.headers["x-team"] == "craft"
    assert received.headers["authorization"] == "Bearer sk-compatible-123456"
    assert response.cost_usd is None  # no price table without litellm
    assert made.to_config()["type"] == "openai_compatible.v1"


def test_no_key_sends_the_placeholder(
    loopback_llm: LoopbackLLM, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    OpenAICompatibleBackend("m", api_base=loopback_llm.url).complete(request())
    assert loopback_llm.requests[0].headers["authorization"] == "Bearer no-key"


@pytest.mark.parametrize("name", ["drop_params", "custom_llm_provider"])
def test_litellm_arguments_are_refused(name: str) -> None:
    with pytest.raises(ConfigurationError, match="argument of litellm"):
        OpenAICompatibleBackend("m", api_base=URL, params={name: True})


def test_a_call_never_imports_litellm_or_openai(loopback_llm: LoopbackLLM) -> None:
    loopback_llm.default = Reply(text='[{"Name": "Handle_1"}]')
    code = (
        "import asyncio, sys\n"
        "from prompt2craft.llm import LLMRequest, get_backend\n"
        f"made = get_backend('openai/m', api_base={loopback_llm.url!r}, api_key='sk-x-123456')\n"
        "request = LLMRequest(messages=({'role': 'user', 'content': 'x'},))\n"
        "print(made.complete(request).text)\n"
        "print(asyncio.run(made.acomplete(request)).text)\n"
        "print('litellm' in sys.modules, 'openai' in sys.modules)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    )
    assert done.stdout.split("\n")[2] == "False False", done.stdout + done.stderr
    assert done.stdout.split("\n")[0] == '[{"Name": "Handle_1"}]'
    assert done.stderr == ""
