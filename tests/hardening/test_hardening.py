"""Hardening (issue 9): every input that is not a plan gets a classified answer in bounded time
and memory, every output file is written by one safe policy, bad option values are usage
errors, an unexpected exception is exit 70, and wrong types at the API are ``TypeError``s.

Every command runs in-process under an alarm (``run``), so a FIFO that blocks fails the test
instead of hanging the suite. See docs/files-and-limits.md.
"""

from __future__ import annotations

import errno
import io
import json
import os
import signal
import struct
import subprocess
import sys
import types
import zlib
from pathlib import Path

import pytest
from paths import REPO

from prompt2craft import files
from prompt2craft.cli import main
from prompt2craft.errors import ConfigurationError, ImageError, SceneError
from prompt2craft.model.category import categories

NO_FIFO = not hasattr(os, "mkfifo")


def run(capsys: pytest.CaptureFixture[str], *args: str | Path) -> tuple[int, str, str]:
    """Run ``main`` in-process with a 60 s alarm; return (exit code, stdout, stderr)."""

    def expired(signum: int, frame: object) -> None:
        raise TimeoutError(f"prompt2craft {' '.join(map(str, args))} did not finish in 60 s")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.alarm(60)
    try:
        code = main([str(arg) for arg in args])
    except SystemExit as exit_:  # argparse errors
        code = exit_.code if isinstance(exit_.code, int) else 2
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    out, err = capsys.readouterr()
    return code, out, err


