"""Spawning: the start state of new episodes, drawn from each env's own generator and redrawn until safe.

k envs start at once, vectorised; A animals, D drones per env.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from wildsim.config import ConfigError, EnvConfig
from wildsim.core.geometry import norm, view_direction
from wildsim.task.fleet import DroneConstants
from wildsim.world import resources
from wildsim.world.terrain import FLAT, NO_VEGETATION, Ground, Vegetation


class Start(NamedTuple):
    """The start state of k envs."""

    apos: np.ndarray  # (k, A, 3) animal positions, world frame, m (on the ground)
    aheading: np.ndarray  # (k, A, 3) unit headings, world frame
    aspeed: np.ndarray  # (k, A) m/s
    dpos: np.ndarray  # (k, D, 3) drone positions, world frame, m
    yaw: np.ndarray  # (k, D) camera yaw, rad
    dspeed: np.ndarray  # (k, D) m/s
    wind_dir: np.ndarray  # (k,) rad


@dataclass(frozen=True)
class SpawnSpec:
    """What spawning needs of the config, built once (``spawn_spec``)."""

    cfg: EnvConfig
    n_drones: int
    n_animals: int
    target: np.ndarray  # (D,) each drone's animal
    pitch: float  # rad, camera pitch
    spawn_min: np.ndarray  # (D,) m from the target
    spawn_max: np.ndarray  # (D,) m
    z_max: np.ndarray  # (D,) m above the ground
    safe: float  # m, the smallest drone-drone and drone-animal distance at a start
    always_safe: bool  # every start is safe by construction: the check is skipped
    yaw_offset: np.ndarray  # (D,) rad added to each drone's spawn yaw (``world.drone_spawn``)
    ground: Ground = FLAT  # animals spawn on it; drones must start above it by ``clearance``
    vegetation: Vegetation = NO_VEGETATION  # drones must start clear of it by ``clearance``
    clearance: float = 0.0  # m, the drones' collision radius (terrain or vegetation on)
    apart: bool = False  # the drone-drone and drone-animal distances are safe by construction (one drone, one animal)


FEASIBILITY_DRAWS = 4096  # starts drawn at construction to estimate how often a start is safe
MAX_SPAWN_FAILURE = 1e-6  # largest accepted chance that a reset finds no safe start in ``world.safe_tries``


def spawn_spec(cfg: EnvConfig, consts: DroneConstants, target: np.ndarray, pitch: float, ground: Ground = FLAT,
               vegetation: Vegetation = NO_VEGETATION, clearance: float = 0.0) -> SpawnSpec:
    """The ``SpawnSpec`` of ``cfg``'s fleet; on terrain or among trees, drones start ``clearance`` m clear of them.

    One drone over one animal spawns at >= spawn_min from it, at a height spawn * sin(pitch) above it: then (on
    flat, bare ground) every spawn is safe by construction and the per-reset check can be skipped."""
    safe = cfg.reward.hard_radius + cfg.world.safe_margin
    bare = not ground.enabled and vegetation.n == 0
    apart = bool(cfg.n_drones == 1 and cfg.n_animals == 1 and consts.spawn_min.min() > safe + 1e-6)
    always = bool(cfg.n_drones == 1 and cfg.n_animals == 1 and consts.spawn_min.min() >= safe
                  and np.all(consts.spawn_max * np.sin(pitch) <= consts.z_max) and bare)
    spec = SpawnSpec(cfg, cfg.n_drones, cfg.n_animals, target, pitch, consts.spawn_min, consts.spawn_max,
                     consts.z_max, safe, always, spawn_yaw_offsets(target, cfg.world.drone_spawn), ground,
                     vegetation, 0.0 if bare else clearance, apart)
    if not always:
        check_feasible(spec)
    return spec


def spawn_yaw_offsets(target: np.ndarray, how: str) -> np.ndarray:
    """(D,) rad added to the spawn yaws: 0 for ``same-side``; for ``spread`` the k-th of the n drones sharing a
    target gets 2 pi k / n, so they start around it, evenly spread (a drone alone on its target gets 0)."""
    offset = np.zeros(target.shape[0])
    if how == "spread":
        for animal in np.unique(target):
            mine = np.nonzero(target == animal)[0]
            offset[mine] = 2.0 * np.pi * np.arange(mine.size) / mine.size
    return offset


def check_feasible(spec: SpawnSpec) -> None:
    """``ConfigError`` when a reset would too often find no safe start in ``world.safe_tries`` draws (the chance,
    estimated from ``FEASIBILITY_DRAWS`` fixed-seed draws, above ``MAX_SPAWN_FAILURE``), so a run fails now, at
    construction, rather than at some reset hours in."""
    u = np.random.default_rng(0).random((FEASIBILITY_DRAWS, uniforms_per_env(spec)))
    start = start_state(spec, u)
    p = float(np.mean(_is_safe(spec, start.apos, start.dpos)))
    tries = spec.cfg.world.safe_tries
    if p == 1.0 or (p > 0.0 and tries * np.log1p(-p) < np.log(MAX_SPAWN_FAILURE)):
        return
    hint = ("; world.drone_spawn=spread starts the drones sharing a target around it" if
            spec.cfg.world.drone_spawn == "same-side" and len(np.unique(spec.target)) < spec.n_drones else "")
    raise ConfigError(
        f"world.drone_spawn: only {p:.2%} of start draws are safe (every drone-drone and drone-animal distance >= "
        f"reward.hard_radius + world.safe_margin = {spec.safe} m), so a reset would fail its "
        f"world.safe_tries = {tries} draws too often{hint}, or widen the drones' spawn distances or lower "
        f"world.safe_margin")


def uniforms_per_env(spec: SpawnSpec) -> int:
    """Uniforms one start draws: 4 per animal, 3 per drone, 1 for the wind."""
    return 4 * spec.n_animals + 3 * spec.n_drones + 1


def start_state(spec: SpawnSpec, u: np.ndarray, given: tuple | None = None, team: np.ndarray | None = None
                ) -> Start:
    """Start state of k envs from their uniforms (k, 4 A + 3 D + 1), vectorised.

    Animals: uniform-radius position within the spawn radius, uniform heading, speed U(0, max); or the
    ``given`` animals' (position (k, A, 3), heading (k, A, 3), speed (k, A)), the uniforms then unused.
    Drones: camera yaw U(-20, 20) deg, placed at target - view_dir * U(spawn_min, spawn_max) so
    that each starts looking at its target; speed U(0, 5). Wind: uniform direction. ``team``: (k, D) which of
    the config's drone types each drone is this episode (random teams), else drone k is type k.
    """
    w, d, a = spec.cfg.world, spec.n_drones, spec.n_animals
    k = u.shape[0]
    radius = u[:, 0:a] * w.animal_spawn_radius
    bearing = (2.0 * u[:, a:2 * a] - 1.0) * np.pi
    heading = (2.0 * u[:, 2 * a:3 * a] - 1.0) * np.pi
    aspeed = u[:, 3 * a:4 * a] * w.animal_speed_max
    o = 4 * a
    yaw = np.radians((2.0 * u[:, o:o + d] - 1.0) * w.drone_spawn_yaw_deg)
    if spec.yaw_offset.any():
        yaw = np.angle(np.exp(1j * (yaw + spec.yaw_offset)))  # wrapped to (-pi, pi]
    lo, hi = (spec.spawn_min, spec.spawn_max) if team is None else (spec.spawn_min[team], spec.spawn_max[team])
    stand = lo + u[:, o + d:o + 2 * d] * (hi - lo)
    dspeed = u[:, o + 2 * d:o + 3 * d] * w.drone_spawn_speed_max
    wind_dir = (2.0 * u[:, -1] - 1.0) * np.pi
    apos = np.stack([radius * np.cos(bearing), radius * np.sin(bearing), np.zeros((k, a))], -1)
    apos[..., 2] = spec.ground.height(apos[..., :2])
    aheading = np.stack([np.cos(heading), np.sin(heading), np.zeros((k, a))], -1)
    if given is not None:
        apos, aheading, aspeed = given
    dpos = apos[:, spec.target] - view_direction(yaw, spec.pitch) * stand[..., None]
    return Start(apos, aheading, aspeed, dpos, yaw, dspeed, wind_dir)


def _is_safe(spec: SpawnSpec, apos: np.ndarray, dpos: np.ndarray) -> np.ndarray:
    """(n,) every drone-drone and drone-animal distance is safe and every drone is below its ceiling (and, on
    terrain or among trees, ``clearance`` m clear of both)."""
    d = spec.n_drones
    height = dpos[..., 2] - spec.ground.height(dpos[..., :2])  # (n, D) m above the ground
    below = height <= spec.z_max  # (n, D) under the ceiling
    if spec.clearance > 0.0:
        below &= (height >= spec.clearance) & ~spec.vegetation.inside(dpos, spec.clearance)
    if spec.apart:  # one drone, one animal at >= spawn_min >= safe from it
        return np.all(below, 1)
    dd = norm(dpos[:, :, None] - dpos[:, None]) + np.eye(d) * 1e9  # (n, D, D) m
    da = norm(dpos[:, :, None] - apos[:, None])  # (n, D, A) m
    return (dd.min(axis=(1, 2)) >= spec.safe) & (da.min(axis=(1, 2)) >= spec.safe) & np.all(below, 1)


def draw_starts(spec: SpawnSpec, gens: list[np.random.Generator], ids: np.ndarray, given: tuple | None = None,
                team: np.ndarray | None = None) -> Start:
    """Start states of envs ``ids`` (``start_state``), each from its own generator ``gens[i]``'s uniforms, redrawn
    per env until safe (``_is_safe``). ``given``: the animals' (position, heading, speed) from the animal model,
    else drawn. ``team``: (len(ids), D) each drone's type this episode (``start_state``)."""
    w = spec.cfg.world
    width = uniforms_per_env(spec)
    u = np.stack([gens[i].random(width) for i in ids])
    state = list(start_state(spec, u, given, team))
    if spec.always_safe:
        return Start(*state)
    bad = np.arange(len(ids))
    for _ in range(w.safe_tries):
        bad = bad[~_is_safe(spec, state[0][bad], state[3][bad])]
        if bad.size == 0:
            return Start(*state)
        for j in bad:
            u[j] = gens[ids[j]].random(width)
        part_given = None if given is None else tuple(v[bad] for v in given)
        part_team = None if team is None else team[bad]
        for full, part in zip(state, start_state(spec, u[bad], part_given, part_team), strict=True):
            full[bad] = part
    raise RuntimeError(
        f"env {int(ids[bad[0]])}: no safe spawn in {w.safe_tries} tries (every drone-drone and drone-animal "
        f"distance must be >= reward.hard_radius + world.safe_margin = {spec.safe} m); widen "
        f"world.animal_spawn_radius or the drones' spawn distances")


def episode_pois(tables: np.ndarray, cfg: EnvConfig, n_pois: int) -> np.ndarray:
    """(k, n_pois, 2) the points of interest of k new episodes' resource maps (``tables`` (k, TABLE_SIZE)), m."""
    r = cfg.resources
    pois, _, _ = resources.extract_pois(
        tables, half_width=cfg.world.animal_spawn_radius, grid=r.poi_grid, filter_size_m=r.poi_filter,
        min_p=r.poi_min_p, max_pois=n_pois, wavelength=r.wavelength, octave2_weight=r.octave2_weight,
        scale=r.scale, offset=r.offset)
    return pois
