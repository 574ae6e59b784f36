"""The live viewer without a window: the per-frame update writes the simulator's state into the viewer's MjData,
the loop runs against a stand-in for ``mujoco.viewer``'s handle, and the command fails in one line headless."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from wildsim.config import resolve
from wildsim.policies import baselines
from wildsim.view import viewer
from wildsim.view.render import RESPONSE_RGBA


def _live(**overrides) -> viewer.LiveEpisode:
    cfg = resolve("paper-multi", **{"world.max_steps": 3, **overrides})
    return viewer.LiveEpisode(cfg, baselines.policy(cfg, baselines.BaselineParams()), seed=0)


def test_each_frame_writes_the_simulator_state_into_the_viewer_data():
    live = _live()
    sim, ids, d = live.sim, live.sim.ids, live.data
    assert live.model is not sim.model  # marker colours go into the viewer's copy
    np.testing.assert_allclose(d.mocap_pos[ids.drone_mocap], sim.drones.pos[0])
    assert live.advance() is None
    np.testing.assert_allclose(d.mocap_pos[ids.drone_mocap], sim.drones.pos[0])
    np.testing.assert_allclose(d.mocap_pos[ids.animal_mocap], sim.animals.pos[0])
    np.testing.assert_allclose(d.xpos[ids.drone_body], sim.drones.pos[0], atol=1e-9)  # kinematics were run
    want = RESPONSE_RGBA[np.asarray(sim.animals.response[0])]
    np.testing.assert_allclose(live.model.geom_rgba[ids.animal_marker_geom], want, rtol=1e-6)


def test_episodes_follow_one_another_with_their_records():
    live = _live()
    assert [live.advance() is None for _ in range(2)] == [True, True]
    rec = live.advance()
    assert rec["length"] == 3 and rec["reason"] == "time_limit" and live.episodes == 1
    assert live.snap["step"] == 3  # the frame shows the episode's last state ...
    live.advance()
    assert live.snap["step"] == 1  # ... and the next frame is the next episode's first step
    left, right = live.text()
    assert left.splitlines()[0] == "episode" and right.splitlines()[0] == "2"
    assert "time_limit" in right.splitlines()[-1]


class _Handle:
    """What ``run`` uses of ``mujoco.viewer.Handle``; closes itself after ``frames`` syncs."""

    def __init__(self, frames: int):
        self.cam, self.opt = mujoco.MjvCamera(), mujoco.MjvOption()
        self.frames, self.syncs, self.texts = frames, 0, []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None

    def is_running(self) -> bool:
        return self.syncs <= self.frames

    def lock(self):
        return contextlib.nullcontext()

    def sync(self) -> None:
        self.syncs += 1

    def set_texts(self, texts) -> None:
        self.texts.append(texts)


@pytest.mark.parametrize("camera", viewer.CAMERAS)
def test_the_loop_steps_once_per_frame_until_the_window_closes(camera):
    live, handle, lines = _live(), _Handle(frames=4), []
    launched = {}

    def launch(model, data, **kwargs):
        launched.update(model=model, data=data, **kwargs)
        return handle

    steps = viewer.run(live, speed=1000.0, camera=camera, drone=1, launch=launch, log=lines.append)
    assert steps == 4 and launched["model"] is live.model and launched["data"] is live.data
    assert live.episodes == 1 and lines == ["episode 1: total reward " f"{live.record['total_reward']:.3f}, 3 steps, "
                                            "time_limit"]
    assert len(handle.texts) == 4 and handle.opt.geomgroup[3] and handle.opt.geomgroup[4]  # drones and markers
    if camera == "drone":
        assert handle.cam.type == mujoco.mjtCamera.mjCAMERA_FIXED and handle.cam.fixedcamid == live.sim.ids.camera[1]
    if camera == "chase":
        p, a = live.snap["drone_pos"][1], live.snap["animal_pos"][int(live.snap["target"][1])]
        np.testing.assert_allclose(handle.cam.lookat, 0.5 * (p + a))


def test_bad_arguments_are_refused_before_launching():
    live = _live()
    with pytest.raises(ValueError, match="speed"):
        viewer.run(live, speed=0.0, launch=lambda *a, **k: _Handle(1))
    with pytest.raises(ValueError, match="drone"):
        viewer.run(live, drone=2, launch=lambda *a, **k: _Handle(1))


def test_no_display_is_a_clear_error():
    with pytest.raises(viewer.NoDisplayError, match="DISPLAY"):
        viewer.check_display({}, platform="linux")
    viewer.check_display({"DISPLAY": ":0"}, platform="linux")
    viewer.check_display({}, platform="darwin")  # left to GLFW


def test_the_command_headless_says_so_in_one_line():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "WILDSIM_DEBUG")}
    out = subprocess.run([sys.executable, "-m", "eval.view", "--steps", "1"], capture_output=True, text=True,
                         timeout=300, env=env)
    assert out.returncode != 0 and "Traceback" not in out.stderr, out.stderr[-800:]
    assert out.stderr.strip().splitlines() == [out.stderr.strip()] and "no display" in out.stderr
