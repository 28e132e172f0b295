"""Plans, a scripted LLM and repair bounds shared by the pipeline, repair, chain and
internal-error tests."""

from __future__ import annotations

import json
import threading
from typing import Any

from paths import REPO

import prompt2craft as p2c
from prompt2craft.model.exchange import LLMRequest, LLMResponse

RESPONSES = REPO / "examples" / "responses"


def template(category: str) -> str:
    return p2c.get_category(category).template_json()


def template_parts(category: str) -> list[dict[str, Any]]:
    """A category's template as the paper's JSON parts (a fresh list, to edit)."""
    return json.loads(template(category))


def judged(parts: list[dict[str, Any]] | str, test: Any, seed: int = 0) -> p2c.FunctionResult:
    """The result of function test ``test`` on an answer that passes format and position."""
    answer = parts if isinstance(parts, str) else json.dumps(parts)
    verdict = p2c.judge(answer, function_test=test, seed=seed)
    assert verdict.function_result is not None, verdict.reports
    return verdict.function_result


def broken_format() -> str:
    return RESPONSES.joinpath("hammer_broken.md").read_text(encoding="utf-8")


def colliding() -> str:
    """The table template with its second leg where the first is: fails position (collision)."""
    parts = json.loads(template("table"))
    legs = [part for part in parts if part["Name"].startswith("Leg")]
    legs[1]["Connections"] = legs[0]["Connections"]
    return json.dumps(parts)


def stuck() -> str:
    """A bus whose axles are FIXED in the body: passes format and position, cannot roll."""
    parts = json.loads(template("bus"))
    for part in parts:
        for connection in part.get("Connections", []):
            connection["type"] = "FIXED"
    return json.dumps(parts)


def hole_across_a_rod() -> list[dict[str, Any]]:
    """A hammer whose handle has a hole across its axis (decomposed for MuJoCo since issue 18)."""
    parts = json.loads(p2c.get_category("hammer").template_json())
    parts[0], parts[1] = parts[1], parts[0]
    handle, head = parts
    handle["Modifications"] = [
        {"Name": "Hole_1", "Align_x": "CENTER", "Align_y": "RIGHT_LEFT_FULL", "Align_z": "HIGH"}
    ]
    handle["Connections"] = []
    head["Modifications"] = []
    head["Available_obj"], head["Orientation"] = "rod_d10_l100", "LEFT_RIGHT"
    head["Connections"] = [
        {"to_part": "Handle_1", "contact_type": "Inserted", "type": "FIXED",
         "to_modification": "Hole_1"}
    ]  # fmt: skip
    return parts


class Script:
    """Answers in order and records every request (a thread-safe scripted model)."""

    def __init__(self, *answers: str) -> None:
        self.answers = list(answers)
        self.requests: list[LLMRequest] = []
        self.lock = threading.Lock()

    def complete(self, request: LLMRequest) -> LLMResponse:
        with self.lock:
            self.requests.append(request)
            text = self.answers[min(len(self.requests) - 1, len(self.answers) - 1)]
        return LLMResponse(text=text, model="script")


COUNTED: dict[str, Any] = {"budget_s": 3600.0, "max_candidates": 300}
"""Every repair search in the tests is bounded by a count of candidates, not by time: a budget
never reached and at most 300 candidates (the hardest case in test_repair.py needs 80), so what
a test finds does not depend on the machine's speed. The wall-clock budget is tested with a fake
clock."""
