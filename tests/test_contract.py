"""The learners' env contract (``wildsim.interfaces.contract``) holds for every env a learner trains on, and ``check``
catches an env that breaks it."""

from __future__ import annotations

import numpy as np
import pytest

from wildsim.config import resolve
from wildsim.interfaces.contract import ACTION_SIZE, BatchedEnv, ContractError, check
from wildsim.sim.simulator import Simulator
from wildsim.train import toy


@pytest.mark.parametrize("make", [
    lambda: toy.ToyReach(3, seed=1),
    lambda: toy.ToyFleet(2, seed=1),
    lambda: Simulator(resolve("paper-single", behaviour="ee", **{"world.max_steps": 60}), n_envs=2, seed=0),
    lambda: Simulator(resolve("paper-multi", **{"world.max_steps": 40}), n_envs=2, seed=0),
], ids=["toy", "toy-fleet", "simulator", "simulator-fleet"])
def test_every_training_env_keeps_the_contract_through_whole_episodes(make):
    check(make())


def test_the_dynamic_fidelity_keeps_the_contract():
    check(Simulator(resolve("paper-single", fidelity="dynamic"), n_envs=2, seed=0), steps=20)


def test_the_simulator_at_its_full_episode_length_keeps_the_contract():
    sim = Simulator(resolve("paper-single"), n_envs=1, seed=0)
    assert sim.max_steps == 2048
    check(sim)


class _Forgetful(toy.ToyReach):
    """Restores the positions but not the generator: a snapshot does not continue exactly."""

    def set_state(self, s: dict) -> None:
        self.x, self.t, self.ret = s["x"].copy(), s["t"].copy(), s["ret"].copy()
        self._write_obs()
        self.rng = np.random.default_rng(12345)


class _Float64(toy.ToyReach):
    def step(self, action):
        obs, *rest = super().step(action)
        return (obs.astype(np.float64), *rest)


class _NoRecords(toy.ToyReach):
    def step(self, action):
        out = super().step(action)
        out[4].pop("final_obs", None)
        return out


@pytest.mark.parametrize("cls, promise", [
    (_Forgetful, "continues exactly"), (_Float64, "float32"), (_NoRecords, "final_obs"),
])
def test_check_names_the_broken_promise(cls, promise):
    with pytest.raises(ContractError, match=promise):
        check(cls(2, seed=0, max_steps=3))


def test_an_object_missing_a_method_is_not_a_batched_env():
    class NoSnapshot:
        n_envs, n_drones, obs_size, max_steps, obs = 1, 1, 5, 3, np.zeros((1, 1, 5), np.float32)

        def step(self, action):
            raise AssertionError

        def reset(self, seed=None):
            return self.obs

    assert not isinstance(NoSnapshot(), BatchedEnv)
    with pytest.raises(ContractError, match="every attribute and method"):
        check(NoSnapshot())
    assert ACTION_SIZE == 5
