"""The physics function tests: every template passes its own; broken crafts fail for the right
reason; runs are deterministic; divergence is its own outcome; custom tests in a few lines, as
classes or plain functions with options; every run on its own test object."""

from __future__ import annotations

import functools
import json
import math
import pickle
import re
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import pytest
from paths import REPO
from plans import template_parts as template

import prompt2craft as p2c
from prompt2craft.errors import ConfigurationError, RegistryError
from prompt2craft.model.assembly import Assembly
from prompt2craft.registry import to_config
from prompt2craft.stages.physics.functions.base import FunctionTest, Outcome, function_test
from prompt2craft.stages.physics.functions.rolling import RollingTest
from prompt2craft.stages.physics.simulation import Simulation
from prompt2craft.stages.physics.stage import run_function_test

CATEGORIES = sorted(p2c.categories.names())


def assembly_of(parts: list[dict[str, Any]]) -> Assembly:
    return _assembly_of(json.dumps(parts))


@functools.cache
def _assembly_of(plan_json: str) -> Assembly:
    plan = p2c.parse_plan(plan_json)
    assert plan.ok, plan.report
    position = p2c.check_position(plan.plan)
    assert position.ok, position.report
    assert position.assembly is not None
    return position.assembly


def run(parts: list[dict[str, Any]], test: str, **options: Any) -> p2c.StageReport:
    return run_function_test(test, assembly_of(parts), **options).report


@pytest.mark.parametrize("name", CATEGORIES)
def test_every_template_passes_its_own_function_test(name: str) -> None:
    category = p2c.get_category(name)
    result = run_function_test(category.function, assembly_of(template(name)))
    assert result.ok, result.report
    assert result.test == f"{category.function}.v1"


def test_rolling_measures_turns_distance_and_drift() -> None:
    report = run(template("truck"), "rolling")
    measured = report.measurements
    assert measured["pushed_part"] == "Chassis_1"  # the most-connected part
    assert measured["forward_m"] >= 1.0 and measured["drift_m"] <= 0.2 * measured["forward_m"]
    assert all(turns >= 1.0 for turns in measured["turns"].values())


def test_wheels_that_do_not_touch_the_ground_do_not_turn() -> None:
    bus = template("bus")
    for part in bus:
        if part["Name"].startswith("Wheel"):
            part["Available_obj"] = "disc_d30_l10"  # radius 15 < the axle's 20 mm height
        for hole in part["Modifications"]:
            hole["Align_z"] = "CENTER"  # axles at the body's mid-height, 20 mm above its bottom
    report = run(bus, "rolling")
    assert report.codes == ["physics.rolling.not_enough_rotation"]
    assert "'Wheel_1' 0.0" in report.failures[0].message


def test_wheels_that_cannot_turn_fail() -> None:
    bus = template("bus")
    for part in bus:
        for connection in part["Connections"]:
            if connection["contact_type"] == "Inserted":
                connection["type"] = "FIXED"  # axles glued into the body
    report = run(bus, "rolling")
    assert report.codes == ["physics.rolling.not_enough_rotation"]
    assert report.failures[0].details["forward_m"] < 0.1


def test_table_with_its_legs_under_one_side_tips() -> None:
    table = [part for part in template("table") if part["Name"] not in ("Leg_3", "Leg_4")]
    report = run(table, "support")
    # named by what happened (it tipped); the shared condition that stopped it is kept
    assert report.codes == ["physics.support.tipped"]
    failure = report.failures[0]
    assert failure.details["shared_code"] == "physics.ground_contact"
    assert failure.details["tipped_part"] == "Tabletop_1" and failure.details["tilt_deg"] > 10
    assert "'Tabletop_1' touched the ground" in failure.message and "tipped over" in failure.message


