"""PPO through rsl-rl-lib's public interfaces: its ``PPO`` (built by ``OnPolicyRunner``) over the batched simulator.

    python -m train.ppo --preset paper-single --behaviour crw --total-steps 2000000 --seed 1

The paper's hyperparameters where rsl-rl allows them: actor and critic 2 x 256 LeakyReLU MLPs, Adam
lr 3e-4 decayed linearly to 10 %, clip 0.2, GAE lambda 0.95, gamma 0.99, value coefficient 0.5, grad
clip 0.5, entropy coefficient 0.02 -> 0.001 (linear), rollout 8192 (256 envs x 32 steps), minibatch
256, 4 epochs, state-independent log-std initialised at -1, 2 M steps. Actions are tanh-squashed with
the log-prob correction, as in the paper (``--distribution tanh-gaussian``, the default: rsl-rl 5.5.1 has
no such distribution, ``wildsim.train.squashed.TanhGaussianDistribution`` adds it through rsl-rl's ``module:Class``
names; evaluation uses tanh(mean)); ``--distribution gaussian`` is rsl-rl's own Gaussian
(the simulator clips actions to [-1, 1]; evaluation uses clip(mean)). Differences, because rsl-rl
has no such option: the value loss is clipped (rsl-rl's default); and the two schedules are applied by
this file before every update (rsl-rl has only fixed or KL-adaptive learning rates). Time-outs are
bootstrapped by rsl-rl from ``extras["time_outs"]``.

Our additions around rsl-rl's PPO (without changing rsl-rl): periodic deterministic evaluation on
held-out seeds picks ``best.pt``; ``last.pt`` holds the algorithm state, the env state and the RNG
states, so ``--resume RUN`` continues exactly where a killed run stopped.
"""

from __future__ import annotations

import contextlib
import copy
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Literal

import numpy as np
import torch
from rsl_rl.runners import OnPolicyRunner

from wildsim.interfaces.rsl import RslRlVecEnv
from wildsim.tools import cli
from wildsim.train import common
from wildsim.train.policy import policy_section


@dataclass
class Args(common.CommonArgs):
    """PPO (rsl-rl-lib) on the batched simulator."""

    steps_per_env: int = 32
    """rollout length per env; rollout size = num_envs x steps_per_env (paper: 8192)"""
    minibatch: int = 256
    """minibatch size (rollout size must be a multiple)"""
    epochs: int = 4
    """optimisation epochs per rollout"""
    lr_final: float = 0.1
    """final learning rate as a fraction of lr (linear decay)"""
    entropy_start: float = 0.02
    """entropy coefficient at the start"""
    entropy_end: float = 0.001
    """entropy coefficient at the end (linear)"""
    clip: float = 0.2
    """PPO ratio clip (also the value clip)"""
    lam: float = 0.95
    """GAE lambda"""
    value_coef: float = 0.5
    """value loss coefficient"""
    max_grad_norm: float = 0.5
    """gradient norm clip"""
    init_log_std: float = -1.0
    """initial log standard deviation of the Gaussian policy"""
    distribution: Literal["tanh-gaussian", "gaussian"] = "tanh-gaussian"
    """tanh-gaussian: actions tanh(u), u Gaussian, with the log-prob correction (the paper's); gaussian: the
    Gaussian's samples, clipped to [-1, 1] by the simulator"""

    BEFORE: ClassVar[dict] = {"distribution": "gaussian"}
    """the behaviour of runs created before these options existed (``common.resolve_resume``)"""


DISTRIBUTIONS = {"tanh-gaussian": "wildsim.train.squashed:TanhGaussianDistribution", "gaussian": "GaussianDistribution"}
SQUASH = {"tanh-gaussian": "tanh", "gaussian": "clip"}  # the saved policy's action from its mean


