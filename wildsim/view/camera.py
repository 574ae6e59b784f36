"""Images from any named camera of the scene, rendered offscreen with MuJoCo: the pixel observations of the envs
(``wildsim.interfaces.pixels``) and ``render()`` of one camera (``render_mode="rgb_array", camera_name=...``).

    cam = SceneCamera(sim.model, sim.ids, width=84, height=84)
    img = cam.render(sim.poses([0]), camera_id(sim.model, "drone0/camera"))   # (84, 84, 3) uint8

A :class:`SceneCamera` works on its own copy of the scene: each image poses the copy as the simulator's poses say
(``Simulator.poses``, through ``wildsim.view.render.write_state``) and draws it; the simulator is never touched.
The cameras are the scene's: one per drone (``drone{i}/camera``, on its gimbal, pitched down, with the vertical
field of view of the drone's type this episode; its horizontal one is that times the image's aspect) and
``overview`` (fixed, high above the origin).
"""

from __future__ import annotations

import os

import mujoco  # the rendering backend (MUJOCO_GL) is chosen once, in wildsim/__init__.py, before MuJoCo loads
import numpy as np

from wildsim.core import names
from wildsim.view.render import rendering_model, write_state
from wildsim.world.scene import SceneIds

SEEN_GROUPS = names.GROUP_DRONE
"""Geom groups 0 .. ``SEEN_GROUPS`` are what a camera sees: the ground, vegetation, animals and drones; not the
response-coloured markers and the gimbal housing (``names.GROUP_VISUAL``) nor the drag bodies (``GROUP_AERO``)."""


def camera_names(model: mujoco.MjModel) -> tuple[str, ...]:
    """The names of the scene's cameras, in id order."""
    return tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) or "" for i in range(model.ncam))


def camera_id(model: mujoco.MjModel, name: str) -> int:
    """The id of the camera named ``name``; a ValueError listing the scene's cameras if there is none."""
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, str(name))
    if i < 0:
        raise ValueError(
            f"camera_name: the scene has no camera {name!r}; its cameras: {', '.join(camera_names(model))}"
        )
    return int(i)


def scene_option(groups: int = SEEN_GROUPS, option: mujoco.MjvOption | None = None) -> mujoco.MjvOption:
    """``option`` (a new ``MjvOption`` if None) drawing geom groups 0 .. ``groups`` and no others."""
    option = mujoco.MjvOption() if option is None else option
    option.geomgroup[:] = 0
    option.geomgroup[: groups + 1] = 1
    return option


def check_size(width, height, what: str = "") -> tuple[int, int]:
    """(width, height) as ints >= 1, or a ValueError naming them."""
    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{what}{name}: must be an int >= 1, got {v!r}")
    return int(width), int(height)


class SceneCamera:
    """Renders ``(height, width, 3)`` uint8 images of the scene's named cameras.

    Args:
      model: the scene (``sim.model``); copied (camera fields of view, marker colours and the rendering settings are
        written into the copy).
      ids: the scene ids (``sim.ids``).
      width, height: image size, pixels.
      groups: geom groups drawn, 0 .. ``groups`` (default :data:`SEEN_GROUPS`: what a camera sees;
        ``names.GROUP_VISUAL`` adds the markers, as the videos draw them).
      floor_grid: the floor's rendering grid spacing, m (as ``wildsim.view.render.EpisodeRenderer``: the same image,
        faster; None keeps the scene's).

    Raises:
      RuntimeError: no OpenGL context could be created (``MUJOCO_GL``: egl, osmesa or glfw).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        ids: SceneIds,
        width: int = 84,
        height: int = 84,
        groups: int = SEEN_GROUPS,
        samples: int = 0,
        floor_grid: float | None = 50.0,
    ):
        self.width, self.height = check_size(width, height)
        self.ids = ids
        self.model = m = rendering_model(model, self.width, self.height, samples, floor_grid)
        self.data = mujoco.MjData(m)
        self.option = scene_option(groups)
        try:
            self.renderer = mujoco.Renderer(m, self.height, self.width)
        except Exception as e:  # noqa: BLE001  (any GL backend error)
            raise RuntimeError(
                f"cannot create an offscreen OpenGL context (MUJOCO_GL="
                f"{os.environ.get('MUJOCO_GL')!r}; headless, it must be set, e.g. to egl, before "
                f"mujoco is first imported): {e}"
            ) from e

    def pose(self, poses: dict, env: int = 0) -> None:
        """Pose the copy as env ``env`` of ``poses`` (``Simulator.poses``: arrays with a leading env axis)."""
        write_state(self.model, self.data, self.ids, {k: v[env] for k, v in poses.items()})

    def draw(self, camera: int, out: np.ndarray | None = None) -> np.ndarray:
        """The image of camera ``camera`` (an id) of the scene as last posed; into ``out`` if given."""
        if self.renderer is None:
            raise RuntimeError("SceneCamera is closed")
        self.renderer.update_scene(self.data, camera=int(camera), scene_option=self.option)
        return self.renderer.render(out=out)

    def render(self, poses: dict, camera: int, env: int = 0) -> np.ndarray:
        """Pose env ``env`` of ``poses``, then the image of camera ``camera``."""
        self.pose(poses, env)
        return self.draw(camera)

    def close(self) -> None:
        if getattr(self, "renderer", None) is not None:
            self.renderer.close()
            self.renderer = None

    def __enter__(self) -> SceneCamera:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
