"""Placement of parts in FULL (through) holes: they slide along the hole (docs/template-format.md).

The designs the paper's own heuristics ask for place, pass the position stage and roll: an axle
through two supports with its wheel between them (the scooter), two wheels threaded on an axle
through a body (a cart), whatever the order of parts and connections, mirrored or not.
"""

from __future__ import annotations

import json
import random
from typing import Any

import pytest

import prompt2craft as p2c
from prompt2craft.stages.position.placement import place


def surface(to: str, face: str, **align: str) -> dict[str, Any]:
    return {"to_part": to, "contact_type": "Surface", "type": "FIXED", "to_face": face, **align}


def inserted(to: str, hole: str = "Hole_1", fixed: bool = True) -> dict[str, Any]:
    joint = "FIXED" if fixed else "NON_FIXED"
    return {"to_part": to, "contact_type": "Inserted", "type": joint, "to_modification": hole}


def hole_y(x: str = "CENTER", z: str = "CENTER", name: str = "Hole_1") -> dict[str, Any]:
    return {"Name": name, "Type": "HOLE", "Align_x": x, "Align_y": "RIGHT_LEFT_FULL", "Align_z": z}


def part(
    name: str,
    obj: str,
    orientation: Any,
    connections: list[dict[str, Any]] | None = None,
    holes: list[dict[str, Any]] | None = None,
    function: bool = False,
) -> dict[str, Any]:
    return {
        "Name": name,
        "Available_obj": obj,
        "Orientation": orientation,
        "Modifications": holes or [],
        "Connections": connections or [],
        "exec_function": function,
    }


def scooter(
    axle: str = "rod_d10_l100", wheel: str = "disc_d50_l20", mirror: bool = False
) -> list[dict[str, Any]]:
    """The paper's scooter heuristic: each axle through two support plates, its wheel between."""
    left, right = ("RIGHT", "LEFT") if mirror else ("LEFT", "RIGHT")
    parts = [
        part("Deck_1", "plank_250x60x10", [250, 60, 10]),
        part("Stem_1", "rod_d20_l200", "TOP_BOTTOM",
             [surface("Deck_1", "BOTTOM", align_x="FRONT", align_y="CENTER")]),
        part("Handlebar_1", "rod_d15_l120", "LEFT_RIGHT",
             [surface("Stem_1", "BOTTOM", align_x="CENTER", align_y="CENTER")]),
    ]  # fmt: skip
    corners = [("FRONT", left), ("FRONT", right), ("BACK", left), ("BACK", right)]
    for index, (x, y) in enumerate(corners, 1):
        parts.append(
            part(f"Support_{index}", "plate_60x40x10", [40, 10, 60],
                 [surface("Deck_1", "TOP", align_x=x, align_y=y)], [hole_y(z="LOW")])
        )  # fmt: skip
    for k, (a, b) in enumerate([(1, 2), (3, 4)], 1):
        parts.append(part(f"Wheel_{k}", wheel, "LEFT_RIGHT", holes=[hole_y()], function=True))
        parts.append(
            part(f"Axle_{k}", axle, "LEFT_RIGHT",
                 [inserted(f"Support_{a}"), inserted(f"Support_{b}"),
                  inserted(f"Wheel_{k}", fixed=False)])
        )  # fmt: skip
    return parts


def cart(axle: str = "rod_d10_l250") -> list[dict[str, Any]]:
    """Two axles through a body, each with two wheels threaded on it (holes in the wheels)."""
    holes = [hole_y("FRONT", "LOW", "Hole_1"), hole_y("BACK", "LOW", "Hole_2")]
    body = part("Body_1", "block_250x100x100", [250, 100, 100], holes=holes)
    parts = [body]
    for k, hole in enumerate(["Hole_1", "Hole_2"], 1):
        first, second = f"Wheel_{2 * k - 1}", f"Wheel_{2 * k}"
        parts.append(
            part(f"Axle_{k}", axle, "LEFT_RIGHT",
                 [inserted("Body_1", hole, fixed=False), inserted(first), inserted(second)])
        )  # fmt: skip
        for wheel in (first, second):
            parts.append(part(wheel, "disc_d80_l20", "LEFT_RIGHT", holes=[hole_y()], function=True))
    return parts


