"""Tables, figures and ``REPORT.md`` from the finished cells of ``eval.paper`` (client side, cheap: re-run on
every sweep).

Statistics: a learner's row pools its training seeds' evaluation episodes (mean ± sample std over episodes), with a
95 % confidence interval of the mean over seeds (Student t; shown when there are at least two seeds). Paired tests
(Wilcoxon signed-rank) compare two policies on the same episode seeds (a learner's per-episode reward averaged over
its seeds); different fleets see different episodes, so they are compared unpaired (Mann-Whitney U). A mixed team
is compared with the mean of its members' homogeneous teams by a Welch t-test of that linear contrast (every
team's episode mean carries its own sampling error; Holm's correction over the mixed teams). The
transfer experiment's fit-against-transfer test is Spearman's rank correlation over the priors, with the exact
permutation p beside scipy's (with four priors no order reaches p < 0.05).
"""

from __future__ import annotations

import itertools
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from wildsim.core import files
from wildsim.eval.paper import evidence as E
from wildsim.eval.paper import findings as F
from wildsim.eval.paper import plan as P
from wildsim.eval.paper.reference import (
    PAPER_ROWS,
    PAPER_TABLE3,
    PAPER_TABLE4,
    PAPER_TABLE5,
    PAPER_TRANSFER,
    paper_best_prior,
)
from wildsim.eval.sweep import Store

METRIC_LABELS = {"total_reward": "Total reward", "distance_reward": "Distance reward",
                 "disturbance_penalty": "Disturbance penalty", "distance_m": "Mean distance (m)",
                 "angular_separation": "Mean angular sep."}


class Results:
    """The finished cells of one output folder, by name."""

    def __init__(self, out: Path):
        self.store = Store(out)

    def has(self, name: str) -> bool:
        return (self.store.folder(name) / "result.json").is_file()

    def data(self, name: str) -> dict | None:
        """A finished cell's ``data``, or None."""
        return json.loads((self.store.folder(name) / "result.json").read_text())["data"] if self.has(name) else None

    def episodes(self, name: str) -> pd.DataFrame:
        return pd.read_parquet(self.store.folder(name) / "episodes.parquet")

    def pooled(self, names: list[str]) -> pd.DataFrame | None:
        """The episodes of these evaluation cells, with a ``run`` column; None if any is missing."""
        if not names or not all(self.has(n) for n in names):
            return None
        return pd.concat([self.episodes(n).assign(run=i) for i, n in enumerate(names)], ignore_index=True)


def cell(df: pd.DataFrame, metric: str) -> str:
    """``mean ± std`` over episodes, and the 95 % CI over runs when there are several."""
    x = df[metric].astype(float)
    if x.isna().all():
        return "undefined"
    digits = 1 if metric.startswith("distance_m") else 3
    text = f"{x.mean():.{digits}f} ± {x.std(ddof=1):.{digits}f}" if len(x) > 1 else f"{x.mean():.{digits}f}"
    runs = df.groupby("run")[metric].mean()
    if len(runs) >= 2:
        half = stats.t.ppf(0.975, len(runs) - 1) * runs.std(ddof=1) / np.sqrt(len(runs))
        text += f" (95 % CI over {len(runs)} seeds {runs.mean() - half:.{digits}f}..{runs.mean() + half:.{digits}f})"
    return text


def per_episode(df: pd.DataFrame, metric: str = "total_reward") -> pd.Series:
    """The metric per episode seed, averaged over runs."""
    return df.groupby("seed")[metric].mean()


def paired(a: pd.DataFrame, b: pd.DataFrame, metric: str = "total_reward") -> dict:
    """b - a on the same episode seeds: mean difference, Wilcoxon p, episodes won by b."""
    x, y = per_episode(a, metric), per_episode(b, metric)
    d = (y - x.reindex(y.index)).dropna()
    p = float(stats.wilcoxon(d).pvalue) if len(d) > 1 and (d != 0).any() else 1.0
    return {"diff": float(d.mean()), "p": p, "wins": int((d > 0).sum()), "n": int(len(d))}


def unpaired(a: pd.DataFrame, b: pd.DataFrame, metric: str = "total_reward") -> dict:
    """b against a on different episodes: difference of means and the Mann-Whitney U p."""
    x, y = a[metric].astype(float), b[metric].astype(float)
    p = float(stats.mannwhitneyu(y, x).pvalue) if len(x) > 1 and len(y) > 1 else 1.0
    return {"diff": float(y.mean() - x.mean()), "p": p, "n": (int(len(x)), int(len(y)))}


