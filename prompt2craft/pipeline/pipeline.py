"""``Pipeline``: image → prompt → LLM → judge, re-prompts, best of N → ``CraftResult``."""

from __future__ import annotations

import asyncio
import concurrent.futures
import dataclasses
import os
import time
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from prompt2craft.errors import ConfigurationError
from prompt2craft.model.verdict import Verdict
from prompt2craft.pipeline.chain import Chain, Select, answer_here, search_here
from prompt2craft.pipeline.result import Attempt, CraftResult, CriticRound
from prompt2craft.pipeline.strategies import build_strategy
from prompt2craft.stages.judge import Judge, resolve_function_test, resolve_scene, settings_of

if TYPE_CHECKING:
    from prompt2craft.model.category import Category
    from prompt2craft.model.exchange import LLMRequest, LLMResponse
    from prompt2craft.model.scene import Scene
    from prompt2craft.prompt.build import Prompt, PromptTemplates

__all__ = ["OPTIONS", "Pipeline", "Select", "run_coroutine"]

T = TypeVar("T")

MAX_CONFIG_BYTES = 1024 * 1024
"""The largest pipeline config file read (bytes)."""

OPTIONS = (
    "backend",
    "strategy",
    "samples",
    "select",
    "concurrency",
    "scene",
    "prompts",
    "validators",
    "function_test",
    "physics",
    "limits",
    "placement",
    "cache",
    "max_image_side_px",
    "function_versions",
    "kernel",
    "api_base",
    "critic",
    "critic_rounds",
)
"""The keyword options of ``Pipeline`` (and the keys of its config; ``to_config()`` never
writes ``api_base``: it is in the backend's spec)."""


