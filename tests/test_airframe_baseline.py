"""The airframe-aware baseline (``wildsim.policies.baselines.airframe_act``): automatic for one drone in dynamic
fidelity only (the paper's kinematic baseline bit for bit), its limits read from the airframe and its controller's
config, the camera's real pitch accounted for, and hand-worked values of its approach profile."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from wildsim.config import resolve
from wildsim.flight.dynamics import envelope
from wildsim.policies import baselines
from wildsim.sim.simulator import ObsLayout, Simulator


def test_kinematic_baseline_is_the_paper_one_bit_for_bit():
    cfg = resolve("paper-single")
    sim = Simulator(cfg, n_envs=4, seed=42)
    pol = baselines.policy(cfg)
    for _ in range(30):
        a = pol(sim.obs)
        np.testing.assert_array_equal(a, baselines.act(sim.obs, sim.layout))
        sim.step(a)
    # Asked for explicitly, the airframe-aware controller is another one (it is not what the kinematic rows use).
    assert not np.array_equal(baselines.policy(cfg, airframe=True)(sim.obs), baselines.act(sim.obs, sim.layout))


def test_the_envelope_is_read_from_the_airframe_and_the_controller_config():
    env = envelope(resolve("paper-single", fidelity="dynamic"))
    assert env.max_speed == 20.0 and env.max_climb == 8.0 and env.max_descent == 6.0  # DynamicsConfig defaults
    assert env.accel_horizontal == pytest.approx(9.81 * np.tan(np.radians(40.0)))  # flight.xml's g, tilt 40 deg
    assert env.response_time == pytest.approx(1.0 / 3.0)  # vel_kp 3 /s
    assert env.camera_pitch == pytest.approx(np.radians(35.0))
    other = envelope(resolve("paper-single", fidelity="dynamic",
                             **{"dynamics.max_speed": 12.0, "dynamics.tilt_max_deg": 30.0, "dynamics.vel_kp": 4.0}))
    assert (other.max_speed, other.response_time) == (12.0, 0.25)
    assert other.accel_horizontal == pytest.approx(9.81 * np.tan(np.radians(30.0)))


def test_approach_profile_hand_worked():
    f = baselines.approach
    # min(gain |e|, sqrt(2 a |e|), v_max): 8 m at gain 1 /s, a = 1 m/s^2 -> min(8, 4, 10) = 4 m/s.
    assert f(np.array(8.0), 1.0, 1.0, 10.0) == pytest.approx(4.0)
    assert f(np.array(-0.5), 1.0, 1.0, 10.0) == pytest.approx(-0.5)  # near the goal: the proportional part
    assert f(np.array(1000.0), 1.0, 1.0, 10.0) == pytest.approx(10.0)  # far: the speed limit
    assert f(np.array(0.0), 1.0, 1.0, 10.0) == 0.0


def _obs(view_depression_deg: float, v_angle_deg: float) -> tuple[np.ndarray, ObsLayout]:
    """One drone's observation: its camera looking ``view_depression_deg`` down, its target visible at the
    stand-off distance (ratio 0.5 of a 200 m range) and ``v_angle_deg`` above the image centre."""
    lay = ObsLayout(1, 1)
    o = np.zeros((1, 1, lay.size))
    dep = np.radians(view_depression_deg)
    o[..., lay.VIEW] = [np.cos(dep), 0.0, -np.sin(dep)]
    o[..., lay.index("altitude")] = 0.4
    o[..., lay.index("range")] = 1.0
    o[..., lay.index("hfov")] = 140.0 / 180.0
    o[..., lay.index("vfov")] = 90.0 / 180.0
    o[..., lay.index("visible", animal=0)] = 1.0
    o[..., lay.index("distance", animal=0)] = 0.5
    o[..., lay.index("v_angle", animal=0)] = v_angle_deg / 45.0
    o[..., lay.index("is_target", animal=0)] = 1.0
    return o, lay


def test_the_target_angle_is_read_in_the_commanded_camera_frame():
    cfg = resolve("paper-single", fidelity="dynamic")
    scales = baselines.AirframeScales.of(cfg)
    # The airframe pitched 10 deg nose-down: the camera looks 45 deg down, and a target 10 deg above the image
    # centre is on the commanded (35 deg) centre line, where the stand-off holds: hover, no climb.
    obs, lay = _obs(45.0, 10.0)
    a = baselines.airframe_act(obs, lay, scales)
    assert a[0, 0, 3] == -1.0  # speed -1: hover
    # With a pitch-stabilised camera the same observation means the target is truly 10 deg high: climb (up > 0).
    held = dataclasses.replace(scales, envelope=dataclasses.replace(scales.envelope, pitch_stabilised=True))
    b = baselines.airframe_act(obs, lay, held)
    assert b[0, 0, 2] > 0.99 and b[0, 0, 3] > -1.0
    # The paper's controller reads the tilted frame: it climbs here.
    assert baselines.act(obs, lay)[0, 0, 2] > 0.99


def test_dynamic_baseline_commands_within_the_envelope_and_keeps_its_target():
    # A slower controller limit than the default 20 m/s: the commands follow it (read from the config), nothing is
    # saturated, and the target stays in view.
    for limit, seed in ((8.0, 42), (20.0, 43)):
        cfg = resolve("paper-single", fidelity="dynamic", n_threads=1, **{"dynamics.max_speed": limit})
        sim = Simulator(cfg, n_envs=2, seed=seed, autoreset=False)
        pol = baselines.policy(cfg)  # automatic: one drone, dynamic fidelity
        seen, fastest, saturated = [], 0.0, 0
        for _ in range(120):
            _, _, _, _, info = sim.step(pol(sim.obs))
            seen.append(sim.obs[..., sim.layout.index("visible", animal=0)].copy())
            fastest = max(fastest, float(np.linalg.norm(info["velocity_command"][..., :2], axis=-1).max()))
            saturated += int(info["command_saturated"].sum())
        assert saturated == 0, limit
        assert fastest <= limit + 1e-9, limit
        assert np.mean(seen) > 0.95, limit


def test_airframe_baseline_is_for_one_drone():
    cfg = resolve("paper-single", fidelity="dynamic", drones="D2,D2")
    with pytest.raises(ValueError, match="flies one drone"):
        baselines.policy(cfg, airframe=True)
    assert baselines.policy(cfg) is not None  # automatic: the fleet baseline, as before
    with pytest.raises(ValueError, match="accel_fraction"):
        baselines.policy(resolve("paper-single", fidelity="dynamic"),
                         airframe_params=baselines.AirframeParams(accel_fraction=0.0))
