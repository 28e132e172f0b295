"""``CraftResult``: every attempt of a run, the chosen craft, and how to save and view it."""

from __future__ import annotations

import base64
import hashlib
import html
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr

from prompt2craft.errors import ConfigurationError
from prompt2craft.files import read_bounded, write_atomic
from prompt2craft.model.exchange import LLMResponse
from prompt2craft.model.verdict import Verdict

if TYPE_CHECKING:
    import pandas
    import trimesh

    from prompt2craft.model.assembly import Assembly
    from prompt2craft.model.plan import CraftPlan

RESULT_FILE = "attempts.json"
"""The file of ``CraftResult.save`` that ``load`` reads back (the whole result)."""

MAX_RESULT_BYTES = 256 * 1024 * 1024
"""The largest ``attempts.json`` that ``CraftResult.load`` reads (bytes)."""


class Attempt(BaseModel):
    """One request to the LLM and what the stages decided about its answer.

    Attributes:
        sample: Which independent chain (best-of-N) it belongs to, 0..N-1.
        index: The request's index in its chain, 0 for the first attempt, +1 per re-prompt
            (``LLMRequest.attempt``, the run log's key); ``number`` counts from 1.
        feedback_given: True when the prompt carried the previous failure as feedback.
        messages: The chat messages sent (images shown as a digest, never secrets).
        response: The backend's answer: raw ``text``, ``finish_reason``, ``model``, ``usage``,
            ``latency_s`` (0 when cached), ``cost_usd``, ``cached``, ``retries``.
        judge_s: Wall time of the stages (s).
        verdict: What the stages decided.
        source: ``"llm"`` for the model's answer, ``"repair"`` for a plan ``repair`` made from
            the attempt before it (same prompt and response, no new request), ``"critic"`` for
            the craft of an accepted critic round (``CraftResult.critic``): it shares its
            ``sample`` and ``index`` with the passing attempt it improves, and its ``response``
            is that attempt's (an offline critic) or the critic's own request's (the ``llm``
            critic: counted in its ``CriticRound``, not here).
        edits: The repair's or the critic's edits, in words (empty for the model's own
            answers).
    """

    model_config = ConfigDict(frozen=True)

    sample: int
    index: int
    feedback_given: bool = False
    messages: list[dict[str, Any]] = Field(default_factory=list)
    response: LLMResponse
    judge_s: float = 0.0
    verdict: Verdict
    source: Literal["llm", "repair", "critic"] = "llm"
    edits: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """True when the answer passed every stage."""
        return self.verdict.ok

    @property
    def number(self) -> int:
        """The attempt's number in its chain, from 1 as people count (``index + 1``): what the
        CLI, ``to_pandas()``, ``chosen`` and the reports show."""
        return self.index + 1

    @property
    def answer(self) -> str:
        """The raw answer text (``response.text``)."""
        return self.response.text

    def line(self) -> str:
        """One line for a log: sample, attempt, verdict, timings."""
        cached = ", cached" if self.response.cached else ""
        if self.source == "critic":
            return (
                f"sample {self.sample} attempt {self.number} improved by a critic with "
                f"{len(self.edits)} edit(s): {self.verdict.summary()} "
                f"[stages {self.judge_s:.2f} s]"
            )
        if self.source == "repair":
            return (
                f"sample {self.sample} attempt {self.number} repaired with "
                f"{len(self.edits)} edit(s): {self.verdict.summary()} "
                f"[search {self.judge_s:.2f} s]"
            )
        return (
            f"sample {self.sample} attempt {self.number}"
            f"{' (feedback)' if self.feedback_given else ''}: {self.verdict.summary()} "
            f"[llm {self.response.latency_s:.2f} s{cached}, stages {self.judge_s:.2f} s]"
        )


CriticStop = Literal[
    "no_image",
    "no_mask",
    "no_score",
    "no_gain",
    "rejected",
    "max_candidates",
    "budget_s",
    "llm_error",
]
"""Why a critic round ended without its whole neighbourhood judged, or changed nothing:
``no_image`` (the run had no photo), ``no_mask`` (no object outline could be found in it),
``no_score`` (the passing craft's IoU could not be measured), ``no_gain`` (no candidate that
passed every stage raised the IoU), ``rejected`` (the critic's proposal failed a stage or did
not raise the IoU), ``max_candidates`` (the count bound: the same on every machine),
``budget_s`` (the wall-clock safety cap fired: the round depends on the machine's speed) and
``llm_error`` (the critic's request failed; the craft before it stands)."""