def fmt_test(t: dict) -> str:
    wins = f"; {t['wins']}/{t['n']} won" if "wins" in t else ""
    return f"{t['diff']:+.3f} (p={t['p']:.2g}{wins})"


# ---------------------------------------------------------------------------------------------------
# Tables


def table2(res: Results, budget: P.Budget) -> tuple[str, dict]:
    """Table 2 (markdown) and the frames behind it, by (policy, behaviour). A learner's cell pools the seeds whose
    evaluation is done; a cell with some of the budget's seeds missing says which it has."""
    frames, partial = {}, {}
    for b in budget.behaviours:
        frames["baseline", b] = res.pooled([f"synthetic/eval/baseline/{b}"])
        for algo in P.LEARNERS:
            done = [s for s in budget.seeds if res.has(f"synthetic/eval/{algo}/{b}/s{s}")]
            frames[algo, b] = res.pooled([f"synthetic/eval/{algo}/{b}/s{s}" for s in done])
            if done and len(done) < len(budget.seeds):
                partial[algo, b] = f" [seed{'s' if len(done) > 1 else ''} {', '.join(map(str, done))} of " \
                                   f"{len(budget.seeds)}]"
    cols = [b for b in budget.behaviours]
    lines = ["| Model | Metric | " + " | ".join(c.upper() for c in cols) + " |", "|---|---|" + "---|" * len(cols)]
    for model in ("baseline", *P.LEARNERS):
        for m in ("total_reward", "distance_reward", "disturbance_penalty"):
            row = [cell(frames[model, b], m) + partial.get((model, b), "") if frames[model, b] is not None
                   else "missing" for b in cols]
            lines.append(f"| {model} | {METRIC_LABELS[m]} | " + " | ".join(row) + " |")
            ref = PAPER_ROWS.get(model, {}).get(m)
            if ref:
                lines.append(f"| {model} (paper) | {METRIC_LABELS[m]} | " + " | ".join(ref.get(b, "") for b in cols)
                             + " |")
    lines += ["", "Paired difference of total reward against the baseline (per episode, averaged over seeds):", "",
              "| Model | " + " | ".join(c.upper() for c in cols) + " |", "|---|" + "---|" * len(cols)]
    for algo in P.LEARNERS:
        row = [fmt_test(paired(frames["baseline", b], frames[algo, b]))
               if frames[algo, b] is not None and frames["baseline", b] is not None else "missing" for b in cols]
        lines.append(f"| {algo} | " + " | ".join(row) + " |")
    return "\n".join(lines), frames


def fleet_frames(res: Results, budget: P.Budget, drones: str, n_animals: int) -> dict:
    key = P.team_key(drones, n_animals)
    return {"baseline": res.pooled([f"fleet/eval/baseline/{key}"]),
            "mappo": res.pooled([f"fleet/eval/mappo/{key}/s{s}" for s in budget.fleet_seeds])}


def _fleet_rows(label: str, fr: dict, metrics: tuple[str, ...], ref: dict | None) -> list[str]:
    out = []
    for model in ("mappo", "baseline"):
        df = fr[model]
        out.append(f"| {label} | {model} | " + " | ".join(cell(df, m) if df is not None else "missing"
                                                         for m in metrics) + " |")
    if ref:
        out.append(f"| {label} | paper (MAPPO) | " + " | ".join(str(ref.get(m, "")) for m in metrics) + " |")
    return out


def table3(res: Results, budget: P.Budget) -> tuple[str, dict]:
    metrics = ("total_reward", "distance_m", "angular_separation")
    lines = ["| D2 drones on one animal | Policy | " + " | ".join(METRIC_LABELS[m] for m in metrics) + " |",
             "|---|---|" + "---|" * len(metrics)]
    frames = {}
    for n in budget.single_target:
        frames[n] = fleet_frames(res, budget, ",".join(["D2"] * n), 1)
        lines += _fleet_rows(str(n), frames[n], metrics, PAPER_TABLE3.get(n))
    return "\n".join(lines), frames


def table4(res: Results, budget: P.Budget) -> tuple[str, dict]:
    metrics = ("total_reward", "distance_m")
    lines = ["| D2 drones : animals | Policy | " + " | ".join(METRIC_LABELS[m] for m in metrics) + " |",
             "|---|---|" + "---|" * len(metrics)]
    frames = {}
    for n in budget.joint:
        frames[n] = fleet_frames(res, budget, ",".join(["D2"] * n), n)
        lines += _fleet_rows(f"{n}:{n}", frames[n], metrics, PAPER_TABLE4.get(n))
    return "\n".join(lines), frames


