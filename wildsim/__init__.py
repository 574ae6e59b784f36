"""wildsim: disturbance-aware drone monitoring of wild animals in MuJoCo.

Entry points:
  make(preset, **overrides)                 -> gymnasium.Env (a preset or its Gymnasium id, as gymnasium.make)
  make_vec(preset, num_envs, **overrides)   -> gymnasium.vector.VectorEnv (batched core)
  make_parallel(preset, **overrides)        -> pettingzoo ParallelEnv (fleets)
  make_rsl(preset, num_envs, **overrides)   -> rsl-rl VecEnv
  make_dm(preset, seed, **overrides)        -> dm_env.Environment (one env; .physics for dm_control's tools)
  make_torchrl(preset, num_envs, seed, device, **overrides) -> torchrl.envs.EnvBase, batch size (num_envs,)
  make_sb3(preset, num_envs, **overrides)   -> stable_baselines3 VecEnv (batched core; extra ``wildsim[sb3]``)
  gymnasium.make("wildsim/PaperSingle-v0")  every preset as a Gymnasium id (``wildsim.interfaces.registration``),
                                            registered by ``import wildsim``
  Simulator(resolve(preset, **overrides), n_envs)  the batched core itself

Overrides are dotted config paths (``**{"reward.alpha": 0.5}``), ``behaviour="ee"``,
``drones="D1,D2"``, ``species="pigeon"`` (or a fitted preset: ``"pigeon_fitted"``, a JSON file), and
``behaviour="replay"`` with ``**{"replay.data": <processed folder>}`` for recorded GPS tracks, and
``fidelity="dynamic"`` for MuJoCo quadrotors under a velocity controller (``wildsim.flight.dynamics``); see
``wildsim.config``, ``wildsim.task.animals`` (the movement models, and how to register one) and ``wildsim.data``.
"""

from __future__ import annotations

import os

# The rendering backend, chosen here once for every module (MuJoCo reads MUJOCO_GL when it is first imported):
# headless (no display) renders through EGL (Mesa, or a GPU's driver); a user's own MUJOCO_GL is kept.
if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

from wildsim.core import checkout  # noqa: E402

checkout.install()  # in a source checkout, wildsim.train and wildsim.eval are its folders train/ and eval/

from wildsim.config import PRESETS, ConfigError, EnvConfig, resolve  # noqa: E402
from wildsim.core.registry import ANIMAL_MODELS, REWARD_TERMS  # noqa: E402
from wildsim.interfaces.registration import IDS as GYMNASIUM_IDS  # noqa: E402  (registers them)
from wildsim.sim.simulator import ObsLayout, Simulator  # noqa: E402  (registers the built-in animal models)

# Recorded GPS tracks as an animal model: the data floor, named from here, the top, and imported on first use (it
# needs pandas and parquet); then every model that other installed packages declare (docs/extending.md).
ANIMAL_MODELS.register("replay", "wildsim.data.replay:MODEL", synthetic=False)
ANIMAL_MODELS.load_entry_points()
REWARD_TERMS.load_entry_points()

__version__ = "0.1.0"


def make(preset: str = "paper-single", render_mode: str | None = None, *, obs_type: str = "state",
         width: int | None = None, height: int | None = None, camera_name: str | None = None, **overrides):
    """A ``gymnasium.Env`` of a preset (``interfaces.envs.MonitoringEnv``), its ``spec`` that of the preset's
    Gymnasium id with these overrides. ``preset`` is a preset name (``"paper-multi"``) or its Gymnasium id
    (``"wildsim/PaperMulti-v0"``, also ``"wildsim:wildsim/PaperMulti-v0"``): the same env as ``gymnasium.make`` of the
    id. One drone: observation ``(O,)``, action ``(5,)``; a fleet under one controller: ``(D, O)``, ``(D, 5)`` (for
    several agents, ``make_parallel``). ``obs_type`` ``"pixels"`` or ``"pixels_state"``: the drone camera's image
    (``interfaces.pixels``); ``width``, ``height``, ``camera_name``: its size and camera, and those of ``render()``."""
    from wildsim.interfaces import registration
    from wildsim.interfaces.envs import MonitoringEnv

    preset = registration.preset_of(preset)
    view = {k: v for k, v in (("obs_type", obs_type), ("width", width), ("height", height),
                              ("camera_name", camera_name)) if v is not None and (k, v) != ("obs_type", "state")}
    env = MonitoringEnv(resolve(preset, **overrides), render_mode=render_mode, **view)
    if isinstance(preset, str) and preset in PRESETS:
        env.spec = registration.spec(preset, render_mode=render_mode, **view, **overrides)
    return env


