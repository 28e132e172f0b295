"""One chain (issue 17, item 1): Pipeline and sweep run the same attempt loop.

The sweep honours the Pipeline's ``samples`` (best of N per trial) and ``select``, its cache and
function versions; ``draws`` are the sweep's independent draws per image (``samples=`` is
refused with a clear error); repair is an explicit strategy step validated when the strategy is
built. Requests are counted with offline backends: no timing, every repair search bounded by a
count of candidates.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest
from plans import COUNTED, broken_format, template
from sweeps import IMAGES, make_manifest

import prompt2craft as p2c
from prompt2craft.errors import ConfigurationError
from prompt2craft.evaluation.dataset import load_dataset
from prompt2craft.evaluation.runlog import read_records
from prompt2craft.evaluation.sweep import evaluate, sweep, trial_seed
from prompt2craft.llm.base import llm_backends
from prompt2craft.model.exchange import LLMRequest, LLMResponse
from prompt2craft.model.verdict import Verdict
from prompt2craft.pipeline.strategies import RepairOptions, build_strategy, repair_step

OFFLINE = {"type": "offline", "temperature": 0.8}
REPAIR = {"type": "repair", "then": "resample", **COUNTED}

SEEN: list[LLMRequest] = []
_LOCK = threading.Lock()


class BySample:
    """Passes (the category's template) for the samples in ``good``, else a broken answer;
    every request is kept in ``SEEN``. Registered, so a sweep can log its spec."""

    def __init__(self, *, good: Sequence[int] = ()) -> None:
        self.good = list(good)

    def complete(self, request: LLMRequest) -> LLMResponse:
        with _LOCK:
            SEEN.append(request)
        ok = request.sample in self.good
        return LLMResponse(text=template(request.category or "") if ok else broken_format())


class Twice:
    """A third-party strategy: only ``next_prompt``, not a ``Strategy`` subclass."""

    def next_prompt(self, history: Any) -> Any:
        return history[-1].prompt.again() if len(history) < 2 else None


@pytest.fixture(autouse=True)
def registered() -> Iterator[None]:
    SEEN.clear()
    llm_backends.register("test_chain.by_sample.v1", BySample)
    p2c.strategies.register("test_chain.twice.v1", Twice)
    try:
        yield
    finally:
        llm_backends.unregister("test_chain.by_sample.v1")
        p2c.strategies.unregister("test_chain.twice.v1")


def one_image(folder: Path, category: str = "hammer") -> Path:
    return make_manifest(folder, categories=(category,))


def trials(run: Path) -> list[dict[str, Any]]:
    return [r for r in read_records(run) if r["type"] == "trial"]


def request_sample(key: str) -> int:
    """The request's sample index in an attempt key (group:image:sample:attempt:digest)."""
    return int(key.split(":")[2])


# ------------------------------------------------------------------------------- the strategy


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"max_edits": 0}, "max_edits must be a whole number >= 1"),
        ({"max_candidates": 0}, "max_candidates must be a whole number >= 1 or None"),
        ({"budget_s": 0}, "budget_s must be a number of seconds > 0"),
        ({"budget_s": True}, "budget_s must be a number of seconds > 0"),
        ({"then": "repair"}, "cannot repair first itself"),
    ],
)
def test_bad_repair_options_fail_when_the_strategy_is_built(
    options: dict[str, Any], message: str
) -> None:
    spec = {"type": "repair", **options}
    with pytest.raises(ConfigurationError, match=message):
        p2c.strategies.build(spec)
    with pytest.raises(ConfigurationError, match=message):
        p2c.Pipeline(strategy=spec)
    if "then" not in options:
        with pytest.raises(ConfigurationError, match=message):
            RepairOptions(**options)


def test_repair_is_an_explicit_strategy_step() -> None:
    repairing = build_strategy({"type": "repair", "max_edits": 1, **COUNTED})
    assert repair_step(repairing) == RepairOptions(budget_s=3600.0, max_edits=1, max_candidates=300)
    assert repairing.repair().as_dict() == {
        "budget_s": 3600.0,
        "max_edits": 1,
        "max_candidates": 300,
    }
    assert repair_step(build_strategy("resample")) is None
    assert build_strategy("feedback").repair() is None  # the base class: no repair
    assert repair_step(Twice()) is None  # a strategy with only next_prompt never repairs

    class Bad(p2c.Strategy):
        def next_prompt(self, history: Any) -> Any:
            return None

        def repair(self) -> Any:
            return {"max_edits": 1}

    with pytest.raises(ConfigurationError, match=r"repair\(\) must return RepairOptions"):
        p2c.Pipeline(strategy=Bad())


