"""The Pipeline: judge, the paper's strategies (request counts), best-of-N, cache, results."""

from __future__ import annotations

import asyncio
import json
import time
from pathlib import Path
from typing import Any

import pytest
from paths import REPO
from plans import Script, broken_format, colliding, stuck, template

import prompt2craft as p2c
from prompt2craft.errors import ConfigurationError, LLMError, UnknownComponentError
from prompt2craft.model.exchange import LLMRequest, LLMResponse
from prompt2craft.stages.validation import ValidationContext

# --------------------------------------------------------------------------------------- judge


def test_judge_runs_every_stage_on_a_template() -> None:
    verdict = p2c.judge(template("bus"), category="bus")
    assert verdict.ok and verdict.failed_stage is None
    assert verdict.stages == ["format", "position", "physics"]
    assert verdict.function_test == "rolling.v1"
    assert verdict.function_result is not None and verdict.function_result.ok
    assert verdict.assembly is not None and len(verdict.assembly) == len(verdict.plan)


def test_judge_stops_at_the_first_failing_stage() -> None:
    broken = p2c.judge(broken_format(), function="hit")
    assert not broken.ok and broken.failed_stage == "format" and broken.stages == ["format"]
    assert broken.plan is None and broken.assembly is None and broken.function_result is None
    assert broken.feedback() and broken.codes
    collided = p2c.judge(colliding(), function="support")
    assert collided.failed_stage == "position" and "position.collision" in collided.codes
    assert collided.plan is not None and collided.function_result is None


def test_judge_without_a_function_runs_no_physics() -> None:
    verdict = p2c.judge(template("hammer"))
    assert verdict.ok and verdict.stages == ["format", "position"]
    assert verdict.function_test is None


def test_judge_physics_failure_keeps_the_assembly() -> None:
    verdict = p2c.judge(stuck(), category="bus")
    assert verdict.failed_stage == "physics", verdict
    assert verdict.assembly is not None and verdict.function_result is not None
    assert verdict.codes[0].startswith("physics.")


def test_judge_validators_are_the_callers_choice() -> None:
    class NoHammers(p2c.Validator):
        """Refuses every plan (to see it run only when named)."""

        stage = "format"

        def check(self, context: ValidationContext) -> p2c.StageReport:
            failure = p2c.Failure(code="format.refused", message="no")
            return p2c.StageReport(stage="format", failures=(failure,))

    pipe = p2c.Pipeline(strategy="none")
    p2c.validators.register("test.no_hammers.v1", NoHammers)
    try:
        assert p2c.judge(template("hammer")).ok  # registered, not named: not run
        assert pipe.judge(template("hammer"), "hammer").ok  # an existing pipeline is unchanged
        named = p2c.judge(template("hammer"), validators=["test.no_hammers"])
        assert named.codes == ["format.refused"]
    finally:
        p2c.validators.unregister("test.no_hammers.v1")


def test_judge_option_errors_are_configuration_errors() -> None:
    with pytest.raises(ConfigurationError, match="Accepted options: tolerance_mm"):
        p2c.judge(template("hammer"), validators=[{"type": "collision", "tolerance": 1}])
    with pytest.raises(UnknownComponentError, match="Did you mean"):
        p2c.judge(template("hammer"), function="rollin")
    with pytest.raises(ConfigurationError, match="physics has no setting 'gravity'"):
        p2c.judge(template("hammer"), physics={"gravity": 1})


def test_verdict_prints_short() -> None:
    verdict = p2c.judge(broken_format())
    assert len(repr(verdict)) < 400 and "failed_stage='format'" in repr(verdict)
    assert "<table>" in verdict._repr_html_()
    assert str(verdict).startswith("failed at format")


# ----------------------------------------------------------------------------------- strategies


