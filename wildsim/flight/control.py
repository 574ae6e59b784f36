"""The dynamic drone's controller, as pure functions over batched arrays (N drones, N = envs x drones).

Beneath the paper's action (camera-frame direction, speed, camera yaw):

1. ``limit_command``: the commanded ground velocity, scaled (direction kept) to the horizontal, climb and descent
   limits; ``altitude_limit`` then bounds its vertical part near the floor and ceiling, at every update;
2. ``acceleration``: PI on the velocity error plus the drag of the current velocity, limited in tilt and in
   vertical acceleration, with conditional integration (the integral is frozen while the output saturates);
3. ``attitude_target``: desired body z axis along the thrust vector, body x towards the commanded yaw, and the
   collective thrust (the thrust vector projected on the current body z axis);
4. ``attitude_torque``: PD on the rotation error of Lee et al. (2010), e_R = (R_d^T R - R^T R_d)^v / 2;
5. ``allocate``: rotor thrusts from [thrust; torques] through the inverse mixer, saturating in priority order:
   roll and pitch are kept, the collective gives way, yaw torque is scaled down last;
6. ``gimbal_target``: the gimbal servo angle that turns the camera's view heading to the commanded yaw; for a
   two-axis gimbal ``two_axis_targets`` (yaw and pitch that hold the nominal view whatever the airframe's attitude)
   and ``rate_servo`` (the rate command of a rate-limited servo).

Units: m, s, rad, N, N m. Frames: world (x, y, z up) unless a name says body.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Gains:
    """Controller constants as arrays for the hot path (from ``DynamicsConfig`` and the ``Airframe``)."""

    kp: float  # 1/s
    ki: float  # 1/s^2
    integral_max: float  # m/s^2
    tilt_tan: float  # tan(tilt_max)
    accel_up: float  # m/s^2
    accel_down: float  # m/s^2
    drag: np.ndarray  # (3,) N s^2/m^2 / kg: drag acceleration per (m/s)^2, axes x, y, z (0: no feed-forward)
    k_rot: np.ndarray  # (3,) N m/rad, attitude stiffness per body axis
    k_rate: np.ndarray  # (3,) N m s/rad, rate damping per body axis
    mass: float  # kg
    gravity: float  # m/s^2
    mixer_inv: np.ndarray  # (4, 4)
    thrust_max: np.ndarray  # (4,) N


def make_gains(dyn, airframe) -> Gains:
    """``Gains`` from a ``DynamicsConfig`` and an ``Airframe`` (natural frequencies times the inertia)."""
    w = np.array([dyn.att_omega, dyn.att_omega, dyn.yaw_omega])
    z = np.array([dyn.att_zeta, dyn.att_zeta, dyn.yaw_zeta])
    return Gains(kp=dyn.vel_kp, ki=dyn.vel_ki, integral_max=dyn.integral_max,
                 tilt_tan=float(np.tan(np.radians(dyn.tilt_max_deg))), accel_up=dyn.accel_up,
                 accel_down=dyn.accel_down,
                 drag=airframe.drag / airframe.mass * (1.0 if dyn.drag_feedforward else 0.0),
                 k_rot=w * w * airframe.inertia, k_rate=2.0 * z * w * airframe.inertia, mass=airframe.mass,
                 gravity=airframe.gravity, mixer_inv=airframe.mixer_inv, thrust_max=airframe.thrust_max)


def _norm(x: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("...i,...i->...", x, x))


def limit_command(v: np.ndarray, max_speed: float, max_climb: float, max_descent: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Scale commanded velocities (N, 3) so that horizontal speed <= max_speed, climb <= max_climb and
    descent <= max_descent, keeping their direction; returns (limited (N, 3), saturated (N,))."""
    h = np.sqrt(v[:, 0] ** 2 + v[:, 1] ** 2)
    vz = v[:, 2]
    with np.errstate(divide="ignore"):
        scale = np.minimum(np.minimum(1.0, max_speed / h),
                           np.where(vz > 0.0, max_climb / vz, np.where(vz < 0.0, -max_descent / vz, 1.0)))
    saturated = scale < 1.0
    return v * scale[:, None], saturated


