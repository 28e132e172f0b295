"""``get_backend``: a registered name, or any litellm model string, as ``--llm`` takes it."""

from __future__ import annotations

import socket
import subprocess
import sys
from collections.abc import Iterator

import pytest

from prompt2craft.errors import UnknownComponentError
from prompt2craft.llm import get_backend, guard
from prompt2craft.llm.base import llm_backends

LiteLLMBackend = llm_backends.get("litellm")
TemplatePlanner = llm_backends.get("offline")
ReplayBackend = llm_backends.get("replay")


@pytest.fixture
def no_network(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Any connection attempt fails the test; LLM calls to non-loopback hosts are refused."""

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("get_backend reached the network")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    with guard.network_llm_forbidden():
        yield


def test_a_bare_model_litellm_knows_is_a_litellm_backend(no_network: None) -> None:
    backend = get_backend("gpt-4o")  # construction only: nothing is sent
    assert isinstance(backend, LiteLLMBackend)
    assert backend.to_config() == {"type": "litellm.v1", "model": "gpt-4o"}
    assert get_backend("gpt-4o", temperature=0.5).to_config()["temperature"] == 0.5


def test_a_model_string_with_a_provider_is_a_litellm_backend(no_network: None) -> None:
    backend = get_backend("openai/gpt-4o", api_key_env="MY_KEY")
    assert isinstance(backend, LiteLLMBackend)
    assert backend.to_config() == {"type": "litellm.v1", "model": "openai/gpt-4o",
                                   "api_key_env": "MY_KEY"}  # fmt: skip


def test_any_name_is_a_model_of_an_api_base(no_network: None) -> None:
    """An explicit OpenAI-compatible endpoint: the openai_compatible backend (no litellm)."""
    backend = get_backend("my-model", api_base="http://127.0.0.1:9/v1")
    assert type(backend) is llm_backends.get("openai_compatible")
    assert backend.to_config() == {
        "type": "openai_compatible.v1",
        "model": "my-model",
        "api_base": "http://127.0.0.1:9/v1",
    }
    other = get_backend("ollama/llama3.2", api_base="http://127.0.0.1:11434")
    assert type(other) is LiteLLMBackend  # another provider's protocol: litellm


def test_registered_names_win(no_network: None) -> None:
    assert isinstance(get_backend(), TemplatePlanner)
    assert isinstance(get_backend("offline", temperature=0.3), TemplatePlanner)
    assert isinstance(get_backend("replay", responses=["x"]), ReplayBackend)
    assert isinstance(get_backend("litellm", model="gpt-4o"), LiteLLMBackend)


def test_a_typo_says_it_is_neither_a_backend_nor_a_model() -> None:
    with pytest.raises(UnknownComponentError) as caught:
        get_backend("ofline")
    message = str(caught.value)
    assert "neither a registered backend nor a model litellm knows" in message
    assert "Did you mean 'offline'" in message
    assert all(name in message for name in ("offline.v1", "replay.v1", "scripted.v1"))
    assert "'provider/model'" in message and "openai/gpt-4o" in message
    assert "api_base=" in message


def test_a_pipeline_takes_a_model_string(no_network: None) -> None:
    from prompt2craft.pipeline.pipeline import Pipeline

    assert isinstance(Pipeline("gpt-4o").llm, LiteLLMBackend)


def test_names_that_need_no_lookup_never_import_litellm() -> None:
    """Registered names, provider/model strings and names with api_base: litellm stays out."""
    code = (
        "import sys\n"
        "from prompt2craft.llm import get_backend\n"
        "get_backend('offline')\n"
        "get_backend('openai/gpt-4o')\n"
        "get_backend('my-model', api_base='http://127.0.0.1:9/v1')\n"
        "print('litellm' in sys.modules)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert done.stdout.split() == ["False"]
