"""Reference photos for the critic tests: a modified craft's silhouette as an RGBA image (the
object opaque, the background transparent), drawn by ``model.silhouette``'s rasteriser."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

import prompt2craft as p2c

TALL_LEGS = "beam_200x40x20"
"""The legs of the reference table: 200 mm instead of the template's 150 mm (a taller table)."""


def table_parts(leg: str = TALL_LEGS, orientation: tuple[int, int, int] = (40, 20, 200)) -> list:
    """The table template with every leg made of ``leg`` (paper JSON)."""
    parts: list[dict[str, Any]] = json.loads(p2c.get_category("table").template_json())
    for part in parts:
        if part["Name"].startswith("Leg"):
            part["Available_obj"] = leg
            part["Orientation"] = list(orientation)
    return parts


def photo_of(
    parts: list,
    path: Path,
    *,
    category: str = "table",
    yaw_deg: float = 30,
    width: int = 320,
    height: int = 240,
) -> Path:
    """``parts`` placed and drawn from ``yaw_deg``, elevation 15 as an RGBA PNG at ``path``."""
    from prompt2craft.model.silhouette import CameraView, silhouette_mask

    verdict = p2c.judge(parts, category=category)
    assert verdict.ok, verdict  # the reference craft itself is a valid craft of the category
    view = CameraView(
        yaw_deg=yaw_deg, elevation_deg=15, scale_px_per_mm=0.8, offset_px=(width / 2, height / 2)
    )
    mask = silhouette_mask(verdict.assembly, view, width=width, height=height)
    rgba = np.zeros((height, width, 4), np.uint8)
    rgba[..., :3] = 90
    rgba[..., 3] = mask * 255
    Image.fromarray(rgba, "RGBA").save(path)
    return path


def tall_table_photo(folder: Path) -> Path:
    """A photo of a table clearly taller than the template (longer, thicker legs)."""
    return photo_of(table_parts(), folder / "tall_table.png")
