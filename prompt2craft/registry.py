"""The extension-point machinery: the generic ``Registry``, specs and ``to_config`` (each registry
instance lives with its protocol: ``llm.base``, ``stages.validation``, …).

Names are lowercase and versioned (``rolling.v1``); ``get("rolling")`` returns the latest version
(``-`` is read as ``_``, so ``feedback-presim`` finds ``feedback_presim.v1``). Entries are
factories (a class or a function) whose keyword parameters are the component's options;
``build(spec)`` makes a component from a name, a spec ``{"type": name, **options}`` or a live
object, and ``to_config(component)`` gives the spec back. Built-in components are registered when
a registry is first used (their modules are light); third-party packages register through the
entry-point group ``prompt2craft.<kind>``, read lazily on the first lookup miss or listing.
"""

from __future__ import annotations

import contextlib
import copy
import html
import importlib
import inspect
import re
import threading
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from importlib import metadata
from typing import Any, Generic, TypeVar, overload

from prompt2craft.errors import (
    ConfigurationError,
    DuplicateRegistrationError,
    PluginLoadError,
    Prompt2CraftError,
    RegistryError,
    UnknownComponentError,
)
from prompt2craft.suggest import close_matches, did_you_mean

T = TypeVar("T")
R = TypeVar("R")
"""What ``register`` is given (and returns): the object, checked when registered."""

VERSIONED_NAME = re.compile(r"^[a-z][a-z0-9_]*(?:\.[a-z][a-z0-9_]*)*\.v[0-9]+$")
PLAIN_NAME = re.compile(r"^[a-z][a-z0-9_]*(?:\.[a-z][a-z0-9_]*)*$")


@dataclass(frozen=True)
class Entry(Generic[T]):
    """One registered component."""

    name: str
    obj: T
    origin: str
    source: str  # "builtin", "user" or "entry point"

    @property
    def base(self) -> str:
        """The name without its ``.vN`` suffix."""
        return split_version(self.name)[0]

    @property
    def version(self) -> int | None:
        """The ``N`` of ``.vN``, or None for an unversioned name."""
        return split_version(self.name)[1]

    @property
    def summary(self) -> str:
        """The component's ``description`` text if it has one, else its docstring's first line."""
        description = getattr(self.obj, "description", None)
        if isinstance(description, str) and description.strip():
            return description.strip().splitlines()[0]
        doc = getattr(self.obj, "__doc__", None) or ""
        return doc.strip().splitlines()[0] if doc.strip() else ""


def split_version(name: str) -> tuple[str, int | None]:
    """``"rolling.v2"`` -> ``("rolling", 2)``; ``"hammer"`` -> ``("hammer", None)``."""
    match = re.match(r"^(.*)\.v([0-9]+)$", name)
    return (match.group(1), int(match.group(2))) if match else (name, None)


def origin_of(obj: object) -> str:
    """Where an object was defined: ``module:qualname`` of it (or of its class, for instances).

    Re-running a notebook cell that defines the same function gives the same origin, so the
    re-registration replaces the old one quietly.
    """
    target = obj if hasattr(obj, "__qualname__") else type(obj)
    return f"{getattr(target, '__module__', '?')}:{getattr(target, '__qualname__', repr(target))}"


