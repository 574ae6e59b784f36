"""Smoke tests of the command-line tools with tiny budgets."""

import json

import numpy as np
import pandas as pd
import pytest

from wildsim.config import resolve
from wildsim.eval import evaluate as ev
from wildsim.policies import baselines
from wildsim.tools import baseline_grid, bench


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
    with pytest.raises(SystemExit) as e:
        ev.main(["--behaviour", "zigzag", "--episodes", "1", "--out", str(tmp_path)])
    assert e.value.code == 2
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
    monkeypatch.setattr(baseline_grid, "grid_points", lambda: two)
    out = tmp_path / "best.json"
    baseline_grid.main(["--episodes", "1", "--out", str(out)])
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


def test_bench_engines_writes_json_comparing_them_in_alternating_windows(tmp_path):
    out = tmp_path / "e.json"
    res = bench.main(["--engines", "numpy", "numba", "--envs", "2", "--seconds", "0.05", "--repeats", "2",
                      "--out", str(out)])
    saved = json.loads(out.read_text())
    (row,) = saved["envs"]
    assert [x["engine"] for x in row["engines"]] == ["numpy", "numba"] and row["baseline_engine"] == "numpy"
    assert all(len(x["windows"]) == 2 and x["env_steps_per_s"] > 0 for x in res["envs"][0]["engines"])
    assert row["engines"][0]["ratio_to_baseline"] == 1.0
    with pytest.raises(SystemExit):
        bench.main(["--engines", "numba", "--fidelity", "dynamic", "--out", str(out)])


def test_bench_landscapes_writes_json_with_each_thread_count(tmp_path):
    out = tmp_path / "t.json"
    bench.main(["--landscapes", "savanna", "--envs", "2", "--seconds", "0.05", "--repeats", "1", "--threads", "1", "2",
                "--out", str(out)])
    saved = json.loads(out.read_text())
    worlds = saved["envs"][0]["worlds"]
    assert [(w["world"], w["n_threads"]) for w in worlds] == [("flat", 1), ("savanna", 1), ("savanna@2", 2)]
    assert all(w["env_steps_per_s"] > 0 for w in worlds) and saved["benchmark"].endswith("--threads 1 2")
    assert worlds[1]["trees"] > 0 and worlds[0]["trees"] == 0
    assert worlds[0]["rays_per_step"] is None  # flat: one ray per pair, no terrain to prove rays against
    rays = worlds[1]["rays_per_step"]
    assert set(rays) == {"proved", "cast_without_terrain", "cast_with_terrain"} and all(v >= 0 for v in rays.values())
    # On two drones' preset: the actions fit the fleet, and the static parts of the rays are counted too.
    bench.main(["--landscapes", "savanna", "--preset", "paper-multi", "--envs", "2", "--seconds", "0.05", "--repeats",
                "1", "--out", str(out)])
    saved = json.loads(out.read_text())
    assert saved["benchmark"].endswith("--preset paper-multi") and saved["envs"][0]["drones"] == 2
    assert saved["envs"][0]["worlds"][1]["rays_per_step"] is not None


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
                                    "train.sac", "train.dqn", "train.mappo", "train.bench", "wildsim.tools.bench",
                                    "wildsim.tools.baseline_grid", "eval.agree", "train.torchrl_ppo",
                                    "eval.choose_alpha"])
def test_every_command_runs_as_a_module(module):
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "usage" in out.stdout.lower(), out.stderr[-500:]


