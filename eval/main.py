"""The main job: the rule-based baseline on CRW, EE, POI and LPOI, a PPO policy trained on CRW, videos.

    python -m eval.main [--episodes 100] [--ppo-steps 2000000] [--seed 1] [--threads 0] [--out outputs/main]
        [--video-steps 600] [--set KEY=VALUE ...] [--runs-out runs]
    python -m eval.main --out results/main --fidelity-out results/fidelity   # regenerate the committed results

Outputs go to the untracked ``outputs/`` by default, so running the main job never rewrites a committed file;
the committed ``results/main`` and ``results/fidelity`` change only when asked for with ``--out`` and
``--fidelity-out``.

1. Evaluates the baseline on ``paper-single`` on the paired episode seeds 42.., prints the paper-metric
   table beside the paper's Table 2 (rule-based rows) and writes it to ``<out>/baseline_table.md``.
2. Trains PPO (``train.ppo``, rsl-rl) on CRW for ``--ppo-steps`` env steps (the paper's 2 M) with training seed
   ``--seed`` and ``--threads`` torch threads (0: every CPU) into ``<runs-out>/main-ppo-crw/`` (``main-ppo-crw-s<N>``
   for another seed; reused when that run already finished with the same budget, seed, threads and overrides),
   evaluates its best
   checkpoint against the baseline on the same 100 CRW episodes, prints the comparison with the paired
   test and writes ``<out>/ppo_vs_baseline.md``.
3. Compares the kinematic and the dynamic fidelity (a MuJoCo quadrotor under a velocity controller) on the
   paper's baseline (``baseline-paper``), CRW, ``--fidelity-episodes`` paired episodes (``eval.fidelity``):
   ``<fidelity-out>/``.
4. Renders one CRW episode (seed 42) of each policy: ``<out>/episode.mp4`` (baseline) and
   ``<out>/ppo_episode.mp4``; and the baseline's episode in dynamic fidelity, ``<out>/dynamic_episode.mp4``
   (with a close-up of the tilting drone).

``--set`` changes the env config of every step (evaluations, PPO's training, the fidelity comparison, videos). The
summaries (``summary.json``, ``compare.json``, the tables) record the command.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from wildsim.config import ConfigError, parse_overrides, resolve
from wildsim.core import files
from wildsim.eval.evaluate import compare, evaluate, format_table
from wildsim.eval.paper import PAPER_BASELINE, PAPER_ROWS
from wildsim.eval.runs import options_missing
from wildsim.task import animals
from wildsim.tools import cli

TABLE_METRICS = ("total_reward", "distance_reward", "disturbance_penalty", "calm", "avoid", "flee", "length")


def main(argv: list[str] | None = None) -> None:
    ap = cli.parser("wildsim.eval.main", __doc__, epilog=True)
    cli.add_episodes(ap, 100, "episodes per behaviour (paper: 100)")
    cli.add_set(ap, "env config overrides by dotted path for every step, e.g. wind.kind=constant")
    cli.add_out(ap, "output folder (outputs/ is untracked)", "outputs/main")
    ap.add_argument("--video-steps", type=int, default=600, help="steps of the rendered episode (2048 = all)")
    ap.add_argument("--no-video", action="store_true", help="render no video")
    ap.add_argument("--ppo-steps", type=int, default=2_000_000, help="PPO training budget on CRW (0: skip PPO)")
    cli.add_seed(ap, 1, "PPO's training seed")
    cli.add_threads(ap, 0, "torch threads of PPO's training (0: every CPU; 1: one, another float order)")
    ap.add_argument("--runs-out", type=Path, default=Path("runs"), metavar="PATH",
                    help="where the PPO run folder goes (<runs-out>/main-ppo-crw)")
    cli.add_alias(ap, "--runs", "--runs-out")
    ap.add_argument("--fidelity-episodes", type=int, default=50,
                    help="episodes of the kinematic vs dynamic comparison (0: skip)")
    ap.add_argument("--fidelity-out", type=Path, default=Path("outputs/fidelity"), metavar="PATH",
                    help="output folder of the fidelity comparison (outputs/ is untracked)")
    args = ap.parse_args(argv)
    invocation = cli.invocation("wildsim.eval.main", argv, args.set)
    try:
        overrides = parse_overrides(args.set)
        resolve("paper-single", behaviour="crw", **overrides)  # a bad override stops here, before any work
    except ConfigError as e:
        raise cli.UserError(f"config error: {e}") from e
    t0 = time.perf_counter()
    summaries, _ = evaluate("baseline", "paper-single", list(animals.synthetic()), args.episodes, 42, args.out,
                            overrides, invocation=invocation)
    table = format_table(summaries, TABLE_METRICS, PAPER_BASELINE)
    sets = f", overrides {' '.join(args.set)}" if args.set else ""
    text = (f"Rule-based baseline, paper-single{sets}, {args.episodes} episodes per behaviour "
            f"(seeds 42..{41 + args.episodes}), mean ± sample std; '(paper)' rows: the paper's Table 2.\n\n{table}\n"
            f"\nCommand: `{invocation['command']}`\n")
    files.write_text(args.out / "baseline_table.md", text)
    print("\n" + text)
    print(f"evaluation: {time.perf_counter() - t0:.1f} s; wrote {args.out}/baseline_table.md, episodes.parquet")
    ppo_run = train_ppo(args.ppo_steps, args.runs_out, args.set, args.seed, args.threads) if args.ppo_steps > 0 \
        else None
    if ppo_run is not None:
        text, _ = compare(["baseline", f"ppo={ppo_run}"], "paper-single", ["crw"], args.episodes, 42,
                          args.out / "ppo_vs_baseline", overrides, reference=PAPER_ROWS, quiet=True,
                          invocation=invocation)
        summary = json.loads((ppo_run / "summary.json").read_text())
        passed = summary["passed_baseline_at_s"]
        text += (f"\n\nPPO training: {summary['steps']:,} steps in {summary['wall_clock_s']:.0f} s "
                 f"({summary['env_steps_per_s']:,.0f} env-steps/s); its held-out evaluation first beat the baseline "
                 f"at {'-' if passed is None else f'{passed:.0f} s'}.\n")
        files.write_text(args.out / "ppo_vs_baseline.md", text)
        print("\n" + text)
    if args.fidelity_episodes > 0:
        from wildsim.eval import fidelity

        t1 = time.perf_counter()
        print()
        # The paper's controller in both fidelities (results/fidelity is the paper's gap; the airframe-aware baseline,
        # --policy baseline of eval.fidelity, is results/fidelity-baseline-airframe).
        fidelity.run("baseline-paper", "paper-single", "crw", args.fidelity_episodes, 42,
                     {k: v for k, v in overrides.items() if k not in ("fidelity", "n_threads")}, args.fidelity_out,
                     invocation=invocation)
        print(f"fidelity comparison: {time.perf_counter() - t1:.1f} s")
    if not args.no_video:
        from wildsim.eval.video import render_video
        from wildsim.policies import baselines
        from wildsim.sim.simulator import ObsLayout

        t1 = time.perf_counter()
        cfg = resolve("paper-single", behaviour="crw", **overrides)
        layout = ObsLayout(cfg.n_drones, cfg.n_animals)
        videos = {"episode.mp4": lambda obs: baselines.act(obs, layout)}
        if ppo_run is not None:
            from wildsim.train.policy import load

            videos["ppo_episode.mp4"] = load(ppo_run, cfg)
        for name, policy in videos.items():
            path, n, speed = render_video(cfg, policy, args.out / name, seed=42, steps=args.video_steps)
            print(f"video: {n} frames (x{speed:.3g} real time) -> {path}")
        dyn = resolve("paper-single", behaviour="crw", **overrides | {"fidelity": "dynamic"})
        path, n, speed = render_video(dyn, videos["episode.mp4"], args.out / "dynamic_episode.mp4", seed=42,
                                      steps=args.video_steps, closeup=True)
        print(f"video: {n} frames (x{speed:.3g} real time) -> {path} (dynamic fidelity)")
        print(f"videos: {time.perf_counter() - t1:.1f} s")


def train_ppo(steps: int, runs: Path, sets: list[str] = (), seed: int = 1, threads: int = 0) -> Path:
    """``runs/main-ppo-crw`` (``-s<seed>`` for a seed other than 1): reused if it finished with this budget, seed,
    threads and env overrides ``sets``, records every option of today's PPO (a run from before ``ppo.Args.BEFORE``'s
    options was trained with the earlier behaviour) and its files check out, else trained afresh."""
    import shutil

    from wildsim.train import ppo
    from wildsim.train.checkpoint import CheckpointError, load_checkpoint
    from wildsim.train.common import read_run_config

    run = runs / ("main-ppo-crw" if seed == 1 else f"main-ppo-crw-s{seed}")
    if (run / "summary.json").is_file():
        s = json.loads((run / "summary.json").read_text())
        try:
            saved = read_run_config(run)["args"]
            older = options_missing("ppo", saved)
            if older:
                print(f"\nPPO: not reusing {run}: trained before the options {', '.join(older)}")
            usable = (saved["total_steps"] == steps and list(saved["set"]) == list(sets) and not older
                      and saved.get("threads", 1) == threads and bool(load_checkpoint(run / "best.pt")))
        except (ConfigError, CheckpointError) as e:  # an older wildsim's run folder, or a damaged one
            print(f"\nPPO: not reusing {run}: {e}")
            usable = False
        if s["seed"] == seed and usable:
            print(f"\nPPO: reusing {run} ({s['steps']:,} steps, trained in {s['wall_clock_s']:.0f} s)")
            return run
    if run.exists():
        shutil.rmtree(run)
    print(f"\nPPO: training on CRW for {steps:,} env steps (seed {seed}, threads {threads or 'all'}) -> {run}")
    return ppo.train(ppo.Args(total_steps=steps, out=run, seed=seed, threads=threads, set=tuple(sets)))


if __name__ == "__main__":
    cli.run(main)
