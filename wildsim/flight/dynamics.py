"""The dynamic fidelity: MuJoCo flies a physical quadrotor per drone beneath the paper's action.

One MuJoCo simulation per env (``assets/mjcf/flight.xml`` holding that env's drones, ``quadrotor.xml`` with its
free joint, four thrust actuators and gimbal servo), all stepped together by ``mujoco.batch.Batch`` on
``cfg.n_threads`` threads. Each 0.1 s env step runs ``dt / timestep`` physics steps (20 at 5 ms); every
``dynamics.control_every`` of them the vectorised controller (``wildsim.flight.control``) turns the commanded velocity
and camera yaw into rotor thrusts and a gimbal angle for every drone of every env at once.

Drag and wind: the drone's drag body is described for MuJoCo's fluid model (the ``drag`` ellipsoid of
``quadrotor.xml``, the air density of ``flight.xml``). ``wildsim.flight.quadrotor`` evaluates that model once per body
axis at construction, and the drag is then applied as an explicit force at the centre of mass at each controller
update, F = -R (c * |v_b| v_b) with v_b = R^T (v - wind) the airspeed in body axes: the same forces along each
axis, about twice the physics throughput of evaluating the fluid model at every physics step (it costs as much as
the rest of ``mj_step`` here). The stepped model therefore has density 0.

The camera frame used for sensing is MuJoCo's (``cam_xmat`` after the step), so a drone pitched forward at speed
sees differently than a kinematic one, and the observation says so. The action's direction is read in the
camera frame the gimbal is commanded to hold: the reference camera yaw (the paper's smoothing of the yaw
commands) at the nominal pitch. Reading it in the tilted frame instead closes a loop through the airframe
(rolling turns a pitched-down camera's heading, which turns the command, which rolls the airframe) that
oscillates at cruise.
The gimbal: the shipped airframe's yaw servo turns the camera to the commanded yaw (the camera pitches and rolls
with the airframe, the paper's geometry). An airframe with a ``names.GIMBAL_PITCH_JOINT`` (``dynamics.gimbal=
two_axis``: ``quadrotor_two_axis.xml``) is a two-axis gimbal: both axes are rate-limited servos (MuJoCo's
intvelocity; the limit is their ctrlrange), steered to the yaw and pitch that hold the commanded view whatever the
airframe's attitude (``control.two_axis_targets``, ``control.rate_servo``).
``dynamics.command_scaling=envelope`` maps the action's speed range onto the controller's limits in the commanded
direction instead of saturating it (``control.envelope_command``). ``envelope(cfg)``: what the drone can track, for
a policy that commands within it (``wildsim.policies.baselines.airframe_act``).

The interface is ``wildsim.flight.base.Flight``, as for ``wildsim.flight.kinematics``.

Physics health: after every env step a drone with a non-finite state, a speed above ``dynamics.fail_speed``, a
body rate above ``fail_rate``, a tilt beyond ``fail_tilt_deg``, or a MuJoCo instability warning marks its env
``physics_failure``; the env is put back to a hover at its last good pose (so the step's observation and reward
are finite) and the simulator terminates its episode.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import mujoco.batch
import numpy as np

from wildsim.config import EnvConfig, mujoco_threads
from wildsim.core import names
from wildsim.core.geometry import camera_axes, paper_axes_from_mujoco, yaw_quat
from wildsim.flight import control
from wildsim.flight.quadrotor import PhysicsError, read_airframe
from wildsim.world import scene
from wildsim.world.terrain import ground_of

_INSTABILITY = [int(w) for w in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL,
                                 mujoco.mjtWarning.mjWARN_BADQPOS)]


def _index(idx: np.ndarray) -> slice | np.ndarray:
    """A slice where the addresses are one contiguous run (a view, no copy on the hot path), else the array."""
    idx = np.asarray(idx).reshape(-1)
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


def quadrotor_source(cfg: EnvConfig) -> str:
    """The airframe MJCF file of ``cfg`` (the shipped one by default), as errors name it."""
    return str(scene.quadrotor_file(cfg.dynamics))


def build_flight_model(cfg: EnvConfig) -> mujoco.MjModel:
    """The physics model of one env: ``flight.xml`` with ``cfg``'s drones (free joints kept)."""
    src = quadrotor_source(cfg)
    spec = scene.build_spec([t.vfov_deg for t in cfg.drones], [], fidelity="dynamic", world_xml=names.FLIGHT_XML,
                            quadrotor_xml=scene.quadrotor_file(cfg.dynamics))
    try:
        return spec.compile()
    except ValueError as e:
        raise PhysicsError(f"quadrotor model {src}: MuJoCo cannot compile it: {e}") from e


