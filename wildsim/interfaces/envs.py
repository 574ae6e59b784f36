"""Gymnasium, PettingZoo and rsl-rl interfaces over the batched ``Simulator``.

* ``MonitoringEnv``: one env (``gymnasium.Env``); one drone: observation ``(obs,)``, action ``(5,)``; a fleet under
  one controller: ``(D, obs)`` and ``(D, 5)``, the drones' observations stacked (``gymnasium.make`` of
  ``wildsim/PaperMulti-v0``; ``wildsim.make`` is single-drone).
* ``MonitoringVectorEnv``: ``num_envs`` envs (``gymnasium.vector.VectorEnv``, next-step or same-step autoreset
  with the infos of ``gymnasium.vector.SyncVectorEnv``), with the single spaces of ``MonitoringEnv``.
* ``MonitoringParallelEnv``: a fleet as a PettingZoo ``ParallelEnv``, agents ``drone0``, ``drone1``, ...,
  each with its local observation and the team reward.

``info`` holds the step's quantities (``reward_terms``, ``disturbance``, ``response``, ``visible``, ...); when an
episode ends, its record (the paper's metrics and more: ``wildsim.task.episode.EpisodeStats.records``) is
``info["wildsim_episode"]`` (``wildsim.task.episode.INFO_KEY``) with ``reason`` a name (``"time_limit"``, ``"lost"``,
``"hard"``, ``"physics_failure"``); the vector env batches it as ``SyncVectorEnv`` does (next-step autoreset:
``info["wildsim_episode"]``, same-step: ``info["final_info"]["wildsim_episode"]``). ``info["episode"]`` is left to
Gymnasium's ``RecordEpisodeStatistics`` and SB3's ``Monitor``.

Actions outside [-1, 1] are clipped; NaN/inf or a wrong shape raise ``ValueError`` naming ``action``.
See ``wildsim.sim.simulator.ObsLayout`` for the observation table.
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

from wildsim.config import EnvConfig
from wildsim.core import names
from wildsim.interfaces import pixels
from wildsim.interfaces.contract import ACTION_SIZE
from wildsim.sim.simulator import ObsLayout, Simulator
from wildsim.task.episode import INFO_KEY, named

# The simulator's end-of-episode entries.
_RECORD_KEYS = ("episode", "episode_ids", "final_obs", "_final", "final_pose")


def _obs_space(layout: ObsLayout) -> spaces.Box:
    """Every feature lies in [-1, 1] except other drones' relative positions (unbounded)."""
    low = -np.ones(layout.size, np.float32)
    low[layout.others] = -np.inf
    return spaces.Box(low, -low, (layout.size,), np.float32)


def _act_space(shape: tuple[int, ...] = (ACTION_SIZE,)) -> spaces.Box:
    return spaces.Box(-1.0, 1.0, shape, np.float32)


def _spaces(sim: Simulator) -> tuple[tuple[int, ...], spaces.Box, spaces.Box]:
    """One env's observation shape and spaces: ``(O,)`` and ``(5,)`` for one drone, ``(D, O)`` and ``(D, 5)`` for
    a fleet under one controller."""
    one = _obs_space(sim.layout)
    d = sim.n_drones
    if d == 1:
        return (sim.obs_size,), one, _act_space()
    shape = (d, sim.obs_size)
    box = spaces.Box(np.broadcast_to(one.low, shape), np.broadcast_to(one.high, shape), shape, np.float32)
    return shape, box, _act_space((d, ACTION_SIZE))


def _env_info(info: dict, i: int) -> dict:
    """The info of env ``i`` of a batched info dict (scalars as Python numbers), with its episode record under
    ``INFO_KEY`` if its episode ended."""
    out: dict[str, Any] = {}
    for k, v in info.items():
        if k in _RECORD_KEYS:
            continue
        if isinstance(v, dict):
            out[k] = {kk: float(vv[i]) for kk, vv in v.items()}
        else:
            out[k] = v[i].item() if np.ndim(v[i]) == 0 else np.array(v[i])
    if "episode" in info:
        where = np.nonzero(info["episode_ids"] == i)[0]
        if where.size:
            rec = named(info["episode"])
            out[INFO_KEY] = {k: v[where[0]] if v.dtype == object else v[where[0]].item() for k, v in rec.items()}
    return out


