"""Evaluate policies with the paper's metrics on paired episode seeds.

    python -m eval.evaluate --policy baseline --preset paper-single --behaviour crw --episodes 100
    python -m eval.evaluate --policy runs/<run> --episodes 100
    python -m eval.evaluate --compare baseline ppo=runs/<ppo run> sac=runs/<sac run> --behaviour crw ee
    python -m eval.evaluate --policy runs/<run> --animals replay:data/processed/pigeons:test   # recorded tracks
    python -m eval.evaluate --policy runs/<conditioned run> --alphas 0.25 0.4 0.55 0.7 0.85   # a frontier

Episode ``i`` (0, 1, ...; the ``episode`` column of episodes.parquet) has seed ``--seed`` + i, 42, 43, ... by
default, identical for every policy, so comparisons are paired (``python -m eval.video --episode i`` renders
it). A policy is ``baseline`` (the rule-based controller), a run folder (its ``best.pt``) or a checkpoint file;
``{behaviour}`` in a path is replaced by each evaluated behaviour (one run per behaviour, as in the paper's
Table 2); ``label=path`` names it in tables. Without ``--preset`` a run is evaluated on the preset and overrides
it was trained with.

Prints mean +- std of total reward (sum of rewards / 2048), distance reward, disturbance penalty,
calm / avoid / flee fractions and track length, and for fleets the mean drone-to-target distance (m; per drone
type when the types differ), the mean angular separation (the authors' uniformity score of the drones' bearings,
``wildsim.task.fleet_metrics``) and each animal's calm / avoid / flee fractions (several animals); writes per-episode
rows (every metric, fleet ones included) to ``<out>/episodes.parquet``, every 10th step's drone positions relative to
the target animal in its heading frame (forward, left, up, radial distance, altitude, m; whether the drone sees it) to
``<out>/positions.parquet``, the summary to ``<out>/summary.md`` and ``summary.json`` (with the command, its
``--set`` and ``--animals``: ``invocation``), and the resolved config to ``<out>/config.json``. ``--compare``
writes ``compare.md`` / ``compare.json``: every policy beside the first (the reference), mean +- std, and the
paired difference of total reward with its Wilcoxon signed-rank p-value.

``--alphas A B ...`` evaluates the policy (one trained with ``reward.alpha`` drawn per episode: docs/alpha.md) on the
same episodes at each of these fixed alphas: the rows carry an ``alpha`` column, the summary a row per behaviour and
alpha, and the folder is a frontier ``python -m eval.choose_alpha --frontier`` reads.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pandas as pd
from scipy import stats
from tqdm import tqdm

from wildsim.config import ConfigError, EnvConfig, parse_overrides, resolve, to_dict
from wildsim.core import files
from wildsim.core.machine import machine
from wildsim.data import DataError
from wildsim.policies import baselines
from wildsim.sim import evaluation
from wildsim.task import animals
from wildsim.task.episode import TERMINATION_REASONS
from wildsim.tools import cli

LABELS = {"total_reward": "Total reward", "distance_reward": "Distance reward",
          "disturbance_penalty": "Disturbance penalty", "calm": "Calm fraction", "avoid": "Avoid fraction",
          "flee": "Flee fraction", "length": "Track length (steps)", "track_fraction": "Track fraction",
          "distance_m": "Mean distance (m)", "angular_separation": "Mean angular sep."}


def label(metric: str) -> str:
    """The table label of a metric column (``distance_m_D1``: per drone type; ``calm_a0``: per animal)."""
    if metric in LABELS:
        return LABELS[metric]
    if metric.startswith("distance_m_"):
        return f"Mean distance {metric.removeprefix('distance_m_')} (m)"
    state, _, animal = metric.rpartition("_a")
    return f"{LABELS[state]}, animal {animal}"


def table_metrics(cfg: EnvConfig) -> tuple[str, ...]:
    """The metrics printed for an env: the paper's single-drone ones; fleets add the mean distance (per type when
    the types differ), the angular separation, and per-animal response fractions when there are several animals."""
    if cfg.n_drones == 1:
        return evaluation.METRICS
    types = list(dict.fromkeys(t.name for t in cfg.drones))
    per_type = tuple(f"distance_m_{t}" for t in types) if len(types) > 1 else ()
    per_animal = tuple(f"{s}_a{j}" for j in range(cfg.n_animals) for s in ("calm", "avoid", "flee")
                       ) if cfg.n_animals > 1 else ()
    return evaluation.METRICS + ("distance_m",) + per_type + ("angular_separation",) + per_animal


def _cell(mean: float, std: float, metric: str) -> str:
    """``mean ± std`` (``-`` where undefined, e.g. the angular separation of one drone)."""
    if not math.isfinite(mean):
        return "-"
    fmt = "{:.1f} ± {:.1f}" if metric == "length" or metric.startswith("distance_m") else "{:.3f} ± {:.3f}"
    return fmt.format(mean, std)


def _finite(x):
    """``x`` (nested dicts of numbers) with NaN as None, for strict JSON."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    return None if isinstance(x, float) and not math.isfinite(x) else x


