"""``image_similarity``: a craft's silhouette against the object in a photo, with no reference mesh
(the object mask, the numpy rasteriser, the view fit, the facade and ``prompt2craft similarity``
with an image)."""

from __future__ import annotations

import functools
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from parts import box, rod
from paths import REPO
from PIL import Image

import prompt2craft as p2c
from prompt2craft.cli import main
from prompt2craft.errors import ConfigurationError, ImageError, RenderError
from prompt2craft.model.assembly import Assembly
from prompt2craft.model.silhouette import CameraView, Silhouettes, silhouette_mask
from prompt2craft.pipeline.image_similarity import (
    DISTANCES,
    ELEVATIONS_DEG,
    YAWS_DEG,
    ImageSimilarity,
    ObjectMask,
    fit_view,
    image_similarity,
    object_mask,
    render_view_png,
    silhouette_iou,
)
from prompt2craft.pipeline.result import CraftResult
from prompt2craft.stages.position.placement import place

IMAGES = REPO / "examples" / "images"
WIDTH, HEIGHT = 320, 240
OBJECT_RGB = (200, 80, 40)


@functools.cache
def craft(category: str) -> Assembly:
    """A category's template, placed."""
    assembly = place(p2c.get_category(category).template).assembly
    assert assembly is not None
    return assembly


def view(yaw: float, elevation: float, scale: float = 0.8) -> CameraView:
    return CameraView(
        yaw_deg=yaw, elevation_deg=elevation, scale_px_per_mm=scale, offset_px=(160.0, 125.0)
    )


def pinhole(yaw: float, elevation: float, distance: float, scale: float = 0.7) -> CameraView:
    """A pinhole view ``distance`` bounding radii from the craft's centre."""
    return CameraView(
        yaw_deg=yaw,
        elevation_deg=elevation,
        scale_px_per_mm=scale,
        offset_px=(160.0, 125.0),
        distance=distance,
    )


def drawn(category: str, at: CameraView) -> np.ndarray:
    """The template's silhouette from ``at`` on a 320 x 240 image (bool)."""
    return silhouette_mask(craft(category), at, width=WIDTH, height=HEIGHT)


def rgba_photo(silhouette: np.ndarray) -> np.ndarray:
    """The silhouette as an RGBA picture with a transparent background."""
    image = np.zeros((*silhouette.shape, 4), dtype=np.uint8)
    image[silhouette] = (*OBJECT_RGB, 255)
    return image


def plain_photo(silhouette: np.ndarray, *, noise: float = 3.0) -> np.ndarray:
    """The silhouette painted on a light grey background, with a little sensor noise, no alpha."""
    rng = np.random.default_rng(0)
    image = np.empty((*silhouette.shape, 3))
    image[:] = (235.0, 235.0, 232.0)
    image[silhouette] = OBJECT_RGB
    image += rng.normal(0.0, noise, image.shape)
    return np.clip(image, 0, 255).round().astype(np.uint8)


