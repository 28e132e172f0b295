"""The offline LLM backends: the template planner, replay and the scripted backend."""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys
import threading
from collections import Counter
from pathlib import Path
from typing import Any

import pytest

import prompt2craft as p2c
from prompt2craft.errors import ConfigurationError, LLMError, UnknownComponentError
from prompt2craft.llm import LLMRequest, LLMResponse, get_backend
from prompt2craft.llm.base import llm_backends
from prompt2craft.llm.offline import replay
from prompt2craft.llm.offline.planner import TemplatePlanner
from prompt2craft.llm.offline.replay import MAX_REPLAY_FILE_BYTES, ReplayBackend
from prompt2craft.llm.offline.scripted import ScriptedBackend
from prompt2craft.llm.offline.variations import SIMILAR_SIZE


def request(
    category: str | None = "truck", attempt: int = 0, sample: int = 0, seed: int | None = None
) -> LLMRequest:
    return LLMRequest(
        messages=({"role": "user", "content": "x"},),
        category=category,
        attempt=attempt,
        sample=sample,
        seed=seed,
    )


def judge(text: str, category: str) -> str:
    """The first stage the answer fails ("format", "position", "physics"), or "valid"."""
    result = p2c.parse_plan(text)
    if not result.ok:
        return "format"
    position = p2c.check_position(result.plan)
    if not position.ok:
        return "position"
    function = p2c.get_category(category).function
    result = p2c.run_function_test(function, position.assembly)
    return "valid" if result.ok else "physics"


def rebuild(spec: dict[str, Any]) -> Any:
    return llm_backends.get(spec["type"])(**{k: v for k, v in spec.items() if k != "type"})


# ------------------------------------------------------------------------------ template planner


def test_offline_planner_answers_with_a_valid_template_in_a_fence() -> None:
    backend = get_backend("offline")
    response = backend.complete(request("truck"))
    assert response.finish_reason == "stop"
    assert "```json" in response.text
    result = p2c.parse_plan(response.text)
    assert result.ok and result.plan == p2c.get_category("truck").template


def test_offline_planner_needs_a_known_category() -> None:
    backend = get_backend("offline.v1", fenced=False)
    with pytest.raises(LLMError, match="needs the request's category"):
        backend.complete(request(None))
    with pytest.raises(LLMError, match="Did you mean 'truck'"):
        backend.complete(request("trcuk"))
    with pytest.raises(LLMError, match="needs the request's category"):
        get_backend("offline", temperature=1.0).complete(request(None))


def test_temperature_zero_is_the_template_exactly() -> None:
    default, zero = TemplatePlanner(), TemplatePlanner(temperature=0)
    for name in p2c.categories.names():
        template = p2c.get_category(name).template_json()
        for planner in (default, zero):
            for attempt, seed in ((0, None), (2, 7)):
                text = planner.complete(request(name, attempt=attempt, seed=seed)).text
                assert text == f"Here is a craft plan for the {name}:\n\n```json\n{template}\n```\n"
    plain = TemplatePlanner(fenced=False).complete(request("hammer")).text
    assert plain == p2c.get_category("hammer").template_json()
    assert TemplatePlanner().variation(request("hammer")).changes == ()


@pytest.mark.parametrize("bad", [-0.1, 2.01, float("nan"), float("inf"), True, "hot", None])
def test_temperature_out_of_range_is_refused(bad: Any) -> None:
    with pytest.raises(ConfigurationError, match="temperature"):
        TemplatePlanner(temperature=bad)


def test_planner_says_plainly_it_is_not_an_llm() -> None:
    planner = TemplatePlanner(temperature=0.7)
    for text in (planner.describe(), repr(planner), TemplatePlanner.__doc__ or ""):
        assert "offline template planner, not an llm" in " ".join(text.split()).lower()
    assert "temperature 0.7" in planner.describe()
    assert llm_backends.entry("offline.v1").summary.startswith("offline template planner")
    model = planner.complete(request("table")).model
    assert model.startswith("offline-template-planner") and "0.7" in model
    assert "temperature 0" in TemplatePlanner().complete(request("table")).model


def test_variations_are_seeded_by_the_request_only() -> None:
    first, second = TemplatePlanner(temperature=0.8), TemplatePlanner(temperature=0.8)
    template = p2c.get_category("chair").template_json()
    requests = [
        request("chair", attempt=a, sample=s, seed=seed)
        for a, s, seed in [
            (0, 0, 1),
            (1, 0, 1),
            (2, 0, 1),
            (0, 1, 1),
            (0, 2, 1),
            (0, 0, 2),
            (0, 0, None),
        ]
    ]
    texts = [first.variation(r).plan_json for r in requests]
    assert texts == [second.variation(r).plan_json for r in requests]  # same request, same answer
    assert len(set(texts)) == len(texts)  # attempts, samples and seeds differ
    assert template not in texts  # at t > 0 every answer varies the template
    assert all(first.variation(r).changes for r in requests)
    # the category is part of the seed too: the same seed varies each category its own way
    assert first.complete(requests[0]).text == second.complete(requests[0]).text


