"""The dynamic fidelity: the physical quadrotor (MJCF), its controller, batched physics, wind, health checks and
the shared interfaces. Expected values are worked by hand from the model's constants where possible."""

from __future__ import annotations

import numpy as np
import pytest

import wildsim
from wildsim.config import ConfigError, WindConfig, resolve
from wildsim.core import names
from wildsim.flight import control, wind
from wildsim.flight.dynamics import build_flight_model
from wildsim.flight.quadrotor import PhysicsError, read_airframe
from wildsim.sim.simulator import TERMINATION_REASONS, Simulator
from wildsim.world import scene

PITCH = np.radians(35.0)
V_MAX = 45.0  # D2-single: a_v = -1 .. 1 maps to 0 .. 45 m/s
STILL = {"movement.crw.speed_sigma": 0.0, "movement.crw.target_speed": 0.0, "movement.crw.turn_sigma": 0.0,
         "world.animal_speed_max": 1e-6}


def dynamic(n_envs=1, seed=0, **over) -> Simulator:
    return Simulator(resolve("paper-single", fidelity="dynamic", **over), n_envs=n_envs, seed=seed)


def forward(speed: float, n_envs: int = 1, yaw: float = 0.0) -> np.ndarray:
    """Action for a horizontal ground velocity ``speed`` along the camera heading (camera frame: view pitched 35 deg
    down, so horizontal forward = cos(35) view + sin(35) up)."""
    a = np.zeros((n_envs, 1, 5))
    a[..., 0], a[..., 2] = np.cos(PITCH), np.sin(PITCH)
    a[..., 3] = 2.0 * speed / V_MAX - 1.0
    a[..., 4] = yaw
    return a


def hover(n_envs: int = 1) -> np.ndarray:
    return np.zeros((n_envs, 1, 5))


def quad_xml(tmp_path, **replace) -> str:
    """A copy of the shipped quadrotor MJCF with text replacements (to make bad airframes)."""
    text = (scene.ASSETS_DIR / names.QUADROTOR_XML).read_text()
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "quad.xml"
    path.write_text(text)
    return str(path)


# ---------------------------------------------------------------------------------------------------
# The airframe


def test_airframe_read_from_the_model():
    model = build_flight_model(resolve("paper-single", fidelity="dynamic"))
    a = read_airframe(model, names.drone_prefix(0), "quadrotor.xml")
    # quadrotor.xml: frame 0.7 + 4 arms x 0.05 + 4 rotors x 0.1 + gimbal housing 0.01 kg.
    assert a.mass == pytest.approx(1.31)
    assert a.hover_thrust == pytest.approx(1.31 * 9.81 / 4)
    np.testing.assert_array_equal(a.thrust_max, [7.0, 7.0, 7.0, 7.0])
    # Mixer by hand: thrust 1 per rotor; roll = y_i, pitch = -x_i with |x| = |y| = 0.127279 m; yaw = gear.
    arm = 0.127279
    want = np.array([[1, 1, 1, 1], [arm, arm, -arm, -arm], [-arm, arm, arm, -arm],
                     [-0.016, 0.016, -0.016, 0.016]])
    np.testing.assert_allclose(a.mixer, want, atol=1e-9)
    assert np.linalg.matrix_rank(a.mixer) == 4
    np.testing.assert_allclose(a.mixer @ a.mixer_inv, np.eye(4), atol=1e-9)
    assert np.all(a.inertia > 0.005) and np.all(a.inertia < 0.05)
    # Drag: horizontal ~0.0165 N s^2/m^2 (top speed ~25 m/s at 40 deg), vertical larger (broad face down).
    assert 0.012 < a.drag[0] < 0.022 and a.drag[0] == pytest.approx(a.drag[1], rel=0.05)
    assert a.drag[2] > 2 * a.drag[0]


