"""Throughput benchmark: ``python -m wildsim.tools.bench [--envs 1 64 256] [--out FILE.json]``.

``python -m wildsim.tools.bench --fidelity dynamic`` benchmarks the dynamic fidelity (see ``dynamic``) into
``dynamic.json``; ``--soak`` measures memory over long runs (``wildsim.tools.soak``) into ``soak.json``, each in a fresh
``outputs/bench/<time>/`` unless ``--out`` names the file (the committed ones: ``--out results/bench/NAME.json``).
``--landscapes forest savanna`` measures the kinematic fidelity on those landscapes (terrain, vegetation, partial
visibility: ``wildsim.config.LANDSCAPES``) against the flat world in alternating windows (``landscapes``), into
``terrain.json``. ``--pixels 84`` measures the vector env with 84 x 84 pixel observations
(``wildsim.interfaces.pixels``)
against state observations into ``pixels.json``. ``--engines numpy numba`` measures the compiled step against the numpy
reference in alternating windows (``engines``), into ``kinematic_compiled.json`` (docs/speed.md).
(The learners' training benchmark is ``python -m train.bench``.)

Measures env-steps per second of the batched simulator (single drone, CRW, uniform random actions,
per-env auto-resets included, MuJoCo line-of-sight rays included) for each env count, as the median
of several timed windows, alternating with the same step without rays (``line_of_sight=False``) so
that their ratio is measured under the same load, and the bare batched ray call, so the JSON says
what limits the step. Numbers are written as JSON. Every window steps the simulator through the one rollout
loop (``wildsim.sim.rollout.unroll``), as evaluation does.
"""

from __future__ import annotations

import argparse
import functools
import itertools
import os
import statistics
import time

import numpy as np

from wildsim.config import FIDELITIES, LANDSCAPES, parse_overrides, resolve
from wildsim.core import files
from wildsim.core.machine import machine, utc_now, write_result
from wildsim.interfaces.contract import ACTION_SIZE
from wildsim.sim.rollout import Policy, Step, Stopwatch, unroll
from wildsim.sim.simulator import ENGINES, Simulator
from wildsim.tools import cli


def cycle(actions: np.ndarray, start: int = 0) -> Policy:
    """An open-loop policy: ``actions[(start + k) % len(actions)]`` at its ``k``-th call.

    Args:
      actions: (K, E, D, 5) actions, repeated in turn."""
    count = itertools.count(start)
    return lambda _: actions[next(count) % len(actions)]


class Tally:
    """Recorder: episodes ended (``ended``) and the sums of the ``info`` entries named in ``keys`` (``sums``)."""

    def __init__(self, keys: tuple[str, ...] = ()):
        self.ended = 0
        self.sums = dict.fromkeys(keys, 0)

    def __call__(self, step: Step) -> None:
        self.ended += int(np.sum(step.done))
        for key in self.sums:
            self.sums[key] += int(np.sum(step.info[key]))


def _window(sim: Simulator, actions: np.ndarray, seconds: float, k0: int, tally: tuple[str, ...] = ()
            ) -> tuple[float, int, Tally]:
    """Step ``sim`` for about ``seconds`` (actions ``actions[k0 % K]``, ... in turn); returns env-steps/s, steps
    taken and the tally of the window (episodes ended, sums of the ``info`` entries named in ``tally``)."""
    policy, counts = cycle(actions, k0), Tally(tally)
    clock = Stopwatch(seconds)
    k = unroll(sim, policy, [counts], until=clock)
    return k * sim.n_envs / clock.elapsed, k, counts


def _alternate(sims: dict, actions: np.ndarray, seconds: float, repeats: int, progress=None
               ) -> tuple[dict, dict, dict]:
    """Windows of about ``seconds`` of each simulator of ``sims`` in turn, ``repeats`` rounds (after 20 warm-up
    steps each), so that all see the same machine load: per key, the window rates (env-steps/s), the steps taken
    and the episodes ended. ``progress()``: called after each window."""
    rates = {key: [] for key in sims}
    steps = dict.fromkeys(sims, 20)
    resets = dict.fromkeys(sims, 0)
    for sim in sims.values():
        unroll(sim, cycle(actions), max_steps=20)
    for _ in range(repeats):
        for key, sim in sims.items():
            rate, k, counts = _window(sim, actions, seconds, steps[key])
            rates[key].append(rate)
            steps[key] += k
            resets[key] += counts.ended
            if progress:
                progress()
    return rates, steps, resets