def make_vec(preset: str = "paper-single", num_envs: int = 16, autoreset_mode="NextStep",
             vector_kwargs: dict | None = None, *, obs_type: str = "state", width: int | None = None,
             height: int | None = None, camera_name: str | None = None, **overrides):
    """A ``gymnasium.vector.VectorEnv`` of ``num_envs`` envs stepped by one batched simulator; ``autoreset_mode``
    (or ``vector_kwargs={"autoreset_mode": ...}``): ``gymnasium.vector.AutoresetMode.NEXT_STEP`` (Gymnasium's default)
    or ``SAME_STEP``, with the infos of ``gymnasium.vector.SyncVectorEnv`` in that mode; ``obs_type``, ``width``,
    ``height``, ``camera_name``: pixel observations, as for ``make``."""
    from wildsim.interfaces import registration

    return registration.make_vector_env(num_envs, registration.preset_of(preset), autoreset_mode=autoreset_mode,
                                        vector_kwargs=vector_kwargs, obs_type=obs_type, width=width, height=height,
                                        camera_name=camera_name, **overrides)


def make_parallel(preset: str = "paper-multi", render_mode: str | None = None, **overrides):
    """A PettingZoo ``ParallelEnv`` of a fleet (agents ``drone0``, ``drone1``, ...)."""
    from wildsim.interfaces import registration
    from wildsim.interfaces.envs import MonitoringParallelEnv

    return MonitoringParallelEnv(resolve(registration.preset_of(preset), **overrides), render_mode=render_mode)


def make_rsl(preset: str = "paper-single", num_envs: int = 64, seed: int | None = None, device: str = "cpu",
             **overrides):
    """An rsl-rl ``VecEnv`` (TensorDict observation groups ``policy`` and ``critic``)."""
    from wildsim.interfaces.rsl import RslRlVecEnv

    return RslRlVecEnv(resolve(preset, **overrides), num_envs, seed=seed, device=device)


def make_dm(preset: str = "paper-single", seed: int | None = None, **overrides):
    """A ``dm_env.Environment`` of one env (``interfaces.dm``; a fleet is one controller: ``(D, O)``, ``(D, 5)``), its
    ``physics`` a ``dm_control.mujoco.Physics`` of the scene for dm_control's viewer, pixels wrapper and render."""
    from wildsim.interfaces.dm import MonitoringDmEnv

    return MonitoringDmEnv(resolve(preset, **overrides), seed=seed)


def make_torchrl(preset: str = "paper-single", num_envs: int = 16, seed: int | None = None, device: str = "cpu",
                 **overrides):
    """A TorchRL ``EnvBase`` of batch size ``(num_envs,)`` over one batched simulator (``interfaces.torchrl``;
    the optional extra: ``pip install wildsim[torchrl]``)."""
    from wildsim.interfaces.torchrl import MonitoringTorchRLEnv

    return MonitoringTorchRLEnv(resolve(preset, **overrides), num_envs, seed=seed, device=device)


def make_sb3(preset: str = "paper-single", num_envs: int = 16, seed: int | None = None,
             render_mode: str | None = None, step_info: bool = False, **overrides):
    """A Stable-Baselines3 ``VecEnv`` of ``num_envs`` envs stepped by one batched simulator
    (``interfaces.sb3.WildsimVecEnv``; needs ``pip install wildsim[sb3]``)."""
    from wildsim.interfaces import registration, sb3

    return sb3.make(resolve(registration.preset_of(preset), **overrides), num_envs, seed=seed, render_mode=render_mode,
                    step_info=step_info)


__all__ = ["GYMNASIUM_IDS", "ConfigError", "EnvConfig", "ObsLayout", "PRESETS", "Simulator", "make", "make_dm",
           "make_parallel", "make_rsl", "make_sb3", "make_torchrl", "make_vec", "resolve"]
