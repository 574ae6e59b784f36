"""Compare the kinematic and dynamic fidelities on the same work.

    python -m eval.fidelity --policy baseline --episodes 50
    python -m eval.fidelity --policy runs/<run> --episodes 50 --set wind.kind=constant --out results/fidelity-wind
    python -m eval.fidelity --ablate baseline-paper baseline --episodes 50 --out results/fidelity-transfer

Runs the same episode seeds (42.. as ``eval.evaluate``) with the same policy in both fidelities, every episode to
its end (one env per episode, no auto-reset), and reports side by side:

* the paper's metrics per fidelity, and the paired difference of total reward (Wilcoxon signed-rank p);
* velocity tracking: |ground velocity - commanded velocity| over every drone-step (RMS, 95th percentile); the
  command is the action's, after the controller's saturation in dynamic fidelity; the kinematic drone is off by
  the wind only;
* time to reach a commanded speed: from hover, a horizontal forward command of 5, 10, 15 and 20 m/s; the first
  time the ground speed is within 10 % of it (and the overshoot);
* how far the drone trajectories drift apart over time: |p_dynamic(t) - p_kinematic(t)| on the same seed, median
  and 90th percentile over the episodes still running in both;
* camera attitude error: the angle between the camera's view direction (MuJoCo's camera frame) and the commanded
  one (reference yaw at the nominal 35 deg pitch); zero by construction in kinematic fidelity;
* saturation and physics failures; throughput of each fidelity (env-steps/s of these rollouts, every env stepped
  until the last episode ends, policy included).

``--ablate``: where the gap comes from instead (``ablate``): the total reward of each policy in kinematic
fidelity, in dynamic fidelity, and in dynamic fidelity with each cause of the gap removed in turn by a real config
option (``ABLATIONS``: commands within the airframe's envelope, a faster response, a pitch-stabilised camera, no
altitude bounds, no wind) and with all removed, in calm air and in Dryden wind; ``ablation.md`` and
``ablation.json``.

Writes ``table.md``, ``fidelity.json``, ``episodes.parquet`` and plots ``trajectories.png`` (overlay of the first
episodes), ``tracking_error.png`` (histogram) and ``divergence.png`` to ``--out`` (default a fresh
``outputs/fidelity/<time>``).
"""

from __future__ import annotations

import json
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd

from wildsim.config import FIDELITIES, ConfigError, EnvConfig, parse_overrides, resolve
from wildsim.core import files
from wildsim.core.geometry import camera_axes
from wildsim.core.machine import machine
from wildsim.eval.evaluate import LABELS, add_policy_flags, command_note, load_policy, paired_test, trained_env
from wildsim.sim import evaluation
from wildsim.sim.rollout import Step, first_episodes, unroll
from wildsim.sim.simulator import Simulator
from wildsim.tools import cli

STEP_SPEEDS = (5.0, 10.0, 15.0, 20.0)  # m/s, step-response probe
DIVERGENCE_TIMES = (1.0, 5.0, 10.0, 30.0, 60.0, 120.0, 200.0)  # s


