"""What the paper's cells run on a worker: ``fn(params, inputs) -> {"data": JSON, "files": {name: bytes}}``
(``eval.sweep``). Everything a cell needs comes in ``params`` or from its dependencies' results in ``inputs``; what
it makes goes back in the result, so a worker needs no shared filesystem.

* ``train``: one training run (``train.<algo>``) in a temporary folder; returns ``best.pt``, ``config.json``,
  ``summary.json`` and ``eval.csv``.
* ``evaluate``: one policy (the baseline, or the run of its one dependency) on paired episodes (seeds
  ``first_seed``..); returns the per-episode rows as ``episodes.parquet`` and their summary.
* ``figure``: one of ``eval.paper.figures``' figures from its dependencies' results; returns the PNG and the data
  behind it as parquet.
"""

from __future__ import annotations

import importlib
import io
import json
import math
import tempfile
from pathlib import Path

import pandas as pd

RUN_FILES = ("best.pt", "config.json", "summary.json", "eval.csv")


def _plain(x):
    """JSON-safe: NaN and infinities become None (an undefined metric, e.g. one drone's angular separation)."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def train(params: dict, inputs: dict) -> dict:
    """``params``: ``algo`` and ``args`` (the learner's command line, without ``--out``)."""
    module = importlib.import_module(f"wildsim.train.{params['algo']}")
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(module.main([*params["args"], "--out", str(Path(tmp) / "run"), "--no-progress"]))
        blobs = {name: (run / name).read_bytes() for name in RUN_FILES if (run / name).is_file()}
    summary = json.loads(blobs["summary.json"])
    summary.pop("invocation", None)  # the command names the temporary folder: not part of the cell's result
    return {"data": {"summary": _plain(summary)}, "files": blobs}


def evaluate(params: dict, inputs: dict) -> dict:
    """``params``: ``policy`` ("baseline" or the name of the training cell among the inputs), ``label``,
    ``preset``, ``behaviour``, ``overrides`` (dotted config keys), ``episodes``, ``first_seed``."""
    from wildsim import evaluation
    from wildsim.eval.evaluate import endings, run_policy

    with tempfile.TemporaryDirectory() as tmp:
        policy = params["policy"]
        if policy != "baseline":
            run = Path(tmp) / "run"
            run.mkdir()
            for name, blob in inputs[policy]["files"].items():
                (run / name).write_bytes(blob)
            policy = str(run)
        df, _ = run_policy(policy, params["preset"], [params["behaviour"]], params["episodes"], params["first_seed"],
                           dict(params["overrides"]), quiet=True, label=params["label"])
    summary = evaluation.summarise(df)
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    data = {"mean": _plain(summary["mean"].to_dict()), "std": _plain(summary["std"].to_dict()),
            "endings": endings(df), "episodes": int(len(df))}
    return {"data": data, "files": {"episodes.parquet": buf.getvalue()}}


def figure(params: dict, inputs: dict) -> dict:
    """``params``: ``kind`` (a function of ``eval.paper.figures``) and its own parameters."""
    from wildsim.eval.paper import figures

    png, table = getattr(figures, params["kind"])(params, inputs)
    buf = io.BytesIO()
    pd.DataFrame(table).to_parquet(buf, index=False)
    return {"data": {"kind": params["kind"], "rows": int(len(table))},
            "files": {f"{params['kind']}.png": png, f"{params['kind']}.parquet": buf.getvalue()}}
