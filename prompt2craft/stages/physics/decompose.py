"""Convex decomposition of holed parts, so physics that collides meshes as hulls sees the holes."""

from __future__ import annotations

import math
from itertools import permutations

import numpy as np

from prompt2craft.model.assembly import HoleCut, PosedPart

Point2 = tuple[float, float]
Polygon = list[Point2]
# A half-plane a*u + b*v + c <= 0 in a hole's cross-section.
HalfPlane = tuple[float, float, float]

# Angle of the first polygon vertex on each axis, in its cross axes (u, v): the phase of
# manifold3d's z-axis polygon after ManifoldKernel rotates it onto that axis, so pieces and the
# drawn solids are the same polygons.
_PHASE = (-math.pi / 2, 0.0, 0.0)
# Lengths closer than this fraction of the part's size are equal (mm / mm).
_REL_EPS = 1e-9


def decomposable(part: PosedPart, *, segments: int = 24) -> str | None:
    """Why ``convex_pieces`` cannot decompose the part, or None when it can.

    Every holed part can be decomposed: a cuboid or a cylinder with any number of axis-aligned
    holes (circular or rectangular, FULL or HALF, along a cylinder's axis or across it, their
    bounding boxes apart or overlapping). The only refusal is a part without holes (collide it
    as its primitive).

    Args:
        part: The posed part (world frame, mm).
        segments: Sides of every circle (a circular hole's bounding box is its polygon's).

    Returns:
        A one-line reason naming the part, or None.
    """
    if not part.holes:
        return f"part {part.name!r} has no holes: collide it as its primitive"
    return None


def _simple_layout(part: PosedPart, segments: int) -> bool:
    """Whether the part has the layouts decomposed by the exact grid / annulus schemes.

    A cuboid whose holes' bounding boxes do not overlap, or a cylinder with a single hole along
    its own axis; every other layout goes to ``_general_pieces``.
    """
    if part.axis is not None:
        return len(part.holes) == 1 and part.holes[0].axis == part.axis
    eps = _REL_EPS * max(part.extents_mm)
    boxes = [_hole_box(part, hole, segments) for hole in part.holes]
    for index, (low1, high1) in enumerate(boxes):
        for low2, high2 in boxes[index + 1 :]:
            if all(min(high1[k], high2[k]) - max(low1[k], low2[k]) > eps for k in range(3)):
                return False
    return True


def convex_pieces(part: PosedPart, *, segments: int = 24) -> list[np.ndarray]:
    """Convex pieces whose union is the holed part and whose interiors do not overlap.

    Circular holes are polygons of ``segments`` sides circumscribed about the hole's radius (an
    inserted part keeps at least its clearance); a cylinder's outline is a ``segments``-gon
    inscribed in its radius; both with the phase ``ManifoldKernel`` draws, so the union equals
    ``ManifoldKernel(circular_segments=segments).part_mesh(part)``.

    A cuboid is cut by the planes of every hole's bounding box: each circular hole's box becomes
    one prism per polygon edge (the box's cross-section minus the polygon, split by rays from
    the hole's centre through the polygon's vertices: the fewest convex pieces possible, as one
    convex piece can touch only one edge of a convex hole), a rectangular hole's box is empty,
    and the remaining grid cells are merged greedily into as few boxes as found. A cylinder with
    a hole along its axis becomes one prism per hole-polygon edge over the hole's length (the
    annulus split by the same rays; quadrilaterals for a centred circular hole) plus a solid
    prism for the rest of a HALF hole's length. Every other layout (holes across a cylinder's
    axis, several holes in a cylinder, holes whose bounding boxes overlap) is decomposed by
    ``_general_pieces``: the holes are subtracted one by one by plane cuts (the same sectors
    around each hole), so the pieces stay convex, disjoint and equal in union to the kernel's
    solid.

    Args:
        part: A posed part with holes (world frame, mm); see ``decomposable``.
        segments: Sides of every circle (>= 3).

    Returns:
        One (N, 3) float array per piece: vertices (world frame, mm) whose convex hull is the
        piece; no duplicate or collinear vertices, every vertex a corner of the hull.

    Raises:
        ValueError: When ``decomposable(part)`` gives a reason, or ``segments`` < 3.
    """
    if segments < 3:
        raise ValueError(f"segments must be >= 3, got {segments}")
    reason = decomposable(part, segments=segments)
    if reason is not None:
        raise ValueError(reason)
    if not _simple_layout(part, segments):
        return _general_pieces(part, segments)
    if part.axis is not None:
        return _cylinder_pieces(part, part.holes[0], segments)
    return _cuboid_pieces(part, segments)