class _Rendering:
    """``render()`` and ``close()`` for the single-sim envs. ``rgb_array``: the chase view | drone camera composite
    (``wildsim.view.render.EpisodeRenderer``, ``height`` x ``width``, each panel ``width / 2`` wide; default 360 x
    1280), or with ``camera_name`` (or pixel observations) that one camera's image as Gymnasium's MuJoCo envs give it
    (``wildsim.view.camera``; default 480 x 480, or the pixel observation's size and camera)."""

    render_mode: str | None
    sim: Simulator
    _last_info: dict | None
    _renderer = None
    _render_size: tuple[int | None, int | None] = (None, None)  # (width, height), None: the default
    _render_camera: str | None = None
    _render_camera_id: int | None = None  # set with the renderer when it is one camera's
    _pixels = None  # wildsim.interfaces.pixels.PixelObservations, with pixel observations

    def _setup_rendering(self, render_mode: str | None, width: int | None, height: int | None,
                         camera_name: str | None) -> None:
        from wildsim.view.camera import camera_id, check_size

        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: must be None or 'rgb_array', got {render_mode!r}")
        if width is not None or height is not None:
            check_size(1 if width is None else width, 1 if height is None else height)
        if camera_name is not None:
            camera_id(self.sim.model, camera_name)  # a clear error naming the scene's cameras
        elif self._pixels is None and width is not None and width % 2:
            raise ValueError(f"width: the two-panel frame (no camera_name) needs an even width, got {width}")
        self.render_mode = render_mode
        self._render_size, self._render_camera = (width, height), camera_name

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = self._make_renderer()
        if self._render_camera_id is not None:  # one camera (wildsim.view.camera.SceneCamera)
            return self._renderer.render(self.sim.poses(), self._render_camera_id)
        from wildsim.view import render

        return self._renderer.render(render.snapshot(self.sim, self._last_info))

    def _make_renderer(self):
        from wildsim.view import camera, render

        (w, h), name, px = self._render_size, self._render_camera, self._pixels
        if name is None and px is None:
            return render.EpisodeRenderer(self.sim.model, self.sim.ids, 640 if w is None else w // 2,
                                          360 if h is None else h)
        size = (px.camera.width, px.camera.height) if px is not None else (480, 480)
        self._render_camera_id = camera.camera_id(self.sim.model, name) if name is not None else int(px.cameras[0])
        return camera.SceneCamera(self.sim.model, self.sim.ids, size[0] if w is None else w,
                                  size[1] if h is None else h, groups=names.GROUP_VISUAL)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._pixels is not None:
            self._pixels.close()


