"""``python -m eval.paper``: the plan's names and errors, the smoke budget producing every table, figure and the
report, re-runs reusing finished cells, the smoke plan through a real dask scheduler and two workers on
127.0.0.1 (one killed mid-run) giving the local run's results, and the transfer experiment on a small ingested
track folder (``conftest.tracks_folder``): its cells, their ids, and (slow) Tables 6-8, the SAC-vs-GPS figure and
the two findings."""

from __future__ import annotations

import io
import json
import math
import os
import shutil
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from dask_cluster import run_killing_a_worker
from scipy import stats

from wildsim.eval import sweep
from wildsim.eval.paper import __main__ as paper_cli
from wildsim.eval.paper import cells, evidence, report
from wildsim.eval.paper import findings as F
from wildsim.eval.paper import plan as P

CORE = ("synthetic", "sensing", "fleets", "pareto", "maps")  # all but transfer, whose datasets vary by machine
TABLES = ("table2.md", "table3.md", "table4.md", "table5.md")
FIGURES = ("training_curves", "pareto", "pareto_conditioned", "resource_map", "disturbance_field", "positions_side",
           "positions_top", "reward_stills")


def test_plan_ids_are_stable_and_cells_are_shared():
    a, b = P.plan("smoke", CORE), P.plan("smoke", CORE)
    assert sweep.cell_ids(a) == sweep.cell_ids(b)
    names = [c.name for c in a]
    assert len(names) == len(set(names))
    # the one-drone fleet is one cell shared by Tables 3, 4 and 5's single rows; the Pareto sweep trains its own runs,
    # the paper's alpha included, so that its weights stand alone
    assert names.count("fleet/train/mappo/D2-a1/s1") == 1
    pareto = next(c for c in a if c.name == "pareto/eval/ppo/alpha0.55/s1")
    assert pareto.deps == ("pareto/train/ppo/alpha0.55/s1",)
    # a mixed team is dealt at random; homogeneous teams are fixed; every fleet cell spawns spread
    mixed = next(c for c in a if c.name == "fleet/train/mappo/random.D1.D2.D3-a1/s1")
    assert "drones=random:D1,D2,D3" in mixed.params["args"] and "world.drone_spawn=spread" in mixed.params["args"]
    # the paper budget: 3 seeds of 3 learners on 4 models, the paper's steps
    paper = P.plan("paper", CORE)
    assert sum(c.name.startswith("synthetic/train/") for c in paper) == 36
    sac = next(c for c in paper if c.name == "synthetic/train/sac/lpoi/s3")
    assert sac.params["args"][sac.params["args"].index("--total-steps") + 1] == "800000"


def test_the_synthetic_experiment_plans_the_position_figures_and_the_reward_stills():
    cells = {c.name: c for c in P.plan("smoke", ("synthetic",))}
    evals = [n for n, c in cells.items() if c.fn.endswith(":evaluate")]
    for kind in ("positions_side", "positions_top"):
        fig = cells[f"figures/{kind}"]
        assert fig.params["kind"] == kind and set(fig.deps) == set(evals)
        assert {(r, c) for _, r, c in fig.params["panels"]} == {(r, c) for r in ("baseline", "PPO", "SAC", "DQN")
                                                                 for c in ("CRW", "EE")}
    stills = cells["figures/reward_stills"]
    assert stills.params["targets"] == [0.06, 0.5, 0.75]
    ppo = [n for n in evals if n.split("/")[2] == "ppo"]  # the paper's figure shows PPO: every model and seed
    assert {c[0] for c in stills.params["candidates"]} == set(ppo) == {n for n in stills.deps if "/eval/" in n}
    assert {n for n in stills.deps if "/train/" in n} == {f"synthetic/train/ppo/{b}/s{s}" for b in ("crw", "ee")
                                                          for s in (1, 2)}


def test_unknown_budget_experiment_and_cell_are_clear_errors(capsys):
    with pytest.raises(SystemExit):
        paper_cli.main(["--budget", "huge"])
    assert "invalid choice: 'huge' (choose from 'smoke', 'small', 'paper')" in capsys.readouterr().err
    with pytest.raises(SystemExit, match="unknown tables; experiments are synthetic, sensing, fleets, pareto, maps, "
                                         "transfer, landscapes"):
        paper_cli.main(["--budget", "smoke", "--experiments", "synthetic,tables"])
    with pytest.raises(SystemExit, match="no cell starts with it; cells start with figures, fleet, landscapes, pareto, "
                                         "synthetic"):
        paper_cli.main(["--budget", "smoke", "--only", "nothing", "--list"])


