"""rsl-rl ``VecEnv`` adapter over the batched simulator (single drone per env).

``get_observations()`` returns a TensorDict with the groups ``policy`` and ``critic`` (the same
(num_envs, obs) tensor: the paper's critic sees what the actor sees). ``step`` auto-resets finished
envs in the same call and reports ``extras["time_outs"]`` (truncation, where learners bootstrap)
and ``extras["log"]`` (episode means, namespaced ``/episode/...``, and reward terms ``/reward/...``).
``get_state`` / ``set_state`` snapshot and restore the wrapped env and the episode-length counters, so a
resumed PPO run continues exactly.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from wildsim.config import ConfigError, EnvConfig, to_dict
from wildsim.interfaces.contract import ACTION_SIZE, BatchedEnv
from wildsim.sim.simulator import Simulator


class RslRlVecEnv(VecEnv):
    def __init__(self, cfg: EnvConfig | None, num_envs: int, seed: int | None = None, device: str = "cpu",
                 sim: BatchedEnv | None = None):
        """``sim``: a single-drone ``contract.BatchedEnv`` to wrap instead (``cfg`` None; ``train.toy``)."""
        if sim is None and cfg.n_drones != 1:
            raise ConfigError(f"drones: the rsl-rl adapter is single-drone, got {cfg.n_drones} drones")
        self.sim: BatchedEnv = Simulator(cfg, n_envs=num_envs, seed=seed) if sim is None else sim
        self.num_envs = num_envs
        self.num_actions = ACTION_SIZE
        self.max_episode_length = self.sim.max_steps
        self.device = torch.device(device)
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long, device=self.device)
        self.cfg = {} if cfg is None else to_dict(cfg) if dataclasses.is_dataclass(cfg) else cfg
        self._obs = self._wrap(self.sim.obs)

    def _wrap(self, obs: np.ndarray) -> TensorDict:
        t = torch.as_tensor(obs[:, 0, :].copy(), device=self.device)
        return TensorDict({"policy": t, "critic": t}, batch_size=[self.num_envs], device=self.device)

    def get_observations(self) -> TensorDict:
        return self._obs

    def reset(self, seed: int | None = None) -> TensorDict:
        self._obs = self._wrap(self.sim.reset(seed=seed))
        self.episode_length_buf.zero_()
        return self._obs

    def get_state(self) -> dict:
        return {"sim": self.sim.get_state(), "episode_length_buf": self.episode_length_buf.clone()}

    def set_state(self, state: dict) -> None:
        self.sim.set_state(state["sim"])
        self.episode_length_buf[:] = torch.as_tensor(state["episode_length_buf"])
        self._obs = self._wrap(self.sim.obs)

    def step(self, actions: torch.Tensor):
        act = actions.detach().to("cpu").numpy().astype(np.float64)
        if act.shape != (self.num_envs, self.num_actions):
            raise ValueError(f"action: expected shape {(self.num_envs, self.num_actions)}, got {tuple(act.shape)}")
        obs, rew, term, trunc, info = self.sim.step(act[:, None, :])
        self._obs = self._wrap(obs)
        done = term | trunc
        self.episode_length_buf += 1
        self.episode_length_buf[torch.as_tensor(done)] = 0
        log = {f"/reward/{k}": float(np.mean(v)) for k, v in info.get("reward_terms", {}).items()}
        log["/physics/failures"] = float(np.sum(info.get("physics_failure", 0)))  # dynamic fidelity
        log["/physics/thrust_saturated"] = float(np.mean(info.get("thrust_saturated", 0)))
        if "episode" in info:
            for k in ("total_reward", "distance_reward", "disturbance_penalty", "length"):
                if k in info["episode"]:
                    log[f"/episode/{k}"] = float(np.mean(info["episode"][k]))
        extras = {"time_outs": torch.as_tensor(trunc, device=self.device), "log": log}
        return (self._obs, torch.as_tensor(rew, dtype=torch.float32, device=self.device),
                torch.as_tensor(done, device=self.device), extras)
