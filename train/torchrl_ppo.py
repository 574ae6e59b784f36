"""PPO with TorchRL's own parts on wildsim's TorchRL env, the loop of TorchRL's PPO tutorial, top to bottom.

    python -m train.torchrl_ppo --total-steps 200000 --num-envs 64 --seed 1
    python -m train.torchrl_ppo --total-steps 2048 --num-envs 8 --steps-per-env 32 --eval-episodes 0   # smoke

The env is ``wildsim.make_torchrl`` (``wildsim.interfaces.torchrl``, batch size ``(num_envs,)``, one drone); the rest
is TorchRL 0.15: a ``Collector`` (the tutorial's ``SyncDataCollector``, renamed in 0.15) gathers ``num_envs x
steps_per_env`` steps with the current policy, resetting finished envs through ``_reset``; ``GAE`` computes
advantages (truncated episodes bootstrap from their last observation, terminated ones do not); ``ClipPPOLoss``
trains a ``ProbabilisticActor`` (an MLP giving the loc and scale of a ``TanhNormal`` on [-1, 1]) and a
``ValueOperator``, ``epochs`` passes over the batch in minibatches drawn without replacement from a
``ReplayBuffer``. Hyperparameters as ``train.ppo``'s (the paper's) where TorchRL has them.

At the end the deterministic policy (the TanhNormal's mode) plays ``eval_episodes`` full episodes on the held-out
validation seeds, and the rule-based baseline plays the same episodes (``wildsim.sim.evaluation``); with ``--out``
the numbers go to a JSON file. This file is the TorchRL example: the project's own learners are ``train.ppo``,
``train.sac``, ``train.dqn`` and ``train.mappo`` (checkpoints, resume, periodic evaluation).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

import wildsim
from wildsim.config import ConfigError, parse_overrides
from wildsim.core import files
from wildsim.interfaces.torchrl import MonitoringTorchRLEnv
from wildsim.policies import baselines
from wildsim.sim import evaluation
from wildsim.tools import cli
from wildsim.train.common import TRAIN_SEED, VALIDATION_SEED


@dataclass
class Args:
    """PPO (TorchRL) on wildsim's TorchRL env, one drone."""

    preset: str = "paper-single"
    """environment preset (one drone: this loop has one actor)"""
    behaviour: str = "crw"
    """animal movement model: crw, ee, poi or lpoi"""
    set: tuple[str, ...] = ()
    """env config overrides KEY=VALUE by dotted path, e.g. reward.alpha=0.5"""
    total_steps: int = 200_000
    """environment steps to train for (summed over envs)"""
    num_envs: int = 64
    """envs stepped together by the batched simulator"""
    steps_per_env: int = 64
    """steps per env per batch; a batch is num_envs x steps_per_env"""
    minibatch: int = 256
    """minibatch size"""
    epochs: int = 4
    """passes over each batch"""
    lr: float = 3e-4
    """Adam learning rate"""
    gamma: float = 0.99
    """discount"""
    lam: float = 0.95
    """GAE lambda"""
    clip: float = 0.2
    """PPO ratio clip"""
    entropy: float = 0.01
    """entropy coefficient (TanhNormal has no closed-form entropy: ClipPPOLoss estimates it from a sample)"""
    value_coef: float = 0.5
    """value loss coefficient"""
    max_grad_norm: float = 0.5
    """gradient norm clip"""
    hidden: tuple[int, ...] = (256, 256)
    """hidden layer sizes of the actor and the critic (Tanh)"""
    seed: int = 1
    """run seed: torch and the training envs (env e: TRAIN_SEED + 10000 seed + e)"""
    eval_episodes: int = 8
    """full episodes of the final deterministic policy and of the baseline, seeds VALIDATION_SEED.. (0: none)"""
    out: Path | None = None
    """a JSON file for the arguments, the training curve and the final evaluation"""


def make_modules(env, hidden: tuple[int, ...]) -> tuple[ProbabilisticActor, ValueOperator]:
    """The tutorial's actor (MLP -> loc, scale -> TanhNormal on the action bounds) and critic (MLP -> value)."""
    n_obs, n_act = env.observation_spec["observation"].shape[-1], env.action_spec.shape[-1]
    body = nn.Sequential(
        MLP(in_features=n_obs, out_features=2 * n_act, num_cells=list(hidden), activation_class=nn.Tanh),
        NormalParamExtractor(),
    )
    space = env.action_spec.space
    actor = ProbabilisticActor(
        TensorDictModule(body, in_keys=["observation"], out_keys=["loc", "scale"]),
        spec=env.action_spec,
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": space.low[0], "high": space.high[0]},
        return_log_prob=True,
    )
    critic = ValueOperator(
        MLP(in_features=n_obs, out_features=1, num_cells=list(hidden), activation_class=nn.Tanh),
        in_keys=["observation"],
    )
    return actor, critic


def deterministic(actor: ProbabilisticActor):
    """The policy ``obs (E, 1, O) -> (E, 1, 5)`` of the evaluation: the TanhNormal's mode."""

    def act(obs: np.ndarray) -> np.ndarray:
        td = TensorDict({"observation": torch.as_tensor(obs[:, 0])}, batch_size=[obs.shape[0]])
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            return actor(td)["action"].numpy()[:, None].astype(np.float64)

    return act


