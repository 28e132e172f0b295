"""The generic registry: names, versions, origins, did-you-mean, entry points, display."""

from __future__ import annotations

import sys
import textwrap
from importlib import metadata

import pytest

import prompt2craft as p2c
from prompt2craft.errors import (
    DuplicateRegistrationError,
    PluginLoadError,
    RegistryError,
    UnknownComponentError,
)
from prompt2craft.registry import Registry, origin_of, split_version
from prompt2craft.stages.validation import ValidationContext


@pytest.fixture
def registry() -> Registry:
    return Registry("widgets")


def test_decorator_and_plain_call_registration(registry: Registry) -> None:
    @registry.register("spin.v1")
    def spin() -> str:
        """Spins."""
        return "spin"

    def push() -> str:
        return "push"

    assert registry.register("push.v1", push) is push
    assert registry.get("spin.v1") is spin
    assert registry.get("push.v1") is push
    assert registry.names() == ["push.v1", "spin.v1"]
    assert "spin.v1" in registry and "spin" in registry and "nothing" not in registry
    assert len(registry) == 2


def test_unversioned_name_gives_latest_version(registry: Registry) -> None:
    registry.register("rolling.v1", lambda: 1)
    registry.register("rolling.v10", lambda: 10)
    registry.register("rolling.v2", lambda: 2)
    assert registry.get("rolling")() == 10
    assert registry.get("rolling.v2")() == 2
    assert [entry.name for entry in registry.latest()] == ["rolling.v10"]


@pytest.mark.parametrize("bad", ["Rolling.v1", "rolling", "rolling.v", "rolling v1", "1x.v1", ""])
def test_versioned_names_are_enforced(registry: Registry, bad: str) -> None:
    with pytest.raises(RegistryError, match="ending in a version"):
        registry.register(bad, lambda: None)


def test_plain_registry_accepts_unversioned_names() -> None:
    plain = Registry("things", versioned=False)
    plain.register("hammer", object())
    with pytest.raises(RegistryError, match="lowercase"):
        plain.register("Hammer", object())


def test_same_origin_replaces_quietly(registry: Registry) -> None:
    """A re-run notebook cell defines a new function object with the same module:qualname."""
    namespace: dict[str, object] = {"__name__": "__main__"}
    cell = "def tips_over():\n    return {}\n"
    exec(cell, namespace)
    first = namespace["tips_over"]
    registry.register("tips_over.v1", first)
    exec(cell, namespace)
    second = namespace["tips_over"]
    assert second is not first
    registry.register("tips_over.v1", second)
    assert registry.get("tips_over.v1") is second


def test_different_origin_raises_unless_override(registry: Registry) -> None:
    def first() -> None: ...

    def second() -> None: ...

    registry.register("hit.v1", first)
    with pytest.raises(DuplicateRegistrationError) as info:
        registry.register("hit.v1", second)
    message = str(info.value)
    assert origin_of(first) in message and "override=True" in message and "hit.v2" in message
    assert isinstance(info.value, ValueError)
    assert registry.get("hit.v1") is first
    registry.register("hit.v1", second, override=True)
    assert registry.get("hit.v1") is second


def test_unknown_name_says_did_you_mean_and_lists_names(registry: Registry) -> None:
    registry.register("rolling.v1", lambda: None)
    registry.register("support.v1", lambda: None)
    with pytest.raises(UnknownComponentError) as info:
        registry.get("roling")
    assert isinstance(info.value, LookupError)
    assert str(info.value) == (
        "widgets has no 'roling'. Did you mean 'rolling' or 'rolling.v1'? Registered widgets: "
        "rolling.v1, support.v1. Register one with prompt2craft.widgets.register(name, obj)."
    )


def test_unknown_name_in_empty_registry(registry: Registry) -> None:
    with pytest.raises(UnknownComponentError, match=r"\(none registered\)"):
        registry.get("anything")


