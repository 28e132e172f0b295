"""Prompt sets: the paper's prompt and ours, selectable by name and compared in one sweep (issue
21, item 3)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from paths import REPO

import prompt2craft as p2c
from prompt2craft.errors import ConfigurationError
from prompt2craft.evaluation.report import report
from prompt2craft.evaluation.sweep import evaluate, pipeline_name
from prompt2craft.model.category import get_category
from prompt2craft.prompt.build import PromptTemplates

PAPER = REPO.parent / "shared" / "paper" / "prompt2craft-paper.tex"


def user_text(prompt: p2c.Prompt) -> str:
    return "\n".join(part["text"] for part in prompt.messages[-1]["content"] if "text" in part)


def test_the_paper_set_holds_what_the_paper_describes() -> None:
    """Image, template, heuristics, function name, objects, coordinates and the format: nothing
    of ours (no system message, no test description, no rules, no output block rule)."""
    prompt = p2c.build_prompt("hammer", templates=PromptTemplates.paper())
    assert [message["role"] for message in prompt.messages] == ["user"]
    text = user_text(prompt)
    hammer = get_category("hammer")
    assert hammer.template_json() in text
    assert json.dumps(hammer.heuristics.minimal_parts) in text
    assert hammer.heuristics.constraint in text
    assert '"hit"' in text
    for obj in p2c.default_scene():
        assert obj.describe() in text
    assert 'X-axis corresponds to the "FRONT-BACK" orientation' in text
    for ours in ("peg", "physics.", "```json", "Rules", "millimetres", "exec_function true"):
        assert ours not in text, ours


@pytest.mark.skipif(not PAPER.is_file(), reason="the paper is in the shared folder only")
def test_the_paper_format_is_the_appendix_figure_verbatim() -> None:
    source = PAPER.read_text("utf-8")
    start = source.index("\\begin{lstlisting}[language=json]", source.index("Template Format"))
    figure = source[source.index("\n", start) + 1 : source.index("\\end{lstlisting}", start)]
    assert PromptTemplates.paper().format == figure.rstrip()
    assert PromptTemplates.paper().format in user_text(
        p2c.build_prompt("truck", templates=PromptTemplates.paper())
    )


def test_sets_are_chosen_by_name_everywhere() -> None:
    assert p2c.Pipeline(prompts="paper").prompts == PromptTemplates.paper()
    assert p2c.Pipeline().prompts == PromptTemplates.default() != PromptTemplates.paper()
    assert p2c.Pipeline(prompts="paper").prompt_set == "paper"
    assert p2c.Pipeline().prompt_set == "default"
    pipe = p2c.Pipeline.from_config(REPO / "configs" / "paper.toml")
    assert pipe.prompt_set == "paper" and pipe.to_config()["prompts"] == "paper"
    with pytest.raises(ConfigurationError, match=r"no prompt set named 'papr'; did you mean"):
        PromptTemplates.named("papr")


def test_a_folder_overrides_format_and_coordinates(tmp_path: Path) -> None:
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "format.txt").write_text("Each part: a JSON object costing $5.\n", "utf-8")
    (folder / "coordinates.txt").write_text("Z is up.\n", "utf-8")
    pipe = p2c.Pipeline(prompts=folder)
    text = user_text(pipe.build_prompt("chair"))
    assert "Each part: a JSON object costing $5." in text and "Z is up." in text
    assert pipe.prompt_set == "mine"
    assert PromptTemplates.from_dir(folder).initial == PromptTemplates.default().initial


def test_one_sweep_runs_both_sets_side_by_side(tmp_path: Path) -> None:
    """``evaluate(..., prompts=("default", "paper"))``: each strategy once per set, the paper's
    pipelines named ``<strategy>@paper``, each trial sent its own set's prompt."""
    manifest = REPO / "examples" / "images" / "manifest.csv"
    run = tmp_path / "run"
    result = evaluate(
        manifest, out=run, strategies=["none"], prompts=["default", "paper"], executor="thread",
        temperature=0.8, progress=False, limit=2,
    )  # fmt: skip
    assert result.names == ["none", "none@paper"]
    frames = report(run)
    assert frames.names == ["none", "none@paper"] and "none@paper" in frames.table1.columns
    records = [json.loads(line) for line in (run / "run.jsonl").read_text("utf-8").splitlines()]
    sent = {
        record["key"]: json.dumps(record["messages"])
        for record in records
        if record.get("type") == "attempt"
    }
    assert any('"role": "system"' in text for text in sent.values())  # ours
    assert any('"role": "system"' not in text for text in sent.values())  # the paper's
    assert pipeline_name(p2c.Pipeline(prompts="paper", strategy="resample")) == "resample@paper"
