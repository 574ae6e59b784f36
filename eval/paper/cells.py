"""What the paper's cells run on a worker: ``fn(params, inputs) -> {"data": JSON, "files": {name: bytes}}``
(``eval.sweep``). Everything a cell needs comes in ``params`` or from its dependencies' results in ``inputs``; what
it makes goes back in the result, so a worker needs no shared filesystem.

* ``train``: one training run (``train.<algo>``) in a scratch folder on the worker's disk (``scratch_folder``: a
  killed try is resumed by the next); returns ``best.pt``, ``config.json``, ``summary.json`` and ``eval.csv``.
* ``train_fitted``: ``train`` on the fitted prior of its one dependency, a ``fit`` cell: its preset written to a
  temporary file for ``--set species=<file>`` and ``--behaviour`` its best-fitting model (known only once it ran);
* ``fit``: ``wildsim.data.fit`` of the four models to a processed track folder's train split (read from the
  worker's own disk); returns the preset ``fitted.json``, its report and histograms, and the fit scores;
* ``evaluate``: one policy (the baseline, or the run of its one dependency) on paired episodes (seeds
  ``first_seed``..); returns the per-episode rows as ``episodes.parquet``, every 10th step's drone positions in the
  target animal's heading frame as ``positions.parquet`` (``eval.evaluate.run_policy``) and their summary.
* ``evaluate_grid``: one run (conditioned on ``reward.alpha``) on the same paired episodes at every alpha of a grid;
  returns the per-episode rows of all of them (an ``alpha`` column) as ``episodes.parquet`` and, per alpha, the
  means with 95 % bootstrap intervals over the episodes (``frontier``): the frontier ``eval.choose_alpha`` reads.
* ``figure``: one of ``eval.paper.figures``' figures from its dependencies' results; returns the PNG and the data
  behind it as parquet.
"""

from __future__ import annotations

import fcntl
import hashlib
import importlib
import io
import json
import math
import os
import shutil
import stat
import tempfile
from pathlib import Path

import pandas as pd

from wildsim.core import files

RUN_FILES = ("best.pt", "config.json", "summary.json", "eval.csv")


def _plain(x):
    """JSON-safe: NaN and infinities become None (an undefined metric, e.g. one drone's angular separation)."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def scratch_folder(algo: str, args: list[str]) -> Path:
    """Where a training cell's run lives on this worker while it trains: ``$WILDSIM_CELL_SCRATCH`` (default
    ``<tmp>/wildsim-cells-<uid>``, this user's own: ``scratch_root``) / a digest of the learner and its arguments.
    It outlives a killed sweep, so the cell's next try resumes the run from its ``last.pt`` (the learners resume
    exactly: the same result as one run through); it is removed once the cell's result is made."""
    key = hashlib.sha256(json.dumps({"algo": algo, "args": args}).encode()).hexdigest()[:16]
    return scratch_root() / f"{algo}-{key}" / "run"


def scratch_root() -> Path:
    """The training cells' scratch folder: ``$WILDSIM_CELL_SCRATCH``, else ``<tmp>/wildsim-cells-<uid>``, made
    private (0700) to this user; an ``OSError`` naming it when that folder is a link, not a folder, or someone
    else's (it would hold runs this worker resumes from)."""
    given = os.environ.get("WILDSIM_CELL_SCRATCH")
    root = Path(given) if given else Path(tempfile.gettempdir()) / f"wildsim-cells-{os.getuid()}"
    try:
        root.mkdir(mode=0o700, parents=bool(given), exist_ok=True)
    except FileExistsError:
        pass
    st = os.stat(root) if given else os.lstat(root)  # the user's own choice may be a link; the default in /tmp not
    if not stat.S_ISDIR(st.st_mode):
        raise OSError(f"{root}: the training cells' scratch is not a folder (a link or a file); remove it or set "
                      "WILDSIM_CELL_SCRATCH")
    if not given and (st.st_uid != os.getuid() or st.st_mode & 0o077):
        raise OSError(f"{root}: the training cells' scratch belongs to another user or is open to others; remove "
                      "it or set WILDSIM_CELL_SCRATCH")
    return root


def _claim(folder: Path) -> int:
    """An exclusive lock on ``folder/.claim`` for this process (released when it ends, however it ends): a
    ``RuntimeError`` while another try of the same cell runs on this machine, whose run must not be touched."""
    folder.mkdir(parents=True, exist_ok=True)
    fd = files.open_lock(folder / ".claim")
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise RuntimeError(f"{folder}: another try of this training cell is running on this machine") from None
    return fd


