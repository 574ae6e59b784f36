"""What every learner shares: arguments, run folders, seeding, logging, evaluation, checkpoints.

Run folder ``--out`` (default ``runs/<preset>__<algo>__<behaviour>__s<seed>__<time>/``):

    config.json      the command that created the run (``invocation``), the learner's arguments, the env
                     overrides and the resolved env config (``--animals``: also ``data``, the replayed folder,
                     split, individuals and source SHA-256)
    tb/              TensorBoard scalars: reward/<term>, loss/<name>, eval/<metric>, perf/<name>
    eval.csv         every periodic evaluation (step, wall-clock, metrics, baseline on the same episodes)
    best.pt          the checkpoint with the best periodic evaluation (total reward on held-out seeds)
    last.pt          the latest checkpoint, with everything ``--resume`` needs
    summary.json     steps, wall-clock, best evaluation, and the command, overrides and data of the last invocation

Seeds: three disjoint sets of episodes. The paper's test episodes are env seeds 42..141
(``eval.evaluate``); periodic evaluation during training uses ``VALIDATION_SEED`` + i; training env
``e`` of run seed ``s`` is seeded ``TRAIN_SEED + 10_000 s + e``. ``seed_everything`` seeds Python,
numpy and torch from the run seed. Checkpoints (``train.checkpoint``) hold plain data and tensors only, load with
``weights_only=True`` (no code in a shared run folder runs), carry a digest that reports corruption, and are
written to a temporary file and renamed, so a killed run never leaves a half-written one.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
import random
import shutil
import signal
import sys
import threading
import time
import typing
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from tqdm import tqdm

from wildsim.config import PRESETS, ConfigError, EnvConfig, parse_overrides, resolve, to_dict
from wildsim.core import files
from wildsim.core.machine import machine
from wildsim.policies import baselines
from wildsim.sim import evaluation
from wildsim.task import animals
from wildsim.tools import cli
from wildsim.train.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from wildsim.train.policy import batched

VALIDATION_SEED = 100_000
TRAIN_SEED = 1_000_000
ALGOS = ("ppo", "sac", "dqn", "mappo")
REPLAY = "replay"  # the behaviour of a run trained on recorded tracks (--animals)
RUNS = Path("runs")  # where run folders go without --out


class TrainingDiverged(RuntimeError):
    """A non-finite loss: training stops and the last good checkpoint is kept."""


@dataclass
class CommonArgs:
    """Arguments every learner takes."""

    preset: str = "paper-single"
    """environment preset: paper-single or paper-multi"""
    behaviour: str = "crw"
    """animal movement model to train on: crw, ee, poi or lpoi"""
    animals: str | None = None
    """train on recorded GPS tracks instead of --behaviour: replay:FOLDER:SPLIT, a folder made by python -m
    wildsim.data.ingest and its train split (or test, all); evaluate on the test split's individuals"""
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
    out: Path | None = None
    """the run folder to create (default runs/<preset>__<algo>__<behaviour>__s<seed>__<time>); an existing empty
    folder is used, any other existing path refused"""
    resume: Path | None = None
    """continue a killed run from this run folder's last.pt (its arguments are reused)"""
    set: tuple[str, ...] = ()
    """env config overrides KEY=VALUE by dotted path, e.g. reward.alpha=0.5 drones=D1,D2"""
    threads: int = 1
    """CPU threads this process may use: torch's, and (other than 1) MuJoCo's batch threads, unless --set n_threads=N
    says otherwise (1 leaves MuJoCo's to the env config: automatic); 0: all; 1 is fastest for these small networks
    on a shared CPU"""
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


# Ranges of the learners' numeric arguments (a field not named here: an int must be >= 1, a float finite).
_RANGES: dict[str, tuple[float, float, str]] = {
    "seed": (0, 2**63 - 1, ">= 0"), "learning_starts": (0, 10**12, ">= 0"),
    "num_envs": (1, 65_536, "in 1..65536"), "threads": (0, 1024, "in 0..1024 (0: all CPUs)"),
    "buffer_size": (1, 50_000_000, "in 1..50,000,000 (a full buffer of that many transitions fits in memory)"),
    "lr": (0, 1, "in (0, 1]"), "gamma": (0, 1, "in (0, 1]"), "tau": (0, 1, "in (0, 1]"),
    "lam": (0, 1, "in [0, 1]"), "lr_final": (0, 1, "in [0, 1]"), "eps_start": (0, 1, "in [0, 1]"),
    "eps_end": (0, 1, "in [0, 1]"), "clip": (0, 10, "in (0, 10]"), "alpha_init": (0, 100, "in (0, 100]"),
    "max_grad_norm": (0, 1e6, "in (0, 1e6]"), "value_coef": (0, 100, "in [0, 100]"),
    "entropy_start": (0, 10, "in [0, 10]"), "entropy_end": (0, 10, "in [0, 10]"),
    "init_log_std": (-20, 5, "in [-20, 5]"), "grad_clip": (0, 1e6, "in [0, 1e6] (0: no clipping)"),
    "log_std_min": (-50, 1, "in [-50, 1] (the maximum is 2)"),
}
_OPEN_BELOW = {"lr", "gamma", "tau", "clip", "alpha_init", "max_grad_norm"}  # 0 itself is refused