def angle_between(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


def same_view(found: CameraView, yaw: float, elevation: float, tolerance: float = 4.0) -> bool:
    """The found direction is the true one, or its mirror (yaw 180 - y, elevation -e: the same
    silhouette for a craft symmetric left to right)."""
    direct = angle_between(found.yaw_deg, yaw) <= tolerance
    mirror = angle_between(found.yaw_deg, 180.0 - yaw) <= tolerance
    return (direct and abs(found.elevation_deg - elevation) <= tolerance) or (
        mirror and abs(found.elevation_deg + elevation) <= tolerance
    )


# ---------------------------------------------------------------------------- the rasteriser


def test_a_cuboid_seen_from_the_front_is_its_rectangle() -> None:

    assembly = Assembly(parts=(box("Block", (0, 0, 25), (40, 60, 50)),))
    # from the front (+X): image x is world Y, image y is minus world Z; 2 px per mm
    image = silhouette_mask(
        assembly,
        CameraView(yaw_deg=0, elevation_deg=0, scale_px_per_mm=2, offset_px=(100, 80)),
        width=200,
        height=160,
    )
    rows, cols = np.nonzero(image)
    assert image.sum() == 120 * 100
    assert (cols.min(), cols.max(), rows.min(), rows.max()) == (40, 159, 30, 129)


def test_a_cylinder_seen_along_its_axis_is_a_disc_and_from_the_side_a_rectangle() -> None:

    assembly = Assembly(parts=(rod("Wheel", (0, 0, 40), 80, 20, axis=2),))
    above = silhouette_mask(
        assembly,
        CameraView(yaw_deg=0, elevation_deg=90, scale_px_per_mm=1, offset_px=(60, 60)),
        width=120,
        height=120,
    )
    assert above.sum() == pytest.approx(math.pi * 40**2, rel=0.01)
    side = silhouette_mask(
        assembly,
        CameraView(yaw_deg=90, elevation_deg=0, scale_px_per_mm=1, offset_px=(60, 60)),
        width=120,
        height=120,
    )
    assert side.sum() == 80 * 20


@pytest.mark.parametrize(("yaw", "elevation"), [(30.0, 20.0), (200.0, 55.0), (300.0, 5.0)])
@pytest.mark.parametrize("shape", ["cuboid", "cylinder x", "cylinder y", "cylinder z"])
def test_each_part_is_drawn_as_the_hull_of_its_projected_surface(
    shape: str, yaw: float, elevation: float
) -> None:
    from scipy.spatial import ConvexHull

    from prompt2craft.model.silhouette import view_axes

    assembly, points = surface_points(shape)  # defined with the perspective tests below
    at = CameraView(yaw_deg=yaw, elevation_deg=elevation, scale_px_per_mm=1.5, offset_px=(150, 150))
    image = silhouette_mask(assembly, at, width=300, height=300)
    center = (np.asarray(assembly.min_mm) + np.asarray(assembly.max_mm)) / 2
    pixels = (points - center) @ view_axes(yaw, elevation)[:2].T * 1.5 + 150
    hull = ConvexHull(pixels)
    assert image.sum() == pytest.approx(hull.volume, rel=0.02)  # a 2-D hull's volume: its area
    inner = (pixels - pixels.mean(axis=0)) * 0.97 + pixels.mean(axis=0)  # off the edge
    cols, rows = np.floor(inner).astype(int).T
    assert image[rows, cols].all()
    outlines = Silhouettes(assembly).outlines(yaw, elevation)  # the bounding box the fit reads
    flat = (points - center) @ view_axes(yaw, elevation)[:2].T
    assert outlines.low_mm == pytest.approx(flat.min(axis=0), abs=0.2)
    assert outlines.high_mm == pytest.approx(flat.max(axis=0), abs=0.2)


def test_yaw_turns_the_craft_the_documented_way() -> None:
    # a low block in front (+X) and a tall one on the left (+Y) of the craft's centre
    assembly = Assembly(
        parts=(box("Front", (60, 0, 10), (20, 20, 20)), box("Left", (0, 60, 20), (20, 20, 40)))
    )

    def heights(yaw: float) -> tuple[int, int]:
        """The silhouette's height on the image's left and right half."""
        at = CameraView(yaw_deg=yaw, elevation_deg=0, scale_px_per_mm=1, offset_px=(100, 50))
        image = silhouette_mask(assembly, at, width=200, height=100)
        return int(image[:, :100].sum(axis=0).max()), int(image[:, 100:].sum(axis=0).max())

    assert heights(0) == (20, 40)  # from the front: the left (+Y) is on the image's right
    assert heights(270) == (40, 20)  # from the right side: the front (+X) is on the right
    assert heights(90) == (20, 40)  # from the left side: the back is on the right


# ---------------------------------------------------------------------------- the view fit


@pytest.mark.parametrize(("yaw", "elevation"), [(300.0, 30.0), (45.0, 15.0)])
def test_the_fit_finds_a_known_view_of_a_transparent_picture(yaw: float, elevation: float) -> None:
    truth = view(yaw, elevation)
    mask = object_mask(rgba_photo(drawn("truck", truth)))
    assert mask.source == "alpha" and mask.confidence > 0.9 and mask.ok
    result = fit_view(craft("truck"), mask)
    assert result.iou is not None and result.iou >= 0.95
    assert result.view is not None and same_view(result.view, yaw, elevation), result.view
    assert result.view.scale_px_per_mm == pytest.approx(truth.scale_px_per_mm, rel=0.05)
    assert result.view.offset_px == pytest.approx(truth.offset_px, abs=3.0)
    assert result.mask_source == "alpha" and result.note == ""


def test_a_view_off_the_grid_is_refined() -> None:
    yaw, elevation = 322.0, 37.0
    assert yaw not in YAWS_DEG and elevation not in ELEVATIONS_DEG
    mask = object_mask(rgba_photo(drawn("chair", view(yaw, elevation, 0.7))))
    result = fit_view(craft("chair"), mask)
    assert result.iou is not None and result.iou >= 0.95
    assert result.view is not None and same_view(result.view, yaw, elevation, 2.0), result.view


def test_a_plain_background_gives_the_border_model() -> None:
    truth = view(300.0, 30.0)
    mask = object_mask(plain_photo(drawn("truck", truth)))
    assert mask.source == "border" and mask.confidence >= 0.8 and mask.holes_filled
    assert (mask.image_width, mask.image_height) == (WIDTH, HEIGHT)
    assert mask.mask is not None and max(mask.mask.shape) == 160  # the working size
    result = image_similarity(craft("truck"), mask=mask)
    assert result.iou is not None and result.iou >= 0.9
    assert result.view is not None and same_view(result.view, 300.0, 30.0)


def test_the_view_reported_gives_the_iou_reported() -> None:
    mask = object_mask(plain_photo(drawn("table", view(20.0, 40.0, 0.6))))
    result = fit_view(craft("table"), mask)
    assert result.view is not None and result.iou is not None
    assert silhouette_iou(craft("table"), mask, result.view) == pytest.approx(result.iou, abs=2e-3)
    moved = result.view.model_copy(update={"offset_px": (30.0, 30.0)})
    assert silhouette_iou(craft("table"), mask, moved) < result.iou - 0.3


def test_a_fit_near_a_view_refines_from_there() -> None:
    # a craft changed a little (the critic's candidates) is fitted from the view found before
    yaw, elevation = 322.0, 37.0
    mask = object_mask(rgba_photo(drawn("chair", view(yaw, elevation, 0.7))))
    start = view(yaw + 8.0, elevation - 5.0, 0.5)  # near the truth, scale and offset off
    found = fit_view(craft("chair"), mask, near=start)
    assert found.iou is not None and found.iou >= 0.93
    assert found.view is not None and same_view(found.view, yaw, elevation, 4.0), found.view
    assert found.iou > silhouette_iou(craft("chair"), mask, start) + 0.3
    far = fit_view(craft("chair"), mask, near=view(yaw + 180.0, -elevation, 0.7))
    assert far.iou is not None and far.iou < found.iou  # no grid: a far start stays far


def test_a_busy_background_gives_no_mask_and_no_iou() -> None:
    rng = np.random.default_rng(1)
    photo = rng.integers(0, 256, (HEIGHT, WIDTH, 3), dtype=np.uint8)
    photo[drawn("truck", view(300.0, 30.0))] = OBJECT_RGB
    mask = object_mask(photo)
    assert mask.source == "none" and mask.mask is None and mask.confidence == 0.0
    assert "not a plain background" in mask.reason
    result = image_similarity(craft("truck"), photo)
    assert result.iou is None and result.view is None and result.note == mask.reason
    assert "none" in str(result) and result.to_dict()["iou"] is None
    with pytest.raises(ConfigurationError, match="no object mask"):
        silhouette_iou(craft("truck"), mask, view(0.0, 0.0))


def test_an_object_over_the_whole_border_gives_no_mask() -> None:
    rows, cols = np.mgrid[0:120, 0:160]
    photo = np.stack([cols * 1.5, rows * 2.0, 255 - cols * 1.2], axis=2).astype(np.uint8)
    photo[40:80, 60:100] = OBJECT_RGB  # on a colour gradient: no plain background
    gradient = object_mask(photo)
    assert gradient.source == "none" and "not a plain background" in gradient.reason
    two_tone = np.full((120, 160, 3), (40, 90, 200), dtype=np.uint8)
    two_tone[::2, ::2] = (250, 250, 250)  # a fine two-colour pattern is a plain background
    two_tone[40:80, 60:100] = OBJECT_RGB
    found = object_mask(two_tone)
    assert found.source == "border" and found.mask is not None
    assert found.mask.sum() == 40 * 40 and found.mask[40:80, 60:100].all()
    framed = np.full((120, 160, 3), OBJECT_RGB, dtype=np.uint8)  # all object, no background
    framed[:, :50] = (235, 235, 235)
    framed[:50] = (235, 235, 235)
    mask = object_mask(framed)
    assert mask.source == "none" and "border" in mask.reason, mask


def test_the_right_category_scores_clearly_higher() -> None:
    mask = object_mask(plain_photo(drawn("truck", view(300.0, 30.0))))
    own = image_similarity(craft("truck"), mask=mask).iou
    for other in ("chair", "hammer", "scooter"):
        score = image_similarity(craft(other), mask=mask).iou
        assert own is not None and score is not None and score < own - 0.15, other


def test_craft_inputs_result_folder_assembly_json_and_plan(tmp_path: Path) -> None:
    photo = tmp_path / "truck.png"
    Image.fromarray(rgba_photo(drawn("truck", view(300.0, 30.0)))).save(photo)
    mask = object_mask(photo)
    expected = fit_view(craft("truck"), mask).iou
    result = p2c.Pipeline().run("truck")
    result.save(tmp_path / "run")
    (tmp_path / "assembly.json").write_text(craft("truck").to_json())
    (tmp_path / "plan.json").write_text(p2c.get_category("truck").template_json())
    for given in (result, tmp_path / "run", tmp_path / "assembly.json", tmp_path / "plan.json"):
        assert image_similarity(given, mask=mask).iou == pytest.approx(expected, abs=1e-9)
    assert image_similarity(str(tmp_path / "plan.json"), photo).iou == pytest.approx(expected)
    empty = CraftResult(category="truck", function="rolling", ok=False)
    with pytest.raises(ConfigurationError, match="no placed craft"):
        image_similarity(empty, mask=mask)
    (tmp_path / "broken.md").write_text("no plan here")
    with pytest.raises(ConfigurationError, match="cannot be placed"):
        image_similarity(tmp_path / "broken.md", mask=mask)
    with pytest.raises(ConfigurationError, match=r"image=\.\.\. or its precomputed mask"):
        image_similarity(craft("truck"))
    with pytest.raises(ConfigurationError, match="not both"):
        image_similarity(craft("truck"), photo, mask=mask)
    with pytest.raises(ConfigurationError, match="a craft is an Assembly"):
        image_similarity(42, mask=mask)


def test_views_restrict_the_search() -> None:
    mask = object_mask(rgba_photo(drawn("chair", view(300.0, 30.0))))
    right = fit_view(craft("chair"), mask, views=[(300, 30)])
    wrong = fit_view(craft("chair"), mask, views=[(120, 30)])
    assert right.view is not None and right.view.yaw_deg == 300.0
    assert right.iou is not None and wrong.iou is not None and right.iou > wrong.iou + 0.2
    for bad in ([], [(0, 120)], [("a", 0)], [(1, 2, 3)]):
        with pytest.raises(ConfigurationError, match=r"views|view.s"):
            fit_view(craft("chair"), mask, views=bad)


# ---------------------------------------------------------------------------- perspective


def surface_points(shape: str) -> tuple[Assembly, np.ndarray]:
    """One part and points densely covering its surface's outline (mm, world frame)."""
    if shape == "cuboid":
        part = box("Part", (10, -5, 30), (70, 30, 45))
        angles = np.linspace(0, 1, 9)
        grid = np.array([(a, b, c) for a in angles for b in angles for c in angles]) - 0.5
        return Assembly(parts=(part,)), np.asarray(part.center_mm) + grid * np.asarray(
            part.extents_mm
        )
    axis = "xyz".index(shape[-1])
    part = rod("Part", (10, -5, 30), 50, 90, axis=axis)
    t = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    across = [a for a in range(3) if a != axis]
    points = np.zeros((1440, 3))
    points[:, across[0]] = 25 * np.tile(np.cos(t), 2)
    points[:, across[1]] = 25 * np.tile(np.sin(t), 2)
    points[:, axis] = np.repeat([-45.0, 45.0], 720)
    return Assembly(parts=(part,)), points + np.asarray(part.center_mm)


@pytest.mark.parametrize(
    ("yaw", "elevation", "distance"), [(30.0, 20.0, 1.5), (200.0, 55.0, 2.0), (300.0, 5.0, 1.2)]
)
@pytest.mark.parametrize("shape", ["cuboid", "cylinder x", "cylinder y", "cylinder z"])
def test_a_pinhole_draws_each_part_as_the_hull_of_its_projected_surface(
    shape: str, yaw: float, elevation: float, distance: float
) -> None:
    from scipy.spatial import ConvexHull

    from prompt2craft.model.silhouette import view_axes

    assembly, points = surface_points(shape)
    low, high = np.asarray(assembly.min_mm), np.asarray(assembly.max_mm)
    center, radius = (low + high) / 2, np.linalg.norm(high - low) / 2
    at = CameraView(
        yaw_deg=yaw,
        elevation_deg=elevation,
        scale_px_per_mm=1.5,
        offset_px=(200, 200),
        distance=distance,
    )
    image = silhouette_mask(assembly, at, width=400, height=400)
    # the documented camera: at centre + D t, D = distance x radius; mm at the centre's depth
    local = (points - center) @ view_axes(yaw, elevation).T
    depth = distance * radius
    flat = local[:, :2] * (depth / (depth - local[:, 2:]))
    pixels = flat * 1.5 + 200
    hull = ConvexHull(pixels)
    assert image.sum() == pytest.approx(hull.volume, rel=0.02)
    inner = (pixels - pixels.mean(axis=0)) * 0.97 + pixels.mean(axis=0)
    cols, rows = np.floor(inner).astype(int).T
    assert image[rows, cols].all()
    outlines = Silhouettes(assembly).outlines(yaw, elevation, distance)
    assert outlines.low_mm == pytest.approx(flat.min(axis=0), abs=0.5)
    assert outlines.high_mm == pytest.approx(flat.max(axis=0), abs=0.5)
    # the near side looks bigger: the same part through an orthographic camera is smaller
    assert (
        image.sum()
        > silhouette_mask(
            assembly, at.model_copy(update={"distance": None}), width=400, height=400
        ).sum()
    )


@pytest.mark.parametrize(("category", "most"), [("chair", 2), ("truck", 12), ("scooter", 25)])
def test_a_far_pinhole_draws_the_orthographic_view(category: str, most: int) -> None:
    for yaw, elevation in ((300.0, 30.0), (45.0, 15.0), (120.0, 60.0)):
        orthographic = view(yaw, elevation)
        far = pinhole(yaw, elevation, 1e4, scale=orthographic.scale_px_per_mm)
        differ = drawn(category, orthographic) ^ drawn(category, far)
        assert differ.sum() <= most, (yaw, elevation, differ.sum())
        near = pinhole(yaw, elevation, 2.0, scale=orthographic.scale_px_per_mm)
        assert (drawn(category, orthographic) ^ drawn(category, near)).sum() > 20 * most + 100


@pytest.mark.parametrize(
    ("category", "yaw", "elevation", "distance"),
    [("chair", 300.0, 30.0, 2.2), ("truck", 45.0, 20.0, 2.0)],
)
def test_the_fit_finds_a_known_perspective_view_and_its_distance(
    category: str, yaw: float, elevation: float, distance: float
) -> None:
    truth = pinhole(yaw, elevation, distance)
    mask = object_mask(rgba_photo(drawn(category, truth)))
    found = fit_view(craft(category), mask)
    assert found.iou is not None and found.iou >= 0.95
    assert found.view is not None and same_view(found.view, yaw, elevation), found.view
    assert found.view.distance == pytest.approx(distance, rel=0.15), found.view
    assert found.view.scale_px_per_mm == pytest.approx(truth.scale_px_per_mm, rel=0.05)
    assert "radii" in str(found.view)
    # the search restricted to orthographic views (the fit before pinholes) misses it clearly
    flat = fit_view(craft(category), mask, distances=[None])
    assert flat.view is not None and flat.view.distance is None
    assert flat.iou is not None and flat.iou < found.iou - 0.08
    assert image_similarity(craft(category), mask=mask, distances=[None]) == flat
    # the reported view gives the reported IoU, its distance included
    assert silhouette_iou(craft(category), mask, found.view) == pytest.approx(found.iou, abs=2e-3)
    orthographic = found.view.model_copy(update={"distance": None})
    assert silhouette_iou(craft(category), mask, orthographic) < found.iou - 0.05
    # given the direction, only the distance among those given, scale and offset are fitted
    given = fit_view(craft(category), mask, views=[(yaw, elevation)], distances=[None, distance])
    assert given.view is not None and given.view.distance == pytest.approx(distance)
    assert given.iou is not None and given.iou >= 0.95


def test_a_fit_near_a_pinhole_view_refines_its_distance() -> None:
    yaw, elevation, distance = 322.0, 37.0, 2.0
    mask = object_mask(rgba_photo(drawn("chair", pinhole(yaw, elevation, distance))))
    start = pinhole(yaw + 6.0, elevation - 4.0, distance * 1.4, scale=0.5)
    found = fit_view(craft("chair"), mask, near=start)
    assert found.iou is not None and found.iou >= 0.93
    assert found.view is not None and same_view(found.view, yaw, elevation, 4.0), found.view
    assert found.view.distance == pytest.approx(distance, rel=0.15), found.view
    # an orthographic start moves to a pinhole when the photo has perspective
    flat = fit_view(craft("chair"), mask, near=start.model_copy(update={"distance": None}))
    assert flat.view is not None and flat.view.distance is not None
    assert flat.view.distance < 4.0


def test_camera_views_keep_their_distance_in_json() -> None:
    for at in (view(300.0, 30.0), pinhole(300.0, 30.0, 2.5)):
        data = json.loads(at.model_dump_json())
        assert data["distance"] == at.distance
        assert CameraView.model_validate(data) == at
        assert CameraView.model_validate_json(at.model_dump_json()) == at
    old = {"yaw_deg": 10, "elevation_deg": 20, "scale_px_per_mm": 1.0, "offset_px": [5, 6]}
    assert CameraView.model_validate(old).distance is None  # views saved before pinholes
    assert CameraView(**old, distance=math.inf).distance is None  # infinitely far: orthographic
    for bad in (1.0, 0.5, -3.0, math.nan):
        with pytest.raises(ValueError, match="distance"):
            CameraView(**old, distance=bad)
    assert None in DISTANCES and all(d is None or d > 1 for d in DISTANCES)
    mask = object_mask(rgba_photo(drawn("chair", view(300.0, 30.0))))
    for bad_distances in ([0.5], [], "far", [True]):
        with pytest.raises(ConfigurationError, match="distance"):
            fit_view(craft("chair"), mask, distances=bad_distances)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="above 1"):
        Silhouettes(craft("chair")).outlines(0.0, 0.0, 0.9)