def test_loose_board_balanced_on_a_rod_slides_off_under_the_push() -> None:
    table = template("table")
    table[0]["exec_function"] = False
    on_top = {
        "contact_type": "Surface",
        "to_face": "BOTTOM",
        "align_x": "CENTER",
        "align_y": "CENTER",
    }
    table.append(
        {"Name": "Rod_1", "Available_obj": "rod_d25_l150", "Orientation": "LEFT_RIGHT",
         "Connections": [{"to_part": "Tabletop_1", "type": "FIXED", **on_top}]}
    )  # fmt: skip
    table.append(
        {"Name": "Board_1", "Available_obj": "plank_250x60x10", "Orientation": [250, 60, 10],
         "exec_function": True,
         "Connections": [{"to_part": "Rod_1", "type": "NON_FIXED", **on_top}]}
    )  # fmt: skip
    report = run(table, "support")
    assert report.codes[0] in ("physics.support.moved", "physics.separated")
    assert "'Board_1'" in report.failures[0].message


def test_hammer_whose_head_is_covered_misses_the_peg() -> None:
    hammer = template("hammer")
    hammer[0]["Modifications"] = []
    centred = {"contact_type": "Surface", "type": "FIXED", "to_face": "TOP", "align_x": "CENTER",
               "align_y": "CENTER"}  # fmt: skip
    hammer[1]["Connections"] = [{"to_part": "Plate_1", **centred}]
    hammer.append(
        {"Name": "Plate_1", "Available_obj": "panel_150x120x10", "Orientation": [150, 120, 10],
         "Connections": [{"to_part": "Head_1", **centred}]}
    )  # fmt: skip
    report = run(hammer, "hit")
    assert report.codes == ["physics.hit.missed"]
    assert report.failures[0].details["first_contact"] == "Handle_1"


def test_loose_hammer_handle_falls_out_of_the_head() -> None:
    """Flagged as the hit part and so not the grip, the handle hangs from nothing: held at the
    head, a NON_FIXED handle drops out of its blind hole."""
    hammer = template("hammer")
    hammer[0]["exec_function"], hammer[1]["exec_function"] = False, True
    hammer[1]["Connections"][0]["type"] = "NON_FIXED"
    report = run(hammer, "hit")
    assert report.codes == ["physics.separated"]


def test_hit_measures_the_peg() -> None:
    measured = run(template("hammer"), "hit").measurements
    assert measured["first_contact"] == "Head_1"
    assert measured["peg_depth_mm"] >= measured["required_depth_mm"]


@pytest.mark.parametrize("test", ["rolling", "support", "hit"])
def test_same_input_same_verdict_and_measurements(test: str) -> None:
    name = {"rolling": "skateboard", "support": "chair", "hit": "hammer"}[test]
    first = run(template(name), test, seed=3)
    second = run(template(name), test, seed=3)
    assert first.codes == second.codes
    assert first.measurements == second.measurements


def test_divergence_is_physics_unstable_not_a_pass() -> None:
    """A test that kicks the craft with an absurd force makes the simulation blow up: the verdict
    is physics.unstable, neither a pass nor the test's own failure."""

    class Kick(FunctionTest):
        """Kicks the tabletop with 1e15 N and would otherwise pass."""

        name = "kick"
        duration_s = 0.5

        def before_step(self, sim: Simulation, rng: Any) -> None:
            sim.apply_force("Tabletop_1", (1e15, 0.0, 1e15))

        def evaluate(self, sim: Simulation) -> Outcome:
            return Outcome(ok=True)

    result = run_function_test(Kick(), assembly_of(template("table")))
    assert not result.ok
    assert result.report.codes == ["physics.unstable"]
    assert result.simulated_s < 0.5  # stopped at the divergence, not reset and run on


def test_custom_function_test_in_a_notebook_cell() -> None:
    """The ~10-line function-style test of docs/function-tests.md."""

    @function_test("lab.stands_still.v1")
    def stands_still(sim: Simulation, rng: Any) -> Outcome:
        """The craft stays put for a second under gravity alone."""
        start = sim.position("Tabletop_1")
        sim.run(1.0)
        moved = float(((sim.position("Tabletop_1") - start) ** 2).sum() ** 0.5)
        return Outcome(ok=moved < 0.001, measurements={"moved_m": moved})

    try:
        result = run_function_test("lab.stands_still", assembly_of(template("table")))
        assert result.ok and result.measurements["moved_m"] < 0.001
        assert result.simulated_s == pytest.approx(1.0)
    finally:
        p2c.function_tests.unregister("lab.stands_still.v1")


