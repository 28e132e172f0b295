"""The ``collision.v1`` validator: no two parts of the posed assembly overlap (coal, mm).

Parts may touch (coincident faces, a wheel's flat face on an axle end, an axle end on a HALF
hole's floor, a cylinder tangent to a face); they collide when they penetrate deeper than
``tolerance_mm`` (default 0.05 mm, option ``{"type": "collision", "tolerance_mm": ...}``).
Every pair of parts is decided, in assembly order:

1. Bounding boxes overlapping by at most the tolerance on some axis cannot penetrate deeper
   than that (moving one part by the overlap separates them): clean, no narrow phase. This
   broad phase is a sort-and-sweep in numpy (``candidate_pairs``: boxes sorted by their low end
   on the axis where they spread most, each swept against the boxes starting before it ends,
   then the exact overlap test on the three axes), so only the pairs whose boxes really overlap
   reach Python: 200 parts take about a millisecond instead of 20,000 Python-level pair tests.
   It keeps exactly the pairs of the all-pairs test (same arithmetic, same order;
   ``tests/hardening/test_scale.py`` compares them).
2. The two solid primitives (holes ignored) by ``coal.collide`` with a security margin of
   ``-tolerance``: touching pairs are never collisions, penetration is reported with coal's depth
   and normal. Holes only remove material, so a clean primitive pair is a clean pair.
3. A holed part against a primitive: the holed part's BVH mesh (kernel mesh, holes cut) against
   the primitive with margin 0 and a contact per triangle; collision when the deepest contact is
   deeper than the tolerance. A primitive buried in the material without crossing a triangle is
   caught by testing whether its centre lies in the holed part's material (then the primitive
   pair's depth is reported).
4. Two holed parts: coal's BVH-vs-BVH depths are meaningless (coincident surfaces reported tens of
   mm), so step 3 is run both ways (each holed part against the other's primitive, an upper
   bound of the true overlap) and, if both still penetrate, the kernel's intersection volume
   decides; the reported depth is the smaller of the two step-3 depths.

A coal query or a kernel call that raises is an ``InternalError`` (prompt2craft's failure, not
the plan's): the check never skips a pair it could not decide.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from prompt2craft.errors import internal_errors
from prompt2craft.model.assembly import AXES, Assembly, PosedPart
from prompt2craft.model.reports import Failure, StageReport
from prompt2craft.stages.position.kernel import KernelSpec
from prompt2craft.stages.position.shapes import (
    AXIS_WORDS,
    PartShape,
    PartShapes,
    aabb_overlap,
    direction_word,
    identity,
    inside_solid,
    tolerance_option,
    unit_vector,
)
from prompt2craft.stages.validation import ValidationContext, Validator, ValidatorStage, validators

DEFAULT_TOLERANCE_MM = 0.05
"""Penetration (mm) up to which two parts count as touching, not colliding."""

NOISE_VOLUME_MM3 = 1e-9
"""Floor of the holed-pair volume threshold (mm³).

