"""A craft's silhouette seen from a camera: orthographic or pinhole views and a numpy rasteriser
(no OpenGL).

Every part is a convex solid in front of the camera, so its outline in a view is a convex polygon,
drawn as an intersection of half-planes. Orthographic views (``CameraView.distance`` None): parts
are axis-aligned (``model/assembly.py``), so the outline is known by its support function: a
cuboid projects to the zonotope of its three edges, exactly the intersection of the 2 x 3
half-planes parallel to its projected edges; a cylinder projects to the hull of its two end
circles, drawn as the intersection of half-planes tangent to it in ``CYLINDER_DIRECTIONS``
directions (and the two along its axis). Perspective views: a part's vertices (a cuboid's 8
corners; a cylinder as the prism circumscribing it, its two end polygons of
``CYLINDER_DIRECTIONS`` corners each) are projected by the pinhole, and the outline is their 2D
convex hull: the hull's edges are projections of the solid's edges, so the half-planes through
each projected edge, pushed out to the farthest projected vertex, intersect to exactly the hull.
Holes are ignored. The union of the parts is drawn row by row: each polygon covers one run of
pixels per row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pydantic import BaseModel, ConfigDict, Field, field_validator

from prompt2craft.errors import ConfigurationError

if TYPE_CHECKING:
    import numpy as np

    from prompt2craft.model.assembly import Assembly

CYLINDER_DIRECTIONS = 32
"""Directions of the half-planes tangent to a cylinder's outline (every 11.25 degrees): the
drawn outline is at most 0.5% of the radius outside the true one."""


class CameraView(BaseModel):
    """A view of a craft (orthographic, or a pinhole camera) and where it lands in an image.

    The camera looks at the centre ``c`` of the craft's bounding box from the direction
    ``t = (cos e cos y, cos e sin y, sin e)`` of the world frame (X front, Y left, Z up; ``y`` =
    ``yaw_deg`` counter-clockwise about Z seen from above: yaw 0 looks at the craft's front, yaw
    90 at its left side, yaw 270 at its right side; ``e`` = ``elevation_deg`` above the horizon,
    90 from straight above). The image's x axis (right) is the world's ``r = (-sin y, cos y, 0)``;
    its y axis (down) is ``d = (sin e cos y, sin e sin y, -cos e)``, minus the camera's up, so
    world Z points up in the image at elevation 0 (``view_axes``).

    A point ``p`` (mm) lands at image point ``q = (r . (p - c), d . (p - c))`` (mm) when
    ``distance`` is None (orthographic), and at ``q * D / (D - t . (p - c))`` for a pinhole
    camera at ``c + D t``, ``D = distance * R`` (mm) and ``R`` the craft's bounding radius (half
    its bounding box's diagonal): ``q`` is then in mm at the depth of ``c``, so a far pinhole
    tends to the orthographic view. Either way the pixel is ``scale_px_per_mm * q + offset_px``
    (the pinhole's focal length is ``scale_px_per_mm * D`` pixels).

    Attributes:
        yaw_deg: Yaw of the camera direction about world Z (degrees, in [0, 360)).
        elevation_deg: Elevation of the camera direction above the horizon (degrees).
        scale_px_per_mm: Image pixels per craft millimetre (at the depth of the bounding box's
            centre for a pinhole camera).
        offset_px: Image position (x right, y down from the top-left corner, pixels; a pixel
            ``(i, j)`` spans ``[i, i + 1] x [j, j + 1]``) of the centre of the craft's bounding box.
        distance: The pinhole camera's distance from the bounding box's centre in bounding
            radii (above 1: the whole craft is in front of the camera), or None for an
            orthographic view (the default; an infinite distance is stored as None).
    """

    model_config = ConfigDict(frozen=True)

    yaw_deg: float
    elevation_deg: float = Field(ge=-90.0, le=90.0)
    scale_px_per_mm: float = Field(gt=0.0)
    offset_px: tuple[float, float]
    distance: float | None = Field(default=None, gt=1.0)

    @field_validator("distance")
    @classmethod
    def _infinite_is_orthographic(cls, value: float | None) -> float | None:
        return None if value is not None and math.isinf(value) else value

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
        camera = "orthographic" if self.distance is None else f"distance {self.distance:.3g} radii"
        return (
            f"yaw {self.yaw_deg:g} deg, elevation {self.elevation_deg:g} deg, {camera}, "
            f"{self.scale_px_per_mm:.3g} px/mm, craft centre at "
            f"({self.offset_px[0]:.1f}, {self.offset_px[1]:.1f}) px"
        )


def check_distance(distance: float | None) -> float | None:
    """``distance`` as a view's (None for orthographic; an infinite one is orthographic).

    Raises:
        ConfigurationError: a distance that is not a number above 1 (bounding radii).
    """
    if distance is None:
        return None
    if isinstance(distance, bool) or not isinstance(distance, int | float) or not distance > 1.0:
        raise ConfigurationError(
            "a camera distance is a number of bounding radii above 1 (the craft in front of "
            f"the camera), or None for an orthographic view; got {distance!r}"
        )
    return None if math.isinf(distance) else float(distance)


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
    box; at that centre's depth for a pinhole view), in groups: cuboids, then cylinders
    (orthographic views), or one group of every part (pinhole views).
    The first four normals of every part are +x, -x, +y, -y (its bounding box).

    Attributes:
        normals: Per group, ``k x 2`` unit normals shared by the group's parts (orthographic
            views), or ``parts x k x 2``, each part's own (pinhole views).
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
        self.radius_mm = max(
            float(np.linalg.norm(np.asarray(assembly.max_mm) - np.asarray(assembly.min_mm))) / 2,
            1e-9,
        )
        """The craft's bounding radius: half its bounding box's diagonal (mm)."""
        self._solids: tuple[np.ndarray, np.ndarray] | None = None

    def _vertices(self) -> tuple[np.ndarray, np.ndarray]:
        """Every part's vertices (``parts x m x 3``, mm about the bounding box's centre) and its
        solid's edges (``parts x e x 2`` vertex indices), cuboids then cylinders: a cuboid's 8
        corners and 12 edges; the prism circumscribing a cylinder (its end polygons'
        ``CYLINDER_DIRECTIONS`` corners each at ``radius / cos(pi / CYLINDER_DIRECTIONS)``, so
        the prism holds the cylinder, at most 0.5% of the radius outside) and its 3 x that many
        edges. Shorter lists are padded with the first vertex and with edges from it to itself
        (seen end-on, so no side)."""
        import numpy as np

        if self._solids is not None:
            return self._solids
        n = CYLINDER_DIRECTIONS
        boxes, rods = len(self.box_centers), len(self.rod_centers)
        size, count = (2 * n, 3 * n) if rods else (8, 12)
        points = np.zeros((boxes + rods, size, 3))
        edges = np.zeros((boxes + rods, count, 2), dtype=int)
        if boxes:
            signs = np.array([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
            points[:boxes, :8] = (
                self.box_centers[:, None, :] + signs[None] * self.box_halves[:, None]
            )
            points[:boxes, 8:] = points[:boxes, :1]
            pairs = [(i, i | bit) for i in range(8) for bit in (1, 2, 4) if not i & bit]
            edges[:boxes, :12] = pairs
        if rods:
            ring = self._round / math.cos(math.pi / n)  # n x 2: the circumscribed polygon
            for index, axis in enumerate(self.rod_axes, start=boxes):
                first, second = (axis + 1) % 3, (axis + 2) % 3
                rod = index - boxes
                for end, sign in enumerate((-1.0, 1.0)):
                    rows = slice(end * n, (end + 1) * n)
                    points[index, rows, first] = self.rod_radii[rod] * ring[:, 0]
                    points[index, rows, second] = self.rod_radii[rod] * ring[:, 1]
                    points[index, rows, axis] = sign * self.rod_half_lengths[rod]
                points[index] += self.rod_centers[rod]
            around = np.arange(n)
            edges[boxes:] = np.vstack(
                [
                    np.column_stack([around, (around + 1) % n]),  # one end polygon
                    np.column_stack([around, (around + 1) % n]) + n,  # the other
                    np.column_stack([around, around + n]),  # along the axis
                ]
            )
        self._solids = (points, edges)
        return self._solids

    def outlines(
        self, yaw_deg: float, elevation_deg: float, distance: float | None = None
    ) -> Outlines:
        """The parts' outlines seen from that direction: orthographic (``distance`` None) or by
        a pinhole camera ``distance`` bounding radii from the bounding box's centre
        (``CameraView``).

        Raises:
            ConfigurationError: ``distance`` is not None nor a number above 1.
        """
        import numpy as np

        distance = check_distance(distance)
        if distance is not None:
            return self._pinhole_outlines(yaw_deg, elevation_deg, distance)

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

    def _pinhole_outlines(self, yaw_deg: float, elevation_deg: float, distance: float) -> Outlines:
        """The outlines through a pinhole (``outlines``): each part's projected vertices'
        convex hull, as the half-planes through its projected edges (each pushed out to the
        farthest projected vertex, so a half-plane always holds the hull, and is a side of it
        when the edge is on the hull) and the four of its bounding box."""
        import numpy as np

        axes = view_axes(yaw_deg, elevation_deg)
        depth_mm = distance * self.radius_mm  # the camera's distance from the centre
        vertices, edges = self._vertices()
        local = vertices @ axes.T  # parts x m x 3: right, down, toward the camera
        flat = local[..., :2] * (depth_mm / (depth_mm - local[..., 2:]))  # parts x m x 2
        tail = np.take_along_axis(flat, edges[..., 0, None], axis=1)  # parts x e x 2
        along = np.take_along_axis(flat, edges[..., 1, None], axis=1) - tail
        across = np.stack([-along[..., 1], along[..., 0]], axis=-1)
        length = np.linalg.norm(across, axis=-1, keepdims=True)
        seen = length > 1e-9  # an edge seen end-on gives no side: any direction is safe
        across = np.where(seen, across / np.where(seen, length, 1.0), (1.0, 0.0))
        square = np.broadcast_to(self._square, (len(flat), 4, 2))
        these = np.concatenate([square, across], axis=1)  # parts x (4 + e) x 2
        reach = these @ flat.transpose(0, 2, 1)  # parts x (4 + e) x m
        high, low = reach.max(axis=2), reach.min(axis=2)
        start = (across * tail).sum(axis=2)
        # the side of the edge the vertices are on (all of them when it is a hull side)
        flip = np.zeros_like(high, dtype=bool)
        flip[:, 4:] = high[:, 4:] - start > start - low[:, 4:]
        these = np.where(flip[..., None], -these, these)
        bound = np.where(flip, -low, high)
        # only the hull's sides are needed: those first, as many as the part with most has
        side = np.ones_like(flip)
        gap = np.where(flip[:, 4:], start - low[:, 4:], high[:, 4:] - start)
        side[:, 4:] = (gap <= 1e-7 * depth_mm) & seen[..., 0]
        order = np.argsort(~side, axis=1, kind="stable")[:, : int(side.sum(axis=1).max())]
        normals = (np.take_along_axis(these, order[..., None], axis=1),)
        bounds = (np.take_along_axis(bound, order, axis=1),)
        high = np.array([bounds[0][:, 0].max(), bounds[0][:, 2].max()])
        low = -np.array([bounds[0][:, 1].max(), bounds[0][:, 3].max()])
        return Outlines(normals, bounds, low, high)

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
            if normals.ndim == 3:  # each part's own normals (a pinhole view)
                first, last = _own_spans(normals, bounds, rows, width)
                keep = first <= last
                line = np.broadcast_to(np.arange(len(rows)), keep.shape)
                starts.append(first[keep].astype(int))
                ends.append(last[keep].astype(int) + 1)
                lines.append(line[keep])
                continue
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


def _own_spans(
    normals: np.ndarray, bounds: np.ndarray, rows: np.ndarray, width: int
) -> tuple[np.ndarray, np.ndarray]:
    """The first and last pixel column of each part (``parts x rows``; first above last where
    a row misses the part) for half-planes ``normals . p <= bounds`` (``parts x k x 2`` and
    ``parts x k``, pixels), at the pixel rows' centres ``rows``."""
    import numpy as np

    nx, ny = normals[..., 0], normals[..., 1]
    right, left = nx > 1e-9, nx < -1e-9
    flat = ~(right | left)
    safe = np.where(flat, 1.0, nx)
    # nx x <= bound - ny y: x below (bound - ny y) / nx where nx > 0, above where nx < 0
    x = (bounds / safe)[:, :, None] - (ny / safe)[:, :, None] * rows  # parts x k x rows
    x_high = np.where(right[:, :, None], x, np.inf).min(axis=1)
    x_low = np.where(left[:, :, None], x, -np.inf).max(axis=1)
    if flat.any():
        outside = bounds[:, :, None] - ny[:, :, None] * rows < -1e-9
        missed = (outside & flat[:, :, None]).any(axis=1)
        x_high = np.where(missed, -np.inf, x_high)
    first = np.maximum(np.ceil(x_low - 0.5), 0)
    last = np.minimum(np.floor(x_high - 0.5), width - 1)
    return first, last


def silhouette_mask(
    assembly: Assembly, view: CameraView, *, width: int, height: int, fill_holes: bool = False
) -> np.ndarray:
    """The craft's silhouette from ``view`` (orthographic, or a pinhole at ``view.distance``) on
    a ``height x width`` image (bool array, True on the craft; see the module docstring for how
    parts are drawn).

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
    outlines = silhouettes.outlines(view.yaw_deg, view.elevation_deg, view.distance)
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