def _train(algo: str, args: list[str]) -> dict:
    from wildsim.tools import cli

    module = importlib.import_module(f"wildsim.train.{algo}")
    folder = scratch_folder(algo, args)
    fresh = [*args, "--out", str(folder), "--no-progress"]
    claim = _claim(folder.parent)
    try:
        if (folder / "config.json").is_file():  # a try of this cell that was killed: go on from its last.pt
            print(f"resuming the run of a previous try in {folder}")
            try:
                run = Path(module.main(["--resume", str(folder), "--no-progress"]))
            except cli.UserError as e:  # the run no longer resumes (wildsim changed): start it again
                print(f"cannot resume ({e}); starting again")
                shutil.rmtree(folder)
                run = Path(module.main(fresh))
        else:
            shutil.rmtree(folder, ignore_errors=True)  # killed before its config was written: nothing to keep
            run = Path(module.main(fresh))
        blobs = {name: (run / name).read_bytes() for name in RUN_FILES if (run / name).is_file()}
        shutil.rmtree(folder.parent)
    finally:
        os.close(claim)
    summary = json.loads(blobs["summary.json"])
    summary.pop("invocation", None)  # the command names the temporary folder: not part of the cell's result
    return {"data": {"summary": _plain(summary)}, "files": blobs}


def train(params: dict, inputs: dict) -> dict:
    """``params``: ``algo`` and ``args`` (the learner's command line, without ``--out``)."""
    return _train(params["algo"], params["args"])


def train_fitted(params: dict, inputs: dict) -> dict:
    """``params``: ``algo``, ``args`` (without ``--behaviour``) and ``fit``, the name of the ``fit`` cell among the
    inputs, whose preset is the species and whose best model the behaviour. The preset goes in as its JSON form
    (``--set species={...}``), so the run's saved arguments hold it: the run folder resumes on its own."""
    fit = inputs[params["fit"]]
    args = list(params["args"])
    preset = json.dumps(json.loads(fit["files"]["fitted.json"]), separators=(",", ":"))
    if "--set" in args:
        args.insert(args.index("--set") + 1, f"species={preset}")
    else:
        args += ["--set", f"species={preset}"]
    result = _train(params["algo"], ["--behaviour", fit["data"]["best"], *args])
    result["data"]["fitted_behaviour"] = fit["data"]["best"]
    return result


def fit(params: dict, inputs: dict) -> dict:
    """``params``: ``folder`` (a processed track folder on this worker's disk), ``split`` and ``fit`` (FitConfig
    fields); ``source_sha256`` must match the folder's (the data the plan was made for)."""
    import dataclasses

    from wildsim.config import override
    from wildsim.data import fit as wfit
    from wildsim.data.movebank import load_processed

    record = load_processed(params["folder"])[3]
    if record["source_sha256"] != params["source_sha256"]:
        raise RuntimeError(f"{params['folder']}: ingested from another file (SHA-256 {record['source_sha256'][:12]}..) "
                           f"than the plan's ({params['source_sha256'][:12]}..); plan again")
    cfg = override(dataclasses.replace(wfit.FitConfig(), split=params["split"]), params["fit"], "fit.")  # typed
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "fitted.json"
        preset = wfit.run(params["folder"], out, cfg, report=Path(tmp) / "fit.md")
        blobs = {name: (Path(tmp) / name).read_bytes() for name in ("fitted.json", "fit.md", "fit.png")
                 if (Path(tmp) / name).is_file()}
    f = preset["fit"]
    return {"data": _plain({"best": f["best"], "scores": f["scores"], "split": f["split"],
                            "source_sha256": f["source_sha256"], "fixes": f["fixes"]}), "files": blobs}


