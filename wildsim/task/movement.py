"""Animal movement: the CRW kernel, the EE / POI / LPOI behaviour switches and the response layer.

Animals move in the horizontal plane, on the ground (``wildsim.world.terrain.ground_height``). All functions are
pure and batched over ``(n_envs, n_animals)``; the random numbers come in as arrays (see ``wildsim.core.rng``), so
the same inputs give the same outputs.

Per step, in order: the response state follows from the disturbance; unless fleeing (which freezes
the behaviour timers), the behaviour state updates (encounters, POI arrival, dwell); the kernel of
the current behaviour state proposes a heading and speed; the response layer blends in (avoid) or
substitutes (flee) the escape direction; the animal moves. The models that put these together, one module each,
are in ``wildsim.task.animals``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from wildsim.world.terrain import FLAT, Ground

if TYPE_CHECKING:  # annotations only
    from wildsim.config import Kernel

CALM, AVOID, FLEE = 0, 1, 2
RESPONSE_NAMES = ("calm", "avoid", "flee")
EXPLORE, EXPLOIT = 0, 1

# Column order of a kernel table row.
K_PERSIST, K_TURN, K_TARGET, K_SIGMA, K_SMOOTH, K_BIAS = range(6)


def kernel_row(k: Kernel) -> np.ndarray:
    """(6,) the kernel's parameters in table column order (``K_PERSIST`` ... ``K_BIAS``)."""
    return np.array([k.persistence, k.turn_sigma, k.target_speed, k.speed_sigma, k.smooth, k.bias])


def kernel_table(explore: Kernel, exploit: Kernel) -> np.ndarray:
    """(2, 6) kernel rows for [explore, exploit] (a one-state model passes its kernel twice)."""
    return np.stack([kernel_row(explore), kernel_row(exploit)])


@dataclass
class AnimalState:
    """Arrays of every animal of every env (mutable container; functions return new arrays)."""

    pos: np.ndarray  # (E, A, 3) m, world frame, z on the ground
    heading: np.ndarray  # (E, A, 3) unit, horizontal
    speed: np.ndarray  # (E, A) m/s
    mode: np.ndarray  # (E, A) int8, EXPLORE | EXPLOIT
    timer: np.ndarray  # (E, A) int32, exploit steps left
    target: np.ndarray  # (E, A) int32, POI index or -1
    last_target: np.ndarray  # (E, A) int32, POI just left or -1
    value: np.ndarray  # (E, A, P) LPOI preference per POI
    gain: np.ndarray  # (E, A) LPOI: encounters minus disturbance during the current visit
    response: np.ndarray  # (E, A) int8, CALM | AVOID | FLEE

    @staticmethod
    def empty(n_envs: int, n_animals: int, n_pois: int) -> AnimalState:
        e, a = n_envs, n_animals
        return AnimalState(
            pos=np.zeros((e, a, 3)), heading=np.tile(np.array([1.0, 0.0, 0.0]), (e, a, 1)),
            speed=np.zeros((e, a)), mode=np.zeros((e, a), np.int8), timer=np.zeros((e, a), np.int32),
            target=np.full((e, a), -1, np.int32), last_target=np.full((e, a), -1, np.int32),
            value=np.zeros((e, a, max(n_pois, 1))), gain=np.zeros((e, a)),
            response=np.zeros((e, a), np.int8))


def response_state(total: np.ndarray, single: np.ndarray, tau_avoid: float, tau_flee: float,
                   on_max_single: bool) -> np.ndarray:
    """CALM / AVOID / FLEE from the aggregated (and, for fleets, the largest single) disturbance."""
    level = np.maximum(total, single) if on_max_single else total
    return np.where(total > tau_flee, FLEE, np.where(level > tau_avoid, AVOID, CALM)).astype(np.int8)


