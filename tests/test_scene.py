"""The composed scene: names, camera frame, line-of-sight rays, sizes and offscreen rendering."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from wildsim.core import geometry, names
from wildsim.world.scene import ASSETS_DIR, Occluder, build_spec, compile_scene, los_geomgroup

OBJ = mujoco.mjtObj


@pytest.fixture(scope="module")
def scene():
    return compile_scene([90.0, 60.0], ["mammal", "bird"])


def _id(model, obj, name):
    return mujoco.mj_name2id(model, obj, name)


def _yaw_quat(psi):
    return np.array([np.cos(psi / 2), 0.0, 0.0, np.sin(psi / 2)])


# ---------------------------------------------------------------------------------------------------
# Names


def test_every_name_exists(scene):
    model, _ = scene
    n_drones, n_animals = 2, 2
    drone = {
        names.DRONE_BODY: OBJ.mjOBJ_BODY,
        names.GIMBAL_BODY: OBJ.mjOBJ_BODY,
        names.GIMBAL_JOINT: OBJ.mjOBJ_JOINT,
        names.CAMERA: OBJ.mjOBJ_CAMERA,
        names.DRONE_CENTER_SITE: OBJ.mjOBJ_SITE,
        names.IMU_SITE: OBJ.mjOBJ_SITE,
        names.DRAG_GEOM: OBJ.mjOBJ_GEOM,
        **{s: OBJ.mjOBJ_SITE for s in names.ROTOR_SITES},
        **{a: OBJ.mjOBJ_ACTUATOR for a in (*names.ROTOR_ACTUATORS, names.GIMBAL_ACTUATOR)},
    }
    animal = {
        names.ANIMAL_BODY: OBJ.mjOBJ_BODY,
        names.ANIMAL_CENTER_SITE: OBJ.mjOBJ_SITE,
        names.ANIMAL_MARKER_GEOM: OBJ.mjOBJ_GEOM,
        names.ANIMAL_SILHOUETTE_SITE: OBJ.mjOBJ_SITE,
    }
    world = {names.FLOOR_GEOM: OBJ.mjOBJ_GEOM, names.OVERVIEW_CAMERA: OBJ.mjOBJ_CAMERA}
    for name, obj in world.items():
        assert _id(model, obj, name) >= 0, name
    for i in range(n_drones):
        for name, obj in drone.items():
            assert _id(model, obj, names.drone_prefix(i) + name) >= 0, (i, name)
    for j in range(n_animals):
        for name, obj in animal.items():
            assert _id(model, obj, names.animal_prefix(j) + name) >= 0, (j, name)
    for f in [names.SCENE_XML, names.FLIGHT_XML, names.QUADROTOR_XML, *names.ANIMAL_XML.values()]:
        assert (ASSETS_DIR / f).is_file(), f
    assert set(names.ANIMAL_XML) == {"mammal", "bird"}

    # Every public constant of names.py is checked above (a new name must be added here).
    checked = {
        "SCENE_XML", "FLIGHT_XML", "QUADROTOR_XML", "ANIMAL_XML", "FLOOR_GEOM", "OVERVIEW_CAMERA",
        "DRONE_BODY", "FREE_JOINT", "GIMBAL_BODY", "GIMBAL_JOINT", "CAMERA", "DRONE_CENTER_SITE", "IMU_SITE",
        "ROTOR_SITES", "ROTOR_ACTUATORS", "GIMBAL_ACTUATOR", "DRAG_GEOM", "ANIMAL_BODY", "ANIMAL_CENTER_SITE",
        "ANIMAL_MARKER_GEOM", "GROUP_GROUND", "GROUP_OCCLUDER", "GROUP_ANIMAL", "GROUP_DRONE", "GROUP_VISUAL",
        "GROUP_AERO", "LOS_GROUPS", "ANIMAL_SILHOUETTE_SITE", "TERRAIN_HFIELD", "TERRAIN_GEOM", "VEGETATION_MESH",
        "VEGETATION_MATERIAL", "GROUND_MATERIAL",
    }  # fmt: skip
    # The terrain's names exist in a scene with terrain and vegetation (tests/test_terrain.py builds one).
    from wildsim.config import resolve
    from wildsim.world import terrain

    cfg = resolve("paper-single", **{"terrain.enabled": True, "terrain.size_m": 100.0, "terrain.edge_m": 20.0,
                                     "vegetation.tree_cover": 0.5, "vegetation.extent_m": 50.0})
    ground = terrain.ground_of(cfg.terrain)
    vegetation = terrain.vegetation_of(cfg.terrain, cfg.vegetation)
    m, _ = compile_scene([90.0], ["mammal"], ground=ground, vegetation=vegetation)
    for name, obj in ((names.TERRAIN_HFIELD, OBJ.mjOBJ_HFIELD), (names.TERRAIN_GEOM, OBJ.mjOBJ_GEOM),
                      (names.VEGETATION_MESH, OBJ.mjOBJ_MESH), (names.VEGETATION_MESH, OBJ.mjOBJ_GEOM),
                      (names.VEGETATION_MATERIAL, OBJ.mjOBJ_MATERIAL), (names.GROUND_MATERIAL, OBJ.mjOBJ_MATERIAL)):
        assert _id(m, obj, name) >= 0, name
    public = {k for k in vars(names) if k.isupper() and not k.startswith("_")}
    assert public == checked


def test_geom_groups_and_mocap(scene):
    model, ids = scene
    floor = _id(model, OBJ.mjOBJ_GEOM, names.FLOOR_GEOM)
    assert model.geom_group[floor] == names.GROUP_GROUND
    assert names.GROUP_GROUND not in names.LOS_GROUPS
    assert names.GROUP_VISUAL not in names.LOS_GROUPS
    gimbal = [
        _id(model, OBJ.mjOBJ_BODY, names.drone_prefix(i) + names.GIMBAL_BODY) for i in range(2)
    ]
    for g in range(model.ngeom):
        body = model.geom_bodyid[g]
        if body in ids.drone_body:
            drag = model.geom(g).name.endswith("/" + names.DRAG_GEOM)
            assert model.geom_group[g] == (names.GROUP_AERO if drag else names.GROUP_DRONE)
        elif body in gimbal:
            assert model.geom_group[g] == names.GROUP_VISUAL
        elif body in ids.animal_body:
            want = names.GROUP_VISUAL if g in ids.animal_marker_geom else names.GROUP_ANIMAL
            assert model.geom_group[g] == want
        if body != 0:
            assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0
    assert np.all(ids.drone_mocap >= 0) and np.all(ids.animal_mocap >= 0)
    assert len(set(ids.drone_mocap) | set(ids.animal_mocap)) == model.nmocap == 4
    np.testing.assert_allclose(model.body_subtreemass[ids.drone_body], 1.3, atol=0.05)
    assert ids.n_drones == 2 and ids.n_animals == 2 and ids.animal_kinds == ("mammal", "bird")
    gimbal_joint = _id(model, OBJ.mjOBJ_JOINT, names.drone_prefix(1) + names.GIMBAL_JOINT)
    assert ids.gimbal_qpos[1] == model.jnt_qposadr[gimbal_joint]


def test_los_geomgroup():
    mask = los_geomgroup()
    assert mask.dtype == np.uint8 and mask.shape == (6,)
    assert [i for i in range(6) if mask[i]] == sorted(names.LOS_GROUPS)


def test_bad_arguments():
    with pytest.raises(ValueError, match="kind"):
        build_spec([90.0], ["wolf"])
    with pytest.raises(ValueError, match="fidelity"):
        build_spec([90.0], ["mammal"], fidelity="hybrid")
    with pytest.raises(ValueError, match="drone"):
        build_spec([], ["mammal"])


# ---------------------------------------------------------------------------------------------------
# Camera frame


def test_camera_pitch_read_from_model(scene):
    _, ids = scene
    assert ids.camera_pitch == pytest.approx(np.deg2rad(35.0), abs=1e-12)


def test_camera_frame_matches_numpy(scene):
    model, ids = scene
    data = mujoco.MjData(model)
    cases = [  # (drone, airframe heading, gimbal yaw, position)
        (0, 0.0, 0.0, (0.0, 0.0, 20.0)),
        (0, 0.0, 0.7, (-50.0, 3.0, 40.0)),
        (1, 0.0, -2.9, (120.0, -40.0, 15.0)),
        (1, 0.0, np.pi, (1.5, 2.5, 100.0)),
        (0, 1.1, 0.4, (10.0, 20.0, 30.0)),
        (1, -2.0, 2.5, (-300.0, 700.0, 60.0)),
    ]
    for d, psi, yaw, pos in cases:
        m = ids.drone_mocap[d]
        data.mocap_pos[m] = pos
        data.mocap_quat[m] = _yaw_quat(psi)
        data.qpos[ids.gimbal_qpos[d]] = yaw
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)  # cam_xpos / cam_xmat are not set by mj_kinematics
        cam = ids.camera[d]
        got = geometry.paper_axes_from_mujoco(data.cam_xmat[cam])
        want = geometry.camera_axes(np.array(psi + yaw), ids.camera_pitch)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        np.testing.assert_allclose(data.cam_xpos[cam], pos, rtol=0, atol=1e-12)
        site = ids.drone_center_site[d]
        np.testing.assert_allclose(data.site_xpos[site], pos, rtol=0, atol=1e-12)


def test_per_drone_fovy():
    model, ids = compile_scene([90.0, 60.0, 45.5], ["bird"])
    np.testing.assert_array_equal(model.cam_fovy[ids.camera], [90.0, 60.0, 45.5])


# ---------------------------------------------------------------------------------------------------
# Line-of-sight rays


def _place(model, ids, drone_pos, animal_pos):
    data = mujoco.MjData(model)
    data.mocap_pos[ids.drone_mocap[0]] = drone_pos
    data.mocap_pos[ids.animal_mocap[0]] = animal_pos
    mujoco.mj_kinematics(model, data)
    mujoco.mj_camlight(model, data)
    return data


def _ray(model, data, origin, target, exclude, geomgroup):
    geomid = np.array([-1], dtype=np.int32)
    vec = np.asarray(target, dtype=np.float64) - origin
    x = mujoco.mj_ray(
        model, data, np.asarray(origin, np.float64), vec, geomgroup, 1, exclude, geomid
    )
    return x, int(geomid[0])


@pytest.mark.parametrize("kind", ["mammal", "bird"])
def test_ray_reaches_animal_then_wall_blocks(kind):
    drone_pos, animal_pos = (0.0, 0.0, 50.0), (60.0, 0.0, 0.0)
    for occluders, blocked in [
        ((), False),
        ((Occluder("wall", (30.0, 0.0, 20.0), (1.0, 20.0, 30.0)),), True),
    ]:
        model, ids = compile_scene([90.0], [kind], occluders)
        data = _place(model, ids, drone_pos, animal_pos)
        origin = data.cam_xpos[ids.camera[0]].copy()
        np.testing.assert_allclose(origin, drone_pos, rtol=0, atol=1e-12)
        target = data.site_xpos[ids.animal_center_site[0]].copy()
        x, geom = _ray(model, data, origin, target, int(ids.drone_body[0]), los_geomgroup())
        if blocked:
            wall = _id(model, OBJ.mjOBJ_GEOM, "wall")
            assert geom == wall and 0.0 < x < 1.0
            assert model.geom_group[wall] == names.GROUP_OCCLUDER
        else:
            # The target is inside the animal, so the ray meets the animal's surface first.
            assert geom >= 0 and model.geom_bodyid[geom] == ids.animal_body[0], geom
            assert 0.95 < x <= 1.0


def test_rotated_occluder():
    wall = Occluder("wall", (30.0, 0.0, 20.0), (1.0, 20.0, 30.0), euler_deg=(0.0, 0.0, 90.0))
    model, _ = compile_scene([90.0], ["mammal"], [wall])
    g = _id(model, OBJ.mjOBJ_GEOM, "wall")
    np.testing.assert_allclose(model.geom_quat[g], [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-12)


def test_floor_and_markers_never_hit():
    model, ids = compile_scene([90.0], ["mammal"])
    data = _place(model, ids, (0.0, 0.0, 50.0), (10.0, 0.0, 0.0))
    drone = int(ids.drone_body[0])
    origin = data.cam_xpos[ids.camera[0]].copy()
    np.testing.assert_allclose(origin, (0.0, 0.0, 50.0), rtol=0, atol=1e-12)
    floor = _id(model, OBJ.mjOBJ_GEOM, names.FLOOR_GEOM)
    for target in [(0.0, 0.0, -10.0), (200.0, -50.0, -1.0), (-30.0, 80.0, -0.5)]:
        assert _ray(model, data, origin, target, drone, los_geomgroup()) == (-1.0, -1)
        # Sanity: with every group the same ray stops at the floor.
        assert _ray(model, data, origin, target, drone, None)[1] == floor
    # Straight down through the marker disc, beside the animal.
    top, bottom = (10.0, 2.0, 5.0), (10.0, 2.0, -1.0)
    assert _ray(model, data, top, bottom, -1, los_geomgroup()) == (-1.0, -1)
    assert _ray(model, data, top, bottom, -1, None)[1] == ids.animal_marker_geom[0]


# ---------------------------------------------------------------------------------------------------
# Sizes and rendering


@pytest.mark.parametrize("n", [1, 8])
def test_compiles(n):
    kinds = [("mammal", "bird")[j % 2] for j in range(n)]
    model, ids = compile_scene([90.0] * n, kinds)
    assert ids.n_drones == n and ids.n_animals == n and model.nmocap == 2 * n
    assert model.nq == n  # one gimbal hinge per drone, nothing else moves in kinematic fidelity
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    pos = data.xpos[np.concatenate([ids.drone_body, ids.animal_body])]
    dist = np.linalg.norm(pos[:, None] - pos[None], axis=-1) + np.eye(2 * n) * 1e9
    assert dist.min() > 1.0  # initial positions do not overlap
    assert model.opt.timestep == 0.005


def test_renders_offscreen():
    model, ids = compile_scene([90.0], ["mammal"])
    try:
        renderer = mujoco.Renderer(model, 240, 320)
    except Exception as e:  # noqa: BLE001  (no GL context: any error from the GL backend)
        pytest.skip(f"offscreen GL unavailable: {e}")
    try:
        data = _place(model, ids, (-50.0, 0.0, 40.0), (0.0, 0.0, 0.0))
        option = mujoco.MjvOption()
        option.geomgroup[:5] = 1
        for cam in (ids.overview_camera, int(ids.camera[0])):
            renderer.update_scene(data, camera=cam, scene_option=option)
            img = renderer.render()
            assert img.shape == (240, 320, 3) and img.dtype == np.uint8
            assert img.std() > 1.0  # not a blank frame
    finally:
        renderer.close()


def test_a_second_compile_of_the_same_scene_is_a_copy_of_the_kept_model(tmp_path):
    from wildsim.world import scene as scene_mod

    first, _ = compile_scene([60.0, 70.0], ["mammal"], fidelity="dynamic")
    first.opt.timestep = 0.5  # a caller's change stays in its own model
    again, _ = compile_scene([60.0, 70.0], ["mammal"], fidelity="dynamic")
    fresh = build_spec([60.0, 70.0], ["mammal"], fidelity="dynamic").compile()
    assert again is not first and again.opt.timestep == fresh.opt.timestep != 0.5
    for field in ("body_mass", "body_inertia", "geom_size", "cam_fovy", "actuator_gear"):
        np.testing.assert_array_equal(getattr(again, field), getattr(fresh, field))
    # a changed airframe file is a different scene, although its path is the same
    xml = tmp_path / "quadrotor.xml"
    xml.write_text((ASSETS_DIR / names.QUADROTOR_XML).read_text())
    light, _ = compile_scene([60.0], ["mammal"], fidelity="dynamic", quadrotor_xml=xml)
    text = xml.read_text()
    assert 'pos="0 0 0.06" mass="0.7"' in text
    xml.write_text(text.replace('pos="0 0 0.06" mass="0.7"', 'pos="0 0 0.06" mass="1.4"'))  # the frame's mass
    heavy, _ = compile_scene([60.0], ["mammal"], fidelity="dynamic", quadrotor_xml=xml)
    assert heavy.body_mass.sum() == pytest.approx(light.body_mass.sum() + 0.7)
    assert len(scene_mod._COMPILED) <= scene_mod._COMPILED_KEPT
