"""The run folder of a sweep: one writer (the lock), damaged logs, bad rows, bounded prompts
and pool workers that die with the sweep (issue 20)."""

from __future__ import annotations

import gc
import json
import os
import signal
import subprocess
import sys
import time
import weakref
from pathlib import Path
from typing import Any

import pytest
from sweeps import CATEGORIES, OFFLINE, make_manifest

import prompt2craft as p2c
from prompt2craft.cli import main
from prompt2craft.errors import RunLogError
from prompt2craft.evaluation.report import report, write_report
from prompt2craft.evaluation.runlog import (
    DAMAGED_FILE,
    LOCK_FILE,
    lock_run,
    read_records,
    repair_log,
)
from prompt2craft.evaluation.sweep import sweep

TWO = CATEGORIES[:2]


def small_sweep(tmp_path: Path, copies: int = 1, **options: Any) -> tuple[Path, Path, Any]:
    manifest = make_manifest(tmp_path, copies=copies, categories=TWO)
    run = tmp_path / "run"
    options.setdefault("executor", "thread")
    options.setdefault("workers", 2)
    done = sweep(p2c.Pipeline(OFFLINE), manifest, out=run, progress=False, **options)
    return manifest, run, done


def cli(*args: str) -> list[str]:
    return ["evaluate", *args, "--backend", "offline", "--strategy", "none", "--quiet"]


def count(run: Path, kind: str) -> int:
    lines = (run / "run.jsonl").read_bytes().splitlines()
    return sum(f'"type":"{kind}"'.encode() in line for line in lines)


# ------------------------------------------------------------------------------- one writer


def test_a_second_writer_is_refused_at_once_naming_the_holder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    manifest = make_manifest(tmp_path, categories=TWO)
    run = tmp_path / "run"
    run.mkdir()
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import fcntl, os, sys, time\n"
            f"fd = os.open({str(run / LOCK_FILE)!r}, os.O_RDWR | os.O_CREAT)\n"
            "fcntl.flock(fd, fcntl.LOCK_EX)\n"
            "os.write(fd, str(os.getpid()).encode())\n"
            "print('locked', flush=True)\n"
            "time.sleep(60)\n",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        start = time.perf_counter()
        code = main(cli(str(manifest), "--out", str(run), "--executor", "thread"))
        assert code == 2 and time.perf_counter() - start < 10
        err = capsys.readouterr().err
        assert f"pid {holder.pid}" in err and "another sweep" in err and str(run) in err
        assert not (run / "run.jsonl").exists()  # nothing asked, nothing written
        with pytest.raises(RunLogError, match=f"pid {holder.pid}"):
            lock_run(run)
    finally:
        holder.kill()
        holder.wait()
        if holder.stdout is not None:
            holder.stdout.close()
    # the holder is gone: its lock with it; the sweep runs, then resumes (the lock is freed)
    assert main(cli(str(manifest), "--out", str(run), "--executor", "thread")) == 0
    assert main(cli(str(manifest), "--out", str(run), "--executor", "thread")) == 0
    assert count(run, "sweep") == 1 and count(run, "answer") == len(TWO)
    assert (run / LOCK_FILE).exists()  # report only reads, and ignores the lock file
    assert main(["report", str(run), "--no-renders"]) == 0


def test_the_lock_is_held_for_the_whole_sweep(tmp_path: Path) -> None:
    seen: list[str] = []

    def on_trial(record: dict[str, Any]) -> None:
        try:
            lock_run(tmp_path / "run")
        except RunLogError as error:
            seen.append(str(error))

    small_sweep(tmp_path, on_trial=on_trial)
    assert len(seen) == len(TWO) and all(f"pid {os.getpid()}" in s for s in seen)
    lock_run(tmp_path / "run").release()  # free again afterwards


# ----------------------------------------------------------------------------- damaged logs


