"""Monitoring as a TorchRL ``EnvBase``: ``num_envs`` episodes of one batched simulator, an env of batch size
``(num_envs,)`` (the shape of TorchRL's own batched envs), as TorchRL's rollouts, transforms and collectors expect.

    env = wildsim.make_torchrl("paper-single", num_envs=8, seed=0)     # needs pip install wildsim[torchrl]
    td = env.rollout(100, break_when_any_done=False)                   # (8, 100): random actions
    td["next", "observation"], td["next", "reward"], td["next", "wildsim_episode", "total_reward"]

Specs (E = ``num_envs``, O = one drone's observation size, D = drones). One drone: the keys at the root. A fleet
under one controller: the drones are agents, in a group ``"agents"`` of batch size ``(E, D)`` as TorchRL's
multi-agent envs (VMAS, PettingZoo) have them: ``("agents", "observation")`` (E, D, O), ``("agents", "action")``
(E, D, 5) and ``("agents", "reward")`` (E, D, 1), the team reward for every drone; done, terminated and truncated
stay at the root (one episode per env).

==========================================  ===========================  ==============================================
key                                         spec                         what
==========================================  ===========================  ==============================================
``observation``                             ``Bounded`` (E, O) float32   [-1, 1] except other drones' relative
                                                                         positions (unbounded); the layout:
                                                                         ``wildsim.sim.simulator.ObsLayout``
``action``                                  ``Bounded`` (E, 5) float32   [-1, 1] (``contract.ACTION_SIZE``); outside
                                                                         it clipped, NaN/inf a ``ValueError``
``reward``                                  ``Unbounded`` (E, 1) f32     the team reward
``done``, ``terminated``, ``truncated``     ``Binary`` (E, 1) bool       terminated: target lost past grace, hard
                                                                         safety violation, physics failure,
                                                                         collision; truncated: ``world.max_steps``
                                                                         (learners bootstrap from it)
``reward_terms/<term>``                     ``Unbounded`` (E,) float32   the step's named reward terms (Gymnasium's
                                                                         ``info["reward_terms"]``; 0 after a reset)
``wildsim_episode/<field>``                 ``Unbounded`` (E,)           where the step is done: the finished
                                                                         episode's record
                                                                         (``task.episode.EpisodeStats.records``:
                                                                         ``total_reward``, ``length`` int64, ``calm``,
                                                                         ...; ``reason`` a ``Categorical`` index into
                                                                         ``TERMINATION_REASONS``); 0 elsewhere
==========================================  ===========================  ==============================================

Resets are TorchRL's: ``step`` never resets. A finished episode's last observation is ``("next", "observation")``
of its done step, and the env waits for ``reset`` with a ``"_reset"`` mask (E, 1) of the envs to restart (a partial
reset), which TorchRL's ``rollout``, ``step_and_maybe_reset`` and collectors send; stepping a finished env without
it is a ``RuntimeError``.

Seeds: ``set_seed(s)`` (and ``seed=s`` at construction) reseeds env ``e``'s generator with ``s + e``: its next reset
draws from it and its later episodes continue it. With the same seed and actions the episodes are those of
``wildsim.make_vec(...).reset(seed=s)``.
"""

from __future__ import annotations

try:
    import torchrl  # noqa: F401  (the optional extra: a clear message when it is missing)
except ModuleNotFoundError as e:  # pragma: no cover - exercised by a test that hides the package
    raise ModuleNotFoundError(
        "wildsim.interfaces.torchrl needs TorchRL: pip install wildsim[torchrl]", name=e.name
    ) from e

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from wildsim.config import EnvConfig
from wildsim.core.registry import REWARD_TERMS
from wildsim.interfaces.contract import ACTION_SIZE
from wildsim.interfaces.envs import _spaces
from wildsim.sim.simulator import Simulator
from wildsim.task.episode import INFO_KEY, TERMINATION_REASONS

