"""``report.html``: a run's report to read by looking, written beside ``report.md``.

One page, no network (no CDN, no external font, no remote image; a Content-Security-Policy
forbids any fetch): the tables (I, II when present, III, cost per success), the plots the report
already writes (``success.png``, ``failures.png``) and one row per trial with its input image
(a thumbnail in ``thumbnails/``), the render of its final craft (``renders/``), the verdict and
failure codes of every attempt, the feedback text sent to the LLM, the LLM's answer and the
repair edits. A few lines of inline JavaScript filter the rows by class, strategy and result.

Every string that comes from the log (LLM answers, feedback, codes, names) is untrusted: it is
escaped with ``html.escape`` wherever it goes, never inserted raw. Every file is written with
``prompt2craft.files.write_atomic`` (never through a symbolic link).

Renders are slow-ish (a fraction of a second each), so they are cached in ``renders/`` under a
name derived from the attempt key (the key names the answer, so the same key is the same craft)
and reused when the report is written again; ``renders=False`` skips them (placeholders).
A render that fails becomes a placeholder that says why; it never stops the report.
"""

from __future__ import annotations

import base64
import hashlib
import html
import io
import os
import re
import stat
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from prompt2craft.evaluation.runlog import latest

if TYPE_CHECKING:
    import pandas


RENDER_SIZE = (320, 240)
"""Width and height (pixels) of each craft render."""

THUMBNAIL_SIDE = 200
"""Longest side (pixels) of each input image's thumbnail."""

MAX_INPUT_IMAGE_BYTES = 64 * 1024 * 1024
"""Largest input image read for a thumbnail (a larger one gets a placeholder)."""

MAX_SHOWN_CHARS = 20_000
"""An answer or feedback text longer than this is cut (the log keeps all of it)."""

RENDERS = "renders"
THUMBNAILS = "thumbnails"

Renderer = Callable[[dict[str, Any]], bytes]
"""Draws an assembly (its logged JSON) to PNG bytes."""


def write_html(
    result: Any,  # a report.Report (not imported: report imports this module)
    folder: str | os.PathLike[str],
    *,
    renders: bool = True,
    renderer: Renderer | None = None,
) -> Path:
    """Write ``report.html`` (and its thumbnails and renders) into ``folder``, which holds the
    plots already; return its path."""
    from prompt2craft.files import write_text_atomic

    target = Path(folder)
    text = page(result, target, renders=renders, renderer=renderer)
    return write_text_atomic(target / "report.html", text)