def test_custom_class_test_with_hooks_in_order() -> None:
    calls: list[str] = []

    class SidePush(FunctionTest):
        """Pushed sideways, the table slides but does not tip."""

        name = "side_push"
        duration_s = 0.2

        def initialize(self, sim: Simulation, rng: Any) -> None:
            calls.append("initialize")

        def before_step(self, sim: Simulation, rng: Any) -> None:
            if calls[-1] != "before":
                calls.append("before")
            sim.apply_force("Tabletop_1", (0.0, 300.0, 0.0))

        def evaluate(self, sim: Simulation) -> Outcome:
            calls.append("evaluate")
            return Outcome(ok=True)

    result = run_function_test(SidePush(), assembly_of(template("table")))
    assert result.ok and calls == ["initialize", "before", "evaluate"]


# ------------------------------------------------------------------ registering and building


@pytest.fixture
def registered() -> Iterator[list[str]]:
    """Names registered by a test, removed afterwards."""
    names: list[str] = []
    yield names
    for name in names:
        if name in p2c.function_tests.names():
            p2c.function_tests.unregister(name)


def test_builtin_tests_are_registered_as_classes() -> None:
    for name in ("hit.v1", "support.v1", "rolling.v1"):
        factory = p2c.function_tests.get(name)
        assert isinstance(factory, type) and issubclass(factory, FunctionTest)
        assert factory.description  # the sentence the prompt uses


def test_build_with_options_and_back_to_config() -> None:
    test = p2c.function_tests.build("rolling", min_turns=2)
    assert isinstance(test, RollingTest) and test.min_turns == 2
    assert to_config(test) == test.to_config() == {"type": "rolling.v1", "min_turns": 2}
    again = p2c.function_tests.build(to_config(test))
    assert to_config(again) == to_config(test) and again is not test
    assert "at least 2 full rotations" in test.describe()
    assert "at least one full rotation" in p2c.function_tests.build("rolling").describe()
    with pytest.raises(ConfigurationError, match=r"'min_turn'.*min_turns"):
        p2c.function_tests.build({"type": "rolling", "min_turn": 2})


def test_options_of_a_spec_reach_the_run() -> None:
    truck = assembly_of(template("truck"))
    result = run_function_test({"type": "rolling", "min_distance_m": 1000.0}, truck)
    assert result.report.codes == ["physics.rolling.not_enough_distance"]
    assert "at least 1000 m needed" in result.report.failures[0].message
    assert result.test == "rolling.v1"


def test_a_built_test_is_run_on_a_fresh_object() -> None:
    test = p2c.function_tests.build("rolling", min_turns=1000)
    result = run_function_test(test, assembly_of(template("truck")))
    assert result.report.codes == ["physics.rolling.not_enough_rotation"]  # its options kept
    assert not hasattr(test, "start") and not hasattr(test, "angles")  # the run's state: elsewhere
    by_hand = RollingTest(min_turns=1000)  # no spec: run on a copy
    assert run_function_test(by_hand, assembly_of(template("truck"))).test == "rolling"
    assert not hasattr(by_hand, "start")


def test_a_class_registered_with_the_decorator(registered: list[str]) -> None:
    registered.append("lab.side_push.v1")

    @p2c.function_tests.register("lab.side_push.v1")
    class SidePush(FunctionTest):
        """Pushed sideways with force_n newtons, the table does not tip."""

        name = "side_push"
        description = "A sideways push on the top; the craft must not tip."
        duration_s = 0.2

        def __init__(self, *, force_n: float = 300.0) -> None:
            self.force_n = force_n

        def before_step(self, sim: Simulation, rng: Any) -> None:
            sim.apply_force("Tabletop_1", (0.0, self.force_n, 0.0))

        def evaluate(self, sim: Simulation) -> Outcome:
            return Outcome(ok=True, measurements={"force_n": self.force_n})

    assert p2c.function_tests.get("lab.side_push") is SidePush  # the decorator returns it as is
    result = run_function_test({"type": "lab.side_push", "force_n": 100.0}, table())
    assert result.ok and result.test == "lab.side_push.v1"
    assert result.measurements["force_n"] == 100.0
    assert p2c.function_tests.entry("lab.side_push").summary == SidePush.description


