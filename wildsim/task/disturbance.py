"""The paper's disturbance model as pure functions over batched arrays.

For a drone-animal pair with ``rel = drone - animal`` (m, world frame):

* stand-off ``s = |rel_xy| / S_xy + |rel_z| / S_z``; gate ``g = exp(-s)``; base utility ``u0 = 1 - g``;
* ``g_angle``: of the elevation ``a = atan2(rel_z, |rel_xy|)``, 0.5 straight below falling linearly to
  0.0909 at the horizontal and 0 at 20 deg, 0 up to 60 deg, then rising to 1 straight overhead;
* ``g_head = max(0, -cos(drone_dir, rel))``: 1 flying straight at the animal, 0 when not moving;
* ``g_axis = |cos(rel_xy, heading_xy)|``: 1 ahead of or behind the animal, 0 beside it;
* ``u = u0 prod_i clip(1 - w_i g_i g, 0, 1)``, ``delta = clip(m (1 - clip(u, 0, 1)), 0, 1)``.

Drones aggregate by saturation in descending order: ``D <- D + (1 - D) delta``, which equals
``1 - prod(1 - delta)``; each drone's increment weighs its escape direction.
"""

from __future__ import annotations

import numpy as np

from wildsim.config import DisturbanceConfig
from wildsim.core.geometry import norm

_DEFAULT = DisturbanceConfig()


def g_angle(elevation_deg: np.ndarray, cfg: DisturbanceConfig = _DEFAULT) -> np.ndarray:
    """Vertical-angle term of an elevation in degrees, (...) -> (...) in [0, 1].

    The falling ramp below ``angle_low_deg`` is negative above it and the rising ramp above
    ``angle_high_deg`` is negative below it, so their positive parts add up to the piecewise term.
    """
    a = np.asarray(elevation_deg, dtype=np.float64)
    lo, hi = cfg.angle_low_deg, cfg.angle_high_deg
    below = cfg.angle_low_peak * (lo - a) / (lo + 90.0)  # 0.5 at -90, 0.0909 at 0 and 0 at 20 for the defaults
    above = (a - hi) / (90.0 - hi)  # 0 at 60, 1 straight overhead
    return np.minimum(np.maximum(below, 0.0) + np.maximum(above, 0.0), 1.0)


def pairwise(rel: np.ndarray, drone_dir: np.ndarray, animal_heading: np.ndarray,
             cfg: DisturbanceConfig | None = None, multiplier: float | np.ndarray = 1.0) -> np.ndarray:
    """Disturbance of one drone on one animal.

    Args:
      rel: (..., 3) m, drone position minus animal position, world frame.
      drone_dir: (..., 3) the drone's velocity direction (unit, or zero when not moving).
      animal_heading: (..., 3) the animal's heading (only its horizontal part is used).
      cfg: disturbance constants (paper defaults when None).
      multiplier: drone-type multiplier m_d, scalar or broadcastable to (...).

    Returns:
      (...) delta in [0, 1].
    """
    cfg = _DEFAULT if cfg is None else cfg
    rel = np.asarray(rel, dtype=np.float64)
    x, y, z = rel[..., 0], rel[..., 1], rel[..., 2]
    rho = np.hypot(x, y)
    gate = np.exp(-(rho / cfg.s_xy + np.abs(z) / cfg.s_z))
    dist = np.hypot(rho, z)
    ga = g_angle(np.degrees(np.arctan2(z, rho)), cfg)
    gh = np.maximum(0.0, -(drone_dir[..., 0] * x + drone_dir[..., 1] * y + drone_dir[..., 2] * z)
                    / np.maximum(dist, 1e-12))
    hx, hy = animal_heading[..., 0], animal_heading[..., 1]
    gx = np.abs(x * hx + y * hy) / np.maximum(rho * np.hypot(hx, hy), 1e-12)
    # The factors are <= 1 by construction (w, g, gate >= 0), so only their lower bound needs clipping.
    u = (1.0 - gate) * np.maximum(1.0 - cfg.w_angle * ga * gate, 0.0)
    u *= np.maximum(1.0 - cfg.w_head * gh * gate, 0.0)
    u *= np.maximum(1.0 - cfg.w_axis * gx * gate, 0.0)
    return np.minimum(np.maximum(multiplier * (1.0 - np.minimum(np.maximum(u, 0.0), 1.0)), 0.0), 1.0)


def aggregate(deltas: np.ndarray, rels: np.ndarray, animal_heading: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """Saturating aggregation over drones and the escape direction.

    Args:
      deltas: (..., n_drones) pairwise disturbances on one animal.
      rels: (..., n_drones, 3) m, drone minus animal, world frame.
      animal_heading: (..., 3) fallback direction where the weighted escape vector is zero.

    Returns:
      total: (...) D = clip(1 - prod(1 - delta), 0, 1);
      escape: (..., 3) unit vector away from the drones, each weighed by its saturating increment
        (descending order of delta).
    """
    deltas = np.asarray(deltas, dtype=np.float64)
    if deltas.shape[-1] == 1:  # one drone: its increment is its delta
        inc, total = deltas, np.minimum(np.maximum(deltas[..., 0], 0.0), 1.0)
    else:
        order = np.argsort(-deltas, axis=-1, kind="stable")
        d_sorted = np.take_along_axis(deltas, order, axis=-1)
        keep = np.cumprod(1.0 - d_sorted, axis=-1)
        before = np.concatenate([np.ones_like(keep[..., :1]), keep[..., :-1]], axis=-1)
        inc = np.empty_like(deltas)
        np.put_along_axis(inc, order, d_sorted * before, axis=-1)
        total = np.clip(1.0 - keep[..., -1], 0.0, 1.0)
    dist = np.sqrt(np.einsum("...i,...i->...", rels, rels))
    e = np.einsum("...d,...di->...i", inc / np.maximum(dist, 1e-12), -rels)  # sum of inc * unit(animal - drone)
    n = np.sqrt(np.einsum("...i,...i->...", e, e))[..., None]
    escape = np.where(n > 1e-12, e / np.maximum(n, 1e-12), animal_heading)
    return total, escape


def single_max(deltas: np.ndarray) -> np.ndarray:
    """D_single = max over drones, (..., n_drones) -> (...)."""
    return np.max(deltas, axis=-1)


def of_fleet(drone_pos: np.ndarray, drone_vel: np.ndarray, animal_pos: np.ndarray, animal_heading: np.ndarray,
             still_speed: float, cfg: DisturbanceConfig, multiplier: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every drone's disturbance on every animal, aggregated.

    Args:
      drone_pos, drone_vel: (E, D, 3) world frame, m and m/s (slower than ``still_speed`` counts as hovering).
      animal_pos, animal_heading: (E, A, 3) world frame, m and unit. multiplier: (D,) per-drone multipliers.

    Returns:
      pairwise (E, A, D), total (E, A) (``aggregate``), escape direction (E, A, 3), single-drone maximum (E, A).
    """
    rel = drone_pos[:, None, :, :] - animal_pos[:, :, None, :]  # (E, A, D, 3) drone - animal, m
    vn = norm(drone_vel)[..., None]  # (E, D, 1) m/s
    ddir = np.where(vn > still_speed, drone_vel / np.maximum(vn, 1e-9), 0.0)  # (E, D, 3) unit or 0
    delta = pairwise(rel, ddir[:, None, :, :], animal_heading[:, :, None, :], cfg, multiplier)  # (E, A, D)
    total, escape = aggregate(delta, rel, animal_heading)
    return delta, total, escape, single_max(delta)
