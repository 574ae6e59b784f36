"""The configuration's schema: every constant of the model as a typed field of a frozen dataclass, with the paper's
values as defaults (``shared/spec/parameters.md``), each section's ``validate`` naming a bad field; physical
constants of bodies live in ``assets/mjcf``. The whole: ``EnvConfig``."""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wildsim.core import names
from wildsim.core.registry import ANIMAL_MODELS, REWARD_TERMS


class ConfigError(ValueError):
    """A configuration value or key is invalid; the message names the field."""


MAX_DRONES = 32  # per env; the observation and the pairwise terms grow with the square of the fleet
MAX_ANIMALS = 256  # per env


def _check(cond: bool, name: str, msg: str) -> None:
    if not cond:
        raise ConfigError(f"{name}: {msg}")


# The automatic MuJoCo batch thread count (``EnvConfig.n_threads = None``): all CPUs for a batch of at least this many
# simulations, 1 below. Measured with ``python -m wildsim.tools.bench --fidelity dynamic --threads 1 2 0`` on a 2-CPU
# machine (results/bench/mujoco_threads_idle.json, mujoco_threads.json): with the machine otherwise nearly idle both
# threads step 256 envs 1.46x and 64 envs 1.21x as fast as one; with three other jobs on the two CPUs, 256 envs ran
# 1.06x, 64 envs 0.74x, 16 envs 0.70x and 1 env 1.02x. From 256 on, all CPUs win or tie; below, they can lose.
AUTO_THREADS_MIN_SIMS = 256
MAX_THREADS = 1024  # EnvConfig.n_threads above this is refused (what is used is at most the CPUs: mujoco_threads)


def mujoco_threads(n_threads: int | None, n_sims: int) -> int:
    """The ``nthread`` of a ``mujoco.batch.Batch`` of ``n_sims`` simulations for ``EnvConfig.n_threads``: an int is
    used up to the CPUs this process may run on (0: MuJoCo's all CPUs; more threads than CPUs only wait on each
    other, so a run configured on a bigger machine starts no more than this one has); None: those CPUs when
    ``n_sims`` is at least ``AUTO_THREADS_MIN_SIMS``, else 1. Any thread count gives bit-identical results
    (tests/test_dynamics.py)."""
    if n_threads is not None:
        return min(int(n_threads), _cpus())
    if n_sims < AUTO_THREADS_MIN_SIMS:
        return 1
    return _cpus()


def _cpus() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class DroneType:
    """A drone's sensing and mobility (paper Table 5; ``parameters.md``)."""

    name: str = "D2"
    hfov_deg: float = 140.0  # horizontal field of view, deg
    vfov_deg: float = 90.0  # vertical field of view, deg
    view_range: float = 200.0  # m, camera sensing range R
    v_min: float = 0.0  # m/s, speed at a_v = -1
    v_max: float = 20.0  # m/s, speed at a_v = +1
    multiplier: float = 1.1  # disturbance multiplier m_d
    spawn_min: float = 90.0  # m, stand-off from the target at reset
    spawn_max: float = 110.0  # m
    theta_max_deg: float = 90.0  # camera yaw command at a_theta = 1, deg per step before smoothing
    yaw_rate: float = 0.25  # first-order smoothing: yaw <- yaw + rate * theta
    z_min: float = 0.0  # m, altitude floor
    z_max: float = 150.0  # m, altitude ceiling (paper text; the authors' code had none)

    def validate(self, where: str) -> None:
        _check(0.0 < self.hfov_deg < 360.0, f"{where}.hfov_deg", f"must be in (0, 360), got {self.hfov_deg}")
        _check(0.0 < self.vfov_deg < 180.0, f"{where}.vfov_deg", f"must be in (0, 180), got {self.vfov_deg}")
        _check(self.view_range > 0.0, f"{where}.view_range", f"must be > 0, got {self.view_range}")
        _check(0.0 <= self.v_min <= self.v_max, f"{where}.v_max",
               f"need 0 <= v_min <= v_max, got {self.v_min}, {self.v_max}")
        _check(self.v_max > 0.0, f"{where}.v_max", "must be > 0")
        _check(self.multiplier >= 0.0, f"{where}.multiplier", f"must be >= 0, got {self.multiplier}")
        _check(0.0 < self.spawn_min <= self.spawn_max, f"{where}.spawn_min", "need 0 < spawn_min <= spawn_max")
        _check(self.theta_max_deg > 0.0, f"{where}.theta_max_deg", "must be > 0")
        _check(0.0 < self.yaw_rate <= 1.0, f"{where}.yaw_rate", f"must be in (0, 1], got {self.yaw_rate}")
        _check(0.0 <= self.z_min < self.z_max, f"{where}.z_max", "need 0 <= z_min < z_max")


DRONE_TYPES: dict[str, DroneType] = {
    "D1": DroneType("D1", 100.0, 70.0, 120.0, 0.0, 15.0, 1.0, 70.0, 90.0),
    "D2": DroneType("D2", 140.0, 90.0, 200.0, 0.0, 20.0, 1.1, 90.0, 110.0),
    "D3": DroneType("D3", 170.0, 110.0, 280.0, 0.0, 25.0, 1.2, 110.0, 130.0),
    # The single-drone tables used a D2-like drone with v_max 45 m/s, multiplier 1.0, spawn 70-90 m.
    "D2-single": DroneType("D2-single", 140.0, 90.0, 200.0, 0.0, 45.0, 1.0, 70.0, 90.0),
}


DRONE_SPAWNS = ("same-side", "spread")


