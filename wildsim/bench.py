"""Throughput benchmark: ``python -m wildsim.bench [--envs 1 64 256] [--out results/bench/kinematic.json]``.

``python -m wildsim.bench --fidelity dynamic`` benchmarks the dynamic fidelity (see ``dynamic``) into
``results/bench/dynamic.json``; ``python -m wildsim.bench --learners [ALGO=STEPS ...]`` benchmarks training
instead (see ``learners``).

Measures env-steps per second of the batched simulator (single drone, CRW, uniform random actions,
per-env auto-resets included, MuJoCo line-of-sight rays included) for each env count, as the median
of several timed windows, alternating with the same step without rays (``line_of_sight=False``) so
that their ratio is measured under the same load, and the bare batched ray call, so the JSON says
what limits the step. Numbers are written as JSON.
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

from wildsim.config import parse_overrides, resolve
from wildsim.sim import Simulator


def _window(sim: Simulator, actions: np.ndarray, seconds: float, k0: int, tally: tuple[str, ...] = (),
            counts: dict | None = None) -> tuple[float, int, int]:
    """Step ``sim`` for about ``seconds``; returns env-steps/s, steps taken and episodes ended. The ``info`` entries
    named in ``tally`` are summed into ``counts``."""
    k, resets, t0 = 0, 0, time.perf_counter()
    while True:
        _, _, term, trunc, info = sim.step(actions[(k0 + k) % len(actions)])
        resets += int(np.sum(term | trunc))
        for key in tally:
            counts[key] += int(np.sum(info[key]))
        k += 1
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return k * sim.n_envs / dt, k, resets


def steps_per_second(n_envs: int, seconds: float, repeats: int, behaviour: str = "crw", seed: int = 0) -> dict:
    """Env-steps/s with and without line-of-sight rays, in alternating windows of about ``seconds``.

    Alternating the two simulators window by window lets both see the same machine load, so the
    ratio of their rates is meaningful on a noisy shared machine; medians over ``repeats`` windows.
    """
    sims = {los: Simulator(resolve("paper-single", behaviour=behaviour, line_of_sight=los), n_envs=n_envs, seed=seed)
            for los in (True, False)}
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (64, n_envs, 1, 5))
    rates: dict[bool, list[float]] = {True: [], False: []}
    steps = {True: 20, False: 20}
    resets = {True: 0, False: 0}
    for sim in sims.values():
        for k in range(20):
            sim.step(actions[k % 64])
    for _ in range(repeats):
        for los, sim in sims.items():
            rate, k, r = _window(sim, actions, seconds, steps[los])
            rates[los].append(rate)
            steps[los] += k
            resets[los] += r
    ratios = [a / b for a, b in zip(rates[True], rates[False], strict=True)]

    def record(los: bool) -> dict:
        env_steps = steps[los] * n_envs
        return {"env_steps_per_s": statistics.median(rates[los]), "windows": rates[los], "env_steps": env_steps,
                "episodes_ended": resets[los], "mean_episode_steps": env_steps / max(resets[los], 1)}

    return {"n_envs": n_envs, "behaviour": behaviour,
            "with_rays": record(True), "without_rays": record(False),
            "ratio_with_to_without": statistics.median(ratios)}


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


def raw_physics_rate(sim: Simulator, seconds: float) -> float:
    """``mj_step``/s of the dynamic flight model alone: a batch like the simulator's (same model, sims and
    threads), rotors at hover thrust, stepped ``substeps`` at a time with no controller or task logic."""
    import mujoco.batch

    fl = sim.flight
    batch = mujoco.batch.Batch(fl.model, fl.n_envs, nthread=sim.cfg.n_threads)
    start = fl.batch.state.copy()  # the simulator's current states (airborne drones), restored before each call:
    k, t0 = 0, time.perf_counter()  # open loop, the drones would tumble and fall
    while True:
        batch.state[...] = start
        batch.step(nstep=fl.substeps)
        k += 1
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return k * fl.substeps * fl.n_envs / dt


def dynamic(n_envs: int, seconds: float, repeats: int, n_threads: int, seed: int = 0, overrides: dict | None = None
            ) -> dict:
    """Dynamic fidelity: env-steps/s (paper-single, CRW, uniform random actions, rays, auto-resets), alternating
    window by window with the raw ``mj_step`` rate of the same flight model, so the physical limit (raw rate /
    physics steps per env step) and the env's fraction of it are measured under the same load."""
    cfg = resolve("paper-single", fidelity="dynamic", n_threads=n_threads, **(overrides or {}))
    sim = Simulator(cfg, n_envs=n_envs, seed=seed)
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (64, n_envs, 1, 5))
    for k in range(20):
        sim.step(actions[k % 64])
    env_rates, raw_rates, fractions = [], [], []
    steps, resets = 20, 0
    counts = {"physics_failure": 0, "thrust_saturated": 0}
    for _ in range(repeats):
        rate, k, r = _window(sim, actions, seconds, steps, tuple(counts), counts)
        env_rates.append(rate)
        steps += k
        resets += r
        raw_rates.append(raw_physics_rate(sim, seconds))
        fractions.append(env_rates[-1] / (raw_rates[-1] / sim.flight.substeps))
    raw = statistics.median(raw_rates)
    return {"n_envs": n_envs, "n_threads": n_threads, "env_steps_per_s": statistics.median(env_rates),
            "windows": env_rates, "raw_mj_steps_per_s": raw, "raw_windows": raw_rates,
            "physics_steps_per_env_step": sim.flight.substeps, "control_updates_per_env_step": sim.flight.n_control,
            "physical_limit_env_steps_per_s": raw / sim.flight.substeps,
            "fraction_of_physical_limit": statistics.median(fractions), "env_steps": steps * n_envs,
            "episodes_ended": resets, "physics_failures": counts["physics_failure"],
            "thrust_saturated_drone_steps": counts["thrust_saturated"]}


