"""What every learner shares: arguments, run folders, seeding, logging, evaluation, checkpoints.

Run folder ``runs/<preset>__<algo>__<behaviour>__s<seed>__<time>/``:

    config.json      the learner's arguments, the env overrides and the resolved env config
    tb/              TensorBoard scalars: reward/<term>, loss/<name>, eval/<metric>, perf/<name>
    eval.csv         every periodic evaluation (step, wall-clock, metrics, baseline on the same episodes)
    best.pt          the checkpoint with the best periodic evaluation (total reward on held-out seeds)
    last.pt          the latest checkpoint, with everything ``--resume`` needs

Seeds: three disjoint sets of episodes. The paper's test episodes are env seeds 42..141
(``eval.evaluate``); periodic evaluation during training uses ``VALIDATION_SEED`` + i; training env
``e`` of run seed ``s`` is seeded ``TRAIN_SEED + 10_000 s + e``. ``seed_everything`` seeds Python,
numpy and torch from the run seed. Checkpoints are written to a temporary file and renamed, so a
killed run never leaves a half-written one.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import random
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from tqdm import tqdm

from train.policy import batched
from wildsim import animals, baselines, evaluation
from wildsim.config import PRESETS, ConfigError, EnvConfig, parse_overrides, resolve, to_dict
from wildsim.sim import ObsLayout

VALIDATION_SEED = 100_000
TRAIN_SEED = 1_000_000
ALGOS = ("ppo", "sac", "dqn", "mappo")


class TrainingDiverged(RuntimeError):
    """A non-finite loss: training stops and the last good checkpoint is kept."""


@dataclass
class CommonArgs:
    """Arguments every learner takes."""

    preset: str = "paper-single"
    """environment preset: paper-single or paper-multi"""
    behaviour: str = "crw"
    """animal movement model to train on: crw, ee, poi or lpoi"""
    total_steps: int = 2_000_000
    """environment steps to train for (summed over parallel envs)"""
    seed: int = 1
    """run seed: Python, numpy, torch and the training envs"""
    num_envs: int = 256
    """environments stepped together by the batched simulator"""
    eval_every: int = 131_072
    """environment steps between periodic evaluations on held-out seeds (picks best.pt)"""
    eval_episodes: int = 32
    """episodes per periodic evaluation (full 2048-step episodes, seeds VALIDATION_SEED..)"""
    save_every: int = 262_144
    """environment steps between last.pt checkpoints (also written at the end)"""
    runs: Path = Path("runs")
    """folder that holds run folders"""
    name: str | None = None
    """run folder name (default <preset>__<algo>__<behaviour>__s<seed>__<time>)"""
    resume: Path | None = None
    """continue a killed run from this run folder's last.pt (its arguments are reused)"""
    set: tuple[str, ...] = ()
    """env config overrides KEY=VALUE by dotted path, e.g. reward.alpha=0.5 drones=D1,D2"""
    threads: int = 1
    """torch threads (1 is fastest for these small networks on a shared CPU)"""
    progress: bool = True
    """show a progress bar with env-steps/s"""
    lr: float = 3e-4
    """Adam learning rate"""
    gamma: float = 0.99
    """discount"""
    hidden: tuple[int, ...] = (256, 256)
    """hidden layer sizes of every network (LeakyReLU)"""


@dataclass
class OffPolicyArgs(CommonArgs):
    """Arguments of the replay-buffer learners (SAC, DQN)."""

    num_envs: int = 16
    """environments stepped together"""
    buffer_size: int = 1_000_000
    """replay buffer capacity (transitions)"""
    batch_size: int = 256
    """minibatch size"""
    learning_starts: int = 10_000
    """env steps before learning"""


def check_args(args: CommonArgs) -> None:
    """Clear errors for arguments no run can use."""
    if args.preset not in PRESETS:
        raise ConfigError(f"preset: unknown {args.preset!r}; choose from {sorted(PRESETS)}")
    if args.behaviour not in animals.synthetic():
        raise ConfigError(f"behaviour: unknown {args.behaviour!r}; choose from {animals.synthetic()}")
    for f in ("total_steps", "num_envs", "eval_every", "eval_episodes", "save_every", "threads"):
        if getattr(args, f) < 1:
            raise ConfigError(f"{f}: must be >= 1, got {getattr(args, f)}")


