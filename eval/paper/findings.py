"""The paper's findings, and ours, with a verdict each, decided as ``evidence`` says: training seeds (and, on real
tracks, individuals) as the unit, failed policies named, the episode-level test shown beside.

Each ``findings_*`` function takes the frames its tables were built from and returns rows ``(claim, verdict,
evidence)``; a finding whose cells are missing is "not run", naming what is missing, so every report lists every
finding of its experiments.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from wildsim.eval.paper import evidence as E
from wildsim.eval.paper import plan as P

Finding = tuple[str, str, str]

CLAIMS = {
    "beat": "DQN, PPO and SAC beat the rule-based baseline on every movement model",
    "sac": "SAC is the best and most consistent learner",
    "ppo": "PPO is the most conservative learner (lowest disturbance and lowest distance reward)",
    "calm": "No learned policy triggers avoidance or fleeing",
    "two": "Two D2 drones on one animal do better than one, three worse (MAPPO)",
    "joint": "Joint scaling (N drones on N animals) degrades the reward (MAPPO)",
    "sensing": "Sensing dominates: D3 teams > D2 teams > D1 teams (MAPPO)",
    "synergy": "Mixed teams show no synergy: their reward is not above the mean of their members' homogeneous teams "
               "(MAPPO)",
    "fleet_baseline": "MAPPO beats the fleet baseline on every fleet of D2 and D3 drones (ours)",
    "pareto": "The monitoring-disturbance trade-off has diminishing returns (concave frontier)",
    "conditioned": "One PPO policy conditioned on alpha matches the per-alpha policies: its total reward is within "
                   "0.02 of theirs or above at every alpha of the sweep, for at most twice one's training steps (ours)",
    "transfer": "Policies trained on synthetic priors transfer to real GPS tracks (Tables 6, 7)",
    "fit": "The better-fitting movement prior gives the better policy (Table 8)",
}
TRIGGER = 0.01  # a policy "triggers" avoidance or fleeing when its target spends more than this fraction of steps so


def _missing(names: list[str]) -> Finding:
    return "not run", "missing: " + ", ".join(names)


def _failures(frames: dict[str, pd.DataFrame], bases: dict[str, pd.DataFrame | None]) -> dict[str, str]:
    out = {}
    for name, df in frames.items():
        why = E.failure(df, bases.get(name))
        if why:
            out[name] = why
    return out


def _not_testable(failed: dict[str, str]) -> str:
    return "compared policies failed their task: " + "; ".join(f"{k} {v}" for k, v in failed.items())


# Synthetic (Table 2) ------------------------------------------------------------------------------------------

def findings_synthetic(t2: dict, budget: P.Budget) -> list[Finding]:
    """``t2``: Table 2's frames by (policy, behaviour), None where missing."""
    models = budget.behaviours
    missing = [f"{a}/{b}" for a in ("baseline", *P.LEARNERS) for b in models if t2.get((a, b)) is None]
    if missing:
        return [(CLAIMS[k], *_missing(missing)) for k in ("beat", "sac", "ppo", "calm")]
    out = []
    tests = {(a, b): E.vs_baseline(t2["baseline", b], t2[a, b]) for a in P.LEARNERS for b in models}
    out.append((CLAIMS["beat"], E.decide([(t, +1) for t in tests.values()]),
                "each learner's seeds against the baseline on the same episodes: " + "; ".join(
                    f"{a.upper()}/{b.upper()} {E.fmt(t)}" for (a, b), t in tests.items())))
    frames = {f"{a.upper()}/{b.upper()}": t2[a, b] for a in P.LEARNERS for b in models}
    failed = _failures(frames, {f"{a.upper()}/{b.upper()}": t2["baseline", b] for a in P.LEARNERS for b in models})
    out.append(_sac_best(t2, models, failed))
    out.append(_ppo_conservative(t2, models, failed))
    out.append(finding_calm({f"{a.upper()}/{b.upper()}": t2[a, b] for a in P.LEARNERS for b in models},
                            budget.seeds))
    return out


