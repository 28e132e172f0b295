"""``replay.v1``: recorded answers returned in order (tests, re-scoring old runs), read safely."""

from __future__ import annotations

import copy
import json
import os
import stat
import threading
from collections.abc import Iterable
from pathlib import Path
from typing import Any, get_args

from prompt2craft.errors import ConfigurationError, LLMError
from prompt2craft.llm.base import llm_backends
from prompt2craft.model.exchange import FinishReason, LLMRequest, LLMResponse

MAX_REPLAY_FILE_BYTES = 16 * 1024 * 1024
"""Largest file (bytes) the replay backend reads; a larger one is refused before reading."""

MAX_REPLAY_FILES = 100_000
"""Most answer files the replay backend reads from one folder."""

ANSWER_SUFFIXES = (".txt", ".md")
"""Files of a replay folder that hold one answer each (sorted by name)."""

_FINISH_REASONS: tuple[str, ...] = get_args(FinishReason)


class ReplayBackend:
    """Replays recorded answers in order, one per call (for tests and for re-scoring old runs).

    Args:
        responses: The answers in the order they will be returned: strings, or objects
            ``{"text": ..., "finish_reason": ...}`` (``finish_reason`` optional, default
            ``"stop"``).
        path: Alternatively, a JSON file holding such a list, a ``.txt`` / ``.md`` file holding
            one answer, or a folder whose ``*.txt`` / ``*.md`` files (sorted by name) are the
            answers. Only regular files are read, each at most ``MAX_REPLAY_FILE_BYTES``.
        cycle: Start again from the first answer when all were used (default: raise).
        by_attempt: Answer with the recorded answer of index ``request.attempt`` instead of the
            next one, so that every best-of-N chain (``request.sample``) replays the same
            sequence: attempt 0 gets answer 0, the first re-prompt answer 1, and so on.

    Calls are thread-safe (a lock guards the call counter).
    """

    name = "replay"

    def __init__(
        self,
        responses: Iterable[str | dict[str, Any]] | None = None,
        *,
        path: str | Path | None = None,
        cycle: bool = False,
        by_attempt: bool = False,
    ) -> None:
        if (responses is None) == (path is None):
            raise ConfigurationError(
                "ReplayBackend needs exactly one of responses=[...] or path=FILE_OR_FOLDER"
            )
        if responses is not None:
            if isinstance(responses, str | bytes | dict):
                raise ConfigurationError(
                    "ReplayBackend responses must be a list of answers (strings or "
                    "{'text': ..., 'finish_reason': ...} objects), not a single "
                    f"{type(responses).__name__}"
                )
            self.responses: list[Any] = list(responses)
            self.path: str | None = None
            self._answers = [
                _answer(item, f"ReplayBackend responses[{index}]")
                for index, item in enumerate(self.responses)
            ]
        else:
            self.path = str(path)
            self._answers = _read_answers(Path(self.path))
            self.responses = [text for text, _ in self._answers]
            if not self._answers:
                raise ConfigurationError(
                    f"no recorded answers in {self.path!r}: give a JSON list of answers, a .txt "
                    f"or .md file, or a folder of them"
                )
        self.cycle = bool(cycle)
        self.by_attempt = bool(by_attempt)
        self.calls = 0
        self._lock = threading.Lock()

    def to_config(self) -> dict[str, Any]:
        """``{"type": "replay.v1", "path": ...}`` (or the ``responses`` list) plus options."""
        config: dict[str, Any] = {"type": "replay.v1"}
        if self.path is not None:
            config["path"] = self.path
        else:
            config["responses"] = copy.deepcopy(self.responses)
        if self.cycle:
            config["cycle"] = True
        if self.by_attempt:
            config["by_attempt"] = True
        return config

    def complete(self, request: LLMRequest) -> LLMResponse:
        """Return the next recorded answer (or, with ``by_attempt``, that of the attempt).

        Raises:
            LLMError: all answers were used (or the attempt has none) and ``cycle`` is False.
        """
        count = len(self._answers)
        with self._lock:
            index = request.attempt if self.by_attempt else self.calls
            if index >= count and not self.cycle:
                if self.by_attempt:
                    raise LLMError(
                        f"the replay backend has {count} recorded answer(s) and this is attempt "
                        f"{request.attempt} (by_attempt=True answers attempt i with answer i); "
                        f"record more or pass cycle=True"
                    )
                raise LLMError(
                    f"the replay backend has {count} recorded answer(s) and all were "
                    f"used; record more or pass cycle=True"
                )
            self.calls += 1
        text, finish_reason = self._answers[index % count] if count else ("", "stop")
        return LLMResponse(text=text, finish_reason=finish_reason, model="replay")  # type: ignore[arg-type]

    async def acomplete(self, request: LLMRequest) -> LLMResponse:
        """``complete`` for async callers."""
        return self.complete(request)


