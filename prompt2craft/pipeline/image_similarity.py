"""How well a craft's silhouette matches the object in a photo, with no reference mesh (IoU)."""

from __future__ import annotations

import io
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from pydantic import BaseModel, ConfigDict

from prompt2craft.errors import ConfigurationError
from prompt2craft.model.silhouette import (
    CameraView,
    Silhouettes,
    check_distance,
    fill_holes_of,
    silhouette_mask,
    view_axes,
)

if TYPE_CHECKING:
    import numpy as np

    from prompt2craft.model.assembly import Assembly
    from prompt2craft.model.scene import Scene
    from prompt2craft.prompt.image import ImageInput

__all__ = [
    "ALPHA_THRESHOLD",
    "DISTANCES",
    "ELEVATIONS_DEG",
    "MASK_SIDE_PX",
    "YAWS_DEG",
    "CameraView",
    "ImageSimilarity",
    "ObjectMask",
    "fit_view",
    "image_similarity",
    "object_mask",
    "render_view_png",
    "silhouette_iou",
]

MaskSource = Literal["alpha", "border", "none"]

MASK_SIDE_PX = 160
"""The image is downscaled (Lanczos, aspect kept) so its longer side is at most this many pixels
before the object is looked for; masks and fits work at that size."""

MIN_SIDE_PX = 16
"""A smaller image (either side, after downscaling) is too small to tell object from background."""

ALPHA_THRESHOLD = 127
"""With a transparent background, a pixel whose alpha is above this (0-255) is the object."""

RING_PX = 3
"""Width of the border ring whose colour is the background model (pixels at ``MASK_SIDE_PX``)."""

PALETTE_COLOURS = 3
"""At most this many background colours are taken from the border ring (a two-tone floor, a
gradient): the clusters of its pixels' colours."""

PALETTE_SHARE = 0.15
"""A cluster of border colours is a background colour when it holds at least this fraction of
the ring (so an object that touches a little of the border never becomes background)."""

SPREAD_MAX = 24.0
"""A border whose colour spread (the median distance of ring pixels to the nearest background
colour, RGB 0-255) is above this is not a plain background: no mask."""

THRESHOLD_FLOOR = 30.0
"""The least colour distance (RGB 0-255) from the background colour that counts as object."""

THRESHOLD_PER_SPREAD = 4.0
"""The object threshold is ``max(THRESHOLD_FLOOR, THRESHOLD_PER_SPREAD * spread)``."""

TOUCH_MAX = 0.5
"""When more than this fraction of the border ring looks like object, there is no background."""

MIN_AREA = 0.005
"""An object covering less than this fraction of the image is not found."""

MAX_AREA = 0.9
"""An object covering more than this fraction of the image is not told from the background."""

KEEP_COMPONENT = 0.2
"""Connected pieces of the object are kept when at least this fraction of the largest one."""

YAWS_DEG = tuple(float(yaw) for yaw in range(0, 360, 15))
"""The yaws of the coarse view search (24 views around the craft, every 15 degrees)."""

ELEVATIONS_DEG = (0.0, 15.0, 30.0, 45.0, 60.0)
"""The elevations of the coarse view search (degrees above the horizon)."""

REFINE_CANDIDATES = 2
"""The best coarse views refined by a local search of yaw and elevation."""

REFINE_STEPS_DEG = (7.5, 3.75)
"""The steps of that local search (yaw and elevation, degrees)."""

REFINE_MAX_MOVES = 6
"""The most moves of that local search at each step (it stops earlier when no move helps)."""

DISTANCES: tuple[float | None, ...] = (None, 1.8, 2.5, 4.0)
"""The camera distances tried for each refined direction (bounding radii, ``CameraView``; None:
orthographic). The coarse grid is orthographic; the best of these then starts the local
search, which also moves the distance."""

COARSE_PINHOLE_ELEVATIONS_DEG = (15.0, 30.0, 45.0)
"""On the default grid, the elevations whose directions are scored through the middle pinhole
of ``DISTANCES`` too (every yaw): where most photos are taken from, and where an orthographic
score misranks directions of a near camera most."""

REFINE_STEPS_INVERSE = (0.08, 0.04)
"""The steps of the local search in ``1 / distance`` (0: orthographic), beside those of yaw and
elevation: perspective grows with ``1 / distance``."""

MIN_DISTANCE = 1.25
"""The nearest camera the local search moves to (bounding radii)."""

VIEW_CAMERA = "fitted"
"""The camera ``render_view_png`` adds to the model it renders."""


