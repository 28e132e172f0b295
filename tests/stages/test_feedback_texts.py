"""Feedback an LLM can act on (issue 21): for every failure code of ``docs/failure-codes.md`` that
a plan can trigger, the feedback ``Prompt.with_feedback`` sends names the parts affected, says how
to fix it (or what would pass) and quotes no other category's template parts; the doc lists every
code ``prompt2craft/`` emits (literals and f-strings), and nothing else.

Each code is triggered through the stage that emits it (the format stage, placement and the
position validators, the physics stage under the function test version that emits it), on a
small plan built from a category's template or, where no plan gives that layout (the position
validators placement never feeds it, a few physics verdicts), on a hand-made assembly. The
codes no plan can trigger (the LLM stage's, the provider errors) are listed in ``EXCLUDED`` with
the reason. Also: the re-prompt's example is in the category's own terms (a bus gets bus parts),
``position.inconsistent_cycle`` lists every connection of the loop with its millimetres, and
``generate`` exits 1 and writes ``attempts.json`` when the attempts end in any stage's failure,
``physics.model_error`` included.
"""

from __future__ import annotations

import ast
import copy
import json
import re
import sys
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from parts import box, position_context, rod
from paths import REPO
from plans import colliding, judged, stuck, template_parts

import prompt2craft as p2c
from prompt2craft.cli import main
from prompt2craft.model.assembly import Assembly, AssemblyConnection, HoleCut
from prompt2craft.model.plan import ContactType, CraftPlan, Face
from prompt2craft.model.reports import Failure, StageReport
from prompt2craft.prompt.build import build_prompt
from prompt2craft.stages.format.limits import ParseLimits
from prompt2craft.stages.format.parse import parse_plan
from prompt2craft.stages.physics.functions.base import FunctionTest, Outcome
from prompt2craft.stages.physics.simulation import Simulation
from prompt2craft.stages.position.clearance import ClearanceCheck
from prompt2craft.stages.position.contacts import ContactsCheck

sys.path.insert(0, str(Path(__file__).parent / "physics"))  # the judge corpus's probes
from judge_corpus import PROBES

DOC = REPO / "docs" / "failure-codes.md"
STRICT = tomllib.loads((REPO / "configs" / "strict.toml").read_text(encoding="utf-8"))[
    "function_versions"
]

FIX = re.compile(
    r"\b(use|output|give|change|remove|rename|set|move|write|add|insert|connect|choose|put|"
    r"keep|make|let|replace|name|pass|check|correct|lengthen|shorten|widen|lower|raise|"
    r"attach|fix|turn|spread|stand|mount)\b|"
    r"at (least|most)|\bmust (be|lie)\b",
    re.IGNORECASE,
)
"""A fix phrase: an imperative, or the bound (or form) that would pass."""

NOT_OURS: dict[str, str] = {}
"""Codes whose message still lacks a fix phrase, with the reason (``xfail(strict=True)``)."""

EXCLUDED = {
    "llm.truncated": "the backend's answer stopped at its token limit: no plan was judged",
    "llm.content_filter": "the provider withheld the answer: no plan was judged",
    **{
        code: "a provider error (an LLMError raised by the backend), never a judgement of a plan"
        for code in (
            "llm.auth",
            "llm.bad_request",
            "llm.rate_limit",
            "llm.timeout",
            "llm.deadline",
            "llm.connection",
            "llm.server",
            "llm.response_too_large",
            "llm.redirect",
            "llm.bad_response",
            "llm.error",
        )
    },
}
"""Codes of the doc that no plan can trigger, with the reason."""


def doc_codes() -> list[str]:
    """Every code in the first column of the doc's tables."""
    codes = re.findall(r"^\| `([a-z_]+\.[a-z0-9_.]+)` \|", DOC.read_text("utf-8"), re.MULTILINE)
    return list(dict.fromkeys(codes))


# ------------------------------------------------------------------------------ the triggers

Trigger = Callable[[], tuple[Any, ...]]
"""A code's trigger: the failures the real stage gives, the part names they must name and,
optionally, the category the plan was asked for (else ``category_of`` the names)."""


def fmt(answer: Any, names: list[str], **limits: int) -> tuple[list[Failure], list[str]]:
    result = parse_plan(answer, limits=ParseLimits(**limits)) if limits else parse_plan(answer)
    return list(result.failures), names


def bus() -> list[dict[str, Any]]:
    return template_parts("bus")


def edit(parts: list[dict[str, Any]], change: Callable[[list[dict[str, Any]]], Any]) -> str:
    parts = copy.deepcopy(parts)
    change(parts)
    return json.dumps(parts)


def position(parts: list[dict[str, Any]] | str) -> list[Failure]:
    plan = CraftPlan.model_validate_json(parts if isinstance(parts, str) else json.dumps(parts))
    return list(p2c.check_position(plan).report.failures)