class Registry(Generic[T]):
    """A named collection of components of one kind.

    Args:
        kind: Plural noun of what it holds (``"validators"``); the entry-point group is
            ``prompt2craft.<kind>``.
        builtin_modules: Modules that register the built-in components; imported on first use.
        versioned: Names must end in ``.vN`` (True for code components; categories are plain).
        check: Called with ``(name, obj)`` at registration; raises to refuse a malformed component
            (checked when registered, not when first called). It may return a replacement
            factory to store (e.g. a plain function test wrapped as a ``FunctionTest`` class).
        defaults: Base name -> the version an unversioned name means (``{"hit": "hit.v1"}``),
            so registering ``hit.v2`` never changes what ``"hit"`` runs; names without a
            default mean their latest version.

    Example:
        >>> @function_tests.register("tips_over.v1")      # doctest: +SKIP
        ... def tips_over(craft, rng): ...
    """

    def __init__(
        self,
        kind: str,
        *,
        builtin_modules: tuple[str, ...] = (),
        versioned: bool = True,
        check: Callable[[str, Any], object] | None = None,
        defaults: dict[str, str] | None = None,
    ) -> None:
        self.kind = kind
        self.defaults = dict(defaults or {})
        self.group = f"prompt2craft.{kind}"
        self.versioned = versioned
        self._builtin_modules = builtin_modules
        self._check = check
        self._entries: dict[str, Entry[T]] = {}
        self._builtins_loaded = False
        self._loading_builtins = False
        self._entry_points_loaded = False
        self._plugin_errors: dict[str, str] = {}
        self._lock = threading.RLock()

    # ------------------------------------------------------------------ registration

    @overload
    def register(
        self, name: str, obj: None = None, *, override: bool = False, origin: str | None = None
    ) -> Callable[[R], R]: ...

    @overload
    def register(
        self, name: str, obj: R, *, override: bool = False, origin: str | None = None
    ) -> R: ...

    def register(
        self, name: str, obj: object = None, *, override: bool = False, origin: str | None = None
    ) -> object:
        """Register ``obj`` under ``name``; without ``obj``, return a decorator.

        Re-registering a name from the same origin (same module and qualified name, e.g. a
        re-run notebook cell) replaces the old entry. From another origin it raises
        ``DuplicateRegistrationError`` unless ``override=True``. ``origin`` overrides where the
        component is said to come from (data components such as categories pass their file).
        """
        if obj is None:

            def decorator(target: R) -> R:
                self.register(name, target, override=override, origin=origin)
                return target

            return decorator
        self._validate_name(name)
        factory = self._checked(name, obj)
        origin = origin or origin_of(obj)
        source = "builtin" if origin.startswith(("prompt2craft.", "prompt2craft/")) else "user"
        self._add(Entry(name, factory, origin, source), override=override)
        return obj

    def _checked(self, name: str, obj: object) -> Any:
        """``obj`` as passed by ``check`` (or its replacement factory)."""
        if self._check is None:
            return obj
        try:
            replacement = self._check(name, obj)
        except RegistryError:
            raise
        except Exception as error:
            raise RegistryError(
                f"cannot register {name!r} as one of the {self.kind}: {error}"
            ) from error
        return obj if replacement is None else replacement

    def unregister(self, name: str) -> None:
        """Remove a component (raises ``UnknownComponentError`` if absent)."""
        with self._lock:
            self._load_builtins()
            if name not in self._entries:
                raise self._unknown(name)
            del self._entries[name]

    def _add(self, entry: Entry[T], *, override: bool) -> None:
        with self._lock:
            self._load_builtins()
            existing = self._entries.get(entry.name)
            if existing is not None and existing.origin != entry.origin and not override:
                raise DuplicateRegistrationError(
                    f"{entry.name!r} is already registered in {self.kind} by {existing.origin} "
                    f"({existing.source}); {entry.origin} cannot replace it. Choose another name "
                    f"(e.g. a new version {entry.base}.v{(existing.version or 0) + 1}) or pass "
                    f"override=True."
                )
            self._entries[entry.name] = entry

    def _validate_name(self, name: str) -> None:
        pattern = VERSIONED_NAME if self.versioned else PLAIN_NAME
        if not isinstance(name, str) or not pattern.match(name):
            example = "'rolling.v1' or 'my_lab.tips_over.v2'" if self.versioned else "'hammer'"
            rule = (
                "lowercase letters, digits and '_', dot-separated, ending in a version '.vN'"
                if self.versioned
                else "lowercase letters, digits and '_', optionally dot-separated"
            )
            raise RegistryError(
                f"invalid name {name!r} for {self.kind}: use {rule}, e.g. {example}"
            )

    # ------------------------------------------------------------------ lookup

    def get(self, name: str) -> T:
        """The component of that name; a name without ``.vN`` gives its default version
        (``defaults``), else its latest.

        Raises:
            UnknownComponentError: (a ``LookupError``) with close matches and every name.
        """
        entry = self.entry(name)
        return entry.obj

    def entry(self, name: str) -> Entry[T]:
        """The ``Entry`` (name, object, origin, source) for ``name``; see ``get``."""
        with self._lock:
            self._load_builtins()
            found = self._find(name)
            if found is None and not self._entry_points_loaded:
                self._load_entry_points()
                found = self._find(name)
            if found is None:
                raise self._unknown(name)
            return found

    def _find(self, name: str) -> Entry[T] | None:
        if not isinstance(name, str):
            return None
        name = name.strip().lower().replace("-", "_")
        if name in self._entries:
            return self._entries[name]
        pinned = self.defaults.get(name)
        if pinned is not None and pinned in self._entries:
            return self._entries[pinned]
        versions = [e for e in self._entries.values() if e.base == name and e.version is not None]
        return max(versions, key=lambda e: e.version or 0) if versions else None

    def _unknown(self, name: str) -> UnknownComponentError:
        names = sorted(self._entries)
        candidates = names + sorted({e.base for e in self._entries.values()})
        hint = did_you_mean(close_matches(str(name), candidates, key=str, cutoff=0.5))
        plugin = self._plugin_errors.get(name)
        plugin_hint = f" (its entry point failed to load: {plugin})" if plugin else ""
        listing = ", ".join(names) if names else "(none registered)"
        return UnknownComponentError(
            f"{self.kind} has no {name!r}{plugin_hint}.{hint} Registered {self.kind}: {listing}. "
            f"Register one with prompt2craft.{self.kind}.register(name, obj)."
        )

    # ------------------------------------------------------------------ building

    def build(self, spec: object, **options: Any) -> Any:
        """Make a component from a name, a spec dict or a live object.

        Args:
            spec: A registered name (``"collision"`` or ``"collision.v1"``), a spec
                ``{"type": name, **options}``, or an already-built object (returned as it is).
            **options: Options merged over the spec's (keyword parameters of the factory).

        Returns:
            The component; ``to_config(component)`` gives ``{"type": "<name>.vN", **options}``
            back (the exact version, so a saved config keeps its meaning).

        Raises:
            UnknownComponentError: the name is not registered (with close matches).
            ConfigurationError: an option the factory does not take (the message lists the
                accepted ones), a missing required option, or a bad value.
        """
        if isinstance(spec, dict):
            if "type" not in spec or not isinstance(spec["type"], str):
                raise ConfigurationError(
                    f"a {self.kind} spec needs a 'type' naming a registered component, e.g. "
                    f"{{'type': {self._example()!r}}}; got {_short(spec)}"
                )
            options = {**{k: v for k, v in spec.items() if k != "type"}, **options}
            spec = spec["type"]
        if isinstance(spec, type):
            raise ConfigurationError(
                f"{self.kind}: got the class {spec.__qualname__}, not a component; pass an "
                f"instance, or register the class and give its name"
            )
        if not isinstance(spec, str):
            if options:
                raise ConfigurationError(
                    f"{self.kind}: options {sorted(options)} cannot be applied to an already-built "
                    f"{type(spec).__name__}; give a name or a spec dict instead"
                )
            return spec
        entry = self.entry(spec)
        options = copy.deepcopy(options)
        _check_options(self.kind, entry, options)
        factory: Any = entry.obj
        try:
            component = factory(**options)
        except (Prompt2CraftError, UnknownComponentError):
            raise
        except (TypeError, ValueError) as error:
            raise ConfigurationError(
                f"cannot build {self.kind} {entry.name!r} with options {_short(options)}: {error}"
            ) from None
        if getattr(type(component), "to_config", Component.to_config) is Component.to_config:
            # Components with a to_config of their own (e.g. leaving an API key out) describe
            # themselves; the others get the spec they were built from.
            _attach_spec(component, {"type": entry.name, **copy.deepcopy(options)})
        return component

    def _example(self) -> str:
        names = self.names()
        return names[0] if names else "name.v1"

    def names(self) -> list[str]:
        """Every registered name, sorted (entry points included)."""
        return [entry.name for entry in self.entries()]

    def entries(self) -> list[Entry[T]]:
        """Every entry, sorted by name (entry points included)."""
        with self._lock:
            self._load_builtins()
            self._load_entry_points()
            return [self._entries[name] for name in sorted(self._entries)]

    def latest(self) -> list[Entry[T]]:
        """Only the latest version of each base name."""
        best: dict[str, Entry[T]] = {}
        for entry in self.entries():
            current = best.get(entry.base)
            if current is None or (entry.version or 0) > (current.version or 0):
                best[entry.base] = entry
        return [best[base] for base in sorted(best)]

    def __contains__(self, name: object) -> bool:
        if not isinstance(name, str):
            return False
        try:
            self.entry(name)
        except UnknownComponentError:
            return False
        return True

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())

    # ------------------------------------------------------------------ loading

    def _load_builtins(self) -> None:
        if self._builtins_loaded or self._loading_builtins:
            return
        self._loading_builtins = True  # the modules register into this registry while importing
        try:
            for module in self._builtin_modules:
                importlib.import_module(module)
            self._builtins_loaded = True
        finally:
            self._loading_builtins = False

    def _load_entry_points(self) -> None:
        if self._entry_points_loaded:
            return
        self._entry_points_loaded = True
        for point in metadata.entry_points(group=self.group):
            if point.name in self._entries:
                warnings.warn(
                    f"entry point {point.value!r} of group {self.group} is skipped: {point.name!r} "
                    f"is already registered by {self._entries[point.name].origin}",
                    stacklevel=3,
                )
                continue
            try:
                self._validate_name(point.name)
                obj = self._checked(point.name, point.load())
            except Exception as error:  # a broken plugin must not break the library
                self._plugin_errors[point.name] = f"{type(error).__name__}: {error}"
                warnings.warn(
                    f"could not load {self.kind} plugin {point.name!r} ({point.value}): "
                    f"{type(error).__name__}: {error}",
                    stacklevel=3,
                )
                continue
            self._entries[point.name] = Entry(point.name, obj, point.value, "entry point")

    def load_plugin(self, name: str) -> T:
        """Load one entry point by name and raise ``PluginLoadError`` if it fails."""
        self._load_entry_points()
        if name in self._plugin_errors:
            raise PluginLoadError(
                f"{self.kind} plugin {name!r} failed to load: {self._plugin_errors[name]}"
            )
        return self.get(name)

    # ------------------------------------------------------------------ display

    def _rows(self) -> list[tuple[str, str, str, str]]:
        return [(e.name, e.source, e.origin, e.summary) for e in self.entries()]

    def __repr__(self) -> str:
        rows = self._rows()
        header = ("name", "source", "origin", "summary")
        if not rows:
            return f"<Registry {self.kind}: empty>"
        widths = [max(len(header[i]), *(len(r[i]) for r in rows)) for i in range(3)]
        lines = [f"Registry {self.kind} ({len(rows)}):"]
        fmt = "  " + "  ".join(f"{{:<{width}}}" for width in widths) + "  {}"
        lines.append(fmt.format(*header))
        lines += [fmt.format(*row) for row in rows]
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        cells = "".join(
            "<tr>" + "".join(f"<td>{html.escape(value)}</td>" for value in row) + "</tr>"
            for row in self._rows()
        )
        return (
            f"<b>Registry {html.escape(self.kind)}</b> ({len(self)})"
            "<table><tr><th>name</th><th>source</th><th>origin</th><th>summary</th></tr>"
            f"{cells}</table>"
        )