@dataclass(frozen=True)
class WorldConfig:
    dt: float = 0.1  # s per env step
    max_steps: int = 2048  # truncation (204.8 s)
    animal_spawn_radius: float = 400.0  # m, uniform-radius spawn distance from the origin
    animal_speed_max: float = 12.0  # m/s, clamp of the AR(1) speed and initial U(0, max)
    drone_spawn_yaw_deg: float = 20.0  # camera yaw at reset ~ U(-x, x) deg
    drone_spawn_speed_max: float = 5.0  # m/s, initial speed U(0, x)
    bounds: float | None = None  # m, optional square world half-width (animals reflect); paper: none
    safe_margin: float = 20.0  # m, fleets: spawn distances >= hard radius + margin
    safe_tries: int = 100  # fleets: reset attempts before a clear error
    drone_spawn: str = "same-side"  # same-side (the authors': every drone at camera yaw U(-x, x) from its target) |
    # spread (drones sharing a target at yaws spread evenly around it, 360 / n deg apart, each with the same jitter)

    def validate(self) -> None:
        _check(self.dt > 0.0, "world.dt", "must be > 0")
        _check(self.max_steps >= 1, "world.max_steps", "must be >= 1")
        _check(self.animal_spawn_radius >= 0.0, "world.animal_spawn_radius", "must be >= 0")
        _check(self.animal_speed_max > 0.0, "world.animal_speed_max", "must be > 0")
        _check(self.bounds is None or self.bounds > 0.0, "world.bounds", "must be None or > 0")
        _check(self.safe_tries >= 1, "world.safe_tries", "must be >= 1")
        _check(self.drone_spawn in DRONE_SPAWNS, "world.drone_spawn",
               f"must be one of {DRONE_SPAWNS}, got {self.drone_spawn!r}")


@dataclass(frozen=True)
class ResourceConfig:
    """OpenSimplex resource map and POI extraction."""

    wavelength: float = 200.0  # m
    octave2_weight: float = 0.5  # val = n(x/L, y/L) + w n(2x/L, 2y/L)
    scale: float = 0.4  # p = clip(scale * (val + 1.5) / 3 + offset, 0, 1)
    offset: float = -0.2
    poi_grid: float = 5.0  # m, sampling resolution
    poi_filter: float = 250.0  # m, maximum-filter kernel (made odd in cells)
    poi_min_p: float = 0.01  # minimum encounter probability of a POI
    max_pois: int = 64  # POIs kept per episode (highest first)

    def validate(self) -> None:
        _check(self.wavelength > 0.0, "resources.wavelength", "must be > 0")
        _check(self.poi_grid > 0.0, "resources.poi_grid", "must be > 0")
        _check(self.poi_filter >= self.poi_grid, "resources.poi_filter", "must be >= poi_grid")
        _check(self.max_pois >= 1, "resources.max_pois", "must be >= 1")


@dataclass(frozen=True)
class Kernel:
    """One CRW movement kernel (per 0.1 s step)."""

    persistence: float = 0.9  # lambda, weight of the current direction
    turn_sigma: float = 0.1  # std of the 2-D turning noise added to the direction
    target_speed: float = 6.0  # m/s, AR(1) mean
    speed_sigma: float = 0.03  # m/s, AR(1) noise std
    smooth: float = 0.2  # AR(1) reversion rate
    bias: float = 0.0  # gamma, weight of unit(target - pos)

    def validate(self, where: str) -> None:
        _check(self.persistence >= 0.0, f"{where}.persistence", "must be >= 0")
        _check(self.turn_sigma >= 0.0, f"{where}.turn_sigma", "must be >= 0")
        _check(self.target_speed >= 0.0, f"{where}.target_speed", "must be >= 0")
        _check(self.speed_sigma >= 0.0, f"{where}.speed_sigma", "must be >= 0")
        _check(0.0 <= self.smooth <= 1.0, f"{where}.smooth", f"must be in [0, 1], got {self.smooth}")
        _check(self.bias >= 0.0, f"{where}.bias", "must be >= 0")


@dataclass(frozen=True)
class MovementConfig:
    """Animal movement models CRW, EE, POI and LPOI (``parameters.md``, Movement models)."""

    behaviour: str = "crw"  # a registered animal model (``wildsim.task.animals.names()``)
    crw: Kernel = Kernel()
    explore: Kernel = Kernel()
    exploit: Kernel = Kernel(turn_sigma=0.3, target_speed=3.0)
    poi_explore: Kernel = Kernel(smooth=0.4, bias=0.3)  # POI/LPOI explore state
    ee_dwell_s: float = 10.0  # EE: exploit lasts this long after the last encounter
    poi_dwell_s: float = 10.0  # POI: exploit time at a POI
    lpoi_dwell_s: float = 15.0  # LPOI: exploit time at a POI
    arrive_m: float = 10.0  # POI/LPOI: distance that counts as arrival
    n_nearest: int = 10  # POI/LPOI: candidates among the nearest POIs
    lpoi_epsilon: float = 0.3  # LPOI epsilon-greedy (authors' code used 0.1: a bug)
    lpoi_lr: float = 0.3  # V <- V + lr (R - V)
    lpoi_initial_value: float = 0.0  # LPOI values V at the start of each episode (fitted presets: revisit rate)
    encounter_rate: float | None = None  # 1/s, EE/LPOI Poisson encounters at this fixed rate; None: the resource map

    def validate(self) -> None:
        models = ANIMAL_MODELS.names()  # filled where the models are defined (wildsim.task.animals, import wildsim)
        _check(self.behaviour in models, "movement.behaviour", f"must be one of {models}, got {self.behaviour!r}")
        for name in ("crw", "explore", "exploit", "poi_explore"):
            getattr(self, name).validate(f"movement.{name}")
        for name in ("ee_dwell_s", "poi_dwell_s", "lpoi_dwell_s", "arrive_m"):
            _check(getattr(self, name) >= 0.0, f"movement.{name}", "must be >= 0")
        _check(self.n_nearest >= 1, "movement.n_nearest", "must be >= 1")
        _check(0.0 <= self.lpoi_epsilon <= 1.0, "movement.lpoi_epsilon", "must be in [0, 1]")
        _check(0.0 <= self.lpoi_lr <= 1.0, "movement.lpoi_lr", "must be in [0, 1]")
        _check(self.encounter_rate is None or self.encounter_rate >= 0.0, "movement.encounter_rate",
               "must be >= 0 (or None: the resource map)")


