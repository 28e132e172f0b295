"""The network backends over real HTTP to a loopback OpenAI-compatible server: litellm's (through
litellm) and, in every test that takes ``backend_class``, the openai_compatible one (httpx)."""

from __future__ import annotations

import asyncio
import json
import logging
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest
from loopback_llm import (  # noqa: F401  (the fixtures loopback_llm and loopback_server)
    LoopbackLLM,
    Reply,
    closed_port_url,
    loopback_llm_fixture,
    loopback_server_fixture,
)

from prompt2craft.errors import (
    ConfigurationError,
    LLMAuthenticationError,
    LLMBadRequestError,
    LLMConnectionError,
    LLMError,
    LLMRateLimitError,
    LLMServerError,
    LLMTimeoutError,
    NetworkGuardError,
)
from prompt2craft.llm import LLMRequest, guard
from prompt2craft.llm.base import llm_backends
from prompt2craft.llm.litellm_backend import LiteLLMBackend, _finish_reason
from prompt2craft.llm.redact import redact
from prompt2craft.llm.retry import parse_retry_after
from prompt2craft.registry import to_config

CANARY = "sk-canary-XYZ123"
IMAGE_URL = (
    "data:image/png;base64,iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR4nGNgYGD4DwABBAEA"
    "wS2OUAAAAABJRU5ErkJggg=="
)


def request(seed: int | None = None) -> LLMRequest:
    return LLMRequest(
        messages=(
            {"role": "system", "content": "You design crafts."},
            {
                "role": "user",
                "content": [
                    {"type": "text", "text": "Build a hammer from these parts."},
                    {"type": "image_url", "image_url": {"url": IMAGE_URL}},
                ],
            },
        ),
        category="hammer",
        function="hit",
        seed=seed,
    )


def backend(
    backend_class: type[LiteLLMBackend], server: LoopbackLLM, **options: object
) -> LiteLLMBackend:
    settings: dict[str, object] = {
        "api_base": server.url,
        "api_key": CANARY,
        "backoff_s": 0.01,
        "max_backoff_s": 5.0,
        "max_retries": 2,
        "timeout_s": 10.0,
    }
    settings.update(options)
    return backend_class("loopback-model", **settings)  # type: ignore[arg-type]


@pytest.fixture(autouse=True)
def fresh_guard() -> Iterator[None]:
    guard.reset_network_llm_guard()
    yield
    guard.reset_network_llm_guard()


# ----------------------------------------------------------------------------- registry, options