SPEC_ATTRIBUTE = "_p2c_spec"
"""Where ``Registry.build`` records the spec a component was built from."""


def _attach_spec(component: object, spec: dict[str, Any]) -> None:
    # e.g. __slots__ or a builtin: to_config says so later
    with contextlib.suppress(AttributeError, TypeError):
        object.__setattr__(component, SPEC_ATTRIBUTE, spec)


def to_config(component: object) -> dict[str, Any]:
    """The spec ``{"type": name, **options}`` that ``Registry.build`` makes ``component`` from.

    A component's own ``to_config()`` method wins (e.g. a backend that must leave its API key
    out); otherwise the spec recorded when it was built.

    Raises:
        ConfigurationError: the object was not built from a registry (a live object made by
            hand), so no spec can describe it.
    """
    method = getattr(type(component), "to_config", None)
    if callable(method):
        return method(component)  # type: ignore[no-any-return]
    return _recorded_spec(component)


def _recorded_spec(component: object) -> dict[str, Any]:
    spec = getattr(component, SPEC_ATTRIBUTE, None)
    if isinstance(spec, dict):
        return copy.deepcopy(spec)
    raise ConfigurationError(
        f"this {type(component).__name__} was not built from a registry, so it has no spec to "
        f"write to a config: register its factory and build it from its name (e.g. "
        f"registry.build({{'type': 'my_lab.thing.v1', ...}}))"
    )


