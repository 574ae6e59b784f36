"""One monitoring env as a ``dm_env.Environment`` (DeepMind's env API, as dm_control's suite and acme use).

    env = wildsim.make_dm("paper-single", seed=0, behaviour="ee")
    ts = env.reset()                        # TimeStep FIRST: reward and discount None
    while not ts.last():
        ts = env.step(np.zeros(env.action_spec().shape, np.float32))
    env.info["wildsim_episode"]             # the finished episode's record (reason by name)

Specs (``BoundedArray`` unless said):
- ``observation_spec()``: ``"observation"``, float32, ``(O,)`` for one drone, ``(D, O)`` for a fleet; bounds
  [-1, 1] except other drones' relative positions (unbounded); the layout is ``wildsim.sim.simulator.ObsLayout``.
- ``action_spec()``: ``"action"``, float32 in [-1, 1], ``(5,)`` or ``(D, 5)``
(``wildsim.interfaces.contract.ACTION_SIZE``).
- ``reward_spec()``: ``Array`` ``"reward"``, a float64 scalar, the team reward; ``discount_spec()``:
  ``"discount"``, float64 in [0, 1].

A ``LAST`` step has discount 0 when the episode terminated (target lost past grace, hard safety violation,
physics failure) and 1 when it was truncated at ``world.max_steps`` (a learner bootstraps from it).

``step()`` on a fresh env or after a ``LAST`` step starts a new episode and returns its ``FIRST`` step (the action
is ignored), as the dm_env contract asks. ``seed`` seeds the first episode; the later ones continue its generator,
so one seed gives one sequence of episodes. ``info`` is the last step's Gymnasium ``info`` (reward terms, the
paper's per-step quantities, the episode record), which dm_env's ``TimeStep`` has no place for.

dm_control (``docs/dm-control.md``): ``env.physics`` is a :class:`ScenePhysics`, a ``dm_control.mujoco.Physics`` of
the scene (``sim.model``, copied), posed after every reset and step as the simulator stands, in both fidelities (the
drones and animals are its mocap bodies; ``data.time`` is the episode's time, s), so dm_control's tools work on the
env as on a suite task::

    from dm_control import viewer
    from dm_control.suite.wrappers import pixels

    env = wildsim.make_dm("paper-single", seed=0)
    env.physics.render(height=240, width=320, camera_id="drone0/camera")    # any named camera (``cameras``)
    pixel_env = pixels.Wrapper(env, render_kwargs={"camera_id": "drone0/camera", "height": 84, "width": 84})
    viewer.launch(env, policy=lambda ts: np.zeros(5, np.float32))   # needs a display

The physics shows the simulation; it does not run it: the env's step is the simulator's (kinematic drones, or
MuJoCo quadrotors in their own ``mujoco.batch``), and ``physics.step()`` would change nothing the env reads.
``physics.render`` draws what a camera sees by default (geom groups 0 .. ``names.GROUP_DRONE``: no markers), and
any ``scene_option`` given.
"""

from __future__ import annotations

import copy

import dm_env
import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.mujoco import wrapper
from dm_env import specs

from wildsim.config import EnvConfig
from wildsim.interfaces.envs import MonitoringEnv
from wildsim.sim.simulator import Simulator
from wildsim.view.camera import camera_names
from wildsim.view.camera import scene_option as camera_option
from wildsim.view.render import write_state