class CriticRound(BaseModel):
    """One round of a critic (``Pipeline(critic=...)``), run after a craft passed.

    A round proposes changes of the current craft, judges each by every stage and keeps the
    one with the highest silhouette IoU against the photo, only when it passes every stage and
    raises the IoU (by more than the critic's ``min_gain``); the loop stops after a round that
    changes nothing.

    Attributes:
        round: The round's number, from 1.
        critic: The critic's registered name (``silhouette.v1``, ``llm.v1``) or class name.
        iou_before: The current craft's IoU against the photo's object mask (0..1; None when
            it could not be measured).
        iou_after: The IoU of the craft after the round (``iou_before`` when nothing was kept).
        accepted: True when the round changed the craft (it is then ``CraftResult.final``).
        edits: The kept change, in words (empty when nothing was kept).
        candidates: Candidate crafts judged (format and position at least).
        requests: LLM requests made (the ``llm`` critic: one per round; cached ones included).
        cost_usd: The known cost of those requests (US dollars; None when unknown or none).
        usage: Token counts of those requests, summed.
        wall_s: Wall time of the round (s).
        stopped: Why the round ended or kept nothing (``CriticStop``); None when it judged
            every candidate and kept the best.
        note: What a person should know (why nothing could be judged, the failed stage of a
            rejected proposal, the wall-clock cap).
        view: The camera view the IoU was measured from (after the round), in words.
        mask_source: Where the photo's object mask came from (``alpha``, ``border``, ``none``).
    """

    model_config = ConfigDict(frozen=True)

    round: int
    critic: str
    iou_before: float | None = None
    iou_after: float | None = None
    accepted: bool = False
    edits: tuple[str, ...] = ()
    candidates: int = 0
    requests: int = 0
    cost_usd: float | None = None
    usage: dict[str, int] = Field(default_factory=dict)
    wall_s: float = 0.0
    stopped: CriticStop | None = None
    note: str = ""
    view: str | None = None
    mask_source: str | None = None

    def line(self) -> str:
        """One line for a log: the round, the IoU before and after, what was kept."""
        before = _iou(self.iou_before)
        if self.accepted:
            head = f"IoU {before} -> {_iou(self.iou_after)}, kept {len(self.edits)} edit(s)"
            if self.edits:
                head += ": " + "; ".join(self.edits)
        else:
            head = f"IoU {before}, nothing kept ({self.stopped or 'no change'})"
            if self.note:
                head += f": {self.note}"
        extra = f", {self.requests} request(s)" if self.requests else ""
        return (
            f"critic {self.critic} round {self.round}: {head} "
            f"[{self.candidates} candidate(s){extra}, {self.wall_s:.2f} s]"
        )


def _iou(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3f}"


