"""The rule-based baseline: a camera-frame stand-off controller (``parameters.md``, Rule-based baseline).

Target visible (normalised distance ``dn``, offsets ``v``, ``h`` from the observation):
``forward = clip(k_f sz(dn - ratio))``, ``up = clip(k_u sz(v))``, ``yaw = clip(k_y sz(h))`` with the dead
zone ``sz(x) = x (1 - exp(-(|x| / 0.01)^2))``; direction ``(forward, 0, up)``, speed
``a_v = 2 clip(|(forward, up)|, 0, 1) - 1``. Target not visible: search by holding 0.3 x 150 = 45 m
altitude (the up command is the altitude error times ``k_u``), forward 0, yaw command 0.25.

The 189-point grid search over (ratio, k_f, k_u, k_y) is ``python -m wildsim.baselines --help``.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wildsim import cli, files
from wildsim.sim import ANIMAL_FEATURES, ObsLayout


@dataclass(frozen=True)
class BaselineParams:
    ratio: float = 0.5  # desired distance / range
    k_forward: float = 3.2
    k_up: float = 4.4
    k_yaw: float = 2.4
    dead_zone: float = 0.01
    search_altitude: float = 0.3  # fraction of the altitude ceiling held while searching
    search_yaw: float = 0.25  # yaw command while searching

    @staticmethod
    def load(path: str | Path) -> BaselineParams:
        try:
            raw = json.loads(Path(path).read_text())
            return BaselineParams(**raw.get("params", raw))
        except (OSError, ValueError, TypeError) as e:
            raise ValueError(f"baseline params file {path}: {e}") from e


GRID = {
    "ratio": tuple(round(0.2 + 0.1 * i, 1) for i in range(7)),
    "k_forward": (1.6, 3.2, 6.4),
    "k_up": (1.1, 2.2, 4.4),
    "k_yaw": (0.6, 1.2, 2.4),
}


def grid_points() -> list[BaselineParams]:
    """The 7 x 3 x 3 x 3 = 189 grid of the paper."""
    keys = list(GRID)
    return [BaselineParams(**dict(zip(keys, vals, strict=True))) for vals in itertools.product(*GRID.values())]


def dead_zone(x: np.ndarray, width: float) -> np.ndarray:
    """sz(x) = x (1 - exp(-(|x| / width)^2))."""
    return x * (1.0 - np.exp(-((np.abs(x) / width) ** 2)))


def act(obs: np.ndarray, layout: ObsLayout, params: BaselineParams | dict[str, np.ndarray] = BaselineParams()
        ) -> np.ndarray:
    """Baseline actions for a batch.

    Args:
      obs: (..., D, obs) observations (``ObsLayout``); each drone follows its own target.
      layout: the observation layout of the env.
      params: one ``BaselineParams``, or a dict of arrays broadcastable to (..., D) (per-env grid search).

    Returns:
      (..., D, 5) actions in [-1, 1].
    """
    p = dataclasses.asdict(params) if isinstance(params, BaselineParams) else params
    obs = np.asarray(obs, dtype=np.float64)
    a = layout.n_animals
    blocks = obs[..., layout.animals].reshape(obs.shape[:-1] + (a, -1))
    f = {k: i for i, k in enumerate(ANIMAL_FEATURES)}
    mine = np.argmax(blocks[..., f["is_target"]], axis=-1)[..., None, None]
    tgt = np.take_along_axis(blocks, mine, axis=-2)[..., 0, :]
    vis = tgt[..., f["visible"]] > 0.5
    dz = p["dead_zone"]
    fwd = np.clip(p["k_forward"] * dead_zone(tgt[..., f["distance"]] - p["ratio"], dz), -1.0, 1.0)
    up = np.clip(p["k_up"] * dead_zone(tgt[..., f["v_angle"]], dz), -1.0, 1.0)
    yaw = np.clip(p["k_yaw"] * dead_zone(tgt[..., f["h_angle"]], dz), -1.0, 1.0)
    alt = obs[..., layout.index("altitude")]
    search_up = np.clip(p["k_up"] * (p["search_altitude"] - alt), -1.0, 1.0)
    fwd = np.where(vis, fwd, 0.0)
    up = np.where(vis, up, search_up)
    yaw = np.where(vis, yaw, p["search_yaw"])
    mag = np.sqrt(fwd * fwd + up * up)
    unit = np.where(mag > 1e-12, 1.0 / np.maximum(mag, 1e-12), 0.0)
    out = np.stack([fwd * unit, np.zeros_like(fwd), up * unit, 2.0 * np.clip(mag, 0.0, 1.0) - 1.0, yaw], -1)
    return out


def grid_search(cfg, episodes: int = 10, first_seed: int = 42, points: list[BaselineParams] | None = None,
                progress=None):
    """Score every grid point on the same ``episodes`` seeds; returns a DataFrame sorted best first.

    All points x episodes run as one batch (each env carries its point's gains as arrays).
    """
    import pandas as pd

    from wildsim.evaluation import METRICS
    from wildsim.rollout import first_episodes
    from wildsim.sim import Simulator

    points = grid_points() if points is None else points
    n = len(points) * episodes
    sim = Simulator(cfg, n_envs=n, seed=None, autoreset=False)
    sim.reset(seed=[first_seed + (e % episodes) for e in range(n)])
    fields = [f.name for f in dataclasses.fields(BaselineParams)]
    per_env = {k: np.repeat([getattr(p, k) for p in points], episodes)[:, None] for k in fields}
    records = first_episodes(sim, lambda obs: act(obs, sim.layout, per_env), progress=progress)
    scores = {m: records.column(m) for m in METRICS}
    rows = []
    for i, p in enumerate(points):
        sl = slice(i * episodes, (i + 1) * episodes)
        rows.append(dataclasses.asdict(p) | {m: float(scores[m][sl].mean()) for m in METRICS}
                    | {"total_reward_std": float(scores["total_reward"][sl].std(ddof=1)) if episodes > 1 else 0.0})
    return pd.DataFrame(rows).sort_values("total_reward", ascending=False, ignore_index=True)


def main(argv: list[str] | None = None) -> None:
    """CLI: the paper's 189-point grid search; saves the best parameters as JSON."""
    import argparse

    from tqdm import tqdm

    from wildsim.config import PRESETS, resolve

    ap = argparse.ArgumentParser(description="Grid search of the rule-based baseline (7 x 3 x 3 x 3 = 189 points).")
    ap.add_argument("--preset", default="paper-single", choices=sorted(PRESETS))
    ap.add_argument("--behaviour", default="crw")
    ap.add_argument("--episodes", type=int, default=10, help="episodes per grid point (seeds from --first-seed)")
    ap.add_argument("--first-seed", type=int, default=1000,
                    help="tuning seeds; keep them apart from the evaluation seeds 42..141")
    ap.add_argument("--out", type=Path, default=Path("results/baseline/grid_best.json"))
    args = ap.parse_args(argv)
    cfg = resolve(args.preset, behaviour=args.behaviour)
    with tqdm(total=len(grid_points()) * args.episodes, desc="grid", unit="ep") as bar:
        table = grid_search(cfg, args.episodes, args.first_seed, progress=bar.update)
    best = table.iloc[0]
    fields = [f.name for f in dataclasses.fields(BaselineParams)]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    files.write_text(args.out, json.dumps({"params": {k: float(best[k]) for k in fields},
                                    "total_reward": float(best["total_reward"]), "preset": args.preset,
                                    "behaviour": args.behaviour, "episodes": args.episodes,
                                    "first_seed": args.first_seed}, indent=2) + "\n")
    with files.replacing(args.out.with_suffix(".csv")) as tmp:
        table.to_csv(tmp, index=False)
    print(table.head(10).to_string())
    print(f"best: {dict((k, float(best[k])) for k in fields[:4])} total reward {best['total_reward']:.4f}")
    print(f"wrote {args.out} and {args.out.with_suffix('.csv')}")


if __name__ == "__main__":
    cli.run(main)