def _sac_best(t2: dict, models: tuple[str, ...], failed: dict[str, str]) -> Finding:
    if failed:
        return CLAIMS["sac"], "not testable", _not_testable(failed)
    tests, spread, parts = [], {}, []
    for b in models:
        means = {a: float(E.seed_means(t2[a, b]).mean()) for a in P.LEARNERS}
        other = max((a for a in P.LEARNERS if a != "sac"), key=means.get)
        t = E.vs_other(t2[other, b], t2["sac", b])
        tests.append((t, +1))
        spread[b] = {a: float(E.seed_means(t2[a, b]).std(ddof=1)) for a in P.LEARNERS}
        parts.append(f"{b.upper()}: best {max(means, key=means.get).upper()}; SAC - {other.upper()} {E.fmt(t)}; "
                     f"seed-to-seed std " + ", ".join(f"{a.upper()} {s:.3f}" for a, s in spread[b].items()))
    verdict = E.decide(tests)
    consistent = all(min(s, key=s.get) == "sac" for s in spread.values())
    if verdict == "holds" and not consistent:
        verdict = "inconclusive"  # best, but not the most consistent: half the claim (a ranking of 3-seed stds)
    note = ("SAC's seeds also agree best on every model" if consistent else
            "SAC's seeds do not agree best on every model (the lowest seed-to-seed std is another learner's on "
            + ", ".join(b.upper() for b, s in spread.items() if min(s, key=s.get) != "sac") + ")")
    return (CLAIMS["sac"], verdict, "best: Welch's t on seed means against the next best learner, per model; "
            "consistent: the lowest seed-to-seed std of the seed means. " + "; ".join(parts) + f". {note}")


def _ppo_conservative(t2: dict, models: tuple[str, ...], failed: dict[str, str]) -> Finding:
    if failed:
        return CLAIMS["ppo"], "not testable", _not_testable(failed)
    tests, parts = [], []
    for b in models:
        for a in P.LEARNERS:
            if a == "ppo":
                continue
            for m in ("disturbance_penalty", "distance_reward"):
                t = E.vs_other(t2[a, b], t2["ppo", b], m)
                tests.append((t, -1))
                parts.append(f"{b.upper()} {m.replace('_', ' ')} PPO - {a.upper()} {E.fmt(t)}")
    return (CLAIMS["ppo"], E.decide(tests), "PPO's seed means below each other learner's on both metrics, per model "
            "(Welch's t on seed means): " + "; ".join(parts))


def finding_calm(frames: dict[str, pd.DataFrame], seeds: tuple[int, ...]) -> Finding:
    """The paper's claim that no learned policy disturbs its animal into a response: every (policy, training seed)
    keeps its target out of avoid and flee in all but ``TRIGGER`` of its steps (descriptive: a rate per seed, not a
    test). ``seeds``: the training seeds, in the order of the frames' ``run`` column."""
    worst, over = [], []
    for name, df in frames.items():
        for run, g in df.groupby("run"):
            avoid, flee = float(g["avoid"].mean()), float(g["flee"].mean())
            seed = seeds[int(run)] if int(run) < len(seeds) else int(run) + 1
            worst.append((avoid + flee, name, seed, avoid, flee))
            if avoid > TRIGGER or flee > TRIGGER:
                over.append(f"{name} seed {seed}: avoid {avoid:.1%}, flee {flee:.1%}")
    _, name, seed, avoid, flee = max(worst)
    return (CLAIMS["calm"], "does not hold" if over else "holds",
            f"the fraction of steps the target spends avoiding or fleeing, per policy and training seed (threshold "
            f"{TRIGGER:.0%} each): " + ("; ".join(over) if over else f"every one below it (highest: {name} seed "
                                                                     f"{seed}, avoid {avoid:.2%}, flee {flee:.2%})"))