def test_skydio_trap_yaw_signs_tied_to_roll_is_a_construction_error(tmp_path):
    # Yaw gears equal on each side pair (+ + - -), as the roll row: yaw cannot be set apart from roll (rank 3).
    path = quad_xml(tmp_path, **{
        'site="rotor0" gear="0 0 1 0 0 -0.016"': 'site="rotor0" gear="0 0 1 0 0 0.016"',
        'site="rotor3" gear="0 0 1 0 0 0.016"': 'site="rotor3" gear="0 0 1 0 0 -0.016"'})
    with pytest.raises(PhysicsError, match="rank 3"):
        dynamic(**{"dynamics.quadrotor": path})


def test_thrust_limits_below_hover_are_a_construction_error(tmp_path):
    path = quad_xml(tmp_path, **{'ctrlrange="0 7"': 'ctrlrange="0 3"'})  # 4 x 3 = 12 N < 1.31 x 9.81 = 12.85 N
    with pytest.raises(PhysicsError, match="below the hover thrust") as err:
        dynamic(**{"dynamics.quadrotor": path})
    assert "quad.xml" in str(err.value)


@pytest.mark.parametrize("mass", ["0", "-0.7"])
def test_non_positive_mass_is_a_construction_error(tmp_path, mass):
    # Every geom massless (or the frame negative): MuJoCo refuses the model; the error names the file.
    path = quad_xml(tmp_path, **{'mass="0.7"': f'mass="{mass}"', 'mass="0.1"': 'mass="0"', 'mass="0.05"': 'mass="0"',
                                 'mass="0.01"': 'mass="0"'})
    with pytest.raises(ValueError, match="quad.xml"):
        dynamic(**{"dynamics.quadrotor": path})


def test_bad_quadrotor_files(tmp_path):
    with pytest.raises(ConfigError, match="dynamics.quadrotor"):
        resolve("paper-single", fidelity="dynamic", **{"dynamics.quadrotor": str(tmp_path / "missing.xml")})
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body name='x'/></worldbody></mujoco>")
    with pytest.raises(ValueError, match="no body named 'drone'"):
        dynamic(**{"dynamics.quadrotor": str(bad)})
    with pytest.raises(ConfigError, match="fidelity"):
        resolve("paper-single", fidelity="hybrid")
    with pytest.raises(ConfigError, match="dynamics.tilt_max_deg"):
        resolve("paper-single", fidelity="dynamic", **{"dynamics.tilt_max_deg": 95})


# ---------------------------------------------------------------------------------------------------
# Flight


def test_hover_holds_altitude_with_thrust_equal_to_weight():
    sim = dynamic()
    z0 = sim.drones.pos[0, 0, 2]
    zs = []
    for _ in range(100):  # 10 s
        sim.step(hover())
        zs.append(sim.drones.pos[0, 0, 2])
    assert np.max(np.abs(np.array(zs) - z0)) < 0.1
    frame = sim.flight.airframes[0]
    assert sim.flight.rotor_thrust()[0, 0].sum() == pytest.approx(frame.mass * frame.gravity, rel=1e-3)
    assert np.linalg.norm(sim.drones.vel[0, 0]) < 0.01


def test_step_response_10_m_s_within_2_s_and_overshoot_below_20_percent():
    sim = dynamic()
    speeds = []
    for _ in range(60):
        sim.step(forward(10.0))
        speeds.append(np.linalg.norm(sim.drones.vel[0, 0, :2]))
    speeds = np.array(speeds)
    t90 = (np.argmax(speeds >= 9.0) + 1) * 0.1
    assert t90 <= 2.0
    assert speeds.max() < 10.0 * 1.2
    assert speeds[-10:] == pytest.approx(10.0, abs=0.3)
    # The airframe pitches forward at speed (drag 0.0165 x 100 N at 10 m/s: about 7 deg), so the MuJoCo camera
    # looks further down than the kinematic 35 deg, and the observation's view direction says so.
    view = sim.camera_frames[0, 0, 0]
    assert np.degrees(np.arcsin(-view[2])) > 35.0 + 3.0
    assert sim.obs[0, 0, 2] == pytest.approx(view[2], abs=1e-6)


