"""Fit the synthetic animal models (CRW, EE, POI, LPOI, ...) to a processed track folder and score them against it.

    python -m wildsim.data.fit data/processed/pigeons --out results/data/pigeons/pigeon_fitted.json --compare pigeon

Method (``parameters.md``, GPS data pipeline, Fit; choices where it is silent are marked *):

1. statistics of every fix of the chosen split (``wildsim.data.tracks``): speed, turning angle, tortuosity;
2. states: k-means (k = 2) on z-scored (speed, |turn|, tortuosity); exploit = the cluster with the larger mean
   |turn|; a centred rolling median of 5 fixes within each segment. *Fixes with an undefined feature (track
   ends, zero-length steps) are classified with that feature at its median.
3. per kernel (CRW: all fixes; EE/POI/LPOI: the fixes of each state, at least two fixes from a switch): AR(1)
   speed by OLS ``v_{t+1} = c + phi v_t`` on consecutive fixes, rescaled to the simulator's 0.1 s
   (``ret_sim = phi^(0.1 / dt_obs)``): the kernel's ``smooth`` = 1 - ret_sim;
4. *target speed and turning noise by indirect inference on a correlated-velocity model (``wildsim.data.velocity``:
   an integrated Ornstein-Uhlenbeck velocity observed with the data's GPS noise, fitted by Kalman likelihood to
   the state's runs of fixes, gives an RMS speed and a velocity decay rate): the kernel's one-kernel model is
   simulated on runs sampled like the data's (intervals and run lengths drawn from the data's), observed like
   them, fitted with the same model, and its target speed and turning noise are scaled until the two fits agree
   (``calibrate_motion``); the speed noise so that the simulated chord speeds have the data's interquartile
   range (``calibrate_spread``; zero where GPS noise and winding already explain it); two rounds. The paper's
   search on the circular Wasserstein distance of turning angles is what this replaces: where GPS noise is
   comparable to a state's chords (a winding exploit state at 1-3 s fixes under 1.5-2 m noise) turning angles and
   chord speeds are mostly noise, and speed and turning traded off there (up to +67 % on the exploit speed). The
   kernel's heading update ``unit(lambda v + sigma eps)`` equals ``unit(v + (sigma / lambda) eps)``: without a
   bias only the ratio sigma / lambda is identifiable, so lambda is fixed at ``persistence`` (the paper's 0.9).
   Simulations use common random numbers across candidates; the turning angles' W1 at the result is reported.
5. dwell = median duration of contiguous exploit runs (POI / LPOI); *EE: Poisson encounters at a rate and a dwell
   after the last one that give the data's explore and exploit run lengths (``state_process``); POIs = DBSCAN
   (``min_samples`` 20, *eps ``poi_eps_m``) on exploit fixes of each individual in projected coordinates;
   *arrival radius = eps; LPOI initial preference of a POI = its revisit rate (repeated entries / entries); *the
   preset's ``lpoi_initial_value`` is their mean;
6. scores: each registered synthetic model (``wildsim.task.animals.synthetic()``) is simulated (``sim_paths`` seeds x
   ``sim_steps`` steps of 0.1 s, as the paper's 20 x 50,000), sampled like the data, against all fixes of the
   split. *Simulated animals start at an individual's first fix, heading anywhere, at a speed drawn from the
   data's, and move among that individual's POIs (POI / LPOI targets, LPOI initial preferences, and the revisit
   count of every model). The fraction of the simulated steps in exploit of each model is reported beside the
   data's (``details.simulated_exploit_fraction``).

Every simulated path is the simulator's animal: the fitted preset is read as the simulator reads it
(``config.species_movement``), and the path steps through the model's own ``step`` (``wildsim.task.animals``) with the
simulator's per-episode counter-based noise streams and resource maps (``wildsim.core.rng``), one episode per path;
there are no drones, so no disturbance. *Simulated fixes are observed as the data's were (``Observation``: GPS
noise estimated by ``tracks.gps_noise``, and the pipeline's smoother if it ran) before any statistic of them is
compared with the data's.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from wildsim.config import (
    SPECIES,
    ConfigError,
    EnvConfig,
    Kernel,
    MovementConfig,
    WorldConfig,
    override,
    parse_overrides,
    species_movement,
)
from wildsim.core import files
from wildsim.core.rng import StepNoise, episode_seeds
from wildsim.data import DataError, velocity
from wildsim.data import tracks as tr
from wildsim.data.movebank import kalman_smooth, load_processed
from wildsim.task import animals
from wildsim.task import movement as mv
from wildsim.tools import cli
from wildsim.world import resources

SEARCH_MODEL = "crw"  # the one-kernel model whose turning the kernel search fits
SCORES = ("speed", "turn", "tortuosity", "revisit")
SPREAD_BOOTSTRAP = 200  # resamples of a state's chord speeds for the sampling error of their interquartile range
SPREAD_Z = 2.0  # speed noise is fitted where the chord spread exceeds a constant speed's by this many errors


@dataclass(frozen=True)
class FitConfig:
    split: str = "train"  # train | test | all: which fixes the fit uses (and is scored against)
    dt: float = 0.1  # s, simulator step
    median_window: int = 5  # fixes, centred rolling median of the states
    kmeans_n_init: int = 4
    persistence: float = 0.9  # lambda of every fitted kernel (only turn_sigma / persistence is identifiable)
    ratio_min: float = 1e-3  # bounds of turn_sigma / persistence
    ratio_max: float = 10.0
    search_paths: int = 2000  # simulated paths per calibration step
    search_fixes: int = 8  # sampled fixes per path of the chord-speed and turning statistics
    run_fixes: int = 64  # longer runs of a state are cut into runs of this many fixes (velocity model)
    motion_rounds: int = 8  # most indirect-inference steps of (target speed, turning noise) per round
    motion_tol: float = 0.005  # ... stop when both multiplicative updates are within this of 1 (log)
    sim_paths: int = 20  # scoring: seeds (paper: 20)
    sim_steps: int = 50000  # scoring: steps of 0.1 s per seed (paper: 50,000)
    poi_eps_m: float = 15.0  # DBSCAN neighbourhood radius; also the POI arrival radius
    poi_min_samples: int = 20  # DBSCAN min_samples (paper)
    poi_grid_m: float = 1.0  # exploit fixes are binned to this grid (weighted) before DBSCAN
    speed_max: float | None = None  # m/s clamp of simulated speeds; None: the world's (12) or the data's quantile
    speed_max_quantile: float = 0.999  # ... this quantile of the data's speeds, rounded up, if it is higher
    gps_sigma_m: float | None = None  # m, GPS noise added to simulated fixes; None: estimated (smoothed: pipeline's)
    speed_rounds: int = 2  # rounds of (turning search, simulated speed calibration) per kernel
    noise_lags: int = 3  # fix lags of the GPS-noise regression
    seed: int = 0

    def validate(self) -> FitConfig:
        def check(cond: bool, name: str, msg: str) -> None:
            if not cond:
                raise ConfigError(f"fit.{name}: {msg}")

        check(self.split in ("train", "test", "all"), "split", f"must be train, test or all, got {self.split!r}")
        check(self.median_window >= 1 and self.median_window % 2 == 1, "median_window", "must be odd and >= 1")
        check(0 < self.ratio_min < self.ratio_max, "ratio_min", "need 0 < ratio_min < ratio_max")
        check(self.persistence > 0, "persistence", "must be > 0")
        for name in ("search_paths", "search_fixes", "sim_paths", "sim_steps", "poi_min_samples", "kmeans_n_init"):
            check(getattr(self, name) >= 1, name, "must be >= 1")
        check(self.run_fixes >= 3 and self.motion_rounds >= 1, "run_fixes", "need run_fixes >= 3, motion_rounds >= 1")
        check(self.search_fixes >= 3, "search_fixes", "must be >= 3 (a turn needs three fixes)")
        check(self.poi_eps_m > 0 and self.poi_grid_m > 0, "poi_eps_m", "must be > 0")
        check(self.gps_sigma_m is None or self.gps_sigma_m >= 0, "gps_sigma_m", "must be >= 0 (or None)")
        check(self.speed_rounds >= 1 and self.noise_lags >= 1, "speed_rounds", "must be >= 1")
        return self


# ---------------------------------------------------------------------------------------------
# Empirical side.

@dataclass
class Data:
    """The fixes of one split with their statistics, states and POIs (absolute projected coordinates)."""

    t: np.ndarray  # (n,) s since segment start
    x: np.ndarray  # (n,) m, projected frame (segment centre added back)
    y: np.ndarray
    seg: np.ndarray  # (n,) segment id
    individual: np.ndarray  # (n,) individual of each fix
    steps: tr.Steps
    state: np.ndarray  # (n,) EXPLORE | EXPLOIT after smoothing
    pois: dict  # individual -> (K, 2) centres
    poi_values: dict  # individual -> (K,) revisit rates
    entries: int
    repeats: int
    obs: Observation


@dataclass(frozen=True)
class Observation:
    """How the data's fixes were observed, applied to simulated fixes before their statistics (like with like):
    Gaussian noise of ``gps_sigma`` m per coordinate, then the pipeline's Kalman/RTS smoother if it ran."""

    gps_sigma: float  # m
    source: str  # estimated | ingest (raw fixes of smoothed data) | pipeline (kalman_gps_sigma) | set (fit.gps_sigma_m)
    smooth: tuple[float, float] | None = None  # (accel_sigma, gps_sigma) of the pipeline's smoother, if on

    def apply(self, t: np.ndarray, x: np.ndarray, y: np.ndarray, seg: np.ndarray, rng: np.random.Generator
              ) -> tuple[np.ndarray, np.ndarray]:
        """Observed (x, y) (n,) of true fixes at times ``t`` (n,) s in segments ``seg``."""
        if self.gps_sigma > 0:
            x = x + self.gps_sigma * rng.standard_normal(x.shape)
            y = y + self.gps_sigma * rng.standard_normal(y.shape)
        if self.smooth is not None:
            x, y = kalman_smooth(t, x, y, seg, *self.smooth)
        return x, y


