"""Gymnasium 1.x vector conventions of the batched vector env: both autoreset modes give what
``gymnasium.vector.SyncVectorEnv`` over single ``wildsim.make`` envs gives for the same seeds (observations, rewards,
terminations, truncations and every info entry, ``final_obs``/``final_info`` included), and Gymnasium's own vector
wrappers run over it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import wildsim
from wildsim.interfaces.envs import MonitoringVectorEnv
from wildsim.task.episode import INFO_KEY

# Episodes that end both ways within a few steps: the time limit (9 steps) and a lost target (2 steps' grace).
SHORT = {"world.max_steps": 9, "reward.lost_grace": 2}
MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)


def _actions(n: int, steps: int, seed: int = 0) -> np.ndarray:
    """Random actions in the odd envs (they keep their target to the time limit), full speed ahead in the even ones
    (they lose it)."""
    act = np.random.default_rng(seed).uniform(-1, 1, (steps, n, 5)).astype(np.float32)
    act[:, ::2] = [1, 0, 0, 1, 1]
    return act


def assert_same(a, b, path="info"):
    """Equal nested infos: the same keys, dtypes and values (NaN equal to NaN, object arrays element by element)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), f"{path}: keys {sorted(a)} != {sorted(b)}"
        for k in a:
            assert_same(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert isinstance(b, np.ndarray) and b.dtype == object and a.shape == b.shape, path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{path}[{i}]")
    elif a is None or isinstance(a, str):
        assert a == b, path
    else:
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype, f"{path}: dtype {a.dtype} != {b.dtype}"
        np.testing.assert_array_equal(a, b, err_msg=path)


@pytest.mark.parametrize("mode", MODES)
def test_same_as_sync_vector_env_over_single_envs(mode):
    n = 4
    ours = wildsim.make_vec("paper-single", n, autoreset_mode=mode, **SHORT)
    ref = SyncVectorEnv([lambda: wildsim.make(**SHORT) for _ in range(n)], autoreset_mode=mode)
    assert ours.metadata["autoreset_mode"] == ref.metadata["autoreset_mode"] == mode
    o1, i1 = ours.reset(seed=3)
    o2, i2 = ref.reset(seed=3)
    np.testing.assert_array_equal(o1, o2)
    assert_same(i1, i2)
    ends = {"lost": 0, "time_limit": 0}
    for act in _actions(n, 30):
        r1, r2 = ours.step(act), ref.step(act)
        for name, x, y in zip(("obs", "reward", "terminated", "truncated"), r1[:4], r2[:4], strict=True):
            assert x.dtype == y.dtype, name
            np.testing.assert_array_equal(x, y, err_msg=name)
        assert_same(r1[4], r2[4])
        rec = r1[4]["final_info"] if mode == AutoresetMode.SAME_STEP and "final_info" in r1[4] else r1[4]
        for reason in rec.get(INFO_KEY, {}).get("reason", np.array([], object))[rec.get("_" + INFO_KEY, [])]:
            ends[reason] += 1
    assert ends["lost"] > 0 and ends["time_limit"] > 0  # both endings and several auto-resets


def test_gymnasium_make_vec_and_vector_kwargs_pick_the_mode():
    vec = gym.make_vec("wildsim/PaperSingle-v0", num_envs=2, **SHORT)
    assert isinstance(vec.unwrapped, MonitoringVectorEnv) and vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    vec = gym.make_vec("wildsim/PaperSingle-v0", num_envs=2, autoreset_mode=AutoresetMode.SAME_STEP, **SHORT)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP and vec.unwrapped.cfg.world.max_steps == 9
    vec = wildsim.make_vec("paper-single", 2, vector_kwargs={"autoreset_mode": "SameStep"})
    assert vec.autoreset_mode == AutoresetMode.SAME_STEP
    sync = gym.make_vec("wildsim/PaperSingle-v0", num_envs=2, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP})
    assert sync.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    with pytest.raises(ValueError, match="autoreset_mode: must be one of"):
        wildsim.make_vec("paper-single", 2, autoreset_mode="disabled")
    with pytest.raises(ValueError, match="vector_kwargs: the batched vector env takes only 'autoreset_mode'"):
        wildsim.make_vec("paper-single", 2, vector_kwargs={"copy": False})


