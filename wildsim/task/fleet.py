"""The drone fleet's constants and the action: per-drone constants unpacked from the config once, and the pure
functions that check and decode an (E, D, ACTION_SIZE) action.

Action entries (``ACTION_SIZE`` of them, each in [-1, 1], values outside clipped): direction ``(fwd, lat, up)`` in
the camera frame (normalised; zero hovers), speed ``a_v`` mapped to [v_min, v_max], camera yaw command ``a_theta``
times theta_max.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from wildsim.config import EnvConfig
from wildsim.core.geometry import norm

ACTION_SIZE = 5
"""Entries of one drone's action: forward, lateral, up (camera frame, a direction), speed, camera yaw rate."""
DIRECTION = slice(0, 3)  # action entries: direction (fwd, lat, up), camera frame
SPEED = 3  # action entry: speed command
YAW = 4  # action entry: camera yaw command


@dataclass(frozen=True)
class FullShape:
    """Per-drone constants broadcast to a full (E, D) or (E, D, A) shape: same-shape operands take numpy's fast
    loops, broadcasting ones its slower iterator (hot path)."""

    half_hfov: np.ndarray  # rad
    half_vfov: np.ndarray  # rad
    range: np.ndarray  # m, view range


@dataclass(frozen=True)
class FullShapeED(FullShape):
    """The (E, D) constants."""

    v_min: np.ndarray  # m/s
    v_span: np.ndarray  # m/s, v_max - v_min
    v_max: np.ndarray  # m/s
    theta_max: np.ndarray  # rad, camera yaw command at a_theta = 1
    yaw_rate: np.ndarray  # camera yaw smoothing gain
    z_min: np.ndarray  # m above the ground
    z_max: np.ndarray  # m above the ground


@dataclass(frozen=True)
class DroneConstants:
    """The fleet's per-drone constants, (D,) each, and the same at full shape (``ed`` (E, D), ``eda`` (E, D, A))."""

    half_hfov: np.ndarray  # (D,) rad
    half_vfov: np.ndarray  # (D,) rad
    view_range: np.ndarray  # (D,) m
    z_max: np.ndarray  # (D,) m above the ground
    multiplier: np.ndarray  # (D,) disturbance multiplier
    spawn_min: np.ndarray  # (D,) m, spawn distance from the target
    spawn_max: np.ndarray  # (D,) m
    ed: FullShapeED
    eda: FullShape
    by_type: FullShapeED  # the (D,) values of ``ed``'s fields, drone type k of the config at index k


def _full(v, shape: tuple) -> np.ndarray:
    """``v`` broadcast over leading axes to ``shape``, as a contiguous, writable copy."""
    return np.broadcast_to(np.asarray(v, dtype=np.float64), shape).copy()


def drone_constants(cfg: EnvConfig, n_envs: int) -> DroneConstants:
    """Unpack ``cfg.drones`` into per-drone arrays for ``n_envs`` envs."""
    dr = cfg.drones
    e, d, a = n_envs, cfg.n_drones, cfg.n_animals
    half_hfov = np.radians([t.hfov_deg for t in dr]) / 2.0
    half_vfov = np.radians([t.vfov_deg for t in dr]) / 2.0
    view_range = np.array([t.view_range for t in dr])
    v_min = np.array([t.v_min for t in dr])
    v_max = np.array([t.v_max for t in dr])
    z_max = np.array([t.z_max for t in dr])
    by_type = FullShapeED(
        half_hfov=half_hfov, half_vfov=half_vfov, range=view_range, v_min=v_min, v_span=v_max - v_min, v_max=v_max,
        theta_max=np.radians([t.theta_max_deg for t in dr]), yaw_rate=np.array([t.yaw_rate for t in dr]),
        z_min=np.array([t.z_min for t in dr]), z_max=z_max)
    ed = FullShapeED(**{f.name: _full(getattr(by_type, f.name), (e, d)) for f in dataclasses.fields(FullShapeED)})
    eda = FullShape(half_hfov=_full(ed.half_hfov[:, :, None], (e, d, a)),
                    half_vfov=_full(ed.half_vfov[:, :, None], (e, d, a)), range=_full(ed.range[:, :, None], (e, d, a)))
    return DroneConstants(
        half_hfov=half_hfov, half_vfov=half_vfov, view_range=view_range, z_max=z_max,
        multiplier=np.array([t.multiplier for t in dr]), spawn_min=np.array([t.spawn_min for t in dr]),
        spawn_max=np.array([t.spawn_max for t in dr]), ed=ed, eda=eda, by_type=by_type)


def deal(c: DroneConstants, ids: np.ndarray, team: np.ndarray) -> None:
    """Give envs ``ids`` the drone types ``team`` (len(ids), D), indices into the config's drones: their rows of
    ``c.ed`` and ``c.eda`` are rewritten in place (random teams, at each reset)."""
    for f in dataclasses.fields(FullShapeED):
        getattr(c.ed, f.name)[ids] = getattr(c.by_type, f.name)[team]
    for f in dataclasses.fields(FullShape):
        getattr(c.eda, f.name)[ids] = getattr(c.ed, f.name)[ids][..., None]


def check_action(action: np.ndarray, n_envs: int, n_drones: int) -> np.ndarray:
    """(E, D, ACTION_SIZE) float64 clipped to [-1, 1]; a clear error for a wrong shape or NaN/inf.

    With one drone an (E, ACTION_SIZE) action is accepted too."""
    act = np.asarray(action, dtype=np.float64)
    want = (n_envs, n_drones, ACTION_SIZE)
    if act.shape != want:
        if n_drones == 1 and act.shape == (n_envs, ACTION_SIZE):
            act = act[:, None, :]
        else:
            raise ValueError(f"action: expected shape {want} (envs, drones, [fwd, lat, up, speed, yaw])"
                             + (f" or {(n_envs, ACTION_SIZE)}" if n_drones == 1 else "") + f", got {act.shape}")
    if not np.isfinite(act).all():
        bad = np.argwhere(~np.isfinite(act))[0]
        raise ValueError(f"action: non-finite value {act[tuple(bad)]} at index {tuple(int(x) for x in bad)}")
    return np.minimum(np.maximum(act, -1.0), 1.0)


def decode_action(act: np.ndarray, axes: np.ndarray, c: FullShapeED) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World-frame unit direction (E, D, 3) (0 when hovering), speed (E, D) m/s and camera yaw command (E, D) rad.

    Args:
      act: (E, D, ACTION_SIZE) checked action. axes: (E, D, 3, 3) the camera frames the action refers to (rows:
        the camera's axes, world frame). c: the (E, D) drone constants.
    """
    dvec = act[..., DIRECTION]  # (E, D, 3) camera frame
    dn = norm(dvec)
    moving = dn > 1e-9
    u_cam = dvec / np.where(moving, dn, 1.0)[..., None]
    u = np.einsum("edji,edj->edi", axes, u_cam)  # (E, D, 3) world frame; rows of axes are camera axes
    speed = np.where(moving, (act[..., SPEED] + 1.0) * 0.5 * c.v_span + c.v_min, 0.0)
    theta = act[..., YAW] * c.theta_max
    return u, speed, theta
