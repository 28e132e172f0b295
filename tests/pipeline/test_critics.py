"""Critics (issue 23, part 2): after a craft passes, rounds of changes kept only when they pass
every stage and raise the silhouette IoU against the photo.

The reference photo is a table with longer, thicker legs than the template, drawn by the
silhouette rasteriser (``critic_photos``); the offline planner answers with the template, so the
``silhouette`` critic has a real mismatch to remove. Other tests inject a scorer to test the
search itself, independent of ``fit_view``.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from critic_photos import TALL_LEGS, photo_of, table_parts, tall_table_photo
from PIL import Image

import prompt2craft as p2c
from prompt2craft.errors import ConfigurationError, UnknownComponentError
from prompt2craft.model.edits import oriented_dimensions
from prompt2craft.pipeline.critics import (
    Candidate,
    SilhouetteCritic,
    build_critic,
    critic_name,
    silhouette_edits,
)
from prompt2craft.pipeline.result import CraftResult
from prompt2craft.registry import to_config


@pytest.fixture(scope="module", name="photo")
def photo_fixture(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tall_table_photo(tmp_path_factory.mktemp("critic"))


@pytest.fixture(scope="module", name="improved")
def improved_fixture(photo: Path) -> CraftResult:
    return p2c.Pipeline(critic="silhouette", critic_rounds=3).run("table", image=photo)


def legs(result: CraftResult) -> set[str]:
    assert result.plan is not None
    return {part.available_obj for part in result.plan if part.name.startswith("Leg")}


# ----------------------------------------------------------------------------- the registry


def test_critics_are_built_from_a_name_a_spec_or_an_object() -> None:
    assert isinstance(build_critic("silhouette"), SilhouetteCritic)
    assert to_config(build_critic("silhouette.v1"))["type"] == "silhouette.v1"
    built = build_critic({"type": "silhouette", "max_candidates": 7, "swaps": 2})
    assert (built.max_candidates, built.swaps) == (7, 2)
    assert to_config(built) == {"type": "silhouette.v1", "max_candidates": 7, "swaps": 2}
    mine = SilhouetteCritic(max_candidates=3)
    assert build_critic(mine) is mine
    assert set(p2c.critics.names()) >= {"silhouette.v1", "llm.v1"}
    assert p2c.Critic is type(mine).__mro__[1] and p2c.CriticRound.__name__ == "CriticRound"


def test_an_unknown_critic_lists_the_registered_ones() -> None:
    with pytest.raises(UnknownComponentError, match=r"silhouete.*llm\.v1.*silhouette\.v1"):
        build_critic("silhouete")
    with pytest.raises(ConfigurationError, match="has no option 'rounds'"):
        build_critic({"type": "silhouette", "rounds": 2})
    with pytest.raises(ConfigurationError, match="max_candidates must be a whole number >= 1"):
        build_critic({"type": "silhouette", "max_candidates": 0})
    with pytest.raises(ConfigurationError, match="must be a Critic"):
        build_critic(object())


def test_pipeline_options_are_checked_and_kept_in_its_config() -> None:
    pipe = p2c.Pipeline(critic={"type": "silhouette", "max_candidates": 20}, critic_rounds=2)
    config = pipe.to_config()
    assert config["critic"] == {"type": "silhouette.v1", "max_candidates": 20}
    assert config["critic_rounds"] == 2
    again = p2c.Pipeline.from_config(config)
    assert again.to_config() == config and again.critic_rounds == 2
    assert "critic='silhouette.v1', critic_rounds=2" in repr(pipe)
    assert p2c.Pipeline(critic="llm").critic_rounds == 3  # the default with a critic
    plain = pipe.replace(critic=None)  # the rounds go with the critic
    assert plain.critic is None and "critic" not in plain.to_config()
    assert "critic" not in repr(plain)
    assert "critic" not in p2c.Pipeline().to_config()
    with pytest.raises(ConfigurationError, match="critic_rounds=2 was given without a critic"):
        p2c.Pipeline(critic_rounds=2)
    with pytest.raises(ConfigurationError, match="critic_rounds must be a whole number >= 1"):
        p2c.Pipeline(critic="silhouette", critic_rounds=0)


def test_a_sweep_refuses_a_critic_that_asks_the_llm(tmp_path: Path) -> None:
    with pytest.raises(ConfigurationError, match="sweeps run offline critics only"):
        p2c.sweep(p2c.Pipeline(critic="llm"), [], out=tmp_path / "run")


# ----------------------------------------------------------------------------- silhouette


def test_the_silhouette_critic_makes_the_table_taller_and_it_still_passes(
    improved: CraftResult, photo: Path
) -> None:
    rounds = improved.critic
    assert improved.ok and rounds and rounds[0].accepted
    assert [r.round for r in rounds] == list(range(1, len(rounds) + 1))
    before, after = improved.critic_iou or (None, None)
    assert before is not None and after is not None
    assert after > before + 0.2  # the template's short legs against a clearly taller table
    assert legs(improved) == {TALL_LEGS}
    final = improved.final
    assert final is not None and final.source == "critic" and final.edits
    assert final.verdict.ok and final.verdict.stages == ["format", "position", "physics"]
    again = p2c.Pipeline().judge(final.verdict.plan, "table")  # every stage, judged anew
    assert again.ok
    assert rounds[-1].accepted is False or len(rounds) == 3  # stops after a round without gain
    assert all(r.iou_after is not None and r.iou_before is not None for r in rounds)
    assert all(r.iou_after >= r.iou_before for r in rounds)  # type: ignore[operator]
    assert all(r.requests == 0 and r.mask_source == "alpha" for r in rounds)
    assert improved.requests == 1  # the offline critic sends no request
    assert "silhouette IoU" not in improved.summary() and "critic silhouette.v1" in str(improved)


def test_candidates_are_screened_near_the_view_and_kept_ones_measured_in_full(
    photo: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from prompt2craft.pipeline import image_similarity

    calls: list[bool] = []
    real = image_similarity.fit_view

    def counted(*args: Any, **kwargs: Any) -> Any:
        calls.append(kwargs.get("near") is not None)
        return real(*args, **kwargs)

    monkeypatch.setattr(image_similarity, "fit_view", counted)
    result = p2c.Pipeline(critic="silhouette", critic_rounds=1).run("table", image=photo)
    (kept,) = result.critic
    assert kept.accepted and calls[0] is False  # the passing craft: the whole view search
    quick, full = calls[1:].count(True), calls[1:].count(False)
    assert 0 < full < quick <= kept.candidates  # most candidates: only the quick fit
    assert all(calls[i - 1] for i, near in enumerate(calls) if i > 1 and not near)  # in full
    # only right after a quick fit that beat the current craft
    mask = image_similarity.object_mask(photo)
    full = real(result.assembly, mask).iou
    assert full is not None and kept.iou_after is not None
    assert kept.iou_after == pytest.approx(full, abs=1e-4)  # what image_similarity gives


def test_a_critic_run_is_deterministic(improved: CraftResult, photo: Path) -> None:
    again = p2c.Pipeline(critic="silhouette", critic_rounds=3).run("table", image=photo)

    def shown(result: CraftResult) -> list[tuple[Any, ...]]:
        return [(r.edits, r.iou_before, r.iou_after, r.candidates) for r in result.critic]

    assert shown(again) == shown(improved)
    assert again.plan == improved.plan


def test_the_candidate_bound_holds(photo: Path) -> None:
    pipe = p2c.Pipeline(critic={"type": "silhouette", "max_candidates": 3}, critic_rounds=2)
    result = pipe.run("table", image=photo)
    assert result.critic and all(r.candidates <= 3 for r in result.critic)
    assert result.critic[0].stopped in ("max_candidates", None)
    assert result.critic[0].candidates == 3


def test_the_wall_clock_cap_is_reported_and_changes_nothing(photo: Path) -> None:
    pipe = p2c.Pipeline(critic={"type": "silhouette", "budget_s": 1e-9}, critic_rounds=2)
    result = pipe.run("table", image=photo)
    (only,) = result.critic
    assert only.stopped == "budget_s" and "budget_s" in only.note and not only.accepted
    assert result.final is not None and result.final.source == "llm"


def test_without_a_mask_or_an_image_nothing_changes_and_the_round_says_why(
    tmp_path: Path,
) -> None:
    blank = tmp_path / "blank.png"
    Image.fromarray(np.zeros((60, 80, 4), np.uint8), "RGBA").save(blank)
    pipe = p2c.Pipeline(critic="silhouette")
    result = pipe.run("table", image=blank)
    (only,) = result.critic
    assert only.stopped == "no_mask" and only.mask_source == "none"
    assert "transparent" in only.note and not only.accepted and only.iou_before is None
    assert result.final is not None and result.final.source == "llm"
    assert result.plan == p2c.Pipeline().run("table", image=blank).plan
    (text_only,) = pipe.run("table").critic
    assert text_only.stopped == "no_image" and "image=" in text_only.note


def test_without_a_critic_results_are_as_before(photo: Path, tmp_path: Path) -> None:
    plain = p2c.Pipeline().run("table", image=photo)
    assert plain.critic == () and plain.critic_iou is None
    assert [a.source for a in plain.attempts] == ["llm"]
    saved = plain.save(tmp_path / "plain")
    data = json.loads((tmp_path / "plain" / "attempts.json").read_text())
    assert "critic" not in data  # attempts.json reads as before critics existed
    assert CraftResult.load(tmp_path / "plain") == saved
    criticised = p2c.Pipeline(critic="silhouette").run("table", image=photo)
    first, alone = criticised.attempts[0], plain.attempts[0]  # untouched by a critic
    assert (first.answer, first.verdict.plan) == (alone.answer, alone.verdict.plan)
    assert (first.verdict.assembly, first.verdict.codes) == (alone.verdict.assembly, [])


def test_a_result_with_critic_rounds_saves_and_loads(improved: CraftResult, tmp_path: Path) -> None:
    saved = improved.save(tmp_path / "out")
    loaded = CraftResult.load(tmp_path / "out")
    assert loaded.critic == improved.critic and loaded.final == saved.final
    assert loaded.final is not None and loaded.final.source == "critic"
    plan = json.loads((tmp_path / "out" / "craft.json").read_text())
    assert {p["Available_obj"] for p in plan if p["Name"].startswith("Leg")} == {TALL_LEGS}
    frame = loaded.to_pandas()
    assert list(frame["source"]) == ["llm", "critic"]
    assert "critic silhouette.v1 round 1: IoU" in loaded._repr_html_()


# ----------------------------------------------------------------------------- the search itself


def box_score(target_mm: tuple[float, float, float]) -> Any:
    """A scorer (not ``fit_view``): the 3D IoU of the craft's bounding box with a box of
    ``target_mm``, both centred: the search must climb to the box's proportions."""

    def score(assembly: Any, mask: Any) -> float:
        size = np.array(assembly.size_mm)
        target = np.array(target_mm)
        inter = np.prod(np.minimum(size, target))
        return float(inter / (np.prod(size) + np.prod(target) - inter))

    return score


