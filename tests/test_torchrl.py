"""The TorchRL env (``wildsim.interfaces.torchrl``): TorchRL's own ``check_env_specs``, its rollouts with partial
resets, seeding, and the same episodes as the Gymnasium vector env."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

import wildsim
from wildsim.task.episode import REASON

MAX_STEPS = 5


@pytest.mark.parametrize("preset", ["paper-single", "paper-multi"])
def test_check_env_specs(preset):
    env = wildsim.make_torchrl(preset, num_envs=3, seed=0, **{"world.max_steps": 2})  # episodes end inside the check
    check_env_specs(env, break_when_any_done="both")
    assert env.batch_size == torch.Size([3])


def test_specs_single_drone():
    env = wildsim.make_torchrl("paper-single", num_envs=4)
    obs = env.observation_spec["observation"]
    assert obs.shape == (4, wildsim.ObsLayout(1, 1).size) and obs.dtype == torch.float32
    act = env.action_spec
    assert act.shape == (4, 5) and act.dtype == torch.float32
    assert torch.all(act.space.low == -1) and torch.all(act.space.high == 1)
    assert env.reward_spec.shape == (4, 1) and env.reward_spec.dtype == torch.float32
    assert set(env.done_keys) == {"done", "terminated", "truncated"}
    assert env.observation_spec["wildsim_episode", "reason"].space.n == len(REASON)


def test_fleet_is_an_agents_group():
    env = wildsim.make_torchrl("paper-multi", num_envs=4)
    d, o = 2, wildsim.ObsLayout(2, env.sim.n_animals).size
    assert env.observation_spec["agents", "observation"].shape == (4, d, o)
    assert env.full_action_spec["agents", "action"].shape == (4, d, 5)
    assert env.full_reward_spec["agents", "reward"].shape == (4, d, 1)
    assert env.full_done_spec["done"].shape == (4, 1)  # one episode per env: done at the root
    td = env.rollout(3)
    r = td["next", "agents", "reward"]
    assert torch.equal(r[:, :, 0], r[:, :, 1])  # the team reward for every drone


def test_rollout_resets_finished_envs_and_matches_the_vector_env():
    """TorchRL's rollout (step_and_maybe_reset, partial ``_reset``) against ``make_vec``'s same-step autoreset:
    the same seeds and actions give the same episodes, bit for bit; a done step's ``("next", "observation")`` is the
    vector env's ``final_obs``, the step after it starts from the vector env's reset observation."""
    n, steps = 3, 2 * MAX_STEPS + 2
    kw = {"world.max_steps": MAX_STEPS}
    actions = torch.as_tensor(np.random.default_rng(1).uniform(-1, 1, (steps, n, 5)), dtype=torch.float32)
    env = wildsim.make_torchrl("paper-single", num_envs=n, seed=7, **kw)
    t = iter(range(steps))
    td = env.rollout(steps, policy=lambda td: td.set("action", actions[next(t)]), break_when_any_done=False)

    vec = wildsim.make_vec("paper-single", num_envs=n, autoreset_mode="SameStep", **kw)
    obs, _ = vec.reset(seed=7)
    assert np.array_equal(td["observation"][:, 0].numpy(), obs)
    for k in range(steps):
        obs, rew, term, trunc, info = vec.step(actions[k].numpy())
        done = term | trunc
        last = obs.copy()
        if done.any():
            last[done] = np.stack(info["final_obs"][done])
        assert np.array_equal(td["next", "observation"][:, k].numpy(), last)
        assert np.array_equal(td["next", "reward"][:, k, 0].numpy(), rew.astype(np.float32))
        assert np.array_equal(td["next", "done"][:, k, 0].numpy(), done)
        assert np.array_equal(td["next", "truncated"][:, k, 0].numpy(), trunc)
        if k + 1 < steps:
            assert np.array_equal(td["observation"][:, k + 1].numpy(), obs)  # the reset observation where done
        if done.any():
            ep = td["next", "wildsim_episode"][:, k]
            assert torch.equal(ep["length"][torch.as_tensor(done)], torch.full((int(done.sum()),), MAX_STEPS))
            assert torch.all(ep["reason"][torch.as_tensor(done)] == REASON["time_limit"])
            np.testing.assert_allclose(
                ep["total_reward"][torch.as_tensor(done)].numpy(),
                info["final_info"]["wildsim_episode"]["total_reward"][done],
                rtol=1e-6,
            )
    assert td["next", "done"][:, MAX_STEPS - 1].all() and td["next", "done"][:, 2 * MAX_STEPS - 1].all()


def test_partial_reset_restarts_only_the_marked_envs():
    env = wildsim.make_torchrl("paper-single", num_envs=3, seed=0, **{"world.max_steps": MAX_STEPS})
    td = env.reset()
    for _ in range(MAX_STEPS):
        next_td = env.step(td.set("action", torch.zeros(3, 5)))["next"]
        td = TensorDict({"observation": next_td["observation"]}, batch_size=[3])
    assert next_td["done"].all()
    with pytest.raises(RuntimeError, match="reset them first"):
        env.step(td.set("action", torch.zeros(3, 5)))
    mask = torch.tensor([[False], [True], [False]])
    out = env.reset(next_td.clone().set("_reset", mask))
    assert torch.equal(out["observation"][[0, 2]], next_td["observation"][[0, 2]])  # kept
    assert not torch.equal(out["observation"][1], next_td["observation"][1])  # a new episode
    assert not out["done"][1] and out["done"][[0, 2]].all()
    with pytest.raises(RuntimeError, match=r"envs \[0, 2\]"):
        env.step(out.set("action", torch.zeros(3, 5)))


def test_seeds_give_the_same_episodes_and_differ_across_seeds():
    def first_obs(seed):
        env = wildsim.make_torchrl("paper-single", num_envs=2)
        env.set_seed(seed)
        return env.rollout(4, policy=lambda td: td.set("action", torch.full((2, 5), 0.5)))["next", "observation"]

    a, b, c = first_obs(3), first_obs(3), first_obs(4)
    assert torch.equal(a, b) and not torch.equal(a, c)
    assert not torch.equal(a[0], a[1])  # env e is seeded seed + e


def test_bad_action_is_a_clear_error():
    env = wildsim.make_torchrl("paper-single", num_envs=2)
    td = env.reset()
    with pytest.raises(ValueError, match="action"):
        env.step(td.set("action", torch.full((2, 5), float("nan"))))


def test_missing_torchrl_names_the_extra():
    code = (
        "import sys; sys.modules['torchrl'] = None\n"
        "try:\n    import wildsim.interfaces.torchrl\nexcept ModuleNotFoundError as e:\n    print(e)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "pip install wildsim[torchrl]" in out


def test_the_torchrl_ppo_loop_runs_and_is_seeded(tmp_path):
    """``python -m train.torchrl_ppo`` at a tiny budget (short episodes, so some end inside it): two batches, the
    final evaluation against the baseline, the JSON summary; the same seed gives the same run."""
    from wildsim.train import torchrl_ppo

    argv = [
        "--total-steps",
        "512",
        "--num-envs",
        "8",
        "--steps-per-env",
        "32",
        "--minibatch",
        "64",
        "--epochs",
        "1",
        "--hidden",
        "32",
        "32",
        "--set",
        "world.max_steps=20",
        "--eval-episodes",
        "2",
    ]
    a = torchrl_ppo.main([*argv, "--out", str(tmp_path / "a.json")])
    b = torchrl_ppo.main(argv)
    assert [c["step"] for c in a["curve"]] == [256, 512]
    assert all(c["episodes"] > 0 and np.isfinite(c["total_reward"]) for c in a["curve"])  # 20-step episodes ended
    assert [c["reward_per_step"] for c in a["curve"]] == [c["reward_per_step"] for c in b["curve"]]
    assert a["eval"]["episodes"] == 2 and np.isfinite(a["eval"]["ppo_total_reward"])
    assert a["eval"] == b["eval"]
    saved = json.loads((tmp_path / "a.json").read_text())
    assert saved["eval"] == a["eval"] and saved["args"]["total_steps"] == 512


def test_the_torchrl_ppo_loop_refuses_a_fleet():
    from wildsim.train import torchrl_ppo

    with pytest.raises(SystemExit, match="one actor for one drone, got 2 drones"):
        torchrl_ppo.main(["--preset", "paper-multi", "--total-steps", "256", "--num-envs", "8"])


def test_the_docs_example_runs():
    """docs/torchrl.md's Python block as it stands."""
    page = Path(__file__).resolve().parents[1] / "docs" / "torchrl.md"
    (code,) = re.findall(r"```python\n(.*?)```", page.read_text(), re.S)
    scope: dict = {}
    exec(compile(code, str(page), "exec"), scope)  # noqa: S102 - our own documentation
    assert scope["td"]["next", "terminated"].shape == (8, 1)