def _general_pieces(part: PosedPart, segments: int) -> list[np.ndarray]:
    """Any hole layout: subtract the holes one by one from a set of convex pieces.

    The part starts as one convex piece (its box, or its ``segments``-gon prism). Each hole in
    turn is subtracted from every piece whose bounding box overlaps the hole's: the piece is cut
    by the six planes of the hole's bounding box (the part's axis first for a cylinder, so a
    rod becomes slabs between its holes), the parts outside the box are kept, and the core
    inside it is split, as in ``_sectors``, by the half-planes through the hole's axis and each
    polygon vertex and beyond each polygon edge (nothing is left of a rectangular hole's core).
    Every cut is a plane, so every piece stays convex; the pieces of one cut tile the piece they
    came from, so they never overlap and cover the part minus the holes' polygonal prisms.
    """
    eps = _REL_EPS * max(part.extents_mm)
    low, high = part.min_mm, part.max_mm
    if part.axis is None:
        pieces = [
            np.array(
                [
                    [x, y, z]
                    for x in (low[0], high[0])
                    for y in (low[1], high[1])
                    for z in (low[2], high[2])
                ],
                dtype=float,
            )
        ]
        order = [0, 1, 2]
    else:
        u, v = (k for k in range(3) if k != part.axis)
        radius = (part.diameter_mm or 0.0) / 2
        outer = _ngon((part.center_mm[u], part.center_mm[v]), radius, segments, _PHASE[part.axis])
        pieces = [_extrude(outer, part.axis, low[part.axis], high[part.axis])]
        order = [part.axis, u, v]
    for hole in part.holes:
        box_low, box_high = _hole_box(part, hole, segments)
        if any(box_high[k] - box_low[k] <= eps for k in range(3)):
            continue  # the hole misses the part
        result: list[np.ndarray] = []
        for piece in pieces:
            result.extend(_subtract(piece, hole, box_low, box_high, order, segments, eps))
        pieces = result
    return pieces


def _subtract(
    piece: np.ndarray,
    hole: HoleCut,
    box_low: list[float],
    box_high: list[float],
    order: list[int],
    segments: int,
    eps: float,
) -> list[np.ndarray]:
    """Convex pieces of ``piece`` minus the hole's prism (see ``_general_pieces``)."""
    piece_low, piece_high = piece.min(axis=0), piece.max(axis=0)
    if any(
        min(piece_high[k], box_high[k]) - max(piece_low[k], box_low[k]) <= eps for k in range(3)
    ):
        return [piece]
    kept: list[np.ndarray] = []
    core: np.ndarray | None = piece
    for axis in order:
        for sign, bound in ((-1.0, box_low[axis]), (1.0, box_high[axis])):
            if core is None:
                break
            normal = np.zeros(3)
            normal[axis] = sign  # outside: sign * (x - bound) >= 0
            outside = _clip3(core, -normal, sign * bound, eps)
            if outside is not None:
                kept.append(outside)
            core = _clip3(core, normal, -sign * bound, eps)
    if core is None or hole.diameter_mm is None:
        return kept  # a rectangular hole's core is its bounding box: nothing is left
    u, v = hole.cross_axes
    polygon = _hole_polygon(hole, segments)
    cu, cv = hole.center_mm[u], hole.center_mm[v]
    for index, (au, av) in enumerate(polygon):
        bu, bv = polygon[(index + 1) % len(polygon)]
        sector: np.ndarray | None = core
        for a, b, c in (
            _left_of((cu, cv), (au - cu, av - cv), keep_left=True),
            _left_of((cu, cv), (bu - cu, bv - cv), keep_left=False),
            _left_of((au, av), (bu - au, bv - av), keep_left=False),
        ):
            if sector is None:
                break
            normal = np.zeros(3)
            normal[u], normal[v] = a, b
            sector = _clip3(sector, normal, c, eps)
        if sector is not None:
            kept.append(sector)
    return kept