def test_yaw_command_turns_the_camera():
    sim = dynamic()
    start = sim.drones.yaw[0, 0]
    a = hover()
    a[..., 4] = 1.0  # theta_max 90 deg x yaw_rate 0.25 = 22.5 deg per step
    for _ in range(4):
        sim.step(a)
    ref = sim.flight.yaw_ref[0, 0]
    assert np.degrees((ref - start + np.pi) % (2 * np.pi) - np.pi) == pytest.approx(90.0)
    for _ in range(10):
        sim.step(hover())
    turned = np.degrees((sim.drones.yaw[0, 0] - start + np.pi) % (2 * np.pi) - np.pi)
    assert turned == pytest.approx(90.0, abs=1.0)  # the camera (MuJoCo's frame) looks where it was told
    assert abs(np.degrees(sim.gimbal_angle()[0, 0])) < 5.0  # and the airframe has turned with it


def test_tracking_under_constant_5_m_s_wind_stays_bounded():
    sim = dynamic(n_envs=4, seed=1, wind_kind="constant", **{"reward.lost_grace": 10_000})  # no resets
    assert np.linalg.norm(sim.wind, axis=1) == pytest.approx(5.0)
    err = []
    for k in range(150):
        act = hover(4) if k < 50 else forward(8.0, 4)
        _, _, _, _, info = sim.step(act)
        err.append(np.linalg.norm(sim.drones.vel - info["velocity_command"], axis=-1).max())
    err = np.array(err)
    assert err.max() < 10.0  # bounded through the transients (the 8 m/s step itself)
    assert err[30:50].max() < 0.3  # holding station in the wind, after the integral has caught up
    assert err[-30:].max() < 0.3  # and flying at 8 m/s across it


def test_rotor_thrusts_stay_within_their_limits():
    sim = dynamic(n_envs=8, seed=2)
    rng = np.random.default_rng(0)
    saturated = 0
    for _ in range(60):
        _, _, _, _, info = sim.step(rng.uniform(-1, 1, (8, 1, 5)))
        f = sim.flight.rotor_thrust()
        assert f.min() >= 0.0 and f.max() <= 7.0
        ctrl = sim.flight.ctrl[:, sim.flight._rotor_ctrl]
        assert ctrl.min() >= 0.0 and ctrl.max() <= 7.0
        saturated += int(info["thrust_saturated"].sum())
    assert saturated > 0  # random commands do ask for more than the rotors give, and the info says so


def test_unreachable_speed_and_altitude_are_saturated_and_reported():
    sim = dynamic()
    for _ in range(100):
        _, _, _, _, info = sim.step(forward(45.0))
    assert info["command_saturated"][0, 0]
    assert np.linalg.norm(sim.drones.vel[0, 0, :2]) == pytest.approx(20.0, abs=0.5)  # dynamics.max_speed
    up = np.zeros((1, 1, 5))
    up[..., 2], up[..., 3] = 1.0, 1.0  # straight up (camera z) at 45 m/s
    z = []
    for _ in range(250):
        _, _, _, _, info = sim.step(up)
        z.append(sim.drones.pos[0, 0, 2])
    assert max(z) <= 150.0 + 0.5
    assert z[-1] == pytest.approx(150.0, abs=0.5)
    assert info["command_saturated"][0, 0] and not info["physics_failure"][0]