@dataclass(frozen=True, eq=False)
class ObjectMask:
    """Where the object is in an image, found without a reference mesh (``object_mask``).

    Attributes:
        mask: ``H x W`` bool array (True on the object) at the working size (longer side at most
            ``MASK_SIDE_PX``), or None when no object could be told from its background.
        source: ``alpha`` (the image's transparency), ``border`` (the background colour taken
            from the image's border) or ``none`` (no mask: ``reason`` says why).
        confidence: How far the mask can be trusted, in [0, 1] (docs/critic.md gives the
            formulas); 0 when there is no mask.
        reason: One sentence: how the mask was found, or why there is none.
        image_width: Width of the input image (pixels, upright).
        image_height: Height of the input image (pixels, upright).
        holes_filled: True when regions the object encloses were filled (the border model),
            so a craft's silhouette is filled the same way before it is compared.
    """

    mask: np.ndarray | None
    source: MaskSource
    confidence: float
    reason: str
    image_width: int
    image_height: int
    holes_filled: bool = False

    def __post_init__(self) -> None:
        if self.source not in ("alpha", "border", "none"):
            raise ConfigurationError(
                f"mask source must be 'alpha', 'border' or 'none', got {self.source!r}"
            )
        if (self.mask is None) != (self.source == "none"):
            raise ConfigurationError(
                "an ObjectMask has a mask exactly when its source is not 'none'; "
                f"got source {self.source!r} with {'no' if self.mask is None else 'a'} mask"
            )
        if not 0.0 <= self.confidence <= 1.0:
            raise ConfigurationError(
                f"an ObjectMask's confidence is in [0, 1], got {self.confidence!r}"
            )
        if self.mask is not None:
            shape = getattr(self.mask, "shape", ())
            if str(getattr(self.mask, "dtype", "")) != "bool" or len(shape) != 2 or 0 in shape:
                raise ConfigurationError(
                    "an ObjectMask's mask is a 2-D numpy bool array (H x W, True on the "
                    f"object); got {type(self.mask).__name__} of shape {shape}"
                )

    @property
    def ok(self) -> bool:
        """True when there is a mask to compare with."""
        return self.mask is not None

    @property
    def area_fraction(self) -> float:
        """The fraction of the image the object covers (0 without a mask)."""
        return 0.0 if self.mask is None else float(self.mask.mean())

    def __repr__(self) -> str:
        size = (
            "no mask"
            if self.mask is None
            else f"{self.mask.shape[1]}x{self.mask.shape[0]} mask, "
            f"{100 * self.area_fraction:.0f}% object"
        )
        return (
            f"ObjectMask(source={self.source!r}, confidence={self.confidence:.2f}, {size}, "
            f"image {self.image_width}x{self.image_height}: {self.reason})"
        )


class ImageSimilarity(BaseModel):
    """How well a craft's silhouette matches the object in a photo (``image_similarity``).

    Attributes:
        iou: Intersection over union of the craft's silhouette from ``view`` and the object's
            mask, in [0, 1]; None when the photo gave no mask (``note`` says why).
        view: The best view found (pixels of the input image), or None.
        mask_source: ``alpha``, ``border`` or ``none`` (``ObjectMask.source``).
        mask_confidence: The mask's confidence in [0, 1].
        note: Why ``iou`` is None, or a caveat about the mask; empty otherwise.
    """

    model_config = ConfigDict(frozen=True)

    iou: float | None
    view: CameraView | None
    mask_source: MaskSource
    mask_confidence: float
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        """The result as JSON-able values."""
        return self.model_dump(mode="json")

    def __str__(self) -> str:
        mask = f"mask: {self.mask_source}, confidence {self.mask_confidence:.2f}"
        if self.iou is None or self.view is None:
            return f"silhouette IoU: none ({mask}): {self.note}"
        note = f"; {self.note}" if self.note else ""
        return (
            f"silhouette IoU {self.iou:.3f} at {self.view} ({self.view.describe()}; {mask}){note}"
        )


# ---------------------------------------------------------------------------- the object mask


