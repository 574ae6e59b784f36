"""The paper's figures, each ``kind(params, inputs) -> (PNG bytes, table)``: the table (a dict of columns) is the
data behind the figure, saved beside it as parquet by ``eval.paper.cells.figure``.

* ``training_curves``: held-out evaluation reward against env steps, mean and min-max band over seeds, per learner
  and movement model;
* ``pareto``: monitoring (distance) reward against disturbance penalty over a sweep of ``reward.alpha``, the
  Pareto-optimal points and a fitted frontier ``y = c (1 - exp(-k x))``;
* ``resource_map``: one episode's encounter-probability map with its points of interest;
* ``sac_vs_gps``: SAC trained on a dataset's fitted prior against SAC trained on its train-split GPS tracks, on the
  same test-split episodes: split violins of total reward, monitoring (distance) reward and disturbance penalty;
* ``disturbance_field``: the static disturbance of a hovering drone beside a standing animal: the distance gate,
  the vertical-angle term and the disturbance over (horizontal distance, height).
"""

from __future__ import annotations

import io
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

LEARNER_COLOURS = {"baseline": "0.4", "ppo": "tab:blue", "sac": "tab:orange", "dqn": "tab:green",
                   "mappo": "tab:purple"}


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def training_curves(params: dict, inputs: dict) -> tuple[bytes, dict]:
    """``params["runs"]``: [cell name, learner, behaviour, seed] of each training cell among the inputs."""
    rows, presets = [], set()
    for name, algo, behaviour, seed in params["runs"]:
        curve = pd.read_csv(io.BytesIO(inputs[name]["files"]["eval.csv"]))
        config = inputs[name]["files"].get("config.json")
        if config:
            presets.add(json.loads(config).get("args", {}).get("preset", "?"))
        for step, reward in zip(curve["step"], curve["total_reward"], strict=True):
            rows.append({"learner": algo, "behaviour": behaviour, "seed": seed, "step": int(step),
                         "total_reward": float(reward)})
    df = pd.DataFrame(rows)
    behaviours = list(dict.fromkeys(b for _, _, b, _ in params["runs"]))
    fig, axes = plt.subplots(1, len(behaviours), figsize=(4.2 * len(behaviours), 3.4), squeeze=False, sharey=True)
    for ax, b in zip(axes[0], behaviours, strict=True):
        for algo, part in df[df.behaviour == b].groupby("learner", sort=False):
            stats = part.groupby("step")["total_reward"].agg(["mean", "min", "max", "count"])
            colour = LEARNER_COLOURS.get(algo)
            ax.plot(stats.index, stats["mean"], color=colour, label=f"{algo.upper()} (n={int(stats['count'].max())})")
            ax.fill_between(stats.index, stats["min"], stats["max"], color=colour, alpha=0.2, linewidth=0)
        n_seeds = df[df.behaviour == b].seed.nunique()
        where = f" on {', '.join(sorted(presets))}" if presets else ""
        ax.set_title(f"{b.upper()}{where}: held-out evaluation\nduring training ({n_seeds} seeds)", fontsize=10)
        ax.set_xlabel("environment steps")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("total reward per episode (mean over seeds; band: min-max)")
    axes[0][-1].legend(fontsize=8)
    return _png(fig), df.to_dict("list")


def pareto_front(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Which points are Pareto-optimal for (low disturbance ``x``, high monitoring ``y``): no other point has
    ``x' <= x`` and ``y' >= y`` with one of them strict."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    better = (x[None, :] <= x[:, None]) & (y[None, :] >= y[:, None]) & ((x[None, :] < x[:, None])
                                                                       | (y[None, :] > y[:, None]))
    return ~better.any(axis=1)


