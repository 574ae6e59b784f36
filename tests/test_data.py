"""Movebank ingestion (bad inputs, the two shared real datasets, the cache), and GPS replay in the simulator."""

from __future__ import annotations

import gzip
import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from wildsim.config import ConfigError, resolve
from wildsim.data import DataError
from wildsim.data import ingest as ingest_cli
from wildsim.data import movebank as mb
from wildsim.data.replay import ReplayBank, animals_option
from wildsim.sim.simulator import Simulator

# The folder holding the two public Movebank CSVs (data/README.md): $MOVEBANK, else ../shared/data/movebank beside the
# checkout (as scripts/real_tracks.sh); the tests that read them skip where they are absent.
MOVEBANK = Path(os.environ.get("MOVEBANK") or Path(__file__).resolve().parents[2] / "shared" / "data" / "movebank")
HEADER = "timestamp,location-long,location-lat,individual-local-identifier"


def _write(tmp_path: Path, text: str, name: str = "t.csv") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _line_track(n: int = 400, dt: float = 1.0, speed: float = 5.0, ident: str = "A", t0: str = "2024-05-01 06:00:00"):
    """Rows of a straight track going east at ``speed`` m/s near 15 E, 50 N (1 deg lon ~ 71.7 km there)."""
    t = pd.Timestamp(t0) + pd.to_timedelta(np.arange(n) * dt, unit="s")
    lon = 15.0 + np.arange(n) * dt * speed / 71_700.0
    return [f"{ts:%Y-%m-%d %H:%M:%S.%f},{lo:.8f},50.0,{ident}" for ts, lo in zip(t, lon, strict=True)]


# ---------------------------------------------------------------------------------------------------
# Bad input: each gets its message.

def test_missing_required_column_names_it(tmp_path):
    p = _write(tmp_path, "timestamp,location-long,individual-local-identifier\n2024-01-01 00:00:00,1,A\n")
    with pytest.raises(DataError, match=r"t\.csv: missing required column\(s\) 'location-lat'"):
        mb.read_movebank(p)


def test_column_mapping_reads_other_names(tmp_path):
    p = _write(tmp_path, "time,lon,lat,id\n2024-01-01 00:00:00,15,50,A\n2024-01-01 00:00:01,15.0001,50,A\n")
    fixes, rep = mb.read_movebank(p, {"timestamp": "time", "location-long": "lon", "location-lat": "lat",
                                      "individual-local-identifier": "id"})
    assert len(fixes) == 2 and rep["rows_read"] == 2
    with pytest.raises(DataError, match=r"missing required column\(s\) 'latitude' \(mapped from 'location-lat'\)"):
        mb.read_movebank(p, {"timestamp": "time", "location-long": "lon", "location-lat": "latitude",
                             "individual-local-identifier": "id"})


def test_empty_file_and_header_only(tmp_path):
    with pytest.raises(DataError, match="e.csv: the file is empty"):
        mb.read_movebank(_write(tmp_path, "", "e.csv"))
    with pytest.raises(DataError, match="h.csv: no data rows after the header"):
        mb.read_movebank(_write(tmp_path, HEADER + "\n", "h.csv"))


def test_non_utf8_names_the_line(tmp_path):
    p = tmp_path / "latin.csv"
    p.write_bytes((HEADER + "\n2024-01-01 00:00:00,15,50,A\n2024-01-01 00:00:01,15,50,J\xf6rg\n").encode("latin-1"))
    # "2024-01-01 00:00:01,15,50,J" is 27 bytes: the o-umlaut is byte 28 of line 3.
    with pytest.raises(DataError, match=r"latin.csv: line 3, byte 28: not UTF-8 \(byte 0xf6\)"):
        mb.read_movebank(p)


def test_unparseable_timestamp_names_line_and_column(tmp_path):
    rows = _line_track(3)
    rows[1] = "yesterday,15,50,A"
    with pytest.raises(DataError, match=r"line 3, column 'timestamp': cannot parse timestamp 'yesterday'"):
        mb.read_movebank(_write(tmp_path, "\n".join([HEADER] + rows) + "\n"))


