"""The Pipeline layer: ``judge`` (one pass of the stages), strategies, cache, ``Pipeline``."""

from __future__ import annotations

from prompt2craft.pipeline.judge import Judge, judge
from prompt2craft.pipeline.pipeline import Pipeline
from prompt2craft.pipeline.result import Attempt, CraftResult
from prompt2craft.pipeline.strategies import Strategy, Turn
from prompt2craft.pipeline.verdict import Verdict

__all__ = ["Attempt", "CraftResult", "Judge", "Pipeline", "Strategy", "Turn", "Verdict", "judge"]
