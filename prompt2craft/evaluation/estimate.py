"""``estimate_sweep``: what a sweep would request, take and cost, without making a request.

``prompt2craft evaluate MANIFEST --dry-run`` (``evaluate(..., dry_run=True)``) prints it. What is
counted and what is assumed:

- **Requests** (counted from the pipelines, the dataset and the driver's keying, for a fresh run
  folder): at least the first attempts, shared as the driver shares them (one request per image,
  draw and chain index for all the pipelines whose settings other than the strategy are the
  same: ``driver.CHAIN_SETTINGS``); a best-of-N pipeline with ``select="first"`` may stop after
  one chain, so it counts one chain at least and all at most. At most, every chain also makes
  every re-prompt its strategy allows (``max_reprompts``; a repair is no request). Re-prompts
  without feedback (``resample``, ``repair+resample``) are the same request for every pipeline
  of a group and are counted once; re-prompts with feedback are counted per pipeline (two
  feedback strategies may share one in a real sweep: the real count can be lower). An answer
  cache, a resumed run log and the backend's own retries are not taken into account.
- **Wall time** (estimated): requests / concurrency x ``latency_s`` per request (default 20 s
  for a provider model, 0 for the offline and replay backends), and at least requests /
  ``rate_limit``; judging and repair searches are not included (they overlap the requests).
- **Cost** (estimated): litellm's local price table (``litellm.get_model_info``, never
  fetched: the backend's loader sets ``LITELLM_LOCAL_MODEL_COST_MAP``) times the tokens of each
  request: prompt tokens from the built prompt's text at ``CHARS_PER_TOKEN`` characters a token,
  plus ``image_tokens`` per image; each feedback re-prompt adds the earlier answers
  (``output_tokens`` each) and reports (``FEEDBACK_TOKENS`` each); ``output_tokens`` per answer
  (assumed; reasoning models spend more). The offline and replay backends cost 0; a model whose
  price litellm does not know (an OpenAI-compatible endpoint, a local model) is "unknown",
  never 0.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

from prompt2craft.errors import ConfigurationError
from prompt2craft.evaluation.dataset import Dataset, load_dataset
from prompt2craft.evaluation.driver import CHAIN_SETTINGS, _digest

if TYPE_CHECKING:
    from prompt2craft.pipeline.pipeline import Pipeline

CHARS_PER_TOKEN = 4.0
"""Characters of prompt text per token (OpenAI's rule of thumb for English text; JSON and
numbers take more tokens, so prompt tokens are if anything underestimated)."""

IMAGE_TOKENS = 1000
"""Tokens assumed per image: about what OpenAI's gpt-4o (765 for a 1024 x 768 image at high
detail) and Anthropic's (width x height / 750: 1049) count for a 1024-pixel image; gpt-4o-mini
counts about 33 times more at a lower price per token, Gemini 258. Set ``image_tokens``."""

OUTPUT_TOKENS = 1500
"""Tokens assumed per answer: the templates' plans are 150 to 1000 tokens of JSON, an answer
adds indentation and prose. Reasoning models spend far more (set ``output_tokens``)."""

FEEDBACK_TOKENS = 300
"""Tokens assumed per feedback report in a re-prompt with feedback."""

API_LATENCY_S = 20.0
"""Seconds assumed per request for a provider model when ``latency_s`` is not given."""

FREE_BACKENDS = ("offline", "replay")
"""Backends that answer locally: no cost, no latency."""


@dataclass(frozen=True)
class PipelineEstimate:
    """One pipeline's share of a sweep estimate (as if it ran alone).

    Attributes:
        name: The pipeline's name in the sweep's tables.
        strategy: Its strategy's short name; ``prompts``: its prompt set.
        trials: Images x draws.
        chains: Chains per trial (best of N).
        requests_min: Requests at least: first attempts only (one chain per trial for a
            best-of-N that stops at the first pass).
        requests_max: Requests at most: every chain's first attempt and re-prompts.
        prompt_tokens: Estimated prompt tokens of a first request (mean over the images).
        cost_min_usd, cost_max_usd: Estimated cost of ``requests_min`` and ``requests_max``
            (None: the price is unknown).
    """

    name: str
    strategy: str
    prompts: str
    trials: int
    chains: int
    requests_min: int
    requests_max: int
    prompt_tokens: int
    cost_min_usd: float | None
    cost_max_usd: float | None


@dataclass(frozen=True)
class SweepEstimate:
    """What a sweep would request, take and cost (``estimate_sweep``); no request is made.

    Attributes:
        pipelines: One ``PipelineEstimate`` per pipeline, in the sweep's order.
        images, draws: The images (after ``limit``) and draws of the sweep.
        requests_min, requests_max: The sweep's requests, first attempts shared between the
            pipelines as the driver shares them (see the module).
        concurrency, latency_s, rate_limit: What the wall time assumes.
        wall_min_s, wall_max_s: Estimated wall time of ``requests_min`` / ``requests_max``.
        model: The backend's model (or the backend's name); ``price_known``: litellm knows
            its price (or the backend is free).
        input_usd_per_token, output_usd_per_token: The price (None: unknown).
        cost_min_usd, cost_max_usd: Estimated cost (None: unknown, never 0 for that).
        output_tokens, image_tokens, chars_per_token, feedback_tokens: The assumptions.
        notes: What is estimated or left out, in words.
    """

    pipelines: list[PipelineEstimate]
    images: int
    draws: int
    requests_min: int
    requests_max: int
    concurrency: int
    latency_s: float
    rate_limit: float | None
    wall_min_s: float
    wall_max_s: float
    model: str
    input_usd_per_token: float | None
    output_usd_per_token: float | None
    cost_min_usd: float | None
    cost_max_usd: float | None
    output_tokens: int
    image_tokens: int
    chars_per_token: float = CHARS_PER_TOKEN
    feedback_tokens: int = FEEDBACK_TOKENS
    notes: list[str] = field(default_factory=list)

    @property
    def price_known(self) -> bool:
        """True when the cost could be estimated (a known price, or a free backend)."""
        return self.cost_min_usd is not None

    def to_pandas(self) -> Any:
        """One row per pipeline (``PipelineEstimate``'s fields), then a row ``sweep`` with the
        shared totals."""
        import pandas as pd

        rows = [asdict(one) for one in self.pipelines]
        rows.append(
            {
                "name": "sweep",
                "strategy": "",
                "prompts": "",
                "trials": sum(one.trials for one in self.pipelines),
                "chains": None,
                "requests_min": self.requests_min,
                "requests_max": self.requests_max,
                "prompt_tokens": None,
                "cost_min_usd": self.cost_min_usd,
                "cost_max_usd": self.cost_max_usd,
            }
        )
        return pd.DataFrame(rows)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: every field, the pipelines as dicts."""
        return asdict(self)

    def __str__(self) -> str:
        lines = [
            f"dry run: {self.images} images x {self.draws} draw(s) x {len(self.pipelines)} "
            f"pipeline(s); no request made, nothing written",
            f"{'pipeline':<24} {'trials':>6} {'chains':>6} {'requests':>13} "
            f"{'prompt tok':>10} {'cost USD':>19}",
        ]
        for one in self.pipelines:
            lines.append(
                f"{one.name:<24} {one.trials:>6} {one.chains:>6} "
                f"{_span(one.requests_min, one.requests_max):>13} {one.prompt_tokens:>10} "
                f"{_money(one.cost_min_usd, one.cost_max_usd):>19}"
            )
        lines.append(
            f"sweep (first attempts shared): requests {_span(self.requests_min, self.requests_max)}"
            f"; wall time {_duration(self.wall_min_s)} to {_duration(self.wall_max_s)} at "
            f"concurrency {self.concurrency} and {self.latency_s:g} s a request"
            + (f", at most {self.rate_limit:g} requests/s" if self.rate_limit else "")
        )
        if self.cost_max_usd == 0:
            price = "no cost"
        elif self.input_usd_per_token is not None and self.output_usd_per_token is not None:
            price = (
                f"${self.input_usd_per_token * 1e6:g} / ${self.output_usd_per_token * 1e6:g} per "
                f"million input / output tokens"
            )
        elif self.cost_min_usd is not None:
            price = "prices of several models"
        else:
            price = "price unknown"
        lines.append(
            f"cost {_money(self.cost_min_usd, self.cost_max_usd)} ({self.model}: {price}; "
            f"estimated: {self.output_tokens} output tokens an answer, {self.image_tokens} "
            f"tokens an image, {self.chars_per_token:g} characters a prompt token)"
        )
        lines += [f"note: {note}" for note in self.notes]
        return "\n".join(lines)


def _span(low: int, high: int) -> str:
    return f"{low}" if low == high else f"{low}-{high}"


def _money(low: float | None, high: float | None) -> str:
    if low is None or high is None:
        return "unknown"
    if low == high:
        return f"${low:.4f}"
    return f"${low:.4f}-${high:.4f}"


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def _backend(pipe: Pipeline) -> tuple[str, str | None]:
    """(backend type without version, model or None)."""
    spec = pipe.to_config().get("backend") or {}
    kind = str(spec.get("type", "offline"))
    base, _, version = kind.rpartition(".")
    kind = base if base and version.startswith("v") else kind
    model = spec.get("model")
    return kind, model if isinstance(model, str) else None


def model_price(kind: str, model: str | None) -> tuple[float | None, float | None]:
    """USD per input and output token: 0 for the offline and replay backends; litellm's local
    price table for a litellm model (imported only then, never fetching it); None when unknown
    (any other backend, or a model litellm has no price for)."""
    if kind in FREE_BACKENDS:
        return 0.0, 0.0
    if kind != "litellm" or not model:
        return None, None
    from prompt2craft.llm.litellm_backend import _load_litellm

    litellm = _load_litellm()  # sets LITELLM_LOCAL_MODEL_COST_MAP before the import
    try:
        info = litellm.get_model_info(model=model)
    except Exception:  # unknown model: no price
        return None, None
    prices = (info.get("input_cost_per_token"), info.get("output_cost_per_token"))
    if all(isinstance(p, int | float) and math.isfinite(p) and p >= 0 for p in prices):
        return float(prices[0]), float(prices[1])  # type: ignore[arg-type]
    return None, None


def _reprompts(strategy: Any) -> tuple[int, bool]:
    """(re-prompts at most per chain, whether they carry feedback)."""
    from prompt2craft.pipeline.strategies import RepairFirst, Resample

    then = strategy.then if isinstance(strategy, RepairFirst) else strategy
    count = getattr(then, "max_reprompts", getattr(strategy, "max_reprompts", 0))
    count = count if isinstance(count, int) and not isinstance(count, bool) else 0
    return count, not isinstance(then, Resample)


def _prompt_tokens(pipe: Pipeline, samples: Sequence[Any], image_tokens: int) -> float:
    """Mean estimated tokens of a first request over ``samples`` (text built without the image,
    once per category and function; ``image_tokens`` for the image)."""
    built: dict[tuple[str, str | None], float] = {}
    total = 0.0
    for sample in samples:
        key = (sample.category, sample.function)
        if key not in built:
            prompt = pipe.build_prompt(sample.category, None, function=sample.function)
            built[key] = len(prompt.text) / CHARS_PER_TOKEN
        total += built[key] + (image_tokens if sample.image is not None else 0)
    return total / len(samples) if samples else 0.0


def estimate_sweep(
    pipelines: Pipeline | Sequence[Pipeline] | Mapping[str, Pipeline],
    dataset: Dataset | str | os.PathLike[str],
    *,
    draws: int = 1,
    concurrency: int = 8,
    rate_limit: float | None = None,
    limit: int | None = None,
    latency_s: float | None = None,
    output_tokens: int = OUTPUT_TOKENS,
    image_tokens: int = IMAGE_TOKENS,
) -> SweepEstimate:
    """What ``sweep(pipelines, dataset, draws=..., concurrency=..., limit=...)`` would request,
    take and cost; no request is made and nothing is written (see the module for what is
    counted and what is estimated).

    Args:
        pipelines, dataset, draws, concurrency, rate_limit, limit: As for ``sweep``.
        latency_s: Seconds per request (default: 20 for a provider model, 0 for the offline
            and replay backends).
        output_tokens: Tokens assumed per answer.
        image_tokens: Tokens assumed per image.

    Raises:
        ConfigurationError: bad arguments (as ``sweep``), a negative latency or token count.
    """
    from prompt2craft.evaluation.sweep import _named, check_limits, strategy_name

    named = _named(pipelines)
    data = load_dataset(dataset)
    for value, what in ((draws, "draws"), (concurrency, "concurrency")):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigurationError(f"{what} must be a whole number >= 1, got {value!r}")
    check_limits(limit, None)
    for value, what in ((output_tokens, "output_tokens"), (image_tokens, "image_tokens")):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ConfigurationError(f"{what} must be a whole number >= 0, got {value!r}")
    if latency_s is not None and (
        isinstance(latency_s, bool)
        or not isinstance(latency_s, int | float)
        or not math.isfinite(latency_s)
        or latency_s < 0
    ):
        raise ConfigurationError(f"latency must be a number of seconds >= 0, got {latency_s!r}")
    samples = list(data)[:limit] if limit is not None else list(data)
    trials = len(samples) * draws

    kinds = {_backend(pipe) for pipe in named.values()}
    prices = {kind: model_price(*kind) for kind in kinds}
    free = all(kind in FREE_BACKENDS for kind, _ in kinds)
    latency = float(latency_s) if latency_s is not None else (0.0 if free else API_LATENCY_S)

    def cost(pipe: Pipeline, prompt_tokens: float, requests: float) -> float | None:
        inp, out = prices[_backend(pipe)]
        if inp is None or out is None:
            return None
        return requests * (prompt_tokens * inp + output_tokens * out)

    rows: list[PipelineEstimate] = []
    groups: dict[str, list[tuple[Pipeline, float]]] = {}
    for name, pipe in named.items():
        config = pipe.to_config()
        group = _digest({k: v for k, v in config.items() if k not in CHAIN_SETTINGS})
        tokens = _prompt_tokens(pipe, samples, image_tokens)
        groups.setdefault(group, []).append((pipe, tokens))
        chains = pipe.samples
        least = chains if pipe.select == "best" else 1
        reprompts, feedback = _reprompts(pipe.strategy)
        first_cost = cost(pipe, tokens, 1)
        low = None if first_cost is None else first_cost * trials * least
        high = None
        if first_cost is not None:
            high = (
                trials
                * chains
                * sum(
                    cost(pipe, _reprompt_tokens(tokens, k, feedback, output_tokens), 1) or 0.0
                    for k in range(reprompts + 1)
                )
            )
        rows.append(
            PipelineEstimate(
                name=name,
                strategy=strategy_name(pipe),
                prompts=pipe.prompt_set,
                trials=trials,
                chains=chains,
                requests_min=trials * least,
                requests_max=trials * chains * (1 + reprompts),
                prompt_tokens=round(tokens),
                cost_min_usd=low,
                cost_max_usd=high,
            )
        )

    total_min = total_max = 0
    cost_min: float | None = 0.0
    cost_max: float | None = 0.0
    for members in groups.values():
        least = max(p.samples if p.select == "best" else 1 for p, _ in members)
        most = max(p.samples for p, _ in members)
        pipe, tokens = max(members, key=lambda m: m[1])
        first = cost(pipe, tokens, 1)
        total_min += trials * least
        total_max += trials * most
        cost_min = None if first is None or cost_min is None else cost_min + trials * least * first
        cost_max = None if first is None or cost_max is None else cost_max + trials * most * first
        # re-prompts: without feedback, one request per chain index and attempt for the group
        again: dict[int, int] = {}  # chain index -> re-prompts at most
        for p, t in members:
            reprompts, feedback = _reprompts(p.strategy)
            if not feedback:
                for chain in range(p.samples):
                    again[chain] = max(again.get(chain, 0), reprompts)
                continue
            total_max += trials * p.samples * reprompts
            for k in range(1, reprompts + 1):
                one = cost(p, _reprompt_tokens(t, k, True, output_tokens), 1)
                cost_max = None if one is None or cost_max is None else (
                    cost_max + trials * p.samples * one
                )  # fmt: skip
        if again:
            total_max += trials * sum(again.values())
            one = cost(pipe, tokens, 1)
            cost_max = None if one is None or cost_max is None else (
                cost_max + trials * sum(again.values()) * one
            )  # fmt: skip

    def wall(requests: int) -> float:
        spread = requests / concurrency * latency
        return max(spread, requests / rate_limit) if rate_limit else spread

    models = sorted({model or kind for kind, model in kinds})
    price_pairs = set(prices.values())
    inp, out = next(iter(price_pairs)) if len(price_pairs) == 1 else (None, None)
    notes = [
        "requests at least: first attempts only (shared between pipelines as the driver "
        "shares them); at most: every re-prompt too (feedback re-prompts counted per pipeline)",
        "not taken into account: an answer cache, a resumed run log, the backend's retries; "
        "wall time excludes judging, repair searches and critic rounds",
    ]
    if cost_min is None:
        notes.append(
            f"cost unknown: litellm has no price for {', '.join(models)} (or it is not a "
            f"litellm model); --max-cost cannot be kept either"
        )
    return SweepEstimate(
        pipelines=rows,
        images=len(samples),
        draws=draws,
        requests_min=total_min,
        requests_max=total_max,
        concurrency=concurrency,
        latency_s=latency,
        rate_limit=rate_limit,
        wall_min_s=wall(total_min),
        wall_max_s=wall(total_max),
        model=", ".join(models),
        input_usd_per_token=inp,
        output_usd_per_token=out,
        cost_min_usd=cost_min,
        cost_max_usd=cost_max,
        output_tokens=output_tokens,
        image_tokens=image_tokens,
        notes=notes,
    )


def _reprompt_tokens(initial: float, attempt: int, feedback: bool, output_tokens: int) -> float:
    """Prompt tokens of attempt ``attempt`` (0: the first): a re-prompt with feedback carries
    every earlier answer and report."""
    return initial + (attempt * (output_tokens + FEEDBACK_TOKENS) if feedback else 0)


def estimate_evaluate(
    dataset: Dataset | str | os.PathLike[str],
    *,
    draws: int = 1,
    concurrency: int = 8,
    rate_limit: float | None = None,
    limit: int | None = None,
    latency_s: float | None = None,
    output_tokens: int = OUTPUT_TOKENS,
    image_tokens: int = IMAGE_TOKENS,
    **pipeline_options: Any,
) -> SweepEstimate:
    """``estimate_sweep`` of the pipelines that ``evaluate`` would run with the same arguments
    (``config``, the backend options, ``strategies``, ``prompts``, ``critics``,
    ``critic_rounds``, ``samples``:
    ``sweep.evaluation_pipelines``): ``prompt2craft evaluate MANIFEST --dry-run``. No request
    is made and nothing is written (no run folder, lock or log)."""
    from prompt2craft.evaluation.sweep import evaluation_pipelines

    return estimate_sweep(
        evaluation_pipelines(**pipeline_options),
        dataset,
        draws=draws,
        concurrency=concurrency,
        rate_limit=rate_limit,
        limit=limit,
        latency_s=latency_s,
        output_tokens=output_tokens,
        image_tokens=image_tokens,
    )
