"""``reward.alpha`` drawn per episode (issue 29): the config's forms and errors, the draw (from the episode's own
generator, last, so a fixed alpha's episodes are untouched), the observation and the episode record carrying it,
the reward scored at each episode's alpha, snapshots, and a PPO run conditioned on it evaluated at a fixed alpha."""

from __future__ import annotations

import json

import numpy as np
import pytest

from wildsim.config import AlphaDraw, ConfigError, alpha_draw, parse_overrides, resolve
from wildsim.sim.simulator import Simulator
from wildsim.task import reward

SHORT = {"world.max_steps": 24}


# ---------------------------------------------------------------------------------------------------
# The config


@pytest.mark.parametrize("item, expected", [
    ("reward.alpha=0.4", AlphaDraw("fixed", (0.4,))),
    ("reward.alpha=uniform:0.2,0.9", AlphaDraw("uniform", (0.2, 0.9))),
    ("reward.alpha=0.2,0.4,0.6", AlphaDraw("choice", (0.2, 0.4, 0.6))),
    ("reward.alpha=choice:0.3, 0.7", AlphaDraw("choice", (0.3, 0.7))),
    ("reward.alpha=[0.25, 0.75]", AlphaDraw("choice", (0.25, 0.75))),
])
def test_alpha_accepts_a_number_or_a_distribution(item, expected):
    cfg = resolve("paper-single", **parse_overrides([item]))
    assert cfg.reward.alpha_draw == expected
    assert cfg.reward.alpha_draw.fixed == (expected.kind == "fixed")


@pytest.mark.parametrize("value, message", [
    ("unifrom:0.2,0.9", r"reward\.alpha: unknown distribution 'unifrom'.*expected a number in \[0, 1\], uniform:LO,HI"),
    ("uniform:0.9,0.2", r"reward\.alpha: uniform needs two bounds LO,HI with LO < HI"),
    ("uniform:0.2", r"reward\.alpha: uniform needs two bounds"),
    ("uniform:0,0.5", r"reward\.alpha: every value of a distribution must be in \(0, 1\)"),
    ("0.3,1.0", r"reward\.alpha: every value of a distribution must be in \(0, 1\)"),
    ("0.2,x", r"reward\.alpha: '0\.2,x' is not a number in \[0, 1\]"),
    ("0.3,", r"reward\.alpha: '0\.3,' is not a number"),
    ("fast", r"reward\.alpha: 'fast' is not a number"),
    ("[0.4]", r"reward\.alpha: a list needs at least two values"),
    ("[0.2, true]", r"reward\.alpha\[1\]: expected a number, got True"),
    ("1.5", r"reward\.alpha: must be in \[0, 1\], got 1\.5"),
    ("nan", r"reward\.alpha: must be finite"),
])
def test_a_bad_alpha_is_a_clear_error(value, message):
    with pytest.raises(ConfigError, match=message):
        resolve("paper-single", **parse_overrides([f"reward.alpha={value}"]))


def test_the_fixed_value_stays_the_default():
    cfg = resolve("paper-single")
    assert cfg.reward.alpha == 0.55 and cfg.reward.alpha_draw == AlphaDraw("fixed", (0.55,))
    assert alpha_draw(0.0).fixed and alpha_draw(1.0).fixed  # a fixed alpha may sit on the bounds, as before


# ---------------------------------------------------------------------------------------------------
# The draw, the observation and the record


def test_draw_alpha_uses_one_number_of_each_generator():
    gens = [np.random.default_rng(s) for s in (0, 1)]
    expected = [np.random.default_rng(s).uniform(0.2, 0.9) for s in (0, 1)]
    np.testing.assert_array_equal(reward.draw_alpha(AlphaDraw("uniform", (0.2, 0.9)), gens), expected)
    picks = reward.draw_alpha(AlphaDraw("choice", (0.3, 0.7)), [np.random.default_rng(s) for s in range(40)])
    assert set(picks) == {0.3, 0.7}
    fixed = [np.random.default_rng(0)]
    np.testing.assert_array_equal(reward.draw_alpha(AlphaDraw("fixed", (0.4,)), fixed), [0.4])
    assert fixed[0].bit_generator.state == np.random.default_rng(0).bit_generator.state  # nothing drawn


def test_normaliser_of_an_array_of_alphas_is_each_alphas():
    alphas = np.array([0.25, 0.55, 0.85])
    got = reward.normaliser(np.array([[120.0, 200.0]]), alphas[:, None])  # (3, 2)
    for i, a in enumerate(alphas):
        np.testing.assert_array_equal(got[i], reward.normaliser(np.array([120.0, 200.0]), float(a)))


def _rollout(sim, steps, seed=3):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        obs, rew, term, trunc, info = sim.step(rng.uniform(-1.0, 1.0, (sim.n_envs, sim.n_drones, 5)))
        out.append((obs.copy(), rew.copy(), info))
    return out