@pytest.mark.parametrize(
    ("strategy", "answers", "requests", "ok"),
    [
        ("none", ["broken", "x"], 1, False),
        ("resample", ["broken", "broken", "broken", "x"], 3, False),
        ("resample", ["broken", "TEMPLATE"], 2, True),
        ("feedback-presim", ["broken", "broken", "x"], 2, False),
        ("feedback-presim", ["FALLS", "TEMPLATE"], 1, False),  # physics: no re-prompt
        ("feedback", ["broken", "FALLS", "TEMPLATE"], 3, True),  # presim, then physics
        ("feedback", ["broken", "broken", "TEMPLATE"], 2, False),  # presim budget used up
        ("feedback", ["FALLS", "FALLS", "TEMPLATE"], 2, False),  # physics budget used up
        ("feedback", ["FALLS", "broken", "TEMPLATE"], 3, True),
    ],
)
def test_each_strategy_makes_exactly_the_papers_requests(
    strategy: str, answers: list[str], requests: int, ok: bool
) -> None:
    texts = {"broken": broken_format(), "TEMPLATE": template("bus"), "FALLS": stuck()}
    script = Script(*(texts.get(a, a) for a in answers))
    result = p2c.Pipeline(script, strategy=strategy).run("bus")
    assert len(script.requests) == requests == result.requests
    assert result.ok is ok
    assert [r.attempt for r in script.requests] == list(range(requests))


def test_feedback_reprompt_carries_the_answer_and_the_failure() -> None:
    script = Script(broken_format(), template("table"))
    result = p2c.Pipeline(script, strategy="feedback").run("table")
    first, second = script.requests
    assert len(second.messages) == len(first.messages) + 2
    assert second.messages[-2] == {"role": "assistant", "content": broken_format()}
    feedback = second.messages[-1]["content"][0]["text"]
    failure = result.attempts[0].verdict.failures[0]
    assert failure.message in feedback and failure.code in feedback
    assert result.attempts[1].feedback_given


def test_resample_sends_the_initial_input_again() -> None:
    script = Script(broken_format(), template("table"))
    p2c.Pipeline(script, strategy="resample").run("table")
    first, second = script.requests
    assert second.messages == first.messages and second.attempt == 1
    assert broken_format() not in json.dumps(second.messages)


def test_truncation_is_its_own_outcome_and_is_reprompted() -> None:
    class Truncating:
        def __init__(self) -> None:
            self.calls = 0

        def complete(self, request: LLMRequest) -> LLMResponse:
            self.calls += 1
            if self.calls == 1:
                return LLMResponse(text="", finish_reason="length")
            return LLMResponse(text=template("hammer"))

    result = p2c.Pipeline(Truncating(), strategy="feedback").run("hammer")
    first = result.attempts[0].verdict
    assert first.failed_stage == "llm" and first.codes == ["llm.truncated"]
    assert result.ok and result.requests == 2


def test_max_reprompts_is_an_option_and_users_register_strategies() -> None:
    script = Script(broken_format())
    p2c.Pipeline(script, strategy={"type": "resample", "max_reprompts": 4}).run("hammer")
    assert len(script.requests) == 5

    class TwiceThenStop(p2c.Strategy):
        """Re-prompt with the initial input twice, whatever failed."""

        max_reprompts = 2

        def next_prompt(self, history: Any) -> Any:
            return history[-1].prompt.again() if len(history) <= 2 else None

    p2c.strategies.register("test.twice.v1", TwiceThenStop)
    try:
        script = Script(broken_format())
        pipe = p2c.Pipeline(script, strategy="test.twice")
        pipe.run("hammer")
        assert len(script.requests) == 3
        assert p2c.to_config(pipe.strategy) == {"type": "test.twice.v1"}
    finally:
        p2c.strategies.unregister("test.twice.v1")
    with pytest.raises(ConfigurationError, match="max_reprompts must be a whole number"):
        p2c.Pipeline(strategy={"type": "resample", "max_reprompts": -1})


# ----------------------------------------------------------------------------------- best of N


HANG_S = 60.0
"""The longest a held answer waits for what it is held for (s): only a hang guard, so a broken
pipeline fails the test instead of hanging the suite; a working one never waits for it."""


