"""The two-axis gimbal (``assets/mjcf/quadrotor_two_axis.xml``, ``dynamics.gimbal=two_axis``): the camera's pitch
held at its set point while the airframe tilts, the rate limits of its servos respected, the paper's camera geometry
still the default, and a bad two-axis model refused by name. Real MuJoCo, the shipped files."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from wildsim.config import ConfigError, resolve
from wildsim.core import names
from wildsim.flight import control
from wildsim.flight.dynamics import DynamicFlight, build_flight_model, envelope
from wildsim.flight.quadrotor import PhysicsError, read_airframe
from wildsim.sim.simulator import Simulator
from wildsim.world import scene

PITCH = np.radians(35.0)
V_MAX = 45.0  # D2-single


def _sim(gimbal: str, n_envs: int = 1, **over) -> Simulator:
    cfg = resolve("paper-single", fidelity="dynamic", n_threads=1,
                  **{"dynamics.gimbal": gimbal, "reward.lost_grace": 100_000, **over})
    return Simulator(cfg, n_envs=n_envs, seed=0, autoreset=False)


def _forward(speed: float, yaw: float = 0.0, n_envs: int = 1) -> np.ndarray:
    a = np.zeros((n_envs, 1, 5))
    a[..., 0], a[..., 2] = np.cos(PITCH), np.sin(PITCH)  # horizontal forward in the commanded camera frame
    a[..., 3] = 2.0 * speed / V_MAX - 1.0
    a[..., 4] = yaw
    return a


def _depression_and_tilt(sim: Simulator) -> tuple[float, float]:
    view = sim.camera_frames[0, 0, 0]
    q = sim.flight.quat(sim.drones)[0, 0]
    return (float(np.degrees(np.arcsin(-view[2]))),
            float(np.degrees(np.arccos(1.0 - 2.0 * (q[1] ** 2 + q[2] ** 2)))))


def test_the_paper_camera_stays_the_default_and_the_two_axis_airframe_differs_only_in_its_gimbal():
    cfg = resolve("paper-single")
    assert cfg.dynamics.gimbal == "yaw" and scene.quadrotor_file(cfg.dynamics).name == names.QUADROTOR_XML
    two = resolve("paper-single", **{"dynamics.gimbal": "two_axis"})
    assert scene.quadrotor_file(two.dynamics).name == names.QUADROTOR_TWO_AXIS_XML
    frames = {}
    for c in (cfg, two):
        m = build_flight_model(resolve(c, fidelity="dynamic"))
        frames[c.dynamics.gimbal] = read_airframe(m, names.drone_prefix(0), "test")
    a, b = frames["yaw"], frames["two_axis"]
    assert a.mass == pytest.approx(b.mass, abs=1e-12)  # the pitch stage's mass taken from the frame
    np.testing.assert_allclose(a.inertia, b.inertia, rtol=0.01)
    np.testing.assert_allclose(a.mixer, b.mixer, atol=1e-12)
    np.testing.assert_allclose(a.drag, b.drag, atol=1e-12)
    # The nominal camera: 35 deg down in both (the scene reads it from the model), the same first observation.
    obs = {}
    for g in ("yaw", "two_axis"):
        sim = Simulator(resolve("paper-single", **{"dynamics.gimbal": g}), n_envs=2, seed=3)
        assert sim.pitch == pytest.approx(PITCH, abs=1e-12)
        obs[g] = sim.obs
    np.testing.assert_array_equal(obs["yaw"], obs["two_axis"])
    env_yaw, env_two = envelope(resolve(cfg, fidelity="dynamic")), envelope(resolve(two, fidelity="dynamic"))
    assert not env_yaw.pitch_stabilised and env_two.pitch_stabilised
    assert env_two.camera_pitch == pytest.approx(PITCH, abs=1e-12)


def test_the_camera_pitch_stays_at_its_set_point_while_the_airframe_tilts():
    # A 30 m/s forward command: the airframe pitches to its 40 deg tilt limit and holds it while accelerating.
    held = {}
    for g in ("yaw", "two_axis"):
        sim = _sim(g)
        act = _forward(30.0)
        rows = []
        for _ in range(30):  # 3 s
            sim.step(act)
            rows.append(_depression_and_tilt(sim))
        held[g] = np.array(rows[5:])  # after the first 0.5 s (the tilt's onset outruns the 180 deg/s rate limit)
        assert held[g][:, 1].min() > 35.0, g  # the airframe is tilted throughout
    err_two = np.abs(held["two_axis"][:, 0] - 35.0)
    err_yaw = np.abs(held["yaw"][:, 0] - 35.0)
    assert err_two.max() < 0.5  # deg: the pitch-stabilised camera looks 35 deg down
    assert err_yaw.min() > 30.0  # the paper's yaw gimbal pitches with the airframe: 35 + 40 deg


def _servo_run(sim: Simulator, steps: int = 20) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Hard acceleration with a full yaw command (22.5 deg per 0.1 s step) for 1 s, then a stop: the gimbal's set
    points (E=0) per step for yaw and pitch, the joints' speeds, and the pitch servo's rate limit (rad/s)."""
    fl, m = sim.flight, sim.flight.model
    pre = names.drone_prefix(0)
    acts = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, pre + a)
            for a in (names.GIMBAL_ACTUATOR, names.GIMBAL_PITCH_ACTUATOR)]
    joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, pre + j)
              for j in (names.GIMBAL_JOINT, names.GIMBAL_PITCH_JOINT)]
    for a in acts:
        assert m.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_INTEGRATOR  # the rate is the control, limited
    setpoints, speeds = [], []
    for k in range(steps):
        sim.step(_forward(30.0 if k < steps // 2 else 0.0, yaw=1.0))
        setpoints.append(fl.act[0, m.actuator_actadr[acts]].copy())
        speeds.append(np.abs(fl.qvel[0, m.jnt_dofadr[joints]]))
    return np.array(setpoints), np.array(speeds), m.actuator_ctrlrange[acts, 1].copy(), sim.cfg.world.dt


def test_the_gimbal_servos_respect_their_rate_limits(tmp_path):
    # The shipped gimbal: 180 deg/s on each axis, never exceeded by the set points, nor much by the joints.
    setpoints, speeds, limits, dt = _servo_run(_sim("two_axis"))
    np.testing.assert_allclose(limits, [np.pi, np.pi])
    assert (np.abs(np.diff(setpoints, axis=0)) / dt <= limits * (1 + 1e-9)).all()
    assert speeds.max() < 1.2 * np.pi
    # A slow pitch axis (0.5 rad/s, the MJCF's ctrlrange: physics as data): the 40 deg tilt outruns it, so its set
    # point moves at exactly the limit while it catches up, and the camera's pitch returns at that rate.
    slow = tmp_path / "slow_pitch.xml"
    src = (scene.ASSETS_DIR / names.QUADROTOR_TWO_AXIS_XML).read_text()
    old = '<intvelocity name="gimbal_pitch" joint="gimbal_pitch" kp="5" kv="0.1" ctrlrange="-3.14159265 3.14159265"/>'
    assert old in src
    slow.write_text(src.replace(old, old.replace('ctrlrange="-3.14159265 3.14159265"', 'ctrlrange="-0.5 0.5"')))
    setpoints, speeds, limits, dt = _servo_run(_sim("yaw", **{"dynamics.quadrotor": str(slow)}), steps=10)
    assert limits[1] == pytest.approx(0.5)
    pitch_rate = np.abs(np.diff(setpoints[:, 1])) / dt
    assert pitch_rate.max() <= 0.5 * (1 + 1e-9)
    np.testing.assert_allclose(pitch_rate[:4], 0.5, rtol=1e-6)  # catching up with the tilt: at the limit


def test_two_axis_targets_point_the_view_exactly_for_any_attitude():
    rng = np.random.default_rng(0)
    n = 64
    # Random airframe attitudes within 50 deg of level and random headings.
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    ang = rng.uniform(0.0, np.radians(50.0), n)
    quat = np.concatenate([np.cos(ang / 2)[:, None], np.sin(ang / 2)[:, None] * axis], 1)
    rot = control.quat_to_mat(quat)
    yaw_ref = rng.uniform(-np.pi, np.pi, n)
    yaw, pitch = control.two_axis_targets(rot, yaw_ref, PITCH, np.zeros(n), PITCH, 1.0, (-np.inf, np.inf))
    view0 = np.array([np.cos(PITCH), 0.0, -np.sin(PITCH)])  # the camera's view at zero gimbal angles
    for i in range(n):
        cy, sy, cp, sp = np.cos(yaw[i]), np.sin(yaw[i]), np.cos(pitch[i]), np.sin(pitch[i])
        rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])  # about +y
        view = rot[i] @ rz @ ry @ view0
        want = [np.cos(PITCH) * np.cos(yaw_ref[i]), np.cos(PITCH) * np.sin(yaw_ref[i]), -np.sin(PITCH)]
        np.testing.assert_allclose(view, want, atol=1e-12)


