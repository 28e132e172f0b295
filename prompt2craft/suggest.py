"""Did-you-mean suggestions and name lists for error messages and LLM feedback."""

from __future__ import annotations

import difflib
import heapq
from collections import OrderedDict
from collections.abc import Callable, Iterable
from typing import Any

SMALL_CHOICES = 64
"""Up to this many choices, ``close_matches`` is ``difflib.get_close_matches`` as it is."""

EXACT_CANDIDATES = 256
"""Beyond ``SMALL_CHOICES``: when more choices than this pass the exact character bound, only
the ``RANKED_CANDIDATES`` sharing the most character pairs (bigrams) with the name are scored."""

RANKED_CANDIDATES = 64
"""How many choices are scored exactly when the bound leaves more than ``EXACT_CANDIDATES``."""

_INDEX_CACHE: OrderedDict[tuple[Any, ...], _ChoiceIndex] = OrderedDict()
_INDEX_CACHE_SIZE = 8


class _ChoiceIndex:
    """The keyed choices of one ``close_matches`` call, with what the prefilter needs: each
    key's character counts (a row per key, a column per character) and length."""

    def __init__(self, originals: dict[str, str]) -> None:
        import numpy as np

        self.originals = originals  # key -> the first choice with that key
        keys = self.keys = list(originals)
        self.columns = {ch: i for i, ch in enumerate(sorted({ch for k in keys for ch in k}))}
        counts = np.zeros((len(keys), max(1, len(self.columns))), dtype=np.int32)
        for row, text in enumerate(keys):
            for ch in text:
                counts[row, self.columns[ch]] += 1
        self.counts = counts
        self.lengths = np.array([len(k) for k in keys], dtype=np.int64)
        rows: dict[str, list[int]] = {}
        for row, text in enumerate(keys):
            for pair in {text[i : i + 2] for i in range(len(text) - 1)}:
                rows.setdefault(pair, []).append(row)
        self.bigram_rows = {pair: np.array(found, dtype=np.int64) for pair, found in rows.items()}
        self.bigrams = np.array([len({k[i : i + 2] for i in range(len(k) - 1)}) for k in keys])

    def matches(self, word: str, n: int, cutoff: float) -> list[str]:
        """``difflib.get_close_matches(word, self.keys, n, cutoff)``, the same list, faster.

        difflib keeps a choice when ``real_quick_ratio``, ``quick_ratio`` and ``ratio`` all
        reach ``cutoff``. ``quick_ratio`` (twice the shared characters, counted with repeats,
        over the two lengths) is an upper bound of ``ratio``; it is computed for every choice
        at once in numpy, in the same float arithmetic as difflib. Only the choices it keeps
        get the exact ``ratio``, highest bound first, and the search stops once ``n`` matches
        score strictly more than every remaining bound: those could not enter the result.
        That is exact. Only when more than ``EXACT_CANDIDATES`` choices pass the bound (a
        large scene of look-alike names) are the ``RANKED_CANDIDATES`` sharing the most
        bigrams with ``word`` scored, and the result may then miss a match difflib would find.
        """
        import numpy as np

        wanted = np.zeros(self.counts.shape[1], dtype=np.int32)
        for ch in word:
            column = self.columns.get(ch)
            if column is not None:
                wanted[column] += 1
        shared = np.minimum(self.counts, wanted).sum(axis=1)
        total = self.lengths + len(word)
        bound = np.where(total > 0, 2.0 * shared / np.maximum(total, 1), 1.0)
        order = np.argsort(-bound, kind="stable")
        order = order[bound[order] >= cutoff]
        if len(order) > EXACT_CANDIDATES:  # rank by shared bigrams, score the best only
            pairs = {word[i : i + 2] for i in range(len(word) - 1)}
            found_rows = [self.bigram_rows[p] for p in pairs if p in self.bigram_rows]
            shared_pairs = np.bincount(
                np.concatenate(found_rows) if found_rows else np.zeros(0, dtype=np.int64),
                minlength=len(self.keys),
            )
            dice = 2.0 * shared_pairs / np.maximum(self.bigrams + len(pairs), 1)
            order = order[np.argsort(-dice[order], kind="stable")[:RANKED_CANDIDATES]]
            order = order[np.argsort(-bound[order], kind="stable")]
        matcher = difflib.SequenceMatcher()
        matcher.set_seq2(word)
        found: list[tuple[float, str]] = []
        best: list[float] = []  # min-heap of the n highest scores so far
        for index in order.tolist():
            if len(best) >= n and bound[index] < best[0]:
                break
            matcher.set_seq1(self.keys[index])
            score = matcher.ratio()
            if score >= cutoff:
                found.append((score, self.keys[index]))
                if len(best) < n:
                    heapq.heappush(best, score)
                elif score > best[0]:
                    heapq.heapreplace(best, score)
        return [text for _, text in heapq.nlargest(n, found)]


def close_matches(
    value: str,
    choices: Iterable[str],
    *,
    key: Callable[[str], str] = str.lower,
    n: int = 3,
    cutoff: float = 0.6,
) -> list[str]:
    """The ``choices`` closest to ``value`` (difflib, compared after ``key``), best first.

    ``difflib.get_close_matches`` on the keyed choices (the first choice of each key): exactly
    for up to ``SMALL_CHOICES`` choices (the default scene's 41 objects) and beyond, whenever
    an exact character-count bound leaves at most ``EXACT_CANDIDATES`` choices to score; past
    that, the ``RANKED_CANDIDATES`` choices sharing the most bigrams are scored (see
    ``_ChoiceIndex.matches``). The keyed choices are kept for the next call with the same
    choices and key. 200 unknown names against 10,000 objects took ~18 s with difflib alone;
    ``tests/hardening/test_scale.py`` and ``benchmarks/geometry.py`` time it now.
    """
    choices = tuple(choices)
    if len(choices) <= SMALL_CHOICES:
        by_key: dict[str, str] = {}
        for choice in choices:
            by_key.setdefault(key(choice), choice)
        matches = difflib.get_close_matches(key(value), list(by_key), n=n, cutoff=cutoff)
        return [by_key[match] for match in matches]
    difflib.get_close_matches("", [], n=n, cutoff=cutoff)  # its own errors for a bad n or cutoff
    cache_key = (key, choices)
    index = _INDEX_CACHE.get(cache_key)
    if index is None:
        by_key = {}
        for choice in choices:
            by_key.setdefault(key(choice), choice)
        index = _INDEX_CACHE[cache_key] = _ChoiceIndex(by_key)
        while len(_INDEX_CACHE) > _INDEX_CACHE_SIZE:
            _INDEX_CACHE.popitem(last=False)
    else:
        _INDEX_CACHE.move_to_end(cache_key)
    return [index.originals[match] for match in index.matches(key(value), n, cutoff)]


def did_you_mean(matches: list[str]) -> str:
    """``" Did you mean 'A' or 'B'?"``, or ``""`` when there is no match."""
    return f" Did you mean {' or '.join(repr(m) for m in matches)}?" if matches else ""


def quoted(names: Iterable[str], limit: int = 20) -> str:
    """``'A', 'B', 'C'`` (at most ``limit`` names, then how many more)."""
    names = list(names)
    shown = ", ".join(repr(name) for name in names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")