def table5(res: Results, budget: P.Budget) -> tuple[str, dict]:
    lines = ["| Team | Policy | Total reward | Mean angular sep. | Mean distance (m) by type |",
             "|---|---|---|---|---|"]
    frames = {}
    for team in (*budget.teams, "D1", "D2", "D3"):
        mixed = len(set(team.split(","))) > 1
        frames[team] = fr = fleet_frames(res, budget, f"random:{team}" if mixed else team, 1)
        types = sorted(set(team.split(",")))
        for model in ("mappo", "baseline"):
            df = fr[model]
            if df is None:
                lines.append(f"| {team} | {model} | missing | missing | missing |")
                continue
            dist = "; ".join(f"({t}) {cell(df, f'distance_m_{t}' if f'distance_m_{t}' in df else 'distance_m')}"
                             for t in types)
            lines.append(f"| {team} | {model} | {cell(df, 'total_reward')} | {cell(df, 'angular_separation')} | "
                         f"{dist} |")
        ref = PAPER_TABLE5.get(team)
        if ref:
            dist = "; ".join(f"({t}) {v}" for t, v in ref["distance_m"].items())
            lines.append(f"| {team} | paper (MAPPO) | {ref['total_reward']} | {ref['angular_separation']} | {dist} |")
    return "\n".join(lines), frames


def behaviour_table(frames: dict[str, pd.DataFrame | None], seeds: tuple[int, ...]) -> str:
    """The paper's metrics of the animals' response, per policy (its seeds pooled): the fractions of steps its
    target spends calm, avoiding and fleeing, and the tracked fraction (steps the drone sees its target), mean ± std
    over episodes; and the training seed whose target avoids or flees most, with its fractions."""
    lines = ["| Policy | Calm | Avoid | Flee | Tracked fraction | Most disturbing seed: avoid, flee |",
             "|---|---|---|---|---|---|"]
    for label, df in frames.items():
        if df is None:
            lines.append(f"| {label} | missing | | | | |")
            continue
        by = df.groupby("run")[["avoid", "flee"]].mean()
        worst = int((by["avoid"] + by["flee"]).idxmax())
        seed = "" if len(by) < 2 else f"seed {seeds[worst] if worst < len(seeds) else worst + 1}: "
        avoid, flee = by["avoid"].loc[worst], by["flee"].loc[worst]
        lines.append(f"| {label} | {cell(df, 'calm')} | {cell(df, 'avoid')} | {cell(df, 'flee')} | "
                     f"{cell(df, 'track_fraction')} | {seed}{avoid:.1%}, {flee:.1%} |")
    return "\n".join(lines)


def _landscape_names(budget: P.Budget, policy: str, land: str) -> list[str]:
    if policy == "baseline":
        return [f"landscapes/eval/baseline/{land}"]
    return [f"landscapes/eval/{policy}/{land}/s{s}" for s in budget.seeds]


def where_it_flies(res: Results, names: list[str]) -> pd.DataFrame | None:
    """Per cell (``run``, the training seed's index) and episode ``seed``: the median altitude above the ground and
    the median horizontal distance to the target over the recorded steps, m; None if a cell has no positions."""
    parts = []
    for i, n in enumerate(names):
        path = res.store.folder(n) / "positions.parquet"
        if not path.is_file():
            return None
        pos = pd.read_parquet(path, columns=["seed", "radial_m", "altitude_m"])
        parts.append(pos.groupby("seed")[["altitude_m", "radial_m"]].median().reset_index().assign(run=i))
    return pd.concat(parts, ignore_index=True) if parts else None


def _quartiles(x: pd.Series) -> str:
    q = np.quantile(x.to_numpy(float), [0.25, 0.5, 0.75])
    return f"{q[1]:.0f} [{q[0]:.0f}..{q[2]:.0f}]"