@dataclass(frozen=True)
class Envelope:
    """What the dynamic drone can track, for a policy that commands within it (``envelope``): the controller's
    command limits and response (``DynamicsConfig``) and the accelerations they allow on the airframe (its MJCF)."""

    max_speed: float  # m/s, horizontal ground-speed command limit (dynamics.max_speed)
    max_climb: float  # m/s (dynamics.max_climb)
    max_descent: float  # m/s (dynamics.max_descent)
    accel_horizontal: float  # m/s^2, g tan(dynamics.tilt_max_deg), g from the flight model
    accel_up: float  # m/s^2 (dynamics.accel_up)
    accel_down: float  # m/s^2 (dynamics.accel_down)
    response_time: float  # s, 1 / dynamics.vel_kp: the velocity loop's time constant
    camera_pitch: float  # rad, the camera's nominal depression below the horizon (the airframe's MJCF)
    pitch_stabilised: bool  # the airframe's gimbal holds the camera's pitch (a two-axis gimbal)


def envelope(cfg: EnvConfig) -> Envelope:
    """The ``Envelope`` of ``cfg``'s dynamic drone (its airframe compiled and read, as ``DynamicFlight`` does)."""
    m = build_flight_model(cfg)
    dyn, pre = cfg.dynamics, names.drone_prefix(0)
    cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, pre + names.CAMERA)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, m.cam_quat[cam])
    view = -mat.reshape(3, 3)[:, 2]
    return Envelope(max_speed=dyn.max_speed, max_climb=dyn.max_climb, max_descent=dyn.max_descent,
                    accel_horizontal=float(-m.opt.gravity[2] * np.tan(np.radians(dyn.tilt_max_deg))),
                    accel_up=dyn.accel_up, accel_down=dyn.accel_down, response_time=1.0 / dyn.vel_kp,
                    camera_pitch=float(np.arctan2(-view[2], np.hypot(view[0], view[1]))),
                    pitch_stabilised=_two_axis_gimbal(m, [pre], quadrotor_source(cfg), view) is not None)


@dataclass(frozen=True)
class TwoAxisGimbal:
    """A two-axis gimbal's geometry and rate limits, read from the airframe model (``_two_axis_gimbal``)."""

    depression: float  # rad, the camera's view below the gimbal's x axis at zero angles
    pitch_sign: float  # +1: a positive pitch angle turns the view down (hinge axis +y), -1 (axis -y)
    pitch_range: tuple[float, float]  # rad, the pitch hinge's range (+-inf if not limited)
    yaw_rate_max: float  # rad/s, the yaw servo's rate limit (its ctrlrange)
    pitch_rate_max: float  # rad/s, the pitch servo's