def test_a_plain_function_with_options_built_from_a_spec(registered: list[str]) -> None:
    registered.append("lab.tips.v1")

    @p2c.function_tests.register("lab.tips.v1")
    def tips(sim: Simulation, rng: Any, *, max_tilt_deg: float = 10.0) -> Outcome:
        """The top stays within max_tilt_deg degrees of level for half a second.

        (Only this first paragraph goes into the prompt.)
        """
        sim.run(0.5)
        tilt = math.degrees(math.acos(min(1.0, sim.rotation_matrix("Tabletop_1")[2, 2])))
        measured = {"tilt_deg": tilt, "max_tilt_deg": max_tilt_deg}
        return Outcome(ok=tilt <= max_tilt_deg, measurements=measured)

    assert callable(tips) and tips.__name__ == "tips"  # the decorator returns the function
    test = p2c.function_tests.build({"type": "lab.tips", "max_tilt_deg": 5})
    assert isinstance(test, FunctionTest) and test.name == "lab.tips"
    assert to_config(test) == {"type": "lab.tips.v1", "max_tilt_deg": 5}
    assert (
        test.describe() == "The top stays within max_tilt_deg degrees of level for half a second."
    )
    result = run_function_test({"type": "lab.tips", "max_tilt_deg": 5}, table())
    assert result.ok and result.test == "lab.tips.v1" and result.measurements["max_tilt_deg"] == 5
    assert run_function_test("lab.tips", table()).measurements["max_tilt_deg"] == 10.0
    with pytest.raises(ConfigurationError, match="max_tilt_deg"):
        p2c.function_tests.build({"type": "lab.tips", "max_tilt": 5})


def test_a_plain_function_returning_false_fails_with_its_base_name(
    registered: list[str],
) -> None:
    registered.append("lab.never.v1")
    p2c.function_tests.register("lab.never.v1", lambda sim, rng: False)
    result = run_function_test("lab.never", table())
    assert not result.ok and result.report.codes == ["physics.lab.never.failed"]


def test_a_class_without_a_name_fails_with_its_registered_base_name(
    registered: list[str],
) -> None:
    registered.append("lab.refuses.v1")

    @p2c.function_tests.register("lab.refuses.v1")
    class Refuses(FunctionTest):
        duration_s = 0.01

        def evaluate(self, sim: Simulation) -> Outcome:
            return Outcome(ok=False)

    result = run_function_test("lab.refuses", table())
    assert result.report.codes == ["physics.lab.refuses.failed"]
    assert "failed the lab.refuses test" in result.report.failures[0].message


def test_an_instance_or_a_non_test_is_refused(registered: list[str]) -> None:
    registered.append("lab.bad.v1")
    with pytest.raises(RegistryError, match="register the class, not an instance") as refused:
        p2c.function_tests.register("lab.bad.v1", RollingTest())
    assert "function_tests.register('lab.bad.v1', RollingTest)" in str(refused.value)
    with pytest.raises(RegistryError, match=r"fn\(sim, rng, \*\*options\)"):
        p2c.function_tests.register("lab.bad.v1", 42)
    with pytest.raises(RegistryError, match=r"\(sim, rng, \.\.\.\) first"):
        p2c.function_tests.register("lab.bad.v1", lambda sim: True)
    with pytest.raises(RegistryError, match="not a FunctionTest subclass"):
        p2c.function_tests.register("lab.bad.v1", dict)
    assert "lab.bad.v1" not in p2c.function_tests


