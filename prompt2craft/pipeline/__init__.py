"""The Pipeline layer: ``judge`` (one pass of the stages), strategies, cache, ``Pipeline``."""

from __future__ import annotations

from prompt2craft.model.verdict import Verdict
from prompt2craft.pipeline.pipeline import Pipeline
from prompt2craft.pipeline.result import Attempt, CraftResult
from prompt2craft.pipeline.strategies import Strategy, Turn
from prompt2craft.stages.judge import Judge, judge

__all__ = ["Attempt", "CraftResult", "Judge", "Pipeline", "Strategy", "Turn", "Verdict", "judge"]
