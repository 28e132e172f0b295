"""Exact nearest-neighbour distances between two point sets, also where a kd-tree cannot prune."""

from __future__ import annotations

from dataclasses import dataclass
from time import perf_counter
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - scipy is imported inside the functions that need it
    from scipy.spatial import cKDTree

Method = Literal["auto", "kdtree", "grouped"]
"""``"kdtree"``: ``cKDTree.query``; ``"grouped"``: the oriented-bounds search; ``"auto"``: the
faster of the two, timed on samples."""

PROBE_QUERIES = 1024
"""``"auto"`` first times the kd-tree on about this many queries (every k-th)."""

GROUPED_FROM_S_PER_QUERY = 8e-6
"""``"auto"`` tries the grouped search only where the kd-tree probe takes longer than this per
query (wall time, with the caller's ``workers``): the grouped search takes at least ~5 µs per
query (one thread; 2-core machine, 100,000 points), the kd-tree ~1 µs for close shapes."""

SAMPLE_GROUP_STRIDE = 16
"""``"auto"`` then times the grouped search on every 16th query group and answers the remaining
queries with whichever of the two took less time per query."""

FALLBACK_FRACTION = 0.25
"""A query group of the grouped search falls back to the kd-tree when its queries, on average,
would brute-force more than this fraction of the reference leaves (its bounds prune too
little)."""

UPPER_BOUND_LEAVES = 2
"""The grouped search bounds the distance of each query (and group centre) from above by
brute-forcing this many leaves, those with the nearest centres."""

LEAF_SIZE = 64
"""Points per leaf (33-64 with median splits) of both partitions of the grouped search."""

BLOCK_ELEMENTS = 1 << 16
"""Elements of one float64 work array of the grouped search (512 KiB: stays in cache)."""

RELATIVE_SLACK = 1e-6
"""Bounds are compared with this slack times the largest coordinate (about the reference's
bounding-box centre): far more than their rounding error (< 1e-7 of it), far less than the
spread of the distances that decides what is pruned."""


