"""A sweep's output folder and workers under misuse: two sweeps into one folder, a sweep killed with ``kill -9``,
a scratch folder planted by someone else. Each failed on the code before it (both sweeps ran and both lost cells; the
pool's worker was left running; any folder at the scratch path was used)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from wildsim.eval import sweep
from wildsim.eval.paper import cells
from wildsim.eval.sweep import Cell, SweepError

TESTS = Path(__file__).parent


def _python(code: str) -> subprocess.Popen:
    env = os.environ | {"PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env, cwd=os.getcwd())


def test_a_second_sweep_into_the_same_folder_is_refused_and_the_first_finishes(tmp_path):
    holder = _python("import sys, time; from pathlib import Path; from wildsim.eval import sweep; "
                     f"fd = sweep.lock_output(Path({str(tmp_path)!r})); print('locked', flush=True); time.sleep(60)")
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(SweepError, match=rf"being written by another sweep \(process {holder.pid} on .*"
                                             r"\.sweep\.lock"):
            sweep.run([Cell("sq/x1", "sweep_cells:square", {"x": 1})], tmp_path, sweep.LocalEngine(1))
        assert not (tmp_path / "cells").exists()  # the refused sweep wrote nothing
    finally:
        holder.kill()
        holder.wait()
    engine = sweep.LocalEngine(1)
    try:
        assert sweep.run([Cell("sq/x1", "sweep_cells:square", {"x": 1})], tmp_path, engine).ok  # free again
    finally:
        engine.close()


def test_the_command_line_refuses_a_second_sweep_with_one_line_and_exit_2(tmp_path):
    holder = _python("import time; from pathlib import Path; from wildsim.eval import sweep; "
                     f"fd = sweep.lock_output(Path({str(tmp_path)!r})); print('locked', flush=True); time.sleep(60)")
    try:
        assert holder.stdout.readline().strip() == "locked"
        done = subprocess.run([sys.executable, "-m", "wildsim.eval.paper", "--budget", "smoke", "--experiments",
                               "maps", "--out", str(tmp_path)], capture_output=True, text=True, timeout=120)
    finally:
        holder.kill()
        holder.wait()
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "being written by another sweep" in done.stderr


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:  # a zombie is dead, waiting to be reaped
        return f.read().split(") ", 1)[1][0] != "Z"


def test_no_pool_worker_outlives_a_sweep_killed_with_sigkill(tmp_path):
    pid_file = tmp_path / "worker.pid"
    parent = _python("from pathlib import Path; from wildsim.eval import sweep; from wildsim.eval.sweep import Cell; "
                     f"sweep.run([Cell('w', 'sweep_cells:announce_and_wait', {{'pid_file': {str(pid_file)!r}, "
                     f"'sleep': 120}})], Path({str(tmp_path / 'out')!r}), sweep.LocalEngine(1))")
    try:
        deadline = time.monotonic() + 60
        while not (pid_file.is_file() and pid_file.read_text()) and time.monotonic() < deadline:
            time.sleep(0.1)
        worker = int(pid_file.read_text())
        assert _alive(worker)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 10
        while _alive(worker) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive(worker), "the pool's worker outlived its sweep"
    finally:
        parent.kill()
        if pid_file.is_file() and pid_file.read_text() and _alive(int(pid_file.read_text())):
            os.kill(int(pid_file.read_text()), signal.SIGKILL)


def test_the_default_scratch_is_private_and_a_planted_one_is_refused(tmp_path, monkeypatch):
    monkeypatch.delenv("WILDSIM_CELL_SCRATCH", raising=False)
    monkeypatch.setattr(cells.tempfile, "gettempdir", lambda: str(tmp_path))
    root = cells.scratch_root()
    assert root == tmp_path / f"wildsim-cells-{os.getuid()}" and (root.stat().st_mode & 0o777) == 0o700
    assert cells.scratch_folder("ppo", ["--seed", "1"]).parent.parent == root
    root.rmdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    root.symlink_to(elsewhere)  # planted where this user's scratch goes
    with pytest.raises(OSError, match="scratch is not a folder"):
        cells.scratch_root()
    root.unlink()
    root.mkdir(mode=0o777)
    os.chmod(root, 0o777)  # open to every user: another could plant runs there
    with pytest.raises(OSError, match="open to others"):
        cells.scratch_root()