def _version_test(version: int) -> Callable[..., Outcome]:
    def marked(sim: Simulation, rng: Any) -> Outcome:  # one origin, as a re-run notebook cell
        return Outcome(ok=True, measurements={"version": version})

    return marked


def test_registering_again_does_not_change_a_built_test(registered: list[str]) -> None:
    registered += ["lab.marked.v1", "lab.marked.v2"]
    p2c.function_tests.register("lab.marked.v1", _version_test(1))
    built = p2c.function_tests.build("lab.marked")
    p2c.function_tests.register("lab.marked.v1", _version_test(2))  # the cell, edited and re-run
    p2c.function_tests.register("lab.marked.v2", _version_test(3))  # and a new version
    assert run_function_test(built, table()).measurements["version"] == 1
    assert run_function_test("lab.marked.v1", table()).measurements["version"] == 2
    assert run_function_test("lab.marked", table()).measurements["version"] == 3


def test_concurrent_runs_of_one_name_do_not_share_state(registered: list[str]) -> None:
    registered.append("lab.counter.v1")
    objects: list[int] = []
    lock = threading.Lock()

    class Counter(FunctionTest):
        """Counts its own steps; a shared object would count the steps of every run."""

        duration_s = 0.3

        def initialize(self, sim: Simulation, rng: Any) -> None:
            self.count = 0
            with lock:
                objects.append(id(self))

        def after_step(self, sim: Simulation) -> None:
            self.count += 1

        def evaluate(self, sim: Simulation) -> Outcome:
            return Outcome(ok=True, measurements={"count": self.count})

    p2c.function_tests.register("lab.counter.v1", Counter)
    crafts = [table(), assembly_of(template("truck"))] * 3
    expected = [run_function_test("rolling", craft).measurements for craft in crafts[:2]]
    with ThreadPoolExecutor(max_workers=6) as pool:
        counts = list(pool.map(lambda craft: run_function_test("lab.counter", craft), crafts))
        rolled = list(pool.map(lambda craft: run_function_test("rolling", craft), crafts))
    assert [result.measurements["count"] for result in counts] == [150] * 6
    assert len(set(objects)) == 6
    for index, result in enumerate(rolled):
        assert result.measurements == expected[index % 2]


def table() -> Assembly:
    return assembly_of(template("table"))


def test_the_function_tests_doc_runs_as_written(registered: list[str]) -> None:
    """Every python block of docs/function-tests.md runs, in order, in one namespace."""
    docs = REPO / "docs" / "function-tests.md"
    blocks = re.findall(r"```python\n(.*?)```", docs.read_text(encoding="utf-8"), re.DOTALL)
    assert len(blocks) >= 3
    before = set(p2c.function_tests.names())
    namespace: dict[str, Any] = {"__name__": "__main__"}
    try:
        for block in blocks:
            exec(compile(block, str(docs), "exec"), namespace)
    finally:
        registered += sorted(set(p2c.function_tests.names()) - before)
    assert registered, "the doc registers its examples"


def still(sim: Simulation, rng: Any, *, seconds: float = 0.1) -> bool:
    """The craft stands for a moment."""
    sim.run(seconds)
    return True


def test_a_function_style_test_pickles_with_its_options(registered: list[str]) -> None:
    registered.append("lab.still.v1")
    p2c.function_tests.register("lab.still.v1", still)
    test = p2c.function_tests.build("lab.still", seconds=0.2)
    again = pickle.loads(pickle.dumps(test))
    assert to_config(again) == {"type": "lab.still.v1", "seconds": 0.2}
    assert again.options == {"seconds": 0.2} and again.name == "lab.still"
    assert run_function_test(again, table()).simulated_s == pytest.approx(0.2)


def test_an_outcome_takes_a_numpy_comparison_as_a_plain_bool() -> None:
    import warnings

    import numpy as np

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy 2.2 warns when a numpy bool is read as an index
        passed = p2c.Outcome(ok=np.float64(0.001) < 0.005)
        failed = p2c.Outcome(ok=np.float64(0.01) < 0.005)
    assert passed.ok is True and failed.ok is False
