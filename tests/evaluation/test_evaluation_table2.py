"""Table II with reference meshes: the template crafts' own exteriors, and the baseline column."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from paths import REPO

import prompt2craft as p2c
from prompt2craft.evaluation.dataset import load_dataset
from prompt2craft.evaluation.report import AVERAGE, report, write_report
from prompt2craft.evaluation.sweep import sweep
from prompt2craft.pipeline.export import export_assembly

pytest.importorskip("pandas")

IMAGES = REPO / "examples" / "images"
CATEGORIES = ("table", "truck")
POINTS = 5_000


def make_dataset(folder: Path, *, parts: bool) -> Path:
    """One image per category; reference = the template craft's exterior (STL, mm); with
    ``parts``, the template exported as a GLB (a node per part) for the baseline."""
    rows = []
    for category in CATEGORIES:
        (folder / f"{category}.png").write_bytes((IMAGES / f"{category}.png").read_bytes())
        assembly = p2c.check_position(p2c.get_category(category).template).assembly
        export_assembly(assembly, folder / f"{category}-ref.stl")
        row = {"id": category, "image": f"{category}.png", "category": category}
        row["reference"] = f"{category}-ref.stl"
        if parts:
            export_assembly(assembly, folder / f"{category}-parts.glb")
            row["parts"] = f"{category}-parts.glb"
        rows.append(row)
    path = folder / "manifest.csv"
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def run_sweep(folder: Path, *, parts: bool) -> Path:
    manifest = make_dataset(folder, parts=parts)
    run = folder / "run"
    pipeline = p2c.Pipeline({"type": "offline", "temperature": 0.0})
    sweep([pipeline.replace(strategy="resample")], manifest, out=run, executor="thread")
    return run


def written(run: Path, out: Path) -> dict[str, bytes]:
    write_report(run, out, similarity_points=POINTS, renders=False)
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.is_file()}


def test_table2_against_the_templates_own_exteriors_is_near_perfect(tmp_path: Path) -> None:
    run = run_sweep(tmp_path, parts=False)
    tables = report(run, similarity_points=POINTS)
    assert tables.table2 is not None
    assert f"{POINTS} surface samples per mesh" in tables.markdown()  # the count used
    table = tables.table2.set_index("category")
    ok = tables.trials.groupby("category")["ok"].sum()
    assert list(tables.table2.columns) == [
        "category", "pipeline", "n", "chamfer", "hausdorff", "fscore", "iou", "normalization"
    ]  # fmt: skip
    assert ok.to_dict() == {"table": 1, "truck": 1}  # the offline planner at T=0: the templates
    assert list(table.index) == [*CATEGORIES, AVERAGE]  # the paper's Average row last
    average = table.loc[AVERAGE]
    for metric in ("chamfer", "hausdorff", "fscore", "iou"):  # the mean over classes
        assert average[metric] == pytest.approx(table.loc[list(CATEGORIES), metric].mean())
    assert average["n"] == 2 and average["pipeline"] == "resample"
    for _, row in table.iterrows():
        if row.name != AVERAGE:
            assert row["n"] == 1
        assert row["pipeline"] == "resample"
        assert row["normalization"] == "longest_side_2"
        # same surface, independent samples: Chamfer ~ the sample spacing (0.04 at 5,000
        # points), every point matched within 0.1
        assert 0.02 < row["chamfer"] < 0.06, row
        assert row["hausdorff"] < 0.1, row
        assert row["fscore"] == 1.0, row
        # the template against the row's example photo, a perspective render of it
        assert 0.6 < row["iou"] < 0.995, row
    first = written(run, tmp_path / "a")
    again = written(run, tmp_path / "b")
    assert "table2.csv" in first and first == again  # rerunning the report: byte-identical
    assert "## Table II" in first["report.md"].decode()


def test_table2_baseline_column_from_part_meshes(tmp_path: Path) -> None:
    run = run_sweep(tmp_path, parts=True)
    assert all(s.parts is not None for s in load_dataset(tmp_path / "manifest.csv"))
    tables = report(run, similarity_points=POINTS)
    assert tables.table2 is not None
    columns = list(tables.table2.columns)
    assert columns[-6:] == [
        "baseline n", "baseline chamfer", "baseline hausdorff", "baseline fscore",
        "baseline iou", "normalization",
    ]  # fmt: skip
    table = tables.table2.set_index("category")
    assert list(table.index) == [*CATEGORIES, AVERAGE]
    assert table.loc[AVERAGE, "baseline chamfer"] == pytest.approx(
        table.loc[list(CATEGORIES), "baseline chamfer"].mean()
    )
    table = table.drop(index=AVERAGE)
    assert (table["baseline n"] == 1).all()  # each template's part mesh gives a placed craft
    for _, row in table.iterrows():
        assert 0 < row["baseline chamfer"] < 0.5 and 0 < row["baseline fscore"] <= 1, row
        assert row["baseline chamfer"] >= row["chamfer"] - 0.01  # fitting boxes loses shape
    # the table's primitives are boxes already: the baseline rebuilds it almost exactly
    assert table.loc["table", "baseline fscore"] > 0.99
    assert table.loc["table", "baseline chamfer"] < 0.06
    first = written(run, tmp_path / "a")
    assert first == written(run, tmp_path / "b")
    header = first["table2.csv"].decode().splitlines()[0]
    assert header.startswith("category,pipeline,n,chamfer,hausdorff,fscore,iou,baseline n,")
    # the baseline rebuilds the template from its part mesh: the same likeness to the photo
    assert table.loc["table", "baseline iou"] == pytest.approx(table.loc["table", "iou"], abs=0.05)


def test_parts_column_is_checked_and_optional_in_records(tmp_path: Path) -> None:
    from prompt2craft.errors import DatasetError

    (tmp_path / "a.png").write_bytes((IMAGES / "table.png").read_bytes())
    (tmp_path / "m.csv").write_text("image,category,parts\na.png,table,missing.glb\n")
    with pytest.raises(DatasetError, match="row 1, column 'parts'"):
        load_dataset(tmp_path / "m.csv")
    (tmp_path / "n.csv").write_text("image,category\na.png,table\n")
    assert "parts" not in load_dataset(tmp_path / "n.csv")[0].to_record()  # old headers kept