class CraftResult(BaseModel):
    """The outcome of ``Pipeline.run``: every attempt, the chosen craft and ``ok``.

    Attributes:
        category: The object category.
        function: The target function.
        function_test: The function test's registered name (e.g. ``rolling.v1``).
        ok: True when some attempt passed every stage (its craft is ``craft``).
        chosen: ``(sample, attempt number)`` of the chosen attempt, the number from 1
            (``Attempt.number``): the winner, or when none passed, the one that got furthest (see
            ``Pipeline``'s ``select``); None without attempts.
        attempts: Every finished attempt, in the order they finished.
        seed: The run's seed.
        config: The pipeline's configuration (``Pipeline.to_config()``; no secrets).
        wall_s: Wall time of the run (s).
        files: After ``save``: each file written, or why it was skipped.
        versions: After ``save``: the versions of Python and the engines of the process that
            saved it (``prompt2craft.versions.versions()``; a result saved again keeps the
            first ones); empty in a result saved before versions were recorded.
        critic: The critic's rounds (``Pipeline(critic=...)``), in order; empty without a
            critic (and then not written to ``attempts.json``, which reads as before). An
            accepted round's craft is an attempt of its own (``source == "critic"``) and is
            the result's ``final`` craft.
    """

    model_config = ConfigDict(frozen=True)

    category: str
    function: str
    function_test: str | None = None
    ok: bool
    chosen: tuple[int, int] | None = None
    attempts: tuple[Attempt, ...] = ()
    seed: int = 0
    config: dict[str, Any] = Field(default_factory=dict)
    wall_s: float = 0.0
    files: dict[str, str] = Field(default_factory=dict)
    versions: dict[str, str | None] = Field(default_factory=dict)
    critic: tuple[CriticRound, ...] = ()
    attempt_numbering: Literal["from 1"] = "from 1"
    """How ``chosen`` counts attempts (saved, so ``load`` reads older files right)."""
    _views: _ViewCache = PrivateAttr(default_factory=lambda: _ViewCache())
    """Renders (PNG) and the notebook picture already made for this result (see ``render``)."""

    # ------------------------------------------------------------------ reading

    @property
    def final(self) -> Attempt | None:
        """The chosen attempt (see ``chosen``)."""
        if self.chosen is None:
            return None
        # a repaired attempt shares its index with the answer it repaired, and passes; so does
        # a critic's: the latest passing one is the craft
        matches = [a for a in self.attempts if (a.sample, a.number) == tuple(self.chosen)]
        if not matches:
            return None
        return max(enumerate(matches), key=lambda item: (item[1].verdict.ok, item[0]))[1]

    @property
    def verdict(self) -> Verdict | None:
        """The chosen attempt's verdict."""
        final = self.final
        return final.verdict if final is not None else None

    @property
    def plan(self) -> CraftPlan | None:
        """The chosen attempt's plan (None when it did not parse)."""
        verdict = self.verdict
        return verdict.plan if verdict is not None else None

    @property
    def assembly(self) -> Assembly | None:
        """The chosen attempt's posed craft (None when it could not be placed)."""
        verdict = self.verdict
        return verdict.assembly if verdict is not None else None

    @property
    def requests(self) -> int:
        """LLM requests made (cached answers included; repairs are not requests), the
        critic's included (``CriticRound.requests``)."""
        made = sum(attempt.source == "llm" for attempt in self.attempts)
        return made + sum(round.requests for round in self.critic)

    @property
    def critic_iou(self) -> tuple[float | None, float | None] | None:
        """``(before, after)``: the silhouette IoU of the passing craft before the critic's
        first round and after its last (None without critic rounds)."""
        if not self.critic:
            return None
        return self.critic[0].iou_before, self.critic[-1].iou_after

    @property
    def cost_usd(self) -> float | None:
        """Total known cost (None when no attempt's cost is known), the critic's requests
        included (counted in their rounds, not in the critic's attempts)."""
        costs = [
            a.response.cost_usd
            for a in self.attempts
            if a.response.cost_usd is not None and a.source != "critic"
        ]
        costs += [round.cost_usd for round in self.critic if round.cost_usd is not None]
        return sum(costs) if costs else None

    def usage(self) -> dict[str, int]:
        """Token counts summed over the attempts (and the critic's requests)."""
        total: dict[str, int] = {}
        counted = [a.response.usage for a in self.attempts if a.source != "critic"]
        for usage in [*counted, *(round.usage for round in self.critic)]:
            for key, value in usage.items():
                total[key] = total.get(key, 0) + int(value)
        return total

    def summary(self) -> str:
        """A few lines: verdict, attempts, cost."""
        head = (
            f"{self.category} ({self.function}): "
            + ("ok" if self.ok else "no craft passed every stage")
            + f" after {self.requests} attempt(s) in {self.wall_s:.2f} s"
        )
        lines = [head]
        lines += [f"  {attempt.line()}" for attempt in self.attempts]
        lines += [f"  {round.line()}" for round in self.critic]
        if self.cost_usd is not None:
            lines.append(f"  cost: ${self.cost_usd:.4f}")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.summary()

    def __repr__(self) -> str:
        return (
            f"CraftResult(category={self.category!r}, ok={self.ok}, attempts={self.requests}, "
            f"chosen={self.chosen}, function_test={self.function_test!r})"
        )

    def to_pandas(self) -> pandas.DataFrame:
        """One row per attempt: sample, attempt, stage reached, codes, timings, usage."""
        import pandas  # a dependency; imported here so that ``import prompt2craft`` stays light

        rows = []
        for attempt in self.attempts:
            verdict, response = attempt.verdict, attempt.response
            rows.append(
                {
                    "sample": attempt.sample,
                    "attempt": attempt.number,
                    "ok": verdict.ok,
                    "failed_stage": verdict.failed_stage,
                    "codes": ", ".join(verdict.codes),
                    "parts": len(verdict.plan) if verdict.plan is not None else None,
                    "feedback_given": attempt.feedback_given,
                    "source": attempt.source,
                    "edits": "; ".join(attempt.edits),
                    "cached": response.cached,
                    "finish_reason": response.finish_reason,
                    "latency_s": response.latency_s,
                    "judge_s": attempt.judge_s,
                    "cost_usd": response.cost_usd,
                    **{f"tokens_{k}": v for k, v in response.usage.items()},
                }
            )
        return pandas.DataFrame(rows)

    # ------------------------------------------------------------------ viewing

    def show(self) -> trimesh.Scene:
        """The chosen craft as a trimesh scene (``.show()`` it in a notebook for a 3D view).

        Raises:
            ConfigurationError: no attempt could be placed, so there is no craft to show.
        """
        import trimesh

        from prompt2craft.pipeline.export import part_colors
        from prompt2craft.stages.position.kernel import get_kernel

        assembly = self._placed("show")
        kernel = get_kernel("manifold")
        colors = part_colors(assembly)
        scene = trimesh.Scene()
        for part in assembly:
            mesh = kernel.part_mesh(part).copy()
            mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=[*colors[part.name], 255])
            scene.add_geometry(mesh, geom_name=part.name)
        return scene

    def render(self, *, width: int = 480, height: int = 360, camera: str = "iso") -> bytes:
        """A PNG picture of the chosen craft (offscreen MuJoCo; raises ``RenderError`` without
        OpenGL)."""
        from prompt2craft.stages.physics.render import render_png

        assembly = self._placed("render")
        key = ("png", width, height, camera)
        found = self._views.get(key, assembly)
        if found is None:  # made once per size and camera: a render is ~0.1-0.5 s, the craft fixed
            found = render_png(assembly, width=width, height=height, camera=camera)
            self._views.put(key, assembly, found)
        return found  # type: ignore[no-any-return]

    def _repr_html_(self) -> str:
        picture = ""
        assembly = self.assembly
        if assembly is not None:
            picture = self._views.get(("html",), assembly) or ""
            if not picture:  # the first display renders; later ones reuse the picture
                try:
                    data = base64.b64encode(self.render(width=320, height=240)).decode("ascii")
                    picture = f'<img src="data:image/png;base64,{data}" style="float:right"/>'
                except Exception as error:  # no GL in this notebook: the summary is still useful
                    picture = f"<i>(no picture: {html.escape(str(error).splitlines()[0])})</i>"
                self._views.put(("html",), assembly, picture)
        rows = "".join(
            f"<tr><td>{a.sample}</td><td>{a.number}</td><td>{'ok' if a.ok else 'failed'}</td>"
            f"<td>{html.escape(a.verdict.failed_stage or '')}</td>"
            f"<td>{html.escape(', '.join(a.verdict.codes))}</td>"
            f"<td>{a.response.latency_s:.2f}</td><td>{'yes' if a.response.cached else ''}</td>"
            "</tr>"
            for a in self.attempts
        )
        verdict = "ok" if self.ok else "no craft passed every stage"
        critic = "".join(f"<br/><i>{html.escape(r.line())}</i>" for r in self.critic)
        return (
            f"<div>{picture}<b>{html.escape(self.category)}</b> "
            f"({html.escape(self.function)}): {verdict}, {self.requests} attempt(s), "
            f"{self.wall_s:.2f} s"
            "<table><tr><th>sample</th><th>attempt</th><th>result</th><th>stage</th>"
            f"<th>codes</th><th>LLM s</th><th>cached</th></tr>{rows}</table>{critic}</div>"
        )

    def _placed(self, what: str) -> Assembly:
        assembly = self.assembly
        if assembly is None:
            raise ConfigurationError(
                f"nothing to {what}: no attempt of this result could be placed (see "
                f"result.attempts for why)"
            )
        return assembly

    # ------------------------------------------------------------------ files

    def save(
        self, folder: str | os.PathLike[str], *, render_px: tuple[int, int] = (320, 240)
    ) -> CraftResult:
        """Write the result to ``folder`` (created if missing; its parent must exist).

        Files: ``attempts.json`` (this whole result: every attempt with its messages, answer and
        verdict, and ``versions``: those of Python and the engines; ``load`` reads it), and
        for a chosen attempt that could be placed:
        ``craft.json`` (its plan, the paper's JSON), ``craft.glb`` (one node per part),
        ``craft.xml`` (the MuJoCo model, MJCF) and ``render.png`` (skipped, with the reason in
        ``files``, when no OpenGL is available). Every file is written atomically; existing
        files are replaced.

        Args:
            folder: Where to write.
            render_px: Width and height of ``render.png`` (pixels).

        Returns:
            The result with ``files`` saying what was written or skipped.

        Raises:
            ConfigurationError: the folder cannot be created or written.
        """
        target = Path(folder)
        _make_folder(target)
        files: dict[str, str] = {}
        outputs: dict[Path, bytes] = {}
        assembly, plan = self.assembly, self.plan
        if plan is not None:
            outputs[target / "craft.json"] = plan.to_json().encode("utf-8")
            files["craft.json"] = "the chosen plan (paper JSON)"
        else:
            files["craft.json"] = "skipped: no attempt gave a plan that parsed"
        if assembly is not None:
            from prompt2craft.errors import CraftModelError
            from prompt2craft.pipeline.export import export_assembly
            from prompt2craft.stages.physics.mujoco_model import build_model

            physics = _physics_settings(self.config.get("physics"))
            try:  # a craft the physics stage refused (physics.model_error) has no model
                outputs[target / "craft.xml"] = build_model(assembly, physics).to_xml().encode()
                files["craft.xml"] = "MuJoCo model (MJCF)"
            except CraftModelError as error:
                files["craft.xml"] = f"skipped: {str(error).splitlines()[0]}"
            if len(assembly):
                export_assembly(assembly, target / "craft.glb")
                files["craft.glb"] = "glTF binary, one node per part (m, Y up)"
            else:
                files["craft.glb"] = "skipped: the assembly has no parts"
            if target / "craft.xml" in outputs:
                try:  # on the calling thread: some GL backends (GLFW on macOS) need the main one
                    width, height = render_px
                    outputs[target / "render.png"] = self.render(width=width, height=height)
                    files["render.png"] = "offscreen render"
                except Exception as error:  # RenderError, or GL missing entirely
                    files["render.png"] = f"skipped: {str(error).splitlines()[0]}"
            else:
                files["render.png"] = "skipped: the craft has no MuJoCo model"
        else:
            for name in ("craft.glb", "craft.xml", "render.png"):
                files[name] = "skipped: no attempt could be placed"
        for name, what in files.items():  # never leave an earlier run's file beside this one
            stale = target / name
            if what.startswith("skipped") and stale.is_file() and not stale.is_symlink():
                stale.unlink()
        files[RESULT_FILE] = "every attempt and the verdicts (CraftResult.load reads it)"
        from prompt2craft.versions import versions

        saved = self.model_copy(update={"files": files, "versions": self.versions or versions()})
        outputs[target / RESULT_FILE] = _redacted_json(saved).encode("utf-8")
        write_atomic(outputs)
        return saved

    @classmethod
    def load(cls, folder: str | os.PathLike[str]) -> CraftResult:
        """Read a result written by ``save``.

        Raises:
            ConfigurationError: the folder has no readable ``attempts.json``.
        """
        source = Path(folder) / RESULT_FILE
        data = read_bounded(source, MAX_RESULT_BYTES, "result file")
        try:
            return cls.model_validate(_numbered_from_1(json.loads(data)))
        except ValueError as error:
            first = str(error).splitlines()[0]
            raise ConfigurationError(
                f"{source} is not a saved CraftResult ({first}); save one with result.save(dir)"
            ) from None