def test_coordinates_out_of_range_or_not_numbers(tmp_path):
    rows = _line_track(3)
    rows[2] = rows[2].replace(",50.0,", ",95.0,")
    with pytest.raises(DataError, match=r"line 4, column 'location-lat': 95.0 is outside \[-90, 90\]"):
        mb.read_movebank(_write(tmp_path, "\n".join([HEADER] + rows) + "\n"))
    rows[2] = rows[2].replace(",95.0,", ",north,")
    with pytest.raises(DataError, match=r"line 4, column 'location-lat': not a number: 'north'"):
        mb.read_movebank(_write(tmp_path, "\n".join([HEADER] + rows) + "\n"))


def test_every_dropped_row_is_counted_and_all_dropped_is_an_error(tmp_path):
    head = HEADER + ",visible,manually-marked-outlier"
    rows = [r + ",true," for r in _line_track(6)]
    rows[1] = rows[1].replace(",true,", ",false,")  # not visible
    rows[2] = rows[2] + "true"  # marked outlier
    rows[3] = ",".join([rows[3].split(",")[0], "", ""] + rows[3].split(",")[3:])  # missing coordinates
    rows.append(rows[4].replace(",15.0", ",15.5"))  # same track and time as row 4: a duplicate (the later is dropped)
    fixes, rep = mb.read_movebank(_write(tmp_path, "\n".join([head] + rows) + "\n"))
    assert rep["rows_read"] == 7
    assert rep["dropped"] == {"missing_coordinates": 1, "not_visible": 1, "marked_outlier": 1,
                              "duplicate_timestamp": 1, "stationary": 0, "segment_too_few_fixes": 0,
                              "segment_too_short": 0, "segment_too_small": 0}
    assert len(fixes) == 3 and fixes.lon.max() < 15.1  # the first of the duplicates is kept
    with pytest.raises(DataError, match=r"all 3 rows were dropped \(not visible: 3\)"):
        mb.read_movebank(_write(tmp_path, "\n".join([head] + [h + ",false," for h in _line_track(3)]) + "\n",
                                "hidden.csv"))


def test_an_individual_with_too_few_fixes_is_reported(tmp_path):
    p = _write(tmp_path, "\n".join([HEADER] + _line_track(50)) + "\n")
    with pytest.raises(DataError, match=r"no segment passes the filters \(>= 100 fixes.*'A': 50"):
        mb.process(p, tmp_path / "out")


def test_sparse_fixes_get_the_settings_that_would_pass(tmp_path):
    # Three ground mammals fixed every 2-10 minutes (uniform) for two days at ~0.3 m/s: every step is a gap over
    # the default 20 s, so nothing passes; the error names each individual's median interval (~360 s) and
    # settings computed from the data (max_gap_s 2.5 x the largest median interval), and those settings pass.
    rng = np.random.default_rng(0)
    rows = []
    for ident in "ABC":
        t = np.cumsum(rng.uniform(120, 600, 480))
        x = np.cumsum(rng.normal(0, 100, t.size))
        y = np.cumsum(rng.normal(0, 100, t.size))
        ts = pd.Timestamp("2024-05-01") + pd.to_timedelta(t, unit="s")
        rows += [f"{a:%Y-%m-%d %H:%M:%S},{15 + b / 71_700:.8f},{50 + c / 111_200:.8f},{ident}"
                 for a, b, c in zip(ts, x, y, strict=True)]
    p = _write(tmp_path, "\n".join([HEADER] + rows) + "\n")
    cfg = mb.pipeline_config("ground")
    with pytest.raises(DataError, match="no segment passes") as err:
        mb.process(p, tmp_path / "out", cfg)
    msg = str(err.value)
    assert "median fix interval per individual: 'A': 3" in msg and "'C': 3" in msg
    hint = msg.split("settings that keep segments: ")[1]
    assert hint.startswith("--profile ground --set max_gap_s=")
    over = dict(kv.split("=") for kv in hint.split("--set ")[1].split())
    listed = msg.split("median fix interval per individual: ")[1].split(";")[0].split(", ")
    medians = [float(m.split(": ")[1].removesuffix(" s")) for m in listed]
    assert 2.5 * max(medians) <= float(over["max_gap_s"]) <= 2.6 * max(medians)
    rec = mb.process(p, tmp_path / "out", mb.pipeline_config("ground", **{k: float(v) for k, v in over.items()}
                                                             | {"min_fixes": int(over.get("min_fixes", 100))}))
    assert rec["summary"]["segments"] >= 1