def test_registered_and_lazy() -> None:
    assert llm_backends.get("litellm") is LiteLLMBackend
    assert llm_backends.get("litellm.v1") is LiteLLMBackend
    made = llm_backends.get("litellm")(model="openai/gpt-4o", timeout_s=30)
    assert made.to_config() == {"type": "litellm.v1", "model": "openai/gpt-4o", "timeout_s": 30.0}
    code = (
        "import os, sys\n"
        "from prompt2craft.llm.base import llm_backends\n"
        "from prompt2craft.llm import LLMRequest\n"
        "from prompt2craft.errors import NetworkGuardError\n"
        "made = llm_backends.get('litellm')('openai/gpt-4o', api_key='sk-x-123456')\n"
        "made.to_config(), repr(made)\n"
        "os.environ['PROMPT2CRAFT_FORBID_NETWORK_LLM'] = '1'\n"
        "try:\n"
        "    made.complete(LLMRequest(messages=({'role': 'user', 'content': 'x'},)))\n"
        "except NetworkGuardError:\n"
        "    print('refused')\n"
        "print('litellm' in sys.modules)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    )
    # building, describing and a refused call never import litellm (only a real call does)
    assert done.stdout.split() == ["refused", "False"]


@pytest.mark.parametrize(
    ("options", "named"),
    [
        ({"timeout_s": -1}, "timeout_s"),
        ({"timeout_s": 0}, "timeout_s"),
        ({"max_retries": -1}, "max_retries"),
        ({"max_retries": 1.5}, "max_retries"),
        ({"backoff_s": float("nan")}, "backoff_s"),
        ({"max_tokens": 0}, "max_tokens"),
        ({"temperature": 3.0}, "temperature"),
        ({"reasoning_effort": "extreme"}, "reasoning_effort"),
        ({"api_base": "127.0.0.1:8000"}, "api_base"),
        ({"api_key_env": "not a name"}, "api_key_env"),
        ({"api_key": "k" * 10, "api_key_env": "KEY"}, "not both"),
        ({"params": {"api_key": "secret-123456"}}, "'api_key'"),
        ({"params": {"num_retries": 3}}, "max_retries"),
        ({"params": {"stream": True}}, "stream"),
        ({"params": {"temperature": 0.1}, "temperature": 0.2}, "temperature"),
        ({"params": {"seed": 1}, "send_seed": True}, "seed"),
        ({"params": ["top_p"]}, "params"),
    ],
)
def test_options_are_validated(
    backend_class: type[LiteLLMBackend], options: dict[str, object], named: str
) -> None:
    with pytest.raises(ConfigurationError, match=named) as caught:
        backend_class("openai/gpt-4o", **options)  # type: ignore[arg-type]
    assert "secret-123456" not in str(caught.value)


def test_model_must_be_a_model_string(
    backend_class: type[LiteLLMBackend],
) -> None:
    with pytest.raises(ConfigurationError, match="model string"):
        backend_class("")
    with pytest.raises(ConfigurationError, match="model string"):
        backend_class("gpt 4o")


def test_to_config_lists_non_defaults_and_rebuilds(
    backend_class: type[LiteLLMBackend],
) -> None:
    made = backend_class(
        "anthropic/claude-sonnet-4-5",
        api_key_env="MY_ANTHROPIC_KEY",
        max_retries=1,
        temperature=0.0,
        reasoning_effort="low",
        send_seed=True,
        params={"top_p": 0.9},
    )
    config = made.to_config()
    assert config == {
        "type": backend_class._type,
        "model": "anthropic/claude-sonnet-4-5",
        "api_key_env": "MY_ANTHROPIC_KEY",
        "max_retries": 1,
        "temperature": 0.0,
        "reasoning_effort": "low",
        "send_seed": True,
        "params": {"top_p": 0.9},
    }
    rebuilt = backend_class(**{k: v for k, v in config.items() if k != "type"})
    assert rebuilt.to_config() == config


# ----------------------------------------------------------------------------- answers


def test_text_and_image_arrive_unchanged_and_the_answer_comes_back(
    backend_class: type[LiteLLMBackend],
    loopback_llm: LoopbackLLM,
) -> None:
    loopback_llm.script(
        Reply(
            text="```json\n{}\n```",
            usage={
                "prompt_tokens": 120,
                "completion_tokens": 30,
                "total_tokens": 150,
                "completion_tokens_details": {"reasoning_tokens": 12},
            },
        )
    )
    response = backend(backend_class, loopback_llm).complete(request())
    assert response.text == "```json\n{}\n```"
    assert response.finish_reason == "stop"
    assert response.model == "loopback-model"
    assert response.usage == {
        "prompt_tokens": 120,
        "completion_tokens": 30,
        "total_tokens": 150,
        "reasoning_tokens": 12,
    }
    assert response.retries == 0 and not response.cached
    assert response.latency_s > 0
    assert response.cost_usd is None  # an unknown model has no price: no crash
    (received,) = loopback_llm.requests
    assert received.path.endswith("/chat/completions")
    assert received.headers["authorization"] == f"Bearer {CANARY}"
    body = received.body
    assert body is not None
    assert body["model"] == "loopback-model"  # a bare name with api_base: openai/<name>
    assert body["messages"] == [dict(m) for m in request().messages]
    assert body["messages"][1]["content"][1] == {
        "type": "image_url",
        "image_url": {"url": IMAGE_URL},
    }
    for option in ("temperature", "seed", "reasoning_effort", "max_tokens"):
        assert option not in body  # the provider's defaults, as in the paper


def test_a_model_with_a_slash_is_sent_to_the_openai_compatible_server(
    backend_class: type[LiteLLMBackend],
    loopback_llm: LoopbackLLM,
) -> None:
    backend(backend_class, loopback_llm, max_retries=0)
    made = backend_class("meta-llama/Llama-3.1-8B", api_base=loopback_llm.url, api_key=CANARY)
    assert made.complete(request()).text == "hello from loopback"
    assert loopback_llm.requests[0].body["model"] == "meta-llama/Llama-3.1-8B"  # type: ignore[index]


def test_params_pass_through(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM
) -> None:
    made = backend(
        backend_class,
        loopback_llm,
        temperature=0.2,
        reasoning_effort="low",
        max_tokens=256,
        send_seed=True,
        params={"top_p": 0.5, "response_format": {"type": "json_object"}, "stop": ["</plan>"]},
    )
    made.complete(request(seed=7))
    body = loopback_llm.requests[0].body
    assert body is not None
    assert body["temperature"] == 0.2
    assert body["reasoning_effort"] == "low"
    assert body["max_tokens"] == 256
    assert body["seed"] == 7
    assert body["top_p"] == 0.5
    assert body["response_format"] == {"type": "json_object"}
    assert body["stop"] == ["</plan>"]
    # without send_seed the request's seed stays home; a seed in params is sent as it is
    backend(backend_class, loopback_llm, params={"seed": 3}).complete(request(seed=7))
    assert loopback_llm.requests[1].body["seed"] == 3  # type: ignore[index]
    backend(backend_class, loopback_llm).complete(request(seed=7))
    assert "seed" not in loopback_llm.requests[2].body  # type: ignore[operator]


def test_cost_is_known_for_priced_models(loopback_llm: LoopbackLLM) -> None:
    loopback_llm.script(Reply(model="gpt-4o-2024-08-06"))
    made = LiteLLMBackend("openai/gpt-4o-2024-08-06", api_base=loopback_llm.url, api_key=CANARY)
    response = made.complete(request())
    assert response.cost_usd is not None and 0 < response.cost_usd < 0.01  # 11 + 7 tokens


def test_truncation_is_reported_faithfully(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM
) -> None:
    loopback_llm.script(Reply(text=None, finish_reason="length"))
    response = backend(backend_class, loopback_llm).complete(request())
    assert response.text == ""
    assert response.finish_reason == "length"


def test_finish_reasons_map_into_the_contract() -> None:
    assert _finish_reason("stop") == "stop"
    assert _finish_reason("length") == "length"
    assert _finish_reason("max_tokens") == "length"
    assert _finish_reason("content_filter") == "content_filter"
    assert _finish_reason("tool_calls") == "other"
    assert _finish_reason(None) == "other"


def test_acomplete_runs_calls_concurrently(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM
) -> None:
    made = backend(backend_class, loopback_llm)

    async def run() -> list[str]:
        await made.acomplete(request())  # warm-up: the async client is made on first use
        # each answer is held until all four requests are in flight at once
        loopback_llm.default = Reply(text="held", hold_until_in_flight=4)
        answers = await asyncio.gather(*(made.acomplete(request()) for _ in range(4)))
        return [a.text for a in answers]

    texts = asyncio.run(run())
    assert texts == ["held"] * 4
    assert loopback_llm.max_in_flight == 4, "the 4 calls were not in flight at once"
    assert loopback_llm.count == 5 and loopback_llm.in_flight == 0


# ----------------------------------------------------------------------------- retries


def test_429_then_200_is_retried(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM
) -> None:
    loopback_llm.script(Reply(status=429, error_message="slow down"))
    response = backend(backend_class, loopback_llm).complete(request())
    assert response.text == "hello from loopback"
    assert response.retries == 1
    assert loopback_llm.count == 2


def test_retry_after_is_honoured(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM
) -> None:
    loopback_llm.script(Reply(status=429, retry_after=1))
    start = time.perf_counter()
    response = backend(backend_class, loopback_llm, backoff_s=0.001).complete(request())
    elapsed = time.perf_counter() - start
    assert response.retries == 1
    assert elapsed >= 1.0
    assert response.latency_s >= 1.0  # the whole call, retries included
    first, second = loopback_llm.requests
    assert second.time - first.time >= 0.95


def test_retry_after_is_capped_and_parsed() -> None:
    made = LiteLLMBackend("openai/x", max_backoff_s=2.0)
    assert made.retry_policy.delay(0, 30.0) == 2.0
    assert parse_retry_after({"Retry-After": "3"}) == 3.0
    assert parse_retry_after({"retry-after-ms": "250"}) == 0.25
    assert parse_retry_after({"Retry-After": "Wed, 21 Oct 2015 07:28:00 GMT"}) == 0.0  # past
    assert parse_retry_after({"Retry-After": "soon"}) is None
    assert parse_retry_after(None) is None
    policy = LiteLLMBackend("openai/x", backoff_s=1.0, max_backoff_s=5).retry_policy
    waits = [policy.delay(k, None) for k in range(5)]
    assert 1.0 <= waits[0] <= 1.1 and 2.0 <= waits[1] <= 2.2 and waits[3] == waits[4] == 5.0


def test_async_retries_share_the_logic(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM
) -> None:
    loopback_llm.script(Reply(status=503), Reply(status=429))
    response = asyncio.run(backend(backend_class, loopback_llm).acomplete(request()))
    assert response.retries == 2
    assert loopback_llm.count == 3


def test_500_beyond_max_retries_is_a_server_error(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM
) -> None:
    loopback_llm.default = Reply(status=500, error_message="boom")
    with pytest.raises(LLMServerError, match=r"HTTP 500\) after 4 tries") as caught:
        backend(backend_class, loopback_llm, max_retries=3).complete(request())
    assert loopback_llm.count == 4
    assert "boom" in str(caught.value)


def test_429_beyond_max_retries_is_a_rate_limit_error(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM
) -> None:
    loopback_llm.default = Reply(status=429)
    with pytest.raises(LLMRateLimitError, match="after 2 tries"):
        asyncio.run(backend(backend_class, loopback_llm, max_retries=1).acomplete(request()))
    assert loopback_llm.count == 2


def test_a_timeout_is_retried_then_raised(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM
) -> None:
    # answered after 30 s, 150 times timeout_s (reset() cuts it short after the test): the
    # error and the count of tries say the client gave up at its timeout; a client that
    # ignored it would get the answer, not a hang
    loopback_llm.default = Reply(delay_s=30)
    with pytest.raises(LLMTimeoutError, match=r"timeout_s=0\.2 s, after 2 tries") as caught:
        backend(backend_class, loopback_llm, timeout_s=0.2, max_retries=1).complete(request())
    assert "Raise timeout_s" in str(caught.value)
    assert loopback_llm.count == 2


def test_connection_refused_names_the_url(
    backend_class: type[LiteLLMBackend],
) -> None:
    url = closed_port_url()
    made = backend_class("m", api_base=url, api_key=CANARY, backoff_s=0.01, max_retries=1)
    with pytest.raises(LLMConnectionError, match="after 2 tries") as caught:
        made.complete(request())
    assert url in str(caught.value)
    assert "server is running" in str(caught.value)
    with pytest.raises(LLMConnectionError):
        asyncio.run(made.acomplete(request()))


@pytest.mark.parametrize("status", [401, 403])
def test_authentication_errors_fail_fast(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM, status: int
) -> None:
    loopback_llm.default = Reply(status=status, error_message="Incorrect API key provided")
    made = backend_class("m", api_base=loopback_llm.url, api_key_env="P2C_TEST_KEY")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("P2C_TEST_KEY", "sk-env-canary-456")
        with pytest.raises(LLMAuthenticationError, match="after 1 try, not retried") as caught:
            made.complete(request())
    assert loopback_llm.count == 1
    assert "P2C_TEST_KEY" in str(caught.value)
    assert "sk-env-canary-456" not in str(caught.value)
    assert loopback_llm.requests[0].headers["authorization"] == "Bearer sk-env-canary-456"


def test_authentication_error_says_which_variable_to_set(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM
) -> None:
    loopback_llm.default = Reply(status=401)
    made = backend_class("openai/gpt-4o", api_base=loopback_llm.url, max_retries=3)
    with pytest.raises(LLMAuthenticationError, match="set OPENAI_API_KEY or give api_key_env"):
        made.complete(request())
    assert loopback_llm.count == 1


def test_a_missing_key_variable_sends_nothing(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("P2C_UNSET_KEY", raising=False)
    made = backend_class("m", api_base=loopback_llm.url, api_key_env="P2C_UNSET_KEY")
    with pytest.raises(LLMAuthenticationError, match="set P2C_UNSET_KEY"):
        made.complete(request())
    assert loopback_llm.count == 0


def test_no_key_at_all_is_an_authentication_error(
    backend_class: type[LiteLLMBackend], monkeypatch: pytest.MonkeyPatch
) -> None:
    import socket

    def no_network(*args: object) -> None:
        raise AssertionError("a call without a key reached the network")

    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    monkeypatch.delenv("PROMPT2CRAFT_FORBID_NETWORK_LLM", raising=False)  # the socket guard here
    monkeypatch.setattr(socket.socket, "connect", no_network)
    made = backend_class("openai/gpt-4o", max_retries=3, backoff_s=0.01)
    started = time.perf_counter()
    with pytest.raises(LLMAuthenticationError, match="set OPENAI_API_KEY") as caught:
        made.complete(request())
    assert "nothing was sent" in str(caught.value)
    assert time.perf_counter() - started < 1.0  # found before litellm is imported or called


@pytest.mark.parametrize("status", [400, 404, 422])
def test_bad_requests_fail_fast(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM, status: int
) -> None:
    loopback_llm.default = Reply(status=status, error_message="unknown parameter 'foo'")
    with pytest.raises(LLMBadRequestError, match="Check the model name") as caught:
        backend(backend_class, loopback_llm, max_retries=3).complete(request())
    assert loopback_llm.count == 1
    assert f"HTTP {status}" in str(caught.value)
    assert "unknown parameter 'foo'" in str(caught.value)


# ----------------------------------------------------------------------------- keys


def test_the_key_never_leaks(
    backend_class: type[LiteLLMBackend],
    loopback_llm: LoopbackLLM,
    capfd: pytest.CaptureFixture[str],
    caplog: pytest.LogCaptureFixture,
) -> None:
    caplog.set_level(logging.DEBUG)
    caplog.set_level(logging.DEBUG, logger="LiteLLM")
    made = backend(backend_class, loopback_llm, max_retries=1)
    shown = [repr(made), str(made), json.dumps(made.to_config()), repr(vars(made))]
    built = llm_backends.build({"type": backend_class._type, "model": "m", "api_key": CANARY})
    shown += [repr(built), repr(vars(built)), repr(to_config(built))]
    shown += [repr(getattr(built, name, None)) for name in dir(built) if "spec" in name]

    loopback_llm.script(
        Reply(status=500, error_message=f"upstream rejected key {CANARY}"),
        Reply(text=f"echo: your key is {CANARY}"),
    )
    response = made.complete(request())  # a retried 500 (logged), then an answer echoing it
    assert response.text == "echo: your key is ***"
    shown += [response.model_dump_json(), repr(response)]

    loopback_llm.default = Reply(status=401, error_message=f"Incorrect API key provided: {CANARY}")
    for call in (made.complete, lambda r: asyncio.run(made.acomplete(r))):
        with pytest.raises(LLMAuthenticationError) as caught:
            call(request())
        error = caught.value
        shown += [str(error), repr(error), str(error.args)]
        assert error.__cause__ is None and error.__suppress_context__
        assert "***" in str(error)  # the echoed key was redacted, the rest kept

    # the loggers of litellm and its HTTP stack pass through the backend's redacting filter
    logging.getLogger("httpx").warning("provider said: bad key %s", CANARY)
    try:
        raise RuntimeError(f"traceback holding {CANARY}")
    except RuntimeError:
        logging.getLogger("LiteLLM").exception("failed")
    assert "provider said: bad key" in caplog.text  # litellm's filter or ours redacted it
    assert "RuntimeError: traceback holding" in caplog.text

    assert loopback_llm.requests[0].headers["authorization"] == f"Bearer {CANARY}"  # it was sent
    out, err = capfd.readouterr()
    shown += [out, err, caplog.text, *(record.getMessage() for record in caplog.records)]
    leaks = [text for text in shown if CANARY in text or "XYZ123" in text]
    assert not leaks, leaks


def test_redact_hides_known_keys_and_key_shaped_text() -> None:
    text = redact(
        "key sk-proj-abcdef123456 header 'Authorization: Bearer abc.def' url ?key=AIzaXYZ&x=1 "
        "api_key='hunter2hunter2' mine=my-own-secret",
        secrets=["my-own-secret"],
    )
    for secret in ("abcdef123456", "abc.def", "AIzaXYZ", "hunter2hunter2", "my-own-secret"):
        assert secret not in text, text
    assert "Authorization: Bearer ***" in text
    assert redact("sk-answer", patterns=False) == "sk-answer"


def test_the_log_filter_redacts_messages_and_tracebacks() -> None:
    import prompt2craft.llm.redact as module

    module.remember_secret("my-secret-value-1")
    record = logging.LogRecord(
        "x", logging.ERROR, __file__, 1, "key %s", ("my-secret-value-1",), None
    )
    try:
        raise RuntimeError("trace my-secret-value-1")
    except RuntimeError:
        record.exc_info = sys.exc_info()
    assert module.REDACTING_FILTER.filter(record)
    text = logging.Formatter().format(record)
    assert "my-secret-value-1" not in text
    assert "key ***" in text and "RuntimeError: trace ***" in text


# ----------------------------------------------------------------------------- the guard


@pytest.fixture
def no_litellm_calls(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Replace litellm's calls and httpx's sends by recorders: a guard refusal must never reach
    them (whichever backend makes the call)."""
    import httpx

    import prompt2craft.llm.litellm_backend as module

    litellm = module._load_litellm()
    calls: list[str] = []

    def send(*args: object, **kwargs: object) -> None:
        calls.append("send")
        raise AssertionError("the guard let a call through")

    async def asend(*args: object, **kwargs: object) -> None:
        calls.append("asend")
        raise AssertionError("the guard let a call through")

    monkeypatch.setattr(httpx.Client, "send", send)
    monkeypatch.setattr(httpx.AsyncClient, "send", asend)

    def completion(**kwargs: object) -> None:
        calls.append("completion")
        raise AssertionError("the guard let a call through")

    async def acompletion(**kwargs: object) -> None:
        calls.append("acompletion")
        raise AssertionError("the guard let a call through")

    monkeypatch.setattr(litellm, "completion", completion)
    monkeypatch.setattr(litellm, "acompletion", acompletion)
    return calls


def test_the_environment_guard_refuses_cloud_calls(
    backend_class: type[LiteLLMBackend],
    monkeypatch: pytest.MonkeyPatch,
    no_litellm_calls: list[str],
) -> None:
    monkeypatch.setenv("PROMPT2CRAFT_FORBID_NETWORK_LLM", "1")
    made = backend_class("openai/gpt-4o", api_key=CANARY)
    with pytest.raises(NetworkGuardError, match="no api_base") as caught:
        made.complete(request())
    assert "PROMPT2CRAFT_FORBID_NETWORK_LLM" in str(caught.value)
    with pytest.raises(NetworkGuardError):
        asyncio.run(made.acomplete(request()))
    remote = backend_class("m", api_base="https://llm.example.com/v1")
    with pytest.raises(NetworkGuardError, match=r"llm\.example\.com"):
        remote.complete(request())
    assert no_litellm_calls == []


def test_the_guard_allows_loopback(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PROMPT2CRAFT_FORBID_NETWORK_LLM", "1")
    assert backend(backend_class, loopback_llm).complete(request()).text == "hello from loopback"
    localhost = loopback_llm.url.replace("127.0.0.1", "localhost")
    assert backend(backend_class, loopback_llm, api_base=localhost).complete(request()).text
    assert loopback_llm.count == 2


def test_the_guard_switch_and_context(
    backend_class: type[LiteLLMBackend],
    loopback_llm: LoopbackLLM,
    monkeypatch: pytest.MonkeyPatch,
    no_litellm_calls: list[str],
) -> None:
    monkeypatch.delenv("PROMPT2CRAFT_FORBID_NETWORK_LLM", raising=False)
    cloud = backend_class("anthropic/claude-sonnet-4-5")
    local = backend(backend_class, loopback_llm)
    assert not guard.current_policy().forbidden
    guard.forbid_network_llm()
    with pytest.raises(NetworkGuardError, match="forbid_network_llm"):
        cloud.complete(request())
    guard.allow_network_llm()
    monkeypatch.setenv("PROMPT2CRAFT_FORBID_NETWORK_LLM", "1")
    assert not guard.current_policy().forbidden  # an explicit allow wins over the environment
    guard.reset_network_llm_guard()
    assert guard.current_policy().forbidden
    monkeypatch.delenv("PROMPT2CRAFT_FORBID_NETWORK_LLM")
    with (
        guard.network_llm_forbidden(allow_hosts=()),
        pytest.raises(NetworkGuardError, match=r"127\.0\.0\.1"),
    ):
        local.complete(request())  # nothing allowed, not even loopback
    assert not guard.current_policy().forbidden
    assert no_litellm_calls == []
    assert guard.host_of("http://[::1]:8000/v1") == "::1"
    assert guard.host_of("localhost:11434") == "localhost"


def test_a_non_litellm_failure_is_an_llm_error(
    loopback_llm: LoopbackLLM, monkeypatch: pytest.MonkeyPatch
) -> None:
    import prompt2craft.llm.litellm_backend as module

    litellm = module._load_litellm()

    def broken(**kwargs: object) -> None:
        raise RuntimeError(f"something odd with {CANARY}")

    monkeypatch.setattr(litellm, "completion", broken)
    with pytest.raises(LLMError, match="something odd") as caught:
        backend(LiteLLMBackend, loopback_llm).complete(request())
    assert CANARY not in str(caught.value)


def test_the_sent_seed_differs_per_attempt_and_sample(
    backend_class: type[LiteLLMBackend], loopback_llm: LoopbackLLM
) -> None:
    made = backend(backend_class, loopback_llm, send_seed=True)
    for attempt, sample in ((0, 0), (1, 0), (0, 1)):
        made.complete(request(seed=7).model_copy(update={"attempt": attempt, "sample": sample}))
    seeds = [received.body["seed"] for received in loopback_llm.requests]  # type: ignore[index]
    assert seeds[0] == 7 and len(set(seeds)) == 3
