"""Object categories: a template plan, its heuristics and its target function, from JSON files."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from prompt2craft.errors import CategoryError
from prompt2craft.plan.models import CraftPlan
from prompt2craft.registry import PLAIN_NAME, categories

FUNCTIONS = ("hit", "support", "rolling")
"""The paper's target functions; a user category may name any registered function test."""


class Heuristics(BaseModel):
    """The per-category guidance of the paper's Appendix B (given to the LLM, not enforced).

    Attributes:
        minimal_parts: Part type -> how many a craft of this category needs at least.
        constraint: One sentence addressing the most common mistake for the category.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    minimal_parts: dict[str, int]
    constraint: str


class Category(BaseModel):
    """One object category: what the LLM adapts, and which function test judges the result.

    Attributes:
        name: Lowercase category name (``"hammer"``).
        function: Name of the function test (``hit``, ``support``, ``rolling`` or a user test).
        description: One line about the template craft.
        heuristics: Minimal parts and constraint text.
        template: A working example craft in the plan format, using default-scene objects.
        notes: Why the template is built as it is (for people; not sent to the LLM).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field(pattern=PLAIN_NAME.pattern)
    function: str = Field(pattern=PLAIN_NAME.pattern)
    description: str = ""
    heuristics: Heuristics
    template: CraftPlan
    notes: str = ""

    def template_json(self, indent: int | None = 2) -> str:
        """The template as the paper's JSON (a list of parts)."""
        return self.template.to_json(indent=indent)

    def __str__(self) -> str:
        parts = ", ".join(
            f"{name}: {count}" for name, count in self.heuristics.minimal_parts.items()
        )
        return (
            f"Category {self.name!r} (function {self.function!r}), template with "
            f"{len(self.template)} parts; minimal parts {{{parts}}}"
        )


def load_category(path: str | Path) -> Category:
    """Load a category file (JSON with name, function, heuristics and template).

    Raises:
        CategoryError: naming the file and each problem.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise CategoryError(f"cannot read category file {str(path)!r}: {error}") from None
    return parse_category(text, source=str(path))


def parse_category(text: str, *, source: str = "<category>") -> Category:
    """Parse category JSON text; ``source`` names it in error messages."""
    try:
        data: Any = json.loads(text)
    except ValueError as error:
        raise CategoryError(f"{source}: not valid JSON: {error}") from None
    try:
        return Category.model_validate(data)
    except ValidationError as error:
        problems = "\n".join(
            f"  {'.'.join(str(p) for p in item['loc']) or 'category'}: {item['msg']}"
            for item in error.errors()
        )
        raise CategoryError(
            f"{source}: invalid category file:\n{problems}\n(a category file has 'name', "
            f"'function', 'heuristics' {{'minimal_parts', 'constraint'}} and 'template' (a plan))"
        ) from None


def register_category(category: Category | str | Path, *, override: bool = False) -> Category:
    """Add a category (an object or a category file) to ``prompt2craft.categories``.

    Registering the same file (or an object of the same name) again replaces it quietly; a
    name that a different file already holds (e.g. a built-in) needs ``override=True``.
    """
    if isinstance(category, Category):
        origin = f"object:{category.name}"
    else:
        origin = f"file:{Path(category).resolve()}"
        category = load_category(category)
    categories.register(category.name, category, override=override, origin=origin)
    return category


def get_category(name: str) -> Category:
    """The registered category of that name (``UnknownComponentError`` lists the others)."""
    return categories.get(name)


def _register_builtins() -> None:
    folder = resources.files("prompt2craft") / "data" / "templates"
    for item in sorted(folder.iterdir(), key=lambda entry: entry.name):
        if item.name.endswith(".json"):
            category = parse_category(
                item.read_text("utf-8"), source=f"prompt2craft/data/templates/{item.name}"
            )
            categories.register(
                category.name, category, origin=f"prompt2craft/data/templates/{item.name}"
            )


_register_builtins()
