"""The dm_env adapter (``wildsim.interfaces.dm``): dm_env's own conformance tests, and discounts on termination vs
truncation."""

from __future__ import annotations

import dm_env
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import specs, test_utils

import wildsim

MAX_STEPS = 5


class SingleDroneConformance(test_utils.EnvironmentTestMixin, absltest.TestCase):
    """dm_env's contract tests; the action sequence runs past two episode ends, so the LAST -> FIRST rules are
    checked too."""

    def make_object_under_test(self):
        return wildsim.make_dm("paper-single", seed=0, **{"world.max_steps": MAX_STEPS})

    def make_action_sequence(self):
        rng = np.random.default_rng(0)
        for _ in range(2 * MAX_STEPS + 3):
            yield rng.uniform(-1, 1, 5).astype(np.float32)


class FleetConformance(test_utils.EnvironmentTestMixin, absltest.TestCase):
    def make_object_under_test(self):
        return wildsim.make_dm("paper-multi", seed=0, **{"world.max_steps": MAX_STEPS})

    def make_action_sequence(self):
        for _ in range(MAX_STEPS + 2):
            yield np.zeros((2, 5), np.float32)


def test_specs_are_named_and_match_the_gymnasium_spaces():
    env = wildsim.make_dm("paper-multi")
    obs, act = env.observation_spec(), env.action_spec()
    assert isinstance(obs, specs.BoundedArray) and obs.name == "observation" and obs.dtype == np.float32
    assert isinstance(act, specs.BoundedArray) and act.name == "action" and act.shape == (2, 5)
    space = env.gym_env.observation_space
    assert obs.shape == space.shape and np.array_equal(obs.minimum, space.low)
    assert env.reward_spec().name == "reward" and env.discount_spec().name == "discount"


def test_truncation_has_discount_one_and_the_record():
    env = wildsim.make_dm("paper-single", seed=0, **{"world.max_steps": 3})
    ts = env.reset()
    assert ts.first() and ts.reward is None and ts.discount is None
    types = []
    while not ts.last():
        ts = env.step(np.zeros(5, np.float32))
        types.append(ts.step_type)
    assert types == [dm_env.StepType.MID, dm_env.StepType.MID, dm_env.StepType.LAST]
    assert ts.discount == 1.0 and env.info["wildsim_episode"]["reason"] == "time_limit"
    assert env.step(np.zeros(5, np.float32)).first()  # the next step starts a new episode


def test_termination_has_discount_zero():
    # lost_grace = 1: the target out of view for one step ends the episode. Flying backwards and up at full speed
    # with the camera turning (action: forward -1, up 1, speed 1, yaw rate 1) loses it within a few steps.
    env = wildsim.make_dm("paper-single", seed=0, **{"reward.lost_grace": 1})
    env.reset()
    action = np.array([-1.0, 0.0, 1.0, 1.0, 1.0], np.float32)
    for _ in range(200):
        ts = env.step(action)
        if ts.last():
            break
    assert ts.last() and ts.discount == 0.0
    assert env.info["wildsim_episode"]["reason"] == "lost"


def test_one_seed_gives_one_sequence_of_episodes():
    def first_observations(seed):
        env = wildsim.make_dm("paper-single", seed=seed, **{"world.max_steps": 2})
        out, ts = [], env.reset()
        for _ in range(7):  # FIRST MID LAST, FIRST MID LAST, FIRST
            if ts.first():
                out.append(ts.observation)
            ts = env.step(np.zeros(5, np.float32))
        return np.stack(out)

    a = first_observations(3)
    assert a.shape[0] == 3 and not np.array_equal(a[0], a[1])  # later episodes continue the generator
    np.testing.assert_array_equal(a, first_observations(3))
    assert not np.array_equal(a[0], first_observations(4)[0])


@pytest.mark.parametrize("preset", ["paper-single", "paper-multi"])
def test_the_adapter_is_a_dm_env(preset):
    assert isinstance(wildsim.make_dm(preset), dm_env.Environment)
