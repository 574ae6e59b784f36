"""The authors' learner settings as defaults, ours by name: each variant against a value worked out by hand.

DQN's two losses and two explorations, gradient clipping, SAC's log-std clamp and warm-up, the tanh-squashed
Gaussian of PPO and MAPPO (sampling, log-probability, what rsl-rl stores, the saved policy), the paper's budgets,
and resuming a run folder created before these options existed.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math

import numpy as np
import pytest
import torch

from wildsim.config import ConfigError, resolve
from wildsim.eval import table2
from wildsim.sim.simulator import ObsLayout
from wildsim.train import common, dqn, mappo, ppo, sac, squashed, toy
from wildsim.train.checkpoint import load_checkpoint, save_checkpoint
from wildsim.train.policy import CheckpointError, load, mlp, policy_section, read_checkpoint

torch.set_num_threads(1)


# ---------------------------------------------------------------------------------------------
# Defaults: the paper's and the authors'.


def test_defaults_are_the_authors_and_the_papers_budgets():
    d, s, p, m = dqn.Args(), sac.Args(), ppo.Args(), mappo.Args()
    assert (d.loss, d.exploration, d.grad_clip) == ("branch-mean", "joint", 1.0)
    assert (s.learning_starts, s.log_std_min, s.grad_clip) == (256, -20.0, 1.0)
    assert p.distribution == m.distribution == "tanh-gaussian"
    assert (p.total_steps, s.total_steps, d.total_steps, m.total_steps) == (2_000_000, 800_000, 2_000_000, 3_000_000)
    assert d.learning_starts == 10_000  # the paper: DQN learns after 10 k steps


def test_an_unknown_variant_name_is_refused():
    with pytest.raises(ConfigError, match=r"loss: unknown 'mean'; choose from \['branch-mean', 'per-branch'\]"):
        common.check_args(dqn.Args(loss="mean"))
    with pytest.raises(ConfigError, match="distribution: unknown 'beta'"):
        common.check_args(mappo.Args(distribution="beta"))
    with pytest.raises(ConfigError, match="grad_clip: must be in"):
        common.check_args(sac.Args(grad_clip=-1.0))


# ---------------------------------------------------------------------------------------------
# DQN.


class _Table:
    """A 'network' whose Q-values are fixed by hand: one-hot states (N, S) -> [Q_b (N, n_b)] by table lookup."""

    def __init__(self, *tables):
        self.tables = [torch.tensor(t, dtype=torch.float32) for t in tables]

    def __call__(self, obs):
        return [obs @ t for t in self.tables]


def _states(*ids):
    return torch.eye(3)[list(ids)]


def test_dqn_loss_of_both_modes_matches_a_hand_computation():
    # Two branches (2 and 3 actions), states s0, s1, s2 one-hot, gamma 0.9.
    online = _Table([[0, 2], [1, 0.5], [0, 0]],            # Q_1(s, .) for s0, s1, s2
                    [[1, 0, 3], [0, 2, 1], [0, 0, 0]])     # Q_2(s, .)
    target = _Table([[9, 9], [4, 8], [5, 5]],
                    [[9, 9, 9], [1, 6, 3], [5, 5, 5]])
    batch = {"obs": _states(0, 1), "act": torch.tensor([[1.0, 2.0], [0.0, 0.0]]), "rew": torch.tensor([1.0, 0.2]),
             "next": _states(1, 2), "term": torch.tensor([0.0, 1.0])}
    # Targets. Row 0: at s1 the online argmaxes are a_1 = 0 (1 > 0.5), a_2 = 1 (2); the target values them 4 and 6,
    # mean 5: y = 1 + 0.9 * 5 = 5.5. Row 1 terminated: y = 0.2.
    # Taken values: row 0 (s0, a = (1, 2)): Q_1 = 2, Q_2 = 3; row 1 (s1, a = (0, 0)): Q_1 = 1, Q_2 = 0.
    huber = lambda x: 0.5 * x * x if abs(x) < 1 else abs(x) - 0.5  # noqa: E731  (smooth L1, beta 1)
    branch_mean = (huber(2.5 - 5.5) + huber(0.5 - 0.2)) / 2  # (2.5 + 0.045) / 2 = 1.2725
    per_branch = ((huber(2 - 5.5) + huber(1 - 0.2)) / 2 + (huber(3 - 5.5) + huber(0 - 0.2)) / 2) / 2  # 1.335
    assert branch_mean == pytest.approx(1.2725) and per_branch == pytest.approx(1.335)
    loss, taken = dqn.td_loss(online, target, batch, 0.9, "branch-mean")
    torch.testing.assert_close(taken, torch.tensor([[2.0, 3.0], [1.0, 0.0]]))
    assert loss.item() == pytest.approx(branch_mean, abs=1e-6)
    loss, _ = dqn.td_loss(online, target, batch, 0.9, "per-branch")
    assert loss.item() == pytest.approx(per_branch, abs=1e-6)


def test_joint_exploration_makes_whole_rows_random_or_greedy():
    greedy = np.full((2000, 3), 99)  # an index no branch has: a random entry is never 99
    rng = np.random.default_rng(0)
    joint = dqn.explore(greedy, 0.3, rng, "joint")
    is_greedy = joint == 99
    assert (is_greedy.all(1) | ~is_greedy.any(1)).all()  # every row all greedy or all random
    assert 0.25 < (~is_greedy[:, 0]).mean() < 0.35  # about eps of the rows are random
    assert (joint[~is_greedy] < np.array(dqn.BRANCHES)[np.nonzero(~is_greedy)[1]]).all()
    per = dqn.explore(greedy, 0.3, rng, "per-branch") == 99
    assert (per.any(1) & ~per.all(1)).any()  # mixed rows: each branch tossed its own coin
    assert (dqn.explore(greedy, 0.0, rng, "joint") == 99).all()
    assert not (dqn.explore(greedy, 1.0, rng, "joint") == 99).any()


# ---------------------------------------------------------------------------------------------
# Gradient clipping (SAC and DQN).


def test_optimise_clips_the_gradient_norm():
    # loss = 3 w_1 + 4 w_2: gradient (3, 4), norm 5; clipped at 1 it is (0.6, 0.8); 0 leaves it.
    for max_norm, want in ((1.0, [0.6, 0.8]), (0.0, [3.0, 4.0]), (10.0, [3.0, 4.0])):
        w = torch.nn.Parameter(torch.zeros(2))
        opt = torch.optim.SGD([w], lr=1.0)
        common.optimise(opt, (w * torch.tensor([3.0, 4.0])).sum(), [w], max_norm)
        torch.testing.assert_close(w.grad, torch.tensor(want))
        torch.testing.assert_close(w.detach(), -torch.tensor(want))  # SGD with lr 1 stepped the clipped gradient


@pytest.mark.parametrize("algo,clip", [("sac", 1.0), ("sac", 0.0), ("dqn", 1.0), ("dqn", 0.0)])
def test_the_off_policy_learners_clip_as_asked(tmp_path, monkeypatch, algo, clip):
    seen = []
    real = common.optimise
    monkeypatch.setattr(common, "optimise", lambda opt, loss, params, n: seen.append(n) or real(opt, loss, params, n))
    kw = dict(total_steps=96, num_envs=8, learning_starts=64, batch_size=16, eval_every=10**6, eval_episodes=2,
              out=tmp_path, progress=False, hidden=(8,), grad_clip=clip)
    if algo == "sac":
        sac.train(sac.Args(update_every=8, **kw), task=toy.ToyReach)
    else:
        dqn.train(dqn.Args(learn_every=8, **kw), task=toy.ToyReach)
    assert seen and set(seen) == {clip}  # one gradient step at each of steps 64..96 (SAC: critic and actor each)


# ---------------------------------------------------------------------------------------------
# SAC.


@pytest.mark.parametrize("log_std_min", [-20.0, -5.0])
def test_sac_clamps_the_log_std_of_an_extreme_output(log_std_min):
    actor = sac.Actor(3, (4,), log_std_min)
    last = actor.net[-1]
    with torch.no_grad():  # outputs fixed: means 0.5, log-stds -30 (first three) and +30 (last two)
        last.weight.zero_()
        last.bias.copy_(torch.tensor([0.5] * 5 + [-30.0] * 3 + [30.0] * 2))
    mean, log_std = actor.mean_log_std(torch.randn(2, 3))
    torch.testing.assert_close(mean, torch.full((2, 5), 0.5))
    torch.testing.assert_close(log_std, torch.tensor([[log_std_min] * 3 + [2.0] * 2] * 2))


def test_sac_acts_uniformly_at_random_until_learning_starts(tmp_path, monkeypatch):
    calls = []

    class Spy(toy.ToyReach):
        def step(self, action):
            calls.append(np.asarray(action).copy())
            return super().step(action)

    monkeypatch.setattr(sac.Actor, "forward", lambda self, obs: calls.append("actor") or (
        torch.zeros(len(obs), 5), torch.zeros(len(obs))))
    sac.train(sac.Args(total_steps=40, num_envs=8, learning_starts=24, update_every=10**6, eval_every=10**6,
                       eval_episodes=2, out=tmp_path, progress=False, hidden=(8,)), task=Spy)
    # 5 training steps of 8 envs (the evaluation's steps come after): 3 x 8 = 24 random ones, then the actor's.
    assert [c if isinstance(c, str) else "env" for c in calls[:7]] == ["env"] * 3 + ["actor", "env"] * 2
    steps = [c for c in calls[:7] if not isinstance(c, str)]
    assert all(0 < np.abs(s).max() <= 1 for s in steps[:3]) and all(np.all(s == 0) for s in steps[3:])


# ---------------------------------------------------------------------------------------------
# The tanh-squashed Gaussian (PPO, MAPPO).


def _dist(mean, log_std):
    d = squashed.TanhGaussianDistribution(len(mean), init_std=math.exp(log_std), std_type="log")
    d.update(torch.tensor([mean], dtype=torch.float32))
    return d


def test_squashed_samples_stay_in_the_unit_box_and_the_mode_is_tanh_mean():
    torch.manual_seed(0)
    d = _dist([0.0, 3.0, -20.0], 0.5)  # std e^0.5 = 1.65; the third is always saturated
    d.update(torch.tensor([[0.0, 3.0, -20.0]]).expand(10_000, 3))
    a = d.sample()
    assert a.abs().max() <= 1.0 and (a[:, 2] == -1.0).all()
    assert torch.isfinite(d.log_prob(a)).all()  # a saturated action still has a finite log-probability
    torch.testing.assert_close(d.deterministic_output(torch.tensor([[0.0, 3.0, -20.0]])),
                               torch.tanh(torch.tensor([[0.0, 3.0, -20.0]])))


def test_squashed_log_prob_of_a_1d_action_matches_a_hand_computation():
    # mean 0.3, std e^-1; the action a = tanh(0.5): u = 0.5,
    # log pi(a) = log N(0.5; 0.3, e^-1) - log(1 - tanh(0.5)^2).
    sigma = math.exp(-1.0)
    log_n = -0.5 * ((0.5 - 0.3) / sigma) ** 2 - math.log(sigma) - 0.5 * math.log(2 * math.pi)
    want = log_n - math.log(1 - math.tanh(0.5) ** 2)  # -0.06672 - (-0.24023) = 0.17351
    d = _dist([0.3], -1.0)
    assert d.log_prob(torch.tensor([[math.tanh(0.5)]])).item() == pytest.approx(want, abs=1e-5)
    assert d.entropy.item() == pytest.approx(0.5 + 0.5 * math.log(2 * math.pi) - 1.0, abs=1e-6)  # the base one's
    # The stable form of log(1 - tanh(u)^2) where the naive one gives log(0) = -inf.
    assert squashed.tanh_log_det(torch.tensor(20.0)).item() == pytest.approx(2 * (math.log(2) - 20), abs=1e-4)


def test_squashed_log_prob_is_the_change_of_variables_for_sampled_actions():
    torch.manual_seed(1)
    mean, std = torch.randn(512, 5), torch.full((512, 5), 0.6)
    base = torch.distributions.Normal(mean, std)
    u = base.sample()
    want = (base.log_prob(u) - torch.log(1 - torch.tanh(u.double()) ** 2).float()).sum(-1)
    torch.testing.assert_close(squashed.log_prob(base, torch.tanh(u)), want, atol=2e-3, rtol=1e-4)


def _runner(distribution: str):
    args = ppo.Args(num_envs=4, steps_per_env=3, minibatch=4, progress=False, distribution=distribution)
    env = ppo._LoggedEnv(None, num_envs=4, sim=toy.ToyReach(4))
    with contextlib.redirect_stdout(io.StringIO()):
        return ppo.OnPolicyRunner(env, ppo.runner_config(args), log_dir=None, device="cpu").alg, env


def test_rsl_rl_recomputes_the_stored_log_prob_of_a_squashed_action_exactly():
    torch.manual_seed(0)
    alg, env = _runner("tanh-gaussian")
    assert type(alg.get_policy().distribution) is squashed.TanhGaussianDistribution
    with torch.no_grad():
        alg.get_policy().mlp[-1].bias.fill_(4.0)  # means near 4 (mlp[-1] is its last Linear): samples near 1
    obs = env.get_observations()
    sent = []
    with torch.inference_mode():
        for _ in range(3):
            a = alg.act(obs)
            sent.append(a.clone())
            obs, rew, done, extras = env.step(a)
            alg.process_env_step(obs, rew, done, extras)
    st = alg.storage
    torch.testing.assert_close(st.actions, torch.stack(sent), rtol=0, atol=0)  # rsl-rl stores what the env got
    assert st.actions.abs().max() <= 1.0 and (st.actions > 0.999).any()
    # The update's recomputation (same weights, the stored observations and actions) gives the stored values.
    with torch.inference_mode():
        for t in range(3):
            alg.actor(st.observations[t], stochastic_output=True)
            again = alg.actor.get_output_log_prob(st.actions[t])
            torch.testing.assert_close(again, st.actions_log_prob[t, :, 0], rtol=0, atol=0)


def test_mappo_squashed_actions_and_log_probs():
    torch.manual_seed(0)
    model = mappo.ActorCritic(5, 2, (8,), -1.0, squash=True)
    local = torch.randn(64, 5)
    dist = model.dist(local)
    a = model.sample(dist)
    assert a.abs().max() <= 1.0
    torch.testing.assert_close(model.log_prob(dist, a), squashed.log_prob(dist, a))
    plain = mappo.ActorCritic(5, 2, (8,), -1.0, squash=False)
    plain.load_state_dict(model.state_dict())
    torch.testing.assert_close(plain.log_prob(dist, a), dist.log_prob(a).sum(-1))


def _save_policy(tmp_path, **kw):
    cfg = resolve("paper-single")
    obs_dim = ObsLayout(cfg.n_drones, cfg.n_animals).size
    torch.manual_seed(0)
    net = mlp(obs_dim, 5, (8,))
    with torch.no_grad():
        net[-1].bias.copy_(torch.tensor([3.0, -3.0, 0.5, 0.0, 2.0]))  # two means beyond the unit box
    path = tmp_path / "policy.pt"
    save_checkpoint({"algo": "ppo", "policy": policy_section("gaussian", net, obs_dim, 1, (8,), **kw)}, path)
    obs = torch.randn(6, 1, obs_dim)
    with torch.no_grad():
        mean = net(obs[:, 0]).numpy()[:, None]
    return load(path, cfg)(obs.numpy()), mean, path


def test_a_saved_squashed_policy_acts_tanh_of_its_mean_and_an_old_one_clips(tmp_path):
    act, mean, _ = _save_policy(tmp_path, squash="tanh")
    np.testing.assert_allclose(act, np.tanh(mean), rtol=1e-6)
    act, mean, path = _save_policy(tmp_path)  # saved before the option existed: no "squash" entry
    assert "squash" not in read_checkpoint(path)["policy"]
    np.testing.assert_allclose(act, np.clip(mean, -1, 1))
    act, mean, _ = _save_policy(tmp_path, squash="clip")
    np.testing.assert_allclose(act, np.clip(mean, -1, 1))
    with pytest.raises(CheckpointError, match="policy squash must be one of"):
        _save_policy(tmp_path, squash="sigmoid")


# ---------------------------------------------------------------------------------------------
# Run folders: every option recorded; a run created before the options existed resumes as it was.


def _ppo_args(runs, **kw) -> ppo.Args:
    return ppo.Args(**dict(total_steps=16 * 32, num_envs=16, steps_per_env=32, minibatch=128, eval_every=16 * 32,
                           save_every=16 * 32, eval_episodes=8, out=runs / "run", progress=False) | kw)


def _make_old(run, keys):
    """Rewrite ``run``'s config.json as a run from before ``keys`` existed (with a matching digest), and its
    checkpoints' record of that digest, as such a run's would be."""
    doc = json.loads((run / "config.json").read_text())
    for k in keys:
        del doc["args"][k]
    doc["sha256"] = common.config_digest(doc)
    (run / "config.json").write_text(json.dumps(doc, indent=2) + "\n")
    for name in ("last.pt", "best.pt"):
        if (run / name).is_file():
            ckpt = load_checkpoint(run / name)
            ckpt["run"]["config_sha256"] = doc["sha256"]
            save_checkpoint(ckpt, run / name)


def test_a_ppo_run_records_its_distribution_and_saves_a_squashed_policy(tmp_path):
    run = ppo.train(_ppo_args(tmp_path), task=toy.ToyReach)
    assert json.loads((run / "config.json").read_text())["args"]["distribution"] == "tanh-gaussian"
    assert read_checkpoint(run / "best.pt")["policy"]["squash"] == "tanh"


def test_an_old_ppo_run_folder_resumes_with_the_gaussian_it_was_trained_with(tmp_path, capsys):
    run = ppo.train(_ppo_args(tmp_path, distribution="gaussian"), task=toy.ToyReach)
    _make_old(run, ["distribution"])
    again = ppo.train(ppo.Args(resume=run, total_steps=16 * 32 * 2, progress=False), task=toy.ToyReach)
    assert again == run and "created before the options distribution" in capsys.readouterr().out
    ckpt = read_checkpoint(run / "last.pt")
    assert ckpt["step"] == 16 * 32 * 2 and ckpt["policy"]["squash"] == "clip"


@pytest.mark.parametrize("mod", [dqn, sac, mappo])
def test_old_run_folders_resume_with_the_behaviour_they_had(tmp_path, mod):
    # A fake run folder (config.json only): resolve_resume reads nothing else.
    algo, args = mod.__name__.split(".")[-1], mod.Args(out=tmp_path / "run", total_steps=64)
    run = tmp_path / "run"
    run.mkdir()
    doc = common._normal({"algo": algo, "args": dataclasses.asdict(args), "env": None})
    doc["sha256"] = common.config_digest(doc)
    (run / "config.json").write_text(json.dumps(doc))
    new = common.resolve_resume(mod.Args, mod.Args(resume=run))
    assert all(getattr(new, k) == getattr(args, k) for k in mod.Args.BEFORE)  # a new run keeps what it saved
    assert table2._predates(run, algo) == []
    _make_old(run, mod.Args.BEFORE)
    assert table2._predates(run, algo) == sorted(mod.Args.BEFORE)  # eval.table2 says so when it reuses one
    old = common.resolve_resume(mod.Args, mod.Args(resume=run))
    assert {k: getattr(old, k) for k in mod.Args.BEFORE} == mod.Args.BEFORE
    assert old.total_steps == 64