# Fleets (Tables 3-5) ------------------------------------------------------------------------------------------

def _ordered(frames: list[pd.DataFrame], labels: list[str], signs: list[int], bases: list[pd.DataFrame | None]
             ) -> tuple[str, str]:
    failed = _failures(dict(zip(labels, frames, strict=True)), dict(zip(labels, bases, strict=True)))
    if failed:
        return "not testable", _not_testable(failed)
    tests = [E.vs_other(a, b, paired_episodes=False) for a, b in zip(frames, frames[1:], strict=False)]
    evidence = "; ".join(f"{labels[i + 1]} - {labels[i]} {E.fmt(t)}" for i, t in enumerate(tests))
    return E.decide(list(zip(tests, signs, strict=True))), "Welch's t on seed means: " + evidence


def findings_fleets(t3: dict, t4: dict, t5: dict, budget: P.Budget, experiments: tuple[str, ...]) -> list[Finding]:
    """``t3``/``t4``: by fleet size, ``t5``: by team, each ``{"mappo": frame, "baseline": frame}``."""
    out = []
    if "fleets" in experiments:
        out.append(_fleet_claim("two", [t3.get(n) for n in (1, 2, 3)], ["1 drone", "2 drones", "3 drones"],
                                [+1, -1]))
        ns = sorted(t4)
        out.append(_fleet_claim("joint", [t4.get(n) for n in ns], [f"{n}:{n}" for n in ns], [-1] * (len(ns) - 1)))
    if "sensing" in experiments:
        homo = [f"{t},{t},{t}" for t in ("D1", "D2", "D3")]
        out.append(_fleet_claim("sensing", [t5.get(h) for h in homo], homo, [+1, +1]))
        out.append(_synergy(t5, homo))
    fleets = {**{f"{n} D2 on one animal": t3[n] for n in t3}, **{f"{n}:{n} D2": t4[n] for n in t4},
              **{t: fr for t, fr in t5.items() if "D1" not in t.split(",")}}
    if fleets:
        out.append(_beats_fleet_baseline(fleets))
    return out


def _fleet_claim(key: str, groups: list[dict | None], labels: list[str], signs: list[int]) -> Finding:
    missing = [lab for lab, g in zip(labels, groups, strict=True) if g is None or g["mappo"] is None]
    if missing:
        return (CLAIMS[key], *_missing(missing))
    return (CLAIMS[key], *_ordered([g["mappo"] for g in groups], labels, signs, [g["baseline"] for g in groups]))


def _synergy(t5: dict, homo: list[str]) -> Finding:
    mixed = [t for t in t5 if len(set(t.split(","))) > 1 and len(t.split(",")) == 3]
    missing = [t for t in [*homo, *mixed] if t5.get(t) is None or t5[t]["mappo"] is None]
    if missing:
        return (CLAIMS["synergy"], *_missing(missing))
    failed = _failures({t: t5[t]["mappo"] for t in [*homo, *mixed]}, {t: t5[t]["baseline"] for t in [*homo, *mixed]})
    if failed:
        return CLAIMS["synergy"], "not testable", _not_testable(failed)
    tests = {}
    for t in mixed:
        members = [E.seed_means(t5[f"{m},{m},{m}"]["mappo"]).to_numpy() for m in t.split(",")]
        tests[t] = E.contrast([E.seed_means(t5[t]["mappo"]).to_numpy(), *members], [1.0] + [-1.0 / 3] * 3)
    adjusted = E.holm([c["p"] for c in tests.values()])
    n = min(len(E.seed_means(t5[t]["mappo"])) for t in [*homo, *mixed])
    synergy = sum(p < E.ALPHA and c["diff"] > 0 for c, p in zip(tests.values(), adjusted, strict=True))
    verdict = ("does not hold" if synergy else f"inconclusive ({n} seeds)" if n < E.MIN_SEEDS else "holds")
    rows = [f"{t} {c['diff']:+.3f} (95 % CI {c['low']:+.3f}..{c['high']:+.3f}; Holm p={p:.2g})"
            for (t, c), p in zip(tests.items(), adjusted, strict=True)]
    return (CLAIMS["synergy"], verdict, "mixed team minus the mean of its members' homogeneous teams, on seed means "
            f"(Welch t of the contrast, Holm over {len(rows)} teams; holds when no team is significantly above, "
            "which is an absence of evidence at this power): " + ", ".join(rows))