def check_args(args: CommonArgs) -> None:
    """Clear errors for arguments no run can use: names, types, finiteness and ranges of every field."""
    if args.preset not in PRESETS:
        raise ConfigError(f"preset: unknown {args.preset!r}; choose from {sorted(PRESETS)}")
    if args.animals is not None:
        if args.behaviour != REPLAY:
            raise ConfigError(f"behaviour: {args.behaviour!r} with --animals (recorded tracks); give one of them")
    elif args.behaviour not in animals.synthetic():
        raise ConfigError(f"behaviour: unknown {args.behaviour!r}; choose from {animals.synthetic()}")
    hints = typing.get_type_hints(type(args))
    for f in dataclasses.fields(args):
        value = getattr(args, f.name)
        if typing.get_origin(hints[f.name]) is typing.Literal:
            if value not in typing.get_args(hints[f.name]):
                raise ConfigError(f"{f.name}: unknown {value!r}; choose from {list(typing.get_args(hints[f.name]))}")
            continue
        if f.type not in ("int", "float", int, float):
            continue
        if isinstance(value, bool) or not isinstance(value, int | float) or (f.type in ("int", int)
                                                                            and not isinstance(value, int)):
            raise ConfigError(f"{f.name}: must be {'an integer' if f.type in ('int', int) else 'a number'}, "
                              f"got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{f.name}: must be finite, got {value}")
        lo, hi, text = _RANGES.get(f.name, (1, 10**12, ">= 1") if f.type in ("int", int) else (-1e12, 1e12, "finite"))
        if not (lo < value if f.name in _OPEN_BELOW else lo <= value) or value > hi:
            raise ConfigError(f"{f.name}: must be {text}, got {value}")
    if not args.hidden or not all(isinstance(h, int) and 1 <= h <= 8192 for h in args.hidden):
        raise ConfigError(f"hidden: must be one or more layer sizes in 1..8192, got {list(args.hidden)}")
    if getattr(args, "batch_size", 0) > getattr(args, "buffer_size", 10**12):
        raise ConfigError(f"batch_size: {args.batch_size} is larger than buffer_size {args.buffer_size}")


def optimise(opt: torch.optim.Optimizer, loss: torch.Tensor, params: list[torch.nn.Parameter],
             max_norm: float) -> None:
    """One gradient step: zero the gradients, back-propagate ``loss``, scale the gradients of ``params`` to a total
    (L2) norm of at most ``max_norm`` (0: no clipping), step ``opt``."""
    opt.zero_grad()
    loss.backward()
    if max_norm > 0:
        torch.nn.utils.clip_grad_norm_(params, max_norm)
    opt.step()


def prepare(args_cls: type, args: CommonArgs) -> CommonArgs:
    """The arguments a learner trains with: a resumed run's own (``resolve_resume``); with ``--animals`` the
    behaviour ``replay`` (``--behaviour`` left at its default), after checking the track folder
    (``replay_data``: ``DataError`` naming ``--animals``); then every field checked (``check_args``)."""
    args = resolve_resume(args_cls, args)
    if args.animals is not None:
        default = next(f.default for f in dataclasses.fields(args_cls) if f.name == "behaviour")
        if args.behaviour == default:
            args = dataclasses.replace(args, behaviour=REPLAY)
        replay_data(args)
    check_args(args)
    return args


def replay_data(args: CommonArgs) -> dict | None:
    """What ``--animals`` replays (``wildsim.data.replay.check_animals``: folder, split, source SHA-256 of the
    ingested file, episodes, individuals), or None without it; ``DataError`` naming the flag for a missing folder,
    a folder that is not ingested, an unknown split or an empty one. The split must be given."""
    if args.animals is None:
        return None
    from wildsim.data.replay import check_animals

    return check_animals(args.animals, "--animals", need_split=True)[1]


