"""``clearance.v1``: parts that no connection joins keep a minimum gap (advisory by default)."""

from __future__ import annotations

import pytest
from parts import box, position_context, rod

import prompt2craft as p2c
from prompt2craft.errors import ConfigurationError
from prompt2craft.model.assembly import Assembly, AssemblyConnection
from prompt2craft.model.plan import ContactType, Face
from prompt2craft.stages.position.clearance import ClearanceCheck


def joined(first: str, second: str) -> AssemblyConnection:
    return AssemblyConnection(
        part=first, to_part=second, contact_type=ContactType.SURFACE, fixed=True,
        to_face=Face.BOTTOM,
    )  # fmt: skip


def deck_and_wheel(gap: float) -> Assembly:
    """A deck and, below it, a wheel ``gap`` mm under its bottom face, not connected to it."""
    deck = box("Deck_1", (0, 0, 50), (200, 60, 10))
    wheel = rod("Wheel_1", (0, 0, 45 - gap - 20), 40, 20, 1)
    return Assembly(parts=(deck, wheel))


def test_a_wheel_brushing_the_deck_is_a_warning_with_the_gap() -> None:
    report = ClearanceCheck().check(position_context(deck_and_wheel(0.4)))
    assert report.ok and len(report.warnings) == 1
    assert "'Deck_1' and 'Wheel_1'" in report.warnings[0] and "0.40 mm apart" in report.warnings[0]
    measured = report.measurements
    assert measured["close_pairs"] == 1 and measured["smallest_gap_mm"] == pytest.approx(0.4)


def test_with_fail_it_is_a_failure_and_clear_pairs_pass() -> None:
    strict = ClearanceCheck(min_gap_mm=2.0, fail=True)
    report = strict.check(position_context(deck_and_wheel(1.5)))
    assert report.codes == ["position.clearance"]
    assert report.failures[0].details["gap_mm"] == pytest.approx(1.5)
    assert strict.check(position_context(deck_and_wheel(2.5))).ok
    touching = strict.check(position_context(deck_and_wheel(0.0)))
    assert "touch" in touching.failures[0].message


def test_connected_parts_are_not_checked() -> None:
    parts = deck_and_wheel(0.0).parts
    connected = Assembly(parts=parts, connections=(joined("Wheel_1", "Deck_1"),))
    report = ClearanceCheck(fail=True).check(position_context(connected))
    assert report.ok and report.measurements["pairs_checked"] == 0


def test_templates_keep_a_millimetre_and_the_validator_runs_only_when_named() -> None:
    named = [*p2c.DEFAULT_VALIDATORS["format"], *p2c.DEFAULT_VALIDATORS["position"], "clearance"]
    for name in p2c.categories.names():
        verdict = p2c.judge(p2c.get_category(name).template_json(), validators=named)
        assert verdict.ok
        position = next(r for r in verdict.reports if r.stage == "position")
        assert "clearance.v1" in position.measurements
        assert not [w for w in position.warnings if w.startswith("clearance.v1")], name
    default = p2c.judge(p2c.get_category("hammer").template_json())
    assert "clearance.v1" not in default.reports[1].measurements


def test_bad_minimum_is_a_configuration_error() -> None:
    with pytest.raises(ConfigurationError, match="min_gap_mm must be > 0"):
        p2c.validators.build({"type": "clearance", "min_gap_mm": 0})
