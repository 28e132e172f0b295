"""The input RGB image as an LLM image part: format check, size limits and a base64 data URL."""

from __future__ import annotations

import base64
import io
import math
import os
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeAlias

from prompt2craft.errors import ConfigurationError, ImageError
from prompt2craft.files import read_bounded

if TYPE_CHECKING:
    import numpy
    from PIL import Image

ImageInput: TypeAlias = "str | os.PathLike[str] | bytes | Image.Image | numpy.ndarray"
"""What ``encode_image`` accepts: a file path, encoded bytes, a PIL image or a numpy array."""

PIL_FORMATS = {"image/png": "PNG", "image/jpeg": "JPEG", "image/webp": "WEBP"}
"""The allowed MIME types and Pillow's name for each."""

_MIMES = {name: mime for mime, name in PIL_FORMATS.items()}

ALLOWED = "PNG, JPEG or WebP"
"""The allowed formats in words, as error messages say them."""

MAX_PIXELS = 100_000_000
"""Encoded images with more pixels are refused before they are decoded (decompression bombs)."""

MAX_SIDE_PX = 32_768
"""Encoded images wider or taller than this are refused before they are decoded: with
``MAX_PIXELS`` it bounds both dimensions (a 1 x 100,000,000 PNG has few pixels but no use)."""

MAX_IMAGE_FILE_BYTES = 50 * 1024 * 1024
"""Largest image file (or bytes) read; a file's size is checked before it is read."""

DEFAULT_MAX_SIDE_PX = 2048
"""Default limit on the longest side (pixels); larger images are downscaled."""

DEFAULT_MAX_BYTES = 4_000_000
"""Default limit on the encoded size (bytes); larger images are downscaled."""

_QUALITY = 90  # JPEG and WebP quality when re-encoding
_MAX_ROUNDS = 12  # shrink steps tried before giving up on max_bytes

_OTHER_FORMATS = (
    (b"GIF87a", "a GIF image"),
    (b"GIF89a", "a GIF image"),
    (b"BM", "a BMP image"),
    (b"II*\x00", "a TIFF image"),
    (b"MM\x00*", "a TIFF image"),
    (b"\x00\x00\x01\x00", "an ICO icon"),
    (b"8BPS", "a Photoshop (PSD) file"),
    (b"\xff\x0a", "a JPEG XL image"),
    (b"\x00\x00\x00\x0cJXL ", "a JPEG XL image"),
    (b"%PDF", "a PDF document"),
    (b"PK\x03\x04", "a ZIP archive"),
)


@dataclass(frozen=True)
class EncodedImage:
    """An image ready to be sent to an LLM.

    Attributes:
        data_url: ``data:<mime>;base64,<data>``, the ``image_url`` of an OpenAI-style message.
        mime: ``image/png``, ``image/jpeg`` or ``image/webp``.
        width: Width of the encoded image (pixels).
        height: Height of the encoded image (pixels).
        original_width: Width of the input (pixels, as stored in the file).
        original_height: Height of the input (pixels, as stored in the file).
        downscaled: True when the encoded image has fewer pixels than the input.
        byte_size: Size of the encoded image (bytes, before base64).
    """

    data_url: str = field(repr=False)
    mime: str
    width: int
    height: int
    original_width: int
    original_height: int
    downscaled: bool
    byte_size: int

    def to_bytes(self) -> bytes:
        """The encoded image file (the data URL's payload)."""
        return base64.b64decode(self.data_url.split(",", 1)[1])

    def __repr__(self) -> str:
        scaled = (
            f", downscaled from {self.original_width}x{self.original_height}"
            if self.downscaled
            else ""
        )
        return (
            f"EncodedImage({self.mime} {self.width}x{self.height}, {self.byte_size} bytes{scaled})"
        )


