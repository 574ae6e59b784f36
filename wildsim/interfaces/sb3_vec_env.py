"""The Stable-Baselines3 ``VecEnv`` class over the batched simulator, ``WildsimVecEnv`` (its conventions:
``wildsim.interfaces.sb3``). This module needs Stable-Baselines3; ``wildsim.interfaces.sb3.vec_env_class`` imports it
on first use, so that the rest of wildsim does not."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from wildsim.config import EnvConfig
from wildsim.interfaces.contract import ACTION_SIZE
from wildsim.interfaces.envs import _env_info, _spaces
from wildsim.sim.simulator import Simulator
from wildsim.task.episode import INFO_KEY, named


class EnvView:
    """One env of a ``WildsimVecEnv`` as SB3's ``get_attr``/``set_attr``/``env_method`` see it."""

    def __init__(self, venv, index: int):  # venv: a WildsimVecEnv
        self._venv = venv
        self._index = index

    index = property(lambda self: self._index, doc="which env of the batch")
    cfg = property(lambda self: self._venv.cfg, doc="the resolved config (every env shares it)")
    render_mode = property(lambda self: self._venv.render_mode_requested)
    observation_space = property(lambda self: self._venv.observation_space)
    action_space = property(lambda self: self._venv.action_space)
    metadata = property(lambda self: {"render_modes": ["rgb_array"], "render_fps": 10})
    spec = property(lambda self: None)
    step_count = property(lambda self: int(self._venv.sim.step_count[self._index]), doc="steps into the episode")

    def render(self) -> np.ndarray | None:
        """This env's frame (chase view | drone camera), uint8 ``(H, 2 W, 3)``; None unless ``rgb_array``."""
        return self._venv._frame(self._index)


class WildsimVecEnv(VecEnv):
    """SB3 ``VecEnv`` of ``num_envs`` monitoring episodes stepped by one batched ``Simulator`` (see the module
    docstring for the conventions).

    Args:
      cfg: a resolved config (``wildsim.resolve``).
      num_envs: envs stepped together.
      seed: the first reset seeds env ``i`` with ``seed + i`` (None: fresh entropy; or ``seed()`` later).
      render_mode: None or ``"rgb_array"``.
      step_info: put each env's step quantities in its info (slower).
    """

    def __init__(self, cfg: EnvConfig, num_envs: int, seed: int | None = None, render_mode: str | None = None,
                 step_info: bool = False):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: must be None or 'rgb_array', got {render_mode!r}")
        self.cfg = cfg
        self.sim = Simulator(cfg, n_envs=num_envs, seed=None, autoreset=True)
        self.render_mode_requested = render_mode
        self.step_info = bool(step_info)
        self._shape, obs_space, act_space = _spaces(self.sim)
        self._views = [EnvView(self, i) for i in range(num_envs)]
        self._actions: np.ndarray | None = None
        self._last_info: dict | None = None
        self._renderer = None
        super().__init__(num_envs, obs_space, act_space)
        if seed is not None:
            self.seed(seed)

    # ----------------------------------------------------------------------------------
    # Reset and step.

    def reset(self) -> np.ndarray:
        options = [i for i, o in enumerate(self._options) if o]
        if options:
            raise ValueError(f"options: wildsim envs take no reset options, got {self._options[options[0]]!r} "
                             f"for env {options[0]}")
        seeded = [i for i, s in enumerate(self._seeds) if s is not None]
        if seeded:
            self.sim.reset(seed=[int(self._seeds[i]) for i in seeded], ids=np.array(seeded))
        rest = [i for i, s in enumerate(self._seeds) if s is None]
        if rest:
            self.sim.reset(ids=np.array(rest))
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._last_info = None
        return self._obs(self.sim.obs)

    def step_async(self, actions: np.ndarray) -> None:
        act = np.asarray(actions, dtype=np.float64)
        want = (self.num_envs,) + self.action_space.shape
        if act.shape != want:
            raise ValueError(f"action: expected shape {want}, got {act.shape}")
        self._actions = act

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait: call step_async(actions) first")
        act, self._actions = self._actions, None
        obs, rew, term, trunc, info = self.sim.step(act.reshape(self.num_envs, self.cfg.n_drones, ACTION_SIZE))
        self._last_info = info
        if self.step_info:
            infos = [_env_info(info, i) for i in range(self.num_envs)]
        else:
            infos = [{} for _ in range(self.num_envs)]
        for i, t in enumerate(trunc.tolist()):
            infos[i]["TimeLimit.truncated"] = t  # the simulator truncates only where it did not terminate
        if "episode" in info:
            rec = named(info["episode"])
            for j, i in enumerate(info["episode_ids"].tolist()):
                infos[i]["terminal_observation"] = info["final_obs"][j].reshape(self._shape)
                if not self.step_info:  # _env_info has added it already
                    infos[i][INFO_KEY] = {k: v[j] if v.dtype == object else v[j].item() for k, v in rec.items()}
        return self._obs(obs), rew.astype(np.float32), term | trunc, infos

    def _obs(self, obs: np.ndarray) -> np.ndarray:
        return obs.reshape((self.num_envs,) + self._shape).copy()

    # ----------------------------------------------------------------------------------
    # Per-env access.

    def _targets(self, indices) -> list[EnvView]:
        return [self._views[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(v, attr_name) for v in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        if isinstance(getattr(EnvView, attr_name, None), property):
            raise AttributeError(f"set_attr: {attr_name!r} is read-only: every env is a slice of one simulator "
                                 f"(build a new env with other settings)")
        for v in self._targets(indices):
            setattr(v, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return [getattr(v, method_name)(*method_args, **method_kwargs) for v in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    # ----------------------------------------------------------------------------------
    # Rendering.

    def _frame(self, i: int) -> np.ndarray | None:
        if self.render_mode_requested != "rgb_array":
            return None
        from wildsim.view import render

        if self._renderer is None:
            self._renderer = render.EpisodeRenderer(self.sim.model, self.sim.ids)
        return self._renderer.render(render.snapshot(self.sim, self._last_info, env=i))

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [self._frame(i) for i in range(self.num_envs)]

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

