"""Importing prompt2craft (and its CLI) stays light: no heavy engine is imported at import time."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from paths import REPO

HEAVY_MODULES = ("litellm", "mujoco", "coal", "manifold3d", "trimesh", "PIL", "scipy")
"""Imported only inside the stage or backend that needs them (litellm alone takes seconds)."""


def heavy_modules_after(statement: str) -> list[str]:
    """Run ``statement`` in a fresh interpreter; return the heavy modules it left imported."""
    code = (
        "import json, sys\n"
        f"{statement}\n"
        f"heavy = {list(HEAVY_MODULES)!r}\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in heavy)))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize(
    "statement",
    [
        "import prompt2craft",
        "import prompt2craft.cli",
        "from prompt2craft.cli import build_parser; build_parser().format_help()",
    ],
)
def test_import_does_not_load_heavy_modules(statement: str) -> None:
    assert heavy_modules_after(statement) == []


def test_the_check_sees_a_heavy_import() -> None:
    """The probe itself works: importing a heavy module is reported."""
    assert "scipy" in heavy_modules_after("import scipy")


def test_readme_python_example_runs(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """The README's Python block runs as written, from any folder."""
    import re

    readme = (REPO / "README.md").read_text(encoding="utf-8")
    block = re.search(r"```python\n(.*?)```", readme, re.DOTALL)
    assert block, "README.md has no python block"
    monkeypatch.chdir(tmp_path)
    exec(compile(block.group(1), "README.md", "exec"), {})


def test_every_function_test_module_imports_on_its_own() -> None:
    """Importing any built-in test's module first works (a module that registers a test loads
    the built-ins, which import the others: no import cycle may hide there)."""
    from prompt2craft.stages.physics.functions.base import function_tests

    modules = function_tests._builtin_modules
    code = "import importlib, sys; importlib.import_module(sys.argv[1])"
    for module in modules:
        done = subprocess.run([sys.executable, "-c", code, module], capture_output=True, text=True)
        assert done.returncode == 0, f"import {module} alone failed:\n{done.stderr[-2000:]}"
