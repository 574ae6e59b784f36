"""Sweeps: cells of work with stable ids, run on a local process pool or a dask.distributed cluster.

A **cell** is one unit of work (a training run, an evaluation, a fit, a figure): a function ``fn``
(``"module:function"``), JSON parameters, and the names of the cells whose results it needs. Its **id** is the
SHA-256 of ``fn``, the parameters and its dependencies' ids, so a changed configuration re-runs exactly the cells it
affects and the cells that depend on them.

A cell's function runs on a worker as ``fn(params, inputs) -> {"data": JSON, "files": {relative path: bytes}}``,
where ``inputs`` maps each dependency's name to its result in the same form. The result comes back to the client,
which writes it, so workers need no shared filesystem. Printed output is captured as the cell's log.

The store is ``<out>/cells/<name>/``: ``cell.json`` (id, fn, params, deps), the result's files, ``log.txt`` and,
written last, ``result.json``. A cell whose ``result.json`` carries its current id is done and is skipped on the
next run. A killed sweep therefore resumes where it stopped. A failing cell is recorded in ``error.txt`` and
reported; the cells that need it are skipped, and the rest go on.

Engines: ``local`` (a process pool over this machine's cores, the default), ``dask`` (a ``distributed.Client`` on
``tcp://HOST:PORT``, or a local dask cluster), ``slurm`` (one Slurm job per cell through submitit, the cells made
ready together submitted as one job array; ``submitit-local`` runs the same jobs as processes on this machine). A
dask task whose worker dies is rescheduled on another worker.

submitit hands each job its function and arguments, and its result back, as pickles in its job folder
(``<out>/.submitit/`` by default: the user's own files, written and read by the user's own jobs); what the store
keeps, and what reports read, is only the cells' JSON and files above.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import hashlib
import importlib
import io
import json
import multiprocessing
import os
import re
import shutil
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from wildsim.core import files
from wildsim.core.machine import machine

CONNECT_TIMEOUT_S = 8.0  # s: an unreachable scheduler is reported within 10 s
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._=+-]*(/[A-Za-z0-9][A-Za-z0-9._=+-]*)*$")


class SweepError(ValueError):
    """A malformed plan (unknown dependency, cycle, bad name) or an unreachable scheduler."""


@dataclass(frozen=True)
class Cell:
    """One unit of work: ``fn(params, inputs)`` once every cell named in ``deps`` is done."""

    name: str  # unique in the plan, a relative path such as "table2/train/ppo/crw/s1"
    fn: str  # "module:function", importable on every worker
    params: dict = field(default_factory=dict)  # JSON values only
    deps: tuple[str, ...] = ()

    def __post_init__(self):
        if not NAME.match(self.name) or ".." in self.name.split("/"):
            raise SweepError(f"cell name {self.name!r}: use letters, digits and . _ = + - in /-separated parts")
        if ":" not in self.fn:
            raise SweepError(f"cell {self.name}: fn {self.fn!r} must be 'module:function'")
        try:
            json.dumps(self.params, sort_keys=True, allow_nan=False)
        except (TypeError, ValueError) as e:
            raise SweepError(f"cell {self.name}: params are not plain JSON ({e})") from e


def canonical(obj: Any) -> str:
    """The JSON text that ids hash: sorted keys, no spaces, no NaN."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def order(cells: Iterable[Cell]) -> list[Cell]:
    """The cells in dependency order; ``SweepError`` for a duplicate name, an unknown dependency or a cycle."""
    by_name: dict[str, Cell] = {}
    for c in cells:
        if c.name in by_name:
            raise SweepError(f"two cells are named {c.name!r}")
        by_name[c.name] = c
    for c in by_name.values():
        for d in c.deps:
            if d not in by_name:
                raise SweepError(f"cell {c.name}: unknown dependency {d!r}")
        parts = c.name.split("/")
        for k in range(1, len(parts)):
            if "/".join(parts[:k]) in by_name:
                raise SweepError(f"cell {c.name}: its folder lies inside cell {'/'.join(parts[:k])}'s")
    out, state = [], {}

    def visit(name: str, path: tuple[str, ...]) -> None:
        if state.get(name) == "done":
            return
        if state.get(name) == "open":
            raise SweepError(f"dependency cycle: {' -> '.join(path + (name,))}")
        state[name] = "open"
        for d in by_name[name].deps:
            visit(d, path + (name,))
        state[name] = "done"
        out.append(by_name[name])

    for name in by_name:
        visit(name, ())
    return out