class MonitoringEnv(_Rendering, gym.Env):
    """Monitoring as a Gymnasium env: one drone, or a fleet under one controller (see the module docstring; the
    observation table: ``wildsim.sim.simulator.ObsLayout``). The episode truncates itself at ``world.max_steps``."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, cfg: EnvConfig, render_mode: str | None = None, *, obs_type: str = "state",
                 width: int | None = None, height: int | None = None, camera_name: str | None = None,
                 engine: str = "numpy"):
        self.cfg = cfg
        self.sim = Simulator(cfg, n_envs=1, seed=None, autoreset=False, engine=engine)  # engine: docs/speed.md
        self._shape, self.observation_space, self.action_space = _spaces(self.sim)
        self._pixels = pixels.make(self.sim, obs_type, self.observation_space, width, height, camera_name)
        if self._pixels is not None:
            self.observation_space = self._pixels.single_space
        self._setup_rendering(render_mode, width, height, camera_name)
        self._last_info: dict | None = None

    def _observe(self, obs: np.ndarray):
        """One env's observation from the simulator's (1, D, O) state observation."""
        state = obs[0].reshape(self._shape).copy()
        if self._pixels is None:
            return state
        return pixels.unbatch(self._pixels.observe(state[None], self.sim.poses()))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs = self.sim.reset(seed=seed)
        self._last_info = None
        return self._observe(obs), {}

    def step(self, action):
        act = np.asarray(action, dtype=np.float64)
        if act.shape != self.action_space.shape:
            raise ValueError(f"action: expected shape {self.action_space.shape}, got {act.shape}")
        obs, rew, term, trunc, info = self.sim.step(act.reshape(1, self.cfg.n_drones, ACTION_SIZE))
        self._last_info = info
        return self._observe(obs), float(rew[0]), bool(term[0]), bool(trunc[0]), _env_info(info, 0)


def _masked(info: dict, mask: np.ndarray) -> dict:
    """A batched info as ``gymnasium.vector.VectorEnv._add_info`` batches the single envs' infos of the envs in
    ``mask`` (N,): every entry zero where ``mask`` is False, beside its ``_key`` mask; dicts recursively."""
    out: dict[str, Any] = {}
    for k, v in info.items():
        if isinstance(v, dict):
            out[k] = _masked(v, mask)
        else:
            v = np.asarray(v)
            out[k] = np.where(mask.reshape((-1,) + (1,) * (v.ndim - 1)), v, np.zeros((), v.dtype))
        out["_" + k] = mask.copy()
    return out


AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)


class MonitoringVectorEnv(VectorEnv):
    """``num_envs`` episodes stepped by one batched simulator; single spaces as ``MonitoringEnv``'s.

    Autoreset as ``gymnasium.vector.SyncVectorEnv`` over ``MonitoringEnv`` copies does it (the same observations,
    rewards, terminations, truncations and infos for the same seeds), in either mode (``autoreset_mode``):

    * ``NEXT_STEP`` (Gymnasium's default): the step that ends an episode returns its last observation and info
      (with the episode record ``info["wildsim_episode"]``); the next step resets that env (its action is ignored):
      the new episode's first observation, reward 0, not terminated or truncated, and its info entries masked off.
    * ``SAME_STEP``: the ending step resets the env at once and returns the new episode's first observation; the last
      observation is ``info["final_obs"]`` (an object array, None elsewhere) and the last info, with the episode
      record, ``info["final_info"]``, where ``info["_final_obs"]`` and ``info["_final_info"]``.

    Each info entry ``k`` is batched with its mask ``info["_k"]`` (envs that have it), as ``SyncVectorEnv`` batches.
    ``obs_type``, ``width``, ``height``, ``camera_name``: pixel observations (``wildsim.interfaces.pixels``);
    ``engine``: the simulator's (``docs/speed.md``).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, cfg: EnvConfig, num_envs: int, autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
                 *, obs_type: str = "state", width: int | None = None, height: int | None = None,
                 camera_name: str | None = None, engine: str = "numpy"):
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in AUTORESET_MODES:
            raise ValueError(f"autoreset_mode: must be one of {[m.value for m in AUTORESET_MODES]} "
                             f"(gymnasium.vector.AutoresetMode), got {autoreset_mode!r}")
        self.cfg = cfg
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        # NEXT_STEP keeps a finished episode until the next step resets it (the simulator's ``autoreset=False``).
        self.sim = Simulator(cfg, n_envs=num_envs, seed=None, autoreset=mode == AutoresetMode.SAME_STEP,
                             engine=engine)
        self.num_envs = num_envs
        self._shape, self.single_observation_space, self.single_action_space = _spaces(self.sim)
        self._pixels = pixels.make(self.sim, obs_type, self.single_observation_space, width, height, camera_name)
        if self._pixels is not None:
            self.single_observation_space = self._pixels.single_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._pending = np.zeros(num_envs, bool)  # NEXT_STEP: envs whose episode ended at the last step

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        if isinstance(seed, int | np.integer) or seed is None:
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed: need {self.num_envs} seeds, got {len(seeds)}")
        given = [i for i, s in enumerate(seeds) if s is not None]
        if given:
            self.sim.reset(seed=[int(seeds[i]) for i in given], ids=np.array(given))
        rest = [i for i, s in enumerate(seeds) if s is None]
        if rest:
            self.sim.reset(ids=np.array(rest))
        self._pending[:] = False
        return self._observe(self.sim.obs), {}

    def _observe(self, obs: np.ndarray, poses: dict | None = None):
        """Batched observations from the simulator's (n, D, O) state observations (and the envs' poses, default the
        simulator's now)."""
        state = obs.reshape((len(obs),) + self._shape).copy()
        if self._pixels is None:
            return state
        return self._pixels.observe(state, self.sim.poses() if poses is None else poses)

    def _final_obs(self, info: dict) -> np.ndarray:
        """SAME_STEP: each finished env's last observation (an object array over the envs, None elsewhere), its image
        posed as the env stood before its reset (``info["final_pose"]``)."""
        ids = info["episode_ids"]
        last = self._observe(info["final_obs"], info["final_pose"]) if self._pixels is not None else \
            info["final_obs"].reshape((len(ids),) + self._shape)
        final_obs = np.full(self.num_envs, None, object)
        for j, i in enumerate(ids.tolist()):
            final_obs[i] = {k: v[j] for k, v in last.items()} if isinstance(last, dict) else last[j]
        return final_obs

    def step(self, actions):
        act = np.asarray(actions, dtype=np.float64)
        want = (self.num_envs,) + self.single_action_space.shape
        if act.shape != want:
            raise ValueError(f"action: expected shape {want}, got {act.shape}")
        act = act.reshape(self.num_envs, self.cfg.n_drones, ACTION_SIZE)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            return self._step_next(act)
        obs, rew, term, trunc, info = self.sim.step(act)
        done = term | trunc
        out = _masked({k: v for k, v in info.items() if k not in _RECORD_KEYS}, ~done)
        if done.any():
            final_info: dict = {}
            for i in info["episode_ids"].tolist():
                final_info = self._add_info(final_info, _env_info(info, i), i)
            out["final_obs"], out["_final_obs"] = self._final_obs(info), done.copy()
            out["final_info"], out["_final_info"] = final_info, done.copy()
        return self._observe(obs), rew.copy(), term.copy(), trunc.copy(), out

    def _step_next(self, act: np.ndarray):
        """NEXT_STEP: reset the envs that ended at the last step instead of stepping them."""
        pending = np.nonzero(self._pending)[0]
        if pending.size:
            # The simulator steps every env: step the reset ones too, then put them back as they were right after
            # their reset (their generators rewound), so that they start their episode where SyncVectorEnv's do.
            gens = [self.sim.gens[i].bit_generator.state for i in pending]
            self.sim.reset(ids=pending)
        obs, rew, term, trunc, info = self.sim.step(act)
        obs, rew, term, trunc = obs.copy(), rew.copy(), term.copy(), trunc.copy()
        stepped = ~self._pending
        if pending.size:
            for i, g in zip(pending, gens, strict=True):
                self.sim.gens[i].bit_generator.state = g
            self.sim.reset(ids=pending)
            obs[pending] = self.sim.obs[pending]
            rew[pending], term[pending], trunc[pending] = 0.0, False, False
        out = _masked({k: v for k, v in info.items() if k not in _RECORD_KEYS}, stepped)
        ended = np.nonzero((term | trunc) & stepped)[0]
        if ended.size:
            records: dict = {}
            for i in ended.tolist():
                records = self._add_info(records, {INFO_KEY: _env_info(info, i)[INFO_KEY]}, i)
            out.update(records)
        self._pending = term | trunc
        return self._observe(obs), rew, term, trunc, out

    def close_extras(self, **kwargs):
        if self._pixels is not None:
            self._pixels.close()