def steps_per_second(n_envs: int, seconds: float, repeats: int, behaviour: str = "crw", seed: int = 0,
                     progress=None) -> dict:
    """Env-steps/s with and without line-of-sight rays, in alternating windows of about ``seconds``.

    Alternating the two simulators window by window lets both see the same machine load, so the
    ratio of their rates is meaningful on a noisy shared machine; medians over ``repeats`` windows. ``progress()``:
    called after each window.
    """
    sims = {los: Simulator(resolve("paper-single", behaviour=behaviour, line_of_sight=los), n_envs=n_envs, seed=seed)
            for los in (True, False)}
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (64, n_envs, 1, ACTION_SIZE))
    rates, steps, resets = _alternate(sims, actions, seconds, repeats, progress)
    ratios = [a / b for a, b in zip(rates[True], rates[False], strict=True)]

    def record(los: bool) -> dict:
        env_steps = steps[los] * n_envs
        return {"env_steps_per_s": statistics.median(rates[los]), "windows": rates[los], "env_steps": env_steps,
                "episodes_ended": resets[los], "mean_episode_steps": env_steps / max(resets[los], 1)}

    return {"n_envs": n_envs, "behaviour": behaviour,
            "with_rays": record(True), "without_rays": record(False),
            "ratio_with_to_without": statistics.median(ratios)}


def engines(n_envs: int, seconds: float, repeats: int, names: list[str], seed: int = 0, progress=None) -> dict:
    """Kinematic env-steps/s (paper-single, CRW, uniform random actions, rays, auto-resets) of each step engine of
    ``names`` (``Simulator(..., engine=...)``: the numpy reference, the compiled kernels) in alternating windows, so
    that all see the same load; medians, and each engine's ratio to the first one's median and the median of its
    per-round ratios (the fairer one under changing load). The kernels are compiled (or loaded from their cache)
    in the warm-up steps, before the first window."""
    cfg = resolve("paper-single")
    sims = {name: Simulator(cfg, n_envs=n_envs, seed=seed, engine=name) for name in names}
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (64, n_envs, 1, ACTION_SIZE))
    rates, steps, resets = _alternate(sims, actions, seconds, repeats, progress)
    base = names[0]
    return {"n_envs": n_envs, "behaviour": "crw", "baseline_engine": base, "engines": [
        {"engine": name, "env_steps_per_s": statistics.median(rates[name]), "windows": rates[name],
         "ratio_to_baseline": statistics.median(rates[name]) / statistics.median(rates[base]),
         "median_round_ratio_to_baseline": statistics.median(a / b for a, b in zip(rates[name], rates[base],
                                                                                   strict=True)),
         "env_steps": steps[name] * n_envs, "episodes_ended": resets[name],
         "mean_episode_steps": steps[name] * n_envs / max(resets[name], 1)} for name in names]}


