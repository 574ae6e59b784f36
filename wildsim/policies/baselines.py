"""The rule-based baseline: a camera-frame stand-off controller (``parameters.md``, Rule-based baseline).

Target visible (normalised distance ``dn``, offsets ``v``, ``h`` from the observation):
``forward = clip(k_f sz(dn - ratio))``, ``up = clip(k_u sz(v))``, ``yaw = clip(k_y sz(h))`` with the dead
zone ``sz(x) = x (1 - exp(-(|x| / 0.01)^2))``; direction ``(forward, 0, up)``, speed
``a_v = 2 clip(|(forward, up)|, 0, 1) - 1``. Target not visible: search by holding 0.3 x 150 = 45 m
altitude (the up command is the altitude error times ``k_u``), forward 0, yaw command 0.25.

Fleets (``fleet_act``; ``policy(cfg)`` picks it for any fleet size): each drone keeps that controller on its own
target, at a stand-off that the drones sharing the target choose together (``team_stand_off``: the nearest common
fraction of their view ranges at which their aggregated disturbance stays within a budget below the avoid threshold,
and never nearer than ``ratio``), and adds a lateral camera-frame command that circles the target to the drone's own
stand-off bearing (the drones sharing a target spread evenly around it, in their circular order:
``stand_off_bearing_error``) and a repulsion from every other drone within the drone-drone proximity radius. Where
the budget asks for no more than ``ratio`` (one paper-single drone: always), the actions are ``act``'s, bit for bit.

In dynamic fidelity a single drone flies ``airframe_act`` instead (``policy`` picks it): the same stand-off,
commanded within what the quadrotor can track (its speed and acceleration limits and response time, read from the
airframe and its controller's config) and with the camera's real pitch accounted for; the kinematic baseline is
untouched.

The 189-point grid search over (ratio, k_f, k_u, k_y) is ``grid_search`` (the command: ``python -m
wildsim.tools.baseline_grid --help``).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wildsim.config import DisturbanceConfig
from wildsim.sim.simulator import ANIMAL_FEATURES, ObsLayout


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
    vis = tgt[..., f["visible"]] > 0.0  # 0/1, or the visible fraction (sensing.line_of_sight): any of it seen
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
    """The fleet baseline's extra gains and its stand-off rule (``fleet_act``); the single-drone gains stay in
    ``BaselineParams``."""

    # Lateral command per rad of stand-off bearing error (full speed beyond 14 deg). A proportional command lags
    # an animal crossing at speed V by V / (k_lateral v_max) rad per drone: 4 deg at 6 m/s with a 20 m/s D2.
    k_lateral: float = 4.0
    k_repel: float = 1.0  # repulsion command at zero distance from another drone, falling linearly to 0 at ...
    repel_radius: float | None = None  # m, ... this distance (None: the env's ``reward.prox_drone_radius``, 60 m)
    min_xy: float = 5.0  # m, a drone this close horizontally to the animal has no bearing around it
    # The drones sharing a target stand off far enough that their aggregated worst-case disturbance
    # (``team_stand_off``) is at most this fraction of the avoid threshold: a margin for what the worst case leaves
    # out (a drone closing in on the animal while it holds its stand-off, g_head).
    disturbance_budget: float = 0.6
    max_ratio: float = 0.85  # the farthest stand-off, as a fraction of a drone's view range (the target stays in view)

    def validate(self) -> FleetParams:
        if self.repel_radius is not None and not self.repel_radius > 0.0:
            raise ValueError(f"FleetParams.repel_radius must be > 0, got {self.repel_radius}")
        if not 0.0 < self.disturbance_budget <= 1.0:
            raise ValueError(f"FleetParams.disturbance_budget must be in (0, 1], got {self.disturbance_budget}")
        if not 0.0 < self.max_ratio <= 1.0:
            raise ValueError(f"FleetParams.max_ratio must be in (0, 1], got {self.max_ratio}")
        return self


@dataclass(frozen=True)
class FleetScales:
    """The env constants the baseline reads the observation back with (in metres) and plans its stand-off by."""

    max_range: float  # m, the fleet's largest view range (the observation's ``range`` is range / this)
    other_scale: float  # m, ``observation.other_drone_scale`` (other drones' relative positions are / this)
    type_ranges: tuple[float, ...] = ()  # m, the view range of each drone type of the fleet ...
    type_multipliers: tuple[float, ...] = ()  # ... and its disturbance multiplier (a drone's type: by its range)
    tau_avoid: float = 0.5  # the animal avoids above this disturbance (``response.tau_avoid``)
    disturbance: DisturbanceConfig = DisturbanceConfig()

    @staticmethod
    def of(cfg) -> FleetScales:
        types = {t.view_range: t.multiplier for t in cfg.drones}
        if len(types) != len({(t.view_range, t.multiplier) for t in cfg.drones}):
            raise ValueError("the fleet baseline tells drone types apart by their view range; these types share one "
                             "with different multipliers: "
                             + ", ".join(f"{t.name} {t.view_range:g} m x{t.multiplier:g}" for t in cfg.drones))
        return FleetScales(max(t.view_range for t in cfg.drones), cfg.observation.other_drone_scale,
                           tuple(types), tuple(types.values()), cfg.response.tau_avoid, cfg.disturbance)

    def multipliers(self, view_range: np.ndarray) -> np.ndarray:
        """(...) the disturbance multiplier of the drone type with the nearest view range to (...) ``view_range``, m."""
        ranges = np.asarray(self.type_ranges)
        nearest = np.argmin(np.abs(view_range[..., None] - ranges), axis=-1)
        return np.asarray(self.type_multipliers)[nearest]


def team_stand_off(target: np.ndarray, n_animals: int, view_range: np.ndarray, pitch: np.ndarray,
                   multiplier: np.ndarray, budget: float, cfg: DisturbanceConfig, max_ratio: float,
                   iterations: int = 24) -> np.ndarray:
    """(..., D) for each drone, the nearest common fraction ``rho`` of their view ranges at which the drones sharing
    its target disturb that animal by at most ``budget`` together, in the worst case of the disturbance model;
    ``max_ratio`` where no fraction up to it does.

    Drone j of a team stands at ``rho * view_range[j]`` along its camera's centre line (elevation ``pitch[j]``:
    the baseline centres its target), hovering (no approach term), on the animal's axis (the axis term at its
    largest); the team's disturbance is the paper's aggregation ``1 - prod(1 - delta_j)``, which falls as ``rho``
    grows, so each animal's ``rho`` is found by bisection (``iterations`` halvings of ``[0, max_ratio]``).

    Args:
      target: (..., D) int, each drone's target animal, in ``[0, n_animals)``.
      view_range: (..., D) m. pitch: (..., D) rad, the camera's depression below the horizontal.
      multiplier: (..., D) each drone's disturbance multiplier. budget: the team's disturbance, in [0, 1].
    """
    from wildsim.task import disturbance

    team = target[..., None, :] == np.arange(n_animals)[:, None]  # (..., A, D) drone d is on animal a's team
    lo = np.zeros(team.shape[:-1])  # (..., A)
    hi = np.full(team.shape[:-1], float(max_ratio))
    centre = np.stack([np.cos(pitch), np.zeros_like(pitch), np.sin(pitch)], -1)  # (..., D, 3) animal -> drone, unit
    still = np.zeros_like(centre)
    heading = np.broadcast_to(np.array([1.0, 0.0, 0.0]), centre.shape)  # along rel_xy: the axis term at its largest
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)  # (..., A) each animal's trial fraction
        at = np.take_along_axis(mid, target, axis=-1)  # (..., D) each drone's, its target's
        delta = disturbance.pairwise((at * view_range)[..., None] * centre, still, heading, cfg, multiplier)
        total = 1.0 - np.prod(np.where(team, 1.0 - delta[..., None, :], 1.0), axis=-1)  # (..., A)
        ok = total <= budget
        hi = np.where(ok, mid, hi)
        lo = np.where(ok, lo, mid)
    return np.take_along_axis(hi, target, axis=-1)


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
              params: BaselineParams | dict[str, np.ndarray] = BaselineParams(), fleet: FleetParams = FleetParams(),
              memo: dict | None = None) -> np.ndarray:
    """Fleet baseline actions for a batch: the single-drone stand-off controller (``act``) on each drone's own
    target, plus a lateral command that circles the target to the drone's own stand-off bearing
    (``stand_off_bearing_error``) and a repulsion from other drones within ``fleet.repel_radius``.

    Everything is read from the (E, D, obs) batch: each drone's target (its ``is_target`` flags), the target's
    position from the drone's distance and angles, the others' positions from their camera-frame offsets, all
    turned into world vectors with the camera axes rebuilt from the view direction. With one drone the actions
    are ``act``'s, bit for bit.

    Args:
      obs: (E, D, obs) observations. layout: their layout. scales: the env's normalising constants.
      params: the single-drone gains. fleet: the lateral and repulsion gains and the stand-off rule.
      memo: a dict kept between calls (``policy`` keeps one), where the last stand-off is remembered with what it
        was computed from: the teams, ranges and camera pitches rarely change from one step to the next.
    Returns:
      (E, D, 5) actions in [-1, 1].
    """
    obs = np.asarray(obs, dtype=np.float64)
    e, d = obs.shape[:2]
    lay = ObsLayout
    target = np.argmax(layout.animal_blocks(obs)[..., lay.IS_TARGET], axis=-1)  # (E, D)
    p = _as_dict(params)
    view_range = obs[..., layout.index("range")] * scales.max_range  # (E, D) m
    pitch = np.arcsin(np.clip(-obs[..., lay.VIEW][..., 2], 0.0, 1.0))  # (E, D) rad below the horizontal
    key = (target.tobytes(), view_range.tobytes(), pitch.tobytes())
    if memo is not None and memo.get("key") == key:
        rho = memo["rho"]
    else:
        rho = team_stand_off(target, layout.n_animals, view_range, pitch, scales.multipliers(view_range),
                             fleet.disturbance_budget * scales.tau_avoid, scales.disturbance, fleet.max_ratio)
        if memo is not None:
            memo.update(key=key, rho=rho)
    p = p | {"ratio": np.maximum(p["ratio"], rho)}  # where the budget asks for less: the ratio itself, bit for bit
    fwd, up, yaw, tgt = _stand_off(obs, layout, p)
    if d == 1:
        return _compose(fwd, np.zeros_like(fwd), up, yaw)
    axes = camera_axes_from_view(obs[..., lay.VIEW])  # (E, D, 3, 3)
    r, pos = fleet_offsets(obs, layout, scales, axes)
    q = (pos - r[:, :, None, :])[..., :2]  # (E, D, D, 2) [i, j]: drone i's target -> drone j, horizontal, m
    qn = np.linalg.norm(q, axis=-1)
    bearing = np.arctan2(q[..., 1], q[..., 0])  # (E, D, D) rad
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


@dataclass(frozen=True)
class AirframeParams:
    """The airframe-aware baseline's planning margins (``airframe_act``); every limit itself is the airframe's
    (``wildsim.flight.dynamics.Envelope``)."""

    accel_fraction: float = 0.5  # the approach profile brakes at this fraction of the envelope's smallest acceleration
    gain_fraction: float = 0.25  # m/s per m of error, as a fraction of 1 / response_time (1/4: no overshoot for a
    #   first-order velocity response under a proportional position loop)

    def validate(self) -> AirframeParams:
        for name in ("accel_fraction", "gain_fraction"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"AirframeParams.{name} must be in (0, 1], got {getattr(self, name)}")
        return self


@dataclass(frozen=True)
class AirframeScales:
    """What ``airframe_act`` reads the observation back with and plans by: the dynamic drone's ``Envelope`` and the
    env's normalising constants."""

    envelope: object  # wildsim.flight.dynamics.Envelope
    max_range: float  # m, the observation's ``range`` is view range / this
    z_max: float  # m, the observation's ``altitude`` is height / this
    v_min: float  # m/s, the action's speed range (the drone type's)
    v_max: float

    @staticmethod
    def of(cfg) -> AirframeScales:
        from wildsim.flight.dynamics import envelope

        if cfg.n_drones != 1:
            raise ValueError(f"the airframe-aware baseline flies one drone; this env has {cfg.n_drones}")
        t = cfg.drones[0]
        return AirframeScales(envelope(cfg), t.view_range, t.z_max, t.v_min, t.v_max)