def object_mask(image: ImageInput) -> ObjectMask:
    """Find the object in an image: its alpha channel, else a plain background seen at its border.

    The image is read and checked as ``prompt2craft.prompt.image.encode_image`` does (PNG, JPEG
    or WebP; size limits; special files refused) and downscaled so its longer side is at most
    ``MASK_SIDE_PX``. An alpha channel that is not fully opaque gives the mask directly (alpha
    above ``ALPHA_THRESHOLD``). Otherwise the border model of docs/critic.md applies: the median
    colour of a ``RING_PX`` ring along the image's edge is the background; pixels far enough from
    it are the object, its largest connected pieces kept and their holes filled. When that model
    does not hold (a busy border, an object over most of the border, nothing or almost everything
    found), the mask is None, ``source`` is ``"none"`` and ``reason`` says why.

    Args:
        image: A file path, the file's bytes, a PIL image or a numpy array.

    Raises:
        ImageError: the image cannot be read or is not an allowed image (see ``encode_image``).
    """
    import numpy as np
    from PIL import Image, ImageOps

    from prompt2craft.prompt.image import MAX_IMAGE_FILE_BYTES, encode_image

    encoded = encode_image(image, max_side_px=MASK_SIDE_PX, max_bytes=MAX_IMAGE_FILE_BYTES)
    opened = Image.open(io.BytesIO(encoded.to_bytes()))
    opened.load()
    decoded = ImageOps.exif_transpose(opened)
    width, height = encoded.original_width, encoded.original_height
    if (decoded.width > decoded.height) != (width > height):  # turned upright from EXIF
        width, height = height, width
    size = (width, height)
    if min(decoded.size) < MIN_SIDE_PX:
        return _none(
            f"the image is {width} x {height} pixels ({decoded.width} x {decoded.height} at "
            f"the working size): at least {MIN_SIDE_PX} pixels a side are needed to tell an "
            "object from its background",
            size,
        )
    has_alpha = decoded.mode in ("RGBA", "LA", "PA", "RGBa", "La") or (
        "transparency" in decoded.info
    )
    rgba = np.asarray(decoded.convert("RGBA"))
    if has_alpha and int(rgba[..., 3].min()) < 255:
        return _alpha_mask(rgba[..., 3], size)
    return _border_mask(rgba[..., :3].astype(np.float32), size)


def _none(reason: str, size: tuple[int, int]) -> ObjectMask:
    return ObjectMask(None, "none", 0.0, reason, image_width=size[0], image_height=size[1])


def _checked_area(mask: np.ndarray, source: MaskSource, what: str) -> str | None:
    """Why the mask is unusable (empty or almost the whole image), or None."""
    area = float(mask.mean())
    if area < MIN_AREA:
        return (
            f"{what} covers {100 * area:.2f}% of the image, less than the {100 * MIN_AREA:g}% "
            "an object must cover to be compared"
        )
    if area > MAX_AREA:
        return (
            f"{what} covers {100 * area:.0f}% of the image, more than {100 * MAX_AREA:g}%: the "
            f"object cannot be told from the background by its {source}"
        )
    return None


def _alpha_mask(alpha: np.ndarray, size: tuple[int, int]) -> ObjectMask:
    mask = alpha > ALPHA_THRESHOLD
    if not mask.any():
        return _none(
            "the alpha channel is fully transparent (no pixel above "
            f"{ALPHA_THRESHOLD}): there is no object to compare with",
            size,
        )
    problem = _checked_area(mask, "alpha", "the opaque part of the alpha channel")
    if problem is not None:
        return _none(problem, size)
    clean = float(((alpha <= 16) | (alpha >= 239)).mean())
    return ObjectMask(
        mask,
        "alpha",
        round(clean, 4),
        f"the image's alpha channel (above {ALPHA_THRESHOLD} is the object)",
        image_width=size[0],
        image_height=size[1],
    )


def _palette(pixels: np.ndarray) -> list[np.ndarray]:
    """The background's colours: up to ``PALETTE_COLOURS`` clusters of the ring's pixels (k-means
    from brightness quantiles, medians as centres), each holding at least ``PALETTE_SHARE`` of
    them; one colour (the median) when the ring is plain."""
    import numpy as np

    brightness = pixels.sum(axis=1)
    quantiles = np.linspace(0.15, 0.85, PALETTE_COLOURS)
    centres = [pixels[np.argsort(brightness)[int(q * (len(pixels) - 1))]] for q in quantiles]
    for _ in range(8):
        nearest = np.argmin([np.linalg.norm(pixels - c, axis=1) for c in centres], axis=0)
        centres = [
            np.median(pixels[nearest == k], axis=0) if (nearest == k).any() else centres[k]
            for k in range(len(centres))
        ]
    shares = np.bincount(nearest, minlength=len(centres)) / len(pixels)
    kept = [c for c, share in zip(centres, shares, strict=True) if share >= PALETTE_SHARE]
    return kept or [np.median(pixels, axis=0)]


