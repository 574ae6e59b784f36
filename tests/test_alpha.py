"""``reward.alpha`` drawn per episode (issue 29): the config's forms and errors, the draw (from the episode's own
generator, last, so a fixed alpha's episodes are untouched), the observation and the episode record carrying it,
the reward scored at each episode's alpha, snapshots, PPO (and SAC) runs conditioned on it evaluated at a fixed
alpha and over a grid, the pareto experiment's conditioned cells and finding, eval.choose_alpha, and docs/alpha.md."""

from __future__ import annotations

import json

import numpy as np
import pytest

from wildsim.config import AlphaDraw, ConfigError, alpha_draw, parse_overrides, resolve
from wildsim.sim.simulator import Simulator
from wildsim.task import reward

SHORT = {"world.max_steps": 24}


# ---------------------------------------------------------------------------------------------------
# The config


@pytest.mark.parametrize("item, expected", [
    ("reward.alpha=0.4", AlphaDraw("fixed", (0.4,))),
    ("reward.alpha=uniform:0.2,0.9", AlphaDraw("uniform", (0.2, 0.9))),
    ("reward.alpha=0.2,0.4,0.6", AlphaDraw("choice", (0.2, 0.4, 0.6))),
    ("reward.alpha=choice:0.3, 0.7", AlphaDraw("choice", (0.3, 0.7))),
    ("reward.alpha=[0.25, 0.75]", AlphaDraw("choice", (0.25, 0.75))),
])
def test_alpha_accepts_a_number_or_a_distribution(item, expected):
    cfg = resolve("paper-single", **parse_overrides([item]))
    assert cfg.reward.alpha_draw == expected
    assert cfg.reward.alpha_draw.fixed == (expected.kind == "fixed")


@pytest.mark.parametrize("value, message", [
    ("unifrom:0.2,0.9", r"reward\.alpha: unknown distribution 'unifrom'.*expected a number in \[0, 1\], uniform:LO,HI"),
    ("uniform:0.9,0.2", r"reward\.alpha: uniform needs two bounds LO,HI with LO < HI"),
    ("uniform:0.2", r"reward\.alpha: uniform needs two bounds"),
    ("uniform:0,0.5", r"reward\.alpha: every value of a distribution must be in \(0, 1\)"),
    ("0.3,1.0", r"reward\.alpha: every value of a distribution must be in \(0, 1\)"),
    ("0.2,x", r"reward\.alpha: '0\.2,x' is not a number in \[0, 1\]"),
    ("0.3,", r"reward\.alpha: '0\.3,' is not a number"),
    ("fast", r"reward\.alpha: 'fast' is not a number"),
    ("[0.4]", r"reward\.alpha: a list needs at least two values"),
    ("[0.2, true]", r"reward\.alpha\[1\]: expected a number, got True"),
    ("1.5", r"reward\.alpha: must be in \[0, 1\], got 1\.5"),
    ("nan", r"reward\.alpha: must be finite"),
])
def test_a_bad_alpha_is_a_clear_error(value, message):
    with pytest.raises(ConfigError, match=message):
        resolve("paper-single", **parse_overrides([f"reward.alpha={value}"]))


def test_the_fixed_value_stays_the_default():
    cfg = resolve("paper-single")
    assert cfg.reward.alpha == 0.55 and cfg.reward.alpha_draw == AlphaDraw("fixed", (0.55,))
    assert alpha_draw(0.0).fixed and alpha_draw(1.0).fixed  # a fixed alpha may sit on the bounds, as before


# ---------------------------------------------------------------------------------------------------
# The draw, the observation and the record


def test_draw_alpha_uses_one_number_of_each_generator():
    gens = [np.random.default_rng(s) for s in (0, 1)]
    expected = [np.random.default_rng(s).uniform(0.2, 0.9) for s in (0, 1)]
    np.testing.assert_array_equal(reward.draw_alpha(AlphaDraw("uniform", (0.2, 0.9)), gens), expected)
    picks = reward.draw_alpha(AlphaDraw("choice", (0.3, 0.7)), [np.random.default_rng(s) for s in range(40)])
    assert set(picks) == {0.3, 0.7}
    fixed = [np.random.default_rng(0)]
    np.testing.assert_array_equal(reward.draw_alpha(AlphaDraw("fixed", (0.4,)), fixed), [0.4])
    assert fixed[0].bit_generator.state == np.random.default_rng(0).bit_generator.state  # nothing drawn