def test_allocation_priorities():
    model = build_flight_model(resolve("paper-single", fidelity="dynamic"))
    a = read_airframe(model, names.drone_prefix(0), "quadrotor.xml")
    g = control.make_gains(resolve("paper-single").dynamics, a)
    thrust = np.full(3, 4 * a.hover_thrust)
    torque = np.array([[0.0, 0.0, 0.0], [0.2, -0.1, 1.0], [10.0, 0.0, 0.0]])  # fits; yaw too big; roll too big
    f, sat = control.allocate(thrust, torque, g)
    assert f.min() >= 0.0 and f.max() <= 7.0
    assert list(sat) == [False, True, True]
    w = f @ a.mixer.T  # achieved [thrust, roll, pitch, yaw]
    np.testing.assert_allclose(w[0], [thrust[0], 0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(w[1, :3], [thrust[1], 0.2, -0.1], atol=1e-9)  # roll, pitch and thrust kept
    assert 0.0 < w[1, 3] < 1.0  # yaw given up, in part, with its sign
    assert w[2, 1] > 0.5 and w[2, 1] < 10.0  # roll as much as the rotors hold


# ---------------------------------------------------------------------------------------------------
# Both fidelities


def test_kinematic_and_dynamic_agree_when_still():
    over = dict(STILL)
    kin = Simulator(resolve("paper-single", **over), n_envs=3, seed=5)
    dyn = Simulator(resolve("paper-single", fidelity="dynamic", **over), n_envs=3, seed=5)
    np.testing.assert_allclose(dyn.drones.pos, kin.drones.pos, atol=1e-9)
    np.testing.assert_allclose(dyn.camera_frames, kin.camera_frames, atol=1e-9)  # MuJoCo's camera frame = the paper's
    np.testing.assert_allclose(dyn.obs, kin.obs, atol=1e-6)
    for _ in range(20):
        _, rk, _, _, ik = kin.step(hover(3))
        _, rd, _, _, idy = dyn.step(hover(3))
        np.testing.assert_array_equal(idy["visible"], ik["visible"])
        np.testing.assert_allclose(idy["disturbance"], ik["disturbance"], atol=1e-4)
        np.testing.assert_allclose(rd, rk, atol=1e-4)
    np.testing.assert_allclose(dyn.drones.pos, kin.drones.pos, atol=0.02)
    np.testing.assert_allclose(dyn.obs, kin.obs, atol=1e-3)


def test_dynamic_episodes_are_deterministic():
    rng = np.random.default_rng(3)
    acts = rng.uniform(-1, 1, (40, 4, 1, 5))
    runs = []
    for threads in (1, 2, 1):
        sim = dynamic(n_envs=4, seed=11, n_threads=threads)
        out = [sim.step(a)[0].copy() for a in acts]
        runs.append(np.stack(out))
    np.testing.assert_array_equal(runs[0], runs[2])
    np.testing.assert_array_equal(runs[0], runs[1])  # any thread count: bit-identical
    other = dynamic(n_envs=4, seed=12)
    assert not np.array_equal(other.step(acts[0])[0], runs[0][0])


def test_the_automatic_thread_count_uses_every_cpu_for_large_batches_and_changes_nothing():
    import os

    from wildsim.config import AUTO_THREADS_MIN_SIMS, mujoco_threads

    cpus = len(os.sched_getaffinity(0))
    assert mujoco_threads(None, AUTO_THREADS_MIN_SIMS) == cpus and mujoco_threads(None, 64) == 1
    assert mujoco_threads(1, 1024) == 1 and mujoco_threads(0, 4) == 0 and mujoco_threads(3, 4) == min(3, cpus)
    assert mujoco_threads(20_000, 4) == cpus  # no more threads than CPUs, whatever a saved config asks
    with pytest.raises(ConfigError, match=r"n_threads: must be in 0\.\.1024"):
        resolve("paper-single", n_threads=20_000)
    assert resolve("paper-single").n_threads is None  # the default: automatic
    n = AUTO_THREADS_MIN_SIMS
    acts = np.random.default_rng(5).uniform(-1, 1, (12, n, 1, 5))
    runs = []
    for threads in (1, None, 2):
        sim = dynamic(n_envs=n, seed=3, n_threads=threads)
        assert sim.flight.n_threads == (cpus if threads is None else threads)
        runs.append(np.stack([np.concatenate([sim.step(a)[0].ravel(), sim.drones.pos.ravel()]) for a in acts]))
    np.testing.assert_array_equal(runs[0], runs[1])  # 1 thread, every CPU, 2 threads: bit-identical
    np.testing.assert_array_equal(runs[0], runs[2])


def test_state_snapshot_continues_exactly():
    acts = np.random.default_rng(4).uniform(-1, 1, (20, 2, 1, 5))
    sim = dynamic(n_envs=2, seed=7, wind_kind="dryden")
    for a in acts[:10]:
        sim.step(a)
    state = sim.get_state()
    want = [sim.step(a)[0].copy() for a in acts[10:]]
    other = dynamic(n_envs=2, seed=99, wind_kind="dryden")
    other.set_state(state)
    got = [other.step(a)[0].copy() for a in acts[10:]]
    np.testing.assert_array_equal(np.stack(got), np.stack(want))


def test_physics_failure_terminates_the_env_and_is_counted():
    sim = dynamic(n_envs=2, seed=3)
    sim.step(hover(2))
    sim.flight.qvel[0, 0] = np.nan  # a diverged state in env 0
    obs, rew, term, trunc, info = sim.step(hover(2))
    assert list(info["physics_failure"]) == [True, False]
    assert list(term) == [True, False]
    assert TERMINATION_REASONS[int(info["episode"]["reason"][0])] == "physics_failure"
    assert np.isfinite(obs).all() and np.isfinite(rew).all() and np.isfinite(info["final_obs"]).all()
    sim.flight.qvel[1, 3:6] = 1e3  # spinning at 1000 rad/s (> dynamics.fail_rate)
    _, _, term, _, info = sim.step(hover(2))
    assert list(info["physics_failure"]) == [False, True] and term[1]
    for _ in range(5):  # both envs were reset and fly on
        obs, rew, term, _, info = sim.step(hover(2))
        assert not info["physics_failure"].any() and np.isfinite(obs).all()
    other = dynamic(n_envs=2, seed=4)  # a snapshot taken after failures restores without a false alarm
    other.set_state(sim.get_state())
    assert not other.step(hover(2))[4]["physics_failure"].any()


def test_wind_kinds_the_same_in_both_fidelities():
    for kind in ("gusty", "dryden"):
        kin = Simulator(resolve("paper-single", wind_kind=kind), n_envs=2, seed=8)
        dyn = Simulator(resolve("paper-single", wind_kind=kind, fidelity="dynamic"), n_envs=2, seed=8)
        for _ in range(10):
            kin.step(hover(2))
            dyn.step(hover(2))
        np.testing.assert_array_equal(dyn.wind, kin.wind)
        assert not np.allclose(kin.wind, kin.wind_base)


def test_dryden_turbulence_statistics():
    cfg = WindConfig(kind="dryden", speed=10.0, dryden_altitude=50.0)
    sigma, length = wind.dryden_scales(cfg.speed, cfg.dryden_altitude)
    # By hand at h = 50 m = 164 ft: k = 0.177 + 0.000823 x 164 = 0.312; sigma_w = 1 m/s, sigma_u = 1 / k^0.4.
    k = 0.177 + 0.000823 * 50.0 / 0.3048
    np.testing.assert_allclose(sigma, [k**-0.4, k**-0.4, 1.0])
    np.testing.assert_allclose(length, [50.0 / k**1.2, 50.0 / k**1.2, 50.0])
    rng = np.random.default_rng(0)
    n, steps, dt = 400, 3000, 0.1
    mean = np.tile([10.0, 0.0, 0.0], (n, 1))
    w = mean.copy()
    out = []
    for _ in range(steps):
        w = wind.advance(cfg, w, mean, rng.random((n, wind.DRAWS["dryden"])), dt)
        out.append(w - mean)
    t = np.stack(out)[1000:]  # after the start-up
    np.testing.assert_allclose(t.std(axis=(0, 1)), sigma, rtol=0.1)
    lag1 = (t[1:] * t[:-1]).mean(axis=(0, 1)) / t.var(axis=(0, 1))
    np.testing.assert_allclose(lag1, np.exp(-dt * cfg.speed / length), atol=0.02)


def test_interfaces_take_the_dynamic_fidelity():
    env = wildsim.make("paper-single", fidelity="dynamic")
    obs, _ = env.reset(seed=0)
    obs, rew, term, trunc, info = env.step(env.action_space.sample())
    assert obs.shape == env.observation_space.shape and "physics_failure" in info
    env.close()
    par = wildsim.make_parallel("paper-multi", fidelity="dynamic")
    obs, _ = par.reset(seed=0)
    obs, rew, term, trunc, info = par.step({a: par.action_space(a).sample() for a in par.agents})
    assert set(obs) == set(par.agents)
    vec = wildsim.make_rsl("paper-single", num_envs=4, seed=0, fidelity="dynamic")
    import torch

    obs, rew, done, extras = vec.step(torch.zeros(4, 5))
    assert "/physics/failures" in extras["log"]