The intersection volume only decides pairs whose primitives already penetrate each other's holed
mesh deeper than the tolerance, so it has to tell "the material overlaps" from "the overlap lies
in the holes". The threshold is ``max(tolerance_mm³, 1e-9)`` mm³: the volume of a cube of the
tolerance's size, far above the float noise measured for touching holed parts (|V| <= 1e-13 mm³
with the manifold kernel, which uses the same polygon count for every circle) and far below any
real overlap deeper than the tolerance over a patch wider than it. (The engineering notes'
1e-8 m³ = 10 mm³ was a margin for mismatched meshes; it would hide a 0.05 mm x 200 mm² overlap.)
"""

if TYPE_CHECKING:
    from prompt2craft.model.rules import Rule


@dataclass(frozen=True)
class Penetration:
    """How two parts overlap.

    Attributes:
        depth_mm: Penetration depth (mm, > 0): how far one part reaches into the other.
        normal: Unit vector from the first part towards the second.
        method: ``primitive`` (coal, two solids), ``mesh`` (coal, holed mesh vs solid),
            ``contained`` (a solid buried in a holed part) or ``volume`` (two holed parts).
        volume_mm3: The intersection volume, for ``volume``.
    """

    depth_mm: float
    normal: tuple[float, float, float]
    method: str
    volume_mm3: float | None = None

    @property
    def axis(self) -> int:
        """The world axis (0 = X, 1 = Y, 2 = Z) closest to the normal."""
        return max(range(3), key=lambda i: abs(self.normal[i]))

    def flipped(self) -> Penetration:
        """The same overlap seen from the other part."""
        normal = (-self.normal[0], -self.normal[1], -self.normal[2])
        return Penetration(self.depth_mm, normal, self.method, self.volume_mm3)


def collide_primitives(
    first: PartShape, second: PartShape, tolerance_mm: float
) -> Penetration | None:
    """The solid primitives' penetration if deeper than ``tolerance_mm`` (holes ignored)."""
    import coal

    request = coal.CollisionRequest()
    request.security_margin = -tolerance_mm
    request.enable_contact = True
    request.num_max_contacts = 1
    result = coal.CollisionResult()
    with internal_errors(
        "coal colliding two primitives", first.part.name, second.part.name, library="coal"
    ):
        coal.collide(
            first.primitive, first.primitive_transform, second.primitive,
            second.primitive_transform, request, result,
        )  # fmt: skip
    if not result.isCollision() or result.numContacts() == 0:
        return None
    contact = result.getContact(0)
    depth = -float(contact.penetration_depth)
    if depth <= tolerance_mm:
        return None
    return Penetration(depth, unit_vector(contact.normal), "primitive")


def collide_mesh(
    holed: PartShape, solid: PartShape, tolerance_mm: float, primitive_hit: Penetration
) -> Penetration | None:
    """The holed part's mesh against the other part's primitive (normal from holed to solid).

    Args:
        holed: A part with its BVH mesh.
        solid: The other part (its primitive is used).
        tolerance_mm: Penetration allowed (mm).
        primitive_hit: The two primitives' penetration (reported when ``solid`` is buried in the
            holed part's material without crossing its surface).
    """
    import coal

    request = coal.CollisionRequest()
    request.security_margin = 0.0  # coal refuses negative margins for BVH models
    request.enable_contact = True
    request.num_max_contacts = max(1, holed.triangles)
    result = coal.CollisionResult()
    with internal_errors(
        "coal colliding a holed mesh", holed.part.name, solid.part.name, library="coal"
    ):
        coal.collide(
            holed.mesh_model, identity(), solid.primitive, solid.primitive_transform, request,
            result,
        )  # fmt: skip
    deepest = None
    for index in range(result.numContacts()):
        contact = result.getContact(index)
        if deepest is None or contact.penetration_depth < deepest.penetration_depth:
            deepest = contact
    if deepest is not None and -float(deepest.penetration_depth) > tolerance_mm:
        return Penetration(-float(deepest.penetration_depth), unit_vector(deepest.normal), "mesh")
    if inside_solid(holed.part, solid.part.center_mm, tolerance_mm):
        return Penetration(primitive_hit.depth_mm, primitive_hit.normal, "contained")
    return None


def penetration(
    first: PartShape, second: PartShape, tolerance_mm: float, shapes: PartShapes
) -> Penetration | None:
    """How two parts overlap beyond ``tolerance_mm`` (None when they are apart or only touch).

    The normal points from ``first`` towards ``second``.
    """
    if min(aabb_overlap(first.part, second.part)) <= tolerance_mm:
        return None
    hit = collide_primitives(first, second, tolerance_mm)
    if hit is None:
        return None
    if not first.holed and not second.holed:
        return hit
    if not second.holed:
        return collide_mesh(first, second, tolerance_mm, hit)
    if not first.holed:
        found = collide_mesh(second, first, tolerance_mm, hit.flipped())
        return found.flipped() if found is not None else None
    one = collide_mesh(first, second, tolerance_mm, hit)
    if one is None:
        return None
    other = collide_mesh(second, first, tolerance_mm, hit.flipped())
    if other is None:
        return None
    volume = shapes.intersection_volume(first.part, second.part)
    if volume <= max(tolerance_mm**3, NOISE_VOLUME_MM3):
        return None
    best = one if one.depth_mm <= other.depth_mm else other.flipped()
    return Penetration(best.depth_mm, best.normal, "volume", volume)


