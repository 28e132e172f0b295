"""``repair``: a failure-guided search for a few edits that make a failed plan pass every stage."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from test_pipeline import broken_format, colliding, stuck, template

import prompt2craft as p2c
from prompt2craft.cli import main
from prompt2craft.errors import ConfigurationError


def test_a_passing_plan_comes_back_unchanged() -> None:
    result = p2c.repair(template("table"), category="table")
    assert result.ok and result.outcome == "passed already" and result.edits == ()
    assert result.plan == p2c.get_category("table").template


@pytest.mark.parametrize(
    ("answer", "category", "failed"),
    [
        (colliding(), "table", "position"),  # two legs in one place
        (stuck(), "bus", "physics"),  # axles glued into the body
    ],
)
def test_a_repaired_plan_passes_every_stage_judged_from_scratch(
    answer: str, category: str, failed: str
) -> None:
    assert p2c.judge(answer, category=category).failed_stage == failed
    result = p2c.repair(answer, category=category)
    assert result.ok and result.outcome == "repaired" and 1 <= len(result.edits) <= 2
    assert result.plan is not None
    again = p2c.judge(result.plan.to_json(), category=category)  # from scratch
    assert again.ok and again.stages == ["format", "position", "physics"]


def test_a_cylinder_across_its_hole_is_turned_along_it() -> None:
    parts = json.loads(template("hammer"))
    parts[1]["Orientation"] = "LEFT_RIGHT"
    assert p2c.judge(json.dumps(parts), category="hammer").codes == ["position.insert_mismatch"]
    result = p2c.repair(json.dumps(parts), category="hammer")
    assert result.ok and result.edits == (
        "Handle_1: axis LEFT_RIGHT -> TOP_BOTTOM (along its hole)",
    )


def test_the_search_is_deterministic_and_stays_within_its_budget() -> None:
    first, second = (p2c.repair(stuck(), category="bus") for _ in range(2))
    assert first.edits == second.edits and first.candidates == second.candidates
    start = time.perf_counter()
    short = p2c.repair(stuck(), category="bus", budget_s=0.05)
    assert time.perf_counter() - start < 1.0  # one judged candidate past the budget at most
    assert short.outcome == "no repair within budget" and short.plan is None


def test_answers_without_a_plan_and_bad_options() -> None:
    assert p2c.repair(broken_format(), function="hit").outcome == "nothing to repair"
    with pytest.raises(ConfigurationError, match="budget_s must be"):
        p2c.repair(stuck(), category="bus", budget_s=float("nan"))
    with pytest.raises(ConfigurationError, match="max_edits must be"):
        p2c.repair(stuck(), category="bus", max_edits=0)


def test_the_cli_writes_the_repaired_plan(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = tmp_path / "bus.json"
    plan.write_text(stuck(), encoding="utf-8")
    out = tmp_path / "fixed.json"
    code = main(["repair", str(plan), "--function", "rolling", "--out", str(out)])
    assert code == 0 and "repaired: 2 edit(s)" in capsys.readouterr().out
    assert main(["validate", str(out), "--function", "rolling"]) == 0
    capsys.readouterr()
    code = main(["repair", str(plan), "--function", "rolling", "--budget", "0.01", "--json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 1 and report["outcome"] == "no repair within budget"
    assert main(["repair", str(plan), "--budget", "-1"]) == 2


def test_the_repair_strategy_repairs_before_re_prompting() -> None:
    from test_pipeline import Script

    script = Script(stuck(), template("bus"))
    result = p2c.Pipeline(script, strategy={"type": "repair", "then": "resample"}).run("bus")
    assert result.ok and len(script.requests) == 1  # repaired: no second request
    first, repaired = result.attempts
    assert first.source == "llm" and not first.ok
    assert repaired.source == "repair" and repaired.ok and len(repaired.edits) == 2
    assert result.final == repaired and result.requests == 1
    assert list(result.to_pandas()["source"]) == ["llm", "repair"]
    unrepairable = Script(broken_format(), template("bus"))
    fallback = p2c.Pipeline(unrepairable, strategy="repair").run("bus")
    assert fallback.ok and len(unrepairable.requests) == 2  # no plan to repair: resample
    assert [a.source for a in fallback.attempts] == ["llm", "llm"]
    assert p2c.to_config(p2c.strategies.build("repair")) == {"type": "repair.v1"}


def test_an_odd_part_out_is_made_like_its_siblings_first() -> None:
    parts = json.loads(template("bus"))
    wheel = next(p for p in parts if p["Name"] == "Wheel_1")
    wheel["Available_obj"] = "disc_d120_l20"  # one wheel swapped for a larger disc
    answer = json.dumps(parts)
    assert not p2c.judge(answer, category="bus").ok
    result = p2c.repair(answer, category="bus")
    assert result.ok and result.edits == (
        "Wheel_1: object disc_d120_l20 -> disc_d50_l20 (as its siblings)",
    )
    assert p2c.judge(result.plan.to_json(), category="bus").ok  # type: ignore[union-attr]


def test_the_wheel_that_did_not_turn_is_edited() -> None:
    parts = json.loads(template("skateboard"))
    wheel = next(p for p in parts if p["Name"] == "Wheel_3")
    wheel["Orientation"] = "FRONT_BACK"  # turned across its axle: it cannot roll
    answer = json.dumps(parts)
    assert p2c.judge(answer, category="skateboard").failed_stage == "physics"
    result = p2c.repair(answer, category="skateboard")
    assert result.ok and len(result.edits) == 1 and result.edits[0].startswith("Wheel_3: ")
