"""Timings of the track pipeline: ingest + segment a Movebank CSV, and fit + score all four movement models.

    python -m wildsim.data.bench $MOVEBANK/pigeons_nagy2010_1hz.csv.gz --individual-regex '_(.+)$'   # data/README.md

Each ingest run reprocesses the file from scratch (no cache) in this process; the fit runs
``wildsim.data.fit.run`` with its defaults (paper budget: 20 x 50,000 simulated steps per model). Medians of
``--repeats`` and ``--fit-repeats`` runs go to a JSON file (default a fresh ``outputs/bench/<time>/data.json``; the
committed one: ``--out results/bench/data.json``).
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

from wildsim.config import override, parse_overrides
from wildsim.core import files
from wildsim.core.machine import machine, utc_now, write_result
from wildsim.data import fit as fit_mod
from wildsim.data import movebank as mb
from wildsim.tools import cli


def main(argv: list[str] | None = None) -> dict:
    ap = cli.parser("wildsim.data.bench", __doc__, epilog=True)
    ap.add_argument("csv", type=Path, help="Movebank CSV (the pigeon file for the README's numbers)")
    ap.add_argument("--individual-regex", default=None, help="as for wildsim.data.ingest")
    cli.add_set(ap, "pipeline config overrides, as for wildsim.data.ingest", "FIELD=VALUE")
    ap.add_argument("--repeats", type=int, default=3, help="ingest runs (median reported)")
    ap.add_argument("--fit-repeats", type=int, default=1, help="fit runs (median reported)")
    ap.add_argument("--fit-set", nargs="*", default=[], metavar="FIELD=VALUE", help="fit overrides (default: none)")
    cli.add_out(ap, "JSON output path (default outputs/bench/<time>/data.json)")
    args = ap.parse_args(argv)
    invocation = cli.invocation("wildsim.data.bench", argv, args.set, [str(args.csv)])
    over = parse_overrides(args.set)
    if args.individual_regex:
        over["individual_regex"] = args.individual_regex
    cfg = mb.pipeline_config(**over)
    fit_cfg = override(fit_mod.FitConfig(), parse_overrides(args.fit_set), "fit.")
    ingest, fits = [], []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "processed"
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            record = mb.process(args.csv, folder, cfg, force=True)
            ingest.append(time.perf_counter() - t0)
            print(f"ingest + segment: {ingest[-1]:.2f} s")
        for _ in range(args.fit_repeats):
            t0 = time.perf_counter()
            preset = fit_mod.run(folder, Path(tmp) / "preset.json", fit_cfg)
            fits.append(time.perf_counter() - t0)
            print(f"fit + score CRW, EE, POI, LPOI: {fits[-1]:.1f} s")
    result = {
        "benchmark": "wildsim.data.bench", "file": args.csv.name, "source_sha256": record["source_sha256"],
        "rows": record["report"]["rows_read"], "fixes_fitted": preset["fit"]["fixes"],
        "ingest_s": {"median": statistics.median(ingest), "runs": ingest},
        "fit_all_models_s": {"median": statistics.median(fits), "runs": fits,
                             "fit_only_s": preset["fit"]["seconds"]["fit"]},
        "fit_config": preset["fit"]["config"], "pipeline": record["pipeline"],
        "machine": machine(), "time": utc_now(), "invocation": invocation,
    }
    return write_result(args.out or files.fresh_folder("bench") / "data.json", result)


if __name__ == "__main__":
    cli.run(main)
