"""A sweep as a user runs it: ``prompt2craft evaluate`` in a fresh process against a loopback LLM.

The loopback OpenAI-compatible server (no network, no key) waits ``--latency`` seconds per
request and answers like a sampling model: for the category the prompt names, the offline
planner's seeded variation of the template at temperature ``--temperature`` (0.7: some answers
pass, others fail format, position or physics, so re-prompts, feedback and every stage are
exercised; the nth request with the same prompt gets the nth variation, as resampling a real
model gives new answers). The manifest holds ``--copies`` copies of each of the eight example
photos (distinct files), run with the paper's four strategies.

Measured per backend (the light ``openai_compatible`` one that ``--api-base`` picks, and
``--backend litellm``), each command timed from its launch (interpreter, imports, litellm's
included):
- ``first request``: from the launch to the first request the server receives
  (target <= 1 s);
- ``wall`` against ``bound`` = max(requests x latency / concurrency, the longest chain's
  requests x latency): no driver making these requests at that concurrency finishes sooner;
  the ratio is the sweep's overhead (interpreter and imports, the worker pool's start, prompt
  and image encoding, judging, the run log with fsync) plus what the chains' order costs
  (a re-prompt waits for the answer before it). ``greedy``: for reference, the same requests
  scheduled in the log's order with zero overhead;
- the answers' verdicts (passed, or the stage that failed) from the run log.

    python benchmarks/sweep.py [--copies 4] [--latency 3] [--concurrency 16] [--executor local]
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from timing import run_recorded

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

BACKENDS = ("openai_compatible", "litellm")
FIRST_REQUEST_TARGET_S = 1.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, default=4, help="copies of each example photo")
    parser.add_argument("--latency", type=float, default=3.0, help="seconds per answer")
    parser.add_argument("--concurrency", type=int, default=16)
    parser.add_argument("--executor", default="local")
    parser.add_argument("--temperature", type=float, default=0.7)
    args = parser.parse_args()

    from loopback_llm import LoopbackLLM, Reply

    server = LoopbackLLM().start()
    responder = Responder(args.temperature, args.latency, Reply)
    work = Path(tempfile.mkdtemp(prefix="p2c-sweep-bench-"))
    try:
        manifest = _manifest(work, args.copies)
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env.update(PROMPT2CRAFT_FORBID_NETWORK_LLM="1", LOOPBACK_KEY="sk-benchmark")
        print(
            f"{args.copies * 8} images (8 categories x {args.copies}), strategies none, "
            f"resample, feedback_presim, feedback; {args.latency:g} s per answer, concurrency "
            f"{args.concurrency}, executor {args.executor}, answers at temperature "
            f"{args.temperature:g}"
        )
        print(_load("before"))
        header = (
            f"{'backend':18} {'first req s':>11} {'wall s':>7} {'requests':>8} {'bound s':>7} "
            f"{'greedy s':>8} {'ratio':>5}  verdicts"
        )
        print(header)
        firsts = []
        for backend in BACKENDS:
            server.reset()
            responder.seen.clear()
            server.responder = responder
            out = work / f"run-{backend}"
            command = [
                sys.executable, "-m", "prompt2craft", "evaluate", str(manifest),
                "--out", str(out), "--llm", "openai/loopback-model",
                "--api-base", server.url, "--api-key-env", "LOOPBACK_KEY",
                "--backend", backend, "--concurrency", str(args.concurrency),
                "--executor", args.executor, "--quiet",
            ]  # fmt: skip
            start = time.perf_counter()
            done = subprocess.run(command, env=env, cwd=ROOT, capture_output=True, text=True)
            wall = time.perf_counter() - start
            if done.returncode != 0:
                raise SystemExit(f"{backend}: exit {done.returncode}\n{done.stderr[-2000:]}")
            arrivals = [r.time for r in server.requests]
            first = min(arrivals) - start
            firsts.append(first)
            greedy, longest = _schedule(out, args.latency, args.concurrency)
            bound = max(len(arrivals) * args.latency / args.concurrency, longest * args.latency)
            print(
                f"{backend:18} {first:11.2f} {wall:7.2f} {len(arrivals):8d} {bound:7.2f} "
                f"{greedy:8.2f} {wall / bound:5.2f}  {_verdicts(out)}"
            )
        print(_load("after"))
        for backend, first in zip(BACKENDS, firsts, strict=True):
            met = "met" if first <= FIRST_REQUEST_TARGET_S else "MISSED"
            print(f"{backend}: first request within {FIRST_REQUEST_TARGET_S:g} s: {met}")
    finally:
        server.stop()
        shutil.rmtree(work, ignore_errors=True)


class Responder:
    """Answers a request like a sampling model: the planner's variation for the prompt's
    category, the nth one for the nth request with the same prompt."""

    def __init__(self, temperature: float, latency: float, reply: Any) -> None:
        from prompt2craft.llm.offline.planner import TemplatePlanner

        self.planner = TemplatePlanner(temperature=temperature)
        self.latency = latency
        self.reply = reply
        self.seen: collections.Counter[str] = collections.Counter()

    def __call__(self, received: Any) -> Any:
        from prompt2craft.model.exchange import LLMRequest

        text = json.dumps((received.body or {}).get("messages", []))
        digest = hashlib.sha256(text.encode()).hexdigest()
        self.seen[digest] += 1
        names = ("bookshelf", "bus", "chair", "hammer", "scooter", "skateboard", "table", "truck")
        category = max(names, key=lambda name: text.count(f" {name}"))
        request = LLMRequest(
            messages=({"role": "user", "content": digest},),
            category=category,
            seed=int(digest[:8], 16),
            attempt=self.seen[digest] - 1,
        )
        answer = self.planner.complete(request).text
        return self.reply(text=answer, delay_s=self.latency)


def _load(when: str) -> str:
    values = " ".join(f"{value:.2f}" for value in os.getloadavg())
    return f"load average {values} ({when}); {os.cpu_count()} CPUs"


def _manifest(work: Path, copies: int) -> Path:
    rows = ["image,category"]
    images = ROOT / "examples" / "images"
    for line in (images / "manifest.csv").read_text().splitlines()[1:]:
        name, category = line.split(",")
        data = (images / name).read_bytes()
        for copy in range(copies):
            target = work / f"{category}-{copy}.png"
            target.write_bytes(data + b"\0" * copy)  # distinct files, the same picture
            rows.append(f"{target.name},{category}")
    manifest = work / "manifest.csv"
    manifest.write_text("\n".join(rows) + "\n")
    return manifest


def _schedule(run: Path, latency: float, concurrency: int) -> tuple[float, int]:
    """The same requests (the run log's chains) with zero overhead: the wall time of a greedy
    schedule in the log's order (each request takes ``latency``, at most ``concurrency`` at
    once, a re-prompt ready the moment the answer before it in its chain arrives, judging free;
    a reference, not a bound: another order can finish sooner), and the longest chain's
    number of requests."""
    import heapq

    from prompt2craft.evaluation.runlog import read_records

    records = list(read_records(run))
    requested = {r["key"] for r in records if r.get("type") == "answer"}
    before: dict[str, str | None] = {}
    for record in records:
        if record.get("type") == "trial":
            chain = [key for key in record.get("attempts", []) if key in requested]
            for previous, key in zip([None, *chain], chain, strict=False):
                before.setdefault(key, previous)
    depth: dict[str, int] = {}
    for key, previous in before.items():  # a chain's keys come in order
        depth[key] = 1 + (depth.get(previous, 0) if previous is not None else 0)
    order = {key: i for i, key in enumerate(before)}
    after: dict[str | None, list[str]] = collections.defaultdict(list)
    for key, previous in before.items():
        after[previous].append(key)
    ready = [(0.0, order[key], key) for key in after[None]]
    heapq.heapify(ready)
    running: list[float] = []  # finish times of the requests in flight
    end = 0.0
    while ready:
        at, _, key = heapq.heappop(ready)
        if len(running) == concurrency:
            at = max(at, heapq.heappop(running))
        done = at + latency
        heapq.heappush(running, done)
        end = max(end, done)
        for following in after[key]:
            heapq.heappush(ready, (done, order[following], following))
    return end, max(depth.values(), default=0)


def _verdicts(run: Path) -> str:
    from prompt2craft.evaluation.runlog import read_records

    counts: collections.Counter[str] = collections.Counter()
    for record in read_records(run):
        if record.get("type") == "attempt":
            verdict = record.get("verdict") or {}
            counts[verdict.get("failed_stage") or "passed"] += 1
    return ", ".join(f"{name} {count}" for name, count in counts.most_common())


if __name__ == "__main__":
    run_recorded(main)
