"""The simulator's parts: one flight protocol for both fidelities, the observation written by names, the reward
as a table of named terms, termination reasons by name, the action size from the contract."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from wildsim.config import resolve
from wildsim.flight import base as flight
from wildsim.flight.dynamics import DynamicFlight
from wildsim.flight.kinematics import KinematicFlight
from wildsim.interfaces.contract import ACTION_SIZE
from wildsim.sensing.observation import ANIMAL_FEATURES, DRONE_FEATURES, ObsLayout
from wildsim.sim import simulator as sim
from wildsim.task import episode
from wildsim.task.reward_terms import TERMS

PROTOCOL_METHODS = ("reset", "move", "frames", "quat", "gimbal", "yaw_reference", "get_state", "set_state")


@pytest.mark.parametrize("cls", [KinematicFlight, DynamicFlight])
def test_flights_share_one_constructor_and_the_protocol(cls):
    want = list(inspect.signature(flight.Flight.__init__).parameters)
    assert list(inspect.signature(cls.__init__).parameters) == want
    for name in PROTOCOL_METHODS:
        assert callable(getattr(cls, name)), name


@pytest.mark.parametrize("fidelity", ["kinematic", "dynamic"])
def test_make_flight_picks_the_fidelity_once(fidelity):
    s = sim.Simulator(resolve("paper-single", fidelity=fidelity, line_of_sight=False), n_envs=2, seed=0)
    assert type(s.flight).__name__ == flight.FLIGHTS[fidelity].split(":")[1]
    assert s.flight.still_speed > 0.0


def test_named_slices_agree_with_the_feature_names():
    lay = ObsLayout(2, 3)
    assert list(range(lay.size))[lay.VIEW] == [lay.index(f) for f in ("view_x", "view_y", "view_z")]
    assert lay.ALTITUDE == DRONE_FEATURES.index("altitude")
    named = {"visible": lay.VISIBLE, "distance": lay.DISTANCE, "v_angle": lay.V_ANGLE, "h_angle": lay.H_ANGLE,
             "since_seen": lay.SINCE, "is_target": lay.IS_TARGET}
    for name, i in named.items():
        assert ANIMAL_FEATURES[i] == name
    assert ANIMAL_FEATURES[lay.VEL] == ("vel_x", "vel_y", "vel_z")
    assert ANIMAL_FEATURES[lay.SEEN] == ("seen_distance", "seen_v_angle", "seen_h_angle")
    obs = np.arange(2 * 2 * lay.size, dtype=float).reshape(2, 2, lay.size)
    blocks = lay.animal_blocks(obs)  # (n, D, A, 12)
    assert blocks[1, 0, 2, lay.SINCE] == obs[1, 0, lay.index("since_seen", animal=2)]
    assert sim.ObsLayout is ObsLayout  # re-exported


def test_reset_observation_by_name():
    s = sim.Simulator(resolve("paper-multi", line_of_sight=False), n_envs=2, seed=1)
    blocks = s.layout.animal_blocks(s.obs)
    assert np.all(blocks[..., s.layout.SINCE][~s.visible] == 1.0)  # never seen: time since seen starts at 1
    assert np.all(blocks[..., s.layout.IS_TARGET].sum(-1) == 1)  # one target per drone
    np.testing.assert_allclose(np.linalg.norm(s.obs[..., s.layout.VIEW], axis=-1), 1.0, rtol=1e-6)


def test_reward_terms_are_the_named_table():
    s = sim.Simulator(resolve("paper-multi", line_of_sight=False), n_envs=2, seed=2)
    _, _, _, _, info = s.step(np.zeros((2, s.n_drones, ACTION_SIZE)))
    assert tuple(info["reward_terms"]) == TERMS
    assert all(v.shape == (2,) for v in info["reward_terms"].values())


def test_termination_reasons_by_name():
    assert sim.TERMINATION_REASONS is episode.TERMINATION_REASONS
    lost = np.array([True, False, False, True, False])
    hard = np.array([False, True, False, True, False])
    failed = np.array([False, False, False, True, True])
    ended = [("physics_failure", failed), ("lost", lost), ("hard", hard)]  # in priority order
    names = [episode.TERMINATION_REASONS[r] for r in episode.termination_reason(ended)]
    assert names == ["lost", "hard", "time_limit", "physics_failure", "physics_failure"]
    # The endings a config has, chosen once, in that order; a hard violation ends nothing unless it terminates.
    assert [e.reason for e in episode.endings(50, False)] == ["physics_failure", "lost"]
    assert [e.reason for e in episode.endings(50, True, collision=lambda pos: pos[..., 2] < 0)] == [
        "physics_failure", "collision", "lost", "hard"]


def test_action_size_from_the_contract():
    s = sim.Simulator(resolve("paper-single", line_of_sight=False), n_envs=1, seed=0)
    assert s.check_action(np.zeros((1, ACTION_SIZE))).shape == (1, 1, ACTION_SIZE)
    with pytest.raises(ValueError, match="action: expected shape"):
        s.check_action(np.zeros((1, 1, ACTION_SIZE + 1)))
