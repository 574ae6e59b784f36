"""Fuzzing the Movebank reader: random bytes and mutations of a valid export end in success or a ``DataError``,
quickly, with nothing written on failure (hypothesis, a bounded and derandomised number of examples)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wildsim.data import DataError
from wildsim.data import movebank as mb

FUZZ = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])
TIME_BOUND_S = 20.0  # per example; a valid 1,200-row file takes well under a second


def _valid_lines() -> list[str]:
    """A valid export: two individuals, 600 fixes each at 1 Hz, flying east at 6 m/s near 15 E, 50 N."""
    lines = ["event-id,visible,timestamp,location-long,location-lat,individual-local-identifier"]
    t = pd.Timestamp("2024-05-01 06:00:00") + pd.to_timedelta(np.arange(600), unit="s")
    for k, ident in enumerate(("A", "B")):
        lon = 15.0 + np.arange(600) * 6.0 / 71_700.0
        lines += [f"{k * 600 + i},true,{ts:%Y-%m-%d %H:%M:%S},{lo:.8f},{50.0 + k * 1e-3:.6f},{ident}"
                  for i, (ts, lo) in enumerate(zip(t, lon, strict=True))]
    return lines


VALID = _valid_lines()


def _ingest(raw: bytes) -> None:
    """Ingest ``raw`` as a CSV file: success, or a ``DataError`` with no output folder left behind."""
    with tempfile.TemporaryDirectory() as d:
        csv, out = Path(d) / "in.csv", Path(d) / "out"
        csv.write_bytes(raw)
        t = time.perf_counter()
        try:
            record = mb.process(csv, out)
        except DataError as e:
            assert str(e)
            assert not out.exists(), "a failed ingest wrote its output folder"
            assert sorted(p.name for p in Path(d).iterdir()) == ["in.csv"], "a failed ingest left files"
        else:
            manifest = mb.load_processed(out)[2]  # what was written loads and checks out
            assert len(manifest) > 0 and record["report"]["fixes_kept"] > 0
        assert time.perf_counter() - t < TIME_BOUND_S


@FUZZ
@given(st.binary(max_size=3000))
def test_random_bytes_are_read_or_refused(raw):
    _ingest(raw)


@FUZZ
@given(st.binary(max_size=200))
def test_random_bytes_after_a_valid_header_are_read_or_refused(tail):
    _ingest((VALID[0] + "\n").encode() + tail)


_FIELD = st.one_of(st.just(""), st.just("NaN"), st.just("inf"), st.just("-1e308"), st.just("9999-99-99"),
                   st.just("true"), st.just("false"), st.just('"'), st.just(","), st.text(max_size=12),
                   st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers().map(str))


@st.composite
def mutated_export(draw) -> bytes:
    lines = list(VALID)
    for _ in range(draw(st.integers(1, 6))):
        kind = draw(st.sampled_from(["field", "drop", "duplicate", "truncate", "swap_header", "shuffle", "bytes"]))
        i = draw(st.integers(0, len(lines) - 1))
        if kind == "field":
            cells = lines[i].split(",")
            cells[draw(st.integers(0, len(cells) - 1))] = draw(_FIELD)
            lines[i] = ",".join(cells)
        elif kind == "drop" and len(lines) > 1:
            del lines[i]
        elif kind == "duplicate":
            lines.insert(i, lines[i])
        elif kind == "truncate":
            lines = lines[: max(1, i)]
        elif kind == "swap_header":
            cells = lines[0].split(",")
            a, b = draw(st.integers(0, len(cells) - 1)), draw(st.integers(0, len(cells) - 1))
            cells[a], cells[b] = cells[b], cells[a]
            lines[0] = ",".join(cells)
        elif kind == "shuffle":
            body = lines[1:]
            draw(st.randoms(use_true_random=False)).shuffle(body)
            lines = lines[:1] + body
        else:
            lines[i] = lines[i] + draw(st.binary(max_size=8)).decode("latin-1")
    text = "\n".join(lines) + "\n"
    return text.encode(draw(st.sampled_from(["utf-8", "latin-1", "utf-16"])), errors="replace")


@FUZZ
@given(mutated_export())
def test_mutations_of_a_valid_export_are_read_or_refused(raw):
    _ingest(raw)


def test_the_unmutated_export_ingests():
    with tempfile.TemporaryDirectory() as d:
        csv = Path(d) / "in.csv"
        csv.write_text("\n".join(VALID) + "\n")
        record = mb.process(csv, Path(d) / "out")
        assert record["report"]["rows_read"] == 1200
