"""Stable-Baselines3's own PPO or SAC on the batched VecEnv (``wildsim.make_sb3``), scored against the baseline.

    python -m train.sb3 --algo ppo --behaviour crw --envs 64 --total-steps 1000000 --out results/sb3/ppo-crw
    python -m train.sb3 --algo sac --behaviour crw --envs 8 --total-steps 100000 --out results/sb3/sac-crw

SB3 learns as it does on any VecEnv (its defaults, besides the settings below, which follow this project's own
learners, ``train.ppo`` and ``train.sac``); ``VecMonitor`` records the episodes and, for PPO, ``VecNormalize`` scales
the rewards (observations already lie in [-1, 1]). The trained policy (deterministic: the Gaussian's mean, clipped) and
the rule-based baseline are then scored on the same episodes, the paper's test seeds 42.. (``wildsim.sim.evaluation``,
as ``eval.evaluate`` scores every policy). ``--out`` gets ``summary.json`` (settings, training wall-clock and
env-steps/s, both policies' mean metrics, the paired difference and in how many episodes the learned policy scored
higher), ``episodes.csv`` (one row per episode and policy) and ``progress.csv`` (SB3's logger). The SB3 model itself
is not saved (its zip files hold pickles).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import pandas as pd

import wildsim
from wildsim.config import parse_overrides, resolve
from wildsim.core import files
from wildsim.core.machine import machine, utc_now
from wildsim.interfaces import sb3
from wildsim.policies import baselines
from wildsim.sim import evaluation
from wildsim.tools import cli

ALGOS = ("ppo", "sac")


def ppo_kwargs(num_envs: int) -> dict:
    """SB3 PPO's settings here (``train.ppo``'s where SB3 has them): a rollout of 8192 env steps, minibatch 512,
    4 epochs, lr 3e-4 decayed linearly to 10 %, log-std initialised at -1, 2 x 256 networks."""
    return {"n_steps": max(8192 // num_envs, 8), "batch_size": 512, "n_epochs": 4,
            "learning_rate": _linear(3e-4, 0.1), "gamma": 0.99, "gae_lambda": 0.95, "clip_range": 0.2,
            "ent_coef": 0.005, "max_grad_norm": 0.5, "policy_kwargs": {"log_std_init": -1.0, "net_arch": [256, 256]},
            "device": "cpu"}


def sac_kwargs(num_envs: int, total_steps: int) -> dict:
    """SB3 SAC's settings here (``train.sac``'s): one gradient step per 8 env steps after 256 random ones,
    minibatch 256, tau 0.005, Adam 3e-4, 2 x 256 networks, automatic temperature (SB3's default)."""
    return {"learning_rate": 3e-4, "buffer_size": min(total_steps, 1_000_000), "batch_size": 256,
            "learning_starts": 256, "tau": 0.005, "gamma": 0.99, "train_freq": 1,
            "gradient_steps": max(num_envs // 8, 1), "policy_kwargs": {"net_arch": [256, 256]}, "device": "cpu"}


def build(algo: str, venv, seed: int, total_steps: int, log_dir: Path | None):
    """The SB3 model over ``venv`` (wrapped in ``VecMonitor``, and ``VecNormalize`` of rewards for PPO)."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    env = VecMonitor(venv)
    if algo == "ppo":
        env = VecNormalize(env, norm_obs=False, norm_reward=True, gamma=0.99)
        model = PPO("MlpPolicy", env, seed=seed, **ppo_kwargs(venv.num_envs))
    else:
        model = SAC("MlpPolicy", env, seed=seed, **sac_kwargs(venv.num_envs, total_steps))
    if log_dir is not None:
        model.set_logger(configure(str(log_dir), ["csv"]))
    return model


def wall_clock_limit(seconds: float | None):
    """An SB3 callback that stops ``learn`` once ``seconds`` of wall-clock have passed (None: no limit)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class WallClock(BaseCallback):
        def _on_training_start(self) -> None:
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            return seconds is None or time.perf_counter() - self.t0 < seconds

    return WallClock()


def _linear(start: float, final: float):
    """SB3 schedule: ``start`` decayed linearly to ``final * start`` (``progress`` runs from 1 to 0)."""
    return lambda progress: start * (final + (1.0 - final) * progress)


def score(cfg, model, episodes: int, first_seed: int) -> pd.DataFrame:
    """The SB3 policy and the baseline on the same episodes (seeds ``first_seed``..): one row per episode each."""
    rows = []
    for name, pol in (("sb3", sb3.policy(model)), ("baseline", baselines.policy(cfg))):
        df = evaluation.run_episodes(cfg, pol, episodes, first_seed=first_seed)
        df.insert(0, "policy", name)
        rows.append(df)
    return pd.concat(rows, ignore_index=True)


def summarise(df: pd.DataFrame) -> dict:
    """Mean metrics of each policy, and the paired total-reward difference (SB3 minus baseline)."""
    out = {}
    for name, part in df.groupby("policy"):
        out[name] = {m: float(part[m].mean()) for m in evaluation.METRICS} | {
            "total_reward_std": float(part["total_reward"].std(ddof=0))}
    a = df[df.policy == "sb3"].set_index("seed")["total_reward"]
    b = df[df.policy == "baseline"].set_index("seed")["total_reward"]
    diff = (a - b.loc[a.index]).to_numpy()
    out["paired"] = {"mean_difference": float(diff.mean()), "std_difference": float(diff.std(ddof=1)) if len(diff) > 1
                     else 0.0, "episodes": len(diff), "sb3_higher": int((diff > 0).sum())}
    out["beats_baseline"] = bool(diff.mean() > 0)
    return out


def train(args: argparse.Namespace) -> dict:
    import torch

    torch.set_num_threads(args.threads)
    overrides = {"behaviour": args.behaviour, **parse_overrides(args.set)}
    cfg = resolve(args.preset, **overrides)
    venv = wildsim.make_sb3(args.preset, num_envs=args.envs, seed=1_000_000 + 10_000 * args.seed, **overrides)
    out = Path(args.out) if args.out else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    model = build(args.algo, venv, args.seed, args.total_steps, out)
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.total_steps,
                callback=wall_clock_limit(None if args.max_minutes is None else 60.0 * args.max_minutes))
    wall = time.perf_counter() - t0
    steps = int(model.num_timesteps)
    df = score(cfg, model, args.eval_episodes, args.first_seed)
    summary = {"algo": args.algo, "preset": args.preset, "behaviour": args.behaviour, "overrides": args.set,
               "envs": args.envs, "seed": args.seed, "total_steps": steps, "budget_steps": args.total_steps,
               "max_minutes": args.max_minutes, "stopped_by_wall_clock": steps < args.total_steps,
               "train_wall_clock_s": wall,
               "env_steps_per_s": steps / wall, "torch_threads": args.threads,
               "eval_episodes": args.eval_episodes, "first_seed": args.first_seed,
               "command": "python -m train.sb3 " + " ".join(args.argv), "when": utc_now(), "machine": machine(),
               "result": summarise(df)}
    if out is not None:
        files.write_text(out / "episodes.csv", df.to_csv(index=False))
        files.write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m train.sb3", description=__doc__.split("\n\n")[0])
    ap.add_argument("--algo", choices=ALGOS, default="ppo")
    ap.add_argument("--preset", default="paper-single", choices=("paper-single",))
    ap.add_argument("--behaviour", default="crw")
    ap.add_argument("--envs", type=cli.integer(1), default=64, help="envs of the batched VecEnv")
    ap.add_argument("--total-steps", type=cli.integer(1), default=1_000_000, help="env steps of training")
    ap.add_argument("--seed", type=cli.integer(0), default=1)
    ap.add_argument("--max-minutes", type=float, default=None,
                    help="stop training after this much wall-clock (then evaluate what was learnt)")
    ap.add_argument("--eval-episodes", type=cli.integer(1), default=100, help="paired evaluation episodes")
    ap.add_argument("--first-seed", type=cli.integer(0), default=evaluation.PAPER_SEED)
    ap.add_argument("--threads", type=cli.integer(1), default=1, help="torch threads")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="config overrides (dotted paths)")
    ap.add_argument("--out", default=None, help="folder for summary.json, episodes.csv, progress.csv")
    return ap


def main(argv: list[str] | None = None) -> dict:
    import sys

    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser().parse_args(argv)
    args.argv = argv
    summary = train(args)
    r = summary["result"]
    print(f"{args.algo}: {summary['total_steps']:,} steps in {summary['train_wall_clock_s']:.0f} s "
          f"({summary['env_steps_per_s']:,.0f} env-steps/s); total reward {r['sb3']['total_reward']:.3f} vs baseline "
          f"{r['baseline']['total_reward']:.3f} on {r['paired']['episodes']} paired episodes "
          f"(higher in {r['paired']['sb3_higher']})")
    return summary


if __name__ == "__main__":
    main()
