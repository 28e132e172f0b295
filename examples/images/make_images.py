"""Render each category's template craft to ``examples/images/<category>.png`` (320 x 240).

Run from anywhere: ``python examples/images/make_images.py``. The pictures are of the shipped
templates (``prompt2craft template NAME``) as placed by the position stage, seen from the ``iso``
camera. Offscreen rendering needs Mesa (EGL or OSMesa); set ``MUJOCO_GL=egl`` (the default when
``libEGL`` loads) or ``MUJOCO_GL=osmesa``. Categories whose template fails the position stage
are reported and skipped, and the script exits with status 1.
"""

from __future__ import annotations

import sys
from pathlib import Path

import prompt2craft as p2c
from prompt2craft.stages.physics.render import render_png

WIDTH, HEIGHT = 320, 240
MAX_BYTES = 60_000
"""The pictures are kept small: at most 320 px wide and under 60 KB each."""

HERE = Path(__file__).resolve().parent


def main() -> int:
    failed = []
    for name in p2c.categories.names():
        template = p2c.get_category(name).template
        position = p2c.check_position(template)
        if not position.ok:
            print(f"{name}: the template fails the position stage: {position.report.codes}")
            failed.append(name)
            continue
        path = HERE / f"{name}.png"
        data = render_png(position.assembly, path, width=WIDTH, height=HEIGHT)
        note = "" if len(data) < MAX_BYTES else f"  (over {MAX_BYTES} bytes)"
        print(f"{path.relative_to(HERE.parent.parent)}: {len(data)} bytes{note}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