def test_variations_do_not_depend_on_the_process_hash_seed() -> None:
    code = (
        "from prompt2craft.llm.offline.planner import TemplatePlanner\n"
        "from prompt2craft.llm import LLMRequest\n"
        "r = LLMRequest(messages=({'role': 'user', 'content': 'x'},), category='bus', "
        "attempt=1, sample=2, seed=3)\n"
        "print(TemplatePlanner(temperature=1.2).complete(r).text)\n"
    )
    here = TemplatePlanner(temperature=1.2).complete(request("bus", 1, 2, 3)).text
    for hash_seed in ("1", "12345"):
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
        ).stdout
        assert out == here + "\n"


@pytest.mark.parametrize("category", ["hammer", "table", "truck", "skateboard"])
def test_variations_at_t08_mix_failing_and_passing_answers(category: str) -> None:
    planner = TemplatePlanner(temperature=0.8)
    stages = Counter(
        judge(planner.complete(request(category, seed=seed)).text, category) for seed in range(12)
    )
    assert stages["valid"] >= 1, stages
    assert sum(stages.values()) - stages["valid"] >= 1, stages


def test_variations_fail_every_stage_somewhere() -> None:
    planner = TemplatePlanner(temperature=1.0)
    stages = Counter(
        judge(planner.complete(request(category, seed=seed)).text, category)
        for category in ("truck", "bus")
        for seed in range(10)
    )
    assert {"format", "position", "physics", "valid"} <= set(stages), stages


def test_variations_swap_similar_objects_of_the_same_kind() -> None:
    scene = p2c.default_scene()
    planner = TemplatePlanner(temperature=2.0)
    swaps = 0
    for seed in range(20):
        variation = planner.variation(request("truck", seed=seed))
        for change in variation.changes:
            if change.startswith("swapped "):
                old, new = change.split()[1], change.split()[3]
                swaps += 1
                assert scene[old].shape == scene[new].shape
                for a, b in zip(
                    sorted(scene[old].dimensions), sorted(scene[new].dimensions), strict=True
                ):
                    assert abs(a - b) / max(a, b) <= SIMILAR_SIZE
    assert swaps >= 5
    text = TemplatePlanner(temperature=1.0, fenced=True).complete(request("truck", seed=4)).text
    assert text.count("```json") == 1 and not text.startswith("[")


# ----------------------------------------------------------------------------------- replay


def test_replay_returns_answers_in_order_then_raises() -> None:
    backend = get_backend("replay", responses=["first", "second"])
    assert [backend.complete(request()).text for _ in range(2)] == ["first", "second"]
    with pytest.raises(LLMError, match="all were used"):
        backend.complete(request())
    cycling = get_backend("replay", responses=["a"], cycle=True)
    assert [cycling.complete(request()).text for _ in range(3)] == ["a", "a", "a"]


def test_replay_from_file_and_folder(tmp_path: Path) -> None:
    (tmp_path / "answers.json").write_text(json.dumps(["one", "two"]))
    assert get_backend("replay", path=tmp_path / "answers.json").complete(request()).text == "one"
    folder = tmp_path / "folder"
    folder.mkdir()
    (folder / "2.md").write_text("later")
    (folder / "1.txt").write_text("sooner")
    (folder / "notes.json").write_text("not an answer")
    assert get_backend("replay", path=folder).complete(request()).text == "sooner"
    assert get_backend("replay", path=folder / "2.md").responses == ["later"]
    with pytest.raises(ConfigurationError, match="exactly one of"):
        get_backend("replay")
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ConfigurationError, match="JSON list"):
        get_backend("replay", path=tmp_path / "bad.json")
    (tmp_path / "broken.json").write_text("[1,")
    with pytest.raises(ConfigurationError, match=r"broken.json"):
        get_backend("replay", path=tmp_path / "broken.json")
    with pytest.raises(ConfigurationError, match=r"missing.json"):
        get_backend("replay", path=tmp_path / "missing.json")


