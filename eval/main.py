"""The main job: the rule-based baseline on CRW, EE, POI and LPOI, scored as in the paper, plus one video.

    python -m eval.main [--episodes 100] [--out results/main] [--video-steps 600]

Evaluates ``paper-single`` on the paired episode seeds 42.., prints the paper-metric table beside
the paper's Table 2 (rule-based rows), writes it to ``<out>/baseline_table.md`` (with the per-episode
parquet and JSON summary), and renders one baseline episode (CRW, seed 42) to ``<out>/episode.mp4``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from eval.evaluate import evaluate, format_table
from wildsim.config import BEHAVIOURS, resolve

# Paper Table 2, rule-based rows (mean +- std over 100 episodes).
PAPER_BASELINE = {
    "total_reward": {"crw": "0.772 ± 0.024", "ee": "0.825 ± 0.022", "poi": "0.771 ± 0.022", "lpoi": "0.774 ± 0.018"},
    "distance_reward": {"crw": "0.485 ± 0.006", "ee": "0.497 ± 0.004", "poi": "0.483 ± 0.007",
                        "lpoi": "0.474 ± 0.007"},
    "disturbance_penalty": {"crw": "0.217 ± 0.008", "ee": "0.198 ± 0.008", "poi": "0.215 ± 0.007",
                            "lpoi": "0.207 ± 0.004"},
}
TABLE_METRICS = ("total_reward", "distance_reward", "disturbance_penalty", "calm", "avoid", "flee", "length")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=100, help="episodes per behaviour (paper: 100)")
    ap.add_argument("--out", type=Path, default=Path("results/main"))
    ap.add_argument("--video-steps", type=int, default=600, help="steps of the rendered episode (2048 = all)")
    ap.add_argument("--no-video", action="store_true")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    summaries = evaluate("baseline", "paper-single", list(BEHAVIOURS), args.episodes, 42, args.out, {})
    table = format_table(summaries, TABLE_METRICS, PAPER_BASELINE)
    text = (f"Rule-based baseline, paper-single, {args.episodes} episodes per behaviour "
            f"(seeds 42..{41 + args.episodes}), mean ± sample std; '(paper)' rows: the paper's Table 2.\n\n{table}\n")
    (args.out / "baseline_table.md").write_text(text)
    print("\n" + text)
    print(f"evaluation: {time.perf_counter() - t0:.1f} s; wrote {args.out}/baseline_table.md, episodes.parquet")
    if not args.no_video:
        from wildsim import baselines, render
        from wildsim.sim import ObsLayout

        t1 = time.perf_counter()
        cfg = resolve("paper-single", behaviour="crw")
        layout = ObsLayout(cfg.n_drones, cfg.n_animals)
        frames = render.render_episode(cfg, lambda obs: baselines.act(obs, layout), seed=42,
                                       max_steps=args.video_steps)
        path = render.write_video(frames, args.out / "episode.mp4")
        print(f"video: {len(frames)} frames in {time.perf_counter() - t1:.1f} s -> {path}")


if __name__ == "__main__":
    main()
