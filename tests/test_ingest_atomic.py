"""Processed track folders: written whole or not at all, checked on every load, bad values refused.

Each test failed on the code before (a killed ingest left a folder reused as a valid cache; episode_s 1e-10 looped
forever; split_seed -1 and timestamps in 9999 or 1200 ended in tracebacks)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from wildsim.config import ConfigError
from wildsim.data import DataError
from wildsim.data import movebank as mb

HEADER = "timestamp,location-long,location-lat,individual-local-identifier"


def _csv(tmp_path: Path, year: int = 2024, n: int = 500, name: str = "t.csv") -> Path:
    """Two individuals flying east at 6 m/s, one fix a second, near 15 E, 50 N (1 deg lon ~ 71.7 km there)."""
    rows = [HEADER]
    for ident in ("A", "B"):
        t = pd.Timestamp(f"{year}-05-01 06:00:00") + pd.to_timedelta(np.arange(n), unit="s")
        lon = 15.0 + np.arange(n) * 6.0 / 71_700.0
        rows += [f"{ts:%Y-%m-%d %H:%M:%S},{lo:.8f},50.0,{ident}" for ts, lo in zip(t, lon, strict=True)]
    p = tmp_path / name
    p.write_text("\n".join(rows) + "\n")
    return p


def test_an_ingest_killed_after_its_first_table_leaves_no_folder_that_passes_as_a_cache(tmp_path, monkeypatch):
    csv, out = _csv(tmp_path), tmp_path / "proc"
    real = pd.DataFrame.to_parquet
    written = []

    def killed_after_one(self, path, *a, **kw):
        if written:
            raise KeyboardInterrupt  # as a kill between two files would
        written.append(path)
        return real(self, path, *a, **kw)

    monkeypatch.setattr(pd.DataFrame, "to_parquet", killed_after_one)
    with pytest.raises(KeyboardInterrupt):
        mb.process(csv, out)
    monkeypatch.undo()
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["t.csv"]  # nothing half-written left
    record = mb.process(csv, out)
    assert record["cached"] is False and len(mb.load_processed(out)[2]) > 0


def test_a_failed_reingest_keeps_the_previous_good_folder(tmp_path, monkeypatch):
    csv, out = _csv(tmp_path), tmp_path / "proc"
    mb.process(csv, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    monkeypatch.setattr(pd.DataFrame, "to_parquet", lambda *a, **kw: (_ for _ in ()).throw(OSError(28, "disk full")))
    with pytest.raises(OSError, match="disk full"):
        mb.process(csv, out, force=True)
    monkeypatch.undo()
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["proc", "t.csv"]


def test_a_changed_table_is_reported_on_load_and_redone_by_the_next_ingest(tmp_path):
    csv, out = _csv(tmp_path), tmp_path / "proc"
    mb.process(csv, out)
    fixes = pd.read_parquet(out / "fixes.parquet")
    fixes.iloc[:10].to_parquet(out / "fixes.parquet", index=False)  # truncated, as a partial copy would be
    with pytest.raises(DataError, match="fixes.parquet: missing, or changed since ingest"):
        mb.load_processed(out)
    assert mb.process(csv, out)["cached"] is False
    assert len(mb.load_processed(out)[0]) == len(fixes)


def test_a_folder_of_other_files_is_never_replaced(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    with pytest.raises(DataError, match="mine: exists and is not a processed track folder"):
        mb.process(_csv(tmp_path), out)
    assert (out / "notes.txt").read_text() == "keep me"


@pytest.mark.parametrize("field, value, message", [
    ("episode_s", 1e-9, r"episode_s: must be in \[1, 1e6\] s"),
    ("episode_s", 1e-10, r"episode_s: must be in \[1, 1e6\] s"),
    ("episode_s", float("inf"), "episode_s: must be (a )?finite"),
    ("split_seed", -1, "split_seed: must be >= 0"),
    ("split_seed", 1.5, "split_seed: (must be|expected) an integer"),
    ("min_fixes", 2.5, "min_fixes: (must be|expected) an integer"),
    ("max_gap_s", float("nan"), "max_gap_s: must be (a )?finite"),
])
def test_pipeline_values_are_checked_before_anything_runs(tmp_path, field, value, message):
    with pytest.raises(ConfigError, match=f"pipeline.{message}"):
        mb.pipeline_config(**{field: value})


def test_cutting_episodes_always_moves_on():
    # Three fixes at the same time: a search for "the first fix at or after t + episode_s" can return the start.
    fixes = pd.DataFrame({"t": [0.0, 0.0, 0.0, 5.0, 10.0], "segment": [0] * 5})
    eps = mb.cut_episodes(fixes, pd.DataFrame({"track": ["A"]}), 1e-12)
    assert list(eps.i0) == [0, 1, 2, 3] and list(eps.i1) == [2, 3, 4, 5]


@pytest.mark.parametrize("year", [9999, 1200])
def test_timestamps_outside_the_tracking_era_name_the_line(tmp_path, year):
    with pytest.raises(DataError, match=f"line 2, column 'timestamp': timestamp '{year}-05-01 06:00:00' is outside "
                                        "1900..2199"):
        mb.process(_csv(tmp_path, year=year), tmp_path / "proc")
    assert not (tmp_path / "proc").exists()
