"""The one rollout loop: the single place where a policy meets the ``Simulator``.

:func:`unroll` steps a simulator under a policy and hands every transition (a :class:`Step`) to recorders,
plain callables; it stops when ``until(step)`` says so or after ``max_steps`` steps (after brax's
``training/acting.py``, ``actor_step`` / ``generate_unroll``). Everything that rolls a policy out is a
recorder over this loop:

* evaluation and grid search: :class:`EpisodeRecords` (the first episode record of each env) through
  :func:`first_episodes` (``wildsim.sim.evaluation``, ``wildsim.policies.baselines``), and :class:`PositionRecords`
  (every k-th step of each env's first episode: the drones' positions in their target animal's heading frame,
  :func:`heading_frame`);
* the fidelity tool: per-step traces of every drone (``eval.fidelity``);
* rendering: per-step snapshots for the renderer (``wildsim.view.render.record_episode``);
* the benchmarks: a :class:`Stopwatch` as ``until`` and a count of ended episodes (``wildsim.tools.bench``).

The module does not import the simulator: any object with ``obs`` and ``step(action)`` (the ``Simulator``
contract) can be rolled out.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

Policy = Callable[[np.ndarray], np.ndarray]  # (E, D, obs) observations -> (E, D, 5) actions


class Step(NamedTuple):
    """One transition, as the recorders see it (arrays are the simulator's: copy what you keep)."""

    t: int  # steps taken before this one (0 for the first step of the rollout)
    obs: np.ndarray  # (E, D, obs) after the step (the reset observation where an episode ended and auto-reset)
    reward: np.ndarray  # (E,) team reward
    terminated: np.ndarray  # (E,) bool
    truncated: np.ndarray  # (E,) bool
    info: dict  # the simulator's ``info`` (``info["episode"]`` where an episode ended)

    @property
    def done(self) -> np.ndarray:
        """(E,) bool: the episode ended at this step (terminated or truncated)."""
        return self.terminated | self.truncated


Recorder = Callable[[Step], None]


def unroll(sim, policy: Policy, recorders: Sequence[Recorder] = (), until: Callable[[Step], bool] | None = None,
           max_steps: int | None = None) -> int:
    """Step ``sim`` under ``policy``, handing every step to each recorder in turn.

    Args:
      sim: a ``wildsim.sim.simulator.Simulator`` (anything with ``obs`` and ``step(action)``); its current observation
        is the policy's first input.
      policy: ``policy(obs (E, D, obs)) -> (E, D, 5)`` actions.
      recorders: called with each :class:`Step`, in order, before ``until``.
      until: checked after each step (and its recorders); True stops the rollout.
      max_steps: stop after this many steps at the latest (None: only ``until`` stops).

    Returns:
      the number of steps taken.
    """
    if until is None and max_steps is None:
        raise ValueError("unroll: give until or max_steps (or both), else it never stops")
    obs, t = sim.obs, 0
    while max_steps is None or t < max_steps:
        obs, reward, terminated, truncated, info = sim.step(policy(obs))
        step = Step(t, obs, reward, terminated, truncated, info)
        for record in recorders:
            record(step)
        t += 1
        if until is not None and until(step):
            break
    return t


HEADING_FRAME = ("forward_m", "left_m", "up_m", "radial_m", "altitude_m")


def heading_frame(drone_pos: np.ndarray, animal_pos: np.ndarray, animal_heading: np.ndarray, target: np.ndarray,
                  ground_z: np.ndarray) -> np.ndarray:
    """Each drone's position relative to its target animal, in the animal's heading frame.

    Args:
      drone_pos: (E, D, 3) m, world frame. animal_pos: (E, A, 3) m, world frame. animal_heading: (E, A, 3) the
        animals' headings (only the horizontal part is used; unit or not). target: (D,) each drone's animal.
      ground_z: (E, D) m, the ground height under each drone.

    Returns:
      (E, D, 5) float64, ``HEADING_FRAME``: forward (along the animal's horizontal heading), left (the heading
      turned +90 deg about z), up (drone z - animal z), the horizontal (radial) distance and the drone's altitude
      above the ground, m.
    """
    target = np.asarray(target)
    rel = drone_pos - animal_pos[:, target, :]  # (E, D, 3) drone - its animal, world frame, m
    h = animal_heading[:, target, :2]  # (E, D, 2)
    h = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-12)
    forward = rel[..., 0] * h[..., 0] + rel[..., 1] * h[..., 1]
    left = -rel[..., 0] * h[..., 1] + rel[..., 1] * h[..., 0]
    return np.stack([forward, left, rel[..., 2], np.hypot(rel[..., 0], rel[..., 1]), drone_pos[..., 2] - ground_z],
                    axis=-1)


