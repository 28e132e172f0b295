"""The LLM prompt: the initial prompt's content, the two re-prompt forms and template overrides."""

from __future__ import annotations

import dataclasses
import json
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from paths import REPO

from prompt2craft.errors import ConfigurationError, UnknownComponentError
from prompt2craft.model.category import get_category
from prompt2craft.model.reports import Failure, StageReport
from prompt2craft.model.scene import CuboidObject, CylinderObject, Scene, default_scene
from prompt2craft.prompt.build import (
    GENERIC_FUNCTION_DESCRIPTION,
    STAGE_WORDS,
    Prompt,
    PromptTemplates,
    build_prompt,
    describe_function,
)
from prompt2craft.prompt.image import encode_image

SHIPPED = sorted(
    entry.name.removesuffix(".json")
    for entry in resources.files("prompt2craft").joinpath("data", "templates").iterdir()
    if entry.name.endswith(".json")
)

COLLISION = Failure(
    code="position.collision",
    message="parts 'Head_1' and 'Handle_1' overlap by 5 mm along Z",
    location="part 'Head_1'",
)


@pytest.fixture(scope="module")
def image() -> np.ndarray:
    return np.full((48, 64, 3), 120, dtype=np.uint8)


@pytest.fixture(scope="module")
def prompt(image: np.ndarray) -> Prompt:
    return build_prompt("hammer", image)


def user_text(message: dict[str, Any]) -> str:
    assert message["role"] == "user"
    return "\n".join(part["text"] for part in message["content"] if part["type"] == "text")


def test_initial_prompt_has_a_system_and_one_user_message(prompt: Prompt) -> None:
    assert [message["role"] for message in prompt.messages] == ["system", "user"]
    assert "craft assembly planner" in prompt.messages[0]["content"]
    assert (prompt.category, prompt.function, prompt.attempt) == ("hammer", "hit", 0)
    assert not prompt.feedback_given
    assert json.loads(json.dumps(prompt.messages)) == list(prompt.messages)


def test_initial_prompt_contains_every_input(prompt: Prompt) -> None:
    hammer = get_category("hammer")
    text = user_text(prompt.messages[1])
    assert hammer.template_json() in text
    for obj in default_scene():
        assert f"- {obj.describe()}\n" in text
    assert 'function "hit"' in text
    assert describe_function("hit") in text
    assert json.dumps(hammer.heuristics.minimal_parts) in text
    assert hammer.heuristics.constraint in text
    assert "FRONT is +X, BACK is -X" in text and "LEFT is +Y" in text and "TOP is +Z" in text
    assert "millimetres" in text
    for field in ("Available_obj", "Orientation", "Align_z", "to_modification", "exec_function"):
        assert f'"{field}"' in text
    assert "the object in the image" in text
    assert text.rstrip().endswith(
        "Output the plan as one JSON list of parts in this format, in a ```json fenced block "
        "(text around the block is ignored)."
    )
    assert "ONLY" not in text  # one output rule, the feedback's: no "no other text" next to it


def test_no_placeholder_is_left_unfilled(prompt: Prompt) -> None:
    assert "$" not in prompt.text


def test_the_image_is_sent_as_a_data_url(prompt: Prompt, image: np.ndarray) -> None:
    parts = prompt.messages[1]["content"]
    assert [part["type"] for part in parts] == ["text", "image_url"]
    assert parts[1]["image_url"]["url"] == encode_image(image).data_url
    assert parts[1]["image_url"]["url"].startswith("data:image/png;base64,")
    assert prompt.image is not None and prompt.image.width == 64


def test_text_shows_the_image_and_never_the_base64(prompt: Prompt) -> None:
    assert "[image: image/png 64x48]" in prompt.text
    assert str(prompt) == prompt.text
    assert "base64" not in prompt.text and "base64" not in repr(prompt)
    assert prompt.text.startswith("=== system ===\n")


def test_an_encoded_image_is_sent_as_given() -> None:
    encoded = encode_image(np.zeros((300, 100), dtype=np.uint8), max_side_px=60)
    prompt = build_prompt("hammer", encoded)
    assert prompt.image is encoded
    assert prompt.messages[1]["content"][1]["image_url"]["url"] == encoded.data_url


