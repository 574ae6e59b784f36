"""Learners: GAE by hand, learning on a toy task, determinism, resume, checkpoints, CLIs and bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
import torch

from wildsim.config import resolve
from wildsim.sim.simulator import Simulator
from wildsim.train import common, dqn, mappo, ppo, sac, toy
from wildsim.train.checkpoint import load_checkpoint
from wildsim.train.policy import (
    BRANCHES,
    DIRECTIONS,
    BranchingQNet,
    CheckpointError,
    decode_bins,
    load,
    read_checkpoint,
)

# ---------------------------------------------------------------------------------------------
# Advantage estimation by hand.


def test_gae_matches_hand_computation():
    # One series, gamma 0.5, lambda 0.5; the episode ends after step 1 (done[1] = 1).
    r = np.array([1.0, 2.0, 3.0])
    v = np.array([0.5, 1.0, 2.0])
    done = np.array([0.0, 1.0, 0.0])
    last = np.array(4.0)
    adv, ret = mappo.gae(r, v, done, last, 0.5, 0.5)
    d2 = 3.0 + 0.5 * 4.0 - 2.0  # 3
    d1 = 2.0 - 1.0  # terminal: no bootstrap -> 1
    d0 = 1.0 + 0.5 * 1.0 - 0.5  # 1
    a2, a1, a0 = d2, d1, d0 + 0.25 * d1  # the done cuts the recursion from step 2 into step 1
    np.testing.assert_allclose(adv, [a0, a1, a2])
    np.testing.assert_allclose(ret, [a0 + 0.5, a1 + 1.0, a2 + 2.0])


def test_gae_per_agent_on_a_two_agent_rollout():
    # Two agents share the team reward but have their own values: each agent's advantage must use only
    # its own next values (an interleaved buffer would bootstrap agent 0 from agent 1 and back).
    T, gamma, lam = 2, 0.9, 0.8
    r = np.array([[1.0, 1.0], [0.0, 0.0]])  # (T, agents)
    v = np.array([[0.0, 10.0], [1.0, -5.0]])
    last = np.array([2.0, 3.0])
    done = np.zeros((T, 2))
    adv, _ = mappo.gae(r, v, done, last, gamma, lam)
    for i in range(2):
        d1 = r[1, i] + gamma * last[i] - v[1, i]
        d0 = r[0, i] + gamma * v[1, i] - v[0, i]
        np.testing.assert_allclose(adv[:, i], [d0 + gamma * lam * d1, d1])
    inter_r, inter_v = r.reshape(-1), v.reshape(-1)  # what an interleaved buffer (a0, b0, a1, b1) computes
    wrong, _ = mappo.gae(inter_r, inter_v, np.zeros(4), np.array(last[0]), gamma, lam)
    assert not np.allclose(wrong.reshape(T, 2), adv)


def test_rsl_rl_returns_match_our_gae():
    """PPO's advantages come from rsl-rl: check them against the same hand-checked recursion."""
    args = ppo.Args(num_envs=4, steps_per_env=3, minibatch=4, progress=False)
    env = ppo._LoggedEnv(None, num_envs=4, sim=toy.ToyReach(4))
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        runner = ppo.OnPolicyRunner(env, ppo.runner_config(args), log_dir=None, device="cpu")
    alg = runner.alg
    rng = np.random.default_rng(0)
    obs = env.get_observations()
    for _ in range(3):
        alg.act(obs)
        obs, rew, done, extras = env.step(torch.zeros(4, 5))
        alg.process_env_step(obs, rew, done, {})
    st = alg.storage
    st.rewards[:] = torch.as_tensor(rng.normal(size=(3, 4, 1)), dtype=torch.float32)
    st.values[:] = torch.as_tensor(rng.normal(size=(3, 4, 1)), dtype=torch.float32)
    st.dones[:] = torch.as_tensor(rng.random((3, 4, 1)) < 0.3)
    last = torch.as_tensor(rng.normal(size=(4, 1)), dtype=torch.float32)
    alg.critic = lambda o: last  # the bootstrap value after the rollout
    alg.critic.get_hidden_state = lambda: None
    alg.critic.reset = lambda hidden_state=None: None
    alg.compute_returns(obs)
    _, ret = mappo.gae(st.rewards.numpy()[..., 0], st.values.numpy()[..., 0], st.dones.float().numpy()[..., 0],
                       last.numpy()[:, 0], args.gamma, args.lam)
    np.testing.assert_allclose(st.returns.numpy()[..., 0], ret, rtol=1e-5, atol=1e-6)