def _border_mask(rgb: np.ndarray, size: tuple[int, int]) -> ObjectMask:
    import numpy as np
    from scipy import ndimage

    height, width = rgb.shape[:2]
    ring = np.zeros((height, width), dtype=bool)
    ring[:RING_PX], ring[-RING_PX:], ring[:, :RING_PX], ring[:, -RING_PX:] = True, True, True, True
    palette = _palette(rgb[ring])
    distance = np.min(
        [np.linalg.norm(rgb - colour, axis=2) for colour in palette], axis=0
    )  # to the nearest background colour
    spread = float(np.median(distance[ring]))
    base = threshold = max(THRESHOLD_FLOOR, THRESHOLD_PER_SPREAD * spread)
    colour = "; ".join(", ".join(f"{v:.0f}" for v in background) for background in palette)

    def none(reason: str) -> ObjectMask:
        return _none(reason, size)

    if spread > SPREAD_MAX:
        return none(
            f"the image's border is not a plain background: its colours spread "
            f"{spread:.1f} (median RGB distance to the nearest of its main colours) against at "
            f"most {SPREAD_MAX:g}; use a photo on a plain background or one with a transparent "
            "background (alpha)"
        )
    raw = distance > threshold
    touch = float(raw[ring].mean())
    if touch > TOUCH_MAX:
        return none(
            f"{100 * touch:.0f}% of the image's border differs from its main colours "
            f"({colour}): the object fills the frame or the background is not plain; use a "
            "photo with background around the object"
        )
    if raw.any():  # edges unbiased: halfway to the object's colours, never below the floor
        threshold = max(threshold, 0.5 * float(np.percentile(distance[raw], 20)))
        raw = distance > threshold
    labels, count = ndimage.label(raw)
    if count:
        areas = np.bincount(labels.ravel())[1:]
        keep = np.flatnonzero(areas >= KEEP_COMPONENT * areas.max()) + 1
        mask = ndimage.binary_fill_holes(np.isin(labels, keep))
    else:
        mask = raw
    problem = _checked_area(mask, "border", "what differs from the border's colours")
    if problem is not None:
        return none(problem)
    # docs/critic.md, "The object mask": the confidence's four factors
    uniformity = min(1.0, max(0.0, 1.0 - spread / SPREAD_MAX))
    contrast = min(1.0, max(0.0, float(np.median(distance[mask])) / base - 1.0))
    near = ndimage.binary_dilation(mask, iterations=1)
    stray = min(1.0, float(((distance > base / 2) & ~near).sum()) / float(mask.sum()))
    touch = float(mask[ring].mean())
    confidence = uniformity * contrast * (1.0 - stray) * (1.0 - touch)
    return ObjectMask(
        mask,
        "border",
        round(confidence, 4),
        f"pixels more than {threshold:.0f} (RGB distance) from the border's colours "
        f"({colour}, spread {spread:.1f})",
        holes_filled=True,
        image_width=size[0],
        image_height=size[1],
    )


# ---------------------------------------------------------------------------- fitting a view


@dataclass
class _Target:
    """The mask at the working size, and what fits read from it."""

    mask: np.ndarray
    fill: bool
    area: float
    centroid: np.ndarray
    box_center: np.ndarray
    box_size: np.ndarray
    px_x: float  # input-image pixels per working pixel, along x and y
    px_y: float


def _target(mask: ObjectMask) -> _Target:
    import numpy as np

    if mask.mask is None:
        raise ConfigurationError(
            f"the image gave no object mask ({mask.reason}), so no silhouette can be compared; "
            "check mask.ok first"
        )
    array = mask.mask
    ys, xs = np.nonzero(array)
    if not len(xs):
        raise ConfigurationError(
            "the object mask is empty (no True pixel), so no silhouette can be fitted to it; "
            "use object_mask(image), which never returns an empty mask"
        )
    low = np.array([xs.min(), ys.min()], dtype=float)
    high = np.array([xs.max(), ys.max()], dtype=float) + 1.0
    return _Target(
        mask=array,
        fill=mask.holes_filled,
        area=float(len(xs)),
        centroid=np.array([xs.mean(), ys.mean()]) + 0.5,
        box_center=(low + high) / 2.0,
        box_size=high - low,
        px_x=mask.image_width / array.shape[1],
        px_y=mask.image_height / array.shape[0],
    )