def test_a_strategy_with_only_next_prompt_runs_in_pipeline_and_sweep(tmp_path: Path) -> None:
    backend = {"type": "test_chain.by_sample"}  # never passes
    result = p2c.Pipeline(backend, strategy="test_chain.twice").run("hammer")
    assert not result.ok and result.requests == 2
    assert len(SEEN) == 2
    SEEN.clear()
    run = tmp_path / "run"
    pipe = p2c.Pipeline(backend, strategy="test_chain.twice")
    done = sweep(pipe, one_image(tmp_path), out=run, executor="thread", draws=2)
    assert done.trials == 2 and done.requested == 4 and len(SEEN) == 4
    assert done.names == ["test_chain.twice"]
    assert all(len(t["attempts"]) == 2 and "repairs" not in t for t in trials(run))


# ---------------------------------------------------------------------------- draws / samples


def test_sweep_refuses_samples_and_says_what_to_use(tmp_path: Path) -> None:
    with pytest.raises(ConfigurationError) as error:
        sweep(p2c.Pipeline(), one_image(tmp_path), out=tmp_path / "run", samples=2)  # type: ignore[arg-type]
    message = str(error.value)
    assert "draws=2" in message and "Pipeline(samples=N)" in message
    assert not (tmp_path / "run").exists()  # refused before anything was made
    with pytest.raises(ConfigurationError, match="draws must be a whole number >= 1"):
        sweep(p2c.Pipeline(), one_image(tmp_path), out=tmp_path / "run", draws=0)


def test_draws_make_one_trial_per_image_and_draw(tmp_path: Path) -> None:
    run = tmp_path / "run"
    pipe = p2c.Pipeline({"type": "test_chain.by_sample"}, strategy="none")
    done = sweep(pipe, make_manifest(tmp_path, categories=("hammer", "table")), out=run, draws=2,
                 executor="thread")  # fmt: skip
    assert done.trials == 4 and done.requested == 4
    logged = trials(run)
    assert sorted((t["category"], t["draw"]) for t in logged) == [
        ("hammer", 0), ("hammer", 1), ("table", 0), ("table", 1)
    ]  # fmt: skip
    assert sorted(r.sample for r in SEEN) == [0, 0, 1, 1]  # each draw its own sample index
    assert all("chains" not in t for t in logged)  # one chain: the trial records of before
    assert "best_of" not in read_records(run)[0]


@pytest.mark.parametrize("select", ["best", "first"])
def test_the_sweep_honours_samples_and_select(tmp_path: Path, select: str) -> None:
    backend = {"type": "test_chain.by_sample", "good": [1]}  # only chain 1 ever passes
    pipe = p2c.Pipeline(backend, strategy="resample", samples=3, select=select)  # type: ignore[arg-type]
    result = pipe.run("hammer")
    assert result.ok and result.chosen == (1, 1)
    if select == "best":  # every chain to its end: 3 + 1 + 3 requests
        assert result.requests == len(SEEN) == 7
    SEEN.clear()
    run = tmp_path / "run"
    done = sweep(pipe, one_image(tmp_path), out=run, executor="thread")
    (trial,) = trials(run)
    assert done.trials == 1 and done.ok == 1 and trial["ok"] and trial["source"] == "llm"
    assert [request_sample(k) for k in trial["attempts"][-1:]] == [1]  # the winner last
    assert trial["chains"][1] == trial["attempts"][-1:]
    assert {r.sample for r in SEEN} <= {0, 1, 2} and 1 in {r.sample for r in SEEN}
    if select == "best":
        assert done.requested == len(SEEN) == 7
        assert [len(keys) for keys in trial["chains"]] == [3, 1, 3]
    else:  # the other chains were cancelled once chain 1 passed: never more than best's
        assert 1 <= done.requested == len(SEEN) <= 7
    assert read_records(run)[0]["best_of"] == {"resample": 3}


def test_draws_and_samples_give_every_chain_its_own_sample_index(tmp_path: Path) -> None:
    pipe = p2c.Pipeline({"type": "test_chain.by_sample"}, strategy="none", samples=2)
    run = tmp_path / "run"
    sweep(pipe, one_image(tmp_path), out=run, executor="thread", draws=2)
    assert sorted(r.sample for r in SEEN) == [0, 1, 2, 3]  # chain c of draw d: c * 2 + d
    chains = {t["draw"]: [[request_sample(k) for k in keys] for keys in t["chains"]]
              for t in trials(run)}  # fmt: skip
    assert chains == {0: [[0], [2]], 1: [[1], [3]]}