# ---------------------------------------------------------------------------------------------
# Networks.


def test_dqn_discretisation_and_dueling_heads():
    assert BRANCHES == (26, 13, 7)
    np.testing.assert_allclose(np.linalg.norm(DIRECTIONS, axis=1), 1.0)
    assert len({tuple(d) for d in DIRECTIONS.round(6)}) == 26
    a = decode_bins(np.array([[0, 0, 0], [25, 12, 6]]))
    np.testing.assert_allclose(a[0], [*(np.array([-1, -1, -1]) / math.sqrt(3)), -1.0, -1.0])
    np.testing.assert_allclose(a[1, 3:], [1.0, 1.0])
    net = BranchingQNet(7)
    x = torch.randn(5, 7)
    z = net.act(net.trunk(x))
    v = net.value(z)
    for q in net(x):  # Q_b = V + A_b - mean(A_b): the mean over a branch's actions is V
        torch.testing.assert_close(q.mean(-1, keepdim=True), v)


def test_sac_log_prob_is_the_tanh_change_of_variables():
    torch.manual_seed(0)
    actor = sac.Actor(4, (16,))
    obs = torch.randn(64, 4)
    torch.manual_seed(1)
    a, logp = actor(obs)
    mean, log_std = actor.mean_log_std(obs)
    dist = torch.distributions.TransformedDistribution(
        torch.distributions.Normal(mean, log_std.exp()),
        [torch.distributions.TanhTransform()])
    a = a.clamp(-0.999, 0.999)
    np.testing.assert_allclose(logp.detach(), dist.log_prob(a).sum(-1).detach(), atol=2e-2)
    assert a.abs().max() < 1


def test_double_dqn_target_uses_online_argmax_and_target_values():
    online, target = BranchingQNet(3, (8, 8)), BranchingQNet(3, (8, 8))
    nxt = torch.randn(6, 3)
    y = dqn.td_target(online, target, nxt, torch.ones(6), torch.tensor([0, 0, 0, 0, 0, 1.0]), 0.9)
    with torch.no_grad():
        idx = [q.argmax(-1) for q in online(nxt)]
        vals = torch.stack([q[torch.arange(6), i] for q, i in zip(target(nxt), idx, strict=True)], -1).mean(-1)
    torch.testing.assert_close(y, 1.0 + 0.9 * torch.tensor([1, 1, 1, 1, 1, 0.0]) * vals)


# ---------------------------------------------------------------------------------------------
# Learning on the toy task. A random policy scores about -0.8 per step, the optimum about -0.15; each
# learner must reach -0.35 (most of the gap) within its small budget.

TOY_TARGET = -0.35


def _toy_curve(run_dir) -> pd.Series:
    return pd.read_csv(run_dir / "eval.csv")["total_reward"]


def _ppo_args(tmp_path, **kw) -> ppo.Args:
    base = dict(total_steps=16 * 32 * 30, num_envs=16, steps_per_env=32, minibatch=128, eval_every=16 * 32 * 10,
                save_every=16 * 32 * 10, eval_episodes=64, out=tmp_path, progress=False)
    return ppo.Args(**(base | kw))


def test_ppo_learns_the_toy_task(tmp_path):
    curve = _toy_curve(ppo.train(_ppo_args(tmp_path), task=toy.ToyReach))
    assert curve.iloc[0] < -0.4 and curve.max() > TOY_TARGET, curve.tolist()


def test_mappo_learns_the_toy_fleet(tmp_path):
    args = mappo.Args(total_steps=16 * 32 * 30, num_envs=16, steps_per_env=32, epochs=4, minibatch=128,
                      eval_every=16 * 32 * 10, eval_episodes=64, out=tmp_path, progress=False)
    curve = _toy_curve(mappo.train(args, task=toy.ToyFleet))
    assert curve.iloc[0] < -0.4 and curve.max() > TOY_TARGET, curve.tolist()


