"""Benchmark the format stage: parse_plan per template and on hostile answers, against a baseline.

Baseline, measured in the same run: ``json.loads`` + ``CraftPlan.model_validate`` of the same
JSON (schema validation only, no extraction, no cross-part checks). Prints median milliseconds
and the ratio ours / baseline.

Also the refusals of hostile inputs (issue 9; ``tests/hardening/test_hardening.py`` checks that
they are refused before the parsers or the image decoder see them, not how fast): scenes nested
2,000 deep or with an 80 KB dotted TOML key (tomllib alone took 22 s and 6 GB on the key),
refused by the scan in ``parse_scene``, target < 10 ms; PNG headers of extreme aspect ratios,
refused from the header by ``encode_image``, target < 1 ms.

Run: python benchmarks/parse_plan.py [--repeat N]
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable

from timing import median_ms, run_recorded

import prompt2craft as p2c
from prompt2craft.model.plan import CraftPlan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200)
    args = parser.parse_args()
    scene = p2c.default_scene()
    p2c.parse_plan("[]", scene)  # warm up: registries, pydantic schemas

    print(f"{'template':<12} {'parts':>5} {'parse_plan ms':>14} {'baseline ms':>12} {'ratio':>6}")
    for name in p2c.categories.names():
        category = p2c.get_category(name)
        answer = f"Here is the plan:\n```json\n{category.template_json()}\n```\n"
        source = category.template_json()
        ours = median_ms(lambda a=answer: p2c.parse_plan(a, scene), args.repeat)
        base = median_ms(lambda s=source: CraftPlan.model_validate(json.loads(s)), args.repeat)
        parts = len(category.template)
        print(f"{name:<12} {parts:>5} {ours:>14.3f} {base:>12.3f} {ours / base:>6.2f}")

    hostile = {
        "200 KB of '['": "[" * 200_000,
        "200 KB of '{\"a\":'": '{"a":' * 40_000,
        "prose with 5,000 braces": "think {about} it " * 5_000,
        "200-part plan": json.dumps(
            [
                {
                    "Name": f"Leg_{i}",
                    "Available_obj": "beam_150x20x20",
                    "Orientation": [20, 20, 150],
                }
                for i in range(200)
            ]
        ),
    }
    print(f"\n{'hostile answer':<26} {'ms':>9}  codes")
    for label, text in hostile.items():
        result = p2c.parse_plan(text, scene)
        ms = median_ms(lambda t=text: p2c.parse_plan(t, scene), max(3, args.repeat // 40))
        print(f"{label:<26} {ms:>9.2f}  {', '.join(sorted(set(result.codes))) or 'ok'}")
    hostile_inputs(max(3, args.repeat // 40))


def hostile_inputs(repeat: int) -> None:
    """Median ms to refuse hostile scenes and image headers (each must raise)."""
    import struct
    import zlib

    from prompt2craft.errors import ImageError, SceneError
    from prompt2craft.model.scene import parse_scene
    from prompt2craft.prompt.image import encode_image

    def png(width: int, height: int) -> bytes:
        def chunk(kind: bytes, body: bytes) -> bytes:
            crc = struct.pack(">I", zlib.crc32(kind + body))
            return struct.pack(">I", len(body)) + kind + body + crc

        header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
        idat = chunk(b"IDAT", zlib.compress(b"\0" * 16))
        return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + idat + chunk(b"IEND", b"")

    def refused(function: Callable[[], object], error: type[Exception]) -> Callable[[], None]:
        def call() -> None:
            try:
                function()
            except error:
                return
            raise AssertionError("not refused")

        return call

    key = ".".join(["a"] * 40_000)
    cases = {
        "scene: 2,000 '[' (JSON)": ("[" * 2000 + "]" * 2000, "json"),
        "scene: 2,000 '{a =' (TOML)": ("x = " + "{a = " * 2000 + "1" + "}" * 2000, "toml"),
        "scene: 80 KB dotted key": (f"{key} = 1\n", "toml"),
    }
    print(f"\n{'hostile input':<26} {'ms':>9}")
    for label, (text, fmt) in cases.items():
        call = refused(lambda t=text, f=fmt: parse_scene(t, fmt=f), SceneError)
        print(f"{label:<26} {median_ms(call, repeat):>9.2f}")
    for width, height in ((1, 100_000_000), (30_000_000, 3)):
        call = refused(lambda w=width, h=height: encode_image(png(w, h)), ImageError)
        label = f"PNG header {width:,} x {height:,}"
        print(f"{label:<26} {median_ms(call, repeat):>9.3f}")


if __name__ == "__main__":
    run_recorded(main)
