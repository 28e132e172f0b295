"""The ``llm`` critic end to end over HTTP (the loopback OpenAI-compatible server): the photo, the
craft's render and the IoU go to the backend; a revised plan is kept only when it passes every
stage and raises the IoU; every request is counted (and its cost)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from critic_photos import TALL_LEGS, table_parts, tall_table_photo
from loopback_llm import LoopbackLLM, Reply, loopback_llm_fixture, loopback_server_fixture

import prompt2craft as p2c
from prompt2craft.model.exchange import LLMRequest, LLMResponse
from prompt2craft.pipeline.critics import CRITIC_TEMPLATE, LLMCritic
from prompt2craft.pipeline.result import CraftResult

__all__ = ["loopback_llm_fixture", "loopback_server_fixture"]  # the fixtures, used by name


@pytest.fixture(autouse=True)
def _only_loopback(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PROMPT2CRAFT_FORBID_NETWORK_LLM", "1")
    monkeypatch.setenv("LOOPBACK_KEY", "sk-loopback-critic")


@pytest.fixture(scope="module", name="photo")
def photo_fixture(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tall_table_photo(tmp_path_factory.mktemp("llm_critic"))


def backend(server: LoopbackLLM) -> dict[str, object]:
    return {
        "type": "openai_compatible",
        "model": "loopback-model",
        "api_base": server.url,
        "api_key_env": "LOOPBACK_KEY",
        "backoff_s": 0.01,
    }


def fenced(parts: list[dict[str, Any]]) -> str:
    return f"Here is the table:\n```json\n{json.dumps(parts)}\n```"


TEMPLATE = fenced(json.loads(p2c.get_category("table").template_json()))
TALLER = fenced(table_parts())
SHORTER = fenced(table_parts("beam_120x15x15", (15, 15, 120)))


def run(server: LoopbackLLM, photo: Path, *replies: str, rounds: int = 2) -> CraftResult:
    server.script(*(Reply(text=text) for text in replies))
    server.default = Reply(text="no more answers were scripted")  # an extra request shows
    pipe = p2c.Pipeline(backend(server), strategy="none", critic="llm", critic_rounds=rounds)
    return pipe.run("table", image=photo)


def legs(result: CraftResult) -> set[str]:
    assert result.plan is not None
    return {part.available_obj for part in result.plan if part.name.startswith("Leg")}


def test_a_revision_that_passes_and_raises_the_iou_is_kept(
    loopback_llm: LoopbackLLM, photo: Path
) -> None:
    result = run(loopback_llm, photo, TEMPLATE, TALLER, TALLER)
    first, second = result.critic
    assert first.accepted and first.requests == 1 and first.iou_before is not None
    assert first.iou_after is not None and first.iou_after > first.iou_before + 0.2
    assert not second.accepted and second.stopped == "rejected"  # the same plan again: no gain
    assert "does not beat" in second.note
    assert loopback_llm.count == 3 == result.requests  # the critic's requests are counted
    assert legs(result) == {TALL_LEGS}
    final = result.final
    assert final is not None and final.source == "critic" and final.answer == TALLER
    assert p2c.Pipeline().judge(final.answer, "table").ok  # passes every stage, judged anew
    assert sum(first.usage.values()) > 0 and result.usage()["total_tokens"] == 3 * 18
    # the critic's request: the photo, the passing plan as the answer, the IoU and the render
    body = loopback_llm.requests[1].body
    assert isinstance(body, dict)
    messages = body["messages"]
    initial = loopback_llm.requests[0].body
    assert isinstance(initial, dict) and messages[:-2] == initial["messages"]  # with the photo
    assert "data:image/png;base64," in json.dumps(messages[:-2])
    assert messages[-2]["role"] == "assistant" and "Tabletop_1" in messages[-2]["content"]
    asked = messages[-1]["content"]
    assert f"IoU of {first.iou_before:.2f}" in asked[0]["text"]
    assert "Seen from the camera view that matches the photo best (from the " in asked[0]["text"]
    assert "the physics test of the function 'support'" in asked[0]["text"]
    renders = [p for p in asked if p.get("type") == "image_url"]
    if renders:  # an OpenGL render of the craft from the fitted view
        assert renders[0]["image_url"]["url"].startswith("data:image/png;base64,")
    else:
        assert "No render of the craft could be made" in asked[0]["text"]


@pytest.mark.parametrize(
    ("revision", "why"),
    [
        ("I would rather not change anything.", "failed at format"),
        (SHORTER, "does not beat"),
        (fenced([{**table_parts()[0]}, *table_parts()[1:3]]), "failed at"),  # two legs short
    ],
)
def test_a_revision_that_fails_a_stage_or_lowers_the_iou_is_not_kept(
    loopback_llm: LoopbackLLM, photo: Path, revision: str, why: str
) -> None:
    result = run(loopback_llm, photo, TEMPLATE, revision)
    (only,) = result.critic  # a rejected round ends the loop
    assert not only.accepted and only.stopped == "rejected" and why in only.note
    assert only.iou_after == only.iou_before and only.requests == 1
    assert loopback_llm.count == 2 == result.requests
    final = result.final
    assert final is not None and final.source == "llm" and final.answer == TEMPLATE


def test_a_failed_critic_request_keeps_the_craft(loopback_llm: LoopbackLLM, photo: Path) -> None:
    loopback_llm.script(Reply(text=TEMPLATE), *[Reply(status=400)] * 3)
    pipe = p2c.Pipeline(backend(loopback_llm), strategy="none", critic="llm")
    result = pipe.run("table", image=photo)
    (only,) = result.critic
    assert only.stopped == "llm_error" and "request failed" in only.note
    assert result.ok and result.final is not None and result.final.source == "llm"


class Priced:
    """A backend object (no HTTP): the template, then the taller table, each with a price."""

    def __init__(self) -> None:
        self.requests: list[LLMRequest] = []

    def complete(self, request: LLMRequest) -> LLMResponse:
        self.requests.append(request)
        text = TEMPLATE if len(self.requests) == 1 else TALLER
        return LLMResponse(text=text, cost_usd=0.25, usage={"total_tokens": 100})


def test_the_critics_requests_cost_like_attempts(photo: Path) -> None:
    model = Priced()
    pipe = p2c.Pipeline(model, strategy="none", critic="llm", critic_rounds=3)
    result = pipe.run("table", image=photo, seed=5)
    assert len(model.requests) == 3 == result.requests  # accepted, then rejected: the end
    assert result.cost_usd == pytest.approx(0.75) and result.usage() == {"total_tokens": 300}
    assert [r.cost_usd for r in result.critic] == [0.25, 0.25]
    critic_request = model.requests[1]
    assert critic_request.seed == 5 and critic_request.category == "table"
    assert critic_request.attempt == 1 and critic_request.sample == 0


def test_the_template_is_checked() -> None:
    assert "$iou" in CRITIC_TEMPLATE
    with pytest.raises(p2c.ConfigurationError, match=r"\$score.*not one of its placeholders"):
        LLMCritic(template="the IoU is $score")
    custom = p2c.Pipeline(critic={"type": "llm", "template": "IoU $iou from $view."})
    assert custom.to_config()["critic"]["template"] == "IoU $iou from $view."
