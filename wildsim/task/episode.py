"""Episode bookkeeping: termination reasons by name, the per-env statistics accumulated over an episode, and the
``info["episode"]`` records of finished episodes (the auto-reset itself is ``wildsim.sim.simulator.Simulator``'s: it
restarts the finished envs after reading their records here).

The batched ``Simulator`` (what the learners use) keeps its records in ``info["episode"]`` with integer reason
codes; the Gymnasium, vector and PettingZoo wrappers (``wildsim.interfaces.envs``) hand them on under ``INFO_KEY`` with
the reason by name (``named``), leaving ``info["episode"]`` to Gymnasium's ``RecordEpisodeStatistics`` and SB3's
``Monitor``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from wildsim.core.geometry import mean1
from wildsim.task import fleet_metrics as fm
from wildsim.task import movement as mv

TERMINATION_REASONS = ("running", "lost", "hard", "time_limit", "physics_failure", "collision")
"""``info["episode"]["reason"]`` is an index into this tuple."""
REASON = {name: code for code, name in enumerate(TERMINATION_REASONS)}
"""Termination reason name -> its code."""
INFO_KEY = "wildsim_episode"
"""Where the Gymnasium, vector and PettingZoo wrappers put a finished episode's record in ``info``."""

RESPONSES = (mv.CALM, mv.AVOID, mv.FLEE)  # animal response codes counted per episode, in ``EpisodeStats`` order
SUMS = ("reward", "distance_reward", "disturbance_penalty", "steps")  # columns of ``EpisodeStats.sums``
RESPONSE_NAMES = ("calm", "avoid", "flee")  # record keys of the ``RESPONSES`` fractions (``calm_a0``: animal 0)


@dataclass(frozen=True)
class Ending:
    """A reason an episode terminates: its name (``TERMINATION_REASONS``) and its predicate, ``test(step) -> (E,)
    bool`` over the step's facts (``StepFacts``). A simulator keeps the endings its config has, chosen once."""

    reason: str
    test: Callable[[StepFacts], np.ndarray]


@dataclass
class StepFacts:
    """What the endings of one step read: ``lost`` (E, D) consecutive steps without the target, ``hard`` (E,) a hard
    radius violated, ``flags`` the flight's per-step flags (``physics_failure`` (E,); an ending may add its own, as
    ``collided`` (E, D), which the step's ``info`` carries), ``pos`` (E, D, 3) the drones, world frame, m."""

    lost: np.ndarray
    hard: np.ndarray
    flags: dict
    pos: np.ndarray


def endings(lost_grace: int, terminate_on_hard: bool, collision: Callable[[np.ndarray], np.ndarray] | None = None
            ) -> tuple[Ending, ...]:
    """The endings of a simulator, in priority order (where several end one episode, the first names it): a physics
    failure; with ``collision`` (drones (E, D, 3) -> (E, D) touching the ground or a plant), a collision; the target
    lost for ``lost_grace`` steps; with ``terminate_on_hard``, a hard safety violation."""
    out = [Ending("physics_failure", lambda f: f.flags["physics_failure"])]
    if collision is not None:
        def collided(f: StepFacts) -> np.ndarray:
            f.flags["collided"] = hit = collision(f.pos)
            return hit.any(axis=1)

        out.append(Ending("collision", collided))
    out.append(Ending("lost", lambda f: (f.lost >= lost_grace).any(axis=1)))
    if terminate_on_hard:
        out.append(Ending("hard", lambda f: f.hard))
    return tuple(out)


def termination_reason(ended: list[tuple[str, np.ndarray]]) -> np.ndarray:
    """(k,) reason codes of k finished episodes from their endings' (k,) masks in priority order (the first set
    names it; none set: the time limit)."""
    code = np.full(ended[0][1].shape if ended else (0,), REASON["time_limit"], dtype=np.int64)
    for reason, mask in reversed(ended):
        code = np.where(mask, REASON[reason], code)
    return code


def named(records: dict) -> dict:
    """The records of ``EpisodeStats.records`` with ``reason`` as (k,) names (``"time_limit"``, ``"lost"``, ...)
    in an object array, as Gymnasium's vector envs batch strings; the other (k,) arrays are the same objects."""
    out = dict(records)
    out["reason"] = np.array([TERMINATION_REASONS[int(c)] for c in records["reason"]], dtype=object)
    return out


