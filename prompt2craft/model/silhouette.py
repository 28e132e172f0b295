"""A craft's silhouette seen from a camera: orthographic views and a numpy rasteriser (no OpenGL).

Parts are axis-aligned (``model/assembly.py``), so every part's outline in a view is a convex
polygon known by its support function: a cuboid projects to the zonotope of its three edges,
exactly the intersection of the 2 x 3 half-planes parallel to its projected edges; a cylinder
projects to the hull of its two end circles, drawn as the intersection of half-planes tangent to
it in ``CYLINDER_DIRECTIONS`` directions (and the two along its axis). Holes are ignored. The
union of the parts is drawn row by row: each polygon covers one run of pixels per row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pydantic import BaseModel, ConfigDict, Field

from prompt2craft.errors import ConfigurationError

if TYPE_CHECKING:
    import numpy as np

    from prompt2craft.model.assembly import Assembly

CYLINDER_DIRECTIONS = 32
"""Directions of the half-planes tangent to a cylinder's outline (every 11.25 degrees): the
drawn outline is at most 0.5% of the radius outside the true one."""


class CameraView(BaseModel):
    """An orthographic view of a craft and where it lands in an image.

    The camera looks at the craft from the direction ``(cos e cos y, cos e sin y, sin e)`` of the
    world frame (X front, Y left, Z up; ``y`` = ``yaw_deg`` counter-clockwise about Z seen from
    above: yaw 0 looks at the craft's front, yaw 90 at its left side, yaw 270 at its right side;
    ``e`` = ``elevation_deg`` above the horizon, 90 from straight above). The image's x axis
    (right) is the world's ``(-sin y, cos y, 0)``; its y axis (down) is minus the camera's up,
    so world Z points up in the image at elevation 0.

    Attributes:
        yaw_deg: Yaw of the camera direction about world Z (degrees, in [0, 360)).
        elevation_deg: Elevation of the camera direction above the horizon (degrees).
        scale_px_per_mm: Image pixels per craft millimetre.
        offset_px: Image position (x right, y down from the top-left corner, pixels; a pixel
            ``(i, j)`` spans ``[i, i + 1] x [j, j + 1]``) of the centre of the craft's bounding box.
    """

    model_config = ConfigDict(frozen=True)

    yaw_deg: float
    elevation_deg: float = Field(ge=-90.0, le=90.0)
    scale_px_per_mm: float = Field(gt=0.0)
    offset_px: tuple[float, float]

    def describe(self) -> str:
        """The view in words: the side it looks from and how high, e.g. "from the front-right,
        30 degrees above the horizon" (yaw 315, elevation 30)."""
        sides = ("front", "front-left", "left", "back-left", "back", "back-right", "right")
        side = (*sides, "front-right")[round((self.yaw_deg % 360.0) / 45.0) % 8]
        elevation = self.elevation_deg
        if abs(elevation) < 5:
            height = "at the craft's height"
        elif elevation >= 85:
            return "from straight above"
        elif elevation <= -85:
            return "from straight below"
        else:
            where = "above" if elevation > 0 else "below"
            height = f"{abs(elevation):.0f} degrees {where} the horizon"
        return f"from the {side}, {height}"

    def __str__(self) -> str:
        return (
            f"yaw {self.yaw_deg:g} deg, elevation {self.elevation_deg:g} deg, "
            f"{self.scale_px_per_mm:.3g} px/mm, craft centre at "
            f"({self.offset_px[0]:.1f}, {self.offset_px[1]:.1f}) px"
        )


def view_axes(yaw_deg: float, elevation_deg: float) -> np.ndarray:
    """The image's right, down and toward-the-camera directions in the world frame (3 x 3 rows)."""
    import numpy as np

    yaw, elevation = math.radians(yaw_deg), math.radians(elevation_deg)
    cy, sy, ce, se = math.cos(yaw), math.sin(yaw), math.cos(elevation), math.sin(elevation)
    return np.array([(-sy, cy, 0.0), (se * cy, se * sy, -ce), (ce * cy, ce * sy, se)])


