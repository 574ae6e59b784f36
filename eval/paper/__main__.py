"""``python -m eval.paper --budget smoke|small|paper``: plan, run and report the paper's experiments.

    python -m eval.paper --budget smoke                      # every cell at toy size, minutes
    python -m eval.paper --budget small --out results/paper/small   # what this machine finishes; committed
    python -m eval.paper --budget paper --list               # the paper's budgets: cells and CPU-hours, no run
    python -m eval.paper --budget paper --scheduler tcp://HOST:8786  # on a dask cluster
    python -m eval.paper --budget paper --scheduler slurm --slurm-partition cpu --slurm-time 600  # Slurm jobs
    python -m eval.paper --budget small --experiments transfer --data data/processed/bats --fit-set bats:poi_eps_m=100

Writes ``<out>/cells/<cell>/`` (one folder per cell, with its log), ``<out>/tables/``, ``<out>/figures/`` (PNG and
the data behind each as parquet) and ``<out>/REPORT.md`` (default ``outputs/paper/<budget>``, untracked). A re-run
skips finished cells, and a changed configuration re-runs only the cells it changes (``eval.sweep``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from tqdm import tqdm

from wildsim.eval import sweep
from wildsim.eval.paper import plan as P
from wildsim.eval.paper import report
from wildsim.tools import cli


def _parser() -> argparse.ArgumentParser:
    """The command's flags."""
    ap = cli.parser("wildsim.eval.paper", __doc__, epilog=True)
    ap.add_argument("--budget", required=True, choices=list(P.BUDGETS), help="how big every cell is")
    ap.add_argument("--experiments", default=",".join(P.EXPERIMENTS),
                    help=f"comma-separated subset of {', '.join(P.EXPERIMENTS)}")
    cli.add_out(ap, "output folder (default outputs/paper/<budget>)")
    ap.add_argument("--scheduler", default="local",
                    help="local (a process pool), dask-local (a local dask cluster), tcp://HOST:PORT (a dask "
                         "scheduler; start workers with `dask worker tcp://HOST:PORT`), slurm (one Slurm job per "
                         "cell through submitit) or submitit-local (the same jobs as local processes)")
    ap.add_argument("--workers", type=int, default=None,
                    help="processes for local, dask-local and submitit-local (default: CPUs)")
    slurm = ap.add_argument_group("slurm", "each cell's job (--scheduler slurm)")
    default = sweep.SlurmOptions()
    slurm.add_argument("--slurm-partition", default=None, help="partition (default: the cluster's)")
    slurm.add_argument("--slurm-time", type=int, default=default.time_min, metavar="MIN",
                       help=f"wall-clock limit of one cell, minutes (default {default.time_min}; --list estimates "
                            "the training CPU-hours)")
    slurm.add_argument("--slurm-cpus", type=int, default=default.cpus, help=f"CPUs per job (default {default.cpus})")
    slurm.add_argument("--slurm-mem", type=float, default=default.mem_gb, metavar="GB",
                       help=f"memory per job, GB (default {default.mem_gb:g})")
    slurm.add_argument("--slurm-array-parallelism", type=int, default=default.array_parallelism, metavar="N",
                       help=f"jobs of one array running at once (default {default.array_parallelism})")
    slurm.add_argument("--slurm-folder", type=Path, default=None,
                       help="submitit's job files, on a filesystem the nodes share (default <out>/.submitit)")
    ap.add_argument("--only", nargs="+", default=None, metavar="PREFIX",
                    help="run only the cells whose names start with one of these (and what they need)")
    ap.add_argument("--data", nargs="+", default=None, metavar="FOLDER",
                    help="processed track folders of the transfer experiment (python -m wildsim.data.ingest; every "
                         "dask worker reads them from its own disk at the same path; default: every folder with an "
                         f"ingest.json under {P.PROCESSED}/)")
    ap.add_argument("--fit-set", nargs="+", default=[], metavar="DATASET:KEY=VALUE",
                    help="a fit setting (wildsim.data.fit.FitConfig field) of one dataset's fit cell, e.g. "
                         "bats:poi_eps_m=100 (the bats' published fit)")
    ap.add_argument("--list", action="store_true", help="print the plan (cells, CPU-hours) and exit")
    return ap


