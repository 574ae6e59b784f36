"""The Stable-Baselines3 VecEnv over the batched core (``wildsim.interfaces.sb3``), checked against SB3's own
``DummyVecEnv`` over single ``wildsim.make`` envs (the reference for SB3's conventions) and driven through SB3's own
checker, wrappers, evaluation and learners."""

from __future__ import annotations

import sys
import warnings

import numpy as np
import pytest
import torch

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecCheckNan, VecEnv, VecMonitor, VecNormalize  # noqa: E402
from stable_baselines3.common.vec_env.base_vec_env import tile_images  # noqa: E402

import wildsim  # noqa: E402
from wildsim.interfaces import sb3  # noqa: E402
from wildsim.task.episode import INFO_KEY  # noqa: E402

torch.set_num_threads(1)
# Short episodes that end both ways: the time limit (12 steps) and a lost target (3 steps' grace).
SHORT = {"world.max_steps": 12, "reward.lost_grace": 3}


def _actions(n: int, steps: int, seed: int = 0) -> np.ndarray:
    """(steps, n, 5) actions: uniformly random in the odd envs (they keep the target, to the time limit), full speed
    straight ahead in the even ones (they lose it within a few steps)."""
    act = np.random.default_rng(seed).uniform(-1, 1, (steps, n, 5)).astype(np.float32)
    act[:, ::2] = [1, 0, 0, 1, 1]
    return act


def test_is_an_sb3_vec_env_with_float32_obs():
    venv = wildsim.make_sb3(num_envs=3, seed=0, **SHORT)
    assert isinstance(venv, VecEnv) and venv.num_envs == 3
    obs = venv.reset()
    assert obs.shape == (3, venv.observation_space.shape[0]) and obs.dtype == np.float32
    assert venv.observation_space.dtype == np.float32 and venv.action_space.shape == (5,)
    obs, rew, done, infos = venv.step(np.zeros((3, 5), np.float32))
    assert obs.dtype == np.float32 and rew.dtype == np.float32 and done.dtype == bool and len(infos) == 3
    assert all(venv.observation_space.contains(o) for o in obs)


def test_sb3_check_env_passes_for_the_single_env_view():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(wildsim.make(**SHORT), warn=True)


def test_same_as_dummy_vec_env_over_single_envs():
    """obs, rewards, dones, ``TimeLimit.truncated`` and ``terminal_observation`` equal SB3's DummyVecEnv over
    ``wildsim.make`` envs seeded the same (env i: seed + i), through several auto-resets."""
    n, steps = 4, 40
    ours = wildsim.make_sb3(num_envs=n, **SHORT)
    ref = DummyVecEnv([lambda: wildsim.make(**SHORT) for _ in range(n)])
    assert ours.seed(7) == ref.seed(7) == [7, 8, 9, 10]
    np.testing.assert_array_equal(ours.reset(), ref.reset())
    ends = {"terminated": 0, "truncated": 0}
    for act in _actions(n, steps):
        o1, r1, d1, i1 = ours.step(act)
        o2, r2, d2, i2 = ref.step(act)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for a, b in zip(i1, i2, strict=True):
            assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
            assert ("terminal_observation" in a) == ("terminal_observation" in b)
            if "terminal_observation" in a:
                np.testing.assert_array_equal(a["terminal_observation"], b["terminal_observation"])
                assert a[INFO_KEY].keys() == b[INFO_KEY].keys()
                assert all(x == y or (x != x and y != y) for x, y in zip(a[INFO_KEY].values(), b[INFO_KEY].values(),
                                                                         strict=True))  # NaN where it is NaN
                ends["truncated" if a["TimeLimit.truncated"] else "terminated"] += 1
    assert ends["terminated"] > 0 and ends["truncated"] > 0  # both endings were exercised


