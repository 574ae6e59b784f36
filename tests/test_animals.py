"""The animal-model seam: every registered model keeps the contract, and a model defined here (registered at
runtime, one line) runs through ``wildsim.make``, ``wildsim.make_vec`` and the fit like the built-in ones."""

from __future__ import annotations

import numpy as np
import pytest

import wildsim
from wildsim.config import ConfigError, Kernel, MovementConfig, resolve
from wildsim.data import fit
from wildsim.sim.simulator import Simulator
from wildsim.task import animals
from wildsim.task import movement as mv
from wildsim.task.animals.common import respond
from wildsim.world.terrain import above_ground, ground_height, sampled_above


class Wobble:
    """A toy model: walks at ``movement.crw.target_speed``, turning by a uniform angle of at most +-0.1 rad per
    step (one slot per animal); flees like the others."""

    synthetic = True
    uses_map = False
    uses_pois = False

    def validate(self, cfg) -> None:
        pass

    def setup(self, cfg, n_envs: int) -> dict:
        return {"speed": cfg.movement.crw.target_speed, "dt": cfg.world.dt, "response": cfg.response}

    def slots(self, n_animals: int) -> dict[str, int]:
        return {"wobble": n_animals}

    def reset(self, p, state, ids, gens) -> None:
        return None

    def step(self, p, state, world) -> None:
        respond(state, p["response"], world)
        turn = (world.noise["wobble"] - 0.5) * 0.2  # (E, A) rad
        c, s = np.cos(turn), np.sin(turn)
        h = state.heading.copy()
        h[..., 0] = c * state.heading[..., 0] - s * state.heading[..., 1]
        h[..., 1] = s * state.heading[..., 0] + c * state.heading[..., 1]
        rc = p["response"]
        speed = np.full(state.speed.shape, p["speed"])
        h, speed, direction = mv.apply_response(h, speed, state.response, world.escape, rc.eta,
                                                rc.renormalise_avoid, rc.flee_speed)
        state.pos = state.pos + (speed * p["dt"])[..., None] * direction
        state.pos[..., 2] = ground_height(state.pos[..., :2])
        state.heading, state.speed = h, speed

    def state_arrays(self, p) -> dict:
        return {}


@pytest.fixture()
def wobble():
    animals.register("wobble", Wobble())
    yield "wobble"
    animals.unregister("wobble")


def test_registry_names_the_built_in_models_and_rejects_strangers():
    assert set(animals.names()) >= {"crw", "ee", "poi", "lpoi", "replay"}
    assert set(animals.synthetic()) >= {"crw", "ee", "poi", "lpoi"} and "replay" not in animals.synthetic()
    with pytest.raises(TypeError, match="lacks the AnimalModel"):
        animals.register("nothing", object())
    with pytest.raises(ValueError, match="already registered"):
        animals.register("crw", animals.get("crw"))
    with pytest.raises(ConfigError, match="movement.behaviour"):
        resolve("paper-single", behaviour="wobble")  # not registered (outside the fixture)


@pytest.mark.parametrize("name", ["crw", "ee", "poi", "lpoi"])
def test_every_synthetic_model_keeps_the_contract(name):
    sim = Simulator(resolve("paper-single", behaviour=name), n_envs=2, seed=0)
    model = sim.animal_model
    assert isinstance(model, animals.AnimalModel)
    assert set(model.slots(sim.n_animals)) <= set(sim.noise.layout)
    for _ in range(20):
        sim.step(np.zeros((2, 1, 5)))
    an = sim.animals
    assert an.pos.shape == (2, 1, 3) and np.all(an.pos[..., 2] == ground_height(an.pos[..., :2]))
    np.testing.assert_allclose(np.linalg.norm(an.heading, axis=-1), 1.0)
    assert np.all((an.speed >= 0) & (an.speed <= sim.cfg.world.animal_speed_max))


def test_a_model_registered_in_a_test_runs_in_make_and_make_vec(wobble):
    env = wildsim.make("paper-single", behaviour=wobble, **{"reward.lost_grace": 10_000})
    env.reset(seed=0)
    sim = env.sim
    for _ in range(5):
        before = sim.animals.pos[0, 0].copy()
        env.step(np.zeros(5, np.float32))
        if sim.animals.response[0, 0] == mv.CALM:  # calm: 6 m/s (the CRW kernel's target speed) x 0.1 s
            assert np.linalg.norm(sim.animals.pos[0, 0] - before) == pytest.approx(0.6)
    vec = wildsim.make_vec("paper-single", num_envs=3, behaviour=wobble)
    vec.reset(seed=1)
    assert vec.sim.noise.layout["wobble"] == 1
    _, r, *_ = vec.step(np.zeros((3, 5), np.float32))
    assert r.shape == (3,)


def test_a_model_registered_in_a_test_runs_through_the_fit(wobble):
    assert wobble in animals.synthetic()  # so the fit scores it beside the built-in models
    env = fit.fitted_config(MovementConfig(behaviour=wobble, crw=Kernel(target_speed=2.0)), 0.1, 12.0)
    sample = np.array([[0, 10, 20, 30]] * 4)
    world = fit.World(np.zeros((4, 2)), np.zeros((4, 0, 2)), np.zeros((4, 1)), np.zeros(4), np.array([2.0]))
    pos = fit.simulate(wobble, env, world, sample, seed=0)
    steps = np.linalg.norm(np.diff(pos, axis=1), axis=-1)  # (4, 3) m per 10 steps of 0.2 m, turning a little
    assert np.all((steps > 1.9) & (steps <= 2.0 + 1e-9))
    np.testing.assert_array_equal(pos, fit.simulate(wobble, env, world, sample, seed=0))  # seeded


