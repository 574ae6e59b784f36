"""MAPPO for drone fleets, written out in one file (after Yu et al. 2022, "The surprising
effectiveness of PPO in cooperative multi-agent games").

    python -m train.mappo --preset paper-multi --behaviour crw --total-steps 3000000 --seed 1

Decentralised execution, centralised training: one Gaussian actor shared by every drone, fed that
drone's own observation (which carries its type: range, field of view); a centralised critic fed
the drone's own observation followed by every drone's observation concatenated, giving one value
per drone; the team reward (the simulator's reward) for every drone. Heterogeneous fleets need
nothing more (``--set drones=D1,D2``).

Advantages are computed per drone along that drone's own time series (``gae`` over arrays shaped
(T, envs, drones)): the paper authors' code interleaved agents in one buffer, so each agent's
advantage bootstrapped from another agent's value; here it never does. Time-outs bootstrap from
the critic's value of the true final observation (``info["final_obs"]``); terminations do not.

Hyperparameters (the paper's): 2 x 256 LeakyReLU networks, Adam 3e-4 decayed linearly to 10 %, clip
0.2, GAE 0.95, gamma 0.99, value coefficient 0.5, grad clip 0.5, entropy 0.02 -> 0.002, rollout 2048
env steps (64 envs x 32), 10 epochs, minibatch 256 (drone-samples), log-std initialised at -1, 3 M steps.
Actions are tanh-squashed with the log-prob correction, as PPO's (``--distribution tanh-gaussian``, the
default, ``wildsim.train.squashed``: the rollout stores the squashed action and both log-probabilities are computed
from it; evaluation uses tanh(mean)); ``--distribution gaussian``: the Gaussian's samples,
clipped to [-1, 1] by the simulator (evaluation uses clip(mean)). The entropy bonus is the squashed policy's
(``--entropy squashed``: the base Gaussian's plus the squash's expected log-Jacobian at the rollout's standardised
draws, reparameterised); the base Gaussian's alone (``--entropy base``) rewards a growing std that
saturates the actions: its std tripled by 1 M steps and the two-drone curve collapsed after 2.5 M (docs/results.md).
Logged besides the losses: ``loss/approx_kl`` (the mean of ``(r - 1) - log r`` over the update) and
``loss/clip_fraction`` (samples whose ratio left ``1 +- clip``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Literal

import numpy as np
import torch
from torch import nn

from wildsim.interfaces.contract import ACTION_SIZE, BatchedEnv
from wildsim.sim.simulator import Simulator
from wildsim.tools import cli
from wildsim.train import common, ppo, squashed
from wildsim.train.policy import mlp, policy_section


@dataclass
class Args(ppo.Args):
    """MAPPO (shared actor, centralised critic) on the batched simulator; PPO's arguments, fleet defaults."""

    preset: str = "paper-multi"
    """environment preset (a fleet: paper-multi is two D2 drones on one animal)"""
    total_steps: int = 3_000_000
    """environment steps to train for (paper: 3 M)"""
    num_envs: int = 64
    """environments stepped together"""
    steps_per_env: int = 32
    """rollout length per env; rollout = num_envs x steps_per_env env steps (paper: 2048)"""
    minibatch: int = 256
    """minibatch size in drone-samples"""
    epochs: int = 10
    """optimisation epochs per rollout"""
    entropy_end: float = 0.002
    """entropy coefficient at the end (linear)"""
    entropy: Literal["squashed", "base"] = "squashed"
    """the entropy the bonus rewards: squashed, the tanh-squashed policy's (the base Gaussian's plus the expected
    log-Jacobian of the squash, reparameterised over the rollout's samples), or base, the base Gaussian's (ours
    before: with a tanh squash it grows without bound, saturating the actions, and the curves collapsed late)"""

    BEFORE: ClassVar[dict] = ppo.Args.BEFORE | {"entropy": "base"}


