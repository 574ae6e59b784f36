"""Smoke tests of the command-line tools with tiny budgets."""

import json

import pandas as pd
import pytest

from wildsim import baselines, bench
from wildsim.config import resolve
from wildsim.eval import evaluate as ev


def test_evaluate_cli_writes_parquet_and_summary(tmp_path, capsys):
    ev.main(["--policy", "baseline", "--behaviour", "crw,lpoi", "--episodes", "2", "--out", str(tmp_path),
             "--set", "world.max_steps=40"])
    df = pd.read_parquet(tmp_path / "episodes.parquet")
    assert len(df) == 4 and set(df.behaviour) == {"crw", "lpoi"} and list(df.seed[:2]) == [42, 43]
    assert "Total reward" in (tmp_path / "summary.md").read_text()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["crw"]["mean"]["length"] == 40.0
    assert "Disturbance penalty" in capsys.readouterr().out


def test_evaluate_cli_rejects_unknown_policy_and_behaviour(tmp_path):
    with pytest.raises(SystemExit, match="no such run folder or checkpoint"):
        ev.main(["--policy", "nope", "--episodes", "1", "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="behaviour"):
        ev.main(["--behaviour", "zigzag", "--episodes", "1", "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="unknown config key"):
        ev.main(["--episodes", "1", "--out", str(tmp_path), "--set", "reward.alfa=0.5"])


def test_same_seeds_give_same_metrics(tmp_path):
    cfg = resolve("paper-single", **{"world.max_steps": 60})
    a = ev.evaluation.run_episodes(cfg, ev.load_policy("baseline", cfg), 3)
    b = ev.evaluation.run_episodes(cfg, ev.load_policy("baseline", cfg), 3, batch=1)
    pd.testing.assert_frame_equal(a, b)


def test_grid_search_has_189_points_and_ranks(tmp_path):
    assert len(baselines.grid_points()) == 189
    cfg = resolve("paper-single", **{"world.max_steps": 30})
    pts = baselines.grid_points()[:3]
    table = baselines.grid_search(cfg, episodes=2, points=pts)
    assert len(table) == 3 and table.total_reward.is_monotonic_decreasing


def test_grid_search_cli_saves_loadable_params(tmp_path, monkeypatch):
    two = [baselines.BaselineParams(ratio=0.4), baselines.BaselineParams(ratio=0.6)]
    monkeypatch.setattr(baselines, "grid_points", lambda: two)
    out = tmp_path / "best.json"
    baselines.main(["--episodes", "1", "--out", str(out)])
    p = baselines.BaselineParams.load(out)
    assert p.ratio in (0.4, 0.6)
    with pytest.raises(ValueError, match="baseline params file"):
        baselines.BaselineParams.load(tmp_path / "missing.json")


def test_bench_writes_json(tmp_path):
    out = tmp_path / "b.json"
    res = bench.main(["--envs", "2", "--seconds", "0.05", "--repeats", "1", "--out", str(out)])
    saved = json.loads(out.read_text())
    assert saved["envs"][0]["n_envs"] == 2 and res["envs"][0]["with_rays"]["env_steps_per_s"] > 0
    assert res["envs"][0]["ratio_with_to_without"] > 0


def test_bench_dynamic_writes_json(tmp_path):
    out = tmp_path / "d.json"
    res = bench.main(["--fidelity", "dynamic", "--envs", "2", "--seconds", "0.05", "--repeats", "1", "--threads", "1",
                      "--out", str(out)])
    r = json.loads(out.read_text())["envs"][0]
    assert r["n_envs"] == 2 and r["physics_steps_per_env_step"] == 20 and r["control_updates_per_env_step"] == 10
    assert r["physical_limit_env_steps_per_s"] == pytest.approx(r["raw_mj_steps_per_s"] / 20)
    assert 0 < res["envs"][0]["fraction_of_physical_limit"] < 1.5


def test_fidelity_cli_compares_both_fidelities(tmp_path, capsys):
    from wildsim.eval import fidelity

    fidelity.main(["--episodes", "2", "--out", str(tmp_path), "--threads", "1", "--set", "world.max_steps=120"])
    table = (tmp_path / "table.md").read_text()
    for row in ("Total reward", "Velocity tracking error, RMS", "Camera attitude error, 95th pct", "Throughput",
                "Time to reach a commanded speed", "drifting apart"):
        assert row in table, row
    res = json.loads((tmp_path / "fidelity.json").read_text())
    kin, dyn = res["kinematic"], res["dynamic"]
    assert kin["velocity_error"]["rms"] < 1e-9 and kin["camera_error_deg"]["rms"] < 1e-4  # no wind: exact
    assert dyn["velocity_error"]["rms"] > 0.0 and dyn["camera_error_deg"]["rms"] > 0.0
    steps = {s["speed"]: s for s in res["step_response"]["dynamic"]}
    assert steps[10.0]["time_to_within_10pct_s"] <= 2.0 and steps[10.0]["overshoot_pct"] < 20.0
    assert all(s["time_to_within_10pct_s"] == pytest.approx(0.1) for s in res["step_response"]["kinematic"])
    assert res["divergence"][0]["t_s"] == 1.0 and res["divergence"][0]["median_m"] > 0.0
    df = pd.read_parquet(tmp_path / "episodes.parquet")
    assert sorted(df.fidelity.unique()) == ["dynamic", "kinematic"] and list(df.seed[:2]) == [42, 43]
    for png in ("trajectories.png", "tracking_error.png", "divergence.png"):
        assert (tmp_path / png).stat().st_size > 1000
    with pytest.raises(SystemExit, match="both fidelities"):
        fidelity.main(["--episodes", "1", "--out", str(tmp_path), "--set", "fidelity=dynamic"])
    with pytest.raises(SystemExit, match="unknown config key"):
        fidelity.main(["--episodes", "1", "--out", str(tmp_path), "--set", "dynamics.kp=3"])


@pytest.mark.parametrize("module", ["eval.main", "eval.evaluate", "eval.video", "eval.view", "eval.table2",
                                    "eval.fidelity", "eval.transfer", "eval.paper", "train.ppo",
                                    "train.sac", "train.dqn", "train.mappo", "train.bench", "wildsim.bench",
                                    "wildsim.baselines"])
def test_every_command_runs_as_a_module(module):
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "usage" in out.stdout.lower(), out.stderr[-500:]


def test_train_bench_budgets_override_the_defaults():
    from wildsim.train import bench as train_bench

    assert train_bench.parse_budgets(["sac=5"]) == train_bench.BUDGETS | {"sac": 5}
    with pytest.raises(SystemExit, match="expected ALGO=STEPS"):
        train_bench.parse_budgets(["a2c=5"])
    with pytest.raises(SystemExit, match="--budget 'ppo=many'"):
        train_bench.parse_budgets(["ppo=many"], {"ppo": 1}, "--budget")


def test_fidelity_plots_name_their_setting_and_the_bar_reaches_its_total(tmp_path, capsys):
    import re

    from PIL import Image

    from wildsim.eval import fidelity

    fidelity.main(["--episodes", "2", "--out", str(tmp_path), "--threads", "1", "--set", "world.max_steps=40",
                   "wind.kind=constant"])
    err = capsys.readouterr().err
    assert re.findall(r"fidelity baseline crw: +\d+%\|[^|]*\| *(\d+)/(\d+)", err)[-1] == ("4", "4")
    want = "baseline on paper-single, CRW, 2 episodes (seeds 42..43)"
    titles = {png: Image.open(tmp_path / png).text["Title"]
              for png in ("trajectories.png", "tracking_error.png", "divergence.png")}
    for png, title in titles.items():
        assert want in title and "wind.kind=constant" in title and "world.max_steps=40" in title, (png, title)
    assert len(set(titles.values())) == 3  # each says what it shows
    assert fidelity.setting("runs/ppo", "paper-single", "ee", 50, 42, {}) == \
        "runs/ppo on paper-single, EE, 50 episodes (seeds 42..91)"


def test_bench_compares_thread_counts_in_alternating_windows_and_its_bar_reaches_its_total(tmp_path, capsys):
    import re

    out = tmp_path / "t.json"
    res = bench.main(["--fidelity", "dynamic", "--envs", "2", "--seconds", "0.05", "--repeats", "2", "--threads", "1",
                      "2", "--out", str(out)])
    (tc,) = json.loads(out.read_text())["thread_counts"]
    assert tc["n_envs"] == 2 and [t["n_threads"] for t in tc["threads"]] == [1, 2] and tc["baseline_threads"] == 1
    assert all(len(t["windows"]) == 2 and t["env_steps_per_s"] > 0 for t in tc["threads"])
    assert tc["threads"][0]["ratio_to_baseline"] == 1.0 and res["thread_counts"] == [tc]
    assert re.findall(r"bench dynamic: +\d+%\|[^|]*\| *(\d+)/(\d+)", capsys.readouterr().err)[-1] == ("4", "4")
    bench.main(["--envs", "2", "--seconds", "0.05", "--repeats", "1", "--out", str(tmp_path / "k.json")])
    assert re.findall(r"bench kinematic: +\d+%\|[^|]*\| *(\d+)/(\d+)", capsys.readouterr().err)[-1] == ("3", "3")