def runner_config(args: Args) -> dict:
    """The flat rsl-rl runner dict (pass a deep copy: rsl-rl edits it)."""
    rollout = args.num_envs * args.steps_per_env
    if rollout % args.minibatch:
        raise common.ConfigError(f"minibatch: rollout {rollout} (num_envs x steps_per_env) is not a multiple of "
                                 f"{args.minibatch}")
    return {
        "num_steps_per_env": args.steps_per_env,
        "save_interval": 10**9,  # checkpoints are ours (atomic, with simulator state); rsl-rl's writer is off
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "check_for_nan": True,
        "algorithm": {"class_name": "PPO", "num_learning_epochs": args.epochs,
                      "num_mini_batches": rollout // args.minibatch, "clip_param": args.clip, "gamma": args.gamma,
                      "lam": args.lam, "value_loss_coef": args.value_coef, "entropy_coef": args.entropy_start,
                      "learning_rate": args.lr, "max_grad_norm": args.max_grad_norm, "schedule": "fixed",
                      "desired_kl": None, "use_clipped_value_loss": True},
        "actor": {"class_name": "MLPModel", "hidden_dims": list(args.hidden), "activation": "lrelu",
                  "obs_normalization": False,
                  "distribution_cfg": {"class_name": DISTRIBUTIONS[args.distribution],
                                       "init_std": math.exp(args.init_log_std), "std_type": "log"}},
        "critic": {"class_name": "MLPModel", "hidden_dims": list(args.hidden), "activation": "lrelu",
                   "obs_normalization": False},
    }


class _LoggedEnv(RslRlVecEnv):
    """The rsl-rl adapter, averaging ``extras["log"]`` (reward terms, finished episodes) between updates."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.sums: dict[str, list[float]] = {}

    def step(self, actions):
        out = super().step(actions)
        for k, v in out[3]["log"].items():
            self.sums.setdefault(k.lstrip("/"), []).append(v)
        return out

    def pop_log(self) -> dict[str, float]:
        logs = {k: float(np.mean(v)) for k, v in self.sums.items()}
        self.sums = {}
        return logs


def actor_policy(alg, args: Args, obs_dim: int) -> dict:
    """The deterministic actor of rsl-rl's ``PPO`` (its policy's MLP) as a checkpoint policy section."""
    return policy_section("gaussian", alg.get_policy().mlp, obs_dim, 1, args.hidden,
                          squash=SQUASH[args.distribution])


def train(args: Args, task=None) -> Path:
    """Train; returns the run folder. ``task``: a single-drone ``wildsim.interfaces.contract.BatchedEnv`` class
    (``task(n_envs, seed=...)``, e.g. ``train.toy.ToyReach``) used instead of the simulator."""
    args = common.prepare(Args, args)
    cfg = common.env_config(args) if task is None else None
    common.seed_everything(args.seed, args.threads)
    sim = None if task is None else task(args.num_envs, seed=common.train_seed(args.seed))
    env = _LoggedEnv(cfg, num_envs=args.num_envs, seed=common.train_seed(args.seed), sim=sim)
    with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints the model summaries
        alg = OnPolicyRunner(env, copy.deepcopy(runner_config(args)), log_dir=None, device="cpu").alg
    obs_dim = env.sim.obs_size
    run = common.Run("ppo", args, cfg, None if task is None else task.episodes)
    rollout = args.num_envs * args.steps_per_env
    total = max(1, math.ceil(args.total_steps / rollout)) * rollout
    if run.resuming:
        ckpt = run.load_last()
        alg.load(ckpt["train"]["runner"], None, strict=True)
        env.set_state(ckpt["train"]["env"])

    def state() -> dict:
        return {"runner": alg.save(), "env": env.get_state()}

    # rsl-rl's own iteration (OnPolicyRunner.learn) through its public PPO interface, with the two schedules
    # applied before every update and our evaluation and checkpoints after it.
    obs = env.get_observations()
    alg.train_mode()
    while run.step < total:
        with torch.inference_mode():
            for _ in range(args.steps_per_env):
                obs, rewards, dones, extras = env.step(alg.act(obs))
                alg.process_env_step(obs, rewards, dones, extras)
            alg.compute_returns(obs)
        frac = min(1.0, run.step / total)
        alg.learning_rate = args.lr * (1.0 - (1.0 - args.lr_final) * frac)
        for group in alg.optimizer.param_groups:
            group["lr"] = alg.learning_rate
        alg.entropy_coef = args.entropy_start + (args.entropy_end - args.entropy_start) * frac
        losses = alg.update()
        run.advance(rollout)
        run.check_finite(losses)
        dist = alg.get_policy().distribution
        std = dist.log_std_param.exp() if dist.std_type == "log" else dist.std_param
        run.log(env.pop_log() | {"loss/learning_rate": alg.learning_rate, "loss/entropy_coef": alg.entropy_coef,
                                 "loss/action_std": float(std.detach().mean())})
        run.log_perf()
        run.periodic(lambda: actor_policy(alg, args, obs_dim), state, last=run.step >= total)
    run.finish()
    return run.dir


def main(argv: list[str] | None = None) -> Path:
    return common.main("wildsim.train.ppo", Args, train, argv, __doc__)


if __name__ == "__main__":
    cli.run(main)