def _damage(run: Path, where: str) -> tuple[bytes, list[int]]:
    log = run / "run.jsonl"
    lines = log.read_bytes().splitlines(keepends=True)
    if where == "middle":
        numbers = [len(lines) // 2]
    elif where == "last":
        numbers = [len(lines)]
    else:  # many
        numbers = list(range(2, len(lines) + 1, 2))
    for number in numbers:
        lines[number - 1] = b'{"type": "attempt", "key": garbled\n'
    log.write_bytes(b"".join(lines))
    return log.read_bytes(), numbers


@pytest.mark.parametrize("where", ["middle", "last", "many"])
def test_a_damaged_log_stops_evaluate_and_report_with_the_way_out(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], where: str
) -> None:
    manifest = make_manifest(tmp_path, copies=2, categories=TWO)
    run = tmp_path / "run"
    assert main(cli(str(manifest), "--out", str(run), "--executor", "thread")) == 0
    records = len(read_records(run))
    damaged, numbers = _damage(run, where)
    capsys.readouterr()
    assert main(cli(str(manifest), "--out", str(run), "--executor", "thread")) == 2
    err = capsys.readouterr().err
    assert str(run / "run.jsonl") in err and f"line {numbers[0]}" in err.replace("lines ", "line ")
    assert "repair-log" in err and "--skip-damaged" in err
    assert (run / "run.jsonl").read_bytes() == damaged  # not resumed as an empty log
    assert main(["report", str(run), "--no-renders"]) == 2
    assert "repair-log" in capsys.readouterr().err
    # reading around the damage: a warning names the lines
    assert main(["report", str(run), "--no-renders", "--skip-damaged"]) == 0
    assert f"{len(numbers)} damaged line(s)" in capsys.readouterr().err
    assert (run / "run.jsonl").read_bytes() == damaged
    # repair-log keeps every valid record and moves the damaged lines aside
    assert main(["repair-log", str(run)]) == 0
    assert len(read_records(run)) == records - len(numbers)
    aside = (run / DAMAGED_FILE).read_bytes().splitlines()
    assert len(aside) == len(numbers) and all(b"garbled" in line for line in aside)
    assert main(["repair-log", str(run)]) == 0  # nothing left to mend: nothing changes
    assert len((run / DAMAGED_FILE).read_bytes().splitlines()) == len(numbers)
    # the sweep resumes on the mended log: one header, the lost records made again
    assert main(cli(str(manifest), "--out", str(run), "--executor", "thread")) == 0
    assert count(run, "sweep") == 1
    assert main(["report", str(run), "--no-renders"]) == 0
    assert len(report(run).trials) == 2 * len(TWO)


def test_a_torn_last_line_is_still_repaired_silently(tmp_path: Path) -> None:
    manifest, run, _ = small_sweep(tmp_path)
    with open(run / "run.jsonl", "ab") as handle:
        handle.write(b'{"type": "answer", "key": "cut by a ki')  # no newline: a kill
    assert len(report(run).trials) == len(TWO)
    again = sweep(
        p2c.Pipeline(OFFLINE), manifest, out=run, executor="thread", workers=2, progress=False
    )
    assert again.requested == 0 and count(run, "sweep") == 1
    assert (run / "run.jsonl").read_bytes().endswith(b"\n")


def test_repair_log_is_refused_while_a_sweep_holds_the_folder(tmp_path: Path) -> None:
    _, run, _ = small_sweep(tmp_path)
    with lock_run(run), pytest.raises(RunLogError, match="in use by another sweep"):
        repair_log(run)


# --------------------------------------------------------------------------------- bad rows