# ---------------------------------------------------------------------------- masks and errors


def test_an_all_transparent_image_tiny_image_and_non_image(tmp_path: Path) -> None:
    empty = object_mask(np.zeros((60, 80, 4), dtype=np.uint8))
    assert empty.source == "none" and "fully transparent" in empty.reason
    tiny = object_mask(np.zeros((1, 1, 3), dtype=np.uint8))
    assert tiny.source == "none" and "1 x 1 pixels" in tiny.reason
    text = tmp_path / "notes.png"
    text.write_text("not an image")
    with pytest.raises(ImageError, match=r"text file.*allowed image formats"):
        object_mask(text)
    with pytest.raises(ImageError, match="does not exist"):
        object_mask(tmp_path / "missing.png")
    with pytest.raises(ConfigurationError, match="2-D numpy bool array"):
        ObjectMask(np.zeros((4, 4)), "alpha", 1.0, "", 4, 4)
    with pytest.raises(ConfigurationError, match="exactly when"):
        ObjectMask(None, "alpha", 1.0, "", 4, 4)
    with pytest.raises(ConfigurationError, match=r"confidence is in \[0, 1\]"):
        ObjectMask(None, "none", 2.0, "", 4, 4)
    blank = ObjectMask(np.zeros((20, 20), dtype=bool), "alpha", 1.0, "made by hand", 40, 40)
    with pytest.raises(ConfigurationError, match="mask is empty"):
        fit_view(craft("truck"), blank)


