"""Transfer to recorded tracks (the paper's Tables 6-8 and its SAC-vs-GPS figure): policies trained on synthetic
priors, on the dataset's fitted prior and on its GPS tracks, all evaluated on the same held-out GPS episodes.

    python -m eval.transfer --data data/processed/pigeons --fitted pigeon_fitted --budget small
    python -m eval.transfer --data data/processed/bats --fitted results/data/bats/bat_fitted.json --budget small \\
        --out results/transfer/bats          # the committed results (only when asked for)

Trains (``eval.runs.train_run``: one run at a time, each in a subprocess; finished runs are reused, killed ones
continued with ``--resume``) into ``<runs-out>/``, by default ``outputs/transfer/runs/<budget>/``:

- every learner of the budget on each synthetic prior with its default (unfitted) parameters:
  ``<algo>_<prior>`` (``--behaviour crw|ee|poi|lpoi``; the same runs serve every dataset);
- every learner on the fitted prior: the preset's best-fitting model with the fitted parameters,
  ``<algo>_fitted-<name>`` (``--behaviour <fit.best> --set species=<preset>``);
- SAC on the dataset's train-split tracks: ``sac_gps-<name>`` (``--animals replay:<data>:train``);

then evaluates the rule-based baseline and every run's ``best.pt`` on the same ``episodes`` test-split episodes
(env seeds 42.., each replaying a track of an individual that no run trained on; ``eval.evaluate.compare``) and
writes ``<out>/``: ``transfer.md`` (the tables, with the budget and the wall-clock), ``transfer.json``,
``episodes.csv`` (one row per policy and episode), ``compare.md`` / ``compare.json``, ``episodes.parquet`` (an
evaluation of the same checkpoints on the same episodes is reused from it). Differences are paired
on the episode seeds, with the Wilcoxon signed-rank test (``eval.evaluate.paired_test``): every policy against the
baseline, and SAC on GPS tracks against every other SAC. Results go to the untracked ``outputs/transfer/<name>``
unless ``--out`` says otherwise. ``--set`` adds env overrides to every training run and the evaluation;
``transfer.json`` records the command (``invocation``).

Budgets (``--budget``): ``smoke`` seconds (tests: SAC only, 256 steps, 64-step episodes); ``small`` what a 2-core
CPU finishes in about half an hour per dataset (SAC 100 k and PPO 500 k steps, 100 episodes); ``paper`` the paper's
(PPO and DQN 2 M, SAC 800 k steps, 100 episodes).
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import pandas as pd

from wildsim.config import SPECIES_DIR, parse_overrides
from wildsim.core import files
from wildsim.core.machine import machine
from wildsim.data import DataError
from wildsim.data.movebank import file_sha256
from wildsim.data.replay import check_animals
from wildsim.eval.evaluate import LABELS, compare, paired_test
from wildsim.eval.paper import PAPER_TRANSFER
from wildsim.eval.paper.reference import paper_best_prior
from wildsim.eval.runs import train_run
from wildsim.task import animals
from wildsim.tools import cli
from wildsim.train.progress import train_all

METRICS = ("total_reward", "distance_reward", "disturbance_penalty")
EPISODE_COLUMNS = ("policy", "seed", "total_reward", "distance_reward", "disturbance_penalty", "calm", "avoid",
                   "flee", "track_fraction", "length")
GPS_LEARNER = "sac"  # the learner trained on the recorded tracks (the paper's figure)


@dataclass(frozen=True)
class Budget:
    """Training steps per learner (the learners trained, in table order), evaluation episodes, and what every run
    and evaluation adds (learner flags, env overrides)."""

    steps: dict[str, int]
    episodes: int
    learner_args: dict[str, dict] = field(default_factory=dict)  # algo -> extra learner arguments
    env: tuple[str, ...] = ()  # env overrides (KEY=VALUE) of training and evaluation
    eval_episodes: int = 32  # periodic evaluation of training (picks best.pt)


BUDGETS = {
    "smoke": Budget({"sac": 256}, episodes=3, eval_episodes=2, env=("world.max_steps=64",),
                    learner_args={"sac": {"learning_starts": 128, "num_envs": 4}}),
    "small": Budget({"sac": 100_000, "ppo": 500_000}, episodes=100),
    "paper": Budget({"dqn": 2_000_000, "ppo": 2_000_000, "sac": 800_000}, episodes=100),
}


def fitted_preset(spec: str, data_info: dict) -> tuple[str, dict]:
    """(path, content) of the fitted species preset ``spec`` (a file, or a name shipped in ``wildsim/species/``),
    checked to be a fit of this dataset's train split: ``SystemExit`` naming ``--fitted`` otherwise."""
    path = Path(spec)
    if not path.is_file() and (SPECIES_DIR / f"{spec}.json").is_file():
        path = SPECIES_DIR / f"{spec}.json"
    if not path.is_file():
        raise cli.UserError(f"--fitted {spec}: no such preset file or fitted preset in {SPECIES_DIR}")
    try:
        preset = json.loads(path.read_text())
        fit = preset["fit"]
        sha, split, best = fit["source_sha256"], fit["split"], fit["best"]
    except (ValueError, KeyError, TypeError) as e:
        raise cli.UserError(f"--fitted {spec}: not a fitted preset (python -m wildsim.data.fit writes one): "
                         f"{type(e).__name__} {e}") from e
    if sha != data_info["source_sha256"]:
        raise cli.UserError(f"--fitted {spec}: fitted on another file ({fit.get('source')}, SHA-256 {sha[:12]}..) than "
                         f"--data {data_info['folder']} was ingested from ({data_info['source_sha256'][:12]}..)")
    if split != "train":
        raise cli.UserError(f"--fitted {spec}: fitted on the {split!r} split, which holds test individuals; fit the "
                         f"train split (python -m wildsim.data.fit {data_info['folder']} --split train)")
    if best not in animals.synthetic():
        raise cli.UserError(f"--fitted {spec}: its best model {best!r} is not a registered synthetic model")
    return spec if path == Path(spec) else path.stem, preset