def test_a_bad_image_is_a_recorded_input_error_and_the_sweep_goes_on(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    manifest = make_manifest(tmp_path, categories=CATEGORIES[:3])
    bad = tmp_path / f"{CATEGORIES[1]}-0.png"
    bad.write_bytes(b"this is not a PNG")
    run = tmp_path / "run"
    args = cli(str(manifest), "--out", str(run), "--executor", "thread")
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "bad input: 1 of 3 trials" in err and "input_error" in err
    trials = [r for r in read_records(run) if r["type"] == "trial"]
    assert sorted(t["status"] for t in trials) == ["input_error", "ok", "ok"]
    failed = next(t for t in trials if t["status"] == "input_error")
    assert failed["attempts"] == [] and "row 2" in failed["error"]["message"]
    assert count(run, "answer") == 2  # nothing asked for the bad row
    # a resume tries the row again (same exit), and asks nothing again for the others
    assert main(args) == 2
    assert count(run, "answer") == 2
    # the report lists the row and counts it in no table
    result = report(run)
    assert list(result.trials["status"]).count("input_error") == 1
    assert any("input_error" in note and failed["sample"] in note for note in result.notes)
    assert result.overall(pooled=True)["none"] == pytest.approx(100.0)
    write_report(run, tmp_path / "report", renders=False)  # the HTML page too
    assert "input_error" in (tmp_path / "report" / "trials.csv").read_text()


# ------------------------------------------------------------------------- bounded prompts


def test_prompts_are_built_when_needed_and_dropped_after(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import prompt2craft.prompt.build as build

    real = build.build_prompt
    live = [0]
    most = [0]
    built = [0]

    def gone() -> None:
        live[0] -= 1

    def counted(*args: Any, **kwargs: Any) -> Any:
        gc.collect()
        most[0] = max(most[0], live[0])
        prompt = real(*args, **kwargs)
        weakref.finalize(prompt, gone)
        live[0] += 1
        built[0] += 1
        return prompt

    monkeypatch.setattr(build, "build_prompt", counted)
    manifest = make_manifest(tmp_path, copies=3)
    rows = 3 * len(CATEGORIES)
    pipes = [p2c.Pipeline(OFFLINE).replace(strategy=s) for s in ("none", "resample")]
    done = sweep(
        pipes,
        manifest,
        out=tmp_path / "run",
        executor="thread",
        workers=1,
        concurrency=1,
        progress=False,
    )
    assert done.trials == 2 * rows
    assert built[0] == rows  # one prompt per row, shared by the pipelines of its group
    assert most[0] <= 5 < rows  # the row window (concurrency 1: 5 rows), not the manifest


# ------------------------------------------------------------------ workers die with the CLI


def _children(pid: int) -> list[int]:
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid:
            found.append(int(entry))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")  # a zombie has ended (its new parent may not reap it)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc (Linux)")
def test_pool_workers_and_the_resource_tracker_die_with_a_killed_sweep(tmp_path: Path) -> None:
    manifest = make_manifest(tmp_path, copies=6)
    run = tmp_path / "run"
    command = [
        sys.executable,
        "-m",
        "prompt2craft",
        *cli(str(manifest), "--out", str(run), "--executor", "local", "--concurrency", "2"),
    ]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    sweep_process = subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env
    )
    try:
        deadline = time.monotonic() + 120
        children: list[int] = []
        while time.monotonic() < deadline and sweep_process.poll() is None:
            children = _children(sweep_process.pid)
            judged = (run / "run.jsonl").exists() and count(run, "attempt") >= 1
            if len(children) >= 3 and judged:  # 2 workers and the tracker, judging
                break
            time.sleep(0.2)
        assert sweep_process.poll() is None, "the sweep ended before it could be killed"
        assert len(children) >= 2, f"no pool workers seen: {children}"
        grandchildren = [g for c in children for g in _children(c)]
        os.kill(sweep_process.pid, signal.SIGKILL)
        sweep_process.wait()
        deadline = time.monotonic() + 5
        left = children + grandchildren
        while time.monotonic() < deadline:
            left = [pid for pid in left if _alive(pid)]
            if not left:
                break
            time.sleep(0.1)
        assert not left, f"still alive 5 s after kill -9: {left}"
    finally:
        if sweep_process.poll() is None:
            sweep_process.kill()
            sweep_process.wait()


def test_json_of_a_bad_row_names_its_row(tmp_path: Path) -> None:
    manifest = make_manifest(tmp_path, categories=TWO)
    (tmp_path / f"{TWO[0]}-0.png").write_bytes(b"\x89PNG but not really")
    done = sweep(
        p2c.Pipeline(OFFLINE), manifest, out=tmp_path / "run", executor="thread", progress=False
    )
    assert done.input_errors == 1 and done.ok == 1 and "1 bad input rows" in str(done)
    record = next(r for r in read_records(tmp_path / "run") if r.get("status") == "input_error")
    assert json.dumps(record["error"])  # plain data