def encode_image(
    image: ImageInput,
    *,
    max_side_px: int = DEFAULT_MAX_SIDE_PX,
    max_bytes: int = DEFAULT_MAX_BYTES,
) -> EncodedImage:
    """Check an image and encode it as a data URL for an LLM.

    Files and bytes are recognised by their content (magic bytes), never by the file name, and
    fully decoded once to catch truncated or corrupt data. An image within both limits is sent
    byte-for-byte unchanged. A larger one (longest side over ``max_side_px`` or more than
    ``max_bytes``) is downscaled with its aspect ratio kept (Lanczos), turned upright from its
    EXIF orientation, and re-encoded in its own format; a PNG that is still over ``max_bytes``
    becomes a JPEG, and the image shrinks further until it fits. PIL images and numpy arrays
    (``H x W``, ``H x W x 3`` or ``H x W x 4``, uint8) are encoded as PNG under the same limits.
    Exotic modes (CMYK, palette, 16-bit) are converted to 8-bit grey, RGB or RGBA only when an
    image is re-encoded; transparency is flattened onto white for JPEG.

    Untrusted input is bounded before it is decoded: a file is read only if it is a regular file
    of at most ``MAX_IMAGE_FILE_BYTES`` (a FIFO or device is refused without blocking), and the
    size in the image's header must be at most ``MAX_SIDE_PX`` a side and ``MAX_PIXELS`` in all.
    A JPEG to be downscaled is decoded at reduced scale (Pillow's ``draft``); every downscale
    reduces by an integer factor first (``reducing_gap``), so memory stays near the decoded size.

    Args:
        image: A file path, the bytes of an image file, a ``PIL.Image.Image`` or a numpy array.
        max_side_px: Longest side allowed (pixels).
        max_bytes: Encoded size allowed (bytes, before base64).

    Returns:
        The encoded image with its size before and after.

    Raises:
        ImageError: the input is missing, unreadable, not a regular file, empty, larger than
            ``MAX_IMAGE_FILE_BYTES``, corrupt, not PNG/JPEG/WebP, above ``MAX_SIDE_PX`` or
            ``MAX_PIXELS``, or cannot be made to fit ``max_bytes``; the message names the file,
            says what it is and lists the allowed formats.
        ConfigurationError: a limit is not a positive integer.
    """
    for name, value in (("max_side_px", max_side_px), ("max_bytes", max_bytes)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigurationError(f"{name} must be a positive integer, got {value!r}")
    pil_image = sys.modules.get("PIL.Image")  # a PIL image implies Pillow is already imported
    if pil_image is not None and isinstance(image, pil_image.Image):
        return _reencode(image, "PNG", "the PIL image", max_side_px, max_bytes)
    if hasattr(image, "__array_interface__") or hasattr(image, "__array__"):
        return _reencode(_from_array(image), "PNG", "the numpy array", max_side_px, max_bytes)
    if isinstance(image, bytes | bytearray | memoryview):
        data, source = bytes(image), "the image data"
    elif isinstance(image, str | os.PathLike):
        data, source = _read(Path(image))
    else:
        raise _error(
            f"the {type(image).__name__} object",
            "is not an image input; pass a file path, the file's bytes, a PIL image or a "
            "numpy array",
        )
    if len(data) > MAX_IMAGE_FILE_BYTES:
        raise _error(
            source,
            f"is {len(data):,} bytes, more than the limit of {MAX_IMAGE_FILE_BYTES:,} bytes "
            f"({MAX_IMAGE_FILE_BYTES // (1024 * 1024)} MiB)",
        )
    mime, what = _identify(data[:64])
    if mime is None:
        raise _error(source, f"is {what}")
    header = _open(data, mime, what, source)  # the header only: sizes checked, nothing decoded
    size = header.size
    fits = max(size) <= max_side_px and len(data) <= max_bytes
    if not fits and mime == "image/jpeg" and max(size) > max_side_px:
        # JPEG decodes at 1/2, 1/4 or 1/8 scale: never materialise the full image.
        ratio = max_side_px / max(size)
        header.draft(
            header.mode, (max(1, math.ceil(size[0] * ratio)), max(1, math.ceil(size[1] * ratio)))
        )
    decoded = _load(header, what, source)
    if fits:
        return EncodedImage(
            data_url=_data_url(mime, data),
            mime=mime,
            width=decoded.width,
            height=decoded.height,
            original_width=decoded.width,
            original_height=decoded.height,
            downscaled=False,
            byte_size=len(data),
        )
    from PIL import ImageOps

    upright = ImageOps.exif_transpose(decoded)  # re-encoding drops EXIF: keep what a viewer shows
    # Encoded size grows roughly with the pixel count: start near the byte budget (a scale of
    # the original size, so relative to a JPEG decoded at reduced scale it is larger).
    start = min(1.0, 0.95 * math.sqrt(max_bytes / len(data))) * max(size) / max(decoded.size)
    return _reencode(upright, PIL_FORMATS[mime], source, max_side_px, max_bytes, size, start)


def _error(source: str, problem: str) -> ImageError:
    return ImageError(f"{source} {problem}; allowed image formats are {ALLOWED}")


def _read(path: Path) -> tuple[bytes, str]:
    """The file's bytes, read within ``MAX_IMAGE_FILE_BYTES`` (FIFOs and devices refused)."""
    source = repr(str(path))
    try:
        is_dir, missing = path.is_dir(), not path.exists() and not path.is_symlink()
    except OSError:  # e.g. a name too long: read_bounded says why
        is_dir = missing = False
    if is_dir:
        raise _error(source, "is a directory, not an image file")
    if missing:
        hint = " (URLs are not fetched: download the image first)" if "://" in str(path) else ""
        raise _error(source, f"cannot be read: the file does not exist{hint}")
    try:
        data = read_bounded(path, MAX_IMAGE_FILE_BYTES, "image file", error=ImageError)
    except ImageError as error:
        raise ImageError(f"{error}; allowed image formats are {ALLOWED}") from None
    if not data:
        raise _error(source, "is empty (0 bytes)")
    return data, source


def _identify(head: bytes) -> tuple[str | None, str]:
    """The MIME type (None when not allowed) and what the data is, in words, from its start."""
    if head.startswith(b"\x89PNG\r\n\x1a\n"):
        return "image/png", "a PNG image"
    if head.startswith(b"\xff\xd8\xff"):
        return "image/jpeg", "a JPEG image"
    if head[:4] == b"RIFF" and head[8:12] == b"WEBP":
        return "image/webp", "a WebP image"
    for magic, what in _OTHER_FORMATS:
        if head.startswith(magic):
            return None, what
    if head[4:8] == b"ftyp":
        brand = head[8:12]
        if brand.startswith(b"avi"):
            return None, "an AVIF image"
        if brand in (b"heic", b"heix", b"hevc", b"mif1", b"msf1"):
            return None, "a HEIC/HEIF image"
        return None, "an MP4/QuickTime video or other ISO media file"
    if all(byte >= 0x20 or byte in b"\t\n\r\f" for byte in head):
        if b"<svg" in head.lower() or head.lstrip().startswith(b"<?xml"):
            return None, "an SVG or XML text file, not a raster image"
        return None, "a text file, not an image"
    return None, f"not a recognised image format (it starts with bytes {head[:8].hex(' ')})"


def _open(data: bytes, mime: str, what: str, source: str) -> Image.Image:
    """Open the image (its header only), refusing more than ``MAX_SIDE_PX`` a side or more than
    ``MAX_PIXELS`` in all before anything is decoded."""
    from PIL import Image

    try:
        with warnings.catch_warnings():
            # Pillow warns from ~89 MP and raises from ~179 MP; MAX_PIXELS decides here.
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            header = Image.open(io.BytesIO(data), formats=[PIL_FORMATS[mime]])
    except Image.DecompressionBombError as error:
        raise _error(
            source,
            f"is {what} too large to decode safely, a possible decompression bomb ({error}); "
            "downscale it before use",
        ) from None
    except Exception as error:  # untrusted data: any decoder failure means corrupt
        raise _corrupt(source, what, error) from None
    _check_size(header.width, header.height, what, source)
    return header


def _check_size(width: int, height: int, what: str, source: str) -> None:
    pixels = width * height
    if min(width, height) < 1:
        raise _error(source, f"is {what} of {width} x {height} pixels: it has no pixels")
    if max(width, height) > MAX_SIDE_PX:
        raise _error(
            source,
            f"is {what} of {width} x {height} pixels, wider or taller than the "
            f"{MAX_SIDE_PX:,}-pixel limit on either side that guards against decompression bombs "
            "and unusable aspect ratios; crop or downscale it before use",
        )
    if pixels > MAX_PIXELS:
        raise _error(
            source,
            f"is {what} of {width} x {height} pixels ({pixels / 1e6:.0f} "
            f"megapixels), above the {MAX_PIXELS / 1e6:g}-megapixel limit that guards against "
            "decompression bombs; downscale it before use",
        )


def _load(image: Image.Image, what: str, source: str) -> Image.Image:
    """Decode fully (catches truncated or corrupt data)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            image.load()
    except Exception as error:
        raise _corrupt(source, what, error) from None
    return image


def _corrupt(source: str, what: str, error: Exception) -> ImageError:
    from PIL import Image

    # UnidentifiedImageError's text is the repr of our buffer: useless to the reader.
    reason = "Pillow cannot open it" if isinstance(error, Image.UnidentifiedImageError) else error
    return _error(source, f"starts like {what} but is corrupt or truncated ({reason})")


def _from_array(array: Any) -> Image.Image:
    import numpy as np
    from PIL import Image

    array = np.asarray(array)
    shape_ok = array.ndim == 2 or (array.ndim == 3 and array.shape[2] in (3, 4))
    if array.dtype != np.uint8 or not shape_ok or array.size == 0:
        raise _error(
            f"the numpy array of shape {array.shape} and dtype {array.dtype}",
            "is not an image array; use H x W (grey), H x W x 3 (RGB) or H x W x 4 (RGBA) "
            "uint8 values 0-255 (for floats in [0, 1]: (array * 255).round().astype('uint8')), "
            "encoded as PNG",
        )
    return Image.fromarray(np.ascontiguousarray(array))


def _reencode(
    image: Image.Image,
    fmt: str,
    source: str,
    max_side_px: int,
    max_bytes: int,
    original_size: tuple[int, int] | None = None,
    start_scale: float = 1.0,
) -> EncodedImage:
    """Encode ``image`` as ``fmt``, shrinking (and PNG -> JPEG) until both limits hold."""
    from PIL import Image

    original_width, original_height = original_size or image.size
    _check_size(image.width, image.height, "an image", source)
    image = _convert_mode(image, fmt)
    scale = min(start_scale, max_side_px / max(image.size))
    for _ in range(_MAX_ROUNDS):
        size = (max(1, round(image.width * scale)), max(1, round(image.height * scale)))
        # reducing_gap: a cheap integer box reduction first, then Lanczos over the last factor
        # of 3 at most, so an extreme downscale never builds huge filter tables.
        resized = (
            image
            if size == image.size
            else image.resize(size, Image.Resampling.LANCZOS, reducing_gap=3.0)
        )
        buffer = io.BytesIO()
        resized.save(buffer, fmt, **({} if fmt == "PNG" else {"quality": _QUALITY}))
        data = buffer.getvalue()
        if len(data) <= max_bytes:
            mime = _MIMES[fmt]
            return EncodedImage(
                data_url=_data_url(mime, data),
                mime=mime,
                width=resized.width,
                height=resized.height,
                original_width=original_width,
                original_height=original_height,
                downscaled=resized.width * resized.height < original_width * original_height,
                byte_size=len(data),
            )
        if fmt == "PNG":  # still too large as PNG: JPEG at the same size first
            fmt = "JPEG"
            image = _convert_mode(image, fmt)
            continue
        scale *= min(0.9, 0.95 * math.sqrt(max_bytes / len(data)))
    raise _error(
        source,
        f"cannot be encoded in max_bytes={max_bytes} bytes even at {resized.width} x "
        f"{resized.height} pixels; raise max_bytes",
    )


def _convert_mode(image: Image.Image, fmt: str) -> Image.Image:
    """8-bit grey, RGB or RGBA for ``fmt``: 16-bit grey rescaled, alpha onto white for JPEG."""
    from PIL import Image

    if image.mode.startswith("I"):
        # 16-bit grey: Pillow's own conversion to L clips at 255, so scale the range first.
        image = image.convert("I").point(lambda value: value * (1 / 256)).convert("L")
    has_alpha = image.mode in ("RGBA", "RGBa", "LA", "La", "PA") or "transparency" in image.info
    if not has_alpha:
        if image.mode in ("L", "RGB"):
            return image
        return image.convert("L" if image.mode in ("1", "F") else "RGB")
    rgba = image if image.mode == "RGBA" else image.convert("RGBA")
    if fmt != "JPEG":
        return rgba
    flat = Image.new("RGB", rgba.size, (255, 255, 255))
    flat.paste(rgba, mask=rgba.getchannel("A"))
    return flat


def _data_url(mime: str, data: bytes) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"
