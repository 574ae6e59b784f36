"""What every benchmark's and result's JSON carries: the machine it ran on (CPU model, SIMD kernels) and when; and
writing it.

Shared by ``wildsim.tools.bench``, ``wildsim.data.bench``, ``train.bench``, the evaluations and the sweeps' cells;
imports
nothing of the simulator (torch only to ask its CPU capability).
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

from wildsim.core import files

SIMD_VARIABLES = ("NPY_DISABLE_CPU_FEATURES", "ATEN_CPU_CAPABILITY", "MKL_CBWR")  # scripts/simd.sh sets these


def machine() -> dict:
    """CPU count, platform, Python, processor and ``OMP_NUM_THREADS`` of this machine, its CPU model, and the SIMD
    kernels numpy and torch run with here (``simd``): results are bit-exact only where these agree
    (docs/setup.md, "Where results are exact")."""
    return {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
            "processor": platform.processor(), "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
            "cpu_model": cpu_model(), "simd": simd()}


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; ``platform.processor()`` where there is none)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def simd() -> dict:
    """numpy's SIMD baseline and the dispatched extensions it found and uses (after ``NPY_DISABLE_CPU_FEATURES``),
    torch's CPU capability (its kernels: DEFAULT, AVX2, AVX512), and the variables that pin them."""
    from numpy._core import _multiarray_umath as umath

    found = [f for f in umath.__cpu_dispatch__ if umath.__cpu_features__.get(f)]
    out = {"numpy_baseline": list(umath.__cpu_baseline__), "numpy_dispatched": found}
    try:
        import torch

        out["torch_cpu_capability"] = torch.backends.cpu.get_cpu_capability()
    except ImportError:
        out["torch_cpu_capability"] = None
    return out | {"variables": {k: os.environ[k] for k in SIMD_VARIABLES if k in os.environ}}


def utc_now() -> str:
    """The current time, UTC, ISO 8601 to the second (``2026-01-31T12:00:00Z``)."""
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def write_result(out: Path, result: dict) -> dict:
    """Write ``result`` as indented JSON to ``out`` atomically (parent folders created); returns it."""
    out.parent.mkdir(parents=True, exist_ok=True)
    files.write_text(out, json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")
    return result