def physics(answer: str, category: str, test: str | None = None) -> list[Failure]:
    verdict = p2c.judge(answer, category=category, function_test=test, seed=0)
    assert verdict.failed_stage == "physics", verdict.reports
    return [failure for report in verdict.reports for failure in report.failures]


def _set(path: list[Any], value: Any) -> Callable[[list[dict[str, Any]]], None]:
    def change(parts: list[dict[str, Any]]) -> None:
        node: Any = parts
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value

    return change


def _names_hole_twice(parts: list[dict[str, Any]]) -> None:
    parts[2]["Connections"][0]["to_modification"] = "Hole_1"  # Axle_2 into Axle_1's hole


def _conflicting(parts: list[dict[str, Any]]) -> None:
    parts[0]["Connections"] = [
        {"to_part": "Axle_1", "contact_type": "Surface", "type": "FIXED", "to_face": "TOP",
         "align_x": "CENTER", "align_y": "CENTER"}
    ]  # fmt: skip


def _hole_breaks_out() -> tuple[list[Failure], list[str]]:
    parts = template_parts("skateboard")
    parts[3]["Available_obj"] = "rod_d15_l120"  # a 16 mm hole LOW in a 30 mm support
    return position(parts), ["Axle_1", "Support_1"]


def _cycle() -> tuple[list[Failure], list[str]]:
    parts = template_parts("bookshelf")
    shelf = next(p for p in parts if p["Name"] == "Shelf_2")
    shelf["Available_obj"], shelf["Orientation"] = "plank_200x40x10", [40, 200, 10]
    return position(parts), ["Shelf_2", "Shelf_1", "Side_Panel_1", "Side_Panel_2"]


def _disconnected() -> tuple[list[Failure], list[str]]:
    parts = template_parts("table")
    parts[4]["Connections"] = []
    return position(parts), ["Leg_4", "Leg_1", "Tabletop_1"]


def _contact_gap() -> tuple[list[Failure], list[str]]:
    parts = [
        {"Name": "Big_1", "Available_obj": "rod_d30_l200", "Orientation": "TOP_BOTTOM",
         "exec_function": True},
        {"Name": "Small_1", "Available_obj": "rod_d20_l200", "Orientation": "TOP_BOTTOM",
         "Connections": [{"to_part": "Big_1", "contact_type": "Surface", "type": "FIXED",
                          "to_face": "LEFT", "align_x": "FRONT", "align_z": "BOTTOM"}]},
    ]  # fmt: skip
    return position(parts), ["Small_1", "Big_1"]


def _clearance() -> tuple[list[Failure], list[str]]:
    deck = box("Deck_1", (0, 0, 50), (200, 60, 10))
    wheel = rod("Wheel_1", (0, 0, 45 - 0.4 - 20), 40, 20, 1)
    context = position_context(Assembly(parts=(deck, wheel)))
    return list(ClearanceCheck(fail=True).check(context).failures), ["Deck_1", "Wheel_1"]


def _edge_only() -> tuple[list[Failure], list[str]]:
    parts = (box("A_1", (0, 0, 0)), box("B_1", (20, 20, 20)))
    connection = AssemblyConnection(
        part="B_1", to_part="A_1", contact_type=ContactType.SURFACE, fixed=True,
        to_face=Face.BOTTOM,
    )  # fmt: skip
    context = position_context(Assembly(parts=parts, connections=(connection,)))
    return list(ContactsCheck().check(context).failures), ["B_1", "A_1"]


def _outside_hole() -> tuple[list[Failure], list[str]]:
    parts = (box("Host_1", (0, 0, 0)), rod("Pin_1", (30, 0, 0), 10, 30, 2))
    connection = AssemblyConnection(
        part="Pin_1", to_part="Host_1", contact_type=ContactType.INSERTED, fixed=True,
        to_modification="Hole_1",
    )  # fmt: skip
    context = position_context(Assembly(parts=parts, connections=(connection,)))
    return list(ContactsCheck().check(context).failures), ["Pin_1", "Host_1"]


def _model_error() -> tuple[list[Failure], list[str]]:
    """The one documented rejection today: an assembly without parts (the refused hole layouts
    are checked, with every part named, in ``test_model_error_names_every_refused_part``)."""
    result = p2c.run_function_test("rolling.v1", Assembly(parts=()))
    return list(result.report.failures), []


# ------------------------------------------------------------------ physics: crafts of their own
# Each is the craft of the code's own test in tests/stages/physics (named there), judged by the
# function test version that emits the code.

CENTRED_UNDER = {"contact_type": "Surface", "type": "FIXED", "to_face": "TOP",
                 "align_x": "CENTER", "align_y": "CENTER"}  # fmt: skip


