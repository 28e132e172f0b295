"""Benchmark one real-LLM ``generate``: the request's cost, not litellm's import (issue 22).

Part 1, the CLI in fresh processes, interleaved in the same run (``--repeat`` rounds):
``prompt2craft generate IMAGE --category hammer --out DIR --quiet``

- ``offline``: the offline template planner (no HTTP);
- ``openai_compatible``: ``--llm openai/loopback-model --api-base URL`` (the light backend, the
  default for an explicit endpoint) against a loopback OpenAI-compatible server that answers at
  once with the category's template;
- ``litellm``: the same flags plus ``--backend litellm``.

Each row: median wall time, median CPU time (user + system) and the largest peak RSS of the
child. Target: openai_compatible <= offline + 1.5 s (median wall).

Part 2, in one process after the imports (warm: one call each first): the median wall time of
``backend.complete`` over ``--calls`` calls for each backend against the same server, so the
per-call overhead of litellm after its import is the difference; and the cost of
``_load_litellm()`` itself in a fresh process (wall, CPU, peak RSS).

Run: python benchmarks/llm_call.py [--repeat N] [--calls N]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from timing import run_recorded

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))  # the loopback server of the test suite

TARGET_S = 1.5
"""openai_compatible may cost at most this much more than offline (median wall, s)."""

CATEGORY = "hammer"


def run_child(command: list[str], env: dict[str, str]) -> tuple[float, float, float]:
    """Wall (s), CPU user + system (s) and peak RSS (MiB) of one child process."""
    start = time.perf_counter()
    child = subprocess.Popen(
        command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=REPO
    )
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    stderr = child.stderr.read().decode() if child.stderr else ""
    if child.stderr:
        child.stderr.close()
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        raise RuntimeError(f"{command} exited {child.returncode}: {stderr[-2000:]}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=5, help="CLI runs per variant")
    parser.add_argument("--calls", type=int, default=20, help="in-process calls per backend")
    args = parser.parse_args()

    from loopback_llm import LoopbackLLM, Reply

    import prompt2craft as p2c

    template = p2c.get_category(CATEGORY).template_json()
    server = LoopbackLLM().start()
    server.default = Reply(text=f"Here is the plan:\n```json\n{template}\n```")
    env = {**os.environ, "PROMPT2CRAFT_FORBID_NETWORK_LLM": "1"}  # loopback only
    image = REPO / "examples" / "images" / f"{CATEGORY}.png"
    model = ["--llm", "openai/loopback-model", "--api-base", server.url]
    variants = {
        "offline": [],
        "openai_compatible": model,
        "litellm": [*model, "--backend", "litellm"],
    }
    rows: dict[str, list[tuple[float, float, float]]] = {name: [] for name in variants}
    try:
        with tempfile.TemporaryDirectory() as folder:
            for round_ in range(args.repeat + 1):  # round 0 warms the caches, not counted
                for name, flags in variants.items():
                    out = Path(folder) / f"{name}-{round_}"
                    command = [sys.executable, "-m", "prompt2craft", "generate", str(image),
                               "--category", CATEGORY, "--out", str(out), "--quiet",
                               *flags]  # fmt: skip
                    measured = run_child(command, env)
                    if round_:
                        rows[name].append(measured)
        asked = server.count
        print(f"CLI generate --category {CATEGORY}, {args.repeat} runs each (interleaved), "
              f"loopback answering at once ({asked} requests)")  # fmt: skip
        print(f"{'variant':<20} {'wall (median)':>14} {'cpu (median)':>13} {'peak RSS':>10}")
        medians = {}
        for name, measured in rows.items():
            wall = statistics.median(m[0] for m in measured)
            cpu = statistics.median(m[1] for m in measured)
            rss = max(m[2] for m in measured)
            medians[name] = wall
            print(f"{name:<20} {wall:>12.2f} s {cpu:>11.2f} s {rss:>6.0f} MiB")
        light = medians["openai_compatible"] - medians["offline"]
        heavy = medians["litellm"] - medians["offline"]
        print(f"above offline: openai_compatible +{light:.2f} s, litellm +{heavy:.2f} s")
        verdict = "met" if light <= TARGET_S else "MISSED"
        print(f"target: openai_compatible <= offline + {TARGET_S} s: {verdict}")

        per_call(server, args.calls)
        load = [sys.executable, "-c",
                "import prompt2craft.llm.litellm_backend as m; m._load_litellm()"]  # fmt: skip
        costs = [run_child(load, env) for _ in range(3)]
        print(
            f"_load_litellm() in a fresh process (3 runs): wall "
            f"{statistics.median(c[0] for c in costs):.2f} s, cpu "
            f"{statistics.median(c[1] for c in costs):.2f} s, peak RSS "
            f"{max(c[2] for c in costs):.0f} MiB"
        )
    finally:
        server.stop()
    return 0 if light <= TARGET_S else 1


def per_call(server: object, calls: int) -> None:
    """Median wall time of one call per backend, after the imports and one warm-up call."""
    from prompt2craft.llm import LLMRequest
    from prompt2craft.llm.litellm_backend import LiteLLMBackend
    from prompt2craft.llm.openai_compatible import OpenAICompatibleBackend

    url = server.url  # type: ignore[attr-defined]
    request = LLMRequest(messages=({"role": "user", "content": "Build a hammer."},))
    print(f"\none call after the imports (median of {calls}, loopback answering at once)")
    results = {}
    for backend in (OpenAICompatibleBackend, LiteLLMBackend):
        made = backend("openai/loopback-model", api_base=url, api_key="sk-bench-123456")
        made.complete(request)  # warm-up: litellm's import and first-use set-up
        times = []
        for _ in range(calls):
            start = time.perf_counter()
            made.complete(request)
            times.append(time.perf_counter() - start)
        results[backend.name] = statistics.median(times) * 1000
        print(f"{backend.name:<20} {results[backend.name]:>8.1f} ms per call")
    overhead = results["litellm"] - results["openai_compatible"]
    print(f"litellm's overhead per call after import: {overhead:+.1f} ms")


if __name__ == "__main__":
    raise SystemExit(run_recorded(main))