class CollisionCheck(Validator):
    """No two parts overlap deeper than ``tolerance_mm`` (default 0.05 mm); touching is fine.

    Failures: ``position.collision``, one per overlapping pair, naming both parts, the depth (mm)
    and the axis; ``details`` has ``parts``, ``depth_mm``, ``axis``, ``normal`` (from the first
    part towards the second), ``method`` and, for two holed parts, ``volume_mm3``. Measurements:
    ``pairs``, ``pairs_tested`` (past the bounding-box filter), ``colliding_pairs``,
    ``max_depth_mm``, ``tolerance_mm``. Option: ``tolerance_mm``
    (``{"type": "collision", "tolerance_mm": 0.1}``).
    """

    stage: ClassVar[ValidatorStage] = "position"

    def __init__(self, *, tolerance_mm: float = DEFAULT_TOLERANCE_MM) -> None:
        self.tolerance_mm = tolerance_option(tolerance_mm, "collision")

    def rules(self) -> tuple[Rule, ...]:
        """The collision rule, with this check's tolerance."""
        from prompt2craft.model.rules import Rule

        return (
            Rule(
                ("position.collision",),
                "Collisions: no two parts may overlap by more than "
                f"{self.tolerance_mm:g} mm, connected or not (position.collision); touching is "
                "fine, and a part may pass through another only inside a hole cut for it. Check "
                "parts that are not connected too: a wheel against the body, a leg through a "
                "shelf.",
            ),
        )

    def check(self, context: ValidationContext) -> StageReport:
        """Test every pair of parts of ``context.assembly``."""
        tolerance = self.tolerance_mm
        assembly = context.assembly
        if assembly is None:
            return StageReport(
                stage="position", warnings=("collision.v1: no assembly to check (not placed)",)
            )
        return check_assembly(assembly, tolerance, context.kernel)


def candidate_pairs(parts: Sequence[PosedPart], tolerance_mm: float) -> list[tuple[int, int]]:
    """The index pairs ``(i, j)``, ``i < j``, whose bounding boxes overlap by more than
    ``tolerance_mm`` on every axis, in assembly order (sorted by ``i``, then ``j``).

    Exactly the pairs for which ``min(aabb_overlap(parts[i], parts[j])) > tolerance_mm``: the
    sweep (along the axis of widest spread) only drops pairs whose overlap there is not
    positive, then the same overlap arithmetic (``min(high) - max(low)`` per axis, float64)
    decides. Boxes with a non-finite bound fall back
    to testing every pair in Python (``aabb_overlap``'s own NaN behaviour), as does a negative
    tolerance (the X sweep assumes a positive overlap is needed).
    """
    import numpy as np

    count = len(parts)
    if count < 2:
        return []
    low = np.array([part.min_mm for part in parts], dtype=float)
    high = np.array([part.max_mm for part in parts], dtype=float)
    if tolerance_mm < 0 or not (np.isfinite(low).all() and np.isfinite(high).all()):
        return [
            (i, j)
            for i in range(count)
            for j in range(i + 1, count)
            if not min(aabb_overlap(parts[i], parts[j])) <= tolerance_mm
        ]
    # Sweep along the axis where the boxes spread most (a tower is swept along Z), so few
    # pairs share it; any axis gives the same pairs, since all three overlaps must be positive.
    axis = int(np.argmax(np.ptp(low + high, axis=0)))
    order = np.argsort(low[:, axis], kind="stable")
    sorted_low = low[order, axis]
    # For the box at sorted position k, the boxes at positions k+1 .. end-1 start (low) before it
    # ends (high) on that axis: the only ones whose overlap min(high) - low can be positive.
    ends = np.searchsorted(sorted_low, high[order, axis], side="left")
    starts = np.arange(1, count + 1)
    lengths = np.maximum(ends - starts, 0)
    total = int(lengths.sum())
    if total == 0:
        return []
    first_sorted = np.repeat(np.arange(count), lengths)
    offsets = np.arange(total) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    second_sorted = np.repeat(starts, lengths) + offsets
    a, b = order[first_sorted], order[second_sorted]
    overlap = np.minimum(high[a], high[b]) - np.maximum(low[a], low[b])
    keep = overlap.min(axis=1) > tolerance_mm
    i, j = np.minimum(a[keep], b[keep]), np.maximum(a[keep], b[keep])
    ranked = np.lexsort((j, i))
    return list(zip(i[ranked].tolist(), j[ranked].tolist(), strict=True))


