"""The kinematic fidelity: the paper's holonomic drone, moved at its commanded velocity plus the wind.

It implements ``wildsim.flight.base.Flight`` (the interface every fidelity shares).
"""

from __future__ import annotations

import numpy as np

from wildsim.config import EnvConfig
from wildsim.core.geometry import camera_axes, yaw_quat
from wildsim.world.terrain import ground_of


class KinematicFlight:
    """``x <- x + (v u + wind) dt``, altitude above the ground clamped to [z_min, z_max]; yaw <- yaw + rate theta.

    Args (those of every ``wildsim.flight.base.Flight``):
      cfg: the validated config (``cfg.world.dt`` the env step, s). n_envs: envs. pitch: camera pitch, rad.
      z_min, z_max, yaw_rate: (E, D) per-drone constants at full shape (hot path: same-shape operands).
    """

    still_speed = 1e-9  # m/s: only a drone at rest counts as hovering

    def __init__(self, cfg: EnvConfig, n_envs: int, pitch: float, z_min: np.ndarray, z_max: np.ndarray,
                 yaw_rate: np.ndarray):
        n_drones = cfg.n_drones
        self.dt, self.pitch = cfg.world.dt, pitch
        self.z_min, self.z_max, self.yaw_rate = z_min, z_max, yaw_rate
        self.ground = ground_of(cfg.terrain)
        self._no_failure = np.zeros(n_envs, bool)
        self._no_failure.flags.writeable = False
        self._no_saturation = np.zeros((n_envs, n_drones), bool)
        self._no_saturation.flags.writeable = False

    def reset(self, ids: np.ndarray, pos: np.ndarray, yaw: np.ndarray) -> None:
        """Nothing to do: the simulator's drone state is the whole state."""

    def move(self, dr, u: np.ndarray, speed: np.ndarray, theta: np.ndarray, wind: np.ndarray) -> dict:
        v_cmd = speed[..., None] * u
        new_pos = dr.pos + (v_cmd + wind[:, None, :]) * self.dt
        z = new_pos[..., 2]
        ground = self.ground.height(new_pos[..., :2])  # (E, D) m
        clamped = np.minimum(np.maximum(z, ground + self.z_min), ground + self.z_max)
        saturated = clamped != z
        new_pos[..., 2] = clamped
        dr.vel = (new_pos - dr.pos) / self.dt
        dr.pos = new_pos
        dr.yaw = (dr.yaw + self.yaw_rate * theta + np.pi) % (2.0 * np.pi) - np.pi
        return {"command_saturated": saturated, "thrust_saturated": self._no_saturation,
                "physics_failure": self._no_failure, "velocity_command": v_cmd}

    def frames(self, ids, dr) -> tuple[np.ndarray, np.ndarray]:
        axes = camera_axes(dr.yaw if ids is None else dr.yaw[ids], self.pitch)
        return axes, axes

    def quat(self, dr) -> np.ndarray:
        """Kinematic airframes are level and face their camera yaw (the gimbal stays at 0)."""
        return yaw_quat(dr.yaw)

    def gimbal(self, dr) -> np.ndarray:
        return np.zeros_like(dr.yaw)

    def yaw_reference(self, dr) -> np.ndarray:
        return dr.yaw

    def get_state(self) -> dict:
        return {}

    def set_state(self, state: dict) -> None:
        pass
