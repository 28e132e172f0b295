"""Datasets, sweeps, run logs, resume after kill -9, reports, the Dask executor, the CLI."""

from __future__ import annotations

import concurrent.futures
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from loopback_llm import (
    LoopbackLLM,
    Received,
    Reply,
    loopback_llm_fixture,
    loopback_server_fixture,
)
from sweeps import CATEGORIES, IMAGES, OFFLINE, REPAIR_THEN_RESAMPLE, make_manifest

import prompt2craft as p2c
from prompt2craft.cli import main
from prompt2craft.errors import DatasetError, SweepAborted
from prompt2craft.evaluation.dataset import image_id, load_dataset
from prompt2craft.evaluation.report import OVERALL_POOLED, report, write_report
from prompt2craft.evaluation.runlog import RunLog, read_records
from prompt2craft.evaluation.sweep import sweep

__all__ = ["loopback_llm_fixture", "loopback_server_fixture"]


def pipelines(backend: object = OFFLINE) -> list[p2c.Pipeline]:
    base = p2c.Pipeline(backend)
    return [base.replace(strategy=s) for s in ("none", "resample", "feedback-presim", "feedback")]


def tables(run: Path) -> dict[str, bytes]:
    out = run / "report"
    write_report(run, out, renders=False)  # report.html too; its renders/ are not compared
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.is_file()}


# ----------------------------------------------------------------------------------- datasets


def test_manifest_ids_come_from_content_not_row_order(tmp_path: Path) -> None:
    path = make_manifest(tmp_path)
    first = load_dataset(path)
    assert [s.category for s in first] == CATEGORIES
    assert first[0].id == image_id(tmp_path / "bookshelf-0.png")
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], *reversed(lines[1:])]) + "\n")
    assert {s.id: s.category for s in load_dataset(path)} == {s.id: s.category for s in first}


def test_json_manifest_and_folder_dataset(tmp_path: Path) -> None:
    (tmp_path / "hammer").mkdir()
    shutil.copy(IMAGES / "hammer.png", tmp_path / "hammer" / "a.png")
    folder = load_dataset(tmp_path)
    assert [(s.category, s.row) for s in folder] == [("hammer", "hammer/a.png")]
    manifest = tmp_path / "m.json"
    manifest.write_text(json.dumps([{"image": "hammer/a.png", "category": "hammer", "id": "h1"}]))
    assert [s.id for s in load_dataset(manifest)] == ["h1"]


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("image,category\nmissing.png,hammer\n", "row 1, column 'image'"),
        ("image,category\nhammer.png,hamer\n", "row 1, column 'category'"),
        ("image,category,function\nhammer.png,hammer,flying\n", "row 1, column 'function'"),
        ("image,category\nhammer.png,hammer\nhammer.png,hammer\n", "row 2, column 'id'"),
        ("image\nhammer.png\n", "the column 'category' is missing"),
        ("image,category,colour\nhammer.png,hammer,red\n", "unknown column(s) colour"),
        ("image,category,id\nhammer.png,hammer,bad id\n", "row 1, column 'id'"),
    ],
)
def test_manifest_errors_name_the_row_and_column(tmp_path: Path, body: str, message: str) -> None:
    shutil.copy(IMAGES / "hammer.png", tmp_path / "hammer.png")
    path = tmp_path / "m.csv"
    path.write_text(body)
    with pytest.raises(DatasetError) as error:
        load_dataset(path)
    assert message in str(error.value)


# -------------------------------------------------------------------------------------- sweeps