def train(args: Args) -> dict:
    torch.manual_seed(args.seed)
    overrides = parse_overrides(list(args.set))
    cfg = wildsim.resolve(args.preset, behaviour=args.behaviour, **overrides)
    if cfg.n_drones != 1:
        raise ConfigError(
            f"drones: train.torchrl_ppo has one actor for one drone, got {cfg.n_drones} drones (a "
            "fleet's TorchRL env groups them under 'agents': wildsim.make_torchrl('paper-multi'))"
        )
    batch = args.num_envs * args.steps_per_env
    if batch % args.minibatch:
        raise ConfigError(f"minibatch: num_envs x steps_per_env = {batch} must be a multiple of {args.minibatch}")
    env = MonitoringTorchRLEnv(cfg, args.num_envs, seed=TRAIN_SEED + 10_000 * args.seed)
    actor, critic = make_modules(env, args.hidden)
    collector = Collector(
        env, actor, frames_per_batch=batch, total_frames=args.total_steps, auto_register_policy_transforms=False
    )  # the env needs no transform (no recurrent state)
    buffer = ReplayBuffer(
        storage=LazyTensorStorage(batch), sampler=SamplerWithoutReplacement(), batch_size=args.minibatch
    )
    advantage = GAE(gamma=args.gamma, lmbda=args.lam, value_network=critic, average_gae=True)
    loss_fn = ClipPPOLoss(
        actor,
        critic,
        clip_epsilon=args.clip,
        entropy_bonus=args.entropy > 0,
        entropy_coeff=args.entropy,
        critic_coeff=args.value_coef,
        loss_critic_type="smooth_l1",
    )
    optim = torch.optim.Adam(loss_fn.parameters(), args.lr)

    curve, t0, steps = [], time.perf_counter(), 0
    for data in collector:
        steps += data.numel()
        for _ in range(args.epochs):
            with torch.no_grad():
                advantage(data)  # with the current critic, every epoch (as the tutorial)
            buffer.extend(data.reshape(-1))
            for mb in buffer:
                losses = loss_fn(mb)
                loss = losses["loss_objective"] + losses["loss_critic"] + losses.get("loss_entropy", 0.0)
                if not torch.isfinite(loss):
                    raise RuntimeError(f"training diverged at step {steps}: loss {loss.item()}")
                optim.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(loss_fn.parameters(), args.max_grad_norm)
                optim.step()
        collector.update_policy_weights_()
        done = data["next", "done"].squeeze(-1)
        returns = data["next", "wildsim_episode", "total_reward"][done]  # sum of rewards / max_steps, as the paper
        curve.append(
            {
                "step": steps,
                "reward_per_step": data["next", "reward"].mean().item(),
                "episodes": int(done.sum()),
                "total_reward": returns.mean().item() if returns.numel() else None,
                "seconds": round(time.perf_counter() - t0, 1),
            }
        )
        c = curve[-1]
        shown = "" if c["total_reward"] is None else f" episode total_reward {c['total_reward']:.3f} ({c['episodes']})"
        print(
            f"step {steps:>9,}  reward/step {c['reward_per_step']:+.4f}{shown}  "
            f"{steps / max(c['seconds'], 1e-9):,.0f} steps/s",
            flush=True,
        )
    collector.shutdown()

    result = {
        "args": {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(args).items()},
        "curve": curve,
        "train_seconds": round(time.perf_counter() - t0, 1),
    }
    if args.eval_episodes:
        result["eval"] = evaluate(cfg, actor, args.eval_episodes)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        files.write_text(args.out, json.dumps(result, indent=2, allow_nan=False) + "\n")
    return result


def evaluate(cfg, actor, episodes: int) -> dict:
    """The deterministic policy and the rule-based baseline on the same ``episodes`` held-out episodes."""
    ppo = evaluation.run_episodes(cfg, deterministic(actor), episodes, first_seed=VALIDATION_SEED)
    base = evaluation.run_episodes(cfg, baselines.policy(cfg), episodes, first_seed=VALIDATION_SEED)
    e = {
        "episodes": episodes,
        "first_seed": VALIDATION_SEED,
        "ppo_total_reward": float(ppo["total_reward"].mean()),
        "baseline_total_reward": float(base["total_reward"].mean()),
        "ppo_calm": float(ppo["calm"].mean()),
        "baseline_calm": float(base["calm"].mean()),
    }
    print(
        f"evaluation ({episodes} episodes, seeds {VALIDATION_SEED}..): total_reward PPO "
        f"{e['ppo_total_reward']:.3f}, baseline {e['baseline_total_reward']:.3f}"
    )
    return e


def main(argv: list[str] | None = None) -> dict:
    args = cli.parse_dataclass(Args, argv, "wildsim.train.torchrl_ppo", __doc__)
    torch.set_num_threads(1)
    try:
        return train(args)
    except ConfigError as e:
        raise cli.UserError(f"config error: {e}") from e


if __name__ == "__main__":
    cli.run(main)
