"""Training runs that the experiment commands (``eval.table2``, ``eval.transfer``) train, resume or reuse.

    summary = train_run("sac", Path("runs/table2/sac_crw"), 300_000, {"behaviour": "crw", "seed": 1})

One run at a time, each in a subprocess (``python -m train.<algo>``), so that a killed experiment loses at most the
run in progress, which continues from its ``last.pt`` the next time.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from wildsim.tools import cli


def flags(args: dict[str, Any]) -> list[str]:
    """Command-line flags of learner arguments: ``{"num_envs": 4, "set": ["a=1"]}`` -> ``--num-envs 4 --set a=1``
    (None and empty lists: left out)."""
    out = []
    for key, value in args.items():
        if value is None or (isinstance(value, list | tuple) and not value):
            continue
        out.append("--" + key.replace("_", "-"))
        out += [str(v) for v in value] if isinstance(value, list | tuple) else [str(value)]
    return out


def options_missing(algo: str, saved: dict) -> list[str]:
    """The options of today's ``train.<algo>`` that a run's saved arguments lack: the run was created before them
    and trained with the earlier behaviour (``Args.BEFORE``)."""
    import importlib

    return sorted(set(importlib.import_module(f"wildsim.train.{algo}").Args.BEFORE) - set(saved))


def mismatch(saved: dict, args: dict[str, Any]) -> list[str]:
    """The arguments of ``args`` that a run's saved arguments (its ``config.json``) differ in."""
    def norm(v):
        return [str(x) for x in v] if isinstance(v, list | tuple) else v

    return [k for k, v in args.items() if norm(saved.get(k)) != norm(v)]


def train_run(algo: str, run: Path, steps: int, args: dict[str, Any]) -> dict:
    """Train ``run`` for ``steps`` env steps with the learner arguments ``args`` (``flags``), or reuse it; returns
    its ``summary.json``. A run that finished ``steps`` or more is reused; a killed or shorter one is continued with
    ``--resume`` (from step 0 if it had no ``last.pt`` yet). ``SystemExit`` when the folder holds a run trained with
    other arguments, or something that is not a run."""
    from wildsim.train.common import read_run_config

    summary_file = run / "summary.json"
    if run.exists():
        if not (run / "config.json").is_file():
            raise cli.UserError(f"{run}: exists without config.json; remove it to retrain")
        saved = read_run_config(run)
        diff = mismatch(saved["args"], args) + ([] if saved["algo"] == algo else ["algo"])
        if diff:
            raise cli.UserError(f"{run}: trained with other settings ({', '.join(diff)}: "
                             + ", ".join(f"{k}={saved['args'].get(k, saved['algo'])!r}" for k in diff)
                             + "); remove it, or choose another runs folder")
        if summary_file.is_file() and json.loads(summary_file.read_text())["steps"] >= steps:
            return json.loads(summary_file.read_text())
        cmd = ["--resume", str(run), "--total-steps", str(steps)]
    else:
        cmd = flags(args) + ["--total-steps", str(steps), "--out", str(run)]
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", f"wildsim.train.{algo}", *cmd, "--no-progress"], capture_output=True,
                         text=True)
    if out.returncode != 0:
        raise SystemExit(f"training {run} failed:\n{out.stderr[-3000:]}")
    print(f"  trained {run.name}: {time.perf_counter() - t:.0f} s")
    return json.loads(summary_file.read_text())
