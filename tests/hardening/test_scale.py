"""Scale (issue 9): bounded position reports, fast did-you-mean, the collision broad phase."""

from __future__ import annotations

import difflib
import json
import random
import types

import pytest
from parts import box, rod

from prompt2craft import suggest
from prompt2craft.model.assembly import Assembly, PosedPart
from prompt2craft.model.category import categories, get_category
from prompt2craft.model.plan import CraftPlan
from prompt2craft.model.reports import Failure
from prompt2craft.model.scene import default_scene, object_key
from prompt2craft.stages.position import collision
from prompt2craft.stages.position.placement import place
from prompt2craft.stages.position.shapes import PartShapes, aabb_overlap
from prompt2craft.stages.position.stage import MAX_FAILURES_PER_CODE, bounded, check_position
from prompt2craft.suggest import close_matches

TOLERANCE = collision.DEFAULT_TOLERANCE_MM


def all_pairs(assembly: Assembly, tolerance: float = TOLERANCE) -> list[tuple[str, str, object]]:
    """The collision verdicts of the old all-pairs loop (the reference)."""
    shapes = PartShapes(assembly)
    parts = list(assembly.parts)
    found = []
    for i, first in enumerate(parts):
        for second in parts[i + 1 :]:
            if min(aabb_overlap(first, second)) <= tolerance:
                continue
            hit = collision.penetration(shapes.get(first), shapes.get(second), tolerance, shapes)
            if hit is not None:
                found.append((first.name, second.name, hit))
    return found


def verdicts(assembly: Assembly, tolerance: float = TOLERANCE) -> list[tuple[str, str, object]]:
    report = collision.check_assembly(assembly, tolerance)
    return [
        (f.details["parts"][0], f.details["parts"][1], f.details["depth_mm"])
        for f in report.failures
    ]


def reference(assembly: Assembly, tolerance: float = TOLERANCE) -> list[tuple[str, str, object]]:
    return [(a, b, round(hit.depth_mm, 6)) for a, b, hit in all_pairs(assembly, tolerance)]


def _stack_plan(parts: int, obj: str = "block_30x30x30", size: int = 30) -> CraftPlan:
    """``parts`` cubes all placed on top of the first one, at the same spot."""
    plan = [{"Name": "Block_1", "Available_obj": obj, "Orientation": [size] * 3}]
    for i in range(2, parts + 1):
        plan.append(
            {
                "Name": f"Block_{i}",
                "Available_obj": obj,
                "Orientation": [size] * 3,
                "Connections": [
                    {"to_part": "Block_1", "contact_type": "Surface", "type": "FIXED",
                     "to_face": "BOTTOM", "align_x": "CENTER", "align_y": "CENTER"}
                ],
            }
        )  # fmt: skip
    plan[0]["exec_function"] = True
    return CraftPlan.model_validate(plan)


# ------------------------------------------------------------------ broad phase


@pytest.mark.parametrize("name", categories.names())
def test_broad_phase_matches_all_pairs_on_every_template(name: str) -> None:
    assembly = place(get_category(name).template).assembly
    assert assembly is not None
    pairs = [
        (i, j)
        for i in range(len(assembly))
        for j in range(i + 1, len(assembly))
        if min(aabb_overlap(assembly.parts[i], assembly.parts[j])) > TOLERANCE
    ]
    assert collision.candidate_pairs(list(assembly.parts), TOLERANCE) == pairs
    assert verdicts(assembly) == reference(assembly)


def _random_part(rng: random.Random, index: int, spread: float) -> PosedPart:
    center = tuple(round(rng.uniform(0, spread), rng.choice((0, 1, 3))) for _ in range(3))
    if rng.random() < 0.6:
        size = tuple(rng.choice((10.0, 20.0, 30.0, 40.5, 60.0)) for _ in range(3))
        return box(f"Part_{index}", center, size)  # type: ignore[arg-type]
    return rod(f"Part_{index}", center, rng.choice((10.0, 20.0)), rng.choice((20.0, 60.0)),
               rng.randrange(3))  # fmt: skip


