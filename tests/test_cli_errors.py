"""User errors on the command line end in one line naming the flag and a non-zero exit, never a traceback."""

from __future__ import annotations

import re

import pytest

from eval import evaluate, video


@pytest.mark.parametrize("flags, message", [
    (["--width", "0"], "--width 0: must be in 16..4096 px"),
    (["--height", "361"], "--height 361: must be even"),
    (["--fps", "0"], r"--fps 0.0: must be in \(0, 240\]"),
    (["--fps", "nan"], r"--fps nan: must be in \(0, 240\]"),
    (["--msaa", "-1"], "--msaa -1: must be one of 0, 1, 2, 4, 8, 16"),
    (["--seed", "-1"], "--seed -1: must be >= 0"),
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


def test_evaluate_refuses_a_negative_first_seed(tmp_path):
    with pytest.raises(SystemExit, match="--first-seed -1: must be >= 0"):
        evaluate.main(["--first-seed", "-1", "--out", str(tmp_path / "ev")])
    assert not (tmp_path / "ev").exists()
