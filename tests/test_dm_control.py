"""dm_control over the dm_env adapter (``wildsim.interfaces.dm``): its ``physics`` a ``dm_control.mujoco.Physics`` of
the scene kept in step with the simulator, driven headless (EGL, conftest.py) by dm_control's own code: the pixels
wrapper, the viewer's runtime and renderer, ``physics.render``. docs/dm-control.md's examples run here too."""

from __future__ import annotations

import collections
import re
import types
from pathlib import Path

import dm_env
import numpy as np
import pytest
from dm_control import _render
from dm_control import mujoco as dm_mujoco
from dm_control.suite.wrappers import pixels
from dm_control.viewer import renderer, runtime, user_input, util
from dm_control.viewer import viewer as viewer_lib

import wildsim
from wildsim.interfaces.physics import ScenePhysics

PAGE = Path(__file__).resolve().parent.parent / "docs" / "dm-control.md"
CAMERA = "drone0/camera"
SIDEWAYS = np.array([0.0, 1.0, 0.0, 1.0, 1.0], np.float32)  # lateral at full speed, turning the camera


@pytest.fixture(scope="module", autouse=True)
def gl():
    env = wildsim.make_dm("paper-single", seed=0)
    try:
        env.physics.render(16, 16)
    except Exception as e:  # noqa: BLE001  (no offscreen GL on this machine)
        pytest.skip(f"offscreen GL unavailable: {e}")


def test_pixels_wrapper_gives_the_drone_cameras_image_and_it_changes_as_the_drone_moves():
    env = pixels.Wrapper(
        wildsim.make_dm("paper-single", seed=0),
        pixels_only=True,
        render_kwargs={"camera_id": CAMERA, "height": 84, "width": 84},
    )
    spec = env.observation_spec()
    assert isinstance(spec, collections.OrderedDict) and list(spec) == ["pixels"]
    assert spec["pixels"].shape == (84, 84, 3) and spec["pixels"].dtype == np.uint8
    ts = env.reset()
    frames = [ts.observation["pixels"]]
    for _ in range(10):
        ts = env.step(SIDEWAYS)
        frames.append(ts.observation["pixels"])
    first, last = frames[0].astype(int), frames[-1].astype(int)
    assert frames[0].shape == (84, 84, 3) and frames[0].dtype == np.uint8
    assert first.std() > 5 and last.std() > 5  # not a constant image: sky and checkered ground
    assert np.abs(first - last).mean() > 2  # the view moved with the drone
    # It is the drone camera's image: the same pose seen through the overview camera is another picture.
    overview = env.physics.render(84, 84, camera_id="overview").astype(int)
    assert np.abs(overview - last).mean() > 10
    np.testing.assert_array_equal(env.physics.render(84, 84, camera_id=CAMERA), frames[-1])


def test_pixels_wrapper_keeps_the_state_observation():
    env = pixels.Wrapper(
        wildsim.make_dm("paper-single", seed=1),
        pixels_only=False,
        render_kwargs={"camera_id": CAMERA, "height": 48, "width": 64},
    )
    spec = env.observation_spec()
    assert list(spec) == ["state", "pixels"] and spec["state"].shape == (20,)
    plain = wildsim.make_dm("paper-single", seed=1)
    a, b = env.reset(), plain.reset()
    np.testing.assert_array_equal(a.observation["state"], b.observation)
    assert a.observation["pixels"].shape == (48, 64, 3)
    a, b = env.step(SIDEWAYS), plain.step(SIDEWAYS)
    np.testing.assert_array_equal(a.observation["state"], b.observation)
    assert a.reward == b.reward


@pytest.mark.parametrize("fidelity", ["kinematic", "dynamic"])
def test_physics_is_the_scene_in_step_with_the_simulator(fidelity):
    env = wildsim.make_dm("paper-single", seed=0, fidelity=fidelity, **{"world.max_steps": 6})
    physics = env.physics
    assert isinstance(physics, dm_mujoco.Physics) and isinstance(physics, ScenePhysics)
    sim, ids = env.gym_env.sim, env.gym_env.sim.ids
    assert physics.model.ptr is not sim.model  # its own copy: rendering never touches the simulator's
    env.reset()
    assert physics.data.time == 0.0
    for k in range(1, 6):
        env.step(SIDEWAYS)
        body = physics.named.data.xpos["drone0/drone"]
        np.testing.assert_allclose(body, sim.drones.pos[0, 0], atol=1e-12)  # the drone body where the simulator has it
        np.testing.assert_allclose(physics.data.xquat[ids.drone_body[0]], sim.drone_quat()[0, 0], atol=1e-12)
        np.testing.assert_allclose(physics.data.mocap_pos[ids.animal_mocap[0]], sim.animals.pos[0, 0], atol=1e-12)
        assert physics.data.time == pytest.approx(k * env.control_timestep())
    if fidelity == "dynamic":  # the airframe tilts as it accelerates sideways
        q = physics.data.xquat[ids.drone_body[0]]
        assert abs(q[1]) + abs(q[2]) > 1e-3
    ts = env.step(SIDEWAYS)
    assert ts.last()
    assert env.step(SIDEWAYS).first() and physics.data.time == 0.0  # a new episode: time starts again
    env.close()


