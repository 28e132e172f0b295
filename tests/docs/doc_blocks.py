"""Extract the fenced code blocks of a markdown file and run them as a reader would.

Run blocks: those tagged ``python``, ``bash``, ``sh``, ``shell`` or ``console``; any other tag
(``text``, ``toml``, ``json``, none) only shows something and is not run. An HTML comment on the
line just before a fence marks the block:

- ``<!-- doc-test: loopback -->``: the block needs a real provider. It runs with
  ``OPENAI_BASE_URL`` pointing at the suite's loopback server (``tests/loopback_llm.py``) and a
  placeholder ``OPENAI_API_KEY``: the variables a reader sets to send ``openai/...`` models to
  an OpenAI-compatible proxy, so the block runs unchanged. The network guard stays on
  (``PROMPT2CRAFT_FORBID_NETWORK_LLM=1`` for every block): a call to any other host fails.
- ``<!-- doc-test: file NAME -->``: the block (any tag) is written to ``NAME`` in the working
  folder, in order, so that later blocks read the doc's own file.
- ``<!-- doc-test: skip REASON -->``: not run; REASON (required) says why and what runs it
  instead.

``python -m doc_blocks BLOCKS.json RESULT.json`` (in the working folder) runs the blocks of one
file in order: python blocks share one namespace, shell blocks run with ``bash -euo pipefail``;
it stops at the first failure and writes ``{"failed": {"line", "lang", "error"}}`` or
``{"failed": null}`` to RESULT.json.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
import time
import traceback
from dataclasses import asdict, dataclass
from pathlib import Path

RUN_TAGS = frozenset({"python", "bash", "sh", "shell", "console"})
"""Fence tags whose blocks run."""

MARKER = re.compile(r"^\s*<!--\s*doc-test:\s*(?P<kind>[\w-]+)(?:\s+(?P<arg>.*?))?\s*-->\s*$")
"""The marker comment on the line just before a fence."""

KINDS = frozenset({"loopback", "file", "skip"})

_START = time.perf_counter()

_FENCE = re.compile(r"^(?P<indent>\s*)(?P<fence>```+)\s*(?P<tag>[\w+-]*)")


@dataclass(frozen=True)
class Block:
    """One fenced block.

    Attributes:
        path: The markdown file, relative to the repository root.
        line: The 1-based line of the opening fence.
        lang: The fence's tag ('' for none).
        code: The block's text, dedented to the fence's indentation.
        marker: The marker's kind (``loopback``, ``file``, ``skip``), or ''.
        arg: The marker's argument (the file name, the skip reason), or ''.
    """

    path: str
    line: int
    lang: str
    code: str
    marker: str = ""
    arg: str = ""

    @property
    def runs(self) -> bool:
        return self.lang in RUN_TAGS and self.marker not in ("skip", "file")


def extract(path: Path, root: Path) -> list[Block]:
    """Every fenced block of ``path``, in order.

    Raises:
        ValueError: an unclosed fence, an unknown marker, a skip without a reason or a file
            marker without a name.
    """
    lines = path.read_text(encoding="utf-8").splitlines()
    name = path.relative_to(root).as_posix()
    blocks = []
    index = 0
    while index < len(lines):
        match = _FENCE.match(lines[index])
        if match is None:
            marker = MARKER.match(lines[index])
            if marker is not None and not (
                index + 1 < len(lines) and _FENCE.match(lines[index + 1])
            ):
                raise ValueError(f"{name}:{index + 1}: a doc-test marker must precede a fence")
            index += 1
            continue
        indent, fence = match.group("indent"), match.group("fence")
        end = index + 1
        while end < len(lines) and not lines[end].strip().startswith(fence):
            end += 1
        if end == len(lines):
            raise ValueError(f"{name}:{index + 1}: unclosed fence")
        body = "\n".join(
            line[len(indent) :] if line.startswith(indent) else line
            for line in lines[index + 1 : end]
        )
        kind = arg = ""
        marker = MARKER.match(lines[index - 1]) if index > 0 else None
        if marker is not None:
            kind, arg = marker.group("kind"), (marker.group("arg") or "").strip()
            if kind not in KINDS:
                raise ValueError(f"{name}:{index}: unknown doc-test marker {kind!r}")
            if kind in ("skip", "file") and not arg:
                raise ValueError(f"{name}:{index}: 'doc-test: {kind}' needs an argument")
        blocks.append(Block(name, index + 1, match.group("tag"), textwrap.dedent(body), kind, arg))
        index = end + 1
    return blocks


def _error_of_python(error: BaseException, path: str) -> str:
    """The traceback from the doc's own frames on (the runner's frame left out)."""
    frames = traceback.extract_tb(error.__traceback__)
    keep = next((i for i, frame in enumerate(frames) if frame.filename == path), 0)
    lines = traceback.format_list(frames[keep:]) + traceback.format_exception_only(error)
    return "".join(lines).rstrip()


def run_blocks(blocks: list[Block], loopback_env: dict[str, str]) -> dict[str, object] | None:
    """Run ``blocks`` in order in the current folder; the first failure, or None."""
    namespace: dict[str, object] = {"__name__": "__main__"}
    for block in blocks:
        if block.marker == "file":
            target = Path(block.arg)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(block.code + "\n", encoding="utf-8")
            continue
        if not block.runs:
            continue
        extra = loopback_env if block.marker == "loopback" else {}
        print(
            f"--- {block.path}:{block.line} ({block.lang}) at {time.perf_counter() - _START:.1f} s",
            flush=True,
        )
        if block.lang == "python":
            saved = {name: os.environ.get(name) for name in extra}
            os.environ.update(extra)
            # Pad with newlines: the traceback's line numbers are the markdown file's.
            code = compile("\n" * block.line + block.code, block.path, "exec")
            try:
                exec(code, namespace)
            except BaseException as error:  # reported, with the doc's line
                return {
                    "line": block.line,
                    "lang": block.lang,
                    "error": _error_of_python(error, block.path),
                }
            finally:
                for name, value in saved.items():
                    if value is None:
                        os.environ.pop(name, None)
                    else:
                        os.environ[name] = value
                sys.stdout.flush()
        else:
            completed = subprocess.run(
                ["bash", "-euo", "pipefail", "-c", block.code],
                env={**os.environ, **extra},
                capture_output=True,
                text=True,
                check=False,
            )
            sys.stdout.write(completed.stdout)
            sys.stdout.flush()
            if completed.returncode != 0:
                tail = "\n".join(completed.stderr.strip().splitlines()[-25:])
                return {
                    "line": block.line,
                    "lang": block.lang,
                    "error": f"exit code {completed.returncode}; stderr:\n{tail}",
                }
    return None


def main(argv: list[str]) -> int:
    spec = json.loads(Path(argv[0]).read_text(encoding="utf-8"))
    blocks = [Block(**block) for block in spec["blocks"]]
    failed = run_blocks(blocks, spec["loopback_env"])
    Path(argv[1]).write_text(json.dumps({"failed": failed}), encoding="utf-8")
    return 0


def spec_json(blocks: list[Block], loopback_env: dict[str, str]) -> str:
    """The runner's input for ``blocks``."""
    return json.dumps({"blocks": [asdict(block) for block in blocks], "loopback_env": loopback_env})


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
