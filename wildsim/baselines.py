"""The rule-based baseline: a camera-frame stand-off controller (``parameters.md``, Rule-based baseline).

Target visible (normalised distance ``dn``, offsets ``v``, ``h`` from the observation):
``forward = clip(k_f sz(dn - ratio))``, ``up = clip(k_u sz(v))``, ``yaw = clip(k_y sz(h))`` with the dead
zone ``sz(x) = x (1 - exp(-(|x| / 0.01)^2))``; direction ``(forward, 0, up)``, speed
``a_v = 2 clip(|(forward, up)|, 0, 1) - 1``. Target not visible: search by holding 0.3 x 150 = 45 m
altitude (the up command is the altitude error times ``k_u``), forward 0, yaw command 0.25.

Fleets (``fleet_act``; ``policy(cfg)`` picks it for any fleet size, and with one drone it is ``act``): each drone
keeps that controller on its own target and adds a lateral camera-frame command that circles the target to the
drone's own stand-off bearing (the drones sharing a target spread evenly around it, in their circular order:
``stand_off_bearing_error``) and a repulsion from every other drone within the drone-drone proximity radius.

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
    fwd, up, yaw, _ = _stand_off(np.asarray(obs, dtype=np.float64), layout, _as_dict(params))
    return _compose(fwd, np.zeros_like(fwd), up, yaw)


def _as_dict(params: BaselineParams | dict[str, np.ndarray]) -> dict:
    return dataclasses.asdict(params) if isinstance(params, BaselineParams) else params


def _stand_off(obs: np.ndarray, layout: ObsLayout, p: dict) -> tuple[np.ndarray, ...]:
    """The single-drone controller's (..., D) forward, up and yaw commands and its target's (..., D, 12) block."""
    a = layout.n_animals
    blocks = obs[..., layout.animals].reshape(obs.shape[:-1] + (a, -1))
    f = {k: i for i, k in enumerate(ANIMAL_FEATURES)}
    mine = np.argmax(blocks[..., f["is_target"]], axis=-1)[..., None, None]
    tgt = np.take_along_axis(blocks, mine, axis=-2)[..., 0, :]
    vis = tgt[..., f["visible"]] > 0.0  # 0/1, or the visible fraction (wildsim.sensing): any of the animal seen
    dz = p["dead_zone"]
    fwd = np.clip(p["k_forward"] * dead_zone(tgt[..., f["distance"]] - p["ratio"], dz), -1.0, 1.0)
    up = np.clip(p["k_up"] * dead_zone(tgt[..., f["v_angle"]], dz), -1.0, 1.0)
    yaw = np.clip(p["k_yaw"] * dead_zone(tgt[..., f["h_angle"]], dz), -1.0, 1.0)
    alt = obs[..., layout.index("altitude")]
    search_up = np.clip(p["k_up"] * (p["search_altitude"] - alt), -1.0, 1.0)
    fwd = np.where(vis, fwd, 0.0)
    up = np.where(vis, up, search_up)
    yaw = np.where(vis, yaw, p["search_yaw"])
    return fwd, up, yaw, tgt


def _compose(fwd: np.ndarray, lat: np.ndarray, up: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(..., 5) actions from camera-frame move components (..., ): direction unit(fwd, lat, up), speed
    ``2 clip(|move|, 0, 1) - 1`` (zero move: hover), and the yaw command."""
    mag = np.sqrt(fwd * fwd + lat * lat + up * up)
    unit = np.where(mag > 1e-12, 1.0 / np.maximum(mag, 1e-12), 0.0)
    return np.stack([fwd * unit, lat * unit, up * unit, 2.0 * np.clip(mag, 0.0, 1.0) - 1.0, yaw], -1)


