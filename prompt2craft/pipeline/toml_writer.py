"""A small TOML writer for pipeline configs (``tomllib`` reads TOML but cannot write it)."""

from __future__ import annotations

import json
import math
from typing import Any

from prompt2craft.errors import ConfigurationError


def dumps(config: dict[str, Any]) -> str:
    """``config`` as TOML: scalars and lists first, then one ``[table]`` per nested dict.

    ``None`` values are left out (TOML has no null). Dicts inside lists become inline tables.

    Raises:
        ConfigurationError: a value TOML cannot hold (e.g. an object).
    """
    lines: list[str] = []
    _table(config, [], lines)
    return "\n".join(lines).strip() + "\n"


def _table(table: dict[str, Any], path: list[str], lines: list[str]) -> None:
    nested = {k: v for k, v in table.items() if isinstance(v, dict)}
    plain = {k: v for k, v in table.items() if not isinstance(v, dict) and v is not None}
    if path and (plain or not nested):
        lines += ["", f"[{'.'.join(_key(part) for part in path)}]"]
    lines += [f"{_key(key)} = {_value(value, [*path, key])}" for key, value in plain.items()]
    for key, value in nested.items():
        _table(value, [*path, key], lines)


def _key(key: Any) -> str:
    text = str(key)
    if text and all(c.isalnum() or c in "_-" for c in text):
        return text
    return json.dumps(text)


def _value(value: Any, path: list[str]) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # JSON string escapes are valid TOML basic-string escapes
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(item, path) for item in value) + "]"
    if isinstance(value, dict):
        items = (f"{_key(k)} = {_value(v, [*path, k])}" for k, v in value.items() if v is not None)
        return "{" + ", ".join(items) + "}"
    raise ConfigurationError(
        f"the config value at {'.'.join(map(str, path))} is a {type(value).__name__}, which a "
        f"TOML file cannot hold; use numbers, strings, booleans, lists and tables"
    )
