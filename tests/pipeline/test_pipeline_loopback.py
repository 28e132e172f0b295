"""The Pipeline over real HTTP: litellm to a loopback OpenAI-compatible server started here.

Each strategy makes exactly the paper's requests with scripted answers (broken, then valid); the
feedback re-prompt carries the previous answer and the failure, resample does not; a 401 exits 3;
a canary API key appears in no output, result or written file; the cache hits on a rerun.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from loopback_llm import LoopbackLLM, Reply, loopback_llm_fixture, loopback_server_fixture
from paths import REPO

import prompt2craft as p2c
from prompt2craft.cli import main

__all__ = ["loopback_llm_fixture", "loopback_server_fixture"]  # the fixtures, used by name

CANARY = "sk-canary-PIPELINE-7f3a9c"
IMAGE = REPO / "examples" / "images" / "bus.png"
BROKEN = REPO / "examples" / "responses" / "hammer_broken.md"


@pytest.fixture(autouse=True)
def _only_loopback(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PROMPT2CRAFT_FORBID_NETWORK_LLM", "1")
    monkeypatch.setenv("LOOPBACK_KEY", CANARY)


def backend(server: LoopbackLLM, **options: object) -> dict[str, object]:
    return {
        "type": "litellm",
        "model": "openai/loopback-model",
        "api_base": server.url,
        "api_key_env": "LOOPBACK_KEY",
        "backoff_s": 0.01,
        **options,
    }


def broken() -> str:
    return BROKEN.read_text(encoding="utf-8")


def stuck_bus() -> str:
    parts = json.loads(p2c.get_category("bus").template_json())
    for part in parts:
        for connection in part["Connections"]:
            connection["type"] = "FIXED"
    return json.dumps(parts)


def valid() -> str:
    return f"Here is the bus:\n```json\n{p2c.get_category('bus').template_json()}\n```"


def messages_of(server: LoopbackLLM, index: int) -> list[dict[str, object]]:
    body = server.requests[index].body
    assert isinstance(body, dict)
    return body["messages"]  # type: ignore[no-any-return]


@pytest.mark.parametrize(
    ("strategy", "script", "requests", "ok"),
    [
        ("none", ["broken"], 1, False),
        ("resample", ["broken", "broken", "valid"], 3, True),
        ("resample", ["broken", "broken", "broken"], 3, False),
        ("feedback-presim", ["broken", "valid"], 2, True),
        ("feedback-presim", ["broken", "broken"], 2, False),
        ("feedback-presim", ["stuck"], 1, False),
        ("feedback", ["broken", "stuck", "valid"], 3, True),
        ("feedback", ["stuck", "valid"], 2, True),
        ("feedback", ["broken", "broken"], 2, False),
    ],
)
def test_each_strategy_over_http_makes_the_papers_requests(
    loopback_llm: LoopbackLLM, strategy: str, script: list[str], requests: int, ok: bool
) -> None:
    texts = {"broken": broken(), "stuck": stuck_bus(), "valid": valid()}
    loopback_llm.script(*(Reply(text=texts[name]) for name in script))
    loopback_llm.default = Reply(text=valid())  # an extra request would pass: counts must hold
    result = p2c.Pipeline(backend(loopback_llm), strategy=strategy).run("bus", image=IMAGE)
    assert loopback_llm.count == requests == result.requests
    assert result.ok is ok


def test_the_image_arrives_as_a_data_url(loopback_llm: LoopbackLLM) -> None:
    loopback_llm.script(Reply(text=valid()))
    p2c.Pipeline(backend(loopback_llm), strategy="none").run("bus", image=IMAGE)
    user = messages_of(loopback_llm, 0)[1]
    parts = user["content"]
    assert isinstance(parts, list)
    url = parts[1]["image_url"]["url"]
    assert url.startswith("data:image/png;base64,") and len(url) > 1000


def test_feedback_carries_the_answer_and_the_failure_resample_does_not(
    loopback_llm: LoopbackLLM,
) -> None:
    loopback_llm.script(Reply(text=broken()), Reply(text=valid()))
    result = p2c.Pipeline(backend(loopback_llm), strategy="feedback").run("bus")
    first, second = messages_of(loopback_llm, 0), messages_of(loopback_llm, 1)
    assert second[: len(first)] == first
    assert second[len(first)] == {"role": "assistant", "content": broken()}
    feedback = json.dumps(second[-1])
    for failure in result.attempts[0].verdict.failures:
        assert failure.code in feedback
    loopback_llm.reset()
    loopback_llm.script(Reply(text=broken()), Reply(text=valid()))
    p2c.Pipeline(backend(loopback_llm), strategy="resample").run("bus")
    assert messages_of(loopback_llm, 1) == messages_of(loopback_llm, 0)


def test_truncation_over_http_is_re_prompted(loopback_llm: LoopbackLLM) -> None:
    loopback_llm.script(Reply(text="", finish_reason="length"), Reply(text=valid()))
    result = p2c.Pipeline(backend(loopback_llm), strategy="feedback").run("bus")
    assert result.attempts[0].verdict.codes == ["llm.truncated"]
    assert result.ok and loopback_llm.count == 2


def test_retries_are_bounded_and_then_exit_3(
    loopback_llm: LoopbackLLM, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    loopback_llm.default = Reply(status=500)
    config = _fast_retry_config(tmp_path, loopback_llm)
    code = main(["generate", "--category", "bus", "--config", str(config),
                 "--out", str(tmp_path / "o")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 3 and "Traceback" not in err
    assert loopback_llm.count == 3  # max_retries=2: one call and two retries


def _fast_retry_config(tmp_path: Path, server: LoopbackLLM) -> Path:
    config = tmp_path / "fast.toml"
    config.write_text(
        "[backend]\n"
        'type = "litellm"\n'
        'model = "openai/loopback-model"\n'
        f'api_base = "{server.url}"\n'
        'api_key_env = "LOOPBACK_KEY"\n'
        "max_retries = 2\n"
        "backoff_s = 0.01\n",
        encoding="utf-8",
    )
    return config


def test_401_fails_fast_with_exit_3_and_the_key_leaks_nowhere(
    loopback_llm: LoopbackLLM, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    loopback_llm.default = Reply(status=401, error_message=f"Incorrect API key provided: {CANARY}")
    code = main(["generate", "--category", "bus", "--llm", "openai/loopback-model",
                 "--api-base", loopback_llm.url, "--api-key-env", "LOOPBACK_KEY",
                 "--out", str(tmp_path / "o")])  # fmt: skip
    out, err = capsys.readouterr()
    assert code == 3 and loopback_llm.count == 1
    assert "Traceback" not in err and CANARY not in out + err
    assert loopback_llm.requests[0].headers["authorization"] == f"Bearer {CANARY}"


def test_the_canary_key_is_in_no_result_or_file(
    loopback_llm: LoopbackLLM, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    loopback_llm.script(Reply(text=broken()), Reply(text=valid()))
    spec = {**backend(loopback_llm), "api_key": CANARY}
    del spec["api_key_env"]
    pipe = p2c.Pipeline(spec, strategy="feedback", cache=tmp_path / "cache")
    result = pipe.run("bus")
    result.save(tmp_path / "out")
    pipe.save_config(tmp_path / "pipe.toml")
    assert CANARY not in repr(pipe) + str(result) + repr(result) + result.model_dump_json()
    assert CANARY not in json.dumps(pipe.to_config())
    for file in tmp_path.rglob("*"):
        if file.is_file():
            assert CANARY.encode() not in file.read_bytes(), file
    out, err = capsys.readouterr()
    assert CANARY not in out + err


def test_the_cache_hits_on_a_rerun_over_http(loopback_llm: LoopbackLLM, tmp_path: Path) -> None:
    loopback_llm.default = Reply(text=broken())
    pipe = p2c.Pipeline(backend(loopback_llm), strategy="resample", cache=tmp_path / "c")
    first = pipe.run("bus")
    assert loopback_llm.count == 3 and not any(a.response.cached for a in first.attempts)
    again = pipe.run("bus")
    assert loopback_llm.count == 3 and all(a.response.cached for a in again.attempts)
    other_seed = pipe.run("bus", seed=1)
    assert loopback_llm.count == 6 and not any(a.response.cached for a in other_seed.attempts)


def test_best_of_n_over_http_is_concurrent(loopback_llm: LoopbackLLM) -> None:
    # each answer is held until all four requests are in flight at once (not timed)
    loopback_llm.default = Reply(text=broken(), hold_until_in_flight=4)
    result = p2c.Pipeline(backend(loopback_llm), strategy="none", samples=4).run("bus")
    assert result.requests == 4 and loopback_llm.max_in_flight == 4
