"""The exception hierarchy: every error prompt2craft raises derives from ``Prompt2CraftError``.

Every public exception class is defined here (``tests/package/test_facade.py`` checks it); another
module may define only a private control-flow exception (``_Stop``) that its stage catches.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence


class Prompt2CraftError(Exception):
    """Base class of every error raised by prompt2craft.

    Messages say what was wrong, what is allowed and how to fix it.
    """


class ConfigurationError(Prompt2CraftError, ValueError):
    """A setting, argument or name given by the user is not allowed."""


class SceneError(Prompt2CraftError, ValueError):
    """A scene file or scene object is malformed; the message names the file and location."""


class CategoryError(Prompt2CraftError, ValueError):
    """A category file (template plus heuristics) is malformed."""


class ImageError(Prompt2CraftError, ValueError):
    """An input image cannot be read or is not PNG, JPEG or WebP."""


class RegistryError(Prompt2CraftError):
    """Registration was refused (bad name, duplicate from another origin, failed check)."""


class DuplicateRegistrationError(RegistryError, ValueError):
    """A name is already registered from a different origin and ``override=True`` was not given."""


class UnknownComponentError(Prompt2CraftError, LookupError):
    """A registry has no component of that name; the message lists close matches and all names."""


class PluginLoadError(RegistryError, ImportError):
    """A third-party entry point could not be loaded."""


class LLMError(Prompt2CraftError, RuntimeError):
    """An LLM backend could not produce an answer (not a malformed answer: that is a failure)."""


class LLMAuthenticationError(LLMError):
    """The provider refused the credentials (HTTP 401/403): never retried."""


class LLMBadRequestError(LLMError):
    """The provider refused the request itself (HTTP 400/404/422: model name, parameters)."""


class LLMConnectionError(LLMError):
    """The provider could not be reached (DNS, refused connection, TLS): check the URL."""


class LLMRateLimitError(LLMError):
    """The provider kept answering 429 (rate limit or quota) after every retry."""


class LLMTimeoutError(LLMError):
    """The provider did not answer within the timeout, after every retry."""


class LLMServerError(LLMError):
    """The provider kept failing with HTTP 5xx after every retry."""


class NetworkGuardError(LLMError):
    """A network LLM call was refused by the guard (tests allow only the loopback server)."""


class InternalError(Prompt2CraftError, RuntimeError):
    """prompt2craft itself failed, not the plan it judged: a geometry kernel, a MuJoCo model
    build, a convex decomposition or a GL context raised, or an installed library no longer
    behaves as we call it. Never a verdict and never feedback to the LLM: ``judge`` raises it,
    the CLI exits 70, a sweep records the trial as an ``error``.

    Attributes:
        component: What failed (``"geometry kernel 'manifold'"``, ``"MuJoCo model build"``…).
    """

    def __init__(self, message: str, *, component: str | None = None) -> None:
        super().__init__(message)
        self.component = component

    # No ``__reduce__`` needed: ``BaseException.__reduce__`` gives ``(type, args, __dict__)``,
    # so ``component`` survives pickling to and from process and Dask workers (tested).


class EditError(Prompt2CraftError, ValueError):
    """A plan edit (``model/edits.py``) that is malformed, or that does not fit the plan it is
    applied to."""


class DatasetError(ConfigurationError):
    """A manifest or dataset folder that cannot be used; the message names the row and column."""


class MeshError(Prompt2CraftError, ValueError):
    """A mesh cannot be used for evaluation: missing or unreadable file, unknown format, no faces,
    zero area, non-finite vertices or a degenerate bounding box."""


class RunLogError(ConfigurationError):
    """A run log that cannot be read or does not belong to this sweep."""


class SweepAborted(Prompt2CraftError, RuntimeError):
    """Too many trials of a sweep failed (``LLMError`` or ``InternalError``): it stopped (see
    ``max_error_rate``); the run log keeps every finished trial and a resume goes on."""


class CraftModelError(Prompt2CraftError, ValueError):
    """An assembly cannot be turned into a MuJoCo model by a documented rule (the message names
    the part and why): a hole layout ``decomposable`` refuses, or no parts at all."""


class RenderError(Prompt2CraftError, RuntimeError):
    """No OpenGL backend could render offscreen (the message says what was tried and the fix)."""


class RenderInternalError(RenderError, InternalError):
    """The OpenGL context was created but drawing a frame failed: not a setup problem that a
    package fixes, so an ``InternalError`` too (``component`` names the backend)."""


MAX_DETAIL_CHARS = 400
"""The most characters of the original exception's message kept in an ``InternalError``."""


def internal_error(
    component: str,
    error: BaseException,
    *,
    parts: Sequence[str] = (),
    library: str | None = None,
    outcome: str = "the answer was not judged",
) -> InternalError:
    """An ``InternalError`` for ``error``, raised inside ``component`` while judging.

    The message is one line: the component, the part(s), the original exception's type and
    message, the installed version of ``library`` (a distribution name: ``manifold3d``,
    ``coal``, ``mujoco``), and that it is prompt2craft's failure, not the plan's, then
    ``outcome``. Raise it ``from error`` so the traceback keeps the cause.
    """
    detail = " ".join(str(error).split())
    if len(detail) > MAX_DETAIL_CHARS:
        detail = detail[: MAX_DETAIL_CHARS - 3] + "..."
    where = ""
    if parts:
        names = ", ".join(f"'{name}'" for name in parts)
        where = f" on part{'s' if len(parts) > 1 else ''} {names}"
    versions = ""
    if library is not None:
        from importlib import metadata

        try:
            versions = f" ({library} {metadata.version(library)})"
        except metadata.PackageNotFoundError:
            versions = f" ({library}, version unknown)"
    message = (
        f"{component} failed{where}: {type(error).__name__}: {detail or '(no message)'}"
        f"{versions}. This is prompt2craft's failure, not the plan's: {outcome}"
    )
    return InternalError(message, component=component)


@contextlib.contextmanager
def internal_errors(
    component: str,
    *parts: str,
    library: str | None,
    keep: tuple[type[BaseException], ...] = (),
) -> Iterator[None]:
    """Raise whatever the block raises as an ``InternalError`` of ``component`` on ``parts``
    (see ``internal_error``); an ``InternalError`` and the ``keep`` types (e.g. a documented
    rejection) pass unchanged."""
    passing: tuple[type[BaseException], ...] = (InternalError, *keep)
    try:
        yield
    except Exception as error:
        if isinstance(error, passing):
            raise
        raise internal_error(component, error, parts=parts, library=library) from error
