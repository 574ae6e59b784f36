"""Pixel observations: the drone camera's image as the observation of the Gymnasium and vector envs.

    env = wildsim.make("paper-single", obs_type="pixels")                  # Box(0, 255, (84, 84, 3), uint8)
    vec = wildsim.make_vec("paper-single", num_envs=8, obs_type="pixels_state", width=64, height=48)
    vec.observation_space["pixels"].shape, vec.observation_space["state"].shape   # (8, 48, 64, 3), (8, 20)

``obs_type`` (one of :data:`OBS_TYPES`):

| ``obs_type`` | observation |
|---|---|
| ``"state"`` (default) | the feature vector (``wildsim.sim.simulator.ObsLayout``) |
| ``"pixels"`` | ``Box(0, 255, (height, width, 3), uint8)``: the camera's RGB image |
| ``"pixels_state"`` | ``Dict({"pixels": ..., "state": ...})`` (the keys of Gymnasium's ``AddRenderObservation``) |

The image (``width`` x ``height``, default 84 x 84) is MuJoCo's offscreen rendering of camera ``camera_name``
(default: the drone's own, ``drone0/camera``), drawing what a camera sees: the ground, vegetation, animals and
drones, not the response-coloured markers (``wildsim.view.camera.SEEN_GROUPS``). A fleet under one controller without
``camera_name`` sees through every drone's camera: ``(D, height, width, 3)``. The vertical field of view is the
drone type's; the horizontal one is that times ``width / height`` (the sensing model's own horizontal field of view
spans ``tan(hfov / 2) / tan(vfov / 2)`` times its height, 2.75 for the paper's 140 x 90 deg camera: pick ``width``
and ``height`` in that ratio to see all it sees). The vector env batches it: ``(num_envs, ...)``; a finished episode's
last image is the step's observation (NEXT_STEP) or in ``info["final_obs"]`` (SAME_STEP; rendered from the
simulator's ``info["final_pose"]``, before its reset).
Rendering runs on the CPU in software GL unless ``MUJOCO_GL=egl`` finds a GPU: its cost, at 84 x 84, is in
``results/bench/pixels.json`` (``python -m wildsim.tools.bench --pixels``).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from wildsim.sim.simulator import Simulator
from wildsim.view.camera import SceneCamera, camera_id, check_size

OBS_TYPES = ("state", "pixels", "pixels_state")
PIXELS_KEY, STATE_KEY = "pixels", "state"
DEFAULT_SIZE = 84  # px, width and height of a pixel observation (as dm_control's and Atari's agents use)


def check_obs_type(obs_type: str) -> str:
    if obs_type not in OBS_TYPES:
        raise ValueError(f"obs_type: one of {', '.join(map(repr, OBS_TYPES))}, got {obs_type!r}")
    return obs_type


class PixelObservations:
    """The observations of every env of ``sim`` with pixels (``obs_type`` ``"pixels"`` or ``"pixels_state"``).

    Args:
      sim: the simulator whose envs are observed.
      obs_type: ``"pixels"`` or ``"pixels_state"``.
      state_space: one env's state observation space (``pixels_state``: the ``"state"`` entry).
      width, height: image size, px (None: :data:`DEFAULT_SIZE`).
      camera_name: the camera (None: each drone's own).

    Attributes:
      single_space: one env's observation space. cameras: the camera ids drawn, one image each.
      image_shape: ``(height, width, 3)``, or ``(D, height, width, 3)`` for a fleet's cameras.
    """

    def __init__(
        self,
        sim: Simulator,
        obs_type: str,
        state_space: spaces.Box,
        width: int | None = None,
        height: int | None = None,
        camera_name: str | None = None,
    ):
        if check_obs_type(obs_type) == "state":
            raise ValueError("obs_type: 'state' has no pixels")
        self.obs_type = obs_type
        w, h = check_size(DEFAULT_SIZE if width is None else width, DEFAULT_SIZE if height is None else height)
        self.cameras = (
            np.array([camera_id(sim.model, camera_name)])
            if camera_name is not None
            else np.asarray(sim.ids.camera, dtype=np.int64)
        )
        self.image_shape = (h, w, 3) if len(self.cameras) == 1 else (len(self.cameras), h, w, 3)
        self.camera = SceneCamera(sim.model, sim.ids, w, h)
        image = spaces.Box(0, 255, self.image_shape, np.uint8)
        self.single_space = image if obs_type == "pixels" else spaces.Dict({PIXELS_KEY: image, STATE_KEY: state_space})

    def images(self, poses: dict) -> np.ndarray:
        """``(n,) + image_shape`` uint8: each env of ``poses`` (``Simulator.poses``) through each camera."""
        n = len(poses["drone_pos"])
        out = np.empty((n, len(self.cameras)) + self.image_shape[-3:], np.uint8)
        for e in range(n):
            self.camera.pose(poses, e)
            for k, cam in enumerate(self.cameras):
                self.camera.draw(cam, out=out[e, k])
        return out.reshape((n,) + self.image_shape)

    def observe(self, state: np.ndarray, poses: dict):
        """The batched observations of ``n`` envs from their ``(n, ...)`` state observations and poses."""
        pixels = self.images(poses)
        return pixels if self.obs_type == "pixels" else {PIXELS_KEY: pixels, STATE_KEY: state}

    def close(self) -> None:
        self.camera.close()


def make(
    sim: Simulator,
    obs_type: str,
    state_space: spaces.Box,
    width: int | None = None,
    height: int | None = None,
    camera_name: str | None = None,
) -> PixelObservations | None:
    """The pixel observations of ``obs_type``, or None for ``"state"`` (the arguments as :class:`PixelObservations`)."""
    if check_obs_type(obs_type) == "state":
        return None
    return PixelObservations(sim, obs_type, state_space, width, height, camera_name)


def unbatch(obs, i: int = 0):
    """Env ``i`` of batched observations (an array or a dict of arrays)."""
    return {k: v[i] for k, v in obs.items()} if isinstance(obs, dict) else obs[i]
