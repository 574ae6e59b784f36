"""Gymnasium, PettingZoo and rsl-rl interfaces over the batched ``Simulator``.

* ``MonitoringEnv``: one env, one drone (``gymnasium.Env``); observation ``(obs,)``, action ``(5,)``.
* ``MonitoringVectorEnv``: ``num_envs`` envs (``gymnasium.vector.VectorEnv``, same-step autoreset: the
  last observation of a finished episode is ``info["final_obs"]`` where ``info["_final_obs"]``).
  With several drones the single spaces are ``(D, obs)`` and ``(D, 5)`` (one controller for the fleet).
* ``MonitoringParallelEnv``: a fleet as a PettingZoo ``ParallelEnv``, agents ``drone0``, ``drone1``, ...,
  each with its local observation and the team reward.

Actions outside [-1, 1] are clipped; NaN/inf or a wrong shape raise ``ValueError`` naming ``action``.
See ``wildsim.sim.ObsLayout`` for the observation table.
"""

from __future__ import annotations

import functools
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from pettingzoo import ParallelEnv

from wildsim.config import ConfigError, EnvConfig
from wildsim.contract import ACTION_SIZE
from wildsim.sim import ObsLayout, Simulator


def _obs_space(layout: ObsLayout) -> spaces.Box:
    """Every feature lies in [-1, 1] except other drones' relative positions (unbounded)."""
    low = -np.ones(layout.size, np.float32)
    low[layout.others] = -np.inf
    return spaces.Box(low, -low, (layout.size,), np.float32)


def _act_space(shape: tuple[int, ...] = (ACTION_SIZE,)) -> spaces.Box:
    return spaces.Box(-1.0, 1.0, shape, np.float32)


def _env_info(info: dict, i: int) -> dict:
    """The info of env ``i`` of a batched info dict (scalars as floats)."""
    out: dict[str, Any] = {}
    for k, v in info.items():
        if k in ("episode", "episode_ids", "final_obs", "_final"):
            continue
        if isinstance(v, dict):
            out[k] = {kk: float(vv[i]) for kk, vv in v.items()}
        else:
            out[k] = v[i].item() if np.ndim(v[i]) == 0 else np.array(v[i])
    if "episode" in info:
        where = np.nonzero(info["episode_ids"] == i)[0]
        if where.size:
            out["episode"] = {k: v[where[0]].item() for k, v in info["episode"].items()}
    return out