def test_stationary_fixes_are_dropped_by_the_landed_rule(tmp_path):
    # 1 Hz: 60 s flying east at 10 m/s, 60 s perched (1 m jitter), 60 s flying again. Landed = every fix within
    # 10 s before and after is within 50 m. The perched fixes (60..119, at x ~ 600 m) from t = 66 s on (at 65 s,
    # the fix 10 s earlier is at 550 m: 50 m away) to 114 s (at 115 s, the fix at 125 s is at 650 m); every
    # flight fix has one 100 m away within 10 s.
    rng = np.random.default_rng(1)
    x = np.r_[10.0 * np.arange(60), 600 + rng.normal(0, 1, 60), 600 + 10.0 * np.arange(1, 61)]
    t = np.arange(x.size, dtype=float)
    track = np.zeros(x.size, object)
    still = mb.stationary(t, x, np.zeros(x.size), track, 50.0, 10.0)
    assert not still[:66].any() and still[66:115].all() and not still[115:].any()
    # A fix with nothing within the window on either side is not landed; other tracks do not count.
    assert not mb.stationary(np.array([0.0, 100.0]), np.zeros(2), np.zeros(2), np.zeros(2, object), 50, 10).any()
    two = np.r_[np.zeros(5, object), np.ones(5, object)]
    assert mb.stationary(np.r_[np.arange(5.0), np.arange(5.0)], np.r_[np.zeros(5), np.full(5, 1e4)], np.zeros(10),
                         two, 50, 10).all()
    # Through the pipeline: off by default; on, the perched fixes are counted as stationary and leave a gap.
    ts = pd.Timestamp("2024-05-01") + pd.to_timedelta(t, unit="s")
    rows = [f"{a:%Y-%m-%d %H:%M:%S},{15 + b / 71_700:.8f},50.0,A" for a, b in zip(ts, x, strict=True)]
    p = _write(tmp_path, "\n".join([HEADER] + rows * 1) + "\n")
    loose = {"min_fixes": 10, "min_duration_s": 10.0, "min_extent_m": 10.0, "test_fraction": 0.0, "episode_s": 20.0}
    off = mb.process(p, tmp_path / "off", mb.pipeline_config(**loose))
    on = mb.process(p, tmp_path / "on", mb.pipeline_config(**loose, drop_stationary_m=50.0))
    assert off["report"]["dropped"]["stationary"] == 0 and off["summary"]["segments"] == 1
    assert on["report"]["dropped"]["stationary"] == int(still.sum()) and on["summary"]["segments"] == 2


def test_pipeline_config_errors_name_the_field():
    with pytest.raises(ConfigError, match="pipeline.max_gap_s: must be > 0"):
        mb.pipeline_config(max_gap_s=0)
    with pytest.raises(ConfigError, match="did you mean 'max_gap_s'"):
        mb.pipeline_config(max_gap=30)
    with pytest.raises(ConfigError, match="pipeline.profile"):
        mb.pipeline_config("swimming")


# ---------------------------------------------------------------------------------------------------
# Segmentation, projection, smoothing.