def test_unregister(registry: Registry) -> None:
    registry.register("a.v1", lambda: None)
    registry.unregister("a.v1")
    assert "a.v1" not in registry
    with pytest.raises(UnknownComponentError):
        registry.unregister("a.v1")


def test_check_refuses_malformed_component_at_registration() -> None:
    def must_be_callable(name: str, obj: object) -> None:
        if not callable(obj):
            raise TypeError("not callable")

    checked = Registry("tools", check=must_be_callable)
    with pytest.raises(
        RegistryError, match=r"cannot register 'x\.v1' as one of the tools: not callable"
    ):
        checked.register("x.v1", 42)
    assert "x.v1" not in checked


def test_repr_is_a_table_and_html_escapes(registry: Registry) -> None:
    def spin() -> None:
        """Spins <fast>."""

    registry.register("spin.v1", spin)
    text = repr(registry)
    assert text.splitlines()[0] == "Registry widgets (1):"
    assert "name" in text.splitlines()[1] and "summary" in text.splitlines()[1]
    assert "spin.v1" in text and "Spins <fast>." in text
    html = registry._repr_html_()
    assert "<table>" in html and "Spins &lt;fast&gt;." in html
    assert repr(Registry("empty")) == "<Registry empty: empty>"


def test_split_version() -> None:
    assert split_version("rolling.v12") == ("rolling", 12)
    assert split_version("my_lab.tips.v1") == ("my_lab.tips", 1)
    assert split_version("hammer") == ("hammer", None)


class _FakeEntryPoint:
    def __init__(
        self, name: str, value: str, target: object = None, error: Exception | None = None
    ):
        self.name, self.value, self._target, self._error = name, value, target, error

    def load(self) -> object:
        if self._error is not None:
            raise self._error
        return self._target