@dataclass(frozen=True)
class Outlines:
    """Every part's outline in one view, as half-planes ``normal . q <= bound`` over image
    points ``q`` (mm, x right, y down, relative to the projected centre of the craft's bounding
    box), in two groups sharing their normals: cuboids, then cylinders.

    Attributes:
        normals: Per group, ``k x 2`` unit normals.
        bounds_mm: Per group, ``parts x k`` bounds (mm).
        low_mm: Lowest x and y of the whole silhouette (mm).
        high_mm: Highest x and y of the whole silhouette (mm).
    """

    normals: tuple[np.ndarray, ...]
    bounds_mm: tuple[np.ndarray, ...]
    low_mm: np.ndarray
    high_mm: np.ndarray


class Silhouettes:
    """The outlines of one assembly's parts from any view, and their rasterisation.

    Raises:
        ConfigurationError: the assembly has no parts.
    """

    def __init__(self, assembly: Assembly) -> None:
        import numpy as np

        if not len(assembly):
            raise ConfigurationError(
                "the assembly has no parts, so it has no silhouette; place a plan with parts first"
            )
        center = (np.asarray(assembly.min_mm) + np.asarray(assembly.max_mm)) / 2.0
        boxes = [part for part in assembly.parts if part.shape != "cylinder" or part.axis is None]
        rods = [part for part in assembly.parts if part not in boxes]
        self.box_centers = np.array([p.center_mm for p in boxes], dtype=float).reshape(-1, 3)
        self.box_centers -= center
        self.box_halves = np.array([p.extents_mm for p in boxes], dtype=float).reshape(-1, 3) / 2
        self.rod_centers = np.array([p.center_mm for p in rods], dtype=float).reshape(-1, 3)
        self.rod_centers -= center
        self.rod_axes = np.array([p.axis for p in rods], dtype=int)
        self.rod_half_lengths = np.array(
            [p.extents_mm[p.axis] / 2 for p in rods if p.axis is not None], dtype=float
        )
        self.rod_radii = np.array(
            [p.extents_mm[(p.axis + 1) % 3] / 2 for p in rods if p.axis is not None], dtype=float
        )
        angles = np.arange(CYLINDER_DIRECTIONS) * (2 * math.pi / CYLINDER_DIRECTIONS)
        self._round = np.column_stack([np.cos(angles), np.sin(angles)])
        self._square = np.array([(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)])

    def outlines(self, yaw_deg: float, elevation_deg: float) -> Outlines:
        """The parts' outlines seen from that direction."""
        import numpy as np

        axes = view_axes(yaw_deg, elevation_deg)[:2]  # image x and y of world X, Y, Z: columns
        edges = axes.T  # 3 x 2: each world axis projected
        lengths = np.linalg.norm(edges, axis=1)
        across = np.column_stack([-edges[:, 1], edges[:, 0]])[lengths > 1e-9]
        across /= np.linalg.norm(across, axis=1, keepdims=True)
        shared = np.vstack([self._square, across, -across])
        normals, bounds = [], []
        if len(self.box_centers):
            reach = np.abs(shared @ axes) @ self.box_halves.T  # k x parts
            bounds.append((shared @ axes @ self.box_centers.T + reach).T)
            normals.append(shared)
        if len(self.rod_centers):
            rod_normals = np.vstack([shared, self._round])  # +x, -x, +y, -y first
            along = rod_normals @ axes  # k x 3: each normal against each world axis
            squared = along**2
            axis = self.rod_axes
            reach = np.abs(along[:, axis]) * self.rod_half_lengths + self.rod_radii * np.sqrt(
                np.maximum(squared.sum(axis=1)[:, None] - squared[:, axis], 0.0)
            )
            bounds.append((along @ self.rod_centers.T + reach).T)
            normals.append(rod_normals)
        # the first four normals are +x, -x, +y, -y: the silhouette's bounding box
        high = np.array([max(b[:, 0].max() for b in bounds), max(b[:, 2].max() for b in bounds)])
        low = -np.array([max(b[:, 1].max() for b in bounds), max(b[:, 3].max() for b in bounds)])
        return Outlines(tuple(normals), tuple(bounds), low, high)

    def draw(
        self,
        outlines: Outlines,
        scale_px_per_mm: float,
        offset_px: tuple[float, float] | np.ndarray,
        width: int,
        height: int,
    ) -> np.ndarray:
        """The union of the outlines on a ``height x width`` bool grid, mapped to pixels by
        ``p = scale * q + offset``: a pixel is set when its centre is inside a part's outline."""
        import numpy as np

        offset = np.asarray(offset_px, dtype=float)
        pixel_bounds = [
            scale_px_per_mm * bounds_mm + normals @ offset  # parts x k, in pixels
            for normals, bounds_mm in zip(outlines.normals, outlines.bounds_mm, strict=True)
        ]
        # only the rows the silhouette spans (normals 2 and 3 are +y and -y)
        top = max(0, math.floor(min(-b[:, 3].max() for b in pixel_bounds) - 0.5))
        bottom = min(height - 1, math.ceil(max(b[:, 2].max() for b in pixel_bounds)))
        image = np.zeros((height, width), dtype=bool)
        if bottom < top:
            return image
        rows = np.arange(top, bottom + 1) + 0.5
        starts, ends, lines = [], [], []
        for normals, bounds in zip(outlines.normals, pixel_bounds, strict=True):
            nx, ny = normals[:, 0], normals[:, 1]
            right, left, flat = nx > 1e-9, nx < -1e-9, np.abs(nx) <= 1e-9
            # nx x <= bound - ny y: x below (bound - ny y) / nx where nx > 0, above where nx < 0
            x_high = (
                (bounds[:, right] / nx[right])[:, :, None]
                - (ny[right] / nx[right])[None, :, None] * rows
            ).min(axis=1)
            x_low = (
                (bounds[:, left] / nx[left])[:, :, None]
                - (ny[left] / nx[left])[None, :, None] * rows
            ).max(axis=1)
            ok = (
                (bounds[:, flat, None] - ny[flat][None, :, None] * rows >= -1e-9).all(axis=1)
                if flat.any()
                else True
            )
            first = np.maximum(np.ceil(x_low - 0.5), 0)
            last = np.minimum(np.floor(x_high - 0.5), width - 1)
            keep = ok & (first <= last)
            line = np.broadcast_to(np.arange(len(rows)), keep.shape)
            starts.append(first[keep].astype(int))
            ends.append(last[keep].astype(int) + 1)
            lines.append(line[keep])
        row = np.concatenate(lines)
        size = len(rows) * (width + 1)
        marks = np.bincount(row * (width + 1) + np.concatenate(starts), minlength=size)
        marks -= np.bincount(row * (width + 1) + np.concatenate(ends), minlength=size)
        image[top : bottom + 1] = (
            np.cumsum(marks.reshape(len(rows), width + 1), axis=1)[:, :width] > 0
        )
        return image


