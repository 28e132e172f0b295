"""The one attempt loop (request, judge, repair, re-prompt; best of N) of Pipeline and sweeps."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from prompt2craft.pipeline.result import Attempt, redact_messages
from prompt2craft.pipeline.strategies import RepairOptions, Turn, repair_step

if TYPE_CHECKING:
    from prompt2craft.model.exchange import LLMRequest, LLMResponse
    from prompt2craft.model.verdict import Verdict
    from prompt2craft.pipeline.repair import RepairResult
    from prompt2craft.prompt.build import Prompt
    from prompt2craft.stages.judge import Judge

Select = Literal["first", "best"]

Answer = Callable[["Prompt", "LLMRequest"], Awaitable[Attempt]]
"""Answers one prompt: gets the answer of ``request`` (from the LLM, or from a log of earlier
answers) and judges it, as an ``Attempt``; raising ends the run (every chain of it)."""

Search = Callable[[Attempt, RepairOptions], Awaitable["RepairResult"]]
"""The repair search of a failed attempt with the strategy's options; raising ends the run."""


@dataclass(frozen=True)
class Chain:
    """The attempt loop of one run, with hooks for what its callers do differently.

    ``Pipeline.arun`` and the sweep's driver both run it: the strategy decides, the hooks say
    how a request is answered and where judging and repair searches run (the Pipeline: the
    backend and ``asyncio.to_thread``; a sweep: its run log, shared requests and its executor).

    Each chain, from the first prompt:

    1. ``answer(prompt, request)`` (the request carries the run's seed and the chain's sample
       index) gives the attempt; it is recorded (``on_attempt``); a pass ends the chain;
    2. when the strategy repairs first (``Strategy.repair()`` gives options) and the answer has
       a plan, ``search(attempt, options)``; a repaired craft is recorded as an attempt of its
       own (``source == "repair"``) and ends the chain;
    3. ``strategy.next_prompt(history)`` gives the next prompt, or None: the chain ends.

    Attributes:
        strategy: The built strategy (``strategies.build_strategy``).
        seed: Each request's seed (``LLMRequest.seed``).
        answer: See ``Answer``.
        search: See ``Search``; needed only for a strategy that repairs first.
        on_attempt: Called with each attempt as it is recorded (a repaired one included).
    """

    strategy: Any
    seed: int
    answer: Answer
    search: Search | None = None
    on_attempt: Callable[[Attempt], None] | None = None

    async def run(self, prompt: Prompt, sample: int, attempts: list[Attempt]) -> Attempt:
        """One chain (requests with ``sample``), appending each attempt to ``attempts``;
        returns its last attempt (the passing one, when one passed)."""
        options = repair_step(self.strategy)
        history: list[Turn] = []
        current = prompt
        while True:
            request = current.to_request(seed=self.seed).model_copy(update={"sample": sample})
            attempt = await self.answer(current, request)
            self._record(attempt, attempts)
            if attempt.ok:
                return attempt
            searched = None
            if options is not None and attempt.verdict.plan is not None:
                if self.search is None:
                    raise TypeError("the strategy repairs first: Chain needs a search hook")
                searched = await self.search(attempt, options)
                if searched.ok:
                    repaired = repaired_attempt(attempt, searched)
                    self._record(repaired, attempts)
                    return repaired
            history.append(Turn(current, attempt.answer, attempt.verdict, searched))
            following = self.strategy.next_prompt(history)
            if following is None:
                return attempt
            current = following

    async def best_of(
        self, prompt: Prompt, samples: Iterable[int], select: Select = "first"
    ) -> tuple[list[Attempt], Attempt | None]:
        """Independent chains from ``prompt``, one per sample index, run concurrently.

        ``select="first"``: the first chain whose attempt passes wins and the others are
        cancelled (their finished attempts are kept, one in flight is dropped); ``"best"``:
        every chain runs to its end. Returns every finished attempt (in the order they
        finished) and the best by ``score`` (None without attempts). An exception of a chain
        cancels the others and is raised.
        """
        attempts: list[Attempt] = []
        tasks = [asyncio.create_task(self.run(prompt, sample, attempts)) for sample in samples]
        try:
            for finished in asyncio.as_completed(tasks):
                last = await finished
                if last.ok and select == "first":
                    break
        finally:
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
        return attempts, (max(attempts, key=score) if attempts else None)

    def _record(self, attempt: Attempt, attempts: list[Attempt]) -> None:
        attempts.append(attempt)
        if self.on_attempt is not None:
            self.on_attempt(attempt)


def score(attempt: Attempt) -> tuple[bool, int, int, int, int]:
    """Higher is better: passed, stage reached, fewer failures, lower sample, earlier attempt."""
    verdict = attempt.verdict
    return (
        verdict.ok,
        verdict.stage_reached,
        -len(verdict.failures),
        -attempt.sample,
        -attempt.index,
    )


def make_attempt(
    prompt: Prompt,
    request: LLMRequest,
    response: LLMResponse,
    verdict: Verdict,
    judge_s: float,
    messages: list[dict[str, object]] | None = None,
) -> Attempt:
    """The attempt of ``prompt`` sent as ``request`` (``messages``: already redacted ones)."""
    return Attempt(
        sample=request.sample,
        index=prompt.attempt,
        feedback_given=prompt.feedback_given,
        messages=redact_messages(prompt.messages) if messages is None else messages,
        response=response,
        judge_s=judge_s,
        verdict=verdict,
    )


def repaired_attempt(attempt: Attempt, searched: RepairResult) -> Attempt:
    """The attempt of a successful repair: the LLM's attempt with the repaired verdict."""
    return attempt.model_copy(
        update={
            "source": "repair",
            "edits": searched.edits,
            "verdict": searched.verdict,
            "judge_s": searched.elapsed_s,
        }
    )


def answer_here(
    complete: Callable[[LLMRequest], Awaitable[LLMResponse]], judge: Judge, seed: int
) -> Answer:
    """The ``Answer`` of ``Pipeline.arun``: ``complete(request)``, then the stages on a thread
    (``asyncio.to_thread``) unless the answer is not worth judging (``Judge.llm_failure``)."""

    async def answer(prompt: Prompt, request: LLMRequest) -> Attempt:
        response = await complete(request)
        start = time.perf_counter()
        verdict = judge.llm_failure(response)
        if verdict is None:
            verdict = await asyncio.to_thread(judge, response.text, seed=seed)
        return make_attempt(prompt, request, response, verdict, time.perf_counter() - start)

    return answer


def search_here(judge: Judge, seed: int) -> Search:
    """The ``Search`` of ``Pipeline.arun``: ``repair`` on a thread, with the pipeline's judge."""

    async def search(attempt: Attempt, options: RepairOptions) -> RepairResult:
        from prompt2craft.pipeline.repair import repair

        return await asyncio.to_thread(
            repair, attempt.answer, judge=judge, seed=seed, **options.as_dict()
        )

    return search