def test_list_prints_the_plan_and_its_cost_without_running(tmp_path, capsys):
    paper_cli.main(["--budget", "paper", "--experiments", ",".join(CORE), "--list", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    # Pareto with 3 seeds per alpha, each alpha its own runs: 5 x 3 training runs and evaluations where there were
    # 4 runs (the paper's alpha reused Table 2's) and 5 evaluations with one seed per alpha (205 cells, 88 training
    # runs, 110 evaluations then): 205 + 11 + 10 = 226 cells; then the conditioned policy, 3 seeds of a training run
    # and a grid evaluation, and its figure: 226 + 7 = 233.
    assert "plan paper: 233 cells (102 training runs, 123 evaluations)" in out and "CPU-hours" in out
    assert not (tmp_path / "cells").exists()


def _is_png(path) -> bool:
    data = path.read_bytes()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        return False
    width, height = struct.unpack(">II", data[16:24])
    return width > 200 and height > 150


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "smoke"
    paper_cli.main(["--budget", "smoke", "--experiments", ",".join(CORE), "--out", str(out), "--workers", "2"])
    return out


@pytest.mark.slow
def test_the_smoke_budget_writes_every_table_figure_and_the_report(smoke, capsys):
    report = (smoke / "REPORT.md").read_text()
    for t in TABLES:
        text = (smoke / "tables" / t).read_text()
        assert text.startswith("| ") and "missing" not in text and t in report
    for f in FIGURES:
        assert _is_png(smoke / "figures" / f"{f}.png") and f"figures/{f}.png" in report
        assert len(pd.read_parquet(smoke / "figures" / f"{f}.parquet")) > 0
    positions = pd.read_parquet(smoke / "cells/synthetic/eval/sac/crw/s1/positions.parquet")
    assert len(positions) > 0 and {"forward_m", "left_m", "radial_m", "altitude_m"} <= set(positions.columns)
    findings = json.loads((smoke / "findings.json").read_text())
    assert all(_a_verdict(f["verdict"]) for f in findings)
    assert len(findings) >= 8 and "## Findings" in report
    # table 2 has every learner with its CI over the two seeds and the paper's rows beside
    t2 = (smoke / "tables/table2.md").read_text()
    assert "| sac | Total reward |" in t2 and "95 % CI over 2 seeds" in t2 and "| sac (paper) |" in t2
    # a re-run reuses every cell
    capsys.readouterr()
    paper_cli.main(["--budget", "smoke", "--experiments", ",".join(CORE), "--out", str(smoke)])
    n = len(P.plan("smoke", CORE))
    assert n > 60 and f"0 cells run, {n} reused, 0 failed" in capsys.readouterr().out


def _a_verdict(v: str) -> bool:
    """One of the verdicts ``eval.paper.evidence`` gives."""
    return v in ("holds", "does not hold", "inconclusive", "not run", "not testable") or v.startswith(
        ("inconclusive (", "cannot be decided ("))


def _deterministic(result: dict) -> dict:
    """A cell result without its wall-clock measurements."""
    data = json.loads(json.dumps(result["data"]))
    for k in ("wall_clock_s", "env_steps_per_s", "passed_baseline_at_s"):
        data.get("summary", {}).pop(k, None)
    return data


@pytest.mark.slow
def test_the_smoke_plan_through_dask_with_a_worker_killed_matches_the_local_run(smoke, tmp_path):
    cells = P.plan("smoke", CORE)
    res, killed = run_killing_a_worker(cells, tmp_path / "dask", tmp_path, after=5)
    assert killed is not None and res.ok and len(res.done) == len(cells)
    for c in cells:
        local = json.loads((smoke / "cells" / c.name / "result.json").read_text())
        remote = json.loads((tmp_path / "dask/cells" / c.name / "result.json").read_text())
        assert remote["id"] == local["id"]
        assert _deterministic(remote) == _deterministic(local), c.name


@pytest.mark.slow
def test_the_smoke_budget_through_submitit_local_jobs_matches_the_local_run(smoke, tmp_path, monkeypatch):
    """``eval.paper --budget smoke --scheduler submitit-local``: the Slurm launcher on submitit's local executor, each
    cell a job process of its own; every cell's result is the local pool's, and a re-run reuses every cell."""
    root = Path(__file__).resolve().parents[1]
    monkeypatch.setenv("PYTHONPATH", str(root))  # the jobs import this checkout
    out = tmp_path / "slurm"
    argv = ["--budget", "smoke", "--experiments", ",".join(CORE), "--out", str(out), "--scheduler", "submitit-local",
            "--workers", "2"]

    def run() -> str:  # the command as a user runs it, in a process of its own (submitit's jobs are its children)
        done = subprocess.run([sys.executable, "-m", "eval.paper", *argv], cwd=root, capture_output=True, text=True,
                              timeout=3000)
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
        return done.stdout

    run()
    cells = P.plan("smoke", CORE)
    for c in cells:
        local = json.loads((smoke / "cells" / c.name / "result.json").read_text())
        jobs = json.loads((out / "cells" / c.name / "result.json").read_text())
        assert jobs["id"] == local["id"]
        assert _deterministic(jobs) == _deterministic(local), c.name
    assert (out / "REPORT.md").is_file() and any((out / ".submitit").iterdir())  # submitit's own job files
    assert f"0 cells run, {len(cells)} reused, 0 failed" in run()


# ---------------------------------------------------------------------------------------------------
# The transfer experiment


@pytest.fixture
def birds(tracks_folder, tmp_path):
    """A copy of the small ingested track folder, named ``birds`` (its cells' dataset name)."""
    return shutil.copytree(tracks_folder, tmp_path / "birds")


def _ids(cells):
    return sweep.cell_ids(cells)


def test_the_transfer_plan_its_cells_and_ids(birds):
    data = P.datasets([str(birds)])
    assert [(d.name, d.folder) for d in data] == [("birds", str(birds))]
    cells = P.plan("smoke", ("transfer",), data)
    names = [c.name for c in cells]
    b = P.BUDGETS["smoke"]
    synthetic = [f"synthetic/train/{a}/{p}/s{s}" for p in b.behaviours for a in P.LEARNERS for s in b.seeds]
    evals = [f"transfer/eval/{a}/{p}/s{s}/birds" for p in b.behaviours for a in P.LEARNERS for s in b.seeds]
    assert names == synthetic + ["transfer/fit/birds", "transfer/eval/baseline/birds"] + evals + [
        "transfer/train/sac/fitted/birds/s1", "transfer/train/sac/gps/birds/s1", "transfer/eval/sac/fitted/s1/birds",
        "transfer/eval/sac/gps/s1/birds", "figures/sac_vs_gps/birds", "figures/positions_side_gps",
        "figures/positions_top_gps"]
    by = {c.name: c for c in cells}
    grid = by["figures/positions_side_gps"].params  # learner x species over every evaluation on the tracks
    assert by["figures/positions_top_gps"].deps == by["figures/positions_side_gps"].deps == tuple(
        n for n in names if n.startswith("transfer/eval/"))
    assert {(row, col) for _, row, col in grid["panels"]} == {
        ("baseline", "birds"), ("PPO", "birds"), ("SAC", "birds"), ("DQN", "birds"), ("SAC-FITTED", "birds"),
        ("SAC-GPS", "birds")} and grid["dataset"] == "gps"
    ev = by["transfer/eval/sac/ee/s2/birds"]
    assert ev.deps == ("synthetic/train/sac/ee/s2",) and ev.params["behaviour"] == "replay"
    assert ev.params["overrides"] == {"world.max_steps": 64, "replay.data": str(birds), "replay.split": "test",
                                      "replay.draw": "by_seed"}  # each test episode once, not drawn with replacement
    assert ev.params["episodes"] == min(b.episodes, data[0].test_episodes)
    assert ev.params["first_seed"] == by["transfer/eval/baseline/birds"].params["first_seed"]  # paired episodes
    gps = by["transfer/train/sac/gps/birds/s1"].params["args"]
    assert gps[gps.index("--animals") + 1] == f"replay:{birds}:train" and "--behaviour" not in gps
    fitted = by["transfer/train/sac/fitted/birds/s1"]
    assert fitted.deps == ("transfer/fit/birds",) and "--behaviour" not in fitted.params["args"]  # from the fit
    assert by["transfer/fit/birds"].params["fit"] == b.fit and by["transfer/fit/birds"].params["split"] == "train"
    # the synthetic experiment's training cells are planned once, shared with it (same ids); no data, no cells
    assert P.plan("smoke", ("transfer",), []) == []
    planned = P.plan("smoke", ("synthetic", "transfer"), data)
    both = _ids(planned)
    assert len(both) == len(planned) and all(both[n] == i for n, i in _ids(P.plan("smoke", ("synthetic",))).items())
    # stable ids; new data (another source file) changes exactly the transfer cells' ids
    before = _ids(cells)
    assert _ids(P.plan("smoke", ("transfer",), P.datasets([str(birds)]))) == before
    record = json.loads((birds / "ingest.json").read_text())
    record["source_sha256"] = "0" * 64
    (birds / "ingest.json").write_text(json.dumps(record))
    after = _ids(P.plan("smoke", ("transfer",), P.datasets([str(birds)])))
    changed = {n for n in before if before[n] != after[n]}
    assert changed == {n for n in before if n.startswith(("transfer/", "figures/sac_vs_gps/", "figures/positions_"))}
    # a dataset's own fit settings
    fit = next(c for c in P.plan("smoke", ("transfer",), P.datasets([str(birds)], ["birds:poi_eps_m=100"]))
               if c.name == "transfer/fit/birds")
    assert fit.params["fit"] == b.fit | {"poi_eps_m": 100}


def test_transfer_options_and_no_data_are_clear(birds, tmp_path, monkeypatch, capsys):
    with pytest.raises(SystemExit, match=r"--data .*nothing: not an ingested track folder .*wildsim.data.ingest"):
        paper_cli.main(["--budget", "smoke", "--experiments", "transfer", "--data", str(tmp_path / "nothing")])
    for item, message in (("birds", "expected DATASET:KEY=VALUE"), ("bats:poi_eps_m=100", "no dataset 'bats'"),
                          ("birds:eps=1", "no fit setting 'eps'")):
        with pytest.raises(SystemExit, match=message):
            paper_cli.main(["--budget", "smoke", "--experiments", "transfer", "--data", str(birds),
                            "--fit-set", item, "--list"])
    monkeypatch.setattr(P, "PROCESSED", tmp_path / "processed")  # no ingested folder: the experiment is skipped
    capsys.readouterr()
    paper_cli.main(["--budget", "smoke", "--experiments", "transfer", "--list"])
    out = capsys.readouterr().out
    assert "transfer: skipped, no processed dataset" in out and "python -m wildsim.data.ingest" in out
    assert "plan smoke: 0 cells" in out  # nor the synthetic runs it would need
    verdicts = F.findings_transfer({}, {}, P.BUDGETS["smoke"], report.NO_DATA)
    assert [v for _, v, _ in verdicts] == ["not run", "not run"] and "wildsim.data.ingest" in verdicts[0][2]


def test_the_rank_correlation_of_fit_and_transfer():
    t = report.spearman([0.1, 0.2, 0.3, 0.4], [0.9, 0.8, 0.7, 0.6])  # better fit, better policy, in order
    assert t["rho"] == pytest.approx(-1.0) and t["p_exact"] == pytest.approx(2 / 24)  # little power: > 0.05
    assert report.spearman([0.1, 0.2], [0.9, 0.8])["n"] == 2  # undefined below three priors


@pytest.mark.slow
def test_the_smoke_transfer_plan_writes_tables_6_to_8_the_figure_and_the_findings(smoke, birds, tmp_path):
    out = tmp_path / "transfer"
    shutil.copytree(smoke / "cells" / "synthetic" / "train", out / "cells" / "synthetic" / "train")  # reused
    paper_cli.main(["--budget", "smoke", "--experiments", "transfer", "--data", str(birds), "--out", str(out),
                    "--workers", "2"])
    text = (out / "REPORT.md").read_text()
    for t in ("table6.md", "table7.md", "table8.md", "sac_vs_gps.md"):
        body = (out / "tables" / t).read_text()
        assert body.strip() and "missing" not in body and f"tables/{t}" in text
    assert "| birds | sac |" in (out / "tables/table6.md").read_text()
    assert "GPS tracks (train split)" in (out / "tables/table7.md").read_text() and "Spearman" in text
    assert _is_png(out / "figures/sac_vs_gps_birds.png") and "figures/sac_vs_gps_birds.png" in text
    for kind in ("positions_side", "positions_top"):  # the learner x species grid on the replayed tracks
        assert _is_png(out / f"figures/{kind}_gps.png") and f"figures/{kind}_gps.png" in text
        frame = pd.read_parquet(out / f"figures/{kind}_gps.parquet")
        assert len(frame) and set(frame.column) == {"birds"}
    frame = pd.read_parquet(out / "figures/sac_vs_gps_birds.parquet")
    assert set(frame.trained_on) == {"fitted", "gps"} and len(frame) == 2 * P.BUDGETS["smoke"].episodes
    findings = {f["finding"]: f["verdict"] for f in json.loads((out / "findings.json").read_text())}
    for claim in (F.CLAIMS["transfer"], F.CLAIMS["fit"]):
        assert (findings[claim] in ("holds", "does not hold", "inconclusive")
                or findings[claim].startswith("cannot be decided")) and claim in text
    # the fitted prior's run trained on the fit's best model with its preset
    fit = json.loads((out / "cells/transfer/fit/birds/result.json").read_text())["data"]
    run = json.loads((out / "cells/transfer/train/sac/fitted/birds/s1/config.json").read_text())["args"]
    assert run["behaviour"] == fit["best"]
    species = [s.split("=", 1)[1] for s in run["set"] if s.startswith("species=")]
    # the preset itself, not a path to a temporary file: the run folder resumes without the fit cell's files
    assert json.loads(species[0]) == json.loads((out / "cells/transfer/fit/birds/fitted.json").read_text())
    episodes = pd.read_parquet(out / "cells/transfer/eval/sac/gps/s1/birds/episodes.parquet")
    assert list(episodes.seed) == list(range(P.PAPER_SEED, P.PAPER_SEED + P.BUDGETS["smoke"].episodes))


def test_the_contrast_test_against_welch_and_by_hand():
    a, b = [2.0, 4.0, 6.0], [1.0, 3.0]  # means 4 and 2, variances 4 and 2
    c = evidence.contrast([a, b], [1.0, -1.0])
    welch = stats.ttest_ind(a, b, equal_var=False)
    assert c["diff"] == pytest.approx(2.0)
    assert c["df"] == pytest.approx((7 / 3) ** 2 / ((4 / 3) ** 2 / 2 + 1.0))  # 98/34
    assert c["p"] == pytest.approx(welch.pvalue)
    half = stats.t.ppf(0.975, 98 / 34) * math.sqrt(7 / 3)
    assert (c["low"], c["high"]) == pytest.approx((2.0 - half, 2.0 + half))
    # a mixed team against the mean of two others: variance 4/3 + (1/4)(2/2) + (1/4)(2/2) = 11/6
    m = evidence.contrast([a, b, [5.0, 7.0]], [1.0, -0.5, -0.5])
    assert m["diff"] == pytest.approx(4.0 - 0.5 * (2.0 + 6.0))
    assert m["p"] == pytest.approx(1.0)
    assert m["high"] - m["diff"] == pytest.approx(stats.t.ppf(0.975, m["df"]) * math.sqrt(11 / 6))
    assert evidence.contrast([[1.0], b], [1.0, -1.0])["p"] == 1.0  # one value: no test


def test_holm_adjusts_in_the_given_order():
    assert evidence.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert evidence.holm([0.5]) == [0.5]
    assert evidence.holm([0.6, 0.01]) == pytest.approx([0.6, 0.02])


def test_the_cell_times_table_counts_done_and_missing_cells(tmp_path):
    for name, seconds in (("synthetic/train/sac/crw/s1", 1200.0), ("synthetic/train/sac/ee/s1", 1800.0),
                          ("synthetic/eval/sac/crw/s1", 36.0)):
        (tmp_path / "cells" / name).mkdir(parents=True)
        (tmp_path / "cells" / name / "result.json").write_text(json.dumps({"seconds": seconds, "data": {}}))
    planned = ["synthetic/train/sac/crw/s1", "synthetic/train/sac/ee/s1", "synthetic/train/sac/poi/s1",
               "synthetic/eval/sac/crw/s1", "figures/pareto"]
    rows = report.cell_times(report.Results(tmp_path), planned).splitlines()[2:]
    assert rows == ["| `synthetic/train/sac` | 3 | 2 | 25.0 min | 0.83 | 1 |",  # median of 20 and 30 min
                    "| `synthetic/eval/sac` | 1 | 1 | 36 s | 0.01 | 0 |",  # 36 / 3600
                    "| `figures/pareto` | 1 | 0 |  | 0.00 | 1 |",
                    "| all | 5 | 3 | | 0.84 | 2 |"]  # 3036 s


# ---------------------------------------------------------------------------------------------------
# The landscapes experiment (beyond the paper)


def test_the_landscapes_plan_its_worlds_and_runs():
    cells = {c.name: c for c in P.plan("smoke", ("landscapes",))}
    b = P.BUDGETS["smoke"]
    # it needs the synthetic experiment's PPO runs on CRW, and no other synthetic cell
    assert {n for n in cells if n.startswith("synthetic/")} == {f"synthetic/train/ppo/crw/s{s}" for s in b.seeds}
    forest = cells["landscapes/train/ppo/forest/s2"].params["args"]
    assert forest[forest.index("--set") + 1:] == [*b.overrides, "landscape=forest"]
    flat = cells["landscapes/eval/ppo-flat/forest/s1"]
    assert flat.deps == ("synthetic/train/ppo/crw/s1",) and flat.params["overrides"]["landscape"] == "forest"
    assert cells["landscapes/eval/baseline/flat"].params["overrides"]["visibility.points"] == 5  # same five rays
    seeds = {c.params["first_seed"] for n, c in cells.items() if n.startswith("landscapes/eval/")}
    assert seeds == {P.PAPER_SEED}  # every world and policy on the same episode seeds: paired
    side = cells["figures/positions_side_landscapes"].params
    assert {(r, c) for _, r, c in side["panels"]} == {(p, w) for p in ("baseline", "PPO trained flat",
                                                                       "PPO trained forest")
                                                      for w in ("flat", "savanna", "forest")}


@pytest.mark.slow
def test_the_smoke_landscapes_plan_writes_its_table_figures_and_verdicts(smoke, tmp_path):
    out = tmp_path / "landscapes"
    shutil.copytree(smoke / "cells" / "synthetic" / "train" / "ppo" / "crw",
                    out / "cells" / "synthetic" / "train" / "ppo" / "crw")  # reused
    paper_cli.main(["--budget", "smoke", "--experiments", "landscapes", "--out", str(out), "--workers", "2"])
    text = (out / "REPORT.md").read_text()
    table = (out / "tables/landscapes.md").read_text()
    assert "missing" not in table and "tables/landscapes.md" in text
    for world in ("flat", "savanna", "forest"):
        assert f"| PPO trained forest | {world} |" in table and f"| baseline | {world} |" in table
    beyond = table.split("| Beyond the paper | Verdict here | Evidence |")[1].strip().splitlines()[1:]
    assert len(beyond) == 3 and all(_a_verdict(row.split(" | ")[1]) for row in beyond)
    for kind in ("positions_side", "positions_top"):
        assert _is_png(out / f"figures/{kind}_landscapes.png") and f"figures/{kind}_landscapes.png" in text
        assert set(pd.read_parquet(out / f"figures/{kind}_landscapes.parquet").column) == {"flat", "savanna",
                                                                                             "forest"}
    rows = pd.read_parquet(out / "cells/landscapes/eval/baseline/forest/episodes.parquet")
    assert "visible_fraction" in rows and (rows.visible_fraction < 1.0).any()  # the forest hides the animal
    # A report rewritten by a part of the plan says so, and still uses every cell done.
    assert text.startswith("# The paper's experiments, budget `smoke`\n\nCommand: `") and "--only" not in text
    paper_cli.main(["--budget", "smoke", "--experiments", "landscapes", "--out", str(out), "--workers", "1",
                    "--only", "landscapes/eval/baseline/flat"])
    part = (out / "REPORT.md").read_text()
    assert "\n\nLast command: `" in part and "ran only the cells its `--only` names" in part
    assert (out / "tables/landscapes.md").read_text() == table


def test_every_training_cell_of_a_plan_has_its_own_scratch_folder():
    # A training cell's run lives in a folder named by its learner and arguments while it trains: two cells of one
    # plan with the same folder would lock each other out.
    plan = P.plan("paper")
    folders = [cells.scratch_folder(c.params["algo"], c.params["args"]) for c in plan if c.fn.endswith(":train")]
    assert len(folders) > 50 and len(set(folders)) == len(folders)


@pytest.mark.slow
def test_a_training_cell_killed_mid_run_resumes_to_the_same_result(tmp_path, monkeypatch, capsys):
    # The cell's run in its scratch folder survives a killed try; the next try resumes it from last.pt (a learner
    # resumes exactly), so its result is the one of a try never killed. Done, the scratch folder is removed.
    params = {"algo": "sac", "args": ["--preset", "paper-single", "--behaviour", "crw", "--total-steps", "6000",
                                      "--num-envs", "4", "--eval-every", "2000", "--save-every", "400",
                                      "--eval-episodes", "2", "--learning-starts", "200", "--batch-size", "32",
                                      "--hidden", "16", "--seed", "3", "--set", "world.max_steps=64"]}
    monkeypatch.setenv("WILDSIM_CELL_SCRATCH", str(tmp_path / "whole"))
    whole = cells.train(params, {})
    assert not any((tmp_path / "whole").iterdir())
    monkeypatch.setenv("WILDSIM_CELL_SCRATCH", str(tmp_path / "cut"))
    folder = cells.scratch_folder(params["algo"], params["args"])
    code = f"from wildsim.eval.paper import cells; cells.train({params!r}, {{}})"
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not (folder / "last.pt").is_file() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)  # no chance to write anything more: the last periodic last.pt is what is left
    proc.wait()
    assert (folder / "last.pt").is_file() and not (folder / "summary.json").is_file()
    capsys.readouterr()
    resumed = cells.train(params, {})
    assert f"resuming the run of a previous try in {folder}" in capsys.readouterr().out
    assert not folder.parent.exists()
    assert resumed["files"]["eval.csv"].decode().splitlines()[0] == whole["files"]["eval.csv"].decode().splitlines()[0]
    columns = lambda r: pd.read_csv(io.BytesIO(r["files"]["eval.csv"])).drop(columns="wall_clock_s")  # noqa: E731
    pd.testing.assert_frame_equal(columns(resumed), columns(whole))
    assert _weights(resumed, tmp_path / "a.pt") == _weights(whole, tmp_path / "b.pt")


def _weights(result: dict, path) -> dict:
    """The saved policy's weights of a training cell's result (through the safe checkpoint reader), as lists."""
    from wildsim.train.policy import read_checkpoint

    path.write_bytes(result["files"]["best.pt"])
    return {k: v.tolist() for k, v in read_checkpoint(path)["policy"]["state_dict"].items()}


@pytest.mark.slow
def test_a_scratch_run_that_no_longer_resumes_is_started_again(tmp_path, monkeypatch, capsys):
    params = {"algo": "sac", "args": ["--preset", "paper-single", "--behaviour", "crw", "--total-steps", "400",
                                      "--num-envs", "4", "--eval-every", "400", "--eval-episodes", "1",
                                      "--learning-starts", "100", "--batch-size", "32", "--hidden", "16",
                                      "--set", "world.max_steps=32"]}
    monkeypatch.setenv("WILDSIM_CELL_SCRATCH", str(tmp_path))
    folder = cells.scratch_folder(params["algo"], params["args"])
    folder.mkdir(parents=True)
    (folder / "config.json").write_text("{not json")  # a damaged (or foreign) run
    result = cells.train(params, {})
    assert "cannot resume" in capsys.readouterr().out and result["data"]["summary"]["steps"] >= 400
    assert not folder.parent.exists()
    # While another process runs a try of the same cell, this one fails and leaves that run alone.
    folder.mkdir(parents=True)
    (folder / "config.json").write_text("{}")
    code = (f"import pathlib; from wildsim.eval.paper import cells; cells._claim(pathlib.Path({str(folder.parent)!r}));"
            " input()")
    holder = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and holder.poll() is None:
            try:
                os.close(cells._claim(folder.parent))  # free yet? (the holder may still be starting)
            except RuntimeError:
                break
            time.sleep(0.05)
        with pytest.raises(RuntimeError, match="another try of this training cell is running on this machine"):
            cells.train(params, {})
        assert (folder / "config.json").read_text() == "{}"
    finally:
        holder.communicate(b"\n", timeout=30)