@pytest.mark.parametrize("seed", range(25))
def test_broad_phase_matches_all_pairs_on_random_crafts(seed: int) -> None:
    rng = random.Random(seed)
    count = rng.choice((2, 5, 12, 30, 60))
    # a coarse grid makes touching faces, shared edges and exact overlaps frequent
    parts = [_random_part(rng, i, rng.choice((40.0, 120.0, 400.0))) for i in range(count)]
    if seed % 5 == 0:  # some exact copies and face-to-face neighbours
        parts += [p.model_copy(update={"name": p.name + "_copy"}) for p in parts[:3]]
    assembly = Assembly(parts=tuple(parts))
    for tolerance in (0.0, TOLERANCE, 5.0):
        all_candidates = [
            (i, j)
            for i in range(len(parts))
            for j in range(i + 1, len(parts))
            if not min(aabb_overlap(parts[i], parts[j])) <= tolerance
        ]
        assert collision.candidate_pairs(parts, tolerance) == all_candidates
        assert verdicts(assembly, tolerance) == reference(assembly, tolerance)


def test_broad_phase_on_holed_crafts_matches_all_pairs() -> None:
    for name in ("bus", "truck", "scooter", "skateboard", "hammer"):
        plan = json.loads(get_category(name).template.model_dump_json(by_alias=True))
        for part in plan:  # every part one millimetre lower: overlaps everywhere
            for connection in part.get("Connections", []):
                if connection.get("to_face") == "BOTTOM":
                    connection["to_face"] = "TOP"
        placed = place(CraftPlan.model_validate(plan)).assembly
        if placed is not None:
            assert verdicts(placed) == reference(placed)


class Reached(BaseException):
    """Raised by work a test says must not happen (no ``except Exception`` turns it into an
    ordinary error)."""