def table_landscapes(res: Results, budget: P.Budget) -> tuple[str, dict]:
    """The landscapes experiment: per policy and world, reward, visible fraction, collisions and where the drone
    flies; paired tests of the policies in each world; and its three verdicts (``frames["verdicts"]``)."""
    policies = ("baseline", *(f"ppo-{t}" for t in P.TRAINED_IN))
    label = {"baseline": "baseline", **{f"ppo-{t}": f"PPO trained {t}" for t in P.TRAINED_IN}}
    frames, flies = {}, {}
    lines = ["| Policy | World | Total reward | Visible fraction of the target | Collisions | Altitude above "
             "ground, m: median [quartiles] over episodes | Horizontal distance to the animal, m |",
             "|---|---|---|---|---|---|---|"]
    for land in P.LANDSCAPE_SETS:
        for pol in policies:
            names = _landscape_names(budget, pol, land)
            frames[pol, land] = df = res.pooled(names)
            flies[pol, land] = w = where_it_flies(res, names) if df is not None else None
            if df is None:
                lines.append(f"| {label[pol]} | {land} | missing | | | | |")
                continue
            frac = cell(df, "visible_fraction") if "visible_fraction" in df else "not recorded"
            coll = int((df["reason"] == "collision").sum()) if "reason" in df else 0
            per_episode = w.groupby("seed")[["altitude_m", "radial_m"]].mean() if w is not None else None
            alt = _quartiles(per_episode["altitude_m"]) if w is not None else "not recorded"
            rad = _quartiles(per_episode["radial_m"]) if w is not None else "not recorded"
            lines.append(f"| {label[pol]} | {land} | {cell(df, 'total_reward')} | {frac} | {coll} of {len(df)} | "
                         f"{alt} | {rad} |")
    lines += ["", "Differences on the same episode seeds, decided on the training seeds (a PPO against the "
                  "baseline: each seed's mean paired difference, one-sample t over seeds; forest- against "
                  "flat-trained: Welch's t on seed means), the episode-level Wilcoxon beside:", "",
              "| World | PPO trained flat - baseline | PPO trained forest - baseline | forest-trained - flat-trained | "
              "altitude, forest - flat-trained (m) | horizontal distance, forest - flat-trained (m) |",
              "|---|---|---|---|---|---|"]
    tests = {}
    for land in P.LANDSCAPE_SETS:
        b, fl, fo = (frames[p, land] for p in policies)
        row = []
        for k, (x, y) in (("flat", (b, fl)), ("forest", (b, fo))):
            tests[land, k] = t = E.vs_baseline(x, y) if x is not None and y is not None else None
            row.append(E.fmt(t) if t else "missing")
        tests[land, "trained"] = t = E.vs_other(fl, fo) if fl is not None and fo is not None else None
        row.append(E.fmt(t) if t else "missing")
        wf, wo = flies["ppo-flat", land], flies["ppo-forest", land]
        for m in ("altitude_m", "radial_m"):
            if wf is None or wo is None:
                row.append("missing")
                continue
            tests[land, m] = t = E.vs_other(wf.assign(total_reward=0.0), wo.assign(total_reward=0.0), m)
            row.append(f"{t['diff']:+.1f} over {t['n_seeds']} seeds (seed-level p={t['p']:.2g}; episodes: "
                       f"p={t['episode']['p']:.2g})")
        lines.append(f"| {land} | " + " | ".join(row) + " |")
    frames["verdicts"] = verdicts = []
    t = tests.get(("forest", "forest"))
    if t:
        verdicts.append(("PPO trained in the forest beats the baseline in the forest", E.decide([(t, +1)]), E.fmt(t)))
    t = tests.get(("forest", "trained"))
    if t:
        verdicts.append(("Training in the forest pays there: the forest-trained PPO beats the flat-trained one in the "
                         "forest", E.decide([(t, +1)]), E.fmt(t)))
    a, r = tests.get(("forest", "altitude_m")), tests.get(("forest", "radial_m"))
    if a and r:
        moved = [f"{'higher' if a['diff'] > 0 else 'lower'} by {abs(a['diff']):.1f} m" if a["p"] < E.ALPHA else "",
                 f"{'farther' if r['diff'] > 0 else 'closer'} by {abs(r['diff']):.1f} m" if r["p"] < E.ALPHA else ""]
        n = min(a["n_seeds"], r["n_seeds"])
        verdict = ("holds" if any(moved) and n >= E.MIN_SEEDS else f"inconclusive ({n} seeds)" if n < E.MIN_SEEDS
                   else "inconclusive")
        verdicts.append(("The forest-trained PPO takes other viewpoints in the forest (altitude or stand-off)",
                         verdict, "per-episode median altitude above the ground and horizontal distance, forest- minus "
                         f"flat-trained, Welch's t on seed means: altitude {a['diff']:+.1f} m (p={a['p']:.2g}; "
                         f"episodes p={a['episode']['p']:.2g}), distance {r['diff']:+.1f} m (p={r['p']:.2g}; episodes "
                         f"p={r['episode']['p']:.2g})" + (f"; it flies {' and '.join(m for m in moved if m)}"
                                                           if any(moved) else "")))
    lines += ["", "| Beyond the paper | Verdict here | Evidence |", "|---|---|---|"]
    lines += [f"| {c} | {v} | {e} |" for c, v, e in verdicts]
    return "\n".join(lines), frames