class Traces:
    """Recorder for ``wildsim.sim.rollout``: per-step traces of every drone of ``sim`` while its env's first episode
    runs (NaN after), and the saturation and failure counts over those drone-steps.

    ``trace``: ``pos``, ``vel`` (ground velocity), ``cmd`` (commanded velocity), ``view`` (camera view direction),
    ``ref`` (commanded view direction) (T, E, D, 3) world frame, m and m/s; ``animal`` (T, E, 2) the first
    animal's position, m. ``alive`` (T, E): the env's first episode was running at that step.
    """

    def __init__(self, sim: Simulator, t_max: int):
        e, d = sim.n_envs, sim.n_drones
        self.sim = sim
        self.trace = {k: np.full((t_max, e, d, 3), np.nan) for k in ("pos", "vel", "cmd", "view", "ref")}
        self.trace["animal"] = np.full((t_max, e, 2), np.nan)
        self.alive = np.zeros((t_max, e), bool)
        self.running = np.ones(e, bool)
        self.steps = 0  # every env is stepped until the last episode ends (no auto-reset)
        self.counts = {"env_steps": 0, "command_saturated": 0, "thrust_saturated": 0, "physics_failures": 0}

    def __call__(self, step: Step) -> None:
        sim, trace, t, info, running = self.sim, self.trace, step.t, step.info, self.running
        self.alive[t] = running
        trace["pos"][t] = sim.drones.pos
        trace["vel"][t] = sim.drones.vel
        trace["cmd"][t] = info["velocity_command"]
        trace["view"][t] = sim.camera_frames[..., 0, :]
        trace["ref"][t] = camera_axes(sim.flight.yaw_reference(sim.drones), sim.pitch)[..., 0, :]
        trace["animal"][t] = sim.animals.pos[:, 0, :2]
        c = self.counts
        c["env_steps"] += int(running.sum())
        c["command_saturated"] += int(info["command_saturated"][running].sum())
        c["thrust_saturated"] += int(info["thrust_saturated"][running].sum())
        c["physics_failures"] += int(info["physics_failure"][running].sum())
        self.running = running & ~step.done
        self.steps = t + 1

    def finish(self) -> dict[str, np.ndarray]:
        """The traces, NaN wherever the env's first episode was over."""
        for k in self.trace:
            self.trace[k][~self.alive] = np.nan
        return self.trace


def rollout(cfg: EnvConfig, policy, episodes: int, first_seed: int, progress=None) -> dict:
    """One episode per env (seeds first_seed..), each to its end; per-step traces of every drone. ``progress(n)``:
    called as episodes end (``wildsim.sim.rollout.first_episodes``)."""
    sim = Simulator(cfg, n_envs=episodes, seed=first_seed, autoreset=False)
    traces = Traces(sim, cfg.world.max_steps)
    t0 = time.perf_counter()
    records = first_episodes(sim, policy, [traces], max_steps=cfg.world.max_steps, progress=progress)
    wall = time.perf_counter() - t0
    stepped = traces.steps * episodes  # finished envs are stepped too: the throughput counts them
    return {"episodes": pd.DataFrame(evaluation.episode_rows(records, first_seed)), "trace": traces.finish(),
            "alive": traces.alive, "env_steps_per_s": stepped / wall, "drone_steps": traces.counts["env_steps"]
            * cfg.n_drones, **traces.counts}


def step_response(cfg: EnvConfig, speeds=STEP_SPEEDS, seconds: float = 8.0, seed: int = 0) -> list[dict]:
    """From hover, a horizontal forward command of each speed (one env each): time to within 10 % and overshoot."""
    cfg = resolve(cfg, **{"reward.lost_grace": 100_000})
    sim = Simulator(cfg, n_envs=len(speeds), seed=seed, autoreset=False)
    drone = cfg.drones[0]
    pitch = sim.pitch
    act = np.zeros((len(speeds), cfg.n_drones, 5))
    act[..., 0], act[..., 2] = np.cos(pitch), np.sin(pitch)  # camera-frame direction of horizontal forward
    v = np.minimum(np.asarray(speeds), drone.v_max)
    act[..., 3] = (2.0 * (v - drone.v_min) / (drone.v_max - drone.v_min) - 1.0)[:, None]
    out = []
    speed = np.zeros((int(seconds / cfg.world.dt), len(speeds)))  # (T, speeds) ground speed, m/s

    def record(step: Step) -> None:
        speed[step.t] = np.linalg.norm(sim.drones.vel[:, 0, :2], axis=-1)

    unroll(sim, lambda _: act, [record], max_steps=speed.shape[0])
    for j, target in enumerate(v):
        near = np.abs(speed[:, j] - target) <= 0.1 * target
        reach = (int(np.argmax(near)) + 1) * cfg.world.dt if near.any() else None
        out.append({"speed": float(target), "time_to_within_10pct_s": reach,
                    "overshoot_pct": float(max(0.0, speed[:, j].max() - target) / target * 100.0),
                    "final_speed": float(speed[-1, j])})
    return out


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = np.einsum("...i,...i->...", a, b) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _stats(x: np.ndarray) -> dict:
    x = x[np.isfinite(x)]
    return {"rms": float(np.sqrt(np.mean(x**2))) if x.size else float("nan"),
            "p95": float(np.percentile(x, 95)) if x.size else float("nan"),
            "mean": float(np.mean(x)) if x.size else float("nan"), "n": int(x.size)}


