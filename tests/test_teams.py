"""Fleets' make-up: random team assignment (the paper's Table 5: "morphologies are randomly assigned to drones at
each episode") and the spawn of drones that share a target (``world.drone_spawn``)."""

from __future__ import annotations

import numpy as np
import pytest

from wildsim.config import DRONE_TYPES, ConfigError, resolve
from wildsim.core.geometry import norm
from wildsim.sim.simulator import Simulator
from wildsim.task import disturbance

MIXED = "random:D1,D2,D3"


def mixed_sim(n_envs=32, seed=0, **over):
    return Simulator(resolve("paper-multi", drones=MIXED, **over), n_envs=n_envs, seed=seed)


def test_random_team_parses_from_the_drones_value():
    cfg = resolve("paper-multi", drones=MIXED)
    assert cfg.team_assignment == "random"
    assert [t.name for t in cfg.drones] == ["D1", "D2", "D3"]
    assert resolve("paper-multi", drones="D1,D2,D3").team_assignment == "fixed"
    with pytest.raises(ConfigError, match="unknown drone type 'D9'"):
        resolve("paper-multi", drones="random:D1,D9")
    with pytest.raises(ConfigError, match="team_assignment"):
        resolve("paper-multi", team_assignment="shuffled")


def test_each_episode_deals_a_permutation_and_its_constants_follow():
    sim = mixed_sim()
    names = sim.drone_types  # (E, D)
    assert sorted(map(tuple, np.sort(names, axis=1))) == [("D1", "D2", "D3")] * sim.n_envs
    assert len({tuple(r) for r in names}) > 1  # not the same deal everywhere
    lay = sim.layout
    for e in range(sim.n_envs):
        for d in range(3):
            t = DRONE_TYPES[names[e, d]]
            assert sim.consts.ed.range[e, d] == t.view_range
            assert sim.consts.ed.v_max[e, d] == t.v_max
            assert sim.consts.eda.half_hfov[e, d, 0] == pytest.approx(np.radians(t.hfov_deg) / 2.0)
            assert sim.multiplier[e, 0, d] == t.multiplier
            assert sim.obs[e, d, lay.index("range")] == pytest.approx(t.view_range / 280.0)
            assert sim.obs[e, d, lay.index("hfov")] == pytest.approx(t.hfov_deg / 180.0)
            # each drone starts at its own type's stand-off distance from its target
            dist = float(norm(sim.drones.pos[e, d] - sim.animals.pos[e, sim.target[d]]))
            assert t.spawn_min - 1e-9 <= dist <= t.spawn_max + 1e-9


def test_the_deal_is_seeded_and_redrawn_at_every_reset():
    a, b = mixed_sim(seed=5), mixed_sim(seed=5)
    np.testing.assert_array_equal(a.team, b.team)
    first = a.team.copy()
    a.reset(seed=[100 + i for i in range(a.n_envs)])
    assert (a.team != first).any()
    a.reset(seed=5)
    np.testing.assert_array_equal(a.team, first)
    # auto-reset deals afresh too: 3-step episodes, 40 steps
    sim = mixed_sim(n_envs=4, **{"world.max_steps": 3})
    seen = {tuple(sim.team[0])}
    for _ in range(40):
        sim.step(np.zeros((4, 3, 5)))
        seen.add(tuple(sim.team[0]))
    assert len(seen) > 1


def test_disturbance_uses_the_dealt_multiplier():
    sim = mixed_sim(n_envs=8)
    args = (sim.drones.pos, sim.drones.vel + 3.0, sim.animals.pos, sim.animals.heading, sim.flight.still_speed,
            sim.cfg.disturbance)
    base = disturbance.of_fleet(*args, np.ones(3))[0]  # (E, A, D) of multiplier-1 drones
    dealt = disturbance.of_fleet(*args, sim.multiplier)[0]
    mult = np.array([[DRONE_TYPES[n].multiplier for n in row] for row in sim.drone_types])  # (E, D)
    np.testing.assert_allclose(dealt, np.clip(base * mult[:, None, :], 0.0, 1.0), rtol=1e-12)
    assert (base > 0).all()


def test_snapshot_keeps_the_deal():
    sim = mixed_sim(n_envs=6, **{"world.max_steps": 5})
    rng = np.random.default_rng(1)
    for _ in range(7):
        sim.step(rng.uniform(-1, 1, (6, 3, 5)))
    state = sim.get_state()
    other = mixed_sim(n_envs=6, seed=99, **{"world.max_steps": 5})
    other.set_state(state)
    np.testing.assert_array_equal(other.team, sim.team)
    np.testing.assert_array_equal(other.consts.ed.range, sim.consts.ed.range)
    np.testing.assert_array_equal(other.multiplier, sim.multiplier)
    for _ in range(12):
        a = rng.uniform(-1, 1, (6, 3, 5))
        o1, r1, *_ = sim.step(a)
        o2, r2, *_ = other.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)


def test_fixed_teams_keep_the_config_order():
    sim = Simulator(resolve("paper-multi", drones="D1,D2,D3"), n_envs=4, seed=0)
    assert (sim.drone_types == np.array(["D1", "D2", "D3"])).all()
    sim.reset(seed=9)
    assert (sim.team == np.arange(3)).all()


# ---------------------------------------------------------------------------------------------------
# Spawn of drones sharing a target


def test_spread_spawn_puts_drones_sharing_a_target_around_it():
    # no yaw jitter: the three drones' horizontal bearings from the animal are exactly 120 deg apart
    cfg = resolve("paper-multi", drones="D2,D2,D2", **{"world.drone_spawn": "spread", "world.drone_spawn_yaw_deg": 0.0})
    sim = Simulator(cfg, n_envs=3, seed=0)
    rel = sim.drones.pos - sim.animals.pos[:, :1]  # (E, D, 3)
    bearing = np.degrees(np.arctan2(rel[..., 1], rel[..., 0]))
    gaps = np.sort((bearing - bearing[:, :1]) % 360.0, axis=1)
    np.testing.assert_allclose(gaps, np.tile([0.0, 120.0, 240.0], (3, 1)), atol=1e-9)


def test_spread_changes_nothing_for_drones_alone_on_their_targets():
    over = {"n_animals": 2, "drones": "D2,D2"}
    a = Simulator(resolve("paper-multi", **over), n_envs=4, seed=3)
    b = Simulator(resolve("paper-multi", **over, **{"world.drone_spawn": "spread"}), n_envs=4, seed=3)
    np.testing.assert_array_equal(a.drones.pos, b.drones.pos)


def test_an_infeasible_same_side_spawn_is_refused_at_construction():
    # three D1 drones on one side of one animal: about 1 in 10,000 draws is safe (25 m apart)
    with pytest.raises(ConfigError, match="world.drone_spawn=spread"):
        Simulator(resolve("paper-multi", drones="D1,D1,D1"), n_envs=1, seed=0)
    Simulator(resolve("paper-multi", drones="D1,D1,D1", **{"world.drone_spawn": "spread"}), n_envs=1, seed=0)
