"""Commands that show what the library holds: categories, template, scene, schema and prompt."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from prompt2craft.cli.inputs import get_category, load_scene
from prompt2craft.cli.output import EXIT_OK, print_json, write_output


def cmd_categories(args: argparse.Namespace) -> int:
    """``prompt2craft categories``: every registered category, its function and template size."""
    from prompt2craft.model.category import categories

    rows = [
        {
            "name": entry.name,
            "function": entry.obj.function,
            "parts": len(entry.obj.template),
            "description": entry.obj.description,
            "source": entry.source,
            "origin": entry.origin,
        }
        for entry in categories.entries()
    ]
    if args.json:
        print_json(rows)
        return EXIT_OK
    if not rows:
        print("no categories registered")
        return EXIT_OK
    name_width = max(4, *(len(row["name"]) for row in rows))
    function_width = max(8, *(len(row["function"]) for row in rows))
    print(f"{'name':<{name_width}}  {'function':<{function_width}}  parts  description")
    for row in rows:
        print(
            f"{row['name']:<{name_width}}  {row['function']:<{function_width}}  "
            f"{row['parts']:>5}  {row['description']}"
        )
    return EXIT_OK


def cmd_template(args: argparse.Namespace) -> int:
    """``prompt2craft template``: a category's template plan (paper JSON)."""
    category = get_category(args.category)
    write_output(category.template_json(), args.out)
    return EXIT_OK


def cmd_scene(args: argparse.Namespace) -> int:
    """``prompt2craft scene``: the objects of a scene."""
    scene = load_scene(args.scene)
    if args.json:
        print_json(
            {
                "name": scene.name,
                "description": scene.description,
                "units": scene.units,
                "objects": scene.to_records(),
            }
        )
    else:
        print(scene)
    return EXIT_OK


def cmd_schema(args: argparse.Namespace) -> int:
    """``prompt2craft schema``: the JSON Schema of the plan format."""
    from prompt2craft.model.plan import plan_json_schema

    write_output(json.dumps(plan_json_schema(), indent=2), args.out)
    return EXIT_OK


def cmd_prompt(args: argparse.Namespace) -> int:
    """``prompt2craft prompt``: the initial prompt for a category."""
    category = get_category(args.category)  # unknown names fail first, with "did you mean"
    from prompt2craft.prompt.build import build_prompt

    scene = load_scene(args.scene) if args.scene is not None else None
    image = Path(args.image) if args.image is not None else None
    prompt = build_prompt(category, image, scene=scene)
    if args.json:
        print_json(list(prompt.messages))
    else:
        print(prompt.text)
    return EXIT_OK
