"""The rule-based baseline's grid search as a command: ``python -m wildsim.tools.baseline_grid`` (the paper's
7 x 3 x 3 x 3 = 189 points, ``wildsim.policies.baselines.grid_search``) writes the best point's parameters as JSON,
with the whole table beside it as CSV."""

from __future__ import annotations

import dataclasses
import json

from wildsim.core import files
from wildsim.policies.baselines import BaselineParams, grid_points, grid_search
from wildsim.tools import cli


def main(argv: list[str] | None = None) -> None:
    """CLI: the paper's 189-point grid search; saves the best parameters as JSON (with the command)."""
    from tqdm import tqdm

    from wildsim.config import ConfigError, parse_overrides, resolve

    ap = cli.parser("wildsim.tools.baseline_grid",
                    "Grid search of the rule-based baseline (7 x 3 x 3 x 3 = 189 points): every point on the same "
                    "episodes; the best one's parameters to --out (JSON, the whole table beside it as .csv).")
    cli.add_preset(ap)
    cli.add_behaviour(ap)
    cli.add_set(ap)
    cli.add_episodes(ap, 10, "episodes per grid point (seeds --seed, --seed + 1, ...)")
    cli.add_seed(ap, 1000, "the first tuning episode's seed; keep the tuning seeds apart from the evaluation seeds "
                           "42..141")
    cli.add_alias(ap, "--first-seed", "--seed")
    cli.add_out(ap, "JSON output (and its .csv) (default outputs/baseline/<time>/grid_best.json; the committed "
                    "one: results/baseline/grid_best.json)")
    args = ap.parse_args(argv)
    invocation = cli.invocation("wildsim.tools.baseline_grid", argv, args.set)
    try:
        cfg = resolve(args.preset, behaviour=args.behaviour, **parse_overrides(args.set))
    except ConfigError as e:
        raise cli.UserError(f"config error: {e}") from e
    points = grid_points()
    with tqdm(total=len(points) * args.episodes, desc="grid", unit="ep") as bar:
        table = grid_search(cfg, args.episodes, args.seed, points=points, progress=bar.update)
    best = table.iloc[0]
    fields = [f.name for f in dataclasses.fields(BaselineParams)]
    args.out = args.out or files.fresh_folder("baseline") / "grid_best.json"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    files.write_text(args.out, json.dumps({"params": {k: float(best[k]) for k in fields},
                                    "total_reward": float(best["total_reward"]), "preset": args.preset,
                                    "behaviour": args.behaviour, "episodes": args.episodes,
                                    "first_seed": args.seed, "invocation": invocation}, indent=2) + "\n")
    with files.replacing(args.out.with_suffix(".csv")) as tmp:
        table.to_csv(tmp, index=False)
    print(table.head(10).to_string())
    print(f"best: {dict((k, float(best[k])) for k in fields[:4])} total reward {best['total_reward']:.4f}")
    print(f"wrote {args.out} and {args.out.with_suffix('.csv')}")


if __name__ == "__main__":
    cli.run(main)
