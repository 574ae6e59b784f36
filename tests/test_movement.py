"""Animal movement: CRW kernel statistics, EE / POI / LPOI behaviour switches, and the response layer
(``parameters.md``, Movement models and Disturbance / Response)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wildsim.config import resolve
from wildsim.sim.simulator import Simulator
from wildsim.task import movement as mv

N = 20000  # animals for the kernel statistics


def _crw(persistence, turn_sigma, target=6.0, sigma=0.03, smooth=0.2, steps=200, burn=100, seed=0, speed0=0.0):
    """Run the kernel directly on N animals; returns (mean |turn| over all steps, speeds after burn-in (T, N))."""
    rng = np.random.default_rng(seed)
    params = np.tile(np.array([persistence, turn_sigma, target, sigma, smooth, 0.0]), (1, N, 1))
    ang = rng.uniform(-np.pi, np.pi, N)
    h = np.zeros((1, N, 3))
    h[0, :, 0], h[0, :, 1] = np.cos(ang), np.sin(ang)
    s = np.full((1, N), speed0)
    turns, speeds = [], []
    for k in range(steps):
        nh, s = mv.kernel_step(h, s, params, np.zeros((1, N, 2)), rng.standard_normal((1, N, 2)),
                               rng.standard_normal((1, N)), 12.0)
        np.testing.assert_allclose(np.linalg.norm(nh, axis=-1), 1.0, atol=1e-12)  # unit, horizontal
        assert np.all(nh[..., 2] == 0.0)
        cross = h[..., 0] * nh[..., 1] - h[..., 1] * nh[..., 0]
        turns.append(np.abs(np.arctan2(cross, np.sum(h * nh, axis=-1))))
        h = nh
        if k >= burn:
            speeds.append(s[0].copy())
    return float(np.mean(turns)), np.array(speeds)


# ---------------------------------------------------------------------------------------------------
# CRW kernel


def test_kernel_step_hand_values():
    # heading (1, 0), persistence 0.9, turn_sigma 0.1, noise (0, 3): d = (0.9, 0.3) -> unit (0.948683, 0.316228)
    # speed: (1 - 0.2) * 5 + 0.2 * 6 + 0.03 * 2 = 4 + 1.2 + 0.06 = 5.26
    params = np.array([[[0.9, 0.1, 6.0, 0.03, 0.2, 0.0]]])
    h, s = mv.kernel_step(np.array([[[1.0, 0.0, 0.0]]]), np.array([[5.0]]), params, np.zeros((1, 1, 2)),
                          np.array([[[0.0, 3.0]]]), np.array([[2.0]]), 12.0)
    np.testing.assert_allclose(h[0, 0], [0.948683, 0.316228, 0.0], atol=1e-6)
    assert s[0, 0] == pytest.approx(5.26)
    # bias: gamma 0.3 towards (0, 1), no noise: d = (0.9, 0.3) again
    params[..., mv.K_BIAS] = 0.3
    h, _ = mv.kernel_step(np.array([[[1.0, 0.0, 0.0]]]), np.array([[5.0]]), params, np.array([[[0.0, 1.0]]]),
                          np.zeros((1, 1, 2)), np.zeros((1, 1)), 12.0)
    np.testing.assert_allclose(h[0, 0], [0.948683, 0.316228, 0.0], atol=1e-6)
    # speed clamp to [0, 12]
    _, s = mv.kernel_step(np.array([[[1.0, 0.0, 0.0]]]), np.array([[11.9]]), params, np.zeros((1, 1, 2)),
                          np.zeros((1, 1, 2)), np.array([[1e4]]), 12.0)
    assert s[0, 0] == 12.0
    _, s = mv.kernel_step(np.array([[[1.0, 0.0, 0.0]]]), np.array([[0.1]]), params, np.zeros((1, 1, 2)),
                          np.zeros((1, 1, 2)), np.array([[-1e4]]), 12.0)
    assert s[0, 0] == 0.0


def test_crw_speed_statistics():
    # mean: the AR(1) fixed point is target_speed = 6 (start at 0: (0.8)^100 ~ 2e-10 left after burn-in)
    # stationary variance: Var = (1 - k)^2 Var + sigma^2 -> Var = sigma^2 / (1 - (1 - k)^2)
    #   = 0.03^2 / (1 - 0.8^2) = 0.0009 / 0.36 = 0.0025 -> std 0.05
    _, sp = _crw(0.9, 0.1)
    assert sp.mean() == pytest.approx(6.0, abs=0.002)  # standard error ~ 0.05 / sqrt(20000 * ~10) << 0.002
    assert sp[-1].std() == pytest.approx(0.05, rel=0.03)  # across N animals at one time: s.e. ~0.5 %
    # a different smooth: k = 0.5, sigma 0.1 -> std = 0.1 / sqrt(1 - 0.25) = 0.1154701
    _, sp = _crw(0.9, 0.1, sigma=0.1, smooth=0.5, steps=60, burn=50)
    assert sp[-1].std() == pytest.approx(0.1154701, rel=0.03)
    assert sp.mean() == pytest.approx(6.0, abs=0.005)


def test_crw_turning_angle():
    # |turn| = |atan2(sigma n_perp, p + sigma n_par)|; small angle: E|.| ~ (sigma / p) E|n| = (0.1 / 0.9) sqrt(2 / pi)
    #   = 0.111111 * 0.797885 = 0.088654; the 1 / (p + sigma n_par) correction (1 + sigma^2 / p^2) = 1.012346
    #   and atan's -x^3 / 3 (~ -0.0007) give ~0.0890 for p = 0.9, sigma = 0.1
    base, _ = _crw(0.9, 0.1, steps=20, burn=0)
    assert base == pytest.approx(0.0890, abs=0.0015)
    wider, _ = _crw(0.9, 0.3, steps=20, burn=0)
    stiffer, _ = _crw(1.2, 0.1, steps=20, burn=0)
    assert wider > 2.5 * base  # grows with turn_sigma (~ x3 at small angles)
    assert stiffer < base * 0.85  # shrinks with persistence (~ 0.9 / 1.2 = 0.75 at small angles)
    # no turning noise: straight line
    straight, _ = _crw(0.9, 0.0, steps=5, burn=0)
    assert straight < 1e-12  # (renormalisation rounding only)


def test_crw_mean_speed_in_the_simulator():
    # drones parked far away (no disturbance), no lost termination: the animals' mean speed tends to 6 m/s
    # and their speed std across animals to 0.05 m/s (see test_crw_speed_statistics)
    sim = Simulator(resolve("paper-single", **{"reward.lost_grace": 10**6}), n_envs=64, seed=5)
    sim.drones.pos[:] = [1e5, 1e5, 150.0]
    act = np.zeros((64, 1, 5))
    for _ in range(120):  # 0.8^120 ~ 2.5e-12 of the initial U(0, 12) speed remains
        _, _, term, trunc, info = sim.step(act)
        assert not (term | trunc).any()
        assert np.all(info["response"] == mv.CALM)
    s = sim.animals.speed[:, 0]
    assert s.mean() == pytest.approx(6.0, abs=0.03)  # s.e. 0.05 / 8
    assert 0.035 < s.std() < 0.065


# ---------------------------------------------------------------------------------------------------
# Behaviour switches (pure)


def test_update_ee_dwell_and_restart():
    # dwell 3: an encounter gives exploit with timer 3; the timer runs 2, 1, 0 -> explore at 0
    m, t = np.array([[mv.EXPLORE]], np.int8), np.array([[0]], np.int32)
    no, yes, free = np.array([[False]]), np.array([[True]]), np.array([[False]])
    seq = []
    for enc in (yes, no, no, no, no):
        m, t = mv.update_ee(m, t, enc, free, 3)
        seq.append((int(m[0, 0]), int(t[0, 0])))
    assert seq == [(1, 3), (1, 2), (1, 1), (0, 0), (0, 0)]  # exploit for 3 steps
    # any encounter restarts the timer
    m, t = np.array([[mv.EXPLOIT]], np.int8), np.array([[1]], np.int32)
    m, t = mv.update_ee(m, t, yes, free, 3)
    assert (int(m[0, 0]), int(t[0, 0])) == (1, 3)


def test_update_ee_frozen_while_fleeing():
    m, t = np.array([[mv.EXPLOIT, mv.EXPLORE]], np.int8), np.array([[2, 0]], np.int32)
    frozen = np.array([[True, True]])
    m2, t2 = mv.update_ee(m, t, np.array([[False, True]]), frozen, 100)
    np.testing.assert_array_equal(m2, m)  # no countdown, no encounter switch
    np.testing.assert_array_equal(t2, t)


def _two_pois():
    """Two POIs, (0, 0) and (100, 0); one LPOI animal at (3, 0), within arrive = 10 m of its target 0."""
    st = mv.AnimalState.empty(1, 1, 2)
    st.pos[0, 0] = [3.0, 0.0, 0.0]
    st.target[0, 0] = 0
    pois = np.array([[[0.0, 0.0], [100.0, 0.0]]])
    p = mv.PoiParams(dwell=2, arrive=10.0, n_nearest=10, learned=True, epsilon=0.3, lr=0.3)
    return st, pois, p


def test_update_poi_lpoi_value_hand_worked():
    st, pois, p = _two_pois()
    free = np.array([[False]])
    u = np.array([[0.5]])
    eps = np.array([[0.9]])  # > epsilon: greedy
    # step 1: arrives (3 m < 10 m): exploit, timer 2, gain 0 (the arrival step does not count)
    bias = mv.update_poi(st, pois, np.array([[1.0]]), np.array([[0.2]]), free, u, eps, p)
    assert (int(st.mode[0, 0]), int(st.timer[0, 0]), st.gain[0, 0]) == (mv.EXPLOIT, 2, 0.0)
    np.testing.assert_array_equal(bias, 0.0)  # no bias while exploiting
    # step 2: gain = 0 + 1 - 0.2 = 0.8; timer 1
    mv.update_poi(st, pois, np.array([[1.0]]), np.array([[0.2]]), free, u, eps, p)
    assert st.gain[0, 0] == pytest.approx(0.8)
    assert int(st.timer[0, 0]) == 1
    # step 3: gain = 0.8 + 0 - 0.5 = 0.3; timer 0 -> leave: V0 = 0 + 0.3 (0.3 - 0) = 0.09
    bias = mv.update_poi(st, pois, np.array([[0.0]]), np.array([[0.5]]), free, u, eps, p)
    assert st.value[0, 0, 0] == pytest.approx(0.09)
    assert st.value[0, 0, 1] == 0.0
    assert int(st.mode[0, 0]) == mv.EXPLORE
    assert int(st.last_target[0, 0]) == 0
    assert int(st.target[0, 0]) == 1  # POI 0 just left is excluded: the only candidate is POI 1
    np.testing.assert_allclose(bias[0, 0], [1.0, 0.0])  # unit((100, 0) - (3, 0))


def test_update_poi_frozen_keeps_state():
    st, pois, p = _two_pois()
    mv.update_poi(st, pois, np.array([[1.0]]), np.array([[0.9]]), np.array([[True]]), np.array([[0.5]]),
                  np.array([[0.5]]), p)
    assert int(st.mode[0, 0]) == mv.EXPLORE  # no arrival while fleeing
    assert int(st.timer[0, 0]) == 0


def test_choose_uniform_and_greedy():
    cands = np.array([[[4, 7, 2, -1]]])
    # 3 valid; u = 0.5 -> floor(1.5) = 1 -> 7
    assert mv.choose_uniform(cands, np.array([[0.5]]))[0, 0] == 7
    assert mv.choose_uniform(cands, np.array([[0.999]]))[0, 0] == 2
    value = np.zeros((1, 1, 8))
    value[0, 0, 2] = 0.5
    assert mv.choose_greedy(cands, value)[0, 0] == 2
    assert mv.choose_greedy(cands, np.zeros((1, 1, 8)))[0, 0] == 4  # ties: the nearest (first)
    assert mv.choose_uniform(np.full((1, 1, 3), -1), np.array([[0.5]]))[0, 0] == -1


# ---------------------------------------------------------------------------------------------------
# Behaviour switches in the simulator


def _far_sim(behaviour, n_envs=32, seed=1):
    sim = Simulator(resolve("paper-single", behaviour=behaviour, **{"reward.lost_grace": 10**6}), n_envs=n_envs,
                    seed=seed)
    sim.drones.pos[:] = [1e5, 1e5, 150.0]  # no disturbance
    return sim


def _runs(mask):
    """Lengths of complete True runs (starting and ending inside the window) of a (T,) bool array."""
    d = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    starts, ends = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]
    return [int(e - s) for s, e in zip(starts, ends, strict=True) if s > 0 and e < len(mask)]


def test_ee_switches_to_exploit_and_back():
    sim = _far_sim("ee")
    act = np.zeros((sim.n_envs, 1, 5))
    modes = []
    for _ in range(500):
        _, _, term, trunc, _ = sim.step(act)
        assert not (term | trunc).any()
        modes.append(sim.animals.mode[:, 0].copy())
    modes = np.array(modes)  # (T, E)
    assert (modes == mv.EXPLOIT).any() and (modes == mv.EXPLORE).any()
    assert (modes == mv.EXPLOIT).any(axis=0).sum() >= 8  # many envs meet resources in 50 s
    runs = [r for e in range(sim.n_envs) for r in _runs(modes[:, e] == mv.EXPLOIT)]
    assert runs, "no exploit bout started and ended within 500 steps"
    # a bout lasts at least the dwell of 10 s = 100 steps (more if re-encounters restart the timer)
    assert min(runs) >= 100
    assert 100 in runs or min(runs) == 100


def test_poi_animals_reach_pois_and_dwell():
    sim = _far_sim("poi")
    act = np.zeros((sim.n_envs, 1, 5))
    modes, arrivals = [], []
    for _ in range(700):
        before = sim.animals.pos[:, 0, :2].copy()
        prev_mode = sim.animals.mode[:, 0].copy()
        sim.step(act)
        an = sim.animals
        m = an.mode[:, 0].copy()
        modes.append(m)
        for e in np.nonzero((prev_mode == mv.EXPLORE) & (m == mv.EXPLOIT))[0]:
            arrivals.append(np.linalg.norm(before[e] - sim.pois[e, an.target[e, 0]]))
        # while exploring an animal always has a target POI
        assert np.all(an.target[m == mv.EXPLORE, 0] >= 0)
    modes = np.array(modes)
    assert (modes == mv.EXPLOIT).any()
    assert len(arrivals) >= 3
    assert max(arrivals) < sim.cfg.movement.arrive_m  # switched within 10 m (position before the move)
    runs = [r for e in range(sim.n_envs) for r in _runs(modes[:, e] == mv.EXPLOIT)]
    assert runs and set(runs) == {100}  # dwell exactly 10 s = 100 steps


def test_lpoi_values_change_after_visits():
    sim = _far_sim("lpoi")
    assert np.all(sim.animals.value == 0.0)  # values start at 0 each episode
    act = np.zeros((sim.n_envs, 1, 5))
    modes = []
    for _ in range(700):
        sim.step(act)
        modes.append(sim.animals.mode[:, 0].copy())
    modes = np.array(modes)
    runs = [r for e in range(sim.n_envs) for r in _runs(modes[:, e] == mv.EXPLOIT)]
    assert runs and set(runs) == {150}  # LPOI dwell 15 s
    changed = (sim.animals.value != 0.0).any(axis=-1)[:, 0]
    assert changed.sum() >= 5
    # the values start at 0 again in a new episode
    sim.reset()
    assert np.all(sim.animals.value == 0.0)


# ---------------------------------------------------------------------------------------------------
# Response layer


def test_response_state_thresholds():
    total = np.array([0.3, 0.55, 0.75, 0.45])
    single = np.array([0.3, 0.3, 0.3, 0.45])
    np.testing.assert_array_equal(mv.response_state(total, single, 0.5, 0.7, False),
                                  [mv.CALM, mv.AVOID, mv.FLEE, mv.CALM])
    # fleets: avoid on max(D, D_single) > 0.4 -> 0.45 avoids; flee still on D_total
    np.testing.assert_array_equal(mv.response_state(total, single, 0.4, 0.7, True),
                                  [mv.CALM, mv.AVOID, mv.FLEE, mv.AVOID])
    np.testing.assert_array_equal(mv.response_state(np.array([0.7, 0.5]), np.zeros(2), 0.5, 0.7, False),
                                  [mv.AVOID, mv.CALM])  # strict inequalities


def test_apply_response_flee_and_avoid():
    heading = np.array([[[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]]])
    speed = np.array([[3.0, 3.0, 3.0]])
    resp = np.array([[mv.CALM, mv.AVOID, mv.FLEE]], np.int8)
    escape = np.array([[[0.6, 0.0, -0.8], [1.0, 0.0, 0.0], [0.6, 0.0, -0.8]]])
    h, s, move = mv.apply_response(heading, speed, resp, escape, 0.5, True, 12.0)
    np.testing.assert_allclose(h[0, 0], [0, 1, 0])  # calm: unchanged
    assert s[0, 0] == 3.0
    # flee: horizontal part of (0.6, 0, -0.8) -> (1, 0, 0); speed 12
    np.testing.assert_allclose(h[0, 2], [1, 0, 0])
    assert s[0, 2] == 12.0
    # avoid: 0.5 (0, 1) + 0.5 (1, 0) = (0.5, 0.5) -> (0.707107, 0.707107); speed unchanged
    np.testing.assert_allclose(h[0, 1], [0.707107, 0.707107, 0], atol=1e-6)
    np.testing.assert_allclose(move[0, 1], [0.707107, 0.707107, 0], atol=1e-6)
    assert s[0, 1] == 3.0
    # not renormalised: the displacement is (0.5, 0.5), length 0.707 < 1; the heading is still unit
    h, s, move = mv.apply_response(heading, speed, resp, escape, 0.5, False, 12.0)
    np.testing.assert_allclose(move[0, 1], [0.5, 0.5, 0])
    np.testing.assert_allclose(h[0, 1], [0.707107, 0.707107, 0], atol=1e-6)


def _response_sim(behaviour="crw", **over):
    # speed 6 is the noiseless AR(1) fixed point; no turning noise: without a drone the animal walks straight
    return Simulator(resolve("paper-single", behaviour=behaviour, **{
        "movement.crw.speed_sigma": 0.0, "movement.crw.turn_sigma": 0.0,
        "movement.explore.speed_sigma": 0.0, "movement.explore.turn_sigma": 0.0,
        "movement.exploit.speed_sigma": 0.0, "movement.exploit.turn_sigma": 0.0,
        "movement.exploit.target_speed": 6.0, **over}), n_envs=1, seed=0)


def _place(sim, rel, heading=(0.0, 1.0, 0.0), speed=6.0):
    sim.animals.pos[0, 0] = [0.0, 0.0, 0.0]
    sim.animals.heading[0, 0] = heading
    sim.animals.speed[0, 0] = speed
    sim.drones.pos[0, 0] = rel
    sim.drones.yaw[0, 0] = math.pi  # facing the animal from +x


def test_flee_in_the_simulator():
    sim = _response_sim()
    # rel = (10, 0, 5): s = 10/80 + 5/60 = 0.208333, gate = 0.811936, elevation 26.6 deg (g_angle 0), beside:
    # delta = 0.811936 > 0.7 -> flee at 12 m/s along the horizontal of (animal - drone) = (-1, 0, 0)
    _place(sim, (10.0, 0.0, 5.0))
    _, _, _, _, info = sim.step(np.zeros((1, 1, 5)))
    assert info["disturbance"][0, 0] == pytest.approx(0.811936, abs=1e-6)
    assert info["response"][0, 0] == mv.FLEE
    assert sim.animals.speed[0, 0] == 12.0
    np.testing.assert_allclose(sim.animals.heading[0, 0], [-1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(sim.animals.pos[0, 0], [-1.2, 0.0, 0.0], atol=1e-12)  # 12 m/s * 0.1 s


@pytest.mark.parametrize("renormalise, expected", [
    # heading (0, 1), escape (-1, 0): blend (-0.5, 0.5); renormalised: 0.6 m along (-0.707107, 0.707107)
    (True, (-0.424264, 0.424264)),
    # not renormalised: 6 m/s * 0.1 s * (-0.5, 0.5) = (-0.3, 0.3): length 0.424 m < 0.6 m
    (False, (-0.3, 0.3)),
])
def test_avoid_in_the_simulator(renormalise, expected):
    sim = _response_sim(**{"response.renormalise_avoid": renormalise})
    # rel = (40, 0, 0): delta = 0.628226 (see test_disturbance), 0.5 < D <= 0.7 -> avoid
    _place(sim, (40.0, 0.0, 0.0))
    _, _, _, _, info = sim.step(np.zeros((1, 1, 5)))
    assert info["disturbance"][0, 0] == pytest.approx(0.628226, abs=1e-6)
    assert info["response"][0, 0] == mv.AVOID
    np.testing.assert_allclose(sim.animals.pos[0, 0, :2], expected, atol=1e-6)
    np.testing.assert_allclose(sim.animals.heading[0, 0], [-0.707107, 0.707107, 0.0], atol=1e-6)
    assert sim.animals.speed[0, 0] == pytest.approx(6.0)


def test_fleeing_freezes_ee_timers_in_the_simulator():
    sim = _response_sim("ee", **{"reward.lost_grace": 10**6})
    _place(sim, (10.0, 0.0, 5.0))  # flee, see test_flee_in_the_simulator
    sim.animals.mode[0, 0] = mv.EXPLOIT
    sim.animals.timer[0, 0] = 50
    for _ in range(3):
        sim.drones.pos[0, 0] = sim.animals.pos[0, 0] + [10.0, 0.0, 5.0]  # keep the drone on the animal
        _, _, _, _, info = sim.step(np.zeros((1, 1, 5)))
        assert info["response"][0, 0] == mv.FLEE
        assert (int(sim.animals.mode[0, 0]), int(sim.animals.timer[0, 0])) == (mv.EXPLOIT, 50)
    # once the drone is gone, the timer runs again (49) or restarts at an encounter (100)
    sim.drones.pos[0, 0] = [1e5, 1e5, 150.0]
    sim.step(np.zeros((1, 1, 5)))
    assert int(sim.animals.timer[0, 0]) in (49, 100)
