"""Training on recorded tracks (``--animals replay:FOLDER:SPLIT`` of every learner), evaluation on individuals never
seen in training, and the transfer experiment (``eval.transfer``). The track folder is ``conftest.tracks_folder``:
four individuals, two in each split."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from wildsim.data.replay import ReplayBank, check_animals
from wildsim.eval import evaluate
from wildsim.tools import cli
from wildsim.train import common, dqn, mappo, ppo, sac

TINY = ["--eval-episodes", "2", "--no-progress", "--set", "world.max_steps=64"]


def test_train_and_test_splits_share_no_individual(tracks_folder):
    train, test = ReplayBank(tracks_folder, "train"), ReplayBank(tracks_folder, "test")
    assert len(train) and len(test)
    assert set(train.individuals).isdisjoint(test.individuals)
    assert set(train.individuals) | set(test.individuals) == set("ABCD")
    manifest = pd.read_parquet(tracks_folder / "manifest.parquet")
    assert (manifest.groupby("individual").split.nunique() == 1).all()  # the split is by individual
    _, info = check_animals(f"replay:{tracks_folder}:test")
    assert info["individuals"] == sorted(set(test.individuals)) and info["episodes"] == len(test)


def test_sac_trains_on_train_tracks_and_is_evaluated_on_test_individuals(tracks_folder, tmp_path, capsys):
    spec = f"replay:{tracks_folder}:train"
    run = sac.main(["--animals", spec, "--total-steps", "256", "--learning-starts", "128", "--num-envs", "4",
                    "--out", str(tmp_path / "runs" / "gps")] + TINY)
    doc = json.loads((run / "config.json").read_text())
    assert doc["args"]["animals"] == spec and doc["args"]["behaviour"] == "replay"
    assert doc["env"]["movement"]["behaviour"] == "replay" and doc["env"]["replay"]["split"] == "train"
    assert doc["data"]["split"] == "train" and doc["data"]["individuals"] == sorted(
        set(ReplayBank(tracks_folder, "train").individuals))
    assert json.loads((run / "summary.json").read_text())["behaviour"] == "replay"
    # --resume reads the flag back from config.json: it continues on the same tracks.
    sac.main(["--resume", str(run), "--total-steps", "320", "--no-progress"])
    assert json.loads((run / "summary.json").read_text())["steps"] == 320
    # Held-out individuals: the test split.
    evaluate.main(["--policy", str(run), "--animals", f"replay:{tracks_folder}:test", "--episodes", "2",
                   "--out", str(tmp_path / "test")])
    cfg = json.loads((tmp_path / "test" / "config.json").read_text())["replay"]
    assert cfg["replay"]["split"] == "test" and cfg["world"]["max_steps"] == 64  # the run's own --set kept
    # Without --animals or --behaviour a run is evaluated on the tracks it was trained on.
    capsys.readouterr()
    evaluate.main(["--policy", str(run), "--episodes", "1", "--out", str(tmp_path / "own")])
    assert f"--animals {spec} (the tracks the run was trained on)" in capsys.readouterr().out
    assert json.loads((tmp_path / "own" / "config.json").read_text())["replay"]["replay"]["split"] == "train"


@pytest.mark.parametrize("mod, argv", [
    (ppo, ["--total-steps", "512", "--num-envs", "16", "--steps-per-env", "32"]),
    (dqn, ["--total-steps", "128", "--learning-starts", "64", "--num-envs", "4"]),
    (mappo, ["--total-steps", "512", "--num-envs", "8", "--steps-per-env", "32", "--epochs", "1"]),
])
def test_every_learner_takes_the_animals_flag(tracks_folder, tmp_path, mod, argv):
    run = mod.main(argv + ["--animals", f"replay:{tracks_folder}:train", "--out", str(tmp_path / "run")] + TINY)
    doc = json.loads((run / "config.json").read_text())
    assert doc["env"]["movement"]["behaviour"] == "replay" and doc["data"]["split"] == "train"
    assert (run / "best.pt").is_file()


@pytest.mark.parametrize("value, message", [
    ("{folder}/nothing:train", "no such folder"),
    ("{folder}:dev", "unknown split 'dev'; the split is train, test or all"),
    ("{tmp}:train", "not a processed track folder"),
    ("{folder}", "give the split, replay:"),
    ("gps:{folder}", "expected replay:<processed folder>"),
])
def test_a_bad_animals_flag_exits_2_naming_it(tracks_folder, tmp_path, capsys, value, message):
    value = value.format(folder=tracks_folder, tmp=tmp_path)
    spec = value if value.startswith("gps:") else f"replay:{value}"
    with pytest.raises(SystemExit) as e:
        cli.run(sac.main, ["--animals", spec, "--out", str(tmp_path / "runs" / "run"), "--no-progress"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --animals") and message in err[0]
    assert not (tmp_path / "runs").exists()  # nothing written


def test_a_split_without_episodes_is_refused(tmp_path, capsys):
    from wildsim.data import movebank

    t = pd.Timestamp("2024-05-01 06:00:00") + pd.to_timedelta(range(400), unit="s")
    rows = [f"{ts:%Y-%m-%d %H:%M:%S},{15.0 + i * 6.0 / 71_700.0:.8f},50.0,A" for i, ts in enumerate(t)]
    (tmp_path / "one.csv").write_text("timestamp,location-long,location-lat,individual-local-identifier\n"
                                      + "\n".join(rows) + "\n")
    movebank.process(tmp_path / "one.csv", tmp_path / "one", movebank.pipeline_config())  # one individual: train
    with pytest.raises(SystemExit) as e:
        cli.run(ppo.main, ["--animals", f"replay:{tmp_path / 'one'}:test", "--out", str(tmp_path / "runs" / "run")])
    assert e.value.code == 2 and "no 'test' episodes in" in capsys.readouterr().err


def test_animals_and_behaviour_together_are_refused(tracks_folder, tmp_path):
    with pytest.raises(SystemExit, match="behaviour: 'ee' with --animals"):
        sac.main(["--behaviour", "ee", "--animals", f"replay:{tracks_folder}:train", "--out", str(tmp_path / "run")])
    with pytest.raises(SystemExit, match="both choose the animals"):
        evaluate.main(["--behaviour", "ee", "--animals", f"replay:{tracks_folder}:test", "--out", str(tmp_path)])


def test_replay_data_is_none_without_the_flag():
    assert common.replay_data(sac.Args()) is None


# ---------------------------------------------------------------------------------------------------
# The transfer experiment.

@pytest.fixture(scope="module")
def fitted(tracks_folder, tmp_path_factory):
    """A fitted preset of the track folder's train split (a small fit: its numbers do not matter here)."""
    from wildsim.data import fit

    out = tmp_path_factory.mktemp("fit") / "fitted.json"
    cfg = fit.FitConfig(sim_steps=500, sim_paths=2, search_paths=50, motion_rounds=2, speed_rounds=1, poi_eps_m=50)
    fit.run(tracks_folder, out, cfg)
    return out


