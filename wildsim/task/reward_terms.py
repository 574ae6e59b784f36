"""The reward as a table of named terms: ``reward_terms`` assembles every term of one step from the step's arrays
(the terms' own pure functions are in ``wildsim.task.reward``; the reward is ``reward.total(terms, cfg.reward)``).

=============  ===============================================================================================
term           (E,) value, mean over drones unless said
=============  ===============================================================================================
trade          clip((alpha (1 - D_bar) + (1 - alpha) mean r_dist) / s_r, 0, 1): disturbance-distance trade-off
align          how centred each drone's target is in its camera (0 if not visible)
sep            viewpoint separation of drone pairs around the animal they share (0 with one drone)
bonus          1 if every drone sees its target
speed          speed penalty (beta_speed v / v_max) ** q
yaw            yaw penalty (beta_yaw |theta| / theta_max) ** q
turn           direction reversal penalty
lost           consecutive steps without the target
state          fraction of animals not calm (mean over animals)
prox_drone     drone-drone proximity, mean over the pairs (0 with one drone; ``proximity_mean=nearest``: each
               drone's nearest other drone, mean over drones)
prox_animal    drone-animal proximity, mean over the pairs (``nearest``: each drone's nearest animal)
hard           1 if any drone-animal or drone-drone distance is below ``reward.hard_radius``
=============  ===============================================================================================
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from wildsim.config import RewardConfig
from wildsim.core.geometry import mean1, norm
from wildsim.core.registry import REWARD_TERMS
from wildsim.flight.base import DroneState
from wildsim.sensing.line_of_sight import View
from wildsim.task import movement as mv
from wildsim.task import reward
from wildsim.task.fleet import FullShapeED

TERMS = ("trade", "align", "sep", "bonus", "speed", "yaw", "turn", "lost", "state", "prox_drone", "prox_animal",
         "hard")
"""The built-in terms, in the order ``reward_terms`` returns them; any other registered term follows them."""


class RewardFacts(NamedTuple):
    """What a reward term reads of one step (shapes as ``reward_terms``'s arguments)."""

    view: View  # (E, D, A)
    target_visible: np.ndarray  # (E, D)
    disturbance: np.ndarray  # (E, A)
    reversal: np.ndarray  # (E, D)
    drones: DroneState
    animals: mv.AnimalState
    target: np.ndarray  # (D,)
    constants: FullShapeED  # (E, D)
    cfg: RewardConfig


def register(name: str, term: Callable[[RewardFacts], np.ndarray], replace: bool = False) -> None:
    """Add a reward term: ``term(facts) -> (E,)`` values, reported in ``info["reward_terms"][name]`` and weighted by
    ``reward.weights`` (``--set reward.weights=[["trade",0.9],...,["name",w]]``); docs/extending.md."""
    if name in TERMS:
        raise ValueError(f"reward term {name!r} is built in")
    REWARD_TERMS.register(name, term, replace=replace)


def _builtin(facts: RewardFacts) -> np.ndarray:
    raise AssertionError("built-in terms are computed together by reward_terms")


for _name in TERMS:
    REWARD_TERMS.register(_name, _builtin)


def reward_terms(vw: View, tvis: np.ndarray, d_total: np.ndarray, reversal: np.ndarray, dr: DroneState,
                 an: mv.AnimalState, target: np.ndarray, c: FullShapeED, s_r: float | np.ndarray, rc: RewardConfig,
                 tfrac: np.ndarray | None = None, alpha: float | np.ndarray | None = None):
    """Every named term (E,), the paper's distance metric (E,), D_bar (E,) and the hard flag (E,) of one step.

    Args:
      vw: the (E, D, A) view. tvis: (E, D) does each drone see its target. d_total: (E, A) disturbance.
      reversal: (E, D) max(0, -<u_t, u_{t-1}>). dr, an: drone and animal states after the step.
      target: (D,) each drone's animal. c: (E, D) drone constants. s_r: the trade-off normaliser, (E,) or one.
      tfrac: (E, D) visible fraction of each drone's target, scaling the distance reward and metric
        (``visibility.score = "fraction"``: ``r_dist = -1 + f (1 - d / R)`` where visible); None: the paper's 0/1.
      alpha: (E,) each episode's trade-off weight (``reward.alpha`` drawn per episode); None: ``rc.alpha``, a number.
    """
    di = np.arange(target.shape[0])
    tdist = vw.dist[:, di, target]  # (E, D) m to each drone's target
    tv_ = vw.v_angle[:, di, target] / c.half_vfov
    th_ = vw.h_angle[:, di, target] / c.half_hfov
    r_dist = reward.distance_reward(tvis, tdist, c.range)
    closeness = 1.0 - tdist / c.range  # (E, D)
    if tfrac is not None:
        r_dist = np.where(tvis, tfrac * closeness - 1.0, r_dist)
        closeness = tfrac * closeness
    d_bar = mean1(d_total)
    speed_frac = dr.speed / c.v_max
    p_speed, p_yaw, p_turn = reward.smoothness(speed_frac, np.abs(dr.theta) / c.theta_max, reversal, rc)
    da = norm(dr.pos[:, :, None, :] - an.pos[:, None, :, :])  # (E, D, A) m
    n_e, d = d_total.shape[0], target.shape[0]
    zeros = np.zeros(n_e)
    terms = {
        "trade": reward.trade(d_bar, mean1(r_dist), s_r, rc.alpha if alpha is None else alpha),
        "align": mean1(reward.align(tvis, tv_, th_, rc.align_delta)),
        "sep": zeros, "bonus": tvis.all(axis=1).astype(np.float64),
        "speed": mean1(p_speed), "yaw": mean1(p_yaw), "turn": mean1(p_turn),
        "lost": mean1(dr.lost),
        "state": mean1(an.response != mv.CALM),
        "prox_drone": zeros,
        "prox_animal": proximity_mean(reward.proximity(da, rc.prox_animal_radius, rc.prox_animal_k),
                                      rc.proximity_mean),
    }
    hard = (da < rc.hard_radius).any(axis=(1, 2))
    if d > 1:
        dd = np.linalg.norm(dr.pos[:, :, None, :] - dr.pos[:, None, :, :], axis=-1) + np.eye(d) * 1e9  # (E, D, D)
        terms["prox_drone"] = drone_proximity(reward.proximity(dd, rc.prox_drone_radius, rc.prox_drone_k),
                                              rc.proximity_mean)
        hard = hard | np.any(dd < rc.hard_radius, axis=(1, 2))
        terms["sep"] = separation_term(dr.pos, an.pos, tvis, target, rc)
    terms["hard"] = hard.astype(np.float64)
    extra = [n for n in REWARD_TERMS.names() if n not in terms]
    if extra:
        facts = RewardFacts(vw, tvis, d_total, reversal, dr, an, target, c, rc)
        terms |= {n: np.asarray(REWARD_TERMS.get(n)(facts), np.float64) for n in extra}
    metric = mean1(np.where(tvis, closeness, 0.0))
    return terms, metric, d_bar, hard


def proximity_mean(p: np.ndarray, how: str) -> np.ndarray:
    """(E,) drone-animal proximity from its (E, D, A) pair values: ``pairs`` the mean over every pair (the
    authors'), ``nearest`` each drone's largest (its nearest animal's), then the mean over drones."""
    return p.mean(axis=(1, 2)) if how == "pairs" else mean1(p.max(axis=2))


def drone_proximity(p: np.ndarray, how: str) -> np.ndarray:
    """(E,) drone-drone proximity from its (E, D, D) pair values (the diagonal is 0): ``pairs`` the mean over the
    D (D - 1) / 2 pairs (the authors'), ``nearest`` each drone's nearest other drone's, then the mean over drones."""
    if how == "pairs":
        i, j = np.triu_indices(p.shape[1], 1)
        return p[:, i, j].mean(axis=1)
    return p.max(axis=2).mean(axis=1)


def separation_term(pos: np.ndarray, apos: np.ndarray, tvis: np.ndarray, target: np.ndarray, rc: RewardConfig
                    ) -> np.ndarray:
    """(E,) ``reward.separation`` of the drones (E, D, 3) around their targets among the animals (E, A, 3), world
    frame, m.

    Bearings run from each animal to each drone: horizontal (z zeroed, the authors') or 3-D by
    ``rc.sep_bearing``. A drone within ``rc.sep_min_xy`` m horizontally of the animal is skipped, and so, with
    ``rc.sep_require_visible``, is one that does not see its target.
    """
    d, a = pos.shape[1], apos.shape[1]
    q = pos[:, :, None, :] - apos[:, None, :, :]  # (E, D, A, 3) animal -> drone
    far = np.hypot(q[..., 0], q[..., 1]) >= rc.sep_min_xy  # (E, D, A)
    if rc.sep_bearing == "horizontal":
        q = q.copy()
        q[..., 2] = 0.0
    q = q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), 1e-12)
    assigned = target[:, None] == np.arange(a)[None, :]  # (D, A)
    watch = far & assigned[None]  # (E, D, A)
    if rc.sep_require_visible:
        watch = watch & tvis[:, :, None]
    pair = np.triu(np.ones((d, d), bool), 1)
    valid = watch[:, :, None, :] & watch[:, None, :, :] & pair[None, :, :, None]
    return reward.separation(q, valid)
