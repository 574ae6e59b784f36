"""How findings are decided (``eval.paper.evidence``, ``eval.paper.findings``): training seeds as the unit, failed
policies named, the frontier's shape with a bootstrap interval, individuals as the unit on real tracks, and replayed
test episodes drawn without replacement. The data are made here by hand (offsets, curves, lost episodes), not by
the code under test; the expected values are worked out in the comments."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from wildsim.eval.paper import evidence as E
from wildsim.eval.paper import findings as F
from wildsim.eval.paper.figures import frontier_curvature


def _episodes(rewards, run: int = 0, reason: str = "time_limit", **cols) -> pd.DataFrame:
    n = len(rewards)
    return pd.DataFrame({"seed": np.arange(42, 42 + n), "total_reward": np.asarray(rewards, float), "run": run,
                         "reason": reason, **cols})


def _learner(base: np.ndarray, offsets, noise: float = 0.0, rng=None) -> pd.DataFrame:
    rng = rng or np.random.default_rng(0)
    return pd.concat([_episodes(base + d + noise * rng.standard_normal(len(base)), run=i)
                      for i, d in enumerate(offsets)], ignore_index=True)


def test_a_learner_against_the_baseline_is_tested_over_its_seed_means():
    base = np.linspace(0.7, 0.8, 100)
    t = E.vs_baseline(_episodes(base), _learner(base, [0.10, 0.12, 0.08]))
    # Per seed the mean paired difference is its offset: (0.10, 0.12, 0.08), mean 0.10, sd 0.02;
    # t = 0.10 / (0.02 / sqrt 3) = 8.660, two-sided p with 2 df.
    assert t["seeds"] == pytest.approx([0.10, 0.12, 0.08]) and t["diff"] == pytest.approx(0.10)
    assert t["p"] == pytest.approx(2 * stats.t.sf(0.10 / (0.02 / math.sqrt(3)), 2))
    half = stats.t.ppf(0.975, 2) * 0.02 / math.sqrt(3)
    assert (t["low"], t["high"]) == pytest.approx((0.10 - half, 0.10 + half))
    # The episode-level test sees 100 wins out of 100, p tiny: what the reports gave before, shown beside.
    assert t["episode"]["wins"] == 100 and t["episode"]["p"] < 1e-15
    # Seeds that disagree: one far below. Episodes still all won, the seed-level test is not significant.
    t = E.vs_baseline(_episodes(base), _learner(base, [0.20, 0.01, 0.005]))
    assert t["p"] > 0.05 and t["episode"]["wins"] == 100
    assert E.decide([(t, +1)]) == "inconclusive"


def test_two_learners_are_compared_by_welch_on_seed_means():
    base = np.full(50, 0.8)
    a, b = _learner(base, [0.00, 0.01, 0.02]), _learner(base, [0.05, 0.08, 0.06])
    t = E.vs_other(a, b)
    # seed means a: 0.80, 0.81, 0.82; b: 0.85, 0.88, 0.86
    want = stats.ttest_ind([0.85, 0.88, 0.86], [0.80, 0.81, 0.82], equal_var=False).pvalue
    assert t["diff"] == pytest.approx(0.8633333 - 0.81) and t["p"] == pytest.approx(want) and t["n_seeds"] == 3


def test_verdicts_need_three_seeds_and_name_failed_policies():
    ok = {"diff": 0.1, "p": 0.001, "n_seeds": 3}
    assert E.decide([(ok, +1)]) == "holds"
    assert E.decide([(ok, -1)]) == "does not hold"
    assert E.decide([(ok | {"n_seeds": 2}, +1)]) == "inconclusive (2 seeds)"
    assert E.decide([(ok | {"n_seeds": 1}, -1)]) == "does not hold"  # a significant contrary result stands
    assert E.decide([(ok, +1)], failed={"D1,D1,D1": "lost its target"}) == "not testable"
    assert E.decide([]) == "not run"
    base = _episodes(np.full(10, 0.5))
    assert E.failure(_episodes(np.full(10, 0.9), reason="lost")) == "lost its target in 100% of its episodes"
    half = pd.concat([_episodes(np.full(5, 0.9), reason="lost"), _episodes(np.full(5, 0.9))])
    assert E.failure(half) is None  # exactly half: not more than half
    assert E.failure(_episodes(np.full(10, 0.44)), base) == "0.060 below the rule-based baseline"
    assert E.failure(_episodes(np.full(10, 0.46)), base) is None


def test_a_comparison_of_teams_that_lost_their_targets_is_not_testable():
    base = np.full(20, 0.2)
    lost = pd.concat([_episodes(np.full(20, -0.5), run=r, reason="lost") for r in range(3)])
    good = _learner(base, [0.5, 0.52, 0.51])
    fr = {"mappo": lost, "baseline": _episodes(base)}
    claim, verdict, evidence = F._fleet_claim("sensing", [fr, {"mappo": good, "baseline": _episodes(base)},
                                                          {"mappo": good, "baseline": _episodes(base)}],
                                              ["D1,D1,D1", "D2,D2,D2", "D3,D3,D3"], [+1, +1])
    assert verdict == "not testable" and "D1,D1,D1 lost its target in 100%" in evidence
    claim, verdict, evidence = F._fleet_claim("sensing", [None, fr, fr], ["D1,D1,D1", "D2,D2,D2", "D3,D3,D3"],
                                              [+1, +1])
    assert verdict == "not run" and evidence == "missing: D1,D1,D1"


def test_no_policy_triggers_a_response_is_decided_per_seed():
    calm = _episodes(np.full(10, 0.9), avoid=0.002, flee=0.0)
    flees = _episodes(np.full(10, 0.9), run=2, avoid=0.1, flee=0.52)
    _, verdict, evidence = F.finding_calm({"PPO/CRW": calm}, (1, 2, 3))
    assert verdict == "holds" and "highest: PPO/CRW seed 1, avoid 0.20%" in evidence
    _, verdict, evidence = F.finding_calm({"PPO/POI": pd.concat([calm, flees])}, (1, 2, 3))
    assert verdict == "does not hold" and "PPO/POI seed 3: avoid 10.0%, flee 52.0%" in evidence


def test_transfer_with_few_individuals_cannot_be_decided():
    base = _episodes(np.full(6, 0.5), individual=list("AABBCC"))
    learner = _episodes(np.array([0.6, 0.6, 0.55, 0.55, 0.7, 0.7]), individual=list("AABBCC"))
    t = E.by_individual(base, learner)
    # per individual: A +0.10, B +0.05, C +0.20; three individuals: not decidable at 0.05 by a test over them.
    assert t["individuals"] == pytest.approx({"A": 0.10, "B": 0.05, "C": 0.20}) and t["n_individuals"] == 3
    assert not t["decidable"] and t["diff"] == pytest.approx(0.35 / 3)


def test_the_frontiers_curvature_and_its_bootstrap_interval():
    rng = np.random.default_rng(11)

    def alpha_points(f, xs, seeds=3, n=60):
        out = {}
        for a, x in zip((0.25, 0.4, 0.55, 0.7, 0.85), xs, strict=True):
            out[a] = [pd.DataFrame({"disturbance_penalty": x + 0.002 * rng.standard_normal(n),
                                    "distance_reward": f(x) + 0.004 * rng.standard_normal(n)}) for _ in range(seeds)]
        return out

    xs = np.array([0.10, 0.15, 0.20, 0.25, 0.30])
    concave = frontier_curvature(alpha_points(lambda x: 0.6 - 4.0 * (x - 0.35) ** 2, xs), resamples=300)
    assert concave["curvature"] == pytest.approx(-8.0, abs=1.0)  # y'' = -8
    assert concave["curvature_high"] < 0 and concave["min_seeds"] == 3
    convex = frontier_curvature(alpha_points(lambda x: 0.2 + 3.0 * (x - 0.05) ** 2, xs), resamples=300)
    assert convex["curvature"] == pytest.approx(6.0, abs=1.0) and convex["curvature_low"] > 0
    line = frontier_curvature(alpha_points(lambda x: 0.2 + x, xs), resamples=300)
    assert line["curvature_low"] < 0 < line["curvature_high"]
    assert F.finding_pareto(concave)[1] == "holds" and F.finding_pareto(convex)[1] == "does not hold"
    assert F.finding_pareto(line)[1] == "inconclusive"
    one = frontier_curvature(alpha_points(lambda x: 0.6 - 4.0 * (x - 0.35) ** 2, xs, seeds=1), resamples=200)
    assert F.finding_pareto(one)[1] == "inconclusive (1 seed per alpha)"


def test_replayed_test_episodes_are_drawn_without_replacement_and_labelled(tracks_folder):
    from wildsim.config import resolve
    from wildsim.data.replay import load_bank
    from wildsim.sim.evaluation import run_episodes

    bank = load_bank(str(tracks_folder), "test")
    n = len(bank)
    cfg = resolve("paper-single", behaviour="replay", **{"replay.data": str(tracks_folder), "replay.split": "test",
                                                         "replay.draw": "by_seed", "world.max_steps": 8})
    df = run_episodes(cfg, lambda obs: np.zeros(obs.shape[:-1] + (5,)), n, first_seed=42)
    assert sorted(df.replay_episode) == sorted(bank.episodes)  # each test episode once
    assert set(df.individual) == set(bank.individuals)
    again = run_episodes(cfg, lambda obs: np.zeros(obs.shape[:-1] + (5,)), n, first_seed=42, batch=3)
    assert again.replay_episode.tolist() == df.replay_episode.tolist()  # a property of the seed, not the batch
    randomly = run_episodes(cfg.__class__(**{**cfg.__dict__, "replay": cfg.replay.__class__(
        **{**cfg.replay.__dict__, "draw": "random"})}), lambda obs: np.zeros(obs.shape[:-1] + (5,)), 40)
    assert randomly.replay_episode.nunique() < 40  # with replacement: repeats