def test_max_side_px_reaches_the_image(image: np.ndarray) -> None:
    prompt = build_prompt("hammer", image, max_side_px=32)
    assert prompt.image is not None and (prompt.image.width, prompt.image.height) == (32, 24)


def test_a_text_only_prompt_asks_for_a_typical_object() -> None:
    prompt = build_prompt("table")
    assert [part["type"] for part in prompt.messages[1]["content"]] == ["text"]
    assert prompt.image is None
    assert "a typical table" in prompt.text and "[image" not in prompt.text


def test_scene_function_and_description_can_be_chosen() -> None:
    scene = Scene(
        objects=(
            CuboidObject(name="brick_50x20x10", size_mm=(50, 20, 10)),
            CylinderObject(name="dowel_d8_l90", diameter_mm=8, length_mm=90),
        )
    )
    prompt = build_prompt(get_category("table"), scene=scene, function="rolling")
    text = prompt.text
    assert "- brick_50x20x10: cuboid, 50 x 20 x 10 mm\n- dowel_d8_l90: cylinder" in text
    assert "panel_250x250x10" not in text.split("Template:")[0]  # not the default scene
    assert prompt.function == "rolling" and describe_function("rolling") in text
    custom = build_prompt("table", function="stack", function_description="It must stack.")
    assert 'function "stack"' in custom.text and "It must stack." in custom.text


def test_an_unknown_function_gets_a_generic_description() -> None:
    assert describe_function("scoop") == GENERIC_FUNCTION_DESCRIPTION.format(function="scoop")
    assert "'scoop'" in describe_function("scoop")
    assert describe_function("scoop") in build_prompt("hammer", function="scoop").text


def test_function_descriptions_state_the_success_conditions() -> None:
    hit, support, rolling = (describe_function(name) for name in ("hit", "support", "rolling"))
    assert "peg" in hit and "hole" in hit
    assert "less than 1 cm" in support
    assert "+X" in rolling and "full rotation" in rolling and "1 m" in rolling
    assert "x10" in rolling and "veering" in rolling


def test_each_builtin_description_is_its_test_s_own() -> None:
    from prompt2craft.stages.physics.functions.base import function_tests

    for name in ("hit", "support", "rolling"):
        assert describe_function(name) == function_tests.get(name).description


def test_the_description_follows_the_test_s_options() -> None:
    prompt = build_prompt("truck", function_test={"type": "rolling", "min_distance_m": 2.5})
    assert "at least 2.5 m forward" in prompt.text and "at least 1 m" not in prompt.text
    assert prompt.function == "rolling"
    support = build_prompt("table", function_test={"type": "support", "max_displacement_m": 0.02})
    assert "less than 2 cm" in support.text
    with pytest.raises(UnknownComponentError, match="rolling"):
        build_prompt("truck", function_test="rollin")


def test_a_custom_test_registered_in_a_notebook_is_described() -> None:
    from prompt2craft.stages.physics.functions.base import Outcome, function_tests

    @function_tests.register("lab.scoop.v1")
    def scoop(sim: Any, rng: Any, *, grams: float = 50.0) -> Outcome:
        """Sand is poured into the bowl part; it must hold it while lifted.

        Details for people, not for the LLM.
        """
        return Outcome(ok=True)

    try:
        text = build_prompt("hammer", function="lab.scoop").text
        assert "Sand is poured into the bowl part; it must hold it while lifted." in text
        assert "Details for people" not in text
        assert 'function "lab.scoop"' in text
        named = build_prompt("hammer", function_test="lab.scoop.v1").text
        assert "Sand is poured into the bowl part" in named
        given = build_prompt("hammer", function="lab.scoop", function_description="It scoops.")
        assert "It scoops." in given.text and "Sand is poured" not in given.text
    finally:
        function_tests.unregister("lab.scoop.v1")


def test_an_unknown_category_is_refused() -> None:
    with pytest.raises(UnknownComponentError, match="hammer"):
        build_prompt("hamer")


def test_again_repeats_the_initial_input(prompt: Prompt) -> None:
    again = prompt.again()
    assert again.messages == prompt.messages
    assert (again.attempt, again.feedback_given) == (1, False)
    assert again.again().attempt == 2