class _Fitter:
    """Scores views of one assembly against one mask, at the mask's working size (pixels)."""

    def __init__(self, assembly: Assembly, target: _Target) -> None:
        self.target = target
        self.silhouettes = Silhouettes(assembly)
        self.height, self.width = target.mask.shape

    def draw(self, outlines: Any, scale: float, offset: Any, *, fill: bool) -> np.ndarray:
        image = self.silhouettes.draw(outlines, scale, offset, self.width, self.height)
        return fill_holes_of(image) if fill and self.target.fill else image

    def iou(self, image: np.ndarray) -> float:
        import numpy as np

        union = np.count_nonzero(image | self.target.mask)
        return float(np.count_nonzero(image & self.target.mask)) / union if union else 0.0

    def fit(
        self, yaw: float, elevation: float, level: int, distance: float | None = None
    ) -> tuple[float, float, Any]:
        """The best IoU for a direction and camera distance (None: orthographic), with its
        scale (px/mm) and offset (px). Level 0: the silhouette's bounding box matched to the
        mask's (holes not filled); 1: then its area and centroid, once; 2: twice, then the scale
        nudged by 4% either way about the mask's centroid."""
        import numpy as np

        outlines = self.silhouettes.outlines(yaw, elevation, distance)
        low, high = outlines.low_mm, outlines.high_mm
        extent = np.maximum(high - low, 1e-6)
        target = self.target
        scale = float(math.sqrt(target.box_size[0] / extent[0] * target.box_size[1] / extent[1]))
        offset = target.box_center - scale * (low + high) / 2.0
        image = self.draw(outlines, scale, offset, fill=level > 0)
        best = (self.iou(image), scale, offset)
        if level == 0:
            return best
        for _ in range(level):  # area and centroid matched to the mask's
            ys, xs = np.nonzero(image)
            if not len(xs):
                break
            centroid = np.array([xs.mean(), ys.mean()]) + 0.5
            mm = (centroid - offset) / scale
            scale = scale * math.sqrt(target.area / len(xs))
            offset = target.centroid - scale * mm
            image = self.draw(outlines, scale, offset, fill=True)
            best = max(best, (self.iou(image), scale, offset), key=lambda fit: fit[0])
        if level == 1:
            return best
        _, scale, offset = best
        for factor in (0.96, 1.04):
            nudged = scale * factor
            moved = target.centroid - (target.centroid - offset) * factor
            candidate = (self.iou(self.draw(outlines, nudged, moved, fill=True)), nudged, moved)
            best = max(best, candidate, key=lambda fit: fit[0])
        return best

    def view(
        self, yaw: float, elevation: float, distance: float | None, scale: float, offset: Any
    ) -> CameraView:
        """The view in the input image's pixels."""
        target = self.target
        return CameraView(
            yaw_deg=round(yaw % 360.0, 4),
            elevation_deg=round(elevation, 4),
            scale_px_per_mm=scale * (target.px_x + target.px_y) / 2.0,
            offset_px=(float(offset[0]) * target.px_x, float(offset[1]) * target.px_y),
            distance=None if distance is None else round(distance, 4),
        )


def _views(views: Iterable[Sequence[float]] | None) -> list[tuple[float, float]]:
    if views is None:
        return [(yaw, elevation) for elevation in ELEVATIONS_DEG for yaw in YAWS_DEG]
    found = []
    for view in views:
        try:
            yaw, elevation = (float(value) for value in view)
        except (TypeError, ValueError):
            raise ConfigurationError(
                f"views are (yaw_deg, elevation_deg) pairs of numbers; got {view!r}"
            ) from None
        if not (math.isfinite(yaw) and -90.0 <= elevation <= 90.0):
            raise ConfigurationError(
                f"a view's yaw must be finite and its elevation -90..90 degrees; got {view!r}"
            )
        found.append((yaw, elevation))
    if not found:
        raise ConfigurationError("views is empty; give at least one (yaw_deg, elevation_deg)")
    return found


def _distances(distances: Iterable[float | None] | None) -> list[float | None]:
    if distances is None:
        return list(DISTANCES)
    if isinstance(distances, str | bytes) or not isinstance(distances, Iterable):
        raise ConfigurationError(
            "distances is a sequence of camera distances (bounding radii above 1, or None for "
            f"orthographic), e.g. [None, 2.5]; got {distances!r}"
        )
    found = list(dict.fromkeys(check_distance(distance) for distance in distances))
    if not found:
        raise ConfigurationError(
            "distances is empty; give at least one camera distance (None: orthographic)"
        )
    return found


_Fit = tuple[float, float, float, float, float, Any]
"""A fit: IoU, yaw (degrees), elevation (degrees), 1 / distance (0: orthographic), scale
(px/mm) and offset (px), at the mask's working size."""


