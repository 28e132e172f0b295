"""``scripted.v1``: answers from a user's Python function or list (tests and experiments)."""

from __future__ import annotations

import asyncio
import inspect
import threading
from collections.abc import Awaitable, Callable, Iterable, Sequence
from typing import Any

from prompt2craft.errors import ConfigurationError, LLMError
from prompt2craft.llm.base import llm_backends
from prompt2craft.model.exchange import LLMRequest, LLMResponse

Script = Callable[[LLMRequest], "str | LLMResponse | Awaitable[str | LLMResponse]"]


class ScriptedBackend:
    """Answers with a user script: a Python function of the request, or a list of answers.

    Not an LLM: for tests and experiments (a fake model that fails the first attempt, answers by
    category, raises ``LLMError`` to simulate an outage, ...).

    Args:
        script: A callable ``(request: LLMRequest) -> str | LLMResponse``, sync or ``async``;
            or a list of answers (strings or ``LLMResponse``) returned in order, one per call.
        cycle: With a list, start again from the first answer when all were used (default:
            raise ``LLMError``).

    Every request received is appended to ``self.requests`` (thread-safe). An async script is
    awaited by ``acomplete``; ``complete`` runs it with ``asyncio.run`` when no event loop is
    running in the thread (inside a running loop, use ``await backend.acomplete(request)``).
    A scripted backend cannot be written to a config file (``to_config`` raises).
    """

    name = "scripted"

    def __init__(
        self, script: Script | Sequence[str | LLMResponse], *, cycle: bool = False
    ) -> None:
        if callable(script):
            self.script: Any = script
            self.answers: list[str | LLMResponse] | None = None
        elif isinstance(script, str | bytes | dict) or not isinstance(script, Iterable):
            raise ConfigurationError(
                f"ScriptedBackend needs a callable (request) -> str | LLMResponse, or a list of "
                f"answers (strings or LLMResponse); got {type(script).__name__}"
            )
        else:
            self.script = None
            self.answers = list(script)
            for index, answer in enumerate(self.answers):
                if not isinstance(answer, str | LLMResponse):
                    raise ConfigurationError(
                        f"ScriptedBackend answers[{index}] is {type(answer).__name__}; each "
                        f"answer must be a str or an LLMResponse"
                    )
        self.cycle = bool(cycle)
        self.requests: list[LLMRequest] = []
        self.calls = 0
        self._lock = threading.Lock()

    def to_config(self) -> dict[str, Any]:
        """Always raises: a script is Python code, not configuration.

        Raises:
            ConfigurationError: always.
        """
        raise ConfigurationError(
            "a scripted backend holds a Python callable and cannot be written to a config file; "
            "record its answers and use replay.v1 (a JSON list of answers), or register a "
            "factory under a name of your own (llm_backends.register('my_lab.fake.v1', factory))"
        )

    def _record(self, request: LLMRequest) -> str | LLMResponse | None:
        """Record the request; in list mode also take the next answer."""
        with self._lock:
            self.requests.append(request)
            if self.answers is None:
                return None
            count = len(self.answers)
            if self.calls >= count and not (self.cycle and count):
                raise LLMError(
                    f"the scripted backend has {count} answer(s) and all were used; give more "
                    f"or pass cycle=True"
                )
            answer = self.answers[self.calls % count]
            self.calls += 1
            return answer

    def complete(self, request: LLMRequest) -> LLMResponse:
        """Answer with the script's result for ``request`` (or the next answer of the list).

        Raises:
            LLMError: the script returned something other than a str or LLMResponse; the list is
                used up; an async script was called from inside a running event loop.
        """
        answer = self._record(request)
        if answer is not None:
            return _response(answer)
        result = self.script(request)
        if inspect.isawaitable(result):
            try:
                asyncio.get_running_loop()
            except RuntimeError:
                result = asyncio.run(_await(result))
            else:
                if inspect.iscoroutine(result):
                    result.close()
                raise LLMError(
                    "the scripted backend's script is async and an event loop is running in this "
                    "thread; call 'await backend.acomplete(request)' instead of complete()"
                )
        return _response(result)

    async def acomplete(self, request: LLMRequest) -> LLMResponse:
        """Async ``complete``: awaits an async script (a sync one is called directly)."""
        answer = self._record(request)
        if answer is not None:
            return _response(answer)
        result = self.script(request)
        if inspect.isawaitable(result):
            result = await result
        return _response(result)


async def _await(awaitable: Awaitable[Any]) -> Any:
    return await awaitable


def _response(result: Any) -> LLMResponse:
    if isinstance(result, LLMResponse):
        return result
    if isinstance(result, str):
        return LLMResponse(text=result, finish_reason="stop", model="scripted")
    raise LLMError(
        f"the scripted backend's script returned {type(result).__name__}; it must return a str "
        f"(the answer's text) or an LLMResponse"
    )


llm_backends.register("scripted.v1", ScriptedBackend)
