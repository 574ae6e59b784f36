"""The ground: one height function that every part of the step asks, so a terrain can plug in here.

Animals stand on the ground; the drones' altitude limits (both flights), their spawn ceiling and the altitude
they observe are heights above it; line-of-sight rays are blocked where they pass below it. Today the ground is
the flat plane z = 0 of ``assets/mjcf/scene.xml``.
"""

from __future__ import annotations

import numpy as np

GROUND_CLEARANCE = 1e-6  # m: a ray point this far below the ground still counts as above it (rounding)
RAY_SAMPLES = 8  # interior points tested per ray by ``sampled_above`` (a terrain's ray check)


def ground_height(xy: np.ndarray) -> np.ndarray:
    """Ground height (...) m at horizontal positions ``xy`` (..., 2) world frame, m (flat: 0)."""
    return np.zeros(np.shape(xy)[:-1])


def above_ground(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Whether the straight segments from ``start`` to ``end`` (..., 3) world frame, m stay above the ground;
    (...) bool. On the flat ground this is exact from the two ends (a segment's lowest point above a plane is one
    of its ends), and costs one comparison per ray in the step's hot path; a terrain replaces it, e.g. with
    ``sampled_above(start, end, its_height)``."""
    return np.minimum(start[..., 2], end[..., 2]) >= -GROUND_CLEARANCE


def sampled_above(start: np.ndarray, end: np.ndarray, height=ground_height, n_samples: int = RAY_SAMPLES
                  ) -> np.ndarray:
    """``above_ground`` for any ``height(xy) -> z``: the segments tested at ``n_samples`` evenly spaced interior
    points and both ends; (...) bool."""
    t = (np.arange(0, n_samples + 2) / (n_samples + 1))[:, None]  # (S + 2, 1) fractions along the segment
    pts = start[..., None, :] + t * (end - start)[..., None, :]  # (..., S + 2, 3)
    return np.all(pts[..., 2] >= height(pts[..., :2]) - GROUND_CLEARANCE, axis=-1)
