"""The paper's figures, each ``kind(params, inputs) -> (PNG bytes, table)``: the table (a dict of columns) is the
data behind the figure, saved beside it as parquet by ``eval.paper.cells.figure``.

* ``training_curves``: the held-out evaluations' total reward, distance reward and disturbance penalty against env
  steps, mean and min-max band over seeds, per learner and movement model;
* ``pareto``: monitoring (distance) reward against disturbance penalty over a sweep of ``reward.alpha``, every
  seed and the mean over seeds per alpha, a quadratic frontier with its curvature bootstrapped over seeds then
  episodes (``frontier_curvature``), the baseline as a reference point;
* ``pareto_conditioned``: the same sweep's per-alpha points beside one policy conditioned on alpha evaluated over a
  fine grid of alphas, each with its 95 % bootstrap interval over seeds then episodes, and the baseline (ours);
* ``resource_map``: one episode's encounter-probability map with its points of interest;
* ``sac_vs_gps``: SAC trained on a dataset's fitted prior against SAC trained on its train-split GPS tracks, on the
  same test-split episodes: split violins of total reward, monitoring (distance) reward and disturbance penalty;
* ``disturbance_field``: the static disturbance of a hovering drone beside a standing animal: the distance gate,
  the vertical-angle term and the disturbance over (horizontal distance, height);
* ``positions_side``: where the drones flew, radial distance against height above the animal (a 2-D density of
  the evaluations' recorded positions, log colour) over the disturbance contours of the drone, a panel per
  (row, column) label pair, e.g. learner x movement prior;
* ``positions_top``: the same positions from above in the animal's heading frame (forward up), the animal at the
  origin heading up;
* ``reward_stills``: a chase-camera frame of the evaluated episodes whose total reward is nearest each target value,
  each episode re-run from its policy, seed and config.
"""

from __future__ import annotations

import io
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from wildsim.eval.paper.evidence import seed_bootstrap  # noqa: E402

LEARNER_COLOURS = {"baseline": "0.4", "ppo": "tab:blue", "sac": "tab:orange", "dqn": "tab:green",
                   "mappo": "tab:purple"}


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


CURVE_PANELS = (("total_reward", "total reward"), ("distance_reward", "distance reward"),
                ("disturbance_penalty", "disturbance penalty"))


def training_curves(params: dict, inputs: dict) -> tuple[bytes, dict]:
    """``params["runs"]``: [cell name, learner, behaviour, seed] of each training cell among the inputs. A row per
    reward component of the held-out evaluations (total reward, distance reward, disturbance penalty, as the
    paper's figure), a column per movement model; the mean over seeds with the min-max band, the legend outside."""
    rows, presets = [], set()
    for name, algo, behaviour, seed in params["runs"]:
        curve = pd.read_csv(io.BytesIO(inputs[name]["files"]["eval.csv"]))
        config = inputs[name]["files"].get("config.json")
        if config:
            presets.add(json.loads(config).get("args", {}).get("preset", "?"))
        for rec in curve.to_dict("records"):
            rows.append({"learner": algo, "behaviour": behaviour, "seed": seed, "step": int(rec["step"])}
                        | {m: float(rec[m]) if m in rec else float("nan") for m, _ in CURVE_PANELS})
    df = pd.DataFrame(rows)
    behaviours = list(dict.fromkeys(b for _, _, b, _ in params["runs"]))
    fig, axes = plt.subplots(len(CURVE_PANELS), len(behaviours), figsize=(4.0 * len(behaviours), 8.4),
                             squeeze=False, sharex=True, sharey="row")
    where = f" ({', '.join(sorted(presets))})" if presets else ""
    for col, b in enumerate(behaviours):
        part_b = df[df.behaviour == b]
        for row, (metric, label) in enumerate(CURVE_PANELS):
            ax = axes[row][col]
            for algo, part in part_b.groupby("learner", sort=False):
                st = part.groupby("step")[metric].agg(["mean", "min", "max", "count"])
                colour = LEARNER_COLOURS.get(algo)
                ax.plot(st.index, st["mean"], color=colour, label=f"{algo.upper()} (mean of {int(st['count'].max())} "
                                                                   "seeds; band min-max)")
                ax.fill_between(st.index, st["min"], st["max"], color=colour, alpha=0.2, linewidth=0)
            ax.grid(alpha=0.3)
            if row == 0:
                ax.set_title(f"{b.upper()}{where}", fontsize=11)
            if col == 0:
                ax.set_ylabel(f"{label}\n(held-out, per episode)", fontsize=10)
            if row == len(CURVE_PANELS) - 1:
                ax.set_xlabel("environment steps", fontsize=10)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=max(1, len(labels)), fontsize=9,
               frameon=False)
    fig.suptitle("Held-out evaluation during training", fontsize=12)
    fig.tight_layout()
    return _png(fig), df.to_dict("list")