def observation(folder: str | Path, t: np.ndarray, x: np.ndarray, y: np.ndarray, seg: np.ndarray,
                cfg: FitConfig) -> Observation:
    """The data's observation model. Noise: ``fit.gps_sigma_m`` when set; for data the pipeline smoothed, the
    noise the ingest estimated on the raw fixes (``report.gps_sigma_m``; the smoothed fixes' residual noise is not
    white), or the pipeline's ``kalman_gps_sigma`` for folders without it; else estimated from the fixes
    (``tracks.gps_noise``). Smoothed data: simulated fixes go through the same smoother."""
    record = load_processed(folder)[3]
    pipe = record["pipeline"]
    smooth = (pipe["kalman_accel_sigma"], pipe["kalman_gps_sigma"]) if pipe.get("smooth") else None
    if cfg.gps_sigma_m is not None:
        return Observation(cfg.gps_sigma_m, "set", smooth)
    if smooth is not None:
        raw = record["report"].get("gps_sigma_m")
        return (Observation(float(raw), "ingest", smooth) if raw is not None
                else Observation(float(pipe["kalman_gps_sigma"]), "pipeline", smooth))
    return Observation(tr.gps_noise(t, x, y, seg, cfg.noise_lags), "estimated")


def load_split(folder: str | Path, split: str) -> pd.DataFrame:
    """Fixes of a processed folder's split with absolute coordinates and the individual."""
    fixes, segments, _, _ = load_processed(folder)
    seg = segments if split == "all" else segments[segments.split == split]
    if len(seg) == 0:
        raise DataError(f"{folder}: no {split!r} segments to fit")
    f = fixes[fixes.segment.isin(seg.segment)].copy()
    s = seg.set_index("segment")
    f["x"] += s.x0.reindex(f.segment).to_numpy()
    f["y"] += s.y0.reindex(f.segment).to_numpy()
    f["individual"] = s.individual.reindex(f.segment).to_numpy()
    f["start"] = s.start.reindex(f.segment).to_numpy()
    return f.sort_values(["individual", "start", "segment", "t"], kind="stable").reset_index(drop=True)


def features(st: tr.Steps) -> np.ndarray:
    """(n, 3) speed, |turn|, tortuosity; undefined entries set to the column median."""
    f = np.stack([st.speed, np.abs(st.turn), st.tortuosity], -1)
    med = np.nanmedian(f, axis=0)
    return np.where(np.isfinite(f), f, med)


