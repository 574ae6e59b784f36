"""Toy cell functions for tests/test_sweep.py, imported as ``sweep_cells`` (pytest puts ``tests/`` on the path of
the test process and its pool's workers; the dask workers get it through PYTHONPATH). Not ``tests.sweep_cells``:
a package in site-packages is named ``tests``."""

from __future__ import annotations

import os
import time


def square(params: dict, inputs: dict) -> dict:
    time.sleep(params.get("sleep", 0.0))
    print(f"squaring {params['x']}")
    return {"data": {"value": params["x"] ** 2}, "files": {"value.txt": str(params["x"] ** 2).encode()}}


def total(params: dict, inputs: dict) -> dict:
    return {"data": {"value": sum(r["data"]["value"] for r in inputs.values()),
                     "from_files": sum(int(r["files"]["value.txt"]) for r in inputs.values())}}


def boom(params: dict, inputs: dict) -> dict:
    raise RuntimeError(f"boom: {params['why']}")


def pid(params: dict, inputs: dict) -> dict:
    time.sleep(params.get("sleep", 0.0))
    return {"data": {"x": params["x"]}, "files": {"pid.txt": str(os.getpid()).encode()}}


def announce_and_wait(params: dict, inputs: dict) -> dict:
    """Write this worker's pid to ``params['pid_file']``, then sleep ``params['sleep']`` s."""
    with open(params["pid_file"], "w") as f:
        f.write(str(os.getpid()))
    time.sleep(params["sleep"])
    return {"data": {}}


def die(params: dict, inputs: dict) -> dict:
    """End the worker's process at once (no exception for ``execute`` to catch: the job itself dies)."""
    os._exit(3)
