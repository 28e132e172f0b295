"""``ParseLimits``: the size bounds the format stage reads an answer within."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

from prompt2craft.errors import ConfigurationError

if TYPE_CHECKING:
    from prompt2craft.model.rules import Rule


@dataclass(frozen=True)
class ParseLimits:
    """Bounds on what ``parse_plan`` reads; anything beyond one is a format failure, not an error.

    Attributes:
        max_bytes: Longest answer, in UTF-8 bytes (``format.too_large``).
        max_parts: Most parts in a plan (``format.too_many_parts``).
        max_depth: Deepest JSON nesting, counting every ``[`` and ``{`` (``format.too_deep``);
            a plan needs 4.
        max_string_chars: Longest string (or key) inside a part (``format.too_long``).
        max_list_items: Longest list inside a part, e.g. its Connections
            (``format.too_many_items``).
        max_candidates: Most ``[``/``{`` positions tried as JSON starts per scan of the text.
        max_failures: Most failures reported; the rest are counted in a warning.
    """

    max_bytes: int = 262_144
    max_parts: int = 200
    max_depth: int = 32
    max_string_chars: int = 1000
    max_list_items: int = 100
    max_candidates: int = 64
    max_failures: int = 50

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigurationError(
                    f"ParseLimits.{item.name} must be a positive integer, got {value!r}"
                )

    def rules(self) -> tuple[Rule, ...]:
        """The bounds an answer must keep, as the prompt states them."""
        from prompt2craft.model.rules import Rule

        return (
            Rule(
                ("format.too_many_parts", "format.too_large", "format.too_long"),
                f"Size: at most {self.max_parts} parts, an answer of at most "
                f"{self.max_bytes // 1024} KiB, names and values of at most "
                f"{self.max_string_chars} characters.",
            ),
        )


DEFAULT_LIMITS = ParseLimits()
"""The limits ``parse_plan`` uses unless told otherwise."""