def cell_ids(cells: Iterable[Cell]) -> dict[str, str]:
    """Each cell's id (16 hex digits): SHA-256 of its fn, params and its dependencies' ids. The fn is hashed without
    a leading ``wildsim.``: the tools were the top-level package ``eval`` before they were ``wildsim.eval``, and the
    stores written then (``"eval.paper.cells:train"``) keep their ids."""
    ids: dict[str, str] = {}
    for c in order(cells):
        fn = c.fn.removeprefix("wildsim.")
        text = canonical({"fn": fn, "params": c.params, "deps": {d: ids[d] for d in c.deps}})
        ids[c.name] = hashlib.sha256(text.encode()).hexdigest()[:16]
    return ids


# ---------------------------------------------------------------------------------------------------
# Executing one cell (on a worker).

def execute(fn: str, params: dict, inputs: dict) -> dict:
    """Run ``fn(params, inputs)`` with its printed output captured; returns ``{"data", "files", "log",
    "seconds"}``, or ``{"error", "log", "seconds"}`` when it raised."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # one thread per cell (torch reads these at import)
        os.environ.setdefault(var, "1")
    buf = io.StringIO()
    t0 = time.perf_counter()
    try:
        module, name = fn.split(":", 1)
        func = getattr(importlib.import_module(module), name)
        with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
            out = func(params, inputs) or {}
        data, blobs = out.get("data", {}), out.get("files", {})
        canonical(data)  # JSON, or the cell fails here rather than in the store
        if not all(isinstance(k, str) and isinstance(v, bytes) for k, v in blobs.items()):
            raise TypeError("files must map relative paths to bytes")
        return {"data": data, "files": blobs, "log": buf.getvalue(), "seconds": time.perf_counter() - t0,
                "machine": machine()}
    except Exception:  # noqa: BLE001  (a cell's failure is data: reported, the sweep goes on)
        return {"error": traceback.format_exc(), "log": buf.getvalue(), "seconds": time.perf_counter() - t0}


# ---------------------------------------------------------------------------------------------------
# The store.

RESERVED = ("cell.json", "result.json", "log.txt", "error.txt")


class Store:
    """Cell folders under ``<out>/cells/``."""

    def __init__(self, out: Path):
        self.root = Path(out) / "cells"

    def folder(self, name: str) -> Path:
        return self.root / name

    def is_done(self, name: str, cid: str) -> bool:
        try:
            return json.loads((self.folder(name) / "result.json").read_text()).get("id") == cid
        except (OSError, ValueError):
            return False

    def complete(self, name: str) -> bool:
        """Every file a done cell's ``result.json`` lists is there (a committed store may leave out checkpoints)."""
        folder = self.folder(name)
        try:
            listed = json.loads((folder / "result.json").read_text()).get("files", [])
        except (OSError, ValueError):
            return False
        return all((folder / rel).is_file() for rel in listed)

    def load(self, name: str) -> dict:
        """A done cell's result as ``{"data", "files"}`` (files as bytes)."""
        folder = self.folder(name)
        result = json.loads((folder / "result.json").read_text())
        return {"data": result["data"],
                "files": {rel: (folder / rel).read_bytes() for rel in result.get("files", [])}}

    def write(self, cell: Cell, cid: str, result: dict) -> None:
        """Replace the cell's folder with this result (``result.json`` last, so a half-written cell is not done)."""
        folder = self.folder(cell.name)
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        files.write_text(folder / "cell.json", json.dumps(
            {"id": cid, "fn": cell.fn, "params": cell.params, "deps": list(cell.deps)}, indent=2) + "\n")
        files.write_text(folder / "log.txt", result.get("log", ""))
        if "error" in result:
            files.write_text(folder / "error.txt", result["error"])
            return
        for rel, blob in sorted(result["files"].items()):
            parts = Path(rel).parts
            if Path(rel).is_absolute() or ".." in parts or not parts or parts[-1] in RESERVED:
                raise SweepError(f"cell {cell.name}: file name {rel!r} must be a relative path inside its folder "
                                 f"and not one of {RESERVED}")
            (folder / rel).parent.mkdir(parents=True, exist_ok=True)
            files.write_bytes(folder / rel, blob)
        files.write_text(folder / "result.json", json.dumps(
            {"id": cid, "seconds": round(result["seconds"], 3), "data": result["data"],
             "files": sorted(result["files"])} | ({"machine": result["machine"]} if "machine" in result else {}),
            indent=2, allow_nan=False) + "\n")