def _two_axis_gimbal(m: mujoco.MjModel, prefixes: list[str], source: str, view_local: np.ndarray
                     ) -> TwoAxisGimbal | None:
    """The two-axis gimbal of the airframe (None: the airframe has no ``names.GIMBAL_PITCH_JOINT``, a yaw gimbal).

    Raises:
      PhysicsError: a pitch joint without its rate-limited servos, or a geometry that ``two_axis_targets`` does not
        describe (hinges not about the airframe's z and the stage's y axis, stage bodies rotated, or the camera's
        view not in the gimbal's x-z plane).
    """
    o = mujoco.mjtObj
    p = prefixes[0]
    joint = mujoco.mj_name2id(m, o.mjOBJ_JOINT, p + names.GIMBAL_PITCH_JOINT)
    if joint < 0:
        return None

    def fail(msg: str):
        raise PhysicsError(f"quadrotor model {source}: two-axis gimbal: {msg}")

    yaw_joint = mujoco.mj_name2id(m, o.mjOBJ_JOINT, p + names.GIMBAL_JOINT)
    if not np.allclose(m.jnt_axis[yaw_joint], [0.0, 0.0, 1.0]) or not np.allclose(np.abs(m.jnt_axis[joint]),
                                                                                 [0.0, 1.0, 0.0]):
        fail(f"hinge {names.GIMBAL_JOINT!r} must turn about z and {names.GIMBAL_PITCH_JOINT!r} about +-y, got "
             f"{m.jnt_axis[yaw_joint]} and {m.jnt_axis[joint]}")
    for body in (names.GIMBAL_BODY, names.GIMBAL_PITCH_BODY):
        b = mujoco.mj_name2id(m, o.mjOBJ_BODY, p + body)
        if b < 0 or not np.allclose(m.body_quat[b], [1.0, 0.0, 0.0, 0.0]):
            fail(f"body {body!r} must exist, unrotated in its parent")
    if abs(view_local[1]) > 1e-9:
        fail(f"the camera's view at zero angles must lie in the gimbal's x-z plane, got {view_local}")
    rates = []
    for name in (names.GIMBAL_ACTUATOR, names.GIMBAL_PITCH_ACTUATOR):
        a = mujoco.mj_name2id(m, o.mjOBJ_ACTUATOR, p + name)
        lo, hi = m.actuator_ctrlrange[a] if a >= 0 else (0.0, 0.0)
        if (a < 0 or m.actuator_dyntype[a] != mujoco.mjtDyn.mjDYN_INTEGRATOR or not m.actuator_ctrllimited[a]
                or not (lo < 0.0 < hi and np.isfinite(hi)) or lo != -hi):
            fail(f"actuator {name!r} must be an integrated-velocity servo (intvelocity) with a symmetric ctrlrange, "
                 f"its rate limit in rad/s")
        rates.append(float(hi))
    lo, hi = m.jnt_range[joint] if m.jnt_limited[joint] else (-np.inf, np.inf)
    return TwoAxisGimbal(depression=float(np.arctan2(-view_local[2], view_local[0])),
                         pitch_sign=float(np.sign(m.jnt_axis[joint][1])), pitch_range=(float(lo), float(hi)),
                         yaw_rate_max=rates[0], pitch_rate_max=rates[1])


