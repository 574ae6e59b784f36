"""SB3 PPO's env-steps/s on the batched VecEnv against DummyVecEnv over single envs:
``python -m train.sb3_bench [--rounds 3] [--steps 16384] [--out results/bench/sb3.json]``.

What an SB3 user runs either way, with the same PPO settings (``train.sb3.ppo_kwargs``: a rollout of 8192 env steps
whatever the env count) and torch on one thread:

* ``dummy8``: ``make_vec_env(wildsim.make, n_envs=8)`` (SB3's ``DummyVecEnv`` over ``Monitor``-wrapped single envs);
* ``batched8``, ``batched64``: ``VecMonitor(wildsim.make_sb3(num_envs=8 | 64))`` (one batched simulator).

The setups take turns, ``--rounds`` rounds of ``--steps`` env steps of ``model.learn`` each, so that they share the
machine's load; per setup the JSON gives the median over rounds of the whole ``learn`` rate (collection and updates)
and of the collection alone (SB3's rollouts, timed by a callback), and the ratios to ``dummy8`` of the same round.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import wildsim
from wildsim.core.machine import machine, utc_now, write_result
from wildsim.tools import cli

SETUPS = ("dummy8", "batched8", "batched64")


def _venv(name: str, seed: int):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecMonitor

    if name == "dummy8":
        return make_vec_env(wildsim.make, n_envs=8, seed=seed)
    return VecMonitor(wildsim.make_sb3(num_envs=int(name.removeprefix("batched")), seed=seed))


def _rollout_clock():
    """An SB3 callback summing the seconds spent collecting rollouts."""
    from stable_baselines3.common.callbacks import BaseCallback

    class RolloutClock(BaseCallback):
        def __init__(self):
            super().__init__()
            self.seconds, self._t0 = 0.0, 0.0

        def _on_rollout_start(self) -> None:
            self._t0 = time.perf_counter()

        def _on_rollout_end(self) -> None:
            self.seconds += time.perf_counter() - self._t0

        def _on_step(self) -> bool:
            return True

    return RolloutClock()


def bench(rounds: int, steps: int, seed: int = 0) -> dict:
    import torch
    from stable_baselines3 import PPO

    from wildsim.train.sb3 import ppo_kwargs

    torch.set_num_threads(1)
    models = {}
    for name in SETUPS:
        venv = _venv(name, seed)
        models[name] = PPO("MlpPolicy", venv, seed=seed, **ppo_kwargs(venv.num_envs))
    rates = {name: {"learn": [], "collect": []} for name in SETUPS}
    for _ in range(rounds):
        for name, model in models.items():
            clock = _rollout_clock()
            n0, t0 = model.num_timesteps, time.perf_counter()
            model.learn(steps, callback=clock, reset_num_timesteps=False)
            wall, n = time.perf_counter() - t0, model.num_timesteps - n0
            rates[name]["learn"].append(n / wall)
            rates[name]["collect"].append(n / clock.seconds)
    out = {}
    for name in SETUPS:
        r = rates[name]
        out[name] = {"env_steps_per_s": statistics.median(r["learn"]),
                     "collect_env_steps_per_s": statistics.median(r["collect"]),
                     "rounds_env_steps_per_s": r["learn"], "rounds_collect_env_steps_per_s": r["collect"],
                     "num_envs": models[name].n_envs}
        if name != "dummy8":
            base = rates["dummy8"]
            out[name]["ratio_to_dummy8"] = statistics.median(a / b for a, b in zip(r["learn"], base["learn"],
                                                                                    strict=True))
            out[name]["collect_ratio_to_dummy8"] = statistics.median(
                a / b for a, b in zip(r["collect"], base["collect"], strict=True))
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m train.sb3_bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=cli.integer(1), default=3)
    ap.add_argument("--steps", type=cli.integer(1), default=16384, help="env steps of learn() per setup and round")
    ap.add_argument("--seed", type=cli.integer(0), default=0)
    ap.add_argument("--out", default=None, help="the JSON file (the committed one: results/bench/sb3.json)")
    args = ap.parse_args(argv)
    result = {"what": "SB3 PPO env-steps/s (learn: collection and updates; collect: rollouts only), batched VecEnv "
                      "vs DummyVecEnv over single envs, alternating rounds, torch 1 thread",
              "when": utc_now(), "machine": machine(), "rounds": args.rounds, "steps_per_round": args.steps,
              "ppo": "train.sb3.ppo_kwargs (rollout 8192 env steps, minibatch 512, 4 epochs)",
              "setups": bench(args.rounds, args.steps, args.seed)}
    for name, r in result["setups"].items():
        print(f"{name}: {r['env_steps_per_s']:,.0f} env-steps/s (collect {r['collect_env_steps_per_s']:,.0f})"
              + (f", x{r['ratio_to_dummy8']:.1f} dummy8 (collect x{r['collect_ratio_to_dummy8']:.1f})"
                 if "ratio_to_dummy8" in r else ""))
    if args.out:
        write_result(Path(args.out), result)
    return result


if __name__ == "__main__":
    main()