def test_physics_renders_every_named_camera_and_names_them_for_an_unknown_one():
    env = wildsim.make_dm("paper-multi", seed=0)
    env.reset()
    physics = env.physics
    assert physics.cameras() == ("overview", "drone0/camera", "drone1/camera")
    images = {}
    for cam_id, name in enumerate(physics.cameras()):
        images[name] = physics.render(60, 80, camera_id=name)
        assert images[name].shape == (60, 80, 3) and images[name].std() > 1, name
        np.testing.assert_array_equal(physics.render(60, 80, camera_id=cam_id), images[name])
    assert not np.array_equal(images["drone0/camera"], images["drone1/camera"])
    assert physics.render(60, 80).shape == (60, 80, 3)  # -1: the free camera
    depth = physics.render(60, 80, camera_id=CAMERA, depth=True)
    assert depth.shape == (60, 80) and np.all(depth > 0)
    with pytest.raises(
        ValueError,
        match="camera_id: the scene has no camera 'chase'; its cameras: overview, drone0/camera, drone1/camera",
    ):
        physics.render(camera_id="chase")


def test_the_viewer_flies_a_policy_and_draws_the_drone_camera():
    """What ``dm_control.viewer.launch(env, policy)`` does each frame, without its window: dm_control's runtime ticks
    (a reset, then the policy's steps for the elapsed time) and dm_control's viewer draws the physics offscreen, with
    its own key bindings (``]`` cycles the scene's cameras) driven through its input map."""
    env = wildsim.make_dm("paper-single", seed=0, **{"world.max_steps": 8})
    seen: list[dm_env.TimeStep] = []

    def policy(ts):
        seen.append(ts)
        return SIDEWAYS

    rt = runtime.Runtime(env, policy)
    physics = env.physics
    keyboard = types.SimpleNamespace(on_key=util.QuietSet())
    mouse = types.SimpleNamespace(
        on_click=util.QuietSet(), on_double_click=util.QuietSet(), on_move=util.QuietSet(), on_scroll=util.QuietSet()
    )
    view = renderer.OffScreenRenderer(physics.model, _render.Renderer(max_width=96, max_height=64))
    viewer = viewer_lib.Viewer(renderer.Viewport(96, 64), mouse, keyboard)
    viewer.initialize(physics, view, touchpad=False)

    def frame(paused: bool = False, elapsed: float = 0.2) -> np.ndarray:  # Application._tick
        with viewer.perturbation.apply(paused):
            rt.tick(elapsed, paused)  # 0.2 s of real time at x1: two 0.1 s steps
        viewer.render()
        return view.pixels.copy()

    def press(key) -> None:
        for handler in list(keyboard.on_key):
            handler(key, user_input.PRESS, 0)

    try:
        free = frame()
        press(user_input.KEY_RIGHT_BRACKET)  # overview
        press(user_input.KEY_RIGHT_BRACKET)  # drone0/camera
        assert viewer.camera.name == CAMERA
        frames = [frame() for _ in range(2)]
        assert rt.state == runtime.State.RUNNING and physics.data.time == pytest.approx(0.6)
        assert seen[0].first() and len(seen) == 6
        assert frames[0].shape == (64, 96, 3) and frames[0].std() > 1
        assert np.abs(frames[0].astype(int) - free).mean() > 5  # another camera than the free one
        assert np.abs(frames[0].astype(int) - frames[-1]).mean() > 1  # the view moves with the drone
        np.testing.assert_array_equal(frames[-1], physics.render(64, 96, camera_id=CAMERA))
        for _ in range(2):  # the episode ends at step 8: the runtime stops, as the viewer's does
            frame()
        assert rt.state == runtime.State.STOPPED and len(seen) == 8
        rt.restart()
        frame(elapsed=0.1)
        assert rt.state == runtime.State.RUNNING and physics.data.time == pytest.approx(0.1)
        paused = frame(paused=True)  # paused: the runtime calls mj_forward on the physics, which keeps the pose
        assert physics.data.time == pytest.approx(0.1)
        np.testing.assert_array_equal(paused, physics.render(64, 96, camera_id=CAMERA))
    finally:
        view.release()


def test_the_pages_examples_run(monkeypatch):
    """docs/dm-control.md's Python blocks, in order, in one namespace; ``viewer.launch`` (which opens a window) is
    replaced by the viewer's runtime ticking the same env and policy for a few frames."""
    from dm_control import viewer

    launched = {}

    def launch(environment_loader, policy=None, **_):
        env = (
            environment_loader()
            if callable(environment_loader) and not isinstance(environment_loader, dm_env.Environment)
            else environment_loader
        )
        rt = runtime.Runtime(env, policy)
        for _ in range(3):
            rt.tick(0.2, False)
        launched["time"] = env.physics.data.time

    monkeypatch.setattr(viewer, "launch", launch)
    blocks = re.findall(r"```python\n(.*?)```", PAGE.read_text(), re.S)
    assert len(blocks) == 3
    scope: dict = {}
    for code in blocks:
        exec(compile(code, str(PAGE), "exec"), scope)  # noqa: S102 - our own documentation
    assert launched["time"] == pytest.approx(0.6)
    assert scope["ts"].observation["pixels"].shape == (84, 84, 3)
    assert scope["image"].shape == (240, 320, 3)