def test_segments_split_at_gaps_and_speeds_and_are_centred(tmp_path):
    # 400 fixes at 1 s going east at 5 m/s; a 30 s gap after fix 199; fix 300 jumps 2 km away (a spike).
    rows = _line_track(200) + _line_track(200, t0="2024-05-01 06:03:50", ident="A")
    lon = float(rows[300].split(",")[1])
    rows[300] = rows[300].replace(f"{lon:.8f}", f"{lon + 0.03:.8f}")
    p = _write(tmp_path, "\n".join([HEADER] + rows) + "\n")
    raw, _ = mb.read_movebank(p)
    raw["x"], raw["y"] = mb.project(raw.lon.to_numpy(), raw.lat.to_numpy(), "EPSG:32633")
    fixes, segs, rep = mb.segment(raw, mb.pipeline_config(min_fixes=50, min_duration_s=50, min_extent_m=100))
    # Pieces: 0..199 (gap), 200..299 (spike), 300 alone, 301..399.
    assert rep["gaps_over_max_gap"] == 1 and rep["implausible_speed"] == 2
    assert list(segs.fixes) == [200, 100, 99] and rep["dropped"]["segment_too_few_fixes"] == 1
    for s in range(3):
        f = fixes[fixes.segment == s]
        assert abs(f.x.mean()) < 1e-6 and abs(f.y.mean()) < 1e-6  # centred, float64
        np.testing.assert_allclose(np.diff(f.t), 1.0)
        np.testing.assert_allclose(np.hypot(np.diff(f.x), np.diff(f.y)), 5.0, rtol=2e-3)  # UTM scale ~0.9996


def test_utm_zone_and_aeqd_projection():
    lon, lat = np.array([19.09, 19.1]), np.array([47.56, 47.57])
    assert mb.projection_crs(lon, lat) == "EPSG:32634"  # Budapest: zone 34 N
    assert mb.projection_crs(-lon, -lat) == "EPSG:32727"  # 19.09 W, 47.56 S: zone 27 S
    crs = mb.projection_crs(lon, lat, "aeqd")
    x, y = mb.project(lon, lat, crs)
    lo, la = mb.unproject(x, y, crs)
    np.testing.assert_allclose(lo, lon, atol=1e-9)
    np.testing.assert_allclose(la, lat, atol=1e-9)


def test_kalman_smoothing_reduces_noise_on_a_line():
    rng = np.random.default_rng(0)
    t = np.arange(300.0)
    truth = 5.0 * t
    x = truth + rng.normal(0, 5.0, t.size)
    y = rng.normal(0, 5.0, t.size)
    seg = np.r_[np.zeros(150, int), np.ones(150, int)]
    xs, ys = mb.kalman_smooth(t, x, y, seg, accel_sigma=0.5, gps_sigma=5.0)
    assert np.sqrt(np.mean((xs - truth) ** 2)) < 0.5 * np.sqrt(np.mean((x - truth) ** 2))
    assert np.sqrt(np.mean(ys**2)) < 0.5 * np.sqrt(np.mean(y**2))


def test_episodes_are_consecutive_and_cover_204_7_s(tmp_path):
    p = _write(tmp_path, "\n".join([HEADER] + _line_track(700)) + "\n")
    rec = mb.process(p, tmp_path / "out", mb.pipeline_config(test_fraction=0))
    m = pd.read_parquet(tmp_path / "out" / "manifest.parquet")
    # 700 fixes at 1 s: episodes start at t = 0, 205, 410 and end at the first fix >= start + 204.7 s.
    assert list(m.i0) == [0, 205, 410] and list(m.i1) == [206, 411, 616]
    assert list(m.duration) == [205.0] * 3 and list(m.fixes) == [206] * 3
    assert rec["summary"]["episodes"] == {"train": 3, "test": 0}
    assert set(m.columns) >= {"individual", "start", "duration", "fixes", "extent_m", "source_sha256"}
    assert m.start.iloc[1] - m.start.iloc[0] == pd.Timedelta(seconds=205)
    with pytest.raises(DataError, match=r"no 'test' episodes \(the folder has 3 train\)"):
        ReplayBank(tmp_path / "out", "test")