def test_bytes_and_pil_images_give_the_same_mask(tmp_path: Path) -> None:
    picture = Image.fromarray(plain_photo(drawn("truck", view(300.0, 30.0))))
    buffer = io.BytesIO()
    picture.save(buffer, "PNG")
    masks = [object_mask(picture), object_mask(buffer.getvalue())]
    assert all(mask.source == "border" for mask in masks)
    assert masks[0].mask is not None and masks[1].mask is not None
    assert (masks[0].mask == masks[1].mask).all()
    assert "border" in repr(masks[0]) and "160x120" in repr(masks[0])


def test_results_print_and_serialise() -> None:
    mask = object_mask(rgba_photo(drawn("truck", view(300.0, 30.0))))
    result = fit_view(craft("truck"), mask)
    assert isinstance(result, ImageSimilarity)
    assert str(result).startswith("silhouette IoU 0.9") and "alpha" in str(result)
    data = json.loads(json.dumps(result.to_dict()))
    assert ImageSimilarity.model_validate(data) == result
    assert view(315, 30).describe() == "from the front-right, 30 degrees above the horizon"
    assert view(90, 0).describe() == "from the left, at the craft's height"
    assert view(0, 90).describe() == "from straight above"


def test_the_facade_exports_the_api() -> None:
    assert p2c.image_similarity is image_similarity and p2c.object_mask is object_mask
    assert p2c.ImageSimilarity is ImageSimilarity and p2c.ObjectMask is ObjectMask


