"""Benchmark ``generate``: offline per category (CLI and in-process), and best-of-N concurrency.

Part 1, per category (offline planner, the README's main job,
``prompt2craft generate IMAGE --category C --config configs/default.toml --out DIR``):
- ``cli``: wall time of that command in a fresh process (what a user waits for), and ``cpu``
  its CPU time (user + system, all threads: steadier than wall on a busy machine);
- ``floor``: ``python -c "import mujoco, numpy, pydantic"`` (the engines' own import) measured
  in the same rounds, interleaved with the CLI runs, and ``ratio`` = cli / floor;
- each the median of ``--repeat`` rounds; the load average before and after is printed;
- in-process (warm, after one run): ``run`` (``Pipeline.run``: prompt, planner, every stage) and
  ``save`` (``CraftResult.save``: JSON, GLB, MJCF, PNG render).
Targets: cli <= 1.0 s and ratio <= 2.5 for every category (2 cores).

The fresh processes may write and reuse bytecode (``PYTHONDONTWRITEBYTECODE`` is removed from
their environment and one untimed run comes first), as an installed package does (pip compiles
it); the floor's packages are installed, so they always load from bytecode.

Part 1b, ``CraftResult`` display in a notebook (``_repr_html_``, with its 320 x 240 picture), in
a fresh process: the first display of a first and of a second result, and the median of later
ones. Target: later ones <= 0.1 s.

Part 2, best-of-N against a loopback OpenAI-compatible server (real HTTP through litellm) that
adds a fixed latency to every answer: ``samples`` chains, ``resample`` with answers that parse,
are placed and simulated and always fail the hit test (3 requests per chain, each judged by
every stage), ``concurrency`` requests in flight. The ideal wall time is the largest of the
answers' wait (latency x requests / concurrency), the judging (the attempts' stage times over
min(concurrency, CPUs)) and one chain in sequence (its requests' latency and judging); target:
wall <= 1.2 x ideal.

Run: python benchmarks/generate.py [--repeat N] [--latency S] [--categories C ...]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from timing import run_recorded

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))  # the loopback server of the test suite

CPUS = os.cpu_count() or 1

CLI_TARGET_S = 1.0
"""Most wall time of the main job, per category (s)."""

RATIO_TARGET = 2.5
"""Most wall time of the main job, as a multiple of the import floor measured beside it."""

DISPLAY_TARGET_S = 0.1
"""Most time of a ``CraftResult`` display after the first (s)."""

FLOOR = [sys.executable, "-c", "import mujoco, numpy, pydantic"]
"""The import floor: what any program that simulates with MuJoCo and validates with pydantic
pays before doing anything."""

ENV = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}


def timed(command: list[str]) -> tuple[float, float]:
    """Wall and CPU time (s; user + system of the child and its threads) of one fresh run."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, env=ENV, cwd=REPO)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return wall, cpu


def wall_s(command: list[str], repeat: int) -> float:
    """Median wall time (s) of a command in a fresh process."""
    return statistics.median(timed(command)[0] for _ in range(repeat))


def cli_command(category: str, out: Path) -> list[str]:
    image = REPO / "examples" / "images" / f"{category}.png"
    config = REPO / "configs" / "default.toml"
    return [sys.executable, "-m", "prompt2craft", "generate", str(image), "--category", category,
            "--config", str(config), "--out", str(out), "--quiet"]  # fmt: skip


def load() -> str:
    return "load average " + " ".join(f"{value:.2f}" for value in os.getloadavg())


def per_category(repeat: int, categories: list[str] | None) -> None:
    import prompt2craft as p2c

    names = categories or sorted(p2c.categories.names())
    print(f"{load()} (before); {os.cpu_count()} CPUs")
    start_s = wall_s([sys.executable, "-c", "pass"], repeat)
    print(f"interpreter start (python -c pass): {start_s:.3f} s")
    print(
        f"{'category':<11} {'cli s':>6} {'cpu s':>6} {'floor s':>7} {'ratio':>6} {'run s':>6} "
        f"{'save s':>6} {'attempts':>8}  result"
    )
    pipe = p2c.Pipeline()
    pipe.run("hammer")  # warm the in-process imports once
    walls, ratios = [], []
    with tempfile.TemporaryDirectory() as folder:
        timed(cli_command(names[0], Path(folder) / "warm"))  # bytecode written, caches warm
        for category in names:
            out = Path(folder) / category
            clis, cpus, floors = [], [], []
            for _ in range(repeat):  # interleaved, so both see the same machine
                wall, cpu = timed(cli_command(category, out))
                clis.append(wall)
                cpus.append(cpu)
                floors.append(timed(FLOOR)[0])
            cli, floor = statistics.median(clis), statistics.median(floors)
            ratio = cli / floor
            walls.append(cli)
            ratios.append(ratio)
            start = time.perf_counter()
            result = pipe.run(category, image=REPO / "examples" / "images" / f"{category}.png")
            run = time.perf_counter() - start
            start = time.perf_counter()
            result.save(Path(folder) / f"{category}-inprocess")
            save = time.perf_counter() - start
            print(
                f"{category:<11} {cli:>6.3f} {statistics.median(cpus):>6.3f} {floor:>7.3f} "
                f"{ratio:>6.2f} {run:>6.3f} {save:>6.3f} {result.requests:>8}  "
                f"{'ok' if result.ok else result.verdict}"
            )
    met = max(walls) <= CLI_TARGET_S and max(ratios) <= RATIO_TARGET
    print(
        f"cli median {statistics.median(walls):.3f} s, max {max(walls):.3f} s (target <= "
        f"{CLI_TARGET_S} s); ratio median {statistics.median(ratios):.2f}, max "
        f"{max(ratios):.2f} (target <= {RATIO_TARGET}): {'met' if met else 'MISSED'}"
    )
    print(f"{load()} (after)")


