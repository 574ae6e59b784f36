"""Reward terms as pure functions; the reward is ``sum_k weights[k] * terms[k]``.

Every function is batched over leading axes ``(n_envs, ...)``; ``tests/test_reward.py`` holds the
hand-worked values (the analytic optimum gives a trade-off term of 1).
"""

from __future__ import annotations

import numpy as np

from wildsim.config import AlphaDraw, RewardConfig


def draw_alpha(draw: AlphaDraw, gens: list[np.random.Generator]) -> np.ndarray:
    """(n,) one ``reward.alpha`` per episode, each from its env's generator (one number drawn from each); the
    fixed value (nothing drawn) for a fixed draw. ``uniform``: ``U(lo, hi)``; ``choice``: one of the values."""
    if draw.kind == "fixed":
        return np.full(len(gens), draw.values[0])
    if draw.kind == "uniform":
        lo, hi = draw.values
        return np.array([g.uniform(lo, hi) for g in gens], dtype=np.float64)
    values = np.asarray(draw.values, dtype=np.float64)
    return values[[int(g.integers(len(values))) for g in gens]]


def normaliser(view_range: float | np.ndarray, alpha: float | np.ndarray = 0.55, s_xy: float = 80.0,
               s_z: float = 60.0) -> np.ndarray:
    """s_r: the largest value of ``alpha (1 - D) + (1 - alpha) r_dist`` a hovering drone can reach.

    With ``S = sqrt(S_xy^2 + S_z^2)`` the optimum lies at distance ``lambda S`` along the direction
    ``(S_z, S_xy) / S`` (out, up), where ``lambda = S_xy S_z / S^2 ln(alpha r S / ((1 - alpha) S_xy S_z))``.
    Returns ``(1 - alpha)(-lambda S / r) + alpha (1 - exp(-lambda S^2 / (S_xy S_z)))``, the broadcast shape of
    ``view_range`` and ``alpha`` (an array of alphas in [0, 1): one per episode).
    """
    r = np.asarray(view_range, dtype=np.float64)
    s = np.hypot(s_xy, s_z)
    if np.ndim(alpha):
        alpha = np.asarray(alpha, dtype=np.float64)
        arg = alpha * r * s / ((1.0 - alpha) * s_xy * s_z)
    else:
        arg = alpha * r * s / ((1.0 - alpha) * s_xy * s_z) if alpha < 1.0 else np.inf
    lam = s_xy * s_z / s**2 * np.log(np.maximum(arg, 1.0))
    return (1.0 - alpha) * (-lam * s / r) + alpha * (1.0 - np.exp(-lam * s**2 / (s_xy * s_z)))


def optimum_offset(view_range: float, alpha: float = 0.55, s_xy: float = 80.0, s_z: float = 60.0
                   ) -> tuple[float, float]:
    """(horizontal, vertical) offset in m of the analytic optimum of ``normaliser``."""
    s = np.hypot(s_xy, s_z)
    lam = s_xy * s_z / s**2 * np.log(alpha * view_range * s / ((1.0 - alpha) * s_xy * s_z))
    return float(lam * s * s_z / s), float(lam * s * s_xy / s)


def distance_reward(visible: np.ndarray, dist: np.ndarray, view_range: np.ndarray) -> np.ndarray:
    """r_dist = -dist / range if visible else -1; (...) -> (...)."""
    return np.where(visible, -dist / view_range, -1.0)


def trade(d_bar: np.ndarray, r_dist_mean: np.ndarray, s_r: np.ndarray, alpha: float | np.ndarray) -> np.ndarray:
    """clip((alpha (1 - D_bar) + (1 - alpha) mean r_dist) / s_r, 0, 1); (n_envs,) each (``s_r`` and ``alpha`` per
    env, or one for all)."""
    return np.clip((alpha * (1.0 - d_bar) + (1.0 - alpha) * r_dist_mean) / s_r, 0.0, 1.0)


def align(visible: np.ndarray, v_norm: np.ndarray, h_norm: np.ndarray, delta: float) -> np.ndarray:
    """Alignment score, 0 when not visible; normalised offsets v/(vfov/2), h/(hfov/2); (...) -> (...)."""
    a = 1.0 - (np.maximum(0.0, np.abs(v_norm) - delta) + np.maximum(0.0, np.abs(h_norm) - delta)) / 2.0
    return np.where(visible, np.clip(a, 0.0, 1.0), 0.0)


def smoothness(speed_frac: np.ndarray, yaw_frac: np.ndarray, reversal: np.ndarray, cfg: RewardConfig
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Speed, yaw and turn penalties per drone with beta inside the power.

    Args:
      speed_frac: (...) v / v_max; yaw_frac: (...) |theta| / theta_max;
      reversal: (...) max(0, -<u_t, u_{t-1}>).
    """
    q = cfg.exponent
    return (_power(cfg.beta_speed * speed_frac, q), _power(cfg.beta_yaw * yaw_frac, q),
            _power(cfg.beta_turn * reversal * speed_frac, q))


def _power(x: np.ndarray, q: float) -> np.ndarray:
    """x ** q for x >= 0; the paper's q = 1.5 as x sqrt(x), several times cheaper than a general power."""
    return x * np.sqrt(x) if q == 1.5 else x**q


def proximity(dist: np.ndarray, radius: float, k: float) -> np.ndarray:
    """(e^(k c) - 1) / (e^k - 1) with c = 1 - d / R inside R, else 0; (...) -> (...) in [0, 1]."""
    c = np.clip(1.0 - dist / radius, 0.0, 1.0)
    return np.expm1(k * c) / np.expm1(k)


def separation(q: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Viewpoint separation: mean over animals with pairs of the mean of (1 - q_i . q_j) / 2.

    Args:
      q: (n_envs, n_drones, n_animals, 3) unit vectors from each animal to each drone.
      valid: (n_envs, n_drones, n_drones, n_animals) which pairs (i < j) count for each animal.

    Returns:
      (n_envs,) in [0, 1]; 0 where no animal has a valid pair.
    """
    dots = np.einsum("edak,efak->edfa", q, q)
    score = (1.0 - dots) / 2.0
    n_pairs = valid.sum(axis=(1, 2))  # (E, A)
    per_animal = np.where(n_pairs > 0, (score * valid).sum(axis=(1, 2)) / np.maximum(n_pairs, 1), 0.0)
    has = n_pairs > 0
    return np.where(has.any(axis=1), (per_animal * has).sum(axis=1) / np.maximum(has.sum(axis=1), 1), 0.0)


def total(terms: dict[str, np.ndarray], cfg: RewardConfig) -> np.ndarray:
    """Weighted sum of the named terms (unknown weights are 0)."""
    out = 0.0
    for k, w in cfg.weights:
        if w != 0.0:
            out = out + w * terms[k]
    return out
