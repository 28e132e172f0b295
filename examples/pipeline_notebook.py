"""A notebook session as a script: build a Pipeline from one string, run it, look at the craft.

Each block is a notebook cell. Offline by default (no API key); give a litellm model string to use
a real provider, e.g. ``python examples/pipeline_notebook.py openai/o4-mini-2025-04-16``.

Run: python examples/pipeline_notebook.py [MODEL] [OUT_DIR]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import prompt2craft as p2c

IMAGES = Path(__file__).parent / "images"


def main(model: str = "offline", out: str | None = None) -> p2c.CraftResult:
    # Cell 1: one string picks the LLM ("offline", "openai/o4-mini-2025-04-16", "ollama/…").
    pipe = p2c.Pipeline(model, strategy="resample")
    print(pipe)

    # Cell 2: run it on a photo; in a notebook `result` shows a picture and the attempts.
    result = pipe.run("truck", image=IMAGES / "truck.png", seed=0)
    print(result)

    # Cell 3: the attempts as a table, the verdict of the chosen one.
    print(result.to_pandas()[["sample", "attempt", "ok", "failed_stage", "codes"]])
    print(result.verdict)

    # Cell 4: the same pipeline with a stricter judge and three samples of a noisier planner.
    noisy = pipe.replace(
        backend={"type": "offline", "temperature": 1.0},
        samples=3,
        function_test={"type": "rolling", "min_turns": 2.0},
    )
    print(noisy.run("truck", seed=1))

    # Cell 5: save everything; result.show() would open a 3D view in a notebook.
    folder = Path(out) if out else Path(tempfile.mkdtemp(prefix="p2c-"))
    saved = result.save(folder)
    print(f"saved to {folder}: {', '.join(saved.files)}")
    print(f"the craft has {len(result.show().geometry)} parts")
    return saved


if __name__ == "__main__":
    main(*sys.argv[1:3])
