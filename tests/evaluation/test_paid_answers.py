"""Nothing paid is lost: every LLM answer is logged the moment it arrives, before judging, so a
sweep killed while judging asks none of its answered requests again on resume."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from loopback_llm import (
    LoopbackLLM,
    Received,
    Reply,
    loopback_llm_fixture,
    loopback_server_fixture,
)
from sweeps import make_manifest

import prompt2craft as p2c
from prompt2craft.evaluation.report import report
from prompt2craft.evaluation.runlog import read_records

__all__ = ["loopback_llm_fixture", "loopback_server_fixture"]

CATEGORIES = ("bookshelf", "chair", "hammer", "table")
HELD = "table"  # the server holds this image's first request until the sweep was killed
GUARD_S = 60.0  # hang guards only: no verdict depends on the machine's speed

# A format validator that fails every plan, once the gate file exists: judging waits for the
# test, so answers that arrived wait for their judging as long as the test says.
PLUGIN = '''
import os
import time

import prompt2craft as p2c


class Gate(p2c.Validator):
    """Fails every plan (so judging ends before physics: fast), once $P2C_TEST_GATE exists."""

    stage = "format"

    def check(self, context):
        deadline = time.monotonic() + 60
        while not os.path.exists(os.environ["P2C_TEST_GATE"]) and time.monotonic() < deadline:
            time.sleep(0.01)
        failure = p2c.Failure(code="format.gated", message="the test fails every plan")
        return p2c.StageReport(stage="format", failures=(failure,))


p2c.validators.register("test.gate.v1", Gate)
'''

# ``python -m prompt2craft`` with the gate registered first (a plugin without an entry point)
WRAPPER = """
import runpy
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import gate_plugin  # noqa: F401,E402

sys.argv[0] = "prompt2craft"
runpy.run_module("prompt2craft", run_name="__main__")
"""


def messages_of(received: Received) -> str:
    return json.dumps((received.body or {}).get("messages", []), sort_keys=True)


def category_of(received: Received) -> str:
    found = re.search(r"Design a craft assembly of an? (\w+)", messages_of(received))
    assert found is not None and found.group(1) in CATEGORIES
    return found.group(1)


@pytest.fixture(name="gate_plugin")
def gate_plugin_fixture(tmp_path: Path) -> Iterator[Path]:
    """The gate validator's module in ``tmp_path``, registered in this process too."""
    import importlib.util

    path = tmp_path / "gate_plugin.py"
    path.write_text(PLUGIN)
    spec = importlib.util.spec_from_file_location("gate_plugin", path)
    assert spec is not None and spec.loader is not None
    spec.loader.exec_module(importlib.util.module_from_spec(spec))
    try:
        yield path
    finally:
        p2c.validators.unregister("test.gate.v1")


