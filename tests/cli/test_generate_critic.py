"""``prompt2craft generate --critic``: a line per critic round on stderr, the IoU before and after
in the summary, the rounds in ``--json``, the improved craft in the files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from critic_photos import TALL_LEGS, tall_table_photo

from prompt2craft.cli import main
from prompt2craft.pipeline.result import CraftResult


def run(capsys: pytest.CaptureFixture[str], *args: str | Path) -> tuple[int, str, str]:
    try:
        code = main([str(arg) for arg in args])
    except SystemExit as exit_:
        code = exit_.code if isinstance(exit_.code, int) else 2
    out, err = capsys.readouterr()
    return code, out, err


def test_generate_with_the_silhouette_critic(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    photo = tall_table_photo(tmp_path)
    out = tmp_path / "out"
    args = ("generate", photo, "--category", "table", "--out", out)
    code, stdout, stderr = run(capsys, *args, "--critic", "silhouette", "--critic-rounds", "2")
    assert code == 0, stderr
    assert "critic silhouette.v1 round 1: IoU 0.5" in stderr and " -> 0.9" in stderr
    assert "critic silhouette.v1: silhouette IoU 0.5" in stdout  # the summary: before -> after
    loaded = CraftResult.load(out)
    assert loaded.critic and loaded.critic[0].accepted
    plan = json.loads((out / "craft.json").read_text())
    assert {p["Available_obj"] for p in plan if p["Name"].startswith("Leg")} == {TALL_LEGS}

    code, stdout, _ = run(capsys, *args, "--critic", "silhouette", "--critic-rounds", "1", "--json")
    data = json.loads(stdout)
    assert code == 0 and len(data["critic"]) == 1
    (only,) = data["critic"]
    assert only["accepted"] and only["iou_after"] > only["iou_before"]
    assert [a["source"] for a in data["attempts"]] == ["llm", "critic"]

    code, stdout, _ = run(capsys, *args, "--json")  # no critic: no key
    assert code == 0 and "critic" not in json.loads(stdout)


def test_critic_flags_are_checked(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ("generate", "--category", "table", "--out", tmp_path / "out")
    code, _, stderr = run(capsys, *args, "--critic-rounds", "0")
    assert code == 2 and "must be a whole number >= 1" in stderr
    code, _, stderr = run(capsys, *args, "--critic", "silhuette")
    assert code == 2 and "Did you mean 'silhouette'" in stderr and "llm.v1" in stderr
    code, _, stderr = run(capsys, *args, "--critic-rounds", "2")
    assert code == 2 and "without a critic" in stderr