NO_DATA = (f"no processed dataset: make one with python -m wildsim.data.ingest <csv> --out {P.PROCESSED}/<name> "
           "(docs/real-tracks.md), or name folders with --data")
METRICS3 = ("total_reward", "distance_reward", "disturbance_penalty")


def transfer_frames(res: Results, budget: P.Budget, ds: str) -> dict:
    """One dataset's evaluations on its test tracks: ``baseline``, (learner, prior) pooled over seeds, (sac,
    fitted), (sac, gps); and ``fit``, the fit cell's data (None if it has not run)."""
    fr = {"baseline": res.pooled([f"transfer/eval/baseline/{ds}"]), "fit": res.data(f"transfer/fit/{ds}")}
    for algo in P.LEARNERS:
        for prior in budget.behaviours:
            fr[algo, prior] = res.pooled([f"transfer/eval/{algo}/{prior}/s{s}/{ds}" for s in budget.seeds])
    for kind in ("fitted", "gps"):
        fr[P.GPS_LEARNER, kind] = res.pooled([f"transfer/eval/{P.GPS_LEARNER}/{kind}/s{s}/{ds}"
                                              for s in budget.transfer_seeds or budget.seeds])
    return fr


def _mean(df: pd.DataFrame | None) -> float:
    return float(df["total_reward"].mean()) if df is not None else float("nan")


def best_priors(fr: dict, budget: P.Budget) -> dict[str, str]:
    """Learner -> its prior with the highest mean total reward on the test tracks (among those evaluated)."""
    out = {}
    for algo in P.LEARNERS:
        have = [p for p in budget.behaviours if fr[algo, p] is not None]
        if have:
            out[algo] = max(have, key=lambda p, a=algo: _mean(fr[a, p]))
    return out


def table6(frames: dict[str, dict], budget: P.Budget) -> str:
    lines = ["| Dataset | Learner | Best prior | " + " | ".join(METRIC_LABELS[m] for m in METRICS3)
             + " | The paper's best prior (total reward) |", "|---|---|---|" + "---|" * (len(METRICS3) + 1)]
    for ds, fr in frames.items():
        best = best_priors(fr, budget)
        for algo in P.LEARNERS:
            if algo not in best:
                lines.append(f"| {ds} | {algo} | missing |" + " |" * (len(METRICS3) + 1))
                continue
            ref = paper_best_prior(PAPER_TRANSFER.get(ds), algo)
            df = fr[algo, best[algo]]
            lines.append(f"| {ds} | {algo} | {best[algo].upper()} | " + " | ".join(cell(df, m) for m in METRICS3)
                         + f" | {f'{ref[0].upper()} ({ref[1]})' if ref else ''} |")
    return "\n".join(lines)


def _rows7(fr: dict, budget: P.Budget) -> list[tuple[str, str, pd.DataFrame | None]]:
    best = (fr["fit"] or {}).get("best", "?").upper()
    rows = [("baseline", "-", fr["baseline"])]
    rows += [(a, p, fr[a, p]) for a in P.LEARNERS for p in budget.behaviours]
    rows += [(P.GPS_LEARNER, f"fitted {best}", fr[P.GPS_LEARNER, "fitted"]),
             (P.GPS_LEARNER, "GPS tracks (train split)", fr[P.GPS_LEARNER, "gps"])]
    return rows


def table7(frames: dict[str, dict], budget: P.Budget) -> str:
    lines = []
    for ds, fr in frames.items():
        paper = PAPER_TRANSFER.get(ds)
        lines += [f"**{ds}** (test-split tracks; Δ: paired difference of total reward against the baseline on the "
                  "same episodes, mean; Wilcoxon p; episodes won)", "",
                  "| Learner | Trained on | " + " | ".join(METRIC_LABELS[m] for m in METRICS3)
                  + " | Δ total reward vs baseline |" + (" Total reward (paper) |" if paper else ""),
                  "|---|---|" + "---|" * (len(METRICS3) + 1 + bool(paper))]
        for algo, prior, df in _rows7(fr, budget):
            vals = [cell(df, m) if df is not None else "missing" for m in METRICS3]
            vs = (fmt_test(paired(fr["baseline"], df)) if algo != "baseline" and df is not None
                  and fr["baseline"] is not None else "")
            key = "baseline" if algo == "baseline" else f"{algo}-{prior}"
            ref = f" {paper['total_reward'].get(key, '')} |" if paper else ""
            lines.append(f"| {algo} | {prior.upper() if prior in budget.behaviours else prior} | "
                         + " | ".join(vals) + f" | {vs} |{ref}")
        lines.append("")
    return "\n".join(lines).rstrip()


