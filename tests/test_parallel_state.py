"""PettingZoo's global state of the fleet env (``MonitoringParallelEnv.state``): PettingZoo's own state and parallel
API tests, and the layout worked out from the simulator's arrays."""

from __future__ import annotations

import warnings

import numpy as np
from pettingzoo.test import parallel_api_test
from pettingzoo.test.state_test import test_parallel_env as state_parallel_test
from pettingzoo.test.state_test import test_state as state_aec_test
from pettingzoo.test.state_test import test_state_space as state_space_test
from pettingzoo.utils.conversions import parallel_to_aec

import wildsim
from wildsim.interfaces.envs import ANIMAL_STATE, DRONE_STATE

SHORT = {"world.max_steps": 20}


def test_pettingzoo_state_and_parallel_api_tests_pass():
    env = wildsim.make_parallel("paper-multi", **SHORT)
    parallel_api_test(env, num_cycles=25)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        aec = parallel_to_aec(wildsim.make_parallel("paper-multi", **SHORT))
        state_space_test(aec)
        state_aec_test(aec, num_cycles=25)
        state_parallel_test(wildsim.make_parallel("paper-multi", **SHORT))
    # The only warnings: positions and velocities are unbounded (documented), nothing about the state itself.
    assert {str(w.message) for w in caught} <= {
        "Environment's minimum state space value is -infinity. This is probably too low.",
        "Environment's maximum state space value is infinity. This is probably too high"}


def test_state_is_the_drones_then_the_animals_then_time():
    env = wildsim.make_parallel("paper-multi", drones="D1,D2", n_animals=3, **SHORT)
    env.reset(seed=4)
    env.step({a: np.full(5, 0.5, np.float32) for a in env.agents})
    d, a = 2, 3
    state = env.state()
    assert state.shape == (d * len(DRONE_STATE) + a * len(ANIMAL_STATE) + 1,) == env.state_space.shape
    assert state.dtype == np.float32 and env.state_space.contains(state)
    sim = env.sim
    drones = state[: d * 8].reshape(d, 8)
    animals = state[d * 8: d * 8 + a * 7].reshape(a, 7)
    np.testing.assert_allclose(drones[:, :3], sim.drones.pos[0], rtol=1e-6)  # m, world frame
    np.testing.assert_allclose(drones[:, 3:6], sim.drones.vel[0], rtol=1e-6, atol=1e-6)  # m/s
    np.testing.assert_allclose(drones[:, 6], np.cos(sim.drones.yaw[0]), atol=1e-6)
    np.testing.assert_allclose(drones[:, 7], np.sin(sim.drones.yaw[0]), atol=1e-6)
    np.testing.assert_allclose(animals[:, :3], sim.animals.pos[0], rtol=1e-6)
    np.testing.assert_allclose(animals[:, 3:6], sim.animals.heading[0] * sim.animals.speed[0][:, None], atol=1e-6)
    np.testing.assert_array_equal(animals[:, 6], sim.animals.response[0])
    assert state[-1] == np.float32(1 / 20)  # one step of 20
