"""The offline LLM backends: the template planner and replay."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import prompt2craft as p2c
from prompt2craft.errors import ConfigurationError, LLMError, UnknownComponentError
from prompt2craft.llm import LLMRequest, get_backend


def request(category: str | None = "truck", attempt: int = 0) -> LLMRequest:
    return LLMRequest(
        messages=({"role": "user", "content": "x"},), category=category, attempt=attempt
    )


def test_offline_planner_answers_with_a_valid_template_in_a_fence() -> None:
    backend = get_backend("offline")
    response = backend.complete(request("truck"))
    assert response.finish_reason == "stop"
    assert "```json" in response.text
    result = p2c.parse_plan(response.text)
    assert result.ok and result.plan == p2c.get_category("truck").template


def test_offline_planner_needs_a_known_category() -> None:
    backend = get_backend("offline.v1", fenced=False)
    with pytest.raises(LLMError, match="needs the request's category"):
        backend.complete(request(None))
    with pytest.raises(LLMError, match="Did you mean 'truck'"):
        backend.complete(request("trcuk"))


def test_replay_returns_answers_in_order_then_raises() -> None:
    backend = get_backend("replay", responses=["first", "second"])
    assert [backend.complete(request()).text for _ in range(2)] == ["first", "second"]
    with pytest.raises(LLMError, match="all were used"):
        backend.complete(request())
    cycling = get_backend("replay", responses=["a"], cycle=True)
    assert [cycling.complete(request()).text for _ in range(3)] == ["a", "a", "a"]


def test_replay_from_file_and_folder(tmp_path: Path) -> None:
    (tmp_path / "answers.json").write_text(json.dumps(["one", "two"]))
    assert get_backend("replay", path=tmp_path / "answers.json").complete(request()).text == "one"
    folder = tmp_path / "folder"
    folder.mkdir()
    (folder / "2.md").write_text("later")
    (folder / "1.txt").write_text("sooner")
    assert get_backend("replay", path=folder).complete(request()).text == "sooner"
    with pytest.raises(ConfigurationError, match="exactly one of"):
        get_backend("replay")
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ConfigurationError, match="JSON list"):
        get_backend("replay", path=tmp_path / "bad.json")


def test_unknown_backend_lists_the_registered_ones() -> None:
    with pytest.raises(UnknownComponentError, match=r"offline\.v1, replay\.v1"):
        get_backend("gpt")


def test_live_backend_objects_pass_through() -> None:
    backend = get_backend("offline")
    assert get_backend(backend) is backend
