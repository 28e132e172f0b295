"""Encoding the input image for the LLM: formats, pass-through, downscaling, limits and errors."""

from __future__ import annotations

import base64
import io
import json
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from prompt2craft.errors import ConfigurationError, ImageError
from prompt2craft.prompt.image import EncodedImage, encode_image

ALLOWED = "PNG, JPEG or WebP"


def image_bytes(
    fmt: str, size: tuple[int, int] = (64, 48), mode: str = "RGB", **save: object
) -> bytes:
    """A small image with some structure (a gradient), encoded as ``fmt``."""
    width, height = size
    gradient = np.add.outer(np.arange(height), np.arange(width)) % 256
    array = np.stack([gradient, gradient[::-1], np.full_like(gradient, 80)], axis=-1)
    image = Image.fromarray(array.astype(np.uint8)).convert(mode)
    buffer = io.BytesIO()
    image.save(buffer, fmt, **save)
    return buffer.getvalue()


def noise_png(size: tuple[int, int]) -> bytes:
    """A PNG of random pixels: compresses badly, so it is large for its size."""
    rng = np.random.default_rng(0)
    array = rng.integers(0, 256, (size[1], size[0], 3), dtype=np.uint8)
    buffer = io.BytesIO()
    Image.fromarray(array).save(buffer, "PNG")
    return buffer.getvalue()


def png_header_only(width: int, height: int) -> bytes:
    """A PNG whose header claims ``width x height`` pixels, with almost no pixel data."""

    def chunk(kind: bytes, body: bytes) -> bytes:
        crc = zlib.crc32(kind + body)
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", crc)

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(b"\0" * 16))
        + chunk(b"IEND", b"")
    )


def decoded(encoded: EncodedImage) -> Image.Image:
    return Image.open(io.BytesIO(encoded.to_bytes()))


@pytest.mark.parametrize(
    ("fmt", "mime"), [("PNG", "image/png"), ("JPEG", "image/jpeg"), ("WEBP", "image/webp")]
)
def test_small_images_pass_through_byte_for_byte(tmp_path: Path, fmt: str, mime: str) -> None:
    data = image_bytes(fmt)
    path = tmp_path / "object.img"  # the extension says nothing: the content decides
    path.write_bytes(data)
    for source in (path, str(path), data):
        encoded = encode_image(source)
        assert encoded.mime == mime
        assert encoded.data_url.startswith(f"data:{mime};base64,")
        assert base64.b64decode(encoded.data_url.split(",", 1)[1]) == data
        assert encoded.to_bytes() == data
        assert (encoded.width, encoded.height) == (64, 48)
        assert (encoded.original_width, encoded.original_height) == (64, 48)
        assert not encoded.downscaled
        assert encoded.byte_size == len(data)


def test_repr_never_shows_the_base64() -> None:
    encoded = encode_image(image_bytes("PNG"))
    payload = encoded.data_url.split(",", 1)[1]
    assert payload[:20] not in repr(encoded)
    assert repr(encoded) == f"EncodedImage(image/png 64x48, {encoded.byte_size} bytes)"


@pytest.mark.parametrize(("fmt", "mime"), [("PNG", "image/png"), ("JPEG", "image/jpeg")])
def test_long_side_is_downscaled_keeping_aspect_ratio(fmt: str, mime: str) -> None:
    encoded = encode_image(image_bytes(fmt, (5000, 300)))
    assert encoded.downscaled
    assert encoded.mime == mime  # re-encoded in its own format
    assert (encoded.width, encoded.height) == (2048, round(300 * 2048 / 5000))
    assert (encoded.original_width, encoded.original_height) == (5000, 300)
    assert decoded(encoded).size == (2048, 123)
    assert encoded.byte_size == len(encoded.to_bytes())


def test_max_side_px_is_configurable() -> None:
    encoded = encode_image(image_bytes("WEBP", (300, 600)), max_side_px=100)
    assert (encoded.mime, encoded.width, encoded.height) == ("image/webp", 50, 100)


