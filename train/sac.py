"""Soft actor-critic, written out in one file (after cleanrl's ``sac_continuous_action.py``).

    python -m train.sac --preset paper-single --behaviour crw --total-steps 800000 --seed 1

Twin Q-networks with Polyak-averaged targets (tau 0.005), a tanh-squashed Gaussian actor with the
log-prob correction ``log pi(a) = log N(u) - sum log(1 - tanh(u)^2)``, automatic temperature from 0.2
with target entropy -|A| = -5, a uniform replay buffer (1 M), minibatch 256, one gradient step per
8 env steps (``update_every``) after ``learning_starts`` uniformly random steps; 2 x 256 LeakyReLU
networks, Adam 3e-4, gamma 0.99, 800 k steps. Envs are stepped together by the batched simulator;
time-outs bootstrap (only termination cuts the target), the true last observation of a finished
episode comes from ``info["final_obs"]``.

As the authors did (the defaults): learning starts after 256 random steps (``--learning-starts 256``), the
actor's log-std is clamped to [-20, 2] (``--log-std-min -20``), and the gradients of the critics (both together)
and of the actor are clipped at norm 1 (``--grad-clip 1.0``; the temperature's are not). The other values
(``Args.BEFORE``, with which a run folder made without these options resumes): ``--learning-starts 10000
--log-std-min -5 --grad-clip 0``.

``last.pt`` holds networks, optimisers, temperature, the filled part of the replay buffer, the
simulator state and RNG states: ``--resume`` continues the same run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from wildsim.interfaces.contract import ACTION_SIZE, BatchedEnv
from wildsim.sim.simulator import Simulator
from wildsim.tools import cli
from wildsim.train import common
from wildsim.train.policy import mlp, policy_section


@dataclass
class Args(common.OffPolicyArgs):
    """SAC on the batched simulator."""

    total_steps: int = 800_000
    """environment steps to train for (paper: 800 k)"""
    update_every: int = 8
    """env steps per gradient step"""
    tau: float = 0.005
    """target network Polyak factor"""
    alpha_init: float = 0.2
    """initial temperature"""
    learning_starts: int = 256
    """env steps of uniformly random actions before learning (the authors' 256)"""
    log_std_min: float = -20.0
    """lower clamp of the actor's log-std (the authors' -20; the upper one is 2)"""
    grad_clip: float = 1.0
    """gradient norm clip of the critics and of the actor (the authors' 1.0; 0: no clipping)"""

    BEFORE: ClassVar[dict] = {"log_std_min": -5.0, "grad_clip": 0.0}
    """the behaviour of runs created before these options existed (``common.resolve_resume``)"""


LOG_STD_MAX = 2.0


class Actor(nn.Module):
    def __init__(self, obs_dim: int, hidden: tuple[int, ...], log_std_min: float = -20.0):
        super().__init__()
        self.net = mlp(obs_dim, 2 * ACTION_SIZE, hidden)
        self.log_std_min = log_std_min

    def mean_log_std(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Means and log-stds (N, A) of the Gaussian before the squash, log-std clamped to [log_std_min, 2]."""
        mean, log_std = self.net(obs).chunk(2, dim=-1)
        return mean, log_std.clamp(self.log_std_min, LOG_STD_MAX)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Sampled tanh-squashed action and its log-probability (N,)."""
        mean, log_std = self.mean_log_std(obs)
        normal = torch.distributions.Normal(mean, log_std.exp())
        u = normal.rsample()
        a = torch.tanh(u)
        logp = normal.log_prob(u).sum(-1) - torch.log(1.0 - a.pow(2) + 1e-6).sum(-1)
        return a, logp


class QNet(nn.Module):
    def __init__(self, obs_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.net = mlp(obs_dim + ACTION_SIZE, 1, hidden)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([obs, act], -1)).squeeze(-1)


class Replay:
    """Uniform replay of (obs, action, reward, next obs, terminated) in preallocated float32 arrays."""

    def __init__(self, capacity: int, obs_dim: int, act_dim: int):
        self.capacity, self.pos, self.full = capacity, 0, False
        self.data = {"obs": np.zeros((capacity, obs_dim), np.float32), "act": np.zeros((capacity, act_dim), np.float32),
                     "rew": np.zeros(capacity, np.float32), "next": np.zeros((capacity, obs_dim), np.float32),
                     "term": np.zeros(capacity, np.float32)}

    def __len__(self) -> int:
        return self.capacity if self.full else self.pos

    def add(self, **batch: np.ndarray) -> None:
        n = len(batch["rew"])
        idx = (self.pos + np.arange(n)) % self.capacity
        for k, v in batch.items():
            self.data[k][idx] = v
        self.full = self.full or self.pos + n >= self.capacity
        self.pos = int((self.pos + n) % self.capacity)

    def sample(self, n: int, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        idx = rng.integers(0, len(self), n)
        return {k: torch.as_tensor(v[idx]) for k, v in self.data.items()}

    def state(self) -> dict:
        n = len(self)
        return {"pos": self.pos, "full": self.full, "data": {k: v[:n].copy() for k, v in self.data.items()}}

    def load(self, s: dict) -> None:
        self.pos, self.full = s["pos"], s["full"]
        for k, v in s["data"].items():
            self.data[k][: len(v)] = v


def transitions(obs: np.ndarray, act: np.ndarray, nxt: np.ndarray, rew: np.ndarray, term: np.ndarray,
                info: dict) -> dict[str, np.ndarray]:
    """Single-drone transitions (E, ...) with the true last observation where an episode ended."""
    real_next = nxt[:, 0].copy()
    if "episode_ids" in info:
        real_next[info["episode_ids"]] = info["final_obs"][:, 0]
    return {"obs": obs, "act": act, "rew": rew.astype(np.float32), "next": real_next,
            "term": term.astype(np.float32)}


class Learner:
    """The SAC learner: actor, twin critics and their Polyak targets, the temperature ``log_alpha`` and the three
    Adam optimisers (critics together, actor, temperature); ``update`` is one gradient step on a replay batch."""

    def __init__(self, obs_dim: int, args: Args):
        self.args = args
        self.actor = Actor(obs_dim, args.hidden, args.log_std_min)
        self.q1, self.q2 = QNet(obs_dim, args.hidden), QNet(obs_dim, args.hidden)
        self.q1_t, self.q2_t = QNet(obs_dim, args.hidden), QNet(obs_dim, args.hidden)
        self.q1_t.load_state_dict(self.q1.state_dict())
        self.q2_t.load_state_dict(self.q2.state_dict())
        self.log_alpha = torch.tensor(math.log(args.alpha_init), requires_grad=True)
        self.q_params = list(self.q1.parameters()) + list(self.q2.parameters())
        self.q_opt = torch.optim.Adam(self.q_params, lr=args.lr)
        self.a_opt = torch.optim.Adam(self.actor.parameters(), lr=args.lr)
        self.t_opt = torch.optim.Adam([self.log_alpha], lr=args.lr)
        self.target_entropy = -float(ACTION_SIZE)
        self.modules = {"actor": self.actor, "q1": self.q1, "q2": self.q2, "q1_t": self.q1_t, "q2_t": self.q2_t}
        self.optims = {"q": self.q_opt, "actor": self.a_opt, "alpha": self.t_opt}

    def state(self) -> dict:
        return {"modules": {k: m.state_dict() for k, m in self.modules.items()},
                "optims": {k: o.state_dict() for k, o in self.optims.items()},
                "log_alpha": self.log_alpha.detach().clone()}

    def load(self, tr: dict) -> None:
        for k, m in self.modules.items():
            m.load_state_dict(tr["modules"][k])
        for k, o in self.optims.items():
            o.load_state_dict(tr["optims"][k])
        with torch.no_grad():
            self.log_alpha.copy_(tr["log_alpha"])

    def update(self, b: dict[str, torch.Tensor]) -> dict[str, float]:
        """One gradient step of the critics, the actor and the temperature on batch ``b``, then the targets'
        Polyak step; the losses as floats."""
        args, actor, q1, q2 = self.args, self.actor, self.q1, self.q2
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            a2, logp2 = actor(b["next"])
            q_next = torch.min(self.q1_t(b["next"], a2), self.q2_t(b["next"], a2)) - alpha * logp2
            y = b["rew"] + args.gamma * (1.0 - b["term"]) * q_next
        q_loss = F.mse_loss(q1(b["obs"], b["act"]), y) + F.mse_loss(q2(b["obs"], b["act"]), y)
        common.optimise(self.q_opt, q_loss, self.q_params, args.grad_clip)
        a, logp = actor(b["obs"])
        actor_loss = (alpha * logp - torch.min(q1(b["obs"], a), q2(b["obs"], a))).mean()
        common.optimise(self.a_opt, actor_loss, list(actor.parameters()), args.grad_clip)
        alpha_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        self.t_opt.zero_grad()
        alpha_loss.backward()
        self.t_opt.step()
        with torch.no_grad():
            for net, tgt in ((q1, self.q1_t), (q2, self.q2_t)):
                for p, pt in zip(net.parameters(), tgt.parameters(), strict=True):
                    pt.mul_(1.0 - args.tau).add_(p, alpha=args.tau)
        return {"q": q_loss.item(), "actor": actor_loss.item(), "alpha": alpha_loss.item(),
                "temperature": float(alpha), "entropy": float(-logp.detach().mean())}


def train(args: Args, task=None) -> Path:
    """Train; returns the run folder. ``task``: a ``wildsim.interfaces.contract.BatchedEnv`` class (``task(n_envs,
    seed=...)``, e.g. ``train.toy.ToyReach``) used instead of the simulator."""
    args = common.prepare(Args, args)
    cfg = common.env_config(args) if task is None else None
    common.seed_everything(args.seed, args.threads)
    seed = common.train_seed(args.seed)
    env: BatchedEnv = Simulator(cfg, n_envs=args.num_envs, seed=seed) if task is None else task(
        args.num_envs, seed=seed)
    if env.n_drones != 1:
        raise common.ConfigError(f"drones: SAC is single-drone, the config has {env.n_drones} (use train.mappo)")
    obs_dim = env.obs_size
    learner = Learner(obs_dim, args)
    buffer = Replay(args.buffer_size, obs_dim, ACTION_SIZE)  # zero pages: memory grows as it fills
    rng = np.random.default_rng(args.seed)
    run = common.Run("sac", args, cfg, None if task is None else task.episodes)
    updates_due = 0.0
    if run.resuming:
        tr = run.load_last()["train"]
        learner.load(tr)
        buffer.load(tr["buffer"])
        rng.bit_generator.state = tr["rng_np"]
        env.set_state(tr["sim"])
        updates_due = tr["updates_due"]

    def policy_sec() -> dict:
        return policy_section("tanh_gaussian", learner.actor.net, obs_dim, 1, args.hidden)

    def state() -> dict:
        return learner.state() | {"buffer": buffer.state(), "rng_np": rng.bit_generator.state,
                                  "sim": env.get_state(), "updates_due": updates_due}

    next_log = run.step + 10 * args.num_envs * args.update_every
    obs = env.obs[:, 0].copy()
    losses: dict[str, list[float]] = {}
    while run.step < args.total_steps:
        if run.step < args.learning_starts:
            act = rng.uniform(-1.0, 1.0, (args.num_envs, ACTION_SIZE)).astype(np.float32)
        else:
            with torch.no_grad():
                act = learner.actor(torch.as_tensor(obs))[0].numpy()
        nxt, rew, term, _trunc, info = env.step(act[:, None])
        buffer.add(**transitions(obs, act, nxt, rew, term, info))
        obs = nxt[:, 0].copy()
        run.advance(args.num_envs)
        if run.step >= args.learning_starts:
            updates_due = run.gradient_steps(updates_due + args.num_envs / args.update_every,
                                             lambda: learner.update(buffer.sample(args.batch_size, rng)), losses)
        if run.step >= next_log:
            next_log += 10 * args.num_envs * args.update_every
            run.flush_losses(losses)
            run.log({f"reward/{k}": float(np.mean(v)) for k, v in info.get("reward_terms", {}).items()})
            run.log_perf()
        run.periodic(policy_sec, state, last=run.step >= args.total_steps)
    run.finish()
    return run.dir


def main(argv: list[str] | None = None) -> Path:
    return common.main("wildsim.train.sac", Args, train, argv, __doc__)


if __name__ == "__main__":
    cli.run(main)
