"""Import time in fresh interpreters: ``import prompt2craft``, and the imports the main job pays.

``import prompt2craft`` is lazy (engines load inside the stage that needs them), so it says
little about what ``generate`` waits for. This also times, in a fresh interpreter, importing
every module that ``prompt2craft generate`` (the README's main job, offline) leaves loaded, in
the order it loaded them, with the OpenGL backend chosen as ``generate`` chooses it; against the
floor ``python -c "import mujoco, numpy, pydantic"`` (the engines' own import), interleaved in
the same rounds so that both see the same machine. Bytecode may be written and reused (as in an
installed package: ``PYTHONDONTWRITEBYTECODE`` is removed for the children).

Run: python benchmarks/import_time.py [-n RUNS]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from timing import run_recorded

REPO = Path(__file__).resolve().parents[1]

TARGET_S = 0.5
"""Target median wall time of ``python -c "import prompt2craft"`` (interpreter start included)."""

ENV = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}

_LOADED = """
import json, sys
before = set(sys.modules)
from prompt2craft.cli import main
code = main(["generate", sys.argv[1], "--category", "truck", "--config", sys.argv[2],
             "--out", sys.argv[3], "--quiet"])
assert code == 0, code
names = [name for name in sys.modules if name not in before and "__main__" not in name]
print(json.dumps(names))
"""

_IMPORT_ALL = """
import importlib, json, sys
from prompt2craft.stages.physics.gl import choose_before_simulating
choose_before_simulating()
failed = 0
for name in json.load(open(sys.argv[1])):
    try:
        importlib.import_module(name)
    except Exception:
        failed += 1
sys.exit(3 if failed else 0)
"""


def run(command: list[str]) -> float:
    start = time.perf_counter()
    done = subprocess.run(command, env=ENV, cwd=REPO, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode not in (0, 3):
        raise SystemExit(f"{command[:3]} failed: {done.stderr[-2000:]}")
    return wall


def generate_modules(folder: Path) -> Path:
    """The modules ``generate`` loads (in order), written to a JSON file."""
    image = REPO / "examples" / "images" / "truck.png"
    config = REPO / "configs" / "default.toml"
    done = subprocess.run(
        [sys.executable, "-c", _LOADED, str(image), str(config), str(folder / "out")],
        env=ENV, cwd=REPO, capture_output=True, text=True, check=True,
    )  # fmt: skip
    names = json.loads(done.stdout.strip().splitlines()[-1])
    target = folder / "modules.json"
    target.write_text(json.dumps(names))
    return target


def main(argv: list[str] | None = None) -> int:
    """Measure and print median and min for each statement; exit 1 if the target is missed."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-n", "--runs", type=int, default=10, help="subprocesses per statement")
    args = parser.parse_args(argv)
    print("load average " + " ".join(f"{v:.2f}" for v in os.getloadavg()) + " (before)")
    with tempfile.TemporaryDirectory() as folder:
        modules = generate_modules(Path(folder))
        count = len(json.loads(modules.read_text()))
        python = [sys.executable, "-c"]
        commands = {
            "python (startup only)": [*python, "pass"],
            "floor: mujoco, numpy, pydantic": [*python, "import mujoco, numpy, pydantic"],
            "import pydantic": [*python, "import pydantic"],
            "import prompt2craft": [*python, "import prompt2craft"],
            f"generate's {count} modules": [*python, _IMPORT_ALL, str(modules)],
        }
        for command in commands.values():  # warm the file-system cache and .pyc files
            run(command)
        times: dict[str, list[float]] = {label: [] for label in commands}
        for _ in range(args.runs):  # interleaved rounds
            for label, command in commands.items():
                times[label].append(run(command))
    results = {label: (statistics.median(t), min(t)) for label, t in times.items()}
    for label, (median, low) in results.items():
        print(f"{label:<32} median {median:.3f} s  min {low:.3f} s")
    floor = results["floor: mujoco, numpy, pydantic"][0]
    ours = results["import prompt2craft"][0]
    job = results[f"generate's {count} modules"][0]
    print(
        f"ratio import prompt2craft / pydantic (median): {ours / results['import pydantic'][0]:.2f}"
    )
    print(f"ratio generate's imports / floor (median): {job / floor:.2f}")
    print("load average " + " ".join(f"{v:.2f}" for v in os.getloadavg()) + " (after)")
    verdict = "met" if ours < TARGET_S else "MISSED"
    print(f"target: import prompt2craft < {TARGET_S} s (median, {args.runs} runs): {verdict}")
    return 0 if ours < TARGET_S else 1


if __name__ == "__main__":
    raise SystemExit(run_recorded(main))
