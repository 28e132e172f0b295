"""Convex decomposition of holed parts: convex, disjoint pieces whose union is the holed part."""

from __future__ import annotations

import math

import numpy as np
import pytest
from manifold3d import Manifold, OpType
from parts import cut_hole
from scipy.spatial import ConvexHull

from prompt2craft.model.assembly import HoleCut, PosedPart
from prompt2craft.model.category import get_category
from prompt2craft.model.plan import Face
from prompt2craft.stages.physics.decompose import convex_pieces, decomposable
from prompt2craft.stages.position.manifold_kernel import ManifoldKernel
from prompt2craft.stages.position.placement import place

SEGMENTS = 24
TEMPLATE_PARTS = {
    "bus": ["Body_1"],
    "truck": ["Chassis_1"],
    "skateboard": ["Support_1", "Support_2"],
    "hammer": ["Head_1"],
    "scooter": ["Wheel_1", "Wheel_2"],
}


def _hand_made() -> dict[str, PosedPart]:
    rect_half = PosedPart(  # a 12 x 8 rectangular blind hole from the top, 15 deep
        name="RectHalf",
        object_name="block",
        shape="cuboid",
        center_mm=(0.0, 0.0, 15.0),
        extents_mm=(60.0, 40.0, 30.0),
        holes=(
            cut_hole(2, (5.0, -4.0, 22.5), 15.0, full=False, entry=Face.TOP, section_mm=(12, 8)),
        ),
    )
    two_axes = PosedPart(  # a through hole along X and a blind hole along Z, apart
        name="TwoAxes",
        object_name="block",
        shape="cuboid",
        center_mm=(0.0, 0.0, 20.0),
        extents_mm=(100.0, 60.0, 40.0),
        holes=(
            cut_hole(0, (0.0, 15.0, 30.0), 100.0, diameter_mm=8.0),
            cut_hole(2, (-25.0, -15.0, 10.0), 20.0, full=False, diameter_mm=10.0),
        ),
    )
    offset_cube = PosedPart(  # a through hole along Y at FRONT (+e/4) and HIGH (+e/4)
        name="OffsetCube",
        object_name="cube",
        shape="cuboid",
        center_mm=(0.0, 0.0, 20.0),
        extents_mm=(40.0, 40.0, 40.0),
        holes=(cut_hole(1, (10.0, 0.0, 30.0), 40.0, diameter_mm=11.0),),
    )
    disc = PosedPart(  # an off-centre (FRONT) hole along the disc's own axis
        name="OffCentreDisc",
        object_name="disc",
        shape="cylinder",
        center_mm=(0.0, 0.0, 25.0),
        extents_mm=(50.0, 20.0, 50.0),
        axis=1,
        holes=(cut_hole(1, (12.5, 0.0, 25.0), 20.0, diameter_mm=11.0),),
    )
    half_rod = PosedPart(  # a blind hole along a rod's own X axis (phase differs on X)
        name="HalfRodX",
        object_name="rod",
        shape="cylinder",
        center_mm=(0.0, 0.0, 15.0),
        extents_mm=(60.0, 30.0, 30.0),
        axis=0,
        holes=(cut_hole(0, (15.0, 0.0, 15.0), 30.0, full=False, entry=Face.FRONT, diameter_mm=9),),
    )
    return {part.name: part for part in (rect_half, two_axes, offset_cube, disc, half_rod)}


def _cases() -> list[tuple[str, PosedPart, float]]:
    cases = []
    for category, names in TEMPLATE_PARTS.items():
        assembly = place(get_category(category).template).assembly
        for name in names:
            cases.append((f"{category}-{name}", assembly.part(name), assembly.hole_clearance_mm))
    cases += [(name, part, 0.5) for name, part in _hand_made().items()]
    return cases


CASES = _cases()
IDS = [case[0] for case in CASES]


@pytest.fixture(scope="module")
def decomposed() -> dict[str, tuple[PosedPart, list[np.ndarray], list[ConvexHull]]]:
    result = {}
    for case_id, part, _ in CASES:
        pieces = convex_pieces(part, segments=SEGMENTS)
        result[case_id] = (part, pieces, [ConvexHull(piece) for piece in pieces])
    return result


def _inside_count(hulls: list[ConvexHull], points: np.ndarray, margin: float) -> np.ndarray:
    """Per point, the number of hulls it is inside (within ``margin`` mm of their faces)."""
    count = np.zeros(len(points), dtype=int)
    for hull in hulls:
        signed = points @ hull.equations[:, :3].T + hull.equations[:, 3]
        count += (signed <= margin).all(axis=1)
    return count


def _hole_interval(part: PosedPart, hole: HoleCut, floor_gap: float = 0.0) -> tuple[float, float]:
    """The hole's extent along its axis in the part, a blind floor moved in by ``floor_gap``."""
    start = max(part.min_mm[hole.axis], hole.center_mm[hole.axis] - hole.length_mm / 2)
    end = min(part.max_mm[hole.axis], hole.center_mm[hole.axis] + hole.length_mm / 2)
    if not hole.full and hole.entry_face.sign > 0:
        start += floor_gap
    elif not hole.full:
        end -= floor_gap
    return start, end