# ---------------------------------------------------------------------------- example photos


@functools.cache
def _example_scores(category: str) -> dict[str, float]:
    mask = object_mask(IMAGES / f"{category}.png")
    assert mask.source == "border", mask  # rendered on a two-tone floor: no alpha
    scores = {}
    for name in p2c.categories.names():
        found = image_similarity(craft(name), mask=mask).iou
        assert found is not None
        scores[name] = found
    return scores


@pytest.mark.parametrize("category", sorted(path.stem for path in IMAGES.glob("*.png")))
def test_an_example_photo_matches_its_own_template_best_or_nearly(category: str) -> None:
    scores = _example_scores(category)
    beaten = sum(scores[category] > score for name, score in scores.items() if name != category)
    assert beaten >= len(scores) - 3, scores  # above at least most of the other templates
    assert scores[category] >= 0.5, scores


# ---------------------------------------------------------------------------- rendering


@functools.cache
def _render_problem() -> str | None:
    try:
        render_view_png(craft("table"), view(0, 0), width=32, height=24)
    except RenderError as error:
        return str(error)
    return None


def test_render_view_png_draws_the_fitted_view() -> None:
    problem = _render_problem()
    if problem is not None:
        pytest.skip(f"no OpenGL backend in this process: {problem}")
    truth = view(300.0, 30.0)
    png = render_view_png(craft("chair"), truth, width=320, height=240)
    assert Image.open(io.BytesIO(png)).size == (320, 240)
    # the render is orthographic from the same direction: the rasteriser's silhouette fits it
    result = image_similarity(craft("chair"), png)
    assert result.mask_source == "border" and result.iou is not None and result.iou >= 0.85
    assert result.view is not None and same_view(result.view, 300.0, 30.0, 8.0), result.view
    with pytest.raises(ConfigurationError, match="render width"):
        render_view_png(craft("chair"), truth, width=0)
    # the fit now searches pinholes: an orthographic render is fitted orthographic (or far)
    assert result.view.distance is None or result.view.distance > 5.0, result.view