def page(
    result: Any,  # a report.Report (not imported: report imports this module)
    folder: Path,
    *,
    renders: bool = True,
    renderer: Renderer | None = None,
) -> str:
    """The HTML of the report page; thumbnails and renders are written under ``folder``."""
    records = result.records
    header = records[0] if records and records[0].get("type") == "sweep" else {}
    samples = {str(s.get("id")): s for s in (header.get("dataset") or {}).get("samples", [])}
    source = (header.get("dataset") or {}).get("source")
    base = Path(str(source)).parent if source else None
    attempts = {**latest(records, "attempt"), **latest(records, "repair")}
    order = {name: i for i, name in enumerate(result.names)}
    trials = sorted(
        latest(records, "trial").values(),
        key=lambda t: (
            str(t.get("category")),
            str(t.get("sample")),
            int(t.get("draw") or 0),
            order.get(str(t.get("name")), len(order)),
            str(t.get("name")),
        ),
    )
    images = _Thumbnails(folder, samples, base)
    drawn = _Renders(folder, enabled=renders, renderer=renderer)
    rows = [_trial_row(trial, attempts, images, drawn) for trial in trials]
    categories = sorted({str(t.get("category")) for t in trials})
    strategies = [n for n in result.names if any(t.get("name") == n for t in trials)]
    sections = [
        "<h1>Sweep report</h1>",
        *[f'<p class="warning"><b>Warning:</b> {_e(w)}</p>' for w in result.warnings],
        f"<p>Pipelines: {_e(', '.join(result.names))}. Trials: {len(result.trials)}.</p>",
        _note(result),
        "<h2>Table I: success per class (%)</h2>",
        "<p>Increments (<code>+</code>) are percentage points over <code>none</code>. "
        "<b>Overall (mean of classes)</b> is the paper's Overall (the mean of the per-class "
        "rates); <b>Overall (pooled trials)</b> pools every trial.</p>",
        _table(result.table1),
        _figure("success.png", "Success per class and strategy", folder),
    ]
    if result.table2 is not None:
        sections += [
            "<h2>Table II: visual similarity</h2>",
            "<p>Successful crafts of the best pipeline against the reference meshes; "
            "<b>Average</b> (the paper's): the mean over classes.</p>",
            _table(result.table2, digits=4),
        ]
    sections += [
        "<h2>Table III: failures per stage</h2>",
        _table(result.table3),
        _figure("failures.png", "Failures per stage", folder),
    ]
    if result.critic is not None:
        sections += [
            "<h2>Critic: likeness to the photo</h2>",
            f"<p>{_e(result.critic.attrs.get('about', ''))}</p>",
            _table(result.critic, digits=3),
        ]
    if result.costs is not None:
        sections += ["<h2>Cost and tokens per success</h2>", _costs(result.costs)]
    if result.notes:
        sections += ["<h2>Notes</h2>", "<ul>", *[f"<li>{_e(n)}</li>" for n in result.notes]]
        sections += ["</ul>"]
    sections += [
        "<h2>Trials</h2>",
        _filters(categories, strategies),
        '<table class="trials" id="trials"><thead><tr><th>class</th><th>strategy</th>'
        "<th>input image</th><th>final craft</th><th>result</th><th>attempts</th>"
        "<th>repairs</th></tr></thead><tbody>",
        *rows,
        "</tbody></table>",
    ]
    return _DOCUMENT.format(body="\n".join(s for s in sections if s), script=_SCRIPT)


def _e(value: Any) -> str:
    """Any value as escaped HTML text (quotes too: safe in attributes)."""
    return html.escape(str(value), quote=True)


def _note(result: Any) -> str:
    note = result.internal_error_note
    return f'<p class="note">{_e(note)}</p>' if note else ""


def _figure(name: str, caption: str, folder: Path) -> str:
    if not _regular(folder / name):
        return f'<p class="placeholder">{_e(name)} is missing</p>'
    return (
        f'<figure><img src="{_e(name)}" alt="{_e(caption)}" width="900" height="500">'
        f"<figcaption>{_e(caption)}</figcaption></figure>"
    )


def _cell(value: Any, digits: int) -> str:
    if isinstance(value, float):
        return "" if value != value else f"{value:.{digits}f}"
    return str(value)


def _table(frame: pandas.DataFrame, digits: int = 1) -> str:
    heads = "".join(f"<th>{_e(c)}</th>" for c in frame.columns)
    body = []
    for values in frame.itertuples(index=False):
        first = str(values[0])
        aggregate = ' class="aggregate"' if first.lower().startswith(("overall", "average")) else ""
        cells = "".join(f"<td>{_e(_cell(v, digits))}</td>" for v in values)
        body.append(f"<tr{aggregate}>{cells}</tr>")
    return (
        f'<div class="scroll"><table class="data"><thead><tr>{heads}</tr></thead><tbody>'
        + "".join(body)
        + "</tbody></table></div>"
    )


def cost_cells(costs: pandas.DataFrame) -> tuple[list[str], list[list[str]]]:
    """The cost table's heads and cells, as report.md and report.html show them: ``unknown``
    where a call's cost or tokens were not reported (never 0), ``n/a`` without a success."""
    heads = ["pipeline", "successes", "calls", "cost (USD)", "cost per success (USD)"]
    heads += ["tokens", "tokens per success"]

    def shown(value: float, known: bool, digits: int) -> str:
        if not known:
            return "unknown"
        return "n/a (no success)" if value != value else f"{value:.{digits}f}"

    rows = []
    for row in costs.to_dict("records"):
        cost_known = not row["calls of unknown cost"]
        tokens_known = not row["calls of unknown tokens"]
        rows.append([
            str(row["pipeline"]),
            str(row["successes"]),
            str(row["calls"]),
            shown(row["cost_usd"], cost_known, 4),
            shown(row["cost per success"], cost_known, 4),
            shown(row["tokens"], tokens_known, 0),
            shown(row["tokens per success"], tokens_known, 0),
        ])  # fmt: skip
    return heads, rows