def _beats_fleet_baseline(fleets: dict[str, dict]) -> Finding:
    missing = [k for k, fr in fleets.items() if fr is None or fr["mappo"] is None or fr["baseline"] is None]
    if missing:
        return (CLAIMS["fleet_baseline"], *_missing(missing))
    tests = {k: E.vs_baseline(fr["baseline"], fr["mappo"]) for k, fr in fleets.items()}
    lost = {k: float((fr["mappo"]["reason"] == "lost").mean()) for k, fr in fleets.items()}
    verdict = E.decide([(t, +1) for t in tests.values()])
    if verdict == "holds" and any(v > 0.1 for v in lost.values()):
        verdict = "does not hold"
    return (CLAIMS["fleet_baseline"], verdict,
            "MAPPO's seeds against the fleet baseline on the same episodes (and the episodes that ended on a lost "
            "target, at most 10 %): " + "; ".join(f"{k} {E.fmt(t)}, lost {lost[k]:.0%}" for k, t in tests.items()))


# Pareto ---------------------------------------------------------------------------------------------------------

def finding_pareto(curve: dict | None) -> Finding:
    """``curve``: the Pareto figure's bootstrap of the frontier's curvature (``figures.pareto_curvature``), None when
    the figure has not run."""
    if curve is None:
        return CLAIMS["pareto"], "not run", "missing: figures/pareto"
    if "curvature" not in curve:
        return (CLAIMS["pareto"], "not run", "the Pareto figure's cell predates the frontier's bootstrap: re-run "
                "figures/pareto")
    n = curve["min_seeds"]
    lo, hi = curve["curvature_low"], curve["curvature_high"]
    verdict = ("holds" if hi < 0 else "does not hold" if lo > 0 else "inconclusive")
    if n < E.MIN_SEEDS and verdict != "does not hold":
        verdict = f"inconclusive ({n} seed{'s' if n != 1 else ''} per alpha)"
    return (CLAIMS["pareto"], verdict,
            f"the quadratic fitted to the per-alpha seed means of (disturbance penalty, distance reward), its second "
            f"derivative {curve['curvature']:+.2f} (95 % bootstrap interval over seeds, then episodes, "
            f"{lo:+.2f}..{hi:+.2f}; concave when below zero); {n} seed(s) per alpha; the rule-based baseline is a "
            "reference point, not on the frontier")


MARGIN = 0.02  # the conditioned policy may fall this far below the per-alpha policies' total reward
MAX_STEP_RATIO = 2.0  # and train on at most this many times one per-alpha policy's steps