def kernel_step(heading: np.ndarray, speed: np.ndarray, params: np.ndarray, bias_dir: np.ndarray,
                turn_noise: np.ndarray, speed_noise: np.ndarray, speed_max: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """One CRW step: the new unit heading and speed.

    Args:
      heading: (E, A, 3) unit, horizontal. speed: (E, A) m/s.
      params: (E, A, 6) kernel rows (persistence, turn_sigma, target_speed, speed_sigma, smooth, bias), or one
        (6,) row for every animal.
      bias_dir: (E, A, 2) unit direction to the bias target, or zero.
      turn_noise: (E, A, 2) standard normals. speed_noise: (E, A) standard normals.

    Returns:
      heading (E, A, 3) unit horizontal, speed (E, A) in [0, speed_max].
    """
    d = (params[..., K_PERSIST, None] * heading[..., :2] + params[..., K_TURN, None] * turn_noise
         + params[..., K_BIAS, None] * bias_dir)
    n = np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2)
    ok = n > 1e-12
    new = np.zeros_like(heading)
    new[..., :2] = np.where(ok[..., None], d / np.where(ok, n, 1.0)[..., None], heading[..., :2])
    sm = params[..., K_SMOOTH]
    s = (1.0 - sm) * speed + sm * params[..., K_TARGET] + params[..., K_SIGMA] * speed_noise
    return new, np.clip(s, 0.0, speed_max)