def analyse(runs: dict[str, dict], dt: float) -> dict:
    """Tracking error, camera error and trajectory divergence from the two rollouts."""
    out: dict = {}
    for f, r in runs.items():
        tr = r["trace"]
        out[f] = {"velocity_error": _stats(np.linalg.norm(tr["vel"] - tr["cmd"], axis=-1)),
                  "camera_error_deg": _stats(_angle_deg(tr["view"], tr["ref"])),
                  "env_steps_per_s": r["env_steps_per_s"], "env_steps": r["env_steps"],
                  "command_saturated_fraction": r["command_saturated"] / max(r["drone_steps"], 1),
                  "thrust_saturated_fraction": r["thrust_saturated"] / max(r["drone_steps"], 1),
                  "physics_failures": r["physics_failures"]}
    both = runs["kinematic"]["alive"] & runs["dynamic"]["alive"]
    gap = np.linalg.norm(runs["dynamic"]["trace"]["pos"] - runs["kinematic"]["trace"]["pos"], axis=-1).max(axis=-1)
    gap[~both] = np.nan  # (T, E) largest drone distance between the fidelities
    curve = []
    for t in DIVERGENCE_TIMES:
        k = int(round(t / dt)) - 1
        col = gap[k] if k < gap.shape[0] else np.array([])
        col = col[np.isfinite(col)]
        curve.append({"t_s": t, "episodes": int(col.size),
                      "median_m": float(np.median(col)) if col.size else None,
                      "p90_m": float(np.percentile(col, 90)) if col.size else None})
    out["divergence"] = curve
    out["_gap"] = gap
    return out


def paired(df: pd.DataFrame, behaviour: str, metric: str = "total_reward") -> dict:
    """Paired difference dynamic - kinematic on the same seeds (``eval.evaluate.paired_test``)."""
    t = paired_test(df.assign(policy=df.fidelity, behaviour=behaviour), "kinematic", "dynamic", behaviour, metric)
    t["dynamic_better"] = t.pop("wins")
    return t