def _costs(costs: pandas.DataFrame) -> str:
    heads, rows = cost_cells(costs)
    body = ["<tr>" + "".join(f"<td>{_e(c)}</td>" for c in cells) + "</tr>" for cells in rows]
    return (
        '<table class="data"><thead><tr>'
        + "".join(f"<th>{_e(h)}</th>" for h in heads)
        + "</tr></thead><tbody>"
        + "".join(body)
        + "</tbody></table>"
    )


def _filters(categories: list[str], strategies: list[str]) -> str:
    def select(ident: str, label: str, values: list[tuple[str, str]]) -> str:
        options = "".join(f'<option value="{_e(v)}">{_e(t)}</option>' for v, t in values)
        return (
            f'<label>{_e(label)} <select id="{ident}"><option value="">all</option>'
            f"{options}</select></label>"
        )

    results = [("ok", "passed"), ("failed", "failed"), ("error", "internal error"),
               ("input_error", "bad input row")]  # fmt: skip
    return (
        '<form class="filters">'
        + select("filter-category", "class", [(c, c) for c in categories])
        + select("filter-strategy", "strategy", [(s, s) for s in strategies])
        + select("filter-result", "result", results)
        + ' <span id="shown"></span></form>'
    )


def _result_of(trial: dict[str, Any]) -> str:
    status = str(trial.get("status") or "")
    if status in ("error", "input_error"):
        return status
    return "ok" if trial.get("ok") else "failed"


def _trial_row(
    trial: dict[str, Any],
    attempts: dict[str, dict[str, Any]],
    images: _Thumbnails,
    drawn: _Renders,
) -> str:
    keys = [str(k) for k in trial.get("attempts") or []]
    result = _result_of(trial)
    category, name = str(trial.get("category")), str(trial.get("name"))
    final = attempts.get(keys[-1]) if keys else None
    craft = drawn.cell(keys[-1] if keys else "", final, result)
    source = str(trial.get("source") or "llm")
    verdict_text = {
        "ok": "passed" + (" (craft from a repair)" if source == "repair" else ""),
        "failed": "failed",
        "error": "internal error (not counted)",
        "input_error": "bad input row (not counted)",
    }[result]
    error = trial.get("error")
    if isinstance(error, dict) and error.get("message"):
        verdict_text += f": {error.get('message')}"
    steps = [attempts.get(k) for k in keys]
    llm_steps = [s for s in steps if s is not None and s.get("type", "attempt") == "attempt"]
    missing = sum(s is None for s in steps)
    attempt_html = "".join(_attempt(s) for s in llm_steps)
    if missing:
        attempt_html += f'<p class="placeholder">{missing} record(s) missing from the log</p>'
    repairs = [attempts.get(str(k)) for k in trial.get("repairs") or []]
    repair_html = "".join(_repair(r) for r in repairs if r is not None) or (
        "<span class='muted'>none</span>" if "repairs" in trial else "<span class='muted'>—</span>"
    )
    return (
        f'<tr class="trial" data-category="{_e(category)}" data-strategy="{_e(name)}" '
        f'data-result="{_e(result)}">'
        f"<td>{_e(category)}<br><span class='muted'>sample {_e(trial.get('sample'))}, "
        f"draw {_e(trial.get('draw'))}</span></td>"
        f"<td>{_e(name)}</td>"
        f"<td>{images.cell(str(trial.get('sample')))}</td>"
        f"<td>{craft}</td>"
        f'<td class="result {_e(result)}">{_e(verdict_text)}</td>'
        f"<td>{attempt_html}</td>"
        f"<td>{repair_html}</td>"
        "</tr>"
    )