def pareto_front(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Which points are Pareto-optimal for (low disturbance ``x``, high monitoring ``y``): no other point has
    ``x' <= x`` and ``y' >= y`` with one of them strict."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    better = (x[None, :] <= x[:, None]) & (y[None, :] >= y[:, None]) & ((x[None, :] < x[:, None])
                                                                       | (y[None, :] > y[:, None]))
    return ~better.any(axis=1)


BOOTSTRAP = 2000  # resamples of the frontier's curvature
BOOTSTRAP_SEED = 7


def frontier_curvature(points: dict[float, list[pd.DataFrame]], resamples: int = BOOTSTRAP,
                       seed: int = BOOTSTRAP_SEED) -> dict:
    """The shape of the monitoring-disturbance frontier with its uncertainty: a quadratic ``y = a + b x + c x^2``
    fitted by least squares to one point per alpha, (mean disturbance penalty, mean distance reward) over that
    alpha's seeds (each seed's mean over its episodes); its second derivative ``2 c`` (negative: concave,
    diminishing returns), and a 95 % interval from a hierarchical bootstrap: per alpha, its seeds drawn with
    replacement, then each drawn seed's episodes with replacement.

    Args:
      points: alpha -> one frame of episodes (``disturbance_penalty``, ``distance_reward``) per training seed.
    Returns:
      ``curvature``, ``curvature_low``, ``curvature_high``, ``min_seeds`` (the fewest seeds of an alpha).
    """
    rng = np.random.default_rng(seed)
    alphas = sorted(points)
    arrays = {a: [df[["disturbance_penalty", "distance_reward"]].to_numpy(float) for df in points[a]]
              for a in alphas}

    def curvature(xy: np.ndarray) -> float:
        return 2.0 * float(np.polyfit(xy[:, 0], xy[:, 1], 2)[0]) if len(xy) >= 3 else float("nan")

    centre = np.array([np.mean([s.mean(0) for s in arrays[a]], axis=0) for a in alphas])
    draws = np.empty(resamples)
    for r in range(resamples):
        pts = []
        for a in alphas:
            seeds = arrays[a]
            picked = [seeds[k] for k in rng.integers(len(seeds), size=len(seeds))]
            pts.append(np.mean([s[rng.integers(len(s), size=len(s))].mean(0) for s in picked], axis=0))
        draws[r] = curvature(np.array(pts))
    lo, hi = np.nanquantile(draws, [0.025, 0.975]) if len(alphas) >= 3 else (float("nan"), float("nan"))
    return {"curvature": curvature(centre), "curvature_low": float(lo), "curvature_high": float(hi),
            "min_seeds": int(min(len(v) for v in arrays.values())), "alphas": len(alphas), "resamples": resamples}