def test_normaliser_of_an_array_of_alphas_is_each_alphas():
    alphas = np.array([0.25, 0.55, 0.85])
    got = reward.normaliser(np.array([[120.0, 200.0]]), alphas[:, None])  # (3, 2)
    for i, a in enumerate(alphas):
        np.testing.assert_array_equal(got[i], reward.normaliser(np.array([120.0, 200.0]), float(a)))


def _rollout(sim, steps, seed=3):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        obs, rew, term, trunc, info = sim.step(rng.uniform(-1.0, 1.0, (sim.n_envs, sim.n_drones, 5)))
        out.append((obs.copy(), rew.copy(), info))
    return out


def test_a_drawn_alpha_is_in_the_observation_and_the_record_and_differs_by_episode():
    sim = Simulator(resolve("paper-single", **{"reward.alpha": "uniform:0.2,0.9"} | SHORT), n_envs=6, seed=42)
    first = sim.alpha.copy()
    assert ((first >= 0.2) & (first <= 0.9)).all() and len(set(first)) == 6
    np.testing.assert_array_equal(sim.obs[:, 0, sim.layout.index("alpha")], first.astype(np.float32))
    steps = _rollout(sim, 24)
    info = steps[-1][2]  # every env truncates at step 24 (random actions rarely lose the target that fast)
    ids = info["episode_ids"]
    np.testing.assert_array_equal(info["episode"]["alpha"], first[ids])  # the finished episode's own alpha
    assert not np.isin(sim.alpha[ids], first).any()  # the next episodes drew again
    np.testing.assert_array_equal(steps[-1][0][:, 0, sim.layout.index("alpha")], sim.alpha.astype(np.float32))
    # a fixed alpha adds nothing to the record
    fixed = Simulator(resolve("paper-single", **SHORT), n_envs=2, seed=42)
    assert "alpha" not in _rollout(fixed, 24)[-1][2]["episode"]


def test_drawn_alphas_are_deterministic_and_batched_equals_unbatched():
    cfg = resolve("paper-single", **{"reward.alpha": "0.3,0.5,0.7"} | SHORT)
    a, b = Simulator(cfg, n_envs=4, seed=11), Simulator(cfg, n_envs=4, seed=11)
    np.testing.assert_array_equal(a.alpha, b.alpha)
    alone = [Simulator(cfg, n_envs=1, seed=11 + e).alpha[0] for e in range(4)]
    np.testing.assert_array_equal(a.alpha, alone)
    for (oa, ra, _), (ob, rb, _) in zip(_rollout(a, 30), _rollout(b, 30), strict=True):
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)


def test_an_episode_with_a_drawn_alpha_is_scored_as_that_alpha_fixed():
    # The draw comes last in a reset, so each env's first episode starts where a fixed alpha's starts; with the same
    # actions it is the same episode, scored at its own alpha: rewards and observations equal those of a simulator
    # with that alpha fixed (its observation's alpha feature aside, which the fixed one holds too).
    drawn = Simulator(resolve("paper-single", **{"reward.alpha": "uniform:0.2,0.9"} | SHORT), n_envs=3, seed=5)
    alphas, start = drawn.alpha.copy(), drawn.drones.pos.copy()
    runs = _rollout(drawn, 23)
    for e, a in enumerate(alphas):
        fixed = Simulator(resolve("paper-single", **{"reward.alpha": float(a)} | SHORT), n_envs=1, seed=5 + e)
        np.testing.assert_array_equal(fixed.drones.pos[0], start[e])
        rng = np.random.default_rng(3)
        for obs, rew, _ in runs:
            act = rng.uniform(-1.0, 1.0, (3, 1, 5))[e:e + 1]
            fo, fr, _, _, _ = fixed.step(act)
            np.testing.assert_array_equal(fo[0], obs[e])
            np.testing.assert_array_equal(fr[0], rew[e])
    # and the trade term at those alphas differs from the paper's 0.55 (the alpha is used, not just reported)
    paper = Simulator(resolve("paper-single", **SHORT), n_envs=3, seed=5)
    assert not np.array_equal([r for _, r, _ in _rollout(paper, 23)], [r for _, r, _ in runs])