def _codes(verdict: dict[str, Any]) -> list[str]:
    codes = []
    for report in verdict.get("reports") or []:
        for failure in (report or {}).get("failures") or []:
            codes.append(str((failure or {}).get("code")))
    return codes


def _failures(verdict: dict[str, Any]) -> list[str]:
    lines = []
    for report in verdict.get("reports") or []:
        for failure in (report or {}).get("failures") or []:
            lines.append(f"{failure.get('code')}: {failure.get('message')}")
    return lines


def _text_of(message: dict[str, Any]) -> str:
    content = message.get("content")
    if isinstance(content, str):
        return content
    if isinstance(content, list):
        return "\n".join(
            str(part.get("text"))
            for part in content
            if isinstance(part, dict) and part.get("type") == "text"
        )
    return ""


def _shortened(text: str) -> str:
    if len(text) <= MAX_SHOWN_CHARS:
        return text
    return (
        text[:MAX_SHOWN_CHARS] + f"\n… ({len(text) - MAX_SHOWN_CHARS:,} more characters in the log)"
    )


def _details(summary: str, text: str) -> str:
    return f"<details><summary>{_e(summary)}</summary><pre>{_e(_shortened(text))}</pre></details>"


def _attempt(record: dict[str, Any]) -> str:
    index = record.get("index", 0)
    head = f"#{_e(index)}"
    if "error" in record:
        error = record.get("error") or {}
        line = f"LLM error: {error.get('type')}: {error.get('message')}"
        body = f'<span class="code">{_e(line)}</span>'
    elif "internal_error" in record:
        error = record.get("internal_error") or {}
        body = f'<span class="code">{_e("internal error: " + str(error.get("message")))}</span>'
    else:
        verdict = record.get("verdict") or {}
        if verdict.get("ok"):
            body = '<span class="ok">passed</span>'
        else:
            codes = _codes(verdict)
            stage = verdict.get("failed_stage") or "?"
            counted = {code: codes.count(code) for code in codes}  # in order, each once
            shown = ", ".join(c + (f" ×{n}" if n > 1 else "") for c, n in counted.items())
            shown = shown or "no code"
            body = f'<span class="failed">failed at {_e(stage)}</span>: '
            body += f'<span class="code">{_e(shown)}</span>'
            failures = _failures(verdict)
            if failures:
                body += _details("failures", "\n".join(failures))
    extra = ""
    messages = [m for m in record.get("messages") or [] if isinstance(m, dict)]
    if record.get("feedback_given") and messages:
        users = [m for m in messages if m.get("role") == "user"]
        if users:
            extra += _details("feedback sent to the LLM", _text_of(users[-1]))
    elif index:
        extra += '<div class="muted">re-prompt without feedback</div>'
    text = (record.get("response") or {}).get("text")
    if isinstance(text, str):
        extra += _details("the LLM's answer", text)
    return f'<div class="attempt"><b>{head}</b> {body}{extra}</div>'


def _repair(record: dict[str, Any]) -> str:
    found = record.get("repair") or {}
    edits = [str(e) for e in found.get("edits") or []]
    outcome = str(found.get("outcome") or ("repaired" if found.get("ok") else "not repaired"))
    items = "".join(f"<li>{_e(edit)}</li>" for edit in edits)
    return (
        f'<div class="repair"><span class="{"ok" if found.get("ok") else "failed"}">'
        f"{_e(outcome)}</span>" + (f"<ul>{items}</ul>" if items else "") + "</div>"
    )


def _placeholder(text: str) -> str:
    return f'<div class="placeholder">{_e(text)}</div>'


def _regular(path: Path) -> bool:
    """A regular file (not a symbolic link, folder or special file)."""
    try:
        return stat.S_ISREG(os.lstat(path).st_mode)
    except OSError:
        return False