def plan(name: str, data: str, fitted: str, best: str, budget: Budget, seed: int) -> dict[str, tuple[str, dict]]:
    """Label -> (learner, learner arguments) of every training run, in table order."""
    env = list(budget.env)
    runs = {}
    for algo in budget.steps:
        extra = budget.learner_args.get(algo, {}) | {"seed": seed, "eval_episodes": budget.eval_episodes}
        for prior in animals.synthetic():
            runs[f"{algo}-{prior}"] = (algo, {"preset": "paper-single", "behaviour": prior, "set": env} | extra)
        runs[f"{algo}-fitted"] = (algo, {"preset": "paper-single", "behaviour": best,
                                         "set": env + [f"species={fitted}"]} | extra)
        if algo == GPS_LEARNER:
            runs[f"{algo}-gps"] = (algo, {"preset": "paper-single", "animals": f"replay:{data}:train", "set": env}
                                   | extra)
    return runs


def run_folder(runs: Path, label: str, name: str) -> Path:
    """``<algo>_<prior>`` (shared by every dataset), ``<algo>_fitted-<name>``, ``<algo>_gps-<name>``."""
    algo, prior = label.split("-", 1)
    return runs / (f"{algo}_{prior}-{name}" if prior in ("fitted", "gps") else f"{algo}_{prior}")


def cell(x: pd.Series) -> str:
    return f"{x.mean():.3f} ± {x.std(ddof=1):.3f}"


def test_cell(t: dict) -> str:
    return f"{t['mean_diff']:+.3f} (p={t['p_wilcoxon']:.2g}; {t['wins']}/{t['n']})"