def test_sweep_shares_the_first_attempt_logs_everything_and_resumes(tmp_path: Path) -> None:
    manifest = make_manifest(tmp_path)
    run = tmp_path / "run"
    with concurrent.futures.ThreadPoolExecutor(4) as pool:
        result = sweep(pipelines(), manifest, out=run, executor=pool, draws=2)
    assert result.trials == 8 * 2 * 4
    records = read_records(run)
    trials = [r for r in records if r["type"] == "trial"]
    # every request once: the first attempt per (image, draw), the feedback re-prompts that
    # feedback_presim and feedback both send after a failure before physics, ...
    assert sum(len(t["attempts"]) for t in trials) == result.requested + result.shared
    assert result.shared >= 8 * 2 * 3
    assert records[0]["type"] == "sweep" and records[1]["type"] == "session"
    assert records[1]["packages"]["prompt2craft"]
    attempts = [r for r in records if r["type"] == "attempt"]
    assert len(attempts) == result.requested
    assert len({r["key"] for r in attempts}) == len(attempts)
    sent = {json.dumps([r["sample"], r["draw"], r["index"], r["messages"]]) for r in attempts}
    assert len(sent) == len(attempts)  # no request made twice
    firsts = [r for r in attempts if r["index"] == 0]
    assert len(firsts) == 16
    for record in attempts:
        assert record["response"]["text"] and record["verdict"]["reports"]
        text = json.dumps(record["messages"])
        assert "base64 chars sha256:" in text and "iVBOR" not in text  # images redacted
    # Pipelines' own runs make the same requests: the strategy objects drive the chains
    assert {r["status"] for r in trials} <= {"ok", "failed"}
    first = tables(run)
    again = sweep(pipelines(), manifest, out=run, executor="thread", draws=2)
    assert again.requested == 0
    assert tables(run) == first  # byte-identical reports
    frames = report(run)
    overall = frames.table1.set_index("category").loc[OVERALL_POOLED]
    assert overall["resample"] >= overall["none"]
    assert overall["resample +"] == overall["resample"] - overall["none"]
    assert frames.table3.set_index("category").loc["total", "first.format"] >= 0
    assert frames.table2 is None


def test_a_different_sweep_in_the_same_folder_is_refused(tmp_path: Path) -> None:
    manifest = make_manifest(tmp_path)
    run = tmp_path / "run"
    sweep(pipelines()[:1], manifest, out=run, executor="thread")
    with pytest.raises(p2c.ConfigurationError, match="another sweep"):
        sweep(pipelines()[:2], manifest, out=run, executor="thread")


def test_a_log_of_an_older_format_is_not_resumed_but_still_reported(tmp_path: Path) -> None:
    manifest = make_manifest(tmp_path)
    run = tmp_path / "run"
    sweep(pipelines()[:2], manifest, out=run, executor="thread")
    log = run / "run.jsonl"
    lines = log.read_text().splitlines(keepends=True)
    header = json.loads(lines[0])
    header["format"] = "prompt2craft.runlog/1"
    log.write_text(json.dumps(header) + "\n" + "".join(lines[1:]))
    with pytest.raises(p2c.ConfigurationError, match=r"format 'prompt2craft\.runlog/1'"):
        sweep(pipelines()[:2], manifest, out=run, executor="thread")
    assert report(run).table1.set_index("category").loc[OVERALL_POOLED, "none n"] == 8