def split_label(spec: str) -> tuple[str, str]:
    """``label=path`` -> (label, path); a bare spec is labelled by its run's algorithm or file name."""
    if "=" in spec:
        label, path = spec.split("=", 1)
        return label, path
    if spec in ("baseline", "baseline-paper"):
        return spec, spec
    run_cfg = run_config(spec.replace("{behaviour}", animals.synthetic()[0]))
    return (run_cfg["algo"] if run_cfg else Path(spec).name), spec


def run_config(path: str) -> dict | None:
    """The ``config.json`` of a run folder (or of the folder holding a checkpoint), if there is one, checked
    against the digest recorded in it (an edited file is refused, naming it)."""
    from wildsim.train.common import read_run_config

    p = Path(path)
    folder = p if p.is_dir() else p.parent
    if not (folder / "config.json").is_file():
        return None
    try:
        return read_run_config(folder)
    except ConfigError as e:
        raise cli.UserError(f"--policy: {e}") from e


def load_policy(name: str, cfg: EnvConfig, params_file: str | None = None, fleet: dict | None = None):
    """A batched policy ``obs (E, D, obs) -> action (E, D, 5)``: 'baseline' (``fleet``: its ``FleetParams`` fields,
    default the defaults; airframe-aware for one drone in dynamic fidelity, ``baselines.policy``), 'baseline-paper'
    (the paper's controller in either fidelity), a run folder or a checkpoint."""
    if name in ("baseline", "baseline-paper"):
        params = baselines.BaselineParams.load(params_file) if params_file else baselines.BaselineParams()
        return baselines.policy(cfg, params, fleet, airframe=False if name == "baseline-paper" else None)
    if Path(name).exists():
        from wildsim.train.policy import CheckpointError, load

        try:
            policy = load(name, cfg)
        except CheckpointError as e:
            raise cli.UserError(f"--policy: {e}") from e
        saved, recorded = run_config(name), policy.checkpoint.get("run", {}).get("config_sha256")
        if saved is not None and recorded is not None and saved["sha256"] != recorded:
            raise cli.UserError(f"--policy: {policy.checkpoint['path']} was trained under another config.json than the "
                             f"one beside it (sha256 {recorded[:12]}.. vs {saved['sha256'][:12]}..)")
        return policy
    raise cli.UserError(f"--policy {name!r}: not 'baseline' and no such run folder or checkpoint file")


def trained_env(policies: list[str], preset: str | None, overrides: dict) -> tuple[str, dict]:
    """Preset and overrides: given ones, else those the first run policy was trained with."""
    if preset is not None:
        return preset, overrides
    for spec in policies:
        path = spec.split("=", 1)[1] if "=" in spec else spec  # split_label would also read the run's config
        if path not in ("baseline", "baseline-paper"):
            cfg = run_config(path.replace("{behaviour}", animals.synthetic()[0]))
            if cfg is not None:
                return cfg["args"]["preset"], parse_overrides(list(cfg["args"]["set"])) | overrides
    return "paper-single", overrides


def trained_animals(policies: list[str]) -> str | None:
    """The ``--animals`` (recorded tracks) the first run policy with a config was trained with, if any."""
    for spec in policies:
        path = spec.split("=", 1)[1] if "=" in spec else spec
        if path != "baseline":
            cfg = run_config(path.replace("{behaviour}", animals.synthetic()[0]))
            if cfg is not None:
                return cfg["args"].get("animals")
    return None


