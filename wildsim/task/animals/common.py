"""What the kernel models (CRW, EE, POI, LPOI) share: their parameters, noise, response and move.

A kernel model's step: the response state follows from the disturbance; unless fleeing (which freezes the
behaviour timers), the model's behaviour switch updates its state and gives a bias direction; the kernel of the
current behaviour state proposes a heading and speed; the response layer blends in (avoid) or substitutes (flee)
the escape direction; the animal moves and stays on the ground. The math is in ``wildsim.task.movement``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from wildsim.core.rng import normal_from_uniform
from wildsim.task import movement as mv
from wildsim.task.animals.base import Surroundings
from wildsim.world import resources

if TYPE_CHECKING:
    from wildsim.config import EnvConfig, Kernel, ResourceConfig, ResponseConfig


@dataclass(frozen=True)
class KernelParams:
    """Constants of a kernel model, read from the config once."""

    kernels: np.ndarray  # (2, 6) kernel rows (``movement.kernel_row``) for [explore, exploit]
    dwell: int  # exploit steps (EE: after the last encounter; POI / LPOI: at a POI)
    poi: mv.PoiParams  # POI / LPOI behaviour switch
    initial_value: float  # LPOI preference of every POI at an episode start
    dt: float  # s, step
    speed_max: float  # m/s, kernel speed clamp
    response: ResponseConfig
    resources: ResourceConfig
    encounter_p: float | None = None  # per-step encounter probability at a fixed rate; None: the resource map


def respond(state: mv.AnimalState, rc: ResponseConfig, world: Surroundings) -> None:
    """The response state (calm / avoid / flee) from the step's disturbance, in place."""
    state.response = mv.response_state(world.disturbance, world.disturbance_single, rc.tau_avoid, rc.tau_flee,
                                       rc.avoid_on_max_single)


def kernel_noise(noise: dict, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Standard normals of the kernel from the ``turn`` and ``speed`` slots: (E, A, 2) turning, (E, A) speed."""
    t = noise["turn"].reshape(shape + (2,))
    rad = np.sqrt(-2.0 * np.log(t[..., 0]))
    turn = np.stack([rad * np.cos(2 * np.pi * t[..., 1]), rad * np.sin(2 * np.pi * t[..., 1])], -1)
    s = noise["speed"].reshape(shape + (2,))
    return turn, normal_from_uniform(s[..., 0], s[..., 1])


def move(state: mv.AnimalState, p: KernelParams, world: Surroundings, bias_dir: np.ndarray, rows: np.ndarray
         ) -> None:
    """Kernel, response layer and move, in place; ``rows`` (E, A, 6) or one (6,) row, ``bias_dir`` (E, A, 2)."""
    turn, speed_noise = kernel_noise(world.noise, state.speed.shape)
    heading, speed = mv.kernel_step(state.heading, state.speed, rows, bias_dir, turn, speed_noise, p.speed_max)
    rc = p.response
    heading, speed, direction = mv.apply_response(heading, speed, state.response, world.escape, rc.eta,
                                                  rc.renormalise_avoid, rc.flee_speed)
    state.pos = state.pos + (speed * p.dt)[..., None] * direction  # (E, A, 3) world frame, m
    state.pos[..., 2] = world.ground.height(state.pos[..., :2])
    state.heading, state.speed = heading, speed


class KernelModel:
    """Base of the kernel models: a subclass names its kernels, dwell, per-animal slots and behaviour switch."""

    synthetic = True
    uses_map = False
    uses_pois = False
    two_state = True  # False: one kernel (its parameters are one row for every animal)
    switch_slots: tuple[str, ...] = ()  # per-animal uniforms of the behaviour switch, in draw order
    learns_values = False  # POI choice epsilon-greedy on learned values (LPOI) rather than uniform

    def kernels(self, cfg: EnvConfig) -> tuple[Kernel, Kernel]:
        """The [explore, exploit] kernels of this model in ``cfg``."""
        raise NotImplementedError

    def dwell_s(self, cfg: EnvConfig) -> float:
        return 0.0

    def behaviour(self, p: KernelParams, state: mv.AnimalState, world: Surroundings, encounter: np.ndarray,
                  frozen: np.ndarray) -> np.ndarray:
        """Behaviour switch in place; returns the (E, A, 2) bias direction. Default: none (one state)."""
        return np.zeros(state.pos.shape[:2] + (2,))

    def validate(self, cfg: EnvConfig) -> None:
        """The kernels and timers are validated with ``MovementConfig``."""

    def setup(self, cfg: EnvConfig, n_envs: int) -> KernelParams:
        m = cfg.movement
        dwell = int(round(self.dwell_s(cfg) / cfg.world.dt))
        poi = mv.PoiParams(dwell, m.arrive_m, m.n_nearest, self.learns_values, m.lpoi_epsilon, m.lpoi_lr)
        rate = m.encounter_rate
        return KernelParams(mv.kernel_table(*self.kernels(cfg)), dwell, poi, m.lpoi_initial_value, cfg.world.dt,
                            cfg.world.animal_speed_max, cfg.response, cfg.resources,
                            None if rate is None else 1.0 - np.exp(-rate * cfg.world.dt))

    def slots(self, n_animals: int) -> dict[str, int]:
        return {"turn": 2 * n_animals, "speed": 2 * n_animals} | {k: n_animals for k in self.switch_slots}

    def reset(self, p: KernelParams, state: mv.AnimalState, ids: np.ndarray, gens: list) -> None:
        """Every animal starts exploring, without a target; the simulator draws the start."""
        state.mode[ids], state.timer[ids], state.target[ids], state.last_target[ids] = mv.EXPLORE, 0, -1, -1
        state.value[ids], state.gain[ids] = p.initial_value, 0.0

    def state_arrays(self, p: KernelParams) -> dict[str, np.ndarray]:
        return {}

    def step(self, p: KernelParams, state: mv.AnimalState, world: Surroundings, stages: tuple = (respond, move)
             ) -> None:
        """One step in place. ``stages``: the (respond, move) functions, this module's or the compiled engine's
        (``wildsim.task.compiled``)."""
        respond_, move_ = stages
        respond_(state, p.response, world)
        frozen = state.response == mv.FLEE
        encounter = np.zeros(state.speed.shape, bool)
        if self.uses_map and p.encounter_p is not None:  # Poisson encounters at a fixed rate (fitted presets)
            encounter = world.noise["encounter"] < p.encounter_p
        elif self.uses_map:
            r = p.resources
            prob = resources.encounter_probability(state.pos[..., :2], world.tables, r.wavelength, r.octave2_weight,
                                                   r.scale, r.offset)
            encounter = world.noise["encounter"] < prob
        bias_dir = self.behaviour(p, state, world, encounter, frozen)
        rows = p.kernels[state.mode] if self.two_state else p.kernels[0]  # (E, A, 6), or one (6,) row
        move_(state, p, world, bias_dir, rows)
