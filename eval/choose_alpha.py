"""Choose ``reward.alpha`` for a deployment from a conditioned policy's measured frontier.

    python -m eval.choose_alpha --frontier results/paper/paper/cells/pareto/eval/ppo-conditioned/s1 \
        --max flee_fraction=0.05 --out outputs/alpha
    python -m eval.choose_alpha --frontier RUN_GRID_S1 RUN_GRID_S2 --max disturbance_penalty=0.1 --bound upper

A frontier is the grid evaluation of one policy trained with ``reward.alpha`` drawn per episode (the ``pareto``
experiment's ``pareto/eval/ppo-conditioned/s<seed>`` cells, ``eval.paper.cells.evaluate_grid``): the same episodes at
every alpha of a grid, one row per episode in ``episodes.parquet`` with an ``alpha`` column. Several folders (the
runs of several training seeds) are pooled: each alpha's value is the mean over runs of each run's mean over its
episodes, with a 95 % bootstrap interval over runs, then episodes (``eval.paper.evidence.seed_bootstrap``).

Constraints are ``--max METRIC=X`` and ``--min METRIC=X`` on the per-episode metrics (``total_reward``,
``distance_reward``, ``disturbance_penalty``, ``calm``, ``avoid``, ``flee``, ``track_fraction``, ``distance_m``, ...;
``flee_fraction``, ``avoid_fraction`` and ``calm_fraction`` name ``flee``, ``avoid`` and ``calm``). ``--bound mean``
tests each alpha's mean; ``--bound upper`` the interval's side a constraint must trust (the upper end for ``--max``,
the lower end for ``--min``). Of the alphas that satisfy every constraint, the one with the highest ``--maximise``
metric (the monitoring reward by default; ties to the lower disturbance) is chosen, and ``<out>/choice.json`` and
``choice.md`` record it with its measured result and the whole frontier. No alpha satisfying them is an error that
says how close the frontier comes to each constraint.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd

from wildsim.core import files
from wildsim.eval.paper.evidence import seed_bootstrap
from wildsim.tools import cli

ALIASES = {"flee_fraction": "flee", "avoid_fraction": "avoid", "calm_fraction": "calm"}
BOUNDS = ("mean", "upper")
NOT_METRICS = ("episode", "seed", "alpha", "run", "length")


def load_frontier(folders: list[str]) -> pd.DataFrame:
    """The episodes of the grid evaluations in ``folders`` (each a cell folder holding ``episodes.parquet``, or
    that file), pooled with a ``run`` column; a ``UserError`` naming a folder that is not a grid evaluation."""
    frames = []
    for i, f in enumerate(folders):
        path = Path(f) / "episodes.parquet" if Path(f).is_dir() else Path(f)
        if not path.is_file():
            raise cli.UserError(f"--frontier {f}: no episodes.parquet there (a grid evaluation's cell folder, e.g. "
                                "<out>/cells/pareto/eval/ppo-conditioned/s1)")
        try:
            df = pd.read_parquet(path)
        except (OSError, ValueError) as e:
            raise cli.UserError(f"--frontier {f}: cannot read {path.name} ({type(e).__name__}: {e})") from None
        if "alpha" not in df or df["alpha"].nunique() < 2:
            raise cli.UserError(f"--frontier {f}: not a frontier: its episodes need an alpha column with several "
                                "values (the grid evaluation of a policy conditioned on alpha, "
                                "eval.paper.cells.evaluate_grid)")
        frames.append(df.assign(run=i))
    grids = {tuple(sorted(set(df["alpha"]))) for df in frames}
    if len(grids) > 1:
        raise cli.UserError("--frontier: the folders were evaluated on different alpha grids; pool runs of one grid")
    return pd.concat(frames, ignore_index=True)


def metrics_of(df: pd.DataFrame) -> list[str]:
    """The metric columns of frontier episodes: every numeric column but the episode's identity."""
    return [c for c in df.select_dtypes("number").columns if c not in NOT_METRICS]