class Component:
    """Mixin of registered components: ``to_config()`` returns the spec they were built from."""

    def to_config(self) -> dict[str, Any]:
        """The spec ``{"type": name, **options}`` this component was built from."""
        return _recorded_spec(self)


def accepted_options(factory: Callable[..., object]) -> tuple[list[str], list[str], bool]:
    """A factory's keyword options: (all names, required names, takes ``**kwargs``)."""
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):  # builtins without a signature: accept anything
        return [], [], True
    names, required, var_keyword = [], [], False
    for parameter in signature.parameters.values():
        if parameter.kind is inspect.Parameter.VAR_KEYWORD:
            var_keyword = True
        elif parameter.kind in (
            inspect.Parameter.POSITIONAL_OR_KEYWORD,
            inspect.Parameter.KEYWORD_ONLY,
        ):
            names.append(parameter.name)
            if parameter.default is inspect.Parameter.empty:
                required.append(parameter.name)
    return names, required, var_keyword


def _check_options(kind: str, entry: Entry[Any], options: dict[str, Any]) -> None:
    names, required, var_keyword = accepted_options(entry.obj)
    accepted = ", ".join(names) if names else "(none)"
    unknown = [key for key in options if key not in names]
    if unknown and not var_keyword:
        hints = [did_you_mean(close_matches(key, names, key=str, cutoff=0.6)) for key in unknown]
        raise ConfigurationError(
            f"{kind} {entry.name!r} has no option {', '.join(map(repr, unknown))}."
            f"{''.join(hints)} Accepted options: {accepted}."
        )
    missing = [key for key in required if key not in options]
    if missing:
        raise ConfigurationError(
            f"{kind} {entry.name!r} needs the option(s) {', '.join(map(repr, missing))} "
            f"(accepted options: {accepted}), e.g. {{'type': {entry.name!r}, "
            f"{missing[0]!r}: ...}}"
        )


def _short(value: object, limit: int = 120) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
