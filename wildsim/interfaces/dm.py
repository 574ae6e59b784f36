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

dm_control (``docs/dm-control.md``): ``env.physics`` is a ``wildsim.interfaces.physics.ScenePhysics``, a
``dm_control.mujoco.Physics`` of the scene (``sim.model``, copied), posed after every reset and step as the simulator
stands, in both fidelities (the drones and animals are its mocap bodies; ``data.time`` is the episode's time, s), so
dm_control's tools work on the env as on a suite task::

    from dm_control import viewer
    from dm_control.suite.wrappers import pixels

    env = wildsim.make_dm("paper-single", seed=0)
    env.physics.render(height=240, width=320, camera_id="drone0/camera")    # any named camera (``cameras``)
    pixel_env = pixels.Wrapper(env, render_kwargs={"camera_id": "drone0/camera", "height": 84, "width": 84})
    viewer.launch(env, policy=lambda ts: np.zeros(5, np.float32))   # needs a display

The physics shows the simulation; it does not run it: the env's step is the simulator's (kinematic drones, or
MuJoCo quadrotors in their own ``mujoco.batch``), and ``physics.step()`` would change nothing the env reads. It is
built on first use (dm_control, and its GL backend, are imported then).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import dm_env
import numpy as np
from dm_env import specs

from wildsim.config import EnvConfig
from wildsim.interfaces.envs import MonitoringEnv

if TYPE_CHECKING:
    from wildsim.interfaces.physics import ScenePhysics


class MonitoringDmEnv(dm_env.Environment):
    """``dm_env.Environment`` over one ``wildsim.interfaces.envs.MonitoringEnv``, with a dm_control ``physics`` of
    the scene (see the module docstring).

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
            from wildsim.interfaces.physics import ScenePhysics  # dm_control and its GL backend: on first use

            self._physics = ScenePhysics.of_scene(self.gym_env.sim.model)
            self._physics.pose(self.gym_env.sim)
        return self._physics

    def control_timestep(self) -> float:
        """Seconds of simulated time per step (``world.dt``), as dm_control's ``control.Environment`` says it."""
        return float(self.gym_env.cfg.world.dt)

    def _posed(self) -> None:
        if self._physics is not None:
            self._physics.pose(self.gym_env.sim)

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