@dataclass(frozen=True)
class DisturbanceConfig:
    """Pairwise disturbance (``parameters.md``, Disturbance)."""

    s_xy: float = 80.0  # m, horizontal stand-off scale
    s_z: float = 60.0  # m, vertical stand-off scale
    w_angle: float = 1.0
    w_head: float = 1.0
    w_axis: float = 0.2
    angle_low_deg: float = 20.0  # g_angle = 0.5 (1 - (a + 90) / 110) below this elevation
    angle_high_deg: float = 60.0  # g_angle = (a - 60) / 30 above this elevation
    angle_low_peak: float = 0.5  # g_angle straight below (a = -90 deg)

    def validate(self) -> None:
        _check(self.s_xy > 0.0, "disturbance.s_xy", "must be > 0")
        _check(self.s_z > 0.0, "disturbance.s_z", "must be > 0")
        for name in ("w_angle", "w_head", "w_axis"):
            _check(getattr(self, name) >= 0.0, f"disturbance.{name}", "must be >= 0")
        _check(-90.0 < self.angle_low_deg <= self.angle_high_deg < 90.0, "disturbance.angle_low_deg",
               "need -90 < angle_low_deg <= angle_high_deg < 90")


@dataclass(frozen=True)
class ResponseConfig:
    """Calm / avoid / flee response layer."""

    tau_avoid: float = 0.5  # avoid above this disturbance
    tau_flee: float = 0.7  # flee above this disturbance
    eta: float = 0.5  # avoid: direction = (1 - eta) nominal + eta escape
    renormalise_avoid: bool = True  # the authors did not renormalise (animal slowed while avoiding)
    avoid_on_max_single: bool = False  # fleets: avoid tests max(D_total, D_single)
    flee_speed: float = 12.0  # m/s

    def validate(self) -> None:
        _check(0.0 <= self.tau_avoid <= 1.0, "response.tau_avoid", "must be in [0, 1]")
        _check(self.tau_avoid <= self.tau_flee <= 1.0, "response.tau_flee", "need tau_avoid <= tau_flee <= 1")
        _check(0.0 <= self.eta <= 1.0, "response.eta", "must be in [0, 1]")
        _check(self.flee_speed >= 0.0, "response.flee_speed", "must be >= 0")


REPLAY_SPLITS = ("train", "test", "all")
REPLAY_DRAWS = ("random", "by_seed")


@dataclass(frozen=True)
class ReplayConfig:
    """Replayed GPS tracks (``movement.behaviour = "replay"``; ``wildsim.data.replay``).

    Each episode replays one processed episode of ``data`` (a folder made by ``python -m wildsim.data.ingest``),
    drawn from ``split`` by the env's generator, linearly interpolated at ``world.dt``. Disturbance and the
    response state are computed and scored as for the models; the animal ignores them unless ``react``, which
    blends the avoid / flee response onto the track (the track continues from where the response left it).

    ``draw``: ``random`` (each reset draws the episode from the env's generator: with replacement, for training) or
    ``by_seed`` (the first episode after an env is seeded with ``s`` replays entry ``perm[(s n_animals + j) mod n]``
    of a fixed shuffle ``perm`` of the split's ``n`` episodes, animal ``j``: consecutive seeds replay distinct
    episodes until all ``n`` are used, so an evaluation of up to ``n`` episodes samples them without replacement;
    later episodes of the same env draw as ``random`` does).
    """

    data: str | None = None  # processed folder
    split: str = "test"  # train | test | all
    react: bool = False
    draw: str = "random"  # random | by_seed

    def validate(self) -> None:
        _check(self.split in REPLAY_SPLITS, "replay.split", f"must be one of {REPLAY_SPLITS}, got {self.split!r}")
        _check(self.draw in REPLAY_DRAWS, "replay.draw", f"must be one of {REPLAY_DRAWS}, got {self.draw!r}")


WIND_KINDS = ("none", "constant", "gusty", "dryden")


@dataclass(frozen=True)
class WindConfig:
    """Wind, one vector per env (``wildsim.flight.wind``): added to the drones' velocity (kinematic) or blowing on their
    drag body in MuJoCo's fluid model (dynamic). The same seed gives the same wind in both fidelities.

    kinds: ``constant`` (``speed`` from a uniform direction drawn at reset); ``gusty`` (the paper's AR(1) per step
    around that base); ``dryden``: the base plus first-order Dryden-like turbulence per axis, with the
    MIL-F-8785C low-altitude scales at ``dryden_altitude`` (sigma_w = 0.1 ``speed``, sigma_u = sigma_v =
    sigma_w / (0.177 + 0.000823 h)^0.4, L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2, h in ft) advected
    past the drone at the mean wind speed (correlation time L / speed).
    """

    kind: str = "none"  # none | constant | gusty | dryden
    speed: float = 5.0  # m/s: constant speed (mild 5, strong 12), the gusty / dryden base (wind at 20 ft)
    gust_retention: float = 0.9  # gusty: w <- r w + (1 - r) base + N(0, sigma^2)
    gust_sigma: float = 0.5  # m/s
    dryden_altitude: float = 50.0  # m, altitude of the Dryden turbulence scales

    def validate(self) -> None:
        _check(self.kind in WIND_KINDS, "wind.kind", f"must be one of {WIND_KINDS}, got {self.kind!r}")
        _check(self.speed >= 0.0, "wind.speed", "must be >= 0")
        _check(self.kind != "dryden" or self.speed > 0.0, "wind.speed", "dryden turbulence needs a speed > 0")
        _check(0.0 <= self.gust_retention <= 1.0, "wind.gust_retention", "must be in [0, 1]")
        _check(self.gust_sigma >= 0.0, "wind.gust_sigma", "must be >= 0")
        _check(self.dryden_altitude > 0.0, "wind.dryden_altitude", "must be > 0")


