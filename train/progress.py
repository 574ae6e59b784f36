"""One progress bar over several training runs, each in its own process (``eval.table2``, ``eval.transfer``,
``train.bench``): the runs' own bars are off there (``--no-progress``), so this bar follows their ``eval.csv``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path


def steps_done(run: Path) -> int:
    """Env steps a run has reached by its last periodic evaluation (the last row of its ``eval.csv``), or 0."""
    try:
        lines = (Path(run) / "eval.csv").read_text().strip().splitlines()
        header = lines[0].split(",")
        return int(float(lines[-1].split(",")[header.index("step")])) if len(lines) > 1 else 0
    except (OSError, ValueError, IndexError):
        return 0


def train_all(jobs: list[tuple[Callable[[], dict], Path, int]], workers: int = 1, desc: str = "training",
              poll_s: float = 5.0, progress: bool = True) -> list[dict]:
    """Run training jobs ``(train, run folder, budget steps)`` (``train()`` returns the run's summary, e.g. a
    :func:`train_run`), ``workers`` at a time, with one progress bar over all of them (stderr): its total is the sum
    of the budgets, a running job counts the steps of its ``eval.csv`` (:func:`steps_done`, at most its budget), a
    finished one its budget, so the bar ends at its total exactly and its ETA covers every run. Returns the
    summaries in the order of ``jobs``."""
    from concurrent.futures import ThreadPoolExecutor, wait

    from tqdm import tqdm

    total = sum(int(b) for _, _, b in jobs)
    with ThreadPoolExecutor(max(1, workers)) as pool, \
            tqdm(total=total, desc=desc, unit="step", unit_scale=True, dynamic_ncols=True,
                 disable=not progress) as bar:
        futures = [pool.submit(train) for train, _, _ in jobs]

        def advance() -> None:
            done = sum(b if f.done() else min(steps_done(run), b) for f, (_, run, b) in zip(futures, jobs, strict=True))
            bar.set_postfix_str(f"{sum(f.done() for f in futures)}/{len(jobs)} runs")
            bar.update(max(done - bar.n, 0))

        while wait(futures, timeout=poll_s).not_done:
            advance()
        advance()
        return [f.result() for f in futures]