def table(df: pd.DataFrame, res: dict, steps: dict, header: str) -> str:
    f0, f1 = FIDELITIES
    lines = [header, "", "| | kinematic | dynamic |", "|---|---|---|"]
    for m in evaluation.METRICS:
        cells = []
        for f in FIDELITIES:
            x = df[df.fidelity == f][m]
            cells.append(f"{x.mean():.1f} ± {x.std(ddof=1):.1f}" if m == "length" else
                         f"{x.mean():.3f} ± {x.std(ddof=1):.3f}")
        lines.append(f"| {LABELS[m]} | " + " | ".join(cells) + " |")
    for f in (f0, f1):
        res[f]["reasons"] = df[df.fidelity == f].reason.value_counts().to_dict()
    lines.append("| Episode ends | " + " | ".join(", ".join(f"{k} {v}" for k, v in res[f]["reasons"].items())
                                                for f in FIDELITIES) + " |")
    v = {f: res[f]["velocity_error"] for f in FIDELITIES}
    c = {f: res[f]["camera_error_deg"] for f in FIDELITIES}
    lines += [
        f"| Velocity tracking error, RMS (m/s) | {v[f0]['rms']:.3f} | {v[f1]['rms']:.3f} |",
        f"| Velocity tracking error, 95th pct (m/s) | {v[f0]['p95']:.3f} | {v[f1]['p95']:.3f} |",
        f"| Camera attitude error, RMS (deg) | {c[f0]['rms']:.2f} | {c[f1]['rms']:.2f} |",
        f"| Camera attitude error, 95th pct (deg) | {c[f0]['p95']:.2f} | {c[f1]['p95']:.2f} |",
        "| Commanded speed saturated (drone-steps) | "
        + " | ".join(f"{100 * res[f]['command_saturated_fraction']:.1f} %" for f in FIDELITIES) + " |",
        "| Rotor thrust saturated (drone-steps) | "
        + " | ".join(f"{100 * res[f]['thrust_saturated_fraction']:.1f} %" for f in FIDELITIES) + " |",
        "| Physics failures | " + " | ".join(str(res[f]["physics_failures"]) for f in FIDELITIES) + " |",
        "| Throughput (env-steps/s, policy included) | "
        + " | ".join(f"{res[f]['env_steps_per_s']:,.0f}" for f in FIDELITIES) + " |",
    ]
    t = res["paired_total_reward"]
    lines += ["", f"Paired difference of total reward, dynamic - kinematic: {t['mean_diff']:+.3f} "
                  f"(Wilcoxon p = {t['p_wilcoxon']:.2g}; dynamic higher in {t['dynamic_better']} of {t['n']}).", "",
              "Time to reach a commanded speed (horizontal forward step from hover; first time within 10 %):", "",
              "| Command (m/s) | " + " | ".join(f"{s['speed']:.0f}" for s in steps["kinematic"]) + " |",
              "|---|" + "---|" * len(steps["kinematic"])]
    for f in FIDELITIES:
        lines.append(f"| {f} (s; overshoot) | " + " | ".join(
            ("never" if s["time_to_within_10pct_s"] is None else f"{s['time_to_within_10pct_s']:.1f}")
            + f"; {s['overshoot_pct']:.0f} %" for s in steps[f]) + " |")
    lines += ["", "Drone trajectories drifting apart on the same seed (largest drone distance between the fidelities, "
                  "over the episodes still running in both):", "",
              "| t (s) | " + " | ".join(f"{d['t_s']:g}" for d in res["divergence"]) + " |",
              "|---|" + "---|" * len(res["divergence"]),
              "| median (m) | " + " | ".join("-" if d["median_m"] is None else f"{d['median_m']:.1f}"
                                           for d in res["divergence"]) + " |",
              "| 90th pct (m) | " + " | ".join("-" if d["p90_m"] is None else f"{d['p90_m']:.1f}"
                                             for d in res["divergence"]) + " |",
              "| episodes | " + " | ".join(str(d["episodes"]) for d in res["divergence"]) + " |"]
    return "\n".join(lines)


def setting(policy: str, preset: str, behaviour: str, episodes: int, first_seed: int, overrides: dict) -> str:
    """What a comparison ran, for the plots' titles: policy, preset, movement model, episodes and seeds, overrides."""
    text = (f"{policy} on {preset}, {behaviour.upper()}, {episodes} episodes (seeds {first_seed}.."
            f"{first_seed + episodes - 1})")
    if overrides:
        text += "; " + " ".join(f"{k}={v}" for k, v in sorted(overrides.items()))
    return text