class PositionRecords:
    """Recorder: every ``every``-th step of each env's first episode (steps ``every, 2 every, ...`` after the
    reset), each drone's position in its target animal's heading frame (:func:`heading_frame`) and whether it
    sees its target (``info["target_visible"]``).

    It reads ``sim.drones.pos``, ``sim.animals.pos``, ``sim.animals.heading`` and ``sim.target`` and changes
    nothing. The step an episode ends is not recorded (with auto-reset the state is already the next episode's);
    nor is anything after it. :meth:`frame` gives the rows.
    """

    def __init__(self, sim, every: int = 10):
        if every < 1:
            raise ValueError(f"every: must be >= 1, got {every}")
        self.sim, self.every = sim, int(every)
        self.ended = np.zeros(sim.n_envs, bool)
        self._parts: list[tuple[np.ndarray, int, np.ndarray, np.ndarray]] = []  # (envs, step, (n, D, 5), (n, D))

    def __call__(self, step: Step) -> None:
        live = ~self.ended & ~step.done
        if (step.t + 1) % self.every == 0 and live.any():
            sim, ids = self.sim, np.nonzero(live)[0]
            pos = sim.drones.pos[ids]
            rel = heading_frame(pos, sim.animals.pos[ids], sim.animals.heading[ids], sim.target,
                                sim.ground.height(pos[..., :2]))
            self._parts.append((ids, step.t + 1, rel, np.asarray(step.info["target_visible"])[ids].copy()))
        self.ended |= step.done

    def frame(self, first_seed: int, first_episode: int = 0):
        """A ``pandas.DataFrame``, one row per recorded (env, drone, step): ``episode`` (``first_episode`` + env),
        ``seed`` (``first_seed`` + env), ``drone``, ``step`` (steps since the reset), ``HEADING_FRAME`` (float32, m),
        ``visible``; ordered by episode, step, drone."""
        import pandas as pd

        d = self.sim.n_drones
        if self._parts:
            env = np.concatenate([np.repeat(ids, d) for ids, _, _, _ in self._parts])
            step = np.concatenate([np.full(len(ids) * d, t) for ids, t, _, _ in self._parts])
            drone = np.concatenate([np.tile(np.arange(d), len(ids)) for ids, _, _, _ in self._parts])
            rel = np.concatenate([r.reshape(-1, len(HEADING_FRAME)) for _, _, r, _ in self._parts])
            vis = np.concatenate([v.reshape(-1) for _, _, _, v in self._parts])
        else:
            env = step = drone = np.zeros(0, np.int64)
            rel, vis = np.zeros((0, len(HEADING_FRAME))), np.zeros(0, bool)
        cols = {"episode": (first_episode + env).astype(np.int64), "seed": (first_seed + env).astype(np.int64),
                "drone": drone.astype(np.int64), "step": step.astype(np.int64)}
        cols |= {name: rel[:, i].astype(np.float32) for i, name in enumerate(HEADING_FRAME)}
        cols["visible"] = vis.astype(bool)
        return pd.DataFrame(cols).sort_values(["episode", "step", "drone"], kind="stable", ignore_index=True)


class EpisodeRecords:
    """Recorder: the first episode record of each of ``n_envs`` envs.

    ``records[env]`` is ``{key: value}`` over the keys of ``info["episode"]`` (numpy scalars, e.g.
    ``total_reward`` and the ``reason`` code); ``progress(k)`` is told of every ``k`` new records.
    """

    def __init__(self, n_envs: int, progress: Callable[[int], None] | None = None):
        self.n_envs = n_envs
        self.progress = progress
        self.records: dict[int, dict] = {}

    def __call__(self, step: Step) -> None:
        if "episode" not in step.info:
            return
        episode, new = step.info["episode"], 0
        for k, env in enumerate(step.info["episode_ids"]):
            if int(env) not in self.records:
                self.records[int(env)] = {key: value[k] for key, value in episode.items()}
                new += 1
        if new and self.progress is not None:
            self.progress(new)

    @property
    def complete(self) -> bool:
        """Every env has ended its first episode."""
        return len(self.records) == self.n_envs

    def column(self, key: str) -> np.ndarray:
        """(n_envs,) float64 values of ``key``, env by env (every env must have a record)."""
        return np.array([self.records[env][key] for env in range(self.n_envs)], dtype=np.float64)


def first_episodes(sim, policy: Policy, recorders: Sequence[Recorder] = (), max_steps: int | None = None,
                   progress: Callable[[int], None] | None = None) -> EpisodeRecords:
    """Roll ``sim`` out until each env has ended its first episode (or ``max_steps``); the episode records.

    With auto-reset the envs that ended first run on into their next episodes meanwhile (not recorded); without it
    they stay finished and keep being stepped. ``recorders`` see every step too."""
    records = EpisodeRecords(sim.n_envs, progress)
    unroll(sim, policy, [records, *recorders], until=lambda _: records.complete, max_steps=max_steps)
    return records


class Stopwatch:
    """``until`` for :func:`unroll`: true once ``seconds`` have passed since it was made (at the first check
    after). ``elapsed`` is the time at the last check, s."""

    def __init__(self, seconds: float):
        self.seconds = seconds
        self.elapsed = 0.0
        self._t0 = time.perf_counter()

    def __call__(self, step: Step) -> bool:
        self.elapsed = time.perf_counter() - self._t0
        return self.elapsed >= self.seconds
