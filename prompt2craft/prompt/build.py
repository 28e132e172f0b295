"""The LLM prompt: templates, the initial prompt (text and image) and the two re-prompt forms."""

from __future__ import annotations

import copy
import dataclasses
import json
import string
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from prompt2craft.errors import ConfigurationError
from prompt2craft.files import read_bounded
from prompt2craft.model.category import Category, adapt_template, get_category
from prompt2craft.model.exchange import LLMRequest
from prompt2craft.model.reports import Failure, StageReport
from prompt2craft.model.rules import Rule
from prompt2craft.model.scene import Scene, default_scene
from prompt2craft.prompt.image import DEFAULT_MAX_SIDE_PX, EncodedImage, ImageInput, encode_image
from prompt2craft.stages.physics.functions.base import function_tests
from prompt2craft.suggest import close_matches

PLACEHOLDERS: dict[str, frozenset[str]] = {
    "system": frozenset({"category", "function"}),
    "initial": frozenset(
        {
            "category",
            "function",
            "function_description",
            "subject",
            "template",
            "objects",
            "minimal_parts",
            "constraint",
            "format",
            "coordinates",
            "rules",
        }
    ),
    "feedback": frozenset({"stage", "codes", "feedback"}),
}
"""The ``$placeholders`` each template may use (any of them may be left out)."""

REFERENCE_TEXTS = ("format", "coordinates")
"""The plain texts (no placeholders) that fill ``$format`` and ``$coordinates``."""

PROMPT_SETS = {"default": "default", "paper": "paper"}
"""The packaged prompt sets, by name -> folder of ``prompt2craft/data/prompts``: ``"default"``
(ours: the paper's inputs plus a system message, the function test's description, every judge
rule, coordinates and a field-by-field format) and ``"paper"`` (exactly what the paper's prompt
holds: image, template, heuristics, function name, objects, coordinate system and the Appendix A
format, no system message). ``docs/prompts.md`` shows the difference."""

STAGE_WORDS = {
    "format": "format validation",
    "position": "collision and position validation",
    "physics": "physics simulation",
    "llm": "generation",
}
"""How the feedback text names each stage (``$stage``)."""

GENERIC_FUNCTION_DESCRIPTION = (
    "The craft is tested in a physics simulation; the parts with exec_function true must "
    "perform the function '{function}' while the craft stays stable and in one piece."
)
"""``$function_description`` for a function that has no registered function test.

A registered test describes itself (``FunctionTest.describe()``: the ``description`` of hit,
support and rolling, a plain function's docstring), so a test registered in a notebook is
described to the LLM too."""

MAX_TEMPLATE_FILE_BYTES = 1024 * 1024
"""The largest prompt template file read (bytes), checked before reading."""

_TEMPLATE_FILES = {name: f"{name}.txt" for name in (*PLACEHOLDERS, *REFERENCE_TEXTS)}


@cache
def _resource(prompt_set: str, name: str) -> str:
    """A packaged text from ``prompt2craft/data/prompts/<set>`` (without its final newline)."""
    folder = resources.files("prompt2craft") / "data" / "prompts" / PROMPT_SETS[prompt_set]
    return (folder / name).read_text("utf-8").rstrip("\n")


