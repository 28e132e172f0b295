"""Datasets and strategy settings shared by the sweep, chain, plots and internal-error tests."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

from paths import REPO

IMAGES = REPO / "examples" / "images"
CATEGORIES = sorted(p.stem for p in IMAGES.glob("*.png"))
OFFLINE = {"type": "offline", "temperature": 0.8}

# A repair search that does not depend on the machine's speed: bounded by candidates
REPAIR_THEN_RESAMPLE = {
    "type": "repair",
    "then": "resample",
    "budget_s": 60.0,
    "max_candidates": 300,
}


def make_manifest(
    folder: Path, copies: int = 1, categories: Sequence[str] = tuple(CATEGORIES)
) -> Path:
    """A CSV manifest of the example images of ``categories``, ``copies`` distinct files each."""
    rows = []
    for category in categories:
        data = (IMAGES / f"{category}.png").read_bytes()
        for copy in range(copies):
            name = f"{category}-{copy}.png"
            (folder / name).write_bytes(data + b"\0" * copy)  # trailing bytes: a new id
            rows.append({"image": name, "category": category})
    path = folder / "manifest.csv"
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, ["image", "category"])
        writer.writeheader()
        writer.writerows(rows)
    return path