@dataclass(frozen=True)
class TerrainConfig:
    """The ground (``wildsim.world.terrain``, ``docs/terrain.md``): off, the paper's flat plane z = 0; on, a MuJoCo
    heightfield of OpenSimplex noise, one per scene (every env and episode of a simulator shares it).

    Height ``h(x, y) = amplitude_m * clip((v + 1) / 2, 0, 1) * w(x, y)`` with ``v`` the octave sum
    ``sum_k 0.5^k n(2^k x / L, 2^k y / L) / sum_k 0.5^k`` (``octaves`` terms, ``L = wavelength_m``, OpenSimplex
    seeded by ``seed``) and ``w`` a smoothstep window falling from 1 to 0 over the outer ``edge_m`` of the
    square |x|, |y| <= ``size_m``, beyond which the ground is the flat plane z = 0.
    """

    enabled: bool = False
    amplitude_m: float = 20.0  # m, the highest the hills rise above the flat base z = 0
    wavelength_m: float = 300.0  # m, of the first octave
    octaves: int = 3
    seed: int = 0
    size_m: float = 1500.0  # m, half-width of the heightfield square
    grid_m: float = 10.0  # m, spacing of the heightfield's samples (MuJoCo interpolates on its triangles)
    edge_m: float = 300.0  # m, width of the border over which the hills fall to the flat base

    def validate(self) -> None:
        _check(self.amplitude_m >= 0.0, "terrain.amplitude_m", f"must be >= 0, got {self.amplitude_m}")
        _check(self.wavelength_m > 0.0, "terrain.wavelength_m", f"must be > 0, got {self.wavelength_m}")
        _check(1 <= self.octaves <= 8, "terrain.octaves", f"must be in 1..8, got {self.octaves}")
        _check(0 <= self.seed < 2**63, "terrain.seed", f"must be in [0, 2**63), got {self.seed}")
        _check(self.grid_m > 0.0, "terrain.grid_m", f"must be > 0, got {self.grid_m}")
        _check(self.size_m >= 2.0 * self.grid_m, "terrain.size_m", f"must be >= 2 grid_m, got {self.size_m}")
        _check(2.0 * self.size_m / self.grid_m <= 4000, "terrain.grid_m",
               f"at most 4000 samples per side: size_m {self.size_m} / grid_m {self.grid_m} is too fine")
        _check(0.0 <= self.edge_m <= self.size_m, "terrain.edge_m", f"must be in [0, size_m], got {self.edge_m}")


@dataclass(frozen=True)
class VegetationConfig:
    """Trees (trunk and canopy) and shrubs (``wildsim.world.terrain``, ``docs/terrain.md``), placed once per scene.

    Candidate sites lie on a jittered square grid (``tree_spacing_m``, ``shrub_spacing_m``) over |x|, |y| <=
    ``extent_m``; a site is kept with the probability of the density map ``clip(cover + contrast n(x / L, y / L),
    0, 1)`` (``n`` OpenSimplex seeded by ``terrain.seed + 1``, ``L = wavelength_m``). Sizes vary uniformly by
    +-``size_jitter`` around the nominal ones. Trees: a cylinder trunk from the ground up into an ellipsoid canopy
    of horizontal radius ``canopy_radius_m`` and half-height ``canopy_half_height_m`` whose bottom is
    ``trunk_height_m`` above the ground; shrubs: ellipsoids resting on the ground.
    """

    tree_cover: float = 0.0  # mean keep probability of a tree site (0: no trees)
    shrub_cover: float = 0.0  # likewise, shrubs
    contrast: float = 0.6  # how strongly the density map varies (clearings and thickets)
    wavelength_m: float = 150.0  # m, of the density map
    extent_m: float = 700.0  # m, half-width of the square vegetation is placed in
    tree_spacing_m: float = 12.0  # m, candidate tree sites
    shrub_spacing_m: float = 10.0  # m, candidate shrub sites
    trunk_radius_m: float = 0.3
    trunk_height_m: float = 5.0  # m, ground to the canopy's bottom
    canopy_radius_m: float = 4.0
    canopy_half_height_m: float = 3.0
    shrub_radius_m: float = 1.2
    shrub_half_height_m: float = 0.8
    size_jitter: float = 0.2  # relative, uniform

    @property
    def enabled(self) -> bool:
        return self.tree_cover > 0.0 or self.shrub_cover > 0.0

    def validate(self) -> None:
        for name in ("tree_cover", "shrub_cover"):
            _check(0.0 <= getattr(self, name) <= 1.0, f"vegetation.{name}", f"must be in [0, 1], got "
                   f"{getattr(self, name)}")
        _check(self.contrast >= 0.0, "vegetation.contrast", f"must be >= 0, got {self.contrast}")
        for name in ("wavelength_m", "extent_m", "tree_spacing_m", "shrub_spacing_m", "trunk_radius_m",
                     "trunk_height_m", "canopy_radius_m", "canopy_half_height_m", "shrub_radius_m",
                     "shrub_half_height_m"):
            _check(getattr(self, name) > 0.0, f"vegetation.{name}", f"must be > 0, got {getattr(self, name)}")
        for name, spacing in (("tree_spacing_m", self.tree_spacing_m), ("shrub_spacing_m", self.shrub_spacing_m)):
            _check(2.0 * self.extent_m / spacing <= 500.0, f"vegetation.{name}",  # 500^2 sites; no square: no overflow
                   f"at most 250,000 candidate sites: extent_m {self.extent_m} / {name} {spacing} is too fine")
        _check(0.0 <= self.size_jitter < 1.0, "vegetation.size_jitter", f"must be in [0, 1), got {self.size_jitter}")


VISIBILITY_SCORES = ("visible", "fraction")


@dataclass(frozen=True)
class VisibilityConfig:
    """Partial visibility (``wildsim.sensing.line_of_sight``, ``docs/terrain.md``).

    ``points`` line-of-sight rays per drone-animal pair: 1, the paper's one ray to the animal (to its ground point
    on flat ground, its centre site on terrain); more, the centre and ``points - 1`` points evenly round a ring of
    the animal's silhouette radius (its MJCF site ``silhouette``) facing the drone. The visible fraction is the
    share of rays that reach their point (0 outside the field of view or range); the animal counts as visible
    (memory, lost counter, reward's visibility) when its fraction exceeds ``min_fraction``. ``score``: how the
    reward's distance term and the distance metric use it: ``visible`` (the paper's 0/1) or ``fraction`` (scaled
    by the visible fraction).
    """

    points: int = 1
    min_fraction: float = 0.0
    score: str = "visible"

    def validate(self) -> None:
        _check(1 <= self.points <= 64, "visibility.points", f"must be in 1..64, got {self.points}")
        _check(0.0 <= self.min_fraction < 1.0, "visibility.min_fraction",
               f"must be in [0, 1), got {self.min_fraction}")
        _check(self.score in VISIBILITY_SCORES, "visibility.score",
               f"must be one of {VISIBILITY_SCORES}, got {self.score!r}")