def _inverse(distance: float | None) -> float:
    return 0.0 if distance is None else 1.0 / distance


def fit_view(
    assembly: Assembly,
    mask: ObjectMask,
    *,
    views: Iterable[Sequence[float]] | None = None,
    near: CameraView | None = None,
    distances: Iterable[float | None] | None = None,
) -> ImageSimilarity:
    """The view of ``assembly`` whose silhouette best matches ``mask`` (IoU), and that IoU.

    Every direction of the grid (``YAWS_DEG`` x ``ELEVATIONS_DEG``, or ``views``) is scored
    orthographically with its scale and offset fitted to the mask's bounding box; the
    ``REFINE_CANDIDATES`` best are refitted by area and centroid at each camera distance of
    ``distances`` and, from the best distance, on the default grid, refined by a local search
    of yaw, elevation (``REFINE_STEPS_DEG``) and ``1 / distance`` (``REFINE_STEPS_INVERSE``,
    when ``distances`` has a perspective one). Silhouettes are ``silhouette_mask``'s.

    Args:
        assembly: The posed craft (mm).
        mask: The object's mask (``object_mask``); without one, the result's ``iou`` is None.
        views: ``(yaw_deg, elevation_deg)`` pairs to search instead of the default grid (then
            only the distance among ``distances``, scale and offset are refined).
        near: Start from this view's direction and distance instead of the grid (then refined
            by the same local search of yaw, elevation and distance): for a craft changed a
            little since ``near`` was fitted to it, as a critic's candidates are (about six
            times faster than the grid; a better view far from ``near`` is not looked for).
        distances: The camera distances tried (bounding radii above 1, None: orthographic;
            default ``DISTANCES``); ``[None]`` searches orthographic views only.

    Raises:
        ConfigurationError: the assembly has no parts, or ``views`` or ``distances`` is
            malformed.
    """
    directions = _views(views)
    cameras = _distances(distances)
    perspective = any(distance is not None for distance in cameras)
    if mask.mask is None:
        return ImageSimilarity(
            iou=None,
            view=None,
            mask_source=mask.source,
            mask_confidence=mask.confidence,
            note=mask.reason,
        )
    fitter = _Fitter(assembly, _target(mask))

    def fitted(yaw: float, elevation: float, inverse: float, level: int) -> _Fit:
        distance = None if inverse <= 0.0 else 1.0 / inverse
        iou, scale, offset = fitter.fit(yaw, elevation, level, distance)
        return (iou, yaw, elevation, inverse, scale, offset)

    starts: list[_Fit]
    if near is not None:
        starts = [fitted(near.yaw_deg, near.elevation_deg, _inverse(near.distance), 1)]
        perspective = perspective or near.distance is not None
    else:
        finite = sorted(distance for distance in cameras if distance is not None)
        middle = finite[len(finite) // 2] if finite else None

        def scored(yaw: float, elevation: float) -> float:
            grid: list[float | None] = [None] if None in cameras else []
            if middle is not None and (
                views is not None or elevation in COARSE_PINHOLE_ELEVATIONS_DEG
            ):
                grid.append(middle)
            return max(fitter.fit(yaw, elevation, 0, distance)[0] for distance in grid)

        coarse = sorted(
            ((scored(yaw, elevation), yaw, elevation) for yaw, elevation in directions),
            key=lambda found: -found[0],
        )
        starts = [
            max(
                (fitted(yaw, elevation, _inverse(distance), 1) for distance in cameras),
                key=lambda fit: fit[0],
            )
            for _, yaw, elevation in coarse[:REFINE_CANDIDATES]
        ]
    best: _Fit | None = None
    for here in starts:
        if views is None or near is not None:
            steps = zip(
                REFINE_STEPS_DEG, REFINE_STEPS_INVERSE if perspective else (0.0, 0.0), strict=True
            )
            for step, step_inverse in steps:
                moved, moves = True, 0
                while moved and moves < REFINE_MAX_MOVES:
                    moved, moves = False, moves + 1
                    for d_yaw, d_elevation, d_inverse in (
                        (step, 0.0, 0.0),
                        (-step, 0.0, 0.0),
                        (0.0, step, 0.0),
                        (0.0, -step, 0.0),
                        (0.0, 0.0, step_inverse),
                        (0.0, 0.0, -step_inverse),
                    ):
                        if d_yaw == d_elevation == d_inverse == 0.0:
                            continue
                        yaw2, elevation2 = here[1] + d_yaw, here[2] + d_elevation
                        inverse2 = here[3] + d_inverse
                        if inverse2 < 1e-9:
                            inverse2 = 0.0  # orthographic: the far end
                        if inverse2 == here[3] and d_inverse:
                            continue
                        if not -90.0 <= elevation2 <= 90.0 or inverse2 > 1.0 / MIN_DISTANCE:
                            continue
                        candidate = fitted(yaw2, elevation2, inverse2, 1)
                        if candidate[0] > here[0] + 1e-9:
                            here, moved = candidate, True
        if best is None or here[0] > best[0]:
            best = here
    assert best is not None
    iou, yaw, elevation, inverse, scale, offset = max(
        best, fitted(best[1], best[2], best[3], 2), key=lambda fit: fit[0]
    )
    note = (
        ""
        if mask.confidence >= 0.5
        else f"the object's mask is uncertain (confidence {mask.confidence:.2f}): {mask.reason}"
    )
    return ImageSimilarity(
        iou=round(iou, 4),
        view=fitter.view(yaw, elevation, None if inverse <= 0.0 else 1.0 / inverse, scale, offset),
        mask_source=mask.source,
        mask_confidence=mask.confidence,
        note=note,
    )


def silhouette_iou(assembly: Assembly, mask: ObjectMask, view: CameraView) -> float:
    """IoU of the craft's silhouette from ``view`` (input-image pixels) and the object's mask.

    Raises:
        ConfigurationError: the mask has none (``mask.ok`` is False) or the assembly no parts.
    """
    import numpy as np

    target = _target(mask)
    height, width = target.mask.shape
    working = view.model_copy(
        update={
            "scale_px_per_mm": view.scale_px_per_mm * 2.0 / (target.px_x + target.px_y),
            "offset_px": (view.offset_px[0] / target.px_x, view.offset_px[1] / target.px_y),
        }
    )
    image = silhouette_mask(assembly, working, width=width, height=height, fill_holes=target.fill)
    union = np.count_nonzero(image | target.mask)
    return float(np.count_nonzero(image & target.mask)) / union if union else 0.0


# ---------------------------------------------------------------------------- the facade call


def _assembly(craft: Any, scene: Scene | str | os.PathLike[str] | None) -> Assembly:
    """The posed craft of an ``Assembly``, a ``CraftResult``, a saved result folder, an exported
    Assembly JSON, or a plan / LLM answer file (judged: format and position)."""
    from prompt2craft.model.assembly import Assembly
    from prompt2craft.pipeline.result import CraftResult

    if isinstance(craft, Assembly):
        return craft
    if isinstance(craft, CraftResult):
        if craft.assembly is None:
            raise ConfigurationError(
                f"the {craft.category} result has no placed craft (its chosen attempt "
                f"{'failed ' + str(craft.verdict.failed_stage) if craft.verdict else 'is missing'}"
                "), so it has no silhouette; compare a result whose craft passed the position "
                "stage"
            )
        return craft.assembly
    if not isinstance(craft, str | os.PathLike):
        raise ConfigurationError(
            "a craft is an Assembly, a CraftResult, a saved result folder, or a plan, LLM "
            f"answer or Assembly JSON file; got {type(craft).__name__}"
        )
    path = Path(craft)
    if path.is_dir():
        return _assembly(CraftResult.load(path), scene)
    from prompt2craft.files import MESH_SUFFIXES

    if path.suffix.lower() in MESH_SUFFIXES:
        raise ConfigurationError(
            f"{path} is a mesh: its parts are unknown, so no silhouette is drawn from it; give "
            "the craft's plan, its saved result folder or its Assembly JSON"
        )
    from pydantic import ValidationError

    from prompt2craft.files import MAX_PLAN_FILE_BYTES, read_bounded
    from prompt2craft.stages.judge import judge

    text = read_bounded(path, MAX_PLAN_FILE_BYTES, "craft file")
    if b'"center_mm"' in text:
        try:
            return Assembly.model_validate_json(text)
        except ValidationError:
            pass  # a plan or an answer that happens to say center_mm: judged below
    verdict = judge(text, scene=scene)
    if verdict.assembly is None:
        raise ConfigurationError(
            f"{path} cannot be placed, so it has no silhouette to compare: {verdict.summary()} "
            f"({'; '.join(f.message for f in verdict.failures[:3])})"
        )
    return verdict.assembly


def image_similarity(
    craft: Any,
    image: ImageInput | None = None,
    *,
    mask: ObjectMask | None = None,
    views: Iterable[Sequence[float]] | None = None,
    scene: Scene | str | os.PathLike[str] | None = None,
    distances: Iterable[float | None] | None = None,
) -> ImageSimilarity:
    """How well a craft's silhouette matches the object in a photo: the best IoU over views.

    Args:
        craft: An ``Assembly``; a ``CraftResult`` (its chosen attempt's assembly); a saved
            result folder (``CraftResult.load``); an exported Assembly JSON; or a plan or raw
            LLM answer file (judged: format and position, then placed).
        image: The photo (path, bytes, PIL image or numpy array); or give ``mask``.
        mask: The photo's ``object_mask``, computed once to compare many crafts with one photo.
        views: ``(yaw_deg, elevation_deg)`` pairs to search instead of the default grid.
        distances: Camera distances to search (``fit_view``; default ``DISTANCES``, ``[None]``:
            orthographic views only).
        scene: The scene a plan file is judged against (default scene if None).

    Returns:
        The IoU and view; ``iou`` is None (with ``note``) when the photo gives no mask.

    Raises:
        ConfigurationError: neither or both of ``image`` and ``mask``, a craft with no placed
            assembly, or malformed ``views`` or ``distances``.
        ImageError: the image cannot be read (``object_mask``).
    """
    if (image is None) == (mask is None):
        raise ConfigurationError(
            "give the photo as image=... or its precomputed mask=object_mask(photo), not "
            f"{'both' if image is not None else 'neither'}"
        )
    assembly = _assembly(craft, scene)
    if mask is None:
        assert image is not None
        mask = object_mask(image)
    return fit_view(assembly, mask, views=views, distances=distances)


def render_view_png(
    assembly: Assembly, view: CameraView, *, width: int = 320, height: int = 240
) -> bytes:
    """The craft drawn offscreen by MuJoCo (``render_png``) from ``view``'s direction.

    A camera named ``VIEW_CAMERA`` is added to the model built for the render, looking along the
    view's direction at the centre of the craft's bounding box with world Z up in the image,
    framing the whole craft: orthographic for an orthographic view; for a pinhole view
    (``view.distance``) a perspective camera at that distance (``distance`` x the craft's
    bounding radius from the centre), so the render shows the fitted view's foreshortening, with
    the vertical field of view that frames the craft at the centre's depth. The view's scale and
    offset, which belong to the photo, are not used: the render has its own size and frames
    the craft.

    Raises:
        ConfigurationError: a bad size (see ``render_png``).
        RenderError: no OpenGL backend could render.
    """
    import numpy as np

    from prompt2craft.stages.physics.mujoco_model import SpecParts, build_model
    from prompt2craft.stages.physics.render import check_render_size, render_png

    check_render_size(width, height)
    axes = view_axes(view.yaw_deg, view.elevation_deg)
    right, up, toward = axes[0], -axes[1], axes[2]
    low, high = np.asarray(assembly.min_mm), np.asarray(assembly.max_mm)
    silhouettes = Silhouettes(assembly)
    outlines = silhouettes.outlines(view.yaw_deg, view.elevation_deg, view.distance)
    # about the craft's centre, so that it stays in the middle of the picture
    extent = 2.0 * np.maximum(np.abs(outlines.low_mm), np.abs(outlines.high_mm))

    def add_camera(spec: Any, parts: SpecParts) -> None:
        from prompt2craft.stages.physics.mujoco_import import import_mujoco

        mujoco = import_mujoco()
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.column_stack([right, up, toward]).ravel())
        center = np.asarray(parts.to_m_point((low + high) / 2.0))
        visible = parts.to_m(1.15 * max(float(extent[1]), float(extent[0]) * height / width))
        if view.distance is None:
            distance = parts.to_m(float(np.linalg.norm(high - low))) * 2.0 + 0.1
            fovy, projection = max(visible, 1e-3), mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC
        else:  # the visible height at the centre's depth: 2 distance tan(fovy / 2)
            distance = parts.to_m(view.distance * silhouettes.radius_mm)
            fovy = math.degrees(2.0 * math.atan(max(visible, 1e-6) / (2.0 * distance)))
            projection = mujoco.mjtProjection.mjPROJ_PERSPECTIVE
        spec.worldbody.add_camera(
            name=VIEW_CAMERA,
            pos=(center + distance * toward).tolist(),
            quat=quat.tolist(),
            fovy=fovy,
            proj=projection,
        )

    model = build_model(assembly, customize=add_camera)
    return render_png(model, width=width, height=height, camera=VIEW_CAMERA)