def apply_response(heading: np.ndarray, speed: np.ndarray, response: np.ndarray, escape: np.ndarray,
                   eta: float, renormalise: bool, flee_speed: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Blend (avoid) or replace (flee) the nominal heading with the horizontal escape direction.

    Returns:
      heading (E, A, 3) unit, speed (E, A), and the displacement direction (E, A, 3): equal to the
      heading except while avoiding without renormalisation, where its length is below 1.
    """
    if not response.any():  # every animal calm (the common case): nothing to blend
        return heading, speed, heading
    exy = escape[..., :2]
    n = np.sqrt(exy[..., 0] ** 2 + exy[..., 1] ** 2)
    ok = n > 1e-12
    esc = np.zeros_like(heading)
    esc[..., :2] = np.where(ok[..., None], exy / np.where(ok, n, 1.0)[..., None], heading[..., :2])
    blend = (1.0 - eta) * heading + eta * esc
    bn = np.linalg.norm(blend, axis=-1, keepdims=True)
    blend_unit = np.where(bn > 1e-12, blend / np.maximum(bn, 1e-12), heading)
    avoid = (response == AVOID)[..., None]
    flee = (response == FLEE)[..., None]
    new_heading = np.where(flee, esc, np.where(avoid, blend_unit, heading))
    move = np.where(avoid, blend if not renormalise else blend_unit, new_heading)
    new_speed = np.where(response == FLEE, flee_speed, speed)
    return new_heading, new_speed, move


def nearest_candidates(pos: np.ndarray, pois: np.ndarray, exclude: np.ndarray, k: int) -> np.ndarray:
    """Indices of the k nearest valid POIs (NaN rows invalid, ``exclude`` skipped), -1 padded.

    Args:
      pos: (E, A, 3). pois: (E, P, 2) with NaN padding. exclude: (E, A) POI index or -1.

    Returns:
      (E, A, k) int.
    """
    d2 = np.sum((pos[:, :, None, :2] - pois[:, None, :, :]) ** 2, axis=-1)  # (E, A, P)
    d2 = np.where(np.isnan(d2), np.inf, d2)
    p_idx = np.arange(pois.shape[1])
    d2 = np.where(p_idx[None, None, :] == exclude[..., None], np.inf, d2)
    k = min(k, pois.shape[1])
    order = np.argsort(d2, axis=-1, kind="stable")[..., :k]
    valid = np.isfinite(np.take_along_axis(d2, order, axis=-1))
    return np.where(valid, order, -1)


def choose_uniform(cands: np.ndarray, u: np.ndarray) -> np.ndarray:
    """A uniformly chosen valid candidate per animal (-1 if none); cands (E, A, k), u (E, A)."""
    n_valid = np.sum(cands >= 0, axis=-1)
    pick = np.minimum((u * n_valid).astype(np.int64), np.maximum(n_valid - 1, 0))
    chosen = np.take_along_axis(cands, pick[..., None], axis=-1)[..., 0]
    return np.where(n_valid > 0, chosen, -1)


def choose_greedy(cands: np.ndarray, value: np.ndarray) -> np.ndarray:
    """The candidate of highest value (ties: the nearest), -1 if none; value (E, A, P)."""
    v = np.take_along_axis(value, np.maximum(cands, 0), axis=-1)
    v = np.where(cands >= 0, v, -np.inf)
    best = np.argmax(v, axis=-1)
    chosen = np.take_along_axis(cands, best[..., None], axis=-1)[..., 0]
    return np.where(np.any(cands >= 0, axis=-1), chosen, -1)


def update_ee(mode: np.ndarray, timer: np.ndarray, encounter: np.ndarray, frozen: np.ndarray,
              dwell: int) -> tuple[np.ndarray, np.ndarray]:
    """Explore-exploit (area-restricted search): an encounter starts (or restarts) ``dwell`` steps of
    exploit; without encounters the timer runs down and the animal explores again. (E, A) arrays."""
    t = np.where(encounter, dwell, np.where(mode == EXPLOIT, timer - 1, timer))
    m = np.where(encounter, EXPLOIT, np.where((mode == EXPLOIT) & (t <= 0), EXPLORE, mode))
    return np.where(frozen, mode, m).astype(np.int8), np.where(frozen, timer, t).astype(np.int32)


@dataclass(frozen=True)
class PoiParams:
    dwell: int  # exploit steps at a POI
    arrive: float  # m
    n_nearest: int
    learned: bool  # LPOI: epsilon-greedy on learned values
    epsilon: float
    lr: float


def update_poi(st: AnimalState, pois: np.ndarray, encounter: np.ndarray, disturbance: np.ndarray,
               frozen: np.ndarray, u_choice: np.ndarray, u_eps: np.ndarray, p: PoiParams) -> np.ndarray:
    """POI / LPOI behaviour switch, in place on ``st``; returns the (E, A, 2) bias direction.

    Explore towards a target POI (chosen among the ``n_nearest``, the POI just left excluded:
    uniformly for POI, epsilon-greedy on learned values for LPOI); within ``arrive`` m switch to exploit
    for ``dwell`` steps; on leaving, LPOI updates ``V <- V + lr (R - V)`` with R = encounters minus
    summed disturbance during the visit. Fleeing animals (``frozen``) keep their behaviour state.
    """
    active = ~frozen
    exploiting = (st.mode == EXPLOIT) & active
    if p.learned:
        st.gain = np.where(exploiting, st.gain + encounter - disturbance, st.gain)
    timer = np.where(exploiting, st.timer - 1, st.timer)
    leaving = exploiting & (timer <= 0)
    if p.learned and leaving.any():
        e_i, a_i = np.nonzero(leaving)
        t_i = st.target[e_i, a_i]
        v = st.value[e_i, a_i, t_i]
        st.value[e_i, a_i, t_i] = v + p.lr * (st.gain[e_i, a_i] - v)
    st.last_target = np.where(leaving, st.target, st.last_target)
    st.target = np.where(leaving, -1, st.target)
    st.mode = np.where(leaving, EXPLORE, st.mode).astype(np.int8)
    st.timer = timer.astype(np.int32)

    need = active & (st.mode == EXPLORE) & (st.target < 0)
    if need.any():
        cands = nearest_candidates(st.pos, pois, st.last_target, p.n_nearest)
        chosen = choose_uniform(cands, u_choice)
        if p.learned:
            chosen = np.where(u_eps < p.epsilon, chosen, choose_greedy(cands, st.value))
        st.target = np.where(need, chosen, st.target).astype(np.int32)

    has = st.target >= 0
    if pois.shape[1]:
        tgt = np.take_along_axis(np.nan_to_num(pois), np.maximum(st.target, 0)[..., None], axis=1)  # (E, A, 2)
    else:
        tgt = np.zeros(st.pos.shape[:2] + (2,))
    to = tgt - st.pos[..., :2]
    dist = np.sqrt(to[..., 0] ** 2 + to[..., 1] ** 2)
    arrive = active & has & (st.mode == EXPLORE) & (dist < p.arrive)
    st.mode = np.where(arrive, EXPLOIT, st.mode).astype(np.int8)
    st.timer = np.where(arrive, p.dwell, st.timer).astype(np.int32)
    st.gain = np.where(arrive, 0.0, st.gain)
    toward = has & (st.mode == EXPLORE) & (dist > 1e-9)
    return np.where(toward[..., None], to / np.where(toward, dist, 1.0)[..., None], 0.0)


def reflect(an: AnimalState, bound: float, ground: Ground = FLAT) -> None:
    """Reflect animals (in place) that left the square |x|, |y| <= ``bound`` m back inside, heading mirrored, onto
    ``ground``."""
    for k in (0, 1):
        over = np.abs(an.pos[..., k]) > bound
        if over.any():
            x = an.pos[..., k]
            an.pos[..., k] = np.where(over, np.sign(x) * (2 * bound - np.abs(x)), x)
            an.heading[..., k] = np.where(over, -an.heading[..., k], an.heading[..., k])
            an.pos[..., 2] = ground.height(an.pos[..., :2])