def landscapes(n_envs: int, seconds: float, repeats: int, names: list[str], seed: int = 0,
               overrides: dict | None = None, progress=None, threads: list[int] | None = None,
               preset: str = "paper-single") -> dict:
    """Kinematic env-steps/s (``preset``, CRW, uniform random actions, rays, auto-resets) on the flat world and on
    each landscape of ``names``, in alternating windows so that all see the same load; medians, each landscape's
    ratio to the flat median and the median of its per-round ratios, and the episodes each ended by collision.
    ``threads``: the rays' MuJoCo batch threads (``n_threads``; 0: all CPUs), each landscape measured at each (the
    flat world at the first); a world named ``forest@2`` ran its rays on 2 threads."""
    threads = threads or [1]
    first = {"n_threads": threads[0]} if len(threads) > 1 or threads[0] != 1 else {}
    cfgs = {"flat": resolve(preset, **first, **(overrides or {}))}
    for name in names:
        for t in threads:
            key = name if t == threads[0] else f"{name}@{t}"
            cfgs[key] = resolve(preset, landscape=name, n_threads=t, **(overrides or {}))
    sims = {key: Simulator(cfg, n_envs=n_envs, seed=seed) for key, cfg in cfgs.items()}
    drones = sims["flat"].n_drones
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (64, n_envs, drones, ACTION_SIZE))
    rates, steps, resets = _alternate(sims, actions, seconds, repeats, progress)
    flat = statistics.median(rates["flat"])
    out = {"n_envs": n_envs, "preset": preset, "drones": drones, "worlds": []}
    for key, sim in sims.items():
        cfg = cfgs[key]
        out["worlds"].append({
            "world": key, "n_threads": cfg.n_threads, "env_steps_per_s": statistics.median(rates[key]),
            "windows": rates[key],
            "ratio_to_flat": statistics.median(rates[key]) / flat,
            "median_round_ratio_to_flat": statistics.median(a / b for a, b in zip(rates[key], rates["flat"],
                                                                                  strict=True)),
            "env_steps": steps[key] * n_envs, "episodes_ended": resets[key],
            "mean_episode_steps": steps[key] * n_envs / max(resets[key], 1),
            "rays_per_step": _rays(sim, steps[key]),
            "visibility_points": cfg.visibility.points, "trees": sim.vegetation.n_trees,
            "shrubs": sim.vegetation.n - sim.vegetation.n_trees,
            "terrain_grid": [sim.ground.n, sim.ground.n] if sim.ground.enabled else None})
    return out


def _rays(sim: Simulator, steps: int) -> dict | None:
    """Partial visibility's static rays (or static parts of rays, with several drones or animals) per step so far
    (every window and warm-up), by what the proofs made of them (``LineOfSight.ray_counts``); None without them."""
    if sim.los is None or not sim.partial or not any(sim.los.ray_counts.values()):
        return None
    return {key: count / steps for key, count in sim.los.ray_counts.items()}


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
    batch = mujoco.batch.Batch(fl.model, fl.n_envs, nthread=fl.n_threads)
    start = fl.batch.state.copy()  # the simulator's current states (airborne drones), restored before each call:
    k, t0 = 0, time.perf_counter()  # open loop, the drones would tumble and fall
    while True:
        batch.state[...] = start
        batch.step(nstep=fl.substeps)
        k += 1
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return k * fl.substeps * fl.n_envs / dt


def dynamic(n_envs: int, seconds: float, repeats: int, n_threads: int, seed: int = 0, overrides: dict | None = None,
            progress=None) -> dict:
    """Dynamic fidelity: env-steps/s (paper-single, CRW, uniform random actions, rays, auto-resets), alternating
    window by window with the raw ``mj_step`` rate of the same flight model, so the physical limit (raw rate /
    physics steps per env step) and the env's fraction of it are measured under the same load."""
    cfg = resolve("paper-single", fidelity="dynamic", n_threads=n_threads, **(overrides or {}))
    sim = Simulator(cfg, n_envs=n_envs, seed=seed)
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (64, n_envs, 1, ACTION_SIZE))
    unroll(sim, cycle(actions), max_steps=20)
    env_rates, raw_rates, fractions = [], [], []
    steps, resets = 20, 0
    failures = {"physics_failure": 0, "thrust_saturated": 0}
    for _ in range(repeats):
        rate, k, counts = _window(sim, actions, seconds, steps, tuple(failures))
        env_rates.append(rate)
        steps += k
        resets += counts.ended
        failures = {key: n + counts.sums[key] for key, n in failures.items()}
        raw_rates.append(raw_physics_rate(sim, seconds))
        fractions.append(env_rates[-1] / (raw_rates[-1] / sim.flight.substeps))
        if progress:
            progress(2)
    raw = statistics.median(raw_rates)
    return {"n_envs": n_envs, "n_threads": n_threads, "env_steps_per_s": statistics.median(env_rates),
            "windows": env_rates, "raw_mj_steps_per_s": raw, "raw_windows": raw_rates,
            "physics_steps_per_env_step": sim.flight.substeps, "control_updates_per_env_step": sim.flight.n_control,
            "physical_limit_env_steps_per_s": raw / sim.flight.substeps,
            "fraction_of_physical_limit": statistics.median(fractions), "env_steps": steps * n_envs,
            "episodes_ended": resets, "physics_failures": failures["physics_failure"],
            "thrust_saturated_drone_steps": failures["thrust_saturated"]}