class Pipeline:
    """The paper's method as one object: prompt, LLM, stages, re-prompts, best of N.

    Every slot takes a registered name, a spec dict ``{"type": name, **options}`` or a live
    object; the pipeline builds its components once, so registering a component later never
    changes what an existing pipeline does.

    Args:
        backend: The LLM backend. A name (``"offline"``), a spec, an object, or a litellm model
            string (``"openai/o4-mini-2025-04-16"``, ``"anthropic/…"``, ``"ollama/…"``).
        strategy: The re-prompt strategy (``none``, ``resample``, ``feedback-presim``,
            ``feedback``, ``repair+resample`` or a registered one; see
            ``prompt2craft.pipeline.strategies``), checked when the pipeline is made (bad
            options, e.g. ``{"type": "repair", "max_edits": 0}``, fail here, not mid-run).
        samples: Independent chains run concurrently (best-of-N); 1 is the paper's protocol.
        select: ``"first"``: the first chain whose attempt passes wins, the others are
            cancelled; ``"best"``: every chain runs to its end and the best attempt wins. The
            score, in order: passed every stage; stage reached (physics > position > format >
            llm); fewer failures; lower sample index; earlier attempt. When no attempt passes,
            the result's ``chosen`` attempt is the best by the same score.
        concurrency: LLM requests in flight at once (default: ``samples``).
        scene: The available objects: a ``Scene``, a scene file, or None for the default.
        prompts: The prompt set: ``"default"`` (ours, None means it), ``"paper"`` (only what
            the paper's prompt holds), a folder of ``system.txt`` / ``initial.txt`` /
            ``feedback.txt`` (and ``format.txt`` / ``coordinates.txt``), or a
            ``PromptTemplates``.
        validators: Format and position validators that run (names, specs or objects); None
            for ``DEFAULT_VALIDATORS``.
        function_test: The physics test for every run (name, spec or object); None uses the
            test registered under the run's function (the category's by default), pinned to
            the versions registered when the pipeline was made.
        function_versions: Which test each function name means, e.g. ``{"hit": "hit.v2",
            "support": "support.v2", "rolling": "rolling.v2"}`` (the stricter tests for every
            category); default: the registry's (the paper's ``.v1``).
        physics: ``PhysicsSettings`` or a dict of them (paper defaults).
        limits: ``FailureLimits`` or a dict (shared physics failure thresholds).
        placement: ``PlacementSettings`` or a dict.
        cache: A folder for ``CachedBackend`` (answers on disk, keyed on the whole request);
            None for no cache.
        max_image_side_px: Longest image side sent to the LLM (pixels; default 1024).
        kernel: The geometry kernel that meshes holed parts for the position checks (a
            ``geometry_kernels`` name, spec or object); None for ``manifold`` (then the config
            has no ``kernel`` key).
        api_base: The provider's base URL, passed to the backend
            (``get_backend(backend, api_base=...)``), e.g. a local OpenAI-compatible server; it
            ends up in the backend's spec, so ``to_config()`` keeps it there. A backend that
            takes no ``api_base`` raises its own ``ConfigurationError``. ``replace(backend=...)``
            without ``api_base`` drops it.
        critic: What runs after a craft passed, to make it look more like the photo: a
            ``critics`` name (``"silhouette"``: offline edits; ``"llm"``: the backend asked
            for a revision), a spec (``{"type": "silhouette", "max_candidates": 30}``) or a
            ``Critic``; None (the default): a passing craft is final. Each round keeps a change
            only when it passes every stage and raises the silhouette IoU against the photo
            (``CraftResult.critic``; ``docs/critic.md``).
        critic_rounds: The most critic rounds (default 3 when a critic is given; a whole
            number >= 1; only with a critic).

    Example:
        >>> pipe = Pipeline("openai/o4-mini-2025-04-16", strategy="resample")  # doctest: +SKIP
        >>> result = pipe.run("hammer", image="hammer.jpg")                      # doctest: +SKIP
        >>> result.ok, result.to_pandas()                                         # doctest: +SKIP
    """

    def __init__(
        self,
        backend: Any = "offline",
        *,
        strategy: Any = "resample",
        samples: int = 1,
        select: Select = "first",
        concurrency: int | None = None,
        scene: Scene | str | os.PathLike[str] | None = None,
        prompts: PromptTemplates | str | os.PathLike[str] | None = None,
        validators: Any = None,
        function_test: Any = None,
        physics: Any = None,
        limits: Any = None,
        placement: Any = None,
        cache: str | os.PathLike[str] | None = None,
        max_image_side_px: int | None = None,
        function_versions: dict[str, str] | None = None,
        kernel: Any = None,
        api_base: str | None = None,
        critic: Any = None,
        critic_rounds: int | None = None,
    ) -> None:
        from prompt2craft.llm import get_backend
        from prompt2craft.stages.physics.functions.base import function_tests
        from prompt2craft.stages.physics.settings import PhysicsSettings
        from prompt2craft.stages.physics.simulation import FailureLimits
        from prompt2craft.stages.position.placement import PlacementSettings
        from prompt2craft.stages.validation import build_validators

        self._args: dict[str, Any] = {
            "backend": backend,
            "strategy": strategy,
            "samples": samples,
            "select": select,
            "concurrency": concurrency,
            "scene": scene,
            "prompts": prompts,
            "validators": validators,
            "function_test": function_test,
            "physics": physics,
            "limits": limits,
            "placement": placement,
            "cache": cache,
            "max_image_side_px": max_image_side_px,
            "function_versions": function_versions,
            "kernel": kernel,
            "api_base": api_base,
            "critic": critic,
            "critic_rounds": critic_rounds,
        }
        self.samples = _positive(samples, "samples")
        if select not in ("first", "best"):
            raise ConfigurationError(f"select must be 'first' or 'best', got {select!r}")
        self.select: Select = select
        self.concurrency = _positive(
            self.samples if concurrency is None else concurrency, "concurrency"
        )
        self.max_image_side_px = _positive(
            1024 if max_image_side_px is None else max_image_side_px, "max_image_side_px"
        )
        self.scene = resolve_scene(scene)
        self.prompts = _prompts(prompts)
        self.validators = tuple(
            [*build_validators("format", validators), *build_validators("position", validators)]
        )
        self.function_test = (
            resolve_function_test(function_test) if function_test is not None else None
        )
        # what each unversioned test name means now, so a later registration changes nothing
        self._tests = {
            entry.base: function_tests.entry(entry.base).name for entry in function_tests.latest()
        }
        self.function_versions = _function_versions(function_versions)
        self._tests.update(self.function_versions)
        self.physics = settings_of(PhysicsSettings, physics, "physics")
        self.limits = settings_of(FailureLimits, limits, "limits")
        self.placement = settings_of(PlacementSettings, placement, "placement")
        self.kernel = _kernel(kernel)
        self.strategy = build_strategy(strategy)
        self.critic, self.critic_rounds = _critic(critic, critic_rounds)
        options = {} if api_base is None else {"api_base": api_base}
        self.llm = get_backend(backend, **options)
        self.cache_path = Path(cache) if cache is not None else None
        if self.cache_path is not None:
            from prompt2craft.pipeline.cache import CachedBackend

            self.llm = CachedBackend(self.llm, self.cache_path)

    # ------------------------------------------------------------------ config

    @classmethod
    def from_config(cls, config: dict[str, Any] | str | os.PathLike[str]) -> Pipeline:
        """A pipeline from a config dict or a TOML file (keys: ``OPTIONS``).

        Relative paths in a file (``scene``, ``prompts``, ``cache``) are relative to the file.

        Raises:
            ConfigurationError: unreadable file, bad TOML, an unknown key (the message lists
                the accepted ones), or a bad component spec.
        """
        base: Path | None = None
        if not isinstance(config, dict):
            base = Path(config).parent
            config = _read_toml(Path(config))
        unknown = sorted(set(config) - set(OPTIONS))
        if unknown:
            raise ConfigurationError(
                f"unknown pipeline setting(s) {', '.join(map(repr, unknown))}; the settings are: "
                f"{', '.join(OPTIONS)}"
            )
        values = dict(config)
        if base is not None:
            for key in ("scene", "prompts", "cache"):
                value = values.get(key)
                named = value == "default" or (key == "prompts" and value in _prompt_set_names())
                if isinstance(value, str) and not named and not Path(value).is_absolute():
                    values[key] = str(base / value)
        return cls(**values)

    def to_config(self) -> dict[str, Any]:
        """The pipeline as plain data (specs of its components; never an API key).

        Every string is redacted (``llm.redact``): an ``api_base`` with userinfo or a key in its
        query is kept as ``https://***@host/v1?key=***`` (host and path kept), so a pipeline
        made from this config sends ``***``: give such a server's secret again (the real
        ``api_base``, or the key through ``api_key_env``) from the environment.

        Raises:
            ConfigurationError: a component was given as an object with no spec, or the scene
                or prompt templates as objects (give their files to make a config).
        """
        from prompt2craft.llm.redact import public_spec, redact_data
        from prompt2craft.registry import to_config

        backend = self.llm.backend if self.cache_path is not None else self.llm  # type: ignore[attr-defined]
        config: dict[str, Any] = {
            "backend": public_spec(to_config(backend)),
            "strategy": to_config(self.strategy),
            "samples": self.samples,
            "select": self.select,
            "concurrency": self.concurrency,
            "scene": _path_setting(self._args["scene"], "scene"),
            "prompts": _path_setting(self._args["prompts"], "prompts"),
            "validators": [to_config(v) for v in self.validators],
            "max_image_side_px": self.max_image_side_px,
        }
        if self.function_test is not None:
            config["function_test"] = _test_config(self.function_test[0])
        if self.function_versions:
            config["function_versions"] = dict(self.function_versions)
        for name in ("physics", "limits", "placement"):
            value = getattr(self, name)
            if value is not None:
                config[name] = dataclasses.asdict(value)
        if self.cache_path is not None:
            config["cache"] = str(self.cache_path)
        if self.kernel is not None:
            config["kernel"] = to_config(self.kernel)
        if self.critic is not None:  # a pipeline without one writes the config it always did
            config["critic"] = to_config(self.critic)
            config["critic_rounds"] = self.critic_rounds
        redacted: dict[str, Any] = redact_data(config)  # no secret in any form, anywhere
        return redacted

    def save_config(self, path: str | os.PathLike[str]) -> Path:
        """Write ``to_config()`` as a TOML file (atomically)."""
        from prompt2craft.files import write_text_atomic
        from prompt2craft.pipeline.toml_writer import dumps

        return write_text_atomic(path, dumps(self.to_config()))

    def replace(self, **changes: Any) -> Pipeline:
        """A new pipeline with some options changed, e.g. ``pipe.replace(strategy="none")``.

        A new ``backend`` without ``api_base`` drops the old ``api_base`` (it was the old
        backend's); ``critic=None`` without ``critic_rounds`` drops the old rounds."""
        unknown = sorted(set(changes) - set(OPTIONS))
        if unknown:
            raise ConfigurationError(
                f"Pipeline has no option {', '.join(map(repr, unknown))}; options: "
                f"{', '.join(OPTIONS)}"
            )
        args = {**self._args, **changes}
        if "backend" in changes and "api_base" not in changes:
            args["api_base"] = None
        if "critic" in changes and changes["critic"] is None and "critic_rounds" not in changes:
            args["critic_rounds"] = None
        return Pipeline(**args)

    @property
    def prompt_set(self) -> str:
        """The prompt set's name: ``"default"``, ``"paper"``, a folder's name, or ``"custom"``
        for ``PromptTemplates`` given as an object."""
        value = self._args["prompts"]
        if value is None:
            return "default"
        if isinstance(value, str | os.PathLike):
            return value if value in _prompt_set_names() else Path(value).name
        return "custom"

    def __repr__(self) -> str:
        test = self.function_test[1] if self.function_test else "the category's"
        critic = ""
        if self.critic is not None:
            from prompt2craft.pipeline.critics import critic_name

            critic = f", critic={critic_name(self.critic)!r}, critic_rounds={self.critic_rounds}"
        return (
            f"Pipeline(backend={self.llm!r}, strategy={self.strategy!r}, samples={self.samples}, "
            f"select={self.select!r}, function_test={test}, scene={self.scene.name!r}, "
            f"prompts={self.prompt_set!r}{critic})"
        )

    # ------------------------------------------------------------------ judging

    def judge_for(self, category: Category | str, function: str | None = None) -> Judge:
        """The judge this pipeline uses for a category (and function)."""
        from prompt2craft.model.category import get_category

        chosen = get_category(category) if isinstance(category, str) else category
        if self.function_test is not None:
            spec, name = self.function_test
        else:
            wanted = function or chosen.function
            spec, name = resolve_function_test(self._tests.get(wanted, wanted))
        return Judge(
            scene=self.scene,
            validators=self.validators,
            function_test=spec,
            function_test_name=name,
            physics=self.physics,
            limits=self.limits,
            placement=self.placement,
            **({} if self.kernel is None else {"kernel": self.kernel}),
            category=chosen.name,
        )

    def build_prompt(
        self,
        category: Category | str,
        image: Any = None,
        *,
        function: str | None = None,
        judge: Judge | None = None,
    ) -> Prompt:
        """The initial prompt this pipeline sends for a category: its prompt set, scene and
        image size, the description and the rules of the judge that will judge the answers.

        Args:
            category: A ``Category`` or the name of a registered one.
            image: The object's image (anything ``encode_image`` takes), or None for a
                text-only prompt.
            function: The target function; the category's own when None.
            judge: The judge the rules come from (``judge_for(category, function)`` when None).
        """
        from prompt2craft.model.category import get_category
        from prompt2craft.prompt.build import build_prompt

        chosen = get_category(category) if isinstance(category, str) else category
        judge = judge if judge is not None else self.judge_for(chosen, function)
        return build_prompt(
            chosen,
            image,
            scene=self.scene,
            function=function or chosen.function,
            templates=self.prompts,
            max_side_px=self.max_image_side_px,
            function_description=judge.describe_function(),
            rules=judge.rules(),
        )

    def judge(
        self, answer: Any, category: Category | str, *, function: str | None = None, seed: int = 0
    ) -> Verdict:
        """Judge one answer with this pipeline's stages (no LLM call)."""
        return self.judge_for(category, function)(answer, seed=seed)

    # ------------------------------------------------------------------ running

    def run(
        self,
        category: Category | str,
        image: Any = None,
        function: str | None = None,
        seed: int = 0,
        on_attempt: Callable[[Attempt], None] | None = None,
        on_critic_round: Callable[[CriticRound], None] | None = None,
    ) -> CraftResult:
        """Generate a craft: see ``arun``. Works inside a running event loop too (Jupyter)."""
        return run_coroutine(
            self.arun(
                category,
                image=image,
                function=function,
                seed=seed,
                on_attempt=on_attempt,
                on_critic_round=on_critic_round,
            )
        )

    async def arun(
        self,
        category: Category | str,
        image: Any = None,
        function: str | None = None,
        seed: int = 0,
        on_attempt: Callable[[Attempt], None] | None = None,
        on_critic_round: Callable[[CriticRound], None] | None = None,
    ) -> CraftResult:
        """Generate a craft for ``category`` from ``image``, re-prompting as the strategy says.

        Args:
            category: A category name or object (template, heuristics, function).
            image: The object's photo (path, bytes, PIL image or array); None for a text-only
                prompt (a typical object of the category).
            function: The target function (default: the category's).
            seed: The run's seed: sent with each request (``LLMRequest.seed``; the offline
                planner's variations and the cache key use it) and the physics tests' seed.
            on_attempt: Called with each ``Attempt`` of the chains as it finishes (e.g. to
                print progress); a critic's kept changes are attempts too, reported through
                ``on_critic_round``.
            on_critic_round: Called with each ``CriticRound`` as it finishes (from the worker
                thread the critic runs on).

        Returns:
            A ``CraftResult`` with every attempt; ``ok`` when one passed every stage. With a
            critic, the chosen passing craft is then improved for up to ``critic_rounds``
            rounds: the rounds are ``result.critic``, a kept change is an attempt of its own
            (``source == "critic"``) and the result's ``final`` craft.

        Raises:
            LLMError: the provider failed (authentication, unreachable, retries exhausted).
            ImageError: the image cannot be used.
            InternalError: judging an answer (or a repair search) failed inside prompt2craft
                (kernel, coal, decomposition, MuJoCo): the run stops there; that attempt is not
                recorded as a failure and nothing about it is sent to the LLM.
        """
        from prompt2craft.model.category import get_category

        start = time.perf_counter()
        chosen = get_category(category) if isinstance(category, str) else category
        judge = self.judge_for(chosen, function)
        prompt = self.build_prompt(chosen, image, function=function, judge=judge)
        gate = asyncio.Semaphore(self.concurrency)

        async def complete(request: LLMRequest) -> LLMResponse:
            async with gate:
                return await self.acomplete(request)

        chain = Chain(
            strategy=self.strategy,
            seed=seed,
            answer=answer_here(complete, judge, seed),
            search=search_here(judge, seed),
            on_attempt=on_attempt,
        )
        attempts, best = await chain.best_of(prompt, range(self.samples), self.select)
        rounds: list[CriticRound] = []
        if self.critic is not None and best is not None and best.ok:
            from prompt2craft.pipeline.critics import critique

            loop = asyncio.get_running_loop()

            def complete_here(request: LLMRequest) -> LLMResponse:
                # the critic runs on a worker thread: its requests go through this loop's gate
                return asyncio.run_coroutine_threadsafe(complete(request), loop).result()

            kept, rounds = await asyncio.to_thread(
                critique,
                self.critic,
                self.critic_rounds,
                best,
                judge=judge,
                seed=seed,
                image=image,
                category=chosen,
                prompt=prompt,
                complete=complete_here,
                on_round=on_critic_round,
            )
            attempts.extend(kept)
        return CraftResult(
            category=chosen.name,
            function=function or chosen.function,
            function_test=judge.function_test_name,
            ok=best is not None and best.ok,
            chosen=(best.sample, best.number) if best is not None else None,
            attempts=tuple(attempts),
            seed=seed,
            config=self._config_or_empty(),
            wall_s=time.perf_counter() - start,
            critic=tuple(rounds),
        )

    async def acomplete(self, request: LLMRequest) -> LLMResponse:
        """One request through this pipeline's backend (its ``acomplete``, else ``complete`` on
        a thread), checked to be an ``LLMResponse``, with the latency measured when the backend
        did not set it (and the answer was not cached).

        Raises:
            LLMError: the backend failed or returned something else.
        """
        start = time.perf_counter()
        if hasattr(self.llm, "acomplete"):
            response = await self.llm.acomplete(request)
        else:
            response = await asyncio.to_thread(self.llm.complete, request)
        from prompt2craft.model.exchange import LLMResponse

        if not isinstance(response, LLMResponse):
            from prompt2craft.errors import LLMError

            raise LLMError(
                f"backend {self.llm!r} returned {type(response).__name__}, not an LLMResponse"
            )
        if not response.cached and not response.latency_s:
            response = response.model_copy(update={"latency_s": time.perf_counter() - start})
        return response

    def _config_or_empty(self) -> dict[str, Any]:
        try:
            return self.to_config()
        except ConfigurationError:  # a live object without a spec: the result says so
            return {"note": "this pipeline holds components without a spec (live objects)"}