def _clip3(
    vertices: np.ndarray, normal: np.ndarray, offset: float, eps: float
) -> np.ndarray | None:
    """The part of a convex polytope (its corners) where ``normal . x + offset <= 0``.

    Its corners are among the kept vertices and the crossings of the plane by the segments
    between a vertex inside and one outside (every edge is such a segment; the other segments
    lie inside the polytope, so their crossings are inside the cut and add nothing to the hull).
    None when less than a thin sliver (``eps``) is left.
    """
    scale = float(np.linalg.norm(normal))
    side = (vertices @ normal + offset) / scale
    if (side <= eps).all():
        return vertices
    if (side >= -eps).all():
        return None
    below, above = side < -eps, side > eps
    f_below, f_above = side[below][:, None], side[above][None, :]
    t = (f_below / (f_below - f_above))[..., None]
    start, end = vertices[below][:, None, :], vertices[above][None, :, :]
    crossings = (start + t * (end - start)).reshape(-1, 3)
    return _corners(np.concatenate([vertices[~above], crossings]), eps)


def _corners(points: np.ndarray, eps: float) -> np.ndarray | None:
    """The corners of the points' convex hull, in input order; None when it has no volume."""
    from scipy.spatial import ConvexHull, QhullError

    if len(points) < 4:
        return None
    try:
        hull = ConvexHull(points)
    except QhullError:
        return None
    if hull.volume <= eps * float(np.ptp(points, axis=0).max()) ** 2:
        return None
    corners: list[np.ndarray] = []
    for point in points[np.sort(hull.vertices)]:
        if all(np.abs(point - other).max() > eps for other in corners):
            corners.append(point)
    return np.array(corners)


def _cuboid_pieces(part: PosedPart, segments: int) -> list[np.ndarray]:
    eps = _REL_EPS * max(part.extents_mm)
    low, high = part.min_mm, part.max_mm
    boxes = [(hole, *_hole_box(part, hole, segments)) for hole in part.holes]
    boxes = [(h, lo, hi) for h, lo, hi in boxes if all(hi[k] - lo[k] > eps for k in range(3))]
    grid = [
        _merge_close([low[k], high[k], *(v for _, lo, hi in boxes for v in (lo[k], hi[k]))], eps)
        for k in range(3)
    ]
    pieces: list[np.ndarray] = []
    solid = np.ones([len(coords) - 1 for coords in grid], dtype=bool)
    for hole, lo, hi in boxes:
        lo = [_snap(lo[k], grid[k]) for k in range(3)]
        hi = [_snap(hi[k], grid[k]) for k in range(3)]
        first = [grid[k].index(lo[k]) for k in range(3)]
        last = [grid[k].index(hi[k]) for k in range(3)]
        solid[first[0] : last[0], first[1] : last[1], first[2] : last[2]] = False
        if hole.diameter_mm is None:
            continue  # a rectangular hole fills its bounding box: nothing is left
        u, v = hole.cross_axes
        rect = [(lo[u], lo[v]), (hi[u], lo[v]), (hi[u], hi[v]), (lo[u], hi[v])]
        centre = (hole.center_mm[u], hole.center_mm[v])
        for sector in _sectors(rect, _hole_polygon(hole, segments), centre, eps):
            pieces.append(_extrude(sector, hole.axis, lo[hole.axis], hi[hole.axis]))
    for cells in _merge_cells(solid):
        corners = [[grid[k][cells[k][0]], grid[k][cells[k][1]]] for k in range(3)]
        pieces.append(
            np.array([[x, y, z] for x in corners[0] for y in corners[1] for z in corners[2]])
        )
    return pieces


