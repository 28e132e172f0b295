"""docs/architecture.md: its "Where to add …" examples run as written, and its tree is the tree."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
from paths import REPO

DOC = (REPO / "docs" / "architecture.md").read_text(encoding="utf-8")
BLOCKS = re.findall(r"```python\n(.*?)```", DOC, re.S)


def test_the_doc_has_its_examples() -> None:
    assert len(BLOCKS) >= 2


@pytest.mark.parametrize("block", BLOCKS, ids=[f"block{i}" for i in range(len(BLOCKS))])
def test_each_example_runs_in_a_fresh_interpreter(block: str) -> None:
    # a fresh process: the examples register components, which must not leak into other tests
    check = "\nassert (globals().get('result') or globals()['verdict']).ok\n"
    run = subprocess.run(
        [sys.executable, "-c", block + check], capture_output=True, text=True, cwd=REPO
    )
    assert run.returncode == 0, run.stderr[-2000:]


def test_every_package_of_the_tree_is_in_the_doc() -> None:
    packages = sorted(
        path.parent.relative_to(REPO / "prompt2craft").as_posix()
        for path in (REPO / "prompt2craft").rglob("__init__.py")
        if path.parent != REPO / "prompt2craft"
    )
    tree = DOC.split("## The tree", 1)[1].split("## Layers", 1)[0]
    missing = [name for name in packages if name.rsplit("/", 1)[-1] + "/" not in tree]
    assert not missing, f"docs/architecture.md's tree lacks {missing}"