@dataclass(frozen=True)
class FleetParams:
    """The fleet baseline's extra gains (``fleet_act``); the single-drone gains stay in ``BaselineParams``."""

    # Lateral command per rad of stand-off bearing error (full speed beyond 14 deg). A proportional command lags
    # an animal crossing at speed V by V / (k_lateral v_max) rad per drone: 4 deg at 6 m/s with a 20 m/s D2.
    k_lateral: float = 4.0
    k_repel: float = 1.0  # repulsion command at zero distance from another drone, falling linearly to 0 at ...
    repel_radius: float = 60.0  # m, ... this distance (paper-multi's drone-drone proximity radius)
    min_xy: float = 5.0  # m, a drone this close horizontally to the animal has no bearing around it


@dataclass(frozen=True)
class FleetScales:
    """The env constants the observation is normalised by, needed to read it back in metres."""

    max_range: float  # m, the fleet's largest view range (the observation's ``range`` is range / this)
    other_scale: float  # m, ``observation.other_drone_scale`` (other drones' relative positions are / this)

    @staticmethod
    def of(cfg) -> FleetScales:
        return FleetScales(max(t.view_range for t in cfg.drones), cfg.observation.other_drone_scale)


def camera_axes_from_view(view: np.ndarray) -> np.ndarray:
    """(..., 3, 3) camera axes (rows x, y, z; world frame) from (..., 3) unit view directions: x = view,
    y = unit(z_world x x), z = x cross y (the paper's camera frame; the view is never vertical, pitch 35 deg)."""
    y = np.stack([-view[..., 1], view[..., 0], np.zeros(view.shape[:-1])], -1)
    y = y / np.maximum(np.linalg.norm(y, axis=-1, keepdims=True), 1e-12)
    return np.stack([view, y, np.cross(view, y)], -2)


def stand_off_bearing_error(bearing: np.ndarray, share: np.ndarray) -> np.ndarray:
    """(..., D) signed angle, rad, from each drone to its stand-off slot around its target (positive:
    counter-clockwise seen from above).

    The n drones sharing a target take n bearing slots ``phi0 + 2 pi k / n``, k in their counter-clockwise
    order (kept: an order-preserving assignment is optimal for a convex cost of arc length, and no drone
    crosses another's path). ``phi0`` minimises the sum of squared angular displacements: the mean of
    ``b_k - 2 pi k / n`` over the bearings ``b_k`` unwrapped counter-clockwise from drone i (its rank 0).
    Drone i's error is then ``mean_j ((b_j - b_i) mod 2 pi) - pi (n - 1) / n``, no sort needed.

    Args:
      bearing: (..., D, D) ``[i, j]`` drone j's horizontal bearing around drone i's target, rad.
      share: (..., D, D) bool, ``[i, j]``: drone j counts in drone i's slot assignment (i itself included when
        it has a bearing).
    Returns:
      (..., D) the error, 0 where drone i shares its target with no other drone.
    """
    own = np.diagonal(bearing, axis1=-2, axis2=-1)[..., None]  # (..., D, 1)
    ahead = np.mod(bearing - own, 2.0 * np.pi)  # (..., D, D) counter-clockwise from drone i
    n = share.sum(-1)
    nn = np.maximum(n, 1)
    err = np.where(share, ahead, 0.0).sum(-1) / nn - np.pi * (nn - 1) / nn
    return np.where(n > 1, err, 0.0)


