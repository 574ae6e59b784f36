"""The physical quadrotor, read from its compiled MJCF and checked: mass, inertia, mixer, thrust limits, drag.

Physical constants live only in ``assets/mjcf/quadrotor.xml`` (and ``flight.xml``); this module measures them on
the compiled flight model, so a user's own airframe (``dynamics.quadrotor``) is checked the same way, and bad
values are construction errors (``PhysicsError``) that name the file and what is wrong.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from wildsim.config import ConfigError
from wildsim.core import names

DRAG_PROBE_SPEED = 10.0  # m/s, airspeed at which the still-air drag curve is measured


class PhysicsError(ConfigError):
    """Invalid physical parameters of the airframe; the message names the model file and the quantity."""


@dataclass(frozen=True, eq=False)
class Airframe:
    """One drone's physical constants in the flight model (all measured on the compiled model).

    mixer: (4, 4), ``[thrust (N); roll, pitch, yaw torque (N m)] = mixer @ rotor thrusts (N)`` in the body frame,
      from the actuators' gears and sites; ``mixer_inv`` its inverse.
    """

    mass: float  # kg, the drone's subtree (airframe, rotors, gimbal)
    inertia: np.ndarray  # (3,) kg m^2, diagonal of the rotational inertia about the free joint, body frame
    mixer: np.ndarray  # (4, 4)
    mixer_inv: np.ndarray  # (4, 4)
    thrust_max: np.ndarray  # (4,) N, the rotor actuators' upper ctrlrange
    drag: np.ndarray  # (3,) N s^2/m^2, still-air drag force / airspeed^2 along body x, y, z, flying level
    gravity: float  # m/s^2

    @property
    def hover_thrust(self) -> float:
        """N per rotor."""
        return self.mass * self.gravity / 4.0


def _fail(source: str, msg: str) -> None:
    raise PhysicsError(f"quadrotor model {source}: {msg}")


def read_airframe(model: mujoco.MjModel, prefix: str, source: str | Path) -> Airframe:
    """Measure and check the airframe ``prefix`` (e.g. ``drone0/``) of a compiled flight model.

    Raises:
      PhysicsError: missing rotor actuators or gimbal servo, rotor actuators without positive thrust limits,
        non-positive mass, a mixer of rank < 4 (yaw tied to roll or pitch), total thrust below the hover thrust,
        or a camera that is not at the airframe origin.
    """
    source = str(source)
    o = mujoco.mjtObj
    body = mujoco.mj_name2id(model, o.mjOBJ_BODY, prefix + names.DRONE_BODY)
    joint = mujoco.mj_name2id(model, o.mjOBJ_JOINT, prefix + names.FREE_JOINT)
    if body < 0 or joint < 0 or model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_FREE:
        _fail(source, f"needs body {names.DRONE_BODY!r} with a free joint {names.FREE_JOINT!r}")
    mass = float(model.body_subtreemass[body])
    if not mass > 0.0:
        _fail(source, f"mass must be > 0 kg, got {mass}")
    gravity = float(-model.opt.gravity[2])
    if not gravity > 0.0:
        _fail(source, f"gravity must point down (-z), got {model.opt.gravity}")
    rotors = []
    for name in names.ROTOR_ACTUATORS:
        a = mujoco.mj_name2id(model, o.mjOBJ_ACTUATOR, prefix + name)
        if a < 0:
            _fail(source, f"no rotor actuator {name!r} (need {names.ROTOR_ACTUATORS})")
        lo, hi = model.actuator_ctrlrange[a]
        if not model.actuator_ctrllimited[a] or not (0.0 <= lo < hi and np.isfinite(hi)):
            _fail(source, f"rotor actuator {name!r} needs ctrllimited with ctrlrange 0 <= min < max (N), got "
                          f"[{lo}, {hi}]")
        rotors.append(a)
    if mujoco.mj_name2id(model, o.mjOBJ_ACTUATOR, prefix + names.GIMBAL_ACTUATOR) < 0:
        _fail(source, f"no gimbal servo actuator {names.GIMBAL_ACTUATOR!r}")
    thrust_max = model.actuator_ctrlrange[rotors, 1].copy()

    data = mujoco.MjData(model)
    dof = model.jnt_dofadr[joint]
    qadr = model.jnt_qposadr[joint]
    data.qpos[qadr + 3:qadr + 7] = [1.0, 0.0, 0.0, 0.0]
    # Mixer: the generalised force of one newton of each rotor on the free joint (body frame at identity).
    mixer = np.zeros((4, 4))
    for k, a in enumerate(rotors):
        data.ctrl[:] = 0.0
        data.act[:] = 0.0
        data.ctrl[a] = 1.0
        if model.actuator_actadr[a] >= 0:
            data.act[model.actuator_actadr[a]] = 1.0
        mujoco.mj_forward(model, data)
        f = data.qfrc_actuator[dof:dof + 6]
        mixer[:, k] = [f[2], f[3], f[4], f[5]]
    if np.linalg.matrix_rank(mixer, tol=1e-9 * np.abs(mixer).max()) < 4:
        _fail(source, f"the mixing matrix [thrust; roll; pitch; yaw] of the rotor actuators has rank "
                      f"{np.linalg.matrix_rank(mixer)} < 4, so thrust and the three torques cannot be set apart "
                      f"(check the yaw signs of the rotor gears: diagonal rotors must share a sign):\n{mixer}")
    if not np.all(mixer[0] > 0.0):
        _fail(source, f"every rotor must push up (+z) at positive thrust; thrust row {mixer[0]}")
    weight = mass * gravity
    if thrust_max.sum() <= weight:
        _fail(source, f"rotor thrust limits sum to {thrust_max.sum():.3g} N, below the hover thrust m g = "
                      f"{weight:.3g} N (mass {mass:.3g} kg): the drone cannot fly")
    inertia = np.zeros((model.nv, model.nv))
    data.ctrl[:] = 0.0
    data.act[:] = 0.0
    mujoco.mj_forward(model, data)
    mujoco.mj_fullM(model, data, inertia)
    inertia = np.diag(inertia[dof + 3:dof + 6, dof + 3:dof + 6]).copy()
    # Still-air drag along each body axis, from the fluid forces at the probe airspeed.
    drag = np.zeros(3)
    for ax in range(3):
        data.qvel[:] = 0.0
        data.qvel[dof + ax] = DRAG_PROBE_SPEED
        mujoco.mj_forward(model, data)
        drag[ax] = max(0.0, -data.qfrc_passive[dof + ax]) / DRAG_PROBE_SPEED**2
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    cam = mujoco.mj_name2id(model, o.mjOBJ_CAMERA, prefix + names.CAMERA)
    if cam < 0 or np.linalg.norm(data.cam_xpos[cam] - data.xpos[body]) > 1e-9:
        _fail(source, f"camera {names.CAMERA!r} must sit at the origin of body {names.DRONE_BODY!r} (the drone's "
                      f"position is its camera's)")
    return Airframe(mass=mass, inertia=inertia, mixer=mixer, mixer_inv=np.linalg.inv(mixer), thrust_max=thrust_max,
                    drag=drag, gravity=gravity)