def plots(runs: dict, res: dict, out: Path, dt: float, n_show: int = 4, title: str = "",
          first_seed: int = evaluation.PAPER_SEED) -> list[Path]:
    """``trajectories.png``, ``tracking_error.png`` and ``divergence.png`` in ``out``; ``title``: the setting
    (:func:`setting`), the second line of every figure's title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    narrow = "\n".join(textwrap.wrap(title, 75))  # the setting, on as many lines as the narrow figures need
    paths = []
    n_show = min(n_show, runs["kinematic"]["trace"]["pos"].shape[1])
    fig, axes = plt.subplots(1, n_show, figsize=(4.2 * n_show, 4.2), squeeze=False)
    for i, ax in enumerate(axes[0]):
        for f, style in (("kinematic", "-"), ("dynamic", "--")):
            tr = runs[f]["trace"]
            ax.plot(tr["pos"][:, i, 0, 0], tr["pos"][:, i, 0, 1], style, lw=1.2, label=f"drone ({f})")
            ax.plot(tr["animal"][:, i, 0], tr["animal"][:, i, 1], style, lw=0.8, color="0.5",
                    label=f"animal ({f})")
        ax.set_title(f"episode {i} (seed {first_seed + i})")
        ax.set_aspect("equal", "datalim")
        ax.set_xlabel("x (m)")
    axes[0][0].set_ylabel("y (m)")
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"Drone and animal paths, the same seed in both fidelities: kinematic (solid), dynamic (dashed)\n"
                 f"{title}", fontsize=10)
    fig.tight_layout()
    paths.append(out / "trajectories.png")
    with files.replacing(paths[-1]) as tmp:
        fig.savefig(tmp, dpi=110, format="png", metadata={"Title": f"Drone and animal paths: {title}"})
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for f in FIDELITIES:
        tr = runs[f]["trace"]
        err = np.linalg.norm(tr["vel"] - tr["cmd"], axis=-1).ravel()
        err = err[np.isfinite(err)]
        ax.hist(err, bins=np.linspace(0, max(1.0, np.percentile(err, 99.5)), 80), histtype="step", density=True,
                label=f"{f} (RMS {res[f]['velocity_error']['rms']:.2f} m/s)")
    ax.set_yscale("log")
    ax.set_xlabel("|ground velocity - commanded velocity| (m/s)")
    ax.set_ylabel("probability density over drone-steps (per m/s)")
    ax.legend()
    ax.set_title(f"Velocity tracking error over all drone-steps\n{narrow}", fontsize=9)
    fig.tight_layout()
    paths.append(out / "tracking_error.png")
    with files.replacing(paths[-1]) as tmp:
        fig.savefig(tmp, dpi=110, format="png", metadata={"Title": f"Velocity tracking error: {title}"})
    plt.close(fig)

    gap = res["_gap"]
    t = (np.arange(gap.shape[0]) + 1) * dt
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            med, lo, hi = (np.nanpercentile(gap, q, axis=1) for q in (50, 10, 90))
    n = np.isfinite(gap).sum(axis=1)  # episodes still running in both fidelities at each step
    fig, ax = plt.subplots(figsize=(7.0, 4.3))
    ax.plot(t, med, label="median over the episodes running")
    ax.fill_between(t, lo, hi, alpha=0.3, label="10th-90th percentile")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("drone distance, dynamic vs kinematic (m)")
    ax.set_title(f"Trajectory divergence on the same seed\n{narrow}", fontsize=9)
    ax2 = ax.twinx()
    ax2.plot(t, n, color="0.35", lw=1.0, ls=":", label="n: episodes running in both")
    ax2.set_ylabel("n, episodes still running in both")
    ax2.set_ylim(0, max(int(n.max()) if n.size else 1, 1) * 1.05)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="upper left")
    fig.tight_layout()
    paths.append(out / "divergence.png")
    with files.replacing(paths[-1]) as tmp:
        fig.savefig(tmp, dpi=110, format="png", metadata={"Title": f"Trajectory divergence: {title}"})
    plt.close(fig)
    return paths


def run(policy: str, preset: str, behaviour: str, episodes: int, first_seed: int, overrides: dict, out: Path,
        n_threads: int = 0, invocation: dict | None = None) -> dict:
    """Run and write the comparison (``invocation``, ``wildsim.tools.cli.invocation``: recorded in fidelity.json and
    table.md when given); returns the table, the results and the per-episode rows."""
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    runs, steps, frames = {}, {}, []
    bar = tqdm(total=len(FIDELITIES) * episodes, desc=f"fidelity {policy} {behaviour}", unit="ep", dynamic_ncols=True)
    for f in FIDELITIES:
        cfg = resolve(preset, behaviour=behaviour, fidelity=f, n_threads=n_threads, **overrides)
        pol = load_policy(policy, cfg)
        t0 = time.perf_counter()
        bar.set_postfix_str(f)
        runs[f] = rollout(cfg, pol, episodes, first_seed, progress=bar.update)
        steps[f] = step_response(cfg)
        df = runs[f]["episodes"]
        df.insert(0, "fidelity", f)
        frames.append(df)
        bar.write(f"{f:9s}: {episodes} episodes, {runs[f]['env_steps']:,} env-steps in "
                  f"{time.perf_counter() - t0:.1f} s")
    bar.close()
    df = pd.concat(frames, ignore_index=True)
    res = analyse(runs, resolve(preset).world.dt)
    res["paired_total_reward"] = paired(df, behaviour)
    header = (f"Fidelity comparison: {policy} on {preset}, {behaviour.upper()}, {episodes} episodes (seeds "
              f"{first_seed}..{first_seed + episodes - 1}), the same seeds in both fidelities; mean ± sample std"
              + (f"; overrides {overrides}" if overrides else ""))
    text = table(df, res, steps, header)
    pics = plots(runs, res, out, resolve(preset).world.dt,
                 title=setting(policy, preset, behaviour, episodes, first_seed, overrides), first_seed=first_seed)
    res.pop("_gap")  # the per-step distances, for the plot only
    with files.replacing(out / "episodes.parquet") as tmp:
        df.to_parquet(tmp, index=False)
    files.write_text(out / "table.md", text + "\n" + command_note(invocation))
    summary = {f: df[df.fidelity == f][list(evaluation.METRICS)].agg(["mean", "std"]).to_dict() for f in FIDELITIES}
    files.write_text(out / "fidelity.json", json.dumps(
        {"policy": policy, "preset": preset, "behaviour": behaviour, "episodes": episodes, "first_seed": first_seed,
         "overrides": overrides, "metrics": summary, "step_response": steps, **res}
        | ({} if invocation is None else {"invocation": invocation}) | {"machine": machine()}, indent=2,
        default=str) + "\n")
    print(text)
    print(f"\nwrote {out}/table.md, fidelity.json, episodes.parquet, " + ", ".join(p.name for p in pics))
    return {"table": text, "results": res, "episodes": df}


# Where the gap comes from (``--ablate``): each cause of the kinematic-to-dynamic gap, and the config options that
# remove it from the dynamic fidelity (real options of the flight config; "lag" can only be shortened: the
# airframe's thrust-to-weight ratio bounds its acceleration, so the row says by how much, from the step response).
ABLATIONS = (
    ("saturation", "commands within the envelope (dynamics.command_scaling=envelope)",
     {"dynamics.command_scaling": "envelope"}),
    ("lag", "faster response (dynamics.vel_kp=8, dynamics.tilt_max_deg=55)",
     {"dynamics.vel_kp": 8.0, "dynamics.tilt_max_deg": 55.0}),
    ("camera", "pitch-stabilised camera (dynamics.gimbal=two_axis)", {"dynamics.gimbal": "two_axis"}),
    ("altitude", "no altitude bounds (dynamics.floor_margin=0, dynamics.altitude_gain=10)",
     {"dynamics.floor_margin": 0.0, "dynamics.altitude_gain": 10.0}),
    ("wind", "no wind (wind.kind=none)", {"wind.kind": "none"}),
)
ABLATION_WINDS = (("calm", "the paper's setting (no wind)", {}),
                  ("dryden", "Dryden wind, 5 m/s mean", {"wind.kind": "dryden", "wind.speed": 5.0}))


def _summary(r: dict) -> dict:
    """One rollout's row of the ablation table: reward and episode metrics, how episodes ended, tracking."""
    df, tr = r["episodes"], r["trace"]
    return {"total_reward": {"mean": float(df.total_reward.mean()), "std": float(df.total_reward.std(ddof=1))},
            "track_fraction": float(df.track_fraction.mean()), "length": float(df.length.mean()),
            "reasons": {str(k): int(v) for k, v in df.reason.value_counts().items()},
            "velocity_error_rms": _stats(np.linalg.norm(tr["vel"] - tr["cmd"], axis=-1))["rms"],
            "camera_error_deg_rms": _stats(_angle_deg(tr["view"], tr["ref"]))["rms"],
            "command_saturated_fraction": r["command_saturated"] / max(r["drone_steps"], 1),
            "thrust_saturated_fraction": r["thrust_saturated"] / max(r["drone_steps"], 1),
            "physics_failures": r["physics_failures"]}