FIDELITIES = ("kinematic", "dynamic")
COMMAND_SCALINGS = ("saturate", "envelope")  # DynamicsConfig.command_scaling


@dataclass(frozen=True)
class DynamicsConfig:
    """The controller and health checks of ``fidelity="dynamic"`` (``flight.control``, ``flight.dynamics``).

    The drone's physical constants (mass, inertia, rotor thrust limits and gears, motor lag, drag body, gimbal
    servo, physics timestep) are in the MJCF (``assets/mjcf/quadrotor.xml``, ``flight.xml``), never here.
    Controller stack, per ``control_every`` physics steps: commanded velocity (the action's direction and speed,
    saturated to the limits below) -> desired acceleration (PI on the velocity error plus drag feed-forward,
    limited) -> desired attitude and collective thrust -> attitude torque (PD on the rotation error) -> rotor
    thrusts through the inverse mixer (roll and pitch first, then collective, yaw last).
    """

    quadrotor: str | None = None  # airframe MJCF file (None: the shipped airframe of ``gimbal``)
    # The shipped airframe (when ``quadrotor`` is None), by its camera gimbal: "yaw" (assets/mjcf/quadrotor.xml, the
    # paper's camera geometry: the camera pitches and rolls with the airframe) or "two_axis"
    # (quadrotor_two_axis.xml: yaw and pitch stabilised, rate-limited)
    gimbal: str = "yaw"
    # How the action's speed becomes a velocity command: "saturate" (the paper's speed, scaled down where it
    # exceeds max_speed, max_climb or max_descent) or "envelope" (the action's speed range [0, v_max] mapped onto
    # the largest speed within those limits in the commanded direction, so no command saturates)
    command_scaling: str = "saturate"
    control_every: int = 2  # physics steps per controller update (5 ms timestep: 100 Hz)
    max_speed: float = 20.0  # m/s, horizontal ground-speed command limit (the command is scaled, keeping direction)
    max_climb: float = 8.0  # m/s, upward speed command limit
    max_descent: float = 6.0  # m/s, downward speed command limit
    altitude_gain: float = 1.0  # 1/s, vertical speed limit near floor / ceiling = gain x distance to it
    floor_margin: float = 2.0  # m, the controller keeps the drone this far above its type's z_min
    vel_kp: float = 3.0  # 1/s, acceleration per m/s of velocity error
    vel_ki: float = 2.0  # 1/s^2, integral gain on the velocity error (wind)
    integral_max: float = 4.0  # m/s^2, limit of the integral term per axis
    drag_feedforward: bool = True  # add the drag of the ground velocity (identified from the model in still air)
    tilt_max_deg: float = 40.0  # deg, attitude limit (horizontal acceleration <= g tan(tilt))
    accel_up: float = 6.0  # m/s^2, upward acceleration limit
    accel_down: float = 6.0  # m/s^2, downward acceleration limit (< g)
    att_omega: float = 16.0  # rad/s, natural frequency of roll and pitch
    att_zeta: float = 0.8  # damping ratio of roll and pitch
    yaw_omega: float = 4.0  # rad/s, natural frequency of the airframe yaw (the gimbal turns the camera faster)
    yaw_zeta: float = 0.9
    still_speed: float = 0.05  # m/s, ground speeds below this count as hovering in the disturbance's heading term
    fail_speed: float = 100.0  # m/s, a faster drone is a physics failure
    fail_rate: float = 60.0  # rad/s, a faster body rate is a physics failure
    fail_tilt_deg: float = 90.0  # deg, a drone tilted past this (flipped) is a physics failure

    def validate(self) -> None:
        _check(self.control_every >= 1, "dynamics.control_every", "must be >= 1")
        for name in ("max_speed", "max_climb", "max_descent", "altitude_gain", "vel_kp", "accel_up", "accel_down",
                     "att_omega", "att_zeta", "yaw_omega", "yaw_zeta", "fail_speed", "fail_rate"):
            _check(getattr(self, name) > 0.0 and math.isfinite(getattr(self, name)), f"dynamics.{name}",
                   f"must be a finite number > 0, got {getattr(self, name)}")
        for name in ("floor_margin", "vel_ki", "integral_max", "still_speed"):
            _check(getattr(self, name) >= 0.0, f"dynamics.{name}", f"must be >= 0, got {getattr(self, name)}")
        _check(0.0 < self.tilt_max_deg < 90.0, "dynamics.tilt_max_deg", f"must be in (0, 90), got {self.tilt_max_deg}")
        _check(0.0 < self.fail_tilt_deg <= 180.0, "dynamics.fail_tilt_deg", "must be in (0, 180]")
        _check(self.quadrotor is None or Path(self.quadrotor).is_file(), "dynamics.quadrotor",
               f"no such file: {self.quadrotor}")
        _check(self.gimbal in names.AIRFRAMES, "dynamics.gimbal",
               f"must be one of {tuple(names.AIRFRAMES)}, got {self.gimbal!r}")
        _check(self.quadrotor is None or self.gimbal == "yaw", "dynamics.gimbal",
               f"chooses a shipped airframe; with dynamics.quadrotor={self.quadrotor} the file's own gimbal is used "
               f"(leave gimbal at 'yaw')")
        _check(self.command_scaling in COMMAND_SCALINGS, "dynamics.command_scaling",
               f"must be one of {COMMAND_SCALINGS}, got {self.command_scaling!r}")


@dataclass(frozen=True)
class ObservationConfig:
    """Observation scales (``parameters.md``, Observation)."""

    memory_steps: int = 50  # time-since-seen rises by 1/memory_steps per step, capped at 1
    other_drone_scale: float = 60.0  # m, relative positions of other drones are divided by this
    animal_speed_scale: float = 12.0  # m/s, animal velocities are divided by this

    def validate(self) -> None:
        _check(self.memory_steps >= 1, "observation.memory_steps", "must be >= 1")
        _check(self.other_drone_scale > 0.0, "observation.other_drone_scale", "must be > 0")
        _check(self.animal_speed_scale > 0.0, "observation.animal_speed_scale", "must be > 0")