def _safe_folder(folder: Path) -> str | None:
    """Create ``folder`` unless it exists as a real folder; the reason it cannot be used."""
    try:
        info = os.lstat(folder)
    except FileNotFoundError:
        try:
            folder.mkdir()
        except OSError as error:
            return f"cannot create {folder.name}/: {error.strerror or error}"
        return None
    except OSError as error:
        return f"cannot use {folder.name}/: {error.strerror or error}"
    if stat.S_ISLNK(info.st_mode):
        return f"{folder.name}/ is a symbolic link: nothing is written through one"
    if not stat.S_ISDIR(info.st_mode):
        return f"{folder.name} is not a folder"
    return None


def _file_name(key: str) -> str:
    """A file name for a log key: its safe characters and a digest (distinct keys, distinct
    names; no path separators or dots from the log)."""
    safe = re.sub(r"[^A-Za-z0-9_-]+", "_", key)[:80].strip("_") or "key"
    return f"{safe}-{hashlib.sha256(key.encode('utf-8')).hexdigest()[:12]}.png"


class _Thumbnails:
    """Each sample's input image as a small PNG in ``thumbnails/`` (once per sample)."""

    def __init__(self, folder: Path, samples: dict[str, dict[str, Any]], base: Path | None):
        self.folder = folder / THUMBNAILS
        self.samples = samples
        self.base = base
        self.done: dict[str, str] = {}
        self.problem: str | None = None
        self.checked = False

    def cell(self, sample: str) -> str:
        if sample not in self.done:
            self.done[sample] = self._make(sample)
        return self.done[sample]

    def _make(self, sample: str) -> str:
        from PIL import Image

        from prompt2craft.errors import ConfigurationError
        from prompt2craft.files import read_bounded, write_atomic

        found = self.samples.get(sample) or {}
        image = found.get("image")
        if not image:
            return _placeholder(f"no input image recorded for sample {sample}")
        path = Path(str(image))
        if not path.is_absolute() and self.base is not None:
            path = self.base / path
        try:
            data = read_bounded(path, MAX_INPUT_IMAGE_BYTES, "input image")
        except ConfigurationError as error:
            return _placeholder(f"input image not available: {error}")
        try:
            with Image.open(io.BytesIO(data)) as opened:
                picture = opened.convert("RGB")
            picture.thumbnail((THUMBNAIL_SIDE, THUMBNAIL_SIDE))
            buffer = io.BytesIO()
            picture.save(buffer, format="PNG")
        except Exception as error:  # a damaged or unsupported image: shown as a placeholder
            return _placeholder(f"input image {path.name} could not be read: {error}")
        png = buffer.getvalue()
        if not self.checked:
            self.problem, self.checked = _safe_folder(self.folder), True
        if self.problem is None:
            target = self.folder / _file_name(sample)
            try:
                write_atomic({target: png})
            except ConfigurationError as error:
                self.problem = str(error)
            else:
                width, height = picture.size
                return (
                    f'<img class="input" src="{THUMBNAILS}/{_e(target.name)}" '
                    f'width="{width}" height="{height}" alt="input image of sample {_e(sample)}">'
                )
        # the folder cannot be used: inline the thumbnail instead
        encoded = base64.b64encode(png).decode("ascii")
        return (
            f'<img class="input" src="data:image/png;base64,{encoded}" '
            f'alt="input image of sample {_e(sample)}">'
        )


def _render_assembly(assembly: dict[str, Any]) -> bytes:
    from prompt2craft.model.assembly import Assembly
    from prompt2craft.stages.physics.render import render_png

    width, height = RENDER_SIZE
    return render_png(Assembly.model_validate(assembly), width=width, height=height)


