"""The compiled engine's task stages: numba kernels that mirror, operation for operation, the numpy functions of
``wildsim.task.disturbance`` (``of_fleet``), ``wildsim.task.movement`` (``response_state``, ``kernel_step``,
``apply_response``), ``wildsim.task.animals.common`` (``kernel_noise``, ``move``) and, for one drone watching one
animal, ``wildsim.task.reward_terms`` (``single_reward_terms``), one loop over envs and animals
instead of a few dozen array operations. Same arguments, same results: each floating-point operation is the
reference's, in the reference's order, so on one CPU the results are bit for bit the numpy path's
(``tests/test_compiled.py`` compares the two over long runs). Chosen by ``Simulator(..., engine="numba")``
(docs/speed.md).
"""

from __future__ import annotations

import math

import numpy as np

from wildsim.config import DisturbanceConfig, ResponseConfig
from wildsim.core.jit import kernel
from wildsim.core.registry import REWARD_TERMS
from wildsim.task import fleet
from wildsim.task import movement as mv
from wildsim.task.animals.base import Surroundings
from wildsim.task.reward_terms import TERMS, RewardFacts


@kernel
def dot3(a0, a1, a2, b0, b1, b2):
    """The dot product of two 3-vectors summed as numpy's ``einsum`` sums contiguous rows on this build (its SIMD
    lanes pair the first and last products): ``(a0 b0 + a2 b2) + a1 b1``. (Over a strided column it sums in
    order.)"""
    return (a0 * b0 + a2 * b2) + a1 * b1


# ---------------------------------------------------------------------------------------------------------------
# Actions (``wildsim.task.fleet``).


@kernel
def _decode(act, axes, v_span, v_min, theta_max, direction_at, speed_at, yaw_at):
    n_e, n_d = act.shape[0], act.shape[1]
    u = np.empty((n_e, n_d, 3))
    speed = np.empty((n_e, n_d))
    theta = np.empty((n_e, n_d))
    for e in range(n_e):
        for d in range(n_d):
            x, y, z = act[e, d, direction_at], act[e, d, direction_at + 1], act[e, d, direction_at + 2]
            dn = np.sqrt(dot3(x, y, z, x, y, z))
            moving = dn > 1e-9
            s = dn if moving else 1.0
            cx, cy, cz = x / s, y / s, z / s
            for i in range(3):  # the reference's einsum reads a column of axes: strided, summed in order
                u[e, d, i] = (axes[e, d, 0, i] * cx + axes[e, d, 1, i] * cy) + axes[e, d, 2, i] * cz
            speed[e, d] = (act[e, d, speed_at] + 1.0) * 0.5 * v_span[e, d] + v_min[e, d] if moving else 0.0
            theta[e, d] = act[e, d, yaw_at] * theta_max[e, d]
    return u, speed, theta