def pareto(params: dict, inputs: dict) -> tuple[bytes, dict, dict]:
    """``params["points"]``: [evaluation cell name, policy label, alpha, training seed] of each point; the
    ``baseline`` point is drawn as a reference, outside the frontier. The result data carries the frontier's
    curvature and its bootstrap interval (``frontier_curvature``)."""
    rows, by_alpha = [], {}
    for name, label, alpha, *seed in params["points"]:
        mean = inputs[name]["data"]["mean"]
        rows.append({"policy": label, "alpha": alpha, "seed": seed[0] if seed else 1,
                     "disturbance_penalty": mean["disturbance_penalty"], "distance_reward": mean["distance_reward"],
                     "total_reward": mean["total_reward"]})
        if label != "baseline":
            episodes = pd.read_parquet(io.BytesIO(inputs[name]["files"]["episodes.parquet"]))
            by_alpha.setdefault(alpha, []).append(episodes)
    df = pd.DataFrame(rows)
    learned = df[df.policy != "baseline"]
    per_alpha = learned.groupby("alpha")[["disturbance_penalty", "distance_reward"]].agg(["mean", "std", "count"])
    x, y = per_alpha["disturbance_penalty"]["mean"], per_alpha["distance_reward"]["mean"]
    front = pareto_front(x.to_numpy(), y.to_numpy())
    df["pareto_optimal"] = df.alpha.map(dict(zip(per_alpha.index, front, strict=True))) & (df.policy != "baseline")
    curve = frontier_curvature(by_alpha)
    fig, ax = plt.subplots(figsize=(7.6, 4.6))
    ax.scatter(learned.disturbance_penalty, learned.distance_reward, c=learned.alpha, cmap="viridis", vmin=0, vmax=1,
               s=14, alpha=0.5, label="PPO, one training seed")
    sc = ax.scatter(x, y, c=per_alpha.index, cmap="viridis", vmin=0, vmax=1, s=70, edgecolor="k",
                    label="PPO, mean over seeds (bars: seed std)")
    ax.errorbar(x, y, xerr=per_alpha["disturbance_penalty"]["std"].fillna(0), yerr=per_alpha["distance_reward"]["std"]
                .fillna(0), fmt="none", ecolor="0.3", lw=0.8)
    if len(x) >= 3:
        coef = np.polyfit(x, y, 2)
        xs = np.linspace(x.min(), x.max(), 100)
        ax.plot(xs, np.polyval(coef, xs), "k--", lw=1,
                label=f"quadratic fit: curvature {curve['curvature']:+.2f} [{curve['curvature_low']:+.2f}, "
                      f"{curve['curvature_high']:+.2f}]")
    base = df[df.policy == "baseline"]
    ax.scatter(base.disturbance_penalty, base.distance_reward, marker="s", s=60, facecolor="none", edgecolor="k",
               label="rule-based baseline (reference, not on the frontier)")
    for a, xi, yi in zip(per_alpha.index, x, y, strict=True):
        ax.annotate(f"{a:g}", (xi, yi), textcoords="offset points", xytext=(6, -10), fontsize=9)
    ax.set_xlabel("disturbance penalty (mean D per step)", fontsize=10)
    ax.set_ylabel("monitoring reward\n(mean 1 - d/range while visible)", fontsize=10)
    ax.set_title(f"Monitoring against disturbance over reward.alpha ({curve['min_seeds']} or more seeds each;\n"
                 "curvature interval: 95 % bootstrap over seeds, then episodes)", fontsize=10)
    fig.colorbar(sc, ax=ax, label="reward.alpha")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.25, 1.0))
    ax.grid(alpha=0.3)
    return _png(fig), df.to_dict("list"), curve


CONDITIONED_METRICS = ("disturbance_penalty", "distance_reward", "total_reward")


