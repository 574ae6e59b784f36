"""Pixel observations (``wildsim.interfaces.pixels``) of the Gymnasium and vector envs, the images of any named camera
(``wildsim.view.camera``), and ``render()``'s ``width``, ``height`` and ``camera_name``; headless (EGL, conftest.py).
docs/gymnasium.md's pixel example runs here too."""

from __future__ import annotations

import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import wildsim
from wildsim.interfaces.pixels import PixelObservations
from wildsim.sim.simulator import Simulator
from wildsim.view.camera import SEEN_GROUPS, SceneCamera, camera_id, camera_names

PAGE = Path(__file__).resolve().parent.parent / "docs" / "gymnasium.md"


def _gl_or_skip():
    try:
        SceneCamera(Simulator(wildsim.resolve("paper-single"), 1, seed=0).model, None, 16, 16).close()
    except RuntimeError as e:  # no offscreen GL on this machine
        pytest.skip(str(e))


@pytest.fixture(scope="module", autouse=True)
def gl():
    _gl_or_skip()


def test_pixels_is_a_uint8_image_of_the_drone_camera_and_passes_gymnasiums_checker():
    env = wildsim.make("paper-single", obs_type="pixels")
    assert env.observation_space == gym.spaces.Box(0, 255, (84, 84, 3), np.uint8)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (84, 84, 3) and obs.dtype == np.uint8 and obs.std() > 5  # sky and checkered ground
    assert env.observation_space.contains(obs)
    # The observation is what the drone's camera shows of the simulator's scene now.
    with SceneCamera(env.unwrapped.sim.model, env.unwrapped.sim.ids, 84, 84) as cam:
        np.testing.assert_array_equal(obs, cam.render(env.unwrapped.sim.poses(), camera_id(cam.model, "drone0/camera")))
    check_env(env, skip_render_check=True)  # Gymnasium's own checker, determinism of reset(seed) included
    env.close()


def test_an_animal_on_the_cameras_axis_shows_at_the_image_centre_and_behind_the_drone_not_at_all():
    sim = Simulator(wildsim.resolve("paper-single"), 1, seed=0)
    poses = sim.poses()
    poses["drone_pos"][0, 0] = [0.0, 0.0, 20.0]
    poses["drone_quat"][0, 0] = [1.0, 0.0, 0.0, 0.0]  # level, camera along +x, pitched down
    with SceneCamera(sim.model, sim.ids, 84, 84) as cam:
        cam.pose(poses)
        # MuJoCo's camera looks along its -z axis; the animal (a 0.5 m pigeon; mocap, so it may
        # hover) 1.5 m along it from the lens.
        axis = -cam.data.cam_xmat[sim.ids.camera[0]].reshape(3, 3)[:, 2]
        assert axis[0] > 0.5 and axis[2] < 0.0  # forward and down
        poses["animal_pos"][0, 0] = cam.data.cam_xpos[sim.ids.camera[0]] + 1.5 * axis
        seen = cam.render(poses, sim.ids.camera[0]).astype(int)
        poses["animal_pos"][0, 0] = [-30.0, 0.0, 0.0]  # behind the drone
        empty = cam.render(poses, sim.ids.camera[0]).astype(int)
    diff = np.abs(seen - empty).sum(-1) > 30
    rows, cols = np.nonzero(diff)
    assert diff.sum() > 50 and 42 - 12 < rows.mean() < 42 + 12 and 42 - 12 < cols.mean() < 42 + 12  # about the centre
    assert diff[:10].sum() == 0 and diff[:, :10].sum() == 0  # and nothing else changed


def test_markers_are_not_seen_and_the_drones_are():
    assert SEEN_GROUPS == wildsim.core.names.GROUP_DRONE
    sim = Simulator(wildsim.resolve("paper-single"), 1, seed=0)
    with SceneCamera(sim.model, sim.ids) as cam:
        groups = np.asarray(cam.option.geomgroup)
    assert groups.tolist() == [1, 1, 1, 1, 0, 0]


def test_pixels_state_holds_the_state_observation_of_the_state_env():
    px = wildsim.make("paper-single", obs_type="pixels_state", width=64, height=48)
    st = wildsim.make("paper-single")
    assert set(px.observation_space) == {"pixels", "state"}
    assert px.observation_space["pixels"].shape == (48, 64, 3) and px.observation_space["state"] == st.observation_space
    a, _ = px.reset(seed=3)
    b, _ = st.reset(seed=3)
    np.testing.assert_array_equal(a["state"], b)
    action = np.array([0.0, 1.0, 0.0, 1.0, 0.5], np.float32)
    for _ in range(3):
        a, ra, *_ = px.step(action)
        b, rb, *_ = st.step(action)
    np.testing.assert_array_equal(a["state"], b)
    assert ra == rb and px.observation_space.contains(a)