@dataclass(frozen=True)
class PerceptionConfig:
    """A detector that can miss animals (``wildsim.sensing.perception``; off in every paper preset). When enabled, the
    observation reports the detections, not the geometric visibility; reward, termination and metrics keep the
    truth. Defaults: a 4K (3840-px-wide) image, half the detections at 8 px of animal length (small-object
    detectors lose most animals below about 8-10 px), a 1/100 s exposure. Through the paper's D2 camera (140 deg
    horizontal FOV) a 0.86 m animal 80 m away is 7.5 px long, so p is about 0.4 there."""

    enabled: bool = False
    image_width_px: int = 3840  # the detector's input width; the focal length in pixels follows from the hfov
    size_m: float | None = None  # the animal's length, m; None: the longest horizontal extent of its MJCF body
    p_max: float = 0.98  # the detection probability of a large, fully visible, sharp animal
    size_px50: float = 8.0  # px: the animal length in the image at which p_size = 1/2
    size_px_scale: float = 2.0  # px: the logistic's width
    visible_exponent: float = 2.0  # p_visible = visible_fraction ** this
    exposure_s: float = 0.01  # s, the exposure that smears the image
    blur_ratio50: float = 0.5  # blur (px) / size (px) at which p_blur = 1/2
    distance_noise: float = 0.05  # relative standard deviation of a detection's distance
    angle_noise_deg: float = 0.2  # deg, standard deviation of a detection's camera angles

    def validate(self) -> None:
        _check(self.image_width_px >= 1, "perception.image_width_px", "must be >= 1")
        _check(self.size_m is None or self.size_m > 0.0, "perception.size_m", "must be > 0 (or null: from the MJCF)")
        _check(0.0 < self.p_max <= 1.0, "perception.p_max", "must be in (0, 1]")
        _check(self.size_px50 >= 0.0, "perception.size_px50", "must be >= 0")
        _check(self.size_px_scale > 0.0, "perception.size_px_scale", "must be > 0")
        _check(self.visible_exponent >= 0.0, "perception.visible_exponent", "must be >= 0")
        _check(self.exposure_s >= 0.0, "perception.exposure_s", "must be >= 0")
        _check(self.blur_ratio50 > 0.0, "perception.blur_ratio50", "must be > 0")
        _check(self.distance_noise >= 0.0, "perception.distance_noise", "must be >= 0")
        _check(self.angle_noise_deg >= 0.0, "perception.angle_noise_deg", "must be >= 0")


SEP_BEARINGS = ("horizontal", "3d")
PROXIMITY_MEANS = ("pairs", "nearest")
ALPHA_DRAWS = ("fixed", "uniform", "choice")
ALPHA_FORMS = "a number in [0, 1], uniform:LO,HI, or a list of values A,B,... (choice:A,B,... or [A, B, ...])"


@dataclass(frozen=True)
class AlphaDraw:
    """How ``reward.alpha`` is chosen for each episode (``alpha_draw`` reads it from the config's value):
    ``fixed`` (one value, the paper's: nothing drawn), ``uniform`` (``values = (lo, hi)``, ``U(lo, hi)``) or
    ``choice`` (one of ``values``, each equally likely); drawn from the episode's own generator
    (``wildsim.task.reward.draw_alpha``)."""

    kind: str
    values: tuple[float, ...]

    @property
    def fixed(self) -> bool:
        return self.kind == "fixed"


def alpha_draw(value: float | str | tuple[float, ...], name: str = "reward.alpha") -> AlphaDraw:
    """``reward.alpha``'s value read as a draw: a number (fixed), ``"uniform:LO,HI"`` (``0 < LO < HI < 1``),
    ``"choice:A,B,..."``, ``"A,B,..."`` or a tuple of numbers (at least two values, each in (0, 1)); a
    ``ConfigError`` naming ``name`` and the accepted forms for anything else. Drawn values stay inside (0, 1): the
    trade-off's normaliser ``s_r`` is 0 at alpha 0 and undefined at 1."""
    if isinstance(value, str) and not any(c in value for c in ",:"):
        try:
            value = float(value)  # one number written as a string ("nan" from the command line)
        except ValueError:
            raise ConfigError(f"{name}: {value!r} is not {ALPHA_FORMS}") from None
    if isinstance(value, int | float) and not isinstance(value, bool):
        _check(math.isfinite(value), name, f"must be finite, got {value}")
        _check(0.0 <= value <= 1.0, name, f"must be in [0, 1], got {value}")
        return AlphaDraw("fixed", (float(value),))
    if isinstance(value, str):
        kind, sep, rest = value.strip().partition(":")
        kind = kind.strip().lower()
        if not sep:
            kind, rest = "choice", value
        _check(kind in ("uniform", "choice"), name,
               f"unknown distribution {kind!r} in {value!r}; expected {ALPHA_FORMS}")
        try:
            values = tuple(float(v) for v in rest.split(","))
        except ValueError:
            raise ConfigError(f"{name}: {value!r} is not {ALPHA_FORMS}") from None
    elif isinstance(value, tuple | list):
        kind = "choice"
        _check(all(isinstance(v, int | float) and not isinstance(v, bool) for v in value), name,
               f"a list of alphas must hold numbers, got {list(value)!r}")
        values = tuple(float(v) for v in value)
    else:
        raise ConfigError(f"{name}: expected {ALPHA_FORMS}, got {value!r}")
    _check(all(math.isfinite(v) and 0.0 < v < 1.0 for v in values), name,
           f"every value of a distribution must be in (0, 1) (s_r is 0 at alpha 0 and undefined at 1), got {value!r}")
    if kind == "uniform":
        _check(len(values) == 2 and values[0] < values[1], name,
               f"uniform needs two bounds LO,HI with LO < HI, e.g. uniform:0.2,0.9; got {value!r}")
    else:
        _check(len(values) >= 2, name, f"a list needs at least two values (one value: give the number), got {value!r}")
    return AlphaDraw(kind, values)