def decode_action(act: np.ndarray, axes: np.ndarray, c) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``wildsim.task.fleet.decode_action``, compiled: the same arguments and results."""
    return _decode(act, axes, c.v_span, c.v_min, c.theta_max, fleet.DIRECTION.start, fleet.SPEED, fleet.YAW)


# ---------------------------------------------------------------------------------------------------------------
# Disturbance (``wildsim.task.disturbance``).


@kernel
def _of_fleet(drone_pos, drone_vel, animal_pos, animal_heading, still_speed, s_xy, s_z, lo, hi, low_peak,
              w_angle, w_head, w_axis, mult):
    """``disturbance.of_fleet`` (``mult``: (E, D) per-drone multipliers, or (1, D) for every env)."""
    n_e, n_d, n_a = drone_pos.shape[0], drone_pos.shape[1], animal_pos.shape[1]
    delta = np.empty((n_e, n_a, n_d))
    total = np.empty((n_e, n_a))
    escape = np.empty((n_e, n_a, 3))
    single = np.empty((n_e, n_a))
    ddir = np.empty((n_d, 3))
    rel = np.empty((n_d, 3))
    keep = np.empty(n_d)
    inc = np.empty(n_d)
    for e in range(n_e):
        for d in range(n_d):
            vx, vy, vz = drone_vel[e, d, 0], drone_vel[e, d, 1], drone_vel[e, d, 2]
            vn = math.sqrt(dot3(vx, vy, vz, vx, vy, vz))
            if vn > still_speed:
                s = max(vn, 1e-9)
                ddir[d, 0], ddir[d, 1], ddir[d, 2] = vx / s, vy / s, vz / s
            else:
                ddir[d, 0], ddir[d, 1], ddir[d, 2] = 0.0, 0.0, 0.0
        for a in range(n_a):
            hx, hy = animal_heading[e, a, 0], animal_heading[e, a, 1]
            best = -np.inf
            for d in range(n_d):
                x = drone_pos[e, d, 0] - animal_pos[e, a, 0]
                y = drone_pos[e, d, 1] - animal_pos[e, a, 1]
                z = drone_pos[e, d, 2] - animal_pos[e, a, 2]
                rel[d, 0], rel[d, 1], rel[d, 2] = x, y, z
                rho = np.hypot(x, y)
                gate = np.exp(-(rho / s_xy + np.abs(z) / s_z))
                dist = np.hypot(rho, z)
                elev = np.degrees(np.arctan2(z, rho))
                below = low_peak * (lo - elev) / (lo + 90.0)
                above = (elev - hi) / (90.0 - hi)
                ga = min(max(below, 0.0) + max(above, 0.0), 1.0)
                gh = max(0.0, -(ddir[d, 0] * x + ddir[d, 1] * y + ddir[d, 2] * z) / max(dist, 1e-12))
                gx = np.abs(x * hx + y * hy) / max(rho * np.hypot(hx, hy), 1e-12)
                u = (1.0 - gate) * max(1.0 - w_angle * ga * gate, 0.0)
                u *= max(1.0 - w_head * gh * gate, 0.0)
                u *= max(1.0 - w_axis * gx * gate, 0.0)
                m = mult[e if mult.shape[0] > 1 else 0, d]
                dl = min(max(m * (1.0 - min(max(u, 0.0), 1.0)), 0.0), 1.0)
                delta[e, a, d] = dl
                if dl > best:
                    best = dl
            single[e, a] = best
            # Saturating aggregation in descending order of delta (ties in drone order: a stable sort).
            if n_d == 1:
                inc[0] = delta[e, a, 0]
                total[e, a] = min(max(delta[e, a, 0], 0.0), 1.0)
            else:
                order = np.argsort(-delta[e, a], kind="mergesort")
                prod = 1.0
                for k in range(n_d):
                    dk = delta[e, a, order[k]]
                    inc[order[k]] = dk * prod
                    prod = prod * (1.0 - dk)
                    keep[k] = prod
                total[e, a] = min(max(1.0 - keep[n_d - 1], 0.0), 1.0)
            ex = ey = ez = 0.0
            for d in range(n_d):
                x, y, z = rel[d, 0], rel[d, 1], rel[d, 2]
                w = inc[d] / max(math.sqrt(dot3(x, y, z, x, y, z)), 1e-12)
                ex += w * -x
                ey += w * -y
                ez += w * -z
            n = math.sqrt(dot3(ex, ey, ez, ex, ey, ez))
            if n > 1e-12:
                s = max(n, 1e-12)
                escape[e, a, 0], escape[e, a, 1], escape[e, a, 2] = ex / s, ey / s, ez / s
            else:
                escape[e, a, 0] = animal_heading[e, a, 0]
                escape[e, a, 1] = animal_heading[e, a, 1]
                escape[e, a, 2] = animal_heading[e, a, 2]
    return delta, total, escape, single


def of_fleet(drone_pos: np.ndarray, drone_vel: np.ndarray, animal_pos: np.ndarray, animal_heading: np.ndarray,
             still_speed: float, cfg: DisturbanceConfig, multiplier: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``wildsim.task.disturbance.of_fleet``, compiled: the same arguments and results (multiplier (D,) or
    (E, 1, D))."""
    mult = multiplier.reshape(-1, drone_pos.shape[1])  # (1, D) or (E, D)
    return _of_fleet(drone_pos, drone_vel, animal_pos, animal_heading, float(still_speed), cfg.s_xy, cfg.s_z,
                     cfg.angle_low_deg, cfg.angle_high_deg, cfg.angle_low_peak, cfg.w_angle, cfg.w_head, cfg.w_axis,
                     mult)


