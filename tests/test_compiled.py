"""The compiled engine (``Simulator(..., engine="numba")``, docs/speed.md) against the numpy reference: the same
seeds and actions through both, step by step over many auto-resets, on every preset and every built-in animal model;
and each kernel against the numpy function it mirrors. On one CPU the two are bit for bit equal; the tests allow
1e-9 (numpy's SIMD kernels round transcendentals differently on other CPUs)."""

from __future__ import annotations

import numpy as np
import pytest

from wildsim.config import resolve
from wildsim.core import jit
from wildsim.sensing import compiled as sensing_compiled
from wildsim.sensing import line_of_sight, pipeline
from wildsim.sim.simulator import Simulator
from wildsim.task import compiled as task_compiled
from wildsim.task import disturbance
from wildsim.world.scene import Occluder

ATOL = 1e-9
SHORT = {"world.max_steps": 40}  # truncation every 40 steps: many auto-resets in a short run


def _check_equal(a, b, where: str) -> None:
    """Two step outputs (arrays, dicts of them) equal: exactly where discrete, within ATOL where floating."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            _check_equal(a[key], b[key], f"{where}[{key!r}]")
        return
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype, where
    if np.issubdtype(a.dtype, np.floating):
        np.testing.assert_allclose(a, b, rtol=0, atol=ATOL, err_msg=where)
    else:
        np.testing.assert_array_equal(a, b, err_msg=where)


def _compare(cfg, n_envs: int, steps: int, seed: int = 11) -> int:
    """Step both engines on the same seeds and actions; returns the episodes that ended."""
    sims = [Simulator(cfg, n_envs=n_envs, seed=seed, engine=e) for e in ("numpy", "numba")]
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, n_envs, sims[0].n_drones, 5))
    _check_equal(sims[0].obs, sims[1].obs, "reset obs")
    ended = 0
    for k in range(steps):
        out = [sim.step(actions[k]) for sim in sims]
        for name, x, y in zip(("obs", "reward", "terminated", "truncated", "info"), out[0], out[1], strict=True):
            _check_equal(x, y, f"step {k} {name}")
        ended += int(np.sum(out[0][2] | out[0][3]))
    for key in ("pos", "heading", "speed", "response", "mode", "timer", "target", "value"):
        _check_equal(getattr(sims[0].animals, key), getattr(sims[1].animals, key), f"animals.{key}")
    return ended


@pytest.mark.parametrize("behaviour", ["crw", "ee", "poi", "lpoi"])
def test_every_animal_model_steps_as_the_reference(behaviour):
    cfg = resolve("paper-single", behaviour=behaviour, **SHORT)
    assert _compare(cfg, n_envs=3, steps=200) >= 15  # auto-resets included (40-step episodes at most)


@pytest.mark.parametrize("preset", ["paper-multi", "forest", "savanna"])
def test_every_preset_steps_as_the_reference(preset):
    assert _compare(resolve(preset, **SHORT), n_envs=2, steps=120) >= 6


def test_the_dynamic_fidelity_steps_as_the_reference():
    # MuJoCo's quadrotors fly in both engines; the disturbance, animals, sensing and reward are compiled
    assert _compare(resolve("paper-single", fidelity="dynamic", **SHORT), n_envs=2, steps=60) >= 2


@pytest.mark.parametrize("overrides", [
    {"visibility.score": "fraction", "reward.exponent": 2.0},  # numpy's fast square, the fraction-scored reward
    {"reward.exponent": 1.7, "reward.proximity_mean": "nearest", "reward.hard_radius": 15.0},
    {"team_assignment": "random", "line_of_sight": False},
    {"wind.kind": "dryden", "wind.speed": 4.0, "observation.memory_steps": 7},
])
def test_reward_and_config_variants_step_as_the_reference(overrides):
    assert _compare(resolve("paper-single", **overrides, **SHORT), n_envs=3, steps=120) >= 9


def test_the_engine_compiles_only_what_it_mirrors():
    flat = Simulator(resolve("paper-single"), n_envs=1, seed=0, engine="numba")
    assert [type(s) for s in flat.sensing] == [sensing_compiled.FlatRay]  # no geom any ray could hit
    assert flat._reward_terms is task_compiled.single_reward_terms
    # an occluder box: the rays are MuJoCo's, as in the reference (and it still hides the animal there)
    slab = Occluder("slab", pos=(0.0, 0.0, 3.0), size=(3000.0, 3000.0, 0.5))
    walled = Simulator(resolve("paper-single", occluders=(slab,)), n_envs=1, seed=0, engine="numba")
    assert [type(s) for s in walled.sensing] == [pipeline.OneRay]
    assert not walled.visible.any()
    multi = Simulator(resolve("paper-multi"), n_envs=1, seed=0, engine="numba")  # the fleet's reward: numpy's
    assert [type(s) for s in multi.sensing] == [pipeline.OneRay]
    assert multi._reward_terms is not task_compiled.single_reward_terms
    assert Simulator(resolve("paper-single"), n_envs=1, seed=0).engine == "numpy"  # the default: the reference


def test_an_unknown_engine_is_named():
    with pytest.raises(ValueError, match="engine: must be one of numpy, numba, got 'jax'"):
        Simulator(resolve("paper-single"), n_envs=1, engine="jax")


def test_the_single_drone_reward_refuses_a_fleet():
    sim = Simulator(resolve("paper-multi"), n_envs=1, seed=0)
    with pytest.raises(ValueError, match="one drone and one animal"):
        task_compiled.single_reward_terms(None, None, np.zeros((1, sim.n_animals)), None, sim.drones, sim.animals,
                                          sim.target, sim.consts.ed, sim.s_r, sim.reward_cfg)


@pytest.mark.parametrize("drones", [1, 2, 3, 4])
def test_the_disturbance_kernel_is_the_reference(drones):
    rng = np.random.default_rng(drones)
    e, a = 64, 3
    pos = rng.normal(0.0, 40.0, (e, drones, 3))
    pos[..., 2] = np.abs(pos[..., 2])
    vel = rng.normal(0.0, 3.0, (e, drones, 3))
    vel[::4] = 0.0  # hovering drones
    apos = rng.normal(0.0, 10.0, (e, a, 3))
    apos[..., 2] = 0.0
    heading = rng.normal(size=(e, a, 3))
    heading[..., 2] = 0.0
    heading /= np.linalg.norm(heading, axis=-1, keepdims=True)
    if drones > 1:
        pos[::3, 1] = pos[::3, 0]  # equal deltas: the aggregation's stable order decides the increments
        vel[::3, 1] = vel[::3, 0]
    cfg = resolve("paper-single").disturbance
    mult = rng.uniform(0.5, 2.0, drones)
    for m in (mult, np.tile(mult, (e, 1, 1))):  # per drone, and per env (random teams)
        ref = disturbance.of_fleet(pos, vel, apos, heading, 1e-9, cfg, m)
        got = task_compiled.of_fleet(pos, vel, apos, heading, 1e-9, cfg, m)
        for x, y in zip(ref, got, strict=True):
            np.testing.assert_allclose(y, x, rtol=0, atol=ATOL)


def test_the_view_kernel_is_the_reference():
    rng = np.random.default_rng(0)
    sim = Simulator(resolve("paper-multi"), n_envs=5, seed=0)
    pos = rng.normal(0.0, 30.0, (5, sim.n_drones, 3))
    apos = rng.normal(0.0, 30.0, (5, sim.n_animals, 3))
    axes = sim._axes
    c = sim.consts
    for args in ((c.half_hfov, c.half_vfov, c.view_range), (c.eda.half_hfov, c.eda.half_vfov, c.eda.range)):
        ref = line_of_sight.view(pos, axes, apos, *args)
        got = sensing_compiled.view(pos, axes, apos, *args)
        for name in ("cam", "dist", "v_angle", "h_angle", "in_fov"):
            _check_equal(getattr(ref, name), getattr(got, name), name)


def test_the_step_noise_kernel_is_the_reference():
    from wildsim.core import rng, rng_compiled

    keys = np.random.default_rng(0).integers(0, 2**63, 9, dtype=np.int64).astype(np.uint64) * np.uint64(2)
    step = np.arange(9, dtype=np.int64) * 1000
    np.testing.assert_array_equal(rng_compiled.uniform(keys, step, 11), rng.uniform(keys, step, 11))  # integers


def test_the_compiled_flight_is_the_flat_grounds():
    from wildsim.flight import compiled as flight_compiled

    sim = Simulator(resolve("forest"), n_envs=1, seed=0)
    with pytest.raises(ValueError, match="flat ground only"):
        flight_compiled.move(sim.flight, sim.drones, None, None, None, None)


def test_the_speed_pages_example_runs():
    import re
    from pathlib import Path

    page = Path(__file__).resolve().parent.parent / "docs" / "speed.md"
    (code,) = re.findall(r"```python\n(.*?)```", page.read_text(), re.S)
    scope: dict = {}
    exec(compile(code, str(page), "exec"), scope)  # noqa: S102 - our own documentation
    assert scope["obs"].shape == (4, 1, scope["sims"]["numba"].obs_size)


def test_the_gymnasium_envs_take_the_engine():
    from wildsim.interfaces.envs import MonitoringEnv, MonitoringVectorEnv

    assert MonitoringEnv(resolve("paper-single"), engine="numba").sim.engine == "numba"
    assert MonitoringVectorEnv(resolve("paper-single"), 2, engine="numba").sim.engine == "numba"


def test_kernels_are_cached_outside_the_source_tree():
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    assert root not in jit.cache_dir().resolve().parents