def _answer(item: Any, where: str) -> tuple[str, str]:
    """A recorded answer: a string, or ``{"text": str, "finish_reason": one of ...}``."""
    allowed = (
        "a string, or an object {'text': str, 'finish_reason': "
        + "/".join(_FINISH_REASONS)
        + " (optional)}"
    )
    if isinstance(item, str):
        return item, "stop"
    if isinstance(item, LLMResponse):
        return item.text, item.finish_reason
    if not isinstance(item, dict):
        raise ConfigurationError(f"{where}: an answer must be {allowed}; got {type(item).__name__}")
    unknown = sorted(str(key) for key in item if key not in ("text", "finish_reason"))
    if unknown:
        raise ConfigurationError(
            f"{where}: unknown key(s) {', '.join(unknown)}; an answer is {allowed}"
        )
    text, finish_reason = item.get("text"), item.get("finish_reason", "stop")
    if not isinstance(text, str):
        raise ConfigurationError(f"{where}: 'text' must be a string; an answer is {allowed}")
    if finish_reason not in _FINISH_REASONS:
        raise ConfigurationError(
            f"{where}: finish_reason {finish_reason!r} is not one of {', '.join(_FINISH_REASONS)}"
        )
    return text, finish_reason


def _read_bounded(path: Path) -> str:
    """Read a regular file of at most ``MAX_REPLAY_FILE_BYTES`` as UTF-8, without blocking.

    The file is opened non-blocking and checked on its descriptor, so a FIFO or device (even one
    swapped in after a check) is refused, not waited on, and a too-large file is refused before
    it is read.
    """
    allowed = (
        f"replay reads regular files (a JSON list of answers, or .txt/.md answers) of at most "
        f"{MAX_REPLAY_FILE_BYTES} bytes, or a folder of .txt/.md files"
    )
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        descriptor = os.open(path, flags)
    except OSError as error:
        raise ConfigurationError(
            f"cannot read replay answers from {str(path)!r}: {error}"
        ) from None
    try:
        info = os.fstat(descriptor)
        if not stat.S_ISREG(info.st_mode):
            raise ConfigurationError(
                f"{str(path)!r} is not a regular file (a folder, FIFO, socket or device); {allowed}"
            )
        if info.st_size > MAX_REPLAY_FILE_BYTES:
            raise ConfigurationError(
                f"{str(path)!r} is {info.st_size} bytes, over the limit; {allowed}"
            )
        chunks, size = [], 0
        while size <= MAX_REPLAY_FILE_BYTES:
            chunk = os.read(descriptor, min(1 << 20, MAX_REPLAY_FILE_BYTES + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as error:
        raise ConfigurationError(
            f"cannot read replay answers from {str(path)!r}: {error}"
        ) from None
    finally:
        os.close(descriptor)
    if size > MAX_REPLAY_FILE_BYTES:
        raise ConfigurationError(f"{str(path)!r} grew over the limit while read; {allowed}")
    try:
        return b"".join(chunks).decode("utf-8")
    except UnicodeDecodeError as error:
        raise ConfigurationError(f"{str(path)!r} is not UTF-8 text: {error}") from None


def _read_answers(path: Path) -> list[tuple[str, str]]:
    try:
        is_dir = path.is_dir()
    except OSError:  # e.g. a name too long: _read_bounded says why
        is_dir = False
    if is_dir:
        try:
            files = sorted(p for p in path.iterdir() if p.suffix in ANSWER_SUFFIXES)
        except OSError as error:
            raise ConfigurationError(f"cannot list replay folder {str(path)!r}: {error}") from None
        if len(files) > MAX_REPLAY_FILES:
            raise ConfigurationError(
                f"replay folder {str(path)!r} holds {len(files)} answer files; at most "
                f"{MAX_REPLAY_FILES} are read"
            )
        return [(_read_bounded(file), "stop") for file in files]
    text = _read_bounded(path)
    if path.suffix in ANSWER_SUFFIXES:
        return [(text, "stop")]
    try:
        data = json.loads(text)
    except ValueError as error:
        raise ConfigurationError(
            f"cannot read replay answers from {str(path)!r}: {error}; give a JSON list of "
            f"answers (strings or {{'text', 'finish_reason'}} objects), a .txt/.md answer or a "
            f"folder of .txt/.md files"
        ) from None
    if not isinstance(data, list):
        raise ConfigurationError(
            f"{str(path)!r} must hold a JSON list of answers (strings or "
            f"{{'text': ..., 'finish_reason': ...}} objects), got {type(data).__name__}"
        )
    return [_answer(item, f"{str(path)!r}, answer {index}") for index, item in enumerate(data)]


llm_backends.register("replay.v1", ReplayBackend)
