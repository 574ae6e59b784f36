"""Step statistics of tracks and the paper's fit scores, shared by recorded and simulated tracks.

Tracks are concatenated fixes with a segment id (``seg``, non-decreasing; a segment is one continuous
track), times ``t`` in s and positions ``x, y`` in m (``parameters.md``, GPS data pipeline, Fit):

- speed at fix i: |p_{i+1} - p_i| / (t_{i+1} - t_i) (NaN at a segment's last fix);
- turn at fix i: the wrapped heading change from step i-1 to step i, in (-pi, pi] (NaN at a segment's ends and
  where either step has zero length);
- tortuosity at fix i: path length over the 6 steps from i-3 to i+3 over the displacement |p_{i+3} - p_{i-3}|
  (NaN near the ends or where the displacement is zero).

Scores (lower is better): Wasserstein distance over the observed std for speed and tortuosity; circular
Wasserstein (W1, radians) between 72-bin turning histograms; revisit |frac_sim - frac_emp| with
frac = repeated entries / entries into points of interest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import wasserstein_distance

TURN_BINS = 72
TORTUOSITY_HALF = 3  # steps each side


@dataclass
class Steps:
    """Per-fix statistics (n,) of concatenated tracks; NaN where undefined."""

    speed: np.ndarray  # m/s, outgoing step
    turn: np.ndarray  # rad, heading change into the outgoing step
    tortuosity: np.ndarray  # >= 1
    dt: np.ndarray  # s, outgoing step


def _shift_ok(seg: np.ndarray, k: int) -> np.ndarray:
    """(n,) True where fix i + k exists in the same segment as fix i."""
    n = len(seg)
    ok = np.zeros(n, bool)
    if abs(k) >= n:  # no fix has a partner k away
        return ok
    if k >= 0:
        ok[: n - k] = seg[k:] == seg[: n - k]
    else:
        ok[-k:] = seg[:k] == seg[-k:]
    return ok


def _shift(a: np.ndarray, k: int) -> np.ndarray:
    """a[i + k] at i (NaN outside)."""
    out = np.full(a.shape, np.nan)
    if abs(k) >= len(a):
        return out
    if k >= 0:
        out[: len(a) - k] = a[k:]
    else:
        out[-k:] = a[:k]
    return out


def runs(mask: np.ndarray, seg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(start, stop) indices of contiguous True runs that do not cross segments."""
    m = np.asarray(mask, bool)
    new_seg = np.r_[True, seg[1:] != seg[:-1]]
    last = np.r_[seg[1:] != seg[:-1], True]
    starts = np.flatnonzero(m & (new_seg | ~np.r_[False, m[:-1]]))
    stops = np.flatnonzero(m & (last | ~np.r_[m[1:], False])) + 1
    return starts, stops