def main(argv: list[str] | None = None) -> None:
    ap = _parser()
    args = ap.parse_args(argv)
    experiments = tuple(e for e in args.experiments.split(",") if e)
    try:
        data = P.datasets(args.data, args.fit_set) if "transfer" in experiments else []
        cells = P.plan(args.budget, experiments, data)
    except ValueError as e:
        raise SystemExit(str(e)) from None
    if "transfer" in experiments and not data:
        print(f"transfer: skipped, no processed dataset under {P.PROCESSED}/ (a folder with ingest.json); make one "
              f"with python -m wildsim.data.ingest <csv> --out {P.PROCESSED}/<name> (docs/real-tracks.md)")
    planned = [c.name for c in cells]
    if args.only:
        cells = needed(cells, args.only)
    if args.workers is not None and args.workers < 1:
        raise cli.UserError("--workers: must be >= 1")
    try:
        slurm = sweep.SlurmOptions(args.slurm_partition, args.slurm_time, args.slurm_cpus, args.slurm_mem,
                                   args.slurm_array_parallelism)
    except sweep.SweepError as e:
        raise cli.UserError(str(e)) from None
    out = args.out or Path("outputs/paper") / args.budget
    est = P.estimate(cells, P.measured_rates())
    print(f"plan {args.budget}: {est['cells']} cells ({est['train_cells']} training runs, {est['eval_cells']} "
          f"evaluations), about {est['train_cpu_hours']:.1f} CPU-hours of training (rates of "
          f"results/bench/learners.json) -> {out}/")
    if args.list:
        for c in cells:
            print(f"  {c.name}")
        return
    sweep.lock_output(out)  # a second sweep into this folder stops here, before it starts anything
    try:
        engine = sweep.make_engine(args.scheduler, args.workers, args.slurm_folder or out / ".submitit", slurm)
        t0 = time.perf_counter()
        try:
            outcome = _run(cells, out, engine, args.budget)
        finally:
            engine.close()
        command = cli.command_line("wildsim.eval.paper", argv)
        path = report.write(out, args.budget, experiments, outcome, time.perf_counter() - t0, command, data, planned)
    finally:
        sweep.release_output(out)
    print(f"{len(outcome.done)} cells run, {len(outcome.skipped)} reused, {len(outcome.failed)} failed; wrote {path}")
    for name, err in outcome.failed.items():
        print(f"  failed: {name}: {err} (see {out}/cells/{name}/error.txt)")
    if not outcome.ok:
        raise SystemExit(1)


def _run(cells: list[sweep.Cell], out: Path, engine, budget: str):
    """Run the cells on ``engine`` into ``out`` with a progress bar; the sweep's outcome."""
    with tqdm(total=len(cells), unit="cell", desc=f"paper {budget}") as bar:
        def progress(done, total, name):
            bar.n = done
            bar.set_postfix_str(name[-40:])
            bar.refresh()

        return sweep.run(cells, out, engine, progress)


def needed(cells: list[sweep.Cell], prefixes: str | list[str]) -> list[sweep.Cell]:
    """The cells named ``prefix``... for any of ``prefixes`` and everything they depend on; a clear error naming a
    prefix that matches no cell."""
    by_name = {c.name: c for c in cells}
    todo = []
    for prefix in [prefixes] if isinstance(prefixes, str) else prefixes:
        match = [c.name for c in cells if c.name.startswith(prefix)]
        if not match:
            raise cli.UserError(f"--only {prefix!r}: no cell starts with it; cells start with "
                             f"{', '.join(sorted({c.name.split('/')[0] for c in cells}))}")
        todo += match
    keep = set()
    while todo:
        n = todo.pop()
        if n not in keep:
            keep.add(n)
            todo += list(by_name[n].deps)
    return [c for c in cells if c.name in keep]


if __name__ == "__main__":
    cli.run(main)
