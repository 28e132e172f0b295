"""Before a release: is each dependency's newest release inside the range pyproject.toml allows?

    python tools/newest.py            # exit 1 when some newest release is above its cap

For every requirement of pyproject.toml (base and extras) it asks PyPI, through
``pip index versions NAME`` of the running Python (one call per package, at most
``TIMEOUT_S`` each), for the newest release, and prints the installed version, the newest and
the range. A package whose newest release is above its cap (``mujoco>=4.0.1,<5`` and mujoco
5.0 is out) is flagged: run the suite with it, then raise the cap (docs/dependencies.md). A
newest release the range excludes by ``!=`` (a withdrawn litellm) is flagged too. A package
PyPI did not answer for is reported and also makes the exit code 1 (nothing was checked).
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_S = 60.0
"""Per ``pip index versions`` call."""


def requirements() -> dict[str, str]:
    """``{name: specifier}`` of pyproject.toml's requirements (base and every extra)."""
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    lines = list(project["dependencies"])
    for extra in project.get("optional-dependencies", {}).values():
        lines += extra
    found: dict[str, str] = {}
    for line in lines:
        requirement = line.split(";")[0].strip()
        match = re.match(r"^([A-Za-z0-9._-]+)(\[[^\]]*\])?\s*(.*)$", requirement)
        if match and match.group(1).lower() not in found:
            found[match.group(1).lower()] = match.group(3).replace(" ", "")
    return found


def release(text: str) -> tuple[int, ...]:
    """``"4.0.1"`` -> ``(4, 0, 1)`` (the numeric release part only)."""
    return tuple(int(part) for part in re.findall(r"\d+", text.split("+")[0])[:4])


def violations(version: str, specifier: str) -> list[str]:
    """The clauses of ``specifier`` (``>=``, ``<``, ``!=``, ``==``) that ``version`` breaks."""
    broken = []
    for clause in filter(None, specifier.split(",")):
        match = re.match(r"(>=|<=|==|!=|<|>)(.+)", clause)
        if not match:
            continue
        operator, bound = match.groups()
        mine, theirs = release(version), release(bound)
        ok = {
            ">=": mine >= theirs,
            ">": mine > theirs,
            "<": mine < theirs,
            "<=": mine <= theirs,
            "==": version == bound,
            "!=": version != bound,
        }[operator]
        if not ok:
            broken.append(clause)
    return broken


def newest(name: str) -> str | None:
    """The newest release of ``name`` that pip sees for this Python (None: no answer)."""
    command = [sys.executable, "-m", "pip", "index", "versions", name]
    try:
        done = subprocess.run(
            command, capture_output=True, text=True, timeout=TIMEOUT_S, check=False
        )
    except subprocess.TimeoutExpired:
        return None
    match = re.search(rf"^{re.escape(name)}\s+\(([^)]+)\)", done.stdout, re.IGNORECASE | re.M)
    return match.group(1) if match else None


def installed(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "-"


def main(argv: list[str] | None = None) -> int:
    """Print one line per dependency; exit 1 when a newest release is outside its range."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.parse_args(argv)
    rows, flagged = [], []
    for name, specifier in sorted(requirements().items()):
        latest = newest(name)
        if latest is None:
            note = "no answer from the index"
            flagged.append(name)
        else:
            broken = [c for c in violations(latest, specifier) if not c.startswith(">")]
            note = f"ABOVE THE RANGE ({', '.join(broken)}): test it, then raise" if broken else ""
            if broken:
                flagged.append(name)
        rows.append((name, installed(name), latest or "?", specifier or "(any)", note))
    heads = ("package", "installed", "newest", "allowed", "")
    widths = [max(len(str(row[i])) for row in [heads, *rows]) for i in range(4)]
    for row in [heads, *rows]:
        print(
            "  ".join(str(cell).ljust(width) for cell, width in zip(row, widths, strict=False)),
            row[4],
        )
    if flagged:
        print(f"\n{len(flagged)} to look at: {', '.join(flagged)} (docs/dependencies.md)")
    return 1 if flagged else 0


if __name__ == "__main__":
    raise SystemExit(main())