def dynamic_threads(n_envs: int, seconds: float, repeats: int, thread_counts: list[int], seed: int = 0,
                    overrides: dict | None = None, progress=None) -> dict:
    """Dynamic fidelity env-steps/s for several MuJoCo batch thread counts (0: all CPUs), one simulator each,
    measured in alternating windows (one window of each count in turn, ``repeats`` rounds) so that every count
    sees the same load on a shared machine; medians, and each count's ratio to the first one's median, and the
    median of the per-round ratios (the fairer one under changing load)."""
    cpus = os.cpu_count() or 1
    sims = {}
    for t in thread_counts:
        cfg = resolve("paper-single", fidelity="dynamic", n_threads=t, **(overrides or {}))
        sims[t] = Simulator(cfg, n_envs=n_envs, seed=seed)
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (64, n_envs, 1, ACTION_SIZE))
    rates, steps, _ = _alternate(sims, actions, seconds, repeats, progress)
    base = thread_counts[0]
    return {"n_envs": n_envs, "cpus": cpus, "baseline_threads": base, "threads": [
        {"n_threads": t, "threads_used": t or cpus, "env_steps_per_s": statistics.median(rates[t]),
         "ratio_to_baseline": statistics.median(rates[t]) / statistics.median(rates[base]),
         "median_round_ratio_to_baseline": statistics.median(a / b for a, b in zip(rates[t], rates[base],
                                                                                   strict=True)),
         "windows": rates[t], "env_steps": steps[t] * n_envs} for t in sims]}


def gl_renderer() -> dict:
    """What draws the images: ``MUJOCO_GL`` and the OpenGL vendor, renderer and version strings of a MuJoCo
    offscreen context (``llvmpipe``: Mesa's software rasteriser on the CPU)."""
    import mujoco
    from OpenGL import GL

    ctx = mujoco.GLContext(16, 16)
    ctx.make_current()
    try:
        return {"MUJOCO_GL": os.environ.get("MUJOCO_GL")} | {
            k: GL.glGetString(v).decode() for k, v in (("vendor", GL.GL_VENDOR), ("renderer", GL.GL_RENDERER),
                                                      ("version", GL.GL_VERSION))}
    finally:
        ctx.free()


def pixels(n_envs: int, seconds: float, repeats: int, size: int = 84, seed: int = 0, progress=None) -> dict:
    """Env-steps/s of the vector env (``wildsim.make_vec``) with pixel observations of ``size`` x ``size`` against
    the same env with state observations, in alternating windows of about ``seconds`` (medians over ``repeats``),
    and the bare image rate of the pixel observations' renderer (``PixelObservations.images`` of the envs' poses)."""
    import wildsim

    envs = {"state": wildsim.make_vec("paper-single", n_envs), "pixels": wildsim.make_vec(
        "paper-single", n_envs, obs_type="pixels", width=size, height=size)}
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (64, n_envs, ACTION_SIZE)).astype(np.float32)
    for env in envs.values():
        env.reset(seed=seed)
        for k in range(5):
            env.step(actions[k])
    rates = {key: [] for key in (*envs, "images")}
    px = envs["pixels"]._pixels
    k = 0
    for _ in range(repeats):
        for key, env in envs.items():
            n, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < seconds:
                env.step(actions[k % len(actions)])
                n, k = n + 1, k + 1
            rates[key].append(n * n_envs / (time.perf_counter() - t0))
            if progress:
                progress()
        poses = envs["pixels"].sim.poses()
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds / 2:
            px.images(poses)
            n += 1
        rates["images"].append(n * n_envs / (time.perf_counter() - t0))
    ratios = [a / b for a, b in zip(rates["pixels"], rates["state"], strict=True)]
    for env in envs.values():
        env.close()
    return {"n_envs": n_envs, "width": size, "height": size,
            "pixels_env_steps_per_s": statistics.median(rates["pixels"]),
            "state_env_steps_per_s": statistics.median(rates["state"]),
            "ratio_pixels_to_state": statistics.median(ratios),
            "images_per_s": statistics.median(rates["images"]),
            "windows": rates}