def test_terminal_observation_is_the_last_observation_and_truncation_is_the_time_limit():
    """Without auto-reset (the simulator's ``autoreset=False``) the episode's last observation is ``obs``: it must
    be the VecEnv's ``terminal_observation``; ``TimeLimit.truncated`` exactly where the step count hit the limit."""
    from wildsim.sim.simulator import Simulator

    n = 3
    venv = wildsim.make_sb3(num_envs=n, seed=11, **SHORT)
    venv.reset()
    plain = Simulator(venv.cfg, n_envs=n, seed=None, autoreset=False)
    plain.reset(seed=[11, 12, 13])
    steps = np.zeros(n, int)
    live = np.ones(n, bool)
    for act in _actions(n, 12, seed=3):
        o, _, done, infos = venv.step(act)
        po, _, term, trunc, _ = plain.step(act.reshape(n, 1, 5))
        steps += 1
        for i in np.nonzero(live)[0]:
            if done[i]:
                np.testing.assert_array_equal(infos[i]["terminal_observation"], po[i, 0])
                assert infos[i]["TimeLimit.truncated"] == (steps[i] == 12) == bool(trunc[i]) != bool(term[i])
                live[i] = False
            else:
                np.testing.assert_array_equal(o[i], po[i, 0])
                assert "terminal_observation" not in infos[i] and not infos[i]["TimeLimit.truncated"]
    assert not live.any()  # every env ended within the 12-step limit


def test_same_seed_same_trajectories_and_unseeded_resets_differ():
    def roll(venv):
        out = [venv.reset()]
        for act in _actions(2, 20, seed=1):
            o, r, d, _ = venv.step(act)
            out += [o, r[:, None], d[:, None]]
        return np.concatenate([x.reshape(2, -1) for x in out], axis=1)

    a, b = wildsim.make_sb3(num_envs=2, seed=5, **SHORT), wildsim.make_sb3(num_envs=2, seed=5, **SHORT)
    np.testing.assert_array_equal(roll(a), roll(b))
    first = a.reset()
    assert not np.array_equal(first, a.reset())  # consecutive unseeded resets differ
    assert a._seeds == [None, None]  # the seed was used once
    a.seed(5)
    np.testing.assert_array_equal(roll(a), roll(wildsim.make_sb3(num_envs=2, seed=5, **SHORT)))


def test_reset_options_are_refused_by_name():
    venv = wildsim.make_sb3(num_envs=2, **SHORT)
    venv.set_options({"x": 1})
    with pytest.raises(ValueError, match="options: wildsim envs take no reset options"):
        venv.reset()


def test_attributes_methods_and_wrapped():
    venv = wildsim.make_sb3(num_envs=3, seed=0, **SHORT)
    venv.reset()
    venv.step(np.zeros((3, 5)))
    assert venv.get_attr("render_mode") == [None] * 3 and venv.render_mode is None
    assert venv.get_attr("index", indices=[0, 2]) == [0, 2]
    assert venv.get_attr("step_count") == [1, 1, 1]
    assert venv.get_attr("cfg")[0] is venv.cfg
    assert venv.has_attr("observation_space") and not venv.has_attr("no_such_thing")
    venv.set_attr("tag", "x", indices=1)
    assert venv.get_attr("tag", indices=1) == ["x"]
    with pytest.raises(AttributeError, match="'cfg' is read-only"):
        venv.set_attr("cfg", None)
    assert venv.env_method("render") == [None] * 3
    assert venv.env_is_wrapped(Monitor) == [False] * 3
    with pytest.raises(ValueError, match=r"action: expected shape \(3, 5\)"):
        venv.step(np.zeros((2, 5)))


def test_sb3_wrappers_and_evaluation_run_over_it():
    venv = VecCheckNan(VecNormalize(VecMonitor(wildsim.make_sb3(num_envs=4, seed=0, **SHORT))), raise_exception=True)
    venv.reset()
    episodes = []
    for act in _actions(4, 30):
        _, _, _, infos = venv.step(act)
        episodes += [i["episode"] for i in infos if "episode" in i]
    assert episodes and all(e["l"] <= 12 for e in episodes)  # VecMonitor's records
    model = PPO("MlpPolicy", VecMonitor(wildsim.make_sb3(num_envs=4, seed=0, **SHORT)), n_steps=8, batch_size=16,
                n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    assert model.num_timesteps == 64
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        mean, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=4)
    assert np.isfinite(mean)


