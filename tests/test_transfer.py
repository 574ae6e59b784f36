"""Training on recorded tracks (``--animals replay:FOLDER:SPLIT`` of every learner), evaluation on individuals never
seen in training, and the transfer experiment (``eval.transfer``). The track folder is ``conftest.tracks_folder``:
four individuals, two in each split."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from eval import evaluate
from train import common, dqn, mappo, ppo, sac
from wildsim import cli
from wildsim.data.replay import ReplayBank, check_animals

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
                    "--runs", str(tmp_path / "runs"), "--name", "gps"] + TINY)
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
    run = mod.main(argv + ["--animals", f"replay:{tracks_folder}:train", "--runs", str(tmp_path)] + TINY)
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
        cli.run(sac.main, ["--animals", spec, "--runs", str(tmp_path / "runs"), "--no-progress"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --animals") and message in err[0]
    assert not (tmp_path / "runs").exists()  # nothing written


def test_animals_and_behaviour_together_are_refused(tracks_folder, tmp_path):
    with pytest.raises(SystemExit, match="behaviour: 'ee' with --animals"):
        sac.main(["--behaviour", "ee", "--animals", f"replay:{tracks_folder}:train", "--runs", str(tmp_path)])
    with pytest.raises(SystemExit, match="both choose the animals"):
        evaluate.main(["--behaviour", "ee", "--animals", f"replay:{tracks_folder}:test", "--out", str(tmp_path)])


def test_replay_data_is_none_without_the_flag():
    assert common.replay_data(sac.Args()) is None