class Held:
    """An async backend whose answers are held until a condition on the requests in flight, so
    which requests overlap is fixed by the test, not by the machine's speed. Sample ``good``'s
    second answer is the hammer template, every other answer broken (format).

    ``hold(request)`` says what an answer waits for (None: answer at once); ``started`` and
    ``cancelled`` record ``(sample, attempt)`` of each request; ``max_in_flight`` is the most
    requests in flight at once (incremented when a request starts, decremented when it ends).
    """

    def __init__(self, good: int | None, hold: Any = None) -> None:
        self.good = good
        self.hold = hold or (lambda request: None)
        self.started: list[tuple[int, int]] = []
        self.cancelled: list[tuple[int, int]] = []
        self.in_flight = 0
        self.max_in_flight = 0

    async def acomplete(self, request: LLMRequest) -> LLMResponse:
        key = (request.sample, request.attempt)
        self.started.append(key)
        self.in_flight += 1
        self.max_in_flight = max(self.max_in_flight, self.in_flight)
        try:
            until = self.hold(request)
            deadline = time.monotonic() + HANG_S
            while until is not None and not until() and time.monotonic() < deadline:
                await asyncio.sleep(0.001)
            await asyncio.sleep(0)  # every answer yields to the event loop once
        except asyncio.CancelledError:
            self.cancelled.append(key)
            raise
        finally:
            self.in_flight -= 1
        good = request.sample == self.good and request.attempt == 1
        return LLMResponse(text=template("hammer") if good else broken_format())

    def complete(self, request: LLMRequest) -> LLMResponse:  # pragma: no cover - not used
        raise AssertionError("the pipeline awaits acomplete")


def test_best_of_n_runs_chains_concurrently_and_the_first_success_wins() -> None:
    def hold(request: LLMRequest) -> Any:
        if request.attempt == 0:  # the four first requests are in flight at once
            return lambda: sum(a == 0 for _, a in backend.started) == 4
        if (request.sample, request.attempt) == (2, 1):  # the winner, once the others asked
            return lambda: sum(a == 2 for _, a in backend.started) == 3  # for a third answer
        if request.attempt == 2:
            return lambda: False  # never answered: the winner must cancel them
        return None

    backend = Held(good=2, hold=hold)
    result = p2c.Pipeline(backend, strategy="resample", samples=4).run("hammer")
    assert result.ok and result.chosen == (2, 2)
    assert backend.max_in_flight == 4  # four chains at once
    assert {s for s, _ in backend.started} == {0, 1, 2, 3}
    assert sorted(backend.started) == sorted([(s, a) for s in range(4) for a in (0, 1)]
                                             + [(0, 2), (1, 2), (3, 2)])  # fmt: skip
    assert sorted(backend.cancelled) == [(0, 2), (1, 2), (3, 2)]  # round 3 was cancelled
    assert all(a.index < 2 for a in result.attempts)
    assert backend.in_flight == 0


def test_best_of_n_concurrency_bounds_requests_in_flight() -> None:
    def hold(request: LLMRequest) -> Any:
        pair = (len(backend.started) + 1) // 2  # answered in pairs: both of a pair in flight
        return lambda: len(backend.started) >= 2 * pair

    backend = Held(good=None, hold=hold)
    result = p2c.Pipeline(backend, strategy="none", samples=4, concurrency=2).run("hammer")
    assert backend.max_in_flight == 2  # 4 requests, 2 at a time
    assert not result.ok and result.requests == 4 and len(backend.started) == 4
    assert result.chosen is not None and result.final is not None


def test_select_best_prefers_the_furthest_stage() -> None:
    class BySample:
        def complete(self, request: LLMRequest) -> LLMResponse:
            texts = [broken_format(), colliding(), template("table")]
            return LLMResponse(text=texts[request.sample])

    result = p2c.Pipeline(BySample(), strategy="none", samples=3, select="best").run("table")
    assert result.requests == 3 and result.chosen == (2, 1) and result.ok
    no_winner = p2c.Pipeline(BySample(), strategy="none", samples=2, select="best").run("table")
    assert not no_winner.ok and no_winner.chosen == (1, 1)  # position beats format


def test_an_llm_error_stops_the_run() -> None:
    class Failing:
        def complete(self, request: LLMRequest) -> LLMResponse:
            raise LLMError("provider down")

    with pytest.raises(LLMError, match="provider down"):
        p2c.Pipeline(Failing(), samples=2).run("hammer")


