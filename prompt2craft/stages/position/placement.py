"""Placement: a format-valid ``CraftPlan`` and a ``Scene`` give a posed ``Assembly`` or failures.

Implements ``docs/template-format.md`` exactly: surface contacts flush and aligned, holes sized
from the part inserted into them plus a clearance, inserted parts coaxial (against the floor of a
HALF hole; sliding along a FULL hole, placed by the rules of "Sliding in through holes"). Exact
connections that disagree, or parts that cannot pass through all their through holes, fail.
"""

from __future__ import annotations

import itertools
import math
import time
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict

from prompt2craft.errors import ConfigurationError
from prompt2craft.model.assembly import (
    AXES,
    Assembly,
    AssemblyConnection,
    HoleCut,
    PosedPart,
    Vec3,
    connected_groups,
)
from prompt2craft.model.plan import (
    Connection,
    ContactType,
    CraftPlan,
    CylinderAxis,
    Modification,
    Part,
)
from prompt2craft.model.reports import Failure, StageReport
from prompt2craft.model.scene import CuboidObject, Scene, default_scene

_POSITIVE = {"FRONT", "LEFT", "TOP", "HIGH"}
_NEGATIVE = {"BACK", "RIGHT", "BOTTOM", "LOW"}


@dataclass(frozen=True)
class PlacementSettings:
    """Settings of placement (mm).

    Attributes:
        hole_clearance_mm: Radial clearance between a hole and the part inserted into it.
        cycle_tolerance_mm: How far two connections that close a cycle may disagree.
        group_gap_mm: Gap left between separate groups of parts (a plan whose connections do not
            join everything is still placed, so the connectivity check can name the groups).
    """

    hole_clearance_mm: float = 0.5
    cycle_tolerance_mm: float = 1e-3
    group_gap_mm: float = 50.0

    def __post_init__(self) -> None:
        for name in ("hole_clearance_mm", "cycle_tolerance_mm", "group_gap_mm"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ConfigurationError(f"PlacementSettings.{name} must be >= 0 mm, got {value!r}")


class PlacementResult(BaseModel):
    """The outcome of ``place``: an assembly exactly when the report has no failure."""

    model_config = ConfigDict(frozen=True)

    assembly: Assembly | None
    report: StageReport

    @property
    def ok(self) -> bool:
        """True when the plan was placed."""
        return self.assembly is not None


@dataclass
class _Hole:
    """A hole relative to its part's centre, sized from its inserted part."""

    modification: Modification
    offset: list[float]  # centre of the cut volume relative to the part centre
    length: float
    diameter: float | None
    section: tuple[float, float] | None
    inserted: str


def place(
    plan: CraftPlan, scene: Scene | None = None, settings: PlacementSettings | None = None
) -> PlacementResult:
    """Pose every part of a format-valid plan.

    Args:
        plan: A plan that passed the format stage against ``scene``.
        scene: The available objects (default: the default scene).
        settings: Clearance and tolerances.

    Returns:
        A ``PlacementResult``; its report (stage ``position``) lists ``position.insert_mismatch``,
        ``position.hole_breaks_out`` and ``position.inconsistent_cycle`` failures, each naming
        the parts and the size of the disagreement.

    Raises:
        TypeError: ``plan`` is not a ``CraftPlan`` (e.g. the answer's text: parse it first) or
            ``scene`` is not a ``Scene``.
        ConfigurationError: the plan uses an object or orientation the scene does not have
            (run ``parse_plan(plan, scene)`` first).
    """
    if not isinstance(plan, CraftPlan):
        hint = (
            "parse it first: parse_plan(answer, scene).plan"
            if isinstance(plan, str | bytes | list | dict)
            else "get one from parse_plan(answer, scene).plan"
        )
        raise TypeError(f"place() expects a CraftPlan, got {type(plan).__name__}; {hint}")
    if scene is not None and not isinstance(scene, Scene):
        raise TypeError(
            f"place() expects a Scene (or None for the default scene), got "
            f"{type(scene).__name__}; load a scene file with load_scene(path)"
        )
    start = time.perf_counter()
    scene = scene or default_scene()
    settings = settings or PlacementSettings()
    extents = _extents(plan, scene)
    failures: list[Failure] = []
    holes = _size_holes(plan, extents, settings, failures)
    centers = _walk(plan, extents, holes, settings, failures) if not failures else {}
    if failures:
        report = StageReport(
            stage="position", failures=tuple(failures), duration_s=time.perf_counter() - start
        )
        return PlacementResult(assembly=None, report=report)
    assembly = _build(plan, scene, extents, holes, centers, settings)
    report = StageReport(
        stage="position",
        measurements={"parts": len(assembly), "size_mm": list(assembly.size_mm)},
        duration_s=time.perf_counter() - start,
    )
    return PlacementResult(assembly=assembly, report=report)


def _extents(plan: CraftPlan, scene: Scene) -> dict[str, Vec3]:
    extents = {}
    for part in plan:
        obj = scene.get(part.available_obj)
        size = obj.extents(part.orientation) if obj is not None else None
        if size is None:
            raise ConfigurationError(
                f"part {part.name!r}: object {part.available_obj!r} with orientation "
                f"{part.orientation!r} is not in scene {scene.name!r}; run "
                f"parse_plan(plan, scene) before placing (it reports this as a format failure)"
            )
        extents[part.name] = size
    return extents


def _cylinder_axis(part: Part) -> int | None:
    return part.orientation.axis if isinstance(part.orientation, CylinderAxis) else None


def _size_holes(
    plan: CraftPlan,
    extents: dict[str, Vec3],
    settings: PlacementSettings,
    failures: list[Failure],
) -> dict[tuple[str, str], _Hole]:
    """Size and position every hole from the part inserted into it; check that it fits."""
    holes: dict[tuple[str, str], _Hole] = {}
    clearance = settings.hole_clearance_mm
    for part, connection in plan.edges():
        if connection.contact_type is not ContactType.INSERTED:
            continue
        host = plan.part(connection.to_part)
        modification = host.modification(connection.to_modification or "")
        assert modification is not None  # guaranteed by the format stage
        axis = modification.axis
        cross = [i for i in range(3) if i != axis]
        inserted_axis = _cylinder_axis(part)
        where = f"part '{part.name}' in hole '{modification.name}' of '{host.name}'"
        if inserted_axis is not None and inserted_axis != axis:
            failures.append(
                Failure(
                    code="position.insert_mismatch",
                    message=(
                        f"{where}: the cylinder '{part.name}' lies along {AXES[inserted_axis]} "
                        f"but the hole runs along {AXES[axis]}; an inserted cylinder must lie "
                        f"along its hole. Give '{part.name}' the orientation "
                        f"{list(CylinderAxis)[axis].value} or make the hole run along "
                        f"{AXES[inserted_axis]}."
                    ),
                    location=where,
                    details={
                        "part": part.name,
                        "host": host.name,
                        "hole": modification.name,
                        "part_axis": AXES[inserted_axis],
                        "hole_axis": AXES[axis],
                    },
                )
            )
            continue
        size = extents[part.name]
        host_size = extents[host.name]
        offset = [0.0, 0.0, 0.0]
        for i in cross:
            token = modification.position(i)
            offset[i] = (
                host_size[i] / 4 * (1 if token in _POSITIVE else -1 if token in _NEGATIVE else 0)
            )
        if modification.full:
            length = host_size[axis]
        else:
            length = host_size[axis] / 2
            offset[axis] = modification.entry_face.sign * host_size[axis] / 4
        if inserted_axis is not None:
            diameter: float | None = size[cross[0]] + 2 * clearance
            section = None
        else:
            diameter, section = (
                None,
                (size[cross[0]] + 2 * clearance, size[cross[1]] + 2 * clearance),
            )
        wall = _wall(plan.part(host.name), host_size, axis, offset, diameter, section)
        if wall <= 1e-9:
            failures.append(
                Failure(
                    code="position.hole_breaks_out",
                    message=(
                        f"{where}: the hole ({_hole_text(diameter, section)} for '{part.name}' "
                        f"with {clearance:g} mm clearance) does not fit inside '{host.name}' "
                        f"({' x '.join(f'{d:g}' for d in host_size)} mm): it breaks out by "
                        f"{-wall:.2f} mm. Use a larger part for '{host.name}', a thinner part "
                        f"to insert, or move the hole towards the CENTER."
                    ),
                    location=where,
                    details={
                        "part": part.name,
                        "host": host.name,
                        "hole": modification.name,
                        "breakout_mm": round(-wall, 6),
                    },
                )
            )
            continue
        holes[(host.name, modification.name)] = _Hole(
            modification, offset, length, diameter, section, part.name
        )
    return holes


def _hole_text(diameter: float | None, section: tuple[float, float] | None) -> str:
    if diameter is not None:
        return f"diameter {diameter:g} mm"
    assert section is not None
    return f"{section[0]:g} x {section[1]:g} mm"


def _wall(
    host: Part,
    host_size: Vec3,
    axis: int,
    offset: list[float],
    diameter: float | None,
    section: tuple[float, float] | None,
) -> float:
    """The thinnest wall (mm) left around a hole in its host's cross-section; <= 0 breaks out."""
    cross = [i for i in range(3) if i != axis]
    half = [diameter / 2, diameter / 2] if diameter is not None else [s / 2 for s in section or ()]
    if _cylinder_axis(host) == axis:  # a hole along a cylinder's own axis: a circular section
        radius = host_size[cross[0]] / 2
        if diameter is not None:
            return radius - (math.hypot(offset[cross[0]], offset[cross[1]]) + half[0])
        corner = math.hypot(abs(offset[cross[0]]) + half[0], abs(offset[cross[1]]) + half[1])
        return radius - corner
    return min(host_size[i] / 2 - (abs(offset[i]) + half[k]) for k, i in enumerate(cross))


@dataclass(frozen=True)
class _Edge:
    """One connection as placement constraints: ``P - Q = offset`` on every axis but
    ``slide_axis``, where ``-slack <= P - Q <= slack`` (a part in a FULL hole can slide).

    ``P`` is the part that declares the connection, ``Q`` its ``to_part`` (centres, mm).
    """

    part: Part
    connection: Connection
    offset: tuple[float, float, float]
    slide_axis: int | None = None
    slack: float = 0.0

    @property
    def names(self) -> tuple[str, str]:
        return self.part.name, self.connection.to_part


def _edge(
    part: Part,
    connection: Connection,
    extents: dict[str, Vec3],
    holes: dict[tuple[str, str], _Hole],
) -> _Edge:
    """The constraints of one connection, by the rules of ``docs/template-format.md``."""
    own, other = extents[part.name], extents[connection.to_part]
    if connection.contact_type is ContactType.SURFACE:
        face = connection.to_face
        assert face is not None  # guaranteed by the model
        offset = [0.0, 0.0, 0.0]
        offset[face.axis] = -face.sign * (own[face.axis] + other[face.axis]) / 2
        for axis, align in enumerate(connection.alignments):
            if axis == face.axis:
                continue
            assert align is not None  # guaranteed by the model
            slack = (other[axis] - own[axis]) / 2
            offset[axis] = (
                slack if align.value in _POSITIVE else -slack if align.value in _NEGATIVE else 0
            )
        return _Edge(part, connection, (offset[0], offset[1], offset[2]))
    hole = holes[(connection.to_part, connection.to_modification or "")]
    offset = list(hole.offset)
    axis = hole.modification.axis
    if hole.modification.full:
        # Along a through hole the part may slide while it still passes through the whole hole
        # (or, when shorter than the hole, stays inside it).
        offset[axis] = 0.0
        return _Edge(
            part,
            connection,
            (offset[0], offset[1], offset[2]),
            axis,
            abs(own[axis] - hole.length) / 2,
        )
    # A HALF hole: the part's end on the hole's floor (the host's centre plane), out through
    # the opening.
    offset[axis] = hole.modification.entry_face.sign * own[axis] / 2
    return _Edge(part, connection, (offset[0], offset[1], offset[2]))


class _Problems:
    """The worst disagreement found for each connection (one failure per connection)."""

    def __init__(self) -> None:
        self.worst: dict[int, tuple[float, int, Failure]] = {}

    def add(self, edge: _Edge, size_mm: float, failure: Failure) -> None:
        key = id(edge.connection)
        if key not in self.worst or size_mm > self.worst[key][0]:
            order = self.worst[key][1] if key in self.worst else len(self.worst)
            self.worst[key] = (size_mm, order, failure)

    def failures(self) -> list[Failure]:
        return [failure for _, _, failure in sorted(self.worst.values(), key=lambda w: w[1])]


def _walk(
    plan: CraftPlan,
    extents: dict[str, Vec3],
    holes: dict[tuple[str, str], _Hole],
    settings: PlacementSettings,
    failures: list[Failure],
) -> dict[str, list[float]]:
    """Centres of all parts, axis by axis; constraints no position satisfies become failures.

    Each axis is solved on its own (``_Axis``): first every part but the holed parts threaded on
    a shaft, then (once all three axes are known, so it is clear which parts lie on a shaft's
    line) the threaded parts in the gaps their shaft leaves.
    """
    edges = [_edge(part, connection, extents, holes) for part, connection in plan.edges()]
    degree = dict.fromkeys(plan.names, 0)
    for edge in edges:
        for name in edge.names:
            degree[name] += 1
    problems = _Problems()
    tolerance = settings.cycle_tolerance_mm
    solvers = [_Axis(axis, plan, extents, edges, degree, tolerance, problems) for axis in range(3)]
    centers = {name: [0.0, 0.0, 0.0] for name in plan.names}

    def update() -> None:
        for solver in solvers:
            for name, value in solver.positions().items():
                centers[name][solver.axis] = value

    update()
    for solver in solvers:
        solver.thread(centers)
    update()
    for solver in solvers:
        solver.check_slides()
    failures.extend(problems.failures())
    return centers


class _Axis:
    """Positions along one axis.

    1. Rigid clusters: parts joined by exact constraints on this axis (surface contacts, HALF
       holes, FULL holes across their axis), by breadth-first search; disagreements are
       failures.
    2. Sliding constraints (FULL holes along this axis) join the clusters. A cluster is
       *threaded* on a shaft when it holds the holes a single shaft goes through and nothing
       else positions it along the axis (a wheel on an axle); when every holed cluster on a
       shaft is like that (an axle through a body and two wheels, nothing else), the largest by
       volume is not threaded: it is what the shaft goes through.
    3. The other clusters are placed from a reference (the largest by volume, then the most
       parts, the most connections, the first name) outwards, layer by layer, each at the
       middle of the range that every constraint from the clusters already placed allows: a
       shaft through several holes passes through all of them, centred. When that greedy
       choice leaves a constraint unmet, any positions meeting them all are used instead
       (Bellman-Ford on the difference constraints); only when none exist is the empty range a
       failure naming the millimetres missing.
    4. Threaded clusters go into the free stretches of their shaft, the parts lying on the
       shaft's line (overlapping its cross-section and touching or crossing its span) being the
       obstacles: stretches between two obstacles first, the clusters spread evenly over them
       and each centred in its share; otherwise flush to the shaft's free ends, + end first,
       alternating, in name order.
    Every sliding constraint is checked at the end. All choices go by names and sizes, never by
    the order of parts or connections.
    """

    def __init__(
        self,
        axis: int,
        plan: CraftPlan,
        extents: dict[str, Vec3],
        edges: list[_Edge],
        degree: dict[str, int],
        tolerance_mm: float,
        problems: _Problems,
    ) -> None:
        self.axis = axis
        self.extents = extents
        self.tolerance = tolerance_mm
        self.problems = problems
        self.slides = [edge for edge in edges if edge.slide_axis == axis]
        self.cluster_of: dict[str, int] = {}
        self.offset_in: dict[str, float] = {}  # position in the cluster's frame
        self.clusters: list[list[str]] = []
        self._rigid(sorted(plan.names), [edge for edge in edges if edge.slide_axis != axis])
        self.key = {
            index: (
                -sum(math.prod(extents[name]) for name in members),
                -len(members),
                -sum(degree[name] for name in members),
                min(members),
            )
            for index, members in enumerate(self.clusters)
        }
        self.neighbours: dict[int, set[int]] = {i: set() for i in range(len(self.clusters))}
        for edge in self.slides:
            first, second = (self.cluster_of[name] for name in edge.names)
            if first != second:
                self.neighbours[first].add(second)
                self.neighbours[second].add(first)
        self.threaded = self._threaded()
        self.explained: set[int] = set()  # edges of an empty range, already reported
        self.place: dict[int, float] = {}  # cluster -> position of its frame
        self._place_core()

    # ------------------------------------------------------------------ rigid clusters

    def _rigid(self, names: list[str], rigid: list[_Edge]) -> None:
        adjacency: dict[str, list[tuple[str, float, _Edge]]] = {name: [] for name in names}
        for edge in rigid:
            first, second = edge.names
            adjacency[second].append((first, edge.offset[self.axis], edge))
            adjacency[first].append((second, -edge.offset[self.axis], edge))
        seen: set[int] = set()
        for root in names:
            if root in self.cluster_of:
                continue
            index = len(self.clusters)
            self.clusters.append([root])
            self.cluster_of[root], self.offset_in[root] = index, 0.0
            queue = deque([root])
            while queue:
                current = queue.popleft()
                for other, delta, edge in adjacency[current]:
                    expected = self.offset_in[current] + delta
                    if other not in self.cluster_of:
                        self.cluster_of[other], self.offset_in[other] = index, expected
                        self.clusters[index].append(other)
                        queue.append(other)
                    elif id(edge) not in seen:
                        error = self.offset_in[other] - expected
                        sign = 1.0 if other == edge.names[0] else -1.0
                        if abs(error) > self.tolerance:
                            failure = _cycle_failure(edge, self.axis, sign * error)
                            self.problems.add(edge, abs(error), failure)
                    seen.add(id(edge))

    # ------------------------------------------------------------------ sliding

    def position(self, name: str) -> float:
        return self.place.get(self.cluster_of[name], 0.0) + self.offset_in[name]

    def span(self, name: str) -> tuple[float, float]:
        center, half = self.position(name), self.extents[name][self.axis] / 2
        return center - half, center + half

    def positions(self) -> dict[str, float]:
        return {name: self.position(name) for name in self.cluster_of}

    def _between(self, edge: _Edge) -> tuple[int, int]:
        first, second = (self.cluster_of[name] for name in edge.names)
        return first, second

    def _shaft_of(self, cluster: int) -> str | None:
        """The one shaft threaded through holes of ``cluster``, when that is all that positions
        it along the axis (and the shaft is at least as long as the cluster); else None."""
        constraints = [e for e in self.slides if cluster in self._between(e)]
        outside = [e for e in constraints if len(set(self._between(e))) == 2]
        shafts = {e.part.name for e in outside}
        if len(shafts) != 1 or any(self.cluster_of[e.part.name] == cluster for e in outside):
            return None
        shaft = shafts.pop()
        if len(self.neighbours[cluster]) != 1:
            return None
        return shaft if self.extents[shaft][self.axis] >= self._width(cluster) - 1e-9 else None

    def _threaded(self) -> dict[int, str]:
        candidates = {c: s for c in self.neighbours if (s := self._shaft_of(c)) is not None}
        by_shaft: dict[str, list[int]] = {}
        for cluster, shaft in candidates.items():
            by_shaft.setdefault(shaft, []).append(cluster)
        for shaft, clusters in by_shaft.items():
            home = self.cluster_of[shaft]
            if self.neighbours[home] <= set(clusters):  # the shaft goes through nothing else
                del candidates[min(clusters, key=self.key.__getitem__)]
        return candidates

    def _place_core(self) -> None:
        core = [c for c in range(len(self.clusters)) if c not in self.threaded]
        for start in sorted(core, key=self.key.__getitem__):
            if start in self.place:
                continue
            component = self._component(start, core)
            reference = min(component, key=self.key.__getitem__)
            self.place[reference] = 0.0
            self.pending: list[tuple[_Edge, float, Failure, _Edge]] = []
            layer = self._next_layer([reference], component)
            while layer:
                for cluster in layer:  # each from the layers before it only
                    self._place_in_range(cluster)
                layer = self._next_layer(layer, component)
            if self.pending or self._violated(component):
                # The layered choice is greedy: when it leaves a constraint unmet, look for any
                # position that meets them all before reporting a failure.
                solution = self._feasible(component, reference)
                if solution is not None:
                    self.place.update(solution)
                    continue
            for edge, missing, failure, other in self.pending:
                self.problems.add(edge, missing, failure)
                self.explained |= {id(edge), id(other)}

    def _core_edges(self, component: set[int]) -> list[tuple[_Edge, int, int]]:
        edges = []
        for edge in self.slides:
            first, second = self._between(edge)
            if first != second and first in component and second in component:
                edges.append((edge, first, second))
        return edges

    def _violated(self, component: set[int]) -> bool:
        for edge, _, _ in self._core_edges(component):
            first, second = edge.names
            gap = abs(self.position(first) - self.position(second)) - edge.slack
            if gap > self.tolerance:
                return True
        return False

    def _feasible(self, component: set[int], reference: int) -> dict[int, float] | None:
        """Positions of ``component``'s clusters meeting every sliding constraint among them
        (Bellman-Ford on the difference constraints), or None when none exist."""
        arcs: list[tuple[int, int, float]] = []  # X[to] <= X[frm] + weight
        for edge, first, second in self._core_edges(component):
            part, host = edge.names
            base = self.offset_in[host] - self.offset_in[part]  # X_first - X_second, centred
            low, high = base - edge.slack, base + edge.slack
            arcs.append((second, first, high))
            arcs.append((first, second, -low))
        distance = dict.fromkeys(component, 0.0)
        for _ in range(len(component)):
            changed = False
            for frm, to, weight in arcs:
                if distance[frm] + weight < distance[to] - 1e-9:  # float noise is no cycle
                    distance[to] = distance[frm] + weight
                    changed = True
            if not changed:
                shift = distance[reference]
                return {cluster: value - shift for cluster, value in distance.items()}
        return None

    def _component(self, start: int, core: list[int]) -> set[int]:
        allowed = set(core)
        found, queue = {start}, deque([start])
        while queue:
            for other in self.neighbours[queue.popleft()]:
                if other in allowed and other not in found:
                    found.add(other)
                    queue.append(other)
        return found

    def _next_layer(self, layer: list[int], component: set[int]) -> list[int]:
        following = {
            n for c in layer for n in self.neighbours[c] if n in component and n not in self.place
        }
        return sorted(following, key=self.key.__getitem__)

    def _width(self, cluster: int) -> float:
        low, high = self._extent_in(cluster)
        return high - low

    def _extent_in(self, cluster: int) -> tuple[float, float]:
        members = self.clusters[cluster]
        low = min(self.offset_in[n] - self.extents[n][self.axis] / 2 for n in members)
        high = max(self.offset_in[n] + self.extents[n][self.axis] / 2 for n in members)
        return low, high

    def _place_in_range(self, cluster: int) -> None:
        low, high = -math.inf, math.inf
        low_edge = high_edge = None
        for edge in self.slides:
            first, second = self._between(edge)
            if cluster not in (first, second) or first == second:
                continue
            other = second if first == cluster else first
            if other not in self.place:
                continue
            # P - Q in [-slack, slack], written for this cluster's frame position
            mine, theirs = edge.names if first == cluster else edge.names[::-1]
            base = self.position(theirs) - self.offset_in[mine]
            lo, hi = base - edge.slack, base + edge.slack
            if lo > low:
                low, low_edge = lo, edge
            if hi < high:
                high, high_edge = hi, edge
        if low > high + self.tolerance:
            assert low_edge is not None and high_edge is not None
            missing = low - high
            failure = _slide_failure(high_edge, self.axis, missing, other=low_edge)
            self.pending.append((high_edge, missing, failure, low_edge))
        self.place[cluster] = (low + high) / 2

    def thread(self, centers: dict[str, list[float]]) -> None:
        """Place the threaded clusters (``centers`` holds every part's position on all axes)."""
        by_shaft: dict[str, list[int]] = {}
        for cluster, shaft in self.threaded.items():
            by_shaft.setdefault(shaft, []).append(cluster)
        for shaft in sorted(by_shaft):
            clusters = sorted(by_shaft[shaft], key=lambda c: min(self.clusters[c]))
            self._thread(shaft, clusters, centers)

    def _on_line(self, shaft: str, name: str, centers: dict[str, list[float]]) -> bool:
        """Whether ``name`` overlaps ``shaft``'s cross-section (both other axes)."""
        for i in range(3):
            if i == self.axis:
                continue
            reach = (self.extents[shaft][i] + self.extents[name][i]) / 2
            if abs(centers[shaft][i] - centers[name][i]) >= reach - 1e-9:
                return False
        return True

    def _thread(self, shaft: str, clusters: list[int], centers: dict[str, list[float]]) -> None:
        start, end = self.span(shaft)
        mine = {name for c in clusters for name in self.clusters[c]}
        obstacles = sorted(
            self.span(name)
            for name in self.cluster_of
            if name != shaft
            and name not in mine
            and self.cluster_of[name] not in self.threaded
            and self._on_line(shaft, name, centers)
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
                    self._center_at(cluster, low + (k + 0.5) * size)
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
            low, high = self._extent_in(cluster)
            side = ends[index % len(ends)] if ends else 0
            if side > 0:  # flush to the + end, then inwards
                self.place[cluster] = top - high
                top -= high - low
            elif side < 0:
                self.place[cluster] = bottom - low
                bottom += high - low
            else:  # the whole shaft is covered: centred (the collision check says the rest)
                self._center_at(cluster, (start + end) / 2)

    def _center_at(self, cluster: int, center: float) -> None:
        low, high = self._extent_in(cluster)
        self.place[cluster] = center - (low + high) / 2

    def check_slides(self) -> None:
        """Every sliding constraint, once every part is placed."""
        for edge in self.slides:
            if id(edge) in self.explained:
                continue
            first, second = edge.names
            beyond = abs(self.position(first) - self.position(second)) - edge.slack
            if beyond > self.tolerance:
                self.problems.add(edge, beyond, _slide_failure(edge, self.axis, beyond))


def _slide_failure(edge: _Edge, axis: int, missing: float, other: _Edge | None = None) -> Failure:
    """A part in a FULL hole that cannot pass through it (or stay in it), along ``axis``;
    ``other`` is the constraint it conflicts with, when one does."""
    part, connection = edge.part, edge.connection
    where = f"part '{part.name}' > connection to '{connection.to_part}'"
    hole = f"hole '{connection.to_modification}' of '{connection.to_part}'"
    if other is None or other is edge:
        conflict = f"'{part.name}' is not through {hole}"
    elif other.connection.contact_type is ContactType.INSERTED:
        conflict = (
            f"no position along {AXES[axis]} lets '{part.name}' pass through {hole} while "
            f"'{other.part.name}' passes through hole '{other.connection.to_modification}' of "
            f"'{other.connection.to_part}'"
        )
    else:
        conflict = (
            f"no position along {AXES[axis]} lets '{part.name}' pass through {hole} while "
            f"'{other.part.name}' keeps its Surface contact with '{other.connection.to_part}'"
        )
    return Failure(
        code="position.inconsistent_cycle",
        message=(
            f"{where}: {conflict}: {missing:.2f} mm are missing along {AXES[axis]}. A part in a "
            f"FULL (through) hole may slide along the hole but must pass through all of it (or "
            f"stay inside it when shorter): use a longer shaft, move the holed parts "
            f"{missing:.2f} mm closer together, or change the other connections."
        ),
        location=where,
        details={
            "part": part.name,
            "to_part": connection.to_part,
            "axis": AXES[axis],
            "disagreement_mm": round(missing, 6),
            "missing_mm": round(missing, 6),
        },
    )


def _cycle_failure(edge: _Edge, axis: int, error: float) -> Failure:
    part, connection = edge.part, edge.connection
    where = f"part '{part.name}' > connection to '{connection.to_part}'"
    how = (
        f"{connection.contact_type.value} on face {connection.to_face.value}"
        if connection.to_face is not None
        else f"Inserted in hole '{connection.to_modification}'"
    )
    return Failure(
        code="position.inconsistent_cycle",
        message=(
            f"{where} ({how}) contradicts the positions the other connections give: along "
            f"{AXES[axis]} the two parts would have to be {abs(error):.2f} mm further "
            f"{'apart' if error > 0 else 'together'} than the rest of the craft allows. Change the "
            f"sizes, faces or alignments so that every chain of connections between them agrees, "
            f"or remove one of the connections."
        ),
        location=where,
        details={
            "part": part.name,
            "to_part": connection.to_part,
            "axis": AXES[axis],
            "disagreement_mm": round(error, 6),
        },
    )


def _build(
    plan: CraftPlan,
    scene: Scene,
    extents: dict[str, Vec3],
    holes: dict[tuple[str, str], _Hole],
    centers: dict[str, list[float]],
    settings: PlacementSettings,
) -> Assembly:
    """Posed parts in world coordinates: groups side by side along +Y, on the ground, centred."""
    groups = connected_groups(plan.names, [(p.name, c.to_part) for p, c in plan.edges()])
    shift: dict[str, tuple[float, float, float]] = {}
    cursor_y = 0.0  # the left (+Y) edge of the groups placed so far
    for index, group in enumerate(groups):
        low = [min(centers[n][i] - extents[n][i] / 2 for n in group) for i in range(3)]
        high = [max(centers[n][i] + extents[n][i] / 2 for n in group) for i in range(3)]
        dy = -(low[1] + high[1]) / 2 if index == 0 else cursor_y + settings.group_gap_mm - low[1]
        cursor_y = high[1] + dy
        for name in group:
            shift[name] = (-(low[0] + high[0]) / 2, dy, -low[2])
    posed = []
    for part in plan:
        center = [centers[part.name][i] + shift[part.name][i] for i in range(3)]
        cuts = tuple(
            HoleCut(
                name=hole.modification.name,
                axis=hole.modification.axis,
                full=hole.modification.full,
                entry_face=hole.modification.entry_face,
                center_mm=_vec(center[i] + hole.offset[i] for i in range(3)),
                length_mm=hole.length,
                diameter_mm=hole.diameter,
                section_mm=hole.section,
                inserted_part=hole.inserted,
            )
            for (host, _), hole in holes.items()
            if host == part.name
        )
        obj = scene[part.available_obj]
        posed.append(
            PosedPart(
                name=part.name,
                object_name=obj.name,
                shape="cuboid" if isinstance(obj, CuboidObject) else "cylinder",
                center_mm=_vec(center),
                extents_mm=extents[part.name],
                axis=_cylinder_axis(part),
                holes=cuts,
                exec_function=part.exec_function,
            )
        )
    connections = tuple(
        AssemblyConnection(
            part=part.name,
            to_part=connection.to_part,
            contact_type=connection.contact_type,
            fixed=connection.fixed,
            to_face=connection.to_face,
            to_modification=connection.to_modification,
        )
        for part, connection in plan.edges()
    )
    return Assembly(
        parts=tuple(posed),
        connections=connections,
        scene=scene.name,
        hole_clearance_mm=settings.hole_clearance_mm,
    )


def _vec(values: Iterable[float]) -> Vec3:
    """A position rounded to 1e-9 mm (no float noise, no -0.0)."""
    x, y, z = (round(value, 9) + 0.0 for value in values)
    return (x, y, z)
