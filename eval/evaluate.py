"""Evaluate a policy with the paper's metrics on paired episode seeds.

    python -m eval.evaluate --policy baseline --preset paper-single --behaviour crw --episodes 100

Episode seeds are 42, 43, ... (``--first-seed``), identical for every policy. Prints mean +- std of
total reward (sum of rewards / 2048), distance reward, disturbance penalty, calm / avoid / flee
fractions and track length; writes per-episode rows to ``<out>/episodes.parquet``, the summary to
``<out>/summary.md`` and ``summary.json``, and the resolved config to ``<out>/config.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd
from tqdm import tqdm

from wildsim import baselines, evaluation
from wildsim.config import BEHAVIOURS, PRESETS, ConfigError, EnvConfig, parse_assignments, resolve, to_dict
from wildsim.data import DataError
from wildsim.sim import ObsLayout

LABELS = {"total_reward": "Total reward", "distance_reward": "Distance reward",
          "disturbance_penalty": "Disturbance penalty", "calm": "Calm fraction", "avoid": "Avoid fraction",
          "flee": "Flee fraction", "length": "Track length (steps)", "track_fraction": "Track fraction"}


def load_policy(name: str, cfg: EnvConfig, params_file: str | None = None):
    """A batched policy ``obs (E, D, obs) -> action (E, D, 5)`` by name (learners will add run folders)."""
    if name == "baseline":
        params = baselines.BaselineParams.load(params_file) if params_file else baselines.BaselineParams()
        layout = ObsLayout(cfg.n_drones, cfg.n_animals)
        return lambda obs: baselines.act(obs, layout, params)
    raise SystemExit(f"--policy {name!r}: unknown policy; available: 'baseline' (saved learner runs come with the "
                     f"learners)")


def parse_overrides(items: list[str]) -> dict:
    """``key=value`` strings (values parsed as JSON where possible) -> dict."""
    return parse_assignments(items, "--set")


def format_table(summaries: dict[str, pd.DataFrame], metrics: tuple[str, ...], reference: dict | None = None) -> str:
    """Markdown: rows metrics, columns behaviours (mean +- std), optional paper reference column."""
    cols = list(summaries)
    head = "| Metric | " + " | ".join(c.upper() for c in cols) + " |"
    lines = [head, "|" + "---|" * (len(cols) + 1)]
    for m in metrics:
        cells = []
        for c in cols:
            s = summaries[c]
            fmt = "{:.1f} ± {:.1f}" if m == "length" else "{:.3f} ± {:.3f}"
            cells.append(fmt.format(s.loc[m, "mean"], s.loc[m, "std"]))
        lines.append(f"| {LABELS[m]} | " + " | ".join(cells) + " |")
        if reference and m in reference:
            lines.append(f"| {LABELS[m]} (paper) | " + " | ".join(reference[m].get(c, "") for c in cols) + " |")
    return "\n".join(lines)


def evaluate(policy: str, preset: str, behaviours: list[str], episodes: int, first_seed: int, out: Path,
             overrides: dict, params_file: str | None = None, quiet: bool = False) -> dict[str, pd.DataFrame]:
    """Run every behaviour, write the per-episode parquet and return summaries by behaviour."""
    out.mkdir(parents=True, exist_ok=True)
    summaries, frames, configs = {}, [], {}
    for b in behaviours:
        cfg = resolve(preset, behaviour=b, **overrides)
        pol = load_policy(policy, cfg, params_file)
        with tqdm(total=episodes, desc=f"{policy} {preset} {b}", unit="ep", disable=quiet) as bar:
            df = evaluation.run_episodes(cfg, pol, episodes, first_seed=first_seed, progress=bar.update)
        df.insert(0, "behaviour", b)
        df.insert(0, "policy", policy)
        frames.append(df)
        summaries[b] = evaluation.summarise(df)
        configs[b] = to_dict(cfg)
    pd.concat(frames).to_parquet(out / "episodes.parquet", index=False)
    (out / "config.json").write_text(json.dumps(configs, indent=2, default=str) + "\n")
    (out / "summary.json").write_text(json.dumps(
        {b: s[["mean", "std"]].to_dict() for b, s in summaries.items()}, indent=2) + "\n")
    return summaries


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description="Evaluate a policy with the paper's metrics on paired episode seeds.")
    ap.add_argument("--policy", default="baseline", help="'baseline' (rule-based stand-off controller)")
    ap.add_argument("--preset", default="paper-single", choices=sorted(PRESETS))
    ap.add_argument("--behaviour", default="crw", help=f"one of {BEHAVIOURS}, comma-separated, or 'all'")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--first-seed", type=int, default=evaluation.PAPER_SEED)
    ap.add_argument("--baseline-params", default=None, help="JSON from the grid search (python -m wildsim.baselines)")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="config overrides by dotted path, e.g. reward.alpha=0.5 drones=D1")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default results/eval/<policy>_<preset>)")
    ap.add_argument("--animals", default=None, metavar="replay:FOLDER[:SPLIT]",
                    help="replay recorded tracks of a processed folder (python -m wildsim.data.ingest) instead of "
                         "--behaviour; SPLIT is train, test (default) or all")
    args = ap.parse_args(argv)
    overrides = parse_overrides(args.set)
    if args.animals is not None:
        from wildsim.data.replay import animals_option

        try:
            overrides.update(animals_option(args.animals))
        except ValueError as e:
            raise SystemExit(str(e)) from e
        args.behaviour = overrides.pop("behaviour")
    behaviours = list(BEHAVIOURS) if args.behaviour == "all" else args.behaviour.split(",")
    for b in behaviours:
        if b not in BEHAVIOURS and args.animals is None:
            raise SystemExit(f"--behaviour {b!r}: unknown; choose from {BEHAVIOURS} or 'all'")
    if args.episodes < 1:
        raise SystemExit("--episodes: must be >= 1")
    out = args.out or Path("results/eval") / f"{args.policy}_{args.preset}"
    try:
        summaries = evaluate(args.policy, args.preset, behaviours, args.episodes, args.first_seed, out,
                             overrides, args.baseline_params)
    except (ConfigError, DataError) as e:
        raise SystemExit(f"config error: {e}") from e
    table = format_table(summaries, evaluation.METRICS)
    header = (f"{args.policy} on {args.preset}, {args.episodes} episodes per behaviour (seeds {args.first_seed}.."
              f"{args.first_seed + args.episodes - 1}), mean ± sample std\n\n")
    (out / "summary.md").write_text(header + table + "\n")
    print(header + table)
    print(f"\nwrote {out}/episodes.parquet, summary.md, summary.json, config.json")


if __name__ == "__main__":
    main()