def _band_volume(part: PosedPart) -> float:
    """Volume between the circumscribed and inscribed polygons of every circle (mm³).

    Any other choice of polygon (inscribed hole, another phase) differs from the kernel's
    solid by a sizeable fraction of this volume; the decomposition must match far closer.
    """
    n = SEGMENTS
    band = 0.0
    circles = [(hole.diameter_mm / 2, hole.length_mm) for hole in part.holes if hole.diameter_mm]
    if part.axis is not None:
        circles.append((part.diameter_mm / 2, part.length_mm))
    for radius, length in circles:
        band += n * radius**2 * (math.tan(math.pi / n) - math.sin(2 * math.pi / n) / 2) * length
    return band


@pytest.mark.parametrize("case_id", IDS)
def test_every_piece_is_convex_with_volume(decomposed, case_id: str) -> None:
    _, pieces, hulls = decomposed[case_id]
    for piece, hull in zip(pieces, hulls, strict=True):
        assert piece.shape[1] == 3
        assert sorted(hull.vertices) == list(range(len(piece)))  # every vertex is a corner
        assert hull.volume > 1e-6


@pytest.mark.parametrize("case_id", IDS)
def test_pieces_are_disjoint_and_their_union_is_the_holed_part(decomposed, case_id: str) -> None:
    part, pieces, hulls = decomposed[case_id]
    solids = [Manifold.hull_points(piece) for piece in pieces]
    union = Manifold.batch_boolean(solids, OpType.Add)
    volume_sum = sum(solid.volume() for solid in solids)
    assert sum(hull.volume for hull in hulls) == pytest.approx(volume_sum, rel=1e-9)
    assert volume_sum == pytest.approx(union.volume(), rel=1e-6)  # no overlaps

    truth = ManifoldKernel(circular_segments=SEGMENTS).part_solid(part)
    # Same polygons as the kernel: only rounding differs, far below the polygon band.
    tolerance = max(1e-3 * _band_volume(part), 1e-9 * truth.volume())
    assert abs(union.volume() - truth.volume()) <= tolerance
    assert (union - truth).volume() + (truth - union).volume() <= tolerance


@pytest.mark.parametrize("case_id", IDS)
def test_hole_is_empty_and_material_is_covered_once(decomposed, case_id: str) -> None:
    part, _, hulls = decomposed[case_id]
    rng = np.random.default_rng(7)
    low, high = np.array(part.min_mm), np.array(part.max_mm)
    points = rng.uniform(low - 2, high + 2, size=(6000, 3))
    n = SEGMENTS
    # Sure material / sure empty, away from the polygons' uncertain band around each circle.
    margin = 1e-6
    inside = ((points > low + margin) & (points < high - margin)).all(axis=1)
    outside = ((points < low - margin) | (points > high + margin)).any(axis=1)
    if part.axis is not None:
        u, v = (k for k in range(3) if k != part.axis)
        rho = np.hypot(points[:, u] - part.center_mm[u], points[:, v] - part.center_mm[v])
        radius = part.diameter_mm / 2
        outside |= rho > radius
        inside &= rho < radius * math.cos(math.pi / n) - margin
    in_hole = np.zeros(len(points), dtype=bool)
    near_hole = np.zeros(len(points), dtype=bool)
    for hole in part.holes:
        start, end = _hole_interval(part, hole)
        along = points[:, hole.axis]
        u, v = hole.cross_axes
        du = np.abs(points[:, u] - hole.center_mm[u])
        dv = np.abs(points[:, v] - hole.center_mm[v])
        if hole.diameter_mm is not None:
            radius = hole.diameter_mm / 2
            core = np.hypot(du, dv) < radius - margin
            reach = np.hypot(du, dv) <= radius / math.cos(math.pi / n) + margin
        else:
            half_u, half_v = hole.section_mm[0] / 2, hole.section_mm[1] / 2
            core = (du < half_u - margin) & (dv < half_v - margin)
            reach = (du <= half_u + margin) & (dv <= half_v + margin)
        in_hole |= core & (along > start + margin) & (along < end - margin)
        near_hole |= reach & (along >= start - margin) & (along <= end + margin)
    material = inside & ~near_hole
    empty = outside | in_hole
    assert material.sum() > 1000 and (in_hole & inside).sum() > 0

    count = _inside_count(hulls, points, 1e-9)
    assert (count[material] == 1).all()
    assert (count[empty] == 0).all()

    for hole in part.holes:  # the hole's axis inside the part, and beyond a blind hole's floor
        start, end = _hole_interval(part, hole, floor_gap=1e-5)
        axis_points = np.tile(np.array(hole.center_mm), (50, 1))
        axis_points[:, hole.axis] = np.linspace(start, end, 50)
        assert (_inside_count(hulls, axis_points, 1e-6) == 0).all()
        if not hole.full:
            floor = _hole_interval(part, hole)[0 if hole.entry_face.sign > 0 else 1]
            far = part.min_mm[hole.axis] if hole.entry_face.sign > 0 else part.max_mm[hole.axis]
            axis_points[:, hole.axis] = np.linspace(floor, far, 52)[1:-1]
            assert (_inside_count(hulls, axis_points, 1e-9) == 1).all()