def function_failures(
    parts: list[dict[str, Any]], test: Any, names: list[str] | None = None
) -> tuple[list[Failure], list[str], str]:
    """The physics failures of a plan that passes format and position, the part names the
    message must name (``names``, else every part of the plan) and the plan's category."""
    result = judged(parts, test)
    every = [part["Name"] for part in parts]
    return list(result.report.failures), names or every, category_of(every)


def simulated(test: Any, assembly: Assembly, category: str) -> tuple[list[Failure], list[str], str]:
    """The physics failures of a hand-made assembly (a layout no plan gives)."""
    result = p2c.run_function_test(test, assembly)
    return list(result.report.failures), [part.name for part in assembly], category


def _joint(part: str, to_part: str, *, fixed: bool = True, kind: Any = None) -> Any:
    return AssemblyConnection(
        part=part, to_part=to_part, contact_type=kind or ContactType.SURFACE, fixed=fixed
    )


class _Kick(FunctionTest):
    """Kicks the tabletop with 1e15 N: the simulation diverges (test_function_tests.py)."""

    name = "kick"
    duration_s = 0.5

    def before_step(self, sim: Simulation, rng: Any) -> None:
        sim.apply_force("Tabletop_1", (1e15, 0.0, 1e15))

    def evaluate(self, sim: Simulation) -> Outcome:
        return Outcome(ok=True)


def _swerve() -> FunctionTest:
    """``rolling.v2`` with a yaw couple on the pushed part, left, right, left again
    (test_judges_v2.py)."""
    from prompt2craft.stages.physics.functions.rolling_v2 import RollingPathTest

    class Swerve(RollingPathTest):
        def before_step(self, sim: Any, rng: Any) -> None:
            super().before_step(sim, rng)
            t = sim.time_s
            turn = (
                1.0 if 0.2 <= t < 0.7 else -1.0 if 0.7 <= t < 1.7 else 1.0 if 1.7 <= t < 2.2 else 0
            )
            if turn:
                centre = sim.body_position(self.pushed)
                for side in (1.0, -1.0):
                    force = (0.0, side * turn * 200.0, 0.0)
                    sim.apply_force(self.pushed, force, (centre[0] + side, centre[1], centre[2]))

    return Swerve()


def _unstable() -> tuple[list[Failure], list[str]]:
    """A divergence names the part moving fastest when it is caught (here the kicked top) and
    what to check around it."""
    failures, _, category = function_failures(template_parts("table"), _Kick())
    return failures, ["Tabletop_1"], category


def _skid_cart() -> Assembly:
    """Two free wheels on a fixed axle under the front and a skid under the rear, off the centre
    line: it drags the cart round toward its side (test_judges_v1.py, ``skid_cart``)."""
    wheels = []
    for name, y in (("Wheel_1", 90.0), ("Wheel_2", -90.0)):
        hole = HoleCut(name="Hole_1", axis=1, full=True, entry_face=Face.LEFT,
                       center_mm=(0, y, 25), length_mm=20, diameter_mm=11,
                       inserted_part="Axle_1")  # fmt: skip
        wheels.append(rod(name, (0, y, 25), 50, 20, 1, holes=(hole,), exec_function=True))
    parts = (
        box("Chassis_1", (0, 0, 40), (160, 160, 20)),
        rod("Axle_1", (0, 0, 25), 10, 200, 1),
        *wheels,
        box("Skid_1", (-70, 56.0, 15), (20, 20, 30)),
    )
    inserted = ContactType.INSERTED
    connections = (
        _joint("Axle_1", "Chassis_1"),
        _joint("Axle_1", "Wheel_1", fixed=False, kind=inserted),
        _joint("Axle_1", "Wheel_2", fixed=False, kind=inserted),
        _joint("Skid_1", "Chassis_1"),
    )
    return Assembly(parts=parts, connections=connections)


def _across(name: str, obj: str, *connections: Any, wheel: bool = False) -> dict[str, Any]:
    return {"Name": name, "Available_obj": obj, "Orientation": "LEFT_RIGHT", "Modifications": [],
            "Connections": list(connections), "exec_function": wheel}  # fmt: skip


def _spool() -> list[dict[str, Any]]:
    """A can between two larger discs, all FIXED: it tumbles with its wheels (test_rolling_v3)."""

    def glued(face: str) -> dict[str, Any]:
        return {"to_part": "Body_1", "contact_type": "Surface", "type": "FIXED", "to_face": face,
                "align_x": "CENTER", "align_z": "CENTER"}  # fmt: skip

    return [
        _across("Body_1", "can_d60_l120"),
        _across("Wheel_1", "disc_d80_l20", glued("RIGHT"), wheel=True),
        _across("Wheel_2", "disc_d80_l20", glued("LEFT"), wheel=True),
    ]


