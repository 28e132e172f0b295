"""The ``prompt2craft`` command line: subcommands, outputs, JSON shape and exit codes."""

from __future__ import annotations

import argparse
import json
import re
import shlex
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import pytest
from paths import REPO

from prompt2craft.cli import main
from prompt2craft.model.category import categories

EXAMPLES = REPO / "examples" / "responses"
VALID_ANSWER = EXAMPLES / "hammer.md"
BROKEN_ANSWER = EXAMPLES / "hammer_broken.md"
SUBCOMMANDS = ("generate", "validate", "categories", "template", "scene", "schema", "prompt")

SMALL_SCENE = """\
name = "hammer-kit"
description = "just enough for the hammer template"
objects = [
  { name = "block_100x30x30", shape = "cuboid", size_mm = [100, 30, 30] },
  { name = "rod_d20_l200", shape = "cylinder", diameter_mm = 20, length_mm = 200 },
]
"""


def run(capsys: pytest.CaptureFixture[str], *args: str | Path) -> tuple[int, str, str]:
    """Run ``main`` in-process; return (exit code, stdout, stderr)."""
    try:
        code = main([str(arg) for arg in args])
    except SystemExit as exit_:  # argparse's --help, --version and argument errors
        code = exit_.code if isinstance(exit_.code, int) else 2
    out, err = capsys.readouterr()
    return code, out, err


def assert_usage_error(code: int, err: str, *needles: str) -> None:
    assert code == 2
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, f"{needle!r} not in stderr: {err!r}"


@pytest.fixture
def hammer_plan(tmp_path: Path) -> Path:
    """The hammer template written to a file, as ``prompt2craft template hammer --out`` does."""
    path = tmp_path / "hammer.json"
    path.write_text(categories.get("hammer").template_json(), encoding="utf-8")
    return path


@pytest.fixture
def small_scene(tmp_path: Path) -> Path:
    path = tmp_path / "kit.toml"
    path.write_text(SMALL_SCENE, encoding="utf-8")
    return path


# ----------------------------------------------------------------------------------------- help


def test_module_help_in_a_subprocess_lists_every_subcommand() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "prompt2craft", "--help"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    for command in SUBCOMMANDS:
        assert re.search(rf"^\s+{command}\s+\S", done.stdout, re.MULTILINE), command


def test_help_in_process(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "--help")
    assert code == 0
    assert "Exit codes" in out
    assert all(command in out for command in SUBCOMMANDS)


def test_version_comes_from_package_metadata(capsys: pytest.CaptureFixture[str]) -> None:
    from importlib import metadata

    code, out, _ = run(capsys, "--version")
    assert code == 0
    assert out.strip() == f"prompt2craft {metadata.version('prompt2craft')}"


def test_no_command_prints_help_and_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys)
    assert code == 2
    assert out == ""
    assert "validate" in err


def test_bad_arguments_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert run(capsys, "validate")[0] == 2
    assert run(capsys, "frobnicate")[0] == 2
    assert run(capsys, "categories", "--bogus")[0] == 2


# ----------------------------------------------------------------------------------------- validate


def test_validate_template_file_is_ok(
    capsys: pytest.CaptureFixture[str], hammer_plan: Path
) -> None:
    code, out, err = run(capsys, "validate", hammer_plan)
    assert code == 0, out + err
    assert out.splitlines()[0].startswith("ok: 2 parts, valid against scene 'prompt2craft-default'")


def test_validate_example_answer_is_ok(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "validate", VALID_ANSWER)
    assert code == 0, out + err
    assert out.startswith("ok: 2 parts")


def test_validate_json_of_a_valid_plan(
    capsys: pytest.CaptureFixture[str], hammer_plan: Path
) -> None:
    code, out, _ = run(capsys, "validate", hammer_plan, "--json")
    assert code == 0
    result = json.loads(out)
    assert result["ok"] is True
    assert result["failures"] == []
    assert result["stages"] == ["format", "position"]
    assert result["scene"] == "prompt2craft-default"
    assert result["file"] == str(hammer_plan)
    assert result["parts"] == 2
    assert isinstance(result["warnings"], list)
    assert [part["Name"] for part in result["plan"]] == ["Head_1", "Handle_1"]
    assert result["plan"] == json.loads(hammer_plan.read_text(encoding="utf-8"))


