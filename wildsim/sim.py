"""The batched simulator: ``n_envs`` independent monitoring episodes stepped at once.

Arrays are shaped ``(n_envs, n_drones, ...)`` for drones and ``(n_envs, n_animals, ...)`` for animals
(E, D, A below). A step is a fixed pipeline of pure functions chosen at construction:

1. drones: decode the action in the camera frame, advance the wind, fly (the *flight* chosen at construction
   by ``cfg.fidelity``: ``wildsim.kinematics``, the paper's ``x += (v u + wind) dt`` with the altitude clamped,
   or ``wildsim.dynamics``, a MuJoCo quadrotor under a velocity controller), smooth the camera yaw;
2. disturbance of every drone on every animal, saturating aggregation, escape direction;
3. animals: the step of the animal model chosen at construction by ``cfg.movement.behaviour`` (``wildsim.animals``):
   response state, behaviour switch, movement kernel, response layer and move (or the next position of a recorded
   GPS track: ``wildsim.data.replay``);
4. sensing: camera-frame view, field of view and range, MuJoCo line-of-sight rays, memory;
5. reward terms, termination (target lost past grace, hard safety, physics failure) and truncation (2048 steps);
6. per-env auto-reset of finished episodes (their final observation is kept in ``info``).

Actions are ``(E, D, 5)`` in [-1, 1] (values outside are clipped): direction ``(fwd, lat, up)`` in the
camera frame (normalised; zero hovers), speed ``a_v`` mapped to [v_min, v_max], camera yaw command
``a_theta`` times theta_max. Observation layout: ``ObsLayout``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wildsim import animals, resources, reward, scene, wind
from wildsim import disturbance as dist_model
from wildsim import movement as mv
from wildsim.config import EnvConfig
from wildsim.geometry import view_direction
from wildsim.kinematics import KinematicFlight
from wildsim.rng import StepNoise, episode_seeds
from wildsim.sensing import LineOfSight, View, view
from wildsim.terrain import ground_height

DRONE_FEATURES = ("view_x", "view_y", "view_z", "altitude", "alpha", "range", "hfov", "vfov")
OTHER_FEATURES = ("rel_x", "rel_y", "rel_z", "rel_norm")
ANIMAL_FEATURES = ("visible", "distance", "v_angle", "h_angle", "vel_x", "vel_y", "vel_z", "seen_distance",
                   "seen_v_angle", "seen_h_angle", "since_seen", "is_target")
TERMINATION_REASONS = ("running", "lost", "hard", "time_limit", "physics_failure")


def _mean1(x: np.ndarray) -> np.ndarray:
    """Mean over axis 1 as float64, without ``np.mean``'s per-call overhead (hot path)."""
    if x.shape[1] == 1:  # one drone or one animal: the mean is the only entry
        return x[:, 0].astype(np.float64, copy=False)
    return np.add.reduce(x, axis=1) * (1.0 / x.shape[1])