def _skid_bus() -> list[dict[str, Any]]:
    """The bus with a skid under its body reaching the ground (test_judges_v2.py)."""
    parts = template_parts("bus")
    parts.append({"Name": "Skid_1", "Available_obj": "beam_120x15x15",
                  "Orientation": [120, 15, 15],
                  "Connections": [{"to_part": "Body_1", **CENTRED_UNDER}]})  # fmt: skip
    return parts


def _plank_dropped() -> Assembly:
    """A loose plank 1.5 mm above a block: it falls while settling (test_judges_v1.py)."""
    base = box("Base_1", (0, 0, 50), (100, 100, 100))
    plank = box("Plank_1", (0, 0, 106.5), (100, 60, 10)).model_copy(update={"exec_function": True})
    return Assembly(parts=(base, plank), connections=(_joint("Plank_1", "Base_1", fixed=False),))


def _loose_shelf() -> list[dict[str, Any]]:
    """The bookshelf with 'Shelf_2' held only by friction (NON_FIXED): it drops."""
    parts = template_parts("bookshelf")
    for connection in parts[3]["Connections"]:
        connection["type"] = "NON_FIXED"
    return parts


def _hung_board() -> list[dict[str, Any]]:
    """A board hung under a crossbar on two posts, touching neither (test_support_v3.py)."""
    bar = {"Name": "Crossbar_1", "Available_obj": "beam_150x20x20", "Orientation": [20, 150, 20],
           "Connections": [], "exec_function": False}  # fmt: skip
    posts = [
        {"Name": f"Post_{i}", "Available_obj": "beam_150x20x20", "Orientation": [20, 20, 150],
         "Connections": [{**CENTRED_UNDER, "to_part": "Crossbar_1", "align_y": side}],
         "exec_function": False}
        for i, side in ((1, "LEFT"), (2, "RIGHT"))
    ]  # fmt: skip
    board = {"Name": "Board_1", "Available_obj": "board_100x100x10", "Orientation": [100, 100, 10],
             "Connections": [{**CENTRED_UNDER, "to_part": "Crossbar_1"}],
             "exec_function": True}  # fmt: skip
    return [bar, *posts, board]


def _plate_under_head() -> list[dict[str, Any]]:
    """A flagged plate under the hammer's head: the head, covered, cannot strike; the handle
    reaches the peg first (test_judges_v1.py)."""
    parts = template_parts("hammer")
    parts[0]["Modifications"] = []
    parts[1]["Connections"] = [{"to_part": "Plate_1", **CENTRED_UNDER}]
    plate = {"Name": "Plate_1", "Available_obj": "panel_150x120x10", "Orientation": [150, 120, 10],
             "exec_function": True,
             "Connections": [{"to_part": "Head_1", **CENTRED_UNDER}]}  # fmt: skip
    return [plate, *parts]


def _round_head(offset_mm: float) -> Assembly:
    """A round head on a bar covering part of its underside: struck on its curved side
    (test_judges_v1.py: 8 mm knocks the peg off, 13 mm jams it)."""
    head = rod("Head_1", (0, 0, 215), 30, 100, 0).model_copy(update={"exec_function": True})
    bar = box("Bar_1", (0, offset_mm - 15, 195), (100, 15, 10))
    handle = box("Handle_1", (0, offset_mm - 15, 95), (20, 15, 190))
    joints = (_joint("Bar_1", "Head_1"), _joint("Handle_1", "Bar_1"))
    return Assembly(parts=(head, bar, handle), connections=joints)


def _hammer(
    *, handle: str = "rod_d20_l200", hole: str = "LOW_HIGH_HALF", fixed: str = "FIXED"
) -> list[dict[str, Any]]:
    """The hammer template's head on another handle, hole or connection type (test_hit_v3.py)."""
    parts = template_parts("hammer")
    parts[0]["Modifications"][0]["Align_z"] = hole
    parts[1]["Available_obj"] = handle
    parts[1]["Connections"][0]["type"] = fixed
    return parts


def _knob_on_stick() -> list[dict[str, Any]]:
    """A 30 mm cube on the end of an upright stick (test_hit_v3.py)."""
    return [
        {"Name": "Handle_1", "Available_obj": "stick_250x10x10", "Orientation": [10, 10, 250],
         "Connections": [], "exec_function": False},
        {"Name": "Head_1", "Available_obj": "block_30x30x30", "Orientation": [30, 30, 30],
         "Connections": [{"to_part": "Handle_1", **CENTRED_UNDER}], "exec_function": True},
    ]  # fmt: skip


def _capped_hammer() -> list[dict[str, Any]]:
    """The hammer with a tile over its striking face (test_judges_v2.py)."""
    parts = template_parts("hammer")
    parts.append({"Name": "Cap_1", "Available_obj": "tile_50x50x10", "Orientation": [10, 50, 50],
                  "Connections": [{"to_part": "Head_1", "contact_type": "Surface", "type": "FIXED",
                                   "to_face": "BACK", "align_y": "CENTER",
                                   "align_z": "CENTER"}]})  # fmt: skip
    return parts