def tables(df: pd.DataFrame, labels: list[str], tests: dict, gps_tests: dict, fit_scores: dict, best: str,
           budget: Budget, paper: dict | None = None) -> tuple[str, dict]:
    """Markdown of the transfer tables and the numbers behind them; ``paper``: the paper's numbers for this animal
    (``eval.paper.PAPER_TRANSFER``), in columns of their own."""
    def rows(label: str) -> pd.DataFrame:
        return df[df.policy == label]

    head = "| Learner | Trained on | " + " | ".join(LABELS[m] for m in METRICS) + " | Δ total reward vs rule-based |"
    out = [head + (" Total reward (paper) |" if paper else ""), "|---|---|" + "---|" * (len(METRICS) + 1 + bool(paper))]
    for label in labels:
        algo, _, prior = label.partition("-")
        trained = {"": "-", "fitted": f"fitted {best.upper()}", "gps": "GPS tracks (train split)"}.get(
            prior, prior.upper())
        vs = test_cell(tests[label]) if label in tests else ""
        ref = f" {paper['total_reward'].get(label, '')} |" if paper else ""
        out.append(f"| {'Rule-based' if algo == 'baseline' else algo.upper()} | {trained} | "
                   + " | ".join(cell(rows(label)[m]) for m in METRICS) + f" | {vs} |{ref}")
    mean = {label: float(rows(label).total_reward.mean()) for label in labels}
    best_prior = {a: max(animals.synthetic(), key=lambda p, a=a: mean[f"{a}-{p}"]) for a in budget.steps}
    out += ["", "Best synthetic prior per learner (highest mean total reward; the paper's Table 6):", "",
            "| Learner | Prior | Total reward | Distance reward | Disturbance penalty |"
            + (" Paper's best prior (total reward) |" if paper else ""), "|---|---|---|---|---|" + "---|" * bool(paper)]
    for a, p in best_prior.items():
        ref = ""
        if paper:
            q, theirs = paper_best_prior(paper, a)
            ref = f" {q.upper()} ({theirs}) |"
        out.append(f"| {a.upper()} | {p.upper()} | " + " | ".join(cell(rows(f"{a}-{p}")[m]) for m in METRICS)
                   + f" |{ref}")
    learned = {p: sum(mean[f"{a}-{p}"] for a in budget.steps) / len(budget.steps) for p in animals.synthetic()}
    out += ["", "Fit of each prior (`fit.scores`, lower is better) beside the mean total reward of the learners "
            "trained on it with its default parameters (the paper's Table 8):", "",
            "| Prior | Fit score (mean) | Learned performance (mean total reward over " + ", ".join(
                a.upper() for a in budget.steps) + ") |" + (" Fit (paper) | Learned (paper; DQN, PPO, SAC) |"
                                                             if paper else ""),
            "|---|---|---|" + ("---|---|" if paper else "")]
    for p in animals.synthetic():
        fit = fit_scores.get(p, {}).get("mean")
        ref = f" {paper['fit_mean'][p]:.3f} | {paper['learned_performance'][p]:.3f} |" if paper else ""
        out.append(f"| {p.upper()} | {'' if fit is None else f'{fit:.3f}'} | {learned[p]:.3f} |{ref}")
    gps = f"{GPS_LEARNER}-gps"
    if gps in labels:
        out += ["", f"{GPS_LEARNER.upper()} trained on the GPS tracks against {GPS_LEARNER.upper()} trained on each "
                "prior, paired on the same episodes (Δ = GPS minus the other; Wilcoxon p; episodes where GPS is "
                "higher):", "",
                "| Other | " + " | ".join(LABELS[m] for m in METRICS) + " |", "|---|" + "---|" * len(METRICS)]
        for other, t in gps_tests.items():
            out.append(f"| {other} | " + " | ".join(test_cell(t[m]) for m in METRICS) + " |")
    numbers = {"mean_total_reward": mean, "best_prior": best_prior, "learned_performance": learned}
    return "\n".join(out), numbers


def training_table(summaries: dict[str, dict], folders: dict[str, Path]) -> str:
    lines = ["| Run | Folder | Steps | Wall-clock (s) | Env-steps/s | Best validation total reward | Baseline (same "
             "episodes) |", "|---|---|---|---|---|---|---|"]
    for label, s in summaries.items():
        lines.append(f"| {label} | `{folders[label].name}` | {s['steps']:,} | {s['wall_clock_s']:.0f} | "
                     f"{s['env_steps_per_s']:,.0f} | {s['best_eval_total_reward']:.3f} | "
                     f"{s['baseline_eval_total_reward']:.3f} |")
    return "\n".join(lines)