def poses(parts: list[dict[str, Any]]) -> dict[str, tuple[float, float, float]]:
    plan = p2c.parse_plan(parts)
    assert plan.ok, plan.report
    result = place(plan.plan)
    assert result.ok, result.report
    assert result.assembly is not None
    return {posed.name: posed.center_mm for posed in result.assembly}


def shuffled(parts: list[dict[str, Any]], seed: int) -> list[dict[str, Any]]:
    rng = random.Random(seed)
    copied = json.loads(json.dumps(parts))
    rng.shuffle(copied)
    for item in copied:
        rng.shuffle(item["Connections"])
    return copied


def test_the_papers_scooter_places_with_each_wheel_centred_between_its_supports() -> None:
    placed = poses(scooter())
    for wheel, (a, b) in (
        ("Wheel_1", ("Support_1", "Support_2")),
        ("Wheel_2", ("Support_3", "Support_4")),
    ):
        assert placed[wheel][1] == pytest.approx((placed[a][1] + placed[b][1]) / 2)
        axle = wheel.replace("Wheel", "Axle")
        assert placed[axle][1] == pytest.approx(placed[wheel][1])  # through both, centred
        assert placed[axle][2] == placed[wheel][2] and placed[axle][0] == placed[wheel][0]


DESIGNS = {
    "scooter": scooter,
    "mirrored scooter": lambda: scooter(mirror=True),
    "cart": cart,
    "shuffled cart": lambda: shuffled(cart(), seed=3),
}


@pytest.mark.parametrize("design", sorted(DESIGNS))
def test_the_designs_pass_the_position_stage_and_roll(design: str) -> None:
    parts = DESIGNS[design]()
    verdict = p2c.judge(parts, function="rolling")
    assert verdict.ok, verdict
    turns = verdict.function_result.measurements["turns"]  # type: ignore[union-attr]
    assert min(turns.values()) >= 1.0


def test_threaded_wheels_go_flush_to_the_axle_ends_mirror_symmetric() -> None:
    placed = poses(cart())
    for axle, wheels in (("Axle_1", ("Wheel_1", "Wheel_2")), ("Axle_2", ("Wheel_3", "Wheel_4"))):
        center = placed[axle][1]
        first, second = (placed[w][1] - center for w in wheels)
        assert first == pytest.approx(125 - 10) and second == pytest.approx(-(125 - 10))
    assert placed["Body_1"][1] == pytest.approx(placed["Axle_1"][1])  # the axle centred in it


def test_two_wheels_between_two_supports_share_the_gap_without_overlapping() -> None:
    parts = scooter()
    extra = part("Wheel_9", "disc_d50_l20", "LEFT_RIGHT", holes=[hole_y()], function=True)
    parts.append(extra)
    axle = next(p for p in parts if p["Name"] == "Axle_1")
    axle["Connections"].append(inserted("Wheel_9", fixed=False))
    placed = poses(parts)
    ys = sorted(placed[w][1] for w in ("Wheel_1", "Wheel_9"))
    assert ys == pytest.approx([-10.0, 10.0])  # the 40 mm gap shared: touching, not overlapping
    assert p2c.judge(parts).stages == ["format", "position"]
    assert p2c.judge(parts).ok


@pytest.mark.parametrize("design", ["scooter", "cart"])
def test_order_of_parts_and_connections_never_changes_a_pose(design: str) -> None:
    parts = scooter() if design == "scooter" else cart()
    reference = poses(parts)
    for seed in range(6):
        assert poses(shuffled(parts, seed)) == reference


def test_a_mirrored_scooter_places_as_the_mirror_image() -> None:
    placed, mirrored = poses(scooter()), poses(scooter(mirror=True))
    for name, (x, y, z) in placed.items():
        assert mirrored[name] == pytest.approx((x, -y, z)) or name.startswith("Support")
    assert {round(mirrored[f"Support_{i}"][1], 6) for i in (1, 2)} == {25.0, -25.0}
    assert mirrored["Support_1"][1] == pytest.approx(-placed["Support_1"][1])