def _parser() -> argparse.ArgumentParser:
    """The tool's flags."""
    ap = cli.parser("wildsim.tools.bench", __doc__, epilog=True)
    ap.add_argument("--fidelity", default="kinematic", choices=FIDELITIES,
                    help="simulator fidelity")
    ap.add_argument("--envs", type=cli.integer(1), nargs="+", default=None,
                    help="env counts to measure (default 1 64 256 1024; dynamic: 1 64 256)")
    cli.add_set(ap, "dynamic: env config overrides by dotted path, e.g. dynamics.control_every=4")
    ap.add_argument("--threads", type=cli.integer(0, 1024), nargs="+", default=[0], metavar="N",
                    help="dynamic: " + cli.THREADS_HELP + "; several values: measured in alternating windows "
                         "(thread_counts in the JSON); with --landscapes: the rays' MuJoCo threads, each landscape "
                         "at each value (default there: 1)")
    ap.add_argument("--seconds", type=float, default=1.0, help="length of one timed window")
    ap.add_argument("--repeats", type=int, default=15, help="timed windows per measurement (median reported)")
    ap.add_argument("--landscapes", nargs="+", choices=sorted(LANDSCAPES), default=None, metavar="NAME",
                    help="kinematic: measure these landscapes against the flat world, alternating windows "
                         f"(terrain.json; {', '.join(sorted(LANDSCAPES))}; default envs 256)")
    ap.add_argument("--engines", nargs="+", choices=ENGINES, default=None, metavar="ENGINE",
                    help="kinematic: measure these step engines against each other in alternating windows "
                         f"({', '.join(ENGINES)}; the first is the baseline; default envs 1 16 256; "
                         "kinematic_compiled.json)")
    ap.add_argument("--preset", default="paper-single", choices=("paper-single", "paper-multi"),
                    help="--landscapes: the preset the landscapes are laid on (paper-multi: two drones)")
    cli.add_out(ap, "JSON output path (default outputs/bench/<time>/{kinematic,dynamic,soak,terrain}.json)")
    ap.add_argument("--pixels", type=cli.integer(16), default=None, metavar="SIZE",
                    help="pixel observations of SIZE x SIZE (84: pixels.json) against state observations, alternating "
                         "windows, vector env of each --envs (default 1 8)")
    ap.add_argument("--soak", action="store_true",
                    help="RSS over 10 M kinematic and 1 M dynamic env-steps and a full video render "
                         "(wildsim.tools.soak; soak.json)")
    ap.add_argument("--soak-steps", type=int, nargs=3, default=[10_000_000, 1_000_000, 2048],
                    metavar=("KINEMATIC", "DYNAMIC", "FRAMES"), help="--soak: env-steps of each run, video frames")
    return ap


def _bar(args, windows: int):
    """One progress bar over every timed window (stderr)."""
    from tqdm import tqdm

    return tqdm(total=windows, desc=f"bench {args.fidelity}", unit="window", dynamic_ncols=True)


def _load() -> tuple[float, float, float] | None:
    return os.getloadavg() if hasattr(os, "getloadavg") else None


def _soak(ap, args, command: str) -> dict:
    """--soak: RSS over long runs (``wildsim.tools.soak``)."""
    from wildsim.tools.soak import soak

    if min(args.soak_steps) < 1:
        ap.error(f"--soak-steps {args.soak_steps}: each must be >= 1")
    out = args.out or files.fresh_folder("bench") / "soak.json"
    return write_result(out, {"benchmark": "wildsim.tools.bench --soak", "machine": machine(), "time": utc_now(),
                              "command": command} | soak(*args.soak_steps))


