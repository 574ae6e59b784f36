"""Gymnasium, vector, PettingZoo and rsl-rl interfaces."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import wildsim


def test_gymnasium_env_checker():
    env = wildsim.make("paper-single")
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (20,) and env.observation_space.contains(obs)


def test_gymnasium_info_has_terms_and_paper_quantities():
    env = wildsim.make("paper-single", behaviour="ee")
    env.reset(seed=0)
    _, rew, _, _, info = env.step(np.zeros(5, np.float32))
    assert set(info["reward_terms"]) >= {"trade", "align", "speed", "yaw", "turn"}
    assert info["reward"] == pytest.approx(rew)
    for key in ("distance_reward", "disturbance_penalty", "disturbance", "response", "visible"):
        assert key in info


def test_gymnasium_episode_ends_and_requires_reset():
    env = wildsim.make("paper-single", **{"world.max_steps": 3})
    env.reset(seed=0)
    for _ in range(2):
        assert env.step(np.zeros(5))[3] is False
    _, _, term, trunc, info = env.step(np.zeros(5))
    rec = info["wildsim_episode"]
    assert trunc and not term and rec["length"] == 3 and rec["reason"] == "time_limit" and "episode" not in info


def test_make_gives_a_fleet_one_controller_and_rejects_a_bad_action():
    fleet = wildsim.make("paper-multi")  # as gymnasium.make("wildsim/PaperMulti-v0"): (D, O), (D, 5)
    assert fleet.action_space.shape == (fleet.cfg.n_drones, 5) and fleet.cfg.n_drones > 1
    env = wildsim.make("paper-single")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.zeros(4))
    with pytest.raises(ValueError, match="non-finite"):
        env.step(np.array([np.nan, 0, 0, 0, 0]))


def test_pettingzoo_parallel_api():
    parallel_api_test(wildsim.make_parallel("paper-multi"), num_cycles=60)
    parallel_api_test(wildsim.make_parallel("paper-multi", drones="D1,D2,D3", n_animals=2), num_cycles=30)


def test_parallel_env_team_reward_and_mixed_fleet_observation():
    env = wildsim.make_parallel("paper-multi", drones="D1,D3", n_animals=2)
    obs, _ = env.reset(seed=1)
    assert set(obs) == {"drone0", "drone1"}
    assert obs["drone0"].shape == (8 + 4 * 1 + 12 * 2,)
    lay = env.sim.layout
    # range / max range in fleet and the FOVs tell the drone types apart (D1 120 m, D3 280 m)
    assert obs["drone0"][lay.index("range")] == pytest.approx(120 / 280)
    assert obs["drone1"][lay.index("range")] == pytest.approx(1.0)
    _, rew, _, _, _ = env.step({a: np.zeros(5, np.float32) for a in env.agents})
    assert rew["drone0"] == rew["drone1"]


def test_vector_env_same_step_autoreset():
    env = wildsim.make_vec("paper-single", 4, autoreset_mode="SameStep", **{"world.max_steps": 5})
    obs, _ = env.reset(seed=10)
    assert obs.shape == (4, 20)
    for _ in range(5):
        obs, rew, term, trunc, info = env.step(np.zeros((4, 5)))
    assert trunc.all() and info["_final_obs"].all() and info["final_obs"].shape == (4,)  # SyncVectorEnv's objects
    final, ep = np.stack(info["final_obs"]), info["final_info"]["wildsim_episode"]
    assert final.shape == (4, 20) and info["_final_info"].all()
    assert np.all(ep["length"] == 5) and info["final_info"]["_wildsim_episode"].all()
    assert list(ep["reason"]) == ["time_limit"] * 4 and "episode" not in info and "wildsim_episode" not in info
    assert not np.allclose(obs, final)  # the returned observation starts the next episode


def test_vector_env_next_step_autoreset():
    env = wildsim.make_vec("paper-single", 4, **{"world.max_steps": 5})  # Gymnasium's default mode
    env.reset(seed=10)
    for _ in range(5):
        obs, rew, term, trunc, info = env.step(np.zeros((4, 5)))
    assert trunc.all() and "final_obs" not in info  # the last observation is obs itself
    assert list(info["wildsim_episode"]["reason"]) == ["time_limit"] * 4 and info["_wildsim_episode"].all()
    nobs, rew, term, trunc, info = env.step(np.ones((4, 5)))  # the reset step: the actions are ignored
    assert not (term | trunc).any() and (rew == 0).all() and not info["_reward"].any()
    assert not np.allclose(obs, nobs)
    _, _, _, _, info = env.step(np.zeros((4, 5)))
    assert (info["step"] == 1).all() and info["_step"].all()  # the new episodes' first step


def test_vector_env_batched_equals_single_env():
    vec = wildsim.make_vec("paper-single", 3)
    ov, _ = vec.reset(seed=20)
    single = wildsim.make("paper-single")
    os_, _ = single.reset(seed=21)
    np.testing.assert_array_equal(ov[1], os_)
    rng = np.random.default_rng(0)
    for _ in range(30):
        a = rng.uniform(-1, 1, (3, 5))
        ov, rv, *_ = vec.step(a)
        os_, rs, *_ = single.step(a[1])
        np.testing.assert_array_equal(ov[1], os_)
        assert rv[1] == rs


def test_rsl_rl_adapter():
    torch = pytest.importorskip("torch")
    env = wildsim.make_rsl("paper-single", 4, seed=0, **{"world.max_steps": 3})
    obs = env.get_observations()
    assert set(obs.keys()) == {"policy", "critic"} and obs["policy"].shape == (4, 20)
    assert env.num_actions == 5 and env.max_episode_length == 3 and env.episode_length_buf.shape == (4,)
    for _ in range(3):
        obs, rew, dones, extras = env.step(torch.zeros(4, 5))
    assert rew.shape == (4,) and dones.all() and extras["time_outs"].all()
    assert "/episode/total_reward" in extras["log"] and (env.episode_length_buf == 0).all()


def test_rgb_array_render():
    env = wildsim.make("paper-single", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.zeros(5))
    try:
        frame = env.render()
    except RuntimeError as e:  # no GL context on this machine
        pytest.skip(str(e))
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 0
    env.close()
