"""v1 without false rejections caused by our implementation (issue 18, item 2).

A. ``hit.v1`` chooses its strike point on the hit part's real bottom face: a vertical
cylinder's disc, a horizontal cylinder's lowest line (not the corners of its bounding box, which
lie on its curved side). Cuboids keep exactly the strike point of before, so the templates keep
their verdicts and measurements: checked against a frozen copy of the old function below.

B. ``support.v1`` names a failure by what happened: a loaded part that tilted more than
``max_tilt_deg`` makes the failure ``physics.support.tipped`` (it was the shared
``physics.ground_contact``, "sagged, tipped or fell apart"); the verdicts stay as they were.
"""

from __future__ import annotations

import itertools
import json
import math
from typing import Any

import pytest
from parts import box, rod

import prompt2craft as p2c
from prompt2craft.model.assembly import Assembly, AssemblyConnection, HoleCut, PosedPart, Vec3
from prompt2craft.model.plan import ContactType, Face
from prompt2craft.stages.physics.functions import hit
from prompt2craft.stages.physics.stage import run_function_test

CATEGORIES = sorted(p2c.categories.names())


def planned(parts: list[dict[str, Any]]) -> Assembly:
    plan = p2c.parse_plan(json.dumps(parts))
    assert plan.ok, plan.report
    position = p2c.check_position(plan.plan)
    assert position.ok, position.report
    assert position.assembly is not None
    return position.assembly


def template(name: str) -> Assembly:
    return planned(json.loads(p2c.get_category(name).template_json()))


# ------------------------------------------------------------------ the old strike point, frozen


def old_strike_point(part: PosedPart, parts: tuple[PosedPart, ...]) -> tuple[float, float, float]:
    """``hit._strike_point`` before issue 18 (a 20 x 20 grid over the bounding box footprint),
    copied verbatim: the reference for cuboids."""
    low, high = part.min_mm, part.max_mm
    bottom = low[2]
    obstacles = [
        (other.min_mm, other.max_mm)
        for other in parts
        if other.name != part.name and other.max_mm[2] <= bottom + 1e-6
    ]
    obstacles += [
        (hole_low, hole_high)
        for hole in part.holes
        if hole.axis == 2 and (hole.full or hole.entry_face is Face.BOTTOM)
        for hole_low, hole_high in [_old_box(hole)]
    ]
    best = ((low[0] + high[0]) / 2, (low[1] + high[1]) / 2, 0.0)
    steps = 20
    for i, j in itertools.product(range(1, steps), repeat=2):
        x = low[0] + (high[0] - low[0]) * i / steps
        y = low[1] + (high[1] - low[1]) * j / steps
        edge = min(x - low[0], high[0] - x, y - low[1], high[1] - y)
        room = min([edge, *(_old_distance(x, y, lo, hi) for lo, hi in obstacles)])
        if room > best[2] + 1e-9:
            best = (x, y, room)
    return best


def _old_box(hole: HoleCut) -> tuple[Vec3, Vec3]:
    (x, y, z), (ex, ey, ez) = hole.center_mm, hole.extents_mm
    return (x - ex / 2, y - ey / 2, z - ez / 2), (x + ex / 2, y + ey / 2, z + ez / 2)


def _old_distance(x: float, y: float, low: Vec3, high: Vec3) -> float:
    dx = max(low[0] - x, 0.0, x - high[0])
    dy = max(low[1] - y, 0.0, y - high[1])
    return math.hypot(dx, dy)


# ------------------------------------------------------------------ A: cuboids unchanged


def cuboid_crafts() -> list[tuple[str, Assembly]]:
    """Every template, and a hammer with a holed head over a plate (holes on the bottom)."""
    crafts = [(name, template(name)) for name in CATEGORIES]
    hole = HoleCut(name="Hole_1", axis=2, full=True, entry_face=Face.TOP, center_mm=(20, 0, 215),
                   length_mm=30, diameter_mm=12, inserted_part="Pin_1")  # fmt: skip
    head = box("Head_1", (0, 0, 215), (100, 30, 30), holes=(hole,))
    plate = box("Plate_1", (-30, 5, 195), (30, 40, 10))
    crafts.append(("holed", Assembly(parts=(head, plate), connections=())))
    return crafts


@pytest.mark.parametrize(("name", "craft"), cuboid_crafts(), ids=lambda v: str(v)[:12])
def test_cuboid_strike_points_are_unchanged(name: str, craft: Assembly) -> None:
    cuboids = [part for part in craft if part.shape == "cuboid"]
    assert cuboids
    for part in cuboids:
        assert hit._strike_point(part, craft.parts) == old_strike_point(part, craft.parts), (
            name,
            part.name,
        )


WHEELED = ["bus", "scooter", "skateboard", "truck"]


