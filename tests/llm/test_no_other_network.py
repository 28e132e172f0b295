"""No network but the provider's: a complete litellm call, for every provider prefix that
docs/llm-backends.md names, connects to the loopback server only and prints nothing.

The calls run in a fresh interpreter (litellm's fetches happen at its first import and at a
provider's first call, and what counts is what a user's process prints), which records every
DNS lookup and every connection with an audit hook, installed before litellm is imported.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from typing import Any

import pytest
from paths import REPO

CASES: dict[str, tuple[str, str]] = {
    # the model strings table: model, and the api_base form ("v1": …/v1, "root": no path)
    "openai/": ("openai/gpt-4o-mini", "v1"),
    "anthropic/": ("anthropic/claude-sonnet-4-5", "root"),  # litellm adds /v1/messages
    "gemini/": ("gemini/gemini-2.5-pro", "v1"),
    "ollama/": ("ollama/llama3.2-vision", "root"),  # as http://127.0.0.1:11434
    "bare name (OpenAI-compatible)": ("qwen2.5-vl", "v1"),
    "non-provider prefix (OpenAI-compatible)": ("meta-llama/Llama-3.2-11B-Vision", "v1"),
    # the providers whose key variables the docs name
    "mistral/": ("mistral/mistral-large-latest", "v1"),
    "groq/": ("groq/llama-3.3-70b-versatile", "v1"),
    "deepseek/": ("deepseek/deepseek-chat", "v1"),
    "xai/": ("xai/grok-4", "v1"),
    "openrouter/": ("openrouter/openai/gpt-4o", "v1"),
    # the openai_compatible backend (httpx, no litellm): a model at an explicit api_base
    "openai_compatible openai/": ("openai/gpt-4o-mini", "v1"),
    "openai_compatible bare name": ("qwen2.5-vl", "v1"),
}

CHILD = r"""
import json, sys
events = []

def audit(event, args):
    if event == "socket.getaddrinfo":
        events.append(("lookup", str(args[0])))
    elif event == "socket.connect":
        address = args[1]
        events.append(("connect", str(address[0] if isinstance(address, tuple) else address)))

sys.addaudithook(audit)  # before litellm (or anything that could fetch) is imported
sys.path.insert(0, sys.argv[1])
from loopback_llm import LoopbackLLM, Reply
from prompt2craft.llm import LLMRequest, guard
from prompt2craft.llm.litellm_backend import LiteLLMBackend
from prompt2craft.llm.openai_compatible import OpenAICompatibleBackend

cases = json.loads(sys.argv[2])
server = LoopbackLLM().start()
server.default = Reply(text='[{"Name": "Handle_1"}]')
guard.forbid_network_llm()  # loopback only: every other host is refused
request = LLMRequest(
    messages=(
        {"role": "system", "content": "You design crafts."},
        {"role": "user", "content": [{"type": "text", "text": "Build a hammer."}]},
    ),
    category="hammer",
)
results = {}
for name, (model, form) in cases.items():
    server.reset()
    server.default = Reply(text='[{"Name": "Handle_1"}]')
    del events[:]
    api_base = server.url if form == "v1" else server.url[: -len("/v1")]
    made = OpenAICompatibleBackend if name.startswith("openai_compatible") else LiteLLMBackend
    backend = made(model, api_base=api_base, api_key="sk-isolation-test-123456")
    try:
        response = backend.complete(request)
        outcome = {"text": response.text, "structured_output": response.structured_output}
    except Exception as error:
        outcome = {"error": f"{type(error).__name__}: {error}"[:2000]}
    outcome["paths"] = [received.path for received in server.requests]
    outcome["elsewhere"] = sorted({
        f"{kind} {host}" for kind, host in events if host not in ("127.0.0.1", "localhost")
    })
    outcome["loopback_connects"] = sum(1 for kind, _ in events if kind == "connect")
    results[name] = outcome
server.stop()
sys.stdout.write("RESULTS " + json.dumps(results) + "\n")
"""


@pytest.fixture(scope="module")
def isolated() -> dict[str, Any]:
    """Every case's outcome, and what the child printed besides (stdout, stderr)."""
    env = {
        name: value
        for name, value in os.environ.items()
        if not name.startswith("LITELLM_")  # the backend's own defaults are what is tested
        and not name.endswith(("_API_KEY", "_API_BASE", "_BASE_URL"))
    }
    # the warning filters of a plain `python` run (ResourceWarning hidden: litellm's atexit
    # clean-up leaves an event loop unclosed, which python -W default would show at exit)
    env.pop("PYTHONWARNINGS", None)
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(REPO / "tests"), json.dumps(CASES)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        cwd=REPO,
    )
    lines = done.stdout.splitlines()
    assert done.returncode == 0 and lines and lines[-1].startswith("RESULTS "), done.stderr[-3000:]
    return {
        "results": json.loads(lines[-1].removeprefix("RESULTS ")),
        "stdout": "\n".join(lines[:-1]),
        "stderr": done.stderr,
    }


@pytest.mark.parametrize("prefix", list(CASES))
def test_a_call_reaches_the_provider_only(isolated: dict[str, Any], prefix: str) -> None:
    outcome = isolated["results"][prefix]
    assert "error" not in outcome, outcome["error"]
    assert outcome["text"] == '[{"Name": "Handle_1"}]'
    assert outcome["elsewhere"] == []  # no lookup of, and no connection to, any other host
    assert outcome["paths"], "the loopback server was never asked"
    assert outcome["loopback_connects"] >= 1


def test_nothing_is_printed(isolated: dict[str, Any]) -> None:
    assert isolated["stdout"] == ""
    assert isolated["stderr"] == ""  # no warning, no "Failed to fetch …" log line


def test_each_provider_speaks_its_own_protocol(isolated: dict[str, Any]) -> None:
    paths = {prefix: outcome["paths"] for prefix, outcome in isolated["results"].items()}
    assert paths["openai/"] == ["/v1/chat/completions"]
    assert paths["openai_compatible openai/"] == ["/v1/chat/completions"]
    assert paths["anthropic/"] == ["/v1/messages"]
    assert paths["gemini/"] == ["/v1/models/gemini-2.5-pro:generateContent"]
    assert paths["ollama/"][0] == "/api/generate"  # then Ollama's /api/show, on that server
    assert set(paths["ollama/"][1:]) <= {"/api/show"}
    structured = {p: o["structured_output"] for p, o in isolated["results"].items()}
    assert structured["openai/"] and structured["anthropic/"] and structured["gemini/"]
    assert not structured["ollama/"] and not structured["bare name (OpenAI-compatible)"]
    assert structured["openai_compatible openai/"]  # gpt-4o-mini: OPENAI_SCHEMA_MODELS
    assert not structured["openai_compatible bare name"]