def test_max_bytes_triggers_a_downscale() -> None:
    data = noise_png((600, 400))
    limit = len(data) // 3
    encoded = encode_image(data, max_bytes=limit)
    assert encoded.downscaled
    assert encoded.mime == "image/png"  # fits as PNG once downscaled
    assert encoded.byte_size <= limit
    assert encoded.width < 600
    assert encoded.width / encoded.height == pytest.approx(1.5, rel=0.02)
    assert decoded(encoded).size == (encoded.width, encoded.height)


def test_a_png_stays_png_when_it_fits_after_downscaling() -> None:
    data = image_bytes("PNG", (3000, 1000))  # a smooth gradient: small as PNG
    encoded = encode_image(data)
    assert (encoded.mime, encoded.width, encoded.height) == ("image/png", 2048, 683)


def test_a_png_still_too_large_becomes_jpeg() -> None:
    noise = np.random.default_rng(3).integers(0, 256, (400, 400, 3), dtype=np.uint8)
    encoded = encode_image(noise, max_bytes=300_000)  # 480 kB as PNG, 145 kB as JPEG
    assert (encoded.mime, encoded.width, encoded.height) == ("image/jpeg", 400, 400)
    assert encoded.byte_size <= 300_000
    assert decoded(encoded).format == "JPEG"


def test_an_unreachable_byte_budget_is_an_error() -> None:
    with pytest.raises(ImageError, match=r"cannot be encoded in max_bytes=10 bytes"):
        encode_image(noise_png((50, 50)), max_bytes=10)


@pytest.mark.parametrize("bad", [0, -5, 1.5, True])
def test_limits_must_be_positive_integers(bad: object) -> None:
    with pytest.raises(ConfigurationError, match="must be a positive integer"):
        encode_image(image_bytes("PNG"), max_side_px=bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("shape", "mode"), [((48, 64), "L"), ((48, 64, 3), "RGB"), ((48, 64, 4), "RGBA")]
)
def test_numpy_arrays_become_png(shape: tuple[int, ...], mode: str) -> None:
    array = np.random.default_rng(1).integers(0, 256, shape, dtype=np.uint8)
    encoded = encode_image(array)
    assert (encoded.mime, encoded.width, encoded.height) == ("image/png", 64, 48)
    assert not encoded.downscaled
    image = decoded(encoded)
    assert image.mode == mode
    assert np.array_equal(np.asarray(image), array)  # PNG is lossless


@pytest.mark.parametrize(
    "array",
    [
        np.zeros((48, 64), dtype=np.float32),
        np.zeros((48, 64, 2), dtype=np.uint8),
        np.zeros((4, 48, 64, 3), dtype=np.uint8),
        np.zeros((0, 64, 3), dtype=np.uint8),
    ],
    ids=["float", "two-channels", "batch", "empty"],
)
def test_bad_numpy_arrays_are_refused(array: np.ndarray) -> None:
    with pytest.raises(ImageError) as error:
        encode_image(array)
    message = str(error.value)
    assert f"numpy array of shape {array.shape}" in message
    assert "H x W x 3 (RGB)" in message and "uint8" in message and ALLOWED in message


def test_pil_images_become_png_and_large_ones_are_downscaled() -> None:
    small = encode_image(Image.new("RGB", (30, 20), (200, 10, 10)))
    assert (small.mime, small.width, small.height, small.downscaled) == ("image/png", 30, 20, False)
    assert decoded(small).getpixel((5, 5)) == (200, 10, 10)
    large = encode_image(Image.new("RGB", (4096, 1024), (0, 90, 0)))
    assert (large.width, large.height, large.downscaled) == (2048, 512, True)


def test_exotic_modes_are_converted_only_when_re_encoding() -> None:
    palette = Image.new("P", (10, 10), 3)
    palette.putpalette([0, 0, 0, 0, 0, 0, 0, 0, 0, 250, 100, 50] * 64)
    assert decoded(encode_image(palette)).convert("RGB").getpixel((1, 1)) == (250, 100, 50)
    grey16 = Image.fromarray(np.full((10, 10), 32768, dtype=np.uint16))
    assert decoded(encode_image(grey16)).getpixel((1, 1)) == 128  # scaled, not clipped to 255
    cmyk = image_bytes("JPEG", (3000, 100), mode="CMYK")
    assert encode_image(cmyk, max_side_px=3000).to_bytes() == cmyk  # within limits: untouched
    downscaled = decoded(encode_image(cmyk))
    assert (downscaled.format, downscaled.mode) == ("JPEG", "RGB")