def steps(t: np.ndarray, x: np.ndarray, y: np.ndarray, seg: np.ndarray) -> Steps:
    """Speed, turning angle and tortuosity of every fix (see the module docstring)."""
    nxt = _shift_ok(seg, 1)
    dx, dy, dt = _shift(x, 1) - x, _shift(y, 1) - y, _shift(t, 1) - t
    length = np.where(nxt, np.hypot(dx, dy), np.nan)
    dt = np.where(nxt, dt, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        speed = length / dt
    heading = np.where(length > 0, np.arctan2(dy, dx), np.nan)
    turn = np.angle(np.exp(1j * (heading - _shift(heading, -1))))
    turn = np.where(_shift_ok(seg, -1) & np.isfinite(turn), turn, np.nan)
    h = TORTUOSITY_HALF
    path = np.zeros(len(t))
    for k in range(-h, h):
        path += _shift(length, k)  # steps i-3 .. i+2 (step j goes from fix j to j + 1)
    disp = np.hypot(_shift(x, h) - _shift(x, -h), _shift(y, h) - _shift(y, -h))
    ok = _shift_ok(seg, h) & _shift_ok(seg, -h) & (disp > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        tort = np.where(ok, path / np.where(ok, disp, 1.0), np.nan)
    return Steps(speed=speed, turn=turn, tortuosity=tort, dt=dt)


def gps_noise(t: np.ndarray, x: np.ndarray, y: np.ndarray, seg: np.ndarray, lags: int) -> float:
    """m, GPS noise per coordinate estimated from the lag structure of position increments.

    For fixes i - k, i, i + k (k = 1..``lags``, one segment) with chord velocities u1 = (z_i - z_{i-k}) / d1 and
    u2 = (z_{i+k} - z_i) / d2, white noise of variance s^2 per coordinate adds s^2 (1/d1^2 + (1/d1 + 1/d2)^2 +
    1/d2^2) to E|u2 - u1|^2 / 2, while the animal's own velocity change grows with the time between the chords'
    middles ((d1 + d2) / 2). s^2 is the coefficient of the noise term in a least-squares fit of |u2 - u1|^2 / 2 on
    both; several lags make it identifiable at regular intervals. Returns 0 when the fit gives no noise. On
    tracks with 1-3 m noise at 1-3 s fixes it is within about 5 % (``tests/test_fit_recovery.py``).
    """
    rows, ys = [], []
    for k in range(1, lags + 1):
        ok = _shift_ok(seg, k) & _shift_ok(seg, -k)
        d1, d2 = (t - _shift(t, -k))[ok], (_shift(t, k) - t)[ok]
        good = (d1 > 0) & (d2 > 0)
        if not good.any():
            continue
        with np.errstate(divide="ignore", invalid="ignore"):  # rows off a segment's ends: dropped by ok, good
            u = [((a - _shift(a, -k)) / (t - _shift(t, -k)), (_shift(a, k) - a) / (_shift(t, k) - t))
                 for a in (x, y)]
        du2 = sum((u2[ok] - u1[ok]) ** 2 for u1, u2 in u)[good] / 2
        d1, d2 = d1[good], d2[good]
        rows.append(np.stack([(d1 + d2) / 2, 1 / d1**2 + (1 / d1 + 1 / d2) ** 2 + 1 / d2**2], -1))
        ys.append(du2)
    if not rows:
        return 0.0
    a, b = np.concatenate(rows), np.concatenate(ys)
    keep = np.isfinite(b)
    keep &= b <= 100 * np.median(b[keep])  # gross outliers only: trimming the tail would bias the noise low
    coef = np.linalg.lstsq(a[keep], b[keep], rcond=None)[0]
    return float(math.sqrt(max(coef[1], 0.0)))


def finite(a: np.ndarray) -> np.ndarray:
    return a[np.isfinite(a)]


def normalised_wasserstein(sim: np.ndarray, emp: np.ndarray) -> float:
    """W1(sim, emp) / std(emp) over the finite values (NaN if either side is empty)."""
    sim, emp = finite(sim), finite(emp)
    if sim.size == 0 or emp.size == 0:
        return float("nan")
    return float(wasserstein_distance(sim, emp) / max(float(np.std(emp)), 1e-12))


def turn_histogram(turn: np.ndarray, bins: int = TURN_BINS) -> np.ndarray:
    """(bins,) probabilities of the finite turning angles over [-pi, pi)."""
    a = finite(turn)
    idx = np.minimum(((a + np.pi) / (2 * np.pi) * bins).astype(np.int64), bins - 1)
    h = np.bincount(idx, minlength=bins).astype(np.float64)
    return h / max(h.sum(), 1.0)


def circular_w1(p: np.ndarray, q: np.ndarray) -> float:
    """W1 (radians) between two histograms on the circle with equal bins: bin width * min_c sum |F - c|,
    F the cumulative difference; the minimising c is F's median."""
    f = np.cumsum(p - q)
    return float(2 * np.pi / len(p) * np.abs(f - np.median(f)).sum())


def circular_turn_distance(sim: np.ndarray, emp: np.ndarray, bins: int = TURN_BINS) -> float:
    return circular_w1(turn_histogram(sim, bins), turn_histogram(emp, bins))


EXIT_FACTOR = 2.0  # a visit to a POI ends beyond this many arrival radii (hysteresis against GPS jitter)


def zone_entries(x: np.ndarray, y: np.ndarray, seg: np.ndarray, group: np.ndarray, pois: dict, radius: float
                 ) -> tuple[int, int, np.ndarray]:
    """Entries into points of interest and repeated entries, over tracks grouped by individual.

    Args:
      x, y, seg: concatenated fixes in time order within each segment (segments of one group in time order).
      group: (n,) the individual of each fix; ``pois[group]`` is its (K, 2) centres (same frame as x, y).
      radius: m, a fix within it of a centre enters that POI; the visit lasts until a fix is farther than
        ``EXIT_FACTOR * radius`` (or the segment ends), so jitter at the edge does not count as re-entries.

    Returns:
      (entries, repeats, entries per POI in ``pois`` order, concatenated). A repeat is an entry into a POI
      its individual had entered before.
    """
    entries = repeats = 0
    per_poi = []
    for g, centres in pois.items():
        sel = np.flatnonzero(group == g)
        counts = np.zeros(len(centres), np.int64)
        if len(centres) and sel.size:
            d2 = (x[sel, None] - centres[None, :, 0]) ** 2 + (y[sel, None] - centres[None, :, 1]) ** 2
            inside = d2 <= radius**2  # (m, K)
            event = inside | (d2 > (EXIT_FACTOR * radius) ** 2)  # fixes that set the visit state
            s = seg[sel]
            first = np.r_[True, s[1:] != s[:-1]]
            idx = np.arange(len(sel))[:, None]
            seg_start = np.maximum.accumulate(np.where(first, np.arange(len(sel)), 0))[:, None]
            last = np.maximum.accumulate(np.where(event, idx, -1), axis=0)  # last event fix at or before each fix
            visiting = (last >= seg_start) & np.take_along_axis(inside, np.maximum(last, 0), axis=0)
            prev = np.vstack([np.zeros((1, len(centres)), bool), visiting[:-1]])
            enter = visiting & (first[:, None] | ~prev)
            rows, cols = np.nonzero(enter)  # row-major: in time order
            seen = np.zeros(len(centres), bool)
            for c in cols:
                repeats += int(seen[c])
                seen[c] = True
                counts[c] += 1
            entries += len(rows)
        per_poi.append(counts)
    return entries, repeats, (np.concatenate(per_poi) if per_poi else np.zeros(0, np.int64))


def revisit_fraction(entries: int, repeats: int) -> float:
    return repeats / entries if entries else 0.0