@dataclass(frozen=True)
class RewardConfig:
    """Reward: ``sum(weights[k] * terms[k])``; penalties carry negative weights.

    Terms (all per step; "mean" is over drones unless said otherwise):
      trade: clip((alpha (1 - D_bar) + (1 - alpha) mean r_dist) / s_r, 0, 1)
      align: mean of visible * align score
      sep: viewpoint separation (fleets); bonus: 1 if every drone sees its target
      speed, yaw, turn: smoothness penalties (beta inside the power)
      lost: mean consecutive steps without target; state: fraction of animals avoiding or fleeing
      prox_drone, prox_animal: soft proximity penalties in [0, 1]; hard: 1 if a hard radius is violated
    """

    alpha: float | str | tuple[float, ...] = 0.55  # a number (the paper's 0.55), or a per-episode draw:
    # ``uniform:LO,HI`` or a list ``A,B,...`` (``alpha_draw``), written into each episode's observation and record
    align_delta: float = 0.05  # dead zone of the normalised angular offsets
    beta_speed: float = 0.1
    beta_yaw: float = 0.1
    beta_turn: float = 0.1
    exponent: float = 1.5
    weights: tuple[tuple[str, float], ...] = (
        ("trade", 0.9), ("align", 0.1), ("speed", -1.0), ("yaw", -1.0), ("turn", -1.0))
    lost_grace: int = 50  # terminate after this many consecutive steps without the target
    prox_drone_radius: float = 60.0  # m
    prox_drone_k: float = 1.0
    prox_animal_radius: float = 15.0  # m
    prox_animal_k: float = 1.5
    hard_radius: float = 5.0  # m, drone-drone and drone-animal
    terminate_on_hard: bool = False
    sep_bearing: str = "horizontal"  # sep's bearings: horizontal (the authors': z zeroed) | 3d (animal -> drone)
    sep_require_visible: bool = False  # sep counts only drones that see their target (authors: off)
    sep_min_xy: float = 5.0  # m, sep skips a drone this close horizontally to the animal
    proximity_mean: str = "pairs"  # pairs (the authors': mean over every drone-drone and every drone-animal
    # pair) | nearest (per drone, its nearest other drone and nearest animal, then the mean over drones)
    one_drone_weights: tuple[tuple[str, float], ...] | None = None  # used instead of ``weights`` (and no hard
    # stop) when the fleet has one drone: paper-multi's authors switch to the single-drone reward there

    def weight(self, term: str) -> float:
        return dict(self.weights).get(term, 0.0)

    @property
    def alpha_draw(self) -> AlphaDraw:
        """``alpha`` as a per-episode draw (``alpha_draw``)."""
        return alpha_draw(self.alpha)

    def for_fleet(self, n_drones: int) -> RewardConfig:
        """The reward a fleet of ``n_drones`` is scored by: with one drone and ``one_drone_weights`` set, those
        weights and no hard-safety stop (the authors' switch to the single-drone reward), else this one."""
        if n_drones == 1 and self.one_drone_weights is not None:
            return dataclasses.replace(self, weights=self.one_drone_weights, one_drone_weights=None,
                                       terminate_on_hard=False)
        return self

    def validate(self) -> None:
        alpha_draw(self.alpha)  # a ConfigError naming reward.alpha for a bad value or distribution
        _check(self.align_delta >= 0.0, "reward.align_delta", "must be >= 0")
        for name in ("beta_speed", "beta_yaw", "beta_turn"):
            _check(getattr(self, name) >= 0.0, f"reward.{name}", "must be >= 0")
        _check(self.exponent > 0.0, "reward.exponent", "must be > 0")
        for field in ("weights", "one_drone_weights"):
            for k, w in getattr(self, field) or ():
                terms = REWARD_TERMS.names()  # filled where the terms are defined (wildsim.task.reward_terms)
                _check(k in terms, f"reward.{field}", f"unknown term {k!r}; terms are {terms}")
                _check(math.isfinite(w), f"reward.{field}", f"weight of {k!r} must be finite")
        _check(self.sep_bearing in SEP_BEARINGS, "reward.sep_bearing",
               f"must be one of {SEP_BEARINGS}, got {self.sep_bearing!r}")
        _check(self.proximity_mean in PROXIMITY_MEANS, "reward.proximity_mean",
               f"must be one of {PROXIMITY_MEANS}, got {self.proximity_mean!r}")
        _check(self.sep_min_xy >= 0.0, "reward.sep_min_xy", "must be >= 0")
        _check(self.lost_grace >= 1, "reward.lost_grace", "must be >= 1")
        for name in ("prox_drone_radius", "prox_animal_radius", "hard_radius"):
            _check(getattr(self, name) > 0.0, f"reward.{name}", "must be > 0")
        for name in ("prox_drone_k", "prox_animal_k"):
            _check(getattr(self, name) > 0.0, f"reward.{name}", "must be > 0")


TEAM_ASSIGNMENTS = ("fixed", "random")
RANDOM_TEAM = "random:"  # ``drones=random:D1,D2,D3``: these types, dealt to the drones afresh each episode