def animals_flag(animals_spec: str | None, behaviour: str | None, policies: list[str]) -> tuple[str, dict]:
    """The behaviour and the replay overrides that ``--animals`` / ``--behaviour`` choose: the given one; neither
    given, the recorded tracks a run policy was trained on (its ``--animals``), else crw. ``SystemExit`` naming
    the flag for both given or for a bad track folder (``wildsim.data.replay.check_animals``)."""
    from wildsim.data.replay import check_animals

    if animals_spec is None and behaviour is None:
        animals_spec = trained_animals(policies)
        if animals_spec is not None:
            print(f"--animals {animals_spec} (the tracks the run was trained on)")
    if animals_spec is None:
        return behaviour or "crw", {}
    if behaviour is not None:
        raise cli.UserError(f"--behaviour {behaviour} and --animals {animals_spec} both choose the animals; give one")
    try:
        overrides, _ = check_animals(animals_spec)
    except ValueError as e:
        raise SystemExit(str(e)) from e
    return overrides.pop("behaviour"), overrides


def format_table(summaries: dict[str, pd.DataFrame], metrics: tuple[str, ...], reference: dict | None = None) -> str:
    """Markdown: rows metrics, columns behaviours (mean +- std), optional paper reference column."""
    cols = list(summaries)
    head = "| Metric | " + " | ".join(c.upper() for c in cols) + " |"
    lines = [head, "|" + "---|" * (len(cols) + 1)]
    for m in metrics:
        cells = [_cell(summaries[c].loc[m, "mean"], summaries[c].loc[m, "std"], m) for c in cols]
        lines.append(f"| {label(m)} | " + " | ".join(cells) + " |")
        if reference and m in reference:
            lines.append(f"| {label(m)} (paper) | " + " | ".join(reference[m].get(c, "") for c in cols) + " |")
    return "\n".join(lines)


def run_policy(policy: str, preset: str, behaviours: list[str], episodes: int, first_seed: int, overrides: dict,
               params_file: str | None = None, quiet: bool = False, label: str | None = None,
               positions: list[pd.DataFrame] | None = None, fleet: dict | None = None
               ) -> tuple[pd.DataFrame, dict]:
    """Per-episode rows of one policy on every behaviour, and the resolved configs by behaviour (``fleet``: the
    baseline's ``FleetParams`` fields, ``load_policy``).

    ``positions``: a list to which each behaviour's recorded drone positions are appended (every
    ``evaluation.POSITIONS_EVERY``-th step, ``evaluation.run_episodes_recorded``, with ``policy`` and ``behaviour``
    columns first); None records none. The episode rows are the same either way."""
    frames, configs = [], {}
    for b in behaviours:
        cfg = resolve(preset, behaviour=b, **overrides)
        path = policy.replace("{behaviour}", b)
        pol = load_policy(path, cfg, params_file, fleet)
        trained = (run_config(path) or {}).get("args", {}).get("behaviour") if path != "baseline" else None
        if trained is not None and trained != b:
            print(f"warning: {label or policy} was trained on {trained!r} and is evaluated on {b!r}",
                  file=sys.stderr)
        with tqdm(total=episodes, desc=f"{label or policy} {preset} {b}", unit="ep", disable=quiet) as bar:
            df, pos = evaluation.run_episodes_recorded(cfg, pol, episodes, first_seed=first_seed, progress=bar.update,
                                                       every=None if positions is None else evaluation.POSITIONS_EVERY)
        for frame in (df, pos) if pos is not None else (df,):
            frame.insert(0, "behaviour", b)
            frame.insert(0, "policy", label or policy)
        frames.append(df)
        if pos is not None:
            positions.append(pos)
        configs[b] = to_dict(cfg)
    return pd.concat(frames, ignore_index=True), configs


