"""Reward terms: the analytic normaliser, the optimum (trade = 1, by teleporting in the Simulator),
the weighted sum of the presets, smoothness penalties and proximity (``parameters.md``, Reward)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wildsim.config import RewardConfig, resolve
from wildsim.core.geometry import camera_axes
from wildsim.sim.simulator import Simulator
from wildsim.task import reward

# An animal that stays put: speed 0, AR(1) target 0 with no noise, no turning noise.
STILL = {"movement.crw.speed_sigma": 0.0, "movement.crw.target_speed": 0.0, "movement.crw.turn_sigma": 0.0}


def hover(n_envs=1, n_drones=1):
    a = np.zeros((n_envs, n_drones, 5))
    a[..., 3] = -1.0  # speed -1 (v_min); direction zeros hovers anyway
    return a


def still_sim(preset="paper-single", **over):
    return Simulator(resolve(preset, **{**STILL, **over}), n_envs=1, seed=0)


def place(sim, drone_pos, yaw, animal_pos=(0.0, 0.0, 0.0), heading=(1.0, 0.0, 0.0), d=0, e=0):
    sim.drones.pos[e, d] = drone_pos
    sim.drones.yaw[e, d] = yaw
    sim.animals.pos[e, 0] = animal_pos
    sim.animals.heading[e, 0] = heading
    sim.animals.speed[e, 0] = 0.0


# ---------------------------------------------------------------------------------------------------
# The analytic normaliser s_r and its optimum


@pytest.mark.parametrize("view_range, expected", [(120.0, 0.16895), (200.0, 0.26620), (280.0, 0.32133)])
def test_normaliser_drone_types(view_range, expected):
    # S = sqrt(80^2 + 60^2) = 100; S_xy S_z = 4800; lambda = 0.48 ln(0.55 r 100 / (0.45 * 4800)) = 0.48 ln(r / 39.2727)
    # r = 200: lambda = 0.48 ln(5.09259) = 0.48 * 1.62778 = 0.781334; lambda S = 78.1334 m
    #   s_r = 0.45 (-78.1334 / 200) + 0.55 (1 - exp(-0.781334 * 10000 / 4800)) = -0.175800 + 0.55 (1 - 0.196364)
    #       = -0.175800 + 0.442000 = 0.266200
    assert float(reward.normaliser(view_range, 0.55)) == pytest.approx(expected, abs=1e-4)


def test_normaliser_vectorised():
    out = reward.normaliser(np.array([120.0, 200.0, 280.0]), 0.55)
    np.testing.assert_allclose(out, [0.16895, 0.26620, 0.32133], atol=1e-4)


def test_optimum_offset_range_200():
    # lambda S = 78.1334 m along (S_z, S_xy) / S = (0.6, 0.8): out 46.880 m, up 62.507 m
    h, v = reward.optimum_offset(200.0, 0.55)
    assert h == pytest.approx(46.880, abs=1e-3)
    assert v == pytest.approx(62.507, abs=1e-3)


def test_normaliser_is_the_maximum_over_hover_points():
    # brute force over a grid of (rho, z): alpha (1 - exp(-(rho/80 + z/60))) - (1 - alpha) sqrt(rho^2 + z^2) / r
    rho, z = np.meshgrid(np.linspace(0, 150, 601), np.linspace(0, 150, 601))
    f = 0.55 * (1 - np.exp(-(rho / 80 + z / 60))) - 0.45 * np.hypot(rho, z) / 200.0
    assert f.max() == pytest.approx(float(reward.normaliser(200.0)), abs=1e-5)
    assert f.max() <= float(reward.normaliser(200.0)) + 1e-12


def _camera_at_animal_yaw(drone_pos, animal_pos):
    d = np.asarray(animal_pos, float) - np.asarray(drone_pos, float)
    return math.atan2(d[1], d[0])  # camera yaw that faces the animal horizontally


def test_optimum_hover_gives_trade_one_in_the_simulator():
    sim = still_sim()
    h, v = reward.optimum_offset(200.0, sim.cfg.reward.alpha)
    # animal at the origin heading +x; drone beside it (+y side) so g_axis = 0; elevation 53.13 deg so g_angle = 0
    drone = (0.0, h, v)
    yaw = _camera_at_animal_yaw(drone, (0.0, 0.0, 0.0))  # -pi/2
    assert yaw == pytest.approx(-math.pi / 2)
    place(sim, drone, yaw)
    _, _, term, trunc, info = sim.step(hover())
    assert info["visible"][0, 0, 0]
    np.testing.assert_allclose(sim.animals.pos[0, 0], [0.0, 0.0, 0.0], atol=1e-12)  # the animal stayed put
    np.testing.assert_allclose(sim.drones.pos[0, 0], drone, atol=1e-12)  # hovering, no wind
    # delta = gate = exp(-(46.880/80 + 62.507/60)) = exp(-1.627793) = 0.196364 (hovering, beside, g_angle 0)
    assert info["disturbance"][0, 0] == pytest.approx(0.196364, abs=1e-6)
    # unclipped trade: (0.55 (1 - 0.196364) + 0.45 (-78.1334 / 200)) / 0.266200 = 0.266200 / 0.266200 = 1
    d = math.hypot(h, v)
    raw = (0.55 * (1 - info["disturbance"][0, 0]) - 0.45 * d / 200.0) / sim.s_r
    assert raw == pytest.approx(1.0, abs=1e-6)
    assert info["reward_terms"]["trade"][0] == pytest.approx(1.0, abs=1e-6)
    assert not term[0] and not trunc[0]


@pytest.mark.parametrize("scale", [0.8, 1.25])
def test_off_optimum_hover_gives_trade_below_one(scale):
    sim = still_sim()
    h, v = reward.optimum_offset(200.0)
    drone = (0.0, h * scale, v * scale)  # same direction, 20 % closer / 25 % farther
    place(sim, drone, -math.pi / 2)
    _, _, _, _, info = sim.step(hover())
    assert info["visible"][0, 0, 0]
    # scale 0.8: s = 1.302234, delta = 0.271933, d = 62.507; (0.55 * 0.728067 - 0.45 * 0.312534) / 0.2662 = 0.976
    # scale 1.25: s = 2.034741, delta = 0.130716, d = 97.667; (0.55 * 0.869284 - 0.45 * 0.488334) / 0.2662 = 0.970
    expected = {0.8: 0.97591, 1.25: 0.97058}[scale]
    assert info["reward_terms"]["trade"][0] == pytest.approx(expected, abs=2e-4)
    assert info["reward_terms"]["trade"][0] < 1.0 - 0.01


def test_trade_when_target_not_visible():
    sim = still_sim()
    place(sim, (0.0, 0.0, 50.0), 0.0, animal_pos=(20000.0, 0.0, 0.0))  # animal 20 km away: D = 0, not visible
    _, _, _, _, info = sim.step(hover())
    assert not info["visible"][0, 0, 0]
    # r_dist = -1: (0.55 (1 - 0) + 0.45 (-1)) / 0.266199 = 0.1 / 0.266199 = 0.375659
    assert info["reward_terms"]["trade"][0] == pytest.approx(0.375659, abs=1e-5)
    assert info["reward_terms"]["align"][0] == 0.0


def test_align_is_one_when_centred():
    sim = still_sim()
    yaw = 0.3
    view_dir = camera_axes(np.array(yaw), sim.pitch)[0]  # (cos 35 cos yaw, cos 35 sin yaw, -sin 35)
    drone = -view_dir * 80.0  # animal at the origin, straight along the view direction 80 m away
    place(sim, drone, yaw)
    _, _, _, _, info = sim.step(hover())
    assert info["visible"][0, 0, 0]
    assert info["reward_terms"]["align"][0] == pytest.approx(1.0, abs=1e-9)
    # the optimum point is not centred (53.1 deg elevation vs 35 deg pitch): align < 1 there
    sim2 = still_sim()
    h, v = reward.optimum_offset(200.0)
    place(sim2, (0.0, h, v), -math.pi / 2)
    _, _, _, _, info2 = sim2.step(hover())
    # v = -(53.13 - 35) deg = -18.13 deg; v_norm = -18.13 / 45 = -0.4029 -> align = 1 - (0.4029 - 0.05) / 2 = 0.8236
    assert info2["reward_terms"]["align"][0] == pytest.approx(0.8236, abs=1e-3)


def test_trade_and_align_functions_hand_values():
    # (0.55 * (1 - 0.2) + 0.45 * (-0.5)) / 0.2662 = (0.44 - 0.225) / 0.2662 = 0.807663
    assert float(reward.trade(np.array(0.2), np.array(-0.5), 0.2662, 0.55)) == pytest.approx(0.807663, abs=1e-6)
    # clipped to [0, 1]
    assert float(reward.trade(np.array(0.0), np.array(0.0), 0.2662, 0.55)) == 1.0
    assert float(reward.trade(np.array(1.0), np.array(-1.0), 0.2662, 0.55)) == 0.0
    # align: 1 - (max(0, 0.3 - 0.05) + max(0, 0.5 - 0.05)) / 2 = 1 - (0.25 + 0.45) / 2 = 0.65
    assert float(reward.align(np.array(True), np.array(0.3), np.array(-0.5), 0.05)) == pytest.approx(0.65)
    assert float(reward.align(np.array(True), np.array(0.04), np.array(-0.04), 0.05)) == 1.0  # dead zone
    assert float(reward.align(np.array(False), np.array(0.0), np.array(0.0), 0.05)) == 0.0
    # r_dist
    np.testing.assert_allclose(reward.distance_reward(np.array([True, False]), np.array([50.0, 50.0]), 200.0),
                               [-0.25, -1.0])


# ---------------------------------------------------------------------------------------------------
# Total = weighted sum of the named terms


SINGLE_W = {"trade": 0.9, "align": 0.1, "speed": -1.0, "yaw": -1.0, "turn": -1.0}
MULTI_W = {"trade": 0.7, "align": 0.3, "sep": 0.10, "bonus": 0.10, "speed": -1.0, "yaw": -1.0, "turn": -1.0,
           "lost": -0.01, "state": -1.0, "prox_drone": -0.75, "prox_animal": -0.30, "hard": -1.5}


@pytest.mark.parametrize("preset, weights", [("paper-single", SINGLE_W), ("paper-multi", MULTI_W)])
def test_total_is_the_weighted_sum_of_terms(preset, weights):
    cfg = resolve(preset)
    assert dict(cfg.reward.weights) == weights  # the preset weights are the spec's
    sim = Simulator(cfg, n_envs=8, seed=11)
    rng = np.random.default_rng(0)
    nonzero = set()
    for _ in range(30):
        act = rng.uniform(-1, 1, (8, sim.n_drones, 5))
        _, rew, _, _, info = sim.step(act)
        terms = info["reward_terms"]
        expected = sum(w * terms[k] for k, w in weights.items())
        np.testing.assert_allclose(rew, expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(reward.total(terms, cfg.reward), rew, rtol=0, atol=1e-12)
        nonzero |= {k for k in weights if np.any(terms[k] != 0)}
    # the random actions exercise the penalties, not only trade
    assert {"trade", "speed", "yaw", "turn"} <= nonzero


def test_total_ignores_unweighted_terms():
    cfg = RewardConfig(weights=(("trade", 2.0),))
    terms = {"trade": np.array([0.5]), "align": np.array([100.0])}
    np.testing.assert_allclose(reward.total(terms, cfg), [1.0])


# ---------------------------------------------------------------------------------------------------
# Smoothness penalties: beta inside the power, exponent 1.5


def test_smoothness_hand_values_single():
    cfg = RewardConfig()  # beta 0.1 / 0.1 / 0.1
    p_speed, p_yaw, p_turn = reward.smoothness(np.array(1.0), np.array(0.5), np.array(1.0), cfg)
    assert float(p_speed) == pytest.approx(0.1 ** 1.5, abs=1e-12)  # (0.1 * 1)^1.5 = 0.0316228
    assert float(p_speed) == pytest.approx(0.0316228, abs=1e-7)
    assert float(p_yaw) == pytest.approx(0.0111803, abs=1e-7)  # (0.1 * 0.5)^1.5 = 0.05^1.5
    assert float(p_turn) == pytest.approx(0.0316228, abs=1e-7)  # (0.1 * 1 * 1)^1.5
    # half speed, half reversal: (0.1 * 0.5 * 0.5)^1.5 = 0.025^1.5 = 0.0039528
    _, _, p_turn = reward.smoothness(np.array(0.5), np.array(0.0), np.array(0.5), cfg)
    assert float(p_turn) == pytest.approx(0.0039528, abs=1e-7)
    # beta outside the power would give 0.1 * 1^1.5 = 0.1: make sure it is not that
    assert float(reward.smoothness(np.array(1.0), np.array(0.0), np.array(0.0), cfg)[0]) < 0.05


def test_smoothness_hand_values_multi():
    cfg = resolve("paper-multi").reward  # beta 0.01 / 0.01 / 0.02
    p_speed, p_yaw, p_turn = reward.smoothness(np.array(1.0), np.array(1.0), np.array(1.0), cfg)
    assert float(p_speed) == pytest.approx(0.001, abs=1e-12)  # 0.01^1.5 = 0.001
    assert float(p_yaw) == pytest.approx(0.001, abs=1e-12)
    assert float(p_turn) == pytest.approx(0.0028284, abs=1e-7)  # 0.02^1.5


def test_penalties_in_the_simulator():
    sim = still_sim()
    # full speed forward, yaw command 0.5: v = 45 m/s = v_max, |theta| / theta_max = 0.5
    a = np.array([[[1.0, 0.0, 0.0, 1.0, 0.5]]])
    _, _, _, _, info = sim.step(a)
    t = info["reward_terms"]
    assert t["speed"][0] == pytest.approx(0.0316228, abs=1e-7)  # (0.1 * 1)^1.5
    assert t["yaw"][0] == pytest.approx(0.0111803, abs=1e-7)  # (0.1 * 0.5)^1.5
    assert t["turn"][0] == 0.0  # the previous direction was zero
    # the first step turned the camera by 0.25 * 45 = 11.25 deg; the action frame is the current camera
    # frame, so one more forward step at theta = 0 (reversal 0), then backward: u_t = -u_t-1 exactly
    sim.step(np.array([[[1.0, 0.0, 0.0, 1.0, 0.0]]]))
    _, _, _, _, info = sim.step(np.array([[[-1.0, 0.0, 0.0, 1.0, 0.0]]]))
    # reversal = max(0, -<u_t, u_t-1>) = 1 -> (0.1 * 1 * 1)^1.5 = 0.0316228
    assert info["reward_terms"]["turn"][0] == pytest.approx(0.0316228, abs=1e-7)
    assert info["reward_terms"]["yaw"][0] == 0.0
    # hovering: no speed penalty (v = 0) whatever a_v says
    _, _, _, _, info = sim.step(np.array([[[0.0, 0.0, 0.0, 1.0, 0.0]]]))
    assert info["reward_terms"]["speed"][0] == 0.0


# ---------------------------------------------------------------------------------------------------
# Proximity


def test_proximity_hand_values():
    # c = 1 - d / R; (e^(k c) - 1) / (e^k - 1)
    assert float(reward.proximity(np.array(0.0), 15.0, 1.5)) == pytest.approx(1.0)
    assert float(reward.proximity(np.array(15.0), 15.0, 1.5)) == 0.0
    assert float(reward.proximity(np.array(40.0), 15.0, 1.5)) == 0.0
    # d = 7.5, R = 15, k = 1.5: c = 0.5; (e^0.75 - 1) / (e^1.5 - 1) = 1.1170000 / 3.4816891 = 0.3208213
    assert float(reward.proximity(np.array(7.5), 15.0, 1.5)) == pytest.approx(0.3208213, abs=1e-7)
    # drone-drone: d = 30, R = 60, k = 1: c = 0.5; (e^0.5 - 1) / (e - 1) = 0.6487213 / 1.7182818 = 0.3775407
    assert float(reward.proximity(np.array(30.0), 60.0, 1.0)) == pytest.approx(0.3775407, abs=1e-7)


def test_prox_animal_term_in_the_simulator():
    # no response (tau 1): the animal would otherwise flee 1.2 m and change the distance
    sim = still_sim("paper-multi", drones="D2", **{"response.tau_avoid": 1.0, "response.tau_flee": 1.0})
    # drone 7.5 m above the animal: prox_animal = 0.3208213; it is > 5 m so not hard
    place(sim, (0.0, 0.0, 7.5), 0.0)
    _, rew, term, _, info = sim.step(hover())
    assert info["reward_terms"]["prox_animal"][0] == pytest.approx(0.3208213, abs=1e-6)
    assert info["reward_terms"]["hard"][0] == 0.0
    assert not term[0]