def assert_usage(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    assert "Traceback" not in err and "internal error" not in err, err
    for needle in needles:
        assert needle in err, f"{needle!r} not in {err!r}"


def png_header(width: int, height: int, idat: bytes = b"", color: int = 2) -> bytes:
    """A PNG whose header claims ``width x height``; the pixel data is ``idat`` (compressed)."""

    def chunk(kind: bytes, body: bytes) -> bytes:
        return (
            struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
        )

    header = struct.pack(">IIBBBBB", width, height, 8, color, 0, 0, 0)
    data = zlib.compress(idat or b"\0" * 16)
    return (
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", data) + chunk(b"IEND", b"")
    )


def sparse(path: Path, size: int) -> Path:
    """A file of ``size`` bytes that takes no disk space (and is never read by the code)."""
    with path.open("wb") as handle:
        handle.truncate(size)
    return path


@pytest.fixture
def plan(tmp_path: Path) -> Path:
    path = tmp_path / "truck.json"
    path.write_text(categories.get("truck").template_json(), encoding="utf-8")
    return path


@pytest.fixture
def specials(tmp_path: Path) -> dict[str, Path]:
    """Paths that are not regular files: a FIFO, /dev/zero, a folder, a dangling link, nothing."""
    found = {
        "devzero": Path("/dev/zero"),
        "folder": tmp_path / "a-folder",
        "dangling": tmp_path / "dangling.json",
        "missing": tmp_path / "missing.json",
    }
    found["folder"].mkdir()
    found["dangling"].symlink_to(tmp_path / "nowhere.json")
    if not NO_FIFO:
        found["fifo"] = tmp_path / "a-fifo"
        os.mkfifo(found["fifo"])
    return found


# ------------------------------------------------------------------------- 1. bounded reads


def _input_commands(path: Path, plan: Path, out: Path) -> dict[str, list[str | Path]]:
    """Every way a file reaches the command line, with ``path`` in the file's place."""
    return {
        "validate": ["validate", path],
        "simulate": ["simulate", path, "--function", "rolling"],
        "render": ["render", path, "--out", out / "r.png"],
        "export": ["export", path, "--out", out / "x.glb"],
        "scene": ["scene", "--scene", path],
        "validate --scene": ["validate", plan, "--scene", path],
        "prompt --image": ["prompt", "hammer", "--image", path],
        "generate IMAGE": ["generate", path, "--category", "truck", "--out", out / "g"],
        "generate --config": [
            "generate",
            "--category",
            "truck",
            "--config",
            path,
            "--out",
            out / "g",
        ],
        "generate --responses": [
            "generate",
            "--category",
            "truck",
            "--backend",
            "replay",
            "--responses",
            path,
            "--out",
            out / "g",
        ],
    }


@pytest.mark.parametrize("kind", ["fifo", "devzero", "folder", "dangling", "missing"])
def test_every_input_refuses_special_files_without_blocking(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    plan: Path,
    specials: dict[str, Path],
    kind: str,
) -> None:
    if kind not in specials:
        pytest.skip("no FIFOs on this platform")
    path = specials[kind]
    for name, args in _input_commands(path, plan, tmp_path).items():
        if kind == "folder" and name == "generate --responses":
            continue  # a folder of answers is what --responses reads
        code, _, err = run(capsys, *args)  # its 60 s alarm turns a block into a failure
        assert_usage(code, err, str(path))
        if kind in ("fifo", "devzero"):
            assert "FIFO" in err or "device" in err, (name, err)
    assert not (tmp_path / "g").exists()


def test_a_name_too_long_is_a_usage_error_everywhere(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, plan: Path
) -> None:
    long = tmp_path / ("a" * 300)
    commands = list(_input_commands(long, plan, tmp_path).values())
    commands += list(_output_commands(plan, long).values())
    commands += [
        ["generate", "--category", "truck", "--out", long],
        ["generate", "--category", "truck", "--cache", long, "--out", tmp_path / "g"],
    ]
    for args in commands:
        code, _, err = run(capsys, *args)
        assert_usage(code, err, "File name too long")


def test_validate_dev_zero_and_dev_null_are_refused_as_devices(
    capsys: pytest.CaptureFixture[str],
) -> None:
    for device in ("/dev/zero", "/dev/null"):
        code, _, err = run(capsys, "validate", device)
        assert_usage(code, err, "character device", "not a regular file")


def test_files_over_the_limits_are_refused_before_they_are_read(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, plan: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from prompt2craft.model.scene import MAX_SCENE_FILE_BYTES
    from prompt2craft.prompt.image import MAX_IMAGE_FILE_BYTES

    reads: list[int] = []
    real_read = os.read

    def read(descriptor: int, count: int) -> bytes:
        reads.append(os.fstat(descriptor).st_size)
        return real_read(descriptor, count)

    monkeypatch.setattr(files.os, "read", read)
    huge_plan = sparse(tmp_path / "huge.md", files.MAX_PLAN_FILE_BYTES + 1)
    code, _, err = run(capsys, "validate", huge_plan)
    assert_usage(code, err, "more than the limit", f"{files.MAX_PLAN_FILE_BYTES:,}")
    huge_scene = sparse(tmp_path / "huge.toml", MAX_SCENE_FILE_BYTES + 1)
    code, _, err = run(capsys, "validate", plan, "--scene", huge_scene)
    assert_usage(code, err, "scene file", "more than the limit")
    huge_image = sparse(tmp_path / "huge.png", MAX_IMAGE_FILE_BYTES + 1)
    code, _, err = run(capsys, "prompt", "hammer", "--image", huge_image)
    assert_usage(code, err, "image file", "more than the limit")
    assert max(reads) < 100_000, "a byte of a file over its limit was read"  # the plan only


def test_a_plan_file_over_the_format_limit_is_an_invalid_answer(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """Under the file limit but over ParseLimits.max_bytes: the format stage says too_large."""
    path = tmp_path / "long.md"
    path.write_text("x" * 300_000)
    code, out, _ = run(capsys, "validate", path, "--json")
    assert code == 1 and json.loads(out)["failures"][0]["code"] == "format.too_large"


def test_read_bounded_never_blocks_and_names_what_it_refuses(
    tmp_path: Path, specials: dict[str, Path]
) -> None:
    for path in specials.values():
        with pytest.raises(SceneError, match="scene file"):
            files.read_bounded(path, 100, "scene file", error=SceneError)
    small = tmp_path / "small.txt"
    small.write_bytes(b"12345")
    assert files.read_bounded(small, 5) == b"12345"
    with pytest.raises(ConfigurationError, match="5 bytes, more than the limit of 4"):
        files.read_bounded(small, 4)
    link = tmp_path / "link.txt"
    link.symlink_to(small)
    assert files.read_bounded(link, 5) == b"12345"  # inputs may be links


# ------------------------------------------------------------------------- 2. scene files


class Reached(BaseException):
    """Raised by work a test says must not happen (a BaseException: no ``except Exception`` in
    the code under test turns it into an ordinary error)."""


def _scene_error(text: str, fmt: str = "toml", *, unparsed: bool = False) -> str:
    """The message of the ``SceneError`` of ``text``. ``unparsed``: refused by the cheap scan
    before any parser sees the text (the recursive parsers took 22 s and 6 GB on such text;
    ``benchmarks/parse_plan.py`` times the refusals)."""
    from prompt2craft.model import scene

    def parser(text: str) -> object:
        raise Reached("the text reached the JSON/TOML parser")

    decode_error = scene.tomllib.TOMLDecodeError
    parsers = {
        "json": types.SimpleNamespace(loads=parser),
        "tomllib": types.SimpleNamespace(loads=parser, TOMLDecodeError=decode_error),
    }
    with pytest.MonkeyPatch.context() as patch:
        for name, replacement in parsers.items() if unparsed else ():
            patch.setattr(scene, name, replacement)
        with pytest.raises(SceneError) as info:
            scene.parse_scene(text, source="my.scene", fmt=fmt)  # type: ignore[arg-type]
    message = str(info.value)
    assert message.startswith("my.scene")
    return message


@pytest.mark.parametrize(
    ("text", "fmt"),
    [
        ("[" * 2000 + "]" * 2000, "json"),
        ('{"objects": ' + '{"a": ' * 2000 + "1" + "}" * 2001, "json"),
        ("x = " + "[" * 2000 + "]" * 2000, "toml"),
        ("x = " + "{a = " * 2000 + "1" + "}" * 2000, "toml"),
    ],
)
def test_deeply_nested_scenes_are_refused_before_parsing(text: str, fmt: str) -> None:
    message = _scene_error(text, fmt, unparsed=True)
    assert "nested more than 32 levels" in message and "line 1" in message


def test_a_long_dotted_toml_key_is_refused_at_once() -> None:
    """80 KB of ``a.a.a...`` took 22 s and 6 GB in tomllib."""
    key = ".".join(["a"] * 40_000)
    for text in (f"{key} = 1\n", f'name = "x"\n[{key}]\n'):
        message = _scene_error(text, unparsed=True)
        assert "dotted key" in message and "line" in message


def test_brackets_and_dots_inside_strings_and_comments_are_text() -> None:
    from prompt2craft.model.scene import parse_scene

    text = (
        f'description = "{"[" * 100}{"a." * 100}"  # {"{" * 100}\n'
        f"# {'[' * 100}\n"
        '[[objects]]\nname = "a.b.c"\nshape = "cuboid"\nsize_mm = [1.5, 2, 3]\n'
    )
    assert parse_scene(text).names == ["a.b.c"]
    data = {"description": "[" * 100, "objects": [{"name": "a", "shape": "cuboid",
                                                   "size_mm": [1, 2, 3]}]}  # fmt: skip
    assert len(parse_scene(json.dumps(data), fmt="json")) == 1


@pytest.mark.parametrize(
    ("entry", "needle"),
    [
        ("size_mm = [true, true, true]", "size_mm[0] must be a number (mm), got true"),
        ('size_mm = ["10", 20, 30]', 'size_mm[0] must be a number (mm), got "10"'),
        ("size_mm = [0.0001, 20, 30]", "0.001 mm (1 micrometre)"),
    ],
)
def test_non_numeric_and_sub_micrometre_sizes_name_the_line_and_object(
    entry: str, needle: str
) -> None:
    text = (
        '[[objects]]\nname = "ok"\nshape = "cuboid"\nsize_mm = [1, 2, 3]\n\n'
        f'[[objects]]\nname = "bad"\nshape = "cuboid"\n{entry}\n'
    )
    message = _scene_error(text)
    assert "line 6: objects[1] ('bad') size_mm" in message and needle in message
    assert "numbers in mm, from 0.001 to 10000" in message  # what is allowed


def test_cylinder_sizes_must_be_numbers() -> None:
    message = _scene_error(
        '{"objects": [{"name": "c", "shape": "cylinder", "diameter_mm": true, "length_mm": 5}]}',
        "json",
    )
    assert "diameter_mm must be a number (mm), got true" in message


def test_object_count_is_bounded_before_validation() -> None:
    from prompt2craft.model.scene import MAX_SCENE_OBJECTS

    entries = ",".join(
        f'{{name = "o{i}", shape = "cuboid", size_mm = [1, 1, 1]}}'
        for i in range(MAX_SCENE_OBJECTS + 10)
    )
    message = _scene_error(f"objects = [{entries}]")
    assert f"more than the limit of {MAX_SCENE_OBJECTS:,}" in message


def test_cli_scene_errors_have_no_traceback(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 5000 + "]" * 5000)
    dotted = tmp_path / "dotted.toml"
    dotted.write_text(".".join(["a"] * 40_000) + " = 1\n")
    bools = tmp_path / "bools.toml"
    bools.write_text('[[objects]]\nname = "b"\nshape = "cuboid"\nsize_mm = [true, true, true]\n')
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    for path, needle in [
        (deep, "nested more than"),
        (dotted, "dotted key"),
        (bools, "must be a number"),
        (empty, "objects: Field required"),
        (binary, "not UTF-8"),
    ]:
        code, _, err = run(capsys, "scene", "--scene", path)
        assert_usage(code, err, str(path), needle)


# ------------------------------------------------------------------------- 3. images


@pytest.mark.parametrize(("width", "height"), [(1, 100_000_000), (30_000_000, 3), (40_000, 1)])
def test_extreme_aspect_ratios_are_refused_from_the_header(
    monkeypatch: pytest.MonkeyPatch, width: int, height: int
) -> None:
    from PIL import Image, ImageFile

    from prompt2craft.prompt.image import MAX_SIDE_PX, encode_image

    def decoded(*args: object, **kwargs: object) -> None:
        raise Reached("the pixels were decoded or resized")

    monkeypatch.setattr(ImageFile.ImageFile, "load", decoded)  # what decodes a PNG's pixels
    for method in ("load", "resize", "thumbnail", "reduce", "convert"):
        monkeypatch.setattr(Image.Image, method, decoded)  # refused before any of these
    with pytest.raises(ImageError) as info:
        encode_image(png_header(width, height))
    message = str(info.value)
    assert f"{width} x {height} pixels" in message and f"{MAX_SIDE_PX:,}-pixel limit" in message


def test_a_wide_image_within_the_limits_is_downscaled_cheaply() -> None:
    from prompt2craft.prompt.image import encode_image

    grey_row = b"\0" + bytes(range(256)) * 128  # one row of 32,768 grey pixels
    encoded = encode_image(png_header(32_768, 1, grey_row, color=0))
    assert (encoded.width, encoded.height) == (2048, 1) and encoded.downscaled
    rgb = (b"\0" + bytes(32_768 * 3)) * 4
    encoded = encode_image(png_header(32_768, 4, rgb), max_side_px=512)
    assert (encoded.width, encoded.height) == (512, 1)


def test_a_large_jpeg_is_decoded_at_reduced_scale(monkeypatch: pytest.MonkeyPatch) -> None:
    import numpy as np
    from PIL import Image, JpegImagePlugin

    from prompt2craft.prompt.image import encode_image

    gradient = np.add.outer(np.arange(2400), np.arange(3200)) % 256
    buffer = io.BytesIO()
    Image.fromarray(gradient.astype(np.uint8)).convert("RGB").save(buffer, "JPEG")
    decoded_sizes: list[tuple[int, int]] = []
    real_load = JpegImagePlugin.JpegImageFile.load

    def load(self: JpegImagePlugin.JpegImageFile) -> object:
        decoded_sizes.append(self.size)
        return real_load(self)

    monkeypatch.setattr(JpegImagePlugin.JpegImageFile, "load", load)
    encoded = encode_image(buffer.getvalue(), max_side_px=300)
    assert (encoded.width, encoded.height) == (300, 225)
    assert (encoded.original_width, encoded.original_height) == (3200, 2400)
    assert decoded_sizes and max(decoded_sizes[0]) <= 400  # 1/8 scale, never 3200 x 2400


def test_cli_image_errors(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    wide = tmp_path / "wide.png"
    wide.write_bytes(png_header(1, 100_000_000))
    bad = tmp_path / "bad.png"
    bad.write_text("not an image")
    for path, needle in [(wide, "32,768-pixel limit"), (bad, "a text file, not an image")]:
        code, _, err = run(capsys, "prompt", "hammer", "--image", path)
        assert_usage(code, err, str(path), needle)


# ------------------------------------------------------------------------- 4. output files


def _output_commands(plan: Path, target: Path) -> dict[str, list[str | Path]]:
    """Every command that writes a file, writing ``target`` (its suffix is chosen here)."""
    commands: dict[str, list[str | Path]] = {
        f"export .{fmt}": ["export", plan, "--out", target.with_suffix(f".{fmt}")]
        for fmt in ("glb", "gltf", "stl", "obj", "json", "xml")
    }
    commands["render"] = ["render", plan, "--out", target.with_suffix(".png"), "--width", "32",
                          "--height", "24"]  # fmt: skip
    commands["template"] = ["template", "truck", "--out", target.with_suffix(".json")]
    commands["schema"] = ["schema", "--out", target.with_suffix(".json")]
    return commands


def _written(args: list[str | Path]) -> Path:
    return Path(args[args.index("--out") + 1])


def test_no_command_writes_through_a_symlink(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, plan: Path
) -> None:
    victim = tmp_path / "victim.txt"
    for name, args in _output_commands(plan, tmp_path / "out").items():
        victim.write_text("keep")
        target = _written(args)
        target.unlink(missing_ok=True)
        target.symlink_to(victim)
        code, _, err = run(capsys, *args)
        assert_usage(code, err, "symbolic link")
        assert victim.read_text() == "keep", name
        assert target.is_symlink(), name
        target.unlink()


def test_no_command_writes_into_a_folder_or_a_fifo(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, plan: Path
) -> None:
    for args in _output_commands(plan, tmp_path / "out").values():
        target = _written(args)
        target.mkdir()
        code, _, err = run(capsys, *args)
        assert_usage(code, err, "is a folder")
        target.rmdir()
        if not NO_FIFO:
            os.mkfifo(target)
            code, _, err = run(capsys, *args)
            assert_usage(code, err, "FIFO")
            target.unlink()


def test_no_command_creates_missing_folders(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, plan: Path
) -> None:
    missing = tmp_path / "no" / "such"
    for name, args in _output_commands(plan, missing / "out").items():
        code, _, err = run(capsys, *args)
        assert_usage(code, err, "does not exist", "mkdir -p")
        assert not (tmp_path / "no").exists(), name


def test_every_command_overwrites_an_existing_file_atomically(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, plan: Path
) -> None:
    for name, args in _output_commands(plan, tmp_path / "out").items():
        target = _written(args)
        target.write_bytes(b"old")
        code, _, err = run(capsys, *args)
        if name == "render" and code == 2 and "OpenGL" in err:  # pragma: no cover - no GL
            continue
        assert code == 0, (name, err)
        assert target.read_bytes() != b"old", name
    assert not list(tmp_path.glob(".*.tmp")), "a temporary file was left behind"


def test_a_full_disk_is_a_clear_error_and_leaves_nothing(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    plan: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def full(descriptor: int, data: object) -> int:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    for name, args in _output_commands(plan, tmp_path / "out").items():
        if name == "render":
            continue  # needs OpenGL; the write is the same write_atomic
        target = _written(args)
        target.write_bytes(b"old")
        with monkeypatch.context() as patch:
            patch.setattr(files.os, "write", full)
            code, _, err = run(capsys, *args)
        assert_usage(code, err, "No space left on device", str(target.with_suffix("")))
        assert target.read_bytes() == b"old", name  # the old file is intact
    assert not list(tmp_path.glob(".*.tmp"))


def test_write_atomic_reports_the_failing_file_and_leaves_no_temporary(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[int] = []
    real_write = os.write

    def second_fails(descriptor: int, data: bytes) -> int:
        calls.append(descriptor)
        if len(calls) > 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(descriptor, data)

    monkeypatch.setattr(files.os, "write", second_fails)
    first, second = tmp_path / "a.obj", tmp_path / "a.mtl"
    with pytest.raises(ConfigurationError, match=r"a\.mtl: No space left on device; free some"):
        files.write_atomic({first: b"1", second: b"2"})
    assert list(tmp_path.iterdir()) == []


def test_a_suffix_that_contradicts_the_format_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, plan: Path
) -> None:
    for out, fmt, needle in [
        ("a.stl", "glb", "its suffix '.stl' says STL; name it"),
        ("a.xml", "glb", "says MJCF"),
        ("a.glb", "mjcf", "name it"),
        ("a.json", "obj", "says JSON"),
    ]:
        code, _, err = run(capsys, "export", plan, "--out", tmp_path / out, "--format", fmt)
        assert_usage(code, err, needle)
        assert not (tmp_path / out).exists()
    for out in ("a.jpg", "a.PNG.txt", "noext"):
        code, _, err = run(capsys, "render", plan, "--out", tmp_path / out)
        assert_usage(code, err, "must end in .png")
    # a suffix that names no format is fine with --format; a matching one too
    code, _, err = run(capsys, "export", plan, "--out", tmp_path / "a.bin", "--format", "glb")
    assert code == 0 and (tmp_path / "a.bin").read_bytes()[:4] == b"glTF"
    code, _, err = run(capsys, "export", plan, "--out", tmp_path / "m.xml", "--format", "mjcf")
    assert code == 0 and (tmp_path / "m.xml").read_text().lstrip().startswith("<mujoco")


def test_export_assembly_refuses_a_contradicting_suffix(tmp_path: Path) -> None:
    from prompt2craft.pipeline.export import export_assembly
    from prompt2craft.stages.position.placement import place

    assembly = place(categories.get("truck").template).assembly
    assert assembly is not None
    with pytest.raises(ConfigurationError, match="says STL"):
        export_assembly(assembly, tmp_path / "a.stl", format="glb")
    assert export_assembly(assembly, tmp_path / "a.STL", format="stl").exists()


def test_generate_out_follows_the_same_policy(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    file = tmp_path / "file"
    file.write_text("x")
    link = tmp_path / "link"
    link.symlink_to(tmp_path)
    cases = [(file, "it is a file"), (link, "symbolic link"), (tmp_path / "no" / "o", "mkdir -p")]
    if not NO_FIFO:
        os.mkfifo(tmp_path / "fifo")
        cases.append((tmp_path / "fifo", "not a folder"))
    for out, needle in cases:
        code, _, err = run(capsys, "generate", "--category", "truck", "--out", out, "--quiet")
        assert_usage(code, err, needle)
    assert not (tmp_path / "no").exists()
    out = tmp_path / "again"
    for _ in range(2):  # the second run replaces the first one's files
        code, _, err = run(capsys, "generate", "--category", "truck", "--out", out, "--quiet")
        assert code == 0, err
    assert not list(out.glob(".*.tmp"))


@pytest.mark.parametrize("command", ["export", "render", "template", "schema", "generate"])
def test_help_says_that_existing_files_are_replaced(
    capsys: pytest.CaptureFixture[str], command: str
) -> None:
    code, out, _ = run(capsys, command, "--help")
    assert code == 0 and "replaced" in " ".join(out.split())


# ------------------------------------------------------------------------- 5. MUJOCO_GL

_GL_SCRIPT = """
import contextlib, io, json, sys
from prompt2craft.cli import main
plan, out = sys.argv[1], sys.argv[2]
results = {}
for name, args in [
    ("validate", ["validate", "--function", "rolling", plan]),
    ("simulate", ["simulate", "--function", "rolling", plan]),
    ("export", ["export", plan, "--out", out + "/x.xml"]),
    ("render", ["render", plan, "--out", out + "/r.png", "--width", "32", "--height", "24"]),
]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(args)
    results[name] = [code, err.getvalue()]
print(json.dumps(results))
"""


def _run_with_gl(value: str, plan: Path, out: Path) -> dict[str, list]:
    env = {**os.environ, "MUJOCO_GL": value}
    done = subprocess.run(
        [sys.executable, "-c", _GL_SCRIPT, str(plan), str(out)],
        capture_output=True, text=True, timeout=300, env=env, check=False, cwd=REPO,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_bogus_mujoco_gl_breaks_only_render(tmp_path: Path, plan: Path) -> None:
    results = _run_with_gl("bogus", plan, tmp_path)
    for name in ("validate", "simulate", "export"):
        assert results[name][0] == 0, results[name]
    code, err = results["render"]
    assert_usage(code, err, "MUJOCO_GL", "bogus")
    assert (tmp_path / "x.xml").exists() and not (tmp_path / "r.png").exists()
    done = subprocess.run(
        [sys.executable, "-m", "prompt2craft", "render", str(plan), "--out", str(tmp_path / "r.png")],  # noqa: E501
        capture_output=True, text=True, timeout=300, check=False, cwd=REPO,
        env={**os.environ, "MUJOCO_GL": "bogus"},
    )  # fmt: skip
    assert_usage(done.returncode, done.stderr, "MUJOCO_GL")


def test_an_empty_mujoco_gl_is_like_unset(tmp_path: Path, plan: Path) -> None:
    results = _run_with_gl("", plan, tmp_path)
    for name in ("validate", "simulate", "export"):
        assert results[name][0] == 0, results[name]
    code, err = results["render"]
    if code == 2 and "OpenGL" in err:  # pragma: no cover - no GL here: still a clear error
        assert "Traceback" not in err and "MUJOCO_GL" in err
    else:
        assert code == 0, err
        assert (tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"


# ------------------------------------------------------------------------- 7. exit codes, types


def _all_commands(plan: Path, out: Path) -> list[tuple[str, list[str | Path]]]:
    """(handler, arguments) of every command."""
    return [
        ("cmd_generate", ["generate", "--category", "truck", "--out", out / "g", "--quiet"]),
        ("cmd_validate", ["validate", plan]),
        ("cmd_validate", ["simulate", plan, "--function", "rolling"]),
        ("cmd_render", ["render", plan, "--out", out / "r.png"]),
        ("cmd_export", ["export", plan, "--out", out / "x.glb"]),
        ("cmd_categories", ["categories"]),
        ("cmd_template", ["template", "truck"]),
        ("cmd_scene", ["scene"]),
        ("cmd_schema", ["schema"]),
        ("cmd_prompt", ["prompt", "hammer"]),
    ]


@pytest.mark.parametrize("error", [ZeroDivisionError("a bug"), RecursionError(), MemoryError()])
def test_an_unexpected_exception_in_any_command_exits_70(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    plan: Path,
    monkeypatch: pytest.MonkeyPatch,
    error: BaseException,
) -> None:
    import prompt2craft.cli as cli

    def broken(args: object) -> int:
        raise error

    for handler, args in _all_commands(plan, tmp_path):
        with monkeypatch.context() as patch:
            patch.setattr(cli, handler, broken)
            code, _, err = run(capsys, *args)
        assert code == 70, (args, err)
        assert "Traceback" not in err and "internal error" in err and "--debug" in err


def test_a_bug_deep_in_judging_exits_70(
    capsys: pytest.CaptureFixture[str], plan: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import importlib

    judge = importlib.import_module("prompt2craft.stages.judge")

    def broken(self: object, *args: object, **kwargs: object) -> object:
        raise KeyError("deep")

    monkeypatch.setattr(judge.Judge, "__call__", broken)
    for command in (["validate", plan], ["simulate", plan, "--function", "hit"]):
        code, _, err = run(capsys, *command)
        assert code == 70 and "KeyError" in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["validate", "{plan}", "--seed=-1"], "argument --seed: must be a whole number >= 0"),
        (["simulate", "{plan}", "--function", "rolling", "--seed", "-3"], "--seed"),
        (["generate", "--category", "truck", "--out", "{out}", "--seed=-1"], "--seed"),
        (["validate", "{plan}", "--seed", "x"], "--seed: must be a whole number"),
        (["generate", "--category", "truck", "--out", "{out}", "--samples", "0"],
         "argument --samples: must be a whole number >= 1, got 0"),
        (["render", "{plan}", "--out", "{out}.png", "--width", "0"], "--width: must be 1 to 4096"),
        (["render", "{plan}", "--out", "{out}.png", "--width", "100000"], "1 to 4096 pixels"),
        (["render", "{plan}", "--out", "{out}.png", "--height", "-5"], "--height"),
        (["render", "{plan}", "--out", "{out}.png", "--width", "8192", "--height", "8192"],
         "--width: must be 1 to 4096"),
        (["render", "{plan}", "--out", "{out}.png", "--width", "4096", "--height", "4096"],
         "16,000,000"),
    ],
)  # fmt: skip
def test_bad_option_values_are_usage_errors(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, plan: Path, args: list[str], needle: str
) -> None:
    filled = [a.replace("{plan}", str(plan)).replace("{out}", str(tmp_path / "o")) for a in args]
    code, _, err = run(capsys, *filled)
    assert_usage(code, err, needle)
    assert list(tmp_path.iterdir()) == [plan]  # nothing ran, nothing written


def test_render_size_is_capped_by_memory_at_the_api() -> None:
    from prompt2craft.stages.physics.render import MAX_RENDER_PIXELS, check_render_size, render_png

    check_render_size(4096, 3906)  # 15.99 Mpx: allowed
    with pytest.raises(ConfigurationError, match="more than the limit of 16,000,000"):
        render_png(None, width=4096, height=4096)  # type: ignore[arg-type]  # refused first
    with pytest.raises(ConfigurationError, match=r"1\.\.4096"):
        check_render_size(8192, 8192)
    assert MAX_RENDER_PIXELS == 16_000_000


def test_wrong_types_at_the_api_are_type_errors() -> None:
    import prompt2craft as p2c
    from prompt2craft.stages.position.placement import place

    plan = p2c.get_category("truck").template
    with pytest.raises(TypeError, match=r"expects an Assembly .* got CraftPlan; place the plan"):
        p2c.run_function_test("rolling", plan)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="place\\(\\) expects a CraftPlan, got str; parse it"):
        p2c.check_position("text")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="expects a CraftPlan, got dict"):
        place({"parts": []})  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="expects a Scene"):
        place(plan, "scene.toml")  # type: ignore[arg-type]


# ------------------------------------------------------------------------- the smoke list


def test_the_before_stop_smoke_list(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    empty = tmp_path / "EMPTY.toml"
    empty.write_text("")
    bad = tmp_path / "BAD.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\ntruncated")
    for args, expected in [
        (["validate", tmp_path / "MISSING"], 2),
        (["validate", tmp_path], 2),
        (["validate", "/dev/null"], 2),
        (["scene", "--scene", empty], 2),
        (["prompt", "hammer", "--image", bad], 2),
        (["generate", "--category", "nosuch", "--out", tmp_path / "X"], 2),
    ]:
        code, _, err = run(capsys, *args)
        assert code == expected and "Traceback" not in err, (args, err)


def test_category_files_prompt_folders_and_replay_folders_are_read_safely(tmp_path: Path) -> None:
    import os

    import prompt2craft as p2c
    from prompt2craft.errors import CategoryError, ConfigurationError
    from prompt2craft.model.category import load_category

    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    with pytest.raises(CategoryError, match=r"not a regular file|FIFO"):
        load_category(fifo)
    prompts = tmp_path / "prompts"
    prompts.mkdir()
    os.mkfifo(prompts / "initial.txt")
    with pytest.raises(ConfigurationError, match=r"FIFO|not a regular file"):
        p2c.PromptTemplates.from_dir(prompts)
    empty = tmp_path / "answers"
    empty.mkdir()
    with pytest.raises(ConfigurationError, match="no recorded answers"):
        p2c.get_backend("replay", path=str(empty))
