"""``estimate_sweep`` (``evaluate --dry-run``): a sweep's requests, wall time and cost."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from paths import REPO
from sweeps import OFFLINE, make_manifest

import prompt2craft as p2c
from prompt2craft.cli import main
from prompt2craft.evaluation.estimate import estimate_evaluate, estimate_sweep
from prompt2craft.evaluation.sweep import sweep

STRATEGIES = ("none", "resample", "feedback")


def pipelines(backend: object = OFFLINE, strategies: tuple[str, ...] = STRATEGIES) -> list:
    base = p2c.Pipeline(backend)
    return [base.replace(strategy=name) for name in strategies]


@pytest.mark.parametrize("strategies", [("none",), ("resample",), ("feedback",), STRATEGIES])
def test_the_requests_bound_what_an_offline_sweep_then_requests(
    tmp_path: Path, strategies: tuple[str, ...]
) -> None:
    manifest = make_manifest(tmp_path, categories=("bus", "hammer", "table"))
    pipes = pipelines(strategies=strategies)
    estimate = estimate_sweep(pipes, manifest, draws=2)
    assert estimate.images == 3 and estimate.draws == 2
    assert [row.trials for row in estimate.pipelines] == [6] * len(strategies)
    assert not (tmp_path / "run").exists()
    done = sweep(pipes, manifest, out=tmp_path / "run", draws=2, executor="thread")
    # the first attempts are shared between the pipelines: 3 images x 2 draws
    assert estimate.requests_min == 6
    assert estimate.requests_min <= done.requested <= estimate.requests_max
    if strategies == ("none",):
        assert estimate.requests_max == done.requested == 6
    for row in estimate.pipelines:
        reprompts = {"none": 0, "resample": 2, "feedback": 2}[row.strategy]
        assert (row.requests_min, row.requests_max) == (6, 6 * (1 + reprompts))
    # offline: free and instant, whatever the number of requests
    assert estimate.cost_min_usd == estimate.cost_max_usd == 0.0 and estimate.price_known
    assert estimate.wall_max_s == 0.0 and estimate.latency_s == 0.0


def test_a_best_of_n_pipeline_and_the_limit(tmp_path: Path) -> None:
    manifest = make_manifest(tmp_path, categories=("bus", "hammer", "table"))
    best = p2c.Pipeline(OFFLINE, samples=3, strategy="none")
    estimate = estimate_sweep([best, best.replace(strategy="resample")], manifest, limit=2)
    assert estimate.images == 2
    first, second = estimate.pipelines
    assert (first.chains, first.requests_min, first.requests_max) == (3, 2, 6)
    assert (second.requests_min, second.requests_max) == (2, 2 * 3 * 3)
    assert estimate.requests_max == 2 * 3 * 3  # the resample re-prompts shared by none's chains
    frame = estimate.to_pandas()
    assert list(frame["name"]) == ["none", "resample", "sweep"]


def test_a_priced_litellm_model_costs_something_and_asks_nobody(tmp_path: Path) -> None:
    """openai/gpt-4o-mini from litellm's bundled price table, in a fresh interpreter whose
    audit hook records every DNS lookup and connection: there must be none."""
    manifest = make_manifest(tmp_path, categories=("bus", "hammer"))
    child = r"""
import json, sys
events = []
def audit(event, args):
    if event in ("socket.getaddrinfo", "socket.connect"):
        events.append(event)
sys.addaudithook(audit)
from prompt2craft.evaluation.estimate import estimate_evaluate
found = estimate_evaluate(sys.argv[1], llm="openai/gpt-4o-mini", strategies=["none", "feedback"],
                          latency_s=10.0, concurrency=2)
print(json.dumps({"events": events, "estimate": found.to_dict(), "text": str(found)}))
"""
    out = subprocess.run(
        [sys.executable, "-c", child, str(manifest)],
        capture_output=True,
        text=True,
        check=True,
        cwd=REPO,
        timeout=300,
    )
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["events"] == []  # no lookup, no connection: the local price table
    estimate = result["estimate"]
    assert 0 < estimate["cost_min_usd"] < estimate["cost_max_usd"] < 1.0
    assert estimate["input_usd_per_token"] > 0 and estimate["output_usd_per_token"] > 0
    assert (estimate["requests_min"], estimate["requests_max"]) == (2, 2 + 2 * 2)
    assert estimate["wall_min_s"] == pytest.approx(2 / 2 * 10.0)
    assert "openai/gpt-4o-mini" in result["text"] and "$0." in result["text"]


def test_an_unknown_price_is_unknown_never_zero(tmp_path: Path) -> None:
    manifest = make_manifest(tmp_path, categories=("hammer",))
    endpoint = {"type": "openai_compatible", "model": "qwen2.5-vl", "api_base": "http://x/v1"}
    estimate = estimate_sweep(pipelines(endpoint), manifest)
    assert estimate.cost_min_usd is None and estimate.cost_max_usd is None
    assert not estimate.price_known and estimate.latency_s == 20.0
    assert all(row.cost_max_usd is None for row in estimate.pipelines)
    assert "unknown" in str(estimate) and "$0.0000" not in str(estimate)


def test_the_cli_dry_run_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    manifest = make_manifest(tmp_path, categories=("bus", "hammer"))
    run = tmp_path / "run"
    flags = ["--strategy", "none", "--strategy", "repair+resample", "--latency", "5"]
    assert main(["evaluate", str(manifest), "--dry-run", "--out", str(run), *flags]) == 0
    text = capsys.readouterr().out
    assert "no request made, nothing written" in text and "requests 2-6" in text
    assert "at concurrency 8 and 5 s a request" in text
    assert not run.exists()
    assert main(["evaluate", str(manifest), "--dry-run", "--output-tokens", "10"]) == 0
    assert "10 output tokens" in capsys.readouterr().out
    assert main(["evaluate", str(manifest)]) == 2  # --out needed for a real sweep
    assert main(["evaluate", str(manifest), "--out", str(run), "--latency", "5"]) == 2
    assert "only apply to --dry-run" in capsys.readouterr().err
    assert not run.exists()


def test_the_same_pipelines_as_evaluate(tmp_path: Path) -> None:
    manifest = make_manifest(tmp_path, categories=("hammer",))
    estimate = estimate_evaluate(manifest, prompts=["default", "paper"], strategies=["none"])
    assert [row.name for row in estimate.pipelines] == ["none", "none@paper"]
    assert estimate.requests_min == 2  # two prompt sets: two requests, not shared
