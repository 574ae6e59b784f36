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
from it; evaluation uses tanh(mean)); ``--distribution gaussian`` is ours before: the Gaussian's samples,
clipped to [-1, 1] by the simulator (evaluation uses clip(mean)). The entropy bonus is the base Gaussian's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from wildsim import cli
from wildsim.contract import ACTION_SIZE, BatchedEnv
from wildsim.sim import Simulator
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
        """(E, D, obs) -> (E, D, obs (own) + D obs (joint))."""
        e, d, n = obs.shape
        joint = obs.reshape(e, 1, d * n).expand(e, d, d * n)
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


def train(args: Args, task=None) -> Path:
    """Train; returns the run folder. ``task``: a ``wildsim.contract.BatchedEnv`` class (``task(n_envs,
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
    opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    run = common.Run("mappo", args, cfg, None if task is None else task.episodes)
    total_iters = max(1, math.ceil(args.total_steps / rollout))
    if run.resuming:
        tr = run.load_last()["train"]
        model.load_state_dict(tr["model"])
        opt.load_state_dict(tr["opt"])
        env.set_state(tr["sim"])

    def policy_sec() -> dict:
        return policy_section("gaussian", model.actor, obs_dim, d, args.hidden, squash=ppo.SQUASH[args.distribution])

    t_len = args.steps_per_env
    obs_buf = np.zeros((t_len, e, d, obs_dim), np.float32)
    act_buf = np.zeros((t_len, e, d, ACTION_SIZE), np.float32)
    logp_buf = np.zeros((t_len, e, d), np.float32)
    val_buf = np.zeros((t_len, e, d), np.float32)
    rew_buf = np.zeros((t_len, e, d), np.float32)
    done_buf = np.zeros((t_len, e, d), np.float32)
    obs = env.obs.copy()
    while run.step < total_iters * rollout:
        frac = min(1.0, run.step / (total_iters * rollout))
        for g in opt.param_groups:
            g["lr"] = args.lr * (1.0 - (1.0 - args.lr_final) * frac)
        ent_coef = args.entropy_start + (args.entropy_end - args.entropy_start) * frac
        # Rollout.
        terms: dict[str, list[float]] = {}
        with torch.no_grad():
            for t in range(t_len):
                o = torch.as_tensor(obs)
                dist = model.dist(o)
                a = model.sample(dist)
                obs_buf[t], act_buf[t] = obs, a.numpy()
                logp_buf[t] = model.log_prob(dist, a).numpy()
                val_buf[t] = model.value(o).numpy()
                nxt, rew, term, trunc, info = env.step(a.numpy())
                r = np.repeat(rew[:, None], d, 1).astype(np.float32)
                if trunc.any():  # bootstrap time-outs from the true final observation
                    ids = info["episode_ids"]
                    final_v = model.value(torch.as_tensor(info["final_obs"])).numpy()
                    tr_ids = trunc[ids] & ~term[ids]
                    r[ids[tr_ids]] += args.gamma * final_v[tr_ids]
                rew_buf[t] = r
                done_buf[t] = (term | trunc)[:, None]
                obs = nxt.copy()
                for k, v in info.get("reward_terms", {}).items():
                    terms.setdefault(k, []).append(float(np.mean(v)))
            last_v = model.value(torch.as_tensor(obs)).numpy()
        adv, ret = gae(rew_buf, val_buf, done_buf, last_v, args.gamma, args.lam)
        run.advance(rollout)
        # Update: every (t, env, drone) sample is one drone's step with its own advantage.
        flat = {"obs": torch.as_tensor(obs_buf.reshape(t_len * e, d, obs_dim)),
                "act": torch.as_tensor(act_buf.reshape(-1, ACTION_SIZE)),
                "logp": torch.as_tensor(logp_buf.reshape(-1)),
                "adv": torch.as_tensor(adv.reshape(-1)), "ret": torch.as_tensor(ret.reshape(-1))}
        flat["adv"] = (flat["adv"] - flat["adv"].mean()) / (flat["adv"].std() + 1e-8)
        n = t_len * e * d
        sums = {"surrogate": 0.0, "value": 0.0, "entropy": 0.0}
        count = 0
        for _ in range(args.epochs):
            perm = torch.randperm(n)
            for start in range(0, n, args.minibatch):
                idx = perm[start:start + args.minibatch]
                step_i, drone_i = idx // d, idx % d
                joint_obs = flat["obs"][step_i]  # (B, D, obs): the env-step each sample belongs to
                local = joint_obs[torch.arange(len(idx)), drone_i]
                dist = model.dist(local)
                logp = model.log_prob(dist, flat["act"][idx])
                ratio = torch.exp(logp - flat["logp"][idx])
                a_ = flat["adv"][idx]
                surrogate = -torch.min(ratio * a_, ratio.clamp(1 - args.clip, 1 + args.clip) * a_).mean()
                v = model.critic(model.critic_input(joint_obs)[torch.arange(len(idx)), drone_i]).squeeze(-1)
                v_loss = (v - flat["ret"][idx]).pow(2).mean()
                entropy = dist.entropy().sum(-1).mean()
                loss = surrogate + args.value_coef * v_loss - ent_coef * entropy
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(model.parameters(), args.max_grad_norm)
                opt.step()
                sums["surrogate"] += surrogate.item()
                sums["value"] += v_loss.item()
                sums["entropy"] += entropy.item()
                count += 1
        run.check_finite({k: v / count for k, v in sums.items()})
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