@dataclass(frozen=True)
class EnvConfig:
    """The whole simulator configuration."""

    drones: tuple[DroneType, ...] = (DRONE_TYPES["D2-single"],)
    team_assignment: str = "fixed"  # fixed (drone k is drones[k]) | random (the types of ``drones`` dealt to the
    # drones afresh each episode, seeded by the episode: the paper's mixed teams; CLI ``drones=random:D1,D2,D3``)
    n_animals: int = 1
    animal_kind: str = "mammal"  # MJCF model of the animals: mammal | bird
    species: str | None = None  # species preset applied to movement (jackal | pigeon | lapwing | file)
    world: WorldConfig = WorldConfig()
    resources: ResourceConfig = ResourceConfig()
    movement: MovementConfig = MovementConfig()
    replay: ReplayConfig = ReplayConfig()
    disturbance: DisturbanceConfig = DisturbanceConfig()
    response: ResponseConfig = ResponseConfig()
    wind: WindConfig = WindConfig()
    reward: RewardConfig = RewardConfig()
    observation: ObservationConfig = ObservationConfig()
    perception: PerceptionConfig = PerceptionConfig()  # off: the paper's camera
    fidelity: str = "kinematic"  # kinematic (the paper's holonomic drone) | dynamic (MuJoCo quadrotor, ``dynamics``)
    dynamics: DynamicsConfig = DynamicsConfig()
    line_of_sight: bool = True  # MuJoCo rays; False = the paper's purely geometric visibility
    terrain: TerrainConfig = TerrainConfig()  # off: the paper's flat plane
    vegetation: VegetationConfig = VegetationConfig()  # off: the paper's bare world
    visibility: VisibilityConfig = VisibilityConfig()  # the paper's: one ray, 0/1
    landscape: str | None = None  # the named landscape (``LANDSCAPES``) applied, if any (a record)
    occluders: tuple = ()  # wildsim.world.scene.Occluder boxes that block line of sight (default: none)
    # MuJoCo batch threads for the rays and dynamic physics: None (default) for the dynamic physics all CPUs for
    # batches of at least AUTO_THREADS_MIN_SIMS simulations, else 1 (``mujoco_threads``), for the rays 1; 1: the
    # calling thread; 0: all CPUs; N: N.
    n_threads: int | None = None

    @property
    def n_drones(self) -> int:
        return len(self.drones)

    def validate(self) -> EnvConfig:
        check_types(self)
        _check(1 <= len(self.drones) <= MAX_DRONES, "drones", f"need 1..{MAX_DRONES} drones, got {len(self.drones)}")
        _check(self.n_animals <= MAX_ANIMALS, "n_animals", f"must be at most {MAX_ANIMALS}, got {self.n_animals}")
        for i, occ in enumerate(self.occluders):
            _check(all(hasattr(occ, k) for k in ("name", "pos", "size", "euler_deg")), f"occluders[{i}]",
                   f"must be a wildsim.world.scene.Occluder, got {occ!r}")
        for i, d in enumerate(self.drones):
            _check(isinstance(d, DroneType), f"drones[{i}]", f"must be a DroneType, got {type(d).__name__}")
            d.validate(f"drones[{i}]")
        _check(self.n_animals >= 1, "n_animals", f"must be >= 1, got {self.n_animals}")
        _check(self.animal_kind in ("mammal", "bird"), "animal_kind",
               f"must be mammal or bird, got {self.animal_kind!r}")
        _check(self.fidelity in FIDELITIES, "fidelity", f"must be one of {FIDELITIES}, got {self.fidelity!r}")
        _check(self.n_threads is None or 0 <= self.n_threads <= MAX_THREADS, "n_threads",
               f"must be in 0..{MAX_THREADS} (or None: automatic), got {self.n_threads}")
        _check(self.team_assignment in TEAM_ASSIGNMENTS, "team_assignment",
               f"must be one of {TEAM_ASSIGNMENTS}, got {self.team_assignment!r}")
        if self.team_assignment == "random":
            flight = {(d.z_min, d.z_max, d.yaw_rate) for d in self.drones}
            _check(len(flight) == 1, "team_assignment",
                   "random teams deal sensing and speed; their drone types must share z_min, z_max and yaw_rate")
        for part in (self.world, self.resources, self.movement, self.disturbance, self.response, self.wind,
                     self.reward, self.observation, self.perception, self.dynamics, self.replay, self.terrain,
                     self.vegetation, self.visibility):
            part.validate()
        _check(self.visibility.points == 1 or self.line_of_sight, "visibility.points",
               "more than 1 needs line_of_sight (the rays are what it counts)")
        ANIMAL_MODELS.get(self.movement.behaviour).validate(self)  # each model checks what it needs
        return self


# Types: every field's value fits its annotation.

MAX_INT = 10**9  # no count in a config needs more; larger ones are typing slips that would exhaust memory or time


@functools.cache
def field_types(cls: type) -> dict[str, Any]:
    """The resolved type annotation of every field of a config dataclass."""
    return typing.get_type_hints(cls)


def _type_error(tp: Any, value: Any) -> str | None:
    """Why ``value`` does not fit the annotation ``tp`` (None when it does)."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (types.UnionType, typing.Union):
        errors = [_type_error(a, value) for a in args]
        return None if any(e is None for e in errors) else next(e for e in errors if e)
    if tp is type(None):
        return None if value is None else f"expected None, got {value!r}"
    if tp is bool:
        return None if isinstance(value, bool) else f"expected a boolean, got {value!r}"
    if tp is int:
        if not isinstance(value, int) or isinstance(value, bool):
            return f"expected an integer, got {value!r}"
        return None if abs(value) <= MAX_INT else f"must be at most {MAX_INT:,} in size, got {value}"
    if tp is float:
        if not isinstance(value, int | float) or isinstance(value, bool):
            return f"expected a number, got {value!r}"
        return None if math.isfinite(value) else f"must be finite, got {value!r}"
    if tp is str:
        return None if isinstance(value, str) else f"expected a string, got {value!r}"
    if tp is tuple or origin is tuple:
        if not isinstance(value, tuple):
            return f"expected a tuple, got {value!r}"
        if len(args) == 2 and args[1] is Ellipsis:
            items = [(args[0], v) for v in value]
        elif args:
            if len(value) != len(args):
                return f"expected {len(args)} entries, got {len(value)}"
            items = list(zip(args, value, strict=True))
        else:
            items = []
        for i, (a, v) in enumerate(items):
            if (e := _type_error(a, v)) is not None:
                return f"entry {i}: {e}"
        return None
    if dataclasses.is_dataclass(tp):
        return None if isinstance(value, tp) else f"expected a {tp.__name__}, got {type(value).__name__}"
    return None


def check_types(obj: Any, where: str = "") -> None:
    """``ConfigError`` naming the first field of the config tree ``obj`` whose value does not fit its annotation:
    integers are integers, numbers finite, strings strings, tuples of the declared entries (nested configs too)."""
    for f in dataclasses.fields(obj):
        value, name = getattr(obj, f.name), f"{where}{f.name}"
        err = _type_error(field_types(type(obj))[f.name], value)
        if err is not None:
            raise ConfigError(f"{name}: {err}")
        if dataclasses.is_dataclass(value):
            check_types(value, f"{name}.")
        elif isinstance(value, tuple):
            for i, v in enumerate(value):
                if dataclasses.is_dataclass(v):
                    check_types(v, f"{name}[{i}].")