def classify(feat: np.ndarray, seed: int, n_init: int):
    """k-means (k = 2) on z-scored features; returns (labels with EXPLOIT = larger mean |turn|, model, mean, std)."""
    from sklearn.cluster import KMeans

    mu, sd = feat.mean(0), feat.std(0)
    sd = np.where(sd > 0, sd, 1.0)
    km = KMeans(n_clusters=2, n_init=n_init, random_state=seed).fit((feat - mu) / sd)
    lab = km.labels_
    turn_mean = [feat[lab == c, 1].mean() if np.any(lab == c) else -np.inf for c in (0, 1)]
    exploit = int(np.argmax(turn_mean))
    return np.where(lab == exploit, mv.EXPLOIT, mv.EXPLORE).astype(np.int8)


def rolling_median(state: np.ndarray, seg: np.ndarray, window: int) -> np.ndarray:
    """Centred rolling median of a 0/1 sequence within each segment (edges: nearest fix of the segment)."""
    n = len(state)
    idx = np.arange(n)
    starts = np.flatnonzero(np.r_[True, seg[1:] != seg[:-1]])
    lo = np.repeat(starts, np.diff(np.r_[starts, n]))
    hi = np.repeat(np.r_[starts[1:], n] - 1, np.diff(np.r_[starts, n]))
    h = window // 2
    votes = sum(state[np.clip(idx + k, lo, hi)].astype(np.int64) for k in range(-h, h + 1))
    return (votes > h).astype(np.int8)


def interior(state: np.ndarray, seg: np.ndarray, h: int) -> np.ndarray:
    """(n,) True at fixes whose ``h`` neighbours each side (within the segment) share their state: the kernels
    are fitted away from the switches, where the classified states mix the two (and a chord spans both)."""
    n = len(state)
    idx = np.arange(n)
    starts = np.flatnonzero(np.r_[True, seg[1:] != seg[:-1]])
    lo = np.repeat(starts, np.diff(np.r_[starts, n]))
    hi = np.repeat(np.r_[starts[1:], n] - 1, np.diff(np.r_[starts, n]))
    out = np.ones(n, bool)
    for k in range(-h, h + 1):
        out &= state[np.clip(idx + k, lo, hi)] == state
    return out


def find_pois(x: np.ndarray, y: np.ndarray, individual: np.ndarray, exploit: np.ndarray, cfg: FitConfig) -> dict:
    """Individual -> (K, 2) centres of DBSCAN clusters of its exploit fixes (binned to ``poi_grid_m``, weighted)."""
    from sklearn.cluster import DBSCAN

    out = {}
    for ind in pd.unique(individual):
        sel = (individual == ind) & exploit
        if sel.sum() < cfg.poi_min_samples:
            out[ind] = np.zeros((0, 2))
            continue
        pts = np.round(np.stack([x[sel], y[sel]], -1) / cfg.poi_grid_m)
        cells, inverse, counts = np.unique(pts, axis=0, return_inverse=True, return_counts=True)
        lab = DBSCAN(eps=cfg.poi_eps_m / cfg.poi_grid_m, min_samples=cfg.poi_min_samples).fit(
            cells, sample_weight=counts).labels_
        centres = [np.average(cells[lab == k], axis=0, weights=counts[lab == k]) * cfg.poi_grid_m
                   for k in range(lab.max() + 1)]
        out[ind] = np.array(centres).reshape(-1, 2)
    return out


def empirical(folder: str | Path, cfg: FitConfig) -> Data:
    f = load_split(folder, cfg.split)
    t, x, y = f.t.to_numpy(), f.x.to_numpy(), f.y.to_numpy()
    seg, ind = f.segment.to_numpy(), f.individual.to_numpy()
    st = tr.steps(t, x, y, seg)
    if np.isfinite(st.speed).sum() < 10:
        raise DataError(f"{folder}: too few fixes in the {cfg.split!r} split to fit ({len(t)})")
    state = rolling_median(classify(features(st), cfg.seed, cfg.kmeans_n_init), seg, cfg.median_window)
    pois = find_pois(x, y, ind, state == mv.EXPLOIT, cfg)
    entries, repeats, per_poi = tr.zone_entries(x, y, seg, ind, pois, cfg.poi_eps_m)
    values, i = {}, 0
    for k, c in pois.items():
        n = per_poi[i:i + len(c)]
        values[k] = np.where(n > 0, (n - 1) / np.maximum(n, 1), 0.0)
        i += len(c)
    obs = observation(folder, t, x - x.mean(), y - y.mean(), seg, cfg)
    return Data(t, x, y, seg, ind, st, state, pois, values, entries, repeats, obs)


def ar1(speed: np.ndarray, dt: np.ndarray, seg: np.ndarray, mask: np.ndarray, sim_dt: float
        ) -> tuple[float, float, float]:
    """(target_speed, smooth at ``sim_dt``, dt_obs) from OLS on consecutive fixes in ``mask`` (the fit keeps
    ``smooth``; target speed and speed noise are calibrated by simulation, ``fit_kernel``)."""
    nxt = np.r_[seg[1:] == seg[:-1], False]
    v0, v1 = speed, np.r_[speed[1:], np.nan]
    ok = mask & np.r_[mask[1:], False] & nxt & np.isfinite(v0) & np.isfinite(v1)
    if ok.sum() < 3:
        raise DataError(f"too few consecutive fixes ({int(ok.sum())}) in a state to fit its AR(1) speed")
    a, b = v0[ok], v1[ok]
    phi, c = np.polyfit(a, b, 1)
    phi = float(np.clip(phi, 1e-6, 1 - 1e-6))
    # GPS noise makes consecutive chord speeds anti-correlated (they share a fix): phi is clipped, c is then no
    # mean (reported as ``ar1_target_speed``; the kernel's target speed comes from ``calibrate_motion``).
    target = float(c / (1 - phi)) if 1e-6 < phi < 0.99 else float(np.mean(a))
    dt_obs = float(np.median(dt[ok]))
    return max(target, 0.0), 1.0 - phi ** (sim_dt / dt_obs), dt_obs


# ---------------------------------------------------------------------------------------------
# Simulated side.

@dataclass
class World:
    """What a batch of simulated paths moves in: start points and speeds, POIs (NaN-padded) and their values."""

    start: np.ndarray  # (P, 2) m
    pois: np.ndarray  # (P, K, 2)
    values: np.ndarray  # (P, K) LPOI initial preference of each POI
    group: np.ndarray  # (P,) individual whose POIs each path uses
    speeds: np.ndarray  # (S,) m/s, start speeds are drawn from these (the data's)