def evaluated(out: Path, key: dict) -> tuple[pd.DataFrame | None, float]:
    """The per-episode rows of an earlier evaluation in ``out`` with the same ``key`` (checkpoints, episodes, env
    overrides, test data) and its wall-clock, or (None, 0)."""
    try:
        doc = json.loads((out / "transfer.json").read_text())
        if doc.get("evaluation_key") == json.loads(json.dumps(key)) and (out / "episodes.parquet").is_file():
            return pd.read_parquet(out / "episodes.parquet"), float(doc["wall_clock_s"]["evaluation"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    return None, 0.0


def run(data: str, fitted: str, budget_name: str, out: Path, runs: Path, name: str, seed: int = 1,
        fitted_behaviour: str | None = None, sets: tuple[str, ...] = (), invocation: dict | None = None) -> dict:
    """Train (or reuse), evaluate and tabulate; returns what ``transfer.json`` holds. ``sets``: env overrides
    added to the budget's; ``invocation`` (``wildsim.tools.cli.invocation``): recorded in transfer.json."""
    t0 = time.perf_counter()
    budget = BUDGETS[budget_name]
    if sets:
        budget = dataclasses.replace(budget, env=budget.env + tuple(sets))
    try:
        test_over, test_info = check_animals(f"replay:{data}:test", "--data")
        _, train_info = check_animals(f"replay:{data}:train", "--data")
    except DataError as e:
        raise SystemExit(str(e)) from e
    fitted, preset = fitted_preset(fitted, test_info)
    best = fitted_behaviour or preset["fit"]["best"]
    todo = plan(name, data, fitted, best, budget, seed)
    folders = {label: run_folder(runs, label, name) for label in todo}
    print(f"transfer {name} ({budget_name}): {len(todo)} training runs in {runs}/, then {budget.episodes} test "
          f"episodes each")
    done = train_all([(partial(train_run, algo, folders[label], budget.steps[algo], args), folders[label],
                       budget.steps[algo]) for label, (algo, args) in todo.items()], 1,
                     f"transfer {name}: {len(todo)} training runs")
    summaries = dict(zip(todo, done, strict=True))
    t_train = time.perf_counter() - t0
    labels = ["baseline"] + list(todo)
    overrides = parse_overrides(list(budget.env)) | test_over
    overrides.pop("behaviour")
    key = {"best_pt_sha256": {label: file_sha256(folders[label] / "best.pt") for label in todo},
           "episodes": budget.episodes, "first_seed": 42, "env": list(budget.env),
           "test_source_sha256": test_info["source_sha256"], "test_episodes": test_info["episodes"]}
    t1 = time.perf_counter()
    df, t_eval = evaluated(out, key)
    if df is None:
        _, df = compare(["baseline"] + [f"{label}={folders[label]}" for label in todo], "paper-single", ["replay"],
                        budget.episodes, 42, out, overrides)
        t_eval = time.perf_counter() - t1
    else:
        print(f"reused the evaluation in {out}/episodes.parquet (same checkpoints, episodes and data)")
    tests = {label: paired_test(df, "baseline", label, "replay") for label in todo}
    gps = f"{GPS_LEARNER}-gps"
    gps_tests = {other: {m: paired_test(df, other, gps, "replay", m) for m in METRICS}
                 for other in todo if other.startswith(f"{GPS_LEARNER}-") and other != gps}
    paper = PAPER_TRANSFER.get(name)
    text, numbers = tables(df, labels, tests, gps_tests, preset["fit"].get("scores", {}), best, budget, paper)
    steps = ", ".join(f"{a.upper()} {n:,}" for a, n in budget.steps.items())
    env = f"; env overrides {' '.join(budget.env)}" if budget.env else ""
    train_wall = sum(s["wall_clock_s"] for s in summaries.values())
    header = (f"# Transfer to recorded tracks: {name}\n\nBudget `{budget_name}`: {steps} env steps per run (seed "
              f"{seed}, paper-single, D2 drone, no wind{env}); {GPS_LEARNER.upper()} also on the train split's GPS "
              f"tracks ({train_info['episodes']} episodes of {len(train_info['individuals'])} individuals). "
              f"Evaluation: the rule-based baseline and every run's `best.pt` on the same {budget.episodes} test-split "
              f"episodes (env seeds 42..{41 + budget.episodes}, drawn from {test_info['episodes']} episodes of the "
              f"{len(test_info['individuals'])} test individuals {', '.join(test_info['individuals'])}, never "
              f"trained on), mean ± sample std; Δ: paired difference on the same episodes (mean; Wilcoxon "
              f"signed-rank p; episodes won). Fitted prior: `{fitted}` ({best.upper()}). Wall-clock on this machine: "
              f"training {train_wall:.0f} s summed over the runs (this invocation {t_train:.0f} s; finished runs "
              f"are reused), evaluation {t_eval:.0f} s."
              + (" 'Paper' columns: the paper's Tables 7 and 8 for its pigeons (its runs, its data and fit)."
                 if paper else "") + "\n\n")
    files.write_text(out / "transfer.md", header + text + "\n\nTraining runs:\n\n"
                     + training_table(summaries, folders) + "\n")
    cols = [c for c in EPISODE_COLUMNS if c in df.columns]
    files.write_text(out / "episodes.csv", df[cols].round(6).to_csv(index=False))
    doc = {"dataset": name, "data": data, "test": test_info, "train": train_info, "fitted": fitted,
           "fitted_behaviour": best, "budget": {"name": budget_name, "steps": budget.steps,
                                                 "episodes": budget.episodes, "env": list(budget.env), "seed": seed},
           "runs": {label: {"folder": str(folders[label]), "algo": todo[label][0], "args": todo[label][1],
                            "summary": summaries[label]} for label in todo},
           "summary": {label: df[df.policy == label][list(METRICS)].agg(["mean", "std"]).to_dict()
                       for label in labels},
           "paired_tests": {"vs_baseline": tests, f"{GPS_LEARNER}_gps_vs": gps_tests},
           "fit_scores": preset["fit"].get("scores", {}), **numbers,
           "wall_clock_s": {"training_runs": train_wall, "this_training": t_train, "evaluation": t_eval},
           "evaluation_key": key} | ({} if invocation is None else {"invocation": invocation}) | {"machine": machine()}
    files.write_text(out / "transfer.json", json.dumps(doc, indent=2, default=str) + "\n")
    print(header + text)
    print(f"\nwrote {out}/transfer.md, transfer.json, episodes.csv, compare.md")
    return doc


def main(argv: list[str] | None = None) -> dict:
    ap = cli.parser("wildsim.eval.transfer", __doc__, epilog=True)
    ap.add_argument("--data", required=True, help="processed track folder (python -m wildsim.data.ingest)")
    ap.add_argument("--fitted", required=True,
                    help="the dataset's fitted species preset (python -m wildsim.data.fit on its train split): a "
                         "file, or a name shipped in wildsim/species/")
    ap.add_argument("--fitted-behaviour", default=None, choices=animals.synthetic(),
                    help="model of the fitted prior (default: the preset's best fit, fit.best)")
    ap.add_argument("--budget", default="small", choices=list(BUDGETS),
                    help="training steps and test episodes (below)")
    ap.add_argument("--dataset", default=None,
                    help="dataset name in run folders and tables (default: the --data folder's name)")
    cli.add_alias(ap, "--name", "--dataset")
    cli.add_seed(ap, 1, "run seed of every training run")
    cli.add_set(ap, "env config overrides by dotted path added to the budget's, for every training run and the "
                    "evaluation")
    ap.add_argument("--runs-out", type=Path, default=None, metavar="PATH",
                    help="training runs folder (default outputs/transfer/runs/<budget>; shared by the datasets)")
    cli.add_alias(ap, "--runs", "--runs-out")
    cli.add_out(ap, "results folder (default outputs/transfer/<dataset>)")
    args = ap.parse_args(argv)
    name = args.dataset or Path(args.data).name
    if not name or any(c in name for c in "/\\ "):
        ap.error(f"--dataset {name!r}: must be a plain name (it names run folders)")
    invocation = cli.invocation("wildsim.eval.transfer", argv, args.set, [args.data])
    return run(args.data, args.fitted, args.budget, args.out or Path("outputs/transfer") / name,
               args.runs_out or Path("outputs/transfer/runs") / args.budget, name, args.seed, args.fitted_behaviour,
               tuple(args.set), invocation)


if __name__ == "__main__":
    cli.run(main)
