"""The fleet metrics of the paper's Tables 3-5, per step, as the authors' evaluation computed them
(``parameters.md``, "Reported metrics"); ``wildsim.task.episode.EpisodeStats`` averages them over each episode.

* mean distance (m): each drone's distance to its own target (the stand-off distance), visible or not;
* mean angular separation: NOT the reward's ``sep`` term but an angular uniformity score of the drones' horizontal
  bearings, each around its closest animal: sorted, circular gaps ``g_i``, ``clip(1 - sum |g_i - 2 pi / n| /
  (4 pi (1 - 1 / n)), 0, 1)``; 1 when evenly spread, 0 when all on one bearing, NaN for one drone.
"""

from __future__ import annotations

import numpy as np


def target_distance(dist: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(E, D) m, each drone's distance to its target, from the (E, D, A) drone-animal distances and (D,) targets."""
    return dist[:, np.arange(target.shape[0]), target]


def bearings_around_closest(dpos: np.ndarray, apos: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """(E, D) rad, each drone's horizontal bearing (animal -> drone, world frame, from +x counter-clockwise) around
    its closest animal.

    Args:
      dpos: (E, D, 3) drones, world frame m. apos: (E, A, 3) animals. dist: (E, D, A) their distances, m (3-D).
    """
    if apos.shape[1] == 1:  # one animal: it is every drone's closest (skips the gather, hot path)
        q = dpos[..., :2] - apos[..., :2]
    else:
        closest = np.argmin(dist, axis=2)  # (E, D)
        q = dpos[..., :2] - apos[np.arange(apos.shape[0])[:, None], closest, :2]
    return np.arctan2(q[..., 1], q[..., 0])


def angular_uniformity(bearing: np.ndarray) -> np.ndarray:
    """(E,) the uniformity score of (E, n) bearings, rad: ``clip(1 - sum_i |g_i - 2 pi / n| / (4 pi (1 - 1 / n)),
    0, 1)`` over the circular gaps ``g_i`` of the sorted bearings (they sum to 2 pi); NaN when n < 2.

    The denominator is the sum for n coincident bearings (gaps 0, ..., 0, 2 pi), so that case scores 0."""
    n = bearing.shape[-1]
    if n < 2:
        return np.full(bearing.shape[:-1], np.nan)
    b = np.sort(np.mod(bearing, 2.0 * np.pi), axis=-1)
    gaps = np.diff(np.concatenate([b, b[..., :1] + 2.0 * np.pi], axis=-1), axis=-1)  # (E, n), sum 2 pi
    spread = np.abs(gaps - 2.0 * np.pi / n).sum(-1)
    return np.minimum(np.maximum(1.0 - spread / (4.0 * np.pi * (1.0 - 1.0 / n)), 0.0), 1.0)
