"""The correlated-velocity model of tracks (``wildsim.data.velocity``): its Kalman likelihood against the
multivariate normal density written out here, and its fit on tracks of an independent generator."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from wildsim.data import velocity


def increments_logpdf(t: np.ndarray, z: np.ndarray, speed: float, rate: float, sigma: float) -> float:
    """Log density of the fixes' offsets from the first, z_i - z_0 (i >= 1), of one run: per coordinate Gaussian
    with covariance s^2 G + sigma^2 (1 + I), where s^2 = speed^2 / 2 and G_ij = (g(t_i) + g(t_j) - g(|t_i - t_j|))
    / 2 is the covariance of the displacements over [t_0, t_i] and [t_0, t_j] of a stationary OU velocity:
    g(T) = integral_0^T integral_0^T exp(-rate |u - v|) du dv = 2 (rate T - 1 + exp(-rate T)) / rate^2."""
    def g(big_t):
        return 2 * (rate * big_t - 1 + np.exp(-rate * big_t)) / rate**2

    d = t[1:] - t[0]
    cov = speed**2 / 2 * (g(d)[:, None] + g(d)[None, :] - g(np.abs(d[:, None] - d[None, :]))) / 2
    cov += sigma**2 * (1 + np.eye(len(d)))
    return sum(multivariate_normal(np.zeros(len(d)), cov).logpdf(z[1:, c] - z[0, c]) for c in range(2))


def test_kalman_likelihood_is_the_density_of_the_offsets():
    rng = np.random.default_rng(0)
    runs, expected = [], 0.0
    for n in (2, 4, 7):  # runs of different lengths, irregular intervals
        t = np.cumsum(np.r_[0.0, rng.uniform(0.5, 3.0, n - 1)])
        z = rng.normal(0, 3, (n, 2)) + 10.0
        runs.append((t, z))
        expected += increments_logpdf(t, z, 1.7, 0.8, 1.3)
    width = max(len(t) for t, _ in runs)
    tt = np.stack([np.pad(t, (0, width - len(t)), mode="edge") for t, _ in runs])
    zz = np.stack([np.pad(z, ((0, width - len(z)), (0, 0)), mode="edge") for _, z in runs])
    r = velocity.paths(tt, zz, np.array([len(t) for t, _ in runs]))
    assert velocity.log_likelihood(r, 1.7, 0.8, 1.3) == pytest.approx(expected, rel=1e-9)


def test_two_fixes_hand_worked():
    # One step of 2 s at speed 2 m/s (s^2 = 2), rate 0.5 /s, noise 1 m: the offset's variance per coordinate is
    # 2 sigma^2 + s^2 g(2) = 2 + 2 * 2 (1 - 1 + e^-1) / 0.25 = 2 + 16 e^-1 = 7.886071; offset (3, -1) m.
    var = 2 + 16 * math.exp(-1)
    expected = -math.log(2 * math.pi * var) - (9 + 1) / (2 * var)
    r = velocity.paths(np.array([[0.0, 2.0]]), np.array([[[5.0, 5.0], [8.0, 4.0]]]), np.array([2]))
    assert velocity.log_likelihood(r, 2.0, 0.5, 1.0) == pytest.approx(expected, rel=1e-12)


def test_runs_follow_the_mask_and_segments_and_cut_long_runs():
    seg = np.array([0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1])
    mask = np.array([1, 1, 1, 0, 1, 1, 1, 1, 1, 1, 1, 0], bool)
    t = np.arange(12.0)
    r = velocity.runs(t, t, -t, seg, mask, min_fixes=2, max_fixes=4)
    # runs: [0, 3) in segment 0 (fix 4 alone is too short), [5, 11) in segment 1 cut into [5, 9) and [9, 11)
    assert r.valid.sum(1).tolist() == [3, 4, 2]
    assert r.t[r.valid].tolist() == [0, 1, 2, 5, 6, 7, 8, 9, 10]
    assert r.z[1, :, 1].tolist() == [-5, -6, -7, -8]


def crw_runs(speed: float, turn: float, noise: float, n_runs: int, n_fixes: int, rng) -> velocity.Runs:
    """Runs of a constant-speed correlated random walk (heading diffusing by turn^2 per s, 0.1 s steps), fixed at
    1-3 s intervals with Gaussian noise: its velocity autocorrelation is speed^2 exp(-turn^2 tau / 2)."""
    dt = 0.1
    gaps = rng.integers(10, 31, (n_runs, n_fixes - 1))  # steps of 0.1 s
    steps = np.concatenate([np.zeros((n_runs, 1), np.int64), np.cumsum(gaps, 1)], 1)
    total = int(steps.max())
    heading = rng.uniform(-np.pi, np.pi, n_runs)[:, None] + np.cumsum(
        turn * math.sqrt(dt) * rng.standard_normal((n_runs, total)), 1)
    pos = np.concatenate([np.zeros((n_runs, 1, 2)), np.cumsum(
        speed * dt * np.stack([np.cos(heading), np.sin(heading)], -1), 1)], 1)
    fixes = np.take_along_axis(pos, steps[..., None], 1) + noise * rng.standard_normal((n_runs, n_fixes, 2))
    return velocity.paths(steps * dt, fixes, np.full(n_runs, n_fixes))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fit_recovers_speed_and_decay_of_a_winding_walk_under_noise(seed):
    # A winding animal (1.5 m/s, turn 1.5 rad / sqrt(s): decay 1.125 /s) under 2 m noise: its 1-3 s chords are
    # mostly noise (median chord speed about 2 m/s), yet the likelihood separates the two.
    r = crw_runs(1.5, 1.5, 2.0, 200, 12, np.random.default_rng(seed))
    chord = np.median(np.hypot(*np.moveaxis(np.diff(r.z, axis=1), -1, 0)) / np.diff(r.t, axis=1))
    assert chord > 1.25 * 1.5
    f = velocity.fit(r, 2.0)
    assert f.speed == pytest.approx(1.5, rel=0.12)
    assert f.rate == pytest.approx(1.125, rel=0.3)
    assert (f.fixes, f.runs) == (2400, 200)


def test_fit_refuses_too_few_fixes():
    r = velocity.paths(np.array([[0.0, 1.0]]), np.zeros((1, 2, 2)), np.array([2]))
    with pytest.raises(ValueError, match="too few fixes"):
        velocity.fit(r, 1.0)
