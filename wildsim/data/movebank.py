"""Movebank CSV -> projected, segmented, split and cached replay episodes (``parameters.md``, GPS data pipeline).

Pipeline, in order (every row read ends in exactly one bucket of the report: kept, or dropped by a reason):

1. read the CSV (gzip or plain, UTF-8): required columns ``timestamp``, ``location-long``, ``location-lat``,
   ``individual-local-identifier`` (or a user mapping); optional ``visible``, ``manually-marked-outlier``;
2. drop and count rows with missing coordinates, ``visible = false``, ``manually-marked-outlier = true``;
   timestamps to UTC (naive timestamps are UTC, as Movebank exports them); sort each track by time; of rows
   sharing a track and a timestamp keep the first in file order and count the others;
3. project to metres (UTM zone of the data's median position, or an azimuthal equidistant projection centred
   on it), float64;
4. split tracks at gaps above ``max_gap_s``; optional constant-velocity Kalman (RTS) smoothing per piece; split
   at non-positive dt and at speeds above ``speed_limit``;
5. keep segments with at least ``min_fixes`` fixes, ``min_duration_s`` and ``min_extent_m`` (bounding-box
   diagonal); centre each segment (its mean position is stored in ``segments.parquet``);
6. split individuals into train and test (seeded); cut each segment into consecutive ``episode_s`` episodes.

A *track* is one ``individual-local-identifier``; the *individual* (the unit of the train/test split) is the
track id, or the part of it matched by ``individual_regex`` (pigeons: ``ff1_A`` is flight ``ff1`` of bird ``A``,
and ``_(.+)$`` makes the bird the individual, so no bird is in both splits).

Processed folder (``process(csv, out)``): ``fixes.parquet`` (segment, t s since segment start, x, y m centred),
``segments.parquet``, ``manifest.parquet`` (one row per episode: individual, track, split, start UTC, duration,
fixes, extent, source file hash, fix range), ``ingest.json`` (report, configuration, source hash, the SHA-256 of
each table) and ``summary.md`` (the dataset summary, like the paper's Table 1). The folder is written whole beside
``out`` and renamed into place, so a killed ingest never leaves a half-written folder; every load checks the tables
against their recorded hashes. Re-running on the same input and configuration reuses the folder.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import gzip
import hashlib
import io
import json
import math
import os
import re
import shutil
import tempfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from wildsim.config import ConfigError, override
from wildsim.data import DataError
from wildsim.data.tracks import gps_noise

FORMAT_VERSION = 3  # 3: ingest.json records each file's SHA-256; folders are written whole, then renamed
TIMESTAMP, LON, LAT, TRACK = "timestamp", "location-long", "location-lat", "individual-local-identifier"
REQUIRED = (TIMESTAMP, LON, LAT, TRACK)
VISIBLE, OUTLIER = "visible", "manually-marked-outlier"
DROP_REASONS = ("missing_coordinates", "not_visible", "marked_outlier", "duplicate_timestamp", "stationary",
                "segment_too_few_fixes", "segment_too_short", "segment_too_small")
SPLITS = ("train", "test")


@dataclass(frozen=True)
class PipelineConfig:
    """Every constant of the GPS pipeline (defaults: ``parameters.md``; profiles ``ground`` / ``flying``)."""

    profile: str = "flying"  # ground (jackal: 20 m/s, 100 m) | flying (birds: 100 m/s, 250 m)
    max_gap_s: float = 20.0  # s, split a track at longer gaps
    speed_limit: float = 100.0  # m/s, split at faster steps (implausible)
    min_fixes: int = 100  # keep segments with at least this many fixes
    min_duration_s: float = 205.0  # s
    min_extent_m: float = 250.0  # m, bounding-box diagonal
    episode_s: float = 204.7  # s, consecutive replay episodes (2048 positions at 0.1 s)
    projection: str = "utm"  # utm (zone of the median position) | aeqd (centred on it)
    drop_stationary_m: float = 0.0  # m, drop fixes that moved less than this within drop_stationary_s; 0: off
    drop_stationary_s: float = 10.0  # s, ... on either side (pigeons: landed, 50 m within 10 s)
    smooth: bool = False  # constant-velocity Kalman (RTS) smoothing of each piece between gaps
    kalman_accel_sigma: float = 2.0  # m/s^2, white-acceleration process noise
    kalman_gps_sigma: float = 5.0  # m, position noise of a fix
    individual_regex: str | None = None  # the individual is regex group 1 (or the match) of the track id
    test_fraction: float = 0.25  # of individuals (at least one when there are two or more)
    split_seed: int = 0

    def validate(self) -> PipelineConfig:
        def check(cond: bool, name: str, msg: str) -> None:
            if not cond:
                raise ConfigError(f"pipeline.{name}: {msg}")

        check(self.profile in PROFILES, "profile", f"must be one of {tuple(PROFILES)}, got {self.profile!r}")
        for name in ("max_gap_s", "speed_limit", "episode_s", "kalman_accel_sigma", "kalman_gps_sigma",
                     "min_duration_s", "min_extent_m", "test_fraction", "drop_stationary_m", "drop_stationary_s"):
            v = getattr(self, name)
            check(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v), name,
                  f"must be a finite number, got {v!r}")
        for name in ("min_fixes", "split_seed"):
            v = getattr(self, name)
            check(isinstance(v, int) and not isinstance(v, bool), name, f"must be an integer, got {v!r}")
        for name in ("max_gap_s", "speed_limit", "kalman_accel_sigma", "kalman_gps_sigma"):
            check(getattr(self, name) > 0, name, f"must be > 0, got {getattr(self, name)}")
        # An episode shorter than a second holds at most a fix or two; cutting a track into them would not end.
        check(1.0 <= self.episode_s <= 1e6, "episode_s", f"must be in [1, 1e6] s, got {self.episode_s}")
        check(self.split_seed >= 0, "split_seed", f"must be >= 0, got {self.split_seed}")
        check(self.min_fixes >= 2, "min_fixes", f"must be >= 2, got {self.min_fixes}")
        check(self.min_duration_s >= 0 and self.min_extent_m >= 0, "min_duration_s", "filters must be >= 0")
        check(self.drop_stationary_m >= 0, "drop_stationary_m", f"must be >= 0, got {self.drop_stationary_m}")
        check(self.drop_stationary_s > 0, "drop_stationary_s", f"must be > 0, got {self.drop_stationary_s}")
        check(self.projection in ("utm", "aeqd"), "projection", f"must be utm or aeqd, got {self.projection!r}")
        check(0.0 <= self.test_fraction < 1.0, "test_fraction", f"must be in [0, 1), got {self.test_fraction}")
        if self.individual_regex is not None:
            try:
                re.compile(self.individual_regex)
            except re.error as e:
                raise ConfigError(f"pipeline.individual_regex: {e}") from e
        return self


PROFILES = {"ground": {"speed_limit": 20.0, "min_extent_m": 100.0},
            "flying": {"speed_limit": 100.0, "min_extent_m": 250.0}}


def pipeline_config(profile: str = "flying", **overrides: Any) -> PipelineConfig:
    """A validated pipeline config from a profile and field overrides (``max_gap_s=45``)."""
    if profile not in PROFILES:
        raise ConfigError(f"pipeline.profile: must be one of {tuple(PROFILES)}, got {profile!r}")
    return override(PipelineConfig(profile=profile, **PROFILES[profile]), overrides, "pipeline.").validate()


# ---------------------------------------------------------------------------------------------
# Reading.

def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# Bounds on what a file may ask of the reader (a Movebank export: tens of columns, lines of a few hundred bytes, gzip
# compressing CSV text 10-12 times: the pigeons 11.2, the bats 9.9).
MAX_RATIO = 100  # a gzip file may inflate to at most this many times its size (a decompression bomb: 1000x)
MAX_LINE_BYTES = 1 << 20  # the longest line (the header included)
MAX_COLUMNS = 4096
SHOWN = 60  # characters of a cell an error message shows at most


def _raw_bytes(path: Path) -> bytes:
    """The file's bytes, gunzipped if it is gzip: inflated once without keeping the bytes, to refuse a file that
    inflates past ``MAX_RATIO`` times its size before holding any of it, then read."""
    with open(path, "rb") as f:
        head = f.read(2)
    if head != b"\x1f\x8b":
        return path.read_bytes()
    limit = MAX_RATIO * path.stat().st_size + (1 << 20)
    try:
        with gzip.open(path, "rb") as f:
            total = 0
            while block := f.read(1 << 20):
                total += len(block)
                if total > limit:
                    raise DataError(f"{path}: refused: it inflates to more than {MAX_RATIO} times its size "
                                    f"({path.stat().st_size:,} bytes; a CSV compresses about 10 times)")
        with gzip.open(path, "rb") as f:
            return f.read()
    except (OSError, EOFError, zlib.error) as e:  # gzip.BadGzipFile is an OSError; a corrupt stream a zlib.error
        raise DataError(f"{path}: cannot read the gzip stream ({type(e).__name__}: {str(e)[:120]})") from None


def _decode(path: Path, raw: bytes) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as e:
        line = raw[: e.start].count(b"\n") + 1
        col = e.start - (raw.rfind(b"\n", 0, e.start) + 1) + 1
        raise DataError(f"{path}: line {line}, byte {col}: not UTF-8 (byte 0x{raw[e.start]:02x}); "
                        f"re-export the file as UTF-8") from None


def _check_lines(path: Path, raw: bytes) -> None:
    """No line longer than ``MAX_LINE_BYTES`` (found with numpy over the newlines, never echoed)."""
    ends = np.flatnonzero(np.frombuffer(raw, np.uint8) == 10)
    starts = np.concatenate([[0], ends + 1])
    lengths = np.append(ends, len(raw)) - starts
    long = np.flatnonzero(lengths > MAX_LINE_BYTES)
    if long.size:
        raise DataError(f"{path}: line {long[0] + 1} is {lengths[long[0]]:,} bytes long; a CSV line of a tracking "
                        f"export is far shorter (limit {MAX_LINE_BYTES:,})")


def _header(path: Path, text: str) -> list[str]:
    """The header's column names, duplicates made unique in one pass (``name``, ``name.1``, ``name.2``, ... as
    pandas names them, without its quadratic search)."""
    end = text.find("\n")
    first = next(csv.reader(io.StringIO(text[: end if end >= 0 else len(text)])), [])
    if len(first) > MAX_COLUMNS:
        raise DataError(f"{path}: the header has {len(first):,} columns (limit {MAX_COLUMNS:,})")
    taken, out = set(first), []
    seen: dict[str, int] = {}
    for name in first:
        if name in seen:
            k = seen[name]
            while f"{name}.{k}" in taken:
                k += 1
            seen[name] = k + 1
            name = f"{name}.{k}"
            taken.add(name)
        else:
            seen[name] = 1
        out.append(name)
    return out


def show(value) -> str:
    """A cell as an error message shows it: quoted, at most ``SHOWN`` characters."""
    text = str(value)
    return repr(text) if len(text) <= SHOWN else repr(text[:SHOWN]) + f"... ({len(text):,} characters)"


def file_line(text: str, row: int) -> int:
    """The physical line (1-based) on which data row ``row`` (0-based) starts, as the CSV reader counts rows: a
    quoted field may hold newlines (the row goes on over them) and blank lines are no rows. Walked only for an
    error message."""
    record, quoted = -1, False
    for lineno, line in enumerate(text.split("\n"), start=1):
        if not quoted:
            if line.strip("\r") == "":
                continue
            record += 1
            if record == row + 1:  # record 0 is the header
                return lineno
        quoted ^= line.count('"') % 2 == 1
    return row + 2


# Timestamps a tracking fix can carry (and pandas can hold at nanosecond resolution).
TIME_RANGE = (pd.Timestamp("1900-01-01", tz="UTC"), pd.Timestamp("2200-01-01", tz="UTC"))


def read_movebank(path: str | Path, columns: dict[str, str] | None = None) -> tuple[pd.DataFrame, dict]:
    """Read and clean a Movebank CSV; returns (fixes, report).

    ``columns`` maps a required Movebank name to the file's column name (``{"timestamp": "time"}``).
    Fixes: columns ``track``, ``time`` (UTC), ``lon``, ``lat``, ``row`` (0-based data row), sorted by track
    and time, duplicates resolved. The report counts rows read and dropped by reason.
    """
    path = Path(path)
    df, names, text = _read_table(path, columns)

    def _line(i) -> int:
        return file_line(text, int(i))

    if len(df) == 0:
        raise DataError(f"{path}: no data rows after the header")
    n_read = len(df)
    lon, lat, time, track = _checked_fields(path, df, names, _line)
    drop = {r: 0 for r in DROP_REASONS}
    keep = np.isfinite(lon) & np.isfinite(lat)
    drop["missing_coordinates"] = int((~keep).sum())
    for key, reason, flag in ((VISIBLE, "not_visible", "false"), (OUTLIER, "marked_outlier", "true")):
        col = (columns or {}).get(key, key)
        if col in df.columns:
            hit = keep & (df[col].str.strip().str.lower() == flag).to_numpy()
            drop[reason] = int(hit.sum())
            keep &= ~hit
    fixes = pd.DataFrame({"track": track, "time": time, "lon": lon, "lat": lat, "row": np.arange(n_read)})[keep]
    fixes = fixes.sort_values(["track", "time"], kind="stable")
    dup = fixes.duplicated(["track", "time"], keep="first").to_numpy()
    drop["duplicate_timestamp"] = int(dup.sum())
    fixes = fixes[~dup].reset_index(drop=True)
    if len(fixes) == 0:
        raise DataError(f"{path}: all {n_read} rows were dropped ({_reasons(drop)})")
    return fixes, {"file": str(path), "rows_read": n_read, "dropped": drop}


def _read_table(path: Path, columns: dict[str, str] | None) -> tuple[pd.DataFrame, dict[str, str], str]:
    """The file's text and the columns read (as strings), with the required names mapped through ``columns``; a
    ``DataError`` for a missing, empty, undecodable or malformed file, an unknown mapping or a missing column."""
    if not path.is_file():
        raise DataError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise DataError(f"{path}: the file is empty")
    raw = _raw_bytes(path)
    _check_lines(path, raw)
    text = _decode(path, raw)
    del raw
    if not text.strip():
        raise DataError(f"{path}: the file is empty")
    names = {k: (columns or {}).get(k, k) for k in REQUIRED}
    unknown = set(columns or {}) - set(REQUIRED) - {VISIBLE, OUTLIER}
    if unknown:
        raise DataError(f"column mapping: unknown Movebank column(s) {sorted(unknown)}; mappable: "
                        f"{list(REQUIRED) + [VISIBLE, OUTLIER]}")
    header = _header(path, text.lstrip("\ufeff"))
    missing = [f"{want!r}" + (f" (mapped from {k!r})" if want != k else "") for k, want in names.items()
               if want not in header]
    if missing:
        shown = ", ".join(show(h) for h in header[:30]) + (f", ... ({len(header)} columns)" if len(header) > 30
                                                           else "")
        raise DataError(f"{path}: missing required column(s) {', '.join(missing)}; the file has [{shown}]; map "
                        f"other names with --column NAME=COLUMN")
    wanted = set(names.values()) | {(columns or {}).get(k, k) for k in (VISIBLE, OUTLIER)}
    use = [i for i, h in enumerate(header) if h in wanted]
    try:  # only the columns read are converted; the header's names given, so pandas does not rename duplicates
        df = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False, header=0, names=header, usecols=use,
                         encoding_errors="strict")
    except (pd.errors.ParserError, ValueError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise DataError(f"{path}: not a CSV file ({first[:200]})") from None

    return df, names, text


def _checked_fields(path: Path, df: pd.DataFrame, names: dict[str, str], _line
                    ) -> tuple[np.ndarray, np.ndarray, pd.Series, np.ndarray]:
    """Longitude, latitude (degrees), time (UTC) and track of every row, each checked: coordinates in range,
    timestamps parseable and within ``TIME_RANGE``, no empty identifier (``_line``: a data row's line in the file)."""
    lon = _numbers(path, df[names[LON]], names[LON], _line)
    lat = _numbers(path, df[names[LAT]], names[LAT], _line)
    for col, vals, lim in ((names[LAT], lat, 90.0), (names[LON], lon, 180.0)):
        bad = np.nonzero(np.abs(vals) > lim)[0]
        if bad.size:
            raise DataError(f"{path}: line {_line(bad[0])}, column {col!r}: {vals[bad[0]]} is outside "
                            f"[-{lim:g}, {lim:g}] ({bad.size} row(s) out of range)")
    time = pd.to_datetime(df[names[TIMESTAMP]], utc=True, errors="coerce", format="ISO8601")
    bad = np.nonzero(time.isna().to_numpy())[0]
    if bad.size:
        raise DataError(f"{path}: line {_line(bad[0])}, column {names[TIMESTAMP]!r}: cannot parse timestamp "
                        f"{show(df[names[TIMESTAMP]].iloc[bad[0]])} ({bad.size} row(s) unparseable; expected "
                        f"YYYY-MM-DD HH:MM:SS[.fff], UTC)")
    out_of_range = np.nonzero(((time < TIME_RANGE[0]) | (time >= TIME_RANGE[1])).to_numpy())[0]
    if out_of_range.size:
        raise DataError(f"{path}: line {_line(out_of_range[0])}, column {names[TIMESTAMP]!r}: timestamp "
                        f"{show(df[names[TIMESTAMP]].iloc[out_of_range[0]])} is outside {TIME_RANGE[0].year}.."
                        f"{TIME_RANGE[1].year - 1} ({out_of_range.size} row(s))")
    track = df[names[TRACK]].to_numpy()
    empty = np.nonzero(track == "")[0]
    if empty.size:
        raise DataError(f"{path}: line {_line(empty[0])}, column {names[TRACK]!r}: empty individual identifier")
    return lon, lat, time, track


def _numbers(path: Path, col: pd.Series, name: str, _line) -> np.ndarray:
    """Floats of a coordinate column; empty cells are NaN (dropped later), anything else unparseable errs (``_line``:
    a data row's line in the file)."""
    vals = pd.to_numeric(col.replace("", np.nan), errors="coerce").to_numpy(np.float64)
    bad = np.nonzero(np.isnan(vals) & (col != "").to_numpy() & (col.str.lower() != "nan").to_numpy())[0]
    if bad.size:
        raise DataError(f"{path}: line {_line(bad[0])}, column {name!r}: not a number: {show(col.iloc[bad[0]])}")
    return vals


def _reasons(drop: dict) -> str:
    return ", ".join(f"{k.replace('_', ' ')}: {v}" for k, v in drop.items() if v) or "no reason recorded"


# ---------------------------------------------------------------------------------------------
# Projection.

def projection_crs(lon: np.ndarray, lat: np.ndarray, kind: str = "utm") -> str:
    """The projected CRS of the data: the UTM zone of the median position, or an AEQD centred on it."""
    lon0, lat0 = float(np.median(lon)), float(np.median(lat))
    if kind == "aeqd":
        return f"+proj=aeqd +lat_0={lat0:.8f} +lon_0={lon0:.8f} +datum=WGS84 +units=m +no_defs"
    zone = int(math.floor((lon0 + 180.0) / 6.0)) % 60 + 1
    return f"EPSG:{(32600 if lat0 >= 0 else 32700) + zone}"


def project(lon: np.ndarray, lat: np.ndarray, crs: str) -> tuple[np.ndarray, np.ndarray]:
    """WGS84 degrees -> metres in ``crs`` (float64), and back with ``unproject``."""
    from pyproj import Transformer

    t = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    x, y = t.transform(np.asarray(lon, np.float64), np.asarray(lat, np.float64))
    return np.asarray(x, np.float64), np.asarray(y, np.float64)


def unproject(x: np.ndarray, y: np.ndarray, crs: str) -> tuple[np.ndarray, np.ndarray]:
    from pyproj import Transformer

    t = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
    lon, lat = t.transform(np.asarray(x, np.float64), np.asarray(y, np.float64))
    return np.asarray(lon, np.float64), np.asarray(lat, np.float64)


# ---------------------------------------------------------------------------------------------
# Segmentation.

def epoch_seconds(time: pd.Series) -> np.ndarray:
    """UTC timestamps -> float64 seconds since 1970 (any datetime resolution)."""
    return (time - pd.Timestamp(0, tz="UTC")).dt.total_seconds().to_numpy(np.float64)


def _ids(breaks: np.ndarray) -> np.ndarray:
    """Segment id of every fix from a boolean 'a new segment starts here' array (first entry True)."""
    return np.cumsum(breaks) - 1


def kalman_smooth(t: np.ndarray, x: np.ndarray, y: np.ndarray, seg: np.ndarray, accel_sigma: float,
                  gps_sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Constant-velocity Kalman filter and Rauch-Tung-Striebel smoother of every segment at once.

    Args:
      t, x, y: (n,) s and m, sorted by time within each segment. seg: (n,) segment ids, contiguous, from 0.
      accel_sigma: m/s^2, white-acceleration process noise. gps_sigma: m, fix noise.

    Returns:
      smoothed x, y (n,). The segments are stepped in lockstep (index k of every segment at once); x and y
      share one covariance (same times and noise), kept as the three entries (a, b, c) of [[a, b], [b, c]].
    """
    starts = np.flatnonzero(np.r_[True, seg[1:] != seg[:-1]])
    lens = np.diff(np.r_[starts, len(seg)])
    n_seg, width = len(starts), int(lens.max())
    idx = starts[:, None] + np.minimum(np.arange(width)[None, :], lens[:, None] - 1)  # (S, L), last fix repeated
    valid = np.arange(width)[None, :] < lens[:, None]
    tt, z = t[idx], np.stack([x[idx], y[idx]], -1)  # (S, L), (S, L, 2)
    q, r = accel_sigma**2, gps_sigma**2
    p = np.zeros((n_seg, width, 2))
    v = np.zeros((n_seg, width, 2))
    pp, vp = np.zeros_like(p), np.zeros_like(v)  # predictions
    cov = np.zeros((n_seg, width, 3))
    covp = np.zeros_like(cov)
    p[:, 0], cov[:, 0] = z[:, 0], (r, 0.0, 100.0)
    for k in range(1, width):
        d = np.where(valid[:, k], tt[:, k] - tt[:, k - 1], 0.0)
        a, b, c = cov[:, k - 1].T
        ap = a + 2 * d * b + d * d * c + q * d**3 / 3
        bp = b + d * c + q * d * d / 2
        cp = c + q * d
        covp[:, k] = np.stack([ap, bp, cp], -1)
        pp[:, k] = p[:, k - 1] + d[:, None] * v[:, k - 1]
        vp[:, k] = v[:, k - 1]
        s = ap + r
        k0, k1 = ap / s, bp / s
        innov = z[:, k] - pp[:, k]
        p[:, k] = pp[:, k] + k0[:, None] * innov
        v[:, k] = vp[:, k] + k1[:, None] * innov
        cov[:, k] = np.stack([ap * (1 - k0), bp * (1 - k0), cp - k1 * bp], -1)
    ps, vs = p.copy(), v.copy()
    for k in range(width - 2, -1, -1):
        nxt = valid[:, k + 1]
        d = np.where(nxt, tt[:, k + 1] - tt[:, k], 0.0)
        a, b, c = cov[:, k].T
        ap, bp, cp = covp[:, k + 1].T
        det = np.where(nxt, ap * cp - bp * bp, 1.0)
        f00, f01, f10, f11 = a + b * d, b, b + c * d, c  # P F^T
        g00, g01, g11 = cp / det, -bp / det, ap / det  # (P^-)^-1
        c00, c01 = f00 * g00 + f01 * g01, f00 * g01 + f01 * g11
        c10, c11 = f10 * g00 + f11 * g01, f10 * g01 + f11 * g11
        dp, dv = ps[:, k + 1] - pp[:, k + 1], vs[:, k + 1] - vp[:, k + 1]
        ps[:, k] = np.where(nxt[:, None], p[:, k] + c00[:, None] * dp + c01[:, None] * dv, p[:, k])
        vs[:, k] = np.where(nxt[:, None], v[:, k] + c10[:, None] * dp + c11[:, None] * dv, v[:, k])
    out = ps[valid]  # rows in segment order, fixes in time order: the input order
    return out[:, 0], out[:, 1]


def stationary(t: np.ndarray, x: np.ndarray, y: np.ndarray, track: np.ndarray, radius_m: float, window_s: float
               ) -> np.ndarray:
    """(n,) True at fixes that moved less than ``radius_m`` within ``window_s`` on either side: every fix of the
    same track within ``window_s`` before and after lies within ``radius_m`` of it (the pigeon data's "landed"
    rule), and there is at least one such fix. ``t`` s sorted within each track, ``x``, ``y`` m."""
    n = len(t)
    far = np.zeros(n, bool)  # some fix within the window is farther than the radius
    seen = np.zeros(n, bool)
    for sign in (1, -1):
        k = 1
        while True:
            j = np.arange(n) + sign * k
            ok = (j >= 0) & (j < n)
            jj = np.clip(j, 0, n - 1)
            ok &= (track[jj] == track) & (np.abs(t[jj] - t) <= window_s)
            if not ok.any():
                break
            seen |= ok
            far |= ok & (np.hypot(x[jj] - x, y[jj] - y) >= radius_m)
            k += 1
    return seen & ~far


def segment(fixes: pd.DataFrame, cfg: PipelineConfig) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """Split projected fixes (``track``, ``time``, ``x``, ``y`` sorted) into filtered, centred segments.

    Returns (fixes of kept segments with ``segment``, ``t``, ``x``, ``y`` centred; segments table; report).
    """
    track = fixes["track"].to_numpy()
    t_abs = epoch_seconds(fixes["time"])
    x, y = fixes["x"].to_numpy().copy(), fixes["y"].to_numpy().copy()
    n = len(track)
    new_track = np.r_[True, track[1:] != track[:-1]]
    dt = np.r_[np.inf, np.diff(t_abs)]
    gap = ~new_track & (dt > cfg.max_gap_s)
    piece = _ids(new_track | gap)
    gps_sigma = gps_noise(t_abs - t_abs[0] if n else t_abs, x - x.mean() if n else x, y - y.mean() if n else y,
                          piece, 3) if n else 0.0
    if cfg.smooth:
        x, y = kalman_smooth(t_abs, x, y, piece, cfg.kalman_accel_sigma, cfg.kalman_gps_sigma)
    inside = ~(new_track | gap)
    step = np.r_[0.0, np.hypot(np.diff(x), np.diff(y))]
    nonpos = inside & (dt <= 0)
    fast = inside & ~nonpos & (step > cfg.speed_limit * np.where(dt > 0, dt, 1.0))
    seg = _ids(new_track | gap | nonpos | fast)
    report = {"tracks": int(new_track.sum()), "gaps_over_max_gap": int(gap.sum()), "non_positive_dt": int(nonpos.sum()),
              "implausible_speed": int(fast.sum()), "segments_before_filters": int(seg[-1] + 1) if n else 0,
              "gps_sigma_m": gps_sigma}
    g = pd.DataFrame({"seg": seg, "t": t_abs, "x": x, "y": y}).groupby("seg", sort=True)
    st = g.agg(n=("t", "size"), t0=("t", "min"), t1=("t", "max"), xmin=("x", "min"), xmax=("x", "max"),
               ymin=("y", "min"), ymax=("y", "max"), cx=("x", "mean"), cy=("y", "mean"))
    st["duration"] = st.t1 - st.t0
    st["extent"] = np.hypot(st.xmax - st.xmin, st.ymax - st.ymin)
    reason = np.where(st.n < cfg.min_fixes, "segment_too_few_fixes",
                      np.where(st.duration < cfg.min_duration_s, "segment_too_short",
                               np.where(st.extent < cfg.min_extent_m, "segment_too_small", "")))
    report["dropped"] = {r: int(st.n[reason == r].sum()) for r in ("segment_too_few_fixes", "segment_too_short",
                                                                   "segment_too_small")}
    report["segments_dropped"] = {r: int((reason == r).sum()) for r in report["dropped"]}
    kept_seg = st.index.to_numpy()[reason == ""]
    new_id = np.full(len(st), -1)
    new_id[kept_seg] = np.arange(len(kept_seg))
    sid = new_id[seg]
    keep = sid >= 0
    ks = st.loc[kept_seg]
    first = np.searchsorted(seg, kept_seg)
    segments = pd.DataFrame({
        "segment": np.arange(len(kept_seg)), "track": track[first],
        "start": fixes["time"].iloc[first].to_numpy(), "duration": ks.duration.to_numpy(), "fixes": ks.n.to_numpy(),
        "extent_m": ks.extent.to_numpy(), "x0": ks.cx.to_numpy(), "y0": ks.cy.to_numpy()})
    out = pd.DataFrame({"segment": sid[keep].astype(np.int32), "t": t_abs[keep] - ks.t0.to_numpy()[sid[keep]],
                        "x": x[keep] - ks.cx.to_numpy()[sid[keep]], "y": y[keep] - ks.cy.to_numpy()[sid[keep]]})
    return out, segments, report


def _round_sig(v: float, up: bool) -> float:
    """``v`` > 0 rounded up (or down) to two significant digits."""
    if v <= 0:
        return 0.0
    q = 10.0 ** (math.floor(math.log10(v)) - 1)
    return (math.ceil(v / q - 1e-9) if up else math.floor(v / q + 1e-9)) * q


def advice(raw: pd.DataFrame, cfg: PipelineConfig) -> str:
    """What to tell a user whose data keep no segment: each individual's median fix interval and, computed from
    the data, settings under which segments pass: ``max_gap_s`` 2.5 x the largest median interval (two
    significant digits, never below the current), and the filters relaxed (never tightened) to the median
    segment at that gap, or lower quantiles until some segment passes."""
    t, tracks = epoch_seconds(raw.time), raw.track.to_numpy()
    same = tracks[1:] == tracks[:-1]
    ind = individual_of(tracks[1:][same], cfg.individual_regex)
    med = pd.Series(np.diff(t)[same]).groupby(ind).median()
    text = "median fix interval per individual: " + ", ".join(
        f"{k!r}: {v:.4g} s" for k, v in med.head(10).items()) + (" ..." if len(med) > 10 else "")
    if med.empty:
        return text + " (no individual has two fixes)"
    gap = max(cfg.max_gap_s, _round_sig(2.5 * float(med.max()), up=True))
    loose = dataclasses.replace(cfg, max_gap_s=gap, min_fixes=2, min_duration_s=0.0, min_extent_m=0.0)
    _, segs, _ = segment(raw, loose)
    for q in (0.5, 0.25, 0.0):
        if len(segs) == 0:
            break
        over = {"max_gap_s": gap, "min_fixes": min(cfg.min_fixes, max(2, int(np.quantile(segs.fixes, q)))),
                "min_duration_s": min(cfg.min_duration_s, _round_sig(float(np.quantile(segs.duration, q)), False)),
                "min_extent_m": min(cfg.min_extent_m, _round_sig(float(np.quantile(segs.extent_m, q)), False))}
        trial = dataclasses.replace(cfg, **over)
        if len(segment(raw, trial)[1]):
            sets = " ".join(f"{k}={v:g}" for k, v in over.items() if v != getattr(cfg, k))
            return text + f"; settings that keep segments: --profile {cfg.profile} --set {sets}"
    return text + f"; no setting keeps a segment (even max_gap_s={gap:g} with the filters off)"


def individual_of(tracks: np.ndarray, regex: str | None) -> np.ndarray:
    """The individual of each track id (the whole id, or group 1 / the match of ``regex``)."""
    if regex is None:
        return np.asarray(tracks, dtype=object)
    pat = re.compile(regex)
    out = []
    for tr in tracks:
        m = pat.search(str(tr))
        if m is None:
            raise DataError(f"individual_regex {regex!r} does not match track {str(tr)!r}")
        out.append(m.group(1) if pat.groups else m.group(0))
    return np.asarray(out, dtype=object)


def split_individuals(individuals: list[str], test_fraction: float, seed: int) -> dict[str, str]:
    """Seeded split of individuals: ``round(test_fraction * n)`` (at least one when n >= 2) go to test."""
    ids = sorted(set(individuals))
    n_test = 0 if len(ids) < 2 or test_fraction == 0 else min(len(ids) - 1, max(1, round(test_fraction * len(ids))))
    order = np.random.default_rng(seed).permutation(len(ids))
    test = {ids[i] for i in order[:n_test]}
    return {i: ("test" if i in test else "train") for i in ids}


def cut_episodes(fixes: pd.DataFrame, segments: pd.DataFrame, episode_s: float) -> pd.DataFrame:
    """Consecutive ``episode_s`` episodes of every segment, as fix ranges [i0, i1) of ``fixes``.

    An episode starts at a fix and ends at the first fix at or after ``start + episode_s`` (kept in the
    episode so that interpolation covers its end); the next episode starts at that fix.
    """
    t = fixes["t"].to_numpy()
    seg = fixes["segment"].to_numpy()
    bounds = np.searchsorted(seg, np.arange(len(segments) + 1))
    rows = []
    for s in range(len(segments)):
        a, b = bounds[s], bounds[s + 1]
        ts = t[a:b]
        i = 0
        while True:
            j = max(i + 1, int(np.searchsorted(ts, ts[i] + episode_s - 1e-9)))  # always moves on
            if j >= len(ts):
                break
            rows.append((s, a + i, a + j + 1, ts[i]))
            i = j
    return pd.DataFrame(rows, columns=["segment", "i0", "i1", "t0"])


# ---------------------------------------------------------------------------------------------
# The whole pipeline, with its cache.

def process(csv: str | Path, out: str | Path, cfg: PipelineConfig | None = None,
            columns: dict[str, str] | None = None, force: bool = False, progress: bool = False,
            invocation: dict | None = None) -> dict:
    """Ingest ``csv`` into the folder ``out`` (see the module docstring); returns the ingest record (with
    ``invocation``, ``wildsim.tools.cli.invocation``, when given: the command that made the folder).

    Reuses ``out`` when it already holds this file (same SHA-256) processed with the same configuration.
    """
    from tqdm import tqdm

    csv, out = Path(csv), Path(out)
    cfg = (cfg or PipelineConfig()).validate()
    if not csv.is_file():
        raise DataError(f"{csv}: no such file")
    sha = file_sha256(csv)
    key = {"format": FORMAT_VERSION, "source_sha256": sha, "pipeline": dataclasses.asdict(cfg),
           "columns": dict(sorted((columns or {}).items()))}
    cached = None if force else _cached_record(out, key)
    if cached is not None:
        return cached | {"cached": True}
    bar = tqdm(total=5, desc=f"ingest {csv.name}", unit="stage", disable=not progress)
    raw, report = read_movebank(csv, columns)
    bar.update()
    crs = projection_crs(raw.lon.to_numpy(), raw.lat.to_numpy(), cfg.projection)
    raw["x"], raw["y"] = project(raw.lon.to_numpy(), raw.lat.to_numpy(), crs)
    bar.update()
    if cfg.drop_stationary_m > 0:
        still = stationary(epoch_seconds(raw.time), raw.x.to_numpy(), raw.y.to_numpy(), raw.track.to_numpy(),
                           cfg.drop_stationary_m, cfg.drop_stationary_s)
        report["dropped"]["stationary"] = int(still.sum())
        raw = raw[~still].reset_index(drop=True)
        if len(raw) == 0:
            raise DataError(f"{csv}: every fix is stationary (drop_stationary_m={cfg.drop_stationary_m:g}, "
                            f"drop_stationary_s={cfg.drop_stationary_s:g})")
    fixes, segments, seg_report = segment(raw, cfg)
    bar.update()
    report["dropped"].update(seg_report.pop("dropped"))
    report.update(seg_report)
    report["fixes_kept"] = len(fixes)
    lost = sorted(set(raw.track) - set(segments.track))
    counts = raw[raw.track.isin(lost)].groupby("track").size()
    report["tracks_without_segments"] = {str(k): int(v) for k, v in counts.items()}  # their fixes, all dropped
    if len(segments) == 0:
        counts = raw.groupby("track").size()
        raise DataError(f"{csv}: no segment passes the filters (>= {cfg.min_fixes} fixes, >= {cfg.min_duration_s} s, "
                        f">= {cfg.min_extent_m} m, gaps <= {cfg.max_gap_s} s); fixes per individual: "
                        + ", ".join(f"{k!r}: {v}" for k, v in counts.head(10).items())
                        + (" ..." if len(counts) > 10 else "") + f"; dropped: {_reasons(report['dropped'])}; "
                        + advice(raw, cfg))
    segments["individual"] = individual_of(segments.track.to_numpy(), cfg.individual_regex)
    split = split_individuals(list(segments.individual), cfg.test_fraction, cfg.split_seed)
    segments["split"] = segments.individual.map(split)
    episodes = cut_episodes(fixes, segments, cfg.episode_s)
    bar.update()
    manifest = episode_manifest(fixes, segments, episodes, sha)
    segments = segments.astype({"individual": str, "track": str})
    summ = summary(raw, fixes, segments, manifest, report, cfg)
    record = key | {"source": str(csv), "crs": crs, "report": report, "summary": summ,
                    "split": {s: sorted(k for k, v in split.items() if v == s) for s in SPLITS}}
    if invocation is not None:
        record["invocation"] = invocation
    _write_folder(out, record, {"fixes.parquet": fixes, "segments.parquet": segments,
                                "manifest.parquet": manifest.astype({"individual": str, "track": str})})
    bar.update()
    bar.close()
    return record | {"cached": False}


def _cached_record(out: Path, key: dict) -> dict | None:
    """The ingest record of ``out`` when it already holds this input processed the same way (``key``), else None;
    ``DataError`` when ``out`` is a folder of other files (it is never replaced)."""
    record_path = out / "ingest.json"
    if out.exists() and not record_path.is_file() and (not out.is_dir() or any(out.iterdir())):
        raise DataError(f"{out}: exists and is not a processed track folder (no ingest.json); choose another --out")
    if not record_path.is_file():
        return None
    try:
        old = _read_record(out)
    except DataError:
        return None  # damaged or from an older wildsim: process again
    return old if {k: old.get(k) for k in key} == key else None


def episode_manifest(fixes: pd.DataFrame, segments: pd.DataFrame, episodes: pd.DataFrame, sha: str) -> pd.DataFrame:
    """One row per episode: individual, track, split, segment, start (UTC), duration, fixes, extent, fix range."""
    t = fixes.t.to_numpy()
    ex, ey = fixes.x.to_numpy(), fixes.y.to_numpy()
    i0, i1 = episodes.i0.to_numpy(), episodes.i1.to_numpy()
    ext = [math.hypot(np.ptp(ex[a:b]), np.ptp(ey[a:b])) for a, b in zip(i0, i1, strict=True)]
    sg = segments.iloc[episodes.segment.to_numpy()]
    return pd.DataFrame({
        "episode": np.arange(len(episodes)), "individual": sg.individual.to_numpy(), "track": sg.track.to_numpy(),
        "split": sg.split.to_numpy(), "segment": episodes.segment.to_numpy(),
        "start": sg.start.reset_index(drop=True) + pd.to_timedelta(episodes.t0.to_numpy(), unit="s"),
        "duration": t[i1 - 1] - t[i0], "fixes": i1 - i0, "extent_m": ext, "i0": i0, "i1": i1,
        "source_sha256": sha})


def _write_folder(out: Path, record: dict, tables: dict[str, pd.DataFrame]) -> None:
    """The processed folder, written whole beside ``out`` and renamed into place; ``record`` gains the tables'
    SHA-256."""
    with _new_folder(out) as tmp:
        for name, table in tables.items():
            table.to_parquet(tmp / name, index=False)
        record["files"] = {name: file_sha256(tmp / name) for name in PARQUETS}
        (tmp / "ingest.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
        (tmp / "summary.md").write_text(summary_markdown(record) + "\n")


PARQUETS = ("fixes.parquet", "segments.parquet", "manifest.parquet")


def summary(raw: pd.DataFrame, fixes: pd.DataFrame, segments: pd.DataFrame, manifest: pd.DataFrame, report: dict,
            cfg: PipelineConfig) -> dict:
    """Dataset summary like the paper's Table 1 (on the cleaned fixes), plus what the pipeline kept."""
    t = epoch_seconds(raw.time)
    tracks = raw.track.to_numpy()
    inds = individual_of(np.unique(tracks), cfg.individual_regex)
    per_track = pd.DataFrame({"track": tracks, "t": t}).groupby("track").t.agg(["min", "max", "size"])
    per_track["individual"] = individual_of(per_track.index.to_numpy(), cfg.individual_regex)
    per_ind = per_track.assign(hours=(per_track["max"] - per_track["min"]) / 3600).groupby("individual").agg(
        hours=("hours", "sum"), samples=("size", "sum"))
    dts = np.diff(t)[tracks[1:] == tracks[:-1]]
    return {
        "tracks": int(len(per_track)), "individuals": int(len(set(inds))),
        "mean_tracking_hours_per_individual": float(per_ind.hours.mean()),
        "mean_samples_per_individual": float(per_ind.samples.mean()),
        "total_samples": int(len(raw)), "rows_read": report["rows_read"],
        "median_interval_s": float(np.median(dts)) if dts.size else float("nan"),
        "gaps_over_max_gap": report["gaps_over_max_gap"], "max_gap_s": cfg.max_gap_s,
        "segments": int(len(segments)), "fixes_in_segments": int(len(fixes)),
        "segment_hours": float(segments.duration.sum() / 3600),
        "episodes": {s: int((manifest.split == s).sum()) for s in SPLITS},
        "individuals_by_split": {s: int(segments[segments.split == s].individual.nunique()) for s in SPLITS},
    }


SUMMARY_ROWS = (
    ("tracks", "Tracks (individual-local-identifier)", "{:,}"),
    ("individuals", "Individuals (split unit)", "{:,}"),
    ("mean_tracking_hours_per_individual", "Mean tracking time per individual (hours)", "{:,.2f}"),
    ("mean_samples_per_individual", "Mean number of samples per individual", "{:,.0f}"),
    ("total_samples", "Total number of samples (after cleaning)", "{:,}"),
    ("median_interval_s", "Median sampling interval (s)", "{:.1f}"),
    ("gaps_over_max_gap", "Gaps over max_gap", "{:,}"),
    ("segments", "Segments kept", "{:,}"),
    ("fixes_in_segments", "Fixes in kept segments", "{:,}"),
    ("segment_hours", "Hours in kept segments", "{:,.2f}"),
)


def summary_markdown(record: dict) -> str:
    """The dataset summary and the dropped-row counts as Markdown."""
    s, rep = record["summary"], record["report"]
    lines = [f"Dataset summary of `{Path(record['source']).name}` (sha256 {record['source_sha256'][:12]}, "
             f"projection {record['crs']}, max_gap {s['max_gap_s']:g} s)", "", "| Property | Value |", "|---|---|"]
    lines += [f"| {label} | {fmt.format(s[k])} |" for k, label, fmt in SUMMARY_ROWS]
    ep, ind = s["episodes"], s["individuals_by_split"]
    lines.append(f"| Episodes train / test (individuals) | {ep['train']:,} ({ind['train']}) / {ep['test']:,} "
                 f"({ind['test']}) |")
    lines += ["", f"Rows read: {rep['rows_read']:,}; kept in segments: {rep['fixes_kept']:,}; dropped:", "",
              "| Reason | Rows |", "|---|---|"]
    lines += [f"| {k.replace('_', ' ')} | {v:,} |" for k, v in rep["dropped"].items()]
    lost = rep.get("tracks_without_segments", {})
    if lost:
        lines += ["", f"Tracks with no segment kept ({len(lost)}; fixes): "
                  + ", ".join(f"{k} ({v:,})" for k, v in lost.items())]
    if record.get("invocation"):
        lines += ["", f"Command: `{record['invocation']['command']}`"]
    return "\n".join(lines)


@contextlib.contextmanager
def _new_folder(out: Path):
    """A fresh sibling folder to write into; on success it replaces ``out`` (two renames), on any failure it is
    removed and ``out`` is left as it was. A killed process leaves only a hidden ``.<name>.*`` sibling."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.new-", dir=out.parent))
    try:
        yield tmp
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
            os.replace(out, old / out.name)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _read_record(folder: Path) -> dict:
    """``ingest.json`` of a processed folder, after checking every table against the SHA-256 recorded in it."""
    try:
        record = json.loads((folder / "ingest.json").read_text())
    except (ValueError, UnicodeDecodeError, RecursionError) as e:
        raise DataError(f"{folder / 'ingest.json'}: not valid JSON ({type(e).__name__}); ingest again") from e
    if not isinstance(record, dict):
        raise DataError(f"{folder / 'ingest.json'}: not an ingest record; ingest again")
    files = record.get("files")
    if record.get("format") != FORMAT_VERSION or not isinstance(files, dict) or set(files) != set(PARQUETS):
        raise DataError(f"{folder}: written by another wildsim version (format {record.get('format')!r}, this one "
                        f"reads {FORMAT_VERSION}); ingest it again")
    for name in PARQUETS:
        if not (folder / name).is_file() or file_sha256(folder / name) != files[name]:
            raise DataError(f"{folder / name}: missing, or changed since ingest (SHA-256 differs); ingest again")
    return record


def load_processed(folder: str | Path) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, dict]:
    """(fixes, segments, manifest, ingest record) of a processed folder, with a clear error if it is not one."""
    folder = Path(folder)
    missing = [f for f in PARQUETS + ("ingest.json",) if not (folder / f).is_file()]
    if missing:
        raise DataError(f"{folder}: not a processed track folder (missing {', '.join(missing)}); make one with "
                        f"python -m wildsim.data.ingest <csv> --out {folder}")
    record = _read_record(folder)
    return (pd.read_parquet(folder / "fixes.parquet"), pd.read_parquet(folder / "segments.parquet"),
            pd.read_parquet(folder / "manifest.parquet"), record)
