"""Ingest a Movebank CSV into a processed folder of replay episodes.

    python -m wildsim.data.ingest tracks.csv.gz --out data/processed/pigeons --individual-regex '_(.+)$'
    python -m wildsim.data.ingest bats.csv.gz --out data/processed/bats --set max_gap_s=45
    python -m wildsim.data.ingest fox.csv --out data/processed/fox --profile ground --column timestamp=time

Prints the dataset summary and the dropped-row counts and writes them with the processed episodes (see
``wildsim.data.movebank``). A second run on the same file and options reuses the folder (``--force`` redoes it).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from wildsim.config import ConfigError, parse_overrides
from wildsim.data import DataError
from wildsim.data.movebank import PROFILES, REQUIRED, PipelineConfig, pipeline_config, process, summary_markdown
from wildsim.tools import cli


def main(argv: list[str] | None = None) -> dict:
    fields = ", ".join(f.name for f in PipelineConfig.__dataclass_fields__.values())
    ap = cli.parser("wildsim.data.ingest", __doc__)
    ap.epilog = f"pipeline fields for --set: {fields}"
    ap.add_argument("csv", type=Path, help="Movebank CSV export (.csv or .csv.gz)")
    ap.add_argument("--out", type=Path, required=True, metavar="PATH", help="processed folder to write (or reuse)")
    ap.add_argument("--profile", default="flying", choices=sorted(PROFILES),
                    help="speed limit and extent filter: ground (jackal: 20 m/s, 100 m), flying (birds: 100 m/s, "
                         "250 m)")
    ap.add_argument("--individual-regex", default=None,
                    help="the individual (train/test split unit) is group 1 of this regex on the track id, "
                         "e.g. '_(.+)$' for pigeon flights 'ff1_A' (default: the whole id)")
    ap.add_argument("--column", nargs="*", default=[], metavar="NAME=COLUMN",
                    help=f"map a Movebank column ({', '.join(REQUIRED)}, visible, manually-marked-outlier) "
                         "to the file's column name")
    cli.add_set(ap, "pipeline config overrides (the fields below), e.g. max_gap_s=45 smooth=true test_fraction=0.3",
                "FIELD=VALUE")
    ap.add_argument("--force", action="store_true", help="reprocess even if the folder holds this input")
    args = ap.parse_args(argv)
    invocation = cli.invocation("wildsim.data.ingest", argv, args.set, [str(args.csv)])
    t0 = time.perf_counter()
    try:
        over = parse_overrides(args.set, "--set")
        if args.individual_regex is not None:
            over["individual_regex"] = args.individual_regex
        columns = {k: str(v) for k, v in parse_overrides(args.column, "--column").items()}
        cfg = pipeline_config(args.profile, **over)
        record = process(args.csv, args.out, cfg, columns, force=args.force, progress=sys.stderr.isatty(),
                         invocation=invocation)
    except (DataError, ConfigError) as e:
        raise cli.UserError(f"error: {e}") from e
    print(summary_markdown(record))
    how = "reused the cached folder" if record["cached"] else "wrote"
    print(f"\n{how} {args.out} ({time.perf_counter() - t0:.2f} s)")
    return record


if __name__ == "__main__":
    cli.run(main)
