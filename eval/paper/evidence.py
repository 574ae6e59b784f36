"""The unit of evidence: how a finding of ``eval.paper`` is decided from its cells.

A learned policy's result is a sample of its learner, one per training seed, not one per episode: 100 episodes of
one trained policy say how good that policy is, not how good the learner is. So every comparison of learners is
decided on the training seeds, with the episode-level test shown beside it:

* a learner against the rule-based baseline (deterministic: one policy) on the same episodes: per seed, the mean
  over the episodes of (learner - baseline), paired by episode; then a one-sample Student t-test of those seed
  means against zero (``vs_baseline``);
* one learner against another (or one fleet against another): Welch's t-test on the two sets of seed means
  (``vs_other``); the seeds of two learners are not paired (seed 1 of SAC has nothing to do with seed 1 of PPO);
* beside each, the episode-level test (Wilcoxon on the per-episode reward averaged over
  seeds, paired; Mann-Whitney where the episodes differ), as what it is: a test of the seeds' pooled policies.

A verdict (``decide``): "holds" when every seed-level test a finding needs is significant (p < ``ALPHA``) in its
direction, with at least ``MIN_SEEDS`` seeds on each side; "does not hold" when one is significant against it;
"inconclusive (n seeds)" with fewer seeds; "inconclusive" otherwise; "not testable" when a finding compares
policies and one of them failed its task (``failure``: it lost its target in more than half its episodes, or it
scored below the rule-based baseline on the same episodes by more than ``FAIL_MARGIN``), since a comparison of
failed policies says nothing about the claim; "not run" when a cell is missing.

Real tracks: the unit is the individual animal (``by_individual``): episodes of one individual are not independent
of each other. With ``MIN_INDIVIDUALS`` or fewer test individuals no test over individuals can reach significance,
and the verdict says so.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats

ALPHA = 0.05
MIN_SEEDS = 3  # a seed-level verdict needs at least this many training seeds on each side
FAIL_MARGIN = 0.05  # total reward below the baseline's on the same episodes by more than this: the policy failed
LOST_FRACTION = 0.5  # episodes ended by a lost target above this fraction: the policy failed
MIN_INDIVIDUALS = 3  # with this many test individuals or fewer, a test over individuals cannot decide


def seed_means(df: pd.DataFrame, metric: str = "total_reward") -> pd.Series:
    """The metric's mean over episodes for each training seed (the ``run`` column of ``Results.pooled``)."""
    return df.groupby("run")[metric].mean()


def _t_one_sample(x: np.ndarray) -> tuple[float, float, float]:
    """Mean, two-sided p and 95 % half-width of a one-sample t-test against 0 (p = 1 below two values)."""
    n = len(x)
    if n < 2:
        return float(np.mean(x)) if n else math.nan, 1.0, math.inf
    m, s = float(np.mean(x)), float(np.std(x, ddof=1))
    if s == 0.0:
        return m, (1.0 if m == 0.0 else 0.0), 0.0
    t = m / (s / math.sqrt(n))
    return m, float(2.0 * stats.t.sf(abs(t), n - 1)), float(stats.t.ppf(0.975, n - 1) * s / math.sqrt(n))


def _episode_paired(a: pd.DataFrame, b: pd.DataFrame, metric: str) -> dict:
    """b - a per episode seed (each averaged over its runs): mean, Wilcoxon p, episodes won by b."""
    x, y = a.groupby("seed")[metric].mean(), b.groupby("seed")[metric].mean()
    d = (y - x.reindex(y.index)).dropna()
    p = float(stats.wilcoxon(d).pvalue) if len(d) > 1 and (d != 0).any() else 1.0
    return {"diff": float(d.mean()), "p": p, "wins": int((d > 0).sum()), "n": int(len(d))}


