"""Every preset x animal model x fidelity x interface, in one parametrised file (dm_control's ``suite_test`` is the
model): the env builds, resets, steps past an episode's end (short episodes, so every interface's end and reset
happen), keeps its spaces at every step, and gives the same trajectory again for the same seed while another seed
gives another. Interfaces: Gymnasium (one env; a fleet under one controller through ``gymnasium.make``), the
Gymnasium vector env, Stable-Baselines3's VecEnv and TorchRL's EnvBase (both, a fleet too), PettingZoo (fleets),
rsl-rl and dm_env (single drone). The landscape presets (a terrain and vegetation each) run every interface with one
animal model and every model through Gymnasium, marked slow."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import torch

import wildsim
from wildsim.core.registry import ANIMAL_MODELS
from wildsim.interfaces import registration

STEPS = 45  # past the end of a 30-step episode
SHORT = {"world.max_steps": 30}
LANDSCAPES = ("forest", "savanna")


def _drones(preset: str) -> int:
    return wildsim.resolve(preset).n_drones


def _cases():
    models = ANIMAL_MODELS.names(synthetic=True)
    for preset in wildsim.PRESETS:
        single = _drones(preset) == 1
        interfaces = ("gymnasium", "vector", "sb3", "torchrl") + (("rsl", "dm") if single else ("pettingzoo",))
        for model in models:
            for fidelity in ("kinematic", "dynamic"):
                for interface in interfaces:
                    if preset in LANDSCAPES and model != models[0] and interface != "gymnasium":
                        continue  # a landscape: every interface with one model, every model through Gymnasium
                    marks = [pytest.mark.slow] if preset in LANDSCAPES else []
                    yield pytest.param(preset, model, fidelity, interface, marks=marks,
                                       id=f"{preset}-{model}-{fidelity}-{interface}")


def _actions(seed: int, shape: tuple[int, ...]) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.uniform(-1.0, 1.0, shape).astype(np.float32) for _ in range(STEPS)]


def _gymnasium(preset, overrides, seed):
    if _drones(preset) == 1:
        env = wildsim.make(preset, **overrides)
    else:
        env = gymnasium.make(registration.env_id(preset), **overrides)
    obs, info = env.reset(seed=seed)
    assert env.observation_space.contains(obs) and isinstance(info, dict)
    trace, ends = [obs], 0
    for a in _actions(seed, env.action_space.shape):
        assert env.action_space.contains(a)
        obs, reward, terminated, truncated, info = env.step(a)
        assert env.observation_space.contains(obs), "observation left its space"
        assert isinstance(reward, float) and np.isfinite(reward)
        assert isinstance(terminated, bool) and isinstance(truncated, bool) and isinstance(info, dict)
        trace += [obs, np.float64(reward)]
        if terminated or truncated:
            ends += 1
            obs, _ = env.reset()
            assert env.observation_space.contains(obs)
            trace.append(obs)
    env.close()
    return trace, ends


def _vector(preset, overrides, seed):
    env = wildsim.make_vec(preset, num_envs=3, **overrides)
    obs, _ = env.reset(seed=seed)
    assert env.observation_space.contains(obs)
    trace, ends = [obs], 0
    for a in _actions(seed, env.action_space.shape):
        obs, reward, terminated, truncated, _info = env.step(a)
        assert env.observation_space.contains(obs), "observation left its space"
        assert reward.shape == terminated.shape == truncated.shape == (3,) and np.isfinite(reward).all()
        ends += int((terminated | truncated).sum())
        trace += [obs, reward]
    env.close()
    return trace, ends


def _sb3(preset, overrides, seed):
    env = wildsim.make_sb3(preset, num_envs=3, seed=seed, **overrides)
    obs = env.reset()
    assert env.observation_space.contains(obs[0]) and obs.shape[0] == 3
    trace, ends = [obs], 0
    for a in _actions(seed, (3,) + env.action_space.shape):
        obs, rewards, dones, infos = env.step(a)
        assert all(env.observation_space.contains(o) for o in obs), "observation left its space"
        assert rewards.shape == dones.shape == (3,) and np.isfinite(rewards).all() and len(infos) == 3
        for i in np.nonzero(dones)[0]:
            assert env.observation_space.contains(infos[i]["terminal_observation"])
        ends += int(dones.sum())
        trace += [obs.copy(), rewards.copy()]
    env.close()
    return trace, ends


def _torchrl(preset, overrides, seed):
    from torchrl.envs.utils import check_env_specs

    env = wildsim.make_torchrl(preset, num_envs=3, seed=seed, **overrides)
    check_env_specs(env)
    env.set_seed(seed)
    key = "observation" if _drones(preset) == 1 else ("agents", "observation")
    acts = iter(_actions(seed, tuple(env.full_action_spec[env.action_keys[0]].shape)))
    td = env.rollout(STEPS, policy=lambda td: td.set(env.action_keys[0], torch.as_tensor(next(acts))),
                     break_when_any_done=False)
    assert env.full_observation_spec[key].is_in(td[key][:, 0])
    ends = int(td["next", "done"].sum())
    return [td[key].numpy(), td["next", "reward"].numpy() if "reward" in td["next"].keys() else
            td["next", "agents", "reward"].numpy()], ends


def _pettingzoo(preset, overrides, seed):
    env = wildsim.make_parallel(preset, **overrides)
    obs, _ = env.reset(seed=seed)
    assert set(obs) == set(env.agents) == set(env.possible_agents)
    trace, ends = [np.stack([obs[a] for a in env.possible_agents])], 0
    acts = _actions(seed, (len(env.possible_agents), 5))
    for a in acts:
        obs, rewards, terms, truncs, _infos = env.step(dict(zip(env.possible_agents, a, strict=True)))
        for agent, o in obs.items():
            assert env.observation_space(agent).contains(o), f"{agent}: observation left its space"
        assert all(np.isfinite(r) for r in rewards.values())
        trace += [np.stack([obs[x] for x in env.possible_agents]), np.array(list(rewards.values()))]
        if any(terms.values()) or any(truncs.values()):
            ends += 1
            obs, _ = env.reset()
            trace.append(np.stack([obs[x] for x in env.possible_agents]))
    env.close()
    return trace, ends


def _rsl(preset, overrides, seed):
    env = wildsim.make_rsl(preset, num_envs=3, seed=seed, **overrides)
    obs = env.get_observations()
    assert obs["policy"].shape == (3, env.sim.obs_size) and obs["policy"].dtype == torch.float32
    trace, ends = [obs["policy"].numpy().copy()], 0
    for a in _actions(seed, (3, env.num_actions)):
        obs, rewards, dones, extras = env.step(torch.as_tensor(a))
        p = obs["policy"].numpy()
        assert p.shape == (3, env.sim.obs_size) and np.isfinite(p).all() and np.abs(p).max() <= 1.0 + 1e-6
        assert rewards.shape == dones.shape == (3,) and "time_outs" in extras
        ends += int(dones.sum())
        trace += [p.copy(), rewards.numpy().copy()]
    return trace, ends


def _check_spec(spec, value) -> None:
    if isinstance(spec, dict):
        assert set(spec) == set(value)
        for k in spec:
            spec[k].validate(value[k])
    else:
        spec.validate(value)


def _dm(preset, overrides, seed):
    env = wildsim.make_dm(preset, seed=seed, **overrides)
    ts = env.reset()
    assert ts.first()
    _check_spec(env.observation_spec(), ts.observation)
    trace, ends = [ts.observation], 0
    spec = env.action_spec()
    for a in _actions(seed, spec.shape):
        ts = env.reset() if ts.last() else env.step(a)
        _check_spec(env.observation_spec(), ts.observation)
        if not ts.first():
            assert np.isfinite(ts.reward) and 0.0 <= ts.discount <= 1.0
        ends += int(ts.last())
        trace += [ts.observation] + ([np.float64(ts.reward)] if ts.reward is not None else [])
    env.close()
    return trace, ends


RUN = {"gymnasium": _gymnasium, "vector": _vector, "sb3": _sb3, "torchrl": _torchrl, "pettingzoo": _pettingzoo,
       "rsl": _rsl, "dm": _dm}


def _same(a: list, b: list) -> bool:
    def flat(x):
        return np.concatenate([np.ravel(v) for v in x.values()]) if isinstance(x, dict) else np.ravel(x)

    return len(a) == len(b) and all(np.array_equal(flat(x), flat(y)) for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize(("preset", "model", "fidelity", "interface"), list(_cases()))
def test_every_env_builds_steps_resets_and_repeats_its_seed(preset, model, fidelity, interface):
    overrides = {"behaviour": model, "fidelity": fidelity, **SHORT}
    first, ends = RUN[interface](preset, overrides, seed=11)
    assert ends >= 1, "no episode ended in 45 steps of 30-step episodes"
    again, _ = RUN[interface](preset, overrides, seed=11)
    assert _same(first, again), "the same seed gave another trajectory"
    other, _ = RUN[interface](preset, overrides, seed=12)
    assert not _same(first, other), "another seed gave the same trajectory"
