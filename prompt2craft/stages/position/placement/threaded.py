"""Threaded parts (a wheel on an axle) put into the free stretches of their shaft, by name."""

from __future__ import annotations

import itertools

from prompt2craft.stages.position.placement.axis import AxisSolver


def thread(solver: AxisSolver, centers: dict[str, list[float]]) -> None:
    """Place the threaded clusters (``centers`` holds every part's position on all axes)."""
    by_shaft: dict[str, list[int]] = {}
    for cluster, shaft in solver.threaded.items():
        by_shaft.setdefault(shaft, []).append(cluster)
    for shaft in sorted(by_shaft):
        clusters = sorted(by_shaft[shaft], key=lambda c: min(solver.clusters[c]))
        _thread_on(solver, shaft, clusters, centers)


def _on_line(solver: AxisSolver, shaft: str, name: str, centers: dict[str, list[float]]) -> bool:
    """Whether ``name`` overlaps ``shaft``'s cross-section (both other axes)."""
    for i in range(3):
        if i == solver.axis:
            continue
        reach = (solver.extents[shaft][i] + solver.extents[name][i]) / 2
        if abs(centers[shaft][i] - centers[name][i]) >= reach - 1e-9:
            return False
    return True


def _thread_on(
    solver: AxisSolver, shaft: str, clusters: list[int], centers: dict[str, list[float]]
) -> None:
    """Put ``clusters`` (threaded on ``shaft``) into the free stretches of the shaft."""
    start, end = solver.span(shaft)
    mine = {name for c in clusters for name in solver.clusters[c]}
    obstacles = sorted(
        solver.span(name)
        for name in solver.cluster_of
        if name != shaft
        and name not in mine
        and solver.cluster_of[name] not in solver.threaded
        and _on_line(solver, shaft, name, centers)
    )
    merged: list[list[float]] = []  # obstacles touching or crossing the shaft, merged
    for low, high in obstacles:
        if high < start - 1e-9 or low > end + 1e-9:
            continue
        if merged and low <= merged[-1][1] + 1e-9:
            merged[-1][1] = max(merged[-1][1], high)
        else:
            merged.append([low, high])
    stretches = [(a[1], b[0]) for a, b in itertools.pairwise(merged) if b[0] > a[1]]
    if stretches:  # between two obstacles: spread evenly, each centred in its share
        shares: dict[int, list[int]] = {}
        for index, cluster in enumerate(clusters):
            shares.setdefault(index % len(stretches), []).append(cluster)
        for which, members in shares.items():
            low, high = stretches[which]
            size = (high - low) / len(members)
            for k, cluster in enumerate(members):
                _center_at(solver, cluster, low + (k + 0.5) * size)
        return
    ends = [
        side
        for side, free in (
            (+1, not merged or merged[-1][1] < end - 1e-9),
            (-1, not merged or merged[0][0] > start + 1e-9),
        )
        if free
    ]
    top, bottom = end, start
    for index, cluster in enumerate(clusters):
        low, high = solver.extent_in(cluster)
        side = ends[index % len(ends)] if ends else 0
        if side > 0:  # flush to the + end, then inwards
            solver.place[cluster] = top - high
            top -= high - low
        elif side < 0:
            solver.place[cluster] = bottom - low
            bottom += high - low
        else:  # the whole shaft is covered: centred (the collision check says the rest)
            _center_at(solver, cluster, (start + end) / 2)


def _center_at(solver: AxisSolver, cluster: int, center: float) -> None:
    """Move ``cluster`` so that its extent is centred at ``center``."""
    low, high = solver.extent_in(cluster)
    solver.place[cluster] = center - (low + high) / 2
