"""Planted links: no file operation of wildsim writes through a symbolic link it did not make.

A user's run or output folder may hold links that someone else put there (a shared machine, a downloaded run
folder). Each test plants one where wildsim writes, and checks that the file it points to is untouched and that the
link is either refused, naming it, or replaced by a file of wildsim's. Each failed on the code before it: the lock's
owner line and the predictable temporary name were written through the link, a video was encoded into it."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
import pytest

from wildsim.core import files
from wildsim.eval.paper import cells
from wildsim.tools import cli
from wildsim.train import common, sac, toy
from wildsim.view import render


def _outside(tmp_path: Path) -> Path:
    precious = tmp_path / "elsewhere" / "precious.txt"
    precious.parent.mkdir()
    precious.write_text("the user's own file\n")
    return precious


def _untouched(precious: Path) -> bool:
    return precious.read_text() == "the user's own file\n"


def test_the_atomic_writer_replaces_a_link_at_the_target_and_opens_no_planted_name(tmp_path):
    precious = _outside(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    target = out / "summary.json"
    # The names the writer used before (pid-numbered) and the target itself, all linked to the user's file.
    for name in (f".summary.json.tmp-{os.getpid()}", "summary.json"):
        (out / name).symlink_to(precious)
    files.write_text(target, "{}\n")
    assert _untouched(precious)
    assert not target.is_symlink() and target.read_text() == "{}\n"
    mode = stat.S_IMODE(target.stat().st_mode)
    assert mode == 0o666 & ~_umask()  # the mode a plain open gives, not mkstemp's 0600
    files.write_bytes(target, b"[]")
    assert target.read_bytes() == b"[]" and _untouched(precious)
    leftovers = {p.name for p in out.iterdir()} - {"summary.json", f".summary.json.tmp-{os.getpid()}"}
    assert leftovers == set()  # no temporary file left behind


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "table.md"
    target.write_text("old\n")
    with pytest.raises(RuntimeError), files.replacing(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("disk full")
    assert target.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["table.md"]


def _args(out: Path) -> sac.Args:
    return sac.Args(total_steps=400, num_envs=4, eval_every=400, save_every=400, eval_episodes=2,
                    learning_starts=100, batch_size=32, hidden=(16,), out=out, progress=False)


def test_a_planted_lock_link_is_refused_naming_it_and_its_target_untouched(tmp_path, capsys):
    precious = _outside(tmp_path)
    run = sac.train(_args(tmp_path / "run"), task=toy.ToyReach)
    lock = run / ".lock"
    lock.unlink(missing_ok=True)
    lock.symlink_to(precious)
    with pytest.raises(OSError, match=f"{lock}: is a symbolic link"):
        sac.train(sac.Args(resume=run, total_steps=800, progress=False), task=toy.ToyReach)
    assert _untouched(precious)
    # From the command line: one line, exit 2, as for every user error.
    resume = sac.Args(resume=run, total_steps=800, progress=False)
    with pytest.raises(SystemExit) as e:
        cli.run(lambda argv: common.run_main(lambda a: sac.train(a, task=toy.ToyReach), resume))
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(lock) in err and "symbolic link" in err
    assert _untouched(precious)


def test_a_lock_that_is_not_a_regular_file_is_refused(tmp_path):
    os.mkfifo(tmp_path / ".lock")
    with pytest.raises(OSError, match="is not a regular file"):
        files.open_lock(tmp_path / ".lock")


def test_a_planted_claim_link_of_a_training_cell_is_refused(tmp_path):
    precious = _outside(tmp_path)
    folder = tmp_path / "cell"
    folder.mkdir()
    (folder / ".claim").symlink_to(precious)
    with pytest.raises(OSError, match=r"\.claim: is a symbolic link"):
        cells._claim(folder)
    assert _untouched(precious)


def test_a_video_replaces_a_planted_link_instead_of_encoding_into_it(tmp_path):
    precious = _outside(tmp_path)
    video = tmp_path / "episode.mp4"
    video.symlink_to(precious)
    frames = [np.full((16, 16, 3), 40 * i, np.uint8) for i in range(3)]
    render.write_video(frames, video, fps=10)
    assert _untouched(precious)
    assert not video.is_symlink() and render.read_video(video).shape == (3, 16, 16, 3)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