def spearman(fit: list[float], learned: list[float]) -> dict:
    """Spearman's rho of fit score (lower is better) against learned transfer reward, scipy's p (t approximation)
    and the exact permutation p (two-sided, every ordering; <= 8 priors): rho < 0 means the better fit gave the
    better policy."""
    n = len(fit)
    if n < 3 or len(set(fit)) < 2 or len(set(learned)) < 2:
        return {"n": n, "rho": float("nan"), "p": float("nan"), "p_exact": float("nan")}
    r = stats.spearmanr(fit, learned)
    rho = float(r.statistic)
    exact = float("nan")
    if n <= 8:
        perms = [stats.spearmanr(fit, q).statistic for q in itertools.permutations(learned)]
        exact = float(np.mean([abs(x) >= abs(rho) - 1e-12 for x in perms]))
    return {"n": n, "rho": rho, "p": float(r.pvalue), "p_exact": exact}


def table8(frames: dict[str, dict], budget: P.Budget) -> tuple[str, dict]:
    """Fit score of each prior beside the mean transfer reward of the learners trained on it, per dataset, and the
    rank correlation."""
    lines, tests = [], {}
    for ds, fr in frames.items():
        paper = PAPER_TRANSFER.get(ds)
        scores = (fr["fit"] or {}).get("scores", {})
        lines += [f"**{ds}** (fit score: the mean of the four scores of `wildsim.data.fit` on the train split, lower "
                  "is better; learned performance: the mean over DQN, PPO and SAC of their mean total reward on the "
                  "test tracks, seeds pooled)", "",
                  "| Prior | Fit score (mean) | Learned performance |"
                  + (" Fit (paper) | Learned (paper) |" if paper else ""), "|---|---|---|" + "---|---|" * bool(paper)]
        fit, learned = [], []
        for p in budget.behaviours:
            f = (scores.get(p) or {}).get("mean")
            runs = [fr[a, p] for a in P.LEARNERS]
            mean = float(np.mean([_mean(d) for d in runs])) if all(d is not None for d in runs) else None
            if f is not None and mean is not None:
                fit.append(float(f))
                learned.append(mean)
            ref = f" {paper['fit_mean'][p]:.3f} | {paper['learned_performance'][p]:.3f} |" if paper else ""
            lines.append(f"| {p.upper()} | {'missing' if f is None else f'{f:.3f}'} | "
                         f"{'missing' if mean is None else f'{mean:.3f}'} |{ref}")
        t = tests[ds] = spearman(fit, learned)
        lines += ["", f"Spearman's rank correlation of fit score and learned performance over {t['n']} priors: "
                  + (f"rho = {t['rho']:+.2f} (scipy p = {t['p']:.2g}; exact permutation p = {t['p_exact']:.2g}); "
                     if np.isfinite(t["rho"]) else "undefined (fewer than 3 priors or no spread); ")
                  + "a negative rho means the better-fitting prior gave the better policy."
                  + (f" With {t['n']} priors the test has little power: the smallest exact two-sided p is "
                     f"2/{math.factorial(t['n'])} = {2 / math.factorial(t['n']):.2g}"
                     + (", so no order of them is significant at 0.05." if 2 / math.factorial(t["n"]) > E.ALPHA
                        else ".") if t["n"] >= 3 else ""), ""]
    return "\n".join(lines).rstrip(), tests


def sac_vs_gps_table(frames: dict[str, dict]) -> tuple[str, dict]:
    a = P.GPS_LEARNER.upper()
    lines = [f"{a} trained on the GPS tracks (train split) minus {a} trained on the fitted prior, paired on the same "
             "test-split episodes (mean; Wilcoxon p; episodes where GPS is higher):", "",
             "| Dataset | " + " | ".join(METRIC_LABELS[m] for m in METRICS3) + " |", "|---|" + "---|" * len(METRICS3)]
    tests = {}
    for ds, fr in frames.items():
        f, g = fr[P.GPS_LEARNER, "fitted"], fr[P.GPS_LEARNER, "gps"]
        if f is None or g is None:
            lines.append(f"| {ds} |" + " missing |" * len(METRICS3))
            continue
        tests[ds] = {m: paired(f, g, m) for m in METRICS3}
        lines.append(f"| {ds} | " + " | ".join(fmt_test(tests[ds][m]) for m in METRICS3) + " |")
    return "\n".join(lines), tests


# ---------------------------------------------------------------------------------------------------
# The report