def test_cache_is_reused_for_the_same_input_and_redone_for_a_new_one(tmp_path):
    p = _write(tmp_path, "\n".join([HEADER] + _line_track(300)) + "\n")
    gz = tmp_path / "t.csv.gz"
    gz.write_bytes(gzip.compress(p.read_bytes()))
    first = mb.process(gz, tmp_path / "out")
    again = mb.process(gz, tmp_path / "out")
    assert not first["cached"] and again["cached"] and again["source_sha256"] == mb.file_sha256(gz)
    changed = mb.process(gz, tmp_path / "out", mb.pipeline_config(min_fixes=150))
    assert not changed["cached"]
    p.write_text("\n".join([HEADER] + _line_track(320)) + "\n")
    assert not mb.process(p, tmp_path / "out", mb.pipeline_config(min_fixes=150))["cached"]


def test_split_keeps_individuals_apart_and_is_seeded():
    ids = [f"b{i}" for i in range(13)]
    a = mb.split_individuals(ids, 0.25, seed=0)
    assert sum(v == "test" for v in a.values()) == 3 and a == mb.split_individuals(ids[::-1], 0.25, seed=0)
    assert a != mb.split_individuals(ids, 0.25, seed=1)
    assert set(mb.split_individuals(["x"], 0.25, 0).values()) == {"train"}
    assert list(mb.individual_of(np.array(["ff1_A", "hf2_C"]), "_(.+)$")) == ["A", "C"]
    with pytest.raises(DataError, match="does not match track 'noflight'"):
        mb.individual_of(np.array(["noflight"]), "_(.+)$")


# ---------------------------------------------------------------------------------------------------
# The two shared datasets.

needs_movebank = pytest.mark.skipif(not MOVEBANK.is_dir(), reason=f"no Movebank CSVs in {MOVEBANK} (set MOVEBANK)")


@needs_movebank
def test_pigeons_ingest_counts_and_bird_level_split(tmp_path):
    rec = mb.process(MOVEBANK / "pigeons_nagy2010_1hz.csv.gz", tmp_path / "p",
                     mb.pipeline_config(individual_regex="_(.+)$"))
    rep, s = rec["report"], rec["summary"]
    assert rep["rows_read"] == 480_820 and s["tracks"] == 137 and s["individuals"] == 13
    # ff2_C holds two overlapping recordings (2,775 repeated times), hf1_H 19; nothing else is dropped while reading.
    assert rep["dropped"]["duplicate_timestamp"] == 2_794
    assert rep["dropped"]["missing_coordinates"] == rep["dropped"]["not_visible"] == 0
    assert rep["fixes_kept"] + sum(rep["dropped"].values()) == rep["rows_read"]  # nothing silently lost
    assert rep["gaps_over_max_gap"] == 17
    segs = pd.read_parquet(tmp_path / "p" / "segments.parquet")
    birds = {sp: set(segs[segs.split == sp].individual) for sp in ("train", "test")}
    assert birds["train"].isdisjoint(birds["test"]) and len(birds["test"]) == 3
    assert all(t.split("_")[1] in birds[sp] for t, sp in zip(segs.track, segs.split, strict=True))


@needs_movebank
def test_bats_ingest_counts_and_split(tmp_path):
    rec = mb.process(MOVEBANK / "bats_omara2021_cc0.csv.gz", tmp_path / "b", mb.pipeline_config(max_gap_s=45))
    rep, s = rec["report"], rec["summary"]
    assert rep["rows_read"] == 9_873 and s["individuals"] == 8 and s["median_interval_s"] == 30.0
    assert rep["dropped"]["not_visible"] == rep["dropped"]["marked_outlier"] == 0  # all visible, none marked
    assert rep["fixes_kept"] + sum(rep["dropped"].values()) == rep["rows_read"]
    m = pd.read_parquet(tmp_path / "b" / "manifest.parquet")
    assert set(m[m.split == "train"].individual).isdisjoint(set(m[m.split == "test"].individual))
    assert (m.duration >= 204.7).all() and (m.source_sha256 == rec["source_sha256"]).all()
    with pytest.raises(DataError, match="no segment passes"):  # 30 s fixes: every step is a 20 s gap
        mb.process(MOVEBANK / "bats_omara2021_cc0.csv.gz", tmp_path / "b20")