def test_broad_phase_leaves_no_pair_of_a_200_part_tower_to_test(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The broad phase sweeps the bounding boxes in numpy: no per-pair Python work and no
    narrow-phase test for 19,900 pairs of touching blocks (benchmarks/geometry.py times it,
    target 5 ms)."""
    assembly = place(_tower_plan(200)).assembly
    assert assembly is not None and len(assembly) == 200
    narrow: list[object] = []

    def per_pair(*args: object, **kwargs: object) -> None:
        raise Reached("a pair of bounding boxes was compared in Python")

    def penetration(*args: object, **kwargs: object) -> None:
        narrow.append(args)

    monkeypatch.setattr(collision, "aabb_overlap", per_pair)
    monkeypatch.setattr(collision, "penetration", penetration)
    report = collision.check_assembly(assembly, TOLERANCE)
    assert report.ok and narrow == []
    assert report.measurements["pairs"] == 19_900 and report.measurements["pairs_tested"] == 0
    rng = random.Random(7)
    heap = [_random_part(rng, i, 400.0) for i in range(200)]  # some boxes overlap
    expected = sum(
        1
        for i in range(200)
        for j in range(i + 1, 200)
        if min(aabb_overlap(heap[i], heap[j])) > TOLERANCE  # the real one, not the patched
    )
    report = collision.check_assembly(Assembly(parts=tuple(heap)), TOLERANCE)
    assert report.measurements["pairs_tested"] == len(narrow) == expected < 19_900 // 10


def _tower_plan(parts: int) -> CraftPlan:
    plan = [{"Name": "Block_1", "Available_obj": "block_30x30x30", "Orientation": [30, 30, 30]}]
    for i in range(2, parts + 1):
        plan.append(
            {
                "Name": f"Block_{i}",
                "Available_obj": "block_30x30x30",
                "Orientation": [30, 30, 30],
                "Connections": [
                    {"to_part": f"Block_{i - 1}", "contact_type": "Surface", "type": "FIXED",
                     "to_face": "BOTTOM", "align_x": "CENTER", "align_y": "CENTER"}
                ],
            }
        )  # fmt: skip
    plan[-1]["exec_function"] = True
    return CraftPlan.model_validate(plan)


# ------------------------------------------------------------------ bounded reports


def test_199_parts_on_one_spot_give_a_bounded_report() -> None:
    result = check_position(_stack_plan(199))
    report = result.report
    assert not result.ok and report.codes[0] == "position.collision"
    assert report.codes == ["position.collision"] * MAX_FAILURES_PER_CODE
    assert report.measurements["collision.v1"]["colliding_pairs"] == 198 * 197 // 2
    omitted = report.measurements["omitted_failures"]
    assert omitted == {"position.collision": 198 * 197 // 2 - MAX_FAILURES_PER_CODE}
    assert any(f"{omitted['position.collision']} more" in w for w in report.warnings)
    assert len(report.model_dump_json()) < 100_000
    assert len(report.feedback()) < 20_000


def test_bounded_keeps_order_and_counts_each_code() -> None:
    failures = [Failure(code=f"position.{'ab'[i % 2]}", message=str(i)) for i in range(9)]
    kept, omitted = bounded(failures, limit=2)
    assert [f.message for f in kept] == ["0", "1", "2", "3"]
    assert omitted == {"position.a": 3, "position.b": 2}
    assert bounded(failures[:2], limit=2) == (tuple(failures[:2]), {})


def test_a_small_failing_craft_is_reported_whole() -> None:
    report = check_position(_stack_plan(4)).report
    assert report.codes == ["position.collision"] * 3
    assert "omitted_failures" not in report.measurements


# ------------------------------------------------------------------ did you mean


def _difflib(value: str, choices: list[str], key=str.lower, n: int = 3, cutoff: float = 0.6):  # type: ignore[no-untyped-def]
    by_key: dict[str, str] = {}
    for choice in choices:
        by_key.setdefault(key(choice), choice)
    return [by_key[m] for m in difflib.get_close_matches(key(value), list(by_key), n, cutoff)]


def _typos(names: list[str], rng: random.Random, count: int) -> list[str]:
    typos = []
    for _ in range(count):
        name = list(rng.choice(names))
        position = rng.randrange(len(name))
        action = rng.randrange(3)
        if action == 0:
            name[position] = rng.choice("abcxyz0123_")
        elif action == 1:
            del name[position]
        else:
            name.insert(position, rng.choice("abcxyz0123_"))
        typos.append("".join(name))
    return [*typos, "wheel", "hammer_head", "", "x", "BLOCK-100X30X30", "rod d10 l40"]


def test_suggestions_on_the_default_scene_are_difflibs() -> None:
    names = default_scene().names
    for value in _typos(names, random.Random(0), 300):
        expected = _difflib(value, names, key=object_key)
        assert close_matches(value, names, key=object_key) == expected, value


def test_suggestions_on_a_mid_size_scene_are_exact() -> None:
    rng = random.Random(1)
    words = ["panel", "plank", "block", "beam", "rod", "disc", "drum", "can", "wheel", "stick"]
    names = [f"{rng.choice(words)}_{rng.choice(words)}_{i}" for i in range(300)]
    for value in _typos(names, rng, 100):
        for cutoff in (0.6, 0.8):
            expected = _difflib(value, names, n=3, cutoff=cutoff)
            assert close_matches(value, names, n=3, cutoff=cutoff) == expected, value


def test_suggestions_score_few_names_of_a_large_scene(monkeypatch: pytest.MonkeyPatch) -> None:
    """The work is bounded, not timed (benchmarks/geometry.py times it: ~0.5 s for 194 look-ups
    on 2 cores; difflib alone took ~18 s): difflib scores every one of the 10,000 names for each
    look-up, ``close_matches`` at most ``EXACT_CANDIDATES`` (256) of them."""
    rng = random.Random(2)
    names = [
        f"block_{rng.randint(10, 250)}x{rng.randint(10, 250)}x{rng.randint(10, 250)}_{i}"
        if i % 2
        else f"rod_d{rng.randint(5, 60)}_l{rng.randint(10, 250)}_{i}"
        for i in range(10_000)
    ]
    unknown = _typos(names, rng, 194)
    scored: list[int] = []  # exact scores (difflib's ratio) per look-up

    class Counting(difflib.SequenceMatcher):
        def ratio(self) -> float:
            scored[-1] += 1
            return super().ratio()

    counting = types.SimpleNamespace(
        SequenceMatcher=Counting, get_close_matches=difflib.get_close_matches
    )
    monkeypatch.setattr(suggest, "difflib", counting)
    found = []
    for value in unknown:
        scored.append(0)
        found.append(close_matches(value, names, key=object_key))
    assert 0 < max(scored) <= 256  # of 10,000 names per look-up
    assert sum(scored) <= len(unknown) * len(names) // 100  # 1 % of difflib's (8,236 now)
    monkeypatch.undo()
    for value, matches in list(zip(unknown, found, strict=True))[:5]:  # the best match agrees
        expected = _difflib(value, names, key=object_key)
        assert matches[:1] == expected[:1], value


def test_bad_arguments_are_refused_like_difflib() -> None:
    with pytest.raises(ValueError):
        close_matches("a", [f"name_{i}" for i in range(100)], n=0)
    with pytest.raises(ValueError):
        close_matches("a", ["a"], cutoff=2.0)
