"""The learners' env contract: what SAC, DQN and MAPPO (and the rsl-rl adapter PPO trains through) use of an env.

``wildsim.sim.simulator.Simulator`` implements it, and so does any task a learner should train on (``train.toy``).
``check(env)`` exercises an implementation the way the learners do and raises ``ContractError`` naming the first
broken promise, like Gymnasium's env checker; the test suite runs it on every env kind.

Shapes: ``E = n_envs`` parallel envs, ``D = n_drones`` drones per env (agents), ``O = obs_size``, ``A = ACTION_SIZE``.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from wildsim.task.fleet import ACTION_SIZE  # the task's own: one drone's action (re-exported for the learners)

__all__ = ["ACTION_SIZE", "BatchedEnv", "ContractError", "check"]


class ContractError(AssertionError):
    """An env that breaks the learners' contract (the message names the promise)."""


@runtime_checkable
class BatchedEnv(Protocol):
    """A batch of ``n_envs`` independent episodes of ``n_drones`` drones, stepped together.

    ``obs``: (E, D, O) float32, the current observation of every drone. It is the env's own buffer: ``step`` and
    ``reset`` rewrite it in place, so a learner copies what it keeps (``obs.copy()``).

    ``step(action (E, D, A) float in [-1, 1])`` returns ``(obs, reward (E,), terminated (E,) bool,
    truncated (E,) bool, info)``. Finished envs (terminated or truncated) start their next episode in the same
    call (auto-reset): the returned ``obs`` is then the new episode's first, and ``info`` holds
    ``episode_ids`` (int array of the finished envs), ``final_obs`` ((n_finished, D, O), their last observation,
    which a learner bootstraps from on truncation) and ``episode`` (a dict of per-episode arrays of
    n_finished entries, with at least ``total_reward``). ``info["reward_terms"]``, when present, maps each named
    reward term to its (E,) values.

    ``reset(seed=None)`` starts new episodes in every env and returns ``obs``. ``get_state()`` is a snapshot (plain
    data and numpy arrays, storable in a checkpoint) that ``set_state`` on an env of the same kind and size continues
    from exactly: the same actions then give the same observations and rewards.
    """

    n_envs: int
    n_drones: int
    obs_size: int
    max_steps: int

    @property
    def obs(self) -> np.ndarray: ...

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]: ...

    def reset(self, seed: int | None = None) -> np.ndarray: ...

    def get_state(self) -> dict: ...

    def set_state(self, state: dict) -> None: ...


def _expect(ok: bool, what: str) -> None:
    if not ok:
        raise ContractError(what)


def _check_step(env: BatchedEnv, out: tuple) -> None:
    e, d, o = env.n_envs, env.n_drones, env.obs_size
    _expect(len(out) == 5, "step returns (obs, reward, terminated, truncated, info)")
    obs, rew, term, trunc, info = out
    _expect(np.shape(obs) == (e, d, o) and np.asarray(obs).dtype == np.float32, f"step obs is ({e}, {d}, {o}) float32")
    _expect(np.shape(rew) == (e,) and np.isfinite(rew).all(), f"step reward is ({e},) and finite")
    for name, flags in (("terminated", term), ("truncated", trunc)):
        _expect(np.shape(flags) == (e,) and np.asarray(flags).dtype == bool, f"step {name} is ({e},) bool")
    _expect(isinstance(info, dict), "step info is a dict")
    done = np.flatnonzero(np.asarray(term) | np.asarray(trunc))
    if done.size:
        _expect("episode_ids" in info and np.array_equal(np.sort(info["episode_ids"]), done),
                "info['episode_ids'] lists exactly the envs that finished")
        _expect(np.shape(info.get("final_obs")) == (done.size, d, o), "info['final_obs'] is (n_finished, D, O)")
        _expect(np.shape(info.get("episode", {}).get("total_reward")) == (done.size,),
                "info['episode']['total_reward'] has one entry per finished env")


def check(env: BatchedEnv, steps: int | None = None, seed: int = 0) -> None:
    """Raise ``ContractError`` unless ``env`` keeps the contract: attributes, shapes and dtypes of ``obs`` and of
    ``step``'s results, auto-reset records, and ``get_state`` / ``set_state`` continuing exactly. Steps random
    actions through at least one whole episode (``steps`` defaults to ``max_steps + 2``); the env is left where the
    snapshot continued from."""
    _expect(isinstance(env, BatchedEnv), f"{type(env).__name__} has every attribute and method of BatchedEnv")
    for name in ("n_envs", "n_drones", "obs_size", "max_steps"):
        value = getattr(env, name)
        _expect(isinstance(value, int | np.integer) and value > 0, f"{name} is a positive int, got {value!r}")
    e, d, o = env.n_envs, env.n_drones, env.obs_size
    _expect(np.shape(env.reset(seed=seed)) == (e, d, o), f"reset returns ({e}, {d}, {o})")
    rng = np.random.default_rng(seed)
    finished = 0
    for _ in range(env.max_steps + 2 if steps is None else steps):
        out = env.step(rng.uniform(-1.0, 1.0, (e, d, ACTION_SIZE)))
        _check_step(env, out)
        finished += len(out[4].get("episode_ids", ()))
    _expect(steps is not None or finished > 0, "every episode ends by max_steps")
    snap = env.get_state()
    actions = rng.uniform(-1.0, 1.0, (3, e, d, ACTION_SIZE))
    first = [tuple(np.copy(x) for x in env.step(a)[:4]) for a in actions]
    env.set_state(snap)
    again = [tuple(np.copy(x) for x in env.step(a)[:4]) for a in actions]
    _expect(all(np.array_equal(x, y) for f, g in zip(first, again, strict=True) for x, y in zip(f, g, strict=True)),
            "set_state(get_state()) continues exactly: the same actions give the same steps")
