"""The compiled engine's flight: ``wildsim.flight.kinematics.KinematicFlight.move`` on the flat ground as one numba
kernel, operation for operation the reference's (``Simulator(..., engine="numba")``, docs/speed.md)."""

from __future__ import annotations

import numpy as np

from wildsim.core.jit import kernel
from wildsim.flight.kinematics import KinematicFlight


@kernel
def _move(pos, yaw, u, speed, theta, wind, dt, z_min, z_max, yaw_rate):
    n_e, n_d = speed.shape
    v_cmd = np.empty((n_e, n_d, 3))
    new_pos = np.empty((n_e, n_d, 3))
    vel = np.empty((n_e, n_d, 3))
    new_yaw = np.empty((n_e, n_d))
    saturated = np.empty((n_e, n_d), np.bool_)
    for e in range(n_e):
        for d in range(n_d):
            for i in range(3):
                v_cmd[e, d, i] = speed[e, d] * u[e, d, i]
                new_pos[e, d, i] = pos[e, d, i] + (v_cmd[e, d, i] + wind[e, i]) * dt
            z = new_pos[e, d, 2]
            clamped = min(max(z, 0.0 + z_min[e, d]), 0.0 + z_max[e, d])  # the flat ground's height, 0
            saturated[e, d] = clamped != z
            new_pos[e, d, 2] = clamped
            for i in range(3):
                vel[e, d, i] = (new_pos[e, d, i] - pos[e, d, i]) / dt
            new_yaw[e, d] = (yaw[e, d] + yaw_rate[e, d] * theta[e, d] + np.pi) % (2.0 * np.pi) - np.pi
    return new_pos, vel, new_yaw, saturated, v_cmd


def move(flight: KinematicFlight, dr, u: np.ndarray, speed: np.ndarray, theta: np.ndarray, wind: np.ndarray
         ) -> dict:
    """``flight.move(dr, u, speed, theta, wind)`` of a ``KinematicFlight`` over the flat ground, compiled: the same
    writes to ``dr`` and the same flags."""
    if flight.ground.enabled:
        raise ValueError("compiled kinematic move: the flat ground only; a terrain flies by KinematicFlight.move")
    dr.pos, dr.vel, dr.yaw, saturated, v_cmd = _move(dr.pos, dr.yaw, u, speed, theta, wind, flight.dt, flight.z_min,
                                                     flight.z_max, flight.yaw_rate)
    return {"command_saturated": saturated, "thrust_saturated": flight._no_saturation,
            "physics_failure": flight._no_failure, "velocity_command": v_cmd}