def ablate(policies: list[str], preset: str, behaviour: str, episodes: int, first_seed: int, overrides: dict,
           out: Path, n_threads: int = 0, invocation: dict | None = None, rows: tuple = ABLATIONS,
           winds: tuple = ABLATION_WINDS) -> dict:
    """The ablation table: for each policy and wind setting, its total reward in kinematic fidelity, in dynamic
    fidelity, with each cause of ``rows`` removed alone, and with all removed, on the same episode seeds; the paired
    difference of each dynamic row to the kinematic one (Wilcoxon). Writes ``ablation.md`` and ``ablation.json``."""
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    plan = []  # (policy, wind, row key, fidelity, overrides)
    for pol in policies:
        for wkey, _, wind in winds:
            plan.append((pol, wkey, "kinematic", "kinematic", wind))
            plan.append((pol, wkey, "dynamic", "dynamic", wind))
            for key, _, extra in rows:
                if all(wind.get(k, getattr_path(resolve(preset, **overrides), k)) == v for k, v in extra.items()):
                    continue  # nothing to remove in this setting (no wind to take away): the dynamic row is it
                plan.append((pol, wkey, key, "dynamic", wind | extra))
            plan.append((pol, wkey, "all", "dynamic", wind | {k: v for _, _, x in rows for k, v in x.items()}))
    bar = tqdm(total=len(plan) * episodes, desc=f"ablation {behaviour}", unit="ep", dynamic_ncols=True)
    res: dict = {}
    frames = {}
    for pol, wkey, key, f, extra in plan:
        cfg = resolve(preset, behaviour=behaviour, fidelity=f, n_threads=n_threads, **(overrides | extra))
        bar.set_postfix_str(f"{pol} {wkey} {key}")
        r = rollout(cfg, load_policy(pol, cfg), episodes, first_seed, progress=bar.update)
        row = _summary(r) | {"overrides": extra}
        if key in ("dynamic", "all") or f == "kinematic":
            row["step_response"] = step_response(cfg) if f == "dynamic" else None
        frames[pol, wkey, key] = r["episodes"].assign(policy=key, behaviour=behaviour)
        if f == "dynamic":
            both = pd.concat([frames[pol, wkey, "kinematic"], frames[pol, wkey, key]])
            row["paired_vs_kinematic"] = paired_test(both, "kinematic", key, behaviour)
        res.setdefault(pol, {}).setdefault(wkey, {})[key] = row
    bar.close()
    labels = {"kinematic": "kinematic fidelity", "dynamic": "dynamic fidelity, nothing removed",
              **{k: f"dynamic, {label}" for k, label, _ in rows}, "all": "dynamic, all of the above removed"}
    lines = [f"Where the kinematic-to-dynamic gap comes from: {', '.join(policies)} on {preset}, "
             f"{behaviour.upper()}, {episodes} episodes (seeds {first_seed}..{first_seed + episodes - 1}), the same "
             f"seeds in every row; total reward mean ± sample std; the paired difference to the kinematic row of the "
             f"same policy and wind (Wilcoxon p)" + (f"; overrides {overrides}" if overrides else ""), ""]
    for pol in policies:
        for wkey, wlabel, _ in winds:
            lines += [f"**{pol}, {wlabel}**", "", "| setting | total reward | vs kinematic (p) | track fraction | "
                      "episodes lost | camera error RMS (deg) | command saturated |", "|---|---|---|---|---|---|---|"]
            for key, row in res[pol][wkey].items():
                t = row.get("paired_vs_kinematic")
                vs = "" if t is None else f"{t['mean_diff']:+.3f} ({t['p_wilcoxon']:.1g})"
                lines.append(f"| {labels[key]} | {row['total_reward']['mean']:.3f} ± {row['total_reward']['std']:.3f} "
                             f"| {vs} | {row['track_fraction']:.2f} | {row['reasons'].get('lost', 0)} of {episodes} "
                             f"| {row['camera_error_deg_rms']:.1f} | {100 * row['command_saturated_fraction']:.0f} % |")
            skipped = [labels[k] for k, _, _ in rows if k not in res[pol][wkey]]
            if skipped:
                lines.append(f"\n(not run: {'; '.join(skipped)}: nothing to remove in this setting)")
            lines.append("")
    text = "\n".join(lines)
    files.write_text(out / "ablation.md", text + command_note(invocation))
    files.write_text(out / "ablation.json", json.dumps(
        {"policies": policies, "preset": preset, "behaviour": behaviour, "episodes": episodes,
         "first_seed": first_seed, "overrides": overrides, "rows": {k: label for k, label, _ in rows},
         "winds": {k: {"label": label, "overrides": w} for k, label, w in winds}, "results": res}
        | ({} if invocation is None else {"invocation": invocation}) | {"machine": machine()}, indent=2,
        default=str) + "\n")
    print(text)
    print(f"\nwrote {out}/ablation.md, ablation.json")
    return res