def test_render_view_png_draws_a_pinhole_view_with_its_perspective() -> None:
    problem = _render_problem()
    if problem is not None:
        pytest.skip(f"no OpenGL backend in this process: {problem}")
    truth = pinhole(300.0, 30.0, 2.2)
    png = render_view_png(craft("chair"), truth, width=320, height=240)
    result = image_similarity(craft("chair"), png)
    assert result.iou is not None and result.iou >= 0.9
    assert result.view is not None and same_view(result.view, 300.0, 30.0, 8.0), result.view
    assert result.view.distance == pytest.approx(2.2, rel=0.2), result.view


# ---------------------------------------------------------------------------- the command line


def test_the_cli_compares_a_plan_with_a_photo(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = tmp_path / "truck.json"
    plan.write_text(p2c.get_category("truck").template_json(), encoding="utf-8")
    photo = tmp_path / "truck.png"
    Image.fromarray(plain_photo(drawn("truck", view(300.0, 30.0)))).save(photo)
    assert main(["similarity", str(plan), str(photo)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("silhouette IoU 0.9") and "mask: border" in out
    assert main(["similarity", str(plan), str(photo), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["iou"] >= 0.9 and data["mask_source"] == "border"
    assert same_view(CameraView.model_validate(data["view"]), 300.0, 30.0)

    busy = tmp_path / "busy.jpg"
    noise = np.random.default_rng(2).integers(0, 256, (120, 160, 3), dtype=np.uint8)
    Image.fromarray(noise).save(busy, quality=95)
    assert main(["similarity", str(plan), str(busy)]) == 1
    captured = capsys.readouterr()
    assert "silhouette IoU: none" in captured.out and "not a plain background" in captured.out
    assert "Traceback" not in captured.err
    assert main(["similarity", str(plan), str(busy), "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["iou"] is None

    assert main(["similarity", str(plan), str(photo), "--align", "yaw4"]) == 2
    assert "--align only applies to a reference mesh" in capsys.readouterr().err
    bmp = tmp_path / "truck.bmp"
    Image.open(photo).save(bmp)
    assert main(["similarity", str(plan), str(bmp)]) == 2
    assert "allowed image formats are PNG, JPEG or WebP" in capsys.readouterr().err