def fleet_offsets(obs: np.ndarray, layout: ObsLayout, scales: FleetScales, axes: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """World-frame offsets read back from the (E, D, obs) observations of a fleet (D > 1), m; ``axes`` (E, D, 3, 3):
    the camera axes, if already rebuilt (``camera_axes_from_view``).

    Returns:
      r (E, D, 3): drone -> its target (the camera-frame unit vector ``(1, tan h, tan v) / norm`` times the
        distance; meaningless where the target is not visible);
      pos (E, D, D, 3): ``[:, i, j]`` drone i -> drone j (0 on the diagonal).
    """
    e, d = obs.shape[:2]
    lay = ObsLayout
    axes = camera_axes_from_view(obs[..., lay.VIEW]) if axes is None else axes  # rows: camera axes, world frame
    blocks = layout.animal_blocks(obs)  # (E, D, A, 12)
    mine = np.argmax(blocks[..., lay.IS_TARGET], axis=-1)[..., None, None]
    tgt = np.take_along_axis(blocks, mine, axis=-2)[:, :, 0]  # (E, D, 12) each drone's target
    half_h = obs[..., layout.index("hfov")] * (np.pi / 2.0)  # (E, D) rad (hfov / 180 deg -> half in rad)
    half_v = obs[..., layout.index("vfov")] * (np.pi / 2.0)
    c = np.stack([np.ones((e, d)), np.tan(tgt[..., lay.H_ANGLE] * half_h), np.tan(tgt[..., lay.V_ANGLE] * half_v)],
                 -1)
    dist = tgt[..., lay.DISTANCE] * obs[..., layout.index("range")] * scales.max_range  # (E, D) m
    r = np.einsum("edk,edkj->edj", c * (dist / np.linalg.norm(c, axis=-1))[..., None], axes)
    other = obs[..., layout.others].reshape(e, d, d - 1, 4)  # (E, D, D - 1, 4) camera frame / other_scale
    rows, cols = np.nonzero(~np.eye(d, dtype=bool))  # others in index order, as ``ObsLayout``
    pos = np.zeros((e, d, d, 3))
    pos[:, rows, cols] = np.einsum("edkm,edmj->edkj", other[..., :3] * scales.other_scale, axes).reshape(e, -1, 3)
    return r, pos


def fleet_act(obs: np.ndarray, layout: ObsLayout, scales: FleetScales,
              params: BaselineParams | dict[str, np.ndarray] = BaselineParams(), fleet: FleetParams = FleetParams()
              ) -> np.ndarray:
    """Fleet baseline actions for a batch: the single-drone stand-off controller (``act``) on each drone's own
    target, plus a lateral command that circles the target to the drone's own stand-off bearing
    (``stand_off_bearing_error``) and a repulsion from other drones within ``fleet.repel_radius``.

    Everything is read from the (E, D, obs) batch: each drone's target (its ``is_target`` flags), the target's
    position from the drone's distance and angles, the others' positions from their camera-frame offsets, all
    turned into world vectors with the camera axes rebuilt from the view direction. With one drone the actions
    are ``act``'s, bit for bit.

    Args:
      obs: (E, D, obs) observations. layout: their layout. scales: the env's normalising constants.
      params: the single-drone gains. fleet: the lateral and repulsion gains.
    Returns:
      (E, D, 5) actions in [-1, 1].
    """
    obs = np.asarray(obs, dtype=np.float64)
    fwd, up, yaw, tgt = _stand_off(obs, layout, _as_dict(params))
    e, d = obs.shape[:2]
    if d == 1:
        return _compose(fwd, np.zeros_like(fwd), up, yaw)
    lay = ObsLayout
    axes = camera_axes_from_view(obs[..., lay.VIEW])  # (E, D, 3, 3)
    r, pos = fleet_offsets(obs, layout, scales, axes)
    q = (pos - r[:, :, None, :])[..., :2]  # (E, D, D, 2) [i, j]: drone i's target -> drone j, horizontal, m
    qn = np.linalg.norm(q, axis=-1)
    bearing = np.arctan2(q[..., 1], q[..., 0])  # (E, D, D) rad
    target = np.argmax(layout.animal_blocks(obs)[..., lay.IS_TARGET], axis=-1)  # (E, D)
    has = qn > fleet.min_xy
    own = np.diagonal(has, axis1=1, axis2=2) & (tgt[..., lay.VISIBLE] > 0.5)  # (E, D) sees its target, has a bearing
    share = (target[:, :, None] == target[:, None, :]) & has & own[..., None]
    err = stand_off_bearing_error(bearing, share)  # (E, D) rad
    # The counter-clockwise tangent at the drone's own bearing (world frame) into its camera frame.
    q_own = np.diagonal(q, axis1=1, axis2=2).transpose(0, 2, 1)  # (E, D, 2)
    tangent = np.stack([-q_own[..., 1], q_own[..., 0], np.zeros((e, d))], -1) / np.maximum(
        np.diagonal(qn, axis1=1, axis2=2), 1e-12)[..., None]
    move = np.clip(fleet.k_lateral * err, -1.0, 1.0)[..., None] * np.einsum("edkj,edj->edk", axes, tangent)
    # Repulsion: away from every other drone within the radius, linear in the intrusion (camera frame).
    other = obs[..., layout.others].reshape(e, d, d - 1, 4)  # (E, D, D - 1, 4) camera frame / other_scale
    push = fleet.k_repel * np.clip(1.0 - other[..., 3] * scales.other_scale / fleet.repel_radius, 0.0, 1.0)
    move -= np.einsum("edk,edkm->edm", push / np.maximum(other[..., 3], 1e-12), other[..., :3])
    return _compose(fwd + move[..., 0], move[..., 1], up + move[..., 2], yaw)


def policy(cfg, params: BaselineParams = BaselineParams(), fleet: FleetParams | None = None):
    """The baseline as a batched policy ``obs (E, D, obs) -> (E, D, 5)`` for an env of config ``cfg``:
    ``fleet_act`` (``act`` with one drone); by default it repels within the env's drone-drone proximity radius
    ``reward.prox_drone_radius``."""
    layout = ObsLayout(cfg.n_drones, cfg.n_animals)
    scales = FleetScales.of(cfg)
    fleet = FleetParams(repel_radius=cfg.reward.prox_drone_radius) if fleet is None else fleet
    return lambda obs: fleet_act(obs, layout, scales, params, fleet)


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
    """CLI: the paper's 189-point grid search; saves the best parameters as JSON (with the command)."""
    from tqdm import tqdm

    from wildsim.config import ConfigError, parse_overrides, resolve

    ap = cli.parser("wildsim.baselines",
                    "Grid search of the rule-based baseline (7 x 3 x 3 x 3 = 189 points): every point on the same "
                    "episodes; the best one's parameters to --out (JSON, the whole table beside it as .csv).")
    cli.add_preset(ap)
    cli.add_behaviour(ap)
    cli.add_set(ap)
    cli.add_episodes(ap, 10, "episodes per grid point (seeds --seed, --seed + 1, ...)")
    cli.add_seed(ap, 1000, "the first tuning episode's seed; keep the tuning seeds apart from the evaluation seeds "
                           "42..141")
    cli.add_alias(ap, "--first-seed", "--seed")
    cli.add_out(ap, "JSON output (and its .csv) (default outputs/baseline/<time>/grid_best.json; the committed "
                    "one: results/baseline/grid_best.json)")
    args = ap.parse_args(argv)
    invocation = cli.invocation("wildsim.baselines", argv, args.set)
    try:
        cfg = resolve(args.preset, behaviour=args.behaviour, **parse_overrides(args.set))
    except ConfigError as e:
        raise cli.UserError(f"config error: {e}") from e
    with tqdm(total=len(grid_points()) * args.episodes, desc="grid", unit="ep") as bar:
        table = grid_search(cfg, args.episodes, args.seed, progress=bar.update)
    best = table.iloc[0]
    fields = [f.name for f in dataclasses.fields(BaselineParams)]
    args.out = args.out or files.fresh_folder("baseline") / "grid_best.json"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    files.write_text(args.out, json.dumps({"params": {k: float(best[k]) for k in fields},
                                    "total_reward": float(best["total_reward"]), "preset": args.preset,
                                    "behaviour": args.behaviour, "episodes": args.episodes,
                                    "first_seed": args.seed, "invocation": invocation}, indent=2) + "\n")
    with files.replacing(args.out.with_suffix(".csv")) as tmp:
        table.to_csv(tmp, index=False)
    print(table.head(10).to_string())
    print(f"best: {dict((k, float(best[k])) for k in fields[:4])} total reward {best['total_reward']:.4f}")
    print(f"wrote {args.out} and {args.out.with_suffix('.csv')}")


if __name__ == "__main__":
    cli.run(main)