# ---------------------------------------------------------------------------------------------------------------
# Animals (``wildsim.task.movement``, ``wildsim.task.animals.common``).


@kernel
def _response_state(total, single, tau_avoid, tau_flee, on_max_single, calm, avoid, flee):
    out = np.empty(total.shape, np.int8)
    for e in range(total.shape[0]):
        for a in range(total.shape[1]):
            t = total[e, a]
            level = max(t, single[e, a]) if on_max_single else t
            out[e, a] = flee if t > tau_flee else (avoid if level > tau_avoid else calm)
    return out


def respond(state: mv.AnimalState, rc: ResponseConfig, world: Surroundings) -> None:
    """``wildsim.task.animals.common.respond``, compiled."""
    state.response = _response_state(world.disturbance, world.disturbance_single, rc.tau_avoid, rc.tau_flee,
                                     rc.avoid_on_max_single, mv.CALM, mv.AVOID, mv.FLEE)


@kernel
def _move(pos, heading, speed, rows, bias_dir, turn_u, speed_u, response, escape, speed_max, eta, renormalise,
          flee_speed, dt, flat, avoid, flee, persist, turn, target, sigma, smooth, bias):
    """``common.move`` (kernel noise, ``movement.kernel_step``, ``movement.apply_response``, the move): new
    position, heading and speed arrays. ``rows`` (E A, 6) flat over envs and animals, or one (1, 6) row for all;
    columns named by the ``movement.K_*`` passed in."""
    n_e, n_a = speed.shape
    new_pos = np.empty_like(pos)
    new_heading = np.empty_like(heading)
    new_speed = np.empty_like(speed)
    two_pi = 2 * np.pi
    for e in range(n_e):
        for a in range(n_a):
            t0, t1 = turn_u[e, 2 * a], turn_u[e, 2 * a + 1]
            rad = np.sqrt(-2.0 * np.log(t0))
            n0 = rad * np.cos(two_pi * t1)
            n1 = rad * np.sin(two_pi * t1)
            sn = np.sqrt(-2.0 * np.log(speed_u[e, 2 * a])) * np.cos(2.0 * np.pi * speed_u[e, 2 * a + 1])
            hx, hy = heading[e, a, 0], heading[e, a, 1]
            r = rows[e * n_a + a if rows.shape[0] > 1 else 0]
            dx = r[persist] * hx + r[turn] * n0 + r[bias] * bias_dir[e, a, 0]
            dy = r[persist] * hy + r[turn] * n1 + r[bias] * bias_dir[e, a, 1]
            n = np.sqrt(dx * dx + dy * dy)
            if n > 1e-12:
                kx, ky = dx / n, dy / n
            else:
                kx, ky = hx, hy
            sm = r[smooth]
            s = (1.0 - sm) * speed[e, a] + sm * r[target] + r[sigma] * sn
            s = min(max(s, 0.0), speed_max)
            # The response layer (calm: the kernel's heading and speed).
            mx, my, mz = kx, ky, 0.0
            resp = response[e, a]
            if resp == avoid or resp == flee:
                ex, ey = escape[e, a, 0], escape[e, a, 1]
                en = np.sqrt(ex * ex + ey * ey)
                if en > 1e-12:
                    cx, cy = ex / en, ey / en
                else:
                    cx, cy = kx, ky
                if resp == flee:
                    kx, ky, s = cx, cy, flee_speed
                    mx, my = cx, cy
                else:
                    bx = (1.0 - eta) * kx + eta * cx
                    by = (1.0 - eta) * ky + eta * cy
                    bz = (1.0 - eta) * 0.0 + eta * 0.0
                    bn = np.sqrt(bx * bx + by * by + bz * bz)
                    if bn > 1e-12:
                        q = max(bn, 1e-12)
                        ux, uy, uz = bx / q, by / q, bz / q
                    else:
                        ux, uy, uz = kx, ky, 0.0
                    kx, ky = ux, uy
                    if renormalise:
                        mx, my, mz = ux, uy, uz
                    else:
                        mx, my, mz = bx, by, bz
            step = s * dt
            new_pos[e, a, 0] = pos[e, a, 0] + step * mx
            new_pos[e, a, 1] = pos[e, a, 1] + step * my
            new_pos[e, a, 2] = 0.0 if flat else pos[e, a, 2] + step * mz
            new_heading[e, a, 0], new_heading[e, a, 1], new_heading[e, a, 2] = kx, ky, 0.0
            new_speed[e, a] = s
    return new_pos, new_heading, new_speed


