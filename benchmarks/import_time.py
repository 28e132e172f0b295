"""Wall time of ``import prompt2craft`` in fresh interpreters, against ``import pydantic``."""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

from timing import run_recorded

TARGET_S = 0.5
"""Target median wall time of ``python -c "import prompt2craft"`` (interpreter start included)."""


def time_statement(statement: str, runs: int) -> list[float]:
    """Wall times (s) of ``python -c statement`` over ``runs`` fresh subprocesses."""
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", statement], check=True)
        times.append(time.perf_counter() - start)
    return times


def main(argv: list[str] | None = None) -> int:
    """Measure and print median and min for each statement; exit 1 if the target is missed."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("-n", "--runs", type=int, default=10, help="subprocesses per statement")
    args = parser.parse_args(argv)

    statements = {
        "python (startup only)": "pass",
        "import pydantic": "import pydantic",
        "import prompt2craft": "import prompt2craft",
    }
    results = {}
    time_statement("import prompt2craft", 1)  # warm the file-system cache and .pyc files
    for label, statement in statements.items():
        times = time_statement(statement, args.runs)
        results[label] = (statistics.median(times), min(times))
        print(f"{label:<24} median {results[label][0]:.3f} s  min {results[label][1]:.3f} s")

    ours, baseline = results["import prompt2craft"][0], results["import pydantic"][0]
    print(f"ratio prompt2craft / pydantic (median): {ours / baseline:.2f}")
    verdict = "met" if ours < TARGET_S else "MISSED"
    print(f"target: import prompt2craft < {TARGET_S} s (median, {args.runs} runs): {verdict}")
    return 0 if ours < TARGET_S else 1


if __name__ == "__main__":
    raise SystemExit(run_recorded(main))