def _pixels(args, command: str) -> dict:
    """--pixels SIZE: pixel observations against state observations."""
    from tqdm import tqdm

    envs = args.envs or [1, 8]
    result = {"benchmark": f"wildsim.tools.bench --pixels {args.pixels}",
              "task": "paper-single vector env (wildsim.make_vec), CRW, uniform random actions, auto-resets "
                      "included; obs_type='pixels' (the drone camera) against obs_type='state'",
              "machine": machine(), "gl": gl_renderer(), "time": utc_now(), "command": command,
              "load": _load(), "envs": []}
    with tqdm(total=len(envs) * args.repeats * 2, desc="bench pixels", unit="window", dynamic_ncols=True) as b:
        for n in envs:
            r = pixels(n, args.seconds, args.repeats, args.pixels, progress=b.update)
            result["envs"].append(r)
            b.write(f"n_envs={n:4d}: pixels {r['pixels_env_steps_per_s']:9,.0f} env-steps/s, state "
                    f"{r['state_env_steps_per_s']:9,.0f} (ratio {r['ratio_pixels_to_state']:.3f}); "
                    f"{r['images_per_s']:8,.0f} images/s")
    result["load_after"] = _load()
    return write_result(args.out or files.fresh_folder("bench") / "pixels.json", result)



def _engines(ap, args, command: str) -> dict:
    """--engines: the step engines against each other."""
    bar = functools.partial(_bar, args)
    if args.fidelity != "kinematic" or args.landscapes:
        ap.error("--engines: measures the kinematic fidelity on the flat world (no --landscapes)")
    result = {"benchmark": "wildsim.tools.bench --engines " + " ".join(args.engines), "fidelity": "kinematic",
              "task": "paper-single, CRW, uniform random actions, rays and auto-resets included",
              "machine": machine(), "time": utc_now(), "command": command,
              "load": _load(), "envs": []}
    envs = args.envs or [1, 16, 256]
    with bar(len(envs) * args.repeats * len(args.engines)) as b:
        for n in envs:
            r = engines(n, args.seconds, args.repeats, args.engines, progress=b.update)
            result["envs"].append(r)
            b.write(f"n_envs={n:5d}: " + "; ".join(f"{x['engine']} {x['env_steps_per_s']:10,.0f} env-steps/s "
                                                   f"({x['median_round_ratio_to_baseline']:.2f}x)"
                                                   for x in r["engines"]))
    result["load_after"] = _load()
    return write_result(args.out or files.fresh_folder("bench") / "kinematic_compiled.json", result)


def _landscapes(ap, args, command: str) -> dict:
    """--landscapes: landscapes against the flat world."""
    bar = functools.partial(_bar, args)
    if args.fidelity != "kinematic":
        ap.error("--landscapes: measures the kinematic fidelity")
    result = {"benchmark": "wildsim.tools.bench --landscapes " + " ".join(args.landscapes)
              + ("" if args.preset == "paper-single" else f" --preset {args.preset}"), "fidelity": "kinematic",
              "task": f"{args.preset} (flat) and landscapes on it, CRW, uniform random actions, rays and "
                      "auto-resets included", "machine": machine(), "time": utc_now(), "command": command,
              "load": _load(), "envs": []}
    envs = args.envs or [256]
    threads = args.threads if args.threads != [0] else [1]  # the rays' default: one thread
    if threads != [1]:
        result["benchmark"] += " --threads " + " ".join(map(str, threads))
    with bar(len(envs) * args.repeats * (1 + len(args.landscapes) * len(threads))) as b:
        for n in envs:
            r = landscapes(n, args.seconds, args.repeats, args.landscapes, overrides=parse_overrides(args.set),
                           progress=b.update, threads=threads, preset=args.preset)
            result["envs"].append(r)
            b.write(f"n_envs={n:5d}: " + "; ".join(f"{w['world']} {w['env_steps_per_s']:10,.0f} env-steps/s "
                                                   f"({w['ratio_to_flat']:.2f} of flat)" for w in r["worlds"]))
    result["load_after"] = _load()
    return write_result(args.out or files.fresh_folder("bench") / "terrain.json", result)