def test_the_transfer_plan_of_each_budget():
    from wildsim.eval import transfer

    runs = transfer.plan("pigeons", "data/p", "pigeon_fitted", "crw", transfer.BUDGETS["paper"], seed=1)
    assert list(runs)[:6] == ["dqn-crw", "dqn-ee", "dqn-poi", "dqn-lpoi", "dqn-fitted", "ppo-crw"]
    assert [k for k in runs if k.endswith("-gps")] == ["sac-gps"]  # SAC alone trains on the GPS tracks
    assert runs["sac-gps"][1]["animals"] == "replay:data/p:train"
    assert runs["ppo-fitted"][1]["set"] == ["species=pigeon_fitted"] and runs["ppo-fitted"][1]["behaviour"] == "crw"
    assert transfer.BUDGETS["paper"].steps == {  # the learners' defaults, the paper's budgets
        "dqn": dqn.Args().total_steps, "ppo": ppo.Args().total_steps, "sac": sac.Args().total_steps}
    assert transfer.run_folder(Path("r"), "sac-crw", "bats") == Path("r/sac_crw")  # shared by the datasets
    assert transfer.run_folder(Path("r"), "sac-gps", "bats") == Path("r/sac_gps-bats")


@pytest.mark.slow
def test_transfer_command_trains_evaluates_on_test_individuals_and_reuses(tracks_folder, fitted, tmp_path):
    from wildsim.eval import transfer

    argv = ["--data", str(tracks_folder), "--fitted", str(fitted), "--budget", "smoke", "--dataset", "tiny",
            "--runs-out", str(tmp_path / "runs"), "--out", str(tmp_path / "out")]
    doc = transfer.main(argv)
    assert set(doc["runs"]) == {"sac-crw", "sac-ee", "sac-poi", "sac-lpoi", "sac-fitted", "sac-gps"}
    assert doc["test"]["individuals"] == sorted(set(ReplayBank(tracks_folder, "test").individuals))
    assert set(doc["test"]["individuals"]).isdisjoint(doc["train"]["individuals"])
    gps = json.loads((tmp_path / "runs" / "sac_gps-tiny" / "config.json").read_text())
    assert gps["data"]["split"] == "train" and gps["env"]["world"]["max_steps"] == 64
    text = (tmp_path / "out" / "transfer.md").read_text()
    assert "Budget `smoke`: SAC 256 env steps per run" in text and "| SAC | GPS tracks (train split) |" in text
    assert "| Rule-based | - |" in text and "Wilcoxon" in text
    episodes = pd.read_csv(tmp_path / "out" / "episodes.csv")
    assert len(episodes) == 7 * 3 and (episodes.groupby("policy").seed.apply(list) == [[42, 43, 44]] * 7).all()
    assert (episodes.length == 64).all()  # evaluated with the budget's env overrides
    assert set(doc["paired_tests"]["sac_gps_vs"]) == {"sac-crw", "sac-ee", "sac-poi", "sac-lpoi", "sac-fitted"}
    mtime = (tmp_path / "runs" / "sac_crw" / "best.pt").stat().st_mtime
    again = transfer.main(argv)  # finished runs are reused, not retrained; same episodes, same numbers
    assert (tmp_path / "runs" / "sac_crw" / "best.pt").stat().st_mtime == mtime
    assert again["summary"] == doc["summary"]


