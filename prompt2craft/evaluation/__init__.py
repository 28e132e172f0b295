"""Evaluation of crafts against reference meshes (shape similarity as in the paper)."""

from __future__ import annotations

from prompt2craft.evaluation.metrics import (
    MeshError,
    Normalization,
    SimilarityResult,
    craft_similarity,
    load_mesh,
    shape_similarity,
)

__all__ = [
    "MeshError",
    "Normalization",
    "SimilarityResult",
    "craft_similarity",
    "load_mesh",
    "shape_similarity",
]