def evaluate(policy: str, preset: str, behaviours: list[str], episodes: int, first_seed: int, out: Path,
             overrides: dict, params_file: str | None = None, quiet: bool = False, invocation: dict | None = None,
             alphas: list[float] | None = None) -> tuple[dict[str, pd.DataFrame], dict[str, dict[str, int]]]:
    """Run every behaviour, write the per-episode parquet (``episodes.parquet``), the recorded drone positions
    (``positions.parquet``, ``run_policy``) and the summary (with ``invocation``, ``wildsim.tools.cli.invocation``, when
    given); returns the summaries and the episode endings (``endings``), each by behaviour (with ``alphas``: by
    behaviour and alpha, ``"crw, alpha 0.4"``, each alpha fixed over ``overrides`` on the same episodes)."""
    out.mkdir(parents=True, exist_ok=True)
    positions: list[pd.DataFrame] = []
    parts, configs, keys = [], {}, {}
    for a in alphas or [None]:
        extra = {} if a is None else {"reward.alpha": float(a)}
        before = len(positions)
        df, cfgs = run_policy(policy, preset, behaviours, episodes, first_seed, overrides | extra, params_file, quiet,
                              positions=positions)
        if a is not None:
            for frame in [df, *positions[before:]]:
                frame.insert(2, "alpha", float(a))
        parts.append(df)
        for b in behaviours:
            key = b if a is None else f"{b}, alpha {a:g}"
            keys[key] = (b, a)
            configs[key] = cfgs[b]
    df = pd.concat(parts, ignore_index=True)
    rows = {k: (df.behaviour == b) & (df["alpha"] == a if a is not None else True) for k, (b, a) in keys.items()}
    summaries = {k: evaluation.summarise(df[m]) for k, m in rows.items()}
    with files.replacing(out / "episodes.parquet") as tmp:
        df.to_parquet(tmp, index=False)
    with files.replacing(out / "positions.parquet") as tmp:
        pd.concat(positions, ignore_index=True).to_parquet(tmp, index=False)
    files.write_text(out / "config.json", json.dumps(configs, indent=2, default=str) + "\n")
    ends = {k: endings(df[m]) for k, m in rows.items()}
    record = {b: s[["mean", "std"]].to_dict() | {"endings": ends[b]} for b, s in summaries.items()}
    if invocation is not None:
        record["invocation"] = invocation
    record["machine"] = machine()  # exact on this CPU kind only (docs/setup.md, "Where results are exact")
    files.write_text(out / "summary.json", json.dumps(_finite(record), indent=2, allow_nan=False) + "\n")
    return summaries, ends


def endings(df: pd.DataFrame) -> dict[str, int]:
    """How many of the episodes in ``df`` ended for each reason (``wildsim.task.episode.TERMINATION_REASONS``)."""
    counts = df["reason"].value_counts()
    return {r: int(counts.get(r, 0)) for r in TERMINATION_REASONS if r != "running"}


def endings_line(ends: dict[str, dict[str, int]]) -> str:
    """The episode endings by reason (``evaluate``'s, by behaviour) in one line, e.g.
    ``Episodes ended by: CRW: 0 lost, 0 hard, 100 time limit, 0 physics failure, 0 collision``."""
    def part(counts):
        return ", ".join(f"{n} {r.replace('_', ' ')}" for r, n in counts.items())
    return "Episodes ended by: " + "; ".join(f"{b.upper()}: {part(c)}" for b, c in ends.items())


COMPARE_METRICS = ("total_reward", "distance_reward", "disturbance_penalty")


def paired_test(df: pd.DataFrame, ref: str, other: str, behaviour: str, metric: str = "total_reward") -> dict:
    """Paired difference (other - ref) of a metric over the same seeds and its Wilcoxon signed-rank p-value."""
    a = df[(df.policy == ref) & (df.behaviour == behaviour)].set_index("seed")[metric]
    b = df[(df.policy == other) & (df.behaviour == behaviour)].set_index("seed")[metric]
    diff = (b - a.reindex(b.index)).dropna()
    p = float(stats.wilcoxon(diff).pvalue) if len(diff) > 1 and (diff != 0).any() else 1.0
    return {"n": int(len(diff)), "mean_diff": float(diff.mean()), "p_wilcoxon": p,
            "wins": int((diff > 0).sum())}


