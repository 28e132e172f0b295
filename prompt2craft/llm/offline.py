"""Offline backends: the template planner (no LLM, no key) and replay of recorded answers."""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

from prompt2craft.errors import ConfigurationError, LLMError
from prompt2craft.llm.base import LLMRequest, LLMResponse
from prompt2craft.registry import llm_backends


class TemplatePlanner:
    """Offline planner: answers with the requested category's template plan (no LLM, no API key).

    It ignores the image, so every answer for a category is that category's working template:
    a deterministic baseline, and the default that lets the whole pipeline run offline.

    Args:
        fenced: Wrap the JSON in a markdown fence with a line of prose, as chat models answer.
    """

    name = "offline"

    def __init__(self, *, fenced: bool = True) -> None:
        self.fenced = fenced

    def complete(self, request: LLMRequest) -> LLMResponse:
        """Return the template of ``request.category``.

        Raises:
            LLMError: the request names no category, or an unknown one.
        """
        from prompt2craft.category import get_category
        from prompt2craft.errors import UnknownComponentError

        if request.category is None:
            raise LLMError(
                "the offline planner needs the request's category (e.g. 'hammer') to answer; "
                "build the request with build_prompt(category, ...)"
            )
        try:
            plan_json = get_category(request.category).template_json()
        except UnknownComponentError as error:
            raise LLMError(f"the offline planner cannot plan this category: {error}") from None
        text = (
            f"Here is a craft plan for the {request.category}:\n\n```json\n{plan_json}\n```\n"
            if self.fenced
            else plan_json
        )
        return LLMResponse(text=text, finish_reason="stop", model="offline-template-planner")


class ReplayBackend:
    """Replays recorded answers in order, one per call (for tests and for re-scoring old runs).

    Args:
        responses: The answers' texts, in the order they will be returned.
        path: Alternatively, a JSON file holding a list of answer strings, or a folder whose
            ``*.txt`` / ``*.md`` files (sorted by name) are the answers.
        cycle: Start again from the first answer when all were used (default: raise).
    """

    name = "replay"

    def __init__(
        self,
        responses: Iterable[str] | None = None,
        *,
        path: str | Path | None = None,
        cycle: bool = False,
    ) -> None:
        if (responses is None) == (path is None):
            raise ConfigurationError(
                "ReplayBackend needs exactly one of responses=[...] or path=FILE_OR_FOLDER"
            )
        self.responses = list(responses) if responses is not None else _read_answers(Path(path))  # type: ignore[arg-type]
        if not all(isinstance(text, str) for text in self.responses):
            raise ConfigurationError("ReplayBackend responses must all be strings")
        self.cycle = cycle
        self.calls = 0

    def complete(self, request: LLMRequest) -> LLMResponse:
        """Return the next recorded answer.

        Raises:
            LLMError: all answers were used and ``cycle`` is False.
        """
        if self.calls >= len(self.responses) and not self.cycle:
            raise LLMError(
                f"the replay backend has {len(self.responses)} recorded answer(s) and all were "
                f"used; record more or pass cycle=True"
            )
        text = self.responses[self.calls % len(self.responses)] if self.responses else ""
        self.calls += 1
        return LLMResponse(text=text, finish_reason="stop", model="replay")


def _read_answers(path: Path) -> list[str]:
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix in (".txt", ".md"))
        return [file.read_text(encoding="utf-8") for file in files]
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise ConfigurationError(
            f"cannot read replay answers from {str(path)!r}: {error}; give a JSON list of strings "
            f"or a folder of .txt/.md files"
        ) from None
    if not isinstance(data, list):
        raise ConfigurationError(f"{str(path)!r} must hold a JSON list of answer strings")
    return data


llm_backends.register("offline.v1", TemplatePlanner)
llm_backends.register("replay.v1", ReplayBackend)