def test_a_snapshot_carries_the_drawn_alphas():
    cfg = resolve("paper-single", **{"reward.alpha": "uniform:0.2,0.9"} | SHORT)
    a = Simulator(cfg, n_envs=3, seed=8)
    _rollout(a, 10)
    state = a.get_state()
    b = Simulator(cfg, n_envs=3, seed=99)
    b.set_state(state)
    np.testing.assert_array_equal(b.alpha, a.alpha)
    np.testing.assert_array_equal(b.s_r, a.s_r)
    for (oa, ra, _), (ob, rb, _) in zip(_rollout(a, 30, seed=4), _rollout(b, 30, seed=4), strict=True):
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)
    # a snapshot from before drawn alphas (no alpha, no s_r) restores into a fixed-alpha simulator
    fixed = Simulator(resolve("paper-single", **SHORT), n_envs=3, seed=8)
    old = {k: v for k, v in fixed.get_state().items() if k not in ("alpha", "s_r")}
    fixed.set_state(old)
    assert (fixed.alpha == 0.55).all()


def test_the_resolved_config_round_trips_through_json():
    from wildsim.config import override, to_dict

    cfg = resolve("paper-single", **{"reward.alpha": (0.25, 0.75)})
    back = override(resolve("paper-single"), {"reward": json.loads(json.dumps(to_dict(cfg)))["reward"]})
    assert back.reward.alpha_draw == cfg.reward.alpha_draw


# ---------------------------------------------------------------------------------------------------
# A conditioned PPO run: the learner needs nothing special; evaluated at a fixed alpha from the command line


@pytest.fixture(scope="module")
def conditioned_run(tmp_path_factory):
    from wildsim.train import ppo

    out = tmp_path_factory.mktemp("conditioned") / "run"
    ppo.main(["--total-steps", "512", "--num-envs", "16", "--steps-per-env", "16", "--minibatch", "64",
              "--eval-every", "256", "--eval-episodes", "2", "--threads", "1", "--out", str(out), "--no-progress",
              "--set", "reward.alpha=uniform:0.2,0.9", "world.max_steps=16"])
    return out


def test_ppo_trains_on_drawn_alphas_and_evaluates_at_a_fixed_one(conditioned_run, tmp_path):
    from wildsim.eval import evaluate

    saved = json.loads((conditioned_run / "config.json").read_text())
    assert "reward.alpha=uniform:0.2,0.9" in saved["args"]["set"]
    evaluate.main(["--policy", str(conditioned_run), "--set", "reward.alpha=0.4", "--episodes", "3",
                   "--out", str(tmp_path / "fixed")])
    env = json.loads((tmp_path / "fixed/config.json").read_text())["crw"]
    assert env["reward"]["alpha"] == 0.4 and env["world"]["max_steps"] == 16  # the run's own overrides, alpha given
    import pandas as pd

    fixed = pd.read_parquet(tmp_path / "fixed/episodes.parquet")
    assert len(fixed) == 3 and "alpha" not in fixed  # a fixed alpha is the config's, not a per-episode column
    evaluate.main(["--policy", str(conditioned_run), "--episodes", "3", "--out", str(tmp_path / "drawn")])
    drawn = pd.read_parquet(tmp_path / "drawn/episodes.parquet")
    assert drawn["alpha"].between(0.2, 0.9).all() and drawn["alpha"].nunique() == 3  # the run's draw, reported
    # its frontier: the same episodes at each alpha, the folder eval.choose_alpha reads
    from wildsim.eval import choose_alpha

    evaluate.main(["--policy", str(conditioned_run), "--alphas", "0.3", "0.6", "--episodes", "2",
                   "--out", str(tmp_path / "grid")])
    grid = pd.read_parquet(tmp_path / "grid/episodes.parquet")
    assert list(grid["alpha"]) == [0.3, 0.3, 0.6, 0.6] and list(grid["seed"]) == [42, 43, 42, 43]
    summary = json.loads((tmp_path / "grid/summary.json").read_text())
    assert {"crw, alpha 0.3", "crw, alpha 0.6"} <= set(summary)
    choose_alpha.main(["--frontier", str(tmp_path / "grid"), "--max", "flee=1", "--out", str(tmp_path / "choice")])
    assert json.loads((tmp_path / "choice/choice.json").read_text())["alpha"] in (0.3, 0.6)


# ---------------------------------------------------------------------------------------------------
# The pareto experiment's conditioned cells, its finding and the chooser


