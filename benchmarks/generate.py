"""Benchmark ``generate``: offline per category (CLI and in-process), and best-of-N concurrency.

Part 1, per category (offline planner, the README's main job):
- ``cli``: wall time of ``prompt2craft generate IMAGE --category C --out DIR --quiet`` in a fresh
  process (what a user waits for), the median of ``--repeat`` runs;
- in-process (warm, after one run): ``run`` (``Pipeline.run``: prompt, planner, every stage) and
  ``save`` (``CraftResult.save``: JSON, GLB, MJCF, PNG render);
- ``start`` = (cli - run - save) / cli: the share of start-up (interpreter, imports, first-use
  initialisation of MuJoCo, coal, manifold3d and OpenGL), with ``python -c pass`` shown for
  scale.
Target: cli <= 1.0 s per category on 2 cores.

Part 2, best-of-N against a loopback OpenAI-compatible server (real HTTP through litellm) that
adds a fixed latency to every answer: ``samples`` chains, ``resample`` with answers that always
fail format (3 requests per chain), ``concurrency`` requests in flight. The ideal wall time is
latency x requests / concurrency; target: wall <= 1.2 x ideal.

Run: python benchmarks/generate.py [--repeat N] [--latency S]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from timing import run_recorded

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))  # the loopback server of the test suite


def wall_s(command: list[str], repeat: int) -> float:
    """Median wall time (s) of a command in a fresh process."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def per_category(repeat: int) -> None:
    import prompt2craft as p2c

    exe = [sys.executable]
    print(f"interpreter start (python -c pass): {wall_s([*exe, '-c', 'pass'], repeat):.3f} s")
    print(
        f"{'category':<11} {'cli s':>6} {'start':>6} {'run s':>6} {'save s':>6} "
        f"{'attempts':>8}  result"
    )
    pipe = p2c.Pipeline()
    pipe.run("hammer")  # warm the in-process imports once
    walls = []
    with tempfile.TemporaryDirectory() as folder:
        for category in sorted(p2c.categories.names()):
            image = REPO / "examples" / "images" / f"{category}.png"
            out = Path(folder) / category
            command = [*exe, "-m", "prompt2craft", "generate", str(image), "--category",
                       category, "--out", str(out), "--quiet"]  # fmt: skip
            cli = wall_s(command, repeat)
            walls.append(cli)
            start = time.perf_counter()
            result = pipe.run(category, image=image)
            run = time.perf_counter() - start
            start = time.perf_counter()
            result.save(Path(folder) / f"{category}-inprocess")
            save = time.perf_counter() - start
            start_share = (cli - run - save) / cli
            print(
                f"{category:<11} {cli:>6.3f} {start_share:>6.0%} {run:>6.3f} {save:>6.3f} "
                f"{result.requests:>8}  {'ok' if result.ok else result.verdict}"
            )
    print(
        f"cli median {statistics.median(walls):.3f} s, max {max(walls):.3f} s "
        f"(target <= 1.0 s per category)"
    )


def best_of_n(latency_s: float) -> None:
    import os

    from loopback_llm import LoopbackLLM, Reply

    import prompt2craft as p2c

    os.environ.setdefault("PROMPT2CRAFT_FORBID_NETWORK_LLM", "1")
    server = LoopbackLLM().start()
    try:
        server.default = Reply(text="no plan here", delay_s=latency_s)
        backend = {"type": "litellm", "model": "openai/bench", "api_base": server.url,
                   "api_key": "sk-bench"}  # fmt: skip
        p2c.Pipeline(backend, strategy="none").run("hammer")  # import litellm, warm the client
        print(f"\nbest-of-N over loopback HTTP, {latency_s:.2f} s per answer, resample (3 each)")
        print(
            f"{'samples':>7} {'conc':>5} {'requests':>8} {'ideal s':>8} {'wall s':>7} {'ratio':>6}"
        )
        for samples, concurrency in ((1, 1), (4, 4), (8, 4), (8, 8), (16, 8)):
            server.reset()
            server.default = Reply(text="no plan here", delay_s=latency_s)
            pipe = p2c.Pipeline(
                backend, strategy="resample", samples=samples, concurrency=concurrency
            )
            start = time.perf_counter()
            result = pipe.run("hammer")
            wall = time.perf_counter() - start
            ideal = latency_s * result.requests / concurrency
            print(
                f"{samples:>7} {concurrency:>5} {result.requests:>8} {ideal:>8.2f} {wall:>7.2f} "
                f"{wall / ideal:>6.2f}"
            )
        print("target: ratio <= 1.2")
    finally:
        server.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="CLI runs per category (median)")
    parser.add_argument("--latency", type=float, default=0.5, help="loopback answer delay (s)")
    args = parser.parse_args()
    per_category(args.repeat)
    best_of_n(args.latency)


if __name__ == "__main__":
    run_recorded(main)