def check_assembly(
    assembly: Assembly, tolerance_mm: float, kernel: KernelSpec = "manifold"
) -> StageReport:
    """The collision report of an assembly (what ``CollisionCheck.check`` returns).

    Raises:
        InternalError: a pair could not be decided (the kernel or coal failed, or a part's
            numbers are unusable): never a warning that skips the pair, never a failure.
    """
    shapes = PartShapes(assembly, kernel)
    parts = list(assembly.parts)
    failures: list[Failure] = []
    tested = 0
    max_depth = 0.0
    for i, j in candidate_pairs(parts, tolerance_mm):
        first, second = parts[i], parts[j]
        tested += 1
        found = penetration(shapes.get(first), shapes.get(second), tolerance_mm, shapes)
        if found is not None:
            max_depth = max(max_depth, found.depth_mm)
            failures.append(_failure(assembly, first, second, found))
    measurements = {
        "pairs": len(parts) * (len(parts) - 1) // 2,
        "pairs_tested": tested,
        "colliding_pairs": len(failures),
        "max_depth_mm": round(max_depth, 6),
        "tolerance_mm": tolerance_mm,
    }
    return StageReport(
        stage="position",
        failures=tuple(failures),
        measurements=measurements,
    )


def _failure(assembly: Assembly, first: PosedPart, second: PosedPart, hit: Penetration) -> Failure:
    axis = hit.axis
    side = direction_word(axis, hit.normal[axis])
    away = direction_word(axis, -hit.normal[axis])
    depth = f"{hit.depth_mm:.2f}"
    message = (
        f"Parts '{first.name}' and '{second.name}' overlap by {depth} mm along {AXIS_WORDS[axis]}: "
        f"'{second.name}' reaches {depth} mm into the {side} side of '{first.name}'. Parts may "
        f"touch but never overlap. Move '{second.name}' at least {depth} mm further {side} (or "
        f"'{first.name}' {away}): connect it to another face, change an align_* value, or choose "
        f"a smaller object.{_hint(first, second, hit)}"
    )
    details: dict[str, Any] = {
        "parts": [first.name, second.name],
        "depth_mm": round(hit.depth_mm, 6),
        "axis": AXES[axis],
        "normal": [round(v, 6) + 0.0 for v in hit.normal],
        "method": hit.method,
    }
    if hit.volume_mm3 is not None:
        details["volume_mm3"] = round(hit.volume_mm3, 6)
    return Failure(
        code="position.collision",
        message=message,
        location=f"parts '{first.name}' and '{second.name}'",
        details=details,
    )


def _hint(first: PosedPart, second: PosedPart, hit: Penetration) -> str:
    """A sentence for a part overlapping the part it is inserted into, or a rod needing a hole."""
    for inner, host in ((first, second), (second, first)):
        hole = next((h for h in host.holes if h.inserted_part == inner.name), None)
        if hole is None:
            continue
        if hit.axis == hole.axis:
            return (
                f" '{inner.name}' is inserted into hole '{hole.name}' of '{host.name}' but reaches "
                f"past its end along {AXES[hole.axis]}: a HALF hole is only half as deep as "
                f"'{host.name}'; use a FULL hole or a part that ends at the hole's floor."
            )
        return (
            f" '{inner.name}' is inserted into hole '{hole.name}' of '{host.name}' but does not "
            f"fit it: it must lie on the hole's axis and be thinner than the hole."
        )
    for rod, host in ((first, second), (second, first)):
        if rod.axis is not None and (rod.length_mm or 0.0) > host.extents_mm[rod.axis]:
            return (
                f" If '{rod.name}' must pass through '{host.name}', add a HOLE along "
                f"{AXES[rod.axis]} to '{host.name}' and connect '{rod.name}' to it as Inserted."
            )
    return ""


validators.register("collision.v1", CollisionCheck)
