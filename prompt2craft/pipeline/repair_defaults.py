"""The default bounds of a repair search (``repair``, ``RepairOptions``, ``RepairFirst``): a
module of its own, so the search and the strategies share them without importing each other."""

from __future__ import annotations

DEFAULT_MAX_CANDIDATES = 300
"""The most candidates one repair search judges by default (``repair``, ``RepairOptions``):
every search of the benchmark corpus (``benchmarks/repair.py``) ends below it (the longest
judges its whole neighbourhood, 266 candidates), so the default repairs all that an unbounded
search repairs there, and the same on every machine."""

DEFAULT_BUDGET_S = 120.0
"""The default wall-clock safety cap of one repair search (s), there only for a search gone
wrong: the longest search of the benchmark corpus took 7.7 s on 2 busy cores and 33 s beside
three CPU-bound processes (``benchmarks/results/repair.txt``; a 30 s cap fired there), so 120 s
leaves a margin for a loaded sweep. A search it ends says so (``stopped == "budget_s"``): that
result depends on the machine."""

__all__ = ["DEFAULT_BUDGET_S", "DEFAULT_MAX_CANDIDATES"]