def vs_baseline(base: pd.DataFrame, learner: pd.DataFrame, metric: str = "total_reward") -> dict:
    """A learner (several seeds) against the baseline on the same episodes: ``diff`` (mean of the seed means of
    the paired differences), ``p`` (one-sample t over seeds), ``low``/``high`` (95 % interval), ``n_seeds``,
    ``seeds`` (each seed's mean difference), and ``episode`` (the episode-level paired test)."""
    ref = base.groupby("seed")[metric].mean()
    per_seed = []
    for _, g in learner.groupby("run"):
        d = (g.set_index("seed")[metric] - ref.reindex(g["seed"]).to_numpy()).dropna()
        per_seed.append(float(d.mean()))
    m, p, half = _t_one_sample(np.asarray(per_seed))
    return {"diff": m, "p": p, "low": m - half, "high": m + half, "n_seeds": len(per_seed), "seeds": per_seed,
            "episode": _episode_paired(base, learner, metric)}


def vs_other(a: pd.DataFrame, b: pd.DataFrame, metric: str = "total_reward", paired_episodes: bool = True) -> dict:
    """b against a, both several seeds: ``diff`` (difference of the means of seed means), Welch's ``p`` on the seed
    means, ``n_seeds`` (of the smaller side), and ``episode``: the episode-level test (paired Wilcoxon when both saw
    the same episodes, else Mann-Whitney)."""
    x, y = seed_means(a, metric).to_numpy(), seed_means(b, metric).to_numpy()
    diff = float(y.mean() - x.mean())
    if len(x) >= 2 and len(y) >= 2 and (x.std(ddof=1) > 0 or y.std(ddof=1) > 0):
        p = float(stats.ttest_ind(y, x, equal_var=False).pvalue)
    else:
        p = 1.0 if len(x) < 2 or len(y) < 2 or diff == 0.0 else 0.0
    if paired_episodes:
        ep = _episode_paired(a, b, metric)
    else:
        u = stats.mannwhitneyu(b[metric], a[metric]) if len(a) > 1 and len(b) > 1 else None
        ep = {"diff": float(b[metric].mean() - a[metric].mean()), "p": float(u.pvalue) if u else 1.0,
              "n": (int(len(a)), int(len(b)))}
    return {"diff": diff, "p": p, "n_seeds": int(min(len(x), len(y))), "seeds": (x.tolist(), y.tolist()),
            "episode": ep}


def failure(df: pd.DataFrame, base: pd.DataFrame | None = None) -> str | None:
    """Why a policy failed its task, or None: it lost its target in more than ``LOST_FRACTION`` of its episodes, or
    its mean total reward is below the rule-based baseline's on the same episodes by more than ``FAIL_MARGIN``."""
    lost = float((df["reason"] == "lost").mean()) if "reason" in df else 0.0
    if lost > LOST_FRACTION:
        return f"lost its target in {lost:.0%} of its episodes"
    if base is not None:
        gap = float(base["total_reward"].mean() - df["total_reward"].mean())
        if gap > FAIL_MARGIN:
            return f"{gap:.3f} below the rule-based baseline"
    return None


def decide(tests: list[tuple[dict, int]], failed: dict[str, str] | None = None) -> str:
    """The verdict of a finding that needs every test in ``tests`` (each with the direction it claims: +1 its
    ``diff`` above zero, -1 below); ``failed``: compared policies that failed their task, by name."""
    if failed:
        return "not testable"
    if not tests:
        return "not run"
    n = min(t["n_seeds"] for t, _ in tests)
    against = any(t["p"] < ALPHA and np.sign(t["diff"]) == -s for t, s in tests)
    if n < MIN_SEEDS:
        return "does not hold" if against else f"inconclusive ({n} seed{'s' if n != 1 else ''})"
    if against:
        return "does not hold"
    if all(t["p"] < ALPHA and np.sign(t["diff"]) == s for t, s in tests):
        return "holds"
    return "inconclusive"


def fmt(t: dict) -> str:
    """A seed-level test and the episode-level one beside it, for the evidence column."""
    ci = f"; 95 % CI {t['low']:+.3f}..{t['high']:+.3f}" if "low" in t and math.isfinite(t["high"] - t["low"]) else ""
    ep = t["episode"]
    wins = f", {ep['wins']}/{ep['n']} won" if "wins" in ep else ""
    return (f"{t['diff']:+.3f} over {t['n_seeds']} seed{'s' if t['n_seeds'] != 1 else ''} (seed-level p="
            f"{t['p']:.2g}{ci}; episodes: p={ep['p']:.2g}{wins})")