def test_the_conditioned_cells_and_the_committed_ids():
    from pathlib import Path

    from wildsim.eval import sweep
    from wildsim.eval.paper import plan as P

    for budget in ("smoke", "small", "paper"):
        b = P.BUDGETS[budget]
        cells = {c.name: c for c in P.plan(budget, ("pareto",))}
        grid = P.alpha_grid(b)
        assert len(grid) >= P.MIN_GRID and set(b.alphas) <= set(grid) and grid == sorted(grid)
        for s in b.pareto_seeds:
            t, e = cells[f"pareto/train/ppo-conditioned/s{s}"], cells[f"pareto/eval/ppo-conditioned/s{s}"]
            args = t.params["args"]
            steps = int(args[args.index("--total-steps") + 1])
            assert steps == b.pareto_steps * P.CONDITIONED_STEPS <= 2 * b.pareto_steps
            lo, hi = min(b.alphas), max(b.alphas)
            assert f"reward.alpha=uniform:{lo},{hi}" in args
            assert e.deps == (t.name,) and e.params["alphas"] == grid
            per_alpha = cells[f"pareto/eval/ppo/alpha{b.alphas[0]}/s{s}"].params
            assert (e.params["first_seed"], e.params["episodes"]) == (per_alpha["first_seed"], per_alpha["episodes"])
        fig = cells["figures/pareto_conditioned"]
        assert set(fig.deps) == set(cells["figures/pareto"].deps) | {f"pareto/eval/ppo-conditioned/s{s}"
                                                                      for s in b.pareto_seeds}
        # the cells committed under results/paper/<budget>/cells keep their ids: only new cells were added
        ids = sweep.cell_ids(list(cells.values()))
        for f in Path(f"results/paper/{budget}/cells/pareto").rglob("cell.json"):
            name = str(f.parent.relative_to(f"results/paper/{budget}/cells"))
            assert json.loads(f.read_text())["id"] == ids[name], name


def _episodes(values: dict[float, list[float]], metric_shift: float = 0.0, runs: int = 3, alpha: bool = False):
    """Episode rows: per alpha, per run, these total rewards (plus ``run`` * tiny noise), paired by ``seed``."""
    import pandas as pd

    rows = []
    for a, rewards in values.items():
        for r in range(runs):
            for i, x in enumerate(rewards):
                rows.append({"seed": 42 + i, "run": r, "total_reward": x + metric_shift + 0.001 * r,
                             "distance_reward": 0.5 + a / 10, "disturbance_penalty": a / 2, "reason": "time_limit"}
                            | ({"alpha": a} if alpha else {}))
    return pd.DataFrame(rows)


@pytest.mark.parametrize("shift, verdict", [(0.0, "holds"), (-0.01, "holds"), (-0.02, "inconclusive"),
                                            (-0.1, "does not hold")])
def test_the_conditioned_finding_is_decided_on_seeds_with_the_margin(shift, verdict):
    from wildsim.eval.paper import findings as F
    from wildsim.eval.paper import plan as P

    b = P.BUDGETS["paper"]
    rewards = {a: [0.8, 0.82, 0.79, 0.81] for a in b.alphas}
    per = {a: _episodes({a: r}) for a, r in rewards.items()}
    cond = _episodes(rewards, shift, alpha=True)
    claim, got, evidence = F.finding_conditioned(per, cond, b)
    # seed means differ by exactly ``shift`` at every alpha (the runs' offsets are the same on both sides), and the
    # seeds spread by 0.001: the 95 % interval is shift +- about 0.002: above -0.02 (non-inferior: holds, also a
    # little below), around it (inconclusive) or below it
    assert got == verdict, evidence
    assert "(ours)" in claim and f"{shift:+.3f}" in evidence and "2,000,000 steps for the conditioned" in evidence


def test_the_conditioned_finding_says_what_is_missing_and_few_seeds():
    from wildsim.eval.paper import findings as F
    from wildsim.eval.paper import plan as P

    b = P.BUDGETS["paper"]
    _, verdict, evidence = F.finding_conditioned({a: None for a in b.alphas}, None, b)
    assert verdict == "not run" and "pareto/eval/ppo-conditioned" in evidence
    rewards = {a: [0.8, 0.7] for a in b.alphas}
    one = F.finding_conditioned({a: _episodes({a: r}, runs=1) for a, r in rewards.items()},
                                _episodes(rewards, runs=1, alpha=True), b)
    assert one[1] == "inconclusive (1 seed)"


