"""Synthetic GPS tracks with known parameters, written as Movebank CSV (test fixtures and examples).

A movement model runs at 0.1 s (``wildsim.data.fit.simulate``, the simulator's movement step) and is recorded
at the steps ``gps_sample`` draws (irregular GPS-like intervals); ``write_movebank`` adds position noise and
writes the fixes as a Movebank CSV in WGS84 (inverse of a UTM projection).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from wildsim.data.movebank import unproject

ORIGIN_CRS = "EPSG:32633"  # UTM 33N
ORIGIN_XY = (500000.0, 5540000.0)  # about 15.0 E, 50.0 N


def gps_sample(n_paths: int, duration_s: float, gaps_s: tuple[float, ...], rng: np.random.Generator,
               dt: float = 0.1) -> np.ndarray:
    """(P, F) simulator steps of fixes taken at gaps drawn uniformly from ``gaps_s`` (multiples of ``dt``)."""
    n = int(duration_s / min(gaps_s)) + 1
    gaps = np.rint(rng.choice(np.asarray(gaps_s), (n_paths, n - 1)) / dt).astype(np.int64)
    steps = np.concatenate([np.zeros((n_paths, 1), np.int64), np.cumsum(gaps, axis=1)], axis=1)
    return steps[:, : int(np.min(np.sum(steps <= duration_s / dt, axis=1)))]


def write_movebank(path: str | Path, steps: np.ndarray, pos: np.ndarray, noise_m: float, rng: np.random.Generator,
                   dt: float = 0.1, start: str = "2024-05-01 06:00:00", spacing_m: float = 5000.0) -> pd.DataFrame:
    """Write paths (P, F, 2) m sampled at ``steps`` (P, F) as a Movebank CSV; returns the frame written.

    Path p is individual ``animal<p>``, shifted ``p * spacing_m`` east, with N(0, noise_m^2) position noise.
    """
    p, f = steps.shape
    x = pos[..., 0] + ORIGIN_XY[0] + spacing_m * np.arange(p)[:, None] + noise_m * rng.standard_normal((p, f))
    y = pos[..., 1] + ORIGIN_XY[1] + noise_m * rng.standard_normal((p, f))
    lon, lat = unproject(x.ravel(), y.ravel(), ORIGIN_CRS)
    t = pd.Timestamp(start) + pd.to_timedelta(np.rint(steps.ravel() * dt * 1000).astype(np.int64), unit="ms")
    ids = np.repeat([f"animal{i}" for i in range(p)], f)
    df = pd.DataFrame({"timestamp": t.strftime("%Y-%m-%d %H:%M:%S.%f").str[:-3], "location-long": lon,
                       "location-lat": lat, "individual-local-identifier": ids})
    df.to_csv(path, index=False, float_format="%.9f")
    return df