def test_replay_answers_may_be_objects_with_a_finish_reason(tmp_path: Path) -> None:
    answers = ["plain", {"text": "cut off", "finish_reason": "length"}, {"text": "t"}]
    (tmp_path / "a.json").write_text(json.dumps(answers))
    backend = ReplayBackend(path=tmp_path / "a.json")
    got = [backend.complete(request()) for _ in range(3)]
    assert [(r.text, r.finish_reason) for r in got] == [
        ("plain", "stop"),
        ("cut off", "length"),
        ("t", "stop"),
    ]
    assert ReplayBackend(answers).complete(request()).text == "plain"
    for bad, message in [
        ([3], "answer 0.*int"),
        ([{"text": "x", "model": "m"}], "unknown key"),
        ([{"text": 1}], "'text' must be a string"),
        ([{"text": "x", "finish_reason": "done"}], "finish_reason 'done'"),
    ]:
        (tmp_path / "bad.json").write_text(json.dumps(bad))
        with pytest.raises(ConfigurationError, match=message) as error:
            ReplayBackend(path=tmp_path / "bad.json")
        assert "bad.json" in str(error.value)
    with pytest.raises(ConfigurationError, match="list of answers"):
        ReplayBackend("one string")  # type: ignore[arg-type]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs os.mkfifo")
def test_replay_refuses_a_fifo_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "answers.json"
    os.mkfifo(fifo)
    folder = tmp_path / "folder"
    folder.mkdir()
    os.mkfifo(folder / "1.txt")
    for path, fifo_path in ((fifo, fifo), (folder, folder / "1.txt")):
        errors: list[BaseException] = []

        def load(path: Path = path, errors: list[BaseException] = errors) -> None:
            try:
                ReplayBackend(path=path)
            except BaseException as error:  # collected for the assertion below
                errors.append(error)

        worker = threading.Thread(target=load, daemon=True)
        worker.start()
        worker.join(timeout=60)  # a hang guard only: refusing the FIFO takes milliseconds
        if worker.is_alive():  # unblock the reader so that the test can end, then fail
            with open(fifo_path, "w") as writer:
                writer.write("[]")
            pytest.fail(f"reading {path} blocked on a FIFO")
        assert len(errors) == 1 and isinstance(errors[0], ConfigurationError), errors
        message = str(errors[0])
        assert fifo_path.name in message and "not a regular file" in message
        assert "regular files" in message  # says what is allowed


def test_replay_refuses_a_too_large_file_before_reading_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    big = tmp_path / "big.json"
    with open(big, "wb") as file:
        file.truncate(MAX_REPLAY_FILE_BYTES + 1)  # sparse: no disk, no time
    reads: list[int] = []
    real_read = os.read
    monkeypatch.setattr(os, "read", lambda fd, n: reads.append(n) or real_read(fd, n))
    with pytest.raises(ConfigurationError, match=r"big.json.*over the limit"):
        ReplayBackend(path=big)
    assert reads == []
    monkeypatch.undo()
    monkeypatch.setattr(replay, "MAX_REPLAY_FILE_BYTES", 10)
    (tmp_path / "f").mkdir()
    (tmp_path / "f" / "1.txt").write_text("x" * 11)
    with pytest.raises(ConfigurationError, match=r"1.txt.*11 bytes"):
        ReplayBackend(path=tmp_path / "f")


def test_replay_by_attempt_replays_the_same_sequence_in_every_chain() -> None:
    backend = ReplayBackend(["first try", "second try"], by_attempt=True)
    got = [backend.complete(request(attempt=a, sample=s)).text for s in range(3) for a in (0, 1)]
    assert got == ["first try", "second try"] * 3
    with pytest.raises(LLMError, match="attempt 2"):
        backend.complete(request(attempt=2))
    cycling = ReplayBackend(["a", "b"], by_attempt=True, cycle=True)
    assert cycling.complete(request(attempt=3)).text == "b"