def test_transparency_is_flattened_onto_white_for_jpeg() -> None:
    array = np.random.default_rng(2).integers(0, 256, (300, 300, 4), dtype=np.uint8)
    array[..., 3] = 0  # fully transparent noise: large as PNG, plain white once flattened
    encoded = encode_image(array, max_bytes=100_000)
    assert (encoded.mime, encoded.width, encoded.height) == ("image/jpeg", 300, 300)
    assert not encoded.downscaled
    assert all(channel >= 250 for channel in decoded(encoded).getpixel((150, 150)))


def test_exif_orientation_is_applied_when_re_encoding() -> None:
    image = Image.new("RGB", (3000, 1000), (10, 10, 10))
    exif = Image.Exif()
    exif[0x0112] = 6  # "rotate 90 CW to display": a portrait phone photo stored sideways
    buffer = io.BytesIO()
    image.save(buffer, "JPEG", exif=exif)
    encoded = encode_image(buffer.getvalue())
    assert (encoded.width, encoded.height) == (683, 2048)
    assert (encoded.original_width, encoded.original_height) == (3000, 1000)


def error_for(source: object) -> str:
    with pytest.raises(ImageError) as error:
        encode_image(source)  # type: ignore[arg-type]
    message = str(error.value)
    assert ALLOWED in message
    return message


def test_a_gif_is_refused_naming_the_file_and_its_format(tmp_path: Path) -> None:
    path = tmp_path / "hammer.png"
    path.write_bytes(image_bytes("GIF"))
    message = error_for(path)
    assert str(path) in message and "is a GIF image" in message


def test_a_text_file_named_png_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "notes.png"
    path.write_text("this is not an image\n")
    message = error_for(path)
    assert str(path) in message and "is a text file, not an image" in message


@pytest.mark.parametrize("cut", [0.1, 0.5, 0.9])
@pytest.mark.parametrize("fmt", ["PNG", "JPEG", "WEBP"])
def test_truncated_images_are_refused(tmp_path: Path, fmt: str, cut: float) -> None:
    data = noise_png((80, 80)) if fmt == "PNG" else image_bytes(fmt, (80, 80))
    path = tmp_path / f"cut.{fmt.lower()}"
    path.write_bytes(data[: int(len(data) * cut)])
    message = error_for(path)
    assert str(path) in message and "corrupt or truncated" in message
    assert "BytesIO" not in message


def test_corrupt_data_is_refused(tmp_path: Path) -> None:
    data = bytearray(image_bytes("JPEG", (80, 80)))
    data[200:] = bytes(len(data) - 200)  # keep the markers' start, zero the rest
    path = tmp_path / "zeroed.jpg"
    path.write_bytes(bytes(data))
    message = error_for(path)
    assert str(path) in message and "JPEG image but is corrupt or truncated" in message


def test_an_empty_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "empty.png"
    path.write_bytes(b"")
    message = error_for(path)
    assert str(path) in message and "is empty (0 bytes)" in message


def test_a_missing_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "missing.png"
    message = error_for(path)
    assert str(path) in message and "does not exist" in message


def test_a_directory_is_refused(tmp_path: Path) -> None:
    message = error_for(tmp_path)
    assert str(tmp_path) in message and "is a directory" in message


def test_unknown_binary_data_and_other_types_are_refused() -> None:
    assert "not a recognised image format" in error_for(b"\x00\x01\x02\x03\x04garbage")
    assert "is not an image input" in error_for(12345)


@pytest.mark.filterwarnings("error")  # a Pillow DecompressionBombWarning would fail the test
@pytest.mark.parametrize(("width", "height"), [(12_000, 10_000), (20_000, 20_000)])
def test_decompression_bombs_are_refused_before_decoding(width: int, height: int) -> None:
    message = error_for(png_header_only(width, height))
    assert "decompression bomb" in message
    assert "PNG image" in message


@pytest.mark.parametrize("module", ["prompt2craft.prompt.image", "prompt2craft.prompt.build"])
def test_importing_does_not_load_pillow_or_numpy(module: str) -> None:
    code = (
        f"import json, sys, {module}\n"
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules} & {'PIL', 'numpy'})))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == []
