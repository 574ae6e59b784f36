"""The fleet reward as the paper's authors computed it (``parameters.md``, Reward), with hand-worked values:
viewpoint separation on horizontal bearings, proximity averaged over every pair, and the switch to the single-drone
reward when ``paper-multi`` has one drone. The alternatives (``reward.sep_bearing=3d``,
``reward.proximity_mean=nearest``) are checked against their own hand values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wildsim.config import ConfigError, RewardConfig, resolve
from wildsim.policies import baselines
from wildsim.sim.rollout import first_episodes
from wildsim.sim.simulator import Simulator
from wildsim.task.reward_terms import drone_proximity, proximity_mean, separation_term

STILL = {"movement.crw.speed_sigma": 0.0, "movement.crw.target_speed": 0.0, "movement.crw.turn_sigma": 0.0,
         "response.tau_avoid": 1.0, "response.tau_flee": 1.0}


def sep(pos, apos=((0.0, 0.0, 0.0),), tvis=None, target=None, **rc):
    pos = np.asarray(pos, float)[None]
    apos = np.asarray(apos, float)[None]
    d = pos.shape[1]
    tvis = np.ones((1, d), bool) if tvis is None else np.asarray(tvis, bool)[None]
    target = np.zeros(d, int) if target is None else np.asarray(target)
    return float(separation_term(pos, apos, tvis, target, RewardConfig(**rc))[0])


# ---------------------------------------------------------------------------------------------------
# Separation


@pytest.mark.parametrize("z1, z2", [(62.0, 62.0), (10.0, 140.0), (0.5, 90.0)])
def test_opposite_bearings_score_one_whatever_the_altitudes(z1, z2):
    # bearings (1, 0) and (-1, 0): (1 - cos 180 deg) / 2 = 1
    assert sep([(47.0, 0.0, z1), (-47.0, 0.0, z2)]) == pytest.approx(1.0, abs=1e-12)


def test_perpendicular_and_equal_bearings():
    # 90 deg apart: (1 - 0) / 2 = 0.5; the same bearing at other distances and heights: 0
    assert sep([(47.0, 0.0, 62.0), (0.0, 30.0, 10.0)]) == pytest.approx(0.5, abs=1e-12)
    assert sep([(47.0, 0.0, 62.0), (90.0, 0.0, 5.0)]) == pytest.approx(0.0, abs=1e-12)


def test_three_drones_mean_over_pairs():
    # bearings 0, 90 and 180 deg: pairs (0, 90) 0.5, (0, 180) 1, (90, 180) 0.5 -> mean 2 / 3
    assert sep([(50.0, 0.0, 60.0), (0.0, 50.0, 60.0), (-50.0, 0.0, 60.0)]) == pytest.approx(2.0 / 3.0, abs=1e-12)


def test_3d_bearings_are_the_named_alternative():
    # at the reward optimum of a D2 (about 47 m out, 62 m up) on opposite sides the 3-D unit vectors
    # (+-47, 0, 62) / 77.8 have cos = (62^2 - 47^2) / (62^2 + 47^2) = 1635 / 6053, so (1 - cos) / 2 = 0.364943
    got = sep([(47.0, 0.0, 62.0), (-47.0, 0.0, 62.0)], sep_bearing="3d")
    assert got == pytest.approx((1.0 - 1635.0 / 6053.0) / 2.0, abs=1e-12)


def test_drone_near_the_animal_is_skipped_and_visibility_is_not_required():
    far = [(47.0, 0.0, 62.0), (-47.0, 0.0, 62.0)]
    assert sep(far, tvis=[False, False]) == pytest.approx(1.0, abs=1e-12)  # the authors' default
    assert sep(far, tvis=[True, False], sep_require_visible=True) == 0.0  # only one drone counts: no pair
    # drone 1 is 4 m from the animal horizontally (though 60 m above it): skipped, no pair left
    assert sep([(47.0, 0.0, 62.0), (-4.0, 0.0, 60.0)]) == 0.0
    assert sep([(47.0, 0.0, 62.0), (-4.0, 0.0, 60.0)], sep_min_xy=3.0) == pytest.approx(1.0, abs=1e-12)


def test_separation_averages_over_animals_with_pairs():
    # animal 0 at the origin watched from opposite sides (1.0); animal 1 at (500, 0) watched by drones at 90 deg
    # (0.5); animal 2 has one drone (skipped): mean over animals with a pair = 0.75
    pos = [(47.0, 0.0, 60.0), (-47.0, 0.0, 60.0), (550.0, 0.0, 60.0), (500.0, 50.0, 60.0), (0.0, 900.0, 60.0)]
    apos = [(0.0, 0.0, 0.0), (500.0, 0.0, 0.0), (0.0, 850.0, 0.0)]
    assert sep(pos, apos, target=[0, 0, 1, 1, 2]) == pytest.approx(0.75, abs=1e-12)


def test_two_opposite_drones_in_the_simulator():
    sim = Simulator(resolve("paper-multi", **STILL), n_envs=1, seed=0)
    sim.animals.pos[0, 0] = (0.0, 0.0, 0.0)
    sim.animals.speed[0, 0] = 0.0
    sim.drones.pos[0] = [(47.0, 0.0, 62.0), (-47.0, 0.0, 20.0)]
    _, _, _, _, info = sim.step(np.tile([0.0, 0.0, 0.0, -1.0, 0.0], (1, 2, 1)))
    assert info["reward_terms"]["sep"][0] == pytest.approx(1.0, abs=1e-12)


# ---------------------------------------------------------------------------------------------------
# Proximity


P30 = math.expm1(0.5) / math.expm1(1.0)  # drone-drone, d = 30 m, R = 60 m, k = 1: c = 0.5 -> 0.3775407


def test_three_drone_proximity_mean_over_pairs():
    # drones at x = -30, 0, 30: pair distances 30, 30 and 60 m -> proximities P30, P30, 0
    sim = Simulator(resolve("paper-multi", drones="D2,D2,D2", **STILL, **{"world.drone_spawn": "spread"}), n_envs=1,
                    seed=0)
    sim.animals.pos[0, 0] = (0.0, 900.0, 0.0)
    sim.drones.pos[0] = [(-30.0, 0.0, 60.0), (0.0, 0.0, 60.0), (30.0, 0.0, 60.0)]
    _, _, _, _, info = sim.step(np.tile([0.0, 0.0, 0.0, -1.0, 0.0], (1, 3, 1)))
    assert info["reward_terms"]["prox_drone"][0] == pytest.approx(2.0 * P30 / 3.0, abs=1e-12)  # 0.2516938
    # the alternative: every drone's nearest is 30 m away -> mean of (P30, P30, P30)
    p = np.array([[[0.0, P30, 0.0], [P30, 0.0, P30], [0.0, P30, 0.0]]])
    assert drone_proximity(p, "nearest")[0] == pytest.approx(P30, abs=1e-12)
    assert drone_proximity(p, "pairs")[0] == pytest.approx(2.0 * P30 / 3.0, abs=1e-12)


def test_drone_animal_proximity_over_pairs():
    # one drone, two animals: proximities 0.6 and 0.2 -> pairs 0.4, nearest 0.6; two drones (0.6, 0.2), (0, 0)
    # -> pairs 0.2, nearest (0.6 + 0) / 2 = 0.3
    assert proximity_mean(np.array([[[0.6, 0.2]]]), "pairs")[0] == pytest.approx(0.4)
    assert proximity_mean(np.array([[[0.6, 0.2]]]), "nearest")[0] == pytest.approx(0.6)
    assert proximity_mean(np.array([[[0.6, 0.2], [0.0, 0.0]]]), "pairs")[0] == pytest.approx(0.2)
    assert proximity_mean(np.array([[[0.6, 0.2], [0.0, 0.0]]]), "nearest")[0] == pytest.approx(0.3)


def test_option_values_are_checked():
    with pytest.raises(ConfigError, match="reward.sep_bearing"):
        resolve("paper-multi", **{"reward.sep_bearing": "vertical"})
    with pytest.raises(ConfigError, match="reward.proximity_mean"):
        resolve("paper-multi", **{"reward.proximity_mean": "closest"})
    with pytest.raises(ConfigError, match="reward.one_drone_weights"):
        resolve("paper-multi", **{"reward.one_drone_weights": [["trade", 1.0], ["speeed", -1.0]]})


# ---------------------------------------------------------------------------------------------------
# One drone in paper-multi: the single-drone reward


def _single_like_multi():
    """paper-single with every setting of a one-drone paper-multi except the reward weights it switches to."""
    multi = resolve("paper-multi", drones="D2")
    r = multi.reward
    return resolve("paper-single", drones="D2", **{
        "world.animal_spawn_radius": multi.world.animal_spawn_radius,
        "response.tau_avoid": multi.response.tau_avoid,
        "response.avoid_on_max_single": multi.response.avoid_on_max_single,
        "reward.beta_speed": r.beta_speed, "reward.beta_yaw": r.beta_yaw, "reward.beta_turn": r.beta_turn,
        "reward.weights": [list(w) for w in r.one_drone_weights]})


def test_one_drone_paper_multi_uses_the_single_drone_weights():
    rc = resolve("paper-multi", drones="D2").reward.for_fleet(1)
    assert dict(rc.weights) == {"trade": 0.9, "align": 0.1, "speed": -1.0, "yaw": -1.0, "turn": -1.0, "lost": -0.01}
    assert rc.terminate_on_hard is False
    assert resolve("paper-multi").reward.for_fleet(2) == resolve("paper-multi").reward  # fleets keep theirs


def test_one_drone_paper_multi_episode_equals_paper_single():
    episodes = 4
    out = []
    for cfg in (resolve("paper-multi", drones="D2"), _single_like_multi()):
        sim = Simulator(cfg, n_envs=episodes, seed=None, autoreset=False)
        sim.reset(seed=list(range(42, 42 + episodes)))
        recs = first_episodes(sim, lambda obs, sim=sim: baselines.act(obs, sim.layout))
        out.append((recs.column("total_reward"), recs.column("length"), recs.column("distance_reward")))
    for a, b in zip(*out, strict=True):
        np.testing.assert_array_equal(a, b)
    assert np.all(out[0][1] > 0)


def test_one_drone_paper_multi_step_rewards_equal_paper_single():
    sims = [Simulator(cfg, n_envs=2, seed=7) for cfg in (resolve("paper-multi", drones="D2"), _single_like_multi())]
    rng = np.random.default_rng(0)
    for _ in range(300):
        a = rng.uniform(-1.0, 1.0, (2, 1, 5))
        (_, r1, t1, u1, _), (_, r2, t2, u2, _) = (s.step(a) for s in sims)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(t1, t2)
        np.testing.assert_array_equal(u1, u2)