def pareto_conditioned(params: dict, inputs: dict) -> tuple[bytes, dict]:
    """Both frontiers: the per-alpha PPO policies (``params["points"]``, as ``pareto``: one policy per alpha and
    seed) and the conditioned policy (``params["conditioned"]``: [grid evaluation cell, training seed] of each run,
    every episode at every grid alpha), each point the mean over seeds with its 95 % hierarchical bootstrap interval
    (``evidence.seed_bootstrap``), the rule-based baseline as a reference. Left: monitoring against disturbance;
    right: total reward against alpha (each alpha's own reward), the acceptance's comparison. ``params["steps"]``:
    the training steps of one per-alpha policy and of the conditioned one, for the title."""
    per_alpha, base = {}, None
    for name, label, alpha, *_ in params["points"]:
        episodes = pd.read_parquet(io.BytesIO(inputs[name]["files"]["episodes.parquet"]))
        if label == "baseline":
            base = episodes
        else:
            per_alpha.setdefault(float(alpha), []).append(episodes)
    runs = [pd.read_parquet(io.BytesIO(inputs[name]["files"]["episodes.parquet"])) for name, _ in params["conditioned"]]
    rows = []
    for policy, groups in (("ppo", per_alpha),
                           ("ppo-conditioned", {float(a): [r[r.alpha == a] for r in runs]
                                                for a in sorted(set().union(*(set(r.alpha) for r in runs)))})):
        for a, frames in sorted(groups.items()):
            st = seed_bootstrap(frames, CONDITIONED_METRICS, BOOTSTRAP, BOOTSTRAP_SEED)
            rows.append({"policy": policy, "alpha": a, "seeds": len(frames)}
                        | {k: v for m, (c, lo, hi) in st.items() for k, v in ((m, c), (f"{m}_low", lo),
                                                                              (f"{m}_high", hi))})
    if base is not None:
        rows.append({"policy": "baseline", "alpha": 0.55, "seeds": 1}
                    | {k: v for m in CONDITIONED_METRICS for k, v in ((m, float(base[m].mean())),
                                                                      (f"{m}_low", np.nan), (f"{m}_high", np.nan))})
    df = pd.DataFrame(rows)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12.4, 4.6))
    cond, sweep = df[df.policy == "ppo-conditioned"], df[df.policy == "ppo"]

    def bars(axis, part, x, y, colour, **kw):
        xerr = None if x == "alpha" else [part[x] - part[f"{x}_low"], part[f"{x}_high"] - part[x]]
        axis.errorbar(part[x], part[y], xerr=xerr, yerr=[part[y] - part[f"{y}_low"], part[f"{y}_high"] - part[y]],
                      color=colour, ecolor=colour, capsize=2, lw=1, **kw)

    def seeds(part) -> str:
        lo, hi = (int(part.seeds.min()), int(part.seeds.max())) if len(part) else (0, 0)
        return f"{lo} seed{'s' if hi != 1 else ''}" if lo == hi else f"{lo}-{hi} seeds"

    bars(ax, cond, "disturbance_penalty", "distance_reward", "tab:red", fmt="-o", ms=3,
         label=f"PPO conditioned on alpha, one policy ({seeds(cond)}), grid of {len(cond)} alphas")
    bars(ax, sweep, "disturbance_penalty", "distance_reward", "tab:blue", fmt="s", ms=6,
         label=f"PPO, one policy per alpha ({seeds(sweep)} each)")
    for part, dy in ((sweep, -11), (cond, 5)):
        for a, xi, yi in zip(part.alpha, part.disturbance_penalty, part.distance_reward, strict=True):
            if part is sweep or any(abs(a - b) < 1e-9 for b in sweep.alpha):
                ax.annotate(f"{a:g}", (xi, yi), textcoords="offset points", xytext=(5, dy), fontsize=8)
    b = df[df.policy == "baseline"]
    ax.scatter(b.disturbance_penalty, b.distance_reward, marker="D", s=50, facecolor="none", edgecolor="k",
               label="rule-based baseline (reference)")
    ax.set_xlabel("disturbance penalty (mean D per step)", fontsize=10)
    ax.set_ylabel("monitoring reward\n(mean 1 - d/range while visible)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    bars(bx, cond, "alpha", "total_reward", "tab:red", fmt="-o", ms=3, label="conditioned")
    bars(bx, sweep, "alpha", "total_reward", "tab:blue", fmt="s", ms=6, label="one policy per alpha")
    bx.set_xlabel("reward.alpha (the episode's own reward)", fontsize=10)
    bx.set_ylabel("total reward (sum / 2048)", fontsize=10)
    bx.grid(alpha=0.3)
    bx.legend(fontsize=8, loc="lower right")
    steps = params.get("steps", {})
    fig.suptitle("One policy for the whole trade-off against one per alpha (ours; bars: 95 % bootstrap over seeds, "
                 f"then episodes)\ntraining steps: {steps.get('conditioned', 0):,} for the conditioned policy, "
                 f"{steps.get('per_alpha', 0):,} for each per-alpha one", fontsize=10)
    fig.tight_layout()
    return _png(fig), df.to_dict("list")


def resource_map(params: dict, inputs: dict) -> tuple[bytes, dict]:
    """``params``: ``seed`` (the map's) and the preset's ``half_width`` (m) and resource settings."""
    from wildsim.world import resources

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
    from wildsim.config import DisturbanceConfig
    from wildsim.task import disturbance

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


# ------------------------------------------------------------------------------------------------
# Drone positions (``positions.parquet`` of the evaluation cells, ``wildsim.sim.rollout.PositionRecords``).


def _panel_positions(params: dict, inputs: dict) -> tuple[list[str], list[str], dict, list[str]]:
    """``params["panels"]``: [evaluation cell, row label, column label] of each evaluation (several with the same
    labels pool into one panel, e.g. a learner's seeds). Returns the row labels, the column labels (first-seen
    order), {(row, column): positions of the panel's cells, with a ``cell`` column} and the cells that recorded
    none (evaluated before positions were recorded)."""
    rows = list(dict.fromkeys(r for _, r, _ in params["panels"]))
    cols = list(dict.fromkeys(c for _, _, c in params["panels"]))
    parts: dict = {}
    missing = []
    for name, r, c in params["panels"]:
        blob = inputs[name]["files"].get("positions.parquet")
        if blob is None:
            missing.append(name)
            continue
        df = pd.read_parquet(io.BytesIO(blob))
        df.insert(0, "cell", name)
        parts.setdefault((r, c), []).append(df)
    return rows, cols, {k: pd.concat(v, ignore_index=True) for k, v in parts.items()}, missing


def _density_grid(params: dict, inputs: dict, x: str, y: str, x_range, y_range, bins, xlabel: str, ylabel: str,
                  what: str, draw_background):
    """The panel grid shared by ``positions_side`` and ``positions_top``: a ``np.histogram2d`` of columns ``x``,
    ``y`` per panel with one log colour scale over all panels; ``draw_background(ax)`` draws under and over it."""
    from matplotlib.colors import LogNorm

    rows, cols, panels, missing = _panel_positions(params, inputs)
    xe, ye = np.linspace(*x_range, bins[0] + 1), np.linspace(*y_range, bins[1] + 1)
    hists = {k: np.histogram2d(df[x], df[y], bins=(xe, ye))[0] for k, df in panels.items()}
    top = max((h.max() for h in hists.values()), default=0.0)
    norm = LogNorm(vmin=1.0, vmax=max(top, 2.0))
    fig, axes = plt.subplots(len(rows), len(cols), figsize=(4.3 * len(cols), 3.5 * len(rows)), squeeze=False,
                             sharex=True, sharey=True)
    table = {k: [] for k in ("row", "column", f"{x}_lo", f"{x}_hi", f"{y}_lo", f"{y}_hi", "count")}
    mesh = None
    for i, r in enumerate(rows):
        for j, c in enumerate(cols):
            ax = axes[i][j]
            draw_background(ax)
            df = panels.get((r, c))
            if df is None:
                ax.text(0.5, 0.5, "no positions recorded", transform=ax.transAxes, ha="center", va="center")
                ax.set_title(f"{r} on {c}", fontsize=9)
            else:
                h = hists[(r, c)]
                mesh = ax.pcolormesh(xe, ye, np.ma.masked_equal(h, 0.0).T, norm=norm, cmap="viridis", zorder=2)
                n_ep = df[["cell", "episode"]].drop_duplicates().shape[0]
                ax.set_title(f"{r} on {c}\nn = {n_ep} episodes, {len(df)} samples", fontsize=9)
                for a, b in zip(*np.nonzero(h), strict=True):
                    table["row"].append(r)
                    table["column"].append(c)
                    table[f"{x}_lo"].append(float(xe[a]))
                    table[f"{x}_hi"].append(float(xe[a + 1]))
                    table[f"{y}_lo"].append(float(ye[b]))
                    table[f"{y}_hi"].append(float(ye[b + 1]))
                    table["count"].append(int(h[a, b]))
            if i == len(rows) - 1:
                ax.set_xlabel(xlabel)
            if j == 0:
                ax.set_ylabel(ylabel)
    if mesh is not None:
        from matplotlib.ticker import FormatStrFormatter

        bar = fig.colorbar(mesh, ax=axes, shrink=0.8, label="samples per bin (log scale)")
        bar.ax.minorticks_off()
        bar.set_ticks([m * 10.0 ** e for e in range(7) for m in (1, 2, 5) if m * 10.0 ** e <= norm.vmax])
        bar.ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
    note = f"\nnot recorded (evaluated before positions were): {', '.join(missing)}" if missing else ""
    fig.suptitle(f"{what}\n{params.get('setting', '')}; every {params.get('every', 10)}th step of each episode"
                 f"{note}", fontsize=10)
    return fig, table


def _range(values: list, floor: float, q: float = 0.995) -> float:
    """A plot extent: the ``q`` quantile of ``values`` (arrays), rounded up to 10 m, at least ``floor``."""
    v = np.concatenate([np.abs(np.asarray(a, float)) for a in values]) if values else np.zeros(0)
    v = v[np.isfinite(v)]
    return float(max(floor, 10.0 * np.ceil(np.quantile(v, q) / 10.0) if len(v) else floor))


def positions_side(params: dict, inputs: dict) -> tuple[bytes, dict]:
    """``params``: ``panels`` ([evaluation cell, row label, column label] each), ``setting`` (the title's budget
    and behaviour words), ``disturbance`` (the preset's settings), ``drone`` (its type name) and ``multiplier``
    (its m_d). Radial distance against height above the animal (``up_m``; the altitude on the flat ground), with
    the static disturbance of a hovering drone beside a standing animal (``disturbance_field``'s) as contours."""
    from wildsim.config import DisturbanceConfig
    from wildsim.task import disturbance

    _, _, panels, _ = _panel_positions(params, inputs)
    rho_max = _range([df.radial_m for df in panels.values()], 50.0)
    z_max = _range([df.up_m for df in panels.values()], 30.0)
    z_min = min(0.0, -_range([np.minimum(df.up_m, 0.0) for df in panels.values()], 0.0))
    cfg = DisturbanceConfig(**params["disturbance"])
    rho, z = np.meshgrid(np.linspace(0.0, rho_max, 101), np.linspace(z_min, z_max, 81))
    rel = np.stack([rho, np.zeros_like(rho), z], axis=-1)
    delta = disturbance.pairwise(rel, np.zeros_like(rel), np.broadcast_to([0.0, 1.0, 0.0], rel.shape), cfg,
                                 float(params.get("multiplier", 1.0)))

    def field(ax):
        cs = ax.contour(rho, z, delta, levels=[0.02, 0.05, 0.1, 0.2, 0.4, 0.6, 0.8], colors="tab:red",
                        linewidths=0.8, zorder=3)
        ax.clabel(cs, fontsize=6, fmt="D=%.2g")
        ax.grid(alpha=0.3)

    fig, table = _density_grid(params, inputs, "radial_m", "up_m", (0.0, rho_max), (z_min, z_max), (60, 40),
                               "horizontal distance to the animal (m)", "height above the animal (m)",
                               f"Drone positions beside the animal over the disturbance D of a hovering "
                               f"{params.get('drone', 'drone')} (red)", field)
    return _png(fig), table


def positions_top(params: dict, inputs: dict) -> tuple[bytes, dict]:
    """``params``: ``panels`` and ``setting`` (as ``positions_side``), optional ``standoff_m`` (a ring: the
    baseline's stand-off distance). Top-down in the animal's heading frame: forward up, left to the left."""
    _, _, panels, _ = _panel_positions(params, inputs)
    half = _range([np.hypot(df.forward_m, df.left_m) for df in panels.values()], 50.0)
    standoff = params.get("standoff_m")

    def animal(ax):
        ax.plot(0.0, 0.0, "o", color="k", ms=6, zorder=4)
        ax.annotate("", xy=(0.0, 0.18 * half), xytext=(0.0, 0.0), zorder=4,
                    arrowprops=dict(arrowstyle="->", color="k", lw=1.5))
        if standoff:
            ax.add_patch(plt.Circle((0.0, 0.0), standoff, fill=False, ls="--", color="0.3", lw=0.8, zorder=3,
                                    label=f"baseline stand-off distance {standoff:.0f} m (3-D)"))
            ax.legend(loc="lower right", fontsize=6)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)

    fig, table = _density_grid(params, inputs, "left_m", "forward_m", (-half, half), (-half, half), (50, 50),
                               "left of the animal (m; its left to the left)", "ahead of the animal (m)",
                               "Drone positions from above in the animal's heading frame (animal at the origin, "
                               "heading up)", animal)
    fig.axes[0].invert_xaxis()  # the panels share x: the animal's left on the left of every panel
    return _png(fig), table