# ---------------------------------------------------------------------------------------------------
# Engines: submit(fn, params, inputs, key) -> future; wait(futures) -> the finished ones; result(future) -> the
# cell's result (a failure as {"error": ...}); close(); slots (cells given at once, None: no limit); optionally
# batch(), a context whose submissions go together.

class LocalEngine:
    """A process pool over this machine's cores (``spawn``: each worker imports afresh). ``slots``: it is given no
    more cells at once than it has workers, so that a cell made ready by one that finished (an evaluation of a
    training run) runs before cells later in the plan."""

    def __init__(self, workers: int | None = None):
        self.workers = workers or os.cpu_count() or 1
        self.slots = self.workers
        self.pool = cf.ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                           initializer=die_with_parent, initargs=(os.getpid(),))

    def submit(self, fn: str, params: dict, inputs: dict, key: str):
        return self.pool.submit(execute, fn, params, inputs)

    @staticmethod
    def wait(futures) -> set:
        return cf.wait(futures, return_when=cf.FIRST_COMPLETED)[0]

    @staticmethod
    def result(future) -> dict:
        try:
            return future.result()
        except Exception as e:  # noqa: BLE001  (a worker process died: the cell failed)
            return {"error": f"the worker failed: {type(e).__name__}: {e}", "log": "", "seconds": 0.0}

    def close(self) -> None:
        self.pool.shutdown(cancel_futures=True)