def test_entry_points_are_read_lazily_on_first_miss(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[str] = []

    def plugin() -> str:
        return "plugin"

    def fake_entry_points(group: str) -> list[_FakeEntryPoint]:
        calls.append(group)
        return [_FakeEntryPoint("third.v1", "their_pkg:plugin", plugin)]

    monkeypatch.setattr(metadata, "entry_points", fake_entry_points)
    lazy = Registry("widgets")
    lazy.register("mine.v1", lambda: None)
    lazy.get("mine.v1")
    assert calls == []  # a hit never touches entry points
    assert lazy.get("third")() == "plugin"
    assert calls == ["prompt2craft.widgets"]
    entry = lazy.entry("third.v1")
    assert (entry.source, entry.origin) == ("entry point", "their_pkg:plugin")
    lazy.get("third.v1")
    assert calls == ["prompt2craft.widgets"]  # read once


def test_broken_entry_point_warns_and_is_explained(monkeypatch: pytest.MonkeyPatch) -> None:
    def fake_entry_points(group: str) -> list[_FakeEntryPoint]:
        return [
            _FakeEntryPoint("broken.v1", "bad_pkg:thing", error=ImportError("no module bad_pkg"))
        ]

    monkeypatch.setattr(metadata, "entry_points", fake_entry_points)
    lazy = Registry("widgets")
    with pytest.warns(UserWarning, match="could not load widgets plugin 'broken.v1'"):
        names = lazy.names()
    assert names == []
    with pytest.raises(UnknownComponentError, match="its entry point failed to load: ImportError"):
        lazy.get("broken.v1")
    with pytest.raises(PluginLoadError, match="no module bad_pkg"):
        lazy.load_plugin("broken.v1")


def test_entry_point_cannot_shadow_a_registered_name(monkeypatch: pytest.MonkeyPatch) -> None:
    def mine() -> str:
        return "mine"

    monkeypatch.setattr(
        metadata,
        "entry_points",
        lambda group: [_FakeEntryPoint("mine.v1", "their_pkg:other", lambda: "theirs")],
    )
    lazy = Registry("widgets")
    lazy.register("mine.v1", mine)
    with pytest.warns(UserWarning, match="is skipped"):
        lazy.names()
    assert lazy.get("mine.v1") is mine


def test_real_entry_point_from_an_installed_distribution(
    tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A third-party package declares ``[project.entry-points."prompt2craft.validators"]``."""
    package = tmp_path / "p2c_plugin_demo.py"
    package.write_text(
        textwrap.dedent(
            '''
            from prompt2craft.model.reports import StageReport
            from prompt2craft.stages.validation import Validator

            class MaxParts(Validator):
                """At most three parts."""
                stage = "format"
                def check(self, context):
                    return StageReport(stage="format")

            '''
        )
    )
    dist = tmp_path / "p2c_plugin_demo-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: p2c-plugin-demo\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(
        "[prompt2craft.validators]\nmax_parts.v1 = p2c_plugin_demo:MaxParts\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    fresh = Registry("validators", check=p2c.validators._check)
    assert fresh.get("max_parts").__name__ == "MaxParts"
    assert fresh.entry("max_parts.v1").origin == "p2c_plugin_demo:MaxParts"
    sys.modules.pop("p2c_plugin_demo", None)


def test_library_registries_exist_and_hold_builtins() -> None:
    assert {"offline.v1", "replay.v1"} <= set(p2c.llm_backends.names())
    assert {"references.v1", "scene_fit.v1", "function_parts.v1"} <= set(p2c.validators.names())
    assert set(p2c.categories.names()) == {
        "bookshelf",
        "bus",
        "chair",
        "hammer",
        "scooter",
        "skateboard",
        "table",
        "truck",
    }
    assert isinstance(p2c.geometry_kernels, Registry)
    assert isinstance(p2c.function_tests, Registry)
    assert all(entry.source == "builtin" for entry in p2c.validators.entries())


def test_notebook_style_validator_registration() -> None:
    """The ~10-line notebook cell from docs/registries.md works and can be re-run."""
    cell = textwrap.dedent(
        '''
        import prompt2craft as p2c

        class AtMostTwelveParts(p2c.Validator):
            """Crafts of at most twelve parts."""
            stage = "format"
            def check(self, context):
                failures = []
                if len(context.plan) > 12:
                    failures.append(p2c.Failure(code="format.too_many_parts",
                                                message="use at most 12 parts"))
                return p2c.StageReport(stage="format", failures=tuple(failures))

        p2c.validators.register("lab.at_most_twelve.v1", AtMostTwelveParts)
        '''
    )
    namespace: dict[str, object] = {"__name__": "__main__"}
    try:
        exec(cell, namespace)
        exec(cell, namespace)  # re-running the cell replaces quietly
        assert "lab.at_most_twelve" in p2c.validators
        validator = p2c.validators.build("lab.at_most_twelve")
        hammer = p2c.get_category("hammer").template
        context = ValidationContext(plan=hammer, scene=p2c.default_scene())
        assert validator.check(context).ok
    finally:
        p2c.validators.unregister("lab.at_most_twelve.v1")


def test_the_papers_test_names_keep_their_version_when_a_newer_one_is_registered() -> None:
    from prompt2craft.stages.physics.functions.base import FunctionTest, Outcome

    class StricterHit(FunctionTest):
        """A stricter hit test (a stand-in for a newer version)."""

        def evaluate(self, sim: object) -> Outcome:
            return Outcome(ok=False)

    p2c.function_tests.register("hit.v99", StricterHit)
    try:
        assert p2c.function_tests.entry("hit").name == "hit.v1"
        assert p2c.function_tests.entry("hit.v99").name == "hit.v99"
        assert p2c.judge(p2c.get_category("hammer").template_json(), category="hammer").ok
    finally:
        p2c.function_tests.unregister("hit.v99")
    fresh = Registry("things", defaults={"a": "a.v1"})
    fresh.register("a.v1", dict)
    fresh.register("a.v2", list)
    fresh.register("b.v1", dict)
    fresh.register("b.v2", list)
    assert fresh.get("a") is dict and fresh.get("b") is list  # pinned; else the latest
