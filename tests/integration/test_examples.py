"""The scripts in examples/ run and do what their docstrings say (so they cannot rot)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import ModuleType

import pytest
from paths import REPO

import prompt2craft as p2c
from prompt2craft.model.plan import plan_json_schema

EXAMPLES = REPO / "examples"


def load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("category", ["truck", "hammer"])
def test_quickstart_plans_offline_and_validates(
    category: str, capsys: pytest.CaptureFixture[str]
) -> None:
    result = load("quickstart").main(category)
    assert result.ok and result.plan == p2c.get_category(category).template
    assert "format: ok" in capsys.readouterr().out


def test_quickstart_with_an_image(tmp_path: Path) -> None:
    from PIL import Image

    image = tmp_path / "truck.png"
    Image.new("RGB", (64, 48), (200, 30, 30)).save(image)
    assert load("quickstart").main("truck", str(image)).ok


def test_custom_validator_rejects_long_parts_and_is_removed_after(
    capsys: pytest.CaptureFixture[str],
) -> None:
    result = load("custom_validator").main()
    assert not result.ok
    assert set(result.codes) == {"format.part_too_long"}
    assert "block_250x80x40 (250 mm)" in result.report.failures[0].message
    assert "lab.print_bed.v1" not in p2c.validators


def test_custom_function_test_example_passes_and_is_registered() -> None:
    try:
        report = load("custom_function_test").main()
        assert report.ok and report.measurements["moved_m"] < 0.005
        assert "lab.edge_load.v1" in p2c.function_tests
    finally:
        p2c.function_tests.unregister("lab.edge_load.v1")


def test_exported_plan_schema_is_current() -> None:
    """docs/plan-schema.json is what `prompt2craft schema` prints; regenerate it if this fails."""
    shipped = json.loads((EXAMPLES.parent / "docs" / "plan-schema.json").read_text())
    assert shipped == plan_json_schema(), "run: prompt2craft schema --out docs/plan-schema.json"


def test_pipeline_notebook_runs_offline_and_saves(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    result = load("pipeline_notebook").main("offline", str(tmp_path / "out"))
    assert result.ok and result.category == "truck"
    assert (tmp_path / "out" / "craft.glb").is_file()
    assert p2c.CraftResult.load(tmp_path / "out") == result
    assert "truck (rolling): ok" in capsys.readouterr().out


def test_the_example_manifest_lists_every_example_image() -> None:
    from prompt2craft.evaluation.dataset import load_dataset

    data = load_dataset(EXAMPLES / "images" / "manifest.csv")
    images = sorted((EXAMPLES / "images").glob("*.png"))
    assert sorted(sample.image for sample in data) == images
    assert all(sample.image.stem == sample.category for sample in data)
