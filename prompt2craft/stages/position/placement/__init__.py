"""Placement: a format-valid ``CraftPlan`` and a ``Scene`` give a posed ``Assembly`` or failures.

Implements ``docs/template-format.md`` exactly: surface contacts flush and aligned, holes sized
from the part inserted into them plus a clearance, inserted parts coaxial (against the floor of a
HALF hole; sliding along a FULL hole, placed by the rules of "Sliding in through holes"). Exact
connections that disagree, or parts that cannot pass through all their through holes, fail.

The public names are these three; the modules are internal, one job each, in the order placement
runs them: ``frames`` (token signs, extents), ``constraints`` (holes, connections as
constraints), ``failures`` (codes and messages), ``holes`` (sizing), ``axis`` (one axis: rigid
clusters and sliding parts), ``threaded`` (parts threaded on a shaft), ``solve`` (all three
axes), ``assemble`` (the world-frame ``Assembly``), ``placer`` (``place``) and ``settings``.
"""

from __future__ import annotations

from prompt2craft.stages.position.placement.placer import place
from prompt2craft.stages.position.placement.settings import PlacementResult, PlacementSettings

__all__ = ["PlacementResult", "PlacementSettings", "place"]