def silhouette_mask(
    assembly: Assembly, view: CameraView, *, width: int, height: int, fill_holes: bool = False
) -> np.ndarray:
    """The craft's silhouette from ``view`` on a ``height x width`` image (bool array, True on the
    craft; see the module docstring for how parts are drawn).

    Args:
        assembly: The posed craft (mm).
        view: The view, its scale and offset in the pixels of this image.
        width: Image width (pixels).
        height: Image height (pixels).
        fill_holes: Also fill regions the craft encloses in the image (as ``object_mask``'s
            border model does for the photo).

    Raises:
        ConfigurationError: the assembly has no parts, or the size is not positive.
    """
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigurationError(f"{name} must be a positive integer (pixels), got {value!r}")
    silhouettes = Silhouettes(assembly)
    outlines = silhouettes.outlines(view.yaw_deg, view.elevation_deg)
    image = silhouettes.draw(outlines, view.scale_px_per_mm, view.offset_px, width, height)
    return fill_holes_of(image) if fill_holes else image


def fill_holes_of(image: np.ndarray) -> np.ndarray:
    """``image`` with every region it encloses set (regions of False not 4-connected to the
    image's edge), as ``scipy.ndimage.binary_fill_holes`` does, in one labelling pass."""
    import numpy as np
    from scipy import ndimage

    labels, count = ndimage.label(~image)
    if count == 0:
        return image
    edge = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    return image | ~np.isin(labels, edge)