def envelope_command(u: np.ndarray, speed: np.ndarray, v_max: np.ndarray, max_speed: float, max_climb: float,
                     max_descent: float) -> np.ndarray:
    """Velocity commands (N, 3) for unit directions ``u`` (N, 3) and action speeds ``speed`` (N,) in [0, v_max]:
    the action's speed range mapped onto the envelope, ``limit_command(v_max u) * speed / v_max``, so the fastest
    action is the fastest command the limits allow in that direction and no command saturates."""
    full, _ = limit_command(u * v_max[:, None], max_speed, max_climb, max_descent)
    return full * (speed / np.maximum(v_max, 1e-12))[:, None]


def altitude_limit(vz: np.ndarray, z: np.ndarray, z_floor: np.ndarray, z_ceiling: np.ndarray, gain: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Vertical speed commands (N,) bounded to [gain (z_floor - z), gain (z_ceiling - z)]; and which changed."""
    out = np.minimum(np.maximum(vz, gain * (z_floor - z)), gain * (z_ceiling - z))
    return out, out != vz


def acceleration(v_cmd: np.ndarray, vel: np.ndarray, integral: np.ndarray, g: Gains, dt: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Desired acceleration (N, 3), the updated integral term (N, 3) and whether the output saturated (N,).

    a = kp e + I + drag(v), e = v_cmd - v; a_z in [-accel_down, accel_up]; |a_xy| <= (g + a_z) tan(tilt_max)
    (the thrust vector's tilt limit). I <- clip(I + ki e dt, +-integral_max), only where a did not saturate.
    """
    e = v_cmd - vel
    speed = _norm(vel)
    a = g.kp * e + integral + g.drag * (speed[:, None] * vel)
    az = np.minimum(np.maximum(a[:, 2], -g.accel_down), g.accel_up)
    sat = az != a[:, 2]
    h = np.sqrt(a[:, 0] ** 2 + a[:, 1] ** 2)
    h_max = (g.gravity + az) * g.tilt_tan
    over = h > h_max
    k = np.where(over, h_max / np.maximum(h, 1e-12), 1.0)
    out = np.empty_like(a)
    out[:, 0] = a[:, 0] * k
    out[:, 1] = a[:, 1] * k
    out[:, 2] = az
    sat |= over
    step = np.where(sat[:, None], 0.0, g.ki * dt * e)
    new_integral = np.minimum(np.maximum(integral + step, -g.integral_max), g.integral_max)
    return out, new_integral, sat


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (w, x, y, z) -> (N, 3, 3) rotation matrices (body to world)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    r = np.empty((q.shape[0], 3, 3))
    r[:, 0, 0] = 1 - 2 * (y * y + z * z)
    r[:, 0, 1] = 2 * (x * y - w * z)
    r[:, 0, 2] = 2 * (x * z + w * y)
    r[:, 1, 0] = 2 * (x * y + w * z)
    r[:, 1, 1] = 1 - 2 * (x * x + z * z)
    r[:, 1, 2] = 2 * (y * z - w * x)
    r[:, 2, 0] = 2 * (x * z - w * y)
    r[:, 2, 1] = 2 * (y * z + w * x)
    r[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def attitude_target(accel: np.ndarray, yaw: np.ndarray, rot: np.ndarray, g: Gains) -> tuple[np.ndarray, np.ndarray]:
    """Desired rotation (N, 3, 3) and collective thrust (N,) N for a desired acceleration and airframe yaw (N,).

    b3 = unit(m (a + g z)), b2 = unit(b3 x c1) with c1 = (cos yaw, sin yaw, 0), b1 = b2 x b3 (written out: numpy's
    cross is slow on short axes).
    """
    fx, fy, fz = g.mass * accel[:, 0], g.mass * accel[:, 1], g.mass * (accel[:, 2] + g.gravity)
    inv = 1.0 / np.sqrt(fx * fx + fy * fy + fz * fz)
    b3x, b3y, b3z = fx * inv, fy * inv, fz * inv
    c, s = np.cos(yaw), np.sin(yaw)
    b2x, b2y, b2z = -b3z * s, b3z * c, b3x * s - b3y * c
    inv2 = 1.0 / np.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
    b2x, b2y, b2z = b2x * inv2, b2y * inv2, b2z * inv2
    r_des = np.empty(rot.shape)
    r_des[:, 0, 0] = b2y * b3z - b2z * b3y
    r_des[:, 1, 0] = b2z * b3x - b2x * b3z
    r_des[:, 2, 0] = b2x * b3y - b2y * b3x
    r_des[:, 0, 1], r_des[:, 1, 1], r_des[:, 2, 1] = b2x, b2y, b2z
    r_des[:, 0, 2], r_des[:, 1, 2], r_des[:, 2, 2] = b3x, b3y, b3z
    thrust = fx * rot[:, 0, 2] + fy * rot[:, 1, 2] + fz * rot[:, 2, 2]
    return r_des, np.maximum(thrust, 0.0)


def attitude_torque(rot: np.ndarray, omega: np.ndarray, r_des: np.ndarray, g: Gains) -> np.ndarray:
    """Body torques (N, 3): -k_rot e_R - k_rate omega, omega the body rates (N, 3) rad/s."""
    m = np.matmul(r_des.transpose(0, 2, 1), rot)  # R_d^T R
    e = np.empty(omega.shape)
    e[:, 0] = m[:, 2, 1] - m[:, 1, 2]
    e[:, 1] = m[:, 0, 2] - m[:, 2, 0]
    e[:, 2] = m[:, 1, 0] - m[:, 0, 1]
    return (-0.5 * g.k_rot) * e - g.k_rate * omega


def _min4(a: np.ndarray) -> np.ndarray:
    """Row minimum of (k, 4), keeping a (k, 1) axis (numpy's reductions over a short axis are slow)."""
    return np.minimum(np.minimum(a[:, 0:1], a[:, 1:2]), np.minimum(a[:, 2:3], a[:, 3:4]))


def _max4(a: np.ndarray) -> np.ndarray:
    return np.maximum(np.maximum(a[:, 0:1], a[:, 1:2]), np.maximum(a[:, 2:3], a[:, 3:4]))


def allocate(thrust: np.ndarray, torque: np.ndarray, g: Gains) -> tuple[np.ndarray, np.ndarray]:
    """Rotor thrusts (N, 4) within [0, thrust_max] for collective thrust (N,) and body torques (N, 3).

    Where the exact inverse fits, it is the answer. Elsewhere, in priority order: (1) roll and pitch torques are
    kept, scaled down only if the rotors' range cannot hold them; (2) the collective is moved as little as possible
    to fit; (3) the yaw torque is scaled by the largest factor in [0, 1] that keeps every rotor in range. Returns
    the thrusts and whether anything was given up (N,).
    """
    fmax = g.thrust_max
    wrench = np.empty((thrust.shape[0], 4))
    wrench[:, 0] = thrust
    wrench[:, 1:] = torque
    f = wrench @ g.mixer_inv.T
    if f.min() >= 0.0 and (f <= fmax).all():  # the common case, with whole-array reductions only
        return f, np.zeros(f.shape[0], bool)
    saturated = ((_min4(f) < 0.0) | (_max4(f - fmax) > 0.0))[:, 0]
    bad = np.nonzero(saturated)[0]
    f[bad] = _allocate_saturated(wrench[bad], g)
    return f, saturated


def _allocate_saturated(wrench: np.ndarray, g: Gains) -> np.ndarray:
    """The prioritised allocation of ``allocate`` for wrenches (k, 4) whose exact inverse leaves the range."""
    fmax = g.thrust_max
    room = fmax.min()
    base = wrench[:, :3] @ g.mixer_inv[:, :3].T  # thrust, roll and pitch (k, 4)
    yaw = wrench[:, 3:4] * g.mixer_inv[:, 3]  # the yaw part (k, 4)
    mean = (base[:, 0:1] + base[:, 1:2] + base[:, 2:3] + base[:, 3:4]) * 0.25
    diff = base - mean
    lo, hi = _min4(diff), _max4(diff)
    k = np.minimum(1.0, room / np.maximum(hi - lo, 1e-12))  # (1) keep roll and pitch if the range allows
    f0 = np.minimum(np.maximum(mean, -k * lo), room - k * hi) + k * diff  # (2) collective moved to fit
    head = np.where(yaw > 0.0, fmax - f0, f0)  # (3) room left in the direction yaw pushes each rotor
    ratio = head / np.maximum(np.abs(yaw), 1e-300)
    scale = np.minimum(np.maximum(_min4(ratio), 0.0), 1.0)
    return np.minimum(np.maximum(f0 + scale * yaw, 0.0), fmax)


def view_heading(rot: np.ndarray, gimbal: np.ndarray, view_local: np.ndarray) -> np.ndarray:
    """Heading (N,) rad of the camera's view direction: airframe rotation (N, 3, 3), gimbal angles (N,) and the
    view direction (3,) in the gimbal frame at zero angle."""
    c, s = np.cos(gimbal), np.sin(gimbal)
    vx = c * view_local[0] - s * view_local[1]
    vy = s * view_local[0] + c * view_local[1]
    wx = rot[:, 0, 0] * vx + rot[:, 0, 1] * vy + rot[:, 0, 2] * view_local[2]
    wy = rot[:, 1, 0] * vx + rot[:, 1, 1] * vy + rot[:, 1, 2] * view_local[2]
    return np.arctan2(wy, wx)


def gimbal_target(gimbal: np.ndarray, heading: np.ndarray, yaw_ref: np.ndarray) -> np.ndarray:
    """Servo angle (N,) turning the view heading to ``yaw_ref`` the short way round (the gimbal turns freely)."""
    return gimbal + (yaw_ref - heading + np.pi) % (2.0 * np.pi) - np.pi


def two_axis_targets(rot: np.ndarray, yaw_ref: np.ndarray, pitch: float, yaw_now: np.ndarray, depression: float,
                     pitch_sign: float, pitch_range: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Yaw and pitch angles (N,), rad, of a two-axis gimbal (a yaw hinge about the airframe's z axis carrying a pitch
    hinge about its own y axis) that point the camera along heading ``yaw_ref`` (N,) at ``pitch`` rad below the
    horizon, exactly, whatever the airframe's attitude ``rot`` (N, 3, 3).

    The camera's view at zero angles lies in the gimbal's x-z plane, ``depression`` rad below its x axis; a pitch
    angle q turns it by ``pitch_sign * q`` further down; a yaw angle turns it about the airframe's z axis. So the
    desired view in body axes, b = R^T (cos p cos y, cos p sin y, -sin p), gives yaw = atan2(b_y, b_x) (the short
    way round from ``yaw_now``: the yaw hinge turns freely) and pitch = pitch_sign (asin(-b_z) - depression),
    clipped to the pitch hinge's ``pitch_range``.
    """
    cp = np.cos(pitch)
    want = np.stack([cp * np.cos(yaw_ref), cp * np.sin(yaw_ref), np.full_like(yaw_ref, -np.sin(pitch))], -1)
    b = np.einsum("nji,nj->ni", rot, want)  # R^T d
    yaw = yaw_now + (np.arctan2(b[:, 1], b[:, 0]) - yaw_now + np.pi) % (2.0 * np.pi) - np.pi
    q = pitch_sign * (np.arcsin(np.clip(-b[:, 2], -1.0, 1.0)) - depression)
    return yaw, np.clip(q, pitch_range[0], pitch_range[1])


def rate_servo(target: np.ndarray, setpoint: np.ndarray, dt: float, rate_max: float) -> np.ndarray:
    """Rate command (N,) rad/s of an integrated-velocity servo whose set point ``setpoint`` (N,) should reach
    ``target`` (N,) in one control period ``dt`` s, limited to +-``rate_max`` (the gimbal's rate limit)."""
    return np.clip((target - setpoint) / dt, -rate_max, rate_max)