def cell_times(res: Results, planned: list[str]) -> str:
    """The cells of the budget's plan (``planned``, names) by group (``synthetic/train/sac``, ``transfer/fit``, ...):
    how many are done, their median and total wall-clock (each cell ran on one core), and how many are missing."""
    groups: dict[str, dict] = {}
    for name in planned:
        parts = name.split("/")
        key = "/".join(parts[:3] if parts[1] in ("train", "eval") else parts[:2])
        g = groups.setdefault(key, {"planned": 0, "seconds": []})
        g["planned"] += 1
        if res.has(name):
            g["seconds"].append(json.loads((res.store.folder(name) / "result.json").read_text())["seconds"])
    lines = ["| cells | planned | done | median per cell | CPU-hours done | missing |", "|---|---|---|---|---|---|"]
    for key, g in groups.items():
        sec = g["seconds"]
        m = float(np.median(sec)) if sec else 0.0
        med = "" if not sec else f"{m / 60:.1f} min" if m >= 60 else f"{m:.0f} s"
        lines.append(f"| `{key}` | {g['planned']} | {len(sec)} | {med} | {sum(sec) / 3600:.2f} | "
                     f"{g['planned'] - len(sec)} |")
    done = sum(len(g["seconds"]) for g in groups.values())
    total = sum(sum(g["seconds"]) for g in groups.values()) / 3600
    lines.append(f"| all | {len(planned)} | {done} | | {total:.2f} | {len(planned) - done} |")
    return "\n".join(lines)


Section = tuple[str, str, str]  # (title, path under the report's folder, markdown)


def _table(out: Path, key: str, title: str, text: str) -> Section:
    """Write ``tables/<key>.md``; its report section."""
    files.write_text(out / f"tables/{key}.md", text + "\n")
    return title, f"tables/{key}.md", text


def _synthetic(out: Path, res: Results, b) -> tuple[list[Section], list]:
    text, t2 = table2(res, b)
    sections = [_table(out, "table2", "Table 2: synthetic generalisation", text)]
    text = behaviour_table({f"{a} / {m.upper()}": t2[a, m] for a in ("baseline", *P.LEARNERS)
                            for m in b.behaviours}, b.seeds)
    sections.append(_table(out, "behaviour", "The animals' responses: calm, avoid, flee and the tracked fraction",
                           text))
    return sections, F.findings_synthetic(t2, b)


def _fleets(out: Path, res: Results, b, experiments: tuple[str, ...]) -> tuple[list[Section], list]:
    sections, t3, t4, t5 = [], {}, {}, {}
    if "fleets" in experiments:
        text, t3 = table3(res, b)
        sections.append(_table(out, "table3", "Table 3: D2 drones on one animal", text))
        text, t4 = table4(res, b)
        sections.append(_table(out, "table4", "Table 4: joint scaling", text))
    if "sensing" in experiments:
        text, t5 = table5(res, b)
        sections.append(_table(out, "table5", "Table 5: sensing and team composition (three drones on one animal; "
                                              "one drone of each type)", text))
    return sections, F.findings_fleets(t3, t4, t5, b, experiments)


def _transfer(out: Path, res: Results, b, data: list | None) -> tuple[list[Section], list]:
    frames = {d.name: transfer_frames(res, b, d.name) for d in data or []}
    sections, t8 = [], {}
    if frames:
        sections.append(_table(out, "table6", "Table 6: transfer to real tracks, the best prior per learner",
                               table6(frames, b)))
        sections.append(_table(out, "table7", "Table 7: every learner and prior on the real tracks",
                               table7(frames, b)))
        text, t8 = table8(frames, b)
        sections.append(_table(out, "table8", "Table 8: model fit against transfer", text))
        text, _ = sac_vs_gps_table(frames)
        sections.append(_table(out, "sac_vs_gps", "SAC on GPS tracks against SAC on the fitted prior", text))
    findings = F.findings_transfer(frames, t8, b, NO_DATA)
    if frames:
        text = behaviour_table({f"{ds}: {k if isinstance(k, str) else ' / '.join(k)}": df for ds, fr in
                                frames.items() for k, df in fr.items() if k != "fit" and df is not None}, b.seeds)
        sections.append(_table(out, "behaviour_transfer", "The animals' responses on the real tracks", text))
    return sections, findings


def _copy_figures(res: Results, out: Path) -> list[str]:
    """Every figure cell's PNG (and its data, parquet) into ``out/figures``; their names."""
    figures = []
    for folder in sorted(res.store.root.glob("figures/**/")):
        for png in sorted(folder.glob("*.png")):
            shutil.copyfile(png, out / "figures" / png.name)
            parquet = png.with_suffix(".parquet")
            if parquet.is_file():
                shutil.copyfile(parquet, out / "figures" / parquet.name)
            figures.append(png.name)
    return figures