LEARNER_BUDGETS = {"ppo": 2_000_000, "sac": 100_000, "dqn": 300_000, "mappo": 300_000}


def learners(budgets: dict[str, int], out: Path) -> dict:
    """Train each learner alone on CRW for its budget (``python -m train.<algo>``, one at a time, in a
    temporary runs folder) and record its env-steps/s during training, wall-clock, and for each the
    wall-clock at which its held-out evaluation first beat the baseline on the same episodes."""
    import subprocess
    import sys
    import tempfile

    result = {"benchmark": "wildsim.bench --learners", "task": "paper-single CRW (MAPPO: paper-multi, 2 x D2)",
              "machine": machine(), "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "learners": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for algo, steps in budgets.items():
            cmd = [sys.executable, "-m", f"train.{algo}", "--total-steps", str(steps), "--runs", tmp, "--name", algo,
                   "--no-progress"]
            t = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            s = json.loads((Path(tmp) / algo / "summary.json").read_text())
            s["process_wall_clock_s"] = round(time.perf_counter() - t, 1)  # including start-up and final save
            result["learners"][algo] = s
            print(f"{algo:6s}: {s['steps']:9,d} steps in {s['wall_clock_s']:7.1f} s = {s['env_steps_per_s']:8,.0f} "
                  f"env-steps/s; best eval {s['best_eval_total_reward']:.3f} (baseline "
                  f"{s['baseline_eval_total_reward']:.3f}), passed it at {s['passed_baseline_at_s']} s")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")
    return result


def machine() -> dict:
    return {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
            "processor": platform.processor(), "omp_num_threads": os.environ.get("OMP_NUM_THREADS")}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--learners", nargs="*", default=None, metavar="ALGO=STEPS",
                    help=f"benchmark the learners' training instead (defaults {LEARNER_BUDGETS}); JSON to "
                         f"results/bench/learners.json")
    ap.add_argument("--fidelity", default="kinematic", choices=["kinematic", "dynamic"],
                    help="simulator fidelity (dynamic: JSON to results/bench/dynamic.json)")
    ap.add_argument("--envs", type=int, nargs="+", default=None,
                    help="env counts to measure (default 1 64 256 1024; dynamic: 1 64 256)")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="dynamic: config overrides, e.g. dynamics.control_every=4")
    ap.add_argument("--threads", type=int, default=0,
                    help="dynamic: MuJoCo batch threads for physics and rays (0: all CPUs)")
    ap.add_argument("--seconds", type=float, default=1.0, help="length of one timed window")
    ap.add_argument("--repeats", type=int, default=15, help="timed windows per measurement (median reported)")
    ap.add_argument("--out", type=Path, default=Path("results/bench/kinematic.json"), help="JSON output path")
    args = ap.parse_args(argv)
    if args.learners is not None:
        budgets = dict(LEARNER_BUDGETS)
        for it in args.learners:
            algo, _, steps = it.partition("=")
            if algo not in budgets or not steps.isdigit():
                raise SystemExit(f"--learners {it!r}: expected ALGO=STEPS with ALGO in {sorted(budgets)}")
            budgets[algo] = int(steps)
        out = args.out if args.out != Path("results/bench/kinematic.json") else Path("results/bench/learners.json")
        return learners(budgets, out)
    if args.fidelity == "dynamic":
        out = args.out if args.out != Path("results/bench/kinematic.json") else Path("results/bench/dynamic.json")
        result = {"benchmark": "wildsim.bench --fidelity dynamic",
                  "task": "paper-single, CRW, uniform random actions, rays and auto-resets included",
                  "machine": machine(), "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "envs": []}
        for n in args.envs or [1, 64, 256]:
            r = dynamic(n, args.seconds, args.repeats, args.threads, overrides=parse_overrides(args.set))
            r["overrides"] = args.set
            result["envs"].append(r)
            print(f"n_envs={n:4d}: {r['env_steps_per_s']:9,.0f} env-steps/s; raw mj_step "
                  f"{r['raw_mj_steps_per_s']:9,.0f}/s / {r['physics_steps_per_env_step']} = limit "
                  f"{r['physical_limit_env_steps_per_s']:9,.0f}; fraction {r['fraction_of_physical_limit']:.2f}; "
                  f"{r['physics_failures']} physics failures")
        return write_result(out, result)
    result = {
        "benchmark": "wildsim.bench", "fidelity": args.fidelity,
        "task": "paper-single, CRW, uniform random actions, auto-resets included",
        "machine": machine(),
        "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "envs": [],
    }
    for n in args.envs or [1, 64, 256, 1024]:
        r = steps_per_second(n, args.seconds, args.repeats)
        r["bare_rays_per_s"] = ray_rate(n, args.seconds)["rays_per_s"]
        result["envs"].append(r)
        print(f"n_envs={n:5d}: {r['with_rays']['env_steps_per_s']:10,.0f} env-steps/s with rays, "
              f"{r['without_rays']['env_steps_per_s']:10,.0f} without (ratio {r['ratio_with_to_without']:.2f}); "
              f"bare rays {r['bare_rays_per_s']:11,.0f}/s")
    return write_result(args.out, result)


def write_result(out: Path, result: dict) -> dict:
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")
    return result


if __name__ == "__main__":
    main()