def finding_conditioned(per_alpha: dict[float, pd.DataFrame | None], conditioned: pd.DataFrame | None,
                        budget: P.Budget) -> Finding:
    """The conditioned policy against the per-alpha policies at every alpha of the sweep, on the same episodes.

    ``per_alpha``: alpha -> the per-alpha evaluations' episodes pooled over seeds (``run`` column), None where
    missing; ``conditioned``: the grid evaluations' episodes pooled over the conditioned runs (``run`` and ``alpha``
    columns). Per alpha, on training seeds (``evidence``): the conditioned seed means minus the per-alpha ones, its
    95 % Welch interval (``evidence.contrast``) and Welch's p (``evidence.vs_other``, the paired episode-level test
    beside it). Non-inferiority at ``MARGIN``: holds when every interval lies above ``-MARGIN`` with
    ``evidence.MIN_SEEDS`` seeds a side; does not hold when one lies below it (or the training took more than
    ``MAX_STEP_RATIO`` times the steps). Also says where the conditioned grid lies against the per-alpha frontier:
    points of one dominated (lower or equal disturbance, higher or equal monitoring) by a point of the other."""
    claim = CLAIMS["conditioned"]
    missing = [f"pareto/eval/ppo/alpha{a}" for a, df in per_alpha.items() if df is None]
    if conditioned is None:
        missing.append("pareto/eval/ppo-conditioned")
    if missing:
        return (claim, *_missing(missing))
    absent = [a for a in per_alpha if not (conditioned["alpha"] == a).any()]
    if absent:
        return claim, "not run", f"the conditioned grid lacks the sweep's alphas {absent}"
    frames = {f"alpha {a:g}": df for a, df in per_alpha.items()} | {"conditioned": conditioned}
    failed = _failures(frames, {})
    if failed:
        return claim, "not testable", _not_testable(failed)
    ratio = P.CONDITIONED_STEPS
    tests, parts = {}, []
    for a, df in sorted(per_alpha.items()):
        mine = conditioned[conditioned["alpha"] == a]
        t = E.vs_other(df, mine)
        c = E.contrast([E.seed_means(mine).to_numpy(), E.seed_means(df).to_numpy()], [1.0, -1.0])
        tests[a] = t | {"low": c["low"], "high": c["high"]}
        ep = t["episode"]
        ci = f"95 % CI {c['low']:+.3f}..{c['high']:+.3f}; " if np.isfinite(c["high"] - c["low"]) else ""
        parts.append(f"{a:g}: {t['diff']:+.3f} ({ci}Welch p={t['p']:.2g}; episodes: p={ep['p']:.2g}, "
                     f"{ep['wins']}/{ep['n']} won)")
    n = min(t["n_seeds"] for t in tests.values())
    below = [a for a, t in tests.items() if t["high"] < -MARGIN]
    if below or ratio > MAX_STEP_RATIO:
        verdict = "does not hold"
    elif n < E.MIN_SEEDS:
        verdict = f"inconclusive ({n} seed{'s' if n != 1 else ''})"
    else:
        verdict = "holds" if all(t["low"] > -MARGIN for t in tests.values()) else "inconclusive"
    where = _frontier_position(per_alpha, conditioned)
    return (claim, verdict,
            f"conditioned minus per-alpha total reward, on seed means, at each alpha of the sweep (the same "
            f"{budget.episodes} episodes; non-inferiority margin {MARGIN}): " + "; ".join(parts)
            + f". {where} Training: {budget.pareto_steps * ratio:,} steps for the conditioned policy, "
            f"{budget.pareto_steps:,} for each of the {len(per_alpha)} per-alpha ones ({ratio:g}x one, "
            f"{ratio / len(per_alpha):.2g}x the sweep).")


def _frontier_position(per_alpha: dict[float, pd.DataFrame], conditioned: pd.DataFrame) -> str:
    """Where the conditioned grid's points lie against the per-alpha points, by (disturbance, monitoring) means."""
    cols = ["disturbance_penalty", "distance_reward"]
    sweep = np.array([df.groupby("run")[cols].mean().mean().to_numpy() for _, df in sorted(per_alpha.items())])
    grid = conditioned.groupby(["alpha", "run"])[cols].mean().groupby("alpha").mean().to_numpy()

    def dominated(p: np.ndarray, by: np.ndarray) -> np.ndarray:
        le, ge = by[None, :, 0] <= p[:, None, 0], by[None, :, 1] >= p[:, None, 1]
        strict = (by[None, :, 0] < p[:, None, 0]) | (by[None, :, 1] > p[:, None, 1])
        return (le & ge & strict).any(axis=1)

    inside, beyond = int(dominated(grid, sweep).sum()), int(dominated(sweep, grid).sum())
    if inside == len(grid):
        place = "inside"
    elif beyond and not inside:
        place = "beyond"
    elif not beyond and not inside:
        place = "on"
    else:
        place = "partly inside, partly beyond"
    return (f"Against the per-alpha frontier the conditioned grid lies {place} it: {inside} of its {len(grid)} points "
            f"are dominated by a per-alpha point, and {beyond} of the {len(sweep)} per-alpha points by one of its "
            "(mean disturbance penalty and monitoring reward).")