def test_answers_that_arrived_before_their_judging_are_never_asked_again(
    tmp_path: Path, loopback_llm: LoopbackLLM, gate_plugin: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    held = threading.Event()  # set: the held image's request is answered too

    def answer(received: Received) -> Reply:
        category = category_of(received)
        if category == HELD and not held.is_set():
            held.wait(GUARD_S)  # the killed sweep never gets this answer
        text = p2c.get_category(category).template_json()
        return Reply(text=text, model="gpt-4o-2024-08-06")

    loopback_llm.responder = answer
    (tmp_path / "run_p2c.py").write_text(WRAPPER)
    manifest = make_manifest(tmp_path, categories=CATEGORIES)
    config = tmp_path / "loopback.toml"
    backend = {
        "type": "litellm",
        "model": "openai/gpt-4o-2024-08-06",
        "api_base": loopback_llm.url,
        "api_key_env": "LOOPBACK_KEY",
    }
    p2c.Pipeline(backend).save_config(config)
    text = config.read_text()
    assert "validators = [" in text
    config.write_text(text.replace("validators = [", 'validators = [{type = "test.gate.v1"}, '))
    gate = tmp_path / "gate"
    env = {
        **os.environ,
        "PROMPT2CRAFT_FORBID_NETWORK_LLM": "1",
        "LOOPBACK_KEY": "sk-canary-PAID-1",
        "P2C_TEST_GATE": str(gate),
    }
    command = [sys.executable, str(tmp_path / "run_p2c.py"), "evaluate", str(manifest)]
    options = ["--config", str(config), "--executor", "thread", "--quiet"]
    options += ["--strategy", "none", "--strategy", "feedback", "--concurrency", "8"]

    # the reference: uninterrupted, the gate open (in this process: one import of litellm less)
    gate.touch()
    held.set()
    reference = tmp_path / "reference"
    for name in ("PROMPT2CRAFT_FORBID_NETWORK_LLM", "LOOPBACK_KEY", "P2C_TEST_GATE"):
        monkeypatch.setenv(name, env[name])
    p2c.evaluate(
        manifest,
        out=reference,
        config=config,
        strategies=["none", "feedback"],
        executor="thread",
        concurrency=8,
        progress=False,
    )
    total = loopback_llm.count
    assert total == sum(r["type"] == "answer" for r in read_records(reference))
    assert total >= len(CATEGORIES)

    # the killed sweep: three answers arrive, their judging waits at the gate, one is held
    gate.unlink()
    held.clear()
    loopback_llm.reset()
    loopback_llm.responder = answer
    run = tmp_path / "run"
    log = run / "run.jsonl"
    process = subprocess.Popen(
        [*command, "--out", str(run), *options], env=env, stdout=subprocess.DEVNULL
    )

    def answers() -> int:
        return log.read_bytes().count(b'"type":"answer"') if log.exists() else 0

    deadline = time.monotonic() + GUARD_S
    while time.monotonic() < deadline and process.poll() is None:
        if answers() >= len(CATEGORIES) - 1 and loopback_llm.count >= len(CATEGORIES):
            break
        time.sleep(0.01)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert process.returncode == -signal.SIGKILL  # killed mid-sweep, not finished
    killed = read_records(run)
    logged = [r for r in killed if r["type"] == "answer"]
    assert len(logged) == len(CATEGORIES) - 1  # every answer that arrived
    assert not [r for r in killed if r["type"] in ("attempt", "trial")]  # none was judged
    assert all(r["response"]["text"] and r["response"]["cost_usd"] for r in logged)
    asked = list(loopback_llm.requests)
    assert len(asked) == len(CATEGORIES)  # the held one too (never answered)
    answered = {messages_of(r) for r in asked if category_of(r) != HELD}

    # the resume: the logged answers are judged again, only the held request is asked again
    gate.touch()
    held.set()
    loopback_llm.reset()
    loopback_llm.responder = answer
    done = subprocess.run(
        [*command, "--out", str(run), *options], env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    resumed = [messages_of(r) for r in loopback_llm.requests]
    assert not answered & set(resumed)  # no answer paid for twice
    assert len(resumed) == total - len(answered)  # everything else asked once
    assert f"{len(resumed)} requests" in done.stdout
    # every request answered exactly once over both runs
    records = read_records(run)
    answer_keys = [r["key"] for r in records if r["type"] == "answer"]
    assert len(answer_keys) == len(set(answer_keys)) == total
    # the outcome is the uninterrupted run's
    outcome = {r["key"]: (r["status"], r["attempts"]) for r in records if r["type"] == "trial"}
    expected = {
        r["key"]: (r["status"], r["attempts"])
        for r in read_records(reference)
        if r["type"] == "trial"
    }
    assert outcome == expected
    assert report(run).table1.equals(report(reference).table1)
    assert "sk-canary" not in log.read_text()


def test_a_logged_answer_is_judged_again_in_process_without_a_request(tmp_path: Path) -> None:
    """An ``answer`` record without its ``attempt`` (the judging was killed) is judged on
    resume: the offline sweep's answers, its attempts cut off the log, give the same trials."""
    from prompt2craft.evaluation.sweep import sweep

    manifest = make_manifest(tmp_path, categories=CATEGORIES)
    pipes = [p2c.Pipeline({"type": "offline", "temperature": 0.8}).replace(strategy="resample")]
    run = tmp_path / "run"
    first = sweep(pipes, manifest, out=run, executor="thread")
    records = read_records(run)
    assert sum(r["type"] == "answer" for r in records) == first.requested
    assert first.answers == first.requested and first.unknown_cost == first.requested
    kept = [r for r in records if r["type"] in ("sweep", "session", "answer")]
    log = run / "run.jsonl"
    log.write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in kept))
    again = sweep(pipes, manifest, out=run, executor="thread")
    assert again.requested == 0 and again.reused == first.requested
    assert again.ok == first.ok
    trials = [r for r in read_records(run) if r["type"] == "trial"]
    assert {(t["key"], t["status"]) for t in trials} == {
        (t["key"], t["status"]) for t in records if t["type"] == "trial"
    }