def make_world(data: Data, n_paths: int) -> World:
    inds = list(data.pois)
    first = {k: int(np.flatnonzero(data.individual == k)[0]) for k in inds}
    k_max = max([len(v) for v in data.pois.values()] + [0])
    start = np.zeros((n_paths, 2))
    pois = np.full((n_paths, max(k_max, 1), 2), np.nan)  # NaN rows: no POI
    values = np.zeros((n_paths, max(k_max, 1)))
    group = np.empty(n_paths, dtype=object)
    for p in range(n_paths):
        g = inds[p % len(inds)]
        i = first[g]
        start[p] = data.x[i], data.y[i]
        c = data.pois[g]
        pois[p, :len(c)] = c
        values[p, :len(c)] = data.poi_values[g]
        group[p] = g
    return World(start, pois, values, group, tr.finite(data.steps.speed))


def sample_steps(dt: np.ndarray, n_paths: int, n_fixes: int, sim_dt: float, rng: np.random.Generator) -> np.ndarray:
    """(P, F) simulator steps of the sampled fixes: gaps drawn from the data's intervals (at least one step)."""
    gaps = np.maximum(np.rint(rng.choice(tr.finite(dt), (n_paths, n_fixes - 1)) / sim_dt), 1).astype(np.int64)
    return np.concatenate([np.zeros((n_paths, 1), np.int64), np.cumsum(gaps, axis=1)], axis=1)


def fitted_config(movement: MovementConfig, dt: float, speed_max: float) -> EnvConfig:
    """The simulator's config of a fitted movement, at step ``dt`` s with the speed clamp ``speed_max`` m/s."""
    world = dataclasses.replace(WorldConfig(), dt=dt, animal_speed_max=speed_max)
    return dataclasses.replace(EnvConfig(), movement=movement, world=world).validate()


def simulate(model: str, env: EnvConfig, world: World, sample: np.ndarray, seed: int) -> np.ndarray:
    """Positions (P, F, 2) of animal model ``model`` of config ``env`` at the simulator steps ``sample`` (P, F)
    (``simulate_paths``)."""
    return simulate_paths(model, env, world, sample, seed)[0]


def simulate_paths(model: str, env: EnvConfig, world: World, sample: np.ndarray, seed: int
                   ) -> tuple[np.ndarray, float]:
    """Positions (P, F, 2) of animal model ``model`` of config ``env`` at the simulator steps ``sample`` (P, F),
    and the fraction of the simulated steps (all paths, steps 1 .. max of ``sample``) spent in exploit.

    One animal per path, each path one episode of the simulator: its generator (``seed``, path) gives the episode
    key and resource map (``rng.episode_seeds``) and the start heading and speed; the model's own ``step`` moves
    it, drawing from the per-episode counter-based stream. No drones, so no disturbance.
    """
    animal = animals.get(model)
    n, f = sample.shape
    ids = np.arange(n)
    gens = [np.random.default_rng([seed, i]) for i in ids]
    keys, map_seeds = zip(*(episode_seeds(g) for g in gens), strict=True)
    keys = np.array(keys, np.uint64)
    tables = np.zeros((n, resources.TABLE_SIZE), np.int64)
    if animal.uses_map or animal.uses_pois:
        tables = resources.simplex_tables(list(map_seeds))
    params = animal.setup(env, n)
    st = mv.AnimalState.empty(n, 1, world.pois.shape[1])
    start = animal.reset(params, st, ids, gens)
    if start is None:  # the fit's start: the individual's first fix, any heading, a speed of the data
        u = np.stack([g.random(2) for g in gens])  # (P, 2)
        ang = (2.0 * u[:, 0] - 1.0) * np.pi
        st.pos[:, 0, :2] = world.start
        st.heading[:, 0, 0], st.heading[:, 0, 1] = np.cos(ang), np.sin(ang)
        st.speed[:, 0] = np.quantile(world.speeds, u[:, 1])
    else:
        st.pos, st.heading, st.speed = start
    st.value[:] = world.values[:, None, : st.value.shape[2]]
    noise = StepNoise(animal.slots(1))
    calm = np.zeros((n, 1))
    away = np.zeros((n, 1, 3))
    step = np.zeros(n, np.int64)
    out = np.zeros((n, f, 2))
    out[:, 0] = st.pos[:, 0, :2]
    ptr = np.ones(n, np.int64)
    exploit = 0
    last = int(sample[:, -1].max())
    for k in range(1, last + 1):
        animal.step(params, st, animals.Surroundings(noise.draw(keys, step), calm, calm, away, tables, world.pois,
                                                     step))
        step += 1
        exploit += int(np.count_nonzero(st.mode == mv.EXPLOIT))
        hit = ptr < f
        hit[hit] = sample[ids[hit], ptr[hit]] == k
        if hit.any():
            out[hit, ptr[hit]] = st.pos[hit, 0, :2]
            ptr[hit] += 1
    return out, exploit / max(n * last, 1)


