"""``prompt2craft similarity`` and ``evaluation.similarity``: metrics against a reference mesh,
as placed (the paper) or aligned by quarter turns about Z."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import prompt2craft as p2c
from prompt2craft.cli import main
from prompt2craft.errors import ConfigurationError
from prompt2craft.evaluation.similarity import similarity
from prompt2craft.stages.position.kernel import get_kernel


@pytest.fixture
def table_files(tmp_path: Path) -> tuple[Path, Path]:
    """The table template as a plan file, and the same table turned 90° about Z as an STL."""
    import trimesh

    plan = tmp_path / "table.json"
    plan.write_text(p2c.get_category("table").template_json(), encoding="utf-8")
    assembly = p2c.check_position(p2c.get_category("table").template).assembly
    mesh = get_kernel("manifold").exterior_mesh(assembly).copy()
    mesh.apply_transform(trimesh.transformations.rotation_matrix(1.5707963267948966, [0, 0, 1]))
    reference = tmp_path / "turned.stl"
    mesh.export(reference)
    return plan, reference


def test_yaw4_finds_the_quarter_turn(table_files: tuple[Path, Path]) -> None:
    plan, reference = table_files
    placed = similarity(plan, reference, n_points=4000)
    aligned = similarity(plan, reference, align="yaw4", n_points=4000)
    assert placed.rotation_deg == 0 and placed.result.chamfer > 0.1
    assert aligned.rotation_deg in (90, 270)  # the table is symmetric front to back
    assert aligned.result.chamfer < 0.05 < placed.result.chamfer
    assert set(aligned.chamfer_by_rotation) == {0, 90, 180, 270}
    assert aligned.result.chamfer == min(aligned.chamfer_by_rotation.values())


def test_the_cli_prints_the_metrics_and_json(
    table_files: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    plan, reference = table_files
    code = main(["similarity", str(plan), str(reference), "--points", "3000"])
    out = capsys.readouterr().out
    assert code == 0 and "chamfer=" in out and "normalization=longest_side_2" in out
    code = main(["similarity", str(reference), str(reference), "--points", "3000", "--json"])
    result = json.loads(capsys.readouterr().out)
    assert code == 0 and result["result"]["fscore"] == pytest.approx(1.0, abs=0.02)
    assert result["align"] == "none" and result["rotation_deg"] == 0


def test_a_plan_that_does_not_place_is_a_usage_error(
    tmp_path: Path, table_files: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    _, reference = table_files
    broken = tmp_path / "broken.md"
    broken.write_text("no plan here", encoding="utf-8")
    with pytest.raises(ConfigurationError, match="cannot be placed"):
        similarity(broken, reference, n_points=1000)
    code = main(["similarity", str(broken), str(reference)])
    assert code == 2 and "cannot be placed" in capsys.readouterr().err
    with pytest.raises(ConfigurationError, match="align must be"):
        similarity(broken, reference, align="best")  # type: ignore[arg-type]