class DynamicFlight:
    """Batched quadrotor physics for ``n_envs`` envs of ``cfg`` (interface: ``wildsim.flight.base.Flight``).

    Args:
      cfg: the validated config (``cfg.dynamics`` for the controller). n_envs: envs.
      pitch: nominal camera pitch, rad. z_min, z_max, yaw_rate: (E, D) per-drone constants.

    Raises:
      PhysicsError: the airframe's physical parameters are invalid (``wildsim.flight.quadrotor.read_airframe``), or the
        physics timestep does not divide the env step into whole control periods.
    """

    def __init__(self, cfg: EnvConfig, n_envs: int, pitch: float, z_min: np.ndarray, z_max: np.ndarray,
                 yaw_rate: np.ndarray):
        dyn = self.dyn = cfg.dynamics
        self.still_speed = dyn.still_speed  # m/s: slower counts as hovering for the disturbance's heading term
        src = quadrotor_source(cfg)
        self.model = m = build_flight_model(cfg)
        e, d = n_envs, cfg.n_drones
        self.n_envs, self.n_drones, self.pitch = e, d, pitch
        self.airframes = [read_airframe(m, names.drone_prefix(i), src) for i in range(d)]
        frame = self.airframes[0]
        m.opt.density = 0.0  # drag is applied explicitly from the identified coefficients (module docstring)
        m.opt.viscosity = 0.0
        self.gains = control.make_gains(dyn, frame)
        substeps = cfg.world.dt / m.opt.timestep
        self.substeps = int(round(substeps))
        if abs(substeps - self.substeps) > 1e-6 or self.substeps % dyn.control_every:
            raise PhysicsError(f"flight model: timestep {m.opt.timestep} s must divide world.dt = {cfg.world.dt} s "
                               f"into a whole number of control periods of dynamics.control_every = "
                               f"{dyn.control_every} steps")
        self.n_control = self.substeps // dyn.control_every
        self.dt_control = m.opt.timestep * dyn.control_every
        self.z_floor = (z_min + dyn.floor_margin).reshape(-1)
        self.ground = ground_of(cfg.terrain)
        self.z_ceiling = z_max.reshape(-1)
        self.yaw_rate = yaw_rate
        self.fail_cos = float(np.cos(np.radians(dyn.fail_tilt_deg)))

        o = mujoco.mjtObj
        pre = [names.drone_prefix(i) for i in range(d)]
        root = [mujoco.mj_name2id(m, o.mjOBJ_JOINT, p + names.FREE_JOINT) for p in pre]
        gim = [mujoco.mj_name2id(m, o.mjOBJ_JOINT, p + names.GIMBAL_JOINT) for p in pre]
        qadr, vadr = m.jnt_qposadr[root], m.jnt_dofadr[root]
        self._pos_idx = _index(qadr[:, None] + np.arange(3))  # (D * 3,) into qpos
        self._quat_idx = _index(qadr[:, None] + 3 + np.arange(4))
        self._vel_idx = _index(vadr[:, None] + np.arange(3))  # into qvel
        self._rate_idx = _index(vadr[:, None] + 3 + np.arange(3))
        self._gimbal_q = _index(m.jnt_qposadr[gim])
        rotors = np.array([[mujoco.mj_name2id(m, o.mjOBJ_ACTUATOR, p + r) for r in names.ROTOR_ACTUATORS]
                           for p in pre])
        self._rotor_ctrl = _index(rotors)  # D * 4 controls
        self._rotor_act = _index(m.actuator_actadr[rotors.reshape(-1)])
        self._bodies = np.array([mujoco.mj_name2id(m, o.mjOBJ_BODY, p + names.DRONE_BODY) for p in pre])
        self._drag = np.stack([a.drag for a in self.airframes])  # (D, 3) N s^2/m^2, body axes
        self._gimbal_ctrl = _index([mujoco.mj_name2id(m, o.mjOBJ_ACTUATOR, p + names.GIMBAL_ACTUATOR) for p in pre])
        servo = mujoco.mj_name2id(m, o.mjOBJ_ACTUATOR, pre[0] + names.GIMBAL_ACTUATOR)
        kp, kv = -m.actuator_biasprm[servo, 1], -m.actuator_biasprm[servo, 2]  # position servo: bias = -kp q - kv qdot
        self._gimbal_lead = kv / kp if kp > 0 else 0.0  # s: target lead that cancels the servo's rate lag
        self._cams = np.array([mujoco.mj_name2id(m, o.mjOBJ_CAMERA, p + names.CAMERA) for p in pre])
        cam_mat = np.zeros(9)
        mujoco.mju_quat2Mat(cam_mat, m.cam_quat[self._cams[0]])
        self._view_local = -cam_mat.reshape(3, 3)[:, 2]  # view direction in the gimbal frame
        self.two_axis = _two_axis_gimbal(m, pre, src, self._view_local)
        if self.two_axis is not None:
            self._pitch_q = _index(m.jnt_qposadr[[mujoco.mj_name2id(m, o.mjOBJ_JOINT, p + names.GIMBAL_PITCH_JOINT)
                                                  for p in pre]])
            servos = [[mujoco.mj_name2id(m, o.mjOBJ_ACTUATOR, p + a) for p in pre]
                      for a in (names.GIMBAL_ACTUATOR, names.GIMBAL_PITCH_ACTUATOR)]
            self._pitch_ctrl = _index(servos[1])
            self._gimbal_set = [_index(m.actuator_actadr[s_]) for s_ in servos]  # the servos' set points (act)
        self.envelope = dyn.command_scaling == "envelope"
        self.v_max = np.tile([t.v_max for t in cfg.drones], e).astype(float)  # (N,) m/s, the action's top speed

        self.n_threads = mujoco_threads(cfg.n_threads, n_envs)
        self.batch = mujoco.batch.Batch(m, n_envs, nthread=self.n_threads)
        b = self.batch
        self.qpos, self.qvel, self.ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self.act = b.bind("act") if m.na else None
        self.xfrc = b.bind("xfrc_applied")  # (E, nbody, 6) force, torque at the centre of mass, world frame
        self.cam_xpos, self.cam_xmat = b.bind("cam_xpos"), b.bind("cam_xmat")
        self._warnings = np.zeros((e, len(_INSTABILITY)), np.int64)
        self.integral = np.zeros((e * d, 3))
        self.yaw_ref = np.zeros((e, d))
        self._hover = np.full(4, frame.hover_thrust)
        self._axes = np.zeros((e, d, 3, 3))

    # ---------------------------------------------------------------------------------------------
    def reset(self, ids: np.ndarray, pos: np.ndarray, yaw: np.ndarray) -> None:
        """Envs ``ids`` start hovering, level, at rest: airframe and camera facing ``yaw``, rotors at hover thrust."""
        ids = np.asarray(ids, dtype=np.int64)
        if ids.size == 0:
            return
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE.value)
        n, d = len(ids), self.n_drones
        quat = yaw_quat(yaw)  # (n, D, 4)
        qpos = self.qpos[ids]
        qpos[:, self._pos_idx] = pos.reshape(n, d * 3)
        qpos[:, self._quat_idx] = quat.reshape(n, d * 4)
        qpos[:, self._gimbal_q] = 0.0
        if self.two_axis is not None:
            qpos[:, self._pitch_q] = 0.0
        self.qpos[ids] = qpos
        self.qvel[ids] = 0.0
        ctrl = self.ctrl[ids]
        ctrl[:, self._rotor_ctrl] = np.tile(self._hover, d)
        ctrl[:, self._gimbal_ctrl] = 0.0
        self.ctrl[ids] = ctrl
        self.xfrc[ids] = 0.0
        if self.act is not None:
            act = self.act[ids]
            act[:, self._rotor_act] = self._hover[0]
            if self.two_axis is not None:  # the gimbal's set points: zero angles, as the joints
                act[:, self._gimbal_set[0]] = 0.0
                act[:, self._gimbal_set[1]] = 0.0
            self.act[ids] = act
        self.integral.reshape(self.n_envs, d, 3)[ids] = 0.0
        self.yaw_ref[ids] = yaw
        self._warnings[ids] = 0
        self.batch.forward(ids, stage=mujoco.mjtStage.mjSTAGE_POS.value)
        self._read_frames(ids)

    def _read_frames(self, ids) -> None:
        sel = slice(None) if ids is None else ids
        self._axes[sel] = paper_axes_from_mujoco(self.cam_xmat[sel][:, self._cams])

    # ---------------------------------------------------------------------------------------------
    def move(self, dr, u: np.ndarray, speed: np.ndarray, theta: np.ndarray, wind: np.ndarray) -> dict:
        e, d, g, dyn = self.n_envs, self.n_drones, self.gains, self.dyn
        n = e * d
        if self.envelope:
            v_cmd = control.envelope_command(u.reshape(n, 3), speed.reshape(n), self.v_max, dyn.max_speed,
                                             dyn.max_climb, dyn.max_descent)
            cmd_sat = np.zeros(n, bool)
        else:
            v_cmd, cmd_sat = control.limit_command((speed[..., None] * u).reshape(n, 3), dyn.max_speed,
                                                   dyn.max_climb, dyn.max_descent)
        self.yaw_ref = (self.yaw_ref + self.yaw_rate * theta + np.pi) % (2.0 * np.pi) - np.pi
        yaw_ref = self.yaw_ref.reshape(n)
        air_wind = np.repeat(wind, d, axis=0)  # (N, 3)
        drag = np.tile(self._drag, (e, 1))  # (N, 3)
        thrust_sat = np.zeros(n, bool)
        alt_sat = np.zeros(n, bool)
        qpos, qvel, ctrl = self.qpos, self.qvel, self.ctrl
        last_pos = dr.pos
        stage_none, stage_pos = mujoco.mjtStage.mjSTAGE_NONE.value, mujoco.mjtStage.mjSTAGE_POS.value
        cmd = v_cmd.copy()
        for k in range(self.n_control):
            pos = qpos[:, self._pos_idx].reshape(n, 3)
            rot = control.quat_to_mat(qpos[:, self._quat_idx].reshape(n, 4))
            vel = qvel[:, self._vel_idx].reshape(n, 3)
            rate = qvel[:, self._rate_idx].reshape(n, 3)
            gim = qpos[:, self._gimbal_q].reshape(n)
            air = np.einsum("nji,nj->ni", rot, vel - air_wind)  # airspeed in body axes
            f_body = -drag * np.sqrt(np.einsum("ni,ni->n", air, air))[:, None] * air
            self.xfrc[:, self._bodies, :3] = np.einsum("nij,nj->ni", rot, f_body).reshape(e, d, 3)
            ground = self.ground.height(pos[:, :2])  # (N,) m: the floor and ceiling are heights above it
            cmd[:, 2], lim = control.altitude_limit(v_cmd[:, 2], pos[:, 2], ground + self.z_floor,
                                                    ground + self.z_ceiling, dyn.altitude_gain)
            alt_sat |= lim
            acc, self.integral, _ = control.acceleration(cmd, vel, self.integral, g, self.dt_control)
            heading = control.view_heading(rot, gim, self._view_local)
            r_des, thrust = control.attitude_target(acc, yaw_ref, rot, g)  # the airframe follows the camera yaw
            torque = control.attitude_torque(rot, rate, r_des, g)
            f, sat = control.allocate(thrust, torque, g)
            thrust_sat |= sat
            ctrl[:, self._rotor_ctrl] = f.reshape(e, d * 4)
            if self.two_axis is None:
                # The gimbal counter-turns the airframe's yaw rate; leading the target by kv / kp x that rate removes
                # the servo's lag (its kv term) while the airframe turns.
                lead = -self._gimbal_lead * (rot[:, 2, 2] * rate[:, 2])
                ctrl[:, self._gimbal_ctrl] = (control.gimbal_target(gim, heading, yaw_ref) + lead).reshape(e, d)
            else:  # yaw and pitch set points that hold the nominal view, approached at the servos' rate limits
                ax = self.two_axis
                sp_yaw = self.act[:, self._gimbal_set[0]].reshape(n)
                sp_pitch = self.act[:, self._gimbal_set[1]].reshape(n)
                t_yaw, t_pitch = control.two_axis_targets(rot, yaw_ref, self.pitch, sp_yaw, ax.depression,
                                                          ax.pitch_sign, ax.pitch_range)
                ctrl[:, self._gimbal_ctrl] = control.rate_servo(t_yaw, sp_yaw, self.dt_control,
                                                                ax.yaw_rate_max).reshape(e, d)
                ctrl[:, self._pitch_ctrl] = control.rate_servo(t_pitch, sp_pitch, self.dt_control,
                                                               ax.pitch_rate_max).reshape(e, d)
            last = k == self.n_control - 1
            try:
                self.batch.step(nstep=self.dyn.control_every, stage=stage_pos if last else stage_none)
            except mujoco.batch.SimulationError as err:  # those sims kept their state: fail them below
                self._warnings[err.ids] = -1
        failed = self._health()
        if failed.any():
            self._recover(np.nonzero(failed)[0], last_pos, dr.yaw)
        self._read_frames(None)
        pos = self.cam_xpos[:, self._cams]  # (E, D, 3), the camera sits at the airframe origin
        dr.vel = qvel[:, self._vel_idx].reshape(e, d, 3).copy()
        dr.pos = pos.copy()
        view = self._axes[..., 0, :]
        dr.yaw = np.arctan2(view[..., 1], view[..., 0])
        return {"command_saturated": (cmd_sat | alt_sat).reshape(e, d), "thrust_saturated": thrust_sat.reshape(e, d),
                "physics_failure": failed, "velocity_command": cmd.reshape(e, d, 3)}

    def _health(self) -> np.ndarray:
        """(E,) envs whose physics failed in this step (see the module docstring)."""
        e, d, dyn = self.n_envs, self.n_drones, self.dyn
        qpos, qvel = self.qpos, self.qvel
        bad = ~(np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1))
        vel = qvel[:, self._vel_idx].reshape(e, d, 3)
        rate = qvel[:, self._rate_idx].reshape(e, d, 3)
        q = qpos[:, self._quat_idx].reshape(e, d, 4)
        up_z = 1.0 - 2.0 * (q[..., 1] ** 2 + q[..., 2] ** 2)  # world z of the body z axis
        with np.errstate(invalid="ignore"):
            bad |= (np.einsum("edi,edi->ed", vel, vel) > dyn.fail_speed**2).any(axis=1)
            bad |= (np.einsum("edi,edi->ed", rate, rate) > dyn.fail_rate**2).any(axis=1)
            bad |= (up_z < self.fail_cos).any(axis=1)
        counts = self.batch.warning[:, _INSTABILITY, 0]
        bad |= (counts != self._warnings).any(axis=1)
        self._warnings[...] = counts
        return bad

    def _recover(self, ids: np.ndarray, last_pos: np.ndarray, last_yaw: np.ndarray) -> None:
        """Failed envs: back to hover at their last good pose (the episode is terminated by the simulator)."""
        pos = np.where(np.isfinite(last_pos[ids]), last_pos[ids], 0.0)
        yaw = np.where(np.isfinite(last_yaw[ids]), last_yaw[ids], 0.0)
        self.reset(ids, pos, yaw)

    # ---------------------------------------------------------------------------------------------
    def frames(self, ids, dr) -> tuple[np.ndarray, np.ndarray]:
        axes = self._axes if ids is None else self._axes[ids]
        return axes, camera_axes(self.yaw_ref if ids is None else self.yaw_ref[ids], self.pitch)

    def quat(self, dr) -> np.ndarray:
        return self.qpos[:, self._quat_idx].reshape(self.n_envs, self.n_drones, 4).copy()

    def gimbal(self, dr) -> np.ndarray:
        return self.qpos[:, self._gimbal_q].reshape(self.n_envs, self.n_drones).copy()

    def yaw_reference(self, dr) -> np.ndarray:
        return self.yaw_ref

    def rotor_thrust(self) -> np.ndarray:
        """(E, D, 4) thrust each rotor produces now, N (the motor's filtered state)."""
        src = self.act[:, self._rotor_act] if self.act is not None else self.ctrl[:, self._rotor_ctrl]
        return src.reshape(self.n_envs, self.n_drones, 4).copy()

    def get_state(self) -> dict:
        return {"physics": self.batch.state.copy(), "integral": self.integral.copy(), "yaw_ref": self.yaw_ref.copy(),
                "axes": self._axes.copy()}

    def set_state(self, state: dict) -> None:
        for k, arr in (("physics", self.batch.state), ("integral", self.integral), ("yaw_ref", self.yaw_ref)):
            if np.shape(state.get(k)) != arr.shape:
                raise ValueError(f"state: flight {k} has shape {np.shape(state.get(k))}, expected {arr.shape}")
        self.batch.state[...] = state["physics"]
        self.integral[...] = state["integral"]
        self.yaw_ref[...] = state["yaw_ref"]
        self._warnings[...] = self.batch.warning[:, _INSTABILITY, 0]  # this batch's own counters (not in the state)
        self._axes[...] = state["axes"]