class _Renders:
    """The render of each final craft, cached in ``renders/`` by attempt key."""

    def __init__(self, folder: Path, *, enabled: bool, renderer: Renderer | None):
        self.folder = folder / RENDERS
        self.enabled = enabled
        self.renderer = renderer or _render_assembly
        self.done: dict[str, str] = {}
        self.broken: str | None = None  # a setup failure (no OpenGL): not retried per craft
        self.checked = False

    def cell(self, key: str, record: dict[str, Any] | None, result: str) -> str:
        if result == "error":
            return _placeholder("no craft: the trial ended in an internal error")
        if result == "input_error":
            return _placeholder("no craft: the row's input could not be used")
        if record is None:
            return _placeholder("no craft: the final attempt is missing from the log")
        if "error" in record:
            return _placeholder("no craft: the LLM call failed")
        assembly = (record.get("verdict") or {}).get("assembly")
        if not assembly:
            stage = (record.get("verdict") or {}).get("failed_stage") or "an early stage"
            return _placeholder(f"no craft: the final answer failed at {stage} (not placed)")
        if not self.enabled:
            return _placeholder("render skipped (--no-renders)")
        if key not in self.done:
            self.done[key] = self._make(key, assembly)
        return self.done[key]

    def _make(self, key: str, assembly: dict[str, Any]) -> str:
        from prompt2craft.errors import InternalError, RenderError
        from prompt2craft.files import write_atomic

        if not self.checked:
            self.broken, self.checked = _safe_folder(self.folder), True
        if self.broken is not None:
            return _placeholder(f"render failed: {self.broken}")
        target = self.folder / _file_name(key)
        width, height = RENDER_SIZE
        img = (
            f'<img class="craft" src="{RENDERS}/{_e(target.name)}" width="{width}" '
            f'height="{height}" alt="render of the final craft">'
        )
        if _regular(target):
            return img  # rendered by an earlier report of this run
        try:
            png = self.renderer(assembly)
            write_atomic({target: png})
        except RenderError as error:
            if not isinstance(error, InternalError):  # no OpenGL backend: the same for all
                self.broken = f"{type(error).__name__}: {error}"
            return _placeholder(f"render failed: {type(error).__name__}: {error}")
        except Exception as error:  # a render failure is a placeholder, never a crash
            return _placeholder(f"render failed: {type(error).__name__}: {error}")
        return img


_DOCUMENT = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; img-src 'self' file: \
data:; style-src 'unsafe-inline'; script-src 'unsafe-inline'">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>Sweep report</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 1.5em; color: #222; }}
table {{ border-collapse: collapse; }}
th, td {{ border: 1px solid #ccc; padding: 3px 6px; vertical-align: top; text-align: left; }}
table.data td {{ text-align: right; }}
table.data td:first-child {{ text-align: left; }}
tr.aggregate {{ font-weight: bold; background: #f3f3f3; }}
.scroll {{ overflow-x: auto; }}
.placeholder {{ display: inline-block; max-width: 300px; padding: 8px; border: 1px dashed #999;
  color: #555; background: #fafafa; font-size: 0.85em; }}
.muted {{ color: #777; font-size: 0.85em; }}
.ok {{ color: #0a7d32; }}
.failed, .error {{ color: #b3261e; }}
td.result.ok {{ background: #eaf6ee; }}
td.result.failed {{ background: #fbeaea; }}
td.result.error {{ background: #fff4d6; }}
.code {{ font-family: ui-monospace, monospace; font-size: 0.85em; }}
.attempt, .repair {{ margin-bottom: 4px; }}
pre {{ white-space: pre-wrap; max-width: 60em; max-height: 25em; overflow: auto;
  background: #f6f6f6; padding: 4px; }}
.filters {{ margin: 0.5em 0; }}
.filters label {{ margin-right: 1em; }}
p.warning {{ background: #fff4d6; padding: 4px; }}
</style>
</head>
<body>
{body}
<script>{script}</script>
</body>
</html>
"""

_SCRIPT = """
(function () {
  var ids = ["filter-category", "filter-strategy", "filter-result"];
  var keys = ["category", "strategy", "result"];
  function apply() {
    var wanted = ids.map(function (id) { return document.getElementById(id).value; });
    var rows = document.querySelectorAll("tr.trial"), shown = 0;
    rows.forEach(function (row) {
      var hide = keys.some(function (key, i) {
        return wanted[i] !== "" && row.dataset[key] !== wanted[i];
      });
      row.hidden = hide;
      if (!hide) { shown += 1; }
    });
    document.getElementById("shown").textContent = shown + " of " + rows.length + " trials";
  }
  ids.forEach(function (id) { document.getElementById(id).addEventListener("change", apply); });
  apply();
})();
"""