def test_train_bench_budgets_override_the_defaults():
    from wildsim.train import bench as train_bench

    assert train_bench.parse_budgets(["sac=5"]) == train_bench.BUDGETS | {"sac": 5}
    assert train_bench.parse_budgets(["ppo=20000"], only=True) == {"ppo": 20000}  # only the learners named
    assert train_bench.parse_budgets(["ppo=20", "sac"], only=True) == {"ppo": 20, "sac": train_bench.BUDGETS["sac"]}
    assert train_bench.parse_budgets([], only=True) == train_bench.BUDGETS
    with pytest.raises(SystemExit, match="expected ALGO=STEPS"):
        train_bench.parse_budgets(["sac"])  # a budget is needed where the items only override
    with pytest.raises(SystemExit, match="expected ALGO=STEPS"):
        train_bench.parse_budgets(["a2c=5"])
    with pytest.raises(SystemExit, match="--budget 'ppo=many'"):
        train_bench.parse_budgets(["ppo=many"], {"ppo": 1}, "--budget")


HELP_DEFAULTS = {  # every tool, and a default its --help must show
    "wildsim.train.ppo": "(default: 2000000)", "wildsim.train.sac": "(default: 800000)",
    "wildsim.train.dqn": "(default: branch-mean)", "wildsim.train.mappo": "(default: paper-multi)",
    "wildsim.train.bench": "(default: every one", "wildsim.eval.evaluate": "(default: 42)",
    "wildsim.eval.video": "(default: episode.mp4)", "wildsim.eval.view": "(default: chase)",
    "wildsim.eval.main": "(default: outputs/main)", "wildsim.eval.table2": "(default: runs/table2)",
    "wildsim.eval.fidelity": "(default: 50)", "wildsim.eval.transfer": "(default: small)", "wildsim.eval.docs": None,
    "wildsim.eval.paper.__main__": "(default: local)", "wildsim.tools.bench": "(default: 15)",
    "wildsim.tools.baseline_grid": "(default: 1000)", "wildsim.data.ingest": "(default: flying)",
    "wildsim.data.fit": "(default train)", "wildsim.data.bench": "(default: 3)",
    "wildsim.train.torchrl_ppo": "(default: 200000)",
    "wildsim.eval.choose_alpha": "(default: distance_reward)",
}


@pytest.mark.parametrize("module", sorted(HELP_DEFAULTS))
def test_every_tool_shows_its_defaults_in_help(module, capsys):
    import importlib

    with pytest.raises(SystemExit) as e:
        importlib.import_module(module).main(["--help"])
    assert e.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    prog = module.removesuffix(".__main__")  # named as called from Python: its module
    assert out.startswith(f"usage: python -m {prog} ") and "--help" in out
    if HELP_DEFAULTS[module]:
        assert HELP_DEFAULTS[module] in out


SIMULATOR_TOOLS = ("wildsim.train.ppo", "wildsim.train.sac", "wildsim.train.dqn", "wildsim.train.mappo",
                   "wildsim.eval.evaluate", "wildsim.eval.video", "wildsim.eval.view", "wildsim.eval.main",
                   "wildsim.eval.table2", "wildsim.eval.fidelity", "wildsim.eval.transfer", "wildsim.tools.bench",
                   "wildsim.tools.baseline_grid")


@pytest.mark.parametrize("module", SIMULATOR_TOOLS)
def test_every_tool_that_builds_a_simulator_speaks_the_shared_flags(module, capsys):
    import importlib

    with pytest.raises(SystemExit):
        importlib.import_module(module).main(["--help"])
    out = capsys.readouterr().out
    assert "--set [KEY=VALUE ...]" in out
    assert "--out PATH" in out or module == "wildsim.eval.view"  # the viewer writes nothing
    for old in ("--runs ", "--name ", "--behaviours", "--first-seed"):  # the renamed ones are hidden
        assert old not in out, old
    if module not in ("wildsim.eval.main", "wildsim.tools.bench"):
        assert "--seed N" in out
    if module not in ("wildsim.eval.main", "wildsim.eval.transfer", "wildsim.tools.bench"):
        assert "--behaviour " in out