@pytest.mark.parametrize("case_id", IDS)
@pytest.mark.parametrize("clearance", [None, 0.01])
def test_an_inserted_part_touches_no_piece(decomposed, case_id: str, clearance) -> None:
    """A peg the hole's size less the clearance (the assembly's, and 0.01 mm) fits.

    0.01 mm is less than a hole polygon inscribed in the radius would leave (r(1 − cos(π/n)) =
    0.047 mm for r = 5.5 mm, n = 24): it passes only because the polygon is circumscribed.
    """
    part, _, hulls = decomposed[case_id]
    if clearance is None:
        clearance = next(case[2] for case in CASES if case[0] == case_id)
    for hole in part.holes:  # the peg's end touches a blind hole's floor: sample the sides
        start, end = _hole_interval(part, hole, floor_gap=1e-6)
        u, v = hole.cross_axes
        along = np.linspace(start, end, 41)
        if hole.diameter_mm is not None:
            radius = hole.diameter_mm / 2 - clearance
            angles = np.linspace(0, 2 * np.pi, 360, endpoint=False)
            offsets = np.stack([radius * np.cos(angles), radius * np.sin(angles)], axis=1)
        else:
            half = np.array(hole.section_mm) / 2 - clearance
            t = np.linspace(-1, 1, 81)
            offsets = np.concatenate(
                [np.stack([s * half[0] * np.ones_like(t), t * half[1]], axis=1) for s in (-1, 1)]
                + [np.stack([t * half[0], s * half[1] * np.ones_like(t)], axis=1) for s in (-1, 1)]
            )
        points = np.tile(np.array(hole.center_mm), (len(along) * len(offsets), 1))
        points[:, hole.axis] = np.repeat(along, len(offsets))
        points[:, u] += np.tile(offsets[:, 0], len(along))
        points[:, v] += np.tile(offsets[:, 1], len(along))
        assert (_inside_count(hulls, points, 0.0) == 0).all()


@pytest.mark.parametrize("case_id", IDS)
def test_piece_count_is_near_the_minimum(decomposed, case_id: str) -> None:
    """One convex piece can touch only one edge of a convex hole: n pieces per circle at least."""
    part, pieces, _ = decomposed[case_id]
    circles = sum(hole.diameter_mm is not None for hole in part.holes)
    extra = 2 if part.axis is not None else 6 * len(part.holes)
    assert SEGMENTS * circles <= len(pieces) <= SEGMENTS * circles + extra


def test_template_piece_counts(decomposed) -> None:
    counts = {case_id: len(pieces) for case_id, (_, pieces, _) in decomposed.items()}
    assert counts["bus-Body_1"] == 53  # 2 x 24 sectors + 5 boxes
    assert counts["hammer-Head_1"] == 29  # 24 sectors + 4 boxes around + 1 above the floor
    assert counts["scooter-Wheel_1"] == 24  # 24 quadrilateral prisms of the annulus


def test_a_centred_axial_hole_gives_quadrilateral_prisms(decomposed) -> None:
    _, pieces, _ = decomposed["scooter-Wheel_1"]
    assert all(len(piece) == 8 for piece in pieces)


def test_other_segment_counts_match_the_kernel() -> None:
    part = _hand_made()["HalfRodX"].model_copy(
        update={"holes": (cut_hole(0, (0.0, 3.0, 15.0), 60.0, diameter_mm=9),)}
    )
    for segments in (9, 18, 32):
        union = Manifold.batch_boolean(
            [Manifold.hull_points(piece) for piece in convex_pieces(part, segments=segments)],
            OpType.Add,
        )
        truth = ManifoldKernel(circular_segments=segments).part_solid(part)
        assert (union - truth).volume() + (truth - union).volume() < 1e-6


def test_only_a_part_without_holes_is_refused() -> None:
    """Cross holes, several holes in a cylinder and overlapping boxes: see test_cross_holes.py."""
    plain = PosedPart(
        name="Plain", object_name="block", shape="cuboid", center_mm=(0, 0, 5), extents_mm=(10,) * 3
    )
    reason = decomposable(plain)
    assert reason is not None and "no holes" in reason and plain.name in reason
    with pytest.raises(ValueError, match="no holes"):
        convex_pieces(plain)
    across = _hand_made()["OffCentreDisc"].model_copy(
        update={"holes": (cut_hole(2, (0.0, 0.0, 25.0), 50.0, diameter_mm=5.0),)}
    )
    assert decomposable(across) is None
    for _, part, _ in CASES:
        assert decomposable(part) is None
    with pytest.raises(ValueError, match="segments"):
        convex_pieces(CASES[0][1], segments=2)
