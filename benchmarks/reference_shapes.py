"""Seeded furniture and vehicles as meshes, and their renders as input photos (benchmarks only).

Each generator draws its proportions and its variant from a seed (a table may be a coffee
table, a dining table, a desk or a bar table, with four legs, three, or a pedestal; a chair has
a slatted or solid back, with or without arms; a truck has four or six wheels …), so a
benchmark runs over pieces nobody tuned to: the seeds are an argument, not a list. Units are
mm, Z up, the object standing on z = 0. ``photo`` renders a piece offscreen with MuJoCo (the
mesh as a visual geom) from a seeded view and returns an RGBA image (the object's pixels
opaque) or, with ``background``, the same picture on a uniform colour without alpha.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import trimesh

Piece = list[trimesh.Trimesh]


def _box(size: Any, at: Any, yaw_deg: float = 0.0) -> trimesh.Trimesh:
    mesh = trimesh.creation.box(size)
    if yaw_deg:
        mesh.apply_transform(
            trimesh.transformations.rotation_matrix(math.radians(yaw_deg), [0, 0, 1])
        )
    return mesh.apply_translation(at)


def _rod(radius: float, length: float, at: Any, axis: int = 2) -> trimesh.Trimesh:
    mesh = trimesh.creation.cylinder(radius=radius, height=length, sections=32)
    if axis != 2:
        mesh.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], np.eye(3)[axis]))
    return mesh.apply_translation(at)


def table(rng: np.random.Generator) -> Piece:
    kind = rng.choice(["coffee", "dining", "desk", "bar"])
    length, width, height = {
        "coffee": (rng.uniform(700, 1200), rng.uniform(400, 700), rng.uniform(350, 480)),
        "dining": (rng.uniform(1000, 1800), rng.uniform(700, 1000), rng.uniform(700, 780)),
        "desk": (rng.uniform(1000, 1600), rng.uniform(550, 800), rng.uniform(700, 770)),
        "bar": (rng.uniform(500, 800), rng.uniform(500, 800), rng.uniform(950, 1100)),
    }[kind]
    top = rng.uniform(20, 50)
    round_top = kind in ("coffee", "bar") and rng.random() < 0.4
    legs = rng.choice(["four", "four", "three", "pedestal"]) if round_top else "four"
    parts: Piece = []
    if round_top:
        parts.append(_rod(length / 2, top, (0, 0, height - top / 2)))
    else:
        parts.append(_box((length, width, top), (0, 0, height - top / 2)))
    leg_height = height - top
    leg = rng.uniform(30, 70)
    inset = rng.uniform(0.05, 0.15)
    if legs == "pedestal":
        parts.append(_rod(rng.uniform(40, 80), leg_height, (0, 0, leg_height / 2)))
        parts.append(_rod(length * rng.uniform(0.25, 0.4), 30, (0, 0, 15)))
    elif legs == "three":
        for k in range(3):
            angle = 2 * math.pi * k / 3
            r = length / 2 * (1 - inset)
            parts.append(
                _rod(
                    leg / 2, leg_height, (r * math.cos(angle), r * math.sin(angle), leg_height / 2)
                )
            )
    else:
        half_l = length / 2 - max(leg, inset * length / 2)
        half_w = width / 2 - max(leg, inset * width / 2)
        if round_top:
            half_l = half_w = length / 2 * 0.6
        for x in (-half_l, half_l):
            for y in (-half_w, half_w):
                parts.append(_box((leg, leg, leg_height), (x, y, leg_height / 2)))
        if kind == "desk" and rng.random() < 0.5:  # a drawer block under one end
            parts.append(_box((length * 0.3, width * 0.8, leg_height * 0.35),
                              (length * 0.3, 0, leg_height * 0.8)))  # fmt: skip
    return parts


def chair(rng: np.random.Generator) -> Piece:
    seat_w, seat_d = rng.uniform(380, 520), rng.uniform(380, 500)
    seat_h, seat_t = rng.uniform(420, 480), rng.uniform(20, 60)
    back_h = rng.uniform(300, 550)
    leg = rng.uniform(25, 50)
    parts: Piece = [_box((seat_d, seat_w, seat_t), (0, 0, seat_h - seat_t / 2))]
    leg_h = seat_h - seat_t
    for x in (-seat_d / 2 + leg / 2, seat_d / 2 - leg / 2):
        for y in (-seat_w / 2 + leg / 2, seat_w / 2 - leg / 2):
            parts.append(_box((leg, leg, leg_h), (x, y, leg_h / 2)))
    back_x = -seat_d / 2 + leg / 2
    if rng.random() < 0.5:  # a solid back
        parts.append(_box((leg, seat_w, back_h), (back_x, 0, seat_h + back_h / 2)))
    else:  # two posts and slats
        for y in (-seat_w / 2 + leg / 2, seat_w / 2 - leg / 2):
            parts.append(_box((leg, leg, back_h), (back_x, y, seat_h + back_h / 2)))
        slats = int(rng.integers(2, 5))
        for k in range(slats):
            z = seat_h + back_h * (0.35 + 0.6 * k / max(slats - 1, 1))
            parts.append(_box((leg * 0.6, seat_w - 2 * leg, 40), (back_x, 0, z)))
    if rng.random() < 0.3:  # arms
        for y in (-seat_w / 2 + leg / 2, seat_w / 2 - leg / 2):
            parts.append(_box((seat_d, leg, 30), (0, y, seat_h + 220)))
            parts.append(_box((leg, leg, 220), (seat_d / 2 - leg / 2, y, seat_h + 110)))
    return parts


def bookshelf(rng: np.random.Generator) -> Piece:
    width, depth, height = rng.uniform(500, 1200), rng.uniform(250, 400), rng.uniform(700, 2000)
    board = rng.uniform(15, 30)
    shelves = int(rng.integers(2, 7))
    parts: Piece = [_box((depth, board, height), (0, y, height / 2))
                    for y in (-width / 2 + board / 2, width / 2 - board / 2)]  # fmt: skip
    for k in range(shelves):
        z = board / 2 + (height - board) * k / (shelves - 1)
        parts.append(_box((depth, width - 2 * board, board), (0, 0, z)))
    if rng.random() < 0.6:
        parts.append(_box((board / 2, width, height), (-depth / 2 - board / 4, 0, height / 2)))
    return parts


def truck(rng: np.random.Generator) -> Piece:
    length, width = rng.uniform(2500, 4000), rng.uniform(1000, 1500)
    wheel = rng.uniform(250, 420)
    chassis_z = wheel * rng.uniform(0.9, 1.3)
    cab_l = length * rng.uniform(0.2, 0.3)
    parts: Piece = [_box((length, width, 120), (0, 0, chassis_z))]
    cab_h = rng.uniform(800, 1300)
    parts.append(_box((cab_l, width, cab_h), (length / 2 - cab_l / 2, 0, chassis_z + cab_h / 2)))
    cargo_l = length - cab_l - rng.uniform(50, 200)
    cargo_h = cab_h * rng.uniform(1.0, 1.6)
    parts.append(
        _box((cargo_l, width, cargo_h), (-length / 2 + cargo_l / 2, 0, chassis_z + cargo_h / 2))
    )
    axles = [length / 2 - cab_l / 2, -length / 2 + wheel * 1.3]
    if rng.random() < 0.4:
        axles.append(-length / 2 + wheel * 3.6)
    for x in axles:
        for y in (-width / 2, width / 2):
            parts.append(_rod(wheel, wheel * 0.6, (x, y, wheel), axis=1))
    return parts


def bus(rng: np.random.Generator) -> Piece:
    length, width = rng.uniform(6000, 12000), rng.uniform(2200, 2600)
    height = rng.uniform(2600, 3400)
    wheel = rng.uniform(400, 550)
    parts: Piece = [_box((length, width, height), (0, 0, wheel * 0.6 + height / 2))]
    axles = [length / 2 - wheel * 2.5, -length / 2 + wheel * 2.8]
    if length > 10000 and rng.random() < 0.5:
        axles.append(-length / 2 + wheel * 5.2)
    for x in axles:
        for y in (-width / 2 + wheel * 0.3, width / 2 - wheel * 0.3):
            parts.append(_rod(wheel, wheel * 0.6, (x, y, wheel), axis=1))
    return parts


GENERATORS: dict[str, Callable[[np.random.Generator], Piece]] = {
    "table": table,
    "chair": chair,
    "bookshelf": bookshelf,
    "truck": truck,
    "bus": bus,
}
"""Category -> generator of a seeded piece (a list of meshes, mm, standing on z = 0)."""


def piece(category: str, seed: int) -> trimesh.Trimesh:
    """One seeded piece of ``category`` as one mesh (mm, Z up, on z = 0)."""
    rng = np.random.default_rng([seed, sorted(GENERATORS).index(category)])
    mesh = trimesh.util.concatenate(GENERATORS[category](rng))
    mesh.apply_translation([0, 0, -mesh.bounds[0][2]])
    return mesh


def view(seed: int) -> tuple[float, float]:
    """A seeded camera (azimuth, elevation in degrees): a three-quarter view from above."""
    rng = np.random.default_rng([seed, 99])
    return float(rng.uniform(20, 70) + 90 * rng.integers(0, 4)), float(rng.uniform(-35, -15))


def photo(
    mesh: trimesh.Trimesh,
    azimuth_deg: float,
    elevation_deg: float,
    *,
    size: tuple[int, int] = (320, 240),
    background: tuple[int, int, int] | None = None,
    orthographic: bool = False,
) -> Any:
    """The mesh rendered offscreen (MuJoCo, Mesa): a PIL image, RGBA with the object opaque,
    or RGB on ``background`` (a uniform colour)."""
    from PIL import Image

    from prompt2craft.stages.physics.gl import mujoco_for_rendering

    mj = mujoco_for_rendering()
    scale = 1.0 / float(np.max(mesh.extents))  # the model in units of the piece's size
    vertices = " ".join(f"{v:.6f}" for v in (mesh.vertices * scale).ravel())
    faces = " ".join(str(int(i)) for i in mesh.faces.ravel())
    xml = f"""<mujoco>
  <visual><global offwidth="{size[0]}" offheight="{size[1]}"/></visual>
  <asset><mesh name="piece" vertex="{vertices}" face="{faces}"/></asset>
  <worldbody>
    <light directional="true" pos="0 0 3" dir="-.3 .4 -1" castshadow="false"/>
    <geom type="mesh" mesh="piece" rgba=".62 .45 .3 1" contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>"""
    model = mj.MjModel.from_xml_string(xml)
    data = mj.MjData(model)
    mj.mj_forward(model, data)
    camera = mj.MjvCamera()
    camera.lookat[:] = (mesh.bounds.mean(axis=0)) * scale
    camera.distance = 2.2
    camera.azimuth, camera.elevation = azimuth_deg, elevation_deg
    camera.orthographic = int(orthographic)
    with mj.Renderer(model, height=size[1], width=size[0]) as renderer:
        renderer.update_scene(data, camera=camera)
        rgb = renderer.render().copy()
        renderer.enable_segmentation_rendering()
        renderer.update_scene(data, camera=camera)
        objects = renderer.render()[..., 0] >= 0
    if background is not None:
        rgb[~objects] = background
        return Image.fromarray(rgb, "RGB")
    alpha = np.where(objects, 255, 0).astype(np.uint8)
    return Image.fromarray(np.dstack([rgb, alpha]), "RGBA")
