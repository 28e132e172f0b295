"""``Rule``: one check that decides a verdict, in the words the prompt states it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Rule:
    """One rule a judge applies, as the prompt states it.

    Each component of a judge states its own rules from its own settings (``rules()`` on
    ``ParseLimits``, ``PlacementSettings``, the position validators, ``PhysicsSettings``,
    ``FailureLimits`` and the function test); ``Judge.rules()`` gathers them for the prompt's
    ``$rules``, so the prompt and the checks cannot drift apart.

    Attributes:
        codes: The failure codes the rule decides (empty for a rule that sets the scene for the
            others, e.g. where the craft stands).
        text: The rule in plain words, lengths at craft scale (mm) unless it says otherwise.
    """

    codes: tuple[str, ...]
    text: str

    def __str__(self) -> str:
        return self.text