def test_with_feedback_keeps_the_history_and_sends_the_failure(prompt: Prompt) -> None:
    report = StageReport(stage="position", failures=(COLLISION,))
    answer = '[{"Name": "Head_1"}]'
    re_prompt = prompt.with_feedback(answer, report)
    assert re_prompt.messages[:2] == prompt.messages
    assert re_prompt.messages[2] == {"role": "assistant", "content": answer}
    feedback = user_text(re_prompt.messages[3])
    assert "collision and position validation" in feedback
    assert "position.collision" in feedback
    assert report.feedback() in feedback
    assert "NEW plan from scratch" in feedback
    assert (re_prompt.attempt, re_prompt.feedback_given) == (1, True)
    assert len(re_prompt.messages) == 4
    assert json.loads(json.dumps(re_prompt.messages)) == list(re_prompt.messages)


def test_with_note_adds_to_the_last_user_message_only(prompt: Prompt) -> None:
    re_prompt = prompt.with_feedback("answer", StageReport(stage="position", failures=(COLLISION,)))
    noted = re_prompt.with_note("Hint: move Leg_2")
    assert noted.messages[:3] == re_prompt.messages[:3]
    assert user_text(noted.messages[3]).endswith("Hint: move Leg_2")
    assert user_text(re_prompt.messages[3]).count("Hint") == 0  # the original is unchanged
    assert (noted.attempt, noted.feedback_given) == (1, True)
    plain = dataclasses.replace(prompt, messages=({"role": "user", "content": "text"},))
    assert plain.with_note("more").messages[0]["content"] == "text\n\nmore"
    with pytest.raises(ConfigurationError, match="empty"):
        prompt.with_note("  ")
    with pytest.raises(ConfigurationError, match="user message"):
        dataclasses.replace(prompt, messages=()).with_note("x")


def test_a_chain_of_feedback_re_prompts_keeps_the_full_history(prompt: Prompt) -> None:
    first = prompt.with_feedback("answer one", StageReport(stage="format", failures=(COLLISION,)))
    physics = Failure(code="physics.rolling.not_enough_rotation", message="Wheel_1 turned 0.3")
    second = first.with_feedback("answer two", [physics])
    roles = [message["role"] for message in second.messages]
    assert roles == ["system", "user", "assistant", "user", "assistant", "user"]
    assert second.messages[:4] == first.messages
    assert [m["content"] for m in second.messages if m["role"] == "assistant"] == [
        "answer one",
        "answer two",
    ]
    last = user_text(second.messages[-1])
    assert "physics simulation" in last and "- Wheel_1 turned 0.3" in last
    assert second.attempt == 2
    assert "[image: image/png 64x48]" in second.text and "answer two" in second.text
    restart = second.again()
    assert restart.messages == prompt.messages and not restart.feedback_given


@pytest.mark.parametrize("stage", sorted(STAGE_WORDS))
def test_each_stage_is_named_in_words(prompt: Prompt, stage: str) -> None:
    failure = Failure(code=f"{stage}.something", message="it broke")
    re_prompt = prompt.with_feedback("x", StageReport(stage=stage, failures=(failure,)))  # type: ignore[arg-type]
    assert f"failed in the {STAGE_WORDS[stage]} step" in user_text(re_prompt.messages[-1])


def test_failures_from_several_stages_are_all_named(prompt: Prompt) -> None:
    failures = [
        Failure(code="format.bad_enum", message="'UP' is not allowed"),
        Failure(code="position.collision", message="overlap"),
    ]
    feedback = user_text(prompt.with_feedback("x", failures).messages[-1])
    assert "format validation and collision and position validation" in feedback
    assert "format.bad_enum, position.collision" in feedback
    assert "- 'UP' is not allowed\n- overlap" in feedback


def test_feedback_needs_a_failure(prompt: Prompt) -> None:
    with pytest.raises(ConfigurationError, match="no failures"):
        prompt.with_feedback("x", StageReport(stage="format"))
    with pytest.raises(ConfigurationError, match="no failures"):
        prompt.with_feedback("x", [])