def test_bad_gimbal_options_and_models_are_refused_by_name(tmp_path):
    with pytest.raises(ConfigError, match="dynamics.gimbal"):
        resolve("paper-single", **{"dynamics.gimbal": "three_axis"})
    with pytest.raises(ConfigError, match="dynamics.command_scaling"):
        resolve("paper-single", **{"dynamics.command_scaling": "clip"})
    src = (scene.ASSETS_DIR / names.QUADROTOR_TWO_AXIS_XML).read_text()
    with pytest.raises(ConfigError, match="dynamics.gimbal"):
        resolve("paper-single", **{"dynamics.gimbal": "two_axis",
                                   "dynamics.quadrotor": str(scene.ASSETS_DIR / names.QUADROTOR_XML)})
    # A position servo on the pitch hinge has no rate limit: refused, naming the actuator.
    bad = tmp_path / "position_pitch.xml"
    bad.write_text(src.replace('<intvelocity name="gimbal_pitch" joint="gimbal_pitch" kp="5" kv="0.1" '
                               'ctrlrange="-3.14159265 3.14159265"/>',
                               '<position name="gimbal_pitch" joint="gimbal_pitch" kp="5" kv="0.1"/>'))
    assert bad.read_text() != src
    cfg = resolve("paper-single", fidelity="dynamic", **{"dynamics.quadrotor": str(bad)})
    with pytest.raises(PhysicsError, match="'gimbal_pitch' must be an integrated-velocity servo"):
        DynamicFlight(cfg, 1, PITCH, np.zeros((1, 1)), np.full((1, 1), 150.0), np.full((1, 1), 0.25))
    # A pitch hinge about x is not the geometry the controller solves.
    tilted = tmp_path / "roll_axis.xml"
    tilted.write_text(src.replace('<joint name="gimbal_pitch" type="hinge" axis="0 1 0"',
                                  '<joint name="gimbal_pitch" type="hinge" axis="1 0 0"'))
    cfg = resolve("paper-single", fidelity="dynamic", **{"dynamics.quadrotor": str(tilted)})
    with pytest.raises(PhysicsError, match="about \\+-y"):
        DynamicFlight(cfg, 1, PITCH, np.zeros((1, 1)), np.full((1, 1), 150.0), np.full((1, 1), 0.25))


def test_two_axis_episodes_are_deterministic_and_snapshots_continue_exactly():
    a, b = _sim("two_axis", n_envs=2), _sim("two_axis", n_envs=2)
    act = _forward(25.0, yaw=0.5, n_envs=2)
    for _ in range(5):
        a.step(act)
        b.step(act)
    np.testing.assert_array_equal(a.camera_frames, b.camera_frames)
    snap = a.get_state()
    for _ in range(5):
        a.step(act)
    first = a.camera_frames.copy()
    a.set_state(snap)
    for _ in range(5):
        a.step(act)
    np.testing.assert_array_equal(a.camera_frames, first)