def test_transfer_refuses_a_preset_of_other_data_or_split(tracks_folder, fitted, tmp_path):
    from wildsim.eval import transfer

    argv = ["--data", str(tracks_folder), "--budget", "smoke", "--runs-out", str(tmp_path), "--out", str(tmp_path)]
    with pytest.raises(SystemExit, match="--fitted pigeon_fitted: fitted on another file"):
        transfer.main(argv + ["--fitted", "pigeon_fitted"])
    preset = json.loads(fitted.read_text())
    preset["fit"]["split"] = "all"
    (tmp_path / "all.json").write_text(json.dumps(preset))
    with pytest.raises(SystemExit, match="fitted on the 'all' split, which holds test individuals"):
        transfer.main(argv + ["--fitted", str(tmp_path / "all.json")])
    with pytest.raises(SystemExit, match="--data replay:.*nothing:test: no such folder"):
        transfer.main(["--data", str(tmp_path / "nothing"), "--fitted", str(fitted)])


def test_a_run_folder_trained_otherwise_is_refused(tracks_folder, tmp_path):
    from wildsim.eval.runs import train_run

    run = sac.main(["--total-steps", "64", "--learning-starts", "32", "--num-envs", "4",
                    "--out", str(tmp_path / "sac_crw")] + TINY)
    with pytest.raises(SystemExit, match=r"trained with other settings \(behaviour: behaviour='crw'\)"):
        train_run("sac", run, 64, {"behaviour": "ee"})
    assert train_run("sac", run, 64, {"behaviour": "crw", "set": ["world.max_steps=64"]})["steps"] == 64  # reused
