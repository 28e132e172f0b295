"""The paper's tables from a run log alone: Table I (success per class and strategy), Table II
(visual similarity, when the dataset has reference meshes) and Table III (failures per stage).

``report(RUN_DIR)`` reads ``run.jsonl`` and returns a ``Report`` of pandas DataFrames;
``Report.write(DIR)`` writes ``table1.csv``, ``table2.csv`` (only with references),
``table3.csv``, ``trials.csv``, ``costs.csv`` (cost and tokens per success), the plots
``success.png`` and ``failures.png``, ``report.md`` and ``report.html`` (one page to look at:
the tables, the plots and every trial with its input image and the render of its final craft;
see ``prompt2craft.evaluation.html_report``). Everything is sorted and floats have a fixed
format, so writing the report of the same log twice gives byte-identical files.

Trials with status ``error`` (an ``InternalError``: prompt2craft could not judge an answer) are
counted apart: they are in ``trials`` but in no table's numerator or denominator, and every
table says how many there were (``Report.internal_error_note``, also in each DataFrame's
``attrs["note"]`` and on top of each table in ``report.md``). Trials with status
``input_error`` (the row's image could not be read or decoded: no request was made) are kept
out of every table the same way; the notes list those rows and why.

A damaged log (a line that is not a record, other than a torn last line) is refused, naming the
line; ``report(RUN, skip_damaged=True)`` (``prompt2craft report RUN --skip-damaged``) reads
around the damaged lines and says so in the warnings; ``prompt2craft repair-log RUN`` mends it.

The package versions each session of the sweep recorded are in ``Report.versions`` and the
"Versions" section of ``report.md``; ``Report.warnings`` (on top of ``report.md``) says when a
run mixes versions (a resume after an upgrade) or when they are not those of
``requirements/lock.txt`` (a physics verdict can change with the engine).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from prompt2craft.errors import RunLogError
from prompt2craft.evaluation.runlog import latest, scan_log
from prompt2craft.evaluation.sweep import PAPER_STRATEGIES
from prompt2craft.model.reports import STAGES

if TYPE_CHECKING:
    import pandas
    import PIL.Image

"""The stages a failure is counted under (``llm``: truncated answers and provider errors)."""

FLOAT_FORMAT = "%.4f"
"""The format of every float in the CSV files."""

SIMILARITY_POINTS = 100_000
"""Surface samples per mesh for Table II (the paper's 100,000)."""

OVERALL_MEAN = "Overall (mean of classes)"
"""Table I's aggregate row as the paper computes it: the mean of the per-class success rates."""

OVERALL_POOLED = "Overall (pooled trials)"
"""Table I's second aggregate row: the success rate over all trials pooled (a class with more
trials weighs more); equal to ``OVERALL_MEAN`` when every class has as many trials."""

AVERAGE = "Average"
"""Table II's aggregate row (the paper's): the mean over classes of the per-class means."""


@dataclass
class Report:
    """The tables of one run (pandas DataFrames).

    Attributes:
        trials: One row per trial (pipeline, sample, draw): ok, status, attempts, failed stages.
        table1: Success rate (%) per category and pipeline, two aggregate rows and the
            increment over ``none`` in percentage points (``<name> +``), as in the paper; for
            a pipeline that repairs first, the share of trials whose craft came from a repair
            (``<name> repaired``). The aggregates: ``OVERALL_MEAN`` ("Overall (mean of
            classes)", the paper's "Overall": the mean of the per-class rates) and
            ``OVERALL_POOLED`` ("Overall (pooled trials)": all trials pooled); they differ when
            the classes have different numbers of trials. ``n`` columns: trials.
        table3: Failures per stage of the first attempt (shared by every pipeline) and of the
            last attempt of each re-prompting pipeline's failed trials.
        table2: Mean Chamfer, Hausdorff and F-score@0.1 per category of the successful crafts
            of the best pipeline against the dataset's reference meshes, and an ``Average``
            row (the paper's: the mean over classes); None without references.
        names: The pipelines, in the order of the tables' columns.
        notes: Lines for ``report.md`` (what was skipped and why).
        similarity_points: Surface samples per mesh used for Table II.
        internal_errors: Trials that ended in an internal error (status ``error``): excluded
            from every table.
        versions: The distinct package versions the run's sessions recorded, in order: each
            ``{"sessions": [1, 2], "packages": {"python": "3.11.7", "mujoco": ..., ...},
            "records": 96}`` (``None``: not installed; ``records``: the attempts, repairs and
            trials those sessions logged); one entry unless the run was resumed under other
            versions.
        warnings: What makes the tables harder to reproduce: sessions that judged trials with
            different versions, versions other than ``requirements/lock.txt``'s (on top of
            ``report.md``; the CLI prints them on stderr).
        costs: Per pipeline: its LLM calls, their cost (``cost_usd``) and tokens, and both per
            success; NaN where a call's cost or tokens are unknown (never counted as 0).
        records: The run log's records (``report.html`` shows each trial's attempts).
        repairs: The run's successful repair searches counted by edit kind
            (``pipeline.repair.repairs_by_kind``: a repair counts once per kind it used;
            ``drop_part``: the repairs that deleted a part); empty without repairs.
        critic: Per pipeline with a critic (``resample~silhouette``) and category: its passing
            trials the critic ran on (``n``), the share (%) where it kept a change, and the
            mean silhouette IoU against the photo before and after (``Average``: the mean over
            classes); None without critics. Table I shows whether success changed: a critic
            never makes a passing craft fail.
    """

    trials: pandas.DataFrame
    table1: pandas.DataFrame
    table3: pandas.DataFrame
    table2: pandas.DataFrame | None = None
    names: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    similarity_points: int = SIMILARITY_POINTS
    internal_errors: int = 0
    versions: list[dict[str, Any]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    costs: pandas.DataFrame | None = None
    records: list[dict[str, Any]] = field(default_factory=list, repr=False)
    repairs: dict[str, int] = field(default_factory=dict)
    critic: pandas.DataFrame | None = None

    def overall(self, pooled: bool = False) -> dict[str, float]:
        """Table I's aggregate success rate (%) per pipeline: the paper's mean of the per-class
        rates, or (``pooled``) the rate over all trials pooled."""
        label = OVERALL_POOLED if pooled else OVERALL_MEAN
        row = self.table1.set_index("category").loc[label]
        return {name: float(row[name]) for name in self.names}

    @property
    def internal_error_note(self) -> str | None:
        """The line every table carries when trials ended in an internal error (None if none)."""
        return internal_error_note(self.internal_errors, len(self.trials))

    def write(
        self, out: str | os.PathLike[str], *, renders: bool = True, html: bool = True
    ) -> dict[str, Path]:
        """Write the CSV files, the plots (``success.png``, ``failures.png``), ``report.md``
        and ``report.html`` into ``out`` (created); return the paths.

        Args:
            out: The report folder.
            renders: Draw each trial's final craft for ``report.html`` (cached in
                ``out/renders/`` by attempt key and reused; False: placeholders instead).
            html: Write ``report.html`` (with its renders).
        """
        from prompt2craft.evaluation.plots import png_bytes
        from prompt2craft.files import write_atomic, write_text_atomic

        target = Path(out)
        target.mkdir(parents=True, exist_ok=True)
        tables = {"table1": self.table1, "table3": self.table3, "trials": self.trials}
        if self.table2 is not None:
            tables["table2"] = self.table2
        if self.costs is not None:
            tables["costs"] = self.costs
        if self.critic is not None:
            tables["critic"] = self.critic
        written: dict[str, Path] = {}
        for name, frame in sorted(tables.items()):
            text = frame.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\n")
            written[f"{name}.csv"] = write_text_atomic(target / f"{name}.csv", text)
        images = {target / name: png_bytes(image) for name, image in self.plots().items()}
        write_atomic(images)
        written.update({path.name: path for path in images})
        written["report.md"] = write_text_atomic(target / "report.md", self.markdown())
        if html:
            from prompt2craft.evaluation.html_report import write_html

            written["report.html"] = write_html(self, target, renders=renders)
        return written

    def plots(self) -> dict[str, PIL.Image.Image]:
        """The charts of Table I (``success.png``) and Table III (``failures.png``), by file
        name (Pillow images, shown as they are in a notebook)."""
        from prompt2craft.evaluation.plots import failures_chart, success_chart

        return {
            "success.png": success_chart(self.table1, self.names),
            "failures.png": failures_chart(self.table3, self.names),
        }

    def markdown(self) -> str:
        """The report as Markdown: the tables and notes."""
        note = self.internal_error_note
        on_top = [f"> {note}", ""] if note else []
        parts = [
            "# Sweep report",
            "",
            *[line for warning in self.warnings for line in (f"> **Warning:** {warning}", "")],
            f"Pipelines: {', '.join(self.names)}. Trials: {len(self.trials)}.",
            "",
            "## Table I: success per class (%)",
            "",
            *on_top,
            "Increments (`+`) are percentage points over `none` (the paper's parentheses); "
            "`<pipeline> repaired`: the trials (%) whose passing craft came from a repair "
            f"search rather than directly from the LLM. `{OVERALL_MEAN}` is the paper's "
            f"Overall: the mean of the per-class rates; `{OVERALL_POOLED}`: the rate over all "
            "trials pooled (it differs when the classes have different numbers of trials).",
            "",
            _markdown_table(self.table1),
            "",
            *(
                [
                    "Successful repairs by edit kind (a repair counts once per kind it used; "
                    "`drop_part`: it deleted a part): "
                    + ", ".join(f"`{kind}` {count}" for kind, count in self.repairs.items())
                    + ".",
                    "",
                ]
                if self.repairs
                else []
            ),
            "![Success per class and strategy](success.png)",
            "",
            "## Table III: failures per stage",
            "",
            *on_top,
            "`first.*`: the first attempt (one per image and draw, shared by every pipeline); "
            "`<pipeline>.*`: the last attempt of that pipeline's failed trials (the paper's "
            "column is `resample`, after the 2nd re-prompt w/o feedback).",
            "",
            _markdown_table(self.table3),
            "",
            "![Failures per stage](failures.png)",
            "",
        ]
        if self.table2 is not None:
            parts += [
                "## Table II: visual similarity",
                "",
                *on_top,
                "Successful crafts of the best pipeline against the reference meshes; each mesh "
                "normalised independently (centred, longest bounding-box side 2); "
                f"{self.similarity_points} surface samples per mesh; F-score at 0.1; `iou`: "
                "the craft's silhouette IoU against the row's photo (no mesh needed; "
                "`docs/critic.md`; empty when the photo gives no object mask). "
                "`baseline *` "
                "(when the dataset gives part meshes): the mesh-fitting baseline's placed crafts. "
                f"`{AVERAGE}` (the paper's): the mean over classes.",
                "",
                _markdown_table(self.table2, digits=4),
                "",
            ]
        if self.critic is not None:
            parts += [
                "## Critic: likeness to the photo",
                "",
                CRITIC_NOTE,
                "",
                _markdown_table(self.critic, digits=3),
                "",
            ]
        if self.costs is not None:
            parts += [
                "## Cost and tokens per success",
                "",
                "Every LLM call of a pipeline's trials (the shared first attempts counted for "
                "each pipeline) over its successes; `unknown` where the backend did not report "
                "a call's cost or tokens (never counted as 0).",
                "",
                _costs_table(self.costs),
                "",
            ]
        if self.versions:
            parts += ["## Versions", "", _versions_table(self.versions), ""]
        if self.notes:
            parts += ["## Notes", "", *[f"- {note}" for note in self.notes], ""]
        return "\n".join(parts)


def report(
    run: str | os.PathLike[str],
    *,
    similarity: bool = True,
    similarity_points: int = SIMILARITY_POINTS,
    skip_damaged: bool = False,
) -> Report:
    """The tables of a run folder (or its ``run.jsonl``), from the log alone.

    Args:
        run: The run folder of a sweep.
        similarity: Compute Table II when the dataset has references (it samples meshes).
        similarity_points: Surface samples per mesh for Table II.
        skip_damaged: Read around damaged lines (a warning says how many and where) instead of
            refusing the log.

    Raises:
        RunLogError: no log, or a damaged one (unless ``skip_damaged``).
    """
    import pandas  # a dependency; imported here so that ``import prompt2craft`` stays light

    from prompt2craft.evaluation.runlog import damage_message
    from prompt2craft.pipeline.repair import repairs_by_kind

    scanned = scan_log(run)
    if scanned.damaged and not skip_damaged:
        raise RunLogError(damage_message(scanned))
    records = scanned.records
    if not records or records[0].get("type") != "sweep":
        raise RunLogError(f"{run}: the log does not start with a sweep record")
    header = records[0]
    names = _ordered(header["names"])
    attempts = {**latest(records, "attempt"), **latest(records, "repair")}
    attempts.update(latest(records, "critic"))  # a trial's craft after its critic's change
    trials = latest(records, "trial")
    rows = []
    for trial in trials.values():
        keys = trial["attempts"]
        first = attempts.get(keys[0]) if keys else None
        last = attempts.get(keys[-1]) if keys else None
        rows.append(
            {
                "name": trial["name"],
                "category": trial["category"],
                "sample": trial["sample"],
                "draw": trial["draw"],
                "ok": bool(trial["ok"]),
                "status": trial["status"],
                "source": trial.get("source", "llm") if trial["ok"] else "",
                "repairs": len(trial.get("repairs", ())),
                "attempts": len(keys),
                "first_key": keys[0] if keys else "",
                "last_key": keys[-1] if keys else "",
                "first_failed": _failed_stage(first),
                "last_failed": _failed_stage(last) if not trial["ok"] else "",
            }
        )
    columns = [
        "name",
        "category",
        "sample",
        "draw",
        "ok",
        "status",
        "source",
        "repairs",
        "attempts",
        "first_key",
        "last_key",
        "first_failed",
        "last_failed",
    ]
    frame = pandas.DataFrame(rows, columns=columns)
    order = {name: i for i, name in enumerate(names)}
    frame = frame.sort_values(
        ["category", "sample", "draw", "name"],
        key=lambda c: c.map(order) if c.name == "name" else c,
    ).reset_index(drop=True)
    notes = []
    errors = int((frame["status"] == "error").sum())
    note = internal_error_note(errors, len(frame))
    if note:
        notes.append(note)
    bad_rows = [t for t in trials.values() if t.get("status") == "input_error"]
    if bad_rows:
        notes.append(input_error_note(bad_rows, len(frame)))
    # an internal or input error is no success, no failure: in no numerator or denominator
    judged = frame[~frame["status"].isin(list(UNJUDGED))]
    expected = len(header["dataset"]["samples"]) * header["draws"] * len(names)
    if len(frame) < expected:
        notes.append(f"{expected - len(frame)} of {expected} trials have not finished yet")
    table2 = None
    samples = header["dataset"]["samples"]
    references = [s for s in samples if s.get("reference")]
    if references and similarity:
        table2 = _table2(judged, names, samples, attempts, similarity_points)
    elif references:
        notes.append("Table II skipped (similarity=False)")
    else:
        notes.append("Table II skipped: the dataset has no reference meshes")
    categories = sorted(frame["category"].unique())  # also those whose trials all errored
    table1 = _table1(judged, names, _repairing(trials.values()), categories)
    table3 = _table3(judged, names, categories)
    critic = _critic_table(judged, list(trials.values()), names)
    costs = _costs(list(trials.values()), names, attempts)
    for table in (table1, table2, table3):
        if table is not None and note:
            table.attrs["note"] = note
    versions = version_sets(records)
    if not versions:
        notes.append("the log records no package versions (no session record)")
    warnings = version_warnings(versions)
    if scanned.damaged:
        numbers = [number for number, _ in scanned.damaged]
        shown = ", ".join(map(str, numbers[:10])) + (", …" if len(numbers) > 10 else "")
        warnings.append(
            f"{len(numbers)} damaged line(s) of {scanned.path} skipped (lines {shown}): the "
            f"tables leave out whatever they held; `prompt2craft repair-log` mends the log"
        )
    return Report(
        trials=frame.drop(columns=["first_key", "last_key"]),
        table1=table1,
        table3=table3,
        table2=table2,
        names=names,
        notes=notes,
        similarity_points=similarity_points,
        internal_errors=errors,
        versions=versions,
        warnings=warnings,
        costs=costs,
        records=records,
        repairs=repairs_by_kind(records),
        critic=critic,
    )


UNJUDGED = ("error", "input_error")
"""Trial statuses counted in no table: an internal error, a row whose input cannot be used."""


def input_error_note(trials: list[dict[str, Any]], total: int) -> str:
    """The note listing the trials whose row could not be used (status ``input_error``)."""
    rows: dict[str, str] = {}
    for trial in trials:
        rows.setdefault(str(trial.get("sample")), str((trial.get("error") or {}).get("message")))
    listed = "; ".join(f"{sample}: {message}" for sample, message in list(rows.items())[:10])
    more = f"; and {len(rows) - 10} more rows" if len(rows) > 10 else ""
    return (
        f"{len(trials)} of {total} trials could not use their input (status input_error, "
        f"{len(rows)} rows: no request was made): not counted in any table's numerator or "
        f"denominator, like internal errors; fix the rows and run the same sweep again. "
        f"{listed}{more}"
    )


def internal_error_note(errors: int, trials: int) -> str | None:
    """``"3 of 48 trials ended in an internal error (…): not counted"``, or None for none."""
    if not errors:
        return None
    return (
        f"{errors} of {trials} trials ended in an internal error (prompt2craft's, not the "
        f"LLM's): not counted in any table; fix it and run the same sweep again to judge them"
    )


def version_sets(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The distinct ``packages`` of a log's ``session`` records, in order, each with the
    (1-based) sessions that recorded it and how many records (attempts, repairs, trials) those
    sessions logged: ``[{"sessions": [1, 2], "packages": {...}, "records": 96}]``."""
    found: list[dict[str, Any]] = []
    current: dict[str, Any] | None = None
    number = 0
    for record in records:
        kind = record.get("type")
        if kind != "session":
            if current is not None and kind in ("attempt", "repair", "trial"):
                current["records"] += 1
            continue
        number += 1
        recorded = dict(record.get("packages") or {})
        packages = {
            str(name): None if recorded[name] in (None, "not installed") else str(recorded[name])
            for name in sorted(recorded, key=_package_order)
        }
        current = next((entry for entry in found if entry["packages"] == packages), None)
        if current is None:
            current = {"sessions": [], "packages": packages, "records": 0}
            found.append(current)
        current["sessions"].append(number)
    return found


def version_warnings(sets: list[dict[str, Any]], lock: dict[str, str] | None = None) -> list[str]:
    """Warnings about the version sets of a run (``version_sets``) whose sessions logged
    something (a resume that had nothing left to do judged nothing): more than one (the run
    mixes versions), or versions other than ``lock`` (default: the ones
    ``requirements/lock.txt`` pins, shipped as ``prompt2craft/data/lock.toml``)."""
    from prompt2craft.versions import differences, locked

    warnings = []
    judged = [entry for entry in sets if entry.get("records", 1)]
    if len(judged) > 1:
        names = {name for entry in judged for name in entry["packages"]}
        changed = sorted(n for n in names if len({e["packages"].get(n) for e in judged}) > 1)
        detail = "; ".join(
            f"{name} "
            + ", ".join(
                f"{entry['packages'].get(name) or 'not installed'} in "
                f"{_sessions(entry['sessions'])}"
                for entry in judged
            )
            for name in changed
        )
        warnings.append(
            f"this run mixes package versions ({detail}): its trials were judged by different "
            f"engines, so its tables compare verdicts of one version with another's; run the "
            f"sweep again in a new folder to get tables of one set of versions"
        )
    lock = locked() if lock is None else lock
    if judged and lock:
        differ: dict[str, set[str]] = {}
        for entry in judged:
            for name, (mine, _) in differences(entry["packages"], lock).items():
                differ.setdefault(name, set()).add(mine or "not installed")
        if differ:
            detail = ", ".join(
                f"{name} {' and '.join(sorted(found))} (lock {lock[name]})"
                for name, found in sorted(differ.items())
            )
            warnings.append(
                f"the run's versions are not those of requirements/lock.txt: {detail}; the "
                f"tables may not reproduce with the lock (docs/dependencies.md)"
            )
    return warnings


def _package_order(name: str) -> tuple[int, str]:
    """Python, then ``prompt2craft.versions.PACKAGES`` in their order, then the others."""
    from prompt2craft.versions import PACKAGES

    order = ["python", *PACKAGES]
    return (order.index(name), "") if name in order else (len(order), name)


def _sessions(numbers: list[int]) -> str:
    return ("session " if len(numbers) == 1 else "sessions ") + ", ".join(map(str, numbers))


def write_report(
    run: str | os.PathLike[str], out: str | os.PathLike[str] | None = None, **options: Any
) -> Report:
    """``report(run)`` written to ``out`` (default: ``default_report_folder(run)``); a
    ``renders`` option goes to ``Report.write``."""
    renders = bool(options.pop("renders", True))
    result = report(run, **options)
    result.write(Path(out) if out is not None else default_report_folder(run), renders=renders)
    return result


def default_report_folder(run: str | os.PathLike[str]) -> Path:
    """Where a run's report goes by default: ``RUN_DIR/report``."""
    run_dir = Path(run)
    return (run_dir.parent if run_dir.suffix == ".jsonl" else run_dir) / "report"


def _ordered(names: list[str]) -> list[str]:
    paper = [n for n in PAPER_STRATEGIES if n in names]
    return paper + [n for n in names if n not in paper]


def _failed_stage(attempt: dict[str, Any] | None) -> str:
    if attempt is None:
        return ""
    if "error" in attempt:
        return "llm"
    verdict = attempt.get("verdict") or {}
    return "" if verdict.get("ok") else str(verdict.get("failed_stage") or "")


def _repairing(trials: Any) -> set[str]:
    """The pipelines whose strategy repairs first (their trials list repair searches)."""
    return {trial["name"] for trial in trials if "repairs" in trial}


def _table1(
    frame: pandas.DataFrame,
    names: list[str],
    repairing: set[str],
    categories: list[str] | None = None,
) -> pandas.DataFrame:
    import pandas

    categories = sorted(frame["category"].unique()) if categories is None else categories
    rows = []
    for category in [*categories, OVERALL_POOLED]:
        part = frame if category == OVERALL_POOLED else frame[frame["category"] == category]
        row: dict[str, Any] = {"category": category}
        for name in names:
            trials = part[part["name"] == name]
            row[f"{name} n"] = len(trials)
            row[name] = 100.0 * trials["ok"].mean() if len(trials) else float("nan")
            if name in repairing:
                by_repair = trials["source"] == "repair"
                row[f"{name} repaired"] = 100.0 * by_repair.mean() if len(trials) else float("nan")
        rows.append(row)
    # The paper's "Overall": the mean of the per-class rates (each class weighs the same, however
    # many trials it has); a class without trials for a pipeline (NaN) is left out of its mean.
    per_class = rows[: len(categories)]
    mean: dict[str, Any] = {"category": OVERALL_MEAN}
    for name in names:
        mean[f"{name} n"] = rows[-1][f"{name} n"]
        mean[name] = _mean_of([row[name] for row in per_class])
        if name in repairing:
            mean[f"{name} repaired"] = _mean_of([row[f"{name} repaired"] for row in per_class])
    rows.insert(len(categories), mean)
    if "none" in names:
        for row in rows:
            for name in names:
                if name != "none":
                    row[f"{name} +"] = row[name] - row["none"]
    columns = ["category"]
    for name in names:
        columns += [name] + ([f"{name} +"] if "none" in names and name != "none" else [])
        columns += [f"{name} repaired"] if name in repairing else []
    columns += [f"{name} n" for name in names]
    return pandas.DataFrame(rows, columns=columns)


def _mean_of(values: list[float]) -> float:
    """The mean of the values that are not NaN (NaN when none is)."""
    known = [float(value) for value in values if value == value]
    return sum(known) / len(known) if known else float("nan")


def _costs(
    trials: list[dict[str, Any]], names: list[str], attempts: dict[str, dict[str, Any]]
) -> pandas.DataFrame:
    """Cost and tokens per success of each pipeline: the LLM calls of its trials (each counted
    once per pipeline, the shared first attempts included: every pipeline needs them) over its
    successes. A call whose cost (``response.cost_usd``) or token count (``response.usage``) is
    not known makes the pipeline's total unknown (NaN), never 0."""
    import pandas

    rows = []
    for name in names:
        mine = [t for t in trials if t["name"] == name and t.get("status") not in UNJUDGED]
        keys = sorted({key for t in mine for key in t.get("attempts", ()) if key in attempts})
        calls = [attempts[key] for key in keys if attempts[key].get("type", "attempt") == "attempt"]
        costs = [_call_cost(call) for call in calls]
        tokens = [_call_tokens(call) for call in calls]
        successes = sum(bool(t["ok"]) for t in mine)
        unknown_cost = sum(cost is None for cost in costs)
        unknown_tokens = sum(count is None for count in tokens)
        cost = float("nan") if unknown_cost else float(sum(c or 0.0 for c in costs))
        used = float("nan") if unknown_tokens else float(sum(t or 0 for t in tokens))
        rows.append(
            {
                "pipeline": name,
                "successes": successes,
                "calls": len(calls),
                "cost_usd": cost,
                "cost per success": cost / successes if successes else float("nan"),
                "tokens": used,
                "tokens per success": used / successes if successes else float("nan"),
                "calls of unknown cost": unknown_cost,
                "calls of unknown tokens": unknown_tokens,
            }
        )
    columns = [
        "pipeline",
        "successes",
        "calls",
        "cost_usd",
        "cost per success",
        "tokens",
        "tokens per success",
        "calls of unknown cost",
        "calls of unknown tokens",
    ]
    return pandas.DataFrame(rows, columns=columns)


def _call_cost(call: dict[str, Any]) -> float | None:
    cost = (call.get("response") or {}).get("cost_usd")
    return float(cost) if isinstance(cost, (int, float)) and not isinstance(cost, bool) else None


def _call_tokens(call: dict[str, Any]) -> int | None:
    usage = (call.get("response") or {}).get("usage") or {}
    total = usage.get("total_tokens")
    if isinstance(total, int) and not isinstance(total, bool):
        return total
    parts = [usage.get("prompt_tokens"), usage.get("completion_tokens")]
    if all(isinstance(p, int) and not isinstance(p, bool) for p in parts):
        return int(sum(parts))  # type: ignore[arg-type]
    return None


def _table3(
    frame: pandas.DataFrame, names: list[str], categories: list[str] | None = None
) -> pandas.DataFrame:
    import pandas

    first = frame.drop_duplicates("first_key")
    categories = sorted(frame["category"].unique()) if categories is None else categories
    reprompting = [n for n in names if n != "none"]
    rows = []
    for category in [*categories, "total"]:
        row: dict[str, Any] = {"category": category}
        part = first if category == "total" else first[first["category"] == category]
        for stage in STAGES:
            row[f"first.{stage}"] = int((part["first_failed"] == stage).sum())
        for name in reprompting:
            trials = frame[frame["name"] == name]
            if category != "total":
                trials = trials[trials["category"] == category]
            for stage in STAGES:
                row[f"{name}.{stage}"] = int((trials["last_failed"] == stage).sum())
        rows.append(row)
    columns = ["category", *[f"first.{s}" for s in STAGES]]
    columns += [f"{n}.{s}" for n in reprompting for s in STAGES]
    return pandas.DataFrame(rows, columns=columns)


CRITIC_NOTE = (
    "The passing trials of each pipeline with a critic: `n` the trials it ran on, `kept %` "
    "those where it kept a change (a change passes every stage and raises the IoU), `IoU "
    "before` / `IoU after` the mean silhouette IoU of the craft against the photo's object "
    "mask before and after its rounds (`docs/critic.md`; trials whose photo gave no mask are "
    "left out of the means). `Average`: the mean over classes."
)


def _critic_table(
    judged: pandas.DataFrame, trials: list[dict[str, Any]], names: list[str]
) -> pandas.DataFrame | None:
    """The ``critic`` table of ``Report`` (None when no trial ran a critic)."""
    import pandas

    counted = set(zip(judged["name"], judged["sample"], judged["draw"], strict=True))
    rows = [
        {
            "pipeline": trial["name"],
            "category": trial["category"],
            "kept": 100.0 * bool(trial["critic"]["kept"]),
            "iou_before": trial["critic"]["iou_before"],
            "iou_after": trial["critic"]["iou_after"],
        }
        for trial in trials
        if trial.get("critic") and (trial["name"], trial["sample"], trial["draw"]) in counted
    ]
    if not rows:
        return None
    data = pandas.DataFrame(rows)
    order = {name: i for i, name in enumerate(names)}
    data["iou_before"] = pandas.to_numeric(data["iou_before"], errors="coerce")
    data["iou_after"] = pandas.to_numeric(data["iou_after"], errors="coerce")
    table = (
        data.groupby(["pipeline", "category"], sort=True)
        .agg(
            n=("kept", "size"),
            **{"kept %": ("kept", "mean")},
            **{"IoU before": ("iou_before", "mean"), "IoU after": ("iou_after", "mean")},
        )
        .reset_index()
    )
    averages = []
    for pipeline, group in table.groupby("pipeline", sort=False):
        averages.append(
            {
                "pipeline": pipeline,
                "category": AVERAGE,
                "n": int(group["n"].sum()),
                "kept %": _mean_of(list(group["kept %"])),
                "IoU before": _mean_of(list(group["IoU before"])),
                "IoU after": _mean_of(list(group["IoU after"])),
            }
        )
    table = pandas.concat([table, pandas.DataFrame(averages)], ignore_index=True)
    table["_order"] = table["pipeline"].map(order)
    table["_average"] = table["category"] == AVERAGE
    table = table.sort_values(["_order", "_average", "category"]).drop(
        columns=["_order", "_average"]
    )
    table = table.reset_index(drop=True)
    table.attrs["about"] = CRITIC_NOTE  # what report.html says above it
    return table


def _table2(
    frame: pandas.DataFrame,
    names: list[str],
    samples: list[dict[str, Any]],
    attempts: dict[str, dict[str, Any]],
    points: int,
) -> pandas.DataFrame:
    """Mean similarity per category of the best pipeline's successful crafts, and (for samples
    with ``parts``) of the mesh-fitting baseline's placed crafts, against the references."""
    from prompt2craft.evaluation.dataset import reference_options
    from prompt2craft.evaluation.metrics import craft_similarity
    from prompt2craft.model.verdict import Verdict

    references = {s["id"]: s["reference"] for s in samples if s.get("reference")}
    rates = {n: frame[frame["name"] == n]["ok"].mean() for n in names}
    best = max(names, key=lambda n: (rates[n], -names.index(n)))
    chosen = frame[(frame["name"] == best) & frame["ok"] & frame["sample"].isin(references)]
    metrics = ["chamfer", "hausdorff", "fscore", "iou"]
    images = {s["id"]: s.get("image") for s in samples}
    ours = []
    for row in chosen.itertuples():
        record = attempts.get(row.last_key)
        if record is None:
            continue
        verdict = Verdict.model_validate(record["verdict"])
        if verdict.assembly is None:
            continue
        result = craft_similarity(
            verdict.assembly,
            references[row.sample],
            n_points=points,
            **reference_options(next(s for s in samples if s["id"] == row.sample)),
        )
        found = {m: getattr(result, m) for m in metrics[:3]}
        iou = _iou_of(verdict.assembly, images.get(row.sample))
        ours.append({"category": row.category, **found, "iou": iou})
    table = _mean_by_category(ours, metrics)
    table.insert(1, "pipeline", best)
    with_parts = [s for s in samples if s.get("reference") and s.get("parts")]
    if with_parts:
        from prompt2craft.evaluation.baseline import baseline

        theirs = []
        for sample in sorted(with_parts, key=lambda s: str(s["id"])):
            made = baseline(sample["parts"], category=sample["category"], judge=True)
            if made.verdict is None or made.verdict.assembly is None:
                continue  # the baseline's plan could not be placed: no craft to compare
            result = craft_similarity(
                made.verdict.assembly,
                sample["reference"],
                n_points=points,
                **reference_options(sample),
            )
            theirs.append(
                {
                    "category": sample["category"],
                    **{m: getattr(result, m) for m in metrics[:3]},
                    "iou": _iou_of(made.verdict.assembly, sample.get("image")),
                }
            )
        other = _mean_by_category(theirs, metrics)
        other.columns = ["category", *[f"baseline {c}" for c in other.columns[1:]]]
        table = table.merge(other, on="category", how="outer", sort=True)
        table["pipeline"] = table["pipeline"].fillna(best)
        for column in ("n", "baseline n"):
            table[column] = table[column].fillna(0).astype(int)
    table = _with_average(table.reset_index(drop=True), best)
    table["normalization"] = "longest_side_2"
    return table.reset_index(drop=True)


def _iou_of(assembly: Any, image: Any) -> float:
    """The craft's silhouette IoU against its row's photo (``image_similarity``), NaN when the
    photo cannot be read any more or gives no object mask."""
    from prompt2craft.errors import ConfigurationError, ImageError
    from prompt2craft.pipeline.image_similarity import image_similarity

    if not image:
        return float("nan")
    try:
        iou = image_similarity(assembly, image).iou
    except (ImageError, ConfigurationError, OSError):
        return float("nan")
    return float("nan") if iou is None else float(iou)


def _with_average(table: pandas.DataFrame, best: str) -> pandas.DataFrame:
    """Table II with the paper's ``Average`` row below the classes: each metric's mean over the
    classes that have a value (every class weighs the same), ``n`` columns summed."""
    import pandas

    if table.empty:
        return table
    average: dict[str, Any] = {"category": AVERAGE, "pipeline": best}
    for column in table.columns:
        if column in ("category", "pipeline"):
            continue
        if column == "n" or column.endswith(" n"):
            average[column] = int(table[column].sum())
        else:
            average[column] = _mean_of(list(table[column]))
    return pandas.concat([table, pandas.DataFrame([average])], ignore_index=True)


def _mean_by_category(values: list[dict[str, Any]], metrics: list[str]) -> pandas.DataFrame:
    import pandas

    data = pandas.DataFrame(values, columns=["category", *metrics])
    table = data.groupby("category", sort=True).agg(
        n=("chamfer", "size"), **{m: (m, "mean") for m in metrics}
    )
    return table.reset_index()


def _costs_table(costs: pandas.DataFrame) -> str:
    from prompt2craft.evaluation.html_report import cost_cells

    heads, rows = cost_cells(costs)
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    lines += ["| " + " | ".join(cells) + " |" for cells in rows]
    return "\n".join(lines)


def _versions_table(sets: list[dict[str, Any]]) -> str:
    """One row per package, one column per distinct set of versions (``_sessions`` heads it)."""
    names: list[str] = []
    for entry in sets:
        names += [n for n in entry["packages"] if n not in names]
    heads = ["version"] if len(sets) == 1 else [_sessions(e["sessions"]) for e in sets]
    lines = ["| package | " + " | ".join(heads) + " |", "|---|" + "---|" * len(heads)]
    for name in names:
        cells = [str(entry["packages"].get(name) or "not installed") for entry in sets]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _markdown_table(frame: pandas.DataFrame, digits: int = 1) -> str:
    columns = list(frame.columns)
    lines = [
        "| " + " | ".join(str(c) for c in columns) + " |",
        "|" + "|".join("---" for _ in columns) + "|",
    ]
    for values in frame.itertuples(index=False):
        cells = []
        for value in values:
            if isinstance(value, float):
                cells.append("" if value != value else f"{value:.{digits}f}")
            else:
                cells.append(str(value))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