def test_run_works_inside_a_running_event_loop() -> None:
    async def notebook_cell() -> p2c.CraftResult:
        pipe = p2c.Pipeline()
        awaited = await pipe.arun("bus")
        assert awaited.ok
        return pipe.run("bus")  # the sync form inside a running loop, as in Jupyter

    assert asyncio.run(notebook_cell()).ok


# ---------------------------------------------------------------------------------------- cache


def test_cache_hits_on_a_rerun_and_misses_on_a_new_attempt(tmp_path: Path) -> None:
    spec = {"type": "offline", "temperature": 0.9}
    pipe = p2c.Pipeline(spec, strategy="none", cache=tmp_path / "cache")
    first = pipe.run("hammer", seed=3)
    again = pipe.run("hammer", seed=3)
    assert not first.attempts[0].response.cached and again.attempts[0].response.cached
    assert again.attempts[0].answer == first.attempts[0].answer
    backend = pipe.llm
    request = LLMRequest(messages=({"role": "user", "content": "x"},), category="hammer")
    assert backend.key(request) != backend.key(request.model_copy(update={"attempt": 1}))
    assert backend.key(request) != backend.key(request.model_copy(update={"sample": 1}))
    assert backend.key(request) != backend.key(request.model_copy(update={"seed": 5}))
    resampled = p2c.Pipeline(spec, strategy="resample", cache=tmp_path / "cache")
    assert resampled.llm.lookup(request.model_copy(update={"attempt": 1})) is None


def test_cache_of_a_live_backend_without_a_spec_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigurationError, match="cannot cache this backend"):
        p2c.Pipeline(Script("x"), cache=tmp_path / "c")


# --------------------------------------------------------------------------------------- config


def test_config_round_trips_through_toml(tmp_path: Path) -> None:
    pipe = p2c.Pipeline(
        {"type": "offline", "temperature": 0.5},
        strategy={"type": "feedback", "max_reprompts": 1},
        samples=2,
        validators=[*p2c.DEFAULT_VALIDATORS["format"], {"type": "collision", "tolerance_mm": 0.1}],
        function_test={"type": "rolling", "min_turns": 1.5},
        physics={"friction": 0.6},
    )
    path = pipe.save_config(tmp_path / "pipe.toml")
    loaded = p2c.Pipeline.from_config(path)
    assert loaded.to_config() == pipe.to_config()
    config = loaded.to_config()
    assert config["backend"] == {"type": "offline.v1", "temperature": 0.5}
    assert config["function_test"] == {"type": "rolling.v1", "min_turns": 1.5}
    assert config["physics"]["friction"] == 0.6


def test_shipped_configs_load() -> None:
    configs = REPO / "configs"
    default = p2c.Pipeline.from_config(configs / "default.toml")
    assert default.to_config()["backend"]["type"] == "offline.v1"
    paper = p2c.Pipeline.from_config(configs / "paper.toml")
    backend = paper.to_config()["backend"]
    assert backend["model"] == "openai/o4-mini-2025-04-16"
    assert backend["reasoning_effort"] == "high"
    assert paper.to_config()["strategy"] == {"type": "resample.v1", "max_reprompts": 2}


def test_config_errors_name_what_is_allowed(tmp_path: Path) -> None:
    with pytest.raises(ConfigurationError, match=r"unknown pipeline setting.*'sample'"):
        p2c.Pipeline.from_config({"sample": 2})
    bad = tmp_path / "bad.toml"
    bad.write_text("samples = [\n", encoding="utf-8")
    with pytest.raises(ConfigurationError, match="cannot read the pipeline config"):
        p2c.Pipeline.from_config(bad)
    with pytest.raises(ConfigurationError, match="samples must be a whole number"):
        p2c.Pipeline(samples=0)
    with pytest.raises(ConfigurationError, match="concurrency must be a whole number"):
        p2c.Pipeline(concurrency=0)
    with pytest.raises(ConfigurationError, match="select must be 'first' or 'best'"):
        p2c.Pipeline(select="fastest")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="has no option 'temprature'"):
        p2c.Pipeline({"type": "offline", "temprature": 1})