def parse_constraints(items: list[str], flag: str, known: list[str]) -> dict[str, float]:
    """``METRIC=X`` items -> {metric: X}; a ``UserError`` naming the item for a bad form, metric or number."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = ALIASES.get(name.strip(), name.strip())
        if not sep:
            raise cli.UserError(f"{flag} {item!r}: expected METRIC=VALUE, e.g. flee_fraction=0.05")
        if name not in known:
            raise cli.UserError(f"{flag} {item!r}: no metric {name!r} in the frontier; metrics are {', '.join(known)}"
                                f" (and the aliases {', '.join(ALIASES)})")
        try:
            x = float(value)
        except ValueError:
            raise cli.UserError(f"{flag} {item!r}: {value!r} is not a number") from None
        if not math.isfinite(x):
            raise cli.UserError(f"{flag} {item!r}: the bound must be finite")
        out[name] = x
    return out


def table(df: pd.DataFrame, metrics: list[str]) -> pd.DataFrame:
    """One row per alpha: ``episodes``, ``runs`` and each metric's mean with its 95 % interval (``_low``,
    ``_high``) over runs, then episodes."""
    rows = []
    for a, part in df.groupby("alpha", sort=True):
        runs = [g for _, g in part.groupby("run")]
        row = {"alpha": float(a), "episodes": int(len(part)), "runs": len(runs)}
        for m, (mean, lo, hi) in seed_bootstrap(runs, tuple(metrics)).items():
            row |= {m: mean, f"{m}_low": lo, f"{m}_high": hi}
        rows.append(row)
    return pd.DataFrame(rows)


def choose(frontier: pd.DataFrame, maxima: dict[str, float], minima: dict[str, float], maximise: str,
           bound: str = "mean", disturbance: str = "disturbance_penalty") -> tuple[pd.Series, pd.DataFrame]:
    """The chosen row of ``frontier`` (``table``) and the frontier with a ``feasible`` column; a ``UserError`` when
    no alpha satisfies every constraint, saying for each constraint the best the frontier reaches and where."""
    hi = {m: frontier[f"{m}_high"] if bound == "upper" else frontier[m] for m in maxima}
    lo = {m: frontier[f"{m}_low"] if bound == "upper" else frontier[m] for m in minima}
    ok = pd.Series(True, index=frontier.index)
    for m, x in maxima.items():
        ok &= hi[m] <= x
    for m, x in minima.items():
        ok &= lo[m] >= x
    out = frontier.assign(feasible=ok)
    if not ok.any():
        side = "" if bound == "mean" else " (the interval's trusted end, --bound upper)"
        parts = [f"{m} <= {x:g}: lowest {hi[m].min():.4g} at alpha {frontier.alpha[hi[m].idxmin()]:g}"
                 for m, x in maxima.items()]
        parts += [f"{m} >= {x:g}: highest {lo[m].max():.4g} at alpha {frontier.alpha[lo[m].idxmax()]:g}"
                  for m, x in minima.items()]
        alone = [f"{m} alone at {', '.join(f'{a:g}' for a in frontier.alpha[v <= maxima[m]])}" for m, v in hi.items()
                 if (v <= maxima[m]).any()]
        alone += [f"{m} alone at {', '.join(f'{a:g}' for a in frontier.alpha[v >= minima[m]])}" for m, v in lo.items()
                  if (v >= minima[m]).any()]
        raise cli.UserError(f"no alpha of the frontier ({frontier.alpha.min():g}..{frontier.alpha.max():g}, "
                            f"{len(frontier)} values) satisfies every constraint{side}: " + "; ".join(parts)
                            + (". Satisfied " + "; ".join(alone) if alone else ""))
    feasible = out[out.feasible].sort_values([maximise, disturbance], ascending=[False, True], kind="stable")
    return feasible.iloc[0], out


def markdown(choice: pd.Series, frontier: pd.DataFrame, metrics: list[str], record: dict) -> str:
    cols = [m for m in ("total_reward", "distance_reward", "disturbance_penalty", "flee", "avoid") if m in metrics]
    lines = [f"# reward.alpha = {choice.alpha:g}", "",
             f"Chosen from {', '.join(record['frontier'])}: of the alphas where "
             + " and ".join(record["constraints_text"]) + f" ({record['bound']} of each alpha's episodes), the "
             f"highest {record['maximise']}. Deploy with `--set reward.alpha={choice.alpha:g}`.", "",
             "| alpha | feasible | " + " | ".join(cols) + " |", "|---|---|" + "---|" * len(cols)]
    for _, r in frontier.iterrows():
        mark = "**chosen**" if r.alpha == choice.alpha else ("yes" if r.feasible else "no")
        lines.append(f"| {r.alpha:g} | {mark} | " + " | ".join(
            f"{r[m]:.3f} [{r[f'{m}_low']:.3f}, {r[f'{m}_high']:.3f}]" for m in cols) + " |")
    lines += ["", f"Means over {int(choice.runs)} run(s) of {int(choice.episodes // choice.runs)} episodes each, "
              "95 % bootstrap intervals over runs, then episodes.", "", f"Command: `{record['invocation']['command']}`"]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = cli.parser("wildsim.eval.choose_alpha", __doc__)
    ap.add_argument("--frontier", nargs="+", required=True, metavar="CELL",
                    help="grid evaluation cell folders (or their episodes.parquet) of a policy conditioned on alpha; "
                         "several: the runs of several seeds, pooled")
    ap.add_argument("--max", nargs="+", default=[], metavar="METRIC=X", help="upper bounds, e.g. flee_fraction=0.05")
    ap.add_argument("--min", nargs="+", default=[], metavar="METRIC=X", help="lower bounds, e.g. distance_reward=0.6")
    ap.add_argument("--maximise", default="distance_reward", metavar="METRIC",
                    help="what the chosen alpha is best at among those that satisfy the constraints")
    ap.add_argument("--bound", choices=BOUNDS, default="mean",
                    help="mean: each alpha's mean must satisfy a constraint; upper: its 95 %% interval's far end")
    cli.add_out(ap, "output folder for choice.json and choice.md (default a fresh outputs/alpha/choice-<time>)")
    args = ap.parse_args(argv)
    if not args.max and not args.min:
        ap.error("give at least one constraint: --max METRIC=X or --min METRIC=X")
    df = load_frontier(args.frontier)
    known = metrics_of(df)
    maxima, minima = parse_constraints(args.max, "--max", known), parse_constraints(args.min, "--min", known)
    maximise = ALIASES.get(args.maximise, args.maximise)
    if maximise not in known:
        raise cli.UserError(f"--maximise {args.maximise!r}: no such metric; metrics are {', '.join(known)}")
    used = list(dict.fromkeys([maximise, "disturbance_penalty", *maxima, *minima,
                               *(m for m in ("total_reward", "distance_reward", "flee", "avoid") if m in known)]))
    frontier = table(df, [m for m in used if m in known])
    choice, frontier = choose(frontier, maxima, minima, maximise, args.bound)
    metrics = [m for m in used if m in known]
    record = {"alpha": float(choice.alpha), "maximise": maximise, "bound": args.bound, "max": maxima, "min": minima,
              "constraints_text": [f"{m} <= {x:g}" for m, x in maxima.items()]
              + [f"{m} >= {x:g}" for m, x in minima.items()],
              "result": {m: {"mean": float(choice[m]), "low": float(choice[f"{m}_low"]),
                             "high": float(choice[f"{m}_high"])} for m in metrics},
              "episodes": int(choice.episodes), "runs": int(choice.runs), "frontier": list(args.frontier),
              "table": frontier.to_dict("records"),
              "invocation": cli.invocation("wildsim.eval.choose_alpha", argv)}
    out = args.out or files.fresh_folder("alpha", "choice")
    out.mkdir(parents=True, exist_ok=True)
    files.write_text(out / "choice.json", json.dumps(record, indent=2) + "\n")
    text = markdown(choice, frontier, metrics, record)
    files.write_text(out / "choice.md", text)
    print(text, end="")
    print(f"\nwrote {out}/choice.json, choice.md")


if __name__ == "__main__":
    cli.run(main)