_HEAD_ALONE = [{"Name": "Head_1", "Available_obj": "block_100x30x30", "Orientation": [100, 30, 30],
                "Connections": [], "exec_function": True}]  # fmt: skip
_BOARD = [{"Name": "Board_1", "Available_obj": "panel_250x150x15", "Orientation": [150, 250, 15],
           "Connections": [], "exec_function": True}]  # fmt: skip
_WHEELS = ["Wheel_1", "Wheel_2", "Wheel_3", "Wheel_4"]

PHYSICS_TRIGGERS: dict[str, Trigger] = {
    "physics.unstable": _unstable,
    "physics.rolling.not_enough_distance": lambda: function_failures(
        template_parts("truck"), {"type": "rolling.v1", "min_distance_m": 100.0}, _WHEELS
    ),
    "physics.rolling.veered": lambda: simulated("rolling.v1", _skid_cart(), "truck"),
    "physics.rolling.dragged": lambda: function_failures(_skid_bus(), "rolling.v2", ["Skid_1"]),
    "physics.rolling.swerved": lambda: function_failures(
        template_parts("truck"), _swerve(), _WHEELS
    ),
    "physics.rolling.tipped": lambda: function_failures(
        _spool(), {"type": "rolling.v3", "min_stance_mm": 0.0}, ["Body_1"]
    ),
    "physics.rolling.turns_with_body": lambda: function_failures(
        _spool(), {"type": "rolling.v3", "min_stance_mm": 0.0, "max_tilt_deg": 180}
    ),
    "physics.support.moved": lambda: simulated("support.v1", _plank_dropped(), "table"),
    "physics.support.slid": lambda: function_failures(
        _BOARD, {"type": "support.v2", "lateral": 1.0}
    ),
    "physics.support.gave_way": lambda: function_failures(
        _loose_shelf(), "support.v2", ["Shelf_2"]
    ),
    "physics.support.unsupported": lambda: function_failures(
        _hung_board(), "support.v3", ["Board_1"]
    ),
    "physics.hit.missed": lambda: function_failures(_plate_under_head(), "hit.v1", ["Head_1"]),
    "physics.hit.peg_fell": lambda: simulated("hit.v1", _round_head(8.0), "hammer"),
    "physics.hit.not_driven": lambda: simulated("hit.v1", _round_head(13.0), "hammer"),
    "physics.hit.no_handle": lambda: function_failures(_HEAD_ALONE, "hit.v2"),
    "physics.hit.swing_missed": lambda: function_failures(_capped_hammer(), "hit.v2"),
    "physics.hit.glancing_blow": lambda: function_failures(_hammer(hole="HIGH_LOW_FULL"), "hit.v2"),
    "physics.hit.weak_blow": lambda: function_failures(_hammer(handle="rod_d15_l120"), "hit.v2"),
    "physics.hit.no_overhang": lambda: function_failures(_knob_on_stick(), "hit.v3"),
    "physics.hit.head_slid": lambda: function_failures(
        _hammer(handle="rod_d10_l250", hole="HIGH_LOW_FULL", fixed="NON_FIXED"), "hit.v3"
    ),
}
"""Physics codes no judge-corpus probe expects, each on the craft of its own test."""


