"""The offline demo of docs/evaluation.md: evaluate + report of the example images, timed.

Runs, in a temporary folder, exactly the demo's commands (the example manifest, 8 images, 4
draws at temperature 0.8, strategies none, resample, feedback and repair+resample), then
``report --no-renders``, ``report`` (renders drawn, the first time) and ``report`` again
(renders cached), and prints each command's wall time and Table I's Overall row (success %
per strategy and the share repaired). The network guard is on: the offline planner only.
"""

from __future__ import annotations

import csv
import os
import subprocess
import tempfile
import time
from pathlib import Path

from timing import run_recorded

REPO = Path(__file__).resolve().parents[1]
EVALUATE = [
    "prompt2craft", "evaluate", str(REPO / "examples" / "images" / "manifest.csv"),
    "--out", "run-demo", "--temperature", "0.8", "--draws", "4",
    "--strategy", "none", "--strategy", "resample", "--strategy", "feedback",
    "--strategy", "repair+resample",
]  # fmt: skip


def timed(command: list[str], cwd: Path) -> float:
    env = {**os.environ, "PROMPT2CRAFT_FORBID_NETWORK_LLM": "1"}
    start = time.perf_counter()
    subprocess.run(command, cwd=cwd, env=env, check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        report = ["prompt2craft", "report", "run-demo"]
        # the same sweep without repair+resample (another run folder): what the repair
        # searches cost, measured in the same run
        no_repair = [*EVALUATE[:4], "run-no-repair", *EVALUATE[5:-2]]
        for label, command in (
            ("evaluate (4 strategies x 8 images x 4 draws)", EVALUATE),
            ("evaluate, the same without repair+resample", no_repair),
            ("report --no-renders", [*report, "--no-renders"]),
            ("report (renders, first time)", report),
            ("report (renders cached)", report),
        ):
            print(f"{label + ':':46} {timed(command, work):6.1f} s")
        renders = len(list((work / "run-demo" / "report" / "renders").glob("*.png")))
        print(f"distinct final crafts rendered: {renders}")
        with open(work / "run-demo" / "report" / "table1.csv", newline="") as file:
            rows = list(csv.reader(file))
        header = rows[0]
        overall = next(row for row in rows if row[0].startswith("Overall (mean"))
        print("Table I, Overall (mean of classes):")
        for name, value in zip(header[1:], overall[1:], strict=False):
            print(f"  {name}: {value}")


if __name__ == "__main__":
    run_recorded(main)
