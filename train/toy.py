"""A toy task with the simulator's batched interface, on which every learner must learn in seconds.

``ToyReach``: each drone of each env holds a point ``x`` in the plane, started uniformly in
[-1, 1]^2; the action's first two entries move it by ``0.1 a`` (the rest is ignored); the reward is
``-|x|`` per step (team mean for several drones); episodes last ``max_steps`` steps and time out
(truncation). The observation is ``(x, 0, 0, 0)`` (the zero padding makes it 5 wide). A random
policy scores about -0.8 per step, the optimum about -0.15 (20 steps).

It keeps the learners' env contract, ``wildsim.interfaces.contract.BatchedEnv`` (as ``wildsim.sim.simulator.Simulator``
does), and adds ``episodes`` for evaluation (like ``wildsim.sim.evaluation.run_episodes``).
"""

from __future__ import annotations

import numpy as np
import pandas as pd


class ToyReach:
    N_DRONES = 1

    def __init__(self, n_envs: int = 16, seed: int = 0, max_steps: int = 20):
        n_drones = self.N_DRONES
        self.n_envs, self.n_drones, self.obs_size, self.max_steps = n_envs, n_drones, 5, max_steps
        self.rng = np.random.default_rng(seed)
        self.x = self.rng.uniform(-1, 1, (n_envs, n_drones, 2))
        self.t = np.zeros(n_envs, np.int64)
        self.ret = np.zeros(n_envs)
        self.obs = np.zeros((n_envs, n_drones, 5), np.float32)
        self._write_obs()

    def reset(self, seed: int | None = None) -> np.ndarray:
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.x = self.rng.uniform(-1, 1, (self.n_envs, self.n_drones, 2))
        self.t[:], self.ret[:] = 0, 0.0
        self._write_obs()
        return self.obs

    def _write_obs(self) -> None:
        self.obs[..., :2] = self.x

    def step(self, action: np.ndarray):
        act = np.clip(np.asarray(action, np.float64).reshape(self.n_envs, self.n_drones, 5), -1, 1)
        self.x = self.x + 0.1 * act[..., :2]
        rew = -np.linalg.norm(self.x, axis=-1).mean(axis=1)
        self.t += 1
        self.ret += rew
        trunc = self.t >= self.max_steps
        term = np.zeros(self.n_envs, bool)
        self._write_obs()
        info: dict = {}
        ids = np.flatnonzero(trunc)
        if ids.size:
            info["final_obs"] = self.obs[ids].copy()
            info["episode_ids"] = ids
            info["episode"] = {"total_reward": self.ret[ids] / self.max_steps}
            self.x[ids] = self.rng.uniform(-1, 1, (ids.size, self.n_drones, 2))
            self.t[ids], self.ret[ids] = 0, 0.0
            self._write_obs()
        return self.obs, rew, term, trunc, info

    def get_state(self) -> dict:
        return {"rng": self.rng.bit_generator.state, "x": self.x.copy(), "t": self.t.copy(), "ret": self.ret.copy()}

    def set_state(self, s: dict) -> None:
        self.rng.bit_generator.state = s["rng"]
        self.x, self.t, self.ret = s["x"].copy(), s["t"].copy(), s["ret"].copy()
        self._write_obs()

    @classmethod
    def episodes(cls, policy, episodes: int, first_seed: int = 0) -> pd.DataFrame:
        """Mean reward per step of ``episodes`` seeded episodes under ``policy(obs (E, D, 5))``."""
        env = cls(episodes, seed=first_seed)
        total = np.zeros(episodes)
        for _ in range(env.max_steps):
            _, rew, _, _, _ = env.step(policy(env.obs.copy()))
            total += rew
        return pd.DataFrame({"total_reward": total / env.max_steps})


class ToyFleet(ToyReach):
    """``ToyReach`` with two drones per env and their mean distance as the (team) reward."""

    N_DRONES = 2
