"""Timing helpers shared by the benchmark scripts (run them as ``python benchmarks/NAME.py``)."""

from __future__ import annotations

import datetime
import io
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TextIO


def median_ms(function: Callable[[], object], repeat: int) -> float:
    """Median wall time of ``function()`` over ``repeat`` calls (ms)."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1000


RESULTS_DIR = Path(__file__).parent / "results"
"""Where each benchmark writes what it printed: ``results/<name>.txt`` (the docs quote these)."""


class _Tee(io.TextIOBase):
    def __init__(self, *streams: TextIO) -> None:
        self.streams = streams

    def write(self, text: str) -> int:
        for stream in self.streams:
            stream.write(text)
        return len(text)

    def flush(self) -> None:
        for stream in self.streams:
            stream.flush()


def run_recorded(main: Callable[[], object]) -> object:
    """Run a benchmark's ``main`` printing to the screen and to ``results/<script>.txt``.

    The file starts with the command, the date, the machine (CPUs, Python) and the versions of
    the engines, so a figure quoted in the docs says where it came from. It is replaced only when
    the run finishes (an interrupted run leaves the last complete file).
    """
    script = Path(sys.argv[0]).stem
    captured = io.StringIO()
    original = sys.stdout
    sys.stdout = _Tee(original, captured)  # type: ignore[assignment]
    try:
        value = main()
    finally:
        sys.stdout = original
    from prompt2craft.versions import versions

    header = [
        f"# python benchmarks/{script}.py {' '.join(sys.argv[1:])}".rstrip(),
        f"# {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, {os.cpu_count()} CPUs, "
        f"{platform.machine()}, {platform.python_implementation()}",
        "# " + ", ".join(f"{name} {version}" for name, version in versions().items() if version),
        "",
    ]
    RESULTS_DIR.mkdir(exist_ok=True)
    target = RESULTS_DIR / f"{script}.txt"
    partial = target.with_suffix(".txt.partial")
    partial.write_text("\n".join(header) + captured.getvalue(), encoding="utf-8")
    partial.replace(target)
    return value