class _ViewCache:
    """What ``CraftResult.render`` and ``_repr_html_`` made, by what was asked (size, camera),
    each kept with the assembly it shows: a result copied with other attempts (``model_copy``
    shares this cache) finds a different assembly and renders again. Never part of the result's
    value: every cache equals every other, so results compare as before; a few entries at most.
    """

    __slots__ = ("entries",)
    LIMIT = 8

    def __init__(self) -> None:
        self.entries: dict[tuple[Any, ...], tuple[Any, Any]] = {}

    def get(self, key: tuple[Any, ...], assembly: Any) -> Any:
        entry = self.entries.get(key)
        return entry[1] if entry is not None and entry[0] is assembly else None

    def put(self, key: tuple[Any, ...], assembly: Any, value: Any) -> None:
        if key not in self.entries and len(self.entries) >= self.LIMIT:
            self.entries.pop(next(iter(self.entries)), None)  # the oldest
        self.entries[key] = (assembly, value)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _ViewCache)

    __hash__ = None  # type: ignore[assignment]


def _numbered_from_1(data: Any) -> Any:
    """A saved result as it reads today: files saved before ``attempt_numbering`` was recorded
    gave ``chosen`` as ``(sample, index)``, counted from 0."""
    if isinstance(data, dict) and "attempt_numbering" not in data:
        chosen = data.get("chosen")
        if isinstance(chosen, list) and len(chosen) == 2 and isinstance(chosen[1], int):
            data = {**data, "chosen": [chosen[0], chosen[1] + 1]}
    return data