def _sac_args(tmp_path, **kw) -> sac.Args:
    base = dict(total_steps=3000, num_envs=8, learning_starts=500, update_every=2, eval_every=1000,
                save_every=1000, eval_episodes=64, out=tmp_path, progress=False, hidden=(64, 64))
    return sac.Args(**(base | kw))


@pytest.mark.slow
def test_sac_learns_the_toy_task(tmp_path):
    curve = _toy_curve(sac.train(_sac_args(tmp_path), task=toy.ToyReach))
    assert curve.max() > TOY_TARGET, curve.tolist()


@pytest.mark.slow
def test_dqn_learns_the_toy_task(tmp_path):
    args = dqn.Args(total_steps=6000, num_envs=8, learning_starts=500, learn_every=2, eps_decay_steps=2500,
                    eval_every=1500, eval_episodes=64, out=tmp_path, progress=False, hidden=(64, 64))
    curve = _toy_curve(dqn.train(args, task=toy.ToyReach))
    assert curve.max() > TOY_TARGET, curve.tolist()


# ---------------------------------------------------------------------------------------------
# Determinism and resume.


def _weights(path) -> dict[str, torch.Tensor]:
    return read_checkpoint(path)["policy"]["state_dict"]


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("algo", ["ppo", "sac", "dqn", "mappo"])
def test_seeded_runs_give_identical_weights(tmp_path, algo):
    if algo == "ppo":
        make = lambda d, s: _ppo_args(d, total_steps=16 * 32 * 3, seed=s)  # noqa: E731
        task, mod = toy.ToyReach, ppo
    elif algo == "sac":
        make = lambda d, s: _sac_args(d, total_steps=800, learning_starts=200, seed=s)  # noqa: E731
        task, mod = toy.ToyReach, sac
    elif algo == "dqn":
        make = lambda d, s: dqn.Args(total_steps=800, num_envs=8, learning_starts=200, learn_every=2,  # noqa: E731
                                     eval_every=800, eval_episodes=8, out=d, progress=False, hidden=(32, 32), seed=s)
        task, mod = toy.ToyReach, dqn
    else:
        make = lambda d, s: mappo.Args(total_steps=16 * 32 * 2, num_envs=16, epochs=2, minibatch=128,  # noqa: E731
                                       eval_every=10**6, eval_episodes=8, out=d, progress=False, seed=s)
        task, mod = toy.ToyFleet, mappo
    a = mod.train(make(tmp_path / "a", 1), task=task)
    b = mod.train(make(tmp_path / "b", 1), task=task)
    c = mod.train(make(tmp_path / "c", 2), task=task)
    assert _same(_weights(a / "last.pt"), _weights(b / "last.pt"))
    assert not _same(_weights(a / "last.pt"), _weights(c / "last.pt"))


def test_evaluation_does_not_change_training(tmp_path):
    # Building the evaluation policy must not draw torch's global generator: a run evaluated every 512 steps and one
    # evaluated only at its end train the same weights.
    often = ppo.train(_ppo_args(tmp_path / "often", total_steps=16 * 32 * 4, eval_every=16 * 32), task=toy.ToyReach)
    rare = ppo.train(_ppo_args(tmp_path / "rare", total_steps=16 * 32 * 4, eval_every=10**6), task=toy.ToyReach)
    assert len(pd.read_csv(often / "eval.csv")) > len(pd.read_csv(rare / "eval.csv"))
    assert _same(_weights(often / "last.pt"), _weights(rare / "last.pt"))
    from wildsim.train.policy import build

    state = torch.get_rng_state()
    build(read_checkpoint(often / "best.pt")["policy"])
    assert torch.equal(state, torch.get_rng_state())


