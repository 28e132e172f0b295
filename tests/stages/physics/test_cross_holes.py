"""Holed layouts beyond the grid / annulus schemes: cross holes in cylinders, several holes in a
cylinder, overlapping hole boxes (``decompose._general_pieces``).

Each case is checked against the exact solid ``ManifoldKernel`` draws with the same polygons:
every piece convex, the pieces disjoint (their volumes sum to their union's) and their union the
kernel's solid (volume error in % and symmetric difference both far below the stated tolerance).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from manifold3d import Manifold, OpType
from parts import cut_hole
from scipy.spatial import ConvexHull

import prompt2craft as p2c
from prompt2craft.model.assembly import PosedPart
from prompt2craft.model.category import get_category
from prompt2craft.model.plan import CraftPlan, Face
from prompt2craft.stages.physics.decompose import convex_pieces, decomposable
from prompt2craft.stages.position.manifold_kernel import ManifoldKernel

SEGMENTS = 24
# Volume of the pieces against the kernel's exact solid, in % (measured: below 1e-12 %; the
# pieces and the kernel use the same polygons, so only rounding differs).
VOLUME_TOLERANCE_PCT = 1e-6


_ROD = {
    "name": "Rod",
    "object_name": "rod",
    "shape": "cylinder",
    "center_mm": (0.0, 0.0, 60.0),
    "extents_mm": (20.0, 20.0, 120.0),
    "axis": 2,
}
_CROSS_X = cut_hole(0, (0.0, 0.0, 40.0), 20.0, diameter_mm=10.0)
CASES = {
    "rod-one-cross-hole": PosedPart(**_ROD, holes=(_CROSS_X,)),
    "rod-two-cross-holes": PosedPart(
        **_ROD, holes=(_CROSS_X, cut_hole(1, (0.0, 0.0, 90.0), 20.0, diameter_mm=8.0))
    ),
    "rod-cross-and-axial-hole": PosedPart(
        **_ROD,
        holes=(
            _CROSS_X,
            cut_hole(2, (0.0, 0.0, 105.0), 30.0, full=False, entry=Face.TOP, diameter_mm=8.0),
        ),
    ),
    "disc-cross-hole": PosedPart(
        name="Disc",
        object_name="disc",
        shape="cylinder",
        center_mm=(0.0, 0.0, 25.0),
        extents_mm=(50.0, 20.0, 50.0),
        axis=1,
        holes=(cut_hole(2, (0.0, 0.0, 25.0), 50.0, diameter_mm=12.0),),
    ),
    "rod-blind-cross-hole-off-centre": PosedPart(
        **_ROD,
        holes=(cut_hole(1, (3.0, 5.0, 30.0), 10.0, full=False, entry=Face.LEFT, diameter_mm=6.0),),
    ),
    "rod-crossing-cross-holes": PosedPart(  # two cross holes at one height: boxes overlap
        **_ROD, holes=(_CROSS_X, cut_hole(1, (0.0, 0.0, 40.0), 20.0, diameter_mm=6.0))
    ),
    "disc-two-axial-holes": PosedPart(
        name="Disc2",
        object_name="disc",
        shape="cylinder",
        center_mm=(0.0, 0.0, 25.0),
        extents_mm=(50.0, 20.0, 50.0),
        axis=1,
        holes=(
            cut_hole(1, (12.5, 0.0, 25.0), 20.0, diameter_mm=5.0),
            cut_hole(1, (-12.5, 0.0, 25.0), 20.0, diameter_mm=5.0),
        ),
    ),
    "cuboid-overlapping-boxes": PosedPart(
        name="Block",
        object_name="block",
        shape="cuboid",
        center_mm=(0.0, 0.0, 20.0),
        extents_mm=(100.0, 60.0, 40.0),
        holes=(
            cut_hole(0, (0.0, 0.0, 20.0), 100.0, diameter_mm=8.0),
            cut_hole(2, (0.0, 2.0, 20.0), 40.0, diameter_mm=8.0),
            cut_hole(1, (30.0, 0.0, 25.0), 60.0, section_mm=(10.0, 6.0)),
        ),
    ),
}
IDS = list(CASES)


@pytest.fixture(scope="module")
def decomposed() -> dict[str, list[np.ndarray]]:
    return {case_id: convex_pieces(part, segments=SEGMENTS) for case_id, part in CASES.items()}


@pytest.mark.parametrize("case_id", IDS)
def test_layout_is_decomposable(case_id: str) -> None:
    assert decomposable(CASES[case_id], segments=SEGMENTS) is None


@pytest.mark.parametrize("case_id", IDS)
def test_every_piece_is_convex_with_volume(decomposed, case_id: str) -> None:
    for piece in decomposed[case_id]:
        hull = ConvexHull(piece)
        assert piece.shape[1] == 3
        assert sorted(hull.vertices) == list(range(len(piece)))  # every vertex is a corner
        assert hull.volume > 1e-6


@pytest.mark.parametrize("case_id", IDS)
def test_pieces_tile_the_kernels_exact_solid(decomposed, case_id: str) -> None:
    part = CASES[case_id]
    solids = [Manifold.hull_points(piece) for piece in decomposed[case_id]]
    union = Manifold.batch_boolean(solids, OpType.Add)
    volume_sum = sum(solid.volume() for solid in solids)
    truth = ManifoldKernel(circular_segments=SEGMENTS).part_solid(part)
    assert volume_sum == pytest.approx(union.volume(), rel=1e-9)  # no overlaps
    error_pct = 100 * abs(volume_sum - truth.volume()) / truth.volume()
    assert error_pct <= VOLUME_TOLERANCE_PCT
    mismatch = (union - truth).volume() + (truth - union).volume()
    assert mismatch <= VOLUME_TOLERANCE_PCT / 100 * truth.volume()


@pytest.mark.parametrize("segments", [9, 16, 32])
def test_other_segment_counts_match_the_kernel(segments: int) -> None:
    part = CASES["rod-cross-and-axial-hole"]
    pieces = convex_pieces(part, segments=segments)
    union = Manifold.batch_boolean([Manifold.hull_points(p) for p in pieces], OpType.Add)
    truth = ManifoldKernel(circular_segments=segments).part_solid(part)
    assert (union - truth).volume() + (truth - union).volume() < 1e-6 * truth.volume()


def test_a_cross_hole_gives_slabs_sides_and_sectors(decomposed) -> None:
    # 2 prisms above and below the hole's box, the 2 chord pieces beside it, 24 sectors
    assert len(decomposed["rod-one-cross-hole"]) == 28
    assert len(decomposed["rod-two-cross-holes"]) == 55  # 3 slabs + 2 x (2 sides + 24)


def test_the_hole_axis_is_empty(decomposed) -> None:
    for case_id, part in CASES.items():
        hulls = [ConvexHull(piece) for piece in decomposed[case_id]]
        for hole in part.holes:
            start = max(part.min_mm[hole.axis], hole.center_mm[hole.axis] - hole.length_mm / 2)
            end = min(part.max_mm[hole.axis], hole.center_mm[hole.axis] + hole.length_mm / 2)
            points = np.tile(np.array(hole.center_mm), (50, 1))
            points[:, hole.axis] = np.linspace(start + 1e-5, end - 1e-5, 50)
            for hull in hulls:
                signed = points @ hull.equations[:, :3].T + hull.equations[:, 3]
                assert not (signed <= 1e-6).all(axis=1).any(), case_id


def _round_leg_chair() -> CraftPlan:
    """The chair template with round legs, each with a FULL hole across it for a rung."""
    plan = json.loads(get_category("chair").template.model_dump_json())
    hole = {
        "name": "Hole_1",
        "type": "HOLE",
        "align_x": "CENTER",
        "align_y": "RIGHT_LEFT_FULL",
        "align_z": "LOW",
    }
    for part in plan:
        if part["name"].startswith("Leg_"):
            part.update(
                available_obj="rod_d15_l120", orientation="TOP_BOTTOM", modifications=[hole]
            )
    for index, legs in enumerate([("Leg_1", "Leg_2"), ("Leg_3", "Leg_4")], 1):
        inserted = [
            {
                "to_part": leg,
                "contact_type": "Inserted",
                "type": "FIXED",
                "to_modification": "Hole_1",
            }
            for leg in legs
        ]
        plan.append(
            {
                "name": f"Rung_{index}",
                "available_obj": "rod_d10_l120",
                "orientation": "RIGHT_LEFT",
                "modifications": [],
                "connections": inserted,
                "exec_function": False,
            }
        )
    return CraftPlan.model_validate(plan)


def test_an_inserted_rung_touches_no_piece() -> None:
    position = p2c.check_position(_round_leg_chair())
    assert position.ok, position.report
    assembly = position.assembly
    kernel = ManifoldKernel(circular_segments=SEGMENTS)
    for leg_name, rung_name in [("Leg_1", "Rung_1"), ("Leg_2", "Rung_1"), ("Leg_4", "Rung_2")]:
        leg = assembly.part(leg_name)
        assert leg.axis == 2 and leg.holes[0].axis == 1  # a hole across the leg's axis
        rung = kernel.part_solid(assembly.part(rung_name))
        for piece in convex_pieces(leg, segments=SEGMENTS):
            shared = Manifold.batch_boolean([Manifold.hull_points(piece), rung], OpType.Intersect)
            assert shared.volume() == 0.0


def test_a_chair_with_round_legs_and_rungs_is_simulated() -> None:
    verdict = p2c.judge(_round_leg_chair(), category="chair")
    assert "physics.model_error" not in verdict.codes
    assert verdict.stage_reached not in ("format", "position")
    assert verdict.ok, verdict.summary  # physics's verdict: the chair stands under support.v1