def test_replay_is_thread_safe() -> None:
    backend = ReplayBackend([str(i) for i in range(7)], cycle=True)
    seen: list[str] = []
    lock = threading.Lock()

    def work() -> None:
        for _ in range(70):
            text = backend.complete(request()).text
            with lock:
                seen.append(text)

    threads = [threading.Thread(target=work) for _ in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert backend.calls == 560
    assert Counter(seen) == {str(i): 80 for i in range(7)}


# --------------------------------------------------------------------------------- scripted


def test_scripted_backend_calls_a_sync_function_and_records_requests() -> None:
    def script(req: LLMRequest) -> str:
        return "broken" if req.attempt == 0 else p2c.get_category(req.category).template_json()

    backend = get_backend("scripted", script=script)
    assert isinstance(backend, ScriptedBackend)
    assert backend.complete(request("hammer")).text == "broken"
    answer = backend.complete(request("hammer", attempt=1))
    assert p2c.parse_plan(answer.text).ok and answer.model == "scripted"
    assert [r.attempt for r in backend.requests] == [0, 1]
    assert asyncio.run(backend.acomplete(request("hammer", attempt=2))).text.startswith("[")
    assert len(backend.requests) == 3


def test_scripted_backend_awaits_an_async_function() -> None:
    async def script(req: LLMRequest) -> LLMResponse:
        await asyncio.sleep(0)
        return LLMResponse(text=f"attempt {req.attempt}", finish_reason="length", model="fake")

    backend = ScriptedBackend(script)
    assert asyncio.run(backend.acomplete(request(attempt=1))).text == "attempt 1"
    response = backend.complete(request(attempt=2))  # no loop running: asyncio.run
    assert (response.text, response.finish_reason, response.model) == (
        "attempt 2",
        "length",
        "fake",
    )

    async def inside_a_loop() -> None:
        with pytest.raises(LLMError, match="acomplete"):
            backend.complete(request())

    asyncio.run(inside_a_loop())
    assert len(backend.requests) == 3


def test_scripted_backend_list_is_consumed_in_order() -> None:
    backend = ScriptedBackend(["one", LLMResponse(text="two", finish_reason="length")])
    assert backend.complete(request()).text == "one"
    assert asyncio.run(backend.acomplete(request())).finish_reason == "length"
    with pytest.raises(LLMError, match="all were used"):
        backend.complete(request())
    assert len(backend.requests) == 3
    assert [ScriptedBackend(["x"], cycle=True).complete(request()).text for _ in range(2)] == [
        "x",
        "x",
    ]
    with pytest.raises(ConfigurationError, match=r"answers\[1\] is int"):
        ScriptedBackend(["ok", 3])  # type: ignore[list-item]
    with pytest.raises(ConfigurationError, match="callable"):
        ScriptedBackend("just a string")  # type: ignore[arg-type]


def test_scripted_backend_refuses_a_bad_return_value() -> None:
    backend = ScriptedBackend(lambda req: {"text": "a dict"})  # type: ignore[arg-type,return-value]
    with pytest.raises(LLMError, match=r"returned dict.*str.*LLMResponse"):
        backend.complete(request())

    async def returns_none(req: LLMRequest) -> None:
        return None

    with pytest.raises(LLMError, match="returned NoneType"):
        asyncio.run(ScriptedBackend(returns_none).acomplete(request()))  # type: ignore[arg-type]


def test_scripted_backend_records_requests_from_threads() -> None:
    backend = ScriptedBackend(lambda req: str(req.sample))
    threads = [
        threading.Thread(
            target=lambda s=s: [backend.complete(request(sample=s)) for _ in range(50)]
        )
        for s in range(8)
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert Counter(r.sample for r in backend.requests) == {s: 50 for s in range(8)}


# ---------------------------------------------------------------------------------- configs


def test_to_config_round_trips(tmp_path: Path) -> None:
    (tmp_path / "answers.json").write_text(
        json.dumps(["x", {"text": "y", "finish_reason": "length"}])
    )
    backends = [
        TemplatePlanner(),
        TemplatePlanner(temperature=0.7, fenced=False),
        ReplayBackend(["a", {"text": "b", "finish_reason": "length"}], cycle=True),
        ReplayBackend(path=tmp_path / "answers.json", by_attempt=True),
    ]
    assert backends[0].to_config() == {"type": "offline.v1"}
    assert backends[1].to_config() == {"type": "offline.v1", "fenced": False, "temperature": 0.7}
    assert backends[3].to_config() == {
        "type": "replay.v1",
        "path": str(tmp_path / "answers.json"),
        "by_attempt": True,
    }
    for backend in backends:
        spec = backend.to_config()
        assert json.loads(json.dumps(spec)) == spec
        again = rebuild(spec)
        assert type(again) is type(backend) and again.to_config() == spec
        for attempt in range(2):
            req = request("bus", attempt=attempt, seed=5)
            assert again.complete(req) == backend.complete(req)
    with pytest.raises(ConfigurationError, match="cannot be written to a config file"):
        ScriptedBackend(["x"]).to_config()


def test_unknown_backend_lists_the_registered_ones() -> None:
    with pytest.raises(UnknownComponentError) as error:
        get_backend("gpt")
    for name in ("offline.v1", "replay.v1", "scripted.v1"):
        assert name in str(error.value)


def test_live_backend_objects_pass_through() -> None:
    backend = get_backend("offline")
    assert get_backend(backend) is backend
    for backend in (TemplatePlanner(), ReplayBackend(["a"])):
        assert asyncio.run(backend.acomplete(request())).text