TRIGGERS: dict[str, Trigger] = {
    "format.too_large": lambda: fmt(json.dumps(bus()), [], max_bytes=100),
    "format.bad_encoding": lambda: fmt(b"[\xff]", []),
    "format.no_json": lambda: fmt("I would build a bus from a block and four discs.", []),
    "format.bad_json": lambda: fmt(json.dumps(bus()).replace('"Body_1",', '"Body_1",,', 1), []),
    "format.too_deep": lambda: fmt("[" * 40 + "]" * 40, []),
    "format.no_parts": lambda: fmt('{"object": "bus", "confidence": 0.9}', []),
    "format.too_many_parts": lambda: fmt(json.dumps(bus()), [], max_parts=3),
    "format.bad_type": lambda: fmt(edit(bus(), _set([1, "Connections"], "Body_1")), ["Axle_1"]),
    "format.bad_number": lambda: fmt(
        json.dumps(bus()).replace("[250, 80, 40]", "[NaN, 80, 40]", 1), ["Body_1"]
    ),
    "format.too_long": lambda: fmt(
        edit(bus(), _set([0, "Available_obj"], "x" * 50)), ["Body_1"], max_string_chars=40
    ),
    "format.too_many_items": lambda: fmt(json.dumps(bus()), ["Body_1"], max_list_items=1),
    "format.duplicate_field": lambda: fmt(
        json.dumps(bus()).replace('"Name": "Axle_1",', '"Name": "Axle_1", "name": "Axle_9",'),
        ["Axle_1"],
    ),
    "format.missing_field": lambda: fmt(
        edit(bus(), lambda parts: parts[1].pop("Orientation")), ["Axle_1"]
    ),
    "format.unknown_field": lambda: fmt(
        edit(bus(), _set([3, "Rotation"], [0, 0, 90])), ["Wheel_1"]
    ),
    "format.bad_enum": lambda: fmt(
        edit(bus(), _set([3, "Connections", 0, "to_face"], "UP")), ["Wheel_1"]
    ),
    "format.bad_orientation": lambda: fmt(
        edit(bus(), _set([0, "Orientation"], [250, 80, 30])), ["Body_1"]
    ),
    "format.bad_name": lambda: fmt(edit(bus(), _set([3, "Name"], "Wheel #1 (front)")), []),
    "format.bad_modification": lambda: fmt(
        edit(bus(), _set([0, "Modifications", 0, "Align_y"], "CENTER")), ["Body_1"]
    ),
    "format.bad_value": lambda: fmt([{3: "x", **bus()[0]}, *bus()[1:]], ["Body_1"]),
    "format.duplicate_name": lambda: fmt(edit(bus(), _set([4, "Name"], "Wheel_1")), ["Wheel_1"]),
    "format.dangling_reference": lambda: fmt(
        edit(bus(), _set([1, "Connections", 0, "to_part"], "Bodi_1")), ["Axle_1", "Body_1"]
    ),
    "format.self_connection": lambda: fmt(
        edit(bus(), _set([3, "Connections", 0, "to_part"], "Wheel_1")), ["Wheel_1"]
    ),
    "format.unused_hole": lambda: fmt(edit(bus(), _set([2, "Connections"], [])), ["Body_1"]),
    "format.hole_reused": lambda: fmt(edit(bus(), _names_hole_twice), ["Body_1", "Axle_1"]),
    "format.conflicting_connections": lambda: fmt(edit(bus(), _conflicting), ["Axle_1", "Body_1"]),
    "format.unknown_object": lambda: fmt(
        edit(bus(), _set([0, "Available_obj"], "block_250x80")), ["Body_1"]
    ),
    "format.no_function_part": lambda: fmt(
        edit(bus(), lambda parts: [p.update(exec_function=False) for p in parts]), ["Wheel_1"]
    ),
    "position.insert_mismatch": lambda: (
        position(edit(bus(), _set([1, "Orientation"], "FRONT_BACK"))),
        ["Axle_1", "Body_1"],
    ),
    "position.hole_breaks_out": _hole_breaks_out,
    "position.inconsistent_cycle": _cycle,
    "position.disconnected": _disconnected,
    "position.collision": lambda: (position(colliding()), ["Leg_1", "Leg_2"]),
    "position.contact_gap": _contact_gap,
    "position.clearance": _clearance,
    "position.contact_edge_only": _edge_only,
    "position.insert_outside_hole": _outside_hole,
    "physics.model_error": _model_error,
    "physics.rolling.not_enough_rotation": lambda: (
        physics(stuck(), "bus"),
        ["Wheel_1", "Wheel_2", "Wheel_3", "Wheel_4"],
    ),
    **PHYSICS_TRIGGERS,
}


FOUND_BY_PROBES = {"physics.separated": ("head_loose_in_blind_hole", "strict")}
"""Codes a judge-corpus probe gives without expecting it by code (its expectation is "fail")."""


def _probe_trigger(code: str) -> Trigger | None:
    """A judge-corpus probe whose expected verdict is ``code`` (no known gap), judged by the
    test version that expects it."""
    for probe in PROBES:
        for version in ("v1", "strict"):
            expected = getattr(probe, version)
            if FOUND_BY_PROBES.get(code) == (probe.name, version):
                expected = code
            if expected != code or (probe.known_gap and version in probe.gap_versions):
                continue
            function = p2c.get_category(probe.category).function
            test = f"{function}.v1" if version == "v1" else STRICT[function]

            def trigger(probe: Any = probe, test: str = test) -> tuple[Any, ...]:
                plan = probe.build()
                names = [part["Name"] for part in plan]
                return physics(json.dumps(plan), probe.category, test), names, probe.category

            return trigger
    return None


def trigger_of(code: str) -> Trigger | None:
    return TRIGGERS.get(code) or _probe_trigger(code)


def cases() -> list[Any]:
    params = []
    for code in doc_codes():
        if code in EXCLUDED:
            continue
        marks = []
        if code in NOT_OURS:
            marks.append(pytest.mark.xfail(strict=True, reason=NOT_OURS[code]))
        params.append(pytest.param(code, marks=marks, id=code))
    return params


def test_every_documented_code_is_triggered_or_excluded() -> None:
    codes = doc_codes()
    assert len(codes) > 80 and set(EXCLUDED) <= set(codes)
    missing = [c for c in codes if c not in EXCLUDED and trigger_of(c) is None]
    assert not missing, f"no trigger (add one to TRIGGERS or a judge-corpus probe): {missing}"