def test_the_image_changes_as_the_drone_moves_and_one_seed_gives_the_same_images():
    def run(seed):
        env = wildsim.make("paper-single", obs_type="pixels")
        frames = [env.reset(seed=seed)[0]]
        for _ in range(10):
            frames.append(env.step(np.array([0.0, 1.0, 0.0, 1.0, 1.0], np.float32))[0])  # sideways, turning
        return np.stack(frames)

    a = run(5)
    assert np.abs(a[0].astype(int) - a[-1]).mean() > 2
    np.testing.assert_array_equal(a, run(5))


def test_vector_pixels_are_batched_and_final_obs_is_the_last_image_before_the_reset():
    n, steps = 3, 4
    vec = wildsim.make_vec("paper-single", num_envs=n, obs_type="pixels", autoreset_mode="SameStep",
                           **{"world.max_steps": steps})
    assert vec.single_observation_space.shape == (84, 84, 3)
    assert vec.observation_space == gym.spaces.Box(0, 255, (n, 84, 84, 3), np.uint8)
    single = wildsim.make("paper-single", obs_type="pixels", **{"world.max_steps": steps})
    obs, _ = vec.reset(seed=7)
    first, _ = single.reset(seed=7)  # env 0 of the vector env is seeded 7 as well
    np.testing.assert_array_equal(obs[0], first)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, n, 5)).astype(np.float32)
    for k in range(steps):
        obs, _, term, trunc, info = vec.step(actions[k])
        last, *_ = single.step(actions[k, 0])
    assert (term | trunc).all() and info["_final_obs"].all()
    final = np.stack(info["final_obs"])  # an object array of the envs' last images, as SyncVectorEnv gives it
    assert final.shape == (n, 84, 84, 3) and final.dtype == np.uint8
    np.testing.assert_array_equal(final[0], last)  # the episode's last image, not the reset's
    assert not np.array_equal(final[0], obs[0])
    assert vec.observation_space.contains(obs)
    vec.close()


def test_vector_pixels_next_step_return_the_last_image_then_the_reset_one():
    n, steps = 2, 3
    vec = wildsim.make_vec("paper-single", num_envs=n, obs_type="pixels", **{"world.max_steps": steps})
    single = wildsim.make("paper-single", obs_type="pixels", **{"world.max_steps": steps})
    vec.reset(seed=7)
    single.reset(seed=7)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, n, 5)).astype(np.float32)
    for k in range(steps):
        obs, _, term, trunc, _ = vec.step(actions[k])
        last, *_ = single.step(actions[k, 0])
    assert (term | trunc).all()
    np.testing.assert_array_equal(obs[0], last)  # NEXT_STEP: the ending step shows the episode's last image
    obs, rew, term, trunc, _ = vec.step(actions[0])
    first, _ = single.reset()
    np.testing.assert_array_equal(obs[0], first)  # and the step after it the new episode's first
    assert not (term | trunc).any() and (rew == 0).all()
    vec.close()


def test_vector_pixels_state_final_obs_is_a_dict_as_syncvectorenv_gives_it():
    vec = wildsim.make_vec(
        "paper-single", num_envs=2, obs_type="pixels_state", width=32, height=24, autoreset_mode="SameStep",
        **{"world.max_steps": 2}
    )
    vec.reset(seed=0)
    for _ in range(2):
        obs, *_, info = vec.step(np.zeros((2, 5), np.float32))
    for last in info["final_obs"]:  # each env's last observation, a dict
        assert set(last) == {"pixels", "state"}
        assert last["pixels"].shape == (24, 32, 3) and last["state"].shape == (20,)
    assert vec.observation_space.contains(obs)


def test_a_fleet_under_one_controller_sees_through_every_drones_camera():
    env = gym.make("wildsim/PaperMulti-v0", obs_type="pixels", width=32, height=32)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (2, 32, 32, 3) and not np.array_equal(obs[0], obs[1])
    one = gym.make("wildsim/PaperMulti-v0", obs_type="pixels", width=32, height=32, camera_name="drone1/camera")
    np.testing.assert_array_equal(one.reset(seed=0)[0], obs[1])


