"""The ``manifold`` kernel on the installed manifold3d (3.x takes ``circular_segments=``, 4.x
``quality=``): the polygons of cylinders and holes, and a manifold3d it cannot drive."""

from __future__ import annotations

import math
import sys
import types
from importlib.metadata import version

import numpy as np
import pytest

import prompt2craft as p2c
from prompt2craft.errors import InternalError
from prompt2craft.model.assembly import Assembly
from prompt2craft.stages.position import manifold_kernel
from prompt2craft.stages.position.manifold_kernel import ManifoldKernel, cylinder_segments_keyword
from prompt2craft.stages.position.placement import place


def test_the_keyword_follows_the_installed_major() -> None:
    major = int(version("manifold3d").split(".")[0])
    assert cylinder_segments_keyword() == ("quality" if major >= 4 else "circular_segments")


def _axle_hole_part(segments: int) -> tuple[Assembly, np.ndarray]:
    """The bus template's body (two FULL holes for the axles) and its mesh's vertices."""
    assembly = place(p2c.get_category("bus").template).assembly
    assert assembly is not None
    body = next(part for part in assembly if part.holes)
    vertices, _ = ManifoldKernel(circular_segments=segments).part_arrays(body)
    return body, vertices


@pytest.mark.parametrize("segments", [8, 48])
def test_holes_are_polygons_of_the_asked_sides_circumscribed_about_the_hole(
    segments: int,
) -> None:
    body, vertices = _axle_hole_part(segments)
    hole = body.holes[0]
    assert hole.diameter_mm is not None
    across = [i for i in range(3) if i != hole.axis]
    offsets = vertices[:, across] - np.asarray(hole.center_mm)[across]
    radii = np.hypot(offsets[:, 0], offsets[:, 1])
    circumscribed = hole.diameter_mm / 2 / math.cos(math.pi / segments)
    on_hole = np.isclose(radii, circumscribed, rtol=1e-4)
    along = vertices[on_hole, hole.axis]
    ring = offsets[on_hole & np.isclose(vertices[:, hole.axis], along.max(), atol=1e-3)]
    angles = {round(math.degrees(math.atan2(y, x)) % 360, 2) for x, y in ring}
    assert len(angles) == segments  # one vertex per side at the hole's mouth
    assert (radii[~on_hole] > hole.diameter_mm / 2).all()  # nothing of the body inside the hole


def test_a_solid_cylinder_is_inscribed_with_a_vertex_on_its_first_axis() -> None:
    solid = ManifoldKernel(circular_segments=8)._cylinder(20.0, 10.0, axis=2)
    vertices = np.asarray(solid.to_mesh().vert_properties)[:, :3]
    top = vertices[vertices[:, 2] > 0]
    assert np.allclose(np.hypot(top[:, 0], top[:, 1]), 10.0, rtol=1e-5)
    assert len(top) == 8 and np.isclose(top[:, 0].max(), 10.0, rtol=1e-5)  # the phase


def test_a_manifold3d_without_either_keyword_is_an_internal_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    class Manifold:
        @staticmethod
        def cylinder(*args: object, **kwargs: object) -> None:
            """cylinder(height: float, radius_low: float, segments: int) -> Manifold"""

    monkeypatch.setitem(sys.modules, "manifold3d", types.SimpleNamespace(Manifold=Manifold))
    cylinder_segments_keyword.cache_clear()
    try:
        with pytest.raises(InternalError, match="takes neither quality= nor circular_segments="):
            cylinder_segments_keyword()
    finally:
        monkeypatch.undo()
        cylinder_segments_keyword.cache_clear()
    assert manifold_kernel.cylinder_segments_keyword() in ("quality", "circular_segments")
