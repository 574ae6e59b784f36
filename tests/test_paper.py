"""``python -m eval.paper``: the plan's names and errors, the smoke budget producing every table, figure and the
report, re-runs reusing finished cells, and the smoke plan through a real dask scheduler and two workers on
127.0.0.1 (one killed mid-run) giving the local run's results."""

from __future__ import annotations

import json
import struct

import pandas as pd
import pytest
from dask_cluster import run_killing_a_worker

from wildsim.eval import sweep
from wildsim.eval.paper import __main__ as paper_cli
from wildsim.eval.paper import plan as P

TABLES = ("table2.md", "table3.md", "table4.md", "table5.md")
FIGURES = ("training_curves", "pareto", "resource_map", "disturbance_field")


def test_plan_ids_are_stable_and_cells_are_shared():
    a, b = P.plan("smoke"), P.plan("smoke")
    assert sweep.cell_ids(a) == sweep.cell_ids(b)
    names = [c.name for c in a]
    assert len(names) == len(set(names))
    # the one-drone fleet is one cell shared by Tables 3, 4 and 5's single rows; the paper alpha reuses Table 2's run
    assert names.count("fleet/train/mappo/D2-a1/s1") == 1
    pareto = next(c for c in a if c.name == "pareto/eval/ppo/alpha0.55")
    assert pareto.deps == ("synthetic/train/ppo/crw/s1",)
    # a mixed team is dealt at random; homogeneous teams are fixed; every fleet cell spawns spread
    mixed = next(c for c in a if c.name == "fleet/train/mappo/random.D1.D2.D3-a1/s1")
    assert "drones=random:D1,D2,D3" in mixed.params["args"] and "world.drone_spawn=spread" in mixed.params["args"]
    # the paper budget: 3 seeds of 3 learners on 4 models, the paper's steps
    paper = P.plan("paper")
    assert sum(c.name.startswith("synthetic/train/") for c in paper) == 36
    sac = next(c for c in paper if c.name == "synthetic/train/sac/lpoi/s3")
    assert sac.params["args"][sac.params["args"].index("--total-steps") + 1] == "800000"


def test_unknown_budget_experiment_and_cell_are_clear_errors(capsys):
    with pytest.raises(SystemExit):
        paper_cli.main(["--budget", "huge"])
    assert "invalid choice: 'huge' (choose from 'smoke', 'small', 'paper')" in capsys.readouterr().err
    with pytest.raises(SystemExit, match="unknown tables; experiments are synthetic, sensing, fleets, pareto, maps"):
        paper_cli.main(["--budget", "smoke", "--experiments", "synthetic,tables"])
    with pytest.raises(SystemExit, match="no cell starts with it; cells start with figures, fleet, pareto"):
        paper_cli.main(["--budget", "smoke", "--only", "nothing", "--list"])


def test_list_prints_the_plan_and_its_cost_without_running(tmp_path, capsys):
    paper_cli.main(["--budget", "paper", "--list", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert "plan paper: 202 cells (88 training runs, 110 evaluations)" in out and "CPU-hours" in out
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
    paper_cli.main(["--budget", "smoke", "--out", str(out), "--workers", "2"])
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
    findings = json.loads((smoke / "findings.json").read_text())
    assert {f["verdict"] for f in findings} <= {"holds", "does not hold", "inconclusive", "not run"}
    assert len(findings) >= 8 and "## Findings" in report
    # table 2 has every learner with its CI over the two seeds and the paper's rows beside
    t2 = (smoke / "tables/table2.md").read_text()
    assert "| sac | Total reward |" in t2 and "95 % CI over 2 seeds" in t2 and "| sac (paper) |" in t2
    # a re-run reuses every cell
    capsys.readouterr()
    paper_cli.main(["--budget", "smoke", "--out", str(smoke)])
    assert "0 cells run, 60 reused, 0 failed" in capsys.readouterr().out


def _deterministic(result: dict) -> dict:
    """A cell result without its wall-clock measurements."""
    data = json.loads(json.dumps(result["data"]))
    for k in ("wall_clock_s", "env_steps_per_s", "passed_baseline_at_s"):
        data.get("summary", {}).pop(k, None)
    return data


@pytest.mark.slow
def test_the_smoke_plan_through_dask_with_a_worker_killed_matches_the_local_run(smoke, tmp_path):
    cells = P.plan("smoke")
    res, killed = run_killing_a_worker(cells, tmp_path / "dask", tmp_path, after=5)
    assert killed is not None and res.ok and len(res.done) == len(cells)
    for c in cells:
        local = json.loads((smoke / "cells" / c.name / "result.json").read_text())
        remote = json.loads((tmp_path / "dask/cells" / c.name / "result.json").read_text())
        assert remote["id"] == local["id"]
        assert _deterministic(remote) == _deterministic(local), c.name
