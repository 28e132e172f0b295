"""Versions: the module, where they are recorded (sweep sessions, saved results, reports), the
warnings of a report, and that pyproject.toml, constraints/oldest.txt and the lock agree."""

from __future__ import annotations

import csv
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from paths import REPO

import prompt2craft as p2c
from prompt2craft import versions as versions_module
from prompt2craft.cli import main
from prompt2craft.evaluation.report import report, version_warnings
from prompt2craft.evaluation.runlog import read_records
from prompt2craft.evaluation.sweep import sweep
from prompt2craft.versions import PACKAGES, differences, locked, parse_lock_toml, versions

IMAGES = REPO / "examples" / "images"
CAPPED = {"manifold3d": 5, "mujoco": 5, "coal": 4}
"""The compiled engines whose next major is not allowed until the suite passed with it."""


# ---------------------------------------------------------------------------- the module


def test_versions_names_python_the_library_and_the_engines() -> None:
    from importlib import metadata

    found = versions()
    assert list(found) == ["python", *PACKAGES]
    assert found["python"] == ".".join(map(str, sys.version_info[:3]))
    assert found["mujoco"] == metadata.version("mujoco")
    assert found["prompt2craft"] == metadata.version("prompt2craft")
    assert versions(["no-such-package-xyz"])["no-such-package-xyz"] is None


