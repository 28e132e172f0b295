"""Where things are, for tests in any folder under ``tests/``."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
"""The repository root: ``examples/``, ``configs/``, ``docs/``, ``benchmarks/`` and
``tests/corpus/`` (``REPO / "tests" / "corpus"``) are below it."""