WRAPPERS = {
    "NormalizeObservation": lambda v: gym.wrappers.vector.NormalizeObservation(v),
    "NormalizeReward": lambda v: gym.wrappers.vector.NormalizeReward(v),
    "RecordEpisodeStatistics": lambda v: gym.wrappers.vector.RecordEpisodeStatistics(v),
    "ClipReward": lambda v: gym.wrappers.vector.ClipReward(v, 0.0, 0.5),
    "ClipAction": lambda v: gym.wrappers.vector.ClipAction(v),
    "RescaleAction": lambda v: gym.wrappers.vector.RescaleAction(v, 0.0, 1.0),
    "TransformObservation": lambda v: gym.wrappers.vector.TransformObservation(v, lambda o: 2 * o),
    "TransformReward": lambda v: gym.wrappers.vector.TransformReward(v, lambda r: r - 1),
    "DtypeObservation": lambda v: gym.wrappers.vector.DtypeObservation(v, np.float64),
    "FlattenObservation": lambda v: gym.wrappers.vector.FlattenObservation(v),
    "DictInfoToList": lambda v: gym.wrappers.vector.DictInfoToList(v),
    "VectorizeTransformObservation": lambda v: gym.wrappers.vector.VectorizeTransformObservation(
        v, gym.wrappers.TransformObservation, func=lambda o: o[:3],
        observation_space=gym.spaces.Box(-1, 1, (3,), np.float32)),
}
# (NumpyToTorch and the other array conversions need array_api_compat, not installed here.)


@pytest.mark.parametrize("name", sorted(WRAPPERS))
def test_every_gymnasium_vector_wrapper_runs(name):
    vec = WRAPPERS[name](wildsim.make_vec("paper-single", 4, **SHORT))
    vec.reset(seed=0)
    episodes = 0
    for act in _actions(4, 12):
        act = act if name != "RescaleAction" else (act + 1) / 2
        _, rew, term, trunc, info = vec.step(act)
        episodes += int(np.sum(np.asarray(term) | np.asarray(trunc)))
        if name == "ClipReward":
            assert (np.asarray(rew) <= 0.5).all()
        if name == "DictInfoToList":
            assert isinstance(info, list) and len(info) == 4
            continue
        if name == "RecordEpisodeStatistics" and "episode" in info:
            assert (info["episode"]["l"][info["_episode"]] <= 9).all()
    assert episodes > 0


def test_wildsim_make_and_gymnasium_make_accept_the_same_ids():
    for preset, name in zip(wildsim.PRESETS, wildsim.GYMNASIUM_IDS, strict=True):
        for ours in (wildsim.make(preset, **SHORT), wildsim.make(name, **SHORT), wildsim.make(f"wildsim:{name}",
                                                                                              **SHORT)):
            theirs = gym.make(name, **SHORT)
            assert ours.observation_space == theirs.observation_space and ours.action_space == theirs.action_space
            assert ours.spec.id == theirs.spec.id == name
            o1, _ = ours.reset(seed=1)
            o2, _ = theirs.reset(seed=1)
            np.testing.assert_array_equal(o1, o2)
    fleet = wildsim.make("paper-multi")
    assert fleet.observation_space.shape[0] == fleet.cfg.n_drones > 1 and fleet.action_space.shape == (
        fleet.cfg.n_drones, 5)
    assert wildsim.make_vec("wildsim/PaperSingle-v0", 2).num_envs == 2
    assert wildsim.make_parallel("wildsim/PaperMulti-v0").possible_agents == ["drone0", "drone1", "drone2"][
        : fleet.cfg.n_drones]
    with pytest.raises(wildsim.ConfigError, match="no wildsim Gymnasium id 'wildsim/Nope-v0'"):
        wildsim.make("wildsim/Nope-v0")


def test_the_gymnasium_pages_autoreset_example_runs():
    import re
    from pathlib import Path

    page = Path(__file__).resolve().parent.parent / "docs" / "gymnasium.md"
    blocks = [b for b in re.findall(r"```python\n(.*?)```", page.read_text(), re.S) if "AutoresetMode" in b]
    assert len(blocks) == 1
    scope: dict = {}
    exec(compile(blocks[0], str(page), "exec"), scope)  # noqa: S102 - our own documentation
    vec = scope["vec"]
    assert isinstance(vec, gym.wrappers.vector.NormalizeObservation)
    assert vec.unwrapped.autoreset_mode == AutoresetMode.NEXT_STEP
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (8, 20)