def move(state: mv.AnimalState, p, world: Surroundings, bias_dir: np.ndarray, rows: np.ndarray) -> None:
    """``wildsim.task.animals.common.move``, compiled (``p`` the model's ``KernelParams``)."""
    rc = p.response
    rows = rows.reshape(-1, rows.shape[-1])  # (E A, 6) or (1, 6)
    flat = not world.ground.enabled
    pos, heading, speed = _move(state.pos, state.heading, state.speed, rows, bias_dir, world.noise["turn"],
                                world.noise["speed"], state.response, world.escape, p.speed_max, rc.eta,
                                rc.renormalise_avoid, rc.flee_speed, p.dt, flat, mv.AVOID, mv.FLEE, mv.K_PERSIST,
                                mv.K_TURN, mv.K_TARGET, mv.K_SIGMA, mv.K_SMOOTH, mv.K_BIAS)
    if not flat:
        pos[..., 2] = world.ground.height(pos[..., :2])
    state.pos, state.heading, state.speed = pos, heading, speed


# ---------------------------------------------------------------------------------------------------------------
# Reward terms of one drone watching one animal (``wildsim.task.reward_terms``, ``wildsim.task.reward``).

# Rows of the kernel's (len(TERMS), E) output, by term name.
_ROW = {name: i for i, name in enumerate(TERMS)}


@kernel
def _power(x, q):
    """``reward._power``: ``x sqrt(x)`` for the paper's 1.5, else numpy's ``x ** q`` for an array and a scalar, which
    takes the exponents 2, 0.5 and 1 as a square, a square root and a copy."""
    if q == 1.5:
        return x * np.sqrt(x)
    if q == 2.0:
        return x * x
    if q == 0.5:
        return np.sqrt(x)
    if q == 1.0:
        return x
    return x**q


