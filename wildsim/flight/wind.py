"""Wind: one vector per env, advanced once per env step, the same in both fidelities for the same seed.

Pure functions over (E, 3) arrays. The kinematic drone adds the wind to its velocity; the dynamic drone feels
it as drag on its body (MuJoCo's fluid model, ``opt.wind`` per simulation). ``WindConfig`` documents the kinds.
"""

from __future__ import annotations

import numpy as np

from wildsim.config import WindConfig

FT = 0.3048  # m per ft

# Uniforms per env per step that each kind draws (``wildsim.core.rng.StepNoise`` slot "wind").
DRAWS = {"none": 0, "constant": 0, "gusty": 2, "dryden": 4}


def base(cfg: WindConfig, direction: np.ndarray) -> np.ndarray:
    """(n, 3) mean wind of ``cfg.speed`` from the drawn directions (n,) rad; zero for ``kind="none"``."""
    speed = 0.0 if cfg.kind == "none" else cfg.speed
    return speed * np.stack([np.cos(direction), np.sin(direction), np.zeros_like(direction)], -1)


def dryden_scales(speed: float, altitude_m: float) -> tuple[np.ndarray, np.ndarray]:
    """MIL-F-8785C low-altitude turbulence: (3,) intensities sigma (m/s) and length scales L (m), axes x, y, z.

    ``speed`` is the wind at 20 ft (m/s); sigma_w = 0.1 speed, sigma_u = sigma_v = sigma_w / (0.177 +
    0.000823 h)^0.4, L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2, with h the altitude in ft.
    """
    h = altitude_m / FT
    k = 0.177 + 0.000823 * h
    sigma_w = 0.1 * speed
    sigma_u = sigma_w / k**0.4
    length_u = h / k**1.2 * FT
    return np.array([sigma_u, sigma_u, sigma_w]), np.array([length_u, length_u, h * FT])


def advance(cfg: WindConfig, wind: np.ndarray, mean: np.ndarray, u: np.ndarray | None, dt: float) -> np.ndarray:
    """The wind one step later, (E, 3).

    Args:
      cfg: the wind configuration. wind: (E, 3) current wind, m/s. mean: (E, 3) the episode's base wind.
      u: (E, DRAWS[cfg.kind]) uniforms of this step (None for kinds that draw none). dt: step, s.
    """
    if cfg.kind == "gusty":  # the paper: w <- r w + (1 - r) base + N(0, sigma^2) horizontally
        r = np.sqrt(-2.0 * np.log(u[:, 0]))
        gust = np.zeros_like(wind)
        gust[:, 0], gust[:, 1] = r * np.cos(2 * np.pi * u[:, 1]), r * np.sin(2 * np.pi * u[:, 1])
        rho = cfg.gust_retention
        return rho * wind + (1.0 - rho) * mean + cfg.gust_sigma * gust
    if cfg.kind == "dryden":  # first-order Gauss-Markov per axis: the turbulence field advected at the mean speed
        sigma, length = dryden_scales(cfg.speed, cfg.dryden_altitude)
        a = np.exp(-dt * cfg.speed / length)
        r1, r2 = np.sqrt(-2.0 * np.log(u[:, 0])), np.sqrt(-2.0 * np.log(u[:, 2]))
        n = np.stack([r1 * np.cos(2 * np.pi * u[:, 1]), r1 * np.sin(2 * np.pi * u[:, 1]),
                      r2 * np.cos(2 * np.pi * u[:, 3])], -1)
        return mean + a * (wind - mean) + sigma * np.sqrt(1.0 - a * a) * n
    return wind