def test_a_learner_takes_every_field_as_a_flag_with_its_type():
    from wildsim.tools import cli
    from wildsim.train import dqn, ppo

    argv = ["--hidden", "8", "16", "--set", "a=1", "b=2", "--no-progress", "--distribution", "gaussian", "--lr",
            "0.001", "--out", "x/y"]
    args = cli.parse_dataclass(ppo.Args, argv, "wildsim.train.ppo")
    assert args.hidden == (8, 16) and args.set == ("a=1", "b=2") and args.progress is False
    assert args.distribution == "gaussian" and args.lr == 0.001 and str(args.out) == "x/y" and args.resume is None
    assert cli.parse_dataclass(dqn.Args, [], "wildsim.train.dqn") == dqn.Args()  # the dataclass defaults
    assert cli.field_docs(ppo.Args)["clip"] == "PPO ratio clip (also the value clip)"
    assert "run seed" in cli.field_docs(ppo.Args)["seed"]  # a base class's field


def test_evaluate_records_the_command_overrides_and_data(tmp_path):
    argv = ["--episodes", "1", "--behaviour", "crw", "--out", str(tmp_path), "--set", "world.max_steps=8"]
    ev.main(argv)
    record = json.loads((tmp_path / "summary.json").read_text())["invocation"]
    assert record == {"command": "python -m wildsim.eval.evaluate " + " ".join(argv), "set": ["world.max_steps=8"],
                      "data": []}
    assert f"Command: `python -m wildsim.eval.evaluate {' '.join(argv)}`" in (tmp_path / "summary.md").read_text()
    ev.main(["--compare", "baseline", "b2=baseline", "--episodes", "1", "--out", str(tmp_path / "c"), "--set",
             "world.max_steps=8"])
    assert json.loads((tmp_path / "c" / "compare.json").read_text())["invocation"]["set"] == ["world.max_steps=8"]


def test_a_learner_records_its_command_in_config_and_summary(tmp_path):
    from wildsim.train import sac

    argv = ["--total-steps", "32", "--learning-starts", "16", "--num-envs", "4", "--eval-episodes", "1",
            "--eval-every", "32", "--hidden", "8", "--set", "world.max_steps=16", "--out", str(tmp_path / "run"),
            "--no-progress"]
    run = sac.main(argv)
    assert run == tmp_path / "run"
    command = "python -m wildsim.train.sac " + " ".join(argv)
    config = json.loads((run / "config.json").read_text())
    assert config["invocation"] == {"command": command, "set": ["world.max_steps=16"], "data": []}
    assert config["args"]["out"] == str(tmp_path / "run") and "runs" not in config["args"]
    assert json.loads((run / "summary.json").read_text())["invocation"]["command"] == command
    with pytest.raises(SystemExit, match="exists; continue its run with --resume"):
        sac.main(argv)


def test_video_episode_i_is_evaluate_episode_i():
    """``eval.video --episode I`` starts from the state of ``eval.evaluate``'s episode I (seed --seed + I)."""
    from wildsim.eval import video
    from wildsim.sim import evaluation
    from wildsim.sim.simulator import Simulator

    cfg = resolve("paper-single", behaviour="crw", **{"world.max_steps": 30})
    args = video.parse_args(["--episode", "3"])
    assert (args.seed, args.episode) == (42, 3) and video.episode_seed(args.seed, args.episode) == 45
    batch = Simulator(cfg, n_envs=4, seed=42)  # as wildsim.sim.evaluation.run_episodes builds eval.evaluate's episodes
    one = Simulator(cfg, n_envs=1, seed=45, autoreset=False)  # as render.record_episode builds the video's
    for a, b in ((one.drones.pos, batch.drones.pos), (one.animals.pos, batch.animals.pos),
                 (one.drones.vel, batch.drones.vel)):
        np.testing.assert_array_equal(a[0], b[3])
    policy = baselines.policy(cfg)
    four = evaluation.run_episodes(cfg, policy, 4, first_seed=42)
    alone = evaluation.run_episodes(cfg, policy, 1, first_seed=45)
    assert (four.episode[3], four.seed[3]) == (3, 45)
    assert four.iloc[3].total_reward == alone.iloc[0].total_reward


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