def compare_table(df: pd.DataFrame, labels: list[str], behaviours: list[str],
                  metrics: tuple[str, ...] = COMPARE_METRICS, reference: dict | None = None) -> tuple[str, dict]:
    """Markdown rows (policy, metric), columns behaviours; then the paired test of each policy vs labels[0].
    ``reference[label][metric][behaviour]``: optional rows quoted from the paper."""
    head = "| Model | Metric | " + " | ".join(b.upper() for b in behaviours) + " |"
    lines, tests = [head, "|---|---|" + "---|" * len(behaviours)], {}
    for name in labels:
        for i, m in enumerate(metrics):
            xs = [df[(df.policy == name) & (df.behaviour == b)][m] for b in behaviours]
            cells = [_cell(x.mean(), x.std(ddof=1), m) for x in xs]
            lines.append(f"| {name if i == 0 else ''} | {label(m)} | " + " | ".join(cells) + " |")
        paper = (reference or {}).get(name)
        if paper:
            for m in metrics:
                lines.append(f"| {name} (paper) | {label(m)} | " + " | ".join(paper[m].get(b, "") for b in behaviours)
                             + " |")
    if len(labels) > 1:
        lines += ["", f"Paired difference of total reward against {labels[0]} on the same seeds "
                      f"(mean; Wilcoxon signed-rank p; episodes won):", "",
                  "| Model | " + " | ".join(b.upper() for b in behaviours) + " |", "|---|" + "---|" * len(behaviours)]
        for name in labels[1:]:
            tests[name] = {b: paired_test(df, labels[0], name, b) for b in behaviours}
            lines.append(f"| {name} | " + " | ".join(
                f"{t['mean_diff']:+.3f} (p={t['p_wilcoxon']:.1g}; {t['wins']}/{t['n']})"
                for t in tests[name].values()) + " |")
    return "\n".join(lines), tests


def compare(specs: list[str], preset: str, behaviours: list[str], episodes: int, first_seed: int, out: Path,
            overrides: dict, params_file: str | None = None, reference: dict | None = None,
            quiet: bool = False, invocation: dict | None = None) -> tuple[str, pd.DataFrame]:
    """Evaluate every policy on the same seeds; write compare.md, compare.json (with ``invocation``, when given),
    episodes.parquet."""
    out.mkdir(parents=True, exist_ok=True)
    frames, labels = [], []
    for spec in specs:
        label, path = split_label(spec)
        if label in labels:
            raise cli.UserError(f"--compare: two policies labelled {label!r}; name them with label=path")
        labels.append(label)
        frames.append(run_policy(path, preset, behaviours, episodes, first_seed, overrides, params_file, quiet,
                                 label)[0])
    df = pd.concat(frames, ignore_index=True)
    fleet = resolve(preset, behaviour=behaviours[0], **overrides).n_drones > 1
    metrics = COMPARE_METRICS + (evaluation.FLEET_METRICS if fleet else ())
    table, tests = compare_table(df, labels, behaviours, metrics, reference=reference)
    header = (f"{', '.join(labels)} on {preset}, {episodes} episodes per behaviour (seeds {first_seed}.."
              f"{first_seed + episodes - 1}), mean ± sample std\n\n")
    with files.replacing(out / "episodes.parquet") as tmp:
        df.to_parquet(tmp, index=False)
    files.write_text(out / "compare.md", header + table + "\n" + command_note(invocation))
    summary = {label: {b: df[(df.policy == label) & (df.behaviour == b)][list(metrics)].agg(
        ["mean", "std"]).to_dict() for b in behaviours} for label in labels}
    files.write_text(out / "compare.json", json.dumps(_finite({"policies": dict(zip(labels, specs, strict=True)),
                                                          "summary": summary, "paired_tests": tests}
                                                         | ({} if invocation is None else {"invocation": invocation})
                                                         | {"machine": machine()}),
                                                  indent=2, allow_nan=False) + "\n")
    if not quiet:
        print(header + table)
        print(f"\nwrote {out}/compare.md, compare.json, episodes.parquet")
    return header + table, df


def command_note(invocation: dict | None) -> str:
    """The line that a markdown summary ends with: the command that made it (nothing without one)."""
    return "" if invocation is None else f"\nCommand: `{invocation['command']}`\n"