def test_bad_options_are_refused_by_name():
    with pytest.raises(ValueError, match="obs_type: one of 'state', 'pixels', 'pixels_state', got 'rgb'"):
        wildsim.make("paper-single", obs_type="rgb")
    with pytest.raises(ValueError, match="width: must be an int >= 1, got 0"):
        wildsim.make("paper-single", obs_type="pixels", width=0)
    with pytest.raises(
        ValueError, match="camera_name: the scene has no camera 'drone7/camera'; its cameras: overview, drone0/camera"
    ):
        wildsim.make_vec("paper-single", num_envs=2, obs_type="pixels", camera_name="drone7/camera")
    sim = Simulator(wildsim.resolve("paper-single"), 1, seed=0)
    with pytest.raises(ValueError, match="'state' has no pixels"):
        PixelObservations(sim, "state", gym.spaces.Box(0, 1, (1,)))


def test_render_takes_width_height_and_camera_name():
    env = wildsim.make("paper-single", render_mode="rgb_array")
    env.reset(seed=0)
    assert env.render().shape == (360, 1280, 3)  # the default: chase view | drone camera
    env.close()
    env = wildsim.make("paper-single", render_mode="rgb_array", width=320, height=180)
    env.reset(seed=0)
    assert env.render().shape == (180, 320, 3)  # the two panels, 160 wide each
    for name in camera_names(env.unwrapped.sim.model):
        cam = wildsim.make("paper-single", render_mode="rgb_array", camera_name=name, width=96, height=64)
        cam.reset(seed=0)
        img = cam.render()
        assert img.shape == (64, 96, 3) and img.std() > 1, name
    assert cam.spec.kwargs["camera_name"] == "drone0/camera" and cam.spec.make().render_mode == "rgb_array"
    square = wildsim.make("paper-single", render_mode="rgb_array", camera_name="overview")
    square.reset(seed=0)
    assert square.render().shape == (480, 480, 3)  # Gymnasium MuJoCo's default size
    with pytest.raises(
        ValueError, match="camera_name: the scene has no camera 'chase'; its cameras: overview, drone0/camera"
    ):
        wildsim.make("paper-single", render_mode="rgb_array", camera_name="chase")
    with pytest.raises(ValueError, match="width: the two-panel frame .* needs an even width, got 321"):
        wildsim.make("paper-single", render_mode="rgb_array", width=321)


def test_render_of_a_pixel_env_is_its_camera_with_the_markers():
    env = wildsim.make("paper-single", render_mode="rgb_array", obs_type="pixels", width=48, height=48)
    obs, _ = env.reset(seed=0)
    frame = env.render()
    assert frame.shape == obs.shape == (48, 48, 3)
    check_env(env.unwrapped)  # render checked too (the spec names the render mode)


def test_the_pages_pixel_example_runs():
    text = PAGE.read_text()
    section = text.split("## Pixel observations", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert len(blocks) == 1
    scope: dict = {}
    exec(compile(blocks[0], str(PAGE), "exec"), scope)  # noqa: S102 - our own documentation
    assert scope["obs"].shape == (84, 84, 3) and scope["batch"]["pixels"].shape == (8, 48, 128, 3)


def test_gymnasiums_add_render_observation_takes_the_rendered_camera():
    env = gym.wrappers.AddRenderObservation(
        wildsim.make("paper-single", render_mode="rgb_array", camera_name="drone0/camera", width=84, height=84)
    )
    obs, _ = env.reset(seed=0)
    assert env.observation_space.shape == obs.shape == (84, 84, 3) and obs.std() > 5
    obs, *_ = env.step(np.zeros(5, np.float32))
    assert env.observation_space.contains(obs)


def test_the_batched_pixels_equal_gymnasiums_syncvectorenv_of_single_envs():
    kw = {"num_envs": 2, "obs_type": "pixels", "width": 32, "height": 32}
    batched = gym.make_vec("wildsim/PaperSingle-v0", **kw)
    sync = gym.make_vec("wildsim/PaperSingle-v0", vectorization_mode="sync", **kw)
    assert type(sync).__name__ == "SyncVectorEnv" and sync.observation_space == batched.observation_space
    a, _ = batched.reset(seed=4)
    b, _ = sync.reset(seed=4)
    np.testing.assert_array_equal(a, b)
    actions = np.random.default_rng(1).uniform(-1, 1, (3, 2, 5)).astype(np.float32)
    for act in actions:
        a, *_ = batched.step(act)
        b, *_ = sync.step(act)
        np.testing.assert_array_equal(a, b)
