"""Benchmark the format stage: parse_plan per template and on hostile answers, against a baseline.

Baseline, measured in the same run: ``json.loads`` + ``CraftPlan.model_validate`` of the same
JSON (schema validation only, no extraction, no cross-part checks). Prints median milliseconds
and the ratio ours / baseline.

Run: python benchmarks/parse_plan.py [--repeat N]
"""

from __future__ import annotations

import argparse
import json

from timing import median_ms

import prompt2craft as p2c
from prompt2craft.plan.models import CraftPlan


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


if __name__ == "__main__":
    main()