# Transfer -----------------------------------------------------------------------------------------------------

def findings_transfer(frames: dict[str, dict], t8: dict, budget: P.Budget, no_data: str) -> list[Finding]:
    if not frames:
        return [(CLAIMS["transfer"], "not run", no_data), (CLAIMS["fit"], "not run", no_data)]
    tests, missing, unlabelled = {}, [], []
    for ds, fr in frames.items():
        for algo in P.LEARNERS:
            runs = [fr[algo, p] for p in budget.behaviours]
            if fr["baseline"] is None or any(d is None for d in runs):
                missing.append(f"{ds}/{algo}")
                continue
            pooled = pd.concat(runs, ignore_index=True)
            if "individual" not in pooled or "individual" not in fr["baseline"]:
                unlabelled.append(f"{ds}/{algo}")
                continue
            tests[ds, algo] = E.by_individual(fr["baseline"], pooled)
    if missing or not tests:
        out = [(CLAIMS["transfer"], *_missing(missing or unlabelled))]
    else:
        undecidable = sorted({(ds, t["n_individuals"]) for (ds, _), t in tests.items() if not t["decidable"]})
        ok = [t["p"] < E.ALPHA and t["diff"] > 0 for t in tests.values()]
        bad = [t["p"] < E.ALPHA and t["diff"] < 0 for t in tests.values()]
        if undecidable:
            verdict = ("cannot be decided (" + ", ".join(f"{ds}: {n} test individuals" for ds, n in undecidable)
                       + ")")
        else:
            verdict = "holds" if all(ok) else "does not hold" if any(bad) else "inconclusive"
        out = [(CLAIMS["transfer"], verdict,
                "the individual as the unit: per held-out individual, the mean paired difference of its episodes "
                "(a learner's priors and seeds averaged) against the baseline; with "
                f"{E.MIN_INDIVIDUALS} or fewer individuals no test over them can reach p < {E.ALPHA}. " + "; ".join(
                    f"{ds} {a.upper()} {t['diff']:+.3f} over {t['n_individuals']} individuals ("
                    + ", ".join(f"{k} {v:+.3f}" for k, v in t["individuals"].items())
                    + f"; episodes: p={t['episode']['p']:.2g}, {t['episode']['wins']}/{t['episode']['n']} won)"
                    for (ds, a), t in tests.items()))]
    out.append(_fit_claim(t8, budget))
    return out


def _fit_claim(t8: dict, budget: P.Budget) -> Finding:
    done = {ds: t for ds, t in t8.items() if np.isfinite(t["rho"])}
    if not done:
        return (CLAIMS["fit"], "inconclusive" if t8 else "not run",
                "fewer than 3 priors with a fit score and transfer results" + (
                    f" (budget {budget.name}: {', '.join(b.upper() for b in budget.behaviours)})" if t8 else ""))
    holds = all(t["rho"] < 0 and t["p_exact"] < E.ALPHA for t in done.values())
    fails = any(t["rho"] > 0 and t["p_exact"] < E.ALPHA for t in done.values())
    return (CLAIMS["fit"], "holds" if holds else "does not hold" if fails else "inconclusive",
            "Spearman's rho of fit score (lower is better) and learned transfer reward over the priors, per dataset "
            "(exact permutation p; with 4 priors the smallest two-sided p is 2/24 = 0.083, so this cannot hold at "
            "0.05): " + ", ".join(f"{ds} rho={t['rho']:+.2f} over {t['n']} priors (p={t['p_exact']:.2g}; scipy "
                                  f"p={t['p']:.2g})" for ds, t in done.items()))