def add_policy_flags(ap) -> None:
    """``--policy``, ``--preset``, ``--set``: what policy and env an evaluation tool runs (shared with eval.video,
    eval.view and eval.fidelity)."""
    ap.add_argument("--policy", default="baseline",
                    help="'baseline' (the rule-based stand-off controller; for one drone in dynamic fidelity its "
                         "airframe-aware form), 'baseline-paper' (the paper's controller in either fidelity), a run "
                         "folder or a checkpoint file")
    cli.add_preset(ap, None, "environment preset (default: the preset a run was trained with, else paper-single)")
    cli.add_set(ap, "env config overrides by dotted path, e.g. reward.alpha=0.5 drones=D1 (added to a run's own)")


def main(argv: list[str] | None = None) -> None:
    ap = cli.parser("wildsim.eval.evaluate", __doc__)
    add_policy_flags(ap)
    ap.add_argument("--compare", nargs="+", default=None, metavar="[LABEL=]POLICY",
                    help="compare policies side by side on the same seeds (the first is the reference)")
    cli.add_behaviour(ap, many=True, default=None, help=(
        f"animal movement models: one or more of {', '.join(animals.synthetic())}, or all (default: crw, or the "
        f"tracks a run was trained on with --animals)"))
    cli.add_animals(ap, "replay recorded tracks of a processed folder (python -m wildsim.data.ingest) instead of "
                        "--behaviour; SPLIT is train, test (default) or all; a run trained with --animals is "
                        "evaluated on its own tracks unless --animals or --behaviour is given")
    cli.add_episodes(ap, 100, "episodes per behaviour (paper: 100)")
    cli.add_seed(ap, evaluation.PAPER_SEED, "the first episode's seed: episode i has seed --seed + i (paper: 42)")
    cli.add_alias(ap, "--first-seed", "--seed")
    ap.add_argument("--baseline-params", default=None,
                    help="JSON from the grid search (python -m wildsim.tools.baseline_grid)")
    ap.add_argument("--alphas", nargs="+", type=float, default=None, metavar="A",
                    help="evaluate at each of these reward.alpha values, on the same episodes (a policy conditioned "
                         "on alpha: its frontier, for python -m eval.choose_alpha)")
    cli.add_out(ap, "output folder (default a fresh outputs/eval/<policy>_<preset>-<time>)")
    args = ap.parse_args(argv)
    if args.alphas and args.compare:
        ap.error("--alphas evaluates one --policy; it does not combine with --compare")
    invocation = cli.invocation("wildsim.eval.evaluate", argv, args.set, [args.animals])
    chosen = ",".join(args.behaviour) if args.behaviour else None
    args.behaviour, replay = animals_flag(args.animals, chosen, args.compare or [args.policy])
    behaviours = args.behaviour.split(",")
    if args.seed > 2**63 - 1 - args.episodes:
        ap.error(f"argument --seed: {args.seed}: too large for {args.episodes} episodes")
    try:
        overrides = parse_overrides(args.set) | replay
        preset, overrides = trained_env(args.compare or [args.policy], args.preset, overrides)
        if args.compare:
            out = args.out or files.fresh_folder("eval", f"compare_{preset}")
            compare(args.compare, preset, behaviours, args.episodes, args.seed, out, overrides,
                    args.baseline_params, invocation=invocation)
            return
        out = args.out or files.fresh_folder("eval", f"{Path(args.policy).name}_{preset}")
        summaries, ends = evaluate(args.policy, preset, behaviours, args.episodes, args.seed, out,
                                   overrides, args.baseline_params, invocation=invocation, alphas=args.alphas)
    except (ConfigError, DataError) as e:
        raise cli.UserError(f"config error: {e}") from e
    table = format_table(summaries, table_metrics(resolve(preset, behaviour=behaviours[0], **overrides)))
    table += "\n\n" + endings_line(ends)
    header = (f"{args.policy} on {preset}, {args.episodes} episodes per behaviour (seeds {args.seed}.."
              f"{args.seed + args.episodes - 1}), mean ± sample std\n\n")
    files.write_text(out / "summary.md", header + table + "\n" + command_note(invocation))
    print(header + table)
    print(f"\nwrote {out}/episodes.parquet, positions.parquet, summary.md, summary.json, config.json")


if __name__ == "__main__":
    cli.run(main)
