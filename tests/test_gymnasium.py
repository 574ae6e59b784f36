"""Gymnasium conventions: every preset registered as an id (``interfaces.registration``), the batched vector entry
point, specs that rebuild the env, and the episode records beside Gymnasium's and SB3's episode statistics."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import wildsim
from wildsim.config import PRESETS
from wildsim.interfaces import registration
from wildsim.interfaces.envs import MonitoringEnv, MonitoringVectorEnv

SHORT = {"world.max_steps": 4}


def test_every_preset_is_registered_with_both_entry_points():
    assert registration.env_id("paper-single") == "wildsim/PaperSingle-v0"
    assert wildsim.GYMNASIUM_IDS == tuple(registration.env_id(p) for p in PRESETS)
    assert wildsim.GYMNASIUM_IDS == ("wildsim/PaperSingle-v0", "wildsim/PaperMulti-v0", "wildsim/Forest-v0",
                                     "wildsim/Savanna-v0")
    for preset, name in zip(PRESETS, wildsim.GYMNASIUM_IDS, strict=True):
        spec = gym.spec(name)
        assert spec.kwargs == {"preset": preset} and spec.max_episode_steps is None  # the env truncates itself
        assert spec.vector_entry_point == registration.VECTOR_ENTRY_POINT
    assert registration.register_presets() == wildsim.GYMNASIUM_IDS  # again: nothing re-registered


def test_make_passes_kwargs_through_as_overrides():
    env = gym.make("wildsim/PaperSingle-v0", behaviour="ee", **{"reward.alpha": 0.5, "world.max_steps": 7})
    cfg = env.unwrapped.cfg
    assert isinstance(env.unwrapped, MonitoringEnv)
    assert cfg.movement.behaviour == "ee" and cfg.reward.alpha == 0.5 and cfg.world.max_steps == 7
    assert env.spec.kwargs == {"preset": "paper-single", "behaviour": "ee", "reward.alpha": 0.5,
                               "world.max_steps": 7}
    assert env.unwrapped.spec.make().unwrapped.cfg == cfg  # the spec rebuilds the same env


def test_fleet_id_is_one_controller_over_stacked_arrays():
    env = gym.make("wildsim/PaperMulti-v0", **SHORT)
    d, o = env.unwrapped.cfg.n_drones, env.unwrapped.sim.obs_size
    assert d > 1 and env.observation_space.shape == (d, o) and env.action_space.shape == (d, 5)
    obs, _ = env.reset(seed=0)
    # the stacked rows are the drones' own observations, as PettingZoo's agents see them
    par = wildsim.make_parallel("paper-multi", **SHORT)
    pobs, _ = par.reset(seed=0)
    np.testing.assert_array_equal(obs, np.stack([pobs[a] for a in par.possible_agents]))
    vec = gym.make_vec("wildsim/PaperMulti-v0", num_envs=2, **SHORT)
    assert vec.single_observation_space == env.observation_space and vec.single_action_space == env.action_space


def test_check_env_passes_without_warnings_through_make_and_wildsim_make():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            check_env(gym.make("wildsim/PaperSingle-v0").unwrapped)  # spec set: render modes checked too
            check_env(wildsim.make("paper-single", behaviour="ee"))
        except RuntimeError as e:  # no GL context on this machine
            pytest.skip(str(e))
    assert wildsim.make("paper-single", behaviour="ee").spec.kwargs["behaviour"] == "ee"


@pytest.mark.parametrize("mode", ["vector_entry_point", None])
def test_make_vec_gives_the_batched_core(mode):
    vec = gym.make_vec("wildsim/PaperSingle-v0", num_envs=8, vectorization_mode=mode, behaviour="ee")
    assert isinstance(vec.unwrapped, MonitoringVectorEnv) and vec.num_envs == 8 and vec.sim.n_envs == 8
    assert vec.unwrapped.cfg.movement.behaviour == "ee" and vec.spec.id == "wildsim/PaperSingle-v0"
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (8, 20) and vec.single_observation_space.contains(obs[0])


def test_make_vec_sync_mode_copies_the_single_env():
    vec = gym.make_vec("wildsim/PaperSingle-v0", num_envs=2, vectorization_mode="sync", **SHORT)
    assert isinstance(vec, gym.vector.SyncVectorEnv)
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (2, 20)


def test_the_module_prefix_registers_without_importing_wildsim_first():
    code = ("import gymnasium as gym, sys; assert 'wildsim' not in sys.modules; "
            "env = gym.make('wildsim:wildsim/PaperSingle-v0'); print(env.unwrapped.cfg.n_drones)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "1", out.stderr[-800:]


def _run_episode(env, action):
    env.reset(seed=0)
    rewards = []
    while True:
        _, r, term, trunc, info = env.step(action)
        rewards.append(r)
        if np.all(np.asarray(term) | np.asarray(trunc)):
            return np.array(rewards), info


def test_record_episode_statistics_and_our_record_side_by_side():
    env = gym.wrappers.RecordEpisodeStatistics(gym.make("wildsim/PaperSingle-v0", **SHORT))
    rewards, info = _run_episode(env, np.zeros(5, np.float32))
    assert info["episode"]["l"] == 4 and info["episode"]["r"] == pytest.approx(rewards.sum())
    ours = info["wildsim_episode"]
    assert ours["length"] == 4 and ours["reason"] == "time_limit"
    # total_reward is the paper's: the episode's reward sum over world.max_steps
    assert ours["total_reward"] == pytest.approx(rewards.sum() / 4)


def test_vector_record_episode_statistics_and_our_record_side_by_side():
    vec = gym.wrappers.vector.RecordEpisodeStatistics(gym.make_vec("wildsim/PaperSingle-v0", num_envs=3, **SHORT))
    rewards, info = _run_episode(vec, np.zeros((3, 5), np.float32))
    np.testing.assert_array_equal(info["episode"]["l"], [4, 4, 4])
    np.testing.assert_allclose(info["episode"]["r"], rewards.sum(axis=0))
    assert info["_episode"].all() and info["_wildsim_episode"].all()
    ours = info["wildsim_episode"]
    np.testing.assert_allclose(ours["total_reward"], rewards.sum(axis=0) / 4)
    assert ours["reason"].tolist() == ["time_limit"] * 3 and ours["length"].tolist() == [4, 4, 4]


def test_vector_env_record_is_masked_where_no_episode_ended():
    vec = wildsim.make_vec("paper-single", 2, **SHORT)
    vec.reset(seed=0)
    vec.step(np.zeros((2, 5)))
    vec.sim.step_count[1] = 0  # env 1 restarts its count: only env 0 reaches the limit at step 4
    for _ in range(3):
        *_, info = vec.step(np.zeros((2, 5)))
    assert info["_wildsim_episode"].tolist() == [True, False]
    assert info["wildsim_episode"]["reason"].tolist() == ["time_limit", None]
    assert info["wildsim_episode"]["length"].tolist() == [4, 0]


def test_sb3_monitor_keeps_both_records():
    monitor = pytest.importorskip("stable_baselines3.common.monitor")
    env = monitor.Monitor(gym.make("wildsim/PaperSingle-v0", **SHORT))
    rewards, info = _run_episode(env, np.zeros(5, np.float32))
    assert info["episode"]["l"] == 4 and info["episode"]["r"] == pytest.approx(rewards.sum(), abs=1e-5)
    assert info["wildsim_episode"]["reason"] == "time_limit"
    assert env.get_episode_lengths() == [4]


def test_parallel_env_puts_the_record_under_our_key():
    env = wildsim.make_parallel("paper-multi", **SHORT)
    env.reset(seed=0)
    for _ in range(4):
        *_, infos = env.step({a: np.zeros(5, np.float32) for a in env.agents})
    assert {infos[a]["wildsim_episode"]["reason"] for a in infos} == {"time_limit"}
    assert all("episode" not in infos[a] for a in infos)
