"""Did-you-mean suggestions and name lists for error messages and LLM feedback."""

from __future__ import annotations

import difflib
from collections.abc import Callable, Iterable


def close_matches(
    value: str,
    choices: Iterable[str],
    *,
    key: Callable[[str], str] = str.lower,
    n: int = 3,
    cutoff: float = 0.6,
) -> list[str]:
    """The ``choices`` closest to ``value`` (difflib, compared after ``key``), best first."""
    by_key: dict[str, str] = {}
    for choice in choices:
        by_key.setdefault(key(choice), choice)
    matches = difflib.get_close_matches(key(value), list(by_key), n=n, cutoff=cutoff)
    return [by_key[match] for match in matches]


def did_you_mean(matches: list[str]) -> str:
    """``" Did you mean 'A' or 'B'?"``, or ``""`` when there is no match."""
    return f" Did you mean {' or '.join(repr(m) for m in matches)}?" if matches else ""


def quoted(names: Iterable[str], limit: int = 20) -> str:
    """``'A', 'B', 'C'`` (at most ``limit`` names, then how many more)."""
    names = list(names)
    shown = ", ".join(repr(name) for name in names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")