class _Rendering:
    """``render()`` (rgb_array: chase view | drone camera) and ``close()`` for the single-sim envs."""

    render_mode: str | None
    sim: Simulator
    _last_info: dict | None
    _renderer = None

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from wildsim import render

        if self._renderer is None:
            self._renderer = render.EpisodeRenderer(self.sim.model, self.sim.ids)
        return self._renderer.render(render.snapshot(self.sim, self._last_info))

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class MonitoringEnv(_Rendering, gym.Env):
    """Single-drone monitoring as a Gymnasium env (observation table: ``wildsim.sim.ObsLayout``)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, cfg: EnvConfig, render_mode: str | None = None):
        if cfg.n_drones != 1:
            raise ConfigError(f"drones: make() is single-drone, got {cfg.n_drones} drones; use make_parallel()")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: must be None or 'rgb_array', got {render_mode!r}")
        self.cfg = cfg
        self.render_mode = render_mode
        self.sim = Simulator(cfg, n_envs=1, seed=None, autoreset=False)
        self.observation_space = _obs_space(self.sim.layout)
        self.action_space = _act_space()
        self._last_info: dict | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs = self.sim.reset(seed=seed)
        self._last_info = None
        return obs[0, 0].copy(), {}

    def step(self, action):
        act = np.asarray(action, dtype=np.float64)
        if act.shape != (ACTION_SIZE,):
            raise ValueError(f"action: expected shape ({ACTION_SIZE},), got {act.shape}")
        obs, rew, term, trunc, info = self.sim.step(act[None, None])
        self._last_info = info
        return obs[0, 0].copy(), float(rew[0]), bool(term[0]), bool(trunc[0]), _env_info(info, 0)



class MonitoringVectorEnv(VectorEnv):
    """``num_envs`` episodes stepped by one batched simulator (same-step autoreset)."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, cfg: EnvConfig, num_envs: int):
        self.cfg = cfg
        self.sim = Simulator(cfg, n_envs=num_envs, seed=None)
        self.num_envs = num_envs
        d = cfg.n_drones
        self._shape = (self.sim.obs_size,) if d == 1 else (d, self.sim.obs_size)
        one = _obs_space(self.sim.layout)
        self.single_observation_space = (one if d == 1 else spaces.Box(
            np.broadcast_to(one.low, self._shape), np.broadcast_to(one.high, self._shape), self._shape, np.float32))
        self.single_action_space = _act_space((ACTION_SIZE,) if d == 1 else (d, ACTION_SIZE))
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        obs = self.sim.reset(seed=seed)
        return obs.reshape((self.num_envs,) + self._shape).copy(), {}

    def step(self, actions):
        act = np.asarray(actions, dtype=np.float64)
        want = (self.num_envs,) + self.single_action_space.shape
        if act.shape != want:
            raise ValueError(f"action: expected shape {want}, got {act.shape}")
        obs, rew, term, trunc, info = self.sim.step(act.reshape(self.num_envs, self.cfg.n_drones, ACTION_SIZE))
        out = {k: v for k, v in info.items() if k not in ("episode", "episode_ids", "final_obs", "_final")}
        if "episode" in info:
            ids = info["episode_ids"]
            final = np.zeros((self.num_envs,) + self._shape, np.float32)
            final[ids] = info["final_obs"].reshape((len(ids),) + self._shape)
            mask = np.zeros(self.num_envs, bool)
            mask[ids] = True
            out["final_obs"], out["_final_obs"] = final, mask
            ep = {}
            for k, v in info["episode"].items():
                full = np.zeros(self.num_envs, v.dtype)
                full[ids] = v
                ep[k] = full
            out["episode"], out["_episode"] = ep, mask
        return obs.reshape((self.num_envs,) + self._shape).copy(), rew.copy(), term.copy(), trunc.copy(), out


class MonitoringParallelEnv(_Rendering, ParallelEnv):
    """A fleet monitoring its animals: PettingZoo parallel API, team reward for every agent."""

    metadata = {"render_modes": ["rgb_array"], "name": "wildsim_monitoring_v0"}

    def __init__(self, cfg: EnvConfig, render_mode: str | None = None):
        self.cfg = cfg
        self.render_mode = render_mode
        self.sim = Simulator(cfg, n_envs=1, seed=None, autoreset=False)
        self.possible_agents = [f"drone{i}" for i in range(cfg.n_drones)]
        self.agents: list[str] = []
        self._last_info: dict | None = None

    @functools.cache  # noqa: B019 - spaces must be the same object each call
    def observation_space(self, agent: str) -> spaces.Box:
        return _obs_space(self.sim.layout)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        return _act_space()

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs = self.sim.reset(seed=seed)
        self.agents = list(self.possible_agents)
        return {a: obs[0, i].copy() for i, a in enumerate(self.agents)}, {a: {} for a in self.agents}

    def step(self, actions: dict[str, np.ndarray]):
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"action: missing actions for agents {missing}")
        act = np.zeros((1, self.cfg.n_drones, ACTION_SIZE))
        for i, a in enumerate(self.possible_agents):
            if a in actions:
                x = np.asarray(actions[a], dtype=np.float64)
                if x.shape != (ACTION_SIZE,):
                    raise ValueError(f"action: agent {a} expected shape ({ACTION_SIZE},), got {x.shape}")
                act[0, i] = x
        obs, rew, term, trunc, info = self.sim.step(act)
        self._last_info = info
        shared = _env_info(info, 0)
        agents = self.agents
        out = ({a: obs[0, i].copy() for i, a in enumerate(agents)}, {a: float(rew[0]) for a in agents},
               {a: bool(term[0]) for a in agents}, {a: bool(trunc[0]) for a in agents},
               {a: shared for a in agents})
        if term[0] or trunc[0]:
            self.agents = []
        return out

