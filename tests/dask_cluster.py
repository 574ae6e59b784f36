"""A real dask scheduler and workers on 127.0.0.1 for the sweep tests (``dask scheduler`` and ``dask worker``
processes, as a user would start them)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _env():
    return dict(os.environ, PYTHONPATH=f"{ROOT}{os.pathsep}{ROOT / 'tests'}",
                DASK_DISTRIBUTED__WORKER__DAEMON="False")


def start_cluster(tmp_path: Path, n_workers: int = 2):
    """``dask scheduler`` and ``n_workers`` ``dask worker`` processes on 127.0.0.1; returns (address, procs)."""
    bindir = Path(sys.executable).parent
    sched_file = tmp_path / "scheduler.json"
    sched = subprocess.Popen([bindir / "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
                              "--no-dashboard", "--scheduler-file", sched_file], cwd=ROOT, env=_env(),
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(300):
        if sched_file.is_file() and sched_file.stat().st_size:
            break
        time.sleep(0.1)
    address = json.loads(sched_file.read_text())["address"]
    workers = [subprocess.Popen([bindir / "dask", "worker", address, "--nthreads", "1", "--nworkers", "1",
                                 "--no-dashboard", "--host", "127.0.0.1"], cwd=ROOT, env=_env(),
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
               for _ in range(n_workers)]
    return address, sched, workers


def stop(procs):
    """SIGTERM each process (a worker's whole group: its nanny and its worker), then wait."""
    for p in procs:
        if p.poll() is None:
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except (ProcessLookupError, PermissionError):
                p.terminate()
    for p in procs:
        try:
            p.wait(20)
        except subprocess.TimeoutExpired:
            p.kill()


def wait_for_workers(client, n: int, timeout: float = 60.0) -> None:
    """Until ``n`` workers have joined the scheduler of ``client``."""
    t0 = time.monotonic()
    while len(client.scheduler_info()["workers"]) < n:
        if time.monotonic() - t0 > timeout:
            raise TimeoutError(f"only {len(client.scheduler_info()['workers'])} of {n} dask workers joined")
        time.sleep(0.1)


def run_killing_a_worker(cells, out: Path, tmp_path: Path, after: int):
    """Run ``cells`` (``eval.sweep.run``) into ``out`` on a fresh two-worker cluster, SIGKILLing one worker once
    ``after`` cells are done (mid-run, with cells in flight); returns (outcome, the cell being finished at the kill
    or None if the kill never came)."""
    from wildsim.eval import sweep

    address, sched, workers = start_cluster(tmp_path)
    killed = []
    try:
        engine = sweep.make_engine(address)
        try:
            wait_for_workers(engine.client, 2)

            def kill_one(done, total, name):
                if done >= after and not killed:
                    os.killpg(workers[0].pid, signal.SIGKILL)
                    killed.append(name)

            res = sweep.run(cells, out, engine, progress=kill_one)
        finally:
            engine.close()
    finally:
        stop([*workers, sched])
    return res, (killed[0] if killed else None)