def approach(error: np.ndarray, gain: float, accel: float, v_max: float) -> np.ndarray:
    """Speed (m/s, signed like ``error``) that closes a distance ``error`` (m) and can still stop at it: the least of
    ``gain |error|`` (the proportional loop near the goal), ``sqrt(2 accel |error|)`` (braking at ``accel``) and
    ``v_max``."""
    e = np.abs(error)
    return np.sign(error) * np.minimum(np.minimum(gain * e, np.sqrt(2.0 * accel * e)), v_max)


def airframe_act(obs: np.ndarray, layout: ObsLayout, scales: AirframeScales,
                 params: BaselineParams = BaselineParams(), airframe: AirframeParams = AirframeParams()) -> np.ndarray:
    """Baseline actions (..., 1, 5) for a dynamic drone: the stand-off controller of ``act`` with commands the
    airframe can track, and the camera's real attitude accounted for.

    * Tilt-aware geometry: without a pitch-stabilised gimbal the camera pitches with the airframe, so the target's
      vertical angle is read back into the commanded camera frame (the nominal pitch): ``v - (p - p0)``, ``p`` the
      camera's depression (from the observation's view direction), ``p0`` the nominal one.
    * Speeds from errors in metres: along the view axis ``(d / range - ratio) range``, across it
      ``d tan(v)``; each through ``approach`` with the envelope's response time (gain) and smallest acceleration
      (braking), and the whole camera-frame velocity then scaled, direction kept, into the envelope's horizontal,
      climb and descent limits; searching, the altitude error is closed the same way along the vertical.
    * The yaw command and the dead zones are ``act``'s.
    """
    from wildsim.flight.control import limit_command

    obs = np.asarray(obs, dtype=np.float64)
    env, p, lay = scales.envelope, dataclasses.asdict(params), ObsLayout
    blocks = layout.animal_blocks(obs)
    mine = np.argmax(blocks[..., lay.IS_TARGET], axis=-1)[..., None, None]
    tgt = np.take_along_axis(blocks, mine, axis=-2)[..., 0, :]
    vis = tgt[..., lay.VISIBLE] > 0.0
    half_v = obs[..., layout.index("vfov")] * (np.pi / 2.0)  # rad (vfov / 180 deg -> half in rad)
    view_range = obs[..., layout.index("range")] * scales.max_range  # m
    v = tgt[..., lay.V_ANGLE] * half_v  # rad, in the camera's real frame
    if not env.pitch_stabilised:
        v = v - (np.arcsin(np.clip(-obs[..., lay.VIEW][..., 2], -1.0, 1.0)) - env.camera_pitch)
    dist = tgt[..., lay.DISTANCE] * view_range
    gain = airframe.gain_fraction / env.response_time
    accel = airframe.accel_fraction * min(env.accel_horizontal, env.accel_up, env.accel_down)
    dz = p["dead_zone"]
    fwd = approach(dead_zone(tgt[..., lay.DISTANCE] - p["ratio"], dz) * view_range, gain, accel, env.max_speed)
    up = approach(dist * np.tan(dead_zone(v / half_v, dz) * half_v), gain, accel, env.max_speed)
    yaw = np.clip(p["k_yaw"] * dead_zone(tgt[..., lay.H_ANGLE], dz), -1.0, 1.0)
    c, s_ = np.cos(env.camera_pitch), np.sin(env.camera_pitch)
    climb = approach((p["search_altitude"] - obs[..., layout.index("altitude")]) * scales.z_max, gain, accel,
                     env.max_climb)
    fwd = np.where(vis, fwd, -climb * s_)  # searching: the world vertical in the commanded camera frame
    up = np.where(vis, up, climb * c)
    yaw = np.where(vis, yaw, p["search_yaw"])
    # Camera frame (forward, up) -> horizontal and vertical, limited there with the direction kept.
    world = np.stack([fwd * c + up * s_, np.zeros_like(fwd), up * c - fwd * s_], -1)
    limited, _ = limit_command(world.reshape(-1, 3), env.max_speed, env.max_climb, env.max_descent)
    speed = np.linalg.norm(limited, axis=-1).reshape(fwd.shape)
    k = speed / np.maximum(np.sqrt(fwd * fwd + up * up), 1e-12)
    fwd, up = fwd * k, up * k
    a = _compose(fwd, np.zeros_like(fwd), up, yaw)
    a[..., 3] = np.where(speed > 1e-12, 2.0 * np.clip((speed - scales.v_min) / (scales.v_max - scales.v_min), 0.0, 1.0)
                         - 1.0, -1.0)
    return a


