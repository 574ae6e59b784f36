"""The batched simulator: ``n_envs`` independent monitoring episodes stepped at once.

Arrays are shaped ``(n_envs, n_drones, ...)`` for drones and ``(n_envs, n_animals, ...)`` for animals
(E, D, A below). ``Simulator`` is the wiring: a step is a fixed pipeline of pure functions chosen at construction,
each in its own module:

1. drones (``wildsim.task.fleet``, ``wildsim.flight.base``): decode the action in the camera frame, advance the wind,
   fly (the *flight* chosen at construction by ``cfg.fidelity``: ``wildsim.flight.kinematics``, the paper's
   ``x += (v u + wind) dt`` with the altitude clamped, or ``wildsim.flight.dynamics``, a MuJoCo quadrotor under a
   velocity controller), smooth the camera yaw;
2. disturbance of every drone on every animal, saturating aggregation, escape direction
(``wildsim.task.disturbance``);
3. animals: the step of the animal model chosen at construction by ``cfg.movement.behaviour`` (``task.animals``):
   response state, behaviour switch, movement kernel, response layer and move (or the next position of a recorded
   GPS track: ``wildsim.data.replay``);
4. sensing and observation: camera-frame view, field of view and range, MuJoCo line-of-sight rays
   (``sensing.line_of_sight``; K rays per pair and a visible fraction with ``cfg.visibility``, terrain or vegetation),
   memory and the observation vector (``wildsim.sensing.observation``);
5. reward terms (``wildsim.task.reward_terms``; the trade-off weight ``reward.alpha`` fixed or drawn per episode,
   ``self.alpha``), termination (target lost past grace, hard safety, physics failure, and
   with terrain or vegetation a drone touching the ground or a plant: ``wildsim.world.terrain.collided``) and truncation
   (2048 steps);
6. episode statistics (``wildsim.task.episode``) and per-env auto-reset of finished episodes (their final observation
   is kept in ``info``); new episodes start from ``wildsim.task.spawn``. Snapshots: ``wildsim.sim.snapshot``.

Actions are ``(E, D, ACTION_SIZE)`` in [-1, 1] (``wildsim.task.fleet``). Observation layout: ``ObsLayout``.
"""

from __future__ import annotations

import functools

import numpy as np

from wildsim.config import EnvConfig
from wildsim.core import names
from wildsim.core.geometry import yaw_quat
from wildsim.core.rng import StepNoise, episode_seeds
from wildsim.flight import wind
from wildsim.flight.base import DroneState, make_flight
from wildsim.sensing import perception
from wildsim.sensing import pipeline as sensing
from wildsim.sensing.line_of_sight import LineOfSight, View, view
from wildsim.sensing.observation import (
    ANIMAL_FEATURES,
    DRONE_FEATURES,
    OTHER_FEATURES,
    UNSEEN,
    ObsLayout,
    remember,
    write_changing,
    write_constant,
)
from wildsim.sim import snapshot
from wildsim.task import animals, reward
from wildsim.task import disturbance as dist_model
from wildsim.task import movement as mv
from wildsim.task.animals.common import KernelModel
from wildsim.task.episode import TERMINATION_REASONS, EpisodeStats, StepFacts, endings, termination_reason
from wildsim.task.fleet import check_action, deal, decode_action, drone_constants
from wildsim.task.reward_terms import reward_terms
from wildsim.task.spawn import draw_starts, episode_pois, spawn_spec
from wildsim.world import resources, scene, terrain

__all__ = ["ANIMAL_FEATURES", "DRONE_FEATURES", "OTHER_FEATURES", "TERMINATION_REASONS", "DroneState", "ObsLayout",
           "Simulator"]

# Sanity bounds against typing slips (num_envs=10**9 allocated until memory ran out): far above any run here.
ENGINES = ("numpy", "numba")  # the step's engines: the numpy reference and the compiled kernels (docs/speed.md)
MAX_ENVS = 65_536  # envs in one simulator
MAX_PAIRS = 2**22  # envs x drones x animals: the per-step disturbance and visibility arrays have this many rows