def _dynamic(args, command: str) -> dict:
    """--fidelity dynamic: MuJoCo quadrotors against raw mj_step (several --threads: thread counts)."""
    bar = functools.partial(_bar, args)
    out = args.out or files.fresh_folder("bench") / "dynamic.json"
    result = {"benchmark": "wildsim.tools.bench --fidelity dynamic",
              "task": "paper-single, CRW, uniform random actions, rays and auto-resets included",
              "machine": machine(), "time": utc_now(), "command": command, "envs": []}
    if len(args.threads) > 1:
        result["benchmark"] += " --threads " + " ".join(map(str, args.threads))
        result["thread_counts"] = []
        envs = args.envs or [256]
        with bar(len(envs) * args.repeats * len(args.threads)) as b:
            for n in envs:
                r = dynamic_threads(n, args.seconds, args.repeats, args.threads,
                                    overrides=parse_overrides(args.set), progress=b.update)
                result["thread_counts"].append(r)
                b.write(f"n_envs={n:4d}: " + "; ".join(f"{t['n_threads']} threads ({t['threads_used']} used) "
                                                     f"{t['env_steps_per_s']:9,.0f} env-steps/s"
                                                     for t in r["threads"]))
        return write_result(out, result)
    envs = args.envs or [1, 64, 256]
    with bar(len(envs) * args.repeats * 2) as b:
        for n in envs:
            r = dynamic(n, args.seconds, args.repeats, args.threads[0], overrides=parse_overrides(args.set),
                        progress=b.update)
            r["overrides"] = args.set
            result["envs"].append(r)
            b.write(f"n_envs={n:4d}: {r['env_steps_per_s']:9,.0f} env-steps/s; raw mj_step "
                    f"{r['raw_mj_steps_per_s']:9,.0f}/s / {r['physics_steps_per_env_step']} = limit "
                    f"{r['physical_limit_env_steps_per_s']:9,.0f}; fraction {r['fraction_of_physical_limit']:.2f}; "
                    f"{r['physics_failures']} physics failures")
    return write_result(out, result)


def _kinematic(args, command: str) -> dict:
    """The kinematic fidelity with and without rays, and the bare ray rate."""
    bar = functools.partial(_bar, args)
    result = {
        "benchmark": "wildsim.tools.bench", "fidelity": args.fidelity,
        "task": "paper-single, CRW, uniform random actions, auto-resets included",
        "machine": machine(),
        "time": utc_now(),
        "command": command,
        "envs": [],
    }
    envs = args.envs or [1, 64, 256, 1024]
    with bar(len(envs) * (2 * args.repeats + 1)) as b:
        for n in envs:
            r = steps_per_second(n, args.seconds, args.repeats, progress=b.update)
            r["bare_rays_per_s"] = ray_rate(n, args.seconds)["rays_per_s"]
            b.update()
            result["envs"].append(r)
            b.write(f"n_envs={n:5d}: {r['with_rays']['env_steps_per_s']:10,.0f} env-steps/s with rays, "
                    f"{r['without_rays']['env_steps_per_s']:10,.0f} without (ratio {r['ratio_with_to_without']:.2f}); "
                    f"bare rays {r['bare_rays_per_s']:11,.0f}/s")
    return write_result(args.out or files.fresh_folder("bench") / "kinematic.json", result)


def main(argv: list[str] | None = None) -> dict:
    ap = _parser()
    args = ap.parse_args(argv)
    command = cli.command_line("wildsim.tools.bench", argv)
    if args.soak:
        return _soak(ap, args, command)
    if args.pixels is not None:
        return _pixels(args, command)
    if args.engines:
        return _engines(ap, args, command)
    if args.landscapes:
        return _landscapes(ap, args, command)
    if args.fidelity == "dynamic":
        return _dynamic(args, command)
    return _kinematic(args, command)

if __name__ == "__main__":
    cli.run(main)