ALPHA = SimpleNamespace(source="alpha", mask=np.ones((2, 2), bool), reason="", confidence=1.0)


def test_the_greedy_search_climbs_one_edit_per_round_to_an_injected_score(photo: Path) -> None:
    """Taller legs and a wider top are two rounds: each round keeps the best single change."""
    critic = SilhouetteCritic(score=box_score((250.0, 250.0, 210.0)), mask=lambda image: ALPHA)
    result = p2c.Pipeline(critic=critic, critic_rounds=4).run("table", image=photo)
    kept = [r for r in result.critic if r.accepted]
    assert len(kept) >= 2, result.summary()
    ious = [r.iou_after for r in kept]
    assert ious == sorted(ious) and len(set(ious)) == len(ious)  # strictly rising
    assert result.plan is not None and result.verdict is not None and result.verdict.ok
    assembly = result.assembly
    assert assembly is not None
    width, height = assembly.size_mm[0], assembly.size_mm[2]
    assert width > 150 and height > 165  # a wider top and taller legs than the template
    assert critic_name(critic) == "SilhouetteCritic"  # a live object: no registered name


def test_a_scorer_that_returns_no_number_is_a_configuration_error(photo: Path) -> None:
    critic = SilhouetteCritic(score=lambda assembly, mask: 1.5, mask=lambda image: ALPHA)
    with pytest.raises(ConfigurationError, match="an IoU is a number from 0 to 1"):
        p2c.Pipeline(critic=critic).run("table", image=photo)