def _check_size(cfg: EnvConfig, n_envs: int) -> None:
    if not isinstance(n_envs, int | np.integer) or not 1 <= n_envs <= MAX_ENVS:
        raise ValueError(f"n_envs: must be an integer in 1..{MAX_ENVS:,}, got {n_envs!r}")
    if n_envs * cfg.n_drones * cfg.n_animals > MAX_PAIRS:
        raise ValueError(f"n_envs: {n_envs:,} envs of {cfg.n_drones} drone(s) and {cfg.n_animals} animal(s) are "
                         f"{n_envs * cfg.n_drones * cfg.n_animals:,} drone-animal pairs, more than {MAX_PAIRS:,}; "
                         f"use fewer envs")


class Simulator:
    """Batched simulator of either fidelity (see module docstring).

    Args:
      cfg: a validated ``EnvConfig`` (``wildsim.config.resolve``).
      n_envs: number of independent episodes stepped together.
      seed: env ``e`` is seeded with ``seed + e`` (None: fresh entropy).
      autoreset: reset finished envs inside ``step`` (their last observation goes to
        ``info["final_obs"]``); False leaves them finished until ``reset(ids=...)``.
      engine: ``"numpy"`` (the reference) or ``"numba"``: the disturbance, the kernel animal models' response and
        move, the view and, in a world where no ray can hit a geom, the line of sight as compiled kernels
        (``wildsim.task.compiled``, ``wildsim.sensing.compiled``) with the numpy path's results (docs/speed.md).
    """

    def __init__(self, cfg: EnvConfig, n_envs: int = 1, seed: int | None = None, autoreset: bool = True,
                 engine: str = "numpy"):
        cfg = cfg.validate()
        _check_size(cfg, n_envs)
        if engine not in ENGINES:
            raise ValueError(f"engine: must be one of {', '.join(ENGINES)}, got {engine!r}")
        self.engine = engine
        self.cfg = cfg
        self.n_envs, self.n_drones, self.n_animals = n_envs, cfg.n_drones, cfg.n_animals
        self.autoreset = autoreset
        e, d, a = n_envs, self.n_drones, self.n_animals
        self.random_team = cfg.team_assignment == "random"
        self.team = np.tile(np.arange(d), (e, 1))  # (E, D) which of cfg.drones each drone is this episode
        self.consts = c = drone_constants(cfg, e)  # per-drone constants, (D,) and at full shape
        self.half_hfov, self.half_vfov, self.view_range = c.half_hfov, c.half_vfov, c.view_range
        self.z_max, self.spawn_min, self.spawn_max = c.z_max, c.spawn_min, c.spawn_max
        # disturbance multipliers, (D,), or per env (E, 1, D) for random teams
        self.multiplier = np.tile(c.multiplier, (e, 1, 1)) if self.random_team else c.multiplier
        self.target = np.arange(d) % a  # round-robin assignment a*_d = d mod N_a
        self._drone_idx = np.arange(d)
        self.reward_cfg = cfg.reward.for_fleet(d)  # the reward this fleet is scored by (RewardConfig.for_fleet)
        # reward.alpha: one number for every episode (the paper's), or drawn per episode (``alpha_draw``); each
        # episode's alpha and trade-off normaliser s_r (the mean over the fleet's drones) are per-env arrays.
        self.alpha_draw = cfg.reward.alpha_draw
        self.drawn_alpha = not self.alpha_draw.fixed
        alpha = self.alpha_draw.values[0]  # the fixed value (a drawn one replaces it at every reset)
        self.alpha = np.full(e, alpha)  # (E,)
        self.s_r = np.full(e, float(np.mean(reward.normaliser(c.view_range, alpha, cfg.disturbance.s_xy,
                                                              cfg.disturbance.s_z))))  # (E,)
        self.layout = ObsLayout(d, a)
        self.obs_size = self.layout.size
        self.max_steps = cfg.world.max_steps  # truncation (the learners' contract, wildsim.interfaces.contract)
        # The ground and vegetation (one per config: every env and episode shares them, as they share the model).
        self.ground = terrain.ground_of(cfg.terrain)
        self.vegetation = terrain.vegetation_of(cfg.terrain, cfg.vegetation)
        # The scene (mocap drones and animals): line of sight and rendering, in both fidelities.
        self.model, self.ids = scene.compile_scene([t.vfov_deg for t in cfg.drones], [cfg.animal_kind] * a,
                                                   occluders=cfg.occluders,
                                                   quadrotor_xml=scene.quadrotor_file(cfg.dynamics),
                                                   ground=self.ground, vegetation=self.vegetation)
        self.pitch = self.ids.camera_pitch
        # Drones hitting the ground or vegetation end their episode (``collision``); off on the paper's bare plane.
        self.collides = self.ground.enabled or self.vegetation.n > 0
        self.drone_radius = scene.drone_radius(self.model, self.ids)
        self.flight = make_flight(cfg, e, self.pitch, c.ed.z_min, c.ed.z_max, c.ed.yaw_rate)
        # How an episode ends, chosen once: physics failure, collision (only with terrain or vegetation), lost
        # target, hard safety violation (only where the reward terminates on it), in that priority.
        self.endings = endings(self.reward_cfg.lost_grace, self.reward_cfg.terminate_on_hard,
                               self._collided if self.collides else None)
        self.spawn = spawn_spec(cfg, c, self.target, self.pitch, self.ground, self.vegetation, self.drone_radius)
        # Partial visibility: K rays per pair to the body points (visible fraction); off: the paper's one ray to the
        # animal's ground point (0/1).
        vis = cfg.visibility
        self.partial = cfg.line_of_sight and (vis.points > 1 or self.collides)
        site = self.ids.animal_silhouette_site[0]
        self.silhouette = (float(self.model.site_pos[site][2]), float(self.model.site_size[site][0]))  # m, m
        self.los = (LineOfSight(self.model, e, self.ids.drone_body, self.ids.drone_mocap, self.ids.animal_body,
                                self.ids.animal_mocap, cfg.n_threads, points=vis.points if self.partial else 1,
                                ground=self.ground, vegetation=self.vegetation)
                    if cfg.line_of_sight else None)
        self.perception = cfg.perception if cfg.perception.enabled else None  # None: the paper's camera
        detector = None
        if self.perception is not None:
            size = cfg.perception.size_m
            detector = sensing.Detector(self.perception, np.array([
                size if size is not None else perception.body_length(self.model, int(b), names.GROUP_ANIMAL)
                for b in self.ids.animal_body]))  # (A,) m
        # What a drone sees, chosen once: field of view and range, then the line of sight, then the detector.
        self.sensing = sensing.stages(self.los, self.partial, self.silhouette, vis.min_fraction, detector)
        self.animal_model = model = animals.get(cfg.movement.behaviour)
        self.animal_params = model.setup(cfg, e)  # the model's constants and per-env arrays
        self.uses_resource_map = model.uses_map or model.uses_pois
        self.n_pois = cfg.resources.max_pois if model.uses_pois else 0
        # Uniforms per step: the animal model's slots, then the wind's.
        slots = dict(model.slots(a))
        if wind.DRAWS[cfg.wind.kind]:
            slots["wind"] = wind.DRAWS[cfg.wind.kind]
        self.noise = StepNoise(slots)
        # The stages the engine compiles, chosen once (the numpy functions are the reference).
        self._of_fleet, self._view, self._animal_step = dist_model.of_fleet, view, model.step
        self._reward_terms, self._decode_action = reward_terms, decode_action
        self._fly = self.flight.move
        self._remember, self._write_changing = remember, write_changing
        if engine == "numba":
            self._compile_stages(model)
        self._all = np.arange(e)
        self._allocate(seed)
        self.reset(seed=seed)

    def _compile_stages(self, model) -> None:
        """The compiled engine's stages in place of their numpy references (imported here: numba loads only for
        it)."""
        from wildsim.core import rng_compiled
        from wildsim.flight import compiled as flight_compiled
        from wildsim.flight.kinematics import KinematicFlight
        from wildsim.sensing import compiled as sensing_compiled
        from wildsim.task import compiled as task_compiled

        self.noise = rng_compiled.StepNoise(self.noise.layout)
        if isinstance(self.flight, KinematicFlight) and not self.flight.ground.enabled:
            self._fly = functools.partial(flight_compiled.move, self.flight)

        self._of_fleet, self._view = task_compiled.of_fleet, sensing_compiled.view
        self._decode_action = task_compiled.decode_action
        self._remember, self._write_changing = sensing_compiled.remember, sensing_compiled.write_changing
        if self.n_drones == 1 and self.n_animals == 1:
            self._reward_terms = task_compiled.single_reward_terms
        if isinstance(model, KernelModel):  # the built-in models; any other model steps as it is
            self._animal_step = functools.partial(model.step, stages=(task_compiled.respond, task_compiled.move))
        if self.los is not None and isinstance(self.sensing[0], sensing.OneRay) and sensing_compiled.hits_nothing(
                self.los, self.model.geom_group):
            self.sensing = (sensing_compiled.FlatRay(),) + self.sensing[1:]

    def _allocate(self, seed: int | None) -> None:
        """The per-env state arrays."""
        e, d, a = self.n_envs, self.n_drones, self.n_animals
        self.gens = [np.random.default_rng(None if seed is None else seed + i) for i in range(e)]
        self.keys = np.zeros(e, np.uint64)
        self.step_count = np.zeros(e, np.int64)
        self.tables = np.zeros((e, resources.TABLE_SIZE), np.int64)
        self.pois = np.full((e, max(self.n_pois, 1), 2), np.nan)[:, : self.n_pois]
        self.wind = np.zeros((e, 3))
        self.wind_base = np.zeros((e, 3))
        self.drones = DroneState.zeros(e, d, a)
        self.animals = mv.AnimalState.empty(e, a, self.n_pois)
        self.obs = np.zeros((e, d, self.obs_size), np.float32)
        self._obs64 = np.zeros((e, d, self.obs_size))  # assembled in float64, cast to ``obs`` once per pass
        c = self.consts
        write_constant(self._obs64, self.layout, self.alpha, c.view_range, c.half_hfov, c.half_vfov, self.target)
        self.visible = np.zeros((e, d, a), bool)  # the camera sees the animal (the truth of metrics and reward)
        self.visible_fraction = np.zeros((e, d, a))  # (E, D, A) in [0, 1] (the paper's: ``visible`` as 0/1)
        self._drone_ground = None  # (E, D) m, the ground under the drones at the last full sensing (terrain on)
        self.detected = np.zeros((e, d, a), bool)  # perception: the detector found it (what the observation says)
        self.detection_p = np.zeros((e, d, a))  # perception: this step's detection probability
        self._axes = np.zeros((e, d, 3, 3))  # camera frames of the last observation (sensing)
        self._cmd_axes = np.zeros((e, d, 3, 3))  # the frames the next action's direction is read in
        self.episodes = EpisodeStats(e, a, self.cfg.world.max_steps, self.target, [t.name for t in self.cfg.drones],
                                     self.team)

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

    def _reset_many(self, ids: np.ndarray) -> None:
        """New episodes in envs ``ids``: per-env draws, then one vectorised write of the start state."""
        cfg = self.cfg
        keys = np.empty(len(ids), np.uint64)
        for j, i in enumerate(ids):
            keys[j], map_seed = episode_seeds(self.gens[i])
            if self.uses_resource_map:
                self.tables[i] = resources.simplex_tables([map_seed])[0]
        given = self.animal_model.reset(self.animal_params, self.animals, ids, self.gens)  # behaviour state
        team = None
        if self.random_team:
            team = self._deal(ids)
        start = draw_starts(self.spawn, self.gens, ids, given, team)
        if self.n_pois:
            self.pois[ids] = episode_pois(self.tables[ids], cfg, self.n_pois)
        self.keys[ids] = keys
        self.step_count[ids] = 0
        an = self.animals
        an.pos[ids], an.heading[ids], an.speed[ids] = start.apos, start.aheading, start.aspeed
        an.response[ids] = mv.CALM
        dr = self.drones
        dr.pos[ids], dr.yaw[ids], dr.speed[ids] = start.dpos, start.yaw, start.dspeed
        dr.u[ids], dr.vel[ids], dr.theta[ids], dr.lost[ids] = 0.0, 0.0, 0.0, 0
        dr.seen[ids] = np.array(UNSEEN)
        dr.since[ids] = 1.0
        if cfg.wind.kind != "none":
            base = wind.base(cfg.wind, start.wind_dir)
            self.wind_base[ids] = base
            self.wind[ids] = base
        self.flight.reset(ids, start.dpos, start.yaw)
        self.episodes.reset(ids)
        if self.drawn_alpha:  # drawn last: every other draw of the episode is the one a fixed alpha gives
            self._draw_alpha(ids)

    def _draw_alpha(self, ids: np.ndarray) -> None:
        """Envs ``ids``' episodes draw their ``reward.alpha``, each from its own generator; their normaliser s_r and
        the observation's alpha follow."""
        cfg, c = self.cfg, self.consts
        alpha = reward.draw_alpha(self.alpha_draw, [self.gens[i] for i in ids])  # (n,)
        self.alpha[ids] = alpha
        self.s_r[ids] = reward.normaliser(c.view_range[None, :], alpha[:, None], cfg.disturbance.s_xy,
                                          cfg.disturbance.s_z).mean(axis=1)
        self._obs64[ids, :, self.layout.index("alpha")] = alpha[:, None]

    def _deal(self, ids: np.ndarray) -> np.ndarray:
        """Random teams: deal the config's drone types to the drones of envs ``ids`` afresh, each env from its own
        generator; their constants, multipliers and constant observation features follow. Returns the deal."""
        team = np.stack([self.gens[i].permutation(self.n_drones) for i in ids])
        self.team[ids] = team
        c = self.consts
        deal(c, ids, team)
        self.multiplier[ids, 0] = c.multiplier[team]
        out = self._obs64[ids]
        write_constant(out, self.layout, self.alpha[ids], c.ed.range[ids], c.ed.half_hfov[ids],
                       c.ed.half_vfov[ids], self.target)
        self._obs64[ids] = out
        return team

    @property
    def drone_types(self) -> np.ndarray:
        """(E, D) the type name of each drone this episode (``cfg.drones``, dealt afresh for random teams)."""
        return np.array([t.name for t in self.cfg.drones])[self.team]

    # ------------------------------------------------------------------------------------------
    # State snapshots (for resumable training).

    def _state_arrays(self) -> dict[str, np.ndarray]:
        """The per-env arrays a snapshot holds, by snapshot key (the live buffers: restored in place)."""
        return {"keys": self.keys, "step_count": self.step_count, "tables": self.tables, "pois": self.pois,
                "wind": self.wind, "wind_base": self.wind_base, "obs": self.obs, "_obs64": self._obs64,
                "visible": self.visible, "_axes": self._axes, "_cmd_axes": self._cmd_axes,
                "_stats": self.episodes.sums, "_resp_steps": self.episodes.response_steps, "team": self.team,
                "_fleet_stats": self.episodes.fleet, "_visible_stats": self.episodes.visible,
                "_detection_stats": self.episodes.detections, "alpha": self.alpha, "s_r": self.s_r}

    def get_state(self) -> dict:
        """A copy of every per-env state (generators, drones, animals, episode statistics, observation):
        ``set_state`` on a simulator of the same config and size continues exactly from here."""
        return snapshot.capture(self._state_arrays(), self.gens, self.drones, self.animals, self.flight.get_state(),
                                self.animal_model.state_arrays(self.animal_params))

    def set_state(self, state: dict) -> None:
        """Restore a ``get_state`` snapshot; a clear error if it comes from another config or size."""
        arrays, model_arrays = self._state_arrays(), self.animal_model.state_arrays(self.animal_params)
        state = snapshot.check(state, self.n_envs, arrays, model_arrays)
        snapshot.restore(state, arrays, self.gens, self.drones, self.animals, model_arrays)
        if self.random_team:  # the dealt types' constants (the observation's part is in ``_obs64``)
            deal(self.consts, self._all, self.team)
            self.multiplier[:, 0] = self.consts.multiplier[self.team]
        self.flight.set_state(state.get("flight", {}))

    # ------------------------------------------------------------------------------------------
    # Step.

    def check_action(self, action: np.ndarray) -> np.ndarray:
        """(E, D, ACTION_SIZE) float64 clipped to [-1, 1]; a clear error for a wrong shape or NaN/inf."""
        return check_action(action, self.n_envs, self.n_drones)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Advance every env by one step.

        Returns:
          obs (E, D, obs) float32 (reset observation where an episode ended), reward (E,) team reward,
          terminated (E,), truncated (E,), info (dict of arrays, see ``_info``). ``obs`` is the
          simulator's own buffer, rewritten by the next ``step`` or ``reset``: copy it to keep it.
        """
        act = check_action(action, self.n_envs, self.n_drones)  # (E, D, ACTION_SIZE)
        cfg = self.cfg
        dr, an = self.drones, self.animals
        noise = self.noise.draw(self.keys, self.step_count)

        # 1. Drones: camera-frame direction -> world, speed mapping, wind, flight (with yaw smoothing).
        u, speed, theta = self._decode_action(act, self._cmd_axes, self.consts.ed)
        if "wind" in noise:
            self.wind = wind.advance(cfg.wind, self.wind, self.wind_base, noise["wind"], cfg.world.dt)
        reversal = np.maximum(0.0, -np.einsum("...i,...i->...", u, dr.u))  # (E, D)
        flags = self._fly(dr, u, speed, theta, self.wind)
        dr.u, dr.speed, dr.theta = u, speed, theta

        # 2. Disturbance of every drone on every animal.
        delta, d_total, escape, d_single = self._of_fleet(dr.pos, dr.vel, an.pos, an.heading,
                                                            self.flight.still_speed, cfg.disturbance,
                                                            self.multiplier)

        # 3. Animals.
        world = animals.Surroundings(noise, d_total, d_single, escape, self.tables, self.pois, self.step_count,
                                     self.ground)
        self._animal_step(self.animal_params, an, world)
        if cfg.world.bounds is not None:
            mv.reflect(an, cfg.world.bounds, self.ground)

        # 4. Sensing.
        self.step_count += 1
        tv, vw = self._sense(self._all, stepping=True)

        # 5. Reward and termination.
        rc = self.reward_cfg
        tfrac = self.visible_fraction[:, self._drone_idx, self.target]  # (E, D) each drone's target's fraction
        terms, metric, d_bar, hard = self._reward_terms(vw, tv, d_total, reversal, dr, an, self.target,
                                                        self.consts.ed, self.s_r, rc,
                                                        tfrac if cfg.visibility.score == "fraction" else None,
                                                        self.alpha)
        rew = reward.total(terms, rc)
        facts = StepFacts(dr.lost, hard, flags, dr.pos)
        ended = [(e.reason, e.test(facts)) for e in self.endings]
        terminated = np.logical_or.reduce([mask for _, mask in ended])
        truncated = (self.step_count >= cfg.world.max_steps) & ~terminated
        tdet = None if self.perception is None else (self.detected[:, self._drone_idx, self.target], tv)
        self.episodes.add(rew, metric, d_bar, an.response, vw.dist, dr.pos, an.pos,
                          tfrac if self.partial else None, tdet)
        info = self._info(terms, rew, metric, d_bar, d_total, d_single, delta, tv)
        info.update(flags)
        done = terminated | truncated
        if done.any():
            self._finish(info, done, ended)
        return self.obs, rew, terminated, truncated, info

    def _collided(self, pos: np.ndarray) -> np.ndarray:
        """(E, D) drones at ``pos`` touching the ground or a plant (the ground under them from this step's
        sensing)."""
        return terrain.collided(pos, self.ground, self.vegetation, self.drone_radius, self._drone_ground)

    def _sense(self, ids: np.ndarray, stepping: bool = False) -> tuple[np.ndarray, View]:
        """Visibility, memory and observations of envs ``ids``; returns (n, D) target-visible and the view.

        ``stepping``: called from ``step`` (a reset is not a step: it does not count towards ``lost``).
        """
        dr, an = self.drones, self.animals
        full = ids is self._all
        sel = slice(None) if full else ids
        pos, apos = dr.pos[sel], an.pos[sel]  # (n, D, 3), (n, A, 3) world frame, m
        axes, cmd_axes = self.flight.frames(None if full else ids, dr)  # (n, D, 3, 3) each
        self._axes[sel] = axes
        self._cmd_axes[sel] = cmd_axes
        n = pos.shape[0]
        c = self.consts.eda
        hh, hv, rr = c.half_hfov[:n], c.half_vfov[:n], c.range[:n]  # (n, D, A)
        avel = an.heading[sel] * an.speed[sel][..., None]  # (n, A, 3) animal velocities, world frame, m/s
        s = sensing.sense(sensing.Sight(ids, pos, dr.vel[sel], apos, avel, hh, hv, self.keys[sel],
                                        self.step_count[sel], self._view(pos, axes, apos, hh, hv, rr)), self.sensing)
        vw, vis, frac, seen_vw, seen_vis = s.view, s.visible, s.fraction, s.seen_view, s.seen
        if s.p is not None:  # the detector's
            self.detected[sel], self.detection_p[sel] = seen_vis, s.p
        dnorm, v_norm, h_norm, seen, since = self._remember(seen_vw, seen_vis, hh, hv, rr, dr.seen[sel],
                                                            dr.since[sel], self.cfg.observation.memory_steps)
        tvis = vis[:, self._drone_idx, self.target]  # (n, D) does each drone see its own target
        if full:
            dr.seen, dr.since = seen, since
        else:
            dr.seen[ids], dr.since[ids] = seen, since
        if stepping:  # a reset is not a step: its lost counter stays 0
            dr.lost = np.where(tvis, 0, dr.lost + 1)
        self.visible[sel] = vis
        self.visible_fraction[sel] = vis if frac is None else frac
        gz = self.ground.height(pos[..., :2]) if self.ground.enabled else None  # (n, D) m under the drones
        if full:
            self._drone_ground = gz  # the step's collision test reads it
        out = self._obs64 if full else self._obs64[ids]
        obs_frac = frac if frac is None or self.perception is None else np.where(seen_vis, frac, 0.0)
        self._write_changing(out, self.layout, pos, axes, avel, seen_vis, dnorm, v_norm, h_norm, seen, since,
                             self.consts.ed.z_max[:n], self.cfg.observation, gz, obs_frac)
        if full:
            self.obs[...] = out
        else:
            self._obs64[ids] = out
            self.obs[ids] = out
        return tvis, vw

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
            "visible_fraction": self.visible_fraction.copy(),  # (E, D, A) in [0, 1] (``cfg.visibility``)
            "target_visible": tvis,  # (E, D)
            "step": self.step_count.copy(),
        }

    def _finish(self, info: dict, done: np.ndarray, ended: list[tuple[str, np.ndarray]]) -> None:
        """Episode records and per-env auto-reset of the finished envs (``ended``: each ending's (E,) mask)."""
        ids = np.nonzero(done)[0]
        reason = termination_reason([(r, mask[ids]) for r, mask in ended])
        info["episode"] = self.episodes.records(ids, reason)
        if self.drawn_alpha:  # the episode's own trade-off weight (a fixed one is the config's)
            info["episode"]["alpha"] = self.alpha[ids].copy()
        info["episode_ids"] = ids
        info["final_obs"] = self.obs[ids]  # fancy indexing copies
        info["_final"] = done
        info["final_pose"] = self.poses(ids)  # the finished envs as drawn, before the reset below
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

    def poses(self, ids: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """How the scene stands in envs ``ids`` (all by default), copied: what ``wildsim.view.render.write_state``
        poses a scene with. ``drone_pos`` (n, D, 3) world frame, m; ``drone_quat`` (n, D, 4) airframe attitude
        (w, x, y, z); ``gimbal`` (n, D) rad; ``animal_pos`` (n, A, 3) m; ``animal_quat`` (n, A, 4), each animal
        facing its heading; ``vfov_deg`` (n, D) each camera's vertical field of view this episode; ``response``
        (n, A) 0 calm / 1 avoid / 2 flee."""
        ids = self._all if ids is None else np.asarray(ids, dtype=np.int64)
        heading = self.animals.heading[ids]
        return {"drone_pos": self.drones.pos[ids], "drone_quat": self.drone_quat()[ids],
                "gimbal": np.asarray(self.gimbal_angle())[ids],
                "animal_pos": self.animals.pos[ids],
                "animal_quat": yaw_quat(np.arctan2(heading[..., 1], heading[..., 0])),
                "vfov_deg": np.degrees(2.0 * self.consts.ed.half_vfov[ids]),
                "response": np.asarray(self.animals.response[ids]).astype(np.int64)}