def _grid_cell(folder, rows):
    import pandas as pd

    folder.mkdir(parents=True)
    pd.DataFrame(rows).to_parquet(folder / "episodes.parquet", index=False)
    return folder


def test_choose_alpha_picks_the_best_monitoring_under_the_constraint(tmp_path, capsys):
    from wildsim.eval import choose_alpha

    # 4 episodes per alpha; flee grows with alpha: 0.0 / 0.04 / 0.08 mean at 0.3 / 0.5 / 0.7, monitoring too
    flee = {0.3: [0, 0, 0, 0], 0.5: [0.02, 0.06, 0.04, 0.04], 0.7: [0.08] * 4}
    rows = [{"episode": i, "seed": 42 + i, "alpha": a, "total_reward": 0.8, "distance_reward": 0.4 + a / 2,
             "disturbance_penalty": a / 5, "flee": f} for a, fs in flee.items() for i, f in enumerate(fs)]
    cell = _grid_cell(tmp_path / "cell", rows)
    choose_alpha.main(["--frontier", str(cell), "--max", "flee_fraction=0.05", "--out", str(tmp_path / "out")])
    record = json.loads((tmp_path / "out/choice.json").read_text())
    assert record["alpha"] == 0.5 and record["max"] == {"flee": 0.05}
    assert record["result"]["flee"]["mean"] == pytest.approx(0.04) and record["result"]["distance_reward"]["mean"] \
        == pytest.approx(0.65)
    assert "| 0.5 | **chosen** |" in (tmp_path / "out/choice.md").read_text()
    # the upper end of 0.5's interval is above 0.05 (its episodes reach 0.06): a conservative choice is 0.3
    choose_alpha.main(["--frontier", str(cell), "--max", "flee=0.05", "--bound", "upper", "--out", str(tmp_path / "u")])
    assert json.loads((tmp_path / "u/choice.json").read_text())["alpha"] == 0.3
    with pytest.raises(SystemExit, match=r"no alpha of the frontier \(0.3..0.7, 3 values\) satisfies every "
                                         r"constraint: flee <= 0.05: lowest 0 at alpha 0.3; disturbance_penalty <= "
                                         r"0.01: lowest 0.06 at alpha 0.3. Satisfied flee alone at 0.3, 0.5"):
        choose_alpha.main(["--frontier", str(cell), "--max", "flee=0.05", "disturbance_penalty=0.01",
                           "--out", str(tmp_path / "none")])
    assert not (tmp_path / "none").exists()


@pytest.mark.parametrize("argv, message", [
    (["--max", "flees=0.1"], r"--max 'flees=0.1': no metric 'flees' in the frontier; metrics are total_reward"),
    (["--max", "flee"], r"--max 'flee': expected METRIC=VALUE"),
    (["--min", "flee=abc"], r"--min 'flee=abc': 'abc' is not a number"),
    (["--max", "flee=0.1", "--maximise", "joy"], r"--maximise 'joy': no such metric"),
])
def test_choose_alpha_errors_name_the_flag(tmp_path, argv, message):
    from wildsim.eval import choose_alpha

    cell = _grid_cell(tmp_path / "cell", [{"alpha": a, "total_reward": 0.5, "distance_reward": 0.5,
                                           "disturbance_penalty": 0.1, "flee": 0.0} for a in (0.3, 0.5)])
    with pytest.raises(SystemExit, match=message):
        choose_alpha.main(["--frontier", str(cell), *argv, "--out", str(tmp_path / "out")])
    fixed = _grid_cell(tmp_path / "fixed", [{"alpha": 0.55, "total_reward": 0.5, "flee": 0.0}])
    with pytest.raises(SystemExit, match="not a frontier: its episodes need an alpha column with several values"):
        choose_alpha.main(["--frontier", str(fixed), "--max", "flee=0.1", "--out", str(tmp_path / "out")])
    with pytest.raises(SystemExit, match="no episodes.parquet there"):
        choose_alpha.main(["--frontier", str(tmp_path / "nothing"), "--max", "flee=0.1"])