def test_an_empty_answer_is_still_a_turn(prompt: Prompt) -> None:
    failure = Failure(code="llm.truncated", message="the answer was cut off")
    re_prompt = prompt.with_feedback("  ", [failure])
    assert re_prompt.messages[2] == {"role": "assistant", "content": "(empty answer)"}


def test_to_messages_is_a_deep_copy(prompt: Prompt) -> None:
    messages = prompt.to_messages()
    assert messages == list(prompt.messages)
    messages[1]["content"][0]["text"] = "changed"
    messages.append({"role": "user", "content": "more"})
    assert user_text(prompt.messages[1]) != "changed"
    assert len(prompt.messages) == 2


def test_a_request_carries_the_attempt(prompt: Prompt) -> None:
    request = prompt.again().to_request(seed=7)
    assert request.messages == prompt.messages
    assert (request.category, request.function, request.attempt, request.seed) == (
        "hammer",
        "hit",
        1,
        7,
    )


def test_default_templates_are_the_packaged_files() -> None:
    for prompt_set in ("default", "paper"):
        templates = PromptTemplates.named(prompt_set)
        folder = resources.files("prompt2craft").joinpath("data", "prompts", prompt_set)
        for name in ("system", "initial", "feedback", "format", "coordinates"):
            text = folder.joinpath(f"{name}.txt").read_text("utf-8").rstrip("\n")
            assert getattr(templates, name) == text
    assert PromptTemplates.default() == PromptTemplates.named("default")
    assert PromptTemplates.paper() == PromptTemplates.named("paper")


def test_templates_replaced_in_code_are_used(image: np.ndarray) -> None:
    templates = dataclasses.replace(
        PromptTemplates.default(),
        system="You build $category crafts.",
        initial="Make a $category for $function with:\n$objects",
        feedback="Stage $stage failed ($codes):\n$feedback",
    )
    prompt = build_prompt("hammer", image, templates=templates)
    assert prompt.messages[0]["content"] == "You build hammer crafts."
    assert (
        user_text(prompt.messages[1])
        == f"Make a hammer for hit with:\n{default_scene().describe()}"
    )
    feedback = user_text(prompt.with_feedback("x", [COLLISION]).messages[-1])
    stage = "collision and position validation"
    assert feedback == f"Stage {stage} failed (position.collision):\n- {COLLISION.message}"


def test_templates_from_a_folder_override_only_the_files_present(tmp_path: Path) -> None:
    (tmp_path / "feedback.txt").write_text("Wrong at $stage. Costs $$0. Try again.\n")
    templates = PromptTemplates.from_dir(tmp_path)
    default = PromptTemplates.default()
    assert templates.feedback == "Wrong at $stage. Costs $$0. Try again."
    assert (templates.system, templates.initial) == (default.system, default.initial)
    re_prompt = build_prompt("hammer", templates=templates).with_feedback("x", [COLLISION])
    assert user_text(re_prompt.messages[-1]) == (
        "Wrong at collision and position validation. Costs $0. Try again."
    )


def test_a_folder_without_templates_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigurationError, match=r"holds none of system.txt, initial.txt"):
        PromptTemplates.from_dir(tmp_path)
    with pytest.raises(ConfigurationError, match="is not a directory"):
        PromptTemplates.from_dir(tmp_path / "missing")


def test_an_unknown_placeholder_is_refused_with_a_helpful_message() -> None:
    with pytest.raises(ConfigurationError) as error:
        dataclasses.replace(PromptTemplates.default(), initial="Build a $categroy.")
    message = str(error.value)
    assert "$categroy" in message and "'initial'" in message
    assert "did you mean $category?" in message
    assert "$category" in message and "$template" in message and "$objects" in message


def test_a_placeholder_of_another_template_is_refused() -> None:
    with pytest.raises(ConfigurationError, match=r"'initial' uses \$feedback") as error:
        dataclasses.replace(PromptTemplates.default(), initial="Fix: $feedback")
    assert "allowed placeholders: $category, $constraint" in str(error.value)
    with pytest.raises(ConfigurationError, match=r"'feedback' uses \$objects"):
        dataclasses.replace(PromptTemplates.default(), feedback="Use ${objects}")