def test_ingest_cli_prints_summary_and_reuses(tmp_path, capsys):
    p = _write(tmp_path, "\n".join([HEADER] + _line_track(300)) + "\n")
    ingest_cli.main([str(p), "--out", str(tmp_path / "o"), "--set", "test_fraction=0"])
    out = capsys.readouterr().out
    assert "Total number of samples (after cleaning) | 300" in out and "wrote" in out
    ingest_cli.main([str(p), "--out", str(tmp_path / "o"), "--set", "test_fraction=0"])
    assert "reused the cached folder" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="no such file"):
        ingest_cli.main([str(tmp_path / "missing.csv"), "--out", str(tmp_path / "o")])
    with pytest.raises(SystemExit, match="pipeline.max_gap_s"):
        ingest_cli.main([str(p), "--out", str(tmp_path / "o"), "--set", "max_gap_s=-1"])


# ---------------------------------------------------------------------------------------------------
# Replay.

@pytest.fixture()
def processed(tmp_path) -> Path:
    """Two individuals on curving 1 Hz tracks (so heading changes), 600 fixes each."""
    t = pd.Timestamp("2024-05-01 06:00:00") + pd.to_timedelta(np.arange(600), unit="s")
    rows = []
    for k, ident in enumerate(("A", "B")):
        ang = np.linspace(0, 3 * np.pi, 600) + k
        lon = 15.0 + np.cumsum(6.0 * np.cos(ang)) / 71_700.0
        lat = 50.0 + np.cumsum(6.0 * np.sin(ang)) / 111_200.0
        rows += [f"{ts:%Y-%m-%d %H:%M:%S},{a:.8f},{b:.8f},{ident}" for ts, a, b in zip(t, lon, lat, strict=True)]
    p = _write(tmp_path, "\n".join([HEADER] + rows) + "\n")
    mb.process(p, tmp_path / "proc", mb.pipeline_config(test_fraction=0.5))
    return tmp_path / "proc"


def _replay_cfg(folder: Path, **over):
    return resolve("paper-single", **animals_option(f"replay:{folder}:all"), **over)


def test_replay_passes_exactly_through_the_recorded_fixes(processed):
    cfg = _replay_cfg(processed, **{"reward.lost_grace": 10_000})
    sim = Simulator(cfg, n_envs=3, seed=0)
    bank = sim.animal_params.bank
    pos = [sim.animals.pos[:, 0, :2].copy()]
    for _ in range(400):
        sim.step(np.zeros((3, 1, 5)))
        pos.append(sim.animals.pos[:, 0, :2].copy())
    pos = np.array(pos)  # (401, E, 2): after k steps, t = k * 0.1 s
    for e in range(3):
        t, xy = bank.fixes(int(sim.animal_params.episode_index[e, 0]))
        k = np.rint(t / 0.1).astype(int)
        sel = k <= 400
        np.testing.assert_allclose(pos[k[sel], e], xy[sel], atol=1e-9)  # the recorded (projected, centred) fixes
        mid = (pos[5, e] - 0.5 * (xy[0] + xy[1]))
        np.testing.assert_allclose(mid, 0.0, atol=1e-9)  # linear in between: t = 0.5 s is the midpoint
        assert sim.animals.pos[e, 0, 2] == 0.0


def test_replay_episodes_come_from_the_env_seed_and_the_split(processed):
    a = Simulator(_replay_cfg(processed), n_envs=4, seed=10)
    b = Simulator(_replay_cfg(processed), n_envs=1, seed=12)
    # env 2 of seed 10 is seed 12 alone
    assert a.animal_params.episode_index[2, 0] == b.animal_params.episode_index[0, 0]
    np.testing.assert_array_equal(a.animals.pos[2], b.animals.pos[0])
    test_only = Simulator(resolve("paper-single", **animals_option(f"replay:{processed}:test")), n_envs=8, seed=0)
    manifest = pd.read_parquet(processed / "manifest.parquet")
    chosen = test_only.animal_params.bank.episodes[test_only.animal_params.episode_index[:, 0]]
    assert set(manifest.set_index("episode").loc[chosen].split) == {"test"}