def test_replace_changes_one_slot() -> None:
    pipe = p2c.Pipeline()
    strict = pipe.replace(strategy="none", samples=2)
    assert strict.samples == 2 and pipe.samples == 1
    assert strict.to_config()["strategy"] == {"type": "none.v1"}
    with pytest.raises(ConfigurationError, match="no option 'strategie'"):
        pipe.replace(strategie="none")


def test_a_model_string_is_a_litellm_backend() -> None:
    pipe = p2c.Pipeline("openai/o4-mini-2025-04-16")
    assert pipe.to_config()["backend"]["type"] == "litellm.v1"
    assert pipe.to_config()["backend"]["model"] == "openai/o4-mini-2025-04-16"


def test_api_base_goes_to_the_backend_and_round_trips() -> None:
    url = "http://127.0.0.1:9/v1"
    pipe = p2c.Pipeline("openai/local-model", api_base=url)
    config = pipe.to_config()
    assert config["backend"]["api_base"] == url and "api_base" not in config
    assert p2c.Pipeline.from_config(config).to_config() == config
    assert pipe.replace(strategy="none").to_config()["backend"]["api_base"] == url
    assert "api_base" not in pipe.replace(backend="offline").to_config()["backend"]
    with pytest.raises(ConfigurationError, match="api_base"):
        p2c.Pipeline("offline", api_base=url)  # the backend's own error


# --------------------------------------------------------------------------------------- result


@pytest.mark.parametrize("category", ["hammer", "truck"])
def test_result_saves_files_that_load(tmp_path: Path, category: str) -> None:
    import mujoco
    import trimesh

    result = p2c.Pipeline().run(category, seed=1)
    assert result.ok
    saved = result.save(tmp_path / "out")
    names = {p.name for p in (tmp_path / "out").iterdir()}
    assert {"craft.json", "attempts.json", "craft.glb", "craft.xml", "render.png"} <= names
    assert p2c.parse_plan((tmp_path / "out" / "craft.json").read_text()).ok
    scene = trimesh.load(tmp_path / "out" / "craft.glb")
    assert len(scene.geometry) == len(result.plan)
    mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "craft.xml"))
    loaded = p2c.CraftResult.load(tmp_path / "out")
    assert loaded == saved and loaded.ok and loaded.plan == result.plan
    frame = loaded.to_pandas()
    assert list(frame["ok"]) == [True] and "failed_stage" in frame.columns


def test_attempts_are_numbered_from_1_everywhere(tmp_path: Path) -> None:
    """One numbering, as people count: to_pandas, chosen, the printed lines; a result saved
    with the old 0-based ``chosen`` loads with the same attempt chosen."""
    script = Script(broken_format(), template("hammer"))
    result = p2c.Pipeline(script, strategy="resample").run("hammer")
    assert result.ok and [a.number for a in result.attempts] == [1, 2]
    assert list(result.to_pandas()["attempt"]) == [1, 2]
    assert result.chosen == (0, 2) and result.final is result.attempts[1]
    assert "attempt 2" in str(result) and "attempt 0" not in str(result)
    result.save(tmp_path / "new")
    assert p2c.CraftResult.load(tmp_path / "new").final == result.final
    old = json.loads((tmp_path / "new" / "attempts.json").read_text("utf-8"))
    del old["attempt_numbering"]
    old["chosen"] = [0, 1]  # how a result saved before numbered its second attempt
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "attempts.json").write_text(json.dumps(old), "utf-8")
    loaded = p2c.CraftResult.load(tmp_path / "old")
    assert loaded.chosen == (0, 2) and loaded.final == result.final


def test_result_messages_hold_no_image_bytes(tmp_path: Path) -> None:
    image = REPO / "examples" / "images" / "hammer.png"
    result = p2c.Pipeline().run("hammer", image=image)
    url = result.attempts[0].messages[1]["content"][1]["image_url"]["url"]
    assert url.startswith("data:image/png;base64,<") and "sha256:" in url


def test_result_reprs_are_readable() -> None:
    result = p2c.Pipeline().run("bus")
    assert len(repr(result)) < 300
    assert "bus (rolling): ok after 1 attempt" in str(result)
    assert "<table>" in result._repr_html_()
    scene = result.show()
    assert len(scene.geometry) == len(result.plan)