def policy(cfg, params: BaselineParams = BaselineParams(), fleet: FleetParams | dict | None = None,
           airframe: bool | None = None, airframe_params: AirframeParams = AirframeParams()):
    """The baseline as a batched policy ``obs (E, D, obs) -> (E, D, 5)`` for an env of config ``cfg``:
    ``fleet_act`` (its actions are ``act``'s for a drone whose stand-off the budget does not move); ``fleet``: its
    ``FleetParams`` (or their fields as a dict), by default repelling within the env's drone-drone proximity radius
    ``reward.prox_drone_radius``.

    ``airframe``: fly the airframe-aware controller (``airframe_act``, with ``airframe_params``): None (default)
    does so exactly for one drone in dynamic fidelity, so the paper's kinematic baseline is ``act``'s, bit for bit;
    True asks for it (one drone, either fidelity: its limits are the dynamic drone's), False never.
    """
    if airframe is None:
        airframe = cfg.fidelity == "dynamic" and cfg.n_drones == 1
    if airframe:
        scales_a, layout = AirframeScales.of(cfg), ObsLayout(cfg.n_drones, cfg.n_animals)
        airframe_params = airframe_params.validate()
        return lambda obs: airframe_act(obs, layout, scales_a, params, airframe_params)
    layout = ObsLayout(cfg.n_drones, cfg.n_animals)
    scales = FleetScales.of(cfg)
    fleet = FleetParams(**fleet) if isinstance(fleet, dict) else (fleet or FleetParams())
    if fleet.repel_radius is None:
        fleet = dataclasses.replace(fleet, repel_radius=cfg.reward.prox_drone_radius)
    fleet = fleet.validate()
    memo: dict = {}
    return lambda obs: fleet_act(obs, layout, scales, params, fleet, memo)


def grid_search(cfg, episodes: int = 10, first_seed: int = 42, points: list[BaselineParams] | None = None,
                progress=None):
    """Score every grid point on the same ``episodes`` seeds; returns a DataFrame sorted best first.

    All points x episodes run as one batch (each env carries its point's gains as arrays).
    """
    import pandas as pd

    from wildsim.sim.evaluation import METRICS
    from wildsim.sim.rollout import first_episodes
    from wildsim.sim.simulator import Simulator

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
