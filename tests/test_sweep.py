"""The sweep engine (``eval.sweep``): stable cell ids, skip-on-rerun, re-running only what a change affects, failing
cells reported while the rest go on, and the same results through a real dask scheduler and workers on 127.0.0.1
(one killed mid-run)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from dask_cluster import run_killing_a_worker

from wildsim.eval import sweep
from wildsim.eval.sweep import Cell, SweepError


def plan(xs=(1, 2, 3), sleep=0.0, fn="sweep_cells:square"):
    cells = [Cell(f"sq/x{x}", fn, {"x": x, "sleep": sleep}) for x in xs]
    return cells + [Cell("total", "sweep_cells:total", {}, tuple(c.name for c in cells))]


def result(out: Path, name: str) -> dict:
    return json.loads((out / "cells" / name / "result.json").read_text())


def test_ids_are_stable_and_follow_their_dependencies():
    a, b = sweep.cell_ids(plan()), sweep.cell_ids(plan())
    assert a == b and len(set(a.values())) == 4
    changed = sweep.cell_ids(plan(xs=(1, 2, 4)))
    assert changed["sq/x1"] == a["sq/x1"] and changed["sq/x2"] == a["sq/x2"]
    assert changed["total"] != a["total"]  # a dependency changed
    # key order does not matter
    assert sweep.cell_ids([Cell("c", "m:f", {"a": 1, "b": 2})]) == sweep.cell_ids([Cell("c", "m:f", {"b": 2, "a": 1})])


def test_a_local_sweep_runs_writes_and_skips_on_rerun(tmp_path):
    engine = sweep.LocalEngine(2)
    try:
        seen = []
        res = sweep.run(plan(), tmp_path, engine, progress=lambda d, t, n: seen.append((d, t)))
        assert res.ok and sorted(res.done) == ["sq/x1", "sq/x2", "sq/x3", "total"]
        assert seen[0] == (0, 4) and seen[-1] == (4, 4)
        assert result(tmp_path, "total")["data"] == {"value": 14, "from_files": 14}
        assert (tmp_path / "cells/sq/x3/value.txt").read_text() == "9"
        assert "squaring 3" in (tmp_path / "cells/sq/x3/log.txt").read_text()
        again = sweep.run(plan(), tmp_path, engine)
        assert again.done == [] and len(again.skipped) == 4
        # change one cell: it and its dependent re-run, the others are kept
        changed = sweep.run(plan(xs=(1, 2, 5)), tmp_path, engine)
        assert sorted(changed.done) == ["sq/x5", "total"] and sorted(changed.skipped) == ["sq/x1", "sq/x2"]
        assert result(tmp_path, "total")["data"]["value"] == 30
    finally:
        engine.close()


def test_a_failing_cell_is_reported_and_the_rest_go_on(tmp_path):
    cells = [Cell("ok", "sweep_cells:square", {"x": 2}),
             Cell("bad", "sweep_cells:boom", {"why": "on purpose"}),
             Cell("after-bad", "sweep_cells:total", {}, ("bad",)),
             Cell("after-ok", "sweep_cells:total", {}, ("ok",))]
    engine = sweep.LocalEngine(2)
    try:
        res = sweep.run(cells, tmp_path, engine)
    finally:
        engine.close()
    assert sorted(res.done) == ["after-ok", "ok"] and res.blocked == ["after-bad"]
    assert res.failed == {"bad": "RuntimeError: boom: on purpose"} and not res.ok
    assert "boom: on purpose" in (tmp_path / "cells/bad/error.txt").read_text()
    assert not (tmp_path / "cells/bad/result.json").exists()


def test_a_half_finished_sweep_resumes(tmp_path):
    # a sweep stopped after two cells (their results written) picks up with the rest
    engine = sweep.LocalEngine(1)
    try:
        sweep.run(plan()[:2], tmp_path, engine)
        res = sweep.run(plan(), tmp_path, engine)
    finally:
        engine.close()
    assert sorted(res.skipped) == ["sq/x1", "sq/x2"] and sorted(res.done) == ["sq/x3", "total"]


def test_one_worker_runs_a_cells_dependent_before_the_cells_after_it(tmp_path):
    # Plan order: a1, its dependent t1, then a2, a3. a1 finishes while a2 and a3 are ready, but the pool holds one
    # cell at a time, so t1 (earlier in the plan) runs next: a killed sweep keeps finished pairs whole.
    cells = [Cell("a1", "sweep_cells:square", {"x": 1}), Cell("t1", "sweep_cells:total", {}, ("a1",)),
             Cell("a2", "sweep_cells:square", {"x": 2}), Cell("a3", "sweep_cells:square", {"x": 3})]
    engine = sweep.LocalEngine(1)
    try:
        res = sweep.run(cells, tmp_path, engine)
    finally:
        engine.close()
    assert res.done == ["a1", "t1", "a2", "a3"]


def test_a_done_cell_without_its_files_runs_again_only_when_needed(tmp_path):
    engine = sweep.LocalEngine(1)
    try:
        sweep.run(plan(), tmp_path, engine)
        (tmp_path / "cells/sq/x1/value.txt").unlink()  # e.g. a checkpoint left out of a commit
        res = sweep.run(plan(), tmp_path, engine)
        assert res.done == [] and len(res.skipped) == 4  # nothing pending needs it
        res = sweep.run(plan(xs=(1, 2, 4)), tmp_path, engine)  # "total" changes and needs sq/x1's file
        assert sorted(res.done) == ["sq/x1", "sq/x4", "total"]
        assert result(tmp_path, "total")["data"] == {"value": 21, "from_files": 21}
    finally:
        engine.close()


@pytest.mark.parametrize("cells, match", [
    ([Cell("a", "m:f"), Cell("a", "m:g")], "two cells are named 'a'"),
    ([Cell("a", "m:f", deps=("b",))], "unknown dependency 'b'"),
    ([Cell("a", "m:f", deps=("b",)), Cell("b", "m:f", deps=("a",))], "dependency cycle"),
    ([Cell("a", "m:f"), Cell("a/b", "m:f")], "inside cell a"),
])
def test_malformed_plans_are_refused(cells, match):
    with pytest.raises(SweepError, match=match):
        sweep.order(cells)


def test_bad_cells_and_schedulers_are_refused():
    with pytest.raises(SweepError, match="cell name"):
        Cell("../up", "m:f")
    with pytest.raises(SweepError, match="plain JSON"):
        Cell("a", "m:f", {"x": float("nan")})
    with pytest.raises(SweepError, match="expected local, dask-local, tcp://HOST:PORT, slurm or submitit-local"):
        sweep.make_engine("http://example.org")


def test_an_unreachable_scheduler_is_a_clear_error_within_the_timeout():
    t0 = time.monotonic()
    with pytest.raises(SweepError, match=r"no dask scheduler answered within 8 s \(\w+\); start one with `dask sch"):
        sweep.make_engine("tcp://127.0.0.1:9")
    assert time.monotonic() - t0 < 30.0  # about 8 s; the bound only catches a hang


# ---------------------------------------------------------------------------------------------------
# A real dask scheduler and two workers on 127.0.0.1


@pytest.mark.slow
def test_dask_workers_give_the_local_results_even_when_one_is_killed(tmp_path):
    cells = plan(xs=tuple(range(1, 9)), sleep=1.0)
    local = sweep.LocalEngine(2)
    try:
        sweep.run(cells, tmp_path / "local", local)
    finally:
        local.close()
    res, killed = run_killing_a_worker(cells, tmp_path / "dask", tmp_path, after=2)
    assert killed is not None and res.ok and len(res.done) == 9
    for c in cells:
        assert result(tmp_path / "dask", c.name)["data"] == result(tmp_path / "local", c.name)["data"]
        assert result(tmp_path / "dask", c.name)["id"] == result(tmp_path / "local", c.name)["id"]


# ---------------------------------------------------------------------------------------------------
# Slurm through submitit: its local executor runs the same jobs as processes here


@pytest.fixture
def job_env(monkeypatch):
    """submitit's local jobs are processes started from this environment: they import ``wildsim`` from this
    checkout and ``sweep_cells`` from tests/."""
    root = Path(__file__).resolve().parents[1]
    monkeypatch.setenv("PYTHONPATH", f"{root}:{root / 'tests'}")


def test_one_cell_through_submitit_local(tmp_path, job_env):
    engine = sweep.make_engine("submitit-local", 1, tmp_path / "jobs")
    try:
        res = sweep.run([Cell("sq/x3", "sweep_cells:square", {"x": 3})], tmp_path / "out", engine)
    finally:
        engine.close()
    assert res.done == ["sq/x3"] and result(tmp_path / "out", "sq/x3")["data"] == {"value": 9}
    assert (tmp_path / "out/cells/sq/x3/value.txt").read_text() == "9"


@pytest.mark.slow
def test_submitit_local_jobs_give_the_local_results_and_resume(tmp_path, job_env):
    cells = plan(xs=(1, 2)) + [Cell("bad", "sweep_cells:boom", {"why": "in a job"}), Cell("dies", "sweep_cells:die")]
    local = sweep.LocalEngine(2)
    try:  # the reference: the cells that succeed (a dying cell can break the local pool under its neighbours)
        sweep.run(plan(xs=(1, 2)), tmp_path / "local", local)
    finally:
        local.close()
    engine = sweep.make_engine("submitit-local", 3, tmp_path / "jobs")
    try:
        assert isinstance(engine, sweep.SubmititEngine) and engine.slots == 3
        res = sweep.run(cells, tmp_path / "slurm", engine)
        again = sweep.run(cells, tmp_path / "slurm", engine)
    finally:
        engine.close()
    assert sorted(res.done) == ["sq/x1", "sq/x2", "total"]
    assert res.failed["bad"] == "RuntimeError: boom: in a job"  # the cell's own error, as the local engine has it
    assert res.failed["dies"].startswith("submitit job ")  # the job died: submitit's report of it
    for c in plan(xs=(1, 2)):
        assert result(tmp_path / "slurm", c.name) == result(tmp_path / "local", c.name) | {
            "seconds": result(tmp_path / "slurm", c.name)["seconds"]}
    assert (tmp_path / "slurm/cells/sq/x2/log.txt").read_text() == "squaring 2\n"
    assert sorted(again.skipped) == ["sq/x1", "sq/x2", "total"] and sorted(again.failed) == ["bad", "dies"]
    assert list((tmp_path / "jobs").iterdir())  # submitit's job folders, outside the store


def test_slurm_jobs_ask_for_the_options(tmp_path, monkeypatch):
    """The sbatch script submitit's own Slurm executor writes (no cluster needed to write it; submitit only looks
    for an ``srun`` on PATH, which a stand-in that is never run satisfies)."""
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(SweepError, match="--scheduler slurm: .*srun.*submitit-local"):
        sweep.make_engine("slurm", jobs=tmp_path / "jobs")
    (tmp_path / "srun").write_text("#!/bin/sh\nexit 1\n")
    (tmp_path / "srun").chmod(0o755)
    opts = sweep.SlurmOptions(partition="cpu", time_min=600, cpus=2, mem_gb=8, array_parallelism=16)
    engine = sweep.make_engine("slurm", jobs=tmp_path / "jobs", slurm=opts)
    assert engine.slots is None
    script = engine.executor._executor._make_submission_file_text("python -m submitit.core._submit x", "uid")
    for line in ("#SBATCH --partition=cpu", "#SBATCH --time=600", "#SBATCH --cpus-per-task=2", "#SBATCH --mem=8GB",
                 "#SBATCH --job-name=wildsim-cell"):
        assert line in script, line
    assert engine.executor._executor.parameters["array_parallelism"] == 16


@pytest.mark.parametrize("kw, match", [({"time_min": 0}, r"time_min \(--slurm-time\)"),
                                       ({"cpus": 1.5}, r"cpus \(--slurm-cpus\)"),
                                       ({"mem_gb": 0}, r"mem_gb \(--slurm-mem\)")])
def test_bad_slurm_options_are_refused(kw, match):
    with pytest.raises(SweepError, match=match):
        sweep.SlurmOptions(**kw)
