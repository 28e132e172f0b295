"""Stage outcomes: a ``Failure`` (stable code + feedback message) and a stage's ``StageReport``."""

from __future__ import annotations

from typing import Any, Literal, get_args

from pydantic import BaseModel, ConfigDict, Field, computed_field

Stage = Literal["llm", "format", "position", "physics"]
"""The pipeline stages that can fail; the paper's failure table uses format / position / physics."""

STAGES: tuple[str, ...] = get_args(Stage)
"""The stages in the order an answer meets them (the columns of Table III)."""


class Failure(BaseModel):
    """One problem found by a stage.

    Attributes:
        code: Stable machine code, ``<stage>.<reason>`` (e.g. ``format.bad_enum``). Tests and
            reports key on it; it never changes meaning between releases.
        message: Text written to be sent back to the LLM as feedback: what is wrong, where, and
            what is allowed.
        location: Where in the answer the problem is (e.g. ``part 'Leg_1' > Connections[0] >
            to_face``), or ``None`` when it concerns the whole answer.
        details: Measured or offending values (JSON-serialisable).
    """

    model_config = ConfigDict(frozen=True)

    code: str
    message: str
    location: str | None = None
    details: dict[str, Any] = Field(default_factory=dict)

    @property
    def stage(self) -> str:
        """The stage prefix of the code (``format``, ``position``, ``physics``, ``llm``)."""
        return self.code.split(".", 1)[0]

    def __str__(self) -> str:
        return f"[{self.code}] {self.message}"


class StageReport(BaseModel):
    """What one stage found: ``ok`` is true exactly when ``failures`` is empty.

    Attributes:
        stage: The stage that produced the report.
        failures: Every problem found, in the order found.
        warnings: Non-fatal notes (e.g. an ignored field); never affect ``ok``.
        measurements: Values the stage measured (JSON-serialisable).
        duration_s: Wall time of the stage in seconds.
    """

    model_config = ConfigDict(frozen=True)

    stage: Stage
    failures: tuple[Failure, ...] = ()
    warnings: tuple[str, ...] = ()
    measurements: dict[str, Any] = Field(default_factory=dict)
    duration_s: float = 0.0

    @computed_field  # type: ignore[prop-decorator]
    @property
    def ok(self) -> bool:
        """True when the stage found no failure."""
        return not self.failures

    @property
    def codes(self) -> list[str]:
        """The failure codes, in order."""
        return [failure.code for failure in self.failures]

    def feedback(self) -> str:
        """The failures as one text for the LLM (empty when ``ok``)."""
        return "\n".join(f"- {failure.message}" for failure in self.failures)

    def __str__(self) -> str:
        if self.ok:
            return f"{self.stage}: ok"
        lines = [f"{self.stage}: {len(self.failures)} failure(s)"]
        lines += [f"  {failure}" for failure in self.failures]
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (
            f"StageReport(stage={self.stage!r}, ok={self.ok}, codes={self.codes!r}, "
            f"warnings={len(self.warnings)}, duration_s={self.duration_s:.4f})"
        )

    def _repr_html_(self) -> str:
        import html

        rows = "".join(
            f"<tr><td><code>{html.escape(f.code)}</code></td><td>{html.escape(f.location or '')}"
            f"</td><td>{html.escape(f.message)}</td></tr>"
            for f in self.failures
        )
        table = (
            f"<table><tr><th>code</th><th>where</th><th>message</th></tr>{rows}</table>"
            if rows
            else ""
        )
        verdict = "ok" if self.ok else f"{len(self.failures)} failure(s)"
        return f"<b>{self.stage}</b>: {verdict} ({self.duration_s * 1000:.1f} ms){table}"


class FunctionResult(BaseModel):
    """The result of one function test on one craft.

    Attributes:
        test: The test: its registered name with the version (``rolling.v1``), or the ``name``
            of a test object made by hand.
        ok: True when the craft performed the function and no shared failure occurred.
        report: The physics stage report (a failure with its code and message when not ``ok``;
            the measurements either way).
        simulated_s: Simulated time (s).
        wall_s: Wall time of the run (s), model building included.
        build_s: Wall time of building and compiling the model (s).
        loop_s: Wall time of the test's run: its hooks and every step (s).
    """

    model_config = ConfigDict(frozen=True)

    test: str
    ok: bool
    report: StageReport
    simulated_s: float
    wall_s: float
    build_s: float = 0.0
    loop_s: float = 0.0

    @property
    def measurements(self) -> dict[str, Any]:
        """What the test measured (also in ``report.measurements``)."""
        return self.report.measurements
