"""Soak benchmark: resident memory (RSS) over long runs, which must stay flat.

    python -m wildsim.tools.bench --soak        # -> results/bench/soak.json

Three runs in one process, each sampled ``samples`` times: 10 M kinematic env-steps (256 envs, uniform random
actions, auto-resets and rays included), 1 M dynamic-fidelity env-steps (256 envs), and a full rendered episode
(2048 frames of the baseline, chase and drone camera, streamed to ffmpeg). A run is flat when its RSS at the end is
within ``tolerance`` (5 %) of its RSS after the first fifth of the run (warm-up: caches, MuJoCo buffers and the
renderer's context fill once), and its largest sample is within the same tolerance.
"""

from __future__ import annotations

import gc
import itertools
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil

from wildsim.config import resolve
from wildsim.interfaces.contract import ACTION_SIZE
from wildsim.sim.rollout import unroll
from wildsim.sim.simulator import ObsLayout, Simulator

TOLERANCE = 0.05


def rss_mb() -> float:
    """This process's resident set size, MB."""
    return psutil.Process().memory_info().rss / 2**20


def _verdict(samples: list[float], tolerance: float) -> dict:
    warm = samples[max(1, len(samples) // 5) - 1]
    growth = samples[-1] / warm - 1.0
    peak = max(samples[len(samples) // 5:]) / warm - 1.0
    return {"rss_mb": [round(x, 1) for x in samples], "rss_after_warmup_mb": round(warm, 1),
            "growth_after_warmup": round(growth, 4), "peak_over_warmup": round(peak, 4),
            "flat": bool(growth <= tolerance and peak <= tolerance)}


def stepping(fidelity: str, env_steps: int, n_envs: int = 256, samples: int = 20, seed: int = 0,
             tolerance: float = TOLERANCE) -> dict:
    """RSS of a simulator of ``fidelity`` stepped ``env_steps`` env-steps, sampled ``samples`` times."""
    sim = Simulator(resolve("paper-single", fidelity=fidelity), n_envs=n_envs, seed=seed)
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (64, n_envs, 1, ACTION_SIZE))
    count = itertools.count()
    policy = lambda _: actions[next(count) % len(actions)]  # noqa: E731
    per_sample = max(1, env_steps // samples // n_envs)
    rss, t0 = [], time.perf_counter()
    for _ in range(samples):
        unroll(sim, policy, max_steps=per_sample)
        gc.collect()
        rss.append(rss_mb())
    return {"run": f"{fidelity} stepping", "n_envs": n_envs, "env_steps": per_sample * samples * n_envs,
            "wall_s": round(time.perf_counter() - t0, 1)} | _verdict(rss, tolerance)


def rendering(frames: int = 2048, samples: int = 16, width: int = 640, height: int = 360,
              tolerance: float = TOLERANCE) -> dict:
    """RSS while rendering and encoding a ``frames``-frame baseline episode (streamed, never held in memory)."""
    from wildsim.policies import baselines
    from wildsim.view import render

    cfg = resolve("paper-single", behaviour="crw")
    layout = ObsLayout(cfg.n_drones, cfg.n_animals)
    sim, snaps = render.record_episode(cfg, lambda o: baselines.act(o, layout, baselines.BaselineParams()),
                                       seed=42, max_steps=frames)
    every = max(1, len(snaps) // samples)
    rss = []

    def sampled(stream):
        for i, frame in enumerate(stream):
            if (i + 1) % every == 0:
                rss.append(rss_mb())
            yield frame

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d, render.EpisodeRenderer(sim.model, sim.ids, width, height) as r:
        render.write_video(sampled(r.frames(snaps)), Path(d) / "soak.mp4")
    return {"run": "video rendering", "frames": len(snaps), "size": [2 * width, height],
            "wall_s": round(time.perf_counter() - t0, 1)} | _verdict(rss, tolerance)


def soak(kinematic_steps: int = 10_000_000, dynamic_steps: int = 1_000_000, frames: int = 2048) -> dict:
    """The three runs, in this order, in this process."""
    runs = [stepping("kinematic", kinematic_steps), stepping("dynamic", dynamic_steps), rendering(frames)]
    for r in runs:
        print(f"{r['run']}: RSS {r['rss_after_warmup_mb']:.0f} MB after warm-up, growth "
              f"{100 * r['growth_after_warmup']:+.1f} %, peak {100 * r['peak_over_warmup']:+.1f} % "
              f"({'flat' if r['flat'] else 'NOT flat'}; {r['wall_s']} s)")
    return {"tolerance": TOLERANCE, "runs": runs, "flat": all(r["flat"] for r in runs)}
