"""Training benchmark of the learners: ``python -m train.bench [ALGO[=STEPS] ...] [--out FILE.json]`` (default a fresh
``outputs/bench/<time>/learners.json``; the committed one: ``--out results/bench/learners.json``).

    python -m train.bench                   # every learner at its default budget (BUDGETS)
    python -m train.bench ppo=20000 sac     # only PPO (20,000 steps) and SAC (its default budget)

Trains each learner alone on CRW for its budget (``python -m train.<algo>``, one at a time, each in its own process,
in a temporary runs folder) and records its env-steps/s during training, its wall-clock, and the wall-clock at
which its held-out evaluation first beat the baseline on the same episodes. (The simulator's own throughput is
``python -m wildsim.bench``.)
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from wildsim import cli, files
from wildsim.report import machine, utc_now, write_result

BUDGETS = {"ppo": 2_000_000, "sac": 100_000, "dqn": 300_000, "mappo": 300_000}  # env-steps per learner


def train_one(algo: str, steps: int, runs: Path) -> dict:
    """Train ``algo`` for ``steps`` env-steps in a fresh process (run folder ``runs/algo``); its run summary plus the
    process wall-clock."""
    cmd = [sys.executable, "-m", f"wildsim.train.{algo}", "--total-steps", str(steps), "--out", str(runs / algo),
           "--no-progress"]
    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    summary = json.loads((runs / algo / "summary.json").read_text())
    summary["process_wall_clock_s"] = round(time.perf_counter() - t, 1)  # including start-up and final save
    return summary


def learners(budgets: dict[str, int], out: Path, command: str | None = None) -> dict:
    """Train each learner in ``budgets`` (one at a time) and write the results to ``out`` as JSON (with the
    ``command`` that ran it)."""
    result = {"benchmark": "train.bench", "task": "paper-single CRW (MAPPO: paper-multi, 2 x D2)",
              "machine": machine(), "time": utc_now(), "command": command, "learners": {}}
    from functools import partial

    from wildsim.train.progress import train_all

    with tempfile.TemporaryDirectory() as tmp:
        done = train_all([(partial(train_one, algo, steps, Path(tmp)), Path(tmp) / algo, steps)
                          for algo, steps in budgets.items()], 1, f"train.bench: {len(budgets)} learners")
        for algo, s in zip(budgets, done, strict=True):
            result["learners"][algo] = s
            print(f"{algo:6s}: {s['steps']:9,d} steps in {s['wall_clock_s']:7.1f} s = {s['env_steps_per_s']:8,.0f} "
                  f"env-steps/s; best eval {s['best_eval_total_reward']:.3f} (baseline "
                  f"{s['baseline_eval_total_reward']:.3f}), passed it at {s['passed_baseline_at_s']} s")
    return write_result(out, result)


def parse_budgets(items: list[str], defaults: dict[str, int] = BUDGETS, option: str = "train.bench",
                  only: bool = False) -> dict[str, int]:
    """``defaults`` with ``ALGO=STEPS`` items overriding it (ALGO one of its keys); with ``only``, just the learners
    the items name (``ALGO`` alone: its default budget), every one when there are none. ``option`` names the
    items in the error."""
    budgets = {} if only and items else dict(defaults)
    for it in items:
        algo, eq, steps = it.partition("=")
        if algo not in defaults or not (steps.isdigit() or (only and not eq)):
            raise SystemExit(f"{option} {it!r}: expected ALGO=STEPS with ALGO in {sorted(defaults)}")
        budgets[algo] = int(steps) if eq else defaults[algo]
    return budgets


def main(argv: list[str] | None = None) -> dict:
    ap = cli.parser("wildsim.train.bench", __doc__)
    ap.add_argument("budgets", nargs="*", metavar="ALGO[=STEPS]",
                    help=f"the learners to train, each with its budget in env-steps (default: every one, budgets "
                         f"{', '.join(f'{a}={n}' for a, n in BUDGETS.items())})")
    cli.add_out(ap, "JSON output path (default outputs/bench/<time>/learners.json)")
    args = ap.parse_args(argv)
    budgets = parse_budgets(args.budgets, only=True)
    return learners(budgets, args.out or files.fresh_folder("bench") / "learners.json",
                    cli.command_line("wildsim.train.bench", argv))


if __name__ == "__main__":
    cli.run(main)