def test_replayed_animals_ignore_disturbance_unless_react(processed):
    def run(react: bool):
        sim = Simulator(_replay_cfg(processed, **{"replay.react": react}), n_envs=1, seed=3)
        start = sim.animals.pos.copy()
        track = sim.animal_params.track[0, 0]
        disturb = []
        for _ in range(30):
            sim.drones.pos[0, 0] = sim.animals.pos[0, 0] + np.array([0.0, 0.0, 4.0])  # hover 4 m over it: flee
            _, _, _, _, info = sim.step(np.zeros((1, 1, 5)))
            disturb.append(info["disturbance"][0, 0])
        return sim, start, track, np.array(disturb)

    calm, start, track, d = run(False)
    assert d.min() > 0.7  # disturbance is still computed (and scored): above the flee threshold
    np.testing.assert_allclose(calm.animals.pos[0, 0, :2], track[30], atol=1e-9)  # ...but the track is followed
    assert calm.episodes.response_steps[0, 0, 2] == 30  # every step counted as flee
    react, _, track_r, _ = run(True)
    assert np.linalg.norm(react.animals.pos[0, 0, :2] - track_r[30]) > 10.0  # fled off the track


def test_replay_state_snapshot_continues_exactly(processed):
    cfg = _replay_cfg(processed, **{"world.max_steps": 30})
    a = Simulator(cfg, n_envs=2, seed=1)
    act = np.zeros((2, 1, 5))
    for _ in range(25):
        a.step(act)
    snap = a.get_state()
    b = Simulator(cfg, n_envs=2, seed=99)  # other episodes until restored
    b.set_state(snap)
    for _ in range(10):  # across the end of the episode: both reset to the same next episodes
        oa, *_ = a.step(act)
        ob, *_ = b.step(act)
        np.testing.assert_array_equal(oa, ob)
    np.testing.assert_array_equal(a.animal_params.episode_index, b.animal_params.episode_index)
    np.testing.assert_array_equal(a.animals.pos, b.animals.pos)


def test_replay_config_errors(processed, tmp_path):
    with pytest.raises(ConfigError, match="replay.data"):
        resolve("paper-single", behaviour="replay")
    with pytest.raises(ConfigError, match="replay.split"):
        resolve("paper-single", behaviour="replay", **{"replay.data": str(processed), "replay.split": "dev"})
    with pytest.raises(DataError, match="not a processed track folder"):
        Simulator(resolve("paper-single", **animals_option(f"replay:{tmp_path}/nothing")), n_envs=1)
    assert animals_option("replay:/a:b/c:train") == {"behaviour": "replay", "replay.data": "/a:b/c",
                                                      "replay.split": "train"}
    assert animals_option("replay:/a/b")["replay.split"] == "test"
    with pytest.raises(ValueError, match="expected replay:"):
        animals_option("gps:/a")
    assert len(ReplayBank(processed, "train")) + len(ReplayBank(processed, "test")) == len(ReplayBank(processed, "all"))


def test_evaluate_cli_on_replayed_tracks(processed, tmp_path):
    from wildsim.eval import evaluate as ev

    ev.main(["--policy", "baseline", "--animals", f"replay:{processed}:test", "--episodes", "2",
             "--out", str(tmp_path / "ev"), "--set", "world.max_steps=50"])
    summary = json.loads((tmp_path / "ev" / "summary.json").read_text())
    assert summary["replay"]["mean"]["length"] == 50.0
    cfg = json.loads((tmp_path / "ev" / "config.json").read_text())["replay"]
    assert cfg["movement"]["behaviour"] == "replay" and cfg["replay"]["split"] == "test"