@kernel
def _single_terms(dist, v_angle, h_angle, tvis, d_total, reversal, pos, apos, speed, theta, lost, response,
                  half_vfov, half_hfov, view_range, v_max, theta_max, tfrac, use_frac, s_r, alpha, align_delta, q,
                  beta_speed, beta_yaw, beta_turn, prox_radius, prox_k, hard_radius, calm, rows):
    """``reward_terms`` for D = A = 1 (the means over one drone and one animal are that drone's and animal's)."""
    n_e = dist.shape[0]
    out = np.zeros((len(rows), n_e))
    metric = np.empty(n_e)
    d_bar = np.empty(n_e)
    hard = np.empty(n_e, np.bool_)
    (trade, align, sep, bonus, p_speed, p_yaw, p_turn, p_lost, state, prox_drone, prox_animal, p_hard) = rows
    for e in range(n_e):
        vis = tvis[e, 0]
        tdist, rng = dist[e, 0, 0], view_range[e, 0]
        tv_ = v_angle[e, 0, 0] / half_vfov[e, 0]
        th_ = h_angle[e, 0, 0] / half_hfov[e, 0]
        r_dist = -tdist / rng if vis else -1.0
        closeness = 1.0 - tdist / rng
        if use_frac:
            if vis:
                r_dist = tfrac[e, 0] * closeness - 1.0
            closeness = tfrac[e, 0] * closeness
        db = d_total[e, 0]
        d_bar[e] = db
        speed_frac = speed[e, 0] / v_max[e, 0]
        out[trade, e] = min(max((alpha[e] * (1.0 - db) + (1.0 - alpha[e]) * r_dist) / s_r[e], 0.0), 1.0)
        a = 1.0 - (max(0.0, np.abs(tv_) - align_delta) + max(0.0, np.abs(th_) - align_delta)) / 2.0
        out[align, e] = min(max(a, 0.0), 1.0) if vis else 0.0
        out[bonus, e] = 1.0 if vis else 0.0
        out[p_speed, e] = _power(beta_speed * speed_frac, q)
        out[p_yaw, e] = _power(beta_yaw * (np.abs(theta[e, 0]) / theta_max[e, 0]), q)
        out[p_turn, e] = _power(beta_turn * reversal[e, 0] * speed_frac, q)
        out[p_lost, e] = float(lost[e, 0])
        out[state, e] = 1.0 if response[e, 0] != calm else 0.0
        rx, ry, rz = pos[e, 0, 0] - apos[e, 0, 0], pos[e, 0, 1] - apos[e, 0, 1], pos[e, 0, 2] - apos[e, 0, 2]
        da = np.sqrt(dot3(rx, ry, rz, rx, ry, rz))
        c = min(max(1.0 - da / prox_radius, 0.0), 1.0)
        out[prox_animal, e] = np.expm1(prox_k * c) / np.expm1(prox_k)
        hard[e] = da < hard_radius
        out[p_hard, e] = 1.0 if hard[e] else 0.0
        metric[e] = closeness if vis else 0.0
    return out, metric, d_bar, hard


def single_reward_terms(vw, tvis: np.ndarray, d_total: np.ndarray, reversal: np.ndarray, dr, an, target: np.ndarray,
                        c, s_r: float | np.ndarray, rc, tfrac: np.ndarray | None = None,
                        alpha: float | np.ndarray | None = None):
    """``wildsim.task.reward_terms.reward_terms`` for one drone and one animal, compiled: the same arguments and
    results (any registered term beyond the built-in ones is computed by its own function, as there); ``s_r`` and
    ``alpha`` per env (E,) or one for all (``alpha`` None: ``rc.alpha``)."""
    if target.shape[0] != 1 or d_total.shape[1] != 1:
        raise ValueError(f"single_reward_terms: one drone and one animal, got {target.shape[0]} drone(s) and "
                         f"{d_total.shape[1]} animal(s); use wildsim.task.reward_terms.reward_terms")
    use_frac = tfrac is not None
    rows = tuple(_ROW[name] for name in TERMS)
    n_e = d_total.shape[0]
    s_r = np.ascontiguousarray(np.broadcast_to(np.asarray(s_r, np.float64), (n_e,)))
    alpha = np.ascontiguousarray(np.broadcast_to(np.asarray(rc.alpha if alpha is None else alpha, np.float64), (n_e,)))
    out, metric, d_bar, hard = _single_terms(
        vw.dist, vw.v_angle, vw.h_angle, tvis, d_total, reversal, dr.pos, an.pos, dr.speed, dr.theta, dr.lost,
        an.response, c.half_vfov, c.half_hfov, c.range, c.v_max, c.theta_max, tfrac if use_frac else d_total,
        use_frac, s_r, alpha, rc.align_delta, float(rc.exponent), rc.beta_speed, rc.beta_yaw, rc.beta_turn,
        rc.prox_animal_radius, rc.prox_animal_k, rc.hard_radius, mv.CALM, rows)
    terms = {name: out[_ROW[name]] for name in TERMS}
    terms["prox_drone"] = terms["sep"]  # one zeros array for both, as the reference's
    extra = [n for n in REWARD_TERMS.names() if n not in terms]
    if extra:
        facts = RewardFacts(vw, tvis, d_total, reversal, dr, an, target, c, rc)
        terms |= {n: np.asarray(REWARD_TERMS.get(n)(facts), np.float64) for n in extra}
    return terms, metric, d_bar, hard