def env_config(args: CommonArgs) -> EnvConfig:
    return resolve(args.preset, behaviour=args.behaviour, **parse_overrides(list(args.set)))


def seed_everything(seed: int, threads: int = 1) -> None:
    torch.set_num_threads(threads)
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def train_seed(seed: int) -> int:
    return TRAIN_SEED + 10_000 * seed


def rng_state() -> dict:
    return {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}


def set_rng_state(state: dict) -> None:
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])


def atomic_save(obj: dict, path: Path) -> None:
    """``torch.save`` to a temporary file in the same folder, then rename over ``path``."""
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def resolve_resume(args_cls: type, args: CommonArgs) -> CommonArgs:
    """With ``--resume RUN``: the run's saved arguments; ``--total-steps`` (when not the default) extends the
    run, ``--progress`` may change."""
    if args.resume is None:
        return args
    run = Path(args.resume)
    cfg_file = run / "config.json"
    if not (run / "last.pt").is_file() or not cfg_file.is_file():
        raise ConfigError(f"resume: {run} is not a run folder with config.json and last.pt")
    saved = json.loads(cfg_file.read_text())["args"]
    known = {f.name for f in dataclasses.fields(args_cls)}
    kw = {k: v for k, v in saved.items() if k in known}
    default_total = next(f.default for f in dataclasses.fields(args_cls) if f.name == "total_steps")
    total = saved["total_steps"] if args.total_steps == default_total else args.total_steps  # given: extend
    kw.update(resume=run, total_steps=total, progress=args.progress, runs=Path(saved["runs"]),
              set=tuple(saved["set"]), hidden=tuple(saved["hidden"]))
    return args_cls(**kw)


