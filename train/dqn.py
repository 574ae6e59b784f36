"""Branching dueling DQN, written out in one file (after Tavakoli et al. 2018 and cleanrl's ``dqn.py``).

    python -m train.dqn --preset paper-single --behaviour crw --total-steps 2000000 --seed 1

The paper's discretisation (``train.policy``): a direction branch of 26 camera-frame unit vectors
({-1, 0, 1}^3 without 0), a speed branch of 13 bins and a camera-yaw branch of 7 bins. The network
(``BranchingQNet``) has a shared 2 x 256 LeakyReLU trunk, a scalar value V and one advantage head per
branch: Q_b = V + A_b - mean(A_b). The target is Double DQN on the branch mean: each branch's next
action is the online network's argmax, valued by the target network, and the per-branch values are
averaged, ``y = r + gamma (1 - terminated) mean_b Q'_b(s', argmax_a Q_b(s', a))``.

As the authors did (the defaults): the branch mean ``Q(s, a) = mean_b Q_b(s, a_b)`` regresses on y with the
Huber loss (``--loss branch-mean``); one epsilon coin per env step decides for all branches together, every
branch random or every branch greedy (``--exploration joint``); gradients are clipped at norm 1
(``--grad-clip 1.0``). The other values: every branch's Q_b(s, a_b) regresses on y, Huber averaged over branches,
as in Tavakoli et al. (``--loss per-branch``); one coin per branch (``--exploration per-branch``); no clipping
(``--grad-clip 0``); a run folder without these options resumes with them (``Args.BEFORE``).

Soft target updates (tau 0.005), epsilon from 1 to 0.05 over 500 k steps, replay 200 k, learning after
10 k steps, one gradient step per 10 env steps, minibatch 256, Adam 3e-4, gamma 0.99, 2 M steps.

``last.pt`` holds networks, optimiser, the filled part of the replay buffer, the simulator state and
RNG states: ``--resume`` continues the same run.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Literal

import numpy as np
import torch
import torch.nn.functional as F

from wildsim.interfaces.contract import BatchedEnv
from wildsim.sim.simulator import Simulator
from wildsim.tools import cli
from wildsim.train import common
from wildsim.train.policy import BRANCHES, BranchingQNet, decode_bins, policy_section
from wildsim.train.sac import Replay, transitions


@dataclass
class Args(common.OffPolicyArgs):
    """Branching dueling DQN on the batched simulator."""

    total_steps: int = 2_000_000
    """environment steps to train for (paper: 2 M)"""
    buffer_size: int = 200_000
    """replay buffer capacity (transitions)"""
    learn_every: int = 10
    """env steps per gradient step"""
    tau: float = 0.005
    """soft target update factor (per gradient step)"""
    eps_start: float = 1.0
    """initial exploration rate"""
    eps_end: float = 0.05
    """final exploration rate"""
    eps_decay_steps: int = 500_000
    """env steps of the linear epsilon decay"""
    loss: Literal["branch-mean", "per-branch"] = "branch-mean"
    """branch-mean: Huber(mean_b Q_b(s, a_b), y) (the authors'); per-branch: mean_b Huber(Q_b(s, a_b), y)"""
    exploration: Literal["joint", "per-branch"] = "joint"
    """joint: one epsilon coin for all branches (the authors'); per-branch: one coin per branch"""
    grad_clip: float = 1.0
    """gradient norm clip (the authors' 1.0; 0: no clipping)"""

    BEFORE: ClassVar[dict] = {"loss": "per-branch", "exploration": "per-branch", "grad_clip": 0.0}
    """the behaviour of runs created before these options existed (``common.resolve_resume``)"""


def epsilon(step: int, args: Args) -> float:
    return args.eps_end + (args.eps_start - args.eps_end) * max(0.0, 1.0 - step / args.eps_decay_steps)


def td_target(online: BranchingQNet, target: BranchingQNet, nxt: torch.Tensor, rew: torch.Tensor,
              term: torch.Tensor, gamma: float) -> torch.Tensor:
    """Double-DQN target on the branch mean (N,)."""
    with torch.no_grad():
        best = [q.argmax(-1, keepdim=True) for q in online(nxt)]
        q_next = torch.stack([q.gather(-1, a).squeeze(-1) for q, a in zip(target(nxt), best, strict=True)], -1)
        return rew + gamma * (1.0 - term) * q_next.mean(-1)


def td_loss(online: BranchingQNet, target: BranchingQNet, batch: dict[str, torch.Tensor], gamma: float,
            mode: str) -> tuple[torch.Tensor, torch.Tensor]:
    """Huber loss of a minibatch (``obs`` (N, obs), ``act`` (N, branches) bin indices, ``rew``, ``next``, ``term``)
    and the taken actions' values Q_b(s, a_b) (N, branches). ``mode`` "branch-mean": Huber(mean_b Q_b(s, a_b), y)
    averaged over the batch; "per-branch": Huber(Q_b(s, a_b), y) averaged over the batch, then over branches."""
    y = td_target(online, target, batch["next"], batch["rew"], batch["term"], gamma)
    idx = batch["act"].long()
    taken = torch.stack([qb.gather(-1, idx[:, i:i + 1]).squeeze(-1) for i, qb in enumerate(online(batch["obs"]))],
                        -1)
    if mode == "branch-mean":
        return F.smooth_l1_loss(taken.mean(-1), y), taken
    return torch.stack([F.smooth_l1_loss(qb, y) for qb in taken.unbind(-1)]).mean(), taken


def explore(greedy: np.ndarray, eps: float, rng: np.random.Generator, mode: str,
            branches: tuple[int, ...] = BRANCHES) -> np.ndarray:
    """Epsilon-greedy bin indices (N, branches) from the greedy ones: ``mode`` "joint": with probability ``eps``
    a row's every branch is drawn uniformly, else the row stays greedy; "per-branch": each entry on its own coin."""
    n, k = greedy.shape
    coin = rng.random((n, 1) if mode == "joint" else (n, k)) < eps
    return np.where(coin, rng.integers(0, branches, (n, k)), greedy)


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
        raise common.ConfigError(f"drones: DQN is single-drone, the config has {env.n_drones} (use train.mappo)")
    obs_dim = env.obs_size
    q, q_t = BranchingQNet(obs_dim, args.hidden), BranchingQNet(obs_dim, args.hidden)
    q_t.load_state_dict(q.state_dict())
    opt = torch.optim.Adam(q.parameters(), lr=args.lr)
    buffer = Replay(args.buffer_size, obs_dim, len(BRANCHES))  # actions stored as branch indices
    rng = np.random.default_rng(args.seed)
    run = common.Run("dqn", args, cfg, None if task is None else task.episodes)
    updates_due = 0.0
    if run.resuming:
        tr = run.load_last()["train"]
        q.load_state_dict(tr["q"])
        q_t.load_state_dict(tr["q_t"])
        opt.load_state_dict(tr["opt"])
        buffer.load(tr["buffer"])
        rng.bit_generator.state = tr["rng_np"]
        env.set_state(tr["sim"])
        updates_due = tr["updates_due"]

    def policy_sec() -> dict:
        return policy_section("branching", q, obs_dim, 1, args.hidden)

    def state() -> dict:
        return {"q": q.state_dict(), "q_t": q_t.state_dict(), "opt": opt.state_dict(), "buffer": buffer.state(),
                "rng_np": rng.bit_generator.state, "sim": env.get_state(), "updates_due": updates_due}

    def greedy(o: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return np.stack([b.argmax(-1).numpy() for b in q(torch.as_tensor(o))], axis=1)

    def update() -> dict[str, float]:
        loss, taken = td_loss(q, q_t, buffer.sample(args.batch_size, rng), args.gamma, args.loss)
        common.optimise(opt, loss, list(q.parameters()), args.grad_clip)
        with torch.no_grad():
            for p, pt in zip(q.parameters(), q_t.parameters(), strict=True):
                pt.mul_(1.0 - args.tau).add_(p, alpha=args.tau)
        return {"td": loss.item(), "q_mean": float(taken.mean().detach())}

    next_log = run.step + 100 * args.num_envs
    obs = env.obs[:, 0].copy()
    losses: dict[str, list[float]] = {}
    n = args.num_envs
    while run.step < args.total_steps:
        idx = explore(greedy(obs), epsilon(run.step, args), rng, args.exploration)
        nxt, rew, term, _trunc, info = env.step(decode_bins(idx)[:, None])
        buffer.add(**transitions(obs, idx.astype(np.float32), nxt, rew, term, info))
        obs = nxt[:, 0].copy()
        run.advance(n)
        if run.step >= args.learning_starts:
            updates_due = run.gradient_steps(updates_due + n / args.learn_every, update, losses)
        if run.step >= next_log:
            next_log += 100 * n
            run.flush_losses(losses)
            run.log({f"reward/{k}": float(np.mean(v)) for k, v in info.get("reward_terms", {}).items()} |
                    {"loss/epsilon": epsilon(run.step, args)})
            run.log_perf()
        run.periodic(policy_sec, state, last=run.step >= args.total_steps)
    run.finish()
    return run.dir


def main(argv: list[str] | None = None) -> Path:
    return common.main("wildsim.train.dqn", Args, train, argv, __doc__)


if __name__ == "__main__":
    cli.run(main)
