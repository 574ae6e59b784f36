"""User errors on the command line end in one line naming the flag and a non-zero exit, never a traceback."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from wildsim.eval import evaluate, video
from wildsim.tools import cli


@pytest.mark.parametrize("flags, message", [
    (["--width", "0"], "--width 0: must be in 16..4096 px"),
    (["--height", "361"], "--height 361: must be even"),
    (["--fps", "0"], r"--fps 0.0: must be in \(0, 240\]"),
    (["--fps", "nan"], r"--fps nan: must be in \(0, 240\]"),
    (["--msaa", "-1"], "--msaa -1: must be one of 0, 1, 2, 4, 8, 16"),
    (["--seed", "-1"], r"--seed: -1: must be in 0..2\*\*63 - 1"),
    (["--episode", "-1"], "--episode: -1: must be >= 0"),
    (["--every", "0"], "--every 0: must be >= 1"),
    (["--steps", "0"], "--steps 0: must be >= 1"),
])
def test_video_flags_are_checked_before_anything_runs(tmp_path, capsys, flags, message):
    with pytest.raises(SystemExit) as e:
        video.main(flags + ["--out", str(tmp_path / "x.mp4")])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and re.search(message, err.strip().splitlines()[-1])
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("flags, message", [
    (["--seed", "-1"], "argument --seed: -1: must be in 0..2**63 - 1"),
    (["--first-seed", "-1"], "argument --first-seed: -1: must be in 0..2**63 - 1"),  # the deprecated spelling
    (["--episodes", "0"], "argument --episodes: 0: must be >= 1"),
    (["--episodes", "many"], "argument --episodes: 'many': must be an integer"),
    (["--behaviour", "zigzag"],
     "argument --behaviour: unknown 'zigzag'; choose from crw, ee, poi, lpoi, replay or all"),
    (["--behaviour", "crw,walk"], "argument --behaviour: unknown 'walk'"),
    (["--preset", "nope"], "argument --preset: invalid choice: 'nope'"),
    (["--set"], None),  # no overrides: fine, stops at the next error
    (["--colour", "red"], "unrecognized arguments: --colour red"),
])
def test_evaluate_refuses_bad_shared_flags_in_one_line_with_status_2(tmp_path, capsys, flags, message):
    with pytest.raises(SystemExit) as e:
        evaluate.main(flags + ["--out", str(tmp_path / "ev")] + (["--episodes", "0"] if message is None else []))
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "Traceback" not in "".join(err) and (message or "--episodes") in err[-1]
    assert not (tmp_path / "ev").exists()


@pytest.mark.parametrize("module, flags, message", [
    ("wildsim.eval.fidelity", ["--threads", "-1"], "argument --threads: -1: must be in 0..1024"),
    ("wildsim.eval.table2", ["--behaviour", "walk"], "argument --behaviour: unknown 'walk'"),
    ("wildsim.eval.table2", ["--seed", "x"], "argument --seed: 'x': must be an integer"),
    ("wildsim.tools.baseline_grid", ["--behaviour", "walk"], "argument --behaviour: invalid choice: 'walk'"),
    ("wildsim.tools.bench", ["--threads", "2000"], "argument --threads: 2000: must be in 0..1024"),
    ("wildsim.eval.video", ["--out"], "argument --out: expected one argument"),
    ("wildsim.train.ppo", ["--threads", "x"], "argument --threads: invalid int value: 'x'"),
    ("wildsim.train.sac", ["--progress", "yes"], "unrecognized arguments: yes"),
    ("wildsim.train.bench", ["a2c=5"], "train.bench 'a2c=5': expected ALGO=STEPS"),
])
def test_every_tool_refuses_a_bad_shared_flag_in_one_line(tmp_path, capsys, module, flags, message):
    import importlib

    with pytest.raises(SystemExit) as e:
        importlib.import_module(module).main(flags)
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2 or message in str(e.value.code), e.value.code
    assert message in (err[-1] if err else str(e.value.code))


def test_a_deprecated_flag_warns_in_one_line_and_still_works(capsys):
    from wildsim.eval import table2

    with pytest.raises(SystemExit, match="unknown algorithm 'a2c'"):
        table2.main(["--behaviours", "crw", "--algos", "a2c"])
    assert capsys.readouterr().err.strip() == "warning: --behaviours is deprecated; use --behaviour"


def _raiser(exc):
    def main(argv):
        raise exc

    return main


@pytest.mark.parametrize("exc, code, line", [
    (ValueError("reward.alpha: must be in (0, 1]"), 2, "error: reward.alpha: must be in (0, 1]"),
    (OSError(28, "No space left on device"), 2, "error: [Errno 28] No space left on device"),
    (RuntimeError("boom"), 1, "internal error: RuntimeError: boom (set WILDSIM_DEBUG=1 for the traceback"),
    (KeyboardInterrupt(), 130, "interrupted"),
])
def test_cli_run_turns_exceptions_into_one_line_and_an_exit_status(capsys, monkeypatch, exc, code, line):
    monkeypatch.delenv("WILDSIM_DEBUG", raising=False)
    with pytest.raises(SystemExit) as e:
        cli.run(_raiser(exc))
    assert e.value.code == code
    err = capsys.readouterr().err
    assert err.startswith(line) and err.count("\n") == 1


def test_wildsim_debug_shows_the_traceback(monkeypatch):
    monkeypatch.setenv("WILDSIM_DEBUG", "1")
    with pytest.raises(RuntimeError, match="boom"):
        cli.run(_raiser(RuntimeError("boom")))


def test_a_tool_run_as_a_program_prints_no_traceback(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"\x00" * 100)
    out = subprocess.run([sys.executable, "-m", "eval.video", "--policy", str(bad), "--out", str(tmp_path / "v.mp4")],
                         capture_output=True, text=True, cwd=Path(__file__).resolve().parents[1])
    assert out.returncode != 0 and "Traceback" not in out.stderr
    assert "bad.pt: not a readable checkpoint" in out.stderr


@pytest.mark.parametrize("module, argv, message", [
    ("wildsim.eval.evaluate", ["--policy", "no/such/run", "--episodes", "1"], "--policy 'no/such/run': not 'baseline'"),
    ("wildsim.eval.paper", ["--budget", "smoke", "--workers", "0"], "--workers: must be >= 1"),
    ("wildsim.eval.paper", ["--budget", "smoke", "--only", "nothing/like/this"], "--only 'nothing/like/this'"),
    ("wildsim.eval.paper", ["--budget", "smoke", "--scheduler", "slurm", "--slurm-time", "0"],
     "slurm time_min (--slurm-time): must be an integer >= 1, got 0"),
    ("wildsim.data.ingest", ["no-such-file.csv", "--out", "{tmp}/x"], "no-such-file.csv"),
    ("wildsim.eval.evaluate", ["--episodes", "1", "--set", "n_threads=20000"], "n_threads: must be in 0..1024"),
])
def test_user_errors_of_every_kind_exit_2_in_one_line(tmp_path, module, argv, message):
    # The documented contract (docs/cli.md): a user's or the environment's error is one line and exit status 2;
    # these exited 1 before (a plain SystemExit with a message).
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    out = subprocess.run([sys.executable, "-m", module, *argv, "--out", str(tmp_path / "o")] if "--out" not in argv
                         else [sys.executable, "-m", module, *argv], capture_output=True, text=True, timeout=120)
    err = out.stderr.strip().splitlines()
    assert out.returncode == 2, out.stderr
    assert len(err) == 1 and message in err[0] and "Traceback" not in out.stderr
