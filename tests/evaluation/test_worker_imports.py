"""A judging worker imports only what judging uses (issue 22): not trimesh (0.7 s and 58 MiB per
worker), Pillow or litellm."""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import subprocess
import sys

import prompt2craft as p2c
from prompt2craft.evaluation.executors import _judge_job, watch_parent

UNUSED = ("trimesh", "litellm", "PIL")


def _loaded() -> list[str]:
    return sorted(name for name in UNUSED if name in sys.modules)


def test_a_local_worker_judges_without_trimesh_pillow_or_litellm() -> None:
    judge = p2c.Pipeline({"type": "offline"}).judge_for("truck")
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(
        1, mp_context=context, initializer=watch_parent, initargs=(os.getpid(),)
    ) as pool:
        text, _ = pool.submit(
            _judge_job, judge, p2c.get_category("truck").template_json(), 0
        ).result()
        pool.submit(_judge_job, judge, "not a plan", 0).result()
        assert '"ok":true' in text.replace(" ", "")
        assert pool.submit(_loaded).result() == []


def test_warm_up_imports_only_what_judging_uses() -> None:
    code = (
        "import sys; from prompt2craft.evaluation.executors import warm_up; warm_up(); "
        f"print(sorted(n for n in {UNUSED!r} if n in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
