"""``repair``: a failure-guided search for a few edits that make a failed plan pass every stage."""

from __future__ import annotations

import importlib
import json
import types
from pathlib import Path
from typing import Any

import pytest
from plans import COUNTED, Script, broken_format, colliding, stuck, template

import prompt2craft as p2c
from prompt2craft.cli import main
from prompt2craft.errors import ConfigurationError
from prompt2craft.pipeline.repair_defaults import DEFAULT_BUDGET_S, DEFAULT_MAX_CANDIDATES
from prompt2craft.stages.judge import Judge

COUNTED_CLI = ["--budget", "3600", "--max-candidates", "300"]


def test_a_passing_plan_comes_back_unchanged() -> None:
    result = p2c.repair(template("table"), category="table", **COUNTED)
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
    result = p2c.repair(answer, category=category, **COUNTED)
    assert result.ok and result.outcome == "repaired" and 1 <= len(result.edits) <= 2
    assert result.plan is not None
    again = p2c.judge(result.plan.to_json(), category=category)  # from scratch
    assert again.ok and again.stages == ["format", "position", "physics"]


def test_a_cylinder_across_its_hole_is_turned_along_it() -> None:
    parts = json.loads(template("hammer"))
    parts[1]["Orientation"] = "LEFT_RIGHT"
    assert p2c.judge(json.dumps(parts), category="hammer").codes == ["position.insert_mismatch"]
    result = p2c.repair(json.dumps(parts), category="hammer", **COUNTED)
    assert result.ok and result.edits == (
        "Handle_1: axis LEFT_RIGHT -> TOP_BOTTOM (along its hole)",
    )


def test_the_search_is_deterministic() -> None:
    first, second = (p2c.repair(stuck(), category="bus", **COUNTED) for _ in range(2))
    assert first.ok and first.edits == second.edits
    assert first.candidates == second.candidates == 41


class FakeClock:
    """The repair module's ``time``: each reading advances 1 ms and each judging (format and
    position, or physics) 100 ms, whatever the machine's speed. ``judgings`` holds the reading
    (s since the search began) at which each judging started, the original answer's first."""

    READING_S = 0.001
    JUDGING_S = 0.1

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.now = 1000.0
        self.first: float | None = None
        self.judgings: list[float] = []
        module = importlib.import_module("prompt2craft.pipeline.repair")
        monkeypatch.setattr(module, "time", types.SimpleNamespace(perf_counter=self.perf_counter))
        real = Judge.__call__

        def judging(judge: Judge, answer: Any, *, seed: int = 0) -> p2c.Verdict:
            self.judgings.append(self.now - (self.first or self.now))
            self.now += self.JUDGING_S
            return real(judge, answer, seed=seed)

        monkeypatch.setattr(Judge, "__call__", judging)

    def perf_counter(self) -> float:
        self.now += self.READING_S
        if self.first is None:
            self.first = self.now  # the search's start
        return self.now


@pytest.mark.parametrize(("budget_s", "candidates", "judgings"), [(0.05, 0, 1), (1.0, 6, 9)])
def test_the_search_stops_at_its_wall_clock_budget(
    monkeypatch: pytest.MonkeyPatch, budget_s: float, candidates: int, judgings: int
) -> None:
    clock = FakeClock(monkeypatch)
    short = p2c.repair(stuck(), category="bus", budget_s=budget_s, max_candidates=300)
    assert short.outcome == "no repair within budget" and short.plan is None
    assert not short.ok and short.edits == ()
    # 100 ms a judging on the fake clock: the original answer's (always), then candidates
    # (format and position; physics for those that pass) while the next judging would end
    # within the budget, its cost estimated from the longest of its kind so far. Without a
    # budget this search judges 41 candidates and repairs the bus.
    assert short.candidates == candidates and len(clock.judgings) == judgings
    assert clock.judgings[0] == 0.0  # the original answer, before any candidate
    assert all(began <= budget_s for began in clock.judgings)  # none started past the budget
    candidates_ended = [began + FakeClock.JUDGING_S for began in clock.judgings[1:]]
    assert all(ended <= budget_s for ended in candidates_ended)  # nor ended past it
    assert short.elapsed_s == pytest.approx(clock.now - clock.first)