def test_a_drawn_alpha_is_in_the_observation_and_the_record_and_differs_by_episode():
    sim = Simulator(resolve("paper-single", **{"reward.alpha": "uniform:0.2,0.9"} | SHORT), n_envs=6, seed=42)
    first = sim.alpha.copy()
    assert ((first >= 0.2) & (first <= 0.9)).all() and len(set(first)) == 6
    np.testing.assert_array_equal(sim.obs[:, 0, sim.layout.index("alpha")], first.astype(np.float32))
    steps = _rollout(sim, 24)
    info = steps[-1][2]  # every env truncates at step 24 (random actions rarely lose the target that fast)
    ids = info["episode_ids"]
    np.testing.assert_array_equal(info["episode"]["alpha"], first[ids])  # the finished episode's own alpha
    assert not np.isin(sim.alpha[ids], first).any()  # the next episodes drew again
    np.testing.assert_array_equal(steps[-1][0][:, 0, sim.layout.index("alpha")], sim.alpha.astype(np.float32))
    # a fixed alpha adds nothing to the record
    fixed = Simulator(resolve("paper-single", **SHORT), n_envs=2, seed=42)
    assert "alpha" not in _rollout(fixed, 24)[-1][2]["episode"]


def test_drawn_alphas_are_deterministic_and_batched_equals_unbatched():
    cfg = resolve("paper-single", **{"reward.alpha": "0.3,0.5,0.7"} | SHORT)
    a, b = Simulator(cfg, n_envs=4, seed=11), Simulator(cfg, n_envs=4, seed=11)
    np.testing.assert_array_equal(a.alpha, b.alpha)
    alone = [Simulator(cfg, n_envs=1, seed=11 + e).alpha[0] for e in range(4)]
    np.testing.assert_array_equal(a.alpha, alone)
    for (oa, ra, _), (ob, rb, _) in zip(_rollout(a, 30), _rollout(b, 30), strict=True):
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)


def test_an_episode_with_a_drawn_alpha_is_scored_as_that_alpha_fixed():
    # The draw comes last in a reset, so each env's first episode starts where a fixed alpha's starts; with the same
    # actions it is the same episode, scored at its own alpha: rewards and observations equal those of a simulator
    # with that alpha fixed (its observation's alpha feature aside, which the fixed one holds too).
    drawn = Simulator(resolve("paper-single", **{"reward.alpha": "uniform:0.2,0.9"} | SHORT), n_envs=3, seed=5)
    alphas, start = drawn.alpha.copy(), drawn.drones.pos.copy()
    runs = _rollout(drawn, 23)
    for e, a in enumerate(alphas):
        fixed = Simulator(resolve("paper-single", **{"reward.alpha": float(a)} | SHORT), n_envs=1, seed=5 + e)
        np.testing.assert_array_equal(fixed.drones.pos[0], start[e])
        rng = np.random.default_rng(3)
        for obs, rew, _ in runs:
            act = rng.uniform(-1.0, 1.0, (3, 1, 5))[e:e + 1]
            fo, fr, _, _, _ = fixed.step(act)
            np.testing.assert_array_equal(fo[0], obs[e])
            np.testing.assert_array_equal(fr[0], rew[e])
    # and the trade term at those alphas differs from the paper's 0.55 (the alpha is used, not just reported)
    paper = Simulator(resolve("paper-single", **SHORT), n_envs=3, seed=5)
    assert not np.array_equal([r for _, r, _ in _rollout(paper, 23)], [r for _, r, _ in runs])


def test_a_snapshot_carries_the_drawn_alphas():
    cfg = resolve("paper-single", **{"reward.alpha": "uniform:0.2,0.9"} | SHORT)
    a = Simulator(cfg, n_envs=3, seed=8)
    _rollout(a, 10)
    state = a.get_state()
    b = Simulator(cfg, n_envs=3, seed=99)
    b.set_state(state)
    np.testing.assert_array_equal(b.alpha, a.alpha)
    np.testing.assert_array_equal(b.s_r, a.s_r)
    for (oa, ra, _), (ob, rb, _) in zip(_rollout(a, 30, seed=4), _rollout(b, 30, seed=4), strict=True):
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)
    # a snapshot from before drawn alphas (no alpha, no s_r) restores into a fixed-alpha simulator
    fixed = Simulator(resolve("paper-single", **SHORT), n_envs=3, seed=8)
    old = {k: v for k, v in fixed.get_state().items() if k not in ("alpha", "s_r")}
    fixed.set_state(old)
    assert (fixed.alpha == 0.55).all()


def test_the_resolved_config_round_trips_through_json():
    from wildsim.config import override, to_dict

    cfg = resolve("paper-single", **{"reward.alpha": (0.25, 0.75)})
    back = override(resolve("paper-single"), {"reward": json.loads(json.dumps(to_dict(cfg)))["reward"]})
    assert back.reward.alpha_draw == cfg.reward.alpha_draw
