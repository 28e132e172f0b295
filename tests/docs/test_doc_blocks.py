"""Every python and shell block of README.md and docs/*.md runs, in order, as a reader would.

One case per markdown file: its blocks run in one subprocess (``doc_blocks.py``) in a temporary
working folder holding what the docs refer to (``examples/``, ``configs/``, ``photo.jpg``…), with
this venv's ``python`` and ``prompt2craft`` first on PATH. Python blocks share one namespace,
shell blocks run with ``bash -euo pipefail``; the failure names the file, the block's line and
the error. No block reaches a real provider: the network guard is on for every block, and blocks
marked ``<!-- doc-test: loopback -->`` send ``openai/...`` models to the loopback server through
``OPENAI_BASE_URL``; it answers each prompt with the template of the category the prompt names.
The markers are described in ``doc_blocks.py``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from doc_blocks import RUN_TAGS, Block, extract, spec_json
from loopback_llm import LoopbackLLM, Received, Reply
from paths import REPO

import prompt2craft as p2c

DOCS = sorted([REPO / "README.md", *(REPO / "docs").glob("*.md")])
RUNNER = Path(__file__).with_name("doc_blocks.py")
TIMEOUT_S = 120.0

_PROVIDER_VARIABLES = re.compile(r"^(OPENAI|ANTHROPIC|GEMINI|GOOGLE|AZURE|MISTRAL|GROQ|OLLAMA)_")


def _category_template(received: Received) -> Reply:
    """The template of the category the prompt names ("Design a craft assembly of a bus")."""
    text = json.dumps((received.body or {}).get("messages", ""))
    match = re.search(r"craft assembly of an? (\w+)", text)
    if match is None or match.group(1) not in p2c.categories.names():
        return Reply(text="no category in the prompt")
    return Reply(text=p2c.get_category(match.group(1)).template_json())


@pytest.fixture(scope="module", name="server")
def server_fixture() -> Iterator[LoopbackLLM]:
    server = LoopbackLLM().start()
    server.responder = _category_template
    try:
        yield server
    finally:
        server.stop()


def prepare(folder: Path) -> None:
    """The files the docs' blocks name, in ``folder``."""
    from PIL import Image

    for name in ("examples", "configs"):
        shutil.copytree(REPO / name, folder / name)
    images = REPO / "examples" / "images"
    Image.open(images / "hammer.png").convert("RGB").save(folder / "photo.jpg")
    shutil.copy(images / "table.png", folder / "photo.png")
    shutil.copy(images / "chair.png", folder / "chair.png")
    shutil.copy(REPO / "examples" / "responses" / "hammer.md", folder / "answer.md")
    (folder / "photos").mkdir()  # a reader's dataset (photos/manifest.csv), two images: fast
    for name in ("hammer.png", "truck.png"):
        shutil.copy(images / name, folder / "photos" / name)
    (folder / "photos" / "manifest.csv").write_text(
        "image,category\nhammer.png,hammer\ntruck.png,truck\n"
    )
    (folder / "my_prompts").mkdir()  # a prompt folder: files absent keep the default texts
    (folder / "my_prompts" / "system.txt").write_text("You design crafts from simple objects.\n")
    # Crafts and references as meshes: the templates' exports (metrics.md).
    from prompt2craft.pipeline.export import export_assembly
    from prompt2craft.stages.position.placement import place

    for category, path in (
        ("hammer", "hammer/craft.glb"),
        ("hammer", "references/hammer_01.glb"),
        ("truck", "truck_reference.glb"),
    ):
        (folder / path).parent.mkdir(parents=True, exist_ok=True)
        export_assembly(place(p2c.get_category(category).template).assembly, folder / path)


def environment(folder: Path) -> dict[str, str]:
    """The blocks' environment: this venv first on PATH, the guard on, no provider keys."""
    env = {name: value for name, value in os.environ.items() if not _PROVIDER_VARIABLES.match(name)}
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["PROMPT2CRAFT_FORBID_NETWORK_LLM"] = "1"
    env["PYTHONPATH"] = str(RUNNER.parent)
    env["MPLBACKEND"] = "Agg"
    env["HOME"] = str(folder / "home")  # caches and config a block may write stay here
    return env


def test_every_doc_has_been_found_and_markers_parse() -> None:
    assert REPO / "README.md" in DOCS and len(DOCS) > 10
    blocks = [block for doc in DOCS for block in extract(doc, REPO)]
    assert sum(block.runs for block in blocks) > 30
    for block in blocks:
        if block.marker == "loopback":
            assert block.lang in RUN_TAGS, f"{block.path}:{block.line}: loopback on a shown block"


@pytest.mark.parametrize("doc", DOCS, ids=[doc.relative_to(REPO).as_posix() for doc in DOCS])
def test_doc_blocks_run(doc: Path, tmp_path: Path, server: LoopbackLLM) -> None:
    blocks = extract(doc, REPO)
    if not any(block.runs for block in blocks):
        pytest.skip("no block to run")
    work = tmp_path / "work"
    work.mkdir()
    (work / "home").mkdir()
    prepare(work)
    spec = tmp_path / "blocks.json"
    loopback_env = {"OPENAI_BASE_URL": server.url, "OPENAI_API_KEY": "sk-doc-test-loopback"}
    spec.write_text(spec_json(blocks, loopback_env), encoding="utf-8")
    result = tmp_path / "result.json"
    completed = subprocess.run(
        [sys.executable, str(RUNNER), str(spec), str(result)],
        cwd=work,
        env=environment(work),
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        check=False,
    )
    if not result.is_file():
        pytest.fail(
            f"{doc.name}: the runner died (exit {completed.returncode}):\n{completed.stderr}"
        )
    failed = json.loads(result.read_text(encoding="utf-8"))["failed"]
    if failed is not None:
        pytest.fail(
            f"{Block.__module__}: {doc.relative_to(REPO)}:{failed['line']} ({failed['lang']} "
            f"block) failed:\n{failed['error']}",
            pytrace=False,
        )