def env_config(args: CommonArgs) -> EnvConfig:
    overrides = parse_overrides(list(args.set))
    if args.threads != 1 and "n_threads" not in overrides:  # --threads is MuJoCo's too (1: the config's default)
        overrides["n_threads"] = args.threads
    if args.animals is not None:
        from wildsim.data.replay import animals_option

        return resolve(args.preset, **overrides | animals_option(args.animals))
    return resolve(args.preset, behaviour=args.behaviour, **overrides)


def seed_everything(seed: int, threads: int = 1) -> None:
    """Seed Python, numpy and torch; torch uses ``threads`` CPU threads (0: all, ``wildsim.tools.cli.threads``)."""
    torch.set_num_threads(cli.threads(threads))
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


class Interrupted(Exception):
    """SIGINT or SIGTERM during training: ``last.pt`` was written at a consistent step, then training stopped."""


def _normal(doc):
    """``doc`` as JSON gives it back (tuples become lists, paths strings)."""
    return json.loads(json.dumps(doc, default=str))


def config_digest(doc: dict) -> str:
    """SHA-256 of a run's ``config.json`` content without its ``sha256`` entry (keys sorted)."""
    body = {k: v for k, v in doc.items() if k != "sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()


def read_run_config(run: str | Path) -> dict:
    """A run folder's ``config.json``, checked against the digest recorded in it when the run was created:
    ``ConfigError`` naming the file when it is missing, not JSON, not a run config, or was edited since."""
    f = Path(run) / "config.json"
    try:
        doc = json.loads(f.read_text())
    except FileNotFoundError as e:
        raise ConfigError(f"{f}: no such file ({Path(run)} is not a run folder)") from e
    except (ValueError, UnicodeDecodeError, RecursionError) as e:
        raise ConfigError(f"{f}: not valid JSON ({type(e).__name__})") from e
    if not isinstance(doc, dict) or not {"algo", "args", "env", "sha256"} <= doc.keys() or not isinstance(
            doc["args"], dict):
        raise ConfigError(f"{f}: not a wildsim run config (needs algo, args, env and sha256)")
    if config_digest(doc) != doc["sha256"]:
        raise ConfigError(f"{f}: edited after the run was created (its content no longer matches the sha256 "
                          f"recorded in it); restore it, or start a new run (--set changes the env config)")
    return doc


def resolve_resume(args_cls: type, args: CommonArgs) -> CommonArgs:
    """With ``--resume RUN``: the run's saved arguments; ``--total-steps`` (when not the default) extends the
    run, ``--progress`` may change. An option the run's ``config.json`` lacks (the run was created before the
    option existed) takes the value in ``args_cls.BEFORE``, the behaviour such runs had, not today's default."""
    if args.resume is None:
        return args
    run = Path(args.resume)
    saved = read_run_config(run)["args"]
    known = {f.name for f in dataclasses.fields(args_cls)}
    kw = {k: v for k, v in saved.items() if k in known}
    older = {k: v for k, v in getattr(args_cls, "BEFORE", {}).items() if k not in saved}
    if older:
        print(f"resume: {run} was created before the options {', '.join(sorted(older))}; continuing with the "
              f"behaviour it had then: " + ", ".join(f"{k}={v}" for k, v in sorted(older.items())))
        kw.update(older)
    default_total = next(f.default for f in dataclasses.fields(args_cls) if f.name == "total_steps")
    total = saved["total_steps"] if args.total_steps == default_total else args.total_steps  # given: extend
    kw.update(resume=run, total_steps=total, progress=args.progress, out=run, set=tuple(saved["set"]),
              hidden=tuple(saved["hidden"]))
    return args_cls(**kw)


_HELD_LOCKS: dict[Path, int] = {}  # run folder -> open, locked file descriptor of this process


def lock_run_folder(folder: Path) -> int:
    """An exclusive lock on ``folder/.lock`` for this process (released when the process ends, however it ends):
    ``ConfigError`` naming the holder while another process writes the run. A process may reopen a run folder it
    already holds (a training call that raised, then resumed in the same process)."""
    key = folder.resolve()
    if key in _HELD_LOCKS:
        return _HELD_LOCKS[key]
    path = folder / ".lock"
    fd, holder = files.take_lock(path)
    if fd is None:
        raise ConfigError(f"run folder {folder} is in use by {holder} (lock {path}); wait for it to finish or "
                          f"stop it first")
    _HELD_LOCKS[key] = fd
    return fd


def unlock_run_folder(folder: Path) -> None:
    fd = _HELD_LOCKS.pop(folder.resolve(), None)
    if fd is not None:
        os.close(fd)  # closing the descriptor releases the lock


def new_run_folder(out: Path | None, default: str, runs: Path | None = None) -> Path:
    """The folder ``out`` (created; an existing empty one is used); without it a fresh ``runs/default`` (``runs``:
    ``RUNS`` unless given), or
    ``default-2``, ``-3``, ... (runs started in the same second); ``ConfigError`` when ``out`` exists and is not an
    empty folder."""
    if out is not None:
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        try:
            out.mkdir()
        except FileExistsError:
            if out.is_dir() and not any(out.iterdir()):
                return out
            raise ConfigError(f"out: {out} exists; continue its run with --resume {out}, or choose another --out"
                              ) from None
        return out
    runs = RUNS if runs is None else runs
    runs.mkdir(parents=True, exist_ok=True)
    for i in itertools.count(1):
        folder = runs / (default if i == 1 else f"{default}-{i}")
        try:
            folder.mkdir()
            return folder
        except FileExistsError:
            continue
    raise AssertionError("unreachable")


class Run:
    """A run folder: config, TensorBoard writer, progress bar, periodic evaluation and checkpoints.

    The folder is locked for this process (``.lock``); SIGINT and SIGTERM make the next ``periodic`` finish the
    work due at that step, write ``last.pt`` and raise ``Interrupted``. ``resuming`` tells a learner whether to
    ``load_last``: a folder whose run was killed before its first ``last.pt`` starts again from step 0.
    """

    def __init__(self, algo: str, args: CommonArgs, cfg: EnvConfig | None, episodes=None):
        """``cfg`` None with ``episodes(policy, n, first_seed) -> DataFrame`` runs on a custom task
        (``train.toy``): no baseline, no env config saved."""
        from torch.utils.tensorboard import SummaryWriter

        self.algo, self.args, self.cfg = algo, args, cfg
        self.episodes = episodes or (lambda pol, n, s: evaluation.run_episodes(cfg, pol, n, first_seed=s))
        env_doc = None if cfg is None else _normal(to_dict(cfg))
        data = None if cfg is None else replay_data(args)
        if args.resume is not None:
            self.dir = Path(args.resume)
            saved = read_run_config(self.dir)
            if saved["algo"] != algo:
                raise ConfigError(f"resume: {self.dir} is a {saved['algo']} run, not {algo}")
            if saved["env"] != env_doc:
                raise ConfigError(f"resume: the env config that {self.dir / 'config.json'} resolves to today differs "
                                  f"from the one the run was created with (wildsim's defaults changed?)")
            was = (saved.get("data") or {}).get("source_sha256")
            if data is not None and was is not None and data["source_sha256"] != was:
                raise ConfigError(f"resume: {data['folder']} was ingested from another file (SHA-256 "
                                  f"{data['source_sha256'][:12]}..) than the run trained on ({was[:12]}..)")
            lock_run_folder(self.dir)
            self.config_sha256 = saved["sha256"]
            self.resuming = (self.dir / "last.pt").is_file()
            if not self.resuming:
                print(f"resume: {self.dir} has no last.pt (stopped before its first checkpoint): starting it "
                      f"again from step 0 with its saved arguments")
                self._clear_outputs()
        else:
            default = f"{args.preset}__{algo}__{args.behaviour}__s{args.seed}__{time.strftime('%Y%m%d-%H%M%S')}"
            self.dir = new_run_folder(args.out, default)
            lock_run_folder(self.dir)
            self.resuming = False
            doc = _normal({"algo": algo, "invocation": self.invocation(), "args": dataclasses.asdict(args),
                           "env": env_doc}
                          | ({} if data is None else {"data": data}))
            doc["sha256"] = self.config_sha256 = config_digest(doc)
            files.write_text(self.dir / "config.json", json.dumps(doc, indent=2) + "\n")
        self.writer = SummaryWriter(str(self.dir / "tb"), flush_secs=10)
        self.history: list[dict] = []
        if self.resuming and (self.dir / "eval.csv").is_file():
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
        self._stop: int | None = None  # the signal that asked training to stop
        self._handlers = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                prev = signal.signal(sig, self._on_signal)
                if isinstance(getattr(prev, "__self__", None), Run):  # a run of this process that raised unclosed
                    prev = prev.__self__._handlers.get(sig, signal.default_int_handler)
                self._handlers[sig] = prev

    def _on_signal(self, signum, frame) -> None:
        if self._stop is not None:  # a second signal: stop at once (last.pt stays as last written)
            self._restore_handlers()
            raise KeyboardInterrupt
        self._stop = signum
        self.bar.write(f"{signal.Signals(signum).name}: finishing the work due at this step, then writing "
                       f"{self.dir / 'last.pt'} (send it again to stop at once)")

    def _restore_handlers(self) -> None:
        for sig, handler in self._handlers.items():
            signal.signal(sig, handler)
        self._handlers = {}

    def close(self) -> None:
        """Close the writer and bar, give back the signal handlers and the run folder's lock."""
        self._restore_handlers()
        self.bar.close()
        self.writer.close()
        unlock_run_folder(self.dir)

    def invocation(self) -> dict:
        """The command line of this invocation (None: trained from Python), its ``--set`` and ``--animals``."""
        return {"command": _command, "set": list(self.args.set),
                "data": [self.args.animals] if self.args.animals else []}

    def _clear_outputs(self) -> None:
        """Remove what an attempt that never wrote last.pt left (it is redone from step 0)."""
        for name in ("eval.csv", "best.pt", "summary.json"):
            (self.dir / name).unlink(missing_ok=True)
        for tmp in self.dir.glob(".*.tmp-*"):  # wildsim.core.files' temporary files of a killed write
            tmp.unlink(missing_ok=True)
        shutil.rmtree(self.dir / "tb", ignore_errors=True)

    def _last_good(self) -> str:
        path = self.dir / "last.pt"
        return (f"the last good checkpoint is {path}" if path.is_file() else
                f"no checkpoint was written before it ({self.dir} keeps config.json and eval.csv)")

    def _schedule(self) -> None:
        self._next_eval = (self.step // self.args.eval_every + 1) * self.args.eval_every
        self._next_save = (self.step // self.args.save_every + 1) * self.args.save_every

    # Book-keeping -------------------------------------------------------------------------------

    @property
    def elapsed(self) -> float:
        return self.elapsed0 + time.perf_counter() - self.t0

    def advance(self, steps: int) -> None:
        self.step += steps
        if self.step > self.bar.total:  # learners step in whole rollouts, so the last one can pass total_steps
            self.bar.total = self.step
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
            best = f"{self.best:.3f}" if math.isfinite(self.best) else "- (no evaluation yet)"
            self.bar.set_postfix_str(f"{rate:,.0f} steps/s best {best}")
        self._last_log = (self.step, now)

    def check_finite(self, losses: dict[str, float]) -> None:
        bad = [k for k, v in losses.items() if not math.isfinite(v)]
        if bad:
            self.close()
            raise TrainingDiverged(f"loss {bad[0]} is {losses[bad[0]]} at step {self.step}: training stopped; "
                                   f"{self._last_good()}")
        self.log({f"loss/{k}": v for k, v in losses.items()})

    # Evaluation ---------------------------------------------------------------------------------

    def baseline_score(self) -> float | None:
        """The rule-based baseline's total reward on the same held-out episodes (computed once)."""
        if self._baseline is None and self.cfg is not None:
            df = evaluation.run_episodes(self.cfg, baselines.policy(self.cfg), self.args.eval_episodes,
                                         first_seed=VALIDATION_SEED)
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
        with files.replacing(self.dir / "eval.csv") as tmp:  # a killed run never leaves a half-written eval.csv
            pd.DataFrame(self.history).to_csv(tmp, index=False)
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
        return {"algo": self.algo, "run": {"preset": self.args.preset, "behaviour": self.args.behaviour,
                                            "seed": self.args.seed, "dir": str(self.dir),
                                            "config_sha256": self.config_sha256},
                "step": self.step, "wall_clock_s": self.elapsed, "best": self.best, "policy": policy,
                "train": state | {"rng": rng_state()}}

    def _check_weights(self, policy: dict) -> None:
        bad = [k for k, v in policy["state_dict"].items() if not torch.isfinite(v).all()]
        if bad:
            self.close()
            raise TrainingDiverged(f"non-finite weights ({bad[0]}) at step {self.step}: training stopped; "
                                   f"{self._last_good()}")

    def save_best(self, score: float, policy: dict) -> bool:
        if score > self.best:
            self.best = score
            save_checkpoint(self.checkpoint(policy, {}), self.dir / "best.pt")
            return True
        return False

    def save_last(self, policy: dict, state: dict) -> None:
        save_checkpoint(self.checkpoint(policy, state), self.dir / "last.pt")

    def load_last(self) -> dict:
        """The checkpoint to resume from; restores the step counter, wall-clock and RNG states."""
        path = self.dir / "last.pt"
        try:
            ckpt = load_checkpoint(path)
        except CheckpointError as e:
            raise ConfigError(f"resume: {e}") from e
        if ckpt.get("algo") != self.algo or "train" not in ckpt:
            raise ConfigError(f"resume: {path} is not a {self.algo} training checkpoint")
        recorded = (ckpt.get("run") or {}).get("config_sha256")
        if recorded is not None and recorded != self.config_sha256:
            raise ConfigError(f"resume: {self.dir / 'config.json'} is not the config {path} was trained under "
                              f"(sha256 {self.config_sha256[:12]}.. vs {str(recorded)[:12]}.. recorded in the "
                              "checkpoint): it was replaced or edited and re-hashed; restore it, or start a new run")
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
        anything is written. After SIGINT or SIGTERM: the work due now, then ``last.pt``, then ``Interrupted``."""
        do_eval, do_save = self.step >= self._next_eval or last, self.step >= self._next_save or last
        if self._stop is not None:
            do_save = True
        if not (do_eval or do_save):
            return
        pol = policy()
        self._check_weights(pol)
        if do_eval:
            self._next_eval += self.args.eval_every
            self.save_best(self.evaluate(batched(pol)), pol)
        if do_save:
            if self.step >= self._next_save:
                self._next_save += self.args.save_every
            self.save_last(pol, state())
        if self._stop is not None:
            name = signal.Signals(self._stop).name
            self.close()
            raise Interrupted(f"{name} at step {self.step:,}: wrote {self.dir / 'last.pt'}; continue with "
                              f"--resume {self.dir}")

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
        self.close()
        summary = {"algo": self.algo, "preset": self.args.preset, "behaviour": self.args.behaviour,
                   "seed": self.args.seed, "steps": self.step, "wall_clock_s": round(self.elapsed, 1),
                   "env_steps_per_s": round(self.step / max(self.elapsed, 1e-9), 1),
                   "best_eval_total_reward": self.best,
                   "baseline_eval_total_reward": self._baseline,
                   "passed_baseline_at_s": self.passed_baseline_at(),
                   "invocation": self.invocation(), "machine": machine()}
        files.write_text(self.dir / "summary.json", json.dumps(summary, indent=2) + "\n")
        base = "" if self._baseline is None else f" (baseline on the same episodes {self._baseline:.3f})"
        print(f"{self.algo}: {self.step:,} steps in {self.elapsed:.0f} s ({summary['env_steps_per_s']:,.0f} "
              f"steps/s); best eval total reward {self.best:.3f}{base}; run folder {self.dir}")
        return summary


_command: str | None = None  # the command line of the learner run by ``main`` (None: trained from Python)


def main(prog: str, args_cls: type, train_fn, argv: list[str] | None, doc: str | None = None) -> Path:
    """A learner's command line: ``args_cls`` from ``argv`` (``wildsim.tools.cli.parse_dataclass``: one flag per field,
    help from the field docstrings, defaults shown), trained by ``train_fn`` through ``run_main``; the command
    (``wildsim.tools.cli.command_line``) goes into the run's config.json and summary.json."""
    return run_main(train_fn, cli.parse_dataclass(args_cls, argv, prog, doc), cli.command_line(prog, argv))


def run_main(train_fn, args: CommonArgs, command: str | None = None) -> Path:
    """Shared CLI wrapper: one-line messages for bad config and a failed write or a refused file (exit status 2, as
    every user or environment error), a diverged run (1) and an interrupt (130, after ``last.pt`` was written).
    ``command``: the command line, recorded in the run folder."""
    global _command
    _command = command
    try:
        return train_fn(args)
    except ConfigError as e:
        raise cli.UserError(f"config error: {e}") from e
    except TrainingDiverged as e:
        raise SystemExit(f"training diverged: {e}") from e
    except Interrupted as e:
        print(f"interrupted: {e}", file=sys.stderr)
        raise SystemExit(130) from e
    except OSError as e:  # a full or read-only disk: the previous checkpoints are intact (atomic writes)
        raise cli.UserError(f"I/O error: {e}") from e
    finally:
        _command = None