def test_a_failed_result_still_saves_its_attempts(tmp_path: Path) -> None:
    result = p2c.Pipeline(Script(broken_format()), strategy="none").run("hammer")
    saved = result.save(tmp_path / "failed")
    assert not saved.ok and saved.files["craft.glb"].startswith("skipped")
    assert p2c.CraftResult.load(tmp_path / "failed").attempts[0].verdict.failed_stage == "format"
    with pytest.raises(ConfigurationError, match="nothing to show"):
        result.show()


def test_save_refuses_a_missing_parent(tmp_path: Path) -> None:
    result = p2c.Pipeline().run("hammer")
    with pytest.raises(ConfigurationError, match=r"parent folder .* does not exist"):
        result.save(tmp_path / "no" / "such")


def test_assembly_and_report_reprs_are_short() -> None:
    verdict = p2c.judge(template("truck"), category="truck")
    assert len(repr(verdict.assembly)) < 300 and "9 parts" in repr(verdict.assembly)
    assert "<table>" in verdict.assembly._repr_html_()
    for report in verdict.reports:
        assert len(repr(report)) < 300 and repr(report).startswith("StageReport(")
        assert report._repr_html_().startswith(f"<b>{report.stage}</b>")
    broken = p2c.judge(broken_format()).reports[0]
    assert "format.bad_orientation" in broken._repr_html_()


def test_saving_a_failed_result_over_a_good_one_leaves_no_stale_craft(tmp_path: Path) -> None:
    p2c.Pipeline().run("hammer").save(tmp_path / "out")
    assert (tmp_path / "out" / "craft.glb").is_file()
    failed = p2c.Pipeline(Script(broken_format()), strategy="none").run("hammer")
    failed.save(tmp_path / "out")
    assert not (tmp_path / "out" / "craft.glb").exists()
    assert not (tmp_path / "out" / "craft.json").exists() and failed.plan is None


def test_a_custom_function_test_is_run_and_described_in_the_prompt() -> None:
    @p2c.function_tests.register("test.stands_still.v1")
    def stands_still(sim: Any, rng: Any, *, seconds: float = 0.2) -> bool:
        """The craft is left alone and nothing may move more than 1 mm."""
        start = sim.positions(sim.craft.assembly.names)
        sim.run(seconds)
        moved = abs(sim.positions(sim.craft.assembly.names) - start).max()
        return bool(moved < 0.001)

    try:
        script = Script(template("table"))
        pipe = p2c.Pipeline(script, function_test={"type": "test.stands_still", "seconds": 0.1})
        result = pipe.run("table")
        assert result.ok and result.function_test == "test.stands_still.v1"
        prompt = json.dumps(script.requests[0].messages)
        assert "nothing may move more than 1 mm" in prompt
        assert result.verdict.stages == ["format", "position", "physics"]
    finally:
        p2c.function_tests.unregister("test.stands_still.v1")


def test_the_offline_planner_answers_with_the_template_adapted_to_the_users_scene() -> None:
    scene = REPO / "configs" / "scenes" / "lab-drawer.toml"
    result = p2c.Pipeline(scene=scene, strategy="none").run("hammer")
    assert result.ok, result.verdict  # its objects are the scene's, not the default scene's
    names = {obj.name for obj in p2c.load_scene(scene).objects}
    assert {part.available_obj for part in result.plan} <= names
    assert "format.unknown_object" not in result.verdict.codes


def test_function_versions_choose_the_stricter_tests_for_every_category() -> None:
    strict = p2c.Pipeline.from_config(REPO / "configs" / "strict.toml")
    assert strict.judge_for("hammer").function_test_name == "hit.v3"
    assert strict.judge_for("table").function_test_name == "support.v3"
    assert strict.judge_for("truck").function_test_name == "rolling.v3"
    assert p2c.Pipeline().judge_for("hammer").function_test_name == "hit.v1"
    assert strict.to_config()["function_versions"]["hit"] == "hit.v3"
    result = strict.run("table")
    assert result.ok and result.function_test == "support.v3"
    with pytest.raises(ConfigurationError, match="function_versions maps"):
        p2c.Pipeline(function_versions={"hit": 2})  # type: ignore[dict-item]