def run_coroutine(coroutine: Coroutine[Any, Any, T]) -> T:
    """Run ``coroutine`` to completion from synchronous code, also where an event loop is
    already running in this thread (Jupyter): then on a loop of its own in another thread."""
    try:
        asyncio.get_running_loop()
    except RuntimeError:
        return asyncio.run(coroutine)
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, coroutine).result()


def _function_versions(value: Any) -> dict[str, str]:
    """``{"hit": "hit.v2", ...}``: the test each function name means, resolved to exact names."""
    from prompt2craft.stages.physics.functions.base import function_tests

    if value is None:
        return {}
    if not isinstance(value, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in value.items()
    ):
        raise ConfigurationError(
            "function_versions maps a function name to a registered test name, e.g. "
            f'{{"hit": "hit.v2", "support": "support.v2"}}; got {value!r}'
        )
    return {function: function_tests.entry(name).name for function, name in value.items()}


def _critic(value: Any, rounds: Any) -> tuple[Any, int]:
    """The critic built once (None: none) and its rounds (0 without a critic)."""
    if value is None:
        if rounds is not None:
            raise ConfigurationError(
                f"critic_rounds={rounds!r} was given without a critic: give critic='silhouette' "
                f"(or 'llm', or a registered critic) too, or leave critic_rounds out"
            )
        return None, 0
    from prompt2craft.pipeline.critics import DEFAULT_CRITIC_ROUNDS, build_critic

    if rounds is None:
        rounds = DEFAULT_CRITIC_ROUNDS
    if isinstance(rounds, bool) or not isinstance(rounds, int) or rounds < 1:
        raise ConfigurationError(
            f"critic_rounds must be a whole number >= 1 (the most rounds the critic runs after a "
            f"craft passed), got {rounds!r}"
        )
    return build_critic(value), rounds


