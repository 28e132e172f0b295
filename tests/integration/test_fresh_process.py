"""What a user meets in a fresh process (no warm imports): threads importing mujoco at once,
best-of-N sampling from the CLI, and a sweep on a Dask LocalCluster from the CLI."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from paths import REPO

# Forty threads ask for mujoco 10 ms apart while the first one is still importing it (~0.2 s):
# before the fix, threads that came during the import got the partially initialised module
# from sys.modules and failed on ``MjSpec``.
_RACE = """
import sys, threading, time
from prompt2craft.stages.physics.mujoco_import import import_mujoco

errors = []

def work(delay):
    time.sleep(delay)
    try:
        import_mujoco().MjSpec
    except Exception as error:
        errors.append(repr(error))

threads = [threading.Thread(target=work, args=(i * 0.01,)) for i in range(40)]
for thread in threads:
    thread.start()
for thread in threads:
    thread.join()
print(errors[:1])
sys.exit(1 if errors else 0)
"""


def _run(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    env = {key: value for key, value in os.environ.items() if key != "PYTHONWARNINGS"}
    return subprocess.run(
        [sys.executable, *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=REPO,
        env=env,
        check=False,
    )


def test_threads_importing_mujoco_at_once_all_get_the_whole_module() -> None:
    done = _run("-c", _RACE)
    assert done.returncode == 0, done.stdout + done.stderr


def test_generate_best_of_four_in_a_fresh_process(tmp_path: Path) -> None:
    out = tmp_path / "truck"
    done = _run(
        "-m",
        "prompt2craft",
        "generate",
        str(REPO / "examples/images/truck.png"),
        "--category",
        "truck",
        "--samples",
        "4",
        "--out",
        str(out),
    )
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    attempts = json.loads((out / "attempts.json").read_text())
    assert attempts, "attempts.json lists the attempts"
    assert (out / "craft.json").is_file()


def test_evaluate_on_a_dask_local_cluster_from_the_cli(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    manifest = tmp_path / "manifest.csv"
    images = REPO / "examples/images"
    manifest.write_text(
        f"image,category\n{images / 'hammer.png'},hammer\n{images / 'table.png'},table\n"
    )
    run = tmp_path / "run"
    done = _run(
        "-m",
        "prompt2craft",
        "evaluate",
        str(manifest),
        "--out",
        str(run),
        "--executor",
        "dask",
        "--strategy",
        "none",
        "--quiet",
    )
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    assert "2/2 trials ok" in done.stdout
    records = [json.loads(line) for line in (run / "run.jsonl").read_text().splitlines()]
    trials = [record for record in records if record.get("type") == "trial"]
    assert len(trials) == 2 and all(trial["status"] == "ok" for trial in trials)
