"""The MuJoCo model of an assembly: bodies, geoms, masses, scale, holes, MJCF and a smoke run."""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest
from paths import REPO

from prompt2craft.errors import ConfigurationError, CraftModelError
from prompt2craft.model.assembly import Assembly, HoleCut, PosedPart
from prompt2craft.model.category import categories, get_category
from prompt2craft.stages.physics.gl import configure_gl
from prompt2craft.stages.physics.mujoco_model import CraftModel, SpecParts, build_model, export_mjcf
from prompt2craft.stages.physics.settings import PhysicsSettings
from prompt2craft.stages.position.placement import place

configure_gl()  # before the first import of mujoco in this process, so renders can work
mujoco = pytest.importorskip("mujoco")

TEMPLATES = categories.names()


@functools.cache
def assembly_of(name: str) -> Assembly:
    """The placed template of a category."""
    result = place(get_category(name).template)
    assert result.assembly is not None, result.report
    return result.assembly


@functools.cache
def model_of(name: str) -> CraftModel:
    """The default model of a template (built once; tests must not modify it)."""
    return build_model(assembly_of(name))


@pytest.mark.parametrize("name", TEMPLATES)
def test_template_model_structure(name: str) -> None:
    assembly = assembly_of(name)
    craft = model_of(name)
    model = craft.model
    groups = assembly.groups(fixed_only=True)
    # one free body per fixed group, named after its first part, holding 10 kg per part
    assert model.nbody == 1 + len(groups)
    assert model.njnt == len(groups)
    assert all(t == mujoco.mjtJoint.mjJNT_FREE for t in model.jnt_type)
    for group in groups:
        body = model.body(f"body:{group[0]}")
        assert model.body_mass[body.id] == pytest.approx(10.0 * len(group))
        assert {craft.body_of_part[part] for part in group} == {f"body:{group[0]}"}
    # every part has its geoms, named after it, in its body
    for part in assembly:
        ids = craft.part_geoms[part.name]
        names = [model.geom(i).name for i in ids]
        if part.holes:
            assert len(ids) > 1 and names == [f"part:{part.name}:{k}" for k in range(len(ids))]
            assert all(model.geom_type[i] == mujoco.mjtGeom.mjGEOM_MESH for i in ids)
        else:
            assert names == [f"part:{part.name}"]
        assert {int(model.geom_bodyid[i]) for i in ids} == {craft.body_id(part.name)}
        assert sum(craft.spec.geom(name).mass for name in names) == pytest.approx(10.0)
        assert all(craft.part_names_of_geom(i) == [part.name] for i in ids)
    assert craft.part_names_of_geom(craft.floor_geom_id) == []
    # friction (sliding 0.5) on every geom, the floor included; 500 Hz; no silent reset
    assert np.allclose(model.geom_friction, [0.5, 0.005, 0.0001])
    assert model.opt.timestep == pytest.approx(0.002)
    assert model.opt.gravity[2] == pytest.approx(-9.81)
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert [model.camera(i).name for i in range(model.ncam)] == ["iso", "front", "side", "top"]


@pytest.mark.parametrize("name", TEMPLATES)
def test_template_starts_touching_without_penetration(name: str) -> None:
    craft = model_of(name)
    data = craft.make_data()
    assert craft.initial_penetration_m(data) <= 1e-6
    # the parts standing on the floor touch it at t = 0 (within 1 µm), the others do not
    for part in craft.assembly:
        distance = min(
            mujoco.mj_geomDistance(craft.model, data, g, craft.floor_geom_id, 1.0, None)
            for g in craft.part_geoms[part.name]
        )
        if part.min_mm[2] == pytest.approx(0.0):
            assert abs(distance) < 1e-6, part.name
        else:
            assert distance > craft.to_m(1.0), part.name
    # after one step (g dt² = 0.04 mm of fall) the floor holds the craft with active contacts
    mujoco.mj_step(craft.model, data)
    mujoco.mj_forward(craft.model, data)  # contacts of the new state
    active = [
        c
        for c in data.contact[: data.ncon]
        if craft.floor_geom_id in (c.geom1, c.geom2) and c.exclude == 0
    ]
    assert active and craft.initial_penetration_m(data) < 1e-4


def test_bodies_of_bus_and_table() -> None:
    bus, table = model_of("bus"), model_of("table")
    assert bus.body_names == ["body:Body_1", "body:Axle_1", "body:Axle_2"]
    assert bus.body_of_part["Wheel_3"] == "body:Axle_2"
    assert bus.model.body_mass[bus.body_id("Wheel_1")] == pytest.approx(30.0)
    assert table.body_names == ["body:Tabletop_1"]
    assert table.model.body_mass[table.body_id("Leg_4")] == pytest.approx(50.0)