def test_validate_broken_answer_lists_every_failure(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "validate", BROKEN_ANSWER)
    assert code == 1, out + err
    assert out.startswith("invalid:")
    codes = re.findall(r"\[(format\.[a-z_]+)\]", out)
    assert len(codes) >= 4, out
    assert "steel_head_100x30x30" in out
    assert "Head_2" in out


def test_validate_broken_answer_json_shape(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "validate", BROKEN_ANSWER, "--json")
    assert code == 1
    result = json.loads(out)
    assert result["ok"] is False
    assert result["plan"] is None
    assert result["stages"] == ["format"]
    failures = result["failures"]
    assert len(failures) >= 4
    for failure in failures:
        assert set(failure) >= {"code", "message", "location", "stage", "details"}
        assert failure["code"].startswith("format.")
        assert failure["stage"] == "format"
        assert failure["message"]
    messages = " ".join(failure["message"] for failure in failures)
    assert "steel_head_100x30x30" in messages
    assert "Head_2" in messages
    assert "VERTICAL" in messages


def test_validate_raw_answer_with_prose_around_json(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    answer = tmp_path / "answer.txt"
    answer.write_text(
        "Here is my hammer, adapted from the template:\n\n"
        + categories.get("hammer").template_json()
        + "\n\nThe head is on top, as the heuristics ask. Hope this helps!\n",
        encoding="utf-8",
    )
    code, out, err = run(capsys, "validate", answer)
    assert code == 0, out + err


def test_validate_answer_without_any_json_fails_validation(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    answer = tmp_path / "answer.md"
    answer.write_text("I am sorry, I cannot build a hammer from these objects.", encoding="utf-8")
    code, out, _ = run(capsys, "validate", answer, "--json")
    assert code == 1
    assert json.loads(out)["failures"]


def test_validate_missing_file_is_a_usage_error(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    missing = tmp_path / "nope.json"
    code, out, err = run(capsys, "validate", missing)
    assert out == ""
    assert_usage_error(code, err, "cannot read", str(missing), "prompt2craft template")


def test_validate_missing_file_with_json_still_reports_on_stderr(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, out, err = run(capsys, "validate", tmp_path / "nope.json", "--json")
    assert out == ""
    assert_usage_error(code, err, "cannot read")


def test_validate_a_directory_is_a_usage_error(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, _, err = run(capsys, "validate", tmp_path)
    assert_usage_error(code, err, "cannot read")


def test_validate_scene_with_syntax_error(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, hammer_plan: Path
) -> None:
    scene = tmp_path / "broken.toml"
    scene.write_text('name = "x"\nobjects = [ { name = "a", shape = \n', encoding="utf-8")
    code, out, err = run(capsys, "validate", hammer_plan, "--scene", scene, "--json")
    assert out == ""
    assert_usage_error(code, err, str(scene), "TOML", "--scene")


def test_validate_scene_with_invalid_object(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, hammer_plan: Path
) -> None:
    scene = tmp_path / "bad.toml"
    scene.write_text(
        'objects = [ { name = "flat", shape = "cuboid", size_mm = [10, -5, 10] } ]\n',
        encoding="utf-8",
    )
    code, _, err = run(capsys, "validate", hammer_plan, "--scene", scene)
    assert_usage_error(code, err, str(scene), "flat")


def test_validate_missing_scene_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, hammer_plan: Path
) -> None:
    code, _, err = run(capsys, "validate", hammer_plan, "--scene", tmp_path / "none.toml")
    assert_usage_error(code, err, "none.toml")


def test_validate_against_a_custom_scene(
    capsys: pytest.CaptureFixture[str], hammer_plan: Path, small_scene: Path
) -> None:
    code, out, _ = run(capsys, "validate", hammer_plan, "--scene", small_scene)
    assert code == 0
    assert "valid against scene 'hammer-kit'" in out
    # The example answer uses block_120x60x40, which this scene does not have.
    code, out, _ = run(capsys, "validate", VALID_ANSWER, "--scene", small_scene, "--json")
    assert code == 1
    result = json.loads(out)
    assert result["scene"] == "hammer-kit"
    assert any("block_120x60x40" in failure["message"] for failure in result["failures"])


@pytest.mark.parametrize("name", categories.names())
def test_every_shipped_template_validates(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, name: str
) -> None:
    path = tmp_path / f"{name}.json"
    code, _, _ = run(capsys, "template", name, "--out", path)
    assert code == 0
    code, out, err = run(capsys, "validate", path)
    assert code == 0, out + err


# ----------------------------------------------------------------------------------------- others


def test_categories_lists_function_and_part_count(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "categories")
    assert code == 0
    assert re.search(r"^hammer\s+hit\s+2\s", out, re.MULTILINE), out
    code, out, _ = run(capsys, "categories", "--json")
    rows = {row["name"]: row for row in json.loads(out)}
    assert set(rows) == set(categories.names())
    assert rows["hammer"]["function"] == "hit"
    assert rows["hammer"]["parts"] == 2


def test_template_prints_paper_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "template", "hammer")
    assert code == 0
    assert json.loads(out) == json.loads(categories.get("hammer").template_json())


def test_template_out_writes_the_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "t.json"
    code, out, err = run(capsys, "template", "hammer", "--out", path)
    assert code == 0
    assert out == ""
    assert str(path) in err
    assert json.loads(path.read_text(encoding="utf-8"))[0]["Name"] == "Head_1"


def test_template_out_to_unwritable_path(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, _, err = run(capsys, "template", "hammer", "--out", tmp_path / "no" / "dir" / "t.json")
    assert_usage_error(code, err, "cannot write")


def test_unknown_category_suggests_a_name(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "template", "hamer")
    assert out == ""
    assert_usage_error(code, err, "Did you mean 'hammer'")
    code, _, err = run(capsys, "prompt", "hamer")
    assert_usage_error(code, err, "Did you mean 'hammer'")


def test_scene_lists_the_default_objects(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "scene")
    assert code == 0
    assert "prompt2craft-default" in out
    assert "rod_d20_l200: cylinder, diameter 20 mm, length 200 mm" in out
    code, out, _ = run(capsys, "scene", "--json")
    scene = json.loads(out)
    assert scene["name"] == "prompt2craft-default"
    assert len(scene["objects"]) == 41
    assert {"name": "block_100x30x30", "shape": "cuboid", "size_mm": [100, 30, 30]} in (
        scene["objects"]
    )


def test_scene_from_a_file(capsys: pytest.CaptureFixture[str], small_scene: Path) -> None:
    code, out, _ = run(capsys, "scene", "--scene", small_scene, "--json")
    assert code == 0
    assert [obj["name"] for obj in json.loads(out)["objects"]] == [
        "block_100x30x30",
        "rod_d20_l200",
    ]


def test_schema_is_the_plan_json_schema(capsys: pytest.CaptureFixture[str]) -> None:
    from prompt2craft.model.plan import plan_json_schema

    code, out, _ = run(capsys, "schema")
    assert code == 0
    schema = json.loads(out)
    assert schema == plan_json_schema()
    assert schema["type"] == "array"
    assert "Available_obj" in json.dumps(schema)


def test_prompt_text_names_the_category_and_the_objects(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "prompt", "hammer")
    assert code == 0, err
    assert "hammer" in out.lower()
    assert "rod_d20_l200" in out
    assert "Head_1" in out  # the template is part of the prompt


def test_prompt_json_is_chat_messages(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "prompt", "hammer", "--json")
    assert code == 0, err
    messages = json.loads(out)
    assert isinstance(messages, list) and messages
    assert all(message["role"] in ("system", "user", "assistant") for message in messages)
    assert "rod_d20_l200" in out


def test_prompt_uses_the_given_scene(capsys: pytest.CaptureFixture[str], small_scene: Path) -> None:
    code, out, err = run(capsys, "prompt", "hammer", "--scene", small_scene)
    assert code == 0, err
    assert "rod_d20_l200" in out
    assert "drum_d100_l100" not in out  # a default-scene object not in the kit


def _tiny_png() -> bytes:
    """A valid 2 x 2 RGB PNG, built without an imaging library."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", 2, 2, 8, 2, 0, 0, 0)
    rows = b"".join(b"\x00" + b"\xc8\x50\x20" * 2 for _ in range(2))
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(rows))
        + chunk(b"IEND", b"")
    )


def test_prompt_with_an_image_adds_an_image_part(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    image = tmp_path / "hammer.png"
    image.write_bytes(_tiny_png())
    code, out, err = run(capsys, "prompt", "hammer", "--image", image, "--json")
    assert code == 0, err
    assert "data:image/png;base64," in out


def test_prompt_image_errors_are_usage_errors(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, _, err = run(capsys, "prompt", "hammer", "--image", tmp_path / "missing.png")
    assert_usage_error(code, err, "missing.png")
    not_an_image = tmp_path / "notes.png"
    not_an_image.write_text("this is not a picture", encoding="utf-8")
    code, _, err = run(capsys, "prompt", "hammer", "--image", not_an_image)
    assert_usage_error(code, err, "notes.png")


# ----------------------------------------------------------------------------------------- README


def _readme_commands() -> list[str]:
    """The commands of the README's first shell block (the fresh-machine quick start)."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    block = re.search(r"```(?:bash|sh|shell)\n(.*?)```", text, re.DOTALL)
    assert block, "README.md has no shell block"
    return [line.strip() for line in block.group(1).splitlines() if line.strip()]


def test_readme_opens_with_install_and_main_job_then_tests() -> None:
    commands = _readme_commands()
    assert len(commands) == 2
    assert commands[0].startswith("pip install . && prompt2craft ")
    assert commands[1] == 'pip install ".[test]" && python -m pytest -q'


def test_readme_main_job_runs(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(REPO)
    job = _readme_commands()[0].split("&&", 1)[1]
    argv = shlex.split(job)
    assert argv[0] == "prompt2craft"
    code, out, err = run(capsys, *argv[1:])
    assert code == 0, out + err


# ----------------------------------------------------------------------------------------- generate

IMAGES = REPO / "examples" / "images"


@pytest.mark.parametrize("category", sorted(categories.names()))
def test_generate_offline_gives_a_passing_craft_for_every_category(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, category: str
) -> None:
    out = tmp_path / category
    code, text, err = run(
        capsys, "generate", IMAGES / f"{category}.png", "--category", category, "--out", out
    )
    assert code == 0, text + err
    assert "sample 0 attempt 1: ok" in err  # a line per attempt on stderr
    written = {path.name for path in out.iterdir()}
    assert {"craft.json", "attempts.json", "craft.glb", "craft.xml"} <= written
    code, _, _ = run(capsys, "validate", out / "craft.json")
    assert code == 0


def test_generate_json_and_attempt_lines(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, text, err = run(capsys, "generate", "--category", "hammer", "--out", tmp_path / "h",
                          "--json", "--quiet")  # fmt: skip
    report = json.loads(text)
    assert code == 0 and report["ok"] is True and report["function_test"] == "hit.v1"
    assert report["attempts"][0]["failed_stage"] is None and err == ""


def test_generate_usage_errors(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = str(tmp_path / "o")
    code, _, err = run(capsys, "generate", "--category", "trcuk", "--out", out)
    assert_usage_error(code, err, "Did you mean 'truck'")
    code, _, err = run(capsys, "generate", "--category", "truck", "--backend", "gpt", "--out", out)
    assert_usage_error(code, err, "llm_backends has no 'gpt'")
    code, _, err = run(capsys, "generate", "--category", "truck", "--strategy", "resampel",
                       "--out", out)  # fmt: skip
    assert_usage_error(code, err, "Did you mean")
    code, _, err = run(capsys, "generate", "--category", "truck", "--responses", "x", "--out", out)
    assert_usage_error(code, err, "--backend replay")
    code, _, err = run(capsys, "generate", "--category", "truck", "--out", tmp_path / "a" / "b")
    assert_usage_error(code, err, "does not exist")


def test_generate_with_replayed_answers_re_prompts_and_exits_1(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    answers = tmp_path / "answers"
    answers.mkdir()
    for index in range(3):
        (answers / f"{index}.md").write_text("no plan here", encoding="utf-8")
    code, text, err = run(capsys, "generate", "--category", "truck", "--backend", "replay",
                          "--responses", answers, "--out", tmp_path / "o")  # fmt: skip
    assert code == 1, err
    assert err.count("failed at format") == 3  # resample: 1 + 2 re-prompts
    assert "[format.no_json]" in text
    saved = json.loads((tmp_path / "o" / "attempts.json").read_text())
    assert len(saved["attempts"]) == 3 and not saved["ok"]


def test_generate_with_a_config_file_and_flags(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    config = REPO / "configs" / "default.toml"
    code, _, err = run(capsys, "generate", "--category", "table", "--config", config,
                          "--strategy", "none", "--out", tmp_path / "o", "--json")  # fmt: skip
    assert code == 0, err
    saved = json.loads((tmp_path / "o" / "attempts.json").read_text())
    assert saved["config"]["strategy"] == {"type": "none.v1"}


def test_generate_internal_error_is_exit_70_without_a_traceback(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    from prompt2craft.llm.base import llm_backends

    class Broken:
        def complete(self, request: object) -> object:
            raise ZeroDivisionError("a bug")

    llm_backends.register("test_broken.v1", Broken)
    try:
        code, _, err = run(capsys, "generate", "--category", "truck", "--backend",
                           "test_broken", "--out", tmp_path / "o")  # fmt: skip
        assert code == 70 and "Traceback" not in err and "--debug" in err
        code, _, err = run(capsys, "generate", "--category", "truck", "--backend",
                           "test_broken", "--out", tmp_path / "o", "--debug")  # fmt: skip
        assert code == 70 and "Traceback" in err
    finally:
        llm_backends.unregister("test_broken.v1")


# ----------------------------------------------------------------------------------------- position


def test_validate_runs_the_position_stage(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """A well-formed plan whose shelf is wider than the gap fails placement, with exit 1."""
    from prompt2craft.model.category import get_category

    parts = json.loads(get_category("bookshelf").template_json())
    parts[3]["Available_obj"], parts[3]["Orientation"] = "plank_200x40x10", [40, 200, 10]
    path = tmp_path / "shelf.json"
    path.write_text(json.dumps(parts))
    code, out, _ = run(capsys, "validate", str(path), "--json")
    result = json.loads(out)
    assert code == 1 and result["ok"] is False
    assert result["stages"] == ["format", "position"]
    assert [f["code"] for f in result["failures"]] == ["position.inconsistent_cycle"]
    assert result["failures"][0]["stage"] == "position"
    assert result["assembly"] is None and result["plan"] is not None
    code, out, _ = run(capsys, "validate", str(path))
    assert code == 1 and "failed the position stage" in out


def test_validate_json_includes_the_assembly(
    capsys: pytest.CaptureFixture[str], hammer_plan: Path
) -> None:
    code, out, _ = run(capsys, "validate", hammer_plan, "--json")
    assembly = json.loads(out)["assembly"]
    assert code == 0 and [p["name"] for p in assembly["parts"]] == ["Head_1", "Handle_1"]


# ----------------------------------------------------------------------------------------- export


def test_export_writes_a_glb_with_every_part(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    from prompt2craft.pipeline.export import load_exported

    plan = tmp_path / "bus.json"
    assert run(capsys, "template", "bus", "--out", str(plan))[0] == 0
    out = tmp_path / "bus.glb"
    code, text, _ = run(capsys, "export", str(plan), "--out", str(out))
    assert code == 0 and f"wrote {out}" in text
    assert list(load_exported(out)) == [
        "Body_1", "Axle_1", "Axle_2", "Wheel_1", "Wheel_2", "Wheel_3", "Wheel_4", "Body_2"
    ]  # fmt: skip
    code, _, _ = run(capsys, "export", str(plan), "--out", str(tmp_path / "bus.stl"))
    assert code == 0 and (tmp_path / "bus.stl").stat().st_size > 0


def test_export_of_an_unplaceable_plan_writes_nothing(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "broken.glb"
    code, _, err = run(capsys, "export", BROKEN_ANSWER, "--out", str(out))
    assert code == 1 and "nothing exported" in err and not out.exists()


def test_export_bad_format_is_a_usage_error(
    capsys: pytest.CaptureFixture[str], hammer_plan: Path, tmp_path: Path
) -> None:
    code, _, err = run(capsys, "export", str(hammer_plan), "--out", str(tmp_path / "x.ply"))
    assert code == 2 and "glb" in err


def test_export_refuses_to_write_over_its_own_input(
    capsys: pytest.CaptureFixture[str], hammer_plan: Path, tmp_path: Path
) -> None:
    """``export plan.json --out plan.json`` would replace the plan with an assembly export."""
    plan = tmp_path / "plan.json"
    plan.write_bytes(hammer_plan.read_bytes())
    code, _, err = run(capsys, "export", str(plan), "--out", str(plan))
    assert code == 2 and "is the input file itself" in err
    assert plan.read_bytes() == hammer_plan.read_bytes()  # untouched


# ----------------------------------------------------------------------------------------- physics


def test_validate_with_a_function_test(
    capsys: pytest.CaptureFixture[str], hammer_plan: Path
) -> None:
    code, out, _ = run(capsys, "validate", str(hammer_plan), "--function", "hit", "--json")
    result = json.loads(out)
    assert code == 0 and result["stages"] == ["format", "position", "physics"]
    code, _, err = run(capsys, "validate", str(hammer_plan), "--function", "roling")
    assert code == 2 and "Did you mean 'rolling'" in err


def test_simulate_prints_the_measurements_and_fails_with_exit_1(
    capsys: pytest.CaptureFixture[str], hammer_plan: Path
) -> None:
    code, out, _ = run(capsys, "simulate", str(hammer_plan), "--function", "hit")
    assert code == 0 and '"first_contact": "Head_1"' in out
    code, out, _ = run(capsys, "simulate", str(hammer_plan), "--function", "rolling")
    assert code == 1 and "failed the physics stage" in out  # pushed, a hammer falls over


def test_export_mjcf_loads_in_mujoco(
    capsys: pytest.CaptureFixture[str], hammer_plan: Path, tmp_path: Path
) -> None:
    import mujoco

    out = tmp_path / "hammer.xml"
    code, _, _ = run(capsys, "export", str(hammer_plan), "--out", str(out))
    assert code == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.nbody >= 2 and model.ngeom > 2


def test_render_writes_a_png(
    capsys: pytest.CaptureFixture[str], hammer_plan: Path, tmp_path: Path
) -> None:
    from prompt2craft.errors import RenderError

    out = tmp_path / "hammer.png"
    try:
        code, _, err = run(capsys, "render", str(hammer_plan), "--out", str(out), "--width", "64",
                           "--height", "48")  # fmt: skip
    except RenderError as error:  # pragma: no cover - only without any OpenGL
        pytest.skip(f"no OpenGL backend: {error}")
    if code == 2 and "OpenGL" in err:  # pragma: no cover - only without any OpenGL
        pytest.skip(err)
    assert code == 0 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_generate_backend_with_a_colon_says_how_to_replay(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, _, err = run(capsys, "generate", "--category", "truck", "--backend", "replay:x.json",
                       "--out", tmp_path / "o")  # fmt: skip
    assert_usage_error(code, err, "--backend replay --responses FILE_OR_DIR")


def test_generate_temperature_changes_the_configured_backend(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    config = tmp_path / "noisy.toml"
    config.write_text('[backend]\ntype = "offline"\nfenced = false\n', encoding="utf-8")
    code, _, err = run(capsys, "generate", "--category", "table", "--config", config,
                       "--temperature", "0.5", "--strategy", "none",
                       "--out", tmp_path / "o")  # fmt: skip
    saved = json.loads((tmp_path / "o" / "attempts.json").read_text())
    assert saved["config"]["backend"] == {"type": "offline.v1", "fenced": False, "temperature": 0.5}
    assert code in (0, 1) and "Traceback" not in err


# ----------------------------------------------------------------------------------------- evaluate

BACKEND_FLAGS = {
    "--llm",
    "--backend",
    "--responses",
    "--api-base",
    "--api-key-env",
    "--reasoning-effort",
    "--structured-output",
    "--temperature",
    "--timeout",
    "--deadline",
}


def _subcommand(name: str) -> argparse.ArgumentParser:
    """The parser of one subcommand, wherever it is built."""
    from prompt2craft.cli import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return commands.choices[name]


def _backend_actions(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    """The actions of a subcommand's "backend" argument group."""
    return next(g for g in parser._action_groups if g.title == "backend")._group_actions


def _backend_flags(parser: argparse.ArgumentParser) -> dict[str, tuple[object, ...]]:
    """Each backend flag of a subcommand: what it parses into, its default and its help."""
    return {
        option: (action.dest, action.type, action.default, action.choices, action.help)
        for action in _backend_actions(parser)
        for option in action.option_strings
    }


def test_generate_and_evaluate_take_the_same_backend_flags() -> None:
    generate, evaluate = _subcommand("generate"), _subcommand("evaluate")
    assert _backend_flags(generate) == _backend_flags(evaluate)
    assert set(_backend_flags(generate)) == BACKEND_FLAGS
    for parser in (generate, evaluate):  # no backend flag outside that group
        grouped = _backend_actions(parser)
        others = {o for a in parser._actions if a not in grouped for o in a.option_strings}
        assert not others & BACKEND_FLAGS


def test_samples_means_best_of_n_in_both_commands() -> None:
    generate, evaluate = _subcommand("generate"), _subcommand("evaluate")
    samples = [
        next(a for a in parser._actions if "--samples" in a.option_strings)
        for parser in (generate, evaluate)
    ]
    assert samples[0].help == samples[1].help and "best of N" in str(samples[0].help)
    assert samples[0].default is None and samples[1].default is None  # else the config's
    draws = next(a for a in evaluate._actions if "--draws" in a.option_strings)
    assert draws.default == 1 and "trials per image" in str(draws.help)
    assert not any("--draws" in a.option_strings for a in generate._actions)


def _one_image_manifest(tmp_path: Path) -> Path:
    manifest = tmp_path / "manifest.csv"
    manifest.write_text(f"image,category\n{IMAGES / 'hammer.png'},hammer\n", encoding="utf-8")
    return manifest


def _log(run_dir: Path) -> list[dict[str, object]]:
    lines = (run_dir / "run.jsonl").read_text(encoding="utf-8").splitlines()
    return [json.loads(line) for line in lines]


def _evaluate(capsys: pytest.CaptureFixture[str], tmp_path: Path, *flags: str) -> list[dict]:
    """``evaluate`` of the hammer with the ``none`` strategy, in threads; the run log."""
    run_dir = tmp_path / "run"
    code, out, err = run(capsys, "evaluate", _one_image_manifest(tmp_path), "--out", run_dir,
                         "--strategy", "none", "--executor", "thread", "--quiet",
                         *flags)  # fmt: skip
    assert code == 0, out + err
    assert "Traceback" not in err
    return _log(run_dir)


def test_evaluate_with_backend_offline(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    records = _evaluate(capsys, tmp_path, "--backend", "offline")
    trials = [record for record in records if record["type"] == "trial"]
    assert len(trials) == 1 and trials[0]["status"] == "ok"


def test_evaluate_replays_answers_like_generate(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    answer = tmp_path / "answer.md"
    answer.write_text(categories.get("hammer").template_json(), encoding="utf-8")
    records = _evaluate(capsys, tmp_path, "--backend", "replay", "--responses", answer)
    attempts = [record for record in records if record["type"] == "attempt"]
    assert len(attempts) == 1 and "Head_1" in json.dumps(attempts[0]["response"])


def test_evaluate_draws_gives_that_many_trials_per_image(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    records = _evaluate(capsys, tmp_path, "--draws", "2")
    trials = [record for record in records if record["type"] == "trial"]
    assert len(trials) == 2
    assert len({trial["sample"] for trial in trials}) == 1  # one image, drawn twice
    assert sorted(trial["draw"] for trial in trials) == [0, 1]


def test_evaluate_samples_sets_each_pipelines_best_of_n(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    records = _evaluate(capsys, tmp_path, "--samples", "2")
    header = next(record for record in records if record["type"] == "sweep")
    pipelines = header["pipelines"]
    assert isinstance(pipelines, dict) and pipelines["none"]["samples"] == 2
    assert header["draws"] == 1
    assert len([record for record in records if record["type"] == "trial"]) == 1


def test_evaluate_backend_usage_errors_match_generate(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    manifest = _one_image_manifest(tmp_path)
    for flags, needle in [
        (["--backend", "gpt"], "llm_backends has no 'gpt'"),
        (["--responses", "x"], "--backend replay"),
        (["--api-base", "http://127.0.0.1:9/v1"], "need --llm MODEL"),
        (["--llm", "openai/gpt-4o", "--backend", "offline"], "not both"),
    ]:
        for command in (
            ["evaluate", manifest, "--out", tmp_path / "run", "--executor", "thread"],
            ["generate", "--category", "hammer", "--out", tmp_path / "g"],
        ):
            code, _, err = run(capsys, *command, *flags)
            assert_usage_error(code, err, needle)