def nearest_distances(
    queries: np.ndarray,
    reference_tree: cKDTree,
    *,
    workers: int = -1,
    method: Method = "auto",
    fallback_fraction: float = FALLBACK_FRACTION,
) -> np.ndarray:
    """Distance from each query to its nearest point of ``reference_tree.data``, in query order.

    Every method returns what ``reference_tree.query(queries)[0]`` returns, bit for bit: the
    grouped search only prunes with safe bounds and computes the distances it keeps as the
    kd-tree does (the square root of ``(dx² + dy²) + dz²``), so the choice changes the time only.

    The kd-tree is slow when the queries lie deep inside a closed reference surface: its
    axis-aligned leaf boxes on a curved surface are thick, so from near the centre nearly every
    box might hold a closer point. The grouped search (``_GroupedSearch``) bounds each leaf of
    ~50 reference points by a thin disc (centroid, normal, thickness, radius) and each group of
    ~50 queries by a ball, keeps the leaves whose disc is close enough, and brute-forces them.
    It runs on one thread; ``workers`` applies to the kd-tree queries (also those of groups
    that fall back to it).

    ``"auto"``: time ``reference_tree.query`` on every k-th query (about ``PROBE_QUERIES``); if
    that takes at most ``GROUPED_FROM_S_PER_QUERY`` per query, query the kd-tree. Otherwise time
    the grouped search on every ``SAMPLE_GROUP_STRIDE``-th query group and answer the other
    queries with the method that took less time per query (the sampled groups keep their
    distances).

    Args:
        queries: ``(n, 3)`` finite points, n ≥ 1.
        reference_tree: A ``scipy.spatial.cKDTree`` of the ``(m, 3)`` finite reference points.
        workers: Threads of the kd-tree queries (-1: all cores).
        method: ``"auto"``, ``"kdtree"`` or ``"grouped"``.
        fallback_fraction: Query groups that would brute-force more than this fraction of the
            reference leaves are queried with the kd-tree instead (see ``FALLBACK_FRACTION``).

    Returns:
        ``(n,)`` float64 distances.
    """
    queries = np.ascontiguousarray(queries, dtype=np.float64)
    if method == "kdtree":
        return _kdtree_distances(reference_tree, queries, workers)
    if method == "auto":
        probe = queries[:: max(1, len(queries) // PROBE_QUERIES)]
        start = perf_counter()
        _kdtree_distances(reference_tree, probe, workers)
        kdtree_s_per_query = (perf_counter() - start) / len(probe)
        if kdtree_s_per_query <= GROUPED_FROM_S_PER_QUERY:
            return _kdtree_distances(reference_tree, queries, workers)

    search = _GroupedSearch(queries, reference_tree, workers, fallback_fraction)
    distances = np.empty(len(queries))
    groups = np.arange(search.group_count)
    if method == "auto":
        sample = groups[::SAMPLE_GROUP_STRIDE]
        start = perf_counter()
        answered = search.answer(sample, distances)
        grouped_s_per_query = (perf_counter() - start) / len(answered)
        groups = np.setdiff1d(groups, sample)
        if grouped_s_per_query > kdtree_s_per_query:
            rest = np.ones(len(queries), dtype=bool)
            rest[answered] = False
            distances[rest] = _kdtree_distances(reference_tree, queries[rest], workers)
            return distances
    search.answer(groups, distances)
    return distances


def _kdtree_distances(tree: cKDTree, queries: np.ndarray, workers: int) -> np.ndarray:
    distances: np.ndarray = tree.query(queries, workers=workers)[0]
    return distances


@dataclass(frozen=True)
class _Leaves:
    """The reference points in leaves, each bounded by a flat cylinder (a "disc").

    Every point p of leaf i satisfies |(p − centres[i]) · normals[i]| ≤ half_thicknesses[i] and
    |(p − centres[i]) − ((p − centres[i]) · normals[i]) normals[i]| ≤ radii[i], in coordinates
    relative to ``origin``. ``coordinates`` holds the original x, y, z of each leaf's points,
    padded with +inf: shape (3, leaves, largest leaf).
    """

    coordinates: np.ndarray
    centres: np.ndarray
    normals: np.ndarray
    half_thicknesses: np.ndarray
    radii: np.ndarray
    centre_heights: np.ndarray
    centre_squares: np.ndarray

    @classmethod
    def of(cls, points: np.ndarray, origin: np.ndarray) -> _Leaves:
        order, starts, sizes = _partition(points)
        points = points[order]
        leaf_of_point = np.repeat(np.arange(len(sizes)), sizes)
        coordinates = np.full((3, len(sizes), sizes.max()), np.inf)
        coordinates[:, leaf_of_point, np.arange(len(points)) - starts[leaf_of_point]] = points.T

        shifted = points - origin
        centres = np.add.reduceat(shifted, starts) / sizes[:, None]
        offsets = shifted - centres[leaf_of_point]
        covariances = np.add.reduceat(offsets[:, :, None] * offsets[:, None, :], starts)
        normals = np.linalg.eigh(covariances)[1][:, :, 0]  # the axis of least spread
        heights = np.einsum("ij,ij->i", offsets, normals[leaf_of_point])
        in_plane = offsets - heights[:, None] * normals[leaf_of_point]
        return cls(
            coordinates=coordinates,
            centres=centres,
            normals=normals,
            half_thicknesses=np.maximum.reduceat(np.abs(heights), starts),
            radii=np.maximum.reduceat(np.linalg.norm(in_plane, axis=1), starts),
            centre_heights=np.einsum("ij,ij->i", centres, normals),
            centre_squares=np.einsum("ij,ij->i", centres, centres),
        )

    def disc_distances(
        self, points: np.ndarray, leaves: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Distance from each of ``points`` (relative to the origin) to each selected disc, and
        the squared distance to its centre (the better guess of which leaf holds the nearest
        point: a disc's distance is low by up to its thickness).

        Computed through dot products (|x − m|² = |x|² + |m|² − 2 x·m), so the rounding error
        is up to ~1e-7 of the largest coordinate; callers compare with ``RELATIVE_SLACK``.
        """
        heights = points @ self.normals[leaves].T - self.centre_heights[leaves]
        centre_squares = (
            np.einsum("ij,ij->i", points, points)[:, None] + self.centre_squares[leaves]
        )
        centre_squares -= 2 * (points @ self.centres[leaves].T)
        across = centre_squares - heights * heights
        np.maximum(across, 0, out=across)
        np.sqrt(across, out=across)
        across -= self.radii[leaves]
        along = np.abs(heights) - self.half_thicknesses[leaves]
        np.maximum(across, 0, out=across)
        np.maximum(along, 0, out=along)
        return np.sqrt(along * along + across * across), centre_squares

    def squared_distances(self, points: np.ndarray, leaves: np.ndarray) -> np.ndarray:
        """Squared distance from ``points[i]`` to each point of leaf ``leaves[i]`` (original
        coordinates, summed as ``(dx² + dy²) + dz²`` like the kd-tree; +inf for padding)."""
        x, y, z = (plane[leaves] for plane in self.coordinates)
        dx = x - points[:, 0:1]
        dy = y - points[:, 1:2]
        dz = z - points[:, 2:3]
        dx *= dx
        dy *= dy
        dz *= dz
        dx += dy
        dx += dz
        return dx


def _partition(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median-split kd-tree leaves of ``points``: the point order, and each leaf's start, size."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points, leafsize=LEAF_SIZE, balanced_tree=True)
    starts, ends, stack = [], [], [tree.tree]
    while stack:
        node = stack.pop()
        if node.split_dim == -1:
            starts.append(node.start_idx)
            ends.append(node.end_idx)
        else:
            stack += [node.greater, node.lesser]
    start = np.array(starts, dtype=np.intp)
    return tree.indices, start, np.array(ends, dtype=np.intp) - start


class _GroupedSearch:
    """Exact nearest distances through groups of queries against disc-bounded reference leaves.

    For a query q with nearest reference point p* in leaf L: dist(q, disc(L)) ≤ |q − p*| ≤ the
    distance from q to any reference point, so every leaf whose disc is no farther than such an
    upper bound (plus the slack that covers rounding) is kept, and L among them. In two stages:

    1. per query group (centre c, radius r, from a median split like the leaves'): keep the
       leaves whose disc is within u + 2r of c, u being the distance from c to the nearest
       point of the ``UPPER_BOUND_LEAVES`` leaves with the nearest centres (every query of the
       group is within u + r of that point and within r of c);
    2. per query, among its group's leaves: the same with its own u and no r.

    The points of the kept leaves are brute-forced. A group whose queries keep more than
    ``fallback_fraction`` of the leaves on average is queried with the kd-tree instead.
    """

    def __init__(
        self,
        queries: np.ndarray,
        reference_tree: cKDTree,
        workers: int,
        fallback_fraction: float,
    ) -> None:
        self.reference_tree = reference_tree
        self.workers = workers
        reference = reference_tree.data
        origin = (reference.min(axis=0) + reference.max(axis=0)) / 2
        self.leaves = _Leaves.of(reference, origin)
        self.pair_budget = fallback_fraction * len(self.leaves.radii)
        self.order, self.starts, self.sizes = _partition(queries)
        self.group_count = len(self.sizes)
        self.grouped = queries[self.order]
        self.shifted = self.grouped - origin
        largest = max(np.abs(self.shifted).max(), np.abs(reference - origin).max())
        self.slack = RELATIVE_SLACK * float(largest)
        self.centres = np.add.reduceat(self.grouped, self.starts) / self.sizes[:, None]
        offsets = self.grouped - np.repeat(self.centres, self.sizes, axis=0)
        self.radii = np.maximum.reduceat(np.linalg.norm(offsets, axis=1), self.starts)
        self.shifted_centres = self.centres - origin

    def answer(self, groups: np.ndarray, distances: np.ndarray) -> np.ndarray:
        """Write the distances of the queries of ``groups`` into ``distances`` (indexed like the
        queries); return the indices of those queries."""
        leaf_count = len(self.leaves.radii)
        groups_per_block = max(1, BLOCK_ELEMENTS // leaf_count)
        answered = np.zeros(len(self.grouped), dtype=bool)
        fallback = np.zeros(len(self.grouped), dtype=bool)
        for block in range(0, len(groups), groups_per_block):
            block_groups = groups[block : block + groups_per_block]
            for group, kept in zip(block_groups, self._leaves_near(block_groups), strict=True):
                members = slice(self.starts[group], self.starts[group] + self.sizes[group])
                answered[members] = True
                squared = self._squared_distances(members, kept)
                if squared is None:
                    fallback[members] = True
                else:
                    distances[self.order[members]] = np.sqrt(squared)
        if fallback.any():
            distances[self.order[fallback]] = _kdtree_distances(
                self.reference_tree, self.grouped[fallback], self.workers
            )
        return self.order[answered]

    def _leaves_near(self, groups: np.ndarray) -> list[np.ndarray]:
        """Stage 1: for each group, the leaves that may hold the nearest reference point of one
        of its queries."""
        leaves, every_leaf = self.leaves, np.arange(len(self.leaves.radii))
        bounds, centre_squares = leaves.disc_distances(self.shifted_centres[groups], every_leaf)
        upper = np.sqrt(
            _nearest_in_nearest_leaves(
                leaves, self.centres[groups], bounds, centre_squares, every_leaf
            )
        )
        keep = bounds <= (upper + 2 * self.radii[groups] + self.slack)[:, None]
        keep[np.isinf(bounds)] = True  # the leaves u was measured in
        return [np.flatnonzero(row) for row in keep]

    def _squared_distances(self, members: slice, kept: np.ndarray) -> np.ndarray | None:
        """Stage 2 and the brute force for one group: its queries' squared nearest distances,
        or None where the group falls back to the kd-tree."""
        leaves, points = self.leaves, self.grouped[members]
        bounds, centre_squares = leaves.disc_distances(self.shifted[members], kept)
        squared = _nearest_in_nearest_leaves(leaves, points, bounds, centre_squares, kept)
        query_index, kept_index = np.nonzero(bounds <= (np.sqrt(squared) + self.slack)[:, None])
        if len(query_index) > self.pair_budget * len(points):
            return None
        pairs_per_block = max(1, BLOCK_ELEMENTS // leaves.coordinates.shape[2])
        for block in range(0, len(query_index), pairs_per_block):
            pairs = slice(block, block + pairs_per_block)
            pair_minima = leaves.squared_distances(
                points[query_index[pairs]], kept[kept_index[pairs]]
            ).min(axis=1)
            np.minimum.at(squared, query_index[pairs], pair_minima)
        return squared


def _nearest_in_nearest_leaves(
    leaves: _Leaves,
    points: np.ndarray,
    bounds: np.ndarray,
    centre_squares: np.ndarray,
    candidates: np.ndarray,
) -> np.ndarray:
    """Squared distance from each point to the nearest point of the ``UPPER_BOUND_LEAVES``
    candidate leaves with the nearest centres (one row of ``bounds`` and ``centre_squares`` per
    point); sets those leaves' bounds to +inf (brute-forced already)."""
    count = min(UPPER_BOUND_LEAVES, len(candidates))
    nearest = np.argpartition(centre_squares, count - 1, axis=1)[:, :count]
    bounds[np.arange(len(points))[:, None], nearest] = np.inf
    squared: np.ndarray = leaves.squared_distances(
        np.repeat(points, count, axis=0), candidates[nearest.ravel()]
    ).min(axis=1)
    return squared.reshape(len(points), count).min(axis=1)