def test_fit_paths_are_the_simulators_animal():
    # The fit's path of a calm CRW is the simulator's: same step, same per-episode stream (episode key by hand).
    env = fit.fitted_config(MovementConfig(behaviour="crw"), 0.1, 12.0)
    world = fit.World(np.zeros((1, 2)), np.zeros((1, 0, 2)), np.zeros((1, 1)), np.zeros(1), np.array([5.0]))
    pos = fit.simulate("crw", env, world, np.array([[0, 1, 2, 3]]), seed=7)
    sim = Simulator(resolve("paper-single"), n_envs=1, seed=0)  # no wind: the same noise layout as the fit
    gen = np.random.default_rng([7, 0])
    key, _ = wildsim.core.rng.episode_seeds(gen)
    u = gen.random(2)
    sim.keys[:] = key
    sim.step_count[:] = 0
    an = sim.animals
    an.pos[:] = 0.0
    an.heading[0, 0, :2] = np.cos((2 * u[0] - 1) * np.pi), np.sin((2 * u[0] - 1) * np.pi)
    an.speed[:] = 5.0
    sim.drones.pos[0, 0] = [5000.0, 0.0, 60.0]  # far away: no disturbance
    out = [an.pos[0, 0, :2].copy()]
    for _ in range(3):
        sim.step(np.zeros((1, 1, 5)))
        out.append(sim.animals.pos[0, 0, :2].copy())
    np.testing.assert_array_equal(pos[0], np.array(out))


def test_ground_helper_is_flat_and_rays_above_it_are_clear():
    assert ground_height(np.zeros((3, 4, 2))).shape == (3, 4) and not ground_height(np.ones((2, 2))).any()
    start = np.array([[0.0, 0.0, 30.0], [0.0, 0.0, 30.0]])
    end = np.array([[40.0, 0.0, 0.0], [40.0, 0.0, -5.0]])  # to an animal on the ground; to a point under it
    np.testing.assert_array_equal(above_ground(start, end), [True, False])
    rng = np.random.default_rng(0)  # on the flat ground the exact end-point test agrees with the sampled one
    a, b = rng.uniform(-5, 50, (2, 1000, 3))
    np.testing.assert_array_equal(above_ground(a, b), sampled_above(a, b))
    assert not above_ground(a, b).all() and above_ground(a, b).any()


def test_a_model_registered_in_a_test_is_scored_by_the_fit(wobble, tmp_path):
    from wildsim.data import movebank as mb
    from wildsim.data import synthetic

    # Data: two walkers at 3 m/s turning by N(0, 0.2) rad per 1 s fix (an independent generator, here).
    rng = np.random.default_rng(0)
    steps = np.arange(400)[None, :].repeat(2, 0) * 10  # (2, 400) fixes every 10 steps of 0.1 s
    ang = np.cumsum(rng.normal(0.0, 0.2, (2, 400)), axis=1)
    pos = np.cumsum(3.0 * np.stack([np.cos(ang), np.sin(ang)], -1), axis=1)
    synthetic.write_movebank(tmp_path / "w.csv", steps, pos, noise_m=0.1, rng=rng)
    mb.process(tmp_path / "w.csv", tmp_path / "w", mb.pipeline_config(min_extent_m=100, test_fraction=0))
    cfg = fit.FitConfig(split="all", sim_steps=2000, sim_paths=4)
    data = fit.empirical(tmp_path / "w", cfg)
    k = Kernel(target_speed=3.0)
    fitted = fit.Fit(k, k, k, dwell_s=10.0, arrive_m=15.0, speed_max=12.0, lpoi_initial_value=0.0, details={})
    scores, sim_steps = fit.score_model(data, fitted, wobble, cfg)
    assert set(scores) == set(fit.SCORES) | {"mean", "exploit_fraction"}
    assert all(np.isfinite(v) for v in scores.values())
    assert np.nanmedian(sim_steps.speed) == pytest.approx(3.0, rel=0.01)  # the fitted target speed, as simulated


def test_the_replay_model_is_an_entry_point_imported_only_when_used():
    import subprocess
    import sys
    from pathlib import Path

    code = ("import sys, wildsim; from wildsim.task import animals\n"
            "wildsim.Simulator(wildsim.resolve('paper-single', behaviour='ee'), n_envs=1)\n"
            "print(animals.names(), animals.synthetic(), 'wildsim.data.replay' in sys.modules,"
            " any(m.startswith('wildsim.data') for m in sys.modules))\n"
            "print(type(animals.get('replay')).__module__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=Path(__file__).resolve().parents[1])
    assert out.returncode == 0, out.stderr[-2000:]
    first, second = out.stdout.strip().splitlines()
    assert first == "('crw', 'ee', 'poi', 'lpoi', 'replay') ('crw', 'ee', 'poi', 'lpoi') False False"
    assert second == "wildsim.data.replay"
    with pytest.raises(ValueError, match="needs synthetic="):
        animals.register("lazy", "some.module:MODEL")