def check_folder(target: Path) -> None:
    """Refuse a folder ``save`` could not write: a link, a file, or a missing parent.

    Raises:
        ConfigurationError: what is wrong and how to fix it (checked before any work, so a run
            never spends LLM calls on a result it cannot save).
    """
    if target.is_symlink():
        raise ConfigurationError(f"cannot save into {target}: it is a symbolic link")
    if target.exists() and not target.is_dir():
        raise ConfigurationError(f"cannot save into {target}: it is a file, not a folder")
    if not target.exists() and not target.parent.is_dir():
        raise ConfigurationError(
            f"cannot create {target}: its parent folder {target.parent} does not exist; create "
            f"it first (mkdir -p {target.parent})"
        )


def _make_folder(target: Path) -> None:
    check_folder(target)
    try:
        target.mkdir(exist_ok=True)
    except FileNotFoundError:
        raise ConfigurationError(
            f"cannot create {target}: its parent folder {target.parent} does not exist; create "
            f"it first (mkdir -p {target.parent})"
        ) from None
    except OSError as error:
        raise ConfigurationError(f"cannot create {target}: {error.strerror or error}") from None


def _physics_settings(settings: Any) -> Any:
    if not isinstance(settings, dict):
        return None
    from prompt2craft.stages.physics.settings import PhysicsSettings

    return PhysicsSettings(**settings)


