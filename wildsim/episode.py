"""Episode bookkeeping: termination reasons by name, the per-env statistics accumulated over an episode, and the
``info["episode"]`` records of finished episodes (the auto-reset itself is ``wildsim.sim.Simulator``'s: it
restarts the finished envs after reading their records here).
"""

from __future__ import annotations

import numpy as np

from wildsim import movement as mv
from wildsim.geometry import mean1

TERMINATION_REASONS = ("running", "lost", "hard", "time_limit", "physics_failure")
"""``info["episode"]["reason"]`` is an index into this tuple."""
REASON = {name: code for code, name in enumerate(TERMINATION_REASONS)}
"""Termination reason name -> its code."""

RESPONSES = (mv.CALM, mv.AVOID, mv.FLEE)  # animal response codes counted per episode, in ``EpisodeStats`` order
SUMS = ("reward", "distance_reward", "disturbance_penalty", "steps")  # columns of ``EpisodeStats.sums``


def termination_reason(lost: np.ndarray, hard: np.ndarray, failed: np.ndarray) -> np.ndarray:
    """(k,) reason codes of k finished episodes from their (k,) flags; neither flag set: the time limit.
    A physics failure wins over a lost target, which wins over a hard safety violation."""
    return np.where(failed, REASON["physics_failure"],
                    np.where(lost, REASON["lost"], np.where(hard, REASON["hard"], REASON["time_limit"])))


class EpisodeStats:
    """Sums over the running episode of every env, and the records of finished ones.

    ``sums`` (E, 4): reward, distance metric, D_bar and steps (``SUMS``); ``response_steps`` (E, A, 3): the
    animal-steps spent calm, avoiding and fleeing (``RESPONSES``). Both are updated in place (snapshots read them).
    """

    def __init__(self, n_envs: int, n_animals: int, max_steps: int):
        self.max_steps = max_steps
        self.sums = np.zeros((n_envs, len(SUMS)))
        self.response_steps = np.zeros((n_envs, n_animals, len(RESPONSES)))
        self._codes = np.array(RESPONSES)

    def add(self, rew: np.ndarray, metric: np.ndarray, d_bar: np.ndarray, response: np.ndarray) -> None:
        """Count one step: (E,) reward, distance metric and D_bar, (E, A) animal response codes."""
        st = self.sums
        st[:, 0] += rew
        st[:, 1] += metric
        st[:, 2] += d_bar
        st[:, 3] += 1.0
        self.response_steps += response[..., None] == self._codes  # (E, A, 3)

    def records(self, ids: np.ndarray, reason: np.ndarray) -> dict:
        """``info["episode"]``: per-episode arrays of the finished envs ``ids`` (k,) with their reason codes."""
        st = self.sums[ids]
        steps = st[:, 3]
        resp = mean1(self.response_steps[ids])  # (k, 3) mean over animals of steps in each state
        return {
            "total_reward": st[:, 0] / self.max_steps,
            "distance_reward": st[:, 1] / steps,
            "disturbance_penalty": st[:, 2] / steps,
            "calm": resp[:, 0] / steps, "avoid": resp[:, 1] / steps, "flee": resp[:, 2] / steps,
            "length": steps.astype(np.int64),
            "track_fraction": steps / self.max_steps,
            "reason": reason,
        }

    def reset(self, ids: np.ndarray) -> None:
        """Envs ``ids`` start a new episode."""
        self.sums[ids] = 0.0
        self.response_steps[ids] = 0.0