CODE_SHAPE = re.compile(r"(format|position|physics|llm)\.[a-z_<>][a-z0-9_.<>]*[a-z0-9_>]")
"""A failure code: ``<stage>.<reason>``, an f-string's ``{…}`` written ``<name>``."""

NOT_CODES = {
    "format.txt": "the format prompt's resource file (prompt/build.py)",
    "llm.v1": "the llm critic's registered name (pipeline/critics.py)",
}
"""Strings in prompt2craft/ shaped like a code that are not one, with what they are."""


def emitted_codes() -> dict[str, str]:
    """Every code-shaped string of ``prompt2craft/`` (literals, and f-strings with each ``{…}``
    as ``<name>``: ``physics.<name>.failed``), with the first file that has it."""
    found: dict[str, str] = {}
    for path in sorted((REPO / "prompt2craft").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.JoinedStr):
                text = "".join(
                    str(value.value) if isinstance(value, ast.Constant) else "<name>"
                    for value in node.values
                )
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                text = node.value
            else:
                continue
            if CODE_SHAPE.fullmatch(text) and text not in NOT_CODES:
                found.setdefault(text, str(path.relative_to(REPO)))
    return found


def test_every_emitted_code_is_documented_and_every_documented_one_emitted() -> None:
    emitted, documented = emitted_codes(), set(doc_codes())
    text = DOC.read_text(encoding="utf-8")
    assert "physics.<name>.failed" in emitted and "physics.hit.weak_blow" in emitted
    undocumented = {
        code: path
        for code, path in emitted.items()
        if (f"`{code}`" not in text if "<" in code else code not in documented)
    }
    assert not undocumented, f"codes missing from docs/failure-codes.md: {undocumented}"
    assert not documented - set(emitted), (
        f"documented codes nothing in prompt2craft/ emits: {sorted(documented - set(emitted))}"
    )
    assert not set(NOT_CODES) & documented


@pytest.mark.parametrize("code", cases())
def test_feedback_names_the_parts_and_states_a_fix(code: str) -> None:
    trigger = trigger_of(code)
    assert trigger is not None
    failures, names, *asked = trigger()
    found = [failure for failure in failures if failure.code == code]
    assert found, f"{code} not triggered: {[f.code for f in failures]}"
    message = found[0].message
    category = asked[0] if asked else category_of(names)
    feedback = sent_feedback(category, found)
    assert message in feedback and code in feedback
    if names:
        named = [name for name in names if f"'{name}'" in message]
        assert named, f"{code}: names none of {names}: {message}"
    assert FIX.search(message), f"{code}: states no fix: {message}"
    own = set(names) | template_names(category)
    others = sorted(
        name
        for name in ALL_TEMPLATE_NAMES - own
        if re.search(rf"(?<![A-Za-z0-9_]){re.escape(name)}(?![A-Za-z0-9_])", feedback)
    )
    assert not others, f"{code}: the {category} feedback quotes other categories' {others}"


def template_names(category: str) -> set[str]:
    return {part["Name"] for part in template_parts(category)}


ALL_TEMPLATE_NAMES = set().union(*(template_names(name) for name in p2c.categories.names()))
"""Every part name of every category's template."""


def category_of(names: list[str]) -> str:
    """The category the plan was asked for: the one whose template shares most part names with
    it (the bus for a plan whose failure names no part)."""
    ranked = sorted(p2c.categories.names(), key=lambda c: (-len(template_names(c) & set(names)), c))
    return ranked[0] if names and template_names(ranked[0]) & set(names) else "bus"


def sent_feedback(category: str, failures: list[Failure]) -> str:
    """The user message ``Prompt.with_feedback`` adds for ``failures`` in ``category``'s prompt."""
    prompt = build_prompt(category).with_feedback("[]", failures)
    return prompt.messages[-1]["content"][0]["text"]


# ------------------------------------------------------------------------- specific texts


def test_no_json_feedback_for_a_bus_shows_a_bus_part_and_one_output_rule() -> None:
    prompt = build_prompt("bus")
    report = parse_plan("I cannot see any plan.").report
    assert report.codes == ["format.no_json"]
    feedback = prompt.with_feedback("I cannot see any plan.", report).messages[-1]["content"][0]
    text = feedback["text"]
    assert "Body_1" in text and "block_250x80x40" in text  # the bus template's own part
    assert "Head_1" not in text and "block_100x30x30" not in text  # never the hammer's
    assert "```json" in text and "no other text" not in text and "ONLY" not in text
    hammer = build_prompt("hammer").with_feedback("", report).messages[-1]["content"][0]["text"]
    assert "Head_1" in hammer and "Body_1" not in hammer