@dataclass(frozen=True)
class PromptTemplates:
    """A prompt set: three ``string.Template`` texts with ``$placeholders`` and the two
    reference texts they may include.

    Write ``$$`` for a literal ``$`` in a template. Each template may only use its own
    placeholders (``PLACEHOLDERS``); that is checked when the object is made, including by
    ``dataclasses.replace(templates, initial=...)``.

    Attributes:
        system: The system message: the LLM's role (``$category``, ``$function``); an empty
            text sends no system message (the paper's set).
        initial: The first user message: task, inputs and output format.
        feedback: The user message of a re-prompt with feedback (``$stage``, ``$codes``,
            ``$feedback``).
        format: The plan format, field by field (plain text for ``$format``).
        coordinates: The coordinate system (plain text for ``$coordinates``).
    """

    system: str
    initial: str
    feedback: str
    format: str = ""
    coordinates: str = ""

    def __post_init__(self) -> None:
        for name, allowed in PLACEHOLDERS.items():
            _check_template(name, getattr(self, name), allowed)
        for name in REFERENCE_TEXTS:
            if not isinstance(getattr(self, name), str):
                raise ConfigurationError(
                    f"prompt text {name!r} must be a string, got "
                    f"{type(getattr(self, name)).__name__}"
                )

    @classmethod
    def default(cls) -> PromptTemplates:
        """Our prompt set, ``prompt2craft/data/prompts/default/``."""
        return _packaged("default")

    @classmethod
    def paper(cls) -> PromptTemplates:
        """The paper's prompt set, ``prompt2craft/data/prompts/paper/``: only what the paper's
        prompt holds (see ``PROMPT_SETS``)."""
        return _packaged("paper")

    @classmethod
    def named(cls, name: str) -> PromptTemplates:
        """A packaged prompt set by name (``PROMPT_SETS``: ``"default"`` or ``"paper"``).

        Raises:
            ConfigurationError: no set of that name (the message lists them).
        """
        if name not in PROMPT_SETS:
            close = close_matches(name, PROMPT_SETS, key=str, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigurationError(
                f"no prompt set named {name!r}{hint} (the sets: {', '.join(PROMPT_SETS)}; or "
                f"give a folder of system.txt/initial.txt/feedback.txt)"
            )
        return _packaged(name)

    @classmethod
    def from_dir(cls, path: str | Path) -> PromptTemplates:
        """Read ``system.txt``, ``initial.txt`` and/or ``feedback.txt`` from a folder.

        ``format.txt`` and ``coordinates.txt`` may be given too. Files that are absent keep the
        default set's text.

        Raises:
            ConfigurationError: the folder does not exist or holds none of the three files, a
                file cannot be read as UTF-8, or a file uses a placeholder its template does not
                allow (the message names the folder and the template).
        """
        folder = Path(path)
        if not folder.is_dir():
            raise ConfigurationError(f"prompt template folder {str(folder)!r} is not a directory")
        texts = {}
        for name, filename in _TEMPLATE_FILES.items():
            file = folder / filename
            if file.exists() or file.is_symlink():  # a FIFO or a device is refused, not skipped
                try:
                    data = read_bounded(file, MAX_TEMPLATE_FILE_BYTES, "prompt template")
                    texts[name] = data.decode("utf-8").rstrip("\n")
                except (ConfigurationError, UnicodeDecodeError) as error:
                    raise ConfigurationError(
                        f"cannot read prompt template {str(file)!r}: {error}"
                    ) from None
        if not texts:
            raise ConfigurationError(
                f"prompt template folder {str(folder)!r} holds none of "
                f"{', '.join(_TEMPLATE_FILES.values())}"
            )
        try:
            return dataclasses.replace(cls.default(), **texts)
        except ConfigurationError as error:
            raise ConfigurationError(f"{folder}: {error}") from None


@cache
def _packaged(prompt_set: str) -> PromptTemplates:
    return PromptTemplates(
        **{name: _resource(prompt_set, file) for name, file in _TEMPLATE_FILES.items()}
    )


def _check_template(name: str, text: str, allowed: frozenset[str]) -> None:
    shown = ", ".join(f"${placeholder}" for placeholder in sorted(allowed)) or "none"
    if not isinstance(text, str):
        raise ConfigurationError(
            f"prompt template {name!r} must be a string, got {type(text).__name__}"
        )
    for match in string.Template.pattern.finditer(text):
        if match.group("invalid") is not None:
            line = text.count("\n", 0, match.start()) + 1
            raise ConfigurationError(
                f"prompt template {name!r} has a '$' on line {line} that starts no placeholder; "
                f"write $$ for a literal '$' (allowed placeholders: {shown})"
            )
        placeholder = match.group("named") or match.group("braced")
        if placeholder is not None and placeholder not in allowed:
            close = close_matches(placeholder, allowed, key=str, n=1)
            hint = f"; did you mean ${close[0]}?" if close else ""
            raise ConfigurationError(
                f"prompt template {name!r} uses ${placeholder}, which is not one of its "
                f"placeholders{hint} (allowed placeholders: {shown}; write $$ for a literal '$')"
            )


@dataclass(frozen=True)
class Prompt:
    """The chat messages of one attempt, and how to make the next attempt's prompt.

    Attributes:
        messages: OpenAI-style chat messages (JSON-serialisable): a system message, user
            messages whose content is a list of ``text`` and ``image_url`` parts, and (in a
            re-prompt with feedback) the assistant's earlier answers.
        category: The object category.
        function: The target function.
        attempt: 0 for the initial prompt, +1 per re-prompt.
        feedback_given: True when the last user message is failure feedback.
        image: The image sent in the initial message, or None for a text-only prompt.
        templates: The templates the messages were rendered from (used by ``with_feedback``).
        warnings: What the caller should know about the prompt, e.g. that the category's
            template was adapted to the scene (``adapt_template``).
        template: The template plan the prompt shows (paper JSON), for offline planners.
    """

    messages: tuple[dict[str, Any], ...]
    category: str
    function: str
    attempt: int = 0
    feedback_given: bool = False
    image: EncodedImage | None = None
    templates: PromptTemplates = field(default_factory=PromptTemplates.default)
    warnings: tuple[str, ...] = ()
    template: str | None = None

    @property
    def text(self) -> str:
        """Every message as text, an image shown as ``[image: image/png 640x480]``."""
        return "\n\n".join(
            f"=== {message['role']} ===\n{self._content_text(message['content'])}"
            for message in self.messages
        )

    def _content_text(self, content: str | list[dict[str, Any]]) -> str:
        if isinstance(content, str):
            return content
        lines = []
        for part in content:
            if part["type"] == "text":
                lines.append(part["text"])
            elif self.image is not None and part["image_url"]["url"] == self.image.data_url:
                lines.append(f"[image: {self.image.mime} {self.image.width}x{self.image.height}]")
            else:
                lines.append("[image]")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.text

    def __repr__(self) -> str:
        image = f"{self.image.mime} {self.image.width}x{self.image.height}" if self.image else None
        return (
            f"Prompt(category={self.category!r}, function={self.function!r}, "
            f"attempt={self.attempt}, feedback_given={self.feedback_given}, "
            f"messages={len(self.messages)}, image={image!r})"
        )

    def to_messages(self) -> list[dict[str, Any]]:
        """A deep copy of the messages, as a list (safe to mutate or send)."""
        return copy.deepcopy(list(self.messages))

    def to_request(self, *, seed: int | None = None) -> LLMRequest:
        """The backend request for this prompt (messages, category, function and attempt).

        Args:
            seed: Sampling seed, forwarded where the provider supports it.
        """
        return LLMRequest(
            messages=self.messages,
            category=self.category,
            function=self.function,
            attempt=self.attempt,
            seed=seed,
            template=self.template,
        )

    def again(self) -> Prompt:
        """The re-prompt without feedback: the initial input again, nothing from earlier attempts.

        Returns:
            The initial messages (system and first user message) with ``attempt + 1``.
        """
        first_answer = next(
            (i for i, message in enumerate(self.messages) if message["role"] == "assistant"),
            len(self.messages),
        )
        return dataclasses.replace(
            self,
            messages=self.messages[:first_answer],
            attempt=self.attempt + 1,
            feedback_given=False,
        )

    def with_feedback(
        self, previous_answer: str, report: StageReport | Sequence[Failure]
    ) -> Prompt:
        """The re-prompt with feedback: the history, the failed answer and what went wrong.

        Args:
            previous_answer: The LLM's raw answer to this prompt (sent back verbatim; an empty
                answer is sent as ``(empty answer)``, since providers refuse empty turns).
            report: The failed stage's report, or its failures.

        Returns:
            This prompt's messages, plus the answer as an assistant turn and a user message
            rendered from the feedback template, with ``attempt + 1``.

        Raises:
            ConfigurationError: the report has no failure.
        """
        if isinstance(report, StageReport):
            stages: list[str] = [report.stage]
            failures, feedback = report.failures, report.feedback()
        else:
            failures = tuple(report)
            stages = list(dict.fromkeys(failure.stage for failure in failures))
            # The same form as StageReport.feedback(), for failures gathered by hand.
            feedback = "\n".join(f"- {failure.message}" for failure in failures)
        if not failures:
            raise ConfigurationError(
                "with_feedback needs a failed stage: the report has no failures"
            )
        hints = category_hints(failures, self._template_parts(), self.category)
        if hints:
            feedback = "\n".join([feedback, *(f"- {hint}" for hint in hints)])
        text = string.Template(self.templates.feedback).substitute(
            stage=" and ".join(STAGE_WORDS.get(stage, stage) for stage in stages),
            codes=", ".join(failure.code for failure in failures),
            feedback=feedback,
        )
        answer = {
            "role": "assistant",
            "content": previous_answer if previous_answer.strip() else "(empty answer)",
        }
        question = {"role": "user", "content": [{"type": "text", "text": text}]}
        return dataclasses.replace(
            self,
            messages=(*self.messages, answer, question),
            attempt=self.attempt + 1,
            feedback_given=True,
        )

    def _template_parts(self) -> list[dict[str, Any]]:
        """The parts of the template this prompt shows (paper JSON), or of the registered
        category's template; [] when neither can be read."""
        text = self.template
        if text is None:
            try:
                text = get_category(self.category).template_json()
            except Exception:  # a hand-made prompt for a category that is not registered
                return []
        try:
            parts = json.loads(text)
        except ValueError:
            return []
        return [part for part in parts if isinstance(part, dict)] if isinstance(parts, list) else []

    def with_note(self, text: str) -> Prompt:
        """The same prompt with ``text`` added to its last user message (e.g. a repair hint).

        Raises:
            ConfigurationError: the prompt has no user message, or ``text`` is empty.
        """
        if not text.strip():
            raise ConfigurationError("with_note needs a text, got an empty one")
        last = max(
            (i for i, message in enumerate(self.messages) if message["role"] == "user"),
            default=None,
        )
        if last is None:
            raise ConfigurationError("with_note needs a prompt with a user message")
        message = copy.deepcopy(self.messages[last])
        content = message["content"]
        if isinstance(content, str):
            message["content"] = f"{content}\n\n{text}"
        else:
            content.append({"type": "text", "text": text})
        messages = (*self.messages[:last], message, *self.messages[last + 1 :])
        return dataclasses.replace(self, messages=messages)


SHAPE_CODES = frozenset({"format.no_json", "format.no_parts", "format.too_deep", "format.bad_type"})
"""Codes whose feedback asks for the plan's shape: the feedback adds a part of the category's
own template as the example (the format stage does not know the category)."""

NAME_CODES = frozenset({"format.bad_name", "format.duplicate_name", "format.too_long"})
"""Codes about part names: the feedback adds the category template's names as examples."""


def category_hints(
    failures: Sequence[Failure], template_parts: Sequence[dict[str, Any]], category: str
) -> list[str]:
    """Lines added to the feedback, in the category's own terms, for failures whose message
    (built without the category) needs an example: a part of the category's template for the
    plan's shape, its part names, its function parts. [] when none applies (e.g. for a bus's
    ``format.no_json``: ``Example part, from the bus template: {"Name": "Body_1", ...}``).
    """
    codes = {failure.code for failure in failures}
    parts = [part for part in template_parts if isinstance(part.get("Name"), str)]
    if not parts:
        return []
    hints = []
    if codes & SHAPE_CODES:
        example = json.dumps(parts[0], ensure_ascii=False)
        hints.append(f"Example part, from the {category} template: {example}")
    if codes & NAME_CODES:
        names = ", ".join(repr(part["Name"]) for part in parts[:6])
        hints.append(
            f"Name parts as the {category} template does (part type + '_' + numeral): {names}."
        )
    if "format.no_function_part" in codes:
        active = [part["Name"] for part in parts if part.get("exec_function") is True]
        if active:
            names = ", ".join(repr(name) for name in active)
            hints.append(
                f"In the {category} template the part(s) with exec_function true: {names}."
            )
    return hints


def render_rules(rules: Sequence[Rule]) -> str:
    """The rules as the prompt's ``$rules`` shows them: one ``- text`` line each."""
    return "\n".join(f"- {rule.text}" for rule in rules)


def describe_function(function: str, function_test: Any = None) -> str:
    """What the physics test of ``function`` checks, as the prompt says it.

    Args:
        function: The target function; the test registered under that name describes it
            (``function_tests.build(function).describe()``); a function without a registered
            test gets ``GENERIC_FUNCTION_DESCRIPTION``.
        function_test: The test to describe instead: a registered name, a spec
            ``{"type": name, **options}`` (options may change the sentence, e.g. rolling's
            distance) or a ``FunctionTest`` object.

    Raises:
        UnknownComponentError: ``function_test`` names no registered test.
        ConfigurationError: ``function_test`` is a spec with bad options.
    """
    if function_test is None:
        if function not in function_tests:
            return GENERIC_FUNCTION_DESCRIPTION.format(function=function)
        function_test = function
    test = function_tests.build(function_test)
    describe = getattr(test, "describe", None)
    text = describe() if callable(describe) else getattr(test, "description", "")
    if not isinstance(text, str) or not text.strip():
        return GENERIC_FUNCTION_DESCRIPTION.format(function=function)
    return text.strip()


def build_prompt(
    category: Category | str,
    image: ImageInput | EncodedImage | None = None,
    *,
    scene: Scene | None = None,
    function: str | None = None,
    templates: PromptTemplates | None = None,
    max_side_px: int = DEFAULT_MAX_SIDE_PX,
    function_description: str | None = None,
    function_test: Any = None,
    rules: Sequence[Rule] | None = None,
) -> Prompt:
    """The initial prompt: a system message and one user message with the text and the image.

    Args:
        category: A ``Category`` or the name of a registered one.
        image: The object's RGB image (anything ``encode_image`` takes, or an ``EncodedImage``).
            None makes a text-only prompt that asks for a typical object of the category (the
            paper always sends an image).
        scene: The available objects; the default 41-object scene when None.
        function: The target function; the category's own when None.
        templates: The prompt texts; ``PromptTemplates.default()`` when None.
        max_side_px: Longest image side sent (pixels); larger images are downscaled.
        function_description: What the function test checks, for ``$function_description``;
            when None, the sentence of ``function_test`` if given, else of the test registered
            under ``function`` (``describe_function``): register your own test and it is
            described too.
        function_test: The function test the craft will be judged by, when it is not the one
            registered under ``function``: a registered name, a spec ``{"type": name,
            **options}`` or a ``FunctionTest`` object; its ``describe()`` fills
            ``$function_description``.
        rules: The judge rules for ``$rules`` (``Judge.rules()`` of
            the judge that will judge the answers: a ``Pipeline`` passes its own); None: the
            rules of the default judge for this category, function, scene and
            ``function_test``.

    Returns:
        The prompt of attempt 0. When ``scene`` lacks objects the category's template uses,
        the template shown is adapted to it (``category.adapt_template``: each missing object
        replaced by the scene's object of the same shape with the closest dimensions), the
        prompt says so in one sentence before the template, and ``Prompt.warnings`` lists the
        replacements.

    Raises:
        UnknownComponentError: no category of that name, or ``function_test`` names no
            registered test.
        ConfigurationError: the scene has no object of a shape the template needs.
        ImageError: the image cannot be used (see ``encode_image``).
    """
    if isinstance(category, str):
        category = get_category(category)
    scene = scene if scene is not None else default_scene()
    adapted = adapt_template(category.template, scene, category=category.name)
    template = adapted.plan.to_json(indent=2)
    warnings: tuple[str, ...] = ()
    if adapted.adapted:
        template = f"{adapted.sentence()}\n{template}"
        pairs = ", ".join(f"{old} -> {new}" for old, new in adapted.replacements.items())
        warnings = (
            f"the {category.name} template uses objects scene {scene.name!r} lacks; they were "
            f"replaced by the nearest objects of the same shape ({pairs}), so the template "
            f"shown may no longer place or pass its test",
        )
    function = function or category.function
    templates = templates or PromptTemplates.default()
    if image is not None and not isinstance(image, EncodedImage):
        image = encode_image(image, max_side_px=max_side_px)
    if rules is None:
        from prompt2craft.stages.judge import Judge

        judged = function_test is not None or function in function_tests
        judge = Judge.create(function=function if judged else None, function_test=function_test)
        rules = judge.rules()
    values = {"category": category.name, "function": function}
    system = string.Template(templates.system).substitute(values)
    text = string.Template(templates.initial).substitute(
        values,
        function_description=function_description or describe_function(function, function_test),
        subject="the object in the image" if image is not None else f"a typical {category.name}",
        template=template,
        objects=scene.describe(),
        minimal_parts=json.dumps(category.heuristics.minimal_parts),
        constraint=category.heuristics.constraint,
        format=templates.format,
        coordinates=templates.coordinates,
        rules=render_rules(tuple(rules)),
    )
    content: list[dict[str, Any]] = [{"type": "text", "text": text}]
    if image is not None:
        content.append({"type": "image_url", "image_url": {"url": image.data_url}})
    messages: tuple[dict[str, Any], ...] = ({"role": "user", "content": content},)
    if system.strip():
        messages = ({"role": "system", "content": system}, *messages)
    return Prompt(
        messages=messages,
        category=category.name,
        function=function,
        image=image,
        templates=templates,
        warnings=warnings,
        template=adapted.plan.to_json(indent=2),
    )
