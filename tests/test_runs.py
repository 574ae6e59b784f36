"""Run folders under stress: interrupts, two writers, runs killed early, edited configs, bad arguments.

Each test here failed on the code before it (a traceback, a lost run, or silently wrong results)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from wildsim.config import ConfigError
from wildsim.eval import evaluate
from wildsim.train import common, ppo, sac, toy
from wildsim.train.checkpoint import load_checkpoint
from wildsim.train.policy import read_checkpoint


def _args(runs, **kw) -> sac.Args:
    base = dict(total_steps=800, num_envs=4, eval_every=400, save_every=400, eval_episodes=2, learning_starts=100,
                batch_size=32, hidden=(16,), out=runs / "run", progress=False)
    return sac.Args(**base | kw)


def _weights(path) -> dict:
    return read_checkpoint(path)["policy"]["state_dict"]


def _same(a, b) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


class _SignalAt(toy.ToyReach):
    """Sends this process ``SIG`` at its ``AT``-th step, as a user's Ctrl-C or a scheduler's SIGTERM would."""

    SIG, AT, calls = signal.SIGINT, 37, 0

    def step(self, action):
        type(self).calls += 1
        if type(self).calls == self.AT:
            os.kill(os.getpid(), self.SIG)
        return super().step(action)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_writes_last_pt_and_the_resumed_run_matches_an_uninterrupted_one(tmp_path, sig):
    full = sac.train(_args(tmp_path / "full"), task=toy.ToyReach)
    task = type("Task", (_SignalAt,), {"SIG": sig, "calls": 0})
    with pytest.raises(common.Interrupted, match=f"{sig.name} at step 148: wrote .*last.pt; continue with --resume"):
        sac.train(_args(tmp_path / "cut"), task=task)
    cut = tmp_path / "cut" / "run"
    assert load_checkpoint(cut / "last.pt")["step"] == 37 * 4  # no step lost
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handlers given back
    sac.train(sac.Args(resume=cut, progress=False), task=toy.ToyReach)
    assert _same(_weights(cut / "last.pt"), _weights(full / "last.pt"))
    assert (cut / "eval.csv").read_text().count("\n") == (full / "eval.csv").read_text().count("\n")


def test_the_cli_exits_130_with_a_message_after_an_interrupt(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(_SignalAt, "calls", 0)
    with pytest.raises(SystemExit) as e:
        common.run_main(lambda a: sac.train(a, task=_SignalAt), _args(tmp_path))
    assert e.value.code == 130
    assert "interrupted: SIGINT at step" in capsys.readouterr().err


def test_a_second_writer_is_refused_naming_the_holder(tmp_path):
    run = sac.train(_args(tmp_path), task=toy.ToyReach)
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from pathlib import Path; from wildsim.train.common import lock_run_folder; "
        f"lock_run_folder(Path({str(run)!r})); print('locked', flush=True); time.sleep(60)")],
        stdout=subprocess.PIPE, text=True, cwd=os.getcwd())
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(ConfigError, match=f"in use by process {holder.pid} on"):
            sac.train(sac.Args(resume=run, total_steps=1200, progress=False), task=toy.ToyReach)
    finally:
        holder.kill()
        holder.wait()
    sac.train(sac.Args(resume=run, total_steps=1200, progress=False), task=toy.ToyReach)  # the lock went with it
    assert load_checkpoint(run / "last.pt")["step"] == 1200


def test_a_run_killed_before_its_first_last_pt_is_restarted_under_its_name(tmp_path, monkeypatch):
    class _Killed(Exception):
        pass

    def die(self, policy, state):
        raise _Killed

    monkeypatch.setattr(common.Run, "save_last", die)
    with pytest.raises(_Killed):
        sac.train(_args(tmp_path / "cut", eval_every=200), task=toy.ToyReach)
    monkeypatch.undo()
    cut = tmp_path / "cut" / "run"
    assert not (cut / "last.pt").exists() and (cut / "best.pt").exists()
    sac.train(sac.Args(resume=cut, progress=False), task=toy.ToyReach)
    fresh = sac.train(_args(tmp_path / "fresh", eval_every=200), task=toy.ToyReach)
    assert _same(_weights(cut / "last.pt"), _weights(fresh / "last.pt"))
    assert (cut / "eval.csv").read_text().splitlines()[1:] != []


def test_an_existing_out_is_refused_and_default_names_never_collide(tmp_path, monkeypatch):
    sac.train(_args(tmp_path), task=toy.ToyReach)
    with pytest.raises(SystemExit, match="out: .*run exists; continue its run with --resume .*run, or choose another"):
        common.run_main(lambda a: sac.train(a, task=toy.ToyReach), _args(tmp_path))
    (tmp_path / "empty").mkdir()
    assert sac.train(_args(tmp_path, out=tmp_path / "empty", total_steps=8, eval_every=8, save_every=8),
                     task=toy.ToyReach) == tmp_path / "empty"  # an empty folder is used
    monkeypatch.setattr(common, "RUNS", tmp_path / "runs")  # the default parent of run folders
    monkeypatch.setattr(time, "strftime", lambda fmt: "20261216-000000")  # both start in the same second
    a = sac.train(_args(tmp_path, out=None, total_steps=8, eval_every=8, save_every=8), task=toy.ToyReach)
    b = sac.train(_args(tmp_path, out=None, total_steps=8, eval_every=8, save_every=8), task=toy.ToyReach)
    assert a != b and a.name + "-2" == b.name and a.parent == tmp_path / "runs"


def test_divergence_before_any_checkpoint_says_so(tmp_path):
    class Poisoned(toy.ToyReach):
        def step(self, action):
            obs, rew, term, trunc, info = super().step(action)
            return obs, rew * np.nan, term, trunc, info

    with pytest.raises(common.TrainingDiverged, match="no checkpoint was written before it"):
        sac.train(_args(tmp_path, save_every=10**6, eval_every=10**6, learning_starts=8), task=Poisoned)


def test_an_edited_config_json_is_refused_on_resume_and_on_evaluation(tmp_path):
    run = ppo.train(ppo.Args(total_steps=1024, num_envs=16, steps_per_env=32, minibatch=128, eval_every=1024,
                             eval_episodes=1, out=tmp_path / "run", progress=False))
    doc = json.loads((run / "config.json").read_text())
    doc["args"]["set"] = ["reward.weights=0,1,0,0"]
    (run / "config.json").write_text(json.dumps(doc, indent=2))
    with pytest.raises(ConfigError, match="config.json: edited after the run was created"):
        ppo.train(ppo.Args(resume=run, progress=False))
    with pytest.raises(SystemExit, match="config.json: edited after the run was created"):
        evaluate.main(["--policy", str(run), "--episodes", "1", "--out", str(tmp_path / "ev")])


@pytest.mark.parametrize("flags, message", [
    (["--minibatch", "0"], "minibatch: must be >= 1"),
    (["--steps-per-env", "0"], "steps_per_env: must be >= 1"),
    (["--lr", "nan"], "lr: must be finite"),
    (["--lr", "0"], r"lr: must be in \(0, 1\]"),
    (["--gamma", "1.5"], r"gamma: must be in \(0, 1\]"),
    (["--seed", "-1"], "seed: must be >= 0"),
    (["--num-envs", "1000000000"], "num_envs: must be in 1..65536"),
    (["--hidden", "0"], "hidden: must be one or more layer sizes"),
    (["--lam", "-0.5"], r"lam: must be in \[0, 1\]"),
])
def test_bad_training_arguments_give_one_line_naming_the_field(tmp_path, flags, message):
    with pytest.raises(SystemExit, match=f"config error: {message}"):
        ppo.main(["--total-steps", "512", "--out", str(tmp_path / "run"), "--no-progress"] + flags)
    assert not any(tmp_path.iterdir())  # nothing written


def test_buffer_and_batch_sizes_are_checked(tmp_path):
    with pytest.raises(SystemExit, match="buffer_size: must be in 1..50,000,000"):
        sac.main(["--buffer-size", str(10**10), "--out", str(tmp_path / "run"), "--no-progress"])
    with pytest.raises(SystemExit, match="batch_size: 512 is larger than buffer_size 100"):
        sac.main(["--buffer-size", "100", "--batch-size", "512", "--out", str(tmp_path / "run"), "--no-progress"])


def test_a_full_disk_during_a_checkpoint_is_one_line_and_the_run_resumes(tmp_path, monkeypatch):
    import errno

    from wildsim.train import checkpoint

    real = torch.save
    calls = {"n": 0}

    def fills_the_disk(obj, f, *a, **kw):
        calls["n"] += 1
        if calls["n"] == 3:  # last.pt at step 800 (after last.pt at 400 and the final best.pt went through)
            f.write(b"\0" * 1024)
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(obj, f, *a, **kw)

    monkeypatch.setattr(checkpoint.torch, "save", fills_the_disk)
    with pytest.raises(SystemExit, match="I/O error: .*No space left on device"):
        common.run_main(lambda a: sac.train(a, task=toy.ToyReach), _args(tmp_path, eval_every=10**6))
    monkeypatch.undo()
    run = tmp_path / "run"
    assert sorted(p.name for p in run.iterdir() if p.name.startswith(".") and p.name != ".lock") == []
    assert load_checkpoint(run / "last.pt")["step"] == 400
    sac.train(sac.Args(resume=run, progress=False), task=toy.ToyReach)
    assert load_checkpoint(run / "last.pt")["step"] == 800


def test_one_bar_over_training_runs_reaches_the_sum_of_their_budgets(tmp_path, capsys):
    import re
    from pathlib import Path

    from wildsim.train.progress import steps_done, train_all

    def fake(run: Path, steps: int, over: int = 0):
        def train() -> dict:
            run.mkdir(parents=True, exist_ok=True)
            for s in range(0, steps + over + 1, 50):  # eval.csv rows as a run writes them
                (run / "eval.csv").write_text("step,wall_clock_s,total_reward\n" + f"{s},1.0,0.5\n")
                time.sleep(0.01)
            return {"steps": steps + over, "run": run.name}
        return train

    jobs = [(fake(tmp_path / "a", 100), tmp_path / "a", 100), (fake(tmp_path / "b", 200, over=50), tmp_path / "b", 200)]
    out = train_all(jobs, workers=2, desc="runs", poll_s=0.01)
    assert [o["run"] for o in out] == ["a", "b"]
    assert steps_done(tmp_path / "b") == 250 and steps_done(tmp_path / "missing") == 0
    bars = re.findall(r"runs: +\d+%\|[^|]*\| *(\d+)/(\d+)", capsys.readouterr().err)
    assert bars[-1] == ("300", "300")  # a run past its budget counts its budget: the bar ends at its total
    assert all(int(n) <= int(t) for n, t in bars)


def test_resume_refuses_a_config_replaced_and_re_hashed(tmp_path):
    # An edited config.json (another learning rate) with its digest recomputed passes its own check, but the
    # checkpoint recorded the digest of the config it was trained under: --resume refuses it, naming the file.
    run = sac.train(_args(tmp_path), task=toy.ToyReach)
    doc = json.loads((run / "config.json").read_text())
    doc["args"]["lr"] = 0.01
    doc["sha256"] = common.config_digest(doc)
    (run / "config.json").write_text(json.dumps(doc, indent=2) + "\n")
    before = (run / "last.pt").read_bytes()
    with pytest.raises(ConfigError, match=r"config\.json is not the config .*last\.pt was trained under"):
        sac.train(sac.Args(resume=run, total_steps=1200, progress=False), task=toy.ToyReach)
    assert (run / "last.pt").read_bytes() == before  # nothing lost


def test_a_real_failed_checkpoint_write_is_one_line_and_exit_2(tmp_path):
    # No monkeypatching: the process may write no file beyond 64 KB (RLIMIT_FSIZE, as a full disk would stop it;
    # SIGXFSZ ignored so the write fails with EFBIG), so torch's own zip writer fails on the first checkpoint.
    code = ("import resource, signal, sys; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); "
            "resource.setrlimit(resource.RLIMIT_FSIZE, (65536, 65536)); from wildsim.tools import cli; "
            "from wildsim.train import sac; cli.run(sac.main, sys.argv[1:])")
    out = subprocess.run([sys.executable, "-c", code, "--total-steps", "64", "--learning-starts", "32", "--num-envs",
                          "4", "--eval-every", "64", "--eval-episodes", "1", "--set", "world.max_steps=16",
                          "--out", str(tmp_path / "run"), "--no-progress"], capture_output=True, text=True,
                         cwd=os.getcwd(), timeout=300)
    assert out.returncode == 2, out.stderr
    err = out.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("I/O error: ") and "writing the checkpoint failed" in err[0]
    assert "internal error" not in out.stderr
    assert not any(p.name.startswith(".") and ".tmp-" in p.name for p in (tmp_path / "run").iterdir())