class Run:
    """A run folder: config, TensorBoard writer, progress bar, periodic evaluation and checkpoints."""

    def __init__(self, algo: str, args: CommonArgs, cfg: EnvConfig | None, episodes=None):
        """``cfg`` None with ``episodes(policy, n, first_seed) -> DataFrame`` runs on a custom task
        (``train.toy``): no baseline, no env config saved."""
        from torch.utils.tensorboard import SummaryWriter

        self.algo, self.args, self.cfg = algo, args, cfg
        self.episodes = episodes or (lambda pol, n, s: evaluation.run_episodes(cfg, pol, n, first_seed=s))
        if args.resume is not None:
            self.dir = Path(args.resume)
            saved = json.loads((self.dir / "config.json").read_text())
            if saved["algo"] != algo:
                raise ConfigError(f"resume: {self.dir} is a {saved['algo']} run, not {algo}")
        else:
            name = args.name or (f"{args.preset}__{algo}__{args.behaviour}__s{args.seed}__"
                                 f"{time.strftime('%Y%m%d-%H%M%S')}")
            self.dir = Path(args.runs) / name
            self.dir.mkdir(parents=True, exist_ok=False)
            (self.dir / "config.json").write_text(json.dumps(
                {"algo": algo, "args": {k: (str(v) if isinstance(v, Path) else v)
                                        for k, v in dataclasses.asdict(args).items()},
                 "env": None if cfg is None else to_dict(cfg)}, indent=2, default=str) + "\n")
        self.writer = SummaryWriter(str(self.dir / "tb"), flush_secs=10)
        self.history: list[dict] = []
        if args.resume is not None and (self.dir / "eval.csv").is_file():
            self.history = pd.read_csv(self.dir / "eval.csv").to_dict("records")
        self.best = max((h["total_reward"] for h in self.history), default=-math.inf)
        self.step = 0
        self.elapsed0 = 0.0  # wall-clock of the run before a resume
        self.t0 = time.perf_counter()
        self.bar = tqdm(total=args.total_steps, unit="step", unit_scale=True, disable=not args.progress,
                        desc=f"{algo} {args.behaviour}", dynamic_ncols=True)
        self._baseline: float | None = None
        self._last_log = (0, time.perf_counter())
        self._next_eval = self._next_save = 0
        self._schedule()

    def _schedule(self) -> None:
        self._next_eval = (self.step // self.args.eval_every + 1) * self.args.eval_every
        self._next_save = (self.step // self.args.save_every + 1) * self.args.save_every

    # Book-keeping -------------------------------------------------------------------------------

    @property
    def elapsed(self) -> float:
        return self.elapsed0 + time.perf_counter() - self.t0

    def advance(self, steps: int) -> None:
        self.step += steps
        self.bar.update(steps)

    def log(self, scalars: dict[str, float]) -> None:
        """Namespaced scalars at the current env step (``reward/``, ``loss/``, ``eval/``, ``perf/``)."""
        for k, v in scalars.items():
            self.writer.add_scalar(k, float(v), self.step)

    def log_perf(self) -> None:
        s0, t0 = self._last_log
        now = time.perf_counter()
        if now > t0 and self.step > s0:
            rate = (self.step - s0) / (now - t0)
            self.log({"perf/env_steps_per_s": rate, "perf/wall_clock_s": self.elapsed})
            self.bar.set_postfix_str(f"{rate:,.0f} steps/s best {self.best:.3f}")
        self._last_log = (self.step, now)

    def check_finite(self, losses: dict[str, float]) -> None:
        bad = [k for k, v in losses.items() if not math.isfinite(v)]
        if bad:
            raise TrainingDiverged(f"loss {bad[0]} is {losses[bad[0]]} at step {self.step}: training stopped; "
                                   f"the last good checkpoint is {self.dir / 'last.pt'}")
        self.log({f"loss/{k}": v for k, v in losses.items()})

    # Evaluation ---------------------------------------------------------------------------------

    def baseline_score(self) -> float | None:
        """The rule-based baseline's total reward on the same held-out episodes (computed once)."""
        if self._baseline is None and self.cfg is not None:
            layout = ObsLayout(self.cfg.n_drones, self.cfg.n_animals)
            df = evaluation.run_episodes(self.cfg, lambda o: baselines.act(o, layout, baselines.BaselineParams()),
                                         self.args.eval_episodes, first_seed=VALIDATION_SEED)
            self._baseline = float(df["total_reward"].mean())
        return self._baseline

    def evaluate(self, policy) -> float:
        """Deterministic ``policy`` on the held-out seeds; logs ``eval/*`` and appends to eval.csv."""
        t = time.perf_counter()
        df = self.episodes(policy, self.args.eval_episodes, VALIDATION_SEED)
        m = df.mean(numeric_only=True).to_dict()
        row = {"step": self.step, "wall_clock_s": round(self.elapsed, 2)} | {
            k: m[k] for k in ("total_reward", "distance_reward", "disturbance_penalty", "track_fraction") if k in m
        } | {"baseline_total_reward": self.baseline_score()}
        self.history.append(row)
        pd.DataFrame(self.history).to_csv(self.dir / "eval.csv", index=False)
        self.log({f"eval/{k}": v for k, v in row.items() if k != "step" and v is not None} |
                 {"perf/eval_s": time.perf_counter() - t})
        return row["total_reward"]

    def passed_baseline_at(self) -> float | None:
        """Wall-clock (s) of the first evaluation above the baseline on the same episodes, if any."""
        for h in self.history:
            if h["baseline_total_reward"] is not None and h["total_reward"] > h["baseline_total_reward"]:
                return float(h["wall_clock_s"])
        return None

    # Checkpoints --------------------------------------------------------------------------------

    def checkpoint(self, policy: dict, state: dict) -> dict:
        return {"format": 1, "algo": self.algo, "run": {"preset": self.args.preset, "behaviour": self.args.behaviour,
                                                         "seed": self.args.seed, "dir": str(self.dir)},
                "step": self.step, "wall_clock_s": self.elapsed, "best": self.best, "policy": policy,
                "train": state | {"rng": rng_state()}}

    def _check_weights(self, policy: dict) -> None:
        bad = [k for k, v in policy["state_dict"].items() if not torch.isfinite(v).all()]
        if bad:
            raise TrainingDiverged(f"non-finite weights ({bad[0]}) at step {self.step}: training stopped; the last "
                                   f"good checkpoint is {self.dir / 'last.pt'}")

    def save_best(self, score: float, policy: dict) -> bool:
        if score > self.best:
            self.best = score
            atomic_save(self.checkpoint(policy, {}), self.dir / "best.pt")
            return True
        return False

    def save_last(self, policy: dict, state: dict) -> None:
        atomic_save(self.checkpoint(policy, state), self.dir / "last.pt")

    def load_last(self) -> dict:
        """The checkpoint to resume from; restores the step counter, wall-clock and RNG states."""
        path = self.dir / "last.pt"
        try:
            ckpt = torch.load(path, map_location="cpu", weights_only=False)
        except Exception as e:
            raise ConfigError(f"resume: {path} is not a readable checkpoint ({type(e).__name__}: {e})") from e
        if ckpt.get("algo") != self.algo or "train" not in ckpt:
            raise ConfigError(f"resume: {path} is not a {self.algo} training checkpoint")
        self.step, self.elapsed0, self.best = int(ckpt["step"]), float(ckpt["wall_clock_s"]), float(ckpt["best"])
        self.t0 = time.perf_counter()
        self.history = [h for h in self.history if h["step"] <= self.step]
        self.bar.update(self.step)
        self._last_log = (self.step, time.perf_counter())
        set_rng_state(ckpt["train"]["rng"])
        self._schedule()
        return ckpt

    def periodic(self, policy, state, last: bool) -> None:
        """Every ``eval_every`` steps, evaluate the ``policy()`` section deterministically (through
        ``train.policy.batched``, as a saved checkpoint runs) and keep the best; write ``last.pt`` with
        ``state()`` every ``save_every`` steps; both at the end. Non-finite weights stop training before
        anything is written."""
        do_eval, do_save = self.step >= self._next_eval or last, self.step >= self._next_save or last
        if not (do_eval or do_save):
            return
        pol = policy()
        self._check_weights(pol)
        if do_eval:
            self._next_eval += self.args.eval_every
            self.save_best(self.evaluate(batched(pol)), pol)
        if do_save:
            self._next_save += self.args.save_every
            self.save_last(pol, state())

    def gradient_steps(self, due: float, update, losses: dict[str, list[float]]) -> float:
        """Run the whole gradient steps of ``due`` (a fractional count carried between env steps) with
        ``update() -> losses``; a non-finite loss stops training at once, before anything more is saved.
        Appends each step's losses to ``losses`` and returns the fraction left over."""
        while due >= 1.0:
            due -= 1.0
            step_losses = update()
            if not all(math.isfinite(v) for v in step_losses.values()):
                self.check_finite(step_losses)  # raises
            for k, v in step_losses.items():
                losses.setdefault(k, []).append(v)
        return due

    def flush_losses(self, losses: dict[str, list[float]]) -> None:
        """Check and log the mean of the collected losses, then empty them."""
        if losses:
            self.check_finite({k: float(np.mean(v)) for k, v in losses.items()})
            losses.clear()

    def finish(self) -> dict:
        """Close the writer and bar; write and return ``summary.json`` (steps, wall-clock, best, rates)."""
        self.bar.close()
        self.writer.close()
        summary = {"algo": self.algo, "preset": self.args.preset, "behaviour": self.args.behaviour,
                   "seed": self.args.seed, "steps": self.step, "wall_clock_s": round(self.elapsed, 1),
                   "env_steps_per_s": round(self.step / max(self.elapsed, 1e-9), 1),
                   "best_eval_total_reward": self.best,
                   "baseline_eval_total_reward": self._baseline,
                   "passed_baseline_at_s": self.passed_baseline_at()}
        (self.dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        base = "" if self._baseline is None else f" (baseline on the same episodes {self._baseline:.3f})"
        print(f"{self.algo}: {self.step:,} steps in {self.elapsed:.0f} s ({summary['env_steps_per_s']:,.0f} "
              f"steps/s); best eval total reward {self.best:.3f}{base}; run folder {self.dir}")
        return summary


def run_main(train_fn, args: CommonArgs) -> Path:
    """Shared CLI wrapper: clear messages for bad config and a diverged run (exit status 1)."""
    try:
        return train_fn(args)
    except ConfigError as e:
        raise SystemExit(f"config error: {e}") from e
    except TrainingDiverged as e:
        raise SystemExit(f"training diverged: {e}") from e