def test_a_torn_last_line_is_tolerated_and_cut_off(tmp_path: Path) -> None:
    manifest = make_manifest(tmp_path)
    run = tmp_path / "run"
    sweep(pipelines()[:2], manifest, out=run, executor="thread")
    expected = tables(run)
    log = run / "run.jsonl"
    data = log.read_bytes()
    lines = data.splitlines(keepends=True)
    log.write_bytes(b"".join(lines[:-3]) + lines[-3][: len(lines[-3]) // 2])  # torn record
    assert len(read_records(run)) == len(lines) - 3
    RunLog(run).close()
    assert log.read_bytes().endswith(b"\n")
    sweep(pipelines()[:2], manifest, out=run, executor="thread")
    assert tables(run) == expected


def test_llm_errors_are_recorded_and_stop_a_failing_sweep(
    tmp_path: Path, loopback_llm: LoopbackLLM, monkeypatch: pytest.MonkeyPatch
) -> None:
    from loopback_llm import Reply

    monkeypatch.setenv("PROMPT2CRAFT_FORBID_NETWORK_LLM", "1")
    monkeypatch.setenv("LOOPBACK_KEY", "sk-canary-SWEEP-1")
    loopback_llm.default = Reply(status=401, error_message="bad key")
    backend = {
        "type": "litellm",
        "model": "openai/loopback-model",
        "api_base": loopback_llm.url,
        "api_key_env": "LOOPBACK_KEY",
        "backoff_s": 0.01,
    }
    manifest = make_manifest(tmp_path)
    run = tmp_path / "run"
    with pytest.raises(SweepAborted):
        sweep(pipelines(backend)[:1], manifest, out=run, executor="thread", error_window=4)
    records = read_records(run)
    errors = [r for r in records if r["type"] == "attempt" and "error" in r]
    assert errors and all(r["error"]["type"] for r in errors)
    assert [r for r in records if r["type"] == "trial" and r["status"] == "llm_error"]
    assert "sk-canary" not in (run / "run.jsonl").read_text()


def test_sweep_over_http_with_the_loopback_server(
    tmp_path: Path, loopback_llm: LoopbackLLM, monkeypatch: pytest.MonkeyPatch
) -> None:
    from loopback_llm import Reply

    monkeypatch.setenv("PROMPT2CRAFT_FORBID_NETWORK_LLM", "1")
    monkeypatch.setenv("LOOPBACK_KEY", "sk-canary-SWEEP-2")
    loopback_llm.default = Reply(text=p2c.get_category("table").template_json())
    backend = {
        "type": "litellm",
        "model": "openai/loopback-model",
        "api_base": loopback_llm.url,
        "api_key_env": "LOOPBACK_KEY",
    }
    manifest = tmp_path / "m.csv"
    shutil.copy(IMAGES / "table.png", tmp_path / "table.png")
    manifest.write_text("image,category\ntable.png,table\n")
    run = tmp_path / "run"
    result = sweep(pipelines(backend), manifest, out=run, executor="thread", draws=3)
    assert result.ok == 12 and loopback_llm.count == 3  # one shared request per draw
    assert "sk-canary" not in (run / "run.jsonl").read_text()
    assert report(run).table1.set_index("category").loc["table", "feedback"] == 100.0


def test_pipelines_sharing_first_requests_keep_concurrency_requests_in_flight(
    tmp_path: Path, loopback_llm: LoopbackLLM, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the paper's four strategies share each row's first request: the trial window must count
    # rows, or 4 strategies x 8 images at concurrency 4 held only 2 requests in flight at once
    monkeypatch.setenv("PROMPT2CRAFT_FORBID_NETWORK_LLM", "1")
    monkeypatch.setenv("LOOPBACK_KEY", "sk-canary-SWEEP-3")
    loopback_llm.default = Reply(
        text=p2c.get_category("table").template_json(), hold_until_in_flight=4
    )
    backend = {
        "type": "openai_compatible",
        "model": "loopback-model",
        "api_base": loopback_llm.url,
        "api_key_env": "LOOPBACK_KEY",
    }
    lines = ["image,category"]
    for index in range(8):  # distinct files, the same picture: 8 rows, 8 first requests
        (tmp_path / f"t{index}.png").write_bytes(
            (IMAGES / "table.png").read_bytes() + b"\0" * index
        )
        lines.append(f"t{index}.png,table")
    (tmp_path / "m.csv").write_text("\n".join(lines) + "\n")
    result = sweep(
        pipelines(backend), tmp_path / "m.csv", out=tmp_path / "run", executor="thread",
        concurrency=4, progress=False,
    )  # fmt: skip
    assert result.ok == 32 and loopback_llm.count == 8
    assert loopback_llm.max_in_flight == 4


def test_dask_executor_on_a_local_cluster(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    from distributed import Client, LocalCluster

    manifest = tmp_path / "m.csv"
    shutil.copy(IMAGES / "hammer.png", tmp_path / "hammer.png")
    manifest.write_text("image,category\nhammer.png,hammer\n")
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        run = tmp_path / "run"
        result = sweep(pipelines()[:2], manifest, out=run, executor=client.get_executor())
        assert result.trials == 2
        reference = tmp_path / "ref"
        sweep(pipelines()[:2], manifest, out=reference, executor="thread")
        assert report(run).table1.equals(report(reference).table1)


def test_cli_evaluate_and_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    manifest = make_manifest(tmp_path)
    run = tmp_path / "run"
    args = ["evaluate", str(manifest), "--out", str(run), "--executor", "thread", "--quiet"]
    strategies = ["--strategy", "none", "--strategy", "resample", "--strategy", "repair+resample"]
    assert main([*args, *strategies]) == 0
    assert main(["report", str(run), "--out", str(tmp_path / "rep")]) == 0
    out = capsys.readouterr().out
    assert "Table I" in out
    header = (tmp_path / "rep" / "table1.csv").read_text().splitlines()[0]
    assert header.startswith("category,none,resample,resample +,repair+resample,")
    assert "repair+resample repaired" in header
    assert main(["report", str(run), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["names"] == ["none", "resample", "repair+resample"]
    assert printed["table2"] is None and printed["table3"][-1]["category"] == "total"
    assert {"table1.csv", "success.png", "failures.png", "report.md"} <= set(printed["files"])
    assert (run / "report" / "success.png").is_file()  # the default folder
    assert main(["report", str(tmp_path / "nothing")]) == 2


def test_a_sweep_compares_resample_with_repair_then_resample_in_one_table(tmp_path: Path) -> None:
    manifest = make_manifest(tmp_path)
    run = tmp_path / "run"
    base = p2c.Pipeline(OFFLINE)
    pipes = [base.replace(strategy="resample"), base.replace(strategy=REPAIR_THEN_RESAMPLE)]
    result = sweep(pipes, manifest, out=run, executor="thread", draws=2)
    frames = report(run)
    assert frames.names == ["resample", "repair+resample"]
    overall = frames.table1.set_index("category").loc[OVERALL_POOLED]
    assert result.repaired > 0
    assert overall["repair+resample repaired"] == 100.0 * result.repaired / 16
    assert "resample repaired" not in frames.table1.columns
    # the report counts the successful repairs by edit kind, deletions included
    assert frames.repairs and sum(frames.repairs.values()) >= 1
    assert set(frames.repairs) <= {*p2c.pipeline.repair.EDITS, "unknown"}
    frames.write(tmp_path / "rep", renders=False, html=False)
    text = (tmp_path / "rep" / "report.md").read_text("utf-8")
    assert "Successful repairs by edit kind" in text
    assert all(f"`{kind}` {count}" in text for kind, count in frames.repairs.items())
    # Paired: after a failed repair, repair+resample sends what resample sends (one request)
    trials = frames.trials.set_index(["sample", "draw", "name"])["ok"]
    for sample, draw in {(s, d) for s, d, _ in trials.index}:
        assert trials[(sample, draw, "repair+resample")] >= trials[(sample, draw, "resample")]
    records = read_records(run)
    repairs = {r["key"]: r for r in records if r["type"] == "repair"}
    attempts = {r["key"]: r for r in records if r["type"] == "attempt"}
    for trial in (r for r in records if r["type"] == "trial" and r["name"] == "repair+resample"):
        assert set(trial["repairs"]) <= set(repairs)
        first = attempts[trial["attempts"][0]]["verdict"]
        assert trial["repairs"] or first["ok"] or first["plan"] is None  # nothing to repair
        if trial["source"] == "repair":
            found = repairs[trial["attempts"][-1]]
            assert found["repair"]["ok"] and found["repair"]["edits"]
            assert not attempts[found["attempt"]]["verdict"]["ok"]
            plan = p2c.CraftPlan.model_validate(found["verdict"]["plan"])
            assert p2c.judge(plan.to_json(), category=trial["category"]).ok  # from scratch
    assert (
        "repair+resample" in (write_report(run, tmp_path / "rep").markdown())
        and "repaired" in (tmp_path / "rep" / "table1.csv").read_text().splitlines()[0]
    )


def test_a_repairing_sweep_cut_off_at_any_record_resumes_to_the_same_tables(
    tmp_path: Path,
) -> None:
    manifest = make_manifest(tmp_path)
    base = p2c.Pipeline(OFFLINE)
    pipes = [
        base.replace(strategy="resample"),
        base.replace(strategy=REPAIR_THEN_RESAMPLE),
        base.replace(strategy={**REPAIR_THEN_RESAMPLE, "then": "feedback"}),
    ]
    reference = tmp_path / "reference"
    sweep(pipes, manifest, out=reference, executor="thread")
    expected = tables(reference)
    lines = (reference / "run.jsonl").read_bytes().splitlines(keepends=True)
    rng = random.Random(11)
    for cut in sorted(rng.sample(range(2, len(lines) - 1), 4)):  # as kill -9 after a record
        run = tmp_path / f"cut-{cut}"
        run.mkdir()
        (run / "run.jsonl").write_bytes(b"".join(lines[:cut]))
        resumed = sweep(pipes, manifest, out=run, executor="thread")
        assert resumed.reused > 0 or cut < 4
        assert tables(run) == expected
        keys = [r["key"] for r in read_records(run) if r["type"] in ("attempt", "repair")]
        assert len(keys) == len(set(keys))  # nothing searched or requested twice


# ------------------------------------------------------------------------- kill -9 and resume


def kill_mid_sweep(
    command: list[str], run: Path, env: dict[str, str], total: int, kills: int, seed: int
) -> int:
    """Start ``command`` ``kills`` times and ``kill -9`` each as soon as it has logged a random
    number of new attempts (whatever the machine's speed; all kills together aim at half of the
    ``total``), checking it was still running; return the attempts logged."""
    log = run / "run.jsonl"
    rng = random.Random(seed)

    def attempts() -> int:
        return log.read_bytes().count(b'"type":"attempt"') if log.exists() else 0

    for _ in range(kills):
        target = attempts() + rng.randint(1, max(1, total // (2 * kills)))
        process = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL)
        deadline = time.monotonic() + 60
        while process.poll() is None and time.monotonic() < deadline and attempts() < target:
            time.sleep(0.005)
        os.kill(process.pid, signal.SIGKILL)
        process.wait()
        assert process.returncode == -signal.SIGKILL  # killed mid-sweep, not finished
    logged = sum(r["type"] == "attempt" for r in read_records(run))
    assert kills <= logged < total
    return logged


def test_resume_after_kill_9_at_random_moments_gives_the_uninterrupted_tables(
    tmp_path: Path,
) -> None:
    manifest = make_manifest(tmp_path, copies=3)  # 24 images x 4 strategies
    reference = tmp_path / "reference"
    command = [sys.executable, "-m", "prompt2craft", "evaluate", str(manifest)]
    options = ["--executor", "thread", "--quiet", "--temperature", "0.8", "--concurrency", "4"]
    env = {**os.environ, "PROMPT2CRAFT_FORBID_NETWORK_LLM": "1"}
    subprocess.run([*command, "--out", str(reference), *options], check=True, env=env)
    expected = tables(reference)
    total = sum(r["type"] == "attempt" for r in read_records(reference))
    run = tmp_path / "run"
    kill_mid_sweep([*command, "--out", str(run), *options], run, env, total, kills=5, seed=8)
    subprocess.run([*command, "--out", str(run), *options], check=True, env=env)
    assert tables(run) == expected
    records = read_records(run)
    done = [r["key"] for r in records if r["type"] == "attempt"]
    assert len(done) == len(set(done)) == total  # no completed attempt was requested twice
    trials = [r["key"] for r in records if r["type"] == "trial"]
    assert len(trials) == len(set(trials)) == 24 * 4
    assert sum(r["type"] == "session" for r in records) == 5 + 1


def answer_by_content(received: Received) -> Reply:
    """A pure function of the messages (so a resumed sweep gets the answers of an uninterrupted
    one): the category's template, a plan with two parts in one place, or no plan, by digest."""
    import hashlib
    import re

    messages = json.dumps((received.body or {}).get("messages", []), sort_keys=True)
    category = re.search(r"Design a craft assembly of an? (\w+)", messages)
    text = p2c.get_category(category.group(1) if category else "table").template_json()
    kind = int(hashlib.sha256(messages.encode()).hexdigest()[:8], 16) % 3
    parts = json.loads(text)
    if kind == 1 and len(parts) > 2:
        parts[2]["Connections"] = parts[1]["Connections"]  # the third part where the second is
        text = json.dumps(parts)
    elif kind == 2:
        text = "I cannot draw that."
    return Reply(text=text, delay_s=0.02)


def test_resume_after_kill_9_of_a_sweep_through_the_loopback_server(
    tmp_path: Path, loopback_llm: LoopbackLLM
) -> None:
    loopback_llm.responder = answer_by_content
    manifest = make_manifest(tmp_path, copies=3)  # 24 images x 4 strategies
    config = tmp_path / "loopback.toml"
    backend = {
        "type": "litellm",
        "model": "openai/loopback-model",
        "api_base": loopback_llm.url,
        "api_key_env": "LOOPBACK_KEY",
    }
    p2c.Pipeline(backend).save_config(config)
    command = [sys.executable, "-m", "prompt2craft", "evaluate", str(manifest)]
    options = ["--config", str(config), "--executor", "thread", "--quiet", "--concurrency", "8"]
    env = {
        **os.environ,
        "PROMPT2CRAFT_FORBID_NETWORK_LLM": "1",
        "LOOPBACK_KEY": "sk-canary-KILL-1",
    }
    reference = tmp_path / "reference"
    subprocess.run([*command, "--out", str(reference), *options], check=True, env=env)
    expected = tables(reference)
    total = sum(r["type"] == "attempt" for r in read_records(reference))
    run = tmp_path / "run"
    kill_mid_sweep([*command, "--out", str(run), *options], run, env, total, 3, seed=9)
    paid = {  # answers logged on arrival (judged or not), and judged attempts
        r["key"]
        for r in read_records(run)
        if r["type"] == "answer" or (r["type"] == "attempt" and "error" not in r)
    }
    before = loopback_llm.count
    subprocess.run([*command, "--out", str(run), *options], check=True, env=env)
    assert loopback_llm.count - before == total - len(paid)  # the resume asks only the rest
    assert tables(run) == expected
    records = read_records(run)
    done = [r["key"] for r in records if r["type"] == "attempt"]
    assert len(done) == len(set(done))  # no completed attempt was requested twice
    assert len(done) == total
    assert "sk-canary" not in (run / "run.jsonl").read_text()
    statuses = {r["status"] for r in records if r["type"] == "trial"}
    assert statuses == {"ok", "failed"}


def test_prompts_are_built_once_per_image_and_off_the_event_loop(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import threading

    import prompt2craft.prompt.build

    original = prompt2craft.prompt.build.build_prompt
    threads: list[str] = []

    def recording(*args: object, **kwargs: object) -> object:
        threads.append(threading.current_thread().name)
        return original(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(prompt2craft.prompt.build, "build_prompt", recording)
    manifest = make_manifest(tmp_path)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        result = sweep(pipelines(), manifest, out=tmp_path / "run", executor=pool)
    assert result.trials == len(CATEGORIES) * 4
    assert len(threads) == len(CATEGORIES)  # one prompt per image, shared by the pipelines
    assert threads[0] == "MainThread"  # the first on the loop: Pillow's lazy imports
    assert "MainThread" not in threads[1:]


def test_thread_executors_import_the_engines_on_the_loop_before_the_first_judging(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import importlib
    import threading

    executors = importlib.import_module("prompt2craft.evaluation.executors")
    events: list[tuple[str, str]] = []
    warm, judge_job = executors.warm_up, executors._judge_job

    def recording_warm_up() -> None:
        events.append(("warm_up", threading.current_thread().name))
        warm()

    def recording_judge_job(*args: object) -> tuple[str, float]:
        events.append(("judge", threading.current_thread().name))
        return judge_job(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(executors, "warm_up", recording_warm_up)
    monkeypatch.setattr(executors, "_judge_job", recording_judge_job)
    result = sweep(
        pipelines()[:2], make_manifest(tmp_path), out=tmp_path / "run", executor="thread"
    )
    assert result.trials == len(CATEGORIES) * 2
    assert events[0] == ("warm_up", "MainThread")
    assert [kind for kind, _ in events].count("warm_up") == 1
    assert all(thread != "MainThread" for kind, thread in events[1:] if kind == "judge")