def test_a_shaft_too_short_to_pass_through_both_supports_fails_with_the_mm_missing() -> None:
    plan = p2c.parse_plan(scooter(axle="rod_d10_l40"))
    assert plan.ok
    result = place(plan.plan)
    assert result.assembly is None
    codes = {f.code for f in result.report.failures}
    assert codes == {"position.inconsistent_cycle"}
    failure = result.report.failures[0]
    assert failure.details["missing_mm"] == pytest.approx(20.0)  # 60 mm span, a 40 mm axle
    assert failure.details["axis"] == "Y" and "20.00 mm" in failure.message
    assert len(result.report.failures) == 2  # one per axle, not one per constraint


def test_a_threaded_wheel_also_surface_connected_keeps_the_surface_position() -> None:
    parts = scooter(wheel="disc_d30_l10")
    wheel = next(p for p in parts if p["Name"] == "Wheel_1")
    # The wheel's LEFT face on Support_1's right face, its bottom flush with the plate's bottom,
    # which puts its centre exactly on the axle (plate 60 high, hole a quarter up, disc 30).
    wheel["Connections"] = [surface("Support_1", "LEFT", align_x="CENTER", align_z="BOTTOM")]
    placed = poses(parts)
    support = placed["Support_1"][1]
    assert placed["Wheel_1"][1] == pytest.approx(support - 5 - 5)  # against the plate, not centred
    assert placed["Wheel_2"][1] == pytest.approx(0.0)  # the other, free wheel is centred
    assert p2c.check_position(p2c.parse_plan(parts).plan).ok


def test_an_inserted_part_shorter_than_its_hole_stays_inside_it() -> None:
    tube = part("Tube_1", "rod_d30_l200", "LEFT_RIGHT", holes=[hole_y()])
    pin = part(
        "Pin_1", "rod_d10_l40", "LEFT_RIGHT", [inserted("Tube_1", fixed=False)], function=True
    )
    placed = poses([tube, pin])
    assert placed["Pin_1"] == placed["Tube_1"]  # centred: the middle of where it may slide


def test_positions_are_found_when_the_layered_choice_is_not_enough() -> None:
    """Centring the long shaft T in the body leaves no room for the linked pair C-D; sliding T
    along its hole does: placement must find that position, not report a failure."""
    holes = [hole_y(name="Hole_1"), hole_y(name="Hole_2")]
    parts = [
        part("Body_1", "block_250x100x100", [250, 100, 100], holes=holes, function=True),
        part("Shaft_1", "rod_d10_l100", "LEFT_RIGHT",
             [inserted("Body_1", "Hole_1"), inserted("Collar_1")]),
        part("Shaft_2", "rod_d10_l250", "LEFT_RIGHT",
             [inserted("Body_1", "Hole_2"), inserted("Sleeve_1")]),
        part("Collar_1", "plate_60x40x10", [40, 10, 60], holes=[hole_y()],
             connections=[surface("Sleeve_1", "RIGHT", align_x="CENTER", align_z="CENTER")]),
        part("Sleeve_1", "beam_200x40x20", [40, 200, 20], holes=[hole_y()]),
    ]  # fmt: skip
    placed = poses(parts)
    body, collar, sleeve = (placed[n][1] for n in ("Body_1", "Collar_1", "Sleeve_1"))
    shaft_1, shaft_2 = placed["Shaft_1"][1], placed["Shaft_2"][1]
    assert collar - sleeve == pytest.approx(105)  # the Surface contact holds
    assert shaft_1 == pytest.approx(body)  # a 100 mm shaft in a 100 mm body cannot slide
    assert abs(collar - shaft_1) <= 45 + 1e-6  # Shaft_1 passes through Collar_1
    assert abs(sleeve - shaft_2) <= 25 + 1e-6  # Shaft_2 passes through Sleeve_1
    assert abs(shaft_2 - body) <= 75 + 1e-6  # and through the body