class DaskEngine:
    """A ``distributed.Client`` on ``address`` (``tcp://HOST:PORT``), or on a local cluster of ``workers``
    single-threaded worker processes on 127.0.0.1 when ``address`` is None. Every ready cell goes to the scheduler
    at once (``slots`` None): workers may join or leave during the sweep."""

    slots = None

    def __init__(self, address: str | None = None, workers: int | None = None, retries: int = 2):
        import distributed

        self.cluster = None
        self.retries = retries
        if address is None:
            self.cluster = distributed.LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                                                    processes=True, host="127.0.0.1", dashboard_address=None)
            address = self.cluster.scheduler_address
        try:
            self.client = distributed.Client(address, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as e:
            raise SweepError(f"--scheduler {address}: no dask scheduler answered within {CONNECT_TIMEOUT_S:.0f} s "
                             f"({type(e).__name__}); start one with `dask scheduler` and workers with "
                             f"`dask worker {address}`") from None

    def submit(self, fn: str, params: dict, inputs: dict, key: str):
        return self.client.submit(execute, fn, params, inputs, key=key, pure=False, retries=self.retries)

    @staticmethod
    def wait(futures) -> set:
        import distributed

        return distributed.wait(list(futures), return_when="FIRST_COMPLETED").done

    @staticmethod
    def result(future) -> dict:
        try:
            return future.result()
        except Exception as e:  # noqa: BLE001  (workers lost past the retries: the cell failed)
            return {"error": f"dask: {type(e).__name__}: {e}", "log": "", "seconds": 0.0}

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


@dataclass(frozen=True)
class SlurmOptions:
    """What each cell's Slurm job asks for (submitit's ``AutoExecutor`` parameters)."""

    partition: str | None = None  # None: the cluster's default partition
    time_min: int = 120  # wall-clock limit of one cell's job, min (a cell past it fails; a re-run resumes)
    cpus: int = 1  # CPUs per job (a cell runs one thread: ``execute``)
    mem_gb: float = 4.0  # memory per job, GB
    array_parallelism: int = 256  # jobs of one array running at once (submitit's default)

    def __post_init__(self):  # the flags of eval.paper named beside the fields
        for name, flag in (("time_min", "--slurm-time"), ("cpus", "--slurm-cpus"),
                           ("array_parallelism", "--slurm-array-parallelism")):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise SweepError(f"slurm {name} ({flag}): must be an integer >= 1, got {value!r}")
        if not self.mem_gb > 0:
            raise SweepError(f"slurm mem_gb (--slurm-mem): must be > 0, got {self.mem_gb!r}")


class SubmititEngine:
    """One job per cell through ``submitit.AutoExecutor``: on Slurm (``cluster="slurm"``: ``slots`` None, the queue
    decides what runs; the cells made ready together go as one job array), or as ``workers`` processes on this
    machine (``cluster="local"``, submitit's local executor, for a trial run and the tests). ``folder`` holds
    submitit's job files (its pickles and the jobs' stdout and stderr): it must be on a filesystem the compute
    nodes share, as must the Python environment (jobs run this interpreter, ``sys.executable``)."""

    def __init__(self, folder: Path, cluster: str = "slurm", options: SlurmOptions | None = None,
                 workers: int | None = None):
        try:
            import submitit
        except ModuleNotFoundError as e:
            raise SweepError("the slurm scheduler needs submitit: pip install wildsim[slurm]") from e
        if cluster not in ("slurm", "local"):
            raise SweepError(f"submitit cluster {cluster!r}: expected slurm or local")
        opt = options or SlurmOptions()
        self.cluster = cluster
        self.slots = None if cluster == "slurm" else workers or os.cpu_count() or 1
        self.poll_s = 5.0 if cluster == "slurm" else 0.2  # s between status checks (submitit caches sacct's)
        try:
            self.executor = submitit.AutoExecutor(folder=Path(folder) / "%j", cluster=cluster)
        except RuntimeError as e:  # no srun on PATH
            raise SweepError(f"--scheduler slurm: {e} (submitit looks for srun on PATH); --scheduler submitit-local "
                             "runs the same jobs on this machine") from None
        params: dict[str, Any] = {"name": "wildsim-cell", "timeout_min": opt.time_min, "cpus_per_task": opt.cpus,
                                  "mem_gb": opt.mem_gb}
        if cluster == "slurm":
            params["slurm_array_parallelism"] = opt.array_parallelism
            if opt.partition:
                params["slurm_partition"] = opt.partition
        self.executor.update_parameters(**params)
        self.jobs: list = []  # every job submitted: the unfinished are cancelled on close

    def batch(self):
        """A context whose submissions go to the cluster as one job array when it closes."""
        return self.executor.batch()

    def submit(self, fn: str, params: dict, inputs: dict, key: str):
        job = self.executor.submit(execute, fn, params, inputs)
        self.jobs.append(job)
        return job

    def wait(self, jobs) -> set:
        while True:
            done = {j for j in jobs if j.done()}
            if done:
                return done
            time.sleep(self.poll_s)

    @staticmethod
    def result(job) -> dict:
        try:
            return job.result()
        except Exception as e:  # noqa: BLE001  (the job died: time limit, memory, node failure; the cell failed)
            return {"error": f"{e}\nsubmitit job {job.job_id}: {type(e).__name__}: the job ended without a result "
                             f"(time limit, memory, node failure or a crash; its stderr: {job.paths.stderr})",
                    "log": "", "seconds": 0.0}

    def close(self) -> None:
        for job in self.jobs:
            if not job.done():
                job.cancel(check=False)
        self.jobs = []


def die_with_parent(parent: int) -> None:
    """A pool worker's first act: ask Linux to kill it when its parent (the sweep) dies, however it dies (``kill
    -9`` included: the pool's own clean-up never runs then, and its workers would wait on their pipe forever); and
    exit now if the parent is already gone. Elsewhere than on Linux only the second."""
    import ctypes
    import signal

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:
        os._exit(1)


SCHEDULERS = "local, dask-local, tcp://HOST:PORT, slurm or submitit-local"


def make_engine(scheduler: str | None, workers: int | None = None, jobs: Path | None = None,
                slurm: SlurmOptions | None = None):
    """``None``/``"local"``: the process pool; ``"dask-local"``: a local dask cluster; ``tcp://...``: a cluster;
    ``"slurm"``: Slurm jobs through submitit (``slurm`` their resources), ``"submitit-local"``: the same jobs as
    ``workers`` local processes, their job files in ``jobs``."""
    if scheduler in (None, "local"):
        return LocalEngine(workers)
    if scheduler == "dask-local":
        return DaskEngine(None, workers)
    if scheduler in ("slurm", "submitit-local"):
        if jobs is None:
            raise SweepError(f"--scheduler {scheduler}: needs a folder for submitit's job files")
        return SubmititEngine(jobs, "slurm" if scheduler == "slurm" else "local", slurm, workers)
    if not re.match(r"^(tcp|tls)://[^/\s]+:\d+$", scheduler):
        raise SweepError(f"--scheduler {scheduler!r}: expected {SCHEDULERS}")
    return DaskEngine(scheduler)


# ---------------------------------------------------------------------------------------------------
# The sweep.

@dataclass
class Outcome:
    done: list[str] = field(default_factory=list)  # ran now
    skipped: list[str] = field(default_factory=list)  # already done with the same id
    failed: dict[str, str] = field(default_factory=dict)  # name -> the error's last line
    blocked: list[str] = field(default_factory=list)  # a dependency failed

    @property
    def ok(self) -> bool:
        return not self.failed and not self.blocked


def run(cells: list[Cell], out: Path, engine, progress: Callable[[int, int, str], None] | None = None) -> Outcome:
    """Run every cell not yet done (dependencies first, as many at once as the engine takes: ``engine.slots``, None
    for no limit; the ready cell earliest in the plan first); the outcome.

    ``progress(done, total, name)`` is called as each cell finishes (skipped ones count at the start). The output
    folder is locked for the sweep (``lock_output``): a second sweep into it is refused, naming the first.
    """
    cells = order(cells)
    ids = cell_ids(cells)
    store = Store(out)
    lock_output(Path(out))
    try:
        return _run(cells, ids, store, engine, progress)
    finally:
        release_output(Path(out))


_HELD: dict[Path, list[int]] = {}  # output folder -> [lock file descriptor, holds] of this process


def lock_output(out: Path) -> int:
    """An exclusive lock on ``out/.sweep.lock`` for this process (released when it ends, however it ends, or after
    as many ``release_output`` as calls); a ``SweepError`` naming the holder while another process writes into
    ``out``. A process may take it again (a tool locks its output before it starts, then runs the sweep)."""
    out.mkdir(parents=True, exist_ok=True)
    key = out.resolve()
    if key in _HELD:
        _HELD[key][1] += 1
        return _HELD[key][0]
    path = out / ".sweep.lock"
    fd, holder = files.take_lock(path)
    if fd is None:
        raise SweepError(f"{out} is being written by another sweep ({holder}; lock {path}): wait for it to finish, "
                         "stop it, or choose another --out")
    _HELD[key] = [fd, 1]
    return fd


def release_output(out: Path) -> None:
    """Give back one hold of ``lock_output(out)``; the last one unlocks the folder."""
    held = _HELD.get(out.resolve())
    if held is None:
        return
    held[1] -= 1
    if held[1] == 0:
        del _HELD[out.resolve()]
        os.close(held[0])


def _run(cells: list[Cell], ids: dict[str, str], store: Store, engine,
         progress: Callable[[int, int, str], None] | None) -> Outcome:
    res = Outcome()
    finished: set[str] = set()
    for c in cells:
        if store.is_done(c.name, ids[c.name]):
            finished.add(c.name)
            res.skipped.append(c.name)
    pending_names = {c.name for c in cells if c.name not in finished}
    changed = True
    while changed:  # a done cell whose files are gone (left out of a commit) runs again if a pending cell needs it
        changed = False
        for c in cells:
            if c.name in pending_names:
                for d in c.deps:
                    if d in finished and not store.complete(d):
                        finished.discard(d)
                        res.skipped.remove(d)
                        pending_names.add(d)
                        changed = True
    pending = [c for c in cells if c.name in pending_names]
    total = len(cells)
    if progress:
        progress(len(finished), total, "")
    running: dict[Any, Cell] = {}
    bad: set[str] = set()
    while pending or running:
        ready = []
        for c in list(pending):
            if any(d in bad for d in c.deps):
                pending.remove(c)
                bad.add(c.name)
                res.blocked.append(c.name)
                if progress:
                    progress(len(finished) + len(bad), total, c.name)
            elif all(d in finished for d in c.deps) and (engine.slots is None
                                                         or len(running) + len(ready) < engine.slots):
                pending.remove(c)
                ready.append(c)
        if ready:  # submitted together (one job array on Slurm)
            with getattr(engine, "batch", contextlib.nullcontext)():
                for c in ready:
                    inputs = {d: store.load(d) for d in c.deps}
                    running[engine.submit(c.fn, c.params, inputs, f"{c.name}-{ids[c.name]}")] = c
        if not running:
            continue
        for fut in engine.wait(running):
            c = running.pop(fut)
            result = engine.result(fut)
            store.write(c, ids[c.name], result)
            if "error" in result:
                bad.add(c.name)
                res.failed[c.name] = result["error"].strip().splitlines()[-1]
            else:
                finished.add(c.name)
                res.done.append(c.name)
            if progress:
                progress(len(finished) + len(bad), total, c.name)
    return res