def _cylinder_pieces(part: PosedPart, hole: HoleCut, segments: int) -> list[np.ndarray]:
    axis = hole.axis
    u, v = hole.cross_axes
    eps = _REL_EPS * max(part.extents_mm)
    radius = (part.diameter_mm or 0.0) / 2
    outer = _ngon((part.center_mm[u], part.center_mm[v]), radius, segments, _PHASE[axis])
    start, end = part.min_mm[axis], part.max_mm[axis]
    hole_start = max(start, hole.center_mm[axis] - hole.length_mm / 2)
    hole_end = min(end, hole.center_mm[axis] + hole.length_mm / 2)
    if hole_end - hole_start <= eps:
        return [_extrude(outer, axis, start, end)]
    centre = (hole.center_mm[u], hole.center_mm[v])
    sectors = _sectors(outer, _hole_polygon(hole, segments), centre, eps)
    pieces = [_extrude(sector, axis, hole_start, hole_end) for sector in sectors]
    for solid_start, solid_end in ((start, hole_start), (hole_end, end)):
        if solid_end - solid_start > eps:
            pieces.append(_extrude(outer, axis, solid_start, solid_end))
    return pieces


def _hole_polygon(hole: HoleCut, segments: int) -> Polygon:
    """The hole's section in its cross axes (u, v), counter-clockwise (mm)."""
    u, v = hole.cross_axes
    cu, cv = hole.center_mm[u], hole.center_mm[v]
    if hole.diameter_mm is not None:
        radius = hole.diameter_mm / 2 / math.cos(math.pi / segments)
        return _ngon((cu, cv), radius, segments, _PHASE[hole.axis])
    assert hole.section_mm is not None
    du, dv = hole.section_mm[0] / 2, hole.section_mm[1] / 2
    return [(cu - du, cv - dv), (cu + du, cv - dv), (cu + du, cv + dv), (cu - du, cv + dv)]


def _hole_box(part: PosedPart, hole: HoleCut, segments: int) -> tuple[list[float], list[float]]:
    """The bounding box of the hole's cut (its polygon for a circle), clipped to the part (mm)."""
    u, v = hole.cross_axes
    polygon = _hole_polygon(hole, segments)
    low, high = [0.0] * 3, [0.0] * 3
    low[u], high[u] = min(p[0] for p in polygon), max(p[0] for p in polygon)
    low[v], high[v] = min(p[1] for p in polygon), max(p[1] for p in polygon)
    low[hole.axis] = hole.center_mm[hole.axis] - hole.length_mm / 2
    high[hole.axis] = hole.center_mm[hole.axis] + hole.length_mm / 2
    part_low, part_high = part.min_mm, part.max_mm
    low = [max(low[k], part_low[k]) for k in range(3)]
    high = [min(high[k], part_high[k]) for k in range(3)]
    return low, high


def _ngon(centre: Point2, radius: float, segments: int, phase: float) -> Polygon:
    """A regular polygon with its vertices on ``radius``, counter-clockwise (mm)."""
    step = 2 * math.pi / segments
    return [
        (
            centre[0] + radius * math.cos(phase + step * i),
            centre[1] + radius * math.sin(phase + step * i),
        )
        for i in range(segments)
    ]


def _sectors(outer: Polygon, hole: Polygon, centre: Point2, eps: float) -> list[Polygon]:
    """Convex pieces of ``outer`` minus ``hole`` (both convex, CCW; ``centre`` inside the hole).

    Piece i is ``outer`` within the wedge from ``centre`` between rays through hole vertices i
    and i + 1, beyond hole edge i; the wedges tile the plane and each removes exactly its
    triangle of the hole, so the pieces tile ``outer`` minus ``hole``. Empty pieces are dropped.
    """
    cx, cy = centre
    pieces = []
    for index, (ax, ay) in enumerate(hole):
        bx, by = hole[(index + 1) % len(hole)]
        polygon = outer
        for plane in (
            _left_of((cx, cy), (ax - cx, ay - cy), keep_left=True),
            _left_of((cx, cy), (bx - cx, by - cy), keep_left=False),
            _left_of((ax, ay), (bx - ax, by - ay), keep_left=False),
        ):
            polygon = _clip(polygon, plane)
            if not polygon:
                break
        polygon = _clean(polygon, eps)
        if polygon:
            pieces.append(polygon)
    return pieces