class _Killed(Exception):
    pass


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_resume_continues_and_matches_an_uninterrupted_run(tmp_path, monkeypatch, algo):
    if algo == "ppo":
        mod, args = ppo, lambda d: _ppo_args(d / "run", total_steps=16 * 32 * 4,  # noqa: E731
                                             save_every=16 * 32 * 2, eval_every=16 * 32 * 2)
    else:
        mod, args = sac, lambda d: _sac_args(d / "run", total_steps=1200, save_every=600,  # noqa: E731
                                             eval_every=600, learning_starts=200)
    full = mod.train(args(tmp_path / "full"), task=toy.ToyReach)
    save_last = common.Run.save_last

    def save_then_die(self, policy, state):
        save_last(self, policy, state)
        raise _Killed

    monkeypatch.setattr(common.Run, "save_last", save_then_die)
    with pytest.raises(_Killed):
        mod.train(args(tmp_path / "cut"), task=toy.ToyReach)
    monkeypatch.setattr(common.Run, "save_last", save_last)
    cut = tmp_path / "cut" / "run"
    half = load_checkpoint(cut / "last.pt")["step"]
    assert 0 < half < args(tmp_path).total_steps
    again = mod.train(mod.Args(resume=cut, total_steps=args(tmp_path).total_steps, progress=False),
                      task=toy.ToyReach)
    assert again == cut
    resumed = load_checkpoint(cut / "last.pt")
    assert resumed["step"] == load_checkpoint(full / "last.pt")["step"]
    assert _same(_weights(cut / "last.pt"), _weights(full / "last.pt"))


def test_simulator_state_round_trip():
    cfg = resolve("paper-single", behaviour="lpoi")
    a = Simulator(cfg, n_envs=3, seed=5)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (60, 3, 1, 5))
    for t in range(30):
        a.step(acts[t])
    b = Simulator(cfg, n_envs=3, seed=99)
    b.set_state(a.get_state())
    for t in range(30, 60):
        oa, ra, *_ = a.step(acts[t])
        ob, rb, *_ = b.step(acts[t])
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)
    with pytest.raises(ValueError, match="snapshot of 3 envs"):
        Simulator(cfg, n_envs=2).set_state(a.get_state())


# ---------------------------------------------------------------------------------------------
# Bad input.


def test_nan_loss_stops_training_and_keeps_the_last_good_checkpoint(tmp_path):
    class PoisonedToy(toy.ToyReach):
        calls = 0

        def step(self, action):
            obs, rew, term, trunc, info = super().step(action)
            PoisonedToy.calls += 1
            return obs, (rew * np.nan if PoisonedToy.calls > 120 else rew), term, trunc, info

    with pytest.raises(common.TrainingDiverged, match="last good checkpoint") as err:
        sac.train(_sac_args(tmp_path / "run", total_steps=4000, save_every=400, eval_every=10**6),
                  task=PoisonedToy)
    assert "last.pt" in str(err.value)
    ckpt = load_checkpoint(tmp_path / "run" / "last.pt")
    assert 0 < ckpt["step"] <= 120 * 8
    assert all(torch.isfinite(v).all() for v in ckpt["policy"]["state_dict"].values())


def test_checkpoint_errors_name_the_file(tmp_path):
    cfg = resolve("paper-single")
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        load(tmp_path / "missing", cfg)
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match="bad.pt: not a readable checkpoint"):
        load(bad, cfg)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": 1}, foreign)
    with pytest.raises(CheckpointError, match="foreign.pt: not a wildsim checkpoint"):
        load(foreign, cfg)


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    """A tiny PPO run on the real simulator (CLI smoke test)."""
    d = tmp_path_factory.mktemp("runs")
    return ppo.main(["--total-steps", "4096", "--num-envs", "64", "--steps-per-env", "16", "--eval-episodes", "2",
                     "--out", str(d / "smoke"), "--no-progress"])


def test_ppo_cli_run_folder(ppo_run):
    for f in ("config.json", "eval.csv", "best.pt", "last.pt", "summary.json"):
        assert (ppo_run / f).is_file(), f
    assert any((ppo_run / "tb").iterdir())
    ckpt = read_checkpoint(ppo_run)
    assert ckpt["algo"] == "ppo" and ckpt["policy"]["obs_dim"] == 20


def test_saved_policy_evaluates_and_rejects_another_preset(ppo_run, tmp_path, capsys):
    from wildsim.eval import evaluate

    evaluate.main(["--compare", "baseline", f"ppo={ppo_run}", "--episodes", "2", "--out", str(tmp_path)])
    text = (tmp_path / "compare.md").read_text()
    assert "| ppo | Total reward |" in text and "Wilcoxon" in text
    with pytest.raises(SystemExit, match="observations of size 20"):
        evaluate.main(["--policy", str(ppo_run), "--preset", "paper-multi", "--episodes", "1", "--out",
                       str(tmp_path)])


