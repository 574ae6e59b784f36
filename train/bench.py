"""Training benchmark of the learners: ``python -m train.bench [ALGO[=STEPS] ...] [--out FILE.json]`` (default a fresh
``outputs/bench/<time>/learners.json``; the committed one: ``--out results/bench/learners.json``).

    python -m train.bench                   # every learner at its default budget (BUDGETS)
    python -m train.bench ppo=20000 sac     # only PPO (20,000 steps) and SAC (its default budget)
    python -m train.bench mappo --vs-ref 6d560a0 --repeats 3 --set drones=D2,D2,D2   # this code against older code

Trains each learner alone on CRW for its budget (``python -m train.<algo>``, one at a time, each in its own process,
in a temporary runs folder) and records its env-steps/s during training, its wall-clock, and the wall-clock at
which its held-out evaluation first beat the baseline on the same episodes. (The simulator's own throughput is
``python -m wildsim.tools.bench``.)

``--vs-ref REF`` measures this checkout against the code of git revision ``REF`` (checked out into a temporary
worktree): the two are run in turn, new then old, ``--repeats`` times, each a fresh process on the same task, and
the JSON gives each side's runs, their medians and the ratio new / old (of the medians, and the median of the ratios
of each new-old pair, which a machine's drift over the runs moves least). ``--set`` passes config overrides to every
run (e.g. the fleet of a MAPPO run).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from wildsim.core import files
from wildsim.core.machine import machine, utc_now, write_result
from wildsim.tools import cli

BUDGETS = {"ppo": 2_000_000, "sac": 100_000, "dqn": 300_000, "mappo": 300_000}  # env-steps per learner


def train_one(algo: str, steps: int, runs: Path, sets: list[str] = (), checkout: Path | None = None,
              name: str | None = None) -> dict:
    """Train ``algo`` for ``steps`` env-steps in a fresh process (run folder ``runs/<name or algo>``; ``sets``: config
    overrides; ``checkout``: run that checkout's code instead of this one's); its run summary plus the process
    wall-clock."""
    out = runs / (name or algo)
    cmd = [sys.executable, "-m", f"wildsim.train.{algo}", "--total-steps", str(steps), "--out", str(out),
           "--no-progress", *(["--set", *sets] if sets else [])]
    t = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=checkout)  # a checkout's own folder: its code
    if done.returncode:
        raise SystemExit(f"train.bench: {' '.join(cmd)} failed (exit {done.returncode}): "
                         f"{(done.stderr.strip().splitlines() or ['no output'])[-1]}")
    summary = json.loads((out / "summary.json").read_text())
    summary["process_wall_clock_s"] = round(time.perf_counter() - t, 1)  # including start-up and final save
    return summary


def versus(algo: str, steps: int, ref: str, repeats: int, sets: list[str], out: Path, command: str | None = None
           ) -> dict:
    """``algo`` trained by this checkout and by revision ``ref``, in turn, ``repeats`` times each (``--vs-ref``);
    writes and returns the JSON."""
    import statistics

    root = Path(__file__).resolve().parent.parent
    head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True)
    resolved = subprocess.run(["git", "-C", str(root), "rev-parse", "--verify", f"{ref}^{{commit}}"],
                              capture_output=True, text=True)
    if resolved.returncode:
        why = resolved.stderr.strip() or "not a git checkout"
        raise cli.UserError(f"--vs-ref {ref!r}: not a revision of {root} ({why})")
    result = {"benchmark": "train.bench --vs-ref", "algo": algo, "steps": steps, "set": list(sets),
              "new": {"revision": head.stdout.strip(), "dirty": _dirty(root), "runs": []},
              "old": {"revision": resolved.stdout.strip(), "runs": []},
              "machine": machine(), "time": utc_now(), "command": command}
    with tempfile.TemporaryDirectory() as tmp:
        worktree = Path(tmp) / "old"
        git = ["git", "-C", str(root), "worktree"]
        subprocess.run([*git, "add", "--detach", str(worktree), result["old"]["revision"]], check=True,
                       capture_output=True)
        try:
            for r in range(repeats):
                for side, checkout in (("new", None), ("old", worktree)):
                    s = train_one(algo, steps, Path(tmp), sets, checkout, f"{side}-{r}")
                    result[side]["runs"].append({k: s[k] for k in ("steps", "wall_clock_s", "env_steps_per_s",
                                                                   "process_wall_clock_s")})
                    print(f"{side} {r + 1}/{repeats}: {s['env_steps_per_s']:,.0f} env-steps/s "
                          f"({s['wall_clock_s']:.1f} s)")
        finally:
            subprocess.run([*git, "remove", "--force", str(worktree)], capture_output=True)
    for side in ("new", "old"):
        rates = [x["env_steps_per_s"] for x in result[side]["runs"]]
        result[side]["median_env_steps_per_s"] = statistics.median(rates)
    pairs = [n["env_steps_per_s"] / o["env_steps_per_s"] for n, o in zip(result["new"]["runs"], result["old"]["runs"],
                                                                          strict=True)]
    result["ratio_of_medians"] = result["new"]["median_env_steps_per_s"] / result["old"]["median_env_steps_per_s"]
    result["median_paired_ratio"] = statistics.median(pairs)
    print(f"{algo}: new {result['new']['median_env_steps_per_s']:,.0f} vs old "
          f"{result['old']['median_env_steps_per_s']:,.0f} env-steps/s (medians); new / old "
          f"{result['ratio_of_medians']:.2f} (median paired {result['median_paired_ratio']:.2f})")
    return write_result(out, result)


def _dirty(root: Path) -> bool:
    """Whether the checkout has uncommitted changes (its numbers are then not those of HEAD alone)."""
    st = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                        text=True)
    return bool(st.stdout.strip())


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
            raise cli.UserError(f"{option} {it!r}: expected ALGO=STEPS with ALGO in {sorted(defaults)}")
        budgets[algo] = int(steps) if eq else defaults[algo]
    return budgets


def main(argv: list[str] | None = None) -> dict:
    ap = cli.parser("wildsim.train.bench", __doc__)
    ap.add_argument("budgets", nargs="*", metavar="ALGO[=STEPS]",
                    help=f"the learners to train, each with its budget in env-steps (default: every one, budgets "
                         f"{', '.join(f'{a}={n}' for a, n in BUDGETS.items())})")
    cli.add_out(ap, "JSON output path (default outputs/bench/<time>/learners.json, or versus.json with --vs-ref)")
    ap.add_argument("--vs-ref", metavar="REF", help="also train each learner with the code of git revision REF, in "
                    "turn with this checkout's, and report both and their ratio (one learner)")
    ap.add_argument("--repeats", type=cli.integer(1, 100), default=3,
                    help="with --vs-ref: runs of each side (new, old, new, old, ...)")
    cli.add_set(ap, "config overrides for every run (with --vs-ref), e.g. drones=D2,D2,D2")
    args = ap.parse_args(argv)
    budgets = parse_budgets(args.budgets, only=True)
    command = cli.command_line("wildsim.train.bench", argv)
    if args.vs_ref:
        if len(budgets) != 1:
            raise cli.UserError(f"--vs-ref: name one learner to compare (got {', '.join(budgets)})")
        (algo, steps), = budgets.items()
        return versus(algo, steps, args.vs_ref, args.repeats, args.set,
                      args.out or files.fresh_folder("bench") / "versus.json", command)
    if args.set:
        raise cli.UserError("--set: only with --vs-ref (the learners' benchmark runs each on its default task)")
    return learners(budgets, args.out or files.fresh_folder("bench") / "learners.json", command)


if __name__ == "__main__":
    cli.run(main)