class ScenePhysics(dm_mujoco.Physics):
    """The wildsim scene as a ``dm_control.mujoco.Physics``, posed by :func:`pose`.

    ``render()`` takes dm_control's arguments (``camera_id``: any name of :meth:`cameras` or an id; -1 the free
    camera); without a ``scene_option`` it draws what a camera sees (``wildsim.view.camera.SEEN_GROUPS``).
    """

    @classmethod
    def of_scene(cls, model: mujoco.MjModel) -> ScenePhysics:
        """A physics of a copy of ``model`` (``sim.model``; the pose writes cameras' fields of view and marker
        colours into the copy)."""
        return cls.from_model(wrapper.MjModel(copy.deepcopy(model)))

    def cameras(self) -> tuple[str, ...]:
        """The scene's camera names, in id order (``overview``, ``drone0/camera``, ...)."""
        return camera_names(self.model.ptr)

    def render(self, height=240, width=320, camera_id=-1, overlays=(), depth=False, segmentation=False,
               scene_option=None, render_flag_overrides=None, scene_callback=None):
        if isinstance(camera_id, str) and camera_id not in self.cameras():
            raise ValueError(f"camera_id: the scene has no camera {camera_id!r}; its cameras: "
                             f"{', '.join(self.cameras())}")
        if scene_option is None:
            scene_option = camera_option(option=wrapper.MjvOption())
        return super().render(height, width, camera_id, overlays, depth, segmentation, scene_option,
                              render_flag_overrides, scene_callback)


def pose(physics: ScenePhysics, sim: Simulator, env: int = 0) -> None:
    """Pose ``physics`` as env ``env`` of ``sim`` stands now: its drones, gimbals, animals, cameras' fields of view and
    marker colours (``wildsim.view.render.write_state``), ``data.time`` the episode's time (s), then ``mj_forward``."""
    write_state(physics.model.ptr, physics.data.ptr, sim.ids, {k: v[0] for k, v in sim.poses([env]).items()})
    physics.data.time = float(sim.step_count[env]) * float(sim.cfg.world.dt)
    physics.forward()


class MonitoringDmEnv(dm_env.Environment):
    """``dm_env.Environment`` over one ``wildsim.interfaces.envs.MonitoringEnv`` (see the module docstring).

    Args:
      cfg: a validated config (``wildsim.resolve``); one drone or a fleet under one controller.
      seed: the first episode's seed (None: fresh entropy).
    """

    def __init__(self, cfg: EnvConfig, seed: int | None = None):
        self.gym_env = MonitoringEnv(cfg)
        self._physics: ScenePhysics | None = None
        self._seed = seed
        self._needs_reset = True
        self.info: dict = {}
        obs, act = self.gym_env.observation_space, self.gym_env.action_space
        self._obs_spec = specs.BoundedArray(obs.shape, np.float32, obs.low, obs.high, name="observation")
        self._act_spec = specs.BoundedArray(act.shape, np.float32, act.low, act.high, name="action")

    @property
    def physics(self) -> ScenePhysics:
        """The scene as a ``dm_control.mujoco.Physics`` (see the module docstring), built on first use and posed
        after every reset and step from then on."""
        if self._physics is None:
            self._physics = ScenePhysics.of_scene(self.gym_env.sim.model)
            pose(self._physics, self.gym_env.sim)
        return self._physics

    def control_timestep(self) -> float:
        """Seconds of simulated time per step (``world.dt``), as dm_control's ``control.Environment`` says it."""
        return float(self.gym_env.cfg.world.dt)

    def _posed(self) -> None:
        if self._physics is not None:
            pose(self._physics, self.gym_env.sim)

    def reset(self) -> dm_env.TimeStep:
        obs, self.info = self.gym_env.reset(seed=self._seed)
        self._seed = None  # later episodes continue the generator
        self._needs_reset = False
        self._posed()
        return dm_env.restart(obs)

    def step(self, action) -> dm_env.TimeStep:
        if self._needs_reset:
            return self.reset()
        obs, reward, terminated, truncated, self.info = self.gym_env.step(action)
        self._posed()
        if terminated:
            self._needs_reset = True
            return dm_env.termination(reward, obs)
        if truncated:
            self._needs_reset = True
            return dm_env.truncation(reward, obs)
        return dm_env.transition(reward, obs)

    def observation_spec(self) -> specs.BoundedArray:
        return self._obs_spec

    def action_spec(self) -> specs.BoundedArray:
        return self._act_spec

    def close(self) -> None:
        self.gym_env.close()
        if self._physics is not None:
            self._physics.free()
            self._physics = None
