"""A sweep with and without the offline critic in one table (issue 23): the critic's pipelines
share every request, their trials record the rounds, the report shows the change in likeness,
Table I the same success, and a resumed sweep runs no critic again."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from critic_photos import tall_table_photo
from sweeps import IMAGES

from prompt2craft.errors import ConfigurationError
from prompt2craft.evaluation.report import AVERAGE, report
from prompt2craft.evaluation.runlog import read_records
from prompt2craft.evaluation.sweep import evaluate, evaluation_pipelines, pipeline_name


@pytest.fixture(scope="module", name="manifest")
def manifest_fixture(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("critic-sweep")
    tall_table_photo(folder)  # a table clearly taller than the template: the critic gains
    shutil.copy(IMAGES / "truck.png", folder / "truck.png")
    (folder / "m.csv").write_text("image,category\ntall_table.png,table\ntruck.png,truck\n")
    return folder / "m.csv"


def test_evaluate_names_the_critic_pipelines_and_checks_the_options() -> None:
    pipes = evaluation_pipelines(strategies=["resample"], critics=["none", "silhouette"])
    assert [pipeline_name(p) for p in pipes] == [
        "resample",
        "resample~silhouette",
    ]
    (one,) = evaluation_pipelines(strategies=["none"], critics=["silhouette"], critic_rounds=2)
    assert one.critic_rounds == 2
    with pytest.raises(ConfigurationError, match="needs a critic"):
        evaluation_pipelines(critic_rounds=2)


def test_a_sweep_compares_with_and_without_the_critic(manifest: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    done = evaluate(
        manifest, out=run, strategies=["resample"], critics=[None, "silhouette"],
        executor="thread", progress=False,
    )  # fmt: skip
    assert done.trials == 4 and done.requested == 2  # the critic's pipeline asks nothing more
    records = read_records(run)
    trials = {(r["name"], r["category"]): r for r in records if r["type"] == "trial"}
    assert "critic" not in trials[("resample", "table")]
    table = trials[("resample~silhouette", "table")]["critic"]
    assert table["kept"] >= 1 and table["iou_after"] > table["iou_before"] + 0.2
    critics = [r for r in records if r["type"] == "critic"]
    assert len(critics) == 2 and all(r["critic"] == {"type": "silhouette.v1"} for r in critics)
    kept = next(r for r in critics if r["category"] == "table")
    assert trials[("resample~silhouette", "table")]["attempts"][-1] == kept["key"]
    assert kept["verdict"]["ok"] and kept["edits"]  # the improved craft, judged by every stage
    tables = report(run)
    assert tables.overall() == {"resample": 100.0, "resample~silhouette": 100.0}
    assert tables.critic is not None
    row = tables.critic.set_index("category").loc["table"]
    assert row["n"] == 1 and row["kept %"] == 100.0 and row["IoU after"] > row["IoU before"]
    assert list(tables.critic["category"])[-1] == AVERAGE
    assert "## Critic: likeness to the photo" in tables.markdown()
    written = tables.write(tmp_path / "report", renders=False)
    assert "critic.csv" in written
    # resumed: every trial is in the log, so no request and no critic runs again
    again = evaluate(
        manifest, out=run, strategies=["resample"], critics=[None, "silhouette"],
        executor="thread", progress=False,
    )  # fmt: skip
    assert again.requested == 0
    assert len([r for r in read_records(run) if r["type"] == "critic"]) == 2
    assert report(run).critic.equals(tables.critic)  # type: ignore[union-attr]
