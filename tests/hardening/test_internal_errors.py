"""An internal failure is never a verdict (issue 16, item 2).

A geometry kernel that raises, a MuJoCo compile that fails or a convex decomposition that gives
nothing is prompt2craft's failure, not the plan's: ``judge`` raises ``InternalError``,
``Pipeline.run`` and ``repair`` let it propagate (nothing is sent to the LLM), the CLI exits 70
with one line on stderr, and a sweep records the trial as ``error`` (its answer kept, judged
again on resume) and the report counts it apart.
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
import subprocess
import sys
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any, ClassVar

import pytest
from paths import REPO
from plans import hole_across_a_rod
from sweeps import make_manifest

import prompt2craft as p2c
from prompt2craft.cli import EXIT_INTERNAL, main
from prompt2craft.errors import InternalError
from prompt2craft.llm.base import llm_backends
from prompt2craft.llm.offline.planner import TemplatePlanner
from prompt2craft.model.exchange import LLMRequest, LLMResponse
from prompt2craft.pipeline.repair import repair
from prompt2craft.stages.judge import Judge
from prompt2craft.stages.position.kernel import geometry_kernels
from prompt2craft.stages.position.manifold_kernel import ManifoldKernel

IMAGES = REPO / "examples" / "images"
FEEDBACK_CODES = ("position.", "physics.", "format.", "could not be", "without holes")


class BrokenKernel(ManifoldKernel):
    """The manifold kernel with a broken boolean engine: every holed part raises."""

    def part_solid(self, part: Any) -> Any:
        raise RuntimeError("kernel boom: the boolean engine is broken")


class Recording:
    """The offline planner, keeping every request it is sent (what the LLM would see)."""

    seen: ClassVar[list[LLMRequest]] = []

    def __init__(self) -> None:
        self.planner = TemplatePlanner()

    def complete(self, request: LLMRequest) -> LLMResponse:
        Recording.seen.append(request)
        return self.planner.complete(request)


def _unique(stem: str) -> str:
    return f"test_internal.{stem}_{uuid.uuid4().hex[:8]}.v1"


@pytest.fixture
def broken_kernel() -> Iterator[str]:
    """A registered kernel that raises (unique name, unregistered afterwards)."""
    name = _unique("broken")
    geometry_kernels.register(name, BrokenKernel)
    try:
        yield name
    finally:
        geometry_kernels.unregister(name)


@pytest.fixture
def recording() -> Iterator[str]:
    name = _unique("recording")
    llm_backends.register(name, Recording)
    Recording.seen = []
    try:
        yield name
    finally:
        llm_backends.unregister(name)


@pytest.fixture
def failing_compile(monkeypatch: pytest.MonkeyPatch) -> None:
    """MuJoCo's ``MjSpec.compile`` fails as it does on a bug of ours (a ValueError)."""
    import mujoco

    def compile_fails(self: Any) -> Any:
        raise ValueError("compile boom: mjSpec refused the model")

    monkeypatch.setattr(mujoco.MjSpec, "compile", compile_fails)


def template(category: str) -> str:
    return p2c.get_category(category).template_json()


def assert_one_line_internal(error: BaseException, *needles: str) -> None:
    message = str(error)
    assert isinstance(error, InternalError) and error.component
    assert "\n" not in message and "not the plan's" in message, message
    for needle in needles:
        assert needle in message, (needle, message)


def assert_no_feedback(requests: list[LLMRequest]) -> None:
    """No failure code or fallback text reached the LLM (the initial prompt names the codes in
    its rules: only what follows the first user message is feedback)."""
    for request in requests:
        roles = [message["role"] for message in request.messages]
        text = json.dumps(request.messages[roles.index("user") + 1 :], default=str)
        for needle in FEEDBACK_CODES:
            assert needle not in text, (needle, text[:300])


# --------------------------------------------------------------------------------- judge


def test_judge_raises_when_the_kernel_fails(broken_kernel: str) -> None:
    """Was: a warning "checked as a solid without holes" and a verdict on another craft."""
    from importlib.metadata import version

    with pytest.raises(InternalError) as caught:
        p2c.judge(template("hammer"), category="hammer", kernel=broken_kernel)
    assert_one_line_internal(
        caught.value,
        broken_kernel,
        "'Head_1'",
        "RuntimeError: kernel boom",
        f"manifold3d {version('manifold3d')}",
    )
    assert isinstance(caught.value.__cause__, RuntimeError)
    copy = pickle.loads(pickle.dumps(caught.value))  # what a process or Dask worker sends back
    assert type(copy) is InternalError and copy.component == caught.value.component
    assert str(copy) == str(caught.value)


