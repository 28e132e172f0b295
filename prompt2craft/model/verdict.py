"""``Verdict``: what one pass of the stages (format → position → physics) decided."""

from __future__ import annotations

import html
import json
from typing import Any

from pydantic import BaseModel, ConfigDict

from prompt2craft.model.assembly import Assembly
from prompt2craft.model.plan import CraftPlan
from prompt2craft.model.reports import Failure, FunctionResult, Stage, StageReport

STAGE_ORDER: tuple[Stage, ...] = ("llm", "format", "position", "physics")
"""The stages in the order an answer meets them (``llm``: the backend's answer itself)."""


class Verdict(BaseModel):
    """The result of judging one answer: every stage run, until the first that failed.

    Attributes:
        plan: The parsed plan (None when the format stage failed or never ran).
        assembly: The posed craft (None when placement failed or never ran).
        reports: One ``StageReport`` per stage run, in order.
        function_result: The physics function test's result (None when physics did not run).
        function_test: The registered name of the function test run or planned (None: no
            physics asked for).
        scene: The name of the scene the answer was judged against.
        ok: True when every stage run passed and physics ran when it was asked for.
        failed_stage: The stage that failed (``llm``, ``format``, ``position`` or ``physics``),
            or None when ``ok``.
    """

    model_config = ConfigDict(frozen=True)

    plan: CraftPlan | None = None
    assembly: Assembly | None = None
    reports: tuple[StageReport, ...] = ()
    function_result: FunctionResult | None = None
    function_test: str | None = None
    scene: str = ""
    ok: bool = False
    failed_stage: Stage | None = None

    @property
    def stages(self) -> list[str]:
        """The names of the stages run, in order."""
        return [report.stage for report in self.reports]

    @property
    def failed_report(self) -> StageReport | None:
        """The report of the failing stage (the feedback a re-prompt sends), or None."""
        return next((report for report in self.reports if not report.ok), None)

    @property
    def failures(self) -> tuple[Failure, ...]:
        """Every failure of every stage run."""
        return tuple(failure for report in self.reports for failure in report.failures)

    @property
    def codes(self) -> list[str]:
        """The failure codes, in order."""
        return [failure.code for failure in self.failures]

    @property
    def stage_reached(self) -> int:
        """How far the answer got: 0 llm … 3 physics, 4 when it passed every stage."""
        if self.ok:
            return len(STAGE_ORDER)
        return STAGE_ORDER.index(self.failed_stage) if self.failed_stage else 0

    def feedback(self) -> str:
        """The failing stage's failures as text for the LLM (empty when ``ok``)."""
        report = self.failed_report
        return report.feedback() if report is not None else ""

    def summary(self) -> str:
        """One line: passed, or which stage failed with which codes."""
        parts = f"{len(self.plan)} parts" if self.plan is not None else "no plan"
        if self.ok:
            physics = f", {self.function_test} passed" if self.function_test else ""
            return f"ok: {parts}, stages {', '.join(self.stages)}{physics}"
        codes = _counted(self.codes)
        return f"failed at {self.failed_stage}: {codes} ({parts})"

    def describe(self, source: str = "the answer") -> str:
        """The verdict for a person (what ``prompt2craft validate`` prints): a headline naming
        the scene, then every failure of the failing stage with its code and location, or the
        physics measurements when it passed, then every warning.

        Args:
            source: What was judged, for the headline (a file name, ``"the best attempt"``).
        """
        physics = self._physics_report()
        if self.ok:
            count = len(self.plan) if self.plan is not None else 0
            lines = [
                f"ok: {count} parts, valid against scene '{self.scene}' "
                f"(stages: {', '.join(self.stages)})"
            ]
            if physics is not None:
                lines.append(f"  physics: {json.dumps(physics.measurements, default=str)}")
        elif (failed := self.failed_report) is not None:
            lines = [
                f"invalid: {source} failed the {failed.stage} stage against scene "
                f"'{self.scene}' with {len(failed.failures)} failure(s):"
            ]
            lines += [f"  {_located(failure)}" for failure in failed.failures]
        else:  # no stage failed, yet not ok: physics was asked for and did not run
            lines = [f"invalid: {source} against scene '{self.scene}': {self.summary()}"]
        return "\n".join(lines + self._warning_lines())

    def describe_json(self) -> dict[str, Any]:
        """The verdict for a program (``prompt2craft validate --json``, without ``file``).

        Keys: ``ok``, ``scene``, ``stages`` (names of the stages run), ``failed_stage``,
        ``parts`` (count or None), ``failures`` (``code``, ``message``, ``location``, ``stage``,
        ``details``), ``warnings`` (``stage``, ``message``), ``plan`` (paper JSON, or None when
        invalid), ``assembly``, ``measurements`` (physics, or None) and ``duration_s`` per stage.
        """
        physics = self._physics_report()
        return {
            "ok": self.ok,
            "scene": self.scene,
            "stages": self.stages,
            "failed_stage": self.failed_stage,
            "parts": len(self.plan) if self.plan is not None else None,
            "failures": [
                {
                    "code": failure.code,
                    "message": failure.message,
                    "location": failure.location,
                    "stage": report.stage,
                    "details": failure.details,
                }
                for report in self.reports
                for failure in report.failures
            ],
            "warnings": [
                {"stage": report.stage, "message": warning}
                for report in self.reports
                for warning in report.warnings
            ],
            "plan": json.loads(self.plan.to_json()) if self.plan is not None else None,
            "assembly": json.loads(self.assembly.to_json()) if self.assembly is not None else None,
            "measurements": physics.measurements if physics is not None else None,
            "duration_s": {report.stage: round(report.duration_s, 6) for report in self.reports},
        }

    def _physics_report(self) -> StageReport | None:
        return next((report for report in self.reports if report.stage == "physics"), None)

    def _warning_lines(self) -> list[str]:
        return [
            f"  warning ({report.stage}): {warning}"
            for report in self.reports
            for warning in report.warnings
        ]

    def __str__(self) -> str:
        lines = [self.summary()]
        report = self.failed_report
        if report is not None:
            lines += [f"  [{failure.code}] {failure.message}" for failure in report.failures]
        return "\n".join(lines + self._warning_lines())

    def __repr__(self) -> str:
        return (
            f"Verdict(ok={self.ok}, failed_stage={self.failed_stage!r}, codes={self.codes!r}, "
            f"stages={self.stages!r}, parts={len(self.plan) if self.plan is not None else None})"
        )

    def _repr_html_(self) -> str:
        rows = "".join(
            f"<tr><td>{report.stage}</td><td>{'ok' if report.ok else 'failed'}</td>"
            f"<td>{html.escape(', '.join(report.codes))}</td>"
            f"<td>{report.duration_s * 1000:.1f} ms</td></tr>"
            for report in self.reports
        )
        return (
            f"<b>Verdict</b>: {html.escape(self.summary())}"
            f"<table><tr><th>stage</th><th>result</th><th>codes</th><th>time</th></tr>{rows}"
            f"</table>"
        )


def _located(failure: Failure) -> str:
    """``[code] location: message``; the location only when the message does not start with it
    (messages usually do: they are LLM feedback)."""
    where = failure.location
    prefix = f"{where}: " if where and not failure.message.startswith(where) else ""
    return f"[{failure.code}] {prefix}{failure.message}"


def _counted(codes: list[str]) -> str:
    counts: dict[str, int] = {}
    for code in codes:
        counts[code] = counts.get(code, 0) + 1
    return ", ".join(code if n == 1 else f"{code} x{n}" for code, n in counts.items()) or "-"
