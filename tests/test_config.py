"""Configuration: presets hold the spec's constants, overrides by dotted path, clear errors, and action
validation in the simulator."""

from __future__ import annotations

import numpy as np
import pytest

from wildsim.config import DRONE_TYPES, ConfigError, DroneType, EnvConfig, resolve
from wildsim.sim.simulator import Simulator

# ---------------------------------------------------------------------------------------------------
# Presets and overrides


def test_paper_single_defaults():
    cfg = resolve("paper-single")
    assert cfg.world.dt == 0.1 and cfg.world.max_steps == 2048 and cfg.world.animal_spawn_radius == 400.0
    assert cfg.disturbance.s_xy == 80.0 and cfg.disturbance.s_z == 60.0
    assert (cfg.disturbance.w_angle, cfg.disturbance.w_head, cfg.disturbance.w_axis) == (1.0, 1.0, 0.2)
    assert cfg.response.tau_avoid == 0.5 and cfg.response.tau_flee == 0.7 and cfg.response.renormalise_avoid
    assert cfg.reward.alpha == 0.55 and cfg.reward.lost_grace == 50 and not cfg.reward.terminate_on_hard
    (d,) = cfg.drones
    assert (d.hfov_deg, d.vfov_deg, d.view_range, d.v_max, d.multiplier, d.spawn_min, d.spawn_max) == (
        140.0, 90.0, 200.0, 45.0, 1.0, 70.0, 90.0)
    assert cfg.movement.lpoi_epsilon == 0.3  # not the authors' 0.1


def test_paper_multi_defaults():
    cfg = resolve("paper-multi")
    assert cfg.response.tau_avoid == 0.40 and cfg.response.avoid_on_max_single
    assert cfg.world.animal_spawn_radius == 200.0
    assert (cfg.reward.beta_speed, cfg.reward.beta_yaw, cfg.reward.beta_turn) == (0.01, 0.01, 0.02)
    assert cfg.reward.terminate_on_hard and cfg.reward.hard_radius == 5.0
    assert [(t.name, t.multiplier) for t in (DRONE_TYPES["D1"], DRONE_TYPES["D2"], DRONE_TYPES["D3"])] == [
        ("D1", 1.0), ("D2", 1.1), ("D3", 1.2)]


def test_overrides_dotted_double_underscore_and_aliases():
    assert resolve("paper-single", **{"reward.alpha": 0.5}).reward.alpha == 0.5
    assert resolve("paper-single", reward__alpha=0.25).reward.alpha == 0.25
    assert resolve("paper-single", behaviour="ee").movement.behaviour == "ee"
    assert resolve("paper-single", behavior="poi").movement.behaviour == "poi"
    assert resolve("paper-single", wind_kind="gusty").wind.kind == "gusty"
    assert resolve("paper-single", **{"movement.crw.turn_sigma": 0.0}).movement.crw.turn_sigma == 0.0
    cfg = resolve("paper-multi", drones="D1,D2,D3")
    assert [t.name for t in cfg.drones] == ["D1", "D2", "D3"]
    # strings from a command line are coerced
    assert resolve("paper-single", **{"world.max_steps": "7"}).world.max_steps == 7
    assert resolve("paper-single", **{"response.renormalise_avoid": "false"}).response.renormalise_avoid is False
    # species preset
    cfg = resolve("paper-single", species="jackal")
    assert cfg.movement.crw.persistence == 1.2 and cfg.movement.lpoi_epsilon == 0.2


# ---------------------------------------------------------------------------------------------------
# Errors name the field


def test_unknown_preset_with_did_you_mean():
    with pytest.raises(ConfigError, match=r"unknown preset 'paper-singel'.*did you mean 'paper-single'"):
        resolve("paper-singel")


def test_unknown_key_with_did_you_mean():
    with pytest.raises(ConfigError, match=r"reward\.alpah.*did you mean 'alpha'"):
        resolve("paper-single", **{"reward.alpah": 0.5})
    with pytest.raises(ConfigError, match=r"rewrd\.alpha.*did you mean 'reward'"):
        resolve("paper-single", **{"rewrd.alpha": 0.5})
    with pytest.raises(ConfigError, match=r"drones: unknown drone type 'D9'"):
        resolve("paper-multi", drones="D1,D9")


@pytest.mark.parametrize("alpha", [1.5, -0.1])
def test_alpha_out_of_range(alpha):
    with pytest.raises(ConfigError, match=r"reward\.alpha"):
        resolve("paper-single", **{"reward.alpha": alpha})


def test_alpha_bounds_are_accepted():
    assert resolve("paper-single", **{"reward.alpha": 0.0}).reward.alpha == 0.0
    assert resolve("paper-single", **{"reward.alpha": 1.0}).reward.alpha == 1.0


def test_negative_fov_names_the_drone_field():
    with pytest.raises(ConfigError, match=r"drones\[0\]\.hfov_deg"):
        EnvConfig(drones=(DroneType(hfov_deg=-1.0),)).validate()
    with pytest.raises(ConfigError, match=r"drones\[1\]\.vfov_deg"):
        EnvConfig(drones=(DroneType(), DroneType(vfov_deg=200.0))).validate()
    with pytest.raises(ConfigError, match=r"drones\[0\]\.view_range"):
        EnvConfig(drones=(DroneType(view_range=0.0),)).validate()


@pytest.mark.parametrize("key, value, field", [
    ("response.tau_flee", 0.3, "response.tau_flee"),  # below tau_avoid 0.5
    ("movement.behaviour", "levy", "movement.behaviour"),
    ("movement.crw.smooth", 1.5, "movement.crw.smooth"),
    ("world.dt", 0.0, "world.dt"),
    ("wind.kind", "hurricane", "wind.kind"),
    ("n_animals", 0, "n_animals"),
    ("reward.alpha", float("nan"), "reward.alpha"),
])
def test_other_out_of_range_values(key, value, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        resolve("paper-single", **{key: value})


def test_config_error_is_a_value_error():
    assert issubclass(ConfigError, ValueError)


# ---------------------------------------------------------------------------------------------------
# Actions


@pytest.fixture(scope="module")
def cfg():
    return resolve("paper-single")


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_raises(cfg, bad):
    sim = Simulator(cfg, n_envs=2, seed=0)
    act = np.zeros((2, 1, 5))
    act[1, 0, 3] = bad
    with pytest.raises(ValueError, match="action"):
        sim.step(act)


@pytest.mark.parametrize("shape", [(2, 1, 4), (2, 2, 5), (3, 1, 5), (5,), (2, 5, 1)])
def test_wrong_action_shape_raises(cfg, shape):
    sim = Simulator(cfg, n_envs=2, seed=0)
    with pytest.raises(ValueError, match="action"):
        sim.step(np.zeros(shape))


def test_out_of_range_actions_are_clipped(cfg):
    rng = np.random.default_rng(0)
    a = Simulator(cfg, n_envs=2, seed=9)
    b = Simulator(cfg, n_envs=2, seed=9)
    for _ in range(20):
        act = rng.uniform(-3.0, 3.0, (2, 1, 5))
        oa, ra, ta, ua, _ = a.step(act)
        ob, rb, tb, ub, _ = b.step(np.clip(act, -1.0, 1.0))
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(ta, tb)
        np.testing.assert_array_equal(a.drones.pos, b.drones.pos)
    # and the clipped speed never exceeds v_max
    assert np.all(a.drones.speed <= 45.0)
    np.testing.assert_array_equal(a.check_action(np.full((2, 1, 5), 7.0)), np.ones((2, 1, 5)))