def test_compare_warns_when_a_run_is_evaluated_on_another_behaviour(ppo_run, tmp_path, capsys):
    from wildsim.eval import evaluate

    evaluate.main(["--compare", "baseline", f"ppo={ppo_run}", "--behaviour", "crw,ee", "--episodes", "1",
                   "--out", str(tmp_path), "--set", "world.max_steps=8"])
    err = capsys.readouterr().err
    assert "warning: ppo was trained on 'crw' and is evaluated on 'ee'" in err
    assert "evaluated on 'crw'" not in err


def test_video_of_a_saved_policy(ppo_run, tmp_path, capsys):
    from wildsim.eval import video

    out = video.main(["--policy", str(ppo_run), "--out", str(tmp_path / "ppo.mp4"), "--steps", "4", "--width", "64",
                      "--height", "48"])
    assert out.stat().st_size > 0 and "2 frames" in capsys.readouterr().out  # every 2nd of the 4 steps


@pytest.mark.parametrize("mod,argv", [
    (sac, ["--total-steps", "512", "--learning-starts", "256", "--num-envs", "16"]),
    (dqn, ["--total-steps", "512", "--learning-starts", "256", "--num-envs", "16"]),
    (mappo, ["--total-steps", "2048", "--num-envs", "32", "--steps-per-env", "16", "--epochs", "1",
             "--set", "drones=D1,D2"]),  # a heterogeneous fleet
    (ppo, ["--total-steps", "2048", "--num-envs", "64", "--set", "fidelity=dynamic"]),  # the physical drone
])
def test_cli_smoke(tmp_path, mod, argv):
    run = mod.main(argv + ["--eval-episodes", "2", "--out", str(tmp_path / "run"), "--no-progress"])
    assert (run / "best.pt").is_file() and (run / "last.pt").is_file()
    if mod is mappo:  # a labelled fleet run is compared on the preset it was trained with (paper-multi)
        from wildsim.eval import evaluate

        evaluate.main(["--compare", "baseline", f"mappo={run}", "--episodes", "2", "--out", str(tmp_path / "cmp")])
        assert "on paper-multi" in (tmp_path / "cmp" / "compare.md").read_text()
        cfg = json.loads((run / "config.json").read_text())["env"]
        assert [d["name"] for d in cfg["drones"]] == ["D1", "D2"]  # evaluated on the fleet it was trained with


def test_bad_cli_arguments_are_clear(tmp_path, capsys):
    for mod, flags, message in ((ppo, ["--preset", "nope"], "argument --preset: invalid choice: 'nope'"),
                                (sac, ["--behaviour", "walk"], "argument --behaviour: invalid choice: 'walk'")):
        with pytest.raises(SystemExit) as e:
            mod.main(flags + ["--out", str(tmp_path / "x")])
        assert e.value.code == 2 and message in capsys.readouterr().err
    with pytest.raises(SystemExit, match="drones: SAC is single-drone"):
        sac.main(["--preset", "paper-multi", "--out", str(tmp_path / "x"), "--total-steps", "16"])
    with pytest.raises(SystemExit, match="not a run folder"):
        ppo.main(["--resume", str(tmp_path / "nothing")])


@pytest.mark.slow
def test_table2_command_trains_reuses_and_tabulates(tmp_path):
    from wildsim.eval import table2

    argv = ["--algos", "ppo,dqn", "--behaviour", "crw", "--budget", "ppo=4096", "dqn=512", "--episodes", "2",
            "--runs-out", str(tmp_path / "runs"), "--out", str(tmp_path / "out")]
    table2.main(argv)
    text = (tmp_path / "out" / "table.md").read_text()
    assert "| ppo | Total reward |" in text and "| ppo (paper) | Total reward | 0.914 ± 0.013 |" in text
    assert "| dqn |" in (tmp_path / "out" / "training.md").read_text()
    mtime = (tmp_path / "runs" / "ppo_crw" / "best.pt").stat().st_mtime
    table2.main(argv)  # the finished runs are reused, not retrained
    assert (tmp_path / "runs" / "ppo_crw" / "best.pt").stat().st_mtime == mtime
    with pytest.raises(SystemExit, match="unknown algorithm 'a2c'"):
        table2.main(["--algos", "a2c"])