def _preamble(budget: str, b, experiments: tuple[str, ...], outcome, wall_s: float, command: str,
              data: list | None) -> list[str]:
    """The report's title, command, wall-clock and budget lines."""
    part = " --only " in f" {command} "
    return [f"# The paper's experiments, budget `{budget}`", "",
            ("Last command" if part else "Command") + f": `{command}`. Wall-clock of this sweep: {wall_s / 60:.1f} "
            f"min on this machine; cells run now {len(outcome.done)}, reused {len(outcome.skipped)}, failed "
            f"{len(outcome.failed)}, skipped after a failure {len(outcome.blocked)}."
            + (" It ran only the cells its `--only` names (and what they need): the tables and findings below use "
               "every cell done in this folder so far, whichever command ran it; the cell table at the end gives "
               "each one's own time." if part else ""), "",
            "Budget: " + ", ".join(f"{k.upper()} {v:,} steps" for k, v in b.steps.items())
            + f"; synthetic seeds {list(b.seeds)}, fleet seeds {list(b.fleet_seeds)}; {b.episodes} paired "
            f"evaluation episodes (seeds {P.PAPER_SEED}..{P.PAPER_SEED + b.episodes - 1})"
            + (f"; every cell with {', '.join(b.overrides)}" if b.overrides else "") + "."
            + ("" if "transfer" not in experiments else " Transfer datasets: " + (", ".join(
                f"{d.name} (`{d.folder}`, source SHA-256 {d.source_sha256[:12]}..; fit settings "
                f"{json.dumps(b.fit | d.fit) if b.fit | d.fit else 'the defaults'})" for d in data or [])
                or "none (" + NO_DATA + ")") + "."), ""]


def write(out: Path, budget: str, experiments: tuple[str, ...], outcome, wall_s: float, command: str,
          data: list | None = None, planned: list[str] | None = None) -> Path:
    """Write ``tables/``, ``figures/`` and ``REPORT.md`` under ``out``; returns the report's path. ``planned``: the
    names of every cell of the budget's plan for these experiments (a ``--only`` run's report says what is missing)."""
    b = P.BUDGETS[budget]
    res = Results(out)
    (out / "tables").mkdir(parents=True, exist_ok=True)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    sections, findings = [], []
    if "synthetic" in experiments:
        sections, findings = _synthetic(out, res, b)
    more, fleet_findings = _fleets(out, res, b, experiments)
    sections += more
    findings += fleet_findings
    if "pareto" in experiments:
        findings.append(F.finding_pareto(res.data("figures/pareto")))
        seeds = b.pareto_seeds
        findings.append(F.finding_conditioned(
            {a: res.pooled([f"pareto/eval/ppo/alpha{a}/s{s}" for s in seeds]) for a in b.alphas},
            res.pooled([f"pareto/eval/ppo-conditioned/s{s}" for s in seeds]), b))
    if "transfer" in experiments:
        more, transfer_findings = _transfer(out, res, b, data)
        sections += more
        findings += transfer_findings
    if "landscapes" in experiments:
        text, _ = table_landscapes(res, b)
        sections.append(_table(out, "landscapes", "Beyond the paper: terrain and vegetation (flat, savanna, forest)",
                               text))
    figures = _copy_figures(res, out)
    lines = _preamble(budget, b, experiments, outcome, wall_s, command, data)
    lines += ["## Findings", "", "| The paper's finding | Verdict here | Evidence |", "|---|---|---|"]
    lines += [f"| {claim} | {verdict} | {evidence} |" for claim, verdict, evidence in findings]
    if outcome.failed:
        lines += ["", "## Failed cells", ""] + [f"- `{n}`: {err} (log: `cells/{n}/error.txt`)"
                                                for n, err in outcome.failed.items()]
    for title, path, text in sections:
        lines += ["", f"## {title}", "", f"[`{path}`]({path})", "", text]
    if figures:
        lines += ["", "## Figures", ""] + [f"![{f}](figures/{f})" for f in figures]
    if planned:
        lines += ["", "## Cells: done, missing, time", "",
                  "Every cell of this budget's plan for these experiments, by group; a cell's time is its own "
                  "wall-clock on one worker process (one core), while other cells and work shared the machine.", "",
                  cell_times(res, planned)]
    report = out / "REPORT.md"
    files.write_text(report, "\n".join(lines) + "\n")
    files.write_text(out / "findings.json", json.dumps(
        [{"finding": c, "verdict": v, "evidence": e} for c, v, e in findings], indent=2) + "\n")
    return report
