"""Stable-Baselines3: a ``VecEnv`` over the batched simulator (one process, ``num_envs`` envs stepped at once).

    import wildsim
    from stable_baselines3 import PPO

    venv = wildsim.make_sb3("paper-single", num_envs=64, seed=1, behaviour="crw")
    PPO("MlpPolicy", venv).learn(100_000)

SB3 needs its extra: ``pip install wildsim[sb3]``. The env keeps SB3's conventions (those of its ``DummyVecEnv``):

* ``step`` returns ``(obs, rewards, dones, infos)``: ``obs`` ``(N, O)`` float32 (a fleet under one controller:
  ``(N, D, O)``), ``rewards`` ``(N,)`` float32 (the team reward), ``dones`` ``(N,)`` bool, ``infos`` a list of ``N``
  dicts. A finished env resets itself in the same step (the simulator's auto-reset): ``obs[i]`` is then the new
  episode's first observation, ``infos[i]["terminal_observation"]`` the finished episode's last one, and
  ``infos[i]["wildsim_episode"]`` its record (the paper's metrics, ``wildsim.task.episode``).
  ``infos[i]["TimeLimit.truncated"]`` is in every info: True exactly where the episode hit ``world.max_steps``
  (truncated, not terminated: SB3's learners bootstrap there).
* ``seed(s)`` makes the next ``reset()`` seed env ``i`` with ``s + i``; ``reset()`` without a pending seed starts new
  episodes from each env's own generator (consecutive resets differ). Seeds are used once (SB3 2.x ``_seeds``).
  wildsim's envs take no reset options: ``set_options`` with a non-empty dict makes ``reset()`` raise.
* ``get_attr``, ``set_attr``, ``env_method`` act on per-env views (``EnvView``: ``render_mode``,
  ``observation_space``, ``action_space``, ``metadata``, ``cfg``, ``spec``, ``index``, ``step_count``,
  ``render()``, and attributes a user sets); the views' own attributes are read-only, since every env is one slice
  of one simulator. ``env_is_wrapped`` is False for every wrapper: no Gymnasium wrapper sits between SB3 and the
  batched core (wrap the VecEnv instead: ``VecMonitor``, ``VecNormalize``, ``VecCheckNan``).
* ``render()`` (``render_mode="rgb_array"``): SB3 tiles every env's frame (chase view | drone camera).
* ``step_info=True`` adds every env's step quantities to its info (``reward_terms``, ``disturbance``, ...,
  as ``wildsim.make`` gives them); off by default, since building ``N`` dicts each step costs more than the step.

:func:`policy` wraps a trained SB3 model as a batched policy for ``wildsim.sim.evaluation.run_episodes`` (paired
episode seeds, the paper's metrics).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from wildsim.config import EnvConfig
from wildsim.interfaces.contract import ACTION_SIZE

EXTRA = "pip install wildsim[sb3]"


_CLASS = None


def vec_env_class() -> type:
    """The ``WildsimVecEnv`` class (a ``stable_baselines3.common.vec_env.VecEnv``), built on first use so that
    importing this module does not need SB3."""
    global _CLASS
    if _CLASS is None:
        try:
            from stable_baselines3.common.vec_env import VecEnv  # noqa: F401  (is the extra installed?)
        except ImportError as err:
            raise ImportError(f"wildsim.interfaces.sb3 needs Stable-Baselines3: {EXTRA}") from err
        from wildsim.interfaces.sb3_vec_env import WildsimVecEnv

        _CLASS = WildsimVecEnv
    return _CLASS


def __getattr__(name: str):
    if name == "WildsimVecEnv":
        return vec_env_class()
    if name == "EnvView":
        vec_env_class()
        from wildsim.interfaces.sb3_vec_env import EnvView

        return EnvView
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make(cfg: EnvConfig, num_envs: int, seed: int | None = None, render_mode: str | None = None,
         step_info: bool = False):
    """A ``WildsimVecEnv`` of ``num_envs`` envs of ``cfg`` (``wildsim.make_sb3`` resolves a preset first)."""
    return vec_env_class()(cfg, num_envs, seed=seed, render_mode=render_mode, step_info=step_info)


def policy(model, obs_normalizer: Callable[[np.ndarray], np.ndarray] | None = None, deterministic: bool = True
           ) -> Callable[[np.ndarray], np.ndarray]:
    """An SB3 model (``model.predict``) as a batched policy ``(E, D, O) -> (E, D, 5)`` for
    ``wildsim.sim.evaluation.run_episodes``; ``obs_normalizer``: e.g. a ``VecNormalize``'s ``normalize_obs`` if the
    model was trained on normalised observations. A single-drone model acts for each drone."""
    shape = model.observation_space.shape

    def act(obs: np.ndarray) -> np.ndarray:
        e, d = obs.shape[:2]
        x = obs.reshape((-1,) + shape)
        if obs_normalizer is not None:
            x = obs_normalizer(x)
        a, _ = model.predict(x, deterministic=deterministic)
        return np.asarray(a, dtype=np.float64).reshape(e, d, ACTION_SIZE)

    return act