def gae(rewards: np.ndarray, values: np.ndarray, dones: np.ndarray, last_values: np.ndarray, gamma: float,
        lam: float) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimates along axis 0 for each series of the trailing axes.

    rewards, values: (T, ...); dones: (T, ...) 1 where the episode ended after step t (the next value is
    then not used: bootstrap time-outs by adding gamma V(final obs) to the reward first); last_values:
    the values after the last step. Returns (advantages, returns), both (T, ...).
    """
    adv = np.zeros_like(values)
    running = np.zeros_like(last_values)
    for t in reversed(range(len(rewards))):
        nxt = last_values if t == len(rewards) - 1 else values[t + 1]
        live = 1.0 - dones[t]
        delta = rewards[t] + gamma * live * nxt - values[t]
        running = delta + gamma * lam * live * running
        adv[t] = running
    return adv, adv + values


class ActorCritic(nn.Module):
    def __init__(self, obs_dim: int, n_drones: int, hidden: tuple[int, ...], init_log_std: float,
                 squash: bool = True):
        super().__init__()
        self.n_drones, self.squash = n_drones, squash
        self.actor = mlp(obs_dim, ACTION_SIZE, hidden)
        self.log_std = nn.Parameter(torch.full((ACTION_SIZE,), init_log_std))
        self.critic = mlp(obs_dim * (n_drones + 1), 1, hidden)

    def critic_input(self, obs: torch.Tensor) -> torch.Tensor:
        """(..., D, obs) -> (..., D, obs (own) + D obs (joint))."""
        *lead, d, n = obs.shape
        joint = obs.reshape(*lead, 1, d * n).expand(*lead, d, d * n)
        return torch.cat([obs, joint], -1)

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.critic(self.critic_input(obs)).squeeze(-1)

    def dist(self, local: torch.Tensor) -> torch.distributions.Normal:
        """The Gaussian before the squash (its entropy is the entropy bonus)."""
        return torch.distributions.Normal(self.actor(local), self.log_std.exp())

    def sample(self, dist: torch.distributions.Normal) -> torch.Tensor:
        """An action (..., A): tanh of a Gaussian sample when squashed."""
        u = dist.sample()
        return torch.tanh(u) if self.squash else u

    def log_prob(self, dist: torch.distributions.Normal, act: torch.Tensor) -> torch.Tensor:
        """Log-probability (...,) of actions (..., A), with the tanh correction when squashed."""
        return squashed.log_prob(dist, act) if self.squash else dist.log_prob(act).sum(-1)

    def base_sample(self, act: torch.Tensor) -> torch.Tensor:
        """The Gaussian sample (..., A) behind actions (..., A): ``atanh`` of them when squashed."""
        return squashed.unsquash(act) if self.squash else act

    def base_log_prob(self, mean: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """The Gaussian's log-density (...,) of base samples ``u`` (..., A) about the actor's ``mean`` (..., A),
        summed over A, written out (no distribution object). The update's probability ratio needs no more: the tanh
        correction depends on ``u`` alone and cancels between the new and the old log-probability."""
        z = (u - mean) * torch.exp(-self.log_std)
        return (-0.5 * z * z - self.log_std).sum(-1) - 0.5 * math.log(2.0 * math.pi) * u.shape[-1]

    def entropy(self, mean: torch.Tensor | None = None, eps: torch.Tensor | None = None) -> torch.Tensor:
        """The policy's entropy, a scalar: the base Gaussian's (the same for every observation: its std does not
        depend on it), plus, given the actor's ``mean`` (B, A) and standard-normal draws ``eps`` (B, A), the
        squash's expected log-Jacobian ``E[sum_i log(1 - tanh(u_i)^2)]`` at ``u = mean + std eps``
        (reparameterised: the tanh-squashed policy's entropy, which saturated actions lower)."""
        base = (self.log_std + 0.5 * (1.0 + math.log(2.0 * math.pi))).sum()
        if mean is None or not self.squash:
            return base
        return base + squashed.tanh_log_det(mean + torch.exp(self.log_std) * eps).sum(-1).mean()


class Rollout:
    """One rollout's buffers, (T, E, D, ...) in (step, env, drone) order."""

    def __init__(self, t_len: int, e: int, d: int, obs_dim: int):
        self.obs = np.zeros((t_len, e, d, obs_dim), np.float32)
        self.act = np.zeros((t_len, e, d, ACTION_SIZE), np.float32)
        self.logp = np.zeros((t_len, e, d), np.float32)  # the base Gaussian's log-density of each action's base sample
        self.eps = np.zeros((t_len, e, d, ACTION_SIZE), np.float32)  # that sample, standardised (the entropy's draws)
        self.val = np.zeros((t_len, e, d), np.float32)
        self.rew = np.zeros((t_len, e, d), np.float32)
        self.done = np.zeros((t_len, e, d), np.float32)


def collect(env: BatchedEnv, model: ActorCritic, obs: np.ndarray, buf: Rollout, gamma: float
            ) -> tuple[np.ndarray, np.ndarray, dict[str, list[float]]]:
    """Step ``env`` for one rollout from ``obs`` (E, D, obs) with the stochastic policy, filling ``buf``; time-outs
    bootstrap from the true final observation. Returns the next observation, its values (E, D) and the reward
    terms' per-step means."""
    d = env.n_drones
    terms: dict[str, list[float]] = {}
    with torch.no_grad():
        for t in range(len(buf.obs)):
            o = torch.as_tensor(obs)
            dist = model.dist(o)
            a = model.sample(dist)
            buf.obs[t], buf.act[t] = obs, a.numpy()
            u = model.base_sample(a)
            buf.logp[t] = model.base_log_prob(dist.loc, u).numpy()
            buf.eps[t] = ((u - dist.loc) / dist.scale).numpy()
            buf.val[t] = model.value(o).numpy()
            nxt, rew, term, trunc, info = env.step(a.numpy())
            r = np.repeat(rew[:, None], d, 1).astype(np.float32)
            if trunc.any():  # bootstrap time-outs from the true final observation
                ids = info["episode_ids"]
                final_v = model.value(torch.as_tensor(info["final_obs"])).numpy()
                tr_ids = trunc[ids] & ~term[ids]
                r[ids[tr_ids]] += gamma * final_v[tr_ids]
            buf.rew[t] = r
            buf.done[t] = (term | trunc)[:, None]
            obs = nxt.copy()
            for k, v in info.get("reward_terms", {}).items():
                terms.setdefault(k, []).append(float(np.mean(v)))
        last_v = model.value(torch.as_tensor(obs)).numpy()
    return obs, last_v, terms


def update(model: ActorCritic, opt: torch.optim.Optimizer, buf: Rollout, adv: np.ndarray, ret: np.ndarray,
           args: Args, ent_coef: float) -> dict[str, float]:
    """``args.epochs`` epochs of clipped-surrogate minibatch steps over the rollout; the mean losses.

    Every (t, env, drone) sample is one drone's step with its own advantage. Each sample's actor input (its drone's
    observation) and critic input (that, then the joint observation of its env-step) are laid out once per rollout,
    (T E D, ...) in (t, env, drone) order, so a minibatch is one gather of rows."""
    t_len, e, d, obs_dim = buf.obs.shape
    obs_t = torch.as_tensor(buf.obs)  # (T, E, D, obs)
    flat = {"local": obs_t.reshape(-1, obs_dim), "critic": model.critic_input(obs_t).reshape(t_len * e * d, -1),
            "u": model.base_sample(torch.as_tensor(buf.act.reshape(-1, ACTION_SIZE))),
            "logp": torch.as_tensor(buf.logp.reshape(-1)), "eps": torch.as_tensor(buf.eps.reshape(-1, ACTION_SIZE)),
            "adv": torch.as_tensor(adv.reshape(-1)), "ret": torch.as_tensor(ret.reshape(-1))}
    flat["adv"] = (flat["adv"] - flat["adv"].mean()) / (flat["adv"].std() + 1e-8)
    n = t_len * e * d
    sums = torch.zeros(5)  # surrogate, value, entropy, approx KL, clip fraction: summed without a sync per step
    count = 0
    for _ in range(args.epochs):
        perm = torch.randperm(n)
        for start in range(0, n, args.minibatch):
            idx = perm[start:start + args.minibatch]
            mean = model.actor(flat["local"][idx])
            logp = model.base_log_prob(mean, flat["u"][idx])
            ratio = torch.exp(logp - flat["logp"][idx])
            a_ = flat["adv"][idx]
            surrogate = -torch.min(ratio * a_, ratio.clamp(1 - args.clip, 1 + args.clip) * a_).mean()
            v = model.critic(flat["critic"][idx]).squeeze(-1)
            v_loss = (v - flat["ret"][idx]).pow(2).mean()
            entropy = model.entropy(mean, flat["eps"][idx]) if args.entropy == "squashed" else model.entropy()
            loss = surrogate + args.value_coef * v_loss - ent_coef * entropy
            opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(model.parameters(), args.max_grad_norm, foreach=True)
            opt.step()
            with torch.no_grad():
                log_r = logp - flat["logp"][idx]
                sums += torch.stack([surrogate, v_loss, entropy, (torch.expm1(log_r) - log_r).mean(),
                                     ((ratio - 1.0).abs() > args.clip).float().mean()])
            count += 1
    return dict(zip(("surrogate", "value", "entropy", "approx_kl", "clip_fraction"), (sums / count).tolist(),
                    strict=True))


def train(args: Args, task=None) -> Path:
    """Train; returns the run folder. ``task``: a ``wildsim.interfaces.contract.BatchedEnv`` class (``task(n_envs,
    seed=...)``, e.g. ``train.toy.ToyReach``) used instead of the simulator."""
    args = common.prepare(Args, args)
    cfg = common.env_config(args) if task is None else None
    common.seed_everything(args.seed, args.threads)
    seed = common.train_seed(args.seed)
    env: BatchedEnv = Simulator(cfg, n_envs=args.num_envs, seed=seed) if task is None else task(
        args.num_envs, seed=seed)
    e, d, obs_dim = env.n_envs, env.n_drones, env.obs_size
    rollout = e * args.steps_per_env
    if (rollout * d) % args.minibatch:
        raise common.ConfigError(f"minibatch: {rollout * d} drone-samples per rollout is not a multiple of "
                                 f"{args.minibatch}")
    model = ActorCritic(obs_dim, d, args.hidden, args.init_log_std, squash=args.distribution == "tanh-gaussian")
    opt = torch.optim.Adam(model.parameters(), lr=args.lr, fused=True)  # one kernel over every parameter
    run = common.Run("mappo", args, cfg, None if task is None else task.episodes)
    total_iters = max(1, math.ceil(args.total_steps / rollout))
    if run.resuming:
        tr = run.load_last()["train"]
        model.load_state_dict(tr["model"])
        opt.load_state_dict(tr["opt"])
        env.set_state(tr["sim"])

    def policy_sec() -> dict:
        return policy_section("gaussian", model.actor, obs_dim, d, args.hidden, squash=ppo.SQUASH[args.distribution])

    buf = Rollout(args.steps_per_env, e, d, obs_dim)
    obs = env.obs.copy()
    while run.step < total_iters * rollout:
        frac = min(1.0, run.step / (total_iters * rollout))
        for g in opt.param_groups:
            g["lr"] = args.lr * (1.0 - (1.0 - args.lr_final) * frac)
        ent_coef = args.entropy_start + (args.entropy_end - args.entropy_start) * frac
        obs, last_v, terms = collect(env, model, obs, buf, args.gamma)
        adv, ret = gae(buf.rew, buf.val, buf.done, last_v, args.gamma, args.lam)
        run.advance(rollout)
        run.check_finite(update(model, opt, buf, adv, ret, args, ent_coef))
        run.log({f"reward/{k}": float(np.mean(v)) for k, v in terms.items()} |
                {"loss/entropy_coef": ent_coef, "loss/learning_rate": opt.param_groups[0]["lr"],
                 "loss/action_std": float(model.log_std.detach().exp().mean())})
        run.log_perf()
        run.periodic(policy_sec, lambda: {"model": model.state_dict(), "opt": opt.state_dict(),
                                          "sim": env.get_state()},
                     last=run.step >= total_iters * rollout)
    run.finish()
    return run.dir


def main(argv: list[str] | None = None) -> Path:
    return common.main("wildsim.train.mappo", Args, train, argv, __doc__)


if __name__ == "__main__":
    cli.run(main)