def test_repeated_parts_are_added_and_removed_only_within_the_required_parts() -> None:
    table = json.loads(p2c.get_category("table").template_json())
    scene = p2c.default_scene()

    def kinds(required: dict[str, int]) -> list[set[str]]:
        found = silhouette_edits(table, scene, required)
        return [{e.kind for e in edits} for edits in found if not isinstance(edits, Candidate)]

    assert {"repeat_part", "set_align"} in kinds({"Leg": 4})  # a fifth leg, placed elsewhere
    assert {"drop_part"} not in kinds({"Leg": 4})  # a table keeps its four legs
    assert {"drop_part"} in kinds({"Leg": 3})


def test_an_extra_wheel_pair_is_found_for_a_bus_with_three_axles(tmp_path: Path) -> None:
    bus = json.loads(p2c.get_category("bus").template_json())
    pairs = [
        c
        for c in silhouette_edits(bus, p2c.default_scene(), {"Wheel": 4, "Axle": 2})
        if isinstance(c, Candidate)
    ]
    assert pairs and all("Axle_3 with Wheel_5, Wheel_6" in c.edits[0] for c in pairs)
    photo = photo_of(pairs[0].answer, tmp_path / "bus.png", category="bus", yaw_deg=80)
    result = p2c.Pipeline(critic="silhouette", critic_rounds=1).run("bus", image=photo)
    (first,) = result.critic
    assert first.accepted and first.edits == pairs[0].edits, first.line()
    assert first.iou_after > first.iou_before  # type: ignore[operator]
    assert result.plan is not None and len(result.plan) == len(bus) + 3
    assert p2c.Pipeline().judge(result.plan, "bus").ok