# ------------------------------------------------------------------------------------------------
# Reward-interpretation stills: frames of re-run episodes (needs an OpenGL context: MUJOCO_GL=egl headless).


def nearest_episodes(episodes: pd.DataFrame, targets) -> pd.DataFrame:
    """For each target total reward, the row of ``episodes`` (any columns, ``total_reward`` among them) nearest it
    (the first on ties), with ``target`` and ``gap`` (|total reward - target|) columns added."""
    rows = []
    for t in targets:
        k = int(np.argmin(np.abs(episodes["total_reward"].to_numpy(float) - float(t))))
        row = episodes.iloc[k].to_dict()
        rows.append(row | {"target": float(t), "gap": abs(float(row["total_reward"]) - float(t))})
    return pd.DataFrame(rows)


def _still_step(rewards: np.ndarray) -> int:
    """The index of the step whose reward is nearest the episode's median step reward, the one nearest the
    middle of the episode among equals."""
    r = np.asarray(rewards, float)
    gap = np.abs(r - np.median(r))
    mid = np.abs(np.arange(len(r)) - (len(r) - 1) / 2.0)
    return int(np.lexsort((mid, gap))[0])


def reward_stills(params: dict, inputs: dict) -> tuple[bytes, dict]:
    """``params``: ``targets`` (total rewards), ``candidates`` ([evaluation cell, policy ("baseline" or the training
    cell among the inputs), preset, behaviour, overrides] each), ``width``/``height`` of a frame (px), ``close``
    (a gap above which the caption says no episode is near the target). Picks the evaluated episode nearest each
    target, re-runs it (its policy, env seed and config; ``wildsim.view.render.record_episode``, as ``eval.video``)
    and draws the chase view at the step of the episode's median step reward."""
    import tempfile
    from pathlib import Path

    from wildsim.config import resolve
    from wildsim.eval.evaluate import load_policy
    from wildsim.view.render import EpisodeRenderer, record_episode

    frames = []
    for name, policy, preset, behaviour, overrides in params["candidates"]:
        df = pd.read_parquet(io.BytesIO(inputs[name]["files"]["episodes.parquet"]))
        frames.append(df[["policy", "seed", "total_reward"]].assign(cell=name, run=policy, preset=preset,
                                                                   behaviour=behaviour,
                                                                   overrides=[dict(overrides)] * len(df)))
    picks = nearest_episodes(pd.concat(frames, ignore_index=True), params["targets"])
    w, h = int(params.get("width", 480)), int(params.get("height", 270))
    close = float(params.get("close", 0.05))
    images, table = [], {k: [] for k in ("target", "cell", "policy", "behaviour", "seed", "total_reward",
                                         "rerun_total_reward", "frame_step", "frame_reward")}
    with tempfile.TemporaryDirectory() as tmp:
        for i, p in enumerate(picks.itertuples()):
            cfg = resolve(p.preset, behaviour=p.behaviour, **dict(p.overrides))
            path = "baseline"
            if p.run != "baseline":
                path = str(Path(tmp) / f"run{i}")
                Path(path).mkdir()
                for f, blob in inputs[p.run]["files"].items():
                    (Path(path) / f).write_bytes(blob)
            sim, snaps = record_episode(cfg, load_policy(path, cfg), seed=int(p.seed))
            rewards = np.array([s["reward"] for s in snaps])
            k = _still_step(rewards)
            with EpisodeRenderer(sim.model, sim.ids, w, h) as r:
                images.append(r.render(snaps[k])[:, :w])  # the chase view (left panel)
            for key, v in (("target", p.target), ("cell", p.cell), ("policy", p.policy),
                           ("behaviour", p.behaviour), ("seed", int(p.seed)),
                           ("total_reward", float(p.total_reward)),
                           ("rerun_total_reward", float(rewards.sum() / cfg.world.max_steps)),
                           ("frame_step", int(snaps[k]["step"])), ("frame_reward", float(rewards[k]))):
                table[key].append(v)
    # Each panel at its rendered size (w px at the figure's 120 dpi), so the renderer's own text stays legible.
    fig, axes = plt.subplots(1, len(images), figsize=(w / 120.0 * len(images), h / 120.0 + 1.1), squeeze=False)
    for ax, img, j in zip(axes[0], images, range(len(images)), strict=True):
        ax.imshow(img)
        ax.set_axis_off()
        near = (f"near {table['target'][j]:.2f}" if abs(table["total_reward"][j] - table["target"][j]) <= close
                else f"none within {close:.2f} of {table['target'][j]:.2f}; nearest")
        ax.set_title(f"{near}: {table['policy'][j].upper()} {table['behaviour'][j].upper()}, episode seed "
                     f"{table['seed'][j]}\ntotal reward {table['total_reward'][j]:.3f} (re-run "
                     f"{table['rerun_total_reward'][j]:.3f}); step {table['frame_step'][j]}, step reward "
                     f"{table['frame_reward'][j]:.2f}", fontsize=11)
    n = sum(len(f) for f in frames)
    fig.suptitle(f"Reward interpretation, {params.get('setting', '')}: the episode nearest each total reward among "
                 f"{n} evaluated episodes, chase view at the step of its median step reward", fontsize=12)
    return _png(fig), table