@pytest.mark.parametrize("name", WHEELED)
def test_a_wheel_is_struck_on_its_lowest_line(name: str) -> None:
    craft = template(name)
    wheels = [part for part in craft if part.exec_function]
    assert wheels and all(part.shape == "cylinder" and part.axis != 2 for part in wheels)
    for wheel in wheels:
        x, y, room = hit._strike_point(wheel, craft.parts)
        across = 1 - wheel.axis  # the horizontal coordinate across the wheel's axle
        assert (x, y)[across] == pytest.approx(wheel.center_mm[across], abs=1e-6), wheel.name
        assert room > 0
        old = old_strike_point(wheel, craft.parts)
        assert old[across] != pytest.approx(wheel.center_mm[across], abs=1e-6)  # the old corner


HIT_BY_CUBOIDS = [n for n in CATEGORIES if all(p.shape == "cuboid" for p in template(n) if
                                               p.exec_function)]  # fmt: skip


@pytest.mark.parametrize("name", HIT_BY_CUBOIDS)
def test_templates_hit_by_cuboids_keep_their_hit_v1_result(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The whole hit.v1 result (codes, messages, every measurement) with the new strike point
    equals the result with the frozen old one."""
    craft = template(name)
    new = run_function_test("hit.v1", craft).report
    monkeypatch.setattr(hit, "_strike_point", old_strike_point)
    old = run_function_test("hit.v1", craft).report
    assert new.codes == old.codes
    assert [f.message for f in new.failures] == [f.message for f in old.failures]
    assert new.measurements == old.measurements


# hit.v1 on the templates without a round part below (recorded before issue 18): the same
# verdicts. The wheeled templates are struck on a wheel's lowest line now (their strike points
# are checked above); whether a wheel then drives the peg depends on the MuJoCo release (the
# scooter's does with 4.2, not with 4.0), so their physics verdict is not pinned here. (The
# templates' measurements equal the old strike point's in the same run: the frozen-copy test
# above; literal measurements would pin one MuJoCo release.)
HIT_V1_BEFORE = {
    "bookshelf": ["physics.hit.missed"], "chair": [], "hammer": [], "table": [],
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(HIT_V1_BEFORE))
def test_every_flat_bottomed_template_keeps_its_hit_v1_verdict(name: str) -> None:
    assert run_function_test("hit.v1", template(name)).report.codes == HIT_V1_BEFORE[name]


@pytest.mark.parametrize("name", CATEGORIES)
def test_every_template_passes_its_own_v1_test_as_before(name: str) -> None:
    result = run_function_test(p2c.get_category(name).function, template(name))
    assert result.ok, result.report


# ------------------------------------------------------------------ A: mallets with round heads


def mallet(head: str, orientation: str, *, face: str = "BOTTOM", align_x: str = "CENTER",
           align_y: str = "CENTER") -> list[dict[str, Any]]:  # fmt: skip
    """A head (flagged) and a rod_d20_l200 handle; ``to_face`` BOTTOM puts the handle on the
    head's top (its underside is free), TOP puts the head on the handle."""
    return [
        {"Name": "Head_1", "Available_obj": head, "Orientation": orientation,
         "Modifications": [], "Connections": [], "exec_function": True},
        {"Name": "Handle_1", "Available_obj": "rod_d20_l200", "Orientation": "TOP_BOTTOM",
         "Modifications": [], "exec_function": False,
         "Connections": [{"to_part": "Head_1", "contact_type": "Surface", "type": "FIXED",
                          "to_face": face, "align_x": align_x, "align_y": align_y}]},
    ]  # fmt: skip


# Each failed physics.hit.peg_fell before issue 18: the strike point was a corner of the
# bounding box, on the curved side (a disc on edge) or outside the disc.
FIXED_BY_THE_STRIKE_POINT = {
    "disc80 on edge (X), handle on top": mallet("disc_d80_l20", "FRONT_BACK"),
    "disc80 on edge (X), handle off-centre": mallet("disc_d80_l20", "FRONT_BACK", align_x="FRONT"),
    "disc80 on edge (Y), handle on top": mallet("disc_d80_l20", "LEFT_RIGHT"),
    "disc80 on edge (Y), handle off-centre": mallet("disc_d80_l20", "LEFT_RIGHT", align_y="LEFT"),
    "disc50 on edge (X), handle on top": mallet("disc_d50_l20", "FRONT_BACK"),
    "disc50 on edge (Y), handle on top": mallet("disc_d50_l20", "LEFT_RIGHT"),
    "drum along X on the handle": mallet("drum_d100_l100", "FRONT_BACK", face="TOP"),
    "drum along Y on the handle": mallet("drum_d100_l100", "LEFT_RIGHT", face="TOP"),
}


def on_lowest_line(part: PosedPart, x: float, y: float) -> bool:
    across = 1 - (part.axis or 0)
    return abs((x, y)[across] - part.center_mm[across]) < 1e-9


@pytest.mark.parametrize("name", sorted(FIXED_BY_THE_STRIKE_POINT))
def test_round_heads_struck_on_their_lowest_line_drive_the_peg(name: str) -> None:
    craft = planned(FIXED_BY_THE_STRIKE_POINT[name])
    head = craft.part("Head_1")
    assert head.shape == "cylinder" and head.axis in (0, 1)
    x, y, room = hit._strike_point(head, craft.parts)
    old_x, old_y, _ = old_strike_point(head, craft.parts)
    assert on_lowest_line(head, x, y) and room > 0
    assert not on_lowest_line(head, old_x, old_y)  # the cause of the old peg_fell
    result = run_function_test("hit.v1", craft)
    assert result.ok, result.report
    assert result.measurements["first_contact"] == "Head_1"


def test_the_disc_on_edge_mallet_of_the_issue_passes_the_judge() -> None:
    judged = p2c.judge(json.dumps(mallet("disc_d80_l20", "LEFT_RIGHT")), category="hammer")
    assert judged.ok, judged


def test_a_vertical_cylinder_is_struck_inside_its_disc() -> None:
    """A disc lying flat on a handle: the old corners of its bounding box lie outside it."""
    craft = planned(mallet("disc_d80_l20", "TOP_BOTTOM", face="TOP"))
    head = craft.part("Head_1")
    x, y, room = hit._strike_point(head, craft.parts)
    old_x, old_y, _ = old_strike_point(head, craft.parts)
    assert math.hypot(x, y) + room <= 40.0 + 1e-9  # the peg's room lies inside the disc
    assert math.hypot(old_x, old_y) > math.hypot(x, y)
    assert run_function_test("hit.v1", craft).ok


def test_a_disc_on_edge_sitting_on_its_handle_still_fails() -> None:
    """Its whole lowest line rests on the handle: only its curved side can reach a peg first
    (the old choice, kept as the fallback), and that knocks the peg off. The craft's failure."""
    craft = planned(mallet("disc_d80_l20", "FRONT_BACK", face="TOP"))
    head = craft.part("Head_1")
    assert hit._strike_point(head, craft.parts) == old_strike_point(head, craft.parts)
    assert run_function_test("hit.v1", craft).report.codes == ["physics.hit.peg_fell"]


def test_a_round_head_with_a_free_strip_of_its_lowest_line_drives_the_peg() -> None:
    """A rod head along X with a bar under it leaving 3.5 mm of its lowest line free: it used to
    be struck on its curved side, away from the bar (physics.hit.peg_fell)."""
    head = rod("Head_1", (0, 0, 215), 30, 100, 0).model_copy(update={"exec_function": True})
    bar = box("Bar_1", (0, -11, 195), (100, 15, 10))
    handle = box("Handle_1", (0, -11, 95), (20, 15, 190))
    joints = (
        AssemblyConnection(part="Bar_1", to_part="Head_1", contact_type=ContactType.SURFACE,
                           fixed=True),
        AssemblyConnection(part="Handle_1", to_part="Bar_1", contact_type=ContactType.SURFACE,
                           fixed=True),
    )  # fmt: skip
    craft = Assembly(parts=(head, bar, handle), connections=joints)
    _, y, room = hit._strike_point(head, craft.parts)
    assert y == 0.0 and room == pytest.approx(3.5)
    assert run_function_test("hit.v1", craft).ok


# ------------------------------------------------------------------ B: support.v1 names tipping


def pole_table(align_x: str) -> list[dict[str, Any]]:
    """A 250 x 250 top on one thin pole (d10, 250 mm) at ``align_x`` of its underside."""
    return [
        {"Name": "Tabletop_1", "Available_obj": "panel_250x250x10", "Orientation": [250, 250, 10],
         "Modifications": [], "Connections": [], "exec_function": True},
        {"Name": "Pole_1", "Available_obj": "rod_d10_l250", "Orientation": "TOP_BOTTOM",
         "Modifications": [], "exec_function": False,
         "Connections": [{"to_part": "Tabletop_1", "contact_type": "Surface", "type": "FIXED",
                          "to_face": "TOP", "align_x": align_x, "align_y": "CENTER"}]},
    ]  # fmt: skip


def test_a_table_tipping_off_its_thin_pole_is_reported_as_tipped() -> None:
    """It failed before as well, as the shared physics.ground_contact ("sagged, tipped or fell
    apart"); now the code says what happened."""
    result = run_function_test("support.v1", planned(pole_table("FRONT")))
    assert not result.ok
    assert result.report.codes == ["physics.support.tipped"]
    details = result.report.failures[0].details
    assert details["shared_code"] == "physics.ground_contact"
    assert details["tipped_part"] == "Tabletop_1" and details["tilt_deg"] > 10.0
    assert "tipped" in result.report.failures[0].message


def test_the_same_table_with_its_pole_centred_still_passes() -> None:
    assert run_function_test("support.v1", planned(pole_table("CENTER"))).ok


def test_a_plank_that_falls_without_turning_still_moved() -> None:
    """Falling 1.5 mm flat onto its base is moving, not tipping."""
    base = box("Base_1", (0, 0, 50), (100, 100, 100))
    plank = box("Plank_1", (0, 0, 106.5), (100, 60, 10)).model_copy(update={"exec_function": True})
    joint = AssemblyConnection(part="Plank_1", to_part="Base_1", contact_type=ContactType.SURFACE,
                               fixed=False)  # fmt: skip
    craft = Assembly(parts=(base, plank), connections=(joint,))
    assert run_function_test("support.v1", craft).report.codes == ["physics.support.moved"]