def by_individual(base: pd.DataFrame, learner: pd.DataFrame, metric: str = "total_reward") -> dict:
    """A policy against the baseline on replayed tracks with the individual as the unit: per individual, the mean
    of its episodes' paired differences (the learner's seeds averaged); a one-sample t-test over individuals,
    ``decidable`` only with more than ``MIN_INDIVIDUALS`` of them."""
    ref = base.groupby("seed")[metric].mean()
    ep = learner.groupby(["seed", "individual"])[metric].mean().reset_index()
    ep["d"] = ep[metric].to_numpy() - ref.reindex(ep["seed"]).to_numpy()
    per = ep.groupby("individual")["d"].mean()
    m, p, half = _t_one_sample(per.to_numpy())
    return {"diff": m, "p": p, "n_individuals": int(len(per)), "individuals": per.round(4).to_dict(),
            "decidable": len(per) > MIN_INDIVIDUALS, "episode": _episode_paired(base, learner, metric)}


def contrast(groups: list, weights: list[float], level: float = 0.95) -> dict:
    """The linear contrast sum_i w_i mean(group_i) of independent samples: its value, Welch's t-test of it against
    zero (standard error sqrt(sum w_i^2 s_i^2 / n_i), Welch-Satterthwaite degrees of freedom), two-sided p and the
    ``level`` confidence interval. Groups of fewer than two values give p = 1 and an unbounded interval."""
    xs = [np.asarray(g, float) for g in groups]
    diff = float(sum(w * x.mean() for w, x in zip(weights, xs, strict=True)))
    if any(len(x) < 2 for x in xs):
        return {"diff": diff, "p": 1.0, "low": -math.inf, "high": math.inf, "df": math.nan}
    v = [w * w * x.var(ddof=1) / len(x) for w, x in zip(weights, xs, strict=True)]
    se = math.sqrt(sum(v))
    if se == 0.0:
        return {"diff": diff, "p": 1.0 if diff == 0.0 else 0.0, "low": diff, "high": diff, "df": math.inf}
    df = sum(v) ** 2 / sum(vi * vi / (len(x) - 1) for vi, x in zip(v, xs, strict=True))
    p = float(2.0 * stats.t.sf(abs(diff) / se, df))
    half = float(stats.t.ppf(0.5 + level / 2.0, df)) * se
    return {"diff": diff, "p": p, "low": diff - half, "high": diff + half, "df": float(df)}


def holm(p: list[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the order given."""
    order = np.argsort(p, kind="stable")
    out, running = np.empty(len(p)), 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(p) - rank) * p[i]))
        out[i] = running
    return [float(x) for x in out]


def seed_bootstrap(frames: list[pd.DataFrame], metrics: tuple[str, ...], resamples: int = 2000,
                   seed: int = 7) -> dict[str, tuple[float, float, float]]:
    """Each metric's mean over training seeds (each seed's mean over its episodes, ``frames`` one per seed) with a
    95 % hierarchical bootstrap interval: seeds drawn with replacement, then each drawn seed's episodes (one seed:
    the episodes alone). Returns metric -> (mean, low, high)."""
    rng = np.random.default_rng(seed)
    arrays = [f[list(metrics)].to_numpy(float) for f in frames]
    centre = np.mean([x.mean(0) for x in arrays], axis=0)
    draws = np.empty((resamples, len(metrics)))
    for r in range(resamples):
        picked = [arrays[k] for k in rng.integers(len(arrays), size=len(arrays))]
        draws[r] = np.mean([x[rng.integers(len(x), size=len(x))].mean(0) for x in picked], axis=0)
    lo, hi = np.quantile(draws, [0.025, 0.975], axis=0)
    return {m: (float(centre[i]), float(lo[i]), float(hi[i])) for i, m in enumerate(metrics)}
