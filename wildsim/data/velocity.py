"""A correlated-velocity model of tracks observed with GPS noise, and its fit by Kalman likelihood.

The model: each coordinate's velocity is an Ornstein-Uhlenbeck process, ``du = -rate u dt + q dW``, the position
its integral, and every fix is the position plus white noise of ``gps_sigma`` m per coordinate (the integrated OU
or "OUF" model of animal tracking, e.g. Fleming et al. 2014, *Ecology* 95:1466). ``speed`` is the RMS speed, so
each coordinate's stationary velocity variance is speed^2 / 2.

Why it is here: a correlated random walk at constant speed ``v`` whose heading diffuses with ``turn``
rad / sqrt(s) has the velocity autocorrelation ``v^2 exp(-turn^2 tau / 2)``, the model's at ``speed = v`` and
``rate = turn^2 / 2``. Between fixes 1-3 s apart, a winding animal (exploit) moves a few metres, comparable to
GPS noise: its chord speeds and turning angles are then mostly noise, while the likelihood of the fixes under
this model separates the two, because GPS noise is independent between fixes and the animal's motion is not.
``wildsim.data.fit`` uses (speed, rate) as the statistics that each kernel's simulated, equally observed tracks
must match (``fit.calibrate_motion``), so the model need not be the animal's own.

Kalman filter, per run of fixes (both coordinates share one covariance: same times, same noise). Exact
discretisation over a gap d, with e = exp(-rate d) and s^2 = speed^2 / 2 (covariance P = [[Pxx, Pxu], [Pxu, Puu]]):

    x' = x + (1 - e) / rate u,   u' = e u
    Qxx = s^2 / rate^2 (2 rate d - 3 + 4 e - e^2),  Qxu = s^2 / rate (1 - e)^2,  Quu = s^2 (1 - e^2)

A run starts at its first fix (position known to the noise, velocity at its stationary law); the likelihood is
that of the fixes after it (a diffuse prior on the position).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wildsim.data import tracks

RATE_BOUNDS = (1e-3, 50.0)  # 1/s, velocity decay rates searched
SPEED_BOUNDS = (1e-3, 100.0)  # m/s, RMS speeds searched


@dataclass(frozen=True)
class Runs:
    """Runs of fixes stepped in lockstep: times ``t`` (R, L) s, positions ``z`` (R, L, 2) m, ``valid`` (R, L)."""

    t: np.ndarray
    z: np.ndarray
    valid: np.ndarray

    @property
    def fixes(self) -> int:
        return int(self.valid.sum())


def runs(t: np.ndarray, x: np.ndarray, y: np.ndarray, seg: np.ndarray, mask: np.ndarray, min_fixes: int = 3,
         max_fixes: int | None = None) -> Runs:
    """The contiguous runs of fixes in ``mask`` (n,) within each segment ``seg`` (n,), of at least ``min_fixes``;
    runs longer than ``max_fixes`` are cut into consecutive pieces of ``max_fixes`` (the last one shorter)."""
    starts, ends = tracks.runs(mask, seg)
    if max_fixes is not None and starts.size:
        cuts = [np.arange(a, b, max_fixes) for a, b in zip(starts, ends, strict=True)]
        starts = np.concatenate(cuts)
        ends = np.minimum(starts + max_fixes, np.repeat(ends, [len(c) for c in cuts]))
    keep = ends - starts >= min_fixes
    starts, ends = starts[keep], ends[keep]
    lens = ends - starts
    width = int(lens.max()) if lens.size else 0
    col = np.arange(width)[None, :]
    idx = starts[:, None] + np.minimum(col, lens[:, None] - 1)
    return Runs(t[idx], np.stack([x[idx], y[idx]], -1), col < lens[:, None])


def paths(t: np.ndarray, pos: np.ndarray, lengths: np.ndarray) -> Runs:
    """Runs of paths sampled at times ``t`` (P, F) s, positions ``pos`` (P, F, 2) m, path p cut to ``lengths[p]``."""
    return Runs(t, pos, np.arange(t.shape[1])[None, :] < np.asarray(lengths)[:, None])


def log_likelihood(r: Runs, speed: float, rate: float, gps_sigma: float) -> float:
    """Log-likelihood of the runs' fixes after their first under the model (module docstring)."""
    s2, noise = speed**2 / 2, max(gps_sigma, 1e-3) ** 2
    n = r.t.shape[0]
    pos, vel = r.z[:, 0].copy(), np.zeros((n, 2))  # (R, 2) filtered means
    pxx, pxu, puu = np.full(n, noise), np.zeros(n), np.full(n, s2)
    total = 0.0
    for k in range(1, r.t.shape[1]):
        on = r.valid[:, k]
        d = np.where(on, r.t[:, k] - r.t[:, k - 1], 0.0)
        y = rate * d
        em = np.expm1(-y)  # e - 1
        e = 1.0 + em
        f = -em / rate
        qxx = s2 / rate**2 * (2 * y + 2 * em - em * em)  # = 2y - 3 + 4e - e^2, without the cancellation
        qxu = s2 / rate * em * em
        quu = -s2 * em * (1.0 + e)
        axx = pxx + 2 * f * pxu + f * f * puu + qxx
        axu = e * (pxu + f * puu) + qxu
        auu = e * e * puu + quu
        pred = pos + f[:, None] * vel
        vel = e[:, None] * vel
        s = axx + noise
        innov = r.z[:, k] - pred
        total += float(np.sum(np.where(on, -np.log(2 * math.pi * s) - np.sum(innov**2, -1) / (2 * s), 0.0)))
        k0, k1 = axx / s, axu / s
        pos = np.where(on[:, None], pred + k0[:, None] * innov, pos)
        vel = np.where(on[:, None], vel + k1[:, None] * innov, vel)
        pxx = np.where(on, axx * (1 - k0), pxx)
        pxu = np.where(on, axu * (1 - k0), pxu)
        puu = np.where(on, auu - k1 * axu, puu)
    return total