def fit_frontier(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(c, k) of ``y = c (1 - exp(-k x))`` fitted to points (x, y) by least squares; NaN when it cannot be."""
    from scipy.optimize import curve_fit

    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 2:
        return float("nan"), float("nan")
    try:
        (c, k), _ = curve_fit(lambda t, c, k: c * (1.0 - np.exp(-k * t)), x, y, p0=(max(y.max(), 1e-3), 5.0),
                              bounds=([0.0, 0.0], [10.0, 1e3]), maxfev=20000)
    except (RuntimeError, ValueError):
        return float("nan"), float("nan")
    return float(c), float(k)


def pareto(params: dict, inputs: dict) -> tuple[bytes, dict]:
    """``params["points"]``: [evaluation cell name, policy label, alpha] of each point."""
    means = {name: inputs[name]["data"]["mean"] for name, _, _ in params["points"]}
    rows = [{"policy": label, "alpha": alpha, "disturbance_penalty": means[name]["disturbance_penalty"],
             "distance_reward": means[name]["distance_reward"], "total_reward": means[name]["total_reward"]}
            for name, label, alpha in params["points"]]
    df = pd.DataFrame(rows)
    df["pareto_optimal"] = pareto_front(df.disturbance_penalty, df.distance_reward)
    front = df[df.pareto_optimal].sort_values("disturbance_penalty")
    c, k = fit_frontier(front.disturbance_penalty, front.distance_reward)
    df["frontier_c"], df["frontier_k"] = c, k
    fig, ax = plt.subplots(figsize=(5.6, 4.2))
    for label, part in df.groupby("policy", sort=False):
        sc = ax.scatter(part.disturbance_penalty, part.distance_reward, c=part.alpha, cmap="viridis", vmin=0, vmax=1,
                        marker="o" if label != "baseline" else "s", edgecolor=LEARNER_COLOURS.get(label, "k"),
                        label=label.upper(), s=45)
    if np.isfinite(c):
        xs = np.linspace(0.0, df.disturbance_penalty.max() * 1.05, 200)
        ax.plot(xs, c * (1.0 - np.exp(-k * xs)), "k--", lw=1, label=f"frontier {c:.2f}(1-exp(-{k:.1f}x))")
    ax.set_xlabel("disturbance penalty (mean D per step)")
    ax.set_ylabel("monitoring reward (mean 1 - d/range while visible)")
    ax.set_title(f"Pareto frontier over reward.alpha (n={len(df)} policies,\neach the mean over its evaluation "
                 "episodes)", fontsize=10)
    fig.colorbar(sc, ax=ax, label="reward.alpha")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _png(fig), df.to_dict("list")


def resource_map(params: dict, inputs: dict) -> tuple[bytes, dict]:
    """``params``: ``seed`` (the map's) and the preset's ``half_width`` (m) and resource settings."""
    from wildsim import resources

    r = params["resources"]
    tables = resources.simplex_tables([params["seed"]])
    kw = dict(wavelength=r["wavelength"], octave2_weight=r["octave2_weight"], scale=r["scale"], offset=r["offset"])
    p, _ = resources.probability_grid(tables, params["half_width"], r["poi_grid"], **kw)
    pois, values, count = resources.extract_pois(tables, params["half_width"], r["poi_grid"], r["poi_filter"],
                                                 r["poi_min_p"], **kw)
    n = int(count[0])
    hw = params["half_width"]
    fig, ax = plt.subplots(figsize=(5.4, 4.6))
    im = ax.imshow(p[0], origin="lower", extent=(-hw, hw, -hw, hw), cmap="YlGn")
    ax.scatter(pois[0, :n, 0], pois[0, :n, 1], marker="x", color="tab:red", s=30, label=f"points of interest ({n})")
    fig.colorbar(im, ax=ax, label="encounter probability per step")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"Resource map, seed {params['seed']} (wavelength {r['wavelength']:g} m)", fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    return _png(fig), {"x": pois[0, :n, 0].tolist(), "y": pois[0, :n, 1].tolist(), "p": values[0, :n].tolist()}


def disturbance_field(params: dict, inputs: dict) -> tuple[bytes, dict]:
    """``params``: the preset's ``disturbance`` settings; a hovering drone beside a standing animal."""
    from wildsim import disturbance
    from wildsim.config import DisturbanceConfig

    cfg = DisturbanceConfig(**params["disturbance"])
    rho, z = np.meshgrid(np.linspace(0.0, 250.0, 126), np.linspace(0.0, 150.0, 76))
    rel = np.stack([rho, np.zeros_like(rho), z], axis=-1)
    gate = np.exp(-(rho / cfg.s_xy + z / cfg.s_z))
    # hovering (no heading term), beside the animal (no axis term): the angle-shaped distance gain
    delta = disturbance.pairwise(rel, np.zeros_like(rel), np.broadcast_to([0.0, 1.0, 0.0], rel.shape), cfg)
    elevation = np.linspace(-90.0, 90.0, 361)
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.8), layout="constrained")
    for ax, field, title in ((axes[0], gate, "distance gate exp(-(rho/S_xy + z/S_z))"),
                             (axes[2], delta, "disturbance of a hovering drone, beside the animal")):
        im = ax.contourf(rho, z, field, levels=np.linspace(0.0, 1.0, 21), cmap="magma_r")
        ax.set_xlabel("horizontal distance rho (m)")
        ax.set_ylabel("height above the animal z (m)")
        ax.set_title(f"{title}\n(S_xy {cfg.s_xy:g} m, S_z {cfg.s_z:g} m)", fontsize=10)
        fig.colorbar(im, ax=ax, label="gate (0-1)" if field is gate else "disturbance delta (0-1)")
    axes[1].plot(elevation, disturbance.g_angle(elevation, cfg), color="tab:red")
    axes[1].set_xlabel("elevation of the drone seen from the animal (deg)")
    axes[1].set_ylabel("vertical-angle term g_angle")
    axes[1].set_title(f"vertical-angle gain (low {cfg.angle_low_deg:g} deg, high {cfg.angle_high_deg:g} deg)",
                      fontsize=10)
    axes[1].grid(alpha=0.3)
    table = {"rho_m": rho.ravel().tolist(), "z_m": z.ravel().tolist(), "gate": gate.ravel().tolist(),
             "delta": delta.ravel().tolist()}
    return _png(fig), table