def test_the_wall_clock_cap_fires_visibly(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = FakeClock(monkeypatch)
    capped = p2c.repair(stuck(), category="bus", budget_s=1.0)  # the default count: 300
    assert capped.stopped == "budget_s" and capped.timed_out and not capped.ok
    assert "wall-clock safety cap" in str(capped) and "wall-clock cap" in capped.summary()
    assert json.loads(capped.model_dump_json())["stopped"] == "budget_s"  # the run log's record
    assert len(clock.judgings) > 1


class SlowClock(FakeClock):
    """A machine 250 times slower than the fake clock's: 25 s a judging."""

    JUDGING_S = 25.0


@pytest.mark.parametrize("clock", [None, FakeClock, SlowClock])
def test_the_default_search_does_not_depend_on_the_machine_speed(
    monkeypatch: pytest.MonkeyPatch, clock: type[FakeClock] | None
) -> None:
    """The default bound is a count of candidates: the same repair on a fast machine (the real
    clock), a slow one (100 ms a judging) and one 250 times slower still, with no cap."""
    reference = p2c.repair(stuck(), category="bus")  # the real clock, default options
    if clock is not None:
        clock(monkeypatch)
    budget = None if clock is SlowClock else DEFAULT_BUDGET_S
    result = p2c.repair(stuck(), category="bus", budget_s=budget)
    assert result.ok and result.stopped is None and result.candidates == 41
    assert result.edits == reference.edits and len(result.edits) == 2
    bounded = p2c.repair(stuck(), category="bus", budget_s=budget, max_candidates=4)
    assert bounded.stopped == "max_candidates" and bounded.candidates == 4 and not bounded.ok


def test_a_search_that_judged_its_whole_neighbourhood_was_not_stopped() -> None:
    result = p2c.repair(wheel_on_wheel_and_glued_axles(), category="bus", max_edits=1)
    assert not result.ok and result.stopped is None  # every one-edit candidate judged
    assert 0 < result.candidates < DEFAULT_MAX_CANDIDATES


def test_answers_without_a_plan_and_bad_options() -> None:
    assert p2c.repair(broken_format(), function="hit", **COUNTED).outcome == "nothing to repair"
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
    code = main(["repair", str(plan), "--function", "rolling", *COUNTED_CLI, "--out", str(out)])
    assert code == 0 and "repaired: 2 edit(s), 41 candidate(s)" in capsys.readouterr().out
    assert main(["validate", str(out), "--function", "rolling"]) == 0
    capsys.readouterr()
    # one candidate cannot fix two glued axles: the count ends the search, not the clock
    one = ["--budget", "3600", "--max-candidates", "1", "--json"]
    code = main(["repair", str(plan), "--function", "rolling", *one])
    report = json.loads(capsys.readouterr().out)
    assert code == 1 and report["outcome"] == "no repair within budget"
    assert report["candidates"] == 1 and report["plan"] is None
    assert main(["repair", str(plan), "--budget", "-1"]) == 2
    for bad in ("0", "-3", "2.5", "many"):
        with pytest.raises(SystemExit) as usage:
            main(["repair", str(plan), "--max-candidates", bad])
        assert usage.value.code == 2
    assert "--max-candidates N" in capsys.readouterr().err


def test_the_repair_strategy_repairs_before_re_prompting() -> None:
    script = Script(stuck(), template("bus"))
    counted = {"type": "repair", "then": "resample", **COUNTED}
    result = p2c.Pipeline(script, strategy=counted).run("bus")
    assert result.ok and len(script.requests) == 1  # repaired: no second request
    first, repaired = result.attempts
    assert first.source == "llm" and not first.ok
    assert repaired.source == "repair" and repaired.ok and len(repaired.edits) == 2
    assert result.final == repaired and result.requests == 1
    assert list(result.to_pandas()["source"]) == ["llm", "repair"]
    unrepairable = Script(broken_format(), template("bus"))
    fallback = p2c.Pipeline(unrepairable, strategy={"type": "repair", **COUNTED}).run("bus")
    assert fallback.ok and len(unrepairable.requests) == 2  # no plan to repair: resample
    assert [a.source for a in fallback.attempts] == ["llm", "llm"]
    spec = p2c.to_config(p2c.strategies.build("repair"))
    assert spec == {
        "type": "repair.v1",
        "then": {"type": "resample.v1"},
        "budget_s": 120.0,
        "max_edits": 2,
        "hints": True,
        "max_candidates": 300,
    }
    assert p2c.to_config(p2c.strategies.build(spec)) == spec


def test_composed_strategy_names_and_their_errors() -> None:
    pipe = p2c.Pipeline(strategy="repair+feedback")
    assert pipe.to_config()["strategy"]["then"] == {"type": "feedback.v1"}
    assert p2c.Pipeline.from_config(pipe.to_config()).to_config() == pipe.to_config()
    with pytest.raises(ConfigurationError, match="FIRST\\+THEN"):
        p2c.Pipeline(strategy="repair+")
    with pytest.raises(ConfigurationError, match="no option 'then'"):
        p2c.Pipeline(strategy="resample+feedback")  # resample composes with nothing
    with pytest.raises(ConfigurationError, match="max_candidates"):
        p2c.Pipeline(strategy={"type": "repair", "max_candidates": 0})
    with pytest.raises(ConfigurationError, match="budget_s"):
        p2c.Pipeline(strategy={"type": "repair", "budget_s": float("nan")})


def wheel_on_wheel_and_glued_axles() -> str:
    """A bus whose axles are FIXED and whose Wheel_2 sits where Wheel_1 is: one edit gets it
    past the collision, then it cannot roll (two more edits would be needed)."""
    parts = json.loads(stuck())
    wheels = [part for part in parts if part["Name"].startswith("Wheel")]
    wheels[1]["Connections"] = wheels[0]["Connections"]
    return json.dumps(parts)


def test_a_failed_search_reports_its_closest_miss() -> None:
    result = p2c.repair(wheel_on_wheel_and_glued_axles(), category="bus", max_edits=1, **COUNTED)
    assert not result.ok and result.verdict.failed_stage == "position"
    assert result.partial and result.partial_failed_stage == "physics"
    assert "closest: past the position stage" in str(result)
    answer = wheel_on_wheel_and_glued_axles()
    nothing = p2c.repair(answer, category="bus", max_edits=1, budget_s=3600.0, max_candidates=1)
    assert nothing.candidates == 1 and nothing.partial == ()  # the first edit did not help


def test_max_candidates_bounds_the_search_independently_of_time() -> None:
    runs = [p2c.repair(stuck(), category="bus", max_candidates=4, budget_s=3600) for _ in range(2)]
    assert [r.candidates for r in runs] == [4, 4]
    assert runs[0].outcome == runs[1].outcome and runs[0].edits == runs[1].edits
    with pytest.raises(ConfigurationError, match="max_candidates"):
        p2c.repair(stuck(), category="bus", max_candidates=True)


def test_a_feedback_re_prompt_carries_the_closest_repair_as_a_hint() -> None:
    def last_user_text(request: p2c.LLMRequest) -> str:
        content = request.messages[-1]["content"]
        return " ".join(part["text"] for part in content if part["type"] == "text")

    answer = wheel_on_wheel_and_glued_axles()
    strategy = {"type": "repair", "then": "feedback", "max_edits": 1, **COUNTED}
    script = Script(answer, template("bus"))
    result = p2c.Pipeline(script, strategy=strategy).run("bus")
    assert result.ok and len(script.requests) == 2
    hint = last_user_text(script.requests[1])
    assert "Your previous plan failed in the collision and position validation step" in hint
    assert "Hint: a search of small edits" in hint and "Wheel_1: to_face" in hint
    assert "then failed in the physics simulation step" in hint
    for quiet in ({**strategy, "hints": False}, {**strategy, "then": "resample"}):
        script = Script(answer, template("bus"))
        p2c.Pipeline(script, strategy=quiet).run("bus")
        assert "Hint:" not in json.dumps(script.requests[1].messages)


def test_an_odd_part_out_is_made_like_its_siblings_first() -> None:
    parts = json.loads(template("bus"))
    wheel = next(p for p in parts if p["Name"] == "Wheel_1")
    wheel["Available_obj"] = "disc_d120_l20"  # one wheel swapped for a larger disc
    answer = json.dumps(parts)
    assert not p2c.judge(answer, category="bus").ok
    result = p2c.repair(answer, category="bus", **COUNTED)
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
    result = p2c.repair(answer, category="skateboard", **COUNTED)
    assert result.ok and len(result.edits) == 1 and result.edits[0].startswith("Wheel_3: ")


def test_a_hole_in_the_wrong_place_is_moved_when_the_failure_names_what_is_inserted() -> None:
    parts = json.loads(template("bus"))
    body = next(p for p in parts if p["Name"] == "Body_1")
    hole = next(m for m in body["Modifications"] if m["Name"] == "Hole_2")
    hole["Align_x"] = "FRONT" if hole["Align_x"] != "FRONT" else "BACK"  # onto the other axle
    answer = json.dumps(parts)
    failed = p2c.judge(answer, category="bus")
    assert failed.failed_stage == "position"
    assert "Body_1" not in json.dumps([f.details for f in failed.failures])  # only the axles
    result = p2c.repair(answer, category="bus", **COUNTED)
    assert result.ok and result.edits[0].startswith("Body_1: Align_x of Hole_")  # either hole
    assert p2c.judge(result.plan.to_json(), category="bus").ok  # type: ignore[union-attr]
