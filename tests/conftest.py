"""Shared test set-up: one thread per numerical library, and headless rendering (``wildsim/__init__.py`` chooses the
backend, so it is imported before any test imports MuJoCo)."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import pytest  # noqa: E402

import wildsim  # noqa: E402, F401  (sets MUJOCO_GL before MuJoCo loads)


@pytest.fixture(scope="session")
def tracks_folder(tmp_path_factory):
    """A small ingested track folder: four individuals (A-D) on curving 1 Hz tracks of 600 fixes each, two in
    the train split and two in test (``wildsim.data.movebank.process``, ``test_fraction`` 0.5)."""
    import numpy as np
    import pandas as pd

    from wildsim.data import movebank

    d = tmp_path_factory.mktemp("tracks")
    t = pd.Timestamp("2024-05-01 06:00:00") + pd.to_timedelta(np.arange(600), unit="s")
    rows = ["timestamp,location-long,location-lat,individual-local-identifier"]
    for k, ident in enumerate("ABCD"):
        ang = np.linspace(0, 3 * np.pi, 600) + k
        lon = 15.0 + np.cumsum(6.0 * np.cos(ang)) / 71_700.0  # 6 m/s near 15 E, 50 N
        lat = 50.0 + np.cumsum(6.0 * np.sin(ang)) / 111_200.0
        rows += [f"{ts:%Y-%m-%d %H:%M:%S},{a:.8f},{b:.8f},{ident}" for ts, a, b in zip(t, lon, lat, strict=True)]
    csv = d / "tracks.csv"
    csv.write_text("\n".join(rows) + "\n")
    movebank.process(csv, d / "processed", movebank.pipeline_config(test_fraction=0.5))
    return d / "processed"


@pytest.fixture(scope="session", autouse=True)
def _private_cell_scratch(tmp_path_factory):
    """The training cells of this test session train in a scratch folder of its own (``$WILDSIM_CELL_SCRATCH``,
    inherited by the dask and submitit workers the tests start): two sessions on one machine never claim each
    other's cells. A test of the default folder removes the variable itself."""
    if "WILDSIM_CELL_SCRATCH" in os.environ:
        yield
        return
    os.environ["WILDSIM_CELL_SCRATCH"] = str(tmp_path_factory.mktemp("cell-scratch"))
    try:
        yield
    finally:
        os.environ.pop("WILDSIM_CELL_SCRATCH", None)