def _kernel(value: Any) -> Any:
    """The geometry kernel built once (so a later registration changes nothing), or None."""
    if value is None:
        return None
    from prompt2craft.stages.position.kernel import geometry_kernels

    return geometry_kernels.build(value)


def _positive(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigurationError(f"{name} must be a whole number >= 1, got {value!r}")
    return value


def _prompts(value: Any) -> PromptTemplates:
    from prompt2craft.prompt.build import PROMPT_SETS, PromptTemplates

    if value is None:
        return PromptTemplates.default()
    if isinstance(value, PromptTemplates):
        return value
    if isinstance(value, str) and value in PROMPT_SETS:
        return PromptTemplates.named(value)
    if isinstance(value, str | os.PathLike):
        return PromptTemplates.from_dir(Path(value))
    raise ConfigurationError(
        f"prompts must be a PromptTemplates, a prompt set's name ({', '.join(PROMPT_SETS)}) or "
        f"a folder of prompt templates; got {type(value).__name__}"
    )


def _prompt_set_names() -> tuple[str, ...]:
    from prompt2craft.prompt.build import PROMPT_SETS

    return tuple(PROMPT_SETS)


def _path_setting(value: Any, name: str) -> str:
    if value is None or value == "default":
        return "default"
    if isinstance(value, str | os.PathLike):
        return str(value)
    raise ConfigurationError(
        f"the {name} was given as an object, which a config cannot hold: give the path of its "
        f"file (or folder) instead"
    )


def _test_config(test: Any) -> dict[str, Any]:
    from prompt2craft.registry import to_config

    return dict(test) if isinstance(test, dict) else to_config(test)


def _read_toml(path: Path) -> dict[str, Any]:

    import tomllib

    from prompt2craft.files import check_toml_keys, read_bounded

    data = read_bounded(path, MAX_CONFIG_BYTES, "pipeline config")
    try:
        text = data.decode("utf-8")
        check_toml_keys(text, f"pipeline config {path}")  # tomllib is quadratic in key depth
        return tomllib.loads(text)
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError) as error:
        raise ConfigurationError(f"cannot read the pipeline config {path}: {error}") from None