def test_importing_versions_imports_no_engine() -> None:
    code = (
        "import sys, prompt2craft.versions as v; v.versions(); "
        "print(sorted({'mujoco', 'coal', 'manifold3d', 'trimesh', 'numpy', 'litellm'} "
        "& set(sys.modules)))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


def test_differences_compare_python_to_the_precision_given() -> None:
    assert differences({"python": "3.11.7", "mujoco": "4.2.0"}, {"python": "3.11"}) == {}
    assert differences({"python": "3.12.1"}, {"python": "3.11"}) == {"python": ("3.12.1", "3.11")}
    assert differences({"python": "3.11.7"}, {"python": "3.11.9"}) == {
        "python": ("3.11.7", "3.11.9")
    }
    assert differences({"coal": None, "numpy": "2.4.6"}, {"coal": "3.0.3", "numpy": "2.4.6"}) == {
        "coal": (None, "3.0.3")
    }


# ---------------------------------------------------------------------------- where they go


def one_image_manifest(folder: Path) -> Path:
    shutil.copy(IMAGES / "truck.png", folder / "truck.png")
    path = folder / "manifest.csv"
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerows([["image", "category"], ["truck.png", "truck"]])
    return path


def small_sweep(folder: Path) -> Path:
    run = folder / "run"
    sweep(
        {"none": p2c.Pipeline("offline", strategy="none")},
        one_image_manifest(folder),
        out=run,
        executor="thread",
        progress=False,
    )
    return run


def upgraded(monkeypatch: pytest.MonkeyPatch, **changes: str | None) -> None:
    """Make ``versions()`` report other versions (as after an upgrade)."""
    real = versions_module.versions

    def fake(extra: tuple[str, ...] | list[str] = ()) -> dict[str, str | None]:
        return {**real(extra), **changes}

    monkeypatch.setattr(versions_module, "versions", fake)


def test_each_sweep_session_records_the_versions_of_its_process(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run = small_sweep(tmp_path)
    upgraded(monkeypatch, mujoco="9.9.9")
    small_sweep(tmp_path)  # a resume: the same sweep, nothing left to do, a session of its own
    sessions = [r for r in read_records(run) if r["type"] == "session"]
    assert len(sessions) == 2
    first, second = (s["packages"] for s in sessions)
    assert {"python", *PACKAGES, "pydantic", "scipy"} <= set(first)
    assert first["mujoco"] == versions()["mujoco"] and second["mujoco"] == "9.9.9"
    assert first["coal"] == second["coal"] is not None


def test_a_saved_result_carries_the_versions_and_old_files_still_load(tmp_path: Path) -> None:
    result = p2c.Pipeline("offline", strategy="none").run("hammer", seed=0)
    saved = result.save(tmp_path / "out")
    data = json.loads((tmp_path / "out" / "attempts.json").read_text())
    assert data["versions"] == versions() == saved.versions
    loaded = p2c.CraftResult.load(tmp_path / "out")
    assert loaded.versions == saved.versions
    assert loaded.save(tmp_path / "again").versions == saved.versions  # kept, not re-read
    del data["versions"]  # a file written before versions were recorded
    (tmp_path / "out" / "attempts.json").write_text(json.dumps(data))
    old = p2c.CraftResult.load(tmp_path / "out")
    assert old.versions == {} and old.ok == result.ok


def test_the_report_shows_the_versions(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = small_sweep(tmp_path)
    tables = report(run)
    assert len(tables.versions) == 1
    assert tables.versions[0]["sessions"] == [1]
    assert tables.versions[0]["packages"]["mujoco"] == versions()["mujoco"]
    markdown = tables.markdown()
    assert "## Versions" in markdown
    assert f"| mujoco | {versions()['mujoco']} |" in markdown
    assert main(["report", str(run), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["versions"] == tables.versions
    assert printed["warnings"] == tables.warnings


def test_a_run_that_mixes_versions_is_warned_about(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    run = small_sweep(tmp_path)
    mujoco = versions()["mujoco"]
    log = run / "run.jsonl"
    lines = log.read_text().splitlines(keepends=True)
    log.write_text("".join(line for line in lines if '"type":"trial"' not in line))
    upgraded(monkeypatch, mujoco="9.9.9")
    small_sweep(tmp_path)  # the resume after an upgrade finishes the trial with other engines
    tables = report(run)
    assert [entry["sessions"] for entry in tables.versions] == [[1], [2]]
    assert [entry["records"] > 0 for entry in tables.versions] == [True, True]
    mixed = [w for w in tables.warnings if "mixes package versions" in w]
    assert len(mixed) == 1
    assert f"(mujoco {mujoco} in session 1, 9.9.9 in session 2)" in mixed[0]
    markdown = tables.markdown()
    assert markdown.splitlines()[2].startswith("> **Warning:** this run mixes package versions")
    assert "| package | session 1 | session 2 |" in markdown
    assert "| mujoco | " + f"{mujoco} | 9.9.9 |" in markdown
    assert main(["report", str(run)]) == 0
    assert "prompt2craft report: warning: this run mixes package versions" in (
        capsys.readouterr().err
    )


def test_a_resume_that_judged_nothing_mixes_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run = small_sweep(tmp_path)
    upgraded(monkeypatch, mujoco="9.9.9")
    small_sweep(tmp_path)  # every trial had finished: this session logs nothing
    tables = report(run)
    assert [entry["records"] > 0 for entry in tables.versions] == [True, False]
    assert not any("mixes" in w or "9.9.9" in w for w in tables.warnings)
    assert "| package | session 1 | session 2 |" in tables.markdown()  # still shown


def test_versions_other_than_the_locks_are_warned_about(tmp_path: Path) -> None:
    sets = [{"sessions": [1], "packages": {"python": "3.11.7", "mujoco": "4.2.0", "coal": None}}]
    assert version_warnings(sets, {"python": "3.11", "mujoco": "4.2.0"}) == []
    (warning,) = version_warnings(sets, {"python": "3.12", "mujoco": "4.1.0", "coal": "3.0.3"})
    assert "not those of requirements/lock.txt" in warning
    assert "coal not installed (lock 3.0.3)" in warning
    assert "mujoco 4.2.0 (lock 4.1.0)" in warning and "python 3.11.7 (lock 3.12)" in warning
    assert version_warnings([], {"mujoco": "4.1.0"}) == []  # no session recorded: nothing to say


def test_the_report_compares_the_run_with_the_shipped_lock(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    upgraded(monkeypatch, mujoco="0.0.1")
    run = small_sweep(tmp_path)
    monkeypatch.undo()
    warnings = report(run).warnings
    assert any(f"mujoco 0.0.1 (lock {locked()['mujoco']})" in w for w in warnings)
    assert not any("mixes" in w for w in warnings)


# ---------------------------------------------------------------------------- the ranges


def requirements() -> dict[str, str]:
    """``{name: specifier}`` of every requirement in pyproject.toml (base and extras); the
    parse is simple on purpose (``packaging`` may not be installed)."""
    import tomllib

    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    lines = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        lines += extra
    found: dict[str, str] = {}
    for line in lines:
        requirement = line.split(";")[0].strip()
        match = re.match(r"^([A-Za-z0-9._-]+)(\[[^\]]*\])?\s*(.*)$", requirement)
        assert match, line
        name, specifier = match.group(1).lower(), match.group(3).replace(" ", "")
        assert found.get(name, specifier) == specifier, f"{name}: two different ranges"
        found[name] = specifier
    return found


def floor(specifier: str) -> str | None:
    match = re.search(r">=([^,]+)", specifier)
    return match.group(1) if match else None


def test_pyproject_caps_the_engines_and_never_allows_the_bad_litellm_releases() -> None:
    ranges = requirements()
    for name, major in CAPPED.items():
        assert f"<{major}" in ranges[name].split(","), f"{name} is not capped below {major}"
    assert {"!=1.82.7", "!=1.82.8"} <= set(ranges["litellm"].split(","))
    assert "pandas" in [line.split(">")[0] for line in _base_dependencies()]  # a base dependency


def _base_dependencies() -> list[str]:
    import tomllib

    return tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]


def test_constraints_pin_exactly_the_floors_of_pyproject() -> None:
    pins = {}
    for line in (REPO / "constraints" / "oldest.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, _, version = line.partition("==")
            pins[name.strip().lower()] = version.strip()
    floors = {name: floor(spec) for name, spec in requirements().items()}
    floors["distributed"] = floors["dask"]  # dask[distributed]: both packages at one floor
    assert all(floors.values()), f"a requirement without a floor: {floors}"
    assert pins == floors


def test_the_shipped_lock_versions_agree_with_requirements_lock() -> None:
    pinned = {}
    for line in (REPO / "requirements" / "lock.txt").read_text().splitlines():
        match = re.match(r"^([A-Za-z0-9._-]+)==(\S+)", line)
        if match:
            pinned[match.group(1).lower()] = match.group(2)
    shipped = parse_lock_toml((REPO / "prompt2craft" / "data" / "lock.toml").read_text())
    assert shipped == locked()
    assert {name for name in PACKAGES if name != "prompt2craft"} <= set(shipped)
    for name, version in shipped.items():
        if name != "python":
            assert pinned[name] == version, name
    lines = (REPO / "requirements" / "lock.txt").read_text().splitlines()
    assert all("--hash=sha256:" in lines[i + 1] for i, line in enumerate(lines) if "==" in line)
    ranges = requirements()
    for name, version in pinned.items():  # the lock is inside what pyproject allows
        if name in ranges:
            assert _allowed(version, ranges[name]), f"{name}=={version} vs {ranges[name]}"


def _allowed(version: str, specifier: str) -> bool:
    def key(text: str) -> tuple[int, ...]:
        return tuple(int(part) for part in re.findall(r"\d+", text)[:3])

    for clause in specifier.split(","):
        operator, bound = re.match(r"(>=|<|!=)(.+)", clause).groups()  # type: ignore[union-attr]
        if operator == ">=" and key(version) < key(bound):
            return False
        if operator == "<" and key(version) >= key(bound):
            return False
        if operator == "!=" and version == bound:
            return False
    return True