# ----------------------------------------------------------------------------- your own critic


@p2c.critics.register("test.longer_legs.v1")
class LongerLegs(p2c.Critic):
    """Every leg made of each longer beam of the scene (a critic in ten lines)."""

    def propose(self, craft: Any, context: Any) -> Any:
        for obj in context.scene.objects:
            if obj.name.startswith("beam_") and obj.dimensions[0] > 150:
                parts = craft.parts
                for part in parts:
                    if part["Name"].startswith("Leg"):
                        part["Available_obj"] = obj.name
                        part["Orientation"] = oriented_dimensions(
                            part["Orientation"], obj.dimensions
                        )
                yield Candidate(parts, (f"legs of {obj.name}",))


def test_a_custom_critic_subclass_runs_in_the_pipeline(photo: Path) -> None:
    result = p2c.Pipeline(critic="test.longer_legs", critic_rounds=2).run("table", image=photo)
    first = result.critic[0]
    assert first.critic == "test.longer_legs.v1" and first.accepted
    assert first.edits == (f"legs of {TALL_LEGS}",)
    assert legs(result) == {TALL_LEGS} and result.verdict is not None and result.verdict.ok
    assert result.critic[-1].accepted is False  # nothing longer left: the loop ends


def test_a_proposal_that_fails_a_stage_is_never_kept(photo: Path) -> None:
    class Floating(p2c.Critic):
        def propose(self, craft: Any, context: Any) -> Any:
            parts = table_parts()
            parts[1]["Connections"] = []  # a leg attached to nothing
            yield parts, "a leg left floating"

    result = p2c.Pipeline(critic=Floating()).run("table", image=photo)
    (only,) = result.critic
    assert not only.accepted and only.stopped == "no_gain" and only.candidates == 1
    assert result.final is not None and result.final.source == "llm"


def test_a_reference_photo_of_the_template_itself_leaves_it_unchanged(tmp_path: Path) -> None:
    photo = photo_of(json.loads(p2c.get_category("table").template_json()), tmp_path / "t.png")
    result = p2c.Pipeline(critic="silhouette").run("table", image=photo)
    first = result.critic[0]
    assert first.iou_before is not None and first.iou_before > 0.85
    assert result.final is not None
    # nothing fits a photo of the template better than (nearly) the template
    assert first.iou_after is not None and first.iou_after - first.iou_before < 0.05