def test_masses_of_holed_pieces_add_up_to_the_part_mass() -> None:
    bus = model_of("bus")
    ids = bus.part_geoms["Body_1"]
    masses = [bus.spec.geom(bus.model.geom(i).name).mass for i in ids]
    assert sum(masses) == pytest.approx(10.0)
    assert min(masses) > 0


def test_lengths_are_scaled_ten_times() -> None:
    table = model_of("table")
    top = table.model.geom("part:Tabletop_1")
    assert top.type == mujoco.mjtGeom.mjGEOM_BOX
    assert np.allclose(top.size, [0.75, 1.25, 0.075])  # 150 x 250 x 15 mm -> 1.5 x 2.5 x 0.15 m
    data = table.make_data()
    assert data.geom_xpos[top.id][2] == pytest.approx(1.575)  # centre at z = 157.5 mm
    assert table.to_m(250.0) == pytest.approx(2.5) and table.to_mm(2.5) == pytest.approx(250.0)
    # the holed bus body (250 mm long) spans 2.5 m along X
    bus = model_of("bus")
    bus_data = bus.make_data()
    points = np.vstack([_mesh_world_vertices(bus, bus_data, i) for i in bus.part_geoms["Body_1"]])
    assert np.ptp(points[:, 0]) == pytest.approx(2.5, abs=1e-5)
    assert np.ptp(points[:, 2]) == pytest.approx(0.4, abs=1e-5)  # 40 mm tall


def test_cylinders_lie_along_their_axis() -> None:
    bus = model_of("bus")
    data = bus.make_data()
    wheel = bus.model.geom("part:Wheel_1")
    assert wheel.type == mujoco.mjtGeom.mjGEOM_CYLINDER
    assert np.allclose(wheel.size[:2], [0.25, 0.1])  # 50 mm diameter, 20 mm long
    axis = data.geom_xmat[wheel.id].reshape(3, 3)[:, 2]  # the cylinder's local z in the world
    assert abs(axis[1]) == pytest.approx(1.0)
    assert np.allclose(data.geom_xpos[wheel.id], [0.625, 0.6, 0.25])


def _mesh_world_vertices(craft: CraftModel, data: object, geom: int) -> np.ndarray:
    model = craft.model
    mesh = model.geom_dataid[geom]
    start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    vertices = model.mesh_vert[start : start + count]
    rotation = data.geom_xmat[geom].reshape(3, 3)  # type: ignore[attr-defined]
    return data.geom_xpos[geom] + vertices @ rotation.T  # type: ignore[attr-defined]


def test_free_axle_clears_the_hole_at_the_start() -> None:
    bus = model_of("bus")
    data = bus.make_data()
    axle = bus.part_geoms["Axle_1"][0]
    body_geoms = set(bus.part_geoms["Body_1"])
    gaps = [mujoco.mj_geomDistance(bus.model, data, axle, g, 1.0, None) for g in sorted(body_geoms)]
    # 0.5 mm radial clearance (craft) = 5 mm in the model, and nothing penetrates
    assert min(gaps) == pytest.approx(0.005, abs=5e-4)
    for contact in data.contact[: data.ncon]:
        if axle in (contact.geom1, contact.geom2):
            assert {contact.geom1, contact.geom2} & body_geoms == set() or contact.dist >= 0


def test_axle_in_a_solid_body_would_penetrate() -> None:
    """Control: without its holes the bus body swallows the axles, and that is measured."""
    bus = assembly_of("bus")
    solid = bus.part("Body_1").model_copy(update={"holes": ()})
    parts = tuple(solid if part.name == "Body_1" else part for part in bus.parts)
    craft = build_model(bus.model_copy(update={"parts": parts}))
    assert craft.part_geoms["Body_1"] and len(craft.part_geoms["Body_1"]) == 1
    assert craft.initial_penetration_m() > 0.04  # about the axle's radius, 50 mm in the model


def test_xml_round_trip(tmp_path: Path) -> None:
    bus = model_of("bus")
    xml = bus.to_xml()
    loaded = mujoco.MjModel.from_xml_string(xml)
    model = bus.model
    for count in ("nbody", "ngeom", "nmesh", "ncam", "nlight", "njnt"):
        assert getattr(loaded, count) == getattr(model, count), count
    assert "vertex=" in xml  # mesh vertices are inline: no files needed
    assert np.allclose(loaded.geom_pos, model.geom_pos, atol=1e-5)
    assert np.allclose(loaded.body_mass, model.body_mass, rtol=1e-5)
    assert loaded.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET
    path = export_mjcf(assembly_of("table"), tmp_path / "table.xml")
    from_file = mujoco.MjModel.from_xml_path(str(path))
    assert from_file.nbody == 2 and from_file.ngeom == model_of("table").model.ngeom


