"""Ingest bounds its work: hostile Movebank files end quickly in one line naming the file and the true line, never
echoing a huge cell, within a small multiple of their size in memory.

Before the bounds: a header of 64 KB of repeated names took 22 s and 1 MB did not finish in 300 s (pandas renames
duplicates in quadratic time); a 2 MB gzip inflating to 2 GiB took 4.4 GB and ended in ``MemoryError``; a corrupt
deflate stream escaped as ``zlib.error``; a 50 MB line was echoed into a 52 MB message; line numbers were wrong after
blank lines or quoted newlines."""

from __future__ import annotations

import gzip
import json
import os
import subprocess
import sys
import time
import zlib
from pathlib import Path

import pytest

from wildsim.data import DataError
from wildsim.data import movebank as mb

HEADER = "timestamp,location-long,location-lat,individual-local-identifier"
ROW = "2024-05-01 06:00:{s:02d},15.0{s:04d},50.0,A"


def _rows(n: int) -> list[str]:
    return [ROW.format(s=s) for s in range(n)]


def _peak_growth(path: Path) -> dict:
    """Read ``path`` in a fresh process: the error (or None), seconds, and peak memory growth over the imports, MB."""
    code = ("import json, sys, time; from wildsim.data import DataError; from wildsim.data import movebank as mb\n"
            "def hwm():\n"
            "    return next(int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmHWM')) / 1024\n"
            "def rss():\n"
            "    return next(int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmRSS')) / 1024\n"
            "base, t, err = rss(), time.perf_counter(), None\n"
            "try:\n    mb.read_movebank(sys.argv[1])\nexcept DataError as e:\n    err = str(e)\n"
            "print(json.dumps({'error': err, 'seconds': time.perf_counter() - t, 'growth_mb': hwm() - base}))")
    out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def _bounded(res: dict, path: Path) -> None:
    # 10x the input, over a fixed floor for the reader's own working memory (pandas' parser, numpy's buffers).
    assert res["growth_mb"] < 10 * path.stat().st_size / 2**20 + 64, res


def test_a_header_of_repeated_names_is_read_in_linear_time(tmp_path):
    names = ",".join(["x"] * 20_000)  # 40 KB of one name, then the required columns
    p = tmp_path / "dup.csv"
    p.write_text(f"{names},{HEADER}\n" + "\n".join(",".join([""] * 20_000) + "," + r for r in _rows(3)) + "\n")
    t = time.perf_counter()
    with pytest.raises(DataError, match="header has 20,004 columns"):
        mb.read_movebank(p)
    assert time.perf_counter() - t < 5.0
    # Fewer columns than the limit, many duplicates: read, the duplicates named as pandas names them.
    assert mb._header(p, "a,a,b,a,a.1\n") == ["a", "a.2", "b", "a.3", "a.1"]
    p.write_text(",".join(["x"] * 4000) + f",{HEADER}\n" + "\n".join("," * 4000 + r for r in _rows(3)) + "\n")
    t = time.perf_counter()
    fixes, _ = mb.read_movebank(p)
    assert len(fixes) == 3 and time.perf_counter() - t < 5.0


def test_a_megabyte_header_of_repeated_names_is_refused_at_once(tmp_path):
    p = tmp_path / "big-header.csv"
    p.write_text(",".join(["name"] * 200_000) + "\n1\n")
    res = _peak_growth(p)
    assert res["seconds"] < 5.0 and "columns (limit 4,096)" in res["error"] and str(p) in res["error"]
    _bounded(res, p)


def test_a_gzip_bomb_is_refused_before_it_is_inflated(tmp_path):
    p = tmp_path / "bomb.csv.gz"
    z = zlib.compressobj(9, zlib.DEFLATED, 31)  # gzip framing
    with open(p, "wb") as f:
        f.write(z.compress((HEADER + "\n").encode()))
        zeros = b"0" * (1 << 24)
        for _ in range(32):  # 512 MiB of text in about 0.5 MB
            f.write(z.compress(zeros))
        f.write(z.flush())
    assert p.stat().st_size < 2_000_000
    res = _peak_growth(p)
    assert res["error"] and "inflates to more than 100 times its size" in res["error"] and str(p) in res["error"]
    _bounded(res, p)


def test_a_corrupt_gzip_stream_is_one_line_naming_the_file(tmp_path):
    good = gzip.compress(("\n".join([HEADER, *_rows(50)]) + "\n").encode())
    p = tmp_path / "corrupt.csv.gz"
    p.write_bytes(good[:20] + bytes(b ^ 0x5A for b in good[20:60]) + good[60:])
    with pytest.raises(DataError, match=r"corrupt\.csv\.gz: cannot read the gzip stream") as e:
        mb.read_movebank(p)
    assert "\n" not in str(e.value)


def test_a_huge_line_is_refused_by_number_and_never_echoed(tmp_path):
    p = tmp_path / "long.csv"
    p.write_text("\n".join([HEADER, *_rows(3)]) + "\n2024-05-01 06:00:09,15,50," + "A" * (50 << 20) + "\n")
    res = _peak_growth(p)
    assert res["error"].endswith("(limit 1,048,576)") and "line 5 is 52,428,826 bytes long" in res["error"]
    assert len(res["error"]) < 300
    _bounded(res, p)


def test_a_huge_bad_cell_is_shown_cut_short(tmp_path):
    p = tmp_path / "cell.csv"
    p.write_text("\n".join([HEADER, *_rows(3), "2024-05-01 06:00:09," + "9" * 500_000 + "x,50,A"]) + "\n")
    with pytest.raises(DataError, match=r"line 5, column 'location-long': not a number: '9{60}'\.\.\. "
                                         r"\(500,001 characters\)") as e:
        mb.read_movebank(p)
    assert len(str(e.value)) < 300


def test_error_lines_are_the_files_own_after_blank_lines_and_quoted_newlines(tmp_path):
    # Line 1 header, 2 a row, 3 blank, 4-5 one row whose quoted identifier holds a newline, 6 blank, 7 the bad row.
    lines = [HEADER, ROW.format(s=1), "", '2024-05-01 06:00:02,15.0002,50.0,"A', 'still A"', "",
             "2024-05-01 06:00:03,not-a-number,50.0,A"]
    p = tmp_path / "lines.csv"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"lines\.csv: line 7, column 'location-long': not a number"):
        mb.read_movebank(p)
    assert mb.file_line("\n".join(lines), 2) == 7 and mb.file_line("\n".join(lines), 1) == 4


def test_the_ingest_command_refuses_a_bomb_in_one_line_with_exit_2(tmp_path):
    p = tmp_path / "bomb.csv.gz"
    p.write_bytes(gzip.compress((HEADER + "\n").encode() + b"0" * (64 << 20), 9))
    out = subprocess.run([sys.executable, "-m", "wildsim.data.ingest", str(p), "--out", str(tmp_path / "out")],
                         capture_output=True, text=True, timeout=300, cwd=os.getcwd())
    assert out.returncode == 2, out.stderr
    err = out.stderr.strip().splitlines()
    assert len(err) == 1 and "inflates to more than" in err[0] and not (tmp_path / "out").exists()