def observe(pos: np.ndarray, sample: np.ndarray, dt: float, obs: Observation | None, seed: int
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Times, observed x and y (P * F,) of paths ``pos`` (P, F, 2) at the steps ``sample`` (P, F) (each path one
    segment; ``obs``: noise with the generator ``seed``, smoother), and the concatenated segment ids."""
    n, f = sample.shape
    seg = np.repeat(np.arange(n), f)
    t, x, y = (sample * dt).ravel().astype(np.float64), pos[..., 0].ravel(), pos[..., 1].ravel()
    if obs is not None:
        x, y = obs.apply(t, x, y, seg, np.random.default_rng([seed, 99]))
    return t, x, y, seg


def path_steps(pos: np.ndarray, sample: np.ndarray, dt: float, obs: Observation | None = None, seed: int = 0
               ) -> tuple[tr.Steps, np.ndarray]:
    """Statistics of sampled paths (each path one segment), observed as the data were (``observe``), and the
    concatenated segment ids."""
    t, x, y, seg = observe(pos, sample, dt, obs, seed)
    return tr.steps(t, x, y, seg), seg


def stationary_speeds(k: Kernel, speed_max: float, n: int = 1024) -> np.ndarray:
    """(n,) m/s, evenly spaced quantiles of the kernel's stationary AR(1) speed, clipped to [0, speed_max]."""
    from scipy.stats import norm

    sd = k.speed_sigma / math.sqrt(max(1 - (1 - k.smooth) ** 2, 1e-12))
    return np.clip(k.target_speed + sd * norm.ppf((np.arange(n) + 0.5) / n), 0.0, speed_max)


@dataclass(frozen=True)
class Sampling:
    """How a state's fixes were taken, for simulated runs like them: the intervals (s) and the run lengths (fixes)
    of the state's runs (``velocity.runs``)."""

    dt: np.ndarray
    lengths: np.ndarray


def search_paths(kernel: Kernel, sampling: Sampling, cfg: FitConfig, speed_max: float, f: int
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Positions (P, F, 2) and steps (P, F) of ``cfg.search_paths`` paths of ``f`` fixes of ``kernel``'s one-kernel
    model (``SEARCH_MODEL``, starting at the kernel's stationary speeds), sampled at intervals of the data's; the
    same random numbers for every kernel."""
    rng = np.random.default_rng(cfg.seed)
    n = cfg.search_paths
    sample = sample_steps(sampling.dt, n, f, cfg.dt, rng)
    world = World(np.zeros((n, 2)), np.zeros((n, 0, 2)), np.zeros((n, 1)), np.zeros(n),
                  stationary_speeds(kernel, speed_max))
    env = fitted_config(MovementConfig(behaviour=SEARCH_MODEL, crw=kernel), cfg.dt, speed_max)
    return simulate(SEARCH_MODEL, env, world, sample, cfg.seed + 1), sample


def search_steps(kernel: Kernel, sampling: Sampling, cfg: FitConfig, speed_max: float, obs: Observation | None
                 ) -> tr.Steps:
    """Statistics of ``search_paths`` of ``cfg.search_fixes`` fixes, observed through ``obs``."""
    pos, sample = search_paths(kernel, sampling, cfg, speed_max, cfg.search_fixes)
    return path_steps(pos, sample, cfg.dt, obs, cfg.seed)[0]


def search_motion(kernel: Kernel, sampling: Sampling, cfg: FitConfig, speed_max: float, obs: Observation,
                  start: tuple[float, float]) -> velocity.VelocityFit:
    """The velocity model (``velocity.fit``) of ``search_paths`` cut to run lengths drawn from the data's, observed
    through ``obs``: the simulated side of ``calibrate_motion``."""
    pos, sample = search_paths(kernel, sampling, cfg, speed_max, int(sampling.lengths.max()))
    t, x, y, _ = observe(pos, sample, cfg.dt, obs, cfg.seed)
    lengths = np.random.default_rng([cfg.seed, 5]).choice(sampling.lengths, len(pos))
    runs_ = velocity.paths(t.reshape(sample.shape), np.stack([x, y], -1).reshape(pos.shape), lengths)
    return velocity.fit(runs_, obs.gps_sigma, start)


def calibrate_motion(k: Kernel, aim: velocity.VelocityFit, sampling: Sampling, cfg: FitConfig, speed_max: float,
                     obs: Observation) -> Kernel:
    """``k`` with target speed and turning noise scaled until its simulated, observed runs (``search_motion``) give
    the data's velocity model ``aim`` (indirect inference): the RMS speed follows the target speed, the velocity
    decay rate the square of the turning noise (a heading diffusing by turn^2 per s decorrelates at turn^2 / 2)."""
    for _ in range(cfg.motion_rounds):
        got = search_motion(k, sampling, cfg, speed_max, obs, (aim.speed, aim.rate))
        speed = float(np.clip(aim.speed / got.speed, 0.5, 2.0))
        turn = float(np.clip(math.sqrt(aim.rate / got.rate), 0.5, 2.0))
        ratio = float(np.clip(k.turn_sigma / k.persistence * turn, cfg.ratio_min, cfg.ratio_max))
        k = dataclasses.replace(k, target_speed=k.target_speed * speed, turn_sigma=k.persistence * ratio)
        if abs(math.log(speed)) < cfg.motion_tol and abs(math.log(turn)) < cfg.motion_tol:
            break
    return k


def calibrate_spread(k: Kernel, emp_speed: np.ndarray, sampling: Sampling, cfg: FitConfig, speed_max: float,
                     obs: Observation) -> Kernel:
    """``k`` with the speed noise whose simulated, observed chord speeds (``search_steps``) have the interquartile
    range of ``emp_speed`` (robust to a state's mislabelled fixes): the root in [0, 4 target speed] (Brent, common
    random numbers), or 0 where a constant speed spreads the chords as much as the data's to within ``SPREAD_Z``
    sampling errors of the data's range (GPS noise and winding explain the spread: at noise comparable to a
    state's chords the range hardly depends on the speed noise, and a noise fitted to sampling error would take
    its share of the RMS speed from the target speed)."""
    from scipy.optimize import brentq

    def excess(sigma: float) -> float:
        sim = tr.finite(search_steps(dataclasses.replace(k, speed_sigma=sigma), sampling, cfg, speed_max, obs).speed)
        q1, q3 = np.quantile(sim, (0.25, 0.75))
        return float(q3 - q1) - aim

    e1, e3 = np.quantile(emp_speed, (0.25, 0.75))
    aim = float(e3 - e1)
    boot = np.random.default_rng([cfg.seed, 3]).choice(emp_speed, (SPREAD_BOOTSTRAP, emp_speed.size))
    b1, b3 = np.quantile(boot, (0.25, 0.75), axis=1)
    se = float(np.std(b3 - b1))  # the interquartile range's sampling error (fixes resampled)
    hi = 4.0 * max(k.target_speed, 1e-3)
    lo_excess, hi_excess = excess(0.0), excess(hi)
    if lo_excess >= -SPREAD_Z * se:
        return dataclasses.replace(k, speed_sigma=0.0)
    if hi_excess <= 0:
        return dataclasses.replace(k, speed_sigma=hi)
    return dataclasses.replace(k, speed_sigma=float(brentq(excess, 0.0, hi, xtol=1e-3 * hi)))


def fit_kernel(data: Data, mask: np.ndarray, cfg: FitConfig, speed_max: float) -> tuple[Kernel, dict]:
    """One kernel from the fixes in ``mask``: AR(1) speed noise and smoothing from the chord speeds (``ar1``); target
    speed and turning noise by ``calibrate_motion`` to the fixes' velocity model; speed noise by
    ``calibrate_spread``; ``cfg.speed_rounds`` rounds of the two."""
    target, smooth, dt_obs = ar1(data.steps.speed, data.steps.dt, data.seg, mask, cfg.dt)
    runs_ = velocity.runs(data.t, data.x - data.x.mean(), data.y - data.y.mean(), data.seg, mask,
                          max_fixes=cfg.run_fixes)
    if runs_.fixes < 10:
        raise DataError(f"too few fixes in runs of 3 or more ({runs_.fixes}) in a state to fit its motion")
    aim = velocity.fit(runs_, data.obs.gps_sigma)
    ratio = float(np.clip(math.sqrt(2 * aim.rate * cfg.dt), cfg.ratio_min, cfg.ratio_max))  # turn sqrt(dt)
    k = Kernel(persistence=cfg.persistence, turn_sigma=cfg.persistence * ratio, target_speed=aim.speed,
               speed_sigma=0.0, smooth=smooth)  # from a constant speed at the RMS speed
    sampling = Sampling(data.steps.dt[mask], runs_.valid.sum(1))
    speeds = tr.finite(data.steps.speed[mask])
    for _ in range(cfg.speed_rounds):
        k = calibrate_motion(k, aim, sampling, cfg, speed_max, data.obs)
        k = calibrate_spread(k, speeds, sampling, cfg, speed_max, data.obs)
    k = calibrate_motion(k, aim, sampling, cfg, speed_max, data.obs)
    w1 = tr.circular_turn_distance(search_steps(k, sampling, cfg, speed_max, data.obs).turn, data.steps.turn[mask])
    return k, {"fixes": int(mask.sum()), "runs": aim.runs, "dt_obs": dt_obs, "turn_ratio": k.turn_sigma / k.persistence,
               "turn_w1": w1, "ar1_target_speed": target, "velocity_speed": aim.speed, "velocity_rate": aim.rate}


@dataclass
class Fit:
    crw: Kernel
    explore: Kernel
    exploit: Kernel
    dwell_s: float
    arrive_m: float
    speed_max: float
    lpoi_initial_value: float
    details: dict
    encounter_rate: float | None = None  # 1/s, EE / LPOI Poisson encounters (``state_process``)
    ee_dwell_s: float | None = None  # s, EE exploit after the last encounter


def fit_models(data: Data, cfg: FitConfig, progress=None) -> Fit:
    speeds = tr.finite(data.steps.speed)
    speed_max = cfg.speed_max or max(WorldConfig().animal_speed_max,
                                     float(math.ceil(np.quantile(speeds, cfg.speed_max_quantile))))
    every = np.ones(len(data.t), bool)
    details = {}
    kernels = {}
    inner = interior(data.state, data.seg, cfg.median_window // 2)
    for name, mask in (("crw", every), ("explore", inner & (data.state == mv.EXPLORE)),
                       ("exploit", inner & (data.state == mv.EXPLOIT))):
        kernels[name], details[name] = fit_kernel(data, mask, cfg, speed_max)
        if progress:
            progress(f"kernel {name}")
    starts, stops = tr.runs(data.state == mv.EXPLOIT, data.seg)
    dt_med = float(np.nanmedian(data.steps.dt))
    dur = np.array([np.nansum(np.where(np.isfinite(data.steps.dt[a:b]), data.steps.dt[a:b], dt_med))
                    for a, b in zip(starts, stops, strict=True)])
    dwell = float(np.median(dur)) if dur.size else 0.0
    vals = np.concatenate([v for v in data.poi_values.values()] + [np.zeros(0)])
    proc = state_process(data)
    details.update(exploit_runs=int(dur.size), pois=int(sum(len(v) for v in data.pois.values())),
                   exploit_fraction=float(np.mean(data.state == mv.EXPLOIT)), median_dt_s=dt_med,
                   gps_sigma_m=data.obs.gps_sigma, gps_sigma_source=data.obs.source, **proc)
    return Fit(kernels["crw"], kernels["explore"], kernels["exploit"], dwell, cfg.poi_eps_m, speed_max,
               float(vals.mean()) if vals.size else 0.0, details, proc["encounter_rate"], proc["ee_dwell_s"])


def state_process(data: Data) -> dict:
    """The EE state process of the data's states: Poisson encounters at ``encounter_rate`` (1/s) and exploit for
    ``ee_dwell_s`` after the last one.

    In that process explore runs are exponential with mean 1 / rate, and an exploit run (encounters closer than the
    dwell D chain) has mean (exp(rate D) - 1) / rate, so the exploit fraction is 1 - exp(-rate D). From the data's
    states (per segment, runs cut by a segment's ends count their time but no switch): rate = explore -> exploit
    switches / explore time, and D = ln(1 + rate T) / rate with T = exploit time / exploit -> explore switches.
    """
    dt = np.where(np.isfinite(data.steps.dt), data.steps.dt, 0.0)
    x = data.state == mv.EXPLOIT
    same = np.r_[data.seg[1:] == data.seg[:-1], False]
    nxt = np.r_[x[1:], False]
    to_x, to_e = int(np.sum(same & ~x & nxt)), int(np.sum(same & x & ~nxt))
    t_e, t_x = float(dt[~x].sum()), float(dt[x].sum())
    rate = to_x / t_e if to_x and t_e > 0 else 0.0
    mean_x = t_x / max(to_e, 1)
    dwell = math.log1p(rate * mean_x) / rate if rate > 0 else mean_x
    return {"encounter_rate": rate, "ee_dwell_s": dwell, "mean_explore_run_s": t_e / max(to_x, 1),
            "mean_exploit_run_s": mean_x}


def ee_fraction(details: dict) -> float:
    """Exploit fraction of the fitted EE state process, 1 - exp(-rate dwell) (``state_process``)."""
    return 1.0 - math.exp(-details["encounter_rate"] * details["ee_dwell_s"])


def model_config(fit: Fit, model: str, dt: float) -> EnvConfig:
    """The simulator's config of ``model`` with the fitted preset, read as ``species=<preset file>`` reads it."""
    movement, _, speed_max = species_movement(preset_dict(fit, "bird", {}), model)
    return fitted_config(movement, dt, fit.speed_max if speed_max is None else speed_max)


def score_model(data: Data, fit: Fit, model: str, cfg: FitConfig) -> tuple[dict, tr.Steps]:
    """The four scores and their mean of one fitted model against the data, with ``exploit_fraction``: the
    fraction of the simulated steps in exploit (0 for a one-state model); also the simulated statistics."""
    rng = np.random.default_rng(cfg.seed + 7)
    dt_med = float(np.nanmedian(data.steps.dt))
    n_fixes = max(8, int(cfg.sim_steps * cfg.dt / dt_med) + 1)
    sample = sample_steps(data.steps.dt, cfg.sim_paths, n_fixes, cfg.dt, rng)
    world = make_world(data, cfg.sim_paths)
    pos, exploit = simulate_paths(model, model_config(fit, model, cfg.dt), world, sample, cfg.seed + 11)
    st, seg = path_steps(pos, sample, cfg.dt, data.obs, cfg.seed + 13)
    group = np.repeat(world.group, sample.shape[1])
    pois = {g: data.pois[g] for g in pd.unique(world.group)}
    entries, repeats, _ = tr.zone_entries(pos[..., 0].ravel(), pos[..., 1].ravel(), seg, group, pois, fit.arrive_m)
    s = {"speed": tr.normalised_wasserstein(st.speed, data.steps.speed),
         "turn": tr.circular_turn_distance(st.turn, data.steps.turn),
         "tortuosity": tr.normalised_wasserstein(st.tortuosity, data.steps.tortuosity),
         "revisit": abs(tr.revisit_fraction(entries, repeats) - tr.revisit_fraction(data.entries, data.repeats))}
    s["mean"] = float(np.mean([s[k] for k in SCORES]))
    s["exploit_fraction"] = exploit
    return s, st


# ---------------------------------------------------------------------------------------------
# Outputs.

def preset_dict(fit: Fit, animal_kind: str, meta: dict) -> dict:
    """A species preset that ``wildsim.make(..., species=<file>)`` accepts (``config.species_movement``)."""
    k = {name: dataclasses.asdict(getattr(fit, name)) for name in ("crw", "explore", "exploit")}
    return k | {"dwell_s": fit.dwell_s, "arrive_m": fit.arrive_m, "animal_kind": animal_kind,
                "lpoi_initial_value": fit.lpoi_initial_value, "animal_speed_max": fit.speed_max,
                "encounter_rate": fit.encounter_rate, "ee_dwell_s": fit.ee_dwell_s, "fit": meta}


def score_table(scores: dict[str, dict], reference: dict | None = None) -> str:
    lines = ["| Model | Speed | Turn | Tortuosity | Revisit | Mean |", "|---|---|---|---|---|---|"]
    best = min(scores, key=lambda m: scores[m]["mean"])
    for m, s in scores.items():
        mean = f"**{s['mean']:.3f}**" if m == best else f"{s['mean']:.3f}"
        lines.append(f"| {m.upper()} | " + " | ".join(f"{s[k]:.3f}" for k in SCORES) + f" | {mean} |")
        if reference and m in reference:
            lines.append(f"| {m.upper()} (paper) | " + " | ".join(f"{v:.3f}" for v in reference[m]) + " |")
    return "\n".join(lines)


KERNEL_FIELDS = ("persistence", "turn_sigma", "target_speed", "speed_sigma", "smooth")


def parameter_table(fit: Fit, compare: str | None) -> str:
    ref = SPECIES.get(compare) if compare else None
    head = "| Kernel | " + " | ".join(KERNEL_FIELDS) + " | turn_sigma / persistence |"
    lines = [head, "|" + "---|" * (len(KERNEL_FIELDS) + 2)]
    for name in ("crw", "explore", "exploit"):
        for label, k in (("fitted", getattr(fit, name)),) + (((compare, ref[name]),) if ref else ()):
            vals = [getattr(k, f) for f in KERNEL_FIELDS]
            lines.append(f"| {name} ({label}) | " + " | ".join(f"{v:.4g}" for v in vals)
                         + f" | {k.turn_sigma / k.persistence:.4g} |")
    lines += ["", "| | dwell (s) | arrive (m) |", "|---|---|---|",
              f"| fitted | {fit.dwell_s:.4g} | {fit.arrive_m:.4g} |"]
    if ref:
        lines.append(f"| {compare} | {ref['dwell_s']:.4g} | {ref['arrive_m']:.4g} |")
    return "\n".join(lines)


def histograms(data: Data, sims: dict[str, tr.Steps], path: Path, title: str = "") -> None:
    """Step speed, turning angle and tortuosity of the data and of each fitted model's simulated tracks; ``title``
    (the dataset and split) heads the figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    emp = data.steps
    spec = (("speed", "step speed (m/s)", None), ("turn", "turning angle (rad)", (-np.pi, np.pi)),
            ("tortuosity", "tortuosity (6-step path / displacement; clipped at the 99th pct)", None))
    units = {"speed": "probability density (per m/s)", "turn": "probability density (per rad)",
             "tortuosity": "probability density (per unit tortuosity)"}
    for ax, (key, label, rng) in zip(axes, spec, strict=True):
        e = tr.finite(getattr(emp, key))
        if rng is None:
            rng = (float(np.min(e)), float(np.quantile(e, 0.99)))
        bins = np.linspace(rng[0], rng[1], 73)
        ax.hist(np.clip(e, *rng), bins=bins, density=True, color="0.6", label="data")
        for m, s in sims.items():
            ax.hist(np.clip(tr.finite(getattr(s, key)), *rng), bins=bins, density=True, histtype="step",
                    label=m.upper())
        ax.set_xlabel(label)
        ax.set_ylabel(units[key])
        ax.set_title(f"{label.split(' (')[0]}: data (n={e.size:,} steps) vs models", fontsize=10)
    axes[0].legend()
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    with files.replacing(path) as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    plt.close(fig)


PAPER_FIT = {  # parameters.md: the authors' fit scores are given as means only; Table 8 has all four
    "pigeon": {"crw": (0.359, 0.121, 0.107, 0.393, 0.245), "ee": (0.247, 0.075, 0.077, 0.660, 0.265),
               "poi": (0.348, 0.127, 0.091, 0.111, 0.169), "lpoi": (0.370, 0.096, 0.091, 0.003, 0.140)},
}


def run(folder: str | Path, out: str | Path, cfg: FitConfig, compare: str | None = None, animal_kind: str | None = None,
        report: Path | None = None, progress: bool = False, invocation: dict | None = None) -> dict:
    """Fit, score, and write the preset JSON, the report Markdown and the histogram figure (``invocation``,
    ``wildsim.tools.cli.invocation``: recorded in the preset's ``fit`` and the report when given)."""
    from tqdm import tqdm

    cfg = cfg.validate()
    out = Path(out)
    t0 = time.perf_counter()
    models = animals.synthetic()
    bar = tqdm(total=4 + len(models), desc="fit", unit="step", disable=not progress)
    data = empirical(folder, cfg)
    bar.set_postfix_str("states and POIs")
    bar.update()
    fit = fit_models(data, cfg, progress=lambda s: (bar.set_postfix_str(s), bar.update()))
    t_fit = time.perf_counter() - t0
    scores, sims = {}, {}
    for m in models:
        scores[m], sims[m] = score_model(data, fit, m, cfg)
        bar.set_postfix_str(f"score {m}")
        bar.update()
    t_all = time.perf_counter() - t0
    bar.close()
    fit.details["simulated_exploit_fraction"] = {m: scores[m].pop("exploit_fraction") for m in models}
    _, _, _, record = load_processed(folder)
    kind = animal_kind or ("mammal" if record["pipeline"]["profile"] == "ground" else "bird")
    best = min(scores, key=lambda m: scores[m]["mean"])
    meta = {"source": record["source"], "source_sha256": record["source_sha256"], "folder": str(folder),
            "split": cfg.split, "fixes": int(len(data.t)), "scores": scores, "best": best, "details": fit.details,
            "config": dataclasses.asdict(cfg), "seconds": {"fit": t_fit, "fit_and_score": t_all}}
    if invocation is not None:
        meta["invocation"] = invocation
    preset = preset_dict(fit, kind, meta)
    out.parent.mkdir(parents=True, exist_ok=True)
    files.write_text(out, json.dumps(preset, indent=2) + "\n")
    report = Path(report or out.with_suffix(".md"))
    report.parent.mkdir(parents=True, exist_ok=True)
    fig = report.with_suffix(".png")
    # The preset beside the report is named alone, so a report moved with it (a paper cell's files) stays true.
    shown = out.name if out.parent.resolve() == report.parent.resolve() else out
    histograms(data, sims, fig, f"{Path(record['source']).name} ({cfg.split} split, {len(data.t):,} fixes): "
                                f"empirical steps and each fitted movement model's simulated steps")
    d = fit.details
    text = [f"# Movement-model fit: `{Path(record['source']).name}` ({cfg.split} split)", "",
            f"{len(data.t):,} fixes, median interval {d['median_dt_s']:.3g} s; exploit fraction "
            f"{d['exploit_fraction']:.3f}, {d['exploit_runs']:,} exploit runs, {d['pois']} POIs; "
            f"empirical revisit fraction {tr.revisit_fraction(data.entries, data.repeats):.3f} "
            f"({data.repeats} repeated of {data.entries} entries). Simulation: {cfg.sim_paths} paths x "
            f"{cfg.sim_steps:,} steps of {cfg.dt} s. Lower is better; best in bold.", "",
            score_table(scores, PAPER_FIT.get(compare) if compare else None), "",
            "Fitted parameters" + (f" beside the authors' `{compare}` preset" if compare else "") + ":", "",
            parameter_table(fit, compare), "",
            f"EE state process (Poisson encounters): rate {d['encounter_rate']:.4g} /s, dwell after the last "
            f"encounter {d['ee_dwell_s']:.4g} s (preset `encounter_rate`, `ee_dwell_s`): exploit fraction "
            f"{ee_fraction(d):.3f} (analytic) and mean exploit run {d['mean_exploit_run_s']:.4g} s, from the data's "
            f"states "
            f"({d['exploit_fraction']:.3f}, {d['mean_exploit_run_s']:.4g} s; mean explore run "
            f"{d['mean_explore_run_s']:.4g} s). Exploit fraction of the data's fixes "
            f"{d['exploit_fraction']:.3f}; of the simulated steps of each fitted model (the scores' paths, "
            f"CRW has one state): "
            + ", ".join(f"{m.upper()} {v:.3f}" for m, v in d["simulated_exploit_fraction"].items())
            + f". Simulated fixes get GPS noise {d['gps_sigma_m']:.3g} m "
            f"({d['gps_sigma_source']})" + (" and the pipeline's smoother" if data.obs.smooth else "") + ".", "",
            "Kernels by indirect inference on the velocity model (RMS speed and velocity decay rate of the "
            "state's runs under the GPS noise above; circular W1 of turning angles at the result): "
            + "; ".join(f"{k} {d[k]['fixes']:,} fixes in {d[k]['runs']:,} runs, dt {d[k]['dt_obs']:.3g} s, RMS "
                        f"speed {d[k]['velocity_speed']:.4g} m/s, decay {d[k]['velocity_rate']:.4g} /s, ratio "
                        f"{d[k]['turn_ratio']:.4g}, W1 {d[k]['turn_w1']:.3f}" for k in ("crw", "explore", "exploit"))
            + ".", "",
            f"Fit {t_fit:.1f} s, fit and scores {t_all:.1f} s. Preset: `{shown}`.", "", f"![histograms]({fig.name})"]
    if invocation is not None:
        text += ["", f"Command: `{invocation['command']}`"]
    files.write_text(report, "\n".join(text) + "\n")
    return preset


def main(argv: list[str] | None = None) -> dict:
    fields = ", ".join(FitConfig.__dataclass_fields__)
    ap = cli.parser("wildsim.data.fit", __doc__)
    ap.epilog = f"fit fields for --set: {fields}"
    ap.add_argument("folder", type=Path, help="processed folder (python -m wildsim.data.ingest)")
    ap.add_argument("--out", type=Path, required=True, metavar="PATH",
                    help="species preset JSON to write (report: same name .md)")
    ap.add_argument("--split", default=None, choices=["train", "test", "all"], help="fixes to fit (default train)")
    ap.add_argument("--compare", default=None, choices=sorted(SPECIES), help="put a built-in preset beside the fit")
    ap.add_argument("--animal-kind", default=None, choices=["mammal", "bird"],
                    help="animal model of the preset (default: bird for the flying profile, else mammal)")
    ap.add_argument("--report", type=Path, default=None,
                    help="report Markdown (default: --out with .md; the histograms go beside it as .png)")
    cli.add_set(ap, "fit config overrides (the fields below), e.g. sim_steps=20000", "FIELD=VALUE")
    args = ap.parse_args(argv)
    invocation = cli.invocation("wildsim.data.fit", argv, args.set, [str(args.folder)])
    try:
        cfg = override(FitConfig(), parse_overrides(args.set), "fit.")
        if args.split:
            cfg = dataclasses.replace(cfg, split=args.split)
        report = args.report or args.out.with_suffix(".md")
        preset = run(args.folder, args.out, cfg, args.compare, args.animal_kind, report, progress=sys.stderr.isatty(),
                     invocation=invocation)
    except (DataError, ConfigError) as e:
        raise cli.UserError(f"error: {e}") from e
    print(report.read_text())
    print(f"wrote {args.out}, {report}, {report.with_suffix('.png')}")
    return preset


if __name__ == "__main__":
    cli.run(main)