def test_same_input_gives_the_same_model() -> None:
    first = build_model(assembly_of("skateboard"))
    second = build_model(assembly_of("skateboard"))
    assert first.to_xml() == second.to_xml()
    assert first.part_geoms == second.part_geoms


def test_customize_adds_a_body() -> None:
    seen: dict[str, object] = {}

    def add_pillar(spec: object, parts: SpecParts) -> None:
        seen["same_body"] = parts.bodies["Wheel_1"] is parts.bodies["Axle_1"]
        seen["geoms"] = len(parts.geoms["Body_1"])
        pillar = spec.worldbody.add_body(name="pillar", pos=[3.0, 0.0, parts.to_m(50.0)])
        pillar.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, parts.to_m(50.0)])

    craft = build_model(assembly_of("bus"), customize=add_pillar)
    assert craft.model.nbody == model_of("bus").model.nbody + 1
    assert craft.model.body("pillar").pos[2] == pytest.approx(0.5)
    assert seen == {"same_body": True, "geoms": len(model_of("bus").part_geoms["Body_1"])}
    assert craft.part_names_of_geom(craft.model.ngeom - 1) == []


def test_settings_change_the_model() -> None:
    settings = PhysicsSettings(scale=1.0, part_mass_kg=2.0, friction=0.8, timestep_s=0.001)
    craft = build_model(assembly_of("table"), settings)
    assert craft.model.body_mass[1] == pytest.approx(10.0)
    assert np.allclose(craft.model.geom("part:Tabletop_1").size, [0.075, 0.125, 0.0075])
    assert np.allclose(craft.model.geom_friction[:, 0], 0.8)
    assert craft.model.opt.timestep == pytest.approx(0.001)


@pytest.mark.parametrize(
    "changes",
    [
        {"scale": 0},
        {"part_mass_kg": -1.0},
        {"friction": math.nan},
        {"condim": 2},
        {"integrator": "verlet"},
        {"hole_segments": 2},
        {"timestep_s": 0.02},  # the contact time constant 0.02 s must be >= 2 steps
        {"iterations": True},
    ],
)
def test_invalid_settings_are_refused(changes: dict[str, object]) -> None:
    with pytest.raises(ConfigurationError, match="PhysicsSettings"):
        PhysicsSettings(**changes)  # type: ignore[arg-type]


def test_a_rod_with_a_hole_across_its_axis_builds() -> None:
    hole = HoleCut(
        name="Hole_1",
        axis=0,
        full=True,
        entry_face="FRONT",
        center_mm=(0.0, 0.0, 50.0),
        length_mm=20.0,
        diameter_mm=5.0,
        inserted_part="Pin_1",
    )
    rod = PosedPart(
        name="Rod_1",
        object_name="rod",
        shape="cylinder",
        center_mm=(0.0, 0.0, 50.0),
        extents_mm=(20.0, 20.0, 100.0),
        axis=2,
        holes=(hole,),
    )
    craft = build_model(Assembly(parts=(rod,)))  # was a CraftModelError: now decomposed
    assert craft.model.ngeom > 1  # the ground and the rod's convex pieces


def test_an_assembly_without_parts_is_a_clear_error() -> None:
    with pytest.raises(CraftModelError, match="has no parts"):
        build_model(Assembly(parts=()))


def test_table_stands_still_under_gravity() -> None:
    craft = model_of("table")
    data = craft.make_data()
    start = data.xpos[1].copy()
    for _ in range(250):  # 0.5 s
        mujoco.mj_step(craft.model, data)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    assert data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0
    assert abs(data.xpos[1][2] - start[2]) < 1e-3  # less than 1 mm in the simulation
    assert np.linalg.norm(data.xpos[1][:2] - start[:2]) < 1e-4


def test_divergence_is_not_silently_reset() -> None:
    craft = model_of("table")
    data = craft.make_data()
    data.qvel[:] = 1e300
    for _ in range(3):
        mujoco.mj_step(craft.model, data)
    assert data.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number > 0
    assert data.time > 0  # an automatic reset would have put time back to 0
    assert not np.all(np.isfinite(data.qvel))


def test_docs_notebook_snippet_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The notebook cell of docs/physics.md runs as written (renders or reports RenderError)."""
    import re

    docs = REPO / "docs" / "physics.md"
    notebook = docs.read_text(encoding="utf-8").split("## Notebook", 1)[1]
    block = re.search(r"```python\n(.*?)```", notebook, re.DOTALL)
    assert block, "docs/physics.md has no python block under '## Notebook'"
    monkeypatch.chdir(tmp_path)
    exec(compile(block.group(1), "docs/physics.md", "exec"), {})
    assert mujoco.MjModel.from_xml_path(str(tmp_path / "bus.xml")).nbody == 4