def test_policy_adapter_scores_with_the_project_evaluation():
    from wildsim.sim import evaluation

    venv = wildsim.make_sb3(num_envs=2, seed=0, **SHORT)
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=16, seed=0, device="cpu")
    pol = sb3.policy(model)
    obs = np.zeros((3, 1, venv.observation_space.shape[0]), np.float32)
    np.testing.assert_array_equal(pol(obs)[:, 0], model.predict(obs[:, 0], deterministic=True)[0])
    df = evaluation.run_episodes(venv.cfg, pol, episodes=3)
    assert list(df["seed"]) == [42, 43, 44] and (df["length"] <= 12).all()


def test_render_tiles_every_env_frame():
    venv = wildsim.make_sb3(num_envs=2, seed=0, render_mode="rgb_array", **SHORT)
    venv.reset()
    frames = venv.get_images()
    assert len(frames) == 2 and frames[0].dtype == np.uint8 and frames[0].shape[2] == 3
    np.testing.assert_array_equal(venv.render(), tile_images(frames))  # SB3's tiling of the envs' frames
    h, w, _ = frames[0].shape
    assert venv.render().shape == (2 * h, w, 3)  # two frames: a 2 x 1 grid
    venv.close()


def test_step_info_gives_the_single_envs_info():
    n = 2
    ours = wildsim.make_sb3(num_envs=n, seed=3, step_info=True, **SHORT)
    one = wildsim.make(**SHORT)
    ours.reset()
    one.reset(seed=3)
    act = _actions(n, 1)[0]
    _, _, _, infos = ours.step(act)
    _, _, _, _, info = one.step(act[0])
    assert set(infos[0]) == set(info) | {"TimeLimit.truncated"}
    assert infos[0]["reward_terms"] == info["reward_terms"]


def test_missing_sb3_names_the_extra(monkeypatch):
    monkeypatch.setattr(sb3, "_CLASS", None)
    monkeypatch.setitem(sys.modules, "stable_baselines3.common.vec_env", None)
    with pytest.raises(ImportError, match=r"wildsim\[sb3\]"):
        wildsim.make_sb3(num_envs=1)


def test_bad_render_mode_is_named():
    with pytest.raises(ValueError, match="render_mode"):
        wildsim.make_sb3(num_envs=1, render_mode="human")


def test_the_pages_example_runs():
    import re
    from pathlib import Path

    page = Path(__file__).resolve().parent.parent / "docs" / "sb3.md"
    blocks = re.findall(r"```python\n(.*?)```", page.read_text(), re.S)
    assert len(blocks) == 1
    scope: dict = {}
    exec(compile(blocks[0], str(page), "exec"), scope)  # noqa: S102 - our own documentation
    assert scope["model"].num_timesteps == 8192
    assert list(scope["scores"]["seed"]) == [42, 43] and scope["scores"]["total_reward"].between(0, 1).all()


@pytest.mark.slow
def test_train_sb3_runs_at_a_tiny_budget(tmp_path):
    """``python -m train.sb3`` end to end, both algorithms, a few hundred steps and two paired episodes."""
    import json

    from wildsim.train import sb3 as run

    for algo in ("ppo", "sac"):
        out = tmp_path / algo
        summary = run.main(["--algo", algo, "--envs", "8", "--total-steps", "512", "--eval-episodes", "2",
                            "--set", "world.max_steps=64", "--out", str(out)])
        saved = json.loads((out / "summary.json").read_text())
        assert saved["result"] == summary["result"] and saved["total_steps"] >= 512
        assert saved["result"]["paired"]["episodes"] == 2 and {"sb3", "baseline"} <= set(saved["result"])
        assert (out / "episodes.csv").is_file() and (out / "progress.csv").is_file()


def test_a_fleet_is_one_controller_and_gymnasium_ids_are_accepted():
    venv = wildsim.make_sb3("wildsim/PaperMulti-v0", num_envs=3, seed=0, **{"world.max_steps": 5})
    d = venv.cfg.n_drones
    assert venv.reset().shape == (3, d, venv.sim.obs_size) and venv.action_space.shape == (d, 5)
    for _ in range(5):
        _, _, done, infos = venv.step(np.zeros((3, d, 5), np.float32))
    assert done.all() and infos[0]["terminal_observation"].shape == (d, venv.sim.obs_size)
    assert all(i["TimeLimit.truncated"] for i in infos)