DRONE_STATE = ("x", "y", "z", "vx", "vy", "vz", "cos_yaw", "sin_yaw")
"""Each drone's entries of the global state: position (m) and ground velocity (m/s), world frame, and its camera
yaw as cos and sin."""
ANIMAL_STATE = ("x", "y", "z", "vx", "vy", "vz", "response")
"""Each animal's entries of the global state: position (m) and velocity (m/s), world frame, and its response state
(0 calm, 1 avoid, 2 flee)."""


def state_space(n_drones: int, n_animals: int) -> spaces.Box:
    """The global state's space: ``D * 8 + A * 7 + 1`` floats (``DRONE_STATE`` of every drone, ``ANIMAL_STATE`` of
    every animal, the episode's elapsed fraction of ``world.max_steps``); positions and velocities unbounded."""
    drone = np.array([-np.inf] * 6 + [-1.0, -1.0]), np.array([np.inf] * 6 + [1.0, 1.0])
    animal = np.array([-np.inf] * 6 + [0.0]), np.array([np.inf] * 6 + [2.0])
    low = np.concatenate([np.tile(drone[0], n_drones), np.tile(animal[0], n_animals), [0.0]])
    high = np.concatenate([np.tile(drone[1], n_drones), np.tile(animal[1], n_animals), [1.0]])
    return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)


def global_state(sim: Simulator) -> np.ndarray:
    """(E, D * 8 + A * 7 + 1) float32: every env's global state (``state_space``: the drones' ``DRONE_STATE``, then the
    animals' ``ANIMAL_STATE``, in index order, then ``step / world.max_steps``)."""
    dr, an = sim.drones, sim.animals
    e = sim.n_envs
    drones = np.concatenate([dr.pos, dr.vel, np.cos(dr.yaw)[..., None], np.sin(dr.yaw)[..., None]], axis=-1)
    animals = np.concatenate([an.pos, an.heading * an.speed[..., None], an.response[..., None]], axis=-1)
    t = np.minimum(sim.step_count / sim.max_steps, 1.0)[:, None]
    return np.concatenate([drones.reshape(e, -1), animals.reshape(e, -1), t], axis=1).astype(np.float32)


class MonitoringParallelEnv(_Rendering, ParallelEnv):
    """A fleet monitoring its animals: PettingZoo parallel API, team reward for every agent.

    ``state()`` is the global state for centralised critics (``state_space``: every drone's position, velocity and
    camera yaw, every animal's position, velocity and response, world frame, m and m/s; ``global_state``).
    """

    metadata = {"render_modes": ["rgb_array"], "name": "wildsim_monitoring_v0"}

    def __init__(self, cfg: EnvConfig, render_mode: str | None = None):
        self.cfg = cfg
        self.render_mode = render_mode
        self.sim = Simulator(cfg, n_envs=1, seed=None, autoreset=False)
        self.possible_agents = [f"drone{i}" for i in range(cfg.n_drones)]
        self.agents: list[str] = []
        self._last_info: dict | None = None
        self.state_space = state_space(cfg.n_drones, cfg.n_animals)

    def state(self) -> np.ndarray:
        """The global state now (``state_space``, ``global_state``): float32 ``(D * 8 + A * 7 + 1,)``."""
        return global_state(self.sim)[0]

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

