"""The fleet-aware rule-based baseline (``baselines.fleet_act``): it is the single-drone baseline with one
drone, reads the world back from the observations, assigns stand-off bearings by hand-computable rules and spreads
a fleet around its target."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wildsim.config import resolve
from wildsim.core.geometry import camera_axes, view_direction
from wildsim.policies import baselines
from wildsim.sim.simulator import Simulator


def test_with_one_drone_the_fleet_baseline_is_the_single_baseline_bit_for_bit():
    cfg = resolve("paper-single", **{"world.max_steps": 40})
    sim = Simulator(cfg, n_envs=4, seed=42)
    fleet = baselines.policy(cfg)
    for _ in range(40):
        a = baselines.act(sim.obs, sim.layout)
        np.testing.assert_array_equal(fleet(sim.obs), a)
        sim.step(a)


def test_drones_alone_on_their_targets_and_far_apart_get_the_single_baseline_actions():
    # Two drones, two animals: no shared target, so no lateral command; beyond the repulsion radius the fleet
    # baseline's actions are the single baseline's, drone by drone.
    cfg = resolve("paper-multi", n_animals=2, **{"world.max_steps": 60})
    sim = Simulator(cfg, n_envs=8, seed=1)
    fleet, far_seen = baselines.policy(cfg), 0
    for _ in range(60):
        a, b = baselines.act(sim.obs, sim.layout), fleet(sim.obs)
        far = sim.obs[..., sim.layout.index("rel_norm", other=0)] * cfg.observation.other_drone_scale >= 60.0
        np.testing.assert_array_equal(b[far], a[far])
        far_seen += int(far.sum())
        sim.step(b)
    assert far_seen > 0


def test_camera_axes_rebuilt_from_the_view_direction():
    yaw = np.linspace(-3.0, 3.0, 7)
    pitch = math.radians(35.0)
    np.testing.assert_allclose(baselines.camera_axes_from_view(view_direction(yaw, pitch)), camera_axes(yaw, pitch),
                               atol=1e-12)


@pytest.mark.parametrize("drones,n_animals", [("D2,D2", 1), ("D1,D2,D3", 3)])
def test_fleet_offsets_read_the_world_back_from_the_observations(drones, n_animals):
    cfg = resolve("paper-multi", drones=drones, n_animals=n_animals)
    sim = Simulator(cfg, n_envs=6, seed=7)
    for _ in range(5):
        sim.step(baselines.act(sim.obs, sim.layout))
    r, pos = baselines.fleet_offsets(sim.obs, sim.layout, baselines.FleetScales.of(cfg))
    dp, ap = sim.drones.pos, sim.animals.pos
    vis = sim.visible[:, np.arange(sim.n_drones), sim.target]  # (E, D)
    assert vis.any()
    want = ap[:, sim.target] - dp  # (E, D, 3) drone -> its target
    np.testing.assert_allclose(r[vis], want[vis], atol=1e-2)  # float32 observations
    np.testing.assert_allclose(pos, dp[:, None, :, :] - dp[:, :, None, :], atol=1e-2)


def test_stand_off_bearing_error_by_hand():
    err = baselines.stand_off_bearing_error
    both = np.ones((2, 2), bool)
    # Two drones at bearings 0 and 0.2 rad: slots 180 deg apart, each moves (pi - 0.2) / 2 away from the other.
    b = np.array([[0.0, 0.2], [0.0, 0.2]])  # [i, j]: drone j's bearing as drone i sees it
    np.testing.assert_allclose(err(b, both), [-(math.pi - 0.2) / 2, (math.pi - 0.2) / 2])
    # Already opposite: no error; the wrap at +-pi changes nothing.
    np.testing.assert_allclose(err(np.array([[3.0, 3.0 - math.pi]] * 2), both), [0.0, 0.0], atol=1e-12)
    # Three drones at 0, 90, 180 deg. Drone 0: mean(0, 90, 180) - 120 = -30 deg; drone 1: counter-clockwise
    # offsets (270, 0, 90) -> mean 120 - 120 = 0; drone 2: (180, 270, 0) -> 150 - 120 = +30 deg. Slots -30, 90,
    # 210 deg: 120 deg apart, the order kept.
    b3 = np.radians([[0.0, 90.0, 180.0]] * 3)
    np.testing.assert_allclose(np.degrees(err(b3, np.ones((3, 3), bool))), [-30.0, 0.0, 30.0], atol=1e-9)
    # A drone that shares its target with nobody (or is left out) has no error.
    alone = np.array([[True, False], [False, True]])
    np.testing.assert_array_equal(err(b, alone), [0.0, 0.0])


def test_fleet_baseline_spreads_two_drones_around_their_target():
    # Both drones start looking at the one animal from within 40 deg of each other; circling apart they end up on
    # opposite sides, and no episode ends (no hard-limit stop, target never lost).
    cfg = resolve("paper-multi", **{"world.max_steps": 400})
    sim = Simulator(cfg, n_envs=4, seed=42, autoreset=False)
    fleet, ended = baselines.policy(cfg), np.zeros(4, bool)
    for _ in range(399):
        _, _, term, trunc, _ = sim.step(fleet(sim.obs))
        ended |= term | trunc
    assert not ended.any()
    q = (sim.drones.pos - sim.animals.pos[:, :1])[..., :2]  # (E, 2, 2) animal -> drone, horizontal
    b = np.arctan2(q[..., 1], q[..., 0])
    gap = np.degrees(np.abs(np.angle(np.exp(1j * (b[:, 0] - b[:, 1])))))
    assert (gap > 170.0).all(), gap


def _rho_by_hand(budget_per_drone: float, multiplier: float, view_range: float, pitch_deg: float) -> float:
    # Hovering on the animal's axis at elevation p (35 deg: no angle term), distance d, g = exp(-d (cos p / 80 +
    # sin p / 60)): delta = m (1 - (1 - g)(1 - 0.2 g)) = m (1.2 g - 0.2 g^2); delta = b solves to
    # g = (1.2 - sqrt(1.44 - 0.8 b / m)) / 0.4.
    b = budget_per_drone / multiplier
    g = (1.2 - math.sqrt(1.44 - 0.8 * b)) / 0.4
    p = math.radians(pitch_deg)
    return -math.log(g) / (math.cos(p) / 80.0 + math.sin(p) / 60.0) / view_range


def test_team_stand_off_by_hand():
    from wildsim.config import DisturbanceConfig

    cfg, pitch = DisturbanceConfig(), np.radians(35.0)
    one = baselines.team_stand_off(np.array([[0]]), 1, np.array([[200.0]]), np.array([[pitch]]), np.array([[1.1]]),
                                   0.24, cfg, 0.85)
    assert one[0, 0] == pytest.approx(_rho_by_hand(0.24, 1.1, 200.0, 35.0), abs=1e-6)  # 0.42: under the ratio 0.5
    # Three D2 on one animal: 1 - (1 - delta)^3 = 0.24, so each delta = 1 - 0.76^(1/3); all three share one rho.
    three = baselines.team_stand_off(np.zeros((1, 3), int), 1, np.full((1, 3), 200.0), np.full((1, 3), pitch),
                                     np.full((1, 3), 1.1), 0.24, cfg, 0.85)
    want = _rho_by_hand(1.0 - 0.76 ** (1.0 / 3.0), 1.1, 200.0, 35.0)
    np.testing.assert_allclose(three, [[want] * 3], atol=1e-6)
    assert 0.6 < want < 0.85
    # Two animals, one drone each, and three D1 on one animal (120 m range): beyond max_ratio no fraction will do.
    split = baselines.team_stand_off(np.array([[0, 1]]), 2, np.full((1, 2), 200.0), np.full((1, 2), pitch),
                                     np.full((1, 2), 1.1), 0.24, cfg, 0.85)
    np.testing.assert_allclose(split, one[:, [0, 0]], atol=0)
    d1 = baselines.team_stand_off(np.zeros((1, 3), int), 1, np.full((1, 3), 120.0), np.full((1, 3), pitch),
                                  np.ones((1, 3)), 0.24, cfg, 0.85)
    np.testing.assert_array_equal(d1, [[0.85] * 3])


def test_a_team_stands_off_where_together_it_keeps_the_animal_calm():
    # Three D2 drones on one animal at the single drone's stand-off (ratio 0.5, 100 m) push it past the fleet avoid
    # threshold all the time (-0.371, avoiding 100 % of the time, before the team stand-off); stood off together
    # they keep it calm, and no episode ends early.
    cfg = resolve("paper-multi", drones="D2,D2,D2", **{"world.max_steps": 600, "world.drone_spawn": "spread"})
    sim = Simulator(cfg, n_envs=6, seed=42, autoreset=False)
    fleet, ended, calm, dist = baselines.policy(cfg), np.zeros(6, bool), [], []
    for t in range(599):
        _, _, term, trunc, info = sim.step(fleet(sim.obs))
        ended |= term | trunc
        if t >= 200:  # after the drones have moved out to their stand-off
            calm.append(info["response"] == 0)
            dist.append(np.linalg.norm(sim.drones.pos - sim.animals.pos[:, :1], axis=-1))
    assert not ended.any()
    assert np.mean(calm) > 0.97
    assert 120.0 < np.mean(dist) < 170.0  # about 0.7 of the 200 m range (the single drone: 100 m)
