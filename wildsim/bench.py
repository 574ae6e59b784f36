"""Throughput benchmark: ``python -m wildsim.bench [--envs 1 64 256] [--out results/bench/kinematic.json]``.

Measures env-steps per second of the batched simulator (single drone, CRW, uniform random actions,
per-env auto-resets included, MuJoCo line-of-sight rays included) for each env count, as the median
of several timed windows, and in the same run the same step without rays (``line_of_sight=False``)
and the bare batched ray call, so the JSON says what limits the step. Numbers are written as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from wildsim.config import resolve
from wildsim.sim import Simulator


def steps_per_second(n_envs: int, seconds: float, repeats: int, line_of_sight: bool = True,
                     behaviour: str = "crw", seed: int = 0) -> dict:
    """Median env-steps/s over ``repeats`` windows of about ``seconds`` each (after a warm-up)."""
    sim = Simulator(resolve("paper-single", behaviour=behaviour, line_of_sight=line_of_sight), n_envs=n_envs,
                    seed=seed)
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (64, n_envs, 1, 5))
    for k in range(20):
        sim.step(actions[k % 64])
    rates, resets = [], 0
    for _ in range(repeats):
        k, t0 = 0, time.perf_counter()
        while True:
            _, _, term, trunc, _ = sim.step(actions[k % 64])
            resets += int(np.sum(term | trunc))
            k += 1
            dt = time.perf_counter() - t0
            if dt >= seconds:
                break
        rates.append(k * n_envs / dt)
    return {"n_envs": n_envs, "env_steps_per_s": statistics.median(rates), "windows": rates,
            "resets": resets, "line_of_sight": line_of_sight, "behaviour": behaviour}


def ray_rate(n_envs: int, seconds: float) -> dict:
    """Bare line-of-sight calls (mocap writes + one batched ray per env), rays per second."""
    sim = Simulator(resolve("paper-single"), n_envs=n_envs, seed=0)
    cand = np.ones((n_envs, 1, 1), bool)
    ids = np.arange(n_envs)
    k, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        sim.los.clear(ids, sim.drones.pos, sim.animals.pos, cand)
        k += 1
    return {"n_envs": n_envs, "rays_per_s": k * n_envs / (time.perf_counter() - t0)}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fidelity", default="kinematic", choices=["kinematic"],
                    help="simulator fidelity (only kinematic exists so far)")
    ap.add_argument("--envs", type=int, nargs="+", default=[1, 64, 256, 1024], help="env counts to measure")
    ap.add_argument("--seconds", type=float, default=2.0, help="length of one timed window")
    ap.add_argument("--repeats", type=int, default=5, help="timed windows per measurement (median reported)")
    ap.add_argument("--out", type=Path, default=Path("results/bench/kinematic.json"), help="JSON output path")
    args = ap.parse_args(argv)
    result = {
        "benchmark": "wildsim.bench", "fidelity": args.fidelity,
        "task": "paper-single, CRW, uniform random actions, auto-resets included",
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
                    "processor": platform.processor()},
        "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "with_rays": [], "without_rays": [], "rays": [],
    }
    for n in args.envs:
        for key, los in (("with_rays", True), ("without_rays", False)):
            r = steps_per_second(n, args.seconds, args.repeats, line_of_sight=los)
            result[key].append(r)
            print(f"{key:12s} n_envs={n:4d}: {r['env_steps_per_s']:12,.0f} env-steps/s (median of {args.repeats})")
        rr = ray_rate(n, args.seconds)
        result["rays"].append(rr)
        print(f"{'bare rays':12s} n_envs={n:4d}: {rr['rays_per_s']:12,.0f} rays/s")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()
