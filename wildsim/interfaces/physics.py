"""The wildsim scene as a ``dm_control.mujoco.Physics``, posed as the simulator stands (``wildsim.interfaces.dm``'s
``physics``; ``docs/dm-control.md``).

``ScenePhysics.render`` draws what a camera sees by default (geom groups 0 .. ``names.GROUP_DRONE``: the ground,
vegetation, animals and drones, no markers), and any ``scene_option`` given.
"""

from __future__ import annotations

import copy

import mujoco
from dm_control import mujoco as dm_mujoco
from dm_control.mujoco import wrapper

from wildsim.sim.simulator import Simulator
from wildsim.view.camera import camera_names
from wildsim.view.camera import scene_option as camera_option
from wildsim.view.render import write_state


class ScenePhysics(dm_mujoco.Physics):
    """The wildsim scene as a ``dm_control.mujoco.Physics``, posed by :meth:`pose`.

    ``render()`` takes dm_control's arguments (``camera_id``: any name of :meth:`cameras` or an id; -1 the free
    camera); without a ``scene_option`` it draws what a camera sees (``wildsim.view.camera.SEEN_GROUPS``).
    """

    @classmethod
    def of_scene(cls, model: mujoco.MjModel) -> ScenePhysics:
        """A physics of a copy of ``model`` (``sim.model``; the pose writes cameras' fields of view and marker
        colours into the copy)."""
        return cls.from_model(wrapper.MjModel(copy.deepcopy(model)))

    def pose(self, sim: Simulator, env: int = 0) -> None:
        """Pose the scene as env ``env`` of ``sim`` stands now: its drones, gimbals, animals, cameras' fields of view
        and marker colours (``wildsim.view.render.write_state``), ``data.time`` the episode's time (s), then
        ``mj_forward``."""
        write_state(self.model.ptr, self.data.ptr, sim.ids, {k: v[0] for k, v in sim.poses([env]).items()})
        self.data.time = float(sim.step_count[env]) * float(sim.cfg.world.dt)
        self.forward()

    def cameras(self) -> tuple[str, ...]:
        """The scene's camera names, in id order (``overview``, ``drone0/camera``, ...)."""
        return camera_names(self.model.ptr)

    def render(
        self,
        height=240,
        width=320,
        camera_id=-1,
        overlays=(),
        depth=False,
        segmentation=False,
        scene_option=None,
        render_flag_overrides=None,
        scene_callback=None,
    ):
        if isinstance(camera_id, str) and camera_id not in self.cameras():
            raise ValueError(
                f"camera_id: the scene has no camera {camera_id!r}; its cameras: {', '.join(self.cameras())}"
            )
        if scene_option is None:
            scene_option = camera_option(option=wrapper.MjvOption())
        return super().render(
            height, width, camera_id, overlays, depth, segmentation, scene_option, render_flag_overrides, scene_callback
        )