def _norm(x: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis (einsum is the cheapest short-axis reduction in numpy here)."""
    return np.sqrt(np.einsum("...i,...i->...", x, x))


class ObsLayout:
    """Named indices of one drone's observation vector (8 + 4 (D - 1) + 12 A entries).

    drone (8): view direction x, y, z (world frame, unit); altitude / z_max; alpha; range / max range
      in the fleet; hfov / 180 deg; vfov / 180 deg.
    other drone k (4 each, others in index order): its position relative to this drone in this
      drone's camera axes (x view, y left, z up) / 60 m (3); that vector's norm.
    animal j (12 each): visible (0/1); distance / range (1 if not visible); v_angle / (vfov/2) and
      h_angle / (hfov/2) (0 if not visible); velocity / 12 m/s in camera axes (3, 0 if not visible);
      last-seen distance / range (starts 1); last-seen v and h (normalised, start 0); time since seen
      (+1/50 per step, capped at 1, starts 1); 1 if animal j is this drone's target.
    """

    def __init__(self, n_drones: int, n_animals: int):
        self.n_drones, self.n_animals = n_drones, n_animals
        self.drone = slice(0, len(DRONE_FEATURES))
        o0 = len(DRONE_FEATURES)
        self.others = slice(o0, o0 + len(OTHER_FEATURES) * (n_drones - 1))
        a0 = self.others.stop
        self.animals = slice(a0, a0 + len(ANIMAL_FEATURES) * n_animals)
        self.size = self.animals.stop

    def index(self, feature: str, animal: int | None = None, other: int | None = None) -> int:
        """Index of a named feature; ``animal=j`` for animal blocks, ``other=k`` (0-based among others)."""
        if animal is not None:
            return self.animals.start + animal * len(ANIMAL_FEATURES) + ANIMAL_FEATURES.index(feature)
        if other is not None:
            return self.others.start + other * len(OTHER_FEATURES) + OTHER_FEATURES.index(feature)
        return DRONE_FEATURES.index(feature)


@dataclass
class DroneState:
    pos: np.ndarray  # (E, D, 3) m, world frame (the camera sits at the drone origin)
    yaw: np.ndarray  # (E, D) rad, camera yaw
    speed: np.ndarray  # (E, D) m/s, commanded speed of the last step (0 when hovering)
    u: np.ndarray  # (E, D, 3) unit commanded direction of the last step (0 when hovering)
    vel: np.ndarray  # (E, D, 3) m/s, ground velocity at the end of the last step (kinematic: including wind)
    theta: np.ndarray  # (E, D) rad, last camera yaw command
    lost: np.ndarray  # (E, D) int, consecutive steps without the target
    seen: np.ndarray  # (E, D, A, 3) last-seen (distance / range, v_norm, h_norm)
    since: np.ndarray  # (E, D, A) time since seen in [0, 1]


# Sanity bounds against typing slips (num_envs=10**9 allocated until memory ran out): far above any run here.
MAX_ENVS = 65_536  # envs in one simulator
MAX_PAIRS = 2**22  # envs x drones x animals: the per-step disturbance and visibility arrays have this many rows


class Simulator:
    """Batched simulator of either fidelity (see module docstring).

    Args:
      cfg: a validated ``EnvConfig`` (``wildsim.config.resolve``).
      n_envs: number of independent episodes stepped together.
      seed: env ``e`` is seeded with ``seed + e`` (None: fresh entropy).
      autoreset: reset finished envs inside ``step`` (their last observation goes to
        ``info["final_obs"]``); False leaves them finished until ``reset(ids=...)``.
    """

    def __init__(self, cfg: EnvConfig, n_envs: int = 1, seed: int | None = None, autoreset: bool = True):
        if not isinstance(n_envs, int | np.integer) or not 1 <= n_envs <= MAX_ENVS:
            raise ValueError(f"n_envs: must be an integer in 1..{MAX_ENVS:,}, got {n_envs!r}")
        self.cfg = cfg = cfg.validate()
        if n_envs * cfg.n_drones * cfg.n_animals > MAX_PAIRS:
            raise ValueError(f"n_envs: {n_envs:,} envs of {cfg.n_drones} drone(s) and {cfg.n_animals} animal(s) are "
                             f"{n_envs * cfg.n_drones * cfg.n_animals:,} drone-animal pairs, more than {MAX_PAIRS:,}; "
                             f"use fewer envs")
        self.n_envs, self.n_drones, self.n_animals = n_envs, cfg.n_drones, cfg.n_animals
        self.autoreset = autoreset
        e, d, a = n_envs, self.n_drones, self.n_animals
        dr = cfg.drones
        self.half_hfov = np.radians([t.hfov_deg for t in dr]) / 2.0
        self.half_vfov = np.radians([t.vfov_deg for t in dr]) / 2.0
        self.view_range = np.array([t.view_range for t in dr])
        v_min = np.array([t.v_min for t in dr])
        v_max = np.array([t.v_max for t in dr])
        self.z_max = np.array([t.z_max for t in dr])
        self.multiplier = np.array([t.multiplier for t in dr])
        self.spawn_min = np.array([t.spawn_min for t in dr])
        self.spawn_max = np.array([t.spawn_max for t in dr])
        # The per-drone constants again at full (E, D) and (E, D, A) shape: same-shape operands take numpy's
        # fast loops, broadcasting ones its slower iterator (hot path).
        self._ed = {k: np.ascontiguousarray(np.broadcast_to(v, (e, d))) for k, v in (
            ("half_hfov", self.half_hfov), ("half_vfov", self.half_vfov), ("range", self.view_range),
            ("v_min", v_min), ("v_span", v_max - v_min), ("v_max", v_max),
            ("theta_max", np.radians([t.theta_max_deg for t in dr])), ("yaw_rate", [t.yaw_rate for t in dr]),
            ("z_min", [t.z_min for t in dr]), ("z_max", self.z_max))}
        self._eda = {k: np.ascontiguousarray(np.broadcast_to(self._ed[k][:, :, None], (e, d, a)))
                     for k in ("half_hfov", "half_vfov", "range")}
        self.target = np.arange(d) % a  # round-robin assignment a*_d = d mod N_a
        self._drone_idx = np.arange(d)
        self.s_r = float(np.mean(reward.normaliser(self.view_range, cfg.reward.alpha, cfg.disturbance.s_xy,
                                                   cfg.disturbance.s_z)))
        self.layout = ObsLayout(d, a)
        self.obs_size = self.layout.size
        self.max_steps = cfg.world.max_steps  # truncation (the learners' contract, wildsim.contract)
        # The scene (mocap drones and animals): line of sight and rendering, in both fidelities.
        self.model, self.ids = scene.compile_scene([t.vfov_deg for t in dr], [cfg.animal_kind] * a,
                                                   occluders=cfg.occluders, quadrotor_xml=cfg.dynamics.quadrotor)
        self.pitch = self.ids.camera_pitch
        flight_args = (e, self.pitch, self._ed["z_min"], self._ed["z_max"], self._ed["yaw_rate"])
        if cfg.fidelity == "dynamic":
            from wildsim.dynamics import DynamicFlight

            self.flight = DynamicFlight(cfg, *flight_args)
            self._still = cfg.dynamics.still_speed  # m/s: slower counts as hovering for the heading term
        else:
            self.flight = KinematicFlight(e, d, cfg.world.dt, *flight_args[1:])
            self._still = 1e-9
        # One drone over one animal spawns at >= spawn_min from it, at a height spawn * sin(pitch) above it: then (on
        # flat ground) every spawn is safe by construction and the per-reset check can be skipped.
        self._spawn_always_safe = bool(
            d == 1 and a == 1 and self.spawn_min.min() >= cfg.reward.hard_radius + cfg.world.safe_margin
            and np.all(self.spawn_max * np.sin(self.pitch) <= self.z_max))
        self.los = (LineOfSight(self.model, e, self.ids.drone_body, self.ids.drone_mocap, self.ids.animal_body,
                                self.ids.animal_mocap, cfg.n_threads) if cfg.line_of_sight else None)
        self.animal_model = model = animals.get(cfg.movement.behaviour)
        self.animal_params = model.setup(cfg, e)  # the model's constants and per-env arrays
        self.uses_resource_map = model.uses_map or model.uses_pois
        self.n_pois = cfg.resources.max_pois if model.uses_pois else 0
        # Uniforms per step: the animal model's slots, then the wind's.
        slots = dict(model.slots(a))
        if wind.DRAWS[cfg.wind.kind]:
            slots["wind"] = wind.DRAWS[cfg.wind.kind]
        self.noise = StepNoise(slots)
        self._all = np.arange(e)
        # Per-env state.
        self.gens = [np.random.default_rng(None if seed is None else seed + i) for i in range(e)]
        self.keys = np.zeros(e, np.uint64)
        self.step_count = np.zeros(e, np.int64)
        self.tables = np.zeros((e, resources.TABLE_SIZE), np.int64)
        self.pois = np.full((e, max(self.n_pois, 1), 2), np.nan)[:, : self.n_pois]
        self.wind = np.zeros((e, 3))
        self.wind_base = np.zeros((e, 3))
        self.drones = DroneState(
            pos=np.zeros((e, d, 3)), yaw=np.zeros((e, d)), speed=np.zeros((e, d)), u=np.zeros((e, d, 3)),
            vel=np.zeros((e, d, 3)), theta=np.zeros((e, d)), lost=np.zeros((e, d), np.int64),
            seen=np.zeros((e, d, a, 3)), since=np.ones((e, d, a)))
        self.animals = mv.AnimalState.empty(e, a, self.n_pois)
        self.obs = np.zeros((e, d, self.obs_size), np.float32)
        self._obs64 = np.zeros((e, d, self.obs_size))  # assembled in float64, cast to ``obs`` once per pass
        self._constant_features()
        self.visible = np.zeros((e, d, a), bool)
        self._axes = np.zeros((e, d, 3, 3))  # camera frames of the last observation (sensing)
        self._cmd_axes = np.zeros((e, d, 3, 3))  # the frames the next action's direction is read in
        self._stats = np.zeros((e, 4))  # reward, distance metric, D_bar, steps
        self._resp_steps = np.zeros((e, a, 3))  # animal-steps calm, avoid, flee
        self._resp_codes = np.array([mv.CALM, mv.AVOID, mv.FLEE])
        self.reset(seed=seed)

    # ------------------------------------------------------------------------------------------
    # Reset.

    def reset(self, seed: int | list[int] | None = None, ids: np.ndarray | None = None) -> np.ndarray:
        """Start new episodes in envs ``ids`` (all by default); returns the (E, D, obs) observations.

        ``seed`` reseeds those envs' generators (an int seeds env ``ids[i]`` with ``seed + i``).
        """
        ids = self._all if ids is None else np.asarray(ids, dtype=np.int64)
        if seed is not None:
            seeds = [seed + i for i in range(len(ids))] if np.isscalar(seed) else list(seed)
            if len(seeds) != len(ids):
                raise ValueError(f"seed: need {len(ids)} seeds, got {len(seeds)}")
            for i, s in zip(ids, seeds, strict=True):
                self.gens[i] = np.random.default_rng(int(s))
        self._reset_many(ids)
        self._sense(ids)
        return self.obs

    def _draw_starts(self, ids: np.ndarray, given: tuple | None = None) -> list[np.ndarray]:
        """Start states of envs ``ids`` (``_start_state``), each from its own generator's uniforms, redrawn per
        env until every drone-drone and drone-animal distance is safe and every drone is below its ceiling.
        ``given``: the animals' (position, heading, speed) from the animal model, else drawn."""
        w, d = self.cfg.world, self.n_drones
        safe = self.cfg.reward.hard_radius + w.safe_margin
        width = 4 * self.n_animals + 3 * d + 1
        u = np.stack([self.gens[i].random(width) for i in ids])
        state = list(self._start_state(u, given))
        if self._spawn_always_safe:
            return state
        bad = np.arange(len(ids))
        for _ in range(w.safe_tries):
            apos, dpos = state[0][bad], state[3][bad]
            dd = _norm(dpos[:, :, None] - dpos[:, None]) + np.eye(d) * 1e9
            da = _norm(dpos[:, :, None] - apos[:, None])
            below = dpos[..., 2] - ground_height(dpos[..., :2]) <= self.z_max  # (n, D) under the ceiling
            ok = (dd.min(axis=(1, 2)) >= safe) & (da.min(axis=(1, 2)) >= safe) & np.all(below, 1)
            bad = bad[~ok]
            if bad.size == 0:
                return state
            for j in bad:
                u[j] = self.gens[ids[j]].random(width)
            part_given = None if given is None else tuple(v[bad] for v in given)
            for full, part in zip(state, self._start_state(u[bad], part_given), strict=True):
                full[bad] = part
        raise RuntimeError(
            f"env {int(ids[bad[0]])}: no safe spawn in {w.safe_tries} tries (every drone-drone and drone-animal "
            f"distance must be >= reward.hard_radius + world.safe_margin = {safe} m); widen "
            f"world.animal_spawn_radius or the drones' spawn distances")

    def _start_state(self, u: np.ndarray, given: tuple | None = None):
        """Start state of k envs from their uniforms (k, 4 A + 3 D + 1), vectorised.

        Animals: uniform-radius position within the spawn radius, uniform heading, speed U(0, max); or the
        ``given`` animals' (position (k, A, 3), heading (k, A, 3), speed (k, A)), the uniforms then unused.
        Drones: camera yaw U(-20, 20) deg, placed at target - view_dir * U(spawn_min, spawn_max) so
        that each starts looking at its target; speed U(0, 5). Wind: uniform direction.
        """
        w, d, a = self.cfg.world, self.n_drones, self.n_animals
        k = u.shape[0]
        radius = u[:, 0:a] * w.animal_spawn_radius
        bearing = (2.0 * u[:, a:2 * a] - 1.0) * np.pi
        heading = (2.0 * u[:, 2 * a:3 * a] - 1.0) * np.pi
        aspeed = u[:, 3 * a:4 * a] * w.animal_speed_max
        o = 4 * a
        yaw = np.radians((2.0 * u[:, o:o + d] - 1.0) * w.drone_spawn_yaw_deg)
        stand = self.spawn_min + u[:, o + d:o + 2 * d] * (self.spawn_max - self.spawn_min)
        dspeed = u[:, o + 2 * d:o + 3 * d] * w.drone_spawn_speed_max
        wind_dir = (2.0 * u[:, -1] - 1.0) * np.pi
        apos = np.stack([radius * np.cos(bearing), radius * np.sin(bearing), np.zeros((k, a))], -1)
        apos[..., 2] = ground_height(apos[..., :2])
        aheading = np.stack([np.cos(heading), np.sin(heading), np.zeros((k, a))], -1)
        if given is not None:
            apos, aheading, aspeed = given
        dpos = apos[:, self.target] - view_direction(yaw, self.pitch) * stand[..., None]
        return apos, aheading, aspeed, dpos, yaw, dspeed, wind_dir

    def _reset_many(self, ids: np.ndarray) -> None:
        """New episodes in envs ``ids``: per-env draws, then one vectorised write of the start state."""
        cfg = self.cfg
        keys = np.empty(len(ids), np.uint64)
        for j, i in enumerate(ids):
            keys[j], map_seed = episode_seeds(self.gens[i])
            if self.uses_resource_map:
                self.tables[i] = resources.simplex_tables([map_seed])[0]
        start = self.animal_model.reset(self.animal_params, self.animals, ids, self.gens)  # behaviour state
        apos, aheading, aspeed, dpos, yaw, dspeed, wind_dir = self._draw_starts(ids, start)
        if self.n_pois:
            r = cfg.resources
            pois, _, _ = resources.extract_pois(
                self.tables[ids], half_width=cfg.world.animal_spawn_radius, grid=r.poi_grid,
                filter_size_m=r.poi_filter, min_p=r.poi_min_p, max_pois=self.n_pois, wavelength=r.wavelength,
                octave2_weight=r.octave2_weight, scale=r.scale, offset=r.offset)
            self.pois[ids] = pois
        self.keys[ids] = keys
        self.step_count[ids] = 0
        an = self.animals
        an.pos[ids], an.heading[ids], an.speed[ids] = apos, aheading, aspeed
        an.response[ids] = mv.CALM
        dr = self.drones
        dr.pos[ids], dr.yaw[ids], dr.speed[ids] = dpos, yaw, dspeed
        dr.u[ids], dr.vel[ids], dr.theta[ids], dr.lost[ids] = 0.0, 0.0, 0.0, 0
        dr.seen[ids] = np.array([1.0, 0.0, 0.0])
        dr.since[ids] = 1.0
        if cfg.wind.kind != "none":
            base = wind.base(cfg.wind, wind_dir)
            self.wind_base[ids] = base
            self.wind[ids] = base
        self.flight.reset(ids, dpos, yaw)
        self._stats[ids] = 0.0
        self._resp_steps[ids] = 0.0

    # ------------------------------------------------------------------------------------------
    # State snapshots (for resumable training).

    _STATE_ARRAYS = ("keys", "step_count", "tables", "pois", "wind", "wind_base", "obs", "_obs64", "visible",
                     "_axes", "_cmd_axes", "_stats", "_resp_steps")

    def get_state(self) -> dict:
        """A copy of every per-env state (generators, drones, animals, episode statistics, observation):
        ``set_state`` on a simulator of the same config and size continues exactly from here."""
        state = {k: getattr(self, k).copy() for k in self._STATE_ARRAYS}
        state["gens"] = [g.bit_generator.state for g in self.gens]
        state["drones"] = {f: v.copy() for f, v in vars(self.drones).items()}
        state["animals"] = {f: v.copy() for f, v in vars(self.animals).items()}
        state["flight"] = self.flight.get_state()
        state["animal_model"] = {k: v.copy() for k, v in self.animal_model.state_arrays(self.animal_params).items()}
        return state

    def set_state(self, state: dict) -> None:
        """Restore a ``get_state`` snapshot; a clear error if it comes from another config or size."""
        if len(state.get("gens", ())) != self.n_envs:
            raise ValueError(f"state: snapshot of {len(state.get('gens', ()))} envs, simulator has {self.n_envs}")
        if "_cmd_axes" not in state and "_axes" in state:  # snapshots from before the dynamic fidelity
            state = dict(state, _cmd_axes=state["_axes"])
        for k in self._STATE_ARRAYS:
            if k not in state:
                raise ValueError(f"state: the snapshot has no {k!r} (not a Simulator.get_state snapshot?)")
            if np.shape(state[k]) != getattr(self, k).shape:
                raise ValueError(f"state: {k} has shape {np.shape(state[k])}, expected {getattr(self, k).shape}")
        model_arrays = self.animal_model.state_arrays(self.animal_params)
        saved = state.get("animal_model", {})
        for k, v in model_arrays.items():
            if np.shape(saved.get(k)) != v.shape:
                raise ValueError(f"state: animal model array {k} has shape {np.shape(saved.get(k))}, "
                                 f"expected {v.shape}")
        for k in self._STATE_ARRAYS:
            getattr(self, k)[...] = state[k]
        for k, v in model_arrays.items():
            v[...] = saved[k]
        for g, s in zip(self.gens, state["gens"], strict=True):
            g.bit_generator.state = s
        for obj, part in ((self.drones, state["drones"]), (self.animals, state["animals"])):
            for f, v in part.items():
                setattr(obj, f, np.array(v, copy=True))
        self.flight.set_state(state.get("flight", {}))

    # ------------------------------------------------------------------------------------------
    # Step.

    def check_action(self, action: np.ndarray) -> np.ndarray:
        """(E, D, 5) float64 clipped to [-1, 1]; a clear error for a wrong shape or NaN/inf."""
        act = np.asarray(action, dtype=np.float64)
        want = (self.n_envs, self.n_drones, 5)
        if act.shape != want:
            if self.n_drones == 1 and act.shape == (self.n_envs, 5):
                act = act[:, None, :]
            else:
                raise ValueError(f"action: expected shape {want} (envs, drones, [fwd, lat, up, speed, yaw])"
                                 + (f" or {(self.n_envs, 5)}" if self.n_drones == 1 else "") + f", got {act.shape}")
        if not np.isfinite(act).all():
            bad = np.argwhere(~np.isfinite(act))[0]
            raise ValueError(f"action: non-finite value {act[tuple(bad)]} at index {tuple(int(x) for x in bad)}")
        return np.minimum(np.maximum(act, -1.0), 1.0)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Advance every env by one step.

        Returns:
          obs (E, D, obs) float32 (reset observation where an episode ended), reward (E,) team reward,
          terminated (E,), truncated (E,), info (dict of arrays, see ``_info``). ``obs`` is the
          simulator's own buffer, rewritten by the next ``step`` or ``reset``: copy it to keep it.
        """
        act = self.check_action(action)
        cfg = self.cfg
        dt = cfg.world.dt
        dr, an = self.drones, self.animals
        noise = self.noise.draw(self.keys, self.step_count)

        # 1. Drones: camera-frame direction -> world, speed mapping, wind, flight (with yaw smoothing).
        axes = self._cmd_axes  # (E, D, 3, 3) camera frame of the last observation, which the action refers to
        dvec = act[..., :3]
        dn = _norm(dvec)
        moving = dn > 1e-9
        u_cam = dvec / np.where(moving, dn, 1.0)[..., None]
        u = np.einsum("edji,edj->edi", axes, u_cam)  # rows of axes are camera axes
        c = self._ed
        speed = np.where(moving, (act[..., 3] + 1.0) * 0.5 * c["v_span"] + c["v_min"], 0.0)
        theta = act[..., 4] * c["theta_max"]
        if "wind" in noise:
            self.wind = wind.advance(cfg.wind, self.wind, self.wind_base, noise["wind"], dt)
        reversal = np.maximum(0.0, -np.einsum("...i,...i->...", u, dr.u))
        flags = self.flight.move(dr, u, speed, theta, self.wind)
        dr.u, dr.speed, dr.theta = u, speed, theta

        # 2. Disturbance of every drone on every animal.
        rel = dr.pos[:, None, :, :] - an.pos[:, :, None, :]  # (E, A, D, 3) drone - animal
        vn = _norm(dr.vel)[..., None]
        ddir = np.where(vn > self._still, dr.vel / np.maximum(vn, 1e-9), 0.0)
        delta = dist_model.pairwise(rel, ddir[:, None, :, :], an.heading[:, :, None, :], cfg.disturbance,
                                    self.multiplier)  # (E, A, D)
        d_total, escape = dist_model.aggregate(delta, rel, an.heading)
        d_single = dist_model.single_max(delta)

        # 3. Animals.
        world = animals.Surroundings(noise, d_total, d_single, escape, self.tables, self.pois, self.step_count)
        self.animal_model.step(self.animal_params, an, world)
        if cfg.world.bounds is not None:
            self._reflect(cfg.world.bounds)

        # 4. Sensing.
        self.step_count += 1
        tv, vw = self._sense(self._all, stepping=True)

        # 5. Reward and termination.
        terms, metric, d_bar, hard = self._reward_terms(vw, tv, d_total, reversal)
        rew = reward.total(terms, cfg.reward)
        lost_out = (dr.lost >= cfg.reward.lost_grace).any(axis=1)
        failed = flags["physics_failure"]
        terminated = lost_out | (hard & cfg.reward.terminate_on_hard) | failed
        truncated = (self.step_count >= cfg.world.max_steps) & ~terminated
        resp = an.response
        st = self._stats
        st[:, 0] += rew
        st[:, 1] += metric
        st[:, 2] += d_bar
        st[:, 3] += 1.0
        self._resp_steps += resp[..., None] == self._resp_codes  # (E, A, 3) steps spent calm / avoid / flee
        info = self._info(terms, rew, metric, d_bar, d_total, d_single, delta, tv)
        info.update(flags)
        done = terminated | truncated
        if done.any():
            self._finish(info, done, lost_out, hard & cfg.reward.terminate_on_hard, failed)
        return self.obs, rew, terminated, truncated, info

    def _reflect(self, b: float) -> None:
        an = self.animals
        for k in (0, 1):
            over = np.abs(an.pos[..., k]) > b
            if over.any():
                x = an.pos[..., k]
                an.pos[..., k] = np.where(over, np.sign(x) * (2 * b - np.abs(x)), x)
                an.heading[..., k] = np.where(over, -an.heading[..., k], an.heading[..., k])
                an.pos[..., 2] = ground_height(an.pos[..., :2])

    def _sense(self, ids: np.ndarray, stepping: bool = False) -> tuple[np.ndarray, View]:
        """Visibility, memory and observations of envs ``ids``; returns (n, D) target-visible and the view.

        ``stepping``: called from ``step`` (a reset is not a step: it does not count towards ``lost``).
        """
        cfg, dr, an = self.cfg, self.drones, self.animals
        full = ids is self._all
        sel = slice(None) if full else ids
        pos, apos = dr.pos[sel], an.pos[sel]
        axes, cmd_axes = self.flight.frames(None if full else ids, dr)
        self._axes[sel] = axes
        self._cmd_axes[sel] = cmd_axes
        n = pos.shape[0]
        hh, hv, rr = (self._eda[k][:n] for k in ("half_hfov", "half_vfov", "range"))
        vw = view(pos, axes, apos, hh, hv, rr)
        vis = vw.in_fov
        if self.los is not None:
            vis = self.los.clear(ids, pos, apos, vis)
        v_norm = vw.v_angle / hv
        h_norm = vw.h_angle / hh
        dnorm = vw.dist / rr
        seen = np.where(vis[..., None], np.stack([dnorm, v_norm, h_norm], -1), dr.seen[sel])
        since = np.where(vis, 0.0, np.minimum(dr.since[sel] + 1.0 / cfg.observation.memory_steps, 1.0))
        tvis = vis[:, self._drone_idx, self.target]  # (n, D) does each drone see its own target
        if full:
            dr.seen, dr.since = seen, since
        else:
            dr.seen[ids], dr.since[ids] = seen, since
        if stepping:  # a reset is not a step: its lost counter stays 0
            dr.lost = np.where(tvis, 0, dr.lost + 1)
        self.visible[sel] = vis
        out = self._obs64 if full else self._obs64[ids]
        self._observe(out, pos, axes, apos, an.heading[sel] * an.speed[sel][..., None], vis, dnorm, v_norm, h_norm,
                      seen, since)
        if full:
            self.obs[...] = out
        else:
            self._obs64[ids] = out
            self.obs[ids] = out
        return tvis, vw

    def _constant_features(self) -> None:
        """Write the features that never change (alpha, range and FOV ratios, is-my-target) into ``obs``."""
        lay, obs = self.layout, self._obs64
        obs[..., lay.index("alpha")] = self.cfg.reward.alpha
        obs[..., lay.index("range")] = self.view_range / self.view_range.max()
        obs[..., lay.index("hfov")] = np.degrees(2 * self.half_hfov) / 180.0
        obs[..., lay.index("vfov")] = np.degrees(2 * self.half_vfov) / 180.0
        blocks = obs[..., lay.animals].reshape(obs.shape[:2] + (self.n_animals, len(ANIMAL_FEATURES)))
        blocks[..., ANIMAL_FEATURES.index("is_target")] = self.target[:, None] == np.arange(self.n_animals)
        obs[..., lay.animals] = blocks.reshape(obs.shape[:2] + (-1,))

    def _observe(self, out, pos, axes, apos, avel, vis, dnorm, v_norm, h_norm, seen, since) -> None:
        """Write the changing features of observation rows ``out`` (n, D, obs) (layout: ``ObsLayout``)."""
        cfg, lay = self.cfg, self.layout
        n, d, a = pos.shape[0], self.n_drones, self.n_animals
        out[..., 0:3] = axes[..., 0, :]
        out[..., 3] = (pos[..., 2] - ground_height(pos[..., :2])) / self._ed["z_max"][:n]  # altitude above ground
        if d > 1:
            rel = pos[:, None, :, :] - pos[:, :, None, :]  # (n, D, D, 3): [i, k] = pos_k - pos_i
            rc = np.einsum("nimj,nikj->nikm", axes, rel)  # (n, D, D, 3) in drone i camera axes
            other = ~np.eye(d, dtype=bool)
            rc = rc[:, other].reshape(n, d, d - 1, 3) / cfg.observation.other_drone_scale
            blk = np.concatenate([rc, _norm(rc)[..., None]], -1)
            out[..., lay.others] = blk.reshape(n, d, -1)
        vcam = np.einsum("ndij,naj->ndai", axes, avel) / cfg.observation.animal_speed_scale
        blk = out[..., lay.animals].reshape(n, d, a, len(ANIMAL_FEATURES))  # a view: the slice is contiguous
        blk[..., 0] = vis
        blk[..., 1] = np.where(vis, dnorm, 1.0)
        blk[..., 2] = np.where(vis, v_norm, 0.0)
        blk[..., 3] = np.where(vis, h_norm, 0.0)
        blk[..., 4:7] = np.where(vis[..., None], vcam, 0.0)
        blk[..., 7:10] = seen
        blk[..., 10] = since

    def _reward_terms(self, vw: View, tvis: np.ndarray, d_total: np.ndarray, reversal: np.ndarray):
        """Every named term (E,), the paper's distance metric (E,), D_bar (E,) and the hard flag (E,)."""
        rc, dr, an = self.cfg.reward, self.drones, self.animals
        di, ti = self._drone_idx, self.target
        tdist = vw.dist[:, di, ti]  # (E, D) to each drone's target
        c = self._ed
        tv_ = vw.v_angle[:, di, ti] / c["half_vfov"]
        th_ = vw.h_angle[:, di, ti] / c["half_hfov"]
        r_dist = reward.distance_reward(tvis, tdist, c["range"])
        d_bar = _mean1(d_total)
        speed_frac = dr.speed / c["v_max"]
        p_speed, p_yaw, p_turn = reward.smoothness(speed_frac, np.abs(dr.theta) / c["theta_max"], reversal, rc)
        da = _norm(dr.pos[:, :, None, :] - an.pos[:, None, :, :])  # (E, D, A)
        n_e, d = self.n_envs, self.n_drones
        zeros = np.zeros(n_e)
        terms = {
            "trade": reward.trade(d_bar, _mean1(r_dist), self.s_r, rc.alpha),
            "align": _mean1(reward.align(tvis, tv_, th_, rc.align_delta)),
            "sep": zeros, "bonus": tvis.all(axis=1).astype(np.float64),
            "speed": _mean1(p_speed), "yaw": _mean1(p_yaw), "turn": _mean1(p_turn),
            "lost": _mean1(dr.lost),
            "state": _mean1(an.response != mv.CALM),
            "prox_drone": zeros,
            "prox_animal": _mean1(np.maximum.reduce(reward.proximity(da, rc.prox_animal_radius, rc.prox_animal_k),
                                                    axis=2)),
        }
        hard = (da < rc.hard_radius).any(axis=(1, 2))
        if d > 1:
            dd = np.linalg.norm(dr.pos[:, :, None, :] - dr.pos[:, None, :, :], axis=-1) + np.eye(d) * 1e9
            terms["prox_drone"] = reward.proximity(dd, rc.prox_drone_radius, rc.prox_drone_k).max(axis=2).mean(axis=1)
            hard = hard | np.any(dd < rc.hard_radius, axis=(1, 2))
            terms["sep"] = self._separation(tvis)
        terms["hard"] = hard.astype(np.float64)
        metric = _mean1(np.where(tvis, 1.0 - tdist / c["range"], 0.0))
        return terms, metric, d_bar, hard

    def _separation(self, tvis: np.ndarray) -> np.ndarray:
        dr, an, d, a = self.drones, self.animals, self.n_drones, self.n_animals
        q = dr.pos[:, :, None, :] - an.pos[:, None, :, :]  # (E, D, A, 3) animal -> drone
        q = q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), 1e-12)
        assigned = self.target[:, None] == np.arange(a)[None, :]  # (D, A)
        watch = tvis[:, :, None] & assigned[None]  # (E, D, A)
        pair = np.triu(np.ones((d, d), bool), 1)
        dxy = np.linalg.norm(dr.pos[:, :, None, :2] - dr.pos[:, None, :, :2], axis=-1)  # (E, D, D)
        valid = (watch[:, :, None, :] & watch[:, None, :, :] & pair[None, :, :, None]
                 & (dxy >= self.cfg.reward.sep_min_xy)[..., None])
        return reward.separation(q, valid)

    def _info(self, terms, rew, metric, d_bar, d_total, d_single, delta, tvis) -> dict:
        return {
            "reward_terms": terms,
            "reward": rew,  # (E,)
            "distance_reward": metric,  # (E,) paper: mean over drones of (1 - d / range) if visible else 0
            "disturbance_penalty": d_bar,  # (E,) paper: mean over animals of D
            "disturbance": d_total,  # (E, A)
            "disturbance_single": d_single,  # (E, A)
            "disturbance_pairwise": delta,  # (E, A, D)
            "response": self.animals.response.copy(),  # (E, A) 0 calm, 1 avoid, 2 flee
            "visible": self.visible.copy(),  # (E, D, A)
            "target_visible": tvis,  # (E, D)
            "step": self.step_count.copy(),
        }

    def _finish(self, info: dict, done: np.ndarray, lost: np.ndarray, hard: np.ndarray, failed: np.ndarray) -> None:
        """Episode records and per-env auto-reset of the finished envs."""
        ids = np.nonzero(done)[0]
        st = self._stats[ids]
        steps = st[:, 3]
        resp = _mean1(self._resp_steps[ids])  # (k, 3) mean over animals of steps in each state
        reason = np.where(failed[ids], 4, np.where(lost[ids], 1, np.where(hard[ids], 2, 3)))
        info["episode"] = {
            "total_reward": st[:, 0] / self.cfg.world.max_steps,
            "distance_reward": st[:, 1] / steps,
            "disturbance_penalty": st[:, 2] / steps,
            "calm": resp[:, 0] / steps, "avoid": resp[:, 1] / steps, "flee": resp[:, 2] / steps,
            "length": steps.astype(np.int64),
            "track_fraction": steps / self.cfg.world.max_steps,
            "reason": reason,
        }
        info["episode_ids"] = ids
        info["final_obs"] = self.obs[ids]  # fancy indexing copies
        info["_final"] = done
        if not self.autoreset:
            return
        self._reset_many(ids)
        self._sense(ids)

    # ------------------------------------------------------------------------------------------
    # State for rendering and tests.

    def drone_quat(self) -> np.ndarray:
        """(E, D, 4) airframe orientation (w, x, y, z): kinematic drones are level and face their camera yaw."""
        return self.flight.quat(self.drones)

    @property
    def camera_frames(self) -> np.ndarray:
        """(E, D, 3, 3) camera frames of the last observation, world frame; rows: the camera's x (view), y and z
        axes (in dynamic fidelity, MuJoCo's camera on the tilting airframe). A read-only view."""
        frames = self._axes.view()
        frames.flags.writeable = False
        return frames

    def gimbal_angle(self) -> np.ndarray:
        """(E, D) gimbal yaw relative to the airframe, rad (0 in kinematic fidelity)."""
        return self.flight.gimbal(self.drones)
