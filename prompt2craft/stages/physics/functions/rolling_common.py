"""What the rolling tests share: their pushed-part, rotation and distance rules and failures
(a module that registers nothing, so each version imports it at the top without a cycle)."""

from __future__ import annotations

from typing import Any

from prompt2craft.model.rules import Rule
from prompt2craft.stages.physics.functions.base import Outcome, in_simulation


def turning_failure(
    test: Any, turns: dict[str, float], forward: float, measurements: dict[str, Any]
) -> Outcome | None:
    """The rotation and distance failures every rolling version shares (``min_turns``,
    ``min_distance_m``; the pushed part ``test.pushed`` and the push ``test.force``), or None."""
    slow = [name for name, value in turns.items() if value < test.min_turns]
    if slow:
        listed = ", ".join(f"'{name}' {turns[name]:.2f}" for name in slow)
        return Outcome(
            ok=False,
            code="physics.rolling.not_enough_rotation",
            message=(
                f"Pushed forward, the function parts did not turn enough: {listed} "
                f"rotation(s), at least {test.min_turns:g} needed (the craft moved "
                f"{forward:.2f} m). Wheels must touch the ground and turn freely: put them on "
                f"axles that turn in holes (NON_FIXED), or let them turn on a fixed axle, and "
                f"keep them clear of the body."
            ),
            measurements=measurements,
        )
    if forward < test.min_distance_m:
        return Outcome(
            ok=False,
            code="physics.rolling.not_enough_distance",
            message=(
                f"Pushed forward at '{test.pushed}' with {test.force:.0f} N, the craft "
                f"travelled only {forward:.2f} m (at least {test.min_distance_m:g} m "
                f"needed) while its wheels {', '.join(repr(n) for n in turns)} turned: "
                f"something drags on the ground or blocks the wheels. Keep every part but "
                f"the wheels clear of the ground and let the wheels turn freely on their "
                f"axles."
            ),
            measurements=measurements,
        )
    return None


def rolling_rules(test: Any, scale: float) -> tuple[Rule, Rule, Rule]:
    """The rules every rolling version shares, from its options (``settle_s``,
    ``force_per_kg_n``, ``duration_s``, ``min_turns``, ``min_distance_m``): how it pushes and
    which part (the choice ``initialize`` makes), the rotations, the distance."""
    push = Rule(
        (),
        f"Rolling test: the craft stands on the ground; after {test.settle_s:g} s a constant "
        f"forward (+X) force of {test.force_per_kg_n:g} N per kg of craft (every part weighs "
        f"the same) pushes, until the test ends at {test.duration_s:g} s, at the centre of mass "
        "of the rigid body holding the pushed part: the part named in the most connections "
        "(the entries it declares plus the entries of other parts naming it: a connection "
        "written on both parts counts twice; ties: the first in the plan), e.g. an axle that "
        "two wheels and a support connect to outranks a deck with two supports.",
    )
    rotation = Rule(
        ("physics.rolling.not_enough_rotation",),
        "Rolling: every part with exec_function true must turn at least "
        f"{test.min_turns:g} full rotation(s) about its own axis (a cylinder's axis; Y for a "
        "cuboid) from the start (physics.rolling.not_enough_rotation).",
    )
    distance = Rule(
        ("physics.rolling.not_enough_distance",),
        f"Rolling: the pushed part must travel at least {in_simulation(test.min_distance_m, scale)}"
        " forward from the start (physics.rolling.not_enough_distance).",
    )
    return push, rotation, distance