SAC_VS_GPS_METRICS = {"total_reward": "total reward", "distance_reward": "monitoring (distance) reward",
                      "disturbance_penalty": "disturbance penalty"}


def sac_vs_gps(params: dict, inputs: dict) -> tuple[bytes, dict]:
    """``params``: ``dataset``, ``budget`` and the evaluation cells of SAC on the fitted prior (``fitted``) and on
    the GPS tracks (``gps``), one per seed, all on the same episodes; each side pools its seeds' episodes."""
    frames = []
    for kind in ("fitted", "gps"):
        for run, name in enumerate(params[kind]):
            df = pd.read_parquet(io.BytesIO(inputs[name]["files"]["episodes.parquet"]))
            frames.append(df[["seed", *SAC_VS_GPS_METRICS]].assign(trained_on=kind, run=run))
    df = pd.concat(frames, ignore_index=True)
    sides = {"fitted": ("SAC on the fitted prior", "tab:orange"), "gps": ("SAC on GPS tracks (train split)",
                                                                           "tab:cyan")}
    fig, axes = plt.subplots(1, len(SAC_VS_GPS_METRICS), figsize=(4.6 * len(SAC_VS_GPS_METRICS), 3.8))
    for ax, (metric, label) in zip(axes, SAC_VS_GPS_METRICS.items(), strict=True):
        for kind, (text, colour) in sides.items():
            x = df.loc[df.trained_on == kind, metric].astype(float).to_numpy()
            if len(x) < 2 or np.ptp(x) == 0:  # a violin needs spread: a line at the value
                ax.hlines(x.mean(), -0.3 if kind == "fitted" else 0.0, 0.0 if kind == "fitted" else 0.3,
                          color=colour, lw=2, label=f"{text} (n={len(x)})")
                continue
            v = ax.violinplot([x], positions=[0.0], widths=0.6, showmeans=True, showextrema=False)
            for body in v["bodies"]:  # the left half for the fitted prior, the right for GPS
                verts = body.get_paths()[0].vertices
                verts[:, 0] = np.clip(verts[:, 0], -np.inf, 0.0) if kind == "fitted" else np.clip(verts[:, 0], 0.0,
                                                                                                   np.inf)
                body.set_facecolor(colour)
                body.set_edgecolor("k")
                body.set_alpha(0.7)
                body.set_label(f"{text} (n={len(x)})")
            half = (-0.3, 0.0) if kind == "fitted" else (0.0, 0.3)
            v["cmeans"].set_segments([[(half[0], x.mean()), (half[1], x.mean())]])  # the mean on its own half
            v["cmeans"].set_color("k")
        ax.set_xticks([-0.15, 0.15], ["fitted prior", "GPS tracks"])
        ax.set_xlim(-0.45, 0.45)
        ax.set_ylabel(f"{label} (per episode)")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8, bbox_to_anchor=(0.5, -0.06))
    fig.tight_layout()
    fig.suptitle(f"{params['dataset']}: SAC on the fitted prior vs SAC on GPS tracks, the same test-split "
                 f"episodes (budget {params['budget']}; line: mean)", fontsize=11, y=1.03)
    return _png(fig), df.to_dict("list")