def _redacted_json(result: CraftResult) -> str:
    """``attempts.json``: the result with every secret form redacted (``llm.redact``); the
    answers' ``text`` only of known keys (it is what the stages judged)."""
    from prompt2craft.llm.redact import redact_data

    # a result without critic rounds is written as before critics existed (byte for byte)
    exclude = None if result.critic else {"critic"}
    data = result.model_dump(mode="json", exclude=exclude)
    cleaned = redact_data(data, answers=("text",))
    if cleaned == data:
        return result.model_dump_json(indent=1, exclude=exclude)
    return type(result).model_validate(cleaned).model_dump_json(indent=1, exclude=exclude)


def redact_messages(messages: Any) -> list[dict[str, Any]]:
    """The messages with every image data URL replaced by its type, size and SHA-256 digest,
    and every secret form in their text redacted (``llm.redact``)."""
    from prompt2craft.llm.redact import redact_data

    result: list[dict[str, Any]] = []
    for message in messages:
        message = dict(message)
        content = message.get("content")
        if isinstance(content, list):
            parts = []
            for part in content:
                url = part.get("image_url", {}).get("url") if isinstance(part, dict) else None
                if isinstance(url, str) and url.startswith("data:"):
                    head, _, body = url.partition(",")
                    digest = hashlib.sha256(body.encode("ascii", "replace")).hexdigest()[:16]
                    part = {
                        "type": "image_url",
                        "image_url": {"url": f"{head},<{len(body)} base64 chars sha256:{digest}>"},
                    }
                parts.append(part)
            message["content"] = parts
        result.append(message)
    cleaned: list[dict[str, Any]] = redact_data(json.loads(json.dumps(result, default=str)))
    return cleaned