class EpisodeStats:
    """Sums over the running episode of every env, and the records of finished ones.

    ``sums`` (E, 4): reward, distance metric, D_bar and steps (``SUMS``); ``response_steps`` (E, A, 3): the
    animal-steps spent calm, avoiding and fleeing (``RESPONSES``); ``fleet`` (E, D + 1): each drone's distance to
    its target, m, then the angular uniformity score (``wildsim.task.fleet_metrics``; fleets only). All are updated in
    place (snapshots read them).

    Args:
      n_envs, n_animals, max_steps: the simulator's. target: (D,) each drone's animal. drone_types: the type names
        of the config's drones (per-type distances are recorded by name). team: (E, D) which of them each drone is
        this episode (the simulator's buffer, read when an episode ends: random teams deal them per episode);
        None: drone k is type k.
    """

    def __init__(self, n_envs: int, n_animals: int, max_steps: int, target: np.ndarray, drone_types: Sequence[str],
                 team: np.ndarray | None = None):
        self.max_steps = max_steps
        self.target = np.asarray(target)
        d = self.target.shape[0]
        self.sums = np.zeros((n_envs, len(SUMS)))
        self.response_steps = np.zeros((n_envs, n_animals, len(RESPONSES)))
        self.fleet = np.zeros((n_envs, d + 1))
        self.visible = np.zeros(n_envs)  # sum over steps of the mean over drones of the target's visible fraction
        self.partial = False  # set by the first ``add`` with fractions: records gain ``visible_fraction``
        self.detections = np.zeros((n_envs, 2))  # perception: target-steps detected, and seen by the camera
        self.perceiving = False  # set by the first ``add`` with detections: records gain ``detection_rate``
        self._codes = np.array(RESPONSES)
        self.team = np.tile(np.arange(d), (n_envs, 1)) if team is None else team
        self._type_names = tuple(dict.fromkeys(drone_types))  # distinct, in config order
        self._type_of = np.array([self._type_names.index(t) for t in drone_types])  # config drone -> its name

    def add(self, rew: np.ndarray, metric: np.ndarray, d_bar: np.ndarray, response: np.ndarray, dist: np.ndarray,
            dpos: np.ndarray, apos: np.ndarray, tfrac: np.ndarray | None = None,
            tdet: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        """Count one step: (E,) reward, distance metric and D_bar, (E, A) animal response codes, (E, D, A)
        drone-animal distances m, (E, D, 3) drone and (E, A, 3) animal positions, world frame m, (E, D) the
        visible fraction of each drone's target (None: the paper's visibility, not recorded) and, with the
        perception model, (E, D) whether each drone's detector found its target and whether its camera saw it."""
        if tfrac is not None:
            self.partial = True
            self.visible += tfrac.mean(axis=1)
        if tdet is not None:
            self.perceiving = True
            self.detections[:, 0] += tdet[0].sum(axis=1)
            self.detections[:, 1] += tdet[1].sum(axis=1)
        st = self.sums
        st[:, 0] += rew
        st[:, 1] += metric
        st[:, 2] += d_bar
        st[:, 3] += 1.0
        self.response_steps += response[..., None] == self._codes  # (E, A, 3)
        d = self.target.shape[0]
        self.fleet[:, :d] += fm.target_distance(dist, self.target)
        if d > 1:
            self.fleet[:, d] += fm.angular_uniformity(fm.bearings_around_closest(dpos, apos, dist))

    def records(self, ids: np.ndarray, reason: np.ndarray) -> dict:
        """``info["episode"]``: per-episode (k,) arrays of the finished envs ``ids`` (k,) with their reason codes.

        Besides the paper's single-drone metrics: ``distance_m`` (mean over steps and drones of the drone-to-target
        distance, m), ``distance_m_<type>`` (the same over the drones of each type), ``angular_separation`` (mean
        over steps of the uniformity score; NaN with one drone) and each animal's ``calm_a<j>``, ``avoid_a<j>``,
        ``flee_a<j>`` (fractions of steps); with partial visibility ``visible_fraction`` (mean over steps and
        drones of the target's visible fraction, 0 out of view); with the perception model ``detection_rate``
        (the drones' target detections over the target-steps their cameras saw it; NaN if never seen)."""
        st = self.sums[ids]
        steps = st[:, 3]
        resp = mean1(self.response_steps[ids])  # (k, 3) mean over animals of steps in each state
        d = self.target.shape[0]
        dist = self.fleet[ids, :d] / steps[:, None]  # (k, D) m, per drone
        out = {
            "total_reward": st[:, 0] / self.max_steps,
            "distance_reward": st[:, 1] / steps,
            "disturbance_penalty": st[:, 2] / steps,
            "calm": resp[:, 0] / steps, "avoid": resp[:, 1] / steps, "flee": resp[:, 2] / steps,
            "length": steps.astype(np.int64),
            "track_fraction": steps / self.max_steps,
            "reason": reason,
            "distance_m": dist.mean(axis=1),
        }
        kind = self._type_of[self.team[ids]]  # (k, D) each drone's type this episode
        for i, name in enumerate(self._type_names):
            mine = kind == i  # every type of the config flies in every episode (a deal is a permutation)
            out[f"distance_m_{name}"] = np.where(mine, dist, 0.0).sum(axis=1) / mine.sum(axis=1)
        out["angular_separation"] = self.fleet[ids, d] / steps if d > 1 else np.full(len(ids), np.nan)
        if self.partial:
            out["visible_fraction"] = self.visible[ids] / steps
        if self.perceiving:  # detections per target-step the camera saw (NaN: never seen)
            det, seen = self.detections[ids, 0], self.detections[ids, 1]
            out["detection_rate"] = np.where(seen > 0, det / np.maximum(seen, 1.0), np.nan)
        per_animal = self.response_steps[ids] / steps[:, None, None]  # (k, A, 3)
        for j in range(per_animal.shape[1]):
            out.update({f"{name}_a{j}": per_animal[:, j, s] for s, name in enumerate(RESPONSE_NAMES)})
        return out

    def reset(self, ids: np.ndarray) -> None:
        """Envs ``ids`` start a new episode."""
        self.sums[ids] = 0.0
        self.response_steps[ids] = 0.0
        self.detections[ids] = 0.0
        self.fleet[ids] = 0.0
        self.visible[ids] = 0.0