DONE_KEYS = ("done", "terminated", "truncated")
AGENTS = "agents"  # the fleet's group (TorchRL's multi-agent convention)


class MonitoringTorchRLEnv(EnvBase):
    """``num_envs`` monitoring episodes as one TorchRL env of batch size ``(num_envs,)`` (see the module docstring).

    Args:
      cfg: a validated config (``wildsim.resolve``); one drone, or a fleet (its drones under ``"agents"``).
      num_envs: episodes stepped together by one ``wildsim.sim.simulator.Simulator``.
      seed: env ``e``'s first episode is seeded ``seed + e`` (None: fresh entropy).
      device: where the tensors live (the simulator steps on the CPU).
    """

    def __init__(self, cfg: EnvConfig, num_envs: int, seed: int | None = None, device: str | torch.device = "cpu"):
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.cfg = cfg
        self.sim = Simulator(cfg, n_envs=num_envs, seed=None, autoreset=False)
        self.num_envs = num_envs
        self.n_drones = cfg.n_drones
        self._group: tuple[str, ...] = (AGENTS,) if self.n_drones > 1 else ()
        self._env_shape, obs_space, act_space = _spaces(self.sim)
        self._sim_action = (num_envs, self.n_drones, ACTION_SIZE)
        self._terms = REWARD_TERMS.names()  # every reward term the step reports (the built-ins and registered ones)
        # every record field of this config (names follow its drone types and animals), from an empty record
        self._record_dtypes = {
            k: torch.int64 if np.issubdtype(v.dtype, np.integer) else torch.float32
            for k, v in self.sim.episodes.records(np.zeros(0, np.int64), np.zeros(0, np.int64)).items()
        }
        # the fields an empty record cannot know yet: the episode statistics learn of them at the first step
        if self.sim.partial:
            self._record_dtypes["visible_fraction"] = torch.float32
        if self.sim.perception is not None:
            self._record_dtypes["detection_rate"] = torch.float32
        self._finished = np.zeros(num_envs, bool)  # envs whose episode ended and that wait for their reset
        self._make_specs(obs_space, act_space)
        self._set_seed(seed)  # the first reset draws from these generators

    # Specs ---------------------------------------------------------------------------------------

    def _make_specs(self, obs_space, act_space) -> None:
        e, dev = self.num_envs, self.device

        def batched(x: np.ndarray) -> torch.Tensor:  # one env's bounds, repeated for every env
            return torch.as_tensor(np.broadcast_to(x, (e,) + x.shape).copy(), device=dev)

        def grouped(name: str, spec) -> Composite:  # at the root for one drone, under "agents" for a fleet
            if not self._group:
                return Composite({name: spec}, shape=(e,), device=dev)
            return Composite(
                {AGENTS: Composite({name: spec}, shape=(e, self.n_drones), device=dev)}, shape=(e,), device=dev
            )

        def record_spec(name: str, dtype: torch.dtype):
            if name == "reason":
                return Categorical(len(TERMINATION_REASONS), shape=(e,), dtype=torch.int64, device=dev)
            return Unbounded(shape=(e,), dtype=dtype, device=dev)

        obs = grouped(
            "observation",
            Bounded(
                batched(obs_space.low),
                batched(obs_space.high),
                shape=(e,) + obs_space.shape,
                dtype=torch.float32,
                device=dev,
            ),
        )
        obs["reward_terms"] = Composite(
            {t: Unbounded(shape=(e,), dtype=torch.float32, device=dev) for t in self._terms}, shape=(e,), device=dev
        )
        obs[INFO_KEY] = Composite(
            {k: record_spec(k, d) for k, d in self._record_dtypes.items()}, shape=(e,), device=dev
        )
        self.observation_spec = obs
        self.action_spec = grouped(
            "action",
            Bounded(
                batched(act_space.low),
                batched(act_space.high),
                shape=(e,) + act_space.shape,
                dtype=torch.float32,
                device=dev,
            ),
        )
        self.reward_spec = grouped(
            "reward",
            Unbounded(shape=(e,) + (self.n_drones,) * bool(self._group) + (1,), dtype=torch.float32, device=dev),
        )
        self.done_spec = Composite(
            {k: Binary(1, shape=(e, 1), dtype=torch.bool, device=dev) for k in DONE_KEYS}, shape=(e,), device=dev
        )

    # Reset and seeds -----------------------------------------------------------------------------

    def _set_seed(self, seed: int | None) -> None:
        """Env ``e``'s generator restarts from ``seed + e`` (None: nothing changes); its next reset draws from it."""
        if seed is not None:
            self.sim.gens = [np.random.default_rng(int(seed) + i) for i in range(self.num_envs)]

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        """New episodes in the envs of ``tensordict["_reset"]`` (every env without it); returns every env's
        observation (TorchRL keeps the entries of the envs not reset from its input)."""
        ids = np.arange(self.num_envs)
        if tensordict is not None and "_reset" in tensordict.keys():
            ids = np.nonzero(tensordict.get("_reset").reshape(self.num_envs).cpu().numpy())[0]
        if ids.size:
            self.sim.reset(ids=ids)
        self._finished[ids] = False
        out = self._outputs(None)
        for k in DONE_KEYS:
            out.set(k, torch.zeros((self.num_envs, 1), dtype=torch.bool, device=self.device))
        return out

    # Step ----------------------------------------------------------------------------------------

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self._finished.any():
            raise RuntimeError(
                f"envs {np.nonzero(self._finished)[0].tolist()} finished their episodes: reset them "
                "first (env.reset(td) with td['_reset'] marking them, as rollout and collectors do)"
            )
        key = (*self._group, "action") if self._group else "action"
        act = tensordict.get(key).detach().to("cpu", torch.float64).numpy()
        want = tuple(self.full_action_spec[key].shape)
        if act.shape != want:
            raise ValueError(f"action: expected shape {want}, got {act.shape}")
        _, rew, term, trunc, info = self.sim.step(act.reshape(self._sim_action))
        done = term | trunc
        self._finished = done.copy()
        out = self._outputs(info)
        r = torch.as_tensor(rew, dtype=torch.float32, device=self.device).reshape(self.num_envs, 1)
        if self._group:
            out.set((AGENTS, "reward"), r[:, None, :].expand(self.num_envs, self.n_drones, 1).clone())
        else:
            out.set("reward", r)
        for k, v in zip(DONE_KEYS, (done, term, trunc), strict=True):
            out.set(k, torch.as_tensor(v, device=self.device).reshape(self.num_envs, 1))
        return out

    def _outputs(self, info: dict | None) -> TensorDict:
        """Every env's observation, reward terms and episode records (``info`` None: after a reset, terms and
        records 0)."""
        e, dev = self.num_envs, self.device
        obs = torch.as_tensor(self.sim.obs.reshape((e,) + self._env_shape).copy(), device=dev)
        if info is None:
            terms = {t: torch.zeros(e, device=dev) for t in self._terms}
        else:
            terms = {t: torch.as_tensor(info["reward_terms"][t], device=dev).float() for t in self._terms}
        records = {k: torch.zeros(e, dtype=d, device=dev) for k, d in self._record_dtypes.items()}
        if info is not None and "episode" in info:
            ids = torch.as_tensor(info["episode_ids"], device=dev)
            for k, v in info["episode"].items():
                records[k][ids] = torch.as_tensor(v, device=dev).to(self._record_dtypes[k])
        out = TensorDict(
            {
                "reward_terms": TensorDict(terms, batch_size=(e,), device=dev),
                INFO_KEY: TensorDict(records, batch_size=(e,), device=dev),
            },
            batch_size=(e,),
            device=dev,
        )
        if self._group:
            out[AGENTS] = TensorDict({"observation": obs}, batch_size=(e, self.n_drones), device=dev)
        else:
            out["observation"] = obs
        return out
