"""The batched simulator: determinism, resets, batched == unbatched, termination, observation layout,
visibility, kinematics, wind and the rule-based baseline."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wildsim.config import ConfigError, resolve
from wildsim.core.geometry import camera_axes
from wildsim.policies import baselines
from wildsim.sensing.line_of_sight import view
from wildsim.sim.simulator import ObsLayout, Simulator
from wildsim.world.scene import Occluder

STILL = {"movement.crw.speed_sigma": 0.0, "movement.crw.target_speed": 0.0, "movement.crw.turn_sigma": 0.0}


def hover(n_envs=1, n_drones=1):
    a = np.zeros((n_envs, n_drones, 5))
    a[..., 3] = -1.0
    return a


def _rollout(sim, actions):
    out = []
    for a in actions:
        obs, rew, term, trunc, info = sim.step(a)
        out.append((obs.copy(), rew.copy(), term.copy(), trunc.copy(), info["visible"].copy()))
    return out


# ---------------------------------------------------------------------------------------------------
# Determinism and resets


@pytest.mark.parametrize("preset", ["paper-single", "paper-multi"])
def test_determinism(preset):
    cfg = resolve(preset)
    rng = np.random.default_rng(7)
    actions = rng.uniform(-1, 1, (50, 3, cfg.n_drones, 5))
    a = Simulator(cfg, n_envs=3, seed=123)
    b = Simulator(cfg, n_envs=3, seed=123)
    np.testing.assert_array_equal(a.obs, b.obs)
    for ra, rb in zip(_rollout(a, actions), _rollout(b, actions), strict=True):
        for xa, xb in zip(ra, rb, strict=True):
            np.testing.assert_array_equal(xa, xb)
    # a different seed gives a different episode
    c = Simulator(cfg, n_envs=3, seed=124)
    assert not np.array_equal(a.animals.pos, c.animals.pos) or not np.array_equal(a.obs, c.obs)
    # reset(seed=...) replays the first episode
    a.reset(seed=123)
    b2 = Simulator(cfg, n_envs=3, seed=123)
    np.testing.assert_array_equal(a.obs, b2.obs)
    np.testing.assert_array_equal(a.animals.pos, b2.animals.pos)


def test_consecutive_resets_differ():
    sim = Simulator(resolve("paper-single"), n_envs=1, seed=0)
    starts = [sim.animals.pos[0, 0].copy()]
    drones = [sim.drones.pos[0, 0].copy()]
    for _ in range(4):
        sim.reset()
        starts.append(sim.animals.pos[0, 0].copy())
        drones.append(sim.drones.pos[0, 0].copy())
    for i in range(len(starts)):
        for j in range(i):
            assert not np.allclose(starts[i], starts[j])
            assert not np.allclose(drones[i], drones[j])
    # and through auto-reset: episodes of 5 steps each start somewhere new
    sim = Simulator(resolve("paper-single", **{"world.max_steps": 5}), n_envs=1, seed=0)
    seen = [sim.animals.pos[0, 0].copy()]
    for _ in range(3):
        for _ in range(5):
            sim.step(hover())
        seen.append(sim.animals.pos[0, 0].copy())
    assert len({tuple(np.round(p, 6)) for p in seen}) == 4


@pytest.mark.parametrize("behaviour", ["crw", "lpoi"])
def test_batched_equals_unbatched(behaviour):
    # env i of a 4-env batch seeded s is a 1-env sim seeded s + i; short episodes exercise the auto-reset
    cfg = resolve("paper-single", behaviour=behaviour, **{"world.max_steps": 25})
    seed, n = 40, 4
    batch = Simulator(cfg, n_envs=n, seed=seed)
    singles = [Simulator(cfg, n_envs=1, seed=seed + i) for i in range(n)]
    for i, s in enumerate(singles):
        np.testing.assert_array_equal(batch.obs[i], s.obs[0])
    rng = np.random.default_rng(1)
    resets = 0
    for _ in range(60):
        act = rng.uniform(-1, 1, (n, 1, 5))
        obs, rew, term, trunc, info = batch.step(act)
        resets += int((term | trunc).sum())
        for i, s in enumerate(singles):
            o1, r1, t1, u1, i1 = s.step(act[i:i + 1])
            np.testing.assert_array_equal(obs[i], o1[0])
            np.testing.assert_array_equal(rew[i], r1[0])
            assert term[i] == t1[0] and trunc[i] == u1[0]
            np.testing.assert_array_equal(info["disturbance"][i], i1["disturbance"][0])
            np.testing.assert_array_equal(batch.animals.pos[i], s.animals.pos[0])
            if behaviour == "lpoi":
                np.testing.assert_array_equal(batch.animals.value[i], s.animals.value[0])
                np.testing.assert_array_equal(batch.animals.target[i], s.animals.target[0])
    assert resets >= n  # every env reset at least once


def test_auto_reset_after_truncation():
    sim = Simulator(resolve("paper-single", **{"world.max_steps": 5}), n_envs=2, seed=3)
    start = sim.animals.pos.copy()
    rewards = []
    for k in range(5):
        obs_before = sim.obs.copy()
        obs, rew, term, trunc, info = sim.step(hover(2))
        rewards.append(rew.copy())
        if k < 4:
            assert not trunc.any() and "episode" not in info
    assert trunc.all() and not term.any()
    ep = info["episode"]
    np.testing.assert_array_equal(info["episode_ids"], [0, 1])
    np.testing.assert_array_equal(ep["length"], [5, 5])
    np.testing.assert_array_equal(ep["reason"], [3, 3])  # time_limit
    # total reward = sum of the per-step rewards / max_steps
    np.testing.assert_allclose(ep["total_reward"], np.sum(rewards, axis=0) / 5, atol=1e-12)
    # final_obs is the last observation of the finished episode, obs the fresh one
    assert info["final_obs"].shape == (2, 1, sim.obs_size)
    assert not np.array_equal(info["final_obs"], obs)
    assert np.array_equal(obs, sim.obs)
    np.testing.assert_array_equal(sim.step_count, [0, 0])
    assert not np.allclose(sim.animals.pos, start)  # new start positions
    # the final obs follows the pre-step observation of the old episode: the hovering drone's altitude is unchanged
    lay = sim.layout
    np.testing.assert_allclose(info["final_obs"][:, 0, lay.index("altitude")], obs_before[:, 0, lay.index("altitude")],
                               atol=1e-6)
    # the fresh observation sees the target (the drone spawns looking at it) and memory is fresh
    assert np.all(obs[:, 0, lay.index("visible", animal=0)] == 1.0)
    assert np.all(obs[:, 0, lay.index("since_seen", animal=0)] == 0.0)
    # and the next episode runs on
    _, _, term, trunc, info = sim.step(hover(2))
    assert not (term | trunc).any()
    np.testing.assert_array_equal(sim.step_count, [1, 1])


def test_termination_after_lost_grace():
    sim = Simulator(resolve("paper-single"), n_envs=1, seed=0)
    assert sim.cfg.reward.lost_grace == 50
    sim.animals.pos[0, 0] = [1e5, 0.0, 0.0]  # far out of range
    for k in range(1, 51):
        _, _, term, trunc, info = sim.step(hover())
        assert not info["target_visible"][0, 0]
        if k < 50:
            assert not term[0], f"terminated early at step {k}"
            assert sim.drones.lost[0, 0] == k
        else:
            assert term[0] and not trunc[0]
    assert info["episode"]["reason"][0] == 1  # lost
    assert info["episode"]["length"][0] == 50
    # total reward is divided by 2048 even though the episode ended after 50 steps
    assert info["episode"]["track_fraction"][0] == pytest.approx(50 / 2048)


def test_reset_is_not_a_lost_step():
    # a slab 2.5..3.5 m above the ground hides every animal from every drone, from the very first frame;
    # the reset itself must not count as a step without the target: every episode, the first one (after
    # the constructor's reset()) and the auto-reset ones alike, terminates at exactly the 50th step
    slab = Occluder("slab", pos=(0.0, 0.0, 3.0), size=(3000.0, 3000.0, 0.5))
    sim = Simulator(resolve("paper-single", occluders=(slab,)), n_envs=1, seed=0)
    assert not sim.visible.any()
    assert sim.drones.lost[0, 0] == 0
    lengths = []
    for _ in range(3):
        for k in range(1, 60):
            _, _, term, _, info = sim.step(hover())
            if term[0]:
                lengths.append(k)
                assert info["episode"]["length"][0] == k
                break
    assert lengths == [50, 50, 50]
    sim.reset()
    assert sim.drones.lost[0, 0] == 0


def test_lost_counter_resets_when_seen_again():
    sim = Simulator(resolve("paper-single", **STILL), n_envs=1, seed=0)
    home = sim.animals.pos[0, 0].copy()
    for _ in range(30):
        sim.animals.pos[0, 0] = [1e5, 0.0, 0.0]
        sim.step(hover())
    assert sim.drones.lost[0, 0] == 30
    sim.animals.pos[0, 0] = home  # back in view (the drone hovered where it spawned, looking at this spot)
    _, _, term, _, info = sim.step(hover())
    assert info["target_visible"][0, 0] and sim.drones.lost[0, 0] == 0 and not term[0]


def test_yawing_away_loses_the_target():
    sim = Simulator(resolve("paper-single", **STILL), n_envs=1, seed=0)
    sim.animals.speed[:] = 0.0
    act = hover()
    act[..., 4] = 1.0  # 0.25 * 90 = 22.5 deg per step: the camera spins; target in view about 45 % of the time
    n_lost = 0
    for _ in range(200):
        _, _, term, _, info = sim.step(act)
        n_lost += int(not info["target_visible"][0, 0])
        assert not term[0]  # never 50 steps in a row out of view
    assert n_lost > 50


def test_hard_safety_termination_multi():
    sim = Simulator(resolve("paper-multi"), n_envs=2, seed=0)
    assert sim.cfg.reward.terminate_on_hard
    # env 0: drone 0 teleported 2 m above animal 0 (< 5 m hard radius, still < 5 m after the animal flees 1.2 m)
    sim.drones.pos[0, 0] = sim.animals.pos[0, 0] + [0.0, 0.0, 2.0]
    _, rew, term, trunc, info = sim.step(hover(2, 2))
    assert term[0] and not trunc[0]
    assert not term[1]
    assert info["reward_terms"]["hard"][0] == 1.0 and info["reward_terms"]["hard"][1] == 0.0
    assert info["episode"]["reason"][0] == 2  # hard
    np.testing.assert_array_equal(info["episode_ids"], [0])
    # the animal flees (D > 0.7) 1.2 m along its heading (the escape (0, 0, -1) has no horizontal part), so
    # drone 0 ends hypot(2, 1.2) = 2.332381 m away: c = 1 - 2.332381 / 15 = 0.844508,
    # (e^(1.5 * 0.844508) - 1) / (e^1.5 - 1) = 2.549395 / 3.481689 = 0.732214; mean over 2 drones = 0.366107
    assert info["response"][0, 0] == 2
    assert info["reward_terms"]["prox_animal"][0] == pytest.approx(0.366107, abs=1e-5)
    assert rew[0] <= -1.5 - 0.30 * 0.366107 + 1.2 + 1e-9  # hard costs 1.5; the positive terms sum to <= 1.2


def test_hard_safety_between_drones_multi():
    sim = Simulator(resolve("paper-multi"), n_envs=1, seed=0)
    sim.drones.pos[0, 1] = sim.drones.pos[0, 0] + [3.0, 0.0, 0.0]
    _, _, term, _, info = sim.step(hover(1, 2))
    assert term[0]
    assert info["reward_terms"]["hard"][0] == 1.0
    # drone-drone proximity at 3 m: c = 1 - 3 / 60 = 0.95, (e^0.95 - 1) / (e - 1) = 1.5857 / 1.71828 = 0.922849
    assert info["reward_terms"]["prox_drone"][0] == pytest.approx(0.922849, abs=1e-5)


def test_no_hard_termination_single():
    sim = Simulator(resolve("paper-single"), n_envs=1, seed=0)
    sim.drones.pos[0, 0] = sim.animals.pos[0, 0] + [0.0, 0.0, 2.0]
    _, _, term, _, info = sim.step(hover())
    assert info["reward_terms"]["hard"][0] == 1.0  # flagged but weight 0 and no termination in paper-single
    assert not term[0]


# ---------------------------------------------------------------------------------------------------
# Observation layout


def test_observation_size_fleet():
    sim = Simulator(resolve("paper-multi", drones="D1,D2,D3", n_animals=2), n_envs=2, seed=0)
    # 8 + 4 (3 - 1) + 12 * 2 = 8 + 8 + 24 = 40
    assert sim.obs_size == 40
    assert sim.obs.shape == (2, 3, 40)
    lay = sim.layout
    assert lay.size == 40 and lay.index("is_target", animal=1) == 39 and lay.index("rel_norm", other=1) == 15
    assert ObsLayout(1, 1).size == 20
    # round-robin targets: drone d watches animal d mod 2
    np.testing.assert_array_equal(sim.obs[0, :, lay.index("is_target", animal=0)], [1, 0, 1])
    np.testing.assert_array_equal(sim.obs[0, :, lay.index("is_target", animal=1)], [0, 1, 0])
    # the drone block: range / max range (280), hfov / 180
    np.testing.assert_allclose(sim.obs[0, :, lay.index("range")], [120 / 280, 200 / 280, 1.0], atol=1e-6)
    np.testing.assert_allclose(sim.obs[0, :, lay.index("hfov")], [100 / 180, 140 / 180, 170 / 180], atol=1e-6)
    np.testing.assert_allclose(sim.obs[0, :, lay.index("alpha")], 0.55, atol=1e-6)
    # the norm of another drone's offset is |pos_k - pos_i| / 60
    d01 = np.linalg.norm(sim.drones.pos[0, 1] - sim.drones.pos[0, 0]) / 60.0
    assert sim.obs[0, 0, lay.index("rel_norm", other=0)] == pytest.approx(d01, rel=1e-5)


# ---------------------------------------------------------------------------------------------------
# Visibility


def test_visibility_matches_the_geometric_rule():
    sim = Simulator(resolve("paper-single", n_animals=3), n_envs=16, seed=2)
    rng = np.random.default_rng(0)
    both = set()
    for _ in range(40):
        _, _, _, _, info = sim.step(rng.uniform(-1, 1, (16, 1, 5)))
        vw = view(sim.drones.pos, camera_axes(sim.drones.yaw, sim.pitch), sim.animals.pos, sim.half_hfov,
                  sim.half_vfov, sim.view_range)
        np.testing.assert_array_equal(info["visible"], vw.in_fov)
        both |= set(np.unique(vw.in_fov).tolist())
    assert both == {True, False}  # both cases were exercised


def test_visibility_rule_by_hand():
    # camera at the origin, yaw 0, pitch 35 deg; hfov 140, vfov 90, range 200
    axes = camera_axes(np.zeros((1, 1)), math.radians(35.0))
    hh, hv, r = np.radians([70.0]), np.radians([45.0]), np.array([200.0])
    pts = np.array([[
        [100.0, 0.0, -70.0],  # along the view direction (1, 0, -0.7): centred
        [100.0, 0.0, 0.0],  # horizontal: v = +35 deg (<= 45)
        [100.0, 0.0, 40.0],  # v = 35 + 21.8 = 56.8 deg > 45: out
        [-100.0, 0.0, -70.0],  # behind: c_x < 0
        [300.0, 0.0, -210.0],  # centred but 366 m > 200 m
        [10.0, 60.0, -7.0],  # h = atan2(60, ~12.2) ~ 78.5 deg > 70: out
    ]])
    vw = view(np.zeros((1, 1, 3)), axes, pts, hh, hv, r)
    np.testing.assert_array_equal(vw.in_fov[0, 0], [True, True, False, False, False, False])
    assert abs(vw.v_angle[0, 0, 0]) < 1e-2 and abs(vw.h_angle[0, 0, 0]) < 1e-12
    assert vw.v_angle[0, 0, 1] == pytest.approx(math.radians(35.0))


def test_wall_occluder_blocks_the_target():
    # drone 60 m from the animal on the x axis, 42 m up, camera looking at the animal; a wall in between
    wall = Occluder("wall", pos=(30.0, 0.0, 25.0), size=(0.5, 20.0, 25.0))
    results = {}
    for name, occ, los in [("open", (), True), ("wall", (wall,), True), ("wall_no_los", (wall,), False)]:
        sim = Simulator(resolve("paper-single", occluders=occ, line_of_sight=los, **STILL), n_envs=1, seed=0)
        sim.animals.pos[0, 0] = [0.0, 0.0, 0.0]
        sim.animals.speed[0, 0] = 0.0
        sim.drones.pos[0, 0] = [60.0, 0.0, 42.0]  # elevation atan(42 / 60) = 35 deg: centred
        sim.drones.yaw[0, 0] = math.pi
        _, _, _, _, info = sim.step(hover())
        vw = view(sim.drones.pos, camera_axes(sim.drones.yaw, sim.pitch), sim.animals.pos, sim.half_hfov,
                  sim.half_vfov, sim.view_range)
        assert vw.in_fov[0, 0, 0]  # geometrically in view in every case
        results[name] = bool(info["visible"][0, 0, 0])
    assert results == {"open": True, "wall": False, "wall_no_los": True}


def test_wall_beside_the_line_of_sight_does_not_block():
    wall = Occluder("wall", pos=(30.0, 40.0, 25.0), size=(0.5, 10.0, 25.0))  # 30..50 m to the side
    sim = Simulator(resolve("paper-single", occluders=(wall,), **STILL), n_envs=1, seed=0)
    sim.animals.pos[0, 0] = [0.0, 0.0, 0.0]
    sim.animals.speed[0, 0] = 0.0
    sim.drones.pos[0, 0] = [60.0, 0.0, 42.0]
    sim.drones.yaw[0, 0] = math.pi
    _, _, _, _, info = sim.step(hover())
    assert info["visible"][0, 0, 0]


# ---------------------------------------------------------------------------------------------------
# Kinematics, altitude limits, wind


def test_kinematics_forward_step():
    sim = Simulator(resolve("paper-single"), n_envs=1, seed=0)
    p0, yaw0 = sim.drones.pos[0, 0].copy(), float(sim.drones.yaw[0, 0])
    # forward at a_v = 0: v = (0 + 1) / 2 * 45 = 22.5 m/s along the view direction; 2.25 m per step
    _, _, _, _, info = sim.step(np.array([[[1.0, 0.0, 0.0, 0.0, 0.0]]]))
    view_dir = camera_axes(np.array(yaw0), sim.pitch)[0]
    np.testing.assert_allclose(sim.drones.pos[0, 0] - p0, 2.25 * view_dir, atol=1e-9)
    # yaw command 1: theta = 90 deg, yaw <- yaw + 0.25 * 90 deg = yaw + 22.5 deg
    sim.step(np.array([[[0.0, 0.0, 0.0, -1.0, 1.0]]]))
    assert sim.drones.yaw[0, 0] == pytest.approx(yaw0 + math.radians(22.5), abs=1e-12)


def test_altitude_limits():
    sim = Simulator(resolve("paper-single", **{"reward.lost_grace": 10**6}), n_envs=2, seed=0)
    up = np.zeros((2, 1, 5))
    up[..., 2], up[..., 3] = 1.0, 1.0  # camera up axis, full speed: +45 cos 35 = 36.9 m/s vertically
    sim.drones.pos[0, 0, 2] = 149.0
    sim.drones.pos[1, 0, 2] = 1.0
    down = up.copy()
    down[..., 2] = -1.0
    act = np.concatenate([up[:1], down[1:]])
    sim.step(act)
    assert sim.drones.pos[0, 0, 2] == 150.0
    assert sim.drones.pos[1, 0, 2] == 0.0
    rng = np.random.default_rng(0)
    for _ in range(200):
        a = rng.uniform(-1, 1, (2, 1, 5))
        a[..., 2] = rng.choice([-1.0, 1.0], (2, 1))
        a[..., 3] = 1.0
        sim.step(a)
        assert np.all(sim.drones.pos[..., 2] >= 0.0) and np.all(sim.drones.pos[..., 2] <= 150.0)


def test_constant_wind_shifts_a_hovering_drone():
    sim = Simulator(resolve("paper-single", wind_kind="constant", **{"wind.speed": 5.0}), n_envs=3, seed=0)
    np.testing.assert_allclose(np.linalg.norm(sim.wind, axis=-1), 5.0)
    assert np.all(sim.wind[:, 2] == 0.0)
    for _ in range(3):
        p0 = sim.drones.pos.copy()
        sim.step(hover(3))
        # x <- x + (0 * u + wind) dt: 5 m/s * 0.1 s = 0.5 m per step along the wind
        np.testing.assert_allclose(sim.drones.pos - p0, sim.wind[:, None, :] * 0.1, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(sim.drones.pos - p0, axis=-1), 0.5, atol=1e-12)
    # no wind: hovering stays put
    calm = Simulator(resolve("paper-single"), n_envs=1, seed=0)
    p0 = calm.drones.pos.copy()
    calm.step(hover())
    np.testing.assert_array_equal(calm.drones.pos, p0)


# ---------------------------------------------------------------------------------------------------
# Rule-based baseline


def test_baseline_tracks_a_crw_animal():
    sim = Simulator(resolve("paper-single"), n_envs=1, seed=42)
    obs = sim.obs
    seen, steps = 0, 0
    for _ in range(2048):
        obs, _, term, trunc, info = sim.step(baselines.act(obs, sim.layout))
        seen += int(info["target_visible"][0, 0])
        steps += 1
        if term[0] or trunc[0]:
            break
    assert steps == 2048 and trunc[0]  # never lost for 50 steps in a row
    assert seen / steps > 0.8


def test_chasing_policy_makes_animals_flee_and_episode_records_it():
    # Fly straight at the target low and fast: the disturbance passes 0.7, the animal flees, and the
    # episode record's calm / avoid / flee fractions (of animal-steps) add up to 1.
    cfg = resolve("paper-single", **{"world.max_steps": 120})
    sim = Simulator(cfg, n_envs=4, seed=5)
    lay = sim.layout
    fled = np.zeros(4, bool)
    rec = None
    for _ in range(120):
        obs = sim.obs
        act = np.zeros((4, 1, 5))
        act[..., 0] = 1.0  # forward along the camera axis, which starts on the animal
        act[..., 3] = 1.0  # full speed
        act[..., 4] = np.clip(3.0 * obs[..., lay.index("h_angle", animal=0)], -1, 1)
        _, _, _, _, info = sim.step(act)
        fled |= (info["response"] == 2).any(axis=1)
        if "episode" in info:
            rec = info["episode"]
    assert fled.any()
    assert rec is not None
    np.testing.assert_allclose(rec["calm"] + rec["avoid"] + rec["flee"], 1.0)
    assert rec["flee"].max() > 0.0


def test_species_preset_file(tmp_path):
    import json

    from wildsim.config import SPECIES

    k = {"persistence": 0.8, "turn_sigma": 0.2, "target_speed": 4.0, "speed_sigma": 0.5, "smooth": 0.1}
    path = tmp_path / "fox.json"
    path.write_text(json.dumps({"crw": k, "explore": k, "exploit": k | {"target_speed": 1.0}, "dwell_s": 7.0,
                                "arrive_m": 20.0, "animal_kind": "mammal"}))
    cfg = resolve("paper-single", behaviour="poi", species=str(path))
    assert cfg.movement.exploit.target_speed == 1.0 and cfg.movement.poi_dwell_s == 7.0
    assert cfg.movement.poi_explore.bias == 0.2  # species presets use bias 0.2
    assert set(SPECIES) == {"jackal", "pigeon", "lapwing"}
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ConfigError, match="bad.json"):
        resolve("paper-single", species=str(bad))
    with pytest.raises(ConfigError, match="neither a preset"):
        resolve("paper-single", species="unicorn")


def test_unsafe_spawn_raises_a_clear_error(monkeypatch):
    # Two drones on one animal that spawn 1-2 m from it cannot keep 25 m from the animal: refused at construction
    from wildsim.config import ConfigError, DroneType
    from wildsim.task import spawn

    near = DroneType("near", spawn_min=1.0, spawn_max=2.0)
    cfg = resolve("paper-multi", drones=[near, near], **{"world.safe_tries": 3})
    with pytest.raises(ConfigError, match=r"only 0\.00% of start draws are safe"):
        Simulator(cfg, n_envs=1, seed=0)
    # and should a reset still find no safe start (the construction-time estimate let it through), it says so
    monkeypatch.setattr(spawn, "check_feasible", lambda spec: None)
    with pytest.raises(RuntimeError, match="no safe spawn in 3 tries"):
        Simulator(cfg, n_envs=1, seed=0)


def test_gusty_wind_varies_and_reverts_to_its_base():
    cfg = resolve("paper-single", wind_kind="gusty", **{"wind.speed": 5.0})
    sim = Simulator(cfg, n_envs=8, seed=0)
    hover = np.zeros((8, 1, 5))
    hover[..., 3] = -1.0
    speeds = []
    for _ in range(300):
        sim.step(hover)
        speeds.append(np.linalg.norm(sim.wind[:, :2], axis=1))
    speeds = np.array(speeds)
    # AR(1) around a 5 m/s base with sigma 0.5 and retention 0.9: stationary std 0.5 / sqrt(1 - 0.81) = 1.15
    assert 3.5 < speeds[100:].mean() < 6.5
    assert speeds[100:].std() > 0.3


def test_another_animal_on_the_line_of_sight_blocks_the_target():
    # Two animals: the second stands halfway along the segment from a camera 0.72 m up to the first, where
    # the segment is 0.36 m up, the height of the mammal's torso: the ray to animal 0 hits animal 1's body
    # first (not visible); the ray to animal 1 reaches it (visible).
    sim = Simulator(resolve("paper-single", n_animals=2), n_envs=1, seed=0)
    cam = np.array([[[0.0, 0.0, 0.72]]])
    animals = np.array([[[40.0, 0.0, 0.0], [20.0, 0.0, 0.0]]])
    clear = sim.los.clear(np.array([0]), cam, animals, np.ones((1, 1, 2), bool))
    assert not clear[0, 0, 0] and clear[0, 0, 1]
    # With one animal the lone animal is every ray's target: the same scene without animal 1 is clear.
    one = Simulator(resolve("paper-single"), n_envs=1, seed=0)
    assert one.los.clear(np.array([0]), cam, animals[:, :1], np.ones((1, 1, 1), bool))[0, 0, 0]


def test_static_and_per_env_rays_agree():
    # One drone and one animal: only static occluders can block, so all rays go to one simulation. The
    # same positions through per-env simulations (forced) must give the same answers, wall or not.
    from wildsim.sensing.line_of_sight import LineOfSight

    wall = Occluder("wall", (30.0, 0.0, 10.0), (1.0, 20.0, 30.0))
    sim = Simulator(resolve("paper-single", occluders=(wall,)), n_envs=64, seed=0)
    assert sim.los.static
    rng = np.random.default_rng(1)
    cam = np.concatenate([rng.uniform(-10, 70, (64, 1, 2)), rng.uniform(1, 60, (64, 1, 1))], -1)
    animals = np.concatenate([rng.uniform(-10, 70, (64, 1, 2)), np.zeros((64, 1, 1))], -1)
    ids = np.arange(64)
    cand = np.ones((64, 1, 1), bool)
    fast = sim.los.clear(ids, cam, animals, cand)
    i = sim.ids
    slow = LineOfSight(sim.model, 64, i.drone_body, i.drone_mocap, i.animal_body, i.animal_mocap, share_static=False)
    assert not slow.static
    np.testing.assert_array_equal(fast, slow.clear(ids, cam, animals, cand))
    assert 0 < fast.sum() < 64  # the wall blocks some and not others
    sub = np.array([3, 10, 40])
    np.testing.assert_array_equal(sim.los.clear(sub, cam[sub], animals[sub], cand[sub]), fast[sub])
