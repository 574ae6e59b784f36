"""What every benchmark's JSON carries: the machine it ran on and when; and writing it.

Shared by ``wildsim.bench``, ``wildsim.data.bench`` and ``train.bench``; imports nothing of the simulator.
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

from wildsim import files


def machine() -> dict:
    """CPU count, platform, Python, processor and ``OMP_NUM_THREADS`` of this machine."""
    return {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
            "processor": platform.processor(), "omp_num_threads": os.environ.get("OMP_NUM_THREADS")}


def utc_now() -> str:
    """The current time, UTC, ISO 8601 to the second (``2026-01-31T12:00:00Z``)."""
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def write_result(out: Path, result: dict) -> dict:
    """Write ``result`` as indented JSON to ``out`` atomically (parent folders created); returns it."""
    out.parent.mkdir(parents=True, exist_ok=True)
    files.write_text(out, json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")
    return result
