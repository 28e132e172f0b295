"""Sweep overhead against the ideal, with the loopback LLM server (no network, no key).

Every request waits LATENCY seconds at the server and answers with a valid craft, so the ideal
wall time of a sweep is requests x LATENCY / concurrency; the ratio measured / ideal is the
driver's overhead (logging with fsync, judging on the executor, scheduling). Target <= 1.2x.

    python benchmarks/sweep.py [--images 32] [--latency 3] [--concurrency 16] [--executor thread]

Measured on the 2-core box (litellm imported before timing): 3 s per answer, 32 images, 16 in
flight: 1.25x with local processes, 1.33x with threads; at 0.5 s per answer 2.8x, since the
driver's own CPU work (prompt and image encoding on the event loop, litellm's per-call work,
judging ~50 ms a craft) no longer hides behind the wait. With a real provider's latency
(seconds to minutes) the ratio approaches 1.

Also prints the validation throughput (crafts judged per second per worker) of the executor.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from timing import run_recorded

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--images", type=int, default=32)
    parser.add_argument("--latency", type=float, default=3.0)
    parser.add_argument("--concurrency", type=int, default=16)
    parser.add_argument("--executor", default="local")
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()

    from loopback_llm import LoopbackLLM, Reply

    import prompt2craft as p2c
    from prompt2craft.evaluation.sweep import sweep

    os.environ["PROMPT2CRAFT_FORBID_NETWORK_LLM"] = "1"
    os.environ["LOOPBACK_KEY"] = "sk-benchmark"
    server = LoopbackLLM().start()
    server.default = Reply(text=p2c.get_category("table").template_json(), delay_s=args.latency)
    backend = {
        "type": "litellm",
        "model": "openai/loopback-model",
        "api_base": server.url,
        "api_key_env": "LOOPBACK_KEY",
    }
    work = Path(tempfile.mkdtemp(prefix="p2c-sweep-bench-"))
    try:
        image = (ROOT / "examples" / "images" / "table.png").read_bytes()
        lines = ["image,category"]
        for index in range(args.images):
            (work / f"t{index}.png").write_bytes(image + b"\0" * index)
            lines.append(f"t{index}.png,table")
        (work / "m.csv").write_text("\n".join(lines) + "\n")
        base = p2c.Pipeline(backend)
        # Import litellm and open its client outside the timed run (~3 s on this machine): the
        # ideal counts only the requests' latency.
        server.default = Reply(text="warm up")
        base.llm.complete(_request())
        server.default = Reply(text=p2c.get_category("table").template_json(), delay_s=args.latency)
        pipes = [
            base.replace(strategy=s) for s in ("none", "resample", "feedback-presim", "feedback")
        ]
        start = time.perf_counter()
        result = sweep(
            pipes,
            work / "m.csv",
            out=work / "run",
            concurrency=args.concurrency,
            executor=args.executor,
            workers=args.workers,
            progress=False,
        )
        wall = time.perf_counter() - start
        ideal = result.requested * args.latency / args.concurrency
        print(result)
        print(
            f"requests {result.requested}, latency {args.latency} s, concurrency "
            f"{args.concurrency}: wall {wall:.2f} s, ideal {ideal:.2f} s, "
            f"overhead {wall / ideal:.2f}x (executor {args.executor}, pool start included)"
        )
        from prompt2craft.evaluation.runlog import read_records

        records = read_records(work / "run")
        judged = [r["judge_s"] for r in records if r["type"] == "attempt"]
        waits = sorted(
            r["response"]["latency_s"]
            for r in records
            if r["type"] == "attempt" and r.get("response")
        )
        if waits:
            # a request ~1 s over LATENCY is a TCP SYN retransmit: the loopback server's listen
            # backlog (socketserver's default, 5) overflows when 16 connections open at once
            print(
                f"request latency: median {waits[len(waits) // 2]:.2f} s, max {waits[-1]:.2f} s, "
                f"{sum(w > args.latency + 0.8 for w in waits)} over {args.latency + 0.8:.1f} s"
            )
        if judged:
            mean = sum(judged) / len(judged)
            print(
                f"validation: {len(judged)} crafts, {mean * 1000:.0f} ms each = "
                f"{1 / mean:.1f} crafts/s per worker"
            )
    finally:
        server.stop()
        shutil.rmtree(work, ignore_errors=True)


def _request():  # type: ignore[no-untyped-def]
    from prompt2craft.model.exchange import LLMRequest

    return LLMRequest(messages=({"role": "user", "content": "warm up"},))


if __name__ == "__main__":
    run_recorded(main)