def getattr_path(obj, dotted: str):
    """The config value at a dotted path (``wind.kind``)."""
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def main(argv: list[str] | None = None) -> dict:
    ap = cli.parser("wildsim.eval.fidelity", __doc__)
    add_policy_flags(ap)
    cli.add_behaviour(ap)
    cli.add_episodes(ap, 50, "episodes per fidelity (the same seeds in both)")
    cli.add_seed(ap, evaluation.PAPER_SEED, "the first episode's seed: episode i has seed --seed + i (paper: 42)")
    cli.add_alias(ap, "--first-seed", "--seed")
    cli.add_threads(ap, 0)
    cli.add_out(ap, "output folder (default outputs/fidelity/<time>)")
    ap.add_argument("--ablate", nargs="*", default=None, metavar="POLICY",
                    help="instead of the comparison, the ablation table (ablation.md, ablation.json): --policy, or "
                         "the policies given here, in kinematic and dynamic fidelity, with each cause of the gap "
                         "removed in turn (ABLATIONS), without wind and in Dryden wind of 5 m/s")
    args = ap.parse_args(argv)
    invocation = cli.invocation("wildsim.eval.fidelity", argv, args.set)
    cli.threads(args.threads)
    try:
        overrides = parse_overrides(args.set)
        if "fidelity" in overrides:
            raise cli.UserError("--set fidelity=...: the tool runs both fidelities")
        preset, overrides = trained_env([args.policy], args.preset, overrides)
        overrides.pop("fidelity", None)  # a run trained in either fidelity is compared in both
        overrides.pop("n_threads", None)  # --threads decides
        if args.ablate is not None:
            return ablate(args.ablate or [args.policy], preset, args.behaviour, args.episodes, args.seed, overrides,
                          args.out or files.fresh_folder("fidelity"), args.threads, invocation)
        return run(args.policy, preset, args.behaviour, args.episodes, args.seed, overrides,
                   args.out or files.fresh_folder("fidelity"), args.threads, invocation)
    except ConfigError as e:
        raise cli.UserError(f"config error: {e}") from e


if __name__ == "__main__":
    cli.run(main)
