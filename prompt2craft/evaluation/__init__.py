"""Evaluation: shape similarity against reference meshes, datasets, sweeps, run logs, reports."""

from __future__ import annotations

from prompt2craft.errors import DatasetError, MeshError, RunLogError, SweepAborted
from prompt2craft.evaluation.dataset import Dataset, Sample, load_dataset
from prompt2craft.evaluation.metrics import (
    Normalization,
    SimilarityResult,
    craft_similarity,
    load_mesh,
    shape_similarity,
)
from prompt2craft.evaluation.report import Report, report, write_report
from prompt2craft.evaluation.runlog import RunLog, read_records
from prompt2craft.evaluation.sweep import SweepResult, evaluate, sweep

__all__ = [
    "Dataset",
    "DatasetError",
    "MeshError",
    "Normalization",
    "Report",
    "RunLog",
    "RunLogError",
    "Sample",
    "SimilarityResult",
    "SweepAborted",
    "SweepResult",
    "craft_similarity",
    "evaluate",
    "load_dataset",
    "load_mesh",
    "read_records",
    "report",
    "shape_similarity",
    "sweep",
    "write_report",
]

from prompt2craft.evaluation.baseline import (
    BaselineResult,
    Primitive,
    baseline,
    load_parts,
)

__all__ += ["BaselineResult", "Primitive", "baseline", "load_parts"]