def test_evaluate_sets_every_pipelines_samples_and_takes_draws(tmp_path: Path) -> None:
    run = tmp_path / "run"
    done = evaluate(one_image(tmp_path), out=run, strategies=["none", "resample"], samples=2,
                    draws=2, executor="thread")  # fmt: skip
    header = read_records(run)[0]
    assert done.trials == 2 * 2 and header["draws"] == 2
    assert {c["samples"] for c in header["pipelines"].values()} == {2}
    assert header["best_of"] == {"none": 2, "resample": 2}
    assert all(len(t["chains"]) == 2 for t in trials(run))


def test_a_log_that_ignored_samples_is_another_sweep(tmp_path: Path) -> None:
    """Before sweeps honoured ``samples``, a log of a best-of-N pipeline held the same header
    without ``best_of``: it is refused, never resumed with other semantics."""
    pipe = p2c.Pipeline({"type": "test_chain.by_sample"}, strategy="none", samples=2)
    run = tmp_path / "run"
    manifest = one_image(tmp_path)
    sweep(pipe, manifest, out=run, executor="thread")
    log = run / "run.jsonl"
    lines = log.read_text().splitlines(keepends=True)
    header = json.loads(lines[0])
    del header["best_of"]
    log.write_text(json.dumps(header) + "\n" + "".join(lines[1:]))
    with pytest.raises(ConfigurationError, match="another sweep"):
        sweep(pipe, manifest, out=run, executor="thread")


# ------------------------------------------------------------------ the same attempts, both ways


def chain_attempts(run: Path) -> list[tuple[Any, ...]]:
    """Each attempt of the log's one trial: (chain, index, source, answer, ok, stage, codes)."""
    records = read_records(run)
    attempts = {r["key"]: r for r in records if r["type"] == "attempt"}
    repairs = {r["key"]: r for r in records if r["type"] == "repair"}
    (trial,) = (r for r in records if r["type"] == "trial")
    found = []
    for chain, keys in enumerate(trial.get("chains", [trial["attempts"]])):
        for key in keys:
            if key in repairs:
                record, source = repairs[key], "repair"
                answer = attempts[record["attempt"]]["response"]["text"]
                index = attempts[record["attempt"]]["index"]
            else:
                record, source = attempts[key], "llm"
                answer, index = record["response"]["text"], record["index"]
            verdict = Verdict.model_validate(record["verdict"])
            found.append((chain, index, source, answer, verdict.ok, verdict.failed_stage,
                          verdict.codes))  # fmt: skip
    return sorted(found, key=lambda a: a[:3])


@pytest.mark.parametrize(
    ("category", "strategy"),
    [("hammer", "resample"), ("hammer", REPAIR), ("chair", REPAIR)],
)
def test_pipeline_and_sweep_make_the_same_attempts(
    tmp_path: Path, category: str, strategy: Any
) -> None:
    pipe = p2c.Pipeline(OFFLINE, strategy=strategy, samples=2, select="best")
    manifest = one_image(tmp_path, category)
    (sample,) = load_dataset(manifest)
    seed = trial_seed(0, sample)
    result = pipe.run(category, image=IMAGES / f"{category}.png", seed=seed)
    expected = sorted(
        (a.sample, a.index, a.source, a.answer, a.ok, a.verdict.failed_stage, a.verdict.codes)
        for a in result.attempts
    )
    assert len({a[0] for a in expected}) == 2 and not all(a[4] for a in expected)  # a real case
    run = tmp_path / "run"
    done = sweep(pipe, manifest, out=run, executor="thread")
    assert chain_attempts(run) == expected
    assert done.requested == result.requests
    (trial,) = trials(run)
    assert trial["ok"] == result.ok
    assert trial["source"] == (result.final.source if result.final else "llm")


def test_the_sweep_uses_the_pipelines_cache_and_function_versions(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    strict = {"support": "support.v2"}
    pipe = p2c.Pipeline(OFFLINE, strategy="resample", cache=cache, function_versions=strict)
    manifest = one_image(tmp_path, "chair")
    run = tmp_path / "run"
    done = sweep(pipe, manifest, out=run, executor="thread")
    attempts = [r for r in read_records(run) if r["type"] == "attempt"]
    assert len(attempts) == done.requested == len(list(cache.iterdir())) == 3  # a re-prompt
    verdicts = [Verdict.model_validate(r["verdict"]) for r in attempts]
    assert {v.function_test for v in verdicts if "physics" in v.stages} == {"support.v2"}
    (sample,) = load_dataset(manifest)
    result = pipe.run("chair", image=IMAGES / "chair.png", seed=trial_seed(0, sample))
    assert all(a.response.cached for a in result.attempts)  # the sweep's requests, exactly
    assert [a.answer for a in result.attempts] == [r["response"]["text"] for r in attempts]