def evaluate(params: dict, inputs: dict) -> dict:
    """``params``: ``policy`` ("baseline" or the name of the training cell among the inputs), ``label``,
    ``preset``, ``behaviour``, ``overrides`` (dotted config keys), ``episodes``, ``first_seed``; the fleet
    experiments' baseline cells also ``fleet``, the baseline's ``FleetParams`` fields (so that a change of the fleet
    baseline's rule is a change of those cells' ids)."""
    from wildsim.eval.evaluate import endings, run_policy
    from wildsim.sim import evaluation

    with tempfile.TemporaryDirectory() as tmp:
        policy = params["policy"]
        if policy != "baseline":
            run = Path(tmp) / "run"
            run.mkdir()
            for name, blob in inputs[policy]["files"].items():
                (run / name).write_bytes(blob)
            policy = str(run)
        positions: list[pd.DataFrame] = []
        df, _ = run_policy(policy, params["preset"], [params["behaviour"]], params["episodes"], params["first_seed"],
                           dict(params["overrides"]), quiet=True, label=params["label"], positions=positions,
                           fleet=params.get("fleet"))
    summary = evaluation.summarise(df)
    data = {"mean": _plain(summary["mean"].to_dict()), "std": _plain(summary["std"].to_dict()),
            "endings": endings(df), "episodes": int(len(df))}
    return {"data": data, "files": {"episodes.parquet": _parquet(df), "positions.parquet": _parquet(positions[0])}}


FRONTIER_METRICS = ("total_reward", "distance_reward", "disturbance_penalty", "calm", "avoid", "flee",
                    "track_fraction", "distance_m")
FRONTIER_RESAMPLES = 2000
FRONTIER_SEED = 7


def frontier(df: pd.DataFrame, metrics: tuple[str, ...] = FRONTIER_METRICS, resamples: int = FRONTIER_RESAMPLES,
             seed: int = FRONTIER_SEED) -> list[dict]:
    """Per ``alpha`` of the episode rows ``df`` (sorted): ``episodes`` and, per metric, its mean and 95 % percentile
    bootstrap interval (``<metric>``, ``<metric>_low``, ``<metric>_high``): over training seeds, then episodes, when
    ``df`` pools several runs (a ``run`` column), else over the episodes (``evidence.seed_bootstrap``)."""
    from wildsim.eval.paper.evidence import seed_bootstrap

    out = []
    for a, part in df.groupby("alpha", sort=True):
        runs = [g for _, g in part.groupby("run")] if "run" in part else [part]
        row = {"alpha": float(a), "episodes": int(len(part)), "seeds": len(runs)}
        for m, (mean, lo, hi) in seed_bootstrap(runs, metrics, resamples, seed).items():
            row |= {m: mean, f"{m}_low": lo, f"{m}_high": hi}
        out.append(row)
    return out


def evaluate_grid(params: dict, inputs: dict) -> dict:
    """``params``: those of ``evaluate`` (a trained ``policy``) and ``alphas``: the policy on the same episodes
    (seeds ``first_seed``..) at each alpha, ``reward.alpha`` fixed to it over the cell's ``overrides``. Positions are
    not recorded (the grid's evaluations are many)."""
    from wildsim.eval.evaluate import endings, run_policy

    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run"
        run.mkdir()
        for name, blob in inputs[params["policy"]]["files"].items():
            (run / name).write_bytes(blob)
        frames = []
        for a in params["alphas"]:
            df, _ = run_policy(str(run), params["preset"], [params["behaviour"]], params["episodes"],
                               params["first_seed"], dict(params["overrides"]) | {"reward.alpha": float(a)},
                               quiet=True, label=params["label"])
            df.insert(2, "alpha", float(a))
            frames.append(df)
    df = pd.concat(frames, ignore_index=True)
    data = {"frontier": _plain([_plain(r) for r in frontier(df)]), "endings": endings(df), "episodes": int(len(df)),
            "alphas": [float(a) for a in params["alphas"]]}
    return {"data": data, "files": {"episodes.parquet": _parquet(df)}}


def _parquet(df: pd.DataFrame) -> bytes:
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    return buf.getvalue()


def figure(params: dict, inputs: dict) -> dict:
    """``params``: ``kind`` (a function of ``eval.paper.figures``) and its own parameters; the files are named
    ``<kind>.png`` and ``.parquet``, or ``<kind>_<dataset>`` for a figure of one dataset."""
    from wildsim.eval.paper import figures

    png, table, *extra = getattr(figures, params["kind"])(params, inputs)  # extra: a figure's own result data
    buf = io.BytesIO()
    frame = pd.DataFrame(table)
    frame.to_parquet(buf, index=False)
    stem = params["kind"] + (f"_{params['dataset']}" if "dataset" in params else "")
    return {"data": {"kind": params["kind"], "rows": int(len(frame))} | (_plain(extra[0]) if extra else {}),
            "files": {f"{stem}.png": png, f"{stem}.parquet": buf.getvalue()}}