@dataclass(frozen=True)
class VelocityFit:
    speed: float  # m/s, RMS speed
    rate: float  # 1/s, velocity decay rate
    fixes: int
    runs: int


def fit(r: Runs, gps_sigma: float, start: tuple[float, float] | None = None) -> VelocityFit:
    """Maximum-likelihood (speed, rate) of the runs at known GPS noise ``gps_sigma`` m (Nelder-Mead on logs)."""
    from scipy.optimize import minimize

    if r.fixes - r.t.shape[0] < 3:
        raise ValueError(f"too few fixes ({r.fixes} in {r.t.shape[0]} runs) to fit a velocity model")
    lo = np.log([SPEED_BOUNDS[0], RATE_BOUNDS[0]])
    hi = np.log([SPEED_BOUNDS[1], RATE_BOUNDS[1]])
    if start is None:
        chord = np.hypot(*np.moveaxis(np.diff(r.z, axis=1), -1, 0)) / np.maximum(np.diff(r.t, axis=1), 1e-9)
        start = (float(np.median(chord[r.valid[:, 1:]])), 1.0 / float(np.median(np.diff(r.t, axis=1)[r.valid[:, 1:]])))
    x0 = np.clip(np.log(np.maximum(start, 1e-6)), lo, hi)

    def loss(theta: np.ndarray) -> float:
        th = np.clip(theta, lo, hi)
        return -log_likelihood(r, math.exp(th[0]), math.exp(th[1]), gps_sigma) + 1e3 * float(np.sum((theta - th) ** 2))

    simplex = x0 + np.array([[0.0, 0.0], [0.3, 0.0], [0.0, 0.3]])  # 35 % steps (scipy: 5 %, or 0.00025 at 0)
    res = minimize(loss, x0, method="Nelder-Mead",
                   options={"xatol": 1e-3, "fatol": 1e-3, "maxiter": 400, "initial_simplex": simplex})
    th = np.clip(res.x, lo, hi)
    return VelocityFit(math.exp(th[0]), math.exp(th[1]), r.fixes, int(r.t.shape[0]))
