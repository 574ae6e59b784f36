"""The kinematic fidelity: the paper's holonomic drone, moved at its commanded velocity plus the wind.

A *flight* is the part of a ``Simulator`` step that moves the drones and says where their cameras look; the
simulator picks one at construction (``cfg.fidelity``) and never branches on it inside ``step``. Every
flight has the same methods:

* ``reset(ids, pos, yaw)``: start envs ``ids`` with drones at rest at ``pos`` (n, D, 3), camera yaw (n, D);
* ``move(dr, u, speed, theta, wind)``: advance one env step from the decoded action (world unit directions
  ``u`` (E, D, 3), speeds (E, D), camera yaw commands (E, D) rad) and the wind (E, 3); writes the drones'
  ``pos``, ``vel`` and ``yaw`` in ``dr`` (``wildsim.sim.DroneState``) and returns the step's flags: (E, D)
  ``command_saturated`` and ``thrust_saturated``, (E,) ``physics_failure``, and the (E, D, 3)
  ``velocity_command`` it flew;
* ``frames(ids, dr)``: camera axes (n, D, 3, 3) used for sensing, and the frame (n, D, 3, 3) the next action's
  direction is read in;
* ``quat(dr)`` (E, D, 4) airframe orientations and ``gimbal()`` (E, D) gimbal angles, for rendering;
* ``yaw_reference(dr)`` (E, D): where the camera is commanded to look; ``get_state()`` / ``set_state()``.
"""

from __future__ import annotations

import numpy as np

from wildsim.geometry import camera_axes, yaw_quat
from wildsim.terrain import ground_height


class KinematicFlight:
    """``x <- x + (v u + wind) dt``, altitude above the ground clamped to [z_min, z_max]; yaw <- yaw + rate theta.

    Args:
      n_envs, n_drones: sizes. dt: env step, s. pitch: camera pitch, rad.
      z_min, z_max, yaw_rate: (E, D) per-drone constants at full shape (hot path: same-shape operands).
    """

    def __init__(self, n_envs: int, n_drones: int, dt: float, pitch: float, z_min: np.ndarray, z_max: np.ndarray,
                 yaw_rate: np.ndarray):
        self.dt, self.pitch = dt, pitch
        self.z_min, self.z_max, self.yaw_rate = z_min, z_max, yaw_rate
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
        ground = ground_height(new_pos[..., :2])  # (E, D) m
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