def test_the_grid_frontier_has_bootstrap_intervals_around_the_means():
    import pandas as pd

    from wildsim.eval.paper import cells

    df = pd.DataFrame({"alpha": [0.3] * 4 + [0.5] * 4, "total_reward": [0.1, 0.2, 0.3, 0.4, 0.5, 0.5, 0.5, 0.5]})
    rows = cells.frontier(df, ("total_reward",), resamples=500)
    assert [r["alpha"] for r in rows] == [0.3, 0.5] and rows[0]["episodes"] == 4 and rows[0]["seeds"] == 1
    assert rows[0]["total_reward"] == pytest.approx(0.25)
    assert 0.1 <= rows[0]["total_reward_low"] < 0.25 < rows[0]["total_reward_high"] <= 0.4
    assert rows[1]["total_reward_low"] == rows[1]["total_reward_high"] == pytest.approx(0.5)  # no spread


def test_the_pages_examples_run_and_its_table_is_the_committed_results(monkeypatch):
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    page = (root / "docs" / "alpha.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", page, re.S)
    assert len(blocks) == 2
    scope: dict = {}
    exec(compile(blocks[0], "docs/alpha.md", "exec"), scope)  # noqa: S102 - our own documentation
    sim, info = scope["sim"], scope["info"]
    assert ((sim.alpha >= 0.25) & (sim.alpha <= 0.85)).all() and info["episode"]["alpha"].shape == (4,)
    monkeypatch.chdir(root)  # the second reads the committed results, from the repository's root
    exec(compile(blocks[1], "docs/alpha.md", "exec"), scope)  # noqa: S102
    for _, r in scope["table"].iterrows():
        row = (f"| {r.alpha:g} | {r.total:.3f} [{r.low:.3f}, {r.high:.3f}] | {r.baseline:.3f} | {r['diff']:+.3f} | "
               f"{int(r.won)}/100 | {r.distance:.3f} | {r.disturbance:.3f} | {r.avoid:.3f} | {r.flee:.3f} |")
        assert row in page, row
    assert len(scope["table"]) == 13 and scope["png"][:8] == b"\x89PNG\r\n\x1a\n"
    at = scope["at"]
    assert f"{at['diff']:+.3f} above their seed mean" in page
    assert ", ".join(f"{x:.3f}" for x in at["seeds"][0]).replace(", 0.913", " and 0.913") in page.replace("\n", " ")
    high = scope["ends"][0.85]  # the high end: the per-alpha run at 0.85
    assert (f"scores {high['seeds'][0][0]:.3f}; the conditioned policy scores {high['seeds'][1][0]:.3f}, "
            f"{high['diff']:+.3f} above it, winning {high['episode']['wins']} of") in page.replace("\n", " ")
    edge = scope["edge"]  # the low end: the per-alpha run at 0.25
    assert f"scores {edge['seeds'][0][0]:.3f}, as the baseline does: the conditioned policy is {-edge['diff']:.3f} " \
           "below it" in page.replace("\n  ", " ")


def test_a_fleet_with_random_teams_sees_its_episodes_alpha_and_scores_by_the_fleets_normaliser():
    cfg = resolve("paper-multi", **{"drones": "random:D1,D2,D3", "reward.alpha": "0.3,0.6", "world.max_steps": 12})
    sim = Simulator(cfg, n_envs=5, seed=3)
    ranges = np.array([d.view_range for d in cfg.drones])
    for _ in range(2):  # the first episodes, then (after the auto-reset at step 12) the next ones
        np.testing.assert_array_equal(sim.obs[:, :, sim.layout.index("alpha")],
                                      np.repeat(sim.alpha[:, None], 3, axis=1).astype(np.float32))
        for e in range(5):  # s_r: the mean over the fleet's drones of each one's best hovering value at that alpha
            assert sim.s_r[e] == pytest.approx(float(np.mean(reward.normaliser(ranges, sim.alpha[e]))), rel=1e-12)
        _rollout(sim, 12)


@pytest.mark.slow  # about 20 s on this shared machine, most of it the run's set-up and final evaluation
def test_sac_trains_on_drawn_alphas_too(tmp_path):
    from wildsim.train import sac

    run = sac.main(["--total-steps", "64", "--learning-starts", "32", "--num-envs", "4", "--eval-every", "64",
                    "--eval-episodes", "1", "--threads", "1", "--no-progress", "--out", str(tmp_path / "run"),
                    "--set", "reward.alpha=0.3,0.8", "world.max_steps=16"])
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert run is not None and "reward.alpha=0.3,0.8" in saved["args"]["set"]
    assert (tmp_path / "run" / "best.pt").is_file()