def _left_of(origin: Point2, direction: Point2, *, keep_left: bool) -> HalfPlane:
    """The half-plane left (or right) of the line through ``origin`` along ``direction``."""
    # left: cross(direction, p - origin) >= 0, i.e. -dx*(v - ov) + dy*(u - ou) <= 0.
    dx, dy = direction
    a, b, c = dy, -dx, dx * origin[1] - dy * origin[0]
    return (a, b, c) if keep_left else (-a, -b, -c)


def _clip(polygon: Polygon, plane: HalfPlane) -> Polygon:
    """Sutherland–Hodgman: the part of a convex polygon inside a half-plane."""
    a, b, c = plane
    result: Polygon = []
    count = len(polygon)
    for index, point in enumerate(polygon):
        after = polygon[(index + 1) % count]
        f_point = a * point[0] + b * point[1] + c
        f_after = a * after[0] + b * after[1] + c
        if f_point <= 0:
            result.append(point)
        if (f_point < 0 < f_after) or (f_after < 0 < f_point):
            t = f_point / (f_point - f_after)
            result.append(
                (point[0] + t * (after[0] - point[0]), point[1] + t * (after[1] - point[1]))
            )
    return result if len(result) >= 3 else []


def _clean(polygon: Polygon, eps: float) -> Polygon:
    """The polygon without repeated or collinear vertices; empty when it has no area."""
    points = list(polygon)
    changed = True
    while changed and len(points) >= 3:
        changed = False
        for index in range(len(points)):
            before, point = points[index - 1], points[index]
            after = points[(index + 1) % len(points)]
            cross = (point[0] - before[0]) * (after[1] - point[1]) - (point[1] - before[1]) * (
                after[0] - point[0]
            )
            if math.dist(before, point) <= eps or abs(cross) <= eps * math.dist(before, after):
                del points[index]
                changed = True
                break
    if len(points) < 3:
        return []
    area = sum(
        points[i - 1][0] * points[i][1] - points[i][0] * points[i - 1][1]
        for i in range(len(points))
    )
    return points if abs(area) / 2 > eps * eps else []


def _extrude(polygon: Polygon, axis: int, start: float, end: float) -> np.ndarray:
    """The prism of a cross-section polygon along ``axis`` from ``start`` to ``end`` (mm)."""
    u, v = (k for k in range(3) if k != axis)
    section = np.asarray(polygon, dtype=float)
    vertices = np.empty((2 * len(polygon), 3))
    vertices[:, [u, v]] = np.concatenate([section, section])
    vertices[: len(polygon), axis] = start
    vertices[len(polygon) :, axis] = end
    return vertices


def _merge_close(values: list[float], eps: float) -> list[float]:
    """Sorted values, those within ``eps`` of the previous kept one dropped."""
    merged: list[float] = []
    for value in sorted(values):
        if not merged or value - merged[-1] > eps:
            merged.append(value)
    return merged


def _snap(value: float, coords: list[float]) -> float:
    """The grid coordinate nearest to ``value``."""
    return min(coords, key=lambda coord: abs(coord - value))


def _merge_cells(solid: np.ndarray) -> list[tuple[tuple[int, int], ...]]:
    """Boxes of grid cells covering exactly the True cells: the fewest over six greedy orders.

    Each box is ((first, end) per axis), cell index ranges with ``end`` exclusive.
    """
    best: list[tuple[tuple[int, int], ...]] | None = None
    for order in permutations(range(3)):
        boxes = _greedy_boxes(solid, order)
        if best is None or len(boxes) < len(best):
            best = boxes
    return best or []


def _greedy_boxes(solid: np.ndarray, order: tuple[int, ...]) -> list[tuple[tuple[int, int], ...]]:
    free = solid.copy()
    boxes = []
    for start in zip(*np.nonzero(free), strict=True):
        if not free[start]:
            continue
        box = [[int(i), int(i) + 1] for i in start]
        for axis in order:
            while box[axis][1] < free.shape[axis]:
                grown = [list(r) for r in box]
                grown[axis] = [box[axis][1], box[axis][1] + 1]
                if not free[tuple(slice(*r) for r in grown)].all():
                    break
                box[axis][1] += 1
        free[tuple(slice(*r) for r in box)] = False
        boxes.append(tuple((r[0], r[1]) for r in box))
    return boxes
