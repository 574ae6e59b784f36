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
"""

from __future__ import annotations

import dm_env
import numpy as np
from dm_env import specs

from wildsim.config import EnvConfig
from wildsim.interfaces.envs import MonitoringEnv


class MonitoringDmEnv(dm_env.Environment):
    """``dm_env.Environment`` over one ``wildsim.interfaces.envs.MonitoringEnv`` (see the module docstring).

    Args:
      cfg: a validated config (``wildsim.resolve``); one drone or a fleet under one controller.
      seed: the first episode's seed (None: fresh entropy).
    """

    def __init__(self, cfg: EnvConfig, seed: int | None = None):
        self.gym_env = MonitoringEnv(cfg)
        self._seed = seed
        self._needs_reset = True
        self.info: dict = {}
        obs, act = self.gym_env.observation_space, self.gym_env.action_space
        self._obs_spec = specs.BoundedArray(obs.shape, np.float32, obs.low, obs.high, name="observation")
        self._act_spec = specs.BoundedArray(act.shape, np.float32, act.low, act.high, name="action")

    def reset(self) -> dm_env.TimeStep:
        obs, self.info = self.gym_env.reset(seed=self._seed)
        self._seed = None  # later episodes continue the generator
        self._needs_reset = False
        return dm_env.restart(obs)

    def step(self, action) -> dm_env.TimeStep:
        if self._needs_reset:
            return self.reset()
        obs, reward, terminated, truncated, self.info = self.gym_env.step(action)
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