def test_a_stray_dollar_is_refused() -> None:
    with pytest.raises(ConfigurationError, match=r"'system' has a '\$' on line 2.*write \$\$"):
        dataclasses.replace(PromptTemplates.default(), system="You plan.\nBudget: $5")


def test_a_bad_file_in_a_folder_is_named(tmp_path: Path) -> None:
    (tmp_path / "system.txt").write_text("You are $role.")
    with pytest.raises(ConfigurationError, match=rf"{tmp_path}.*'system' uses \$role"):
        PromptTemplates.from_dir(tmp_path)


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_category_builds_a_prompt(name: str, image: np.ndarray) -> None:
    category = get_category(name)
    prompt = build_prompt(name, image)
    text = prompt.text
    assert category.template_json() in text
    assert category.heuristics.constraint in text
    assert describe_function(category.function) in text
    assert prompt.function == category.function
    assert "$" not in text


# ------------------------------------------------------------------ a user's own scene


def _lab_drawer() -> Scene:
    from prompt2craft.model.scene import load_scene

    return load_scene(REPO / "configs" / "scenes" / "lab-drawer.toml")


def test_the_default_scene_shows_the_template_unchanged() -> None:
    prompt = build_prompt("hammer", scene=default_scene())
    assert prompt.warnings == ()
    assert get_category("hammer").template_json() in prompt.text
    assert "adapted" not in prompt.text


def test_a_user_scene_gets_the_template_adapted_to_its_objects() -> None:
    from prompt2craft.stages.format.parse import parse_plan

    scene = _lab_drawer()
    prompt = build_prompt("hammer", scene=scene)
    assert len(prompt.warnings) == 1
    assert "block_100x30x30 -> wood_block" in prompt.warnings[0]
    assert "rod_d20_l200 -> dowel_20" in prompt.warnings[0]
    assert "has been adapted to the available objects" in prompt.text
    assert '"Available_obj": "rod_d20_l200"' not in prompt.text
    assert '"Available_obj": "dowel_20"' in prompt.text
    start = prompt.text.index("[\n", prompt.text.index("Template:"))
    end = prompt.text.index("\n]", start) + 2
    shown = parse_plan(prompt.text[start:end], scene=scene)
    assert "format.unknown_object" not in shown.report.codes
    assert prompt.again().warnings == prompt.warnings


@pytest.mark.parametrize(
    "name", sorted(p.stem for p in (REPO / "prompt2craft/data/templates").glob("*.json"))
)
def test_every_template_adapts_to_the_lab_drawer(name: str) -> None:
    from prompt2craft.stages.format.parse import parse_plan

    scene = _lab_drawer()
    prompt = build_prompt(name, scene=scene)
    assert prompt.warnings
    start = prompt.text.index("[\n", prompt.text.index("Template:"))
    shown = parse_plan(prompt.text[start : prompt.text.index("\n]", start) + 2], scene=scene)
    assert "format.unknown_object" not in shown.report.codes


def test_a_scene_without_cylinders_is_refused_naming_the_shape() -> None:
    scene = Scene(name="blocks", objects=(CuboidObject(name="cube", size_mm=(30, 30, 30)),))
    with pytest.raises(ConfigurationError, match=r"scene 'blocks' has no cylinder.*hammer"):
        build_prompt("hammer", scene=scene)
    table = build_prompt("table", scene=scene)  # cuboids only: adapted
    assert "cube" in table.warnings[0]


def test_a_tiny_scene_picks_the_closest_proportions() -> None:
    scene = Scene(
        name="tiny",
        objects=(
            CuboidObject(name="slab", size_mm=(200, 100, 10)),
            CuboidObject(name="bar", size_mm=(120, 25, 25)),
            CylinderObject(name="peg", diameter_mm=8, length_mm=30),
            CylinderObject(name="pole", diameter_mm=18, length_mm=180),
        ),
    )
    prompt = build_prompt("hammer", scene=scene)
    assert "block_100x30x30 -> bar" in prompt.warnings[0]
    assert "rod_d20_l200 -> pole" in prompt.warnings[0]
    assert '"Orientation": [120, 25, 25]' in prompt.text  # longest edge kept along X