def test_judge_raises_when_mujoco_compile_fails(failing_compile: None) -> None:
    """Was: the failure code physics.model_error, fed back to the LLM."""
    from importlib.metadata import version

    with pytest.raises(InternalError) as caught:
        p2c.judge(template("table"), category="table")
    assert_one_line_internal(
        caught.value, "MuJoCo compiling", "ValueError: compile boom", f"mujoco {version('mujoco')}"
    )


def test_a_cross_hole_is_judged_an_empty_decomposition_is_ours(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A hole across a rod is decomposed and judged (it was physics.model_error); a
    decomposition that gives nothing is ours, not a verdict."""
    verdict = p2c.judge(hole_across_a_rod(), category="hammer")
    assert "physics.model_error" not in verdict.codes and verdict.stage_reached >= 3

    import prompt2craft.stages.physics.decompose as decompose

    monkeypatch.setattr(decompose, "convex_pieces", lambda part, segments=24: [])
    with pytest.raises(InternalError) as caught:
        p2c.judge(template("hammer"), category="hammer")
    assert_one_line_internal(caught.value, "convex decomposition", "'Head_1'")


def test_a_part_with_unusable_numbers_is_internal() -> None:
    """Was a warning ("could not be checked") and a pass: a hand-made NaN assembly."""
    from prompt2craft.model.assembly import Assembly, PosedPart
    from prompt2craft.stages.position.collision import check_assembly

    def box(name: str, x: float) -> PosedPart:
        return PosedPart(name=name, object_name="b", shape="cuboid", center_mm=(x, 0.0, 0.0),
                         extents_mm=(10.0, 10.0, 10.0))  # fmt: skip

    with pytest.raises(InternalError, match="'A'"):
        check_assembly(Assembly(parts=(box("A", float("nan")), box("B", 1.0))), 0.05)


# ------------------------------------------------------------------------ pipeline, repair


def test_pipeline_run_propagates_and_sends_nothing_back(broken_kernel: str, recording: str) -> None:
    pipe = p2c.Pipeline({"type": recording}, strategy="feedback", kernel=broken_kernel)
    assert pipe.to_config()["kernel"] == {"type": broken_kernel}
    seen: list[Any] = []
    with pytest.raises(InternalError, match="kernel boom"):
        pipe.run("hammer", on_attempt=seen.append)
    assert seen == []  # no attempt recorded as a failure
    assert len(Recording.seen) == 1  # no re-prompt with feedback
    assert_no_feedback(Recording.seen)


def test_pipeline_run_propagates_a_failing_compile(failing_compile: None, recording: str) -> None:
    pipe = p2c.Pipeline({"type": recording}, strategy="feedback")
    with pytest.raises(InternalError, match="compile boom"):
        pipe.run("table")
    assert len(Recording.seen) == 1
    assert_no_feedback(Recording.seen)


def test_repair_ends_its_search_by_raising(broken_kernel: str, failing_compile: None) -> None:
    with pytest.raises(InternalError, match="kernel boom"):
        repair(template("hammer"), judge=Judge.create(category="hammer", kernel=broken_kernel))
    with pytest.raises(InternalError, match="compile boom"):
        repair(template("table"), function="support")


# ------------------------------------------------------------------------------------- CLI


def run(capsys: pytest.CaptureFixture[str], *args: Any) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_exit_70(code: int, err: str, command: str) -> None:
    assert code == EXIT_INTERNAL, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"prompt2craft {command}: internal error: "), err
    assert "not the plan's" in lines[0] and "--debug" in lines[0]


def kernel_config(folder: Path, kernel: str, backend: str = "offline.v1") -> Path:
    path = folder / "broken.toml"
    path.write_text(f'[backend]\ntype = "{backend}"\n\n[kernel]\ntype = "{kernel}"\n')
    return path


def test_cli_generate_exits_70_and_writes_no_result(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, broken_kernel: str
) -> None:
    config = kernel_config(tmp_path, broken_kernel)
    out = tmp_path / "out"
    args = ["generate", "--category", "hammer", "--config", config, "--out", out, "--quiet"]
    code, stdout, err = run(capsys, *args)
    assert_exit_70(code, err, "generate")
    assert "kernel boom" in err and stdout == ""
    assert not (out / "attempts.json").exists() and not (out / "craft.json").exists()
    code, _, err = run(capsys, "--debug", *args)
    assert code == EXIT_INTERNAL and "Traceback" in err and "RuntimeError" in err


@pytest.mark.parametrize(
    "command",
    [
        ["validate", "--function", "support"],
        ["validate", "--function", "support", "--json"],
        ["simulate", "--function", "support"],
    ],
)
def test_cli_validate_and_simulate_exit_70(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, failing_compile: None, command: list[str]
) -> None:
    """Was: exit 1 and the verdict physics.model_error."""
    plan = tmp_path / "table.json"
    plan.write_text(template("table"))
    code, stdout, err = run(capsys, *command, plan)
    assert_exit_70(code, err, command[0])
    assert stdout == "" and "physics.model_error" not in err


def test_cli_repair_exits_70_and_writes_no_plan(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, failing_compile: None
) -> None:
    plan = tmp_path / "table.json"
    plan.write_text(template("table"))
    out = tmp_path / "repaired.json"
    code, stdout, err = run(capsys, "repair", plan, "--function", "support", "--out", out)
    assert_exit_70(code, err, "repair")
    assert stdout == "" and not out.exists()


def test_cli_render_exits_70_when_a_frame_fails_after_the_context_exists(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Was: exit 2 (a usage error) with advice to install Mesa packages, which cannot help."""
    from prompt2craft.errors import RenderError, RenderInternalError
    from prompt2craft.stages.physics.gl import mujoco_for_rendering
    from prompt2craft.stages.physics.render import render_png

    assembly = p2c.check_position(p2c.get_category("table").template).assembly
    assert assembly is not None
    try:
        render_png(assembly, width=16, height=12)
    except RenderError as error:  # pragma: no cover - no OpenGL here: nothing to break
        pytest.skip(f"no offscreen OpenGL: {error}")

    def frame_fails(self: Any) -> Any:
        raise RuntimeError("frame boom")

    monkeypatch.setattr(mujoco_for_rendering().Renderer, "render", frame_fails)
    with pytest.raises(RenderInternalError) as caught:
        render_png(assembly, width=16, height=12)
    assert_one_line_internal(caught.value, "frame boom", "nothing was rendered")
    plan, out = tmp_path / "table.json", tmp_path / "r.png"
    plan.write_text(template("table"))
    code, _, err = run(capsys, "render", plan, "--out", out, "--width", 16, "--height", 12)
    assert_exit_70(code, err, "render")
    assert not out.exists()


PLUGIN = """
from prompt2craft.stages.position.manifold_kernel import ManifoldKernel


class BrokenKernel(ManifoldKernel):
    def part_solid(self, part):
        raise RuntimeError("plugin kernel boom")
"""


def test_cli_generate_subprocess_with_a_plugin_kernel(tmp_path: Path) -> None:
    """``python -m prompt2craft generate``: the kernel comes from an entry point on PYTHONPATH
    and is chosen by the config file."""
    plugins = tmp_path / "plugins"
    info = plugins / "p2c_broken_kernel-0.0.dist-info"
    info.mkdir(parents=True)
    (plugins / "p2c_broken_kernel.py").write_text(PLUGIN)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: p2c-broken-kernel\nVersion: 0.0\n")
    (info / "entry_points.txt").write_text(
        "[prompt2craft.geometry_kernels]\np2c_broken.v1 = p2c_broken_kernel:BrokenKernel\n"
    )
    config = kernel_config(tmp_path, "p2c_broken.v1")
    out = tmp_path / "out"
    path = os.pathsep.join(filter(None, [str(plugins), os.environ.get("PYTHONPATH")]))
    done = subprocess.run(
        [sys.executable, "-m", "prompt2craft", "generate", "--category", "hammer",
         "--config", str(config), "--out", str(out), "--quiet"],
        capture_output=True, text=True, timeout=300, check=False, cwd=REPO,
        env={**os.environ, "PYTHONPATH": path},
    )  # fmt: skip
    assert_exit_70(done.returncode, done.stderr, "generate")
    assert "plugin kernel boom" in done.stderr and "p2c_broken.v1" in done.stderr
    assert not (out / "attempts.json").exists()


# --------------------------------------------------------------------------- sweeps, report


def two_images(folder: Path) -> Path:
    """hammer (a holed head: the broken kernel fails) and table (no holes: judged)."""
    return make_manifest(folder, categories=("hammer", "table"))


def records(run_dir: Path, kind: str) -> list[dict[str, Any]]:
    lines = (run_dir / "run.jsonl").read_text().splitlines()
    return [r for r in map(json.loads, lines) if r.get("type") == kind]


def test_cli_evaluate_records_errors_reports_them_apart_and_resumes(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, broken_kernel: str, recording: str
) -> None:
    manifest = two_images(tmp_path)
    config = kernel_config(tmp_path, broken_kernel, backend=recording)
    run_dir = tmp_path / "run"
    args = ["evaluate", manifest, "--out", run_dir, "--config", config, "--executor", "thread",
            "--quiet", "--strategy", "none", "--strategy", "feedback"]  # fmt: skip
    code, stdout, err = run(capsys, *args)
    assert code == EXIT_INTERNAL, err
    assert "2 internal errors" in stdout and "2 of 4 trials could not be judged" in err
    assert "Traceback" not in err

    trials = {(t["name"], t["category"]): t for t in records(run_dir, "trial")}
    for name in ("none", "feedback"):
        hammer, table = trials[(name, "hammer")], trials[(name, "table")]
        assert hammer["status"] == "error" and not hammer["ok"]
        assert hammer["error"]["type"] == "InternalError"
        assert "kernel boom" in hammer["error"]["message"] and hammer["error"]["component"]
        assert table["status"] == "ok"
    (attempt,) = [a for a in records(run_dir, "attempt") if a["category"] == "hammer"]
    assert "verdict" not in attempt and attempt["response"]["text"]  # the answer is kept
    assert "kernel boom" in attempt["internal_error"]["message"]
    hammer_requests = [r for r in Recording.seen if r.category == "hammer"]
    assert len(hammer_requests) == 1  # shared first attempt, and no re-prompt after the error
    assert_no_feedback(Recording.seen)

    result = p2c.report(run_dir)
    note = "2 of 4 trials ended in an internal error (prompt2craft's, not the LLM's)"
    assert result.internal_errors == 2 and note in (result.internal_error_note or "")
    assert result.table1.attrs["note"] == result.internal_error_note
    assert result.table3.attrs["note"] == result.internal_error_note
    for label in ("Overall (mean of classes)", "Overall (pooled trials)"):
        overall = result.table1[result.table1["category"] == label].iloc[0]
        assert overall["none n"] == 1 and overall["none"] == 100.0  # errors: not in the rates
    hammer_row = result.table1[result.table1["category"] == "hammer"].iloc[0]
    assert hammer_row["none n"] == 0
    total = result.table3[result.table3["category"] == "total"].iloc[0]
    assert total.drop("category").sum() == 0
    markdown = result.markdown()
    on_top = f"> {result.internal_error_note}\n"
    assert markdown.count(on_top) == 2  # on top of Table I and Table III (no Table II here)
    assert markdown.count(note) == 3  # and in the notes
    code, stdout, _ = run(capsys, "report", run_dir, "--json")
    assert code == 0 and json.loads(stdout)["internal_errors"] == 2

    # The bug is fixed: the same command judges the kept answer, without asking the LLM again.
    geometry_kernels.register(broken_kernel, ManifoldKernel, override=True)
    Recording.seen = []
    code, stdout, err = run(capsys, *args)
    assert code == 0, err
    assert Recording.seen == [] and "internal errors" not in stdout
    result = p2c.report(run_dir)
    assert result.internal_errors == 0 and result.internal_error_note is None
    assert "internal error" not in result.markdown() and "note" not in result.table1.attrs
    assert {t["status"] for t in result.trials.to_dict("records")} == {"ok"}


def test_a_sweep_where_every_trial_fails_internally_stops(
    tmp_path: Path, broken_kernel: str
) -> None:
    """On a process pool: the InternalError crosses the process boundary with its component."""
    manifest = tmp_path / "m.csv"
    shutil.copy(IMAGES / "hammer.png", tmp_path / "hammer.png")
    manifest.write_text("image,category\nhammer.png,hammer\n")
    pipe = p2c.Pipeline(strategy="none", kernel=broken_kernel)
    run_dir = tmp_path / "run"
    with pytest.raises(InternalError, match="the sweep stopped") as caught:
        p2c.sweep(pipe, manifest, out=run_dir, executor="local", workers=1)
    assert caught.value.component and broken_kernel in caught.value.component
    (trial,) = records(run_dir, "trial")
    assert trial["status"] == "error" and "kernel boom" in trial["error"]["message"]