@pytest.mark.parametrize("kind", ["answer"])
def test_the_report_ignores_answer_records(tmp_path: Path, kind: str) -> None:
    from prompt2craft.evaluation.sweep import sweep

    manifest = make_manifest(tmp_path, categories=CATEGORIES[:2])
    pipes = [p2c.Pipeline({"type": "offline"}).replace(strategy="none")]
    run = tmp_path / "run"
    sweep(pipes, manifest, out=run, executor="thread")
    with_answers = report(run).table1
    records = [r for r in read_records(run) if r["type"] != kind]
    bare = tmp_path / "bare"
    bare.mkdir()
    (bare / "run.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    assert report(bare).table1.equals(with_answers)


class _Slow:
    """Chain 1 answers the template at once; the other chains' requests are sent, then answer
    only once the trial is over (its record is in the run log: chain 1 won, the others were
    cancelled), so they are in flight when their chains are dropped."""

    log: Path = Path()
    sent: list[int] = []  # noqa: RUF012 - shared by the test and the backend

    def __init__(self, **_: object) -> None:
        pass

    async def acomplete(self, request: p2c.LLMRequest) -> p2c.LLMResponse:
        import asyncio

        type(self).sent.append(request.sample)
        if request.sample != 1:
            deadline = time.monotonic() + GUARD_S
            while time.monotonic() < deadline and '"type":"trial"' not in _text(type(self).log):
                await asyncio.sleep(0.005)
            return p2c.LLMResponse(text="[]", cost_usd=0.25)
        return p2c.LLMResponse(text=p2c.get_category("hammer").template_json(), cost_usd=0.25)

    def complete(self, request: p2c.LLMRequest) -> p2c.LLMResponse:
        raise NotImplementedError


def test_an_answer_sent_for_a_chain_that_lost_is_kept_and_counted(tmp_path: Path) -> None:
    """select="first": once a chain wins the others are cancelled; a request already sent is
    paid for, so its answer is still logged and counted (requests, spend), never dropped."""
    p2c.llm_backends.register("test_paid.slow.v1", _Slow)
    _Slow.sent.clear()
    run = tmp_path / "run"
    _Slow.log = run / "run.jsonl"
    try:
        pipe = p2c.Pipeline({"type": "test_paid.slow"}, strategy="none", samples=3,
                            select="first", concurrency=3)  # fmt: skip
        done = p2c.sweep(pipe, make_manifest(tmp_path, categories=("hammer",)), out=run,
                         executor="thread")  # fmt: skip
    finally:
        p2c.llm_backends.unregister("test_paid.slow.v1")
    assert done.ok == 1 and sorted(_Slow.sent) == [0, 1, 2]
    answers = [r for r in read_records(run) if r["type"] == "answer"]
    assert sorted(r["key"].split(":")[2] for r in answers) == ["0", "1", "2"]
    assert done.requested == 3 and done.spent_usd == pytest.approx(0.75)


def _text(path: Path) -> str:
    try:
        return path.read_text("utf-8")
    except FileNotFoundError:
        return ""
