"""The exception hierarchy: every error prompt2craft raises derives from ``Prompt2CraftError``."""

from __future__ import annotations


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