def test_name_and_function_part_feedback_use_the_category_template() -> None:
    prompt = build_prompt("bus")
    failures, _ = TRIGGERS["format.no_function_part"]()
    text = prompt.with_feedback("[]", StageReport(stage="format", failures=tuple(failures)))
    feedback = text.messages[-1]["content"][0]["text"]
    assert "'Wheel_1', 'Wheel_2', 'Wheel_3', 'Wheel_4'" in feedback
    failures, _ = TRIGGERS["format.duplicate_name"]()
    assert "'Wheel_2'" in failures[0].message  # a free name for the copy, in the plan's terms


def test_inconsistent_cycle_lists_every_connection_of_the_loop_with_mm() -> None:
    (failure,) = _cycle()[0]
    loop = failure.details["loop"]
    assert {(step["part"], step["to_part"]) for step in loop} == {
        ("Shelf_2", "Side_Panel_2"),
        ("Shelf_2", "Side_Panel_1"),
        ("Shelf_1", "Side_Panel_1"),
        ("Shelf_1", "Side_Panel_2"),
    }
    assert all(abs(step["needed_mm"]) == pytest.approx(20) for step in loop)
    for step in loop:
        text = f"part '{step['part']}' > connection to '{step['to_part']}'"
        assert text in failure.message
    assert failure.message.count("20.00 mm further") == 4


def test_inconsistent_cycle_each_change_is_the_disagreement() -> None:
    """Changing any one connection of the loop by the millimetres it is given closes the loop:
    the sum of the declared offsets around the loop is off by exactly that much."""
    (failure,) = _cycle()[0]
    assert failure.details["disagreement_mm"] == pytest.approx(-20)
    for step in failure.details["loop"]:
        assert step["side"] in ("LEFT", "RIGHT")  # the loop runs along Y
        assert f"{step['part']}' 20.00 mm further {step['side']} of '{step['to_part']}'" in (
            failure.message
        )


def test_hole_breaks_out_says_clearance_wall_and_what_passes() -> None:
    (failure,) = _hole_breaks_out()[0]
    message = failure.message
    assert "0.5 mm clearance" in message and "wall of -0.50 mm" in message
    assert "thinner than 14.00 mm" in message  # 30 - 2 x 7.5 - 2 x 0.5
    assert "CENTER along Z (wall 7.00 mm)" in message
    assert "more than 32.00 mm along Z" in message
    assert failure.details["clearance_mm"] == 0.5
    assert failure.details["wall_mm"] == pytest.approx(-0.5)


def test_model_error_names_every_refused_part(monkeypatch: pytest.MonkeyPatch) -> None:
    from prompt2craft.stages.physics import decompose

    monkeypatch.setattr(decompose, "decomposable", lambda part, segments=24: "a refused layout")
    assembly = p2c.check_position(p2c.get_category("bus").template).assembly
    assert assembly is not None
    result = p2c.run_function_test("rolling.v1", assembly)
    (failure,) = result.report.failures
    assert failure.code == "physics.model_error"
    holed = [part.name for part in assembly if part.holes]
    assert holed and failure.details["parts"] == holed
    assert all(f"'{name}'" in failure.message for name in holed)
    assert FIX.search(failure.message)


# ------------------------------------------------------------------------------ generate


def _generate(tmp_path: Path, answers: list[str], capsys: pytest.CaptureFixture[str]) -> int:
    folder = tmp_path / "answers"
    folder.mkdir()
    for index, answer in enumerate(answers):
        (folder / f"{index}.md").write_text(answer, encoding="utf-8")
    out = str(tmp_path / "o")
    code = main(["generate", "--category", "bus", "--backend", "replay", "--responses",
                 str(folder), "--strategy", "none", "--out", out, "--quiet"])  # fmt: skip
    capsys.readouterr()
    return code


def test_generate_exits_1_and_saves_when_the_last_attempt_is_a_model_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from prompt2craft.stages.physics import decompose

    monkeypatch.setattr(decompose, "decomposable", lambda part, segments=24: "a refused layout")
    assert _generate(tmp_path, [p2c.get_category("bus").template_json()], capsys) == 1
    saved = json.loads((tmp_path / "o" / "attempts.json").read_text(encoding="utf-8"))
    assert not saved["ok"]
    assert saved["attempts"][-1]["verdict"]["failed_stage"] == "physics"
    assert "physics.model_error" in json.dumps(saved["attempts"][-1]["verdict"])
    assert saved["files"]["craft.xml"].startswith("skipped")


@pytest.mark.parametrize(
    ("answer", "stage"),
    [("no plan here", "format"), (colliding(), "position"),
     (stuck(), "physics")],
)  # fmt: skip
def test_generate_exits_1_and_saves_whatever_stage_failed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], answer: str, stage: str
) -> None:
    assert _generate(tmp_path, [answer], capsys) == 1
    saved = json.loads((tmp_path / "o" / "attempts.json").read_text(encoding="utf-8"))
    assert not saved["ok"] and saved["attempts"]
