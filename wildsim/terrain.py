"""The ground: one height function that every part of the step asks, so a terrain can plug in here.

Animals stand on the ground; the drones' altitude limits (both flights), their spawn ceiling and the altitude
they observe are heights above it; line-of-sight rays are blocked where they pass below it. Today the ground is
the flat plane z = 0 of ``assets/mjcf/scene.xml``.
"""

from __future__ import annotations

import numpy as np

GROUND_CLEARANCE = 1e-6  # m: a ray point this far below the ground still counts as above it (rounding)
RAY_SAMPLES = 8  # interior points tested per line-of-sight ray


def ground_height(xy: np.ndarray) -> np.ndarray:
    """Ground height (...) m at horizontal positions ``xy`` (..., 2) world frame, m (flat: 0)."""
    return np.zeros(np.shape(xy)[:-1])


def above_ground(start: np.ndarray, end: np.ndarray, n_samples: int = RAY_SAMPLES) -> np.ndarray:
    """Whether the segments from ``start`` to ``end`` (..., 3) world frame, m stay above the ground at
    ``n_samples`` evenly spaced interior points; (...) bool."""
    t = (np.arange(1, n_samples + 1) / (n_samples + 1))[:, None]  # (S, 1) fractions along the segment
    pts = start[..., None, :] + t * (end - start)[..., None, :]  # (..., S, 3)
    return np.all(pts[..., 2] >= ground_height(pts[..., :2]) - GROUND_CLEARANCE, axis=-1)
