"""The paper's Table 2 on this machine: baseline vs PPO vs SAC vs DQN on CRW / EE / POI / LPOI.

    python -m eval.table2                                  # default budgets (below), 2 training jobs at once
    python -m eval.table2 --budget ppo=2000000 sac=800000 dqn=2000000      # the paper's budgets

Trains one run per learner and behaviour (``paper-single``, seed ``--seed``, env overrides ``--set``) into
``<runs-out>/<algo>_<behaviour>/`` (a run whose ``summary.json`` shows the same budget is reused), then
evaluates the baseline and every learner's ``best.pt`` on the paper's 100 test episodes (seeds
42..141) with ``eval.evaluate.compare`` and writes ``<out>/table.md`` (beside the paper's rows),
``<out>/compare.json``, ``<out>/training.md`` / ``training.json`` (steps, wall-clock, env-steps/s of
each training run; with ``--jobs 2`` two runs share the 2 cores, so these rates are lower than a run
alone: ``python -m train.bench`` measures them alone). ``training.json``, ``compare.json`` and ``table.md`` record
the command.

Default budgets fit this 2-core CPU machine in about an hour: PPO 2 M steps (the paper's), SAC 300 k
(paper 800 k), DQN 1 M (paper 2 M, epsilon decay over 500 k as in the paper).
"""

from __future__ import annotations

import json
from functools import partial
from pathlib import Path

from wildsim.config import ConfigError, parse_overrides, resolve
from wildsim.core import files
from wildsim.eval.evaluate import compare
from wildsim.eval.paper import PAPER_ROWS
from wildsim.eval.runs import options_missing, train_run
from wildsim.tools import cli
from wildsim.train.bench import parse_budgets
from wildsim.train.common import read_run_config
from wildsim.train.progress import train_all

DEFAULT_BUDGETS = {"ppo": 2_000_000, "sac": 300_000, "dqn": 1_000_000}
LEARNERS = ("ppo", "sac", "dqn")


def _predates(run: Path, algo: str) -> list[str]:
    """The options of today's ``train.<algo>`` that ``run``'s config.json lacks (it was created before them)."""
    try:
        saved = read_run_config(run)["args"]
    except ConfigError:
        return []
    return options_missing(algo, saved)


def train_one(algo: str, behaviour: str, steps: int, seed: int, runs: Path, sets: list[str] = ()) -> dict:
    """Train (or reuse, or continue) ``<runs>/<algo>_<behaviour>`` in a subprocess (``eval.runs.train_run``);
    returns its summary. Reusing a run created before the learners' current options says so."""
    run = runs / f"{algo}_{behaviour}"
    older = _predates(run, algo) if (run / "summary.json").is_file() else []
    if older:
        print(f"  reusing {run}, trained before the options {', '.join(older)} (the earlier behaviour); "
              f"remove it to retrain with today's defaults")
    return train_run(algo, run, steps, {"preset": "paper-single", "behaviour": behaviour, "seed": seed,
                                        "set": list(sets)})


def main(argv: list[str] | None = None) -> None:
    ap = cli.parser("wildsim.eval.table2", __doc__, epilog=True)
    ap.add_argument("--algos", default=",".join(LEARNERS), help=f"comma-separated subset of {', '.join(LEARNERS)}")
    cli.add_behaviour(ap, many=True, default="all")
    cli.add_alias(ap, "--behaviours", "--behaviour")
    ap.add_argument("--budget", nargs="*", default=[], metavar="ALGO=STEPS",
                    help="training budgets in env-steps (default: "
                         + ", ".join(f"{a}={n}" for a, n in DEFAULT_BUDGETS.items()) + ")")
    cli.add_seed(ap, 1, "run seed of every training run")
    cli.add_set(ap, "env config overrides by dotted path for every training run and the evaluation")
    cli.add_episodes(ap, 100, "test episodes per behaviour (seeds 42..)")
    ap.add_argument("--jobs", type=cli.integer(1), default=2, help="training runs at once")
    ap.add_argument("--runs-out", type=Path, default=Path("runs/table2"), metavar="PATH",
                    help="folder of the training runs (<runs-out>/<algo>_<behaviour>)")
    cli.add_alias(ap, "--runs", "--runs-out")
    cli.add_out(ap, "output folder (default outputs/table2/<time>; the committed one: results/table2)")
    args = ap.parse_args(argv)
    invocation = cli.invocation("wildsim.eval.table2", argv, args.set)
    algos = args.algos.split(",")
    for a in algos:
        if a not in LEARNERS:
            raise cli.UserError(f"--algos: unknown algorithm {a!r}; choose from {LEARNERS}")
    behaviours = args.behaviour
    try:
        overrides = parse_overrides(args.set)
        resolve("paper-single", behaviour=behaviours[0], **overrides)  # a bad override stops here, before training
    except ConfigError as e:
        raise cli.UserError(f"config error: {e}") from e
    budgets = parse_budgets(args.budget, DEFAULT_BUDGETS, "--budget")
    runs = args.runs_out
    runs.mkdir(parents=True, exist_ok=True)
    jobs = [(a, b) for a in algos for b in behaviours]
    print(f"training {len(jobs)} runs ({args.jobs} at a time) into {runs}/ ...")
    summaries = train_all([(partial(train_one, a, b, budgets[a], args.seed, runs, args.set), runs / f"{a}_{b}",
                            budgets[a]) for a, b in jobs], args.jobs, f"table2: {len(jobs)} training runs")
    args.out = args.out or files.fresh_folder("table2")
    args.out.mkdir(parents=True, exist_ok=True)
    rows = ["| Learner | Behaviour | Steps | Wall-clock (s) | Env-steps/s | Best held-out eval | Baseline (same "
            "episodes) | Passed baseline at (s) |", "|---|---|---|---|---|---|---|---|"]
    for s in summaries:
        passed = "-" if s["passed_baseline_at_s"] is None else f"{s['passed_baseline_at_s']:.0f}"
        rows.append(f"| {s['algo']} | {s['behaviour']} | {s['steps']:,} | {s['wall_clock_s']:.0f} | "
                    f"{s['env_steps_per_s']:,.0f} | {s['best_eval_total_reward']:.3f} | "
                    f"{s['baseline_eval_total_reward']:.3f} | {passed} |")
    files.write_text(args.out / "training.md",
        f"Training runs (paper-single, seed {args.seed}, {args.jobs} at a time on this machine)\n\n"
        + "\n".join(rows) + "\n")
    files.write_text(args.out / "training.json", json.dumps({"budgets": budgets, "runs": summaries,
                                                             "invocation": invocation}, indent=2) + "\n")
    specs = ["baseline"] + [f"{a}={runs}/{a}_{{behaviour}}" for a in algos]
    text, _ = compare(specs, "paper-single", behaviours, args.episodes, 42, args.out, overrides, reference=PAPER_ROWS,
                      invocation=invocation)
    budget_line = ", ".join(f"{a.upper()} {budgets[a]:,} steps" for a in algos)
    sets = f", overrides {' '.join(args.set)}" if args.set else ""
    files.write_text(args.out / "table.md", f"Budgets: {budget_line} (seed {args.seed}{sets}); '(paper)' rows: the "
                                            f"paper's Table 2.\n\n{text}\n\nCommand: `{invocation['command']}`\n")
    print(f"\nwrote {args.out}/table.md, training.md, compare.json")


if __name__ == "__main__":
    cli.run(main)
