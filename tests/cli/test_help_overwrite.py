"""Every command that writes files says in its --help what happens to a file already there."""

from __future__ import annotations

import argparse
import re

import pytest

from prompt2craft.cli.parser import build_parser

SAYS = re.compile(r"\b(replaced|overwrit\w*|refused|refuses|rewrites?|never replaced)\b", re.I)
"""Words that tell what becomes of an existing file (replaced, or refused)."""

REWRITERS = {"repair-log"}
"""Commands that write files without an ``--out`` option (they rewrite their input)."""


def _commands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _writes(sub: argparse.ArgumentParser) -> bool:
    return any("--out" in action.option_strings for action in sub._actions)


WRITERS = sorted(name for name, sub in _commands().items() if _writes(sub) or name in REWRITERS)


def test_the_writers_are_found() -> None:
    assert {"export", "render", "template", "schema", "generate", "evaluate", "report"} <= set(
        WRITERS
    )


@pytest.mark.parametrize("name", WRITERS)
def test_help_says_what_happens_to_an_existing_file(name: str) -> None:
    text = " ".join(_commands()[name].format_help().split())  # argparse wraps lines
    assert SAYS.search(text), f"prompt2craft {name} --help does not say it overwrites: {text}"


def test_export_help_says_it_refuses_its_own_input() -> None:
    text = " ".join(_commands()["export"].format_help().split())
    assert "never the input file: that is refused" in text