_DISPLAY = """
import json, statistics, sys, time
import prompt2craft as p2c
rows = []
for category in sys.argv[2:]:
    result = p2c.Pipeline().run(category)
    start = time.perf_counter()
    result._repr_html_()
    first = time.perf_counter() - start
    later = []
    for _ in range(int(sys.argv[1])):
        start = time.perf_counter()
        result._repr_html_()
        later.append(time.perf_counter() - start)
    rows.append([category, first, statistics.median(later)])
print(json.dumps(rows))
"""


def display(repeat: int) -> None:
    """``CraftResult._repr_html_`` in a fresh process (as a new notebook kernel): the first
    display of a first result (the process's first render), of a second result (the OpenGL
    context reused), and the later displays of each."""
    print("\nCraftResult display in a notebook (_repr_html_, a 320 x 240 picture; fresh process)")
    print(f"{'result':<18} {'first s':>8} {'later s':>8}")
    done = subprocess.run(
        [sys.executable, "-c", _DISPLAY, str(max(repeat, 5)), "truck", "hammer"],
        check=True, capture_output=True, text=True, env=ENV, cwd=REPO,
    )  # fmt: skip
    rows = json.loads(done.stdout.strip().splitlines()[-1])
    for (category, first, later), which in zip(rows, ("1st result", "2nd result"), strict=True):
        print(f"{which + ' ' + category:<18} {first:>8.3f} {later:>8.4f}")
    met = max(later for _, _, later in rows) <= DISPLAY_TARGET_S
    print(f"target: later displays <= {DISPLAY_TARGET_S} s: {'met' if met else 'MISSED'}")


def _fails_physics() -> str:
    """An answer for a hammer that parses, is placed and simulated, and fails the hit test (the
    bookshelf's template: ``physics.hit.missed``), so every request is judged by every stage."""
    import prompt2craft as p2c

    answer = p2c.get_category("bookshelf").template_json()
    verdict = p2c.judge(answer, category="hammer")
    if verdict.failed_stage != "physics":
        raise SystemExit(f"the benchmark's answer should fail physics: {verdict.summary()}")
    return answer


def _timed_judge(answer: str) -> float:
    """Wall time of judging ``answer`` as a hammer alone, in this process (s)."""
    import prompt2craft as p2c

    start = time.perf_counter()
    p2c.judge(answer, category="hammer")
    return time.perf_counter() - start


def best_of_n(latency_s: float) -> None:
    import os

    from loopback_llm import LoopbackLLM, Reply

    import prompt2craft as p2c

    os.environ.setdefault("PROMPT2CRAFT_FORBID_NETWORK_LLM", "1")
    server = LoopbackLLM().start()
    try:
        answer = _fails_physics()
        judge_s = statistics.median(_timed_judge(answer) for _ in range(3))
        server.default = Reply(text=answer, delay_s=latency_s)
        backend = {"type": "litellm", "model": "openai/bench", "api_base": server.url,
                   "api_key": "sk-bench"}  # fmt: skip
        p2c.Pipeline(backend, strategy="none").run("hammer")  # import litellm, warm the client
        print(f"\nbest-of-N over loopback HTTP, {latency_s:.2f} s per answer, resample (3 each)")
        print(
            f"{'samples':>7} {'conc':>5} {'requests':>8} {'wait s':>7} {'judge s':>8} "
            f"{'ideal s':>8} {'wall s':>7} {'ratio':>6}"
        )
        for samples, concurrency in ((1, 1), (4, 4), (8, 4), (8, 8), (16, 8)):
            server.reset()
            server.default = Reply(text=answer, delay_s=latency_s)
            pipe = p2c.Pipeline(
                backend, strategy="resample", samples=samples, concurrency=concurrency
            )
            start = time.perf_counter()
            result = pipe.run("hammer")
            wall = time.perf_counter() - start
            wait = latency_s * result.requests / concurrency
            judged = judge_s * result.requests  # each answer judged alone, in sequence
            per_chain = result.requests // samples
            chain = per_chain * (latency_s + judge_s)
            ideal = max(wait, judged / min(concurrency, CPUS), chain)
            print(
                f"{samples:>7} {concurrency:>5} {result.requests:>8} {wait:>7.2f} {judged:>8.2f} "
                f"{ideal:>8.2f} {wall:>7.2f} {wall / ideal:>6.2f}"
            )
        print(
            f"wait: latency x requests / concurrency; judge: requests x {judge_s:.3f} s (one "
            f"answer judged alone); ideal: the largest of wait, judge over min(concurrency, "
            f"{CPUS} CPUs) and one chain's requests and judging in sequence; target: ratio <= 1.2"
        )
    finally:
        server.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="CLI runs per category (median)")
    parser.add_argument("--latency", type=float, default=0.5, help="loopback answer delay (s)")
    parser.add_argument("--categories", nargs="*", help="only these categories (default: all)")
    parser.add_argument("--no-best-of-n", action="store_true", help="skip part 2")
    args = parser.parse_args()
    per_category(args.repeat, args.categories)
    display(args.repeat)
    if not args.no_best_of_n:
        best_of_n(args.latency)


if __name__ == "__main__":
    run_recorded(main)
