"""The perception model: detection probability at hand-computed points, the draws, and the simulator wiring (off
changes nothing; on, the observation reports detections while reward and metrics keep the truth)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wildsim import config as wcfg
from wildsim.core import names
from wildsim.sensing import perception
from wildsim.sensing.observation import ObsLayout
from wildsim.sim.simulator import Simulator
from wildsim.world import scene

DEFAULTS = wcfg.PerceptionConfig(size_px50=16.0, size_px_scale=4.0)  # the hand-worked points below use these


def _p(size, fraction, blur, cfg=DEFAULTS):
    return float(perception.detection_probability(np.array(size), np.array(fraction), np.array(blur), cfg.p_max,
                                                  cfg.size_px50, cfg.size_px_scale, cfg.visible_exponent,
                                                  cfg.blur_ratio50))


def test_the_image_quantities_by_hand():
    f = perception.focal_px(1920, np.radians(45.0))  # 960 / tan 45 deg
    assert float(f) == pytest.approx(960.0)
    assert float(perception.size_px(0.7, 42.0, f)) == pytest.approx(16.0)  # 0.7 * 960 / 42
    # 8.4 m/s across a 42 m line of sight: 0.2 rad/s, for 0.01 s at 960 px per radian: 1.92 px
    line, across, along = np.array([42.0, 0.0, 0.0]), np.array([0.0, 8.4, 0.0]), np.array([-5.0, 0.0, 0.0])
    assert float(perception.blur_px(across, line, f, 0.01)) == pytest.approx(1.92)
    assert float(perception.blur_px(along, line, f, 0.01)) == pytest.approx(0.0)  # straight at the camera: sharp
    assert float(perception.blur_px(across + along, line, f, 0.01)) == pytest.approx(1.92)


def test_detection_probability_at_hand_computed_points():
    # 16 px (p_size 1/2), fully visible, sharp: 0.98 * 0.5
    assert _p(16.0, 1.0, 0.0) == pytest.approx(0.49)
    # 24 px: p_size = 1 / (1 + e^-2) = 0.880797
    assert _p(24.0, 1.0, 0.0) == pytest.approx(0.98 * 0.880797, abs=1e-6)
    # half hidden: 0.5^2 = 0.25
    assert _p(16.0, 0.5, 0.0) == pytest.approx(0.98 * 0.5 * 0.25)
    # 1.92 px of blur on 16 px: ratio 0.12, (0.12 / 0.5)^2 = 0.0576, p_blur = 1 / 1.0576
    assert _p(16.0, 0.5, 1.92) == pytest.approx(0.98 * 0.5 * 0.25 / 1.0576)
    # blur of half the animal's size halves it; nothing visible, nothing found
    assert _p(24.0, 1.0, 12.0) == pytest.approx(0.5 * _p(24.0, 1.0, 0.0))
    assert _p(200.0, 0.0, 0.0) == 0.0
    # a far animal (2 px) is almost never found, a near one (100 px) nearly always
    assert _p(2.0, 1.0, 0.0) < 0.03 and _p(100.0, 1.0, 0.0) == pytest.approx(0.98)


def test_detections_follow_the_probability_and_need_the_camera():
    n, p = 20_000, 0.3
    u = perception.draws(np.arange(n, dtype=np.uint64) * np.uint64(7919), np.full(n, 5), (1, 1))
    assert u.shape == (n, 1, 1, perception.SLOTS) and (u > 0).all() and (u < 1).all()
    seen = np.ones((n, 1, 1), bool)
    hits = perception.detect(seen, np.full((n, 1, 1), p), u)
    assert abs(hits.mean() - p) < 4 * math.sqrt(p * (1 - p) / n)
    assert not perception.detect(~seen, np.ones((n, 1, 1)), u).any()  # never what the camera does not see
    # the noise normals: mean 0, sd 1 (relative distance noise 0.05 -> sd 0.05 d), angles clipped to the FOV
    dist, v, h = perception.noisy(np.full(n, 40.0), np.zeros(n), np.zeros(n), u[:, 0, 0], np.full(n, 0.5),
                                  np.full(n, 0.01), 0.05, 0.2)
    assert np.std(dist / 40.0 - 1.0) == pytest.approx(0.05, rel=0.05) and abs(np.mean(dist) - 40.0) < 0.1
    assert np.std(v) == pytest.approx(np.radians(0.2), rel=0.05)
    assert np.abs(h).max() <= 0.01 and np.isclose(np.abs(h), 0.01).any()
    # one env alone draws what it draws in a batch (counter-based, per env)
    one = perception.draws(np.array([np.uint64(7919 * 3)]), np.array([5]), (1, 1))
    assert np.array_equal(one[0], u[3])


def test_the_animal_length_from_the_mjcf():
    model, ids = scene.compile_scene([60.0], ["mammal"])
    # mammal.xml: snout tip at x = 0.41 + 0.025, tail tip at -0.38 - 0.03 (capsule radii)
    assert perception.body_length(model, int(ids.animal_body[0]), names.GROUP_ANIMAL) == pytest.approx(
        0.435 + 0.41, abs=0.02)


def _run(cfg, steps=200, n=8, seed=3):
    sim = Simulator(cfg, n_envs=n, seed=seed)
    rng = np.random.default_rng(0)
    obs, out = [sim.obs.copy()], []
    for _ in range(steps):
        o, r, term, trunc, info = sim.step(rng.uniform(-1, 1, (n, cfg.n_drones, 5)))
        obs.append(o.copy())
        out.append((r.copy(), sim.visible.copy(), sim.detected.copy(), sim.detection_p.copy()))
    return sim, np.array(obs), out


def test_perception_off_is_the_paper_camera_and_on_keeps_the_truth():
    base = wcfg.resolve("paper-single", **{"world.max_steps": 400})
    on = wcfg.resolve(base, **{"perception.enabled": True})
    sim0, obs0, out0 = _run(base)
    sim1, obs1, out1 = _run(on)
    # the reward and the camera's truth are the same with and without perception (same draws elsewhere)
    for (r0, v0, _, _), (r1, v1, _, _) in zip(out0, out1, strict=True):
        assert np.array_equal(r0, r1) and np.array_equal(v0, v1)
    lay = ObsLayout(1, 1)
    vis_obs = obs1[1:, :, 0, lay.index("visible", animal=0)] > 0.5
    truth = np.array([v[:, 0, 0] for _, v, _, _ in out1])
    det = np.array([d[:, 0, 0] for _, _, d, _ in out1])
    assert np.array_equal(vis_obs, det) and not (det & ~truth).any()  # detections are a subset of the truth
    assert truth.sum() > 100 and 0 < det.sum() < truth.sum()  # the default detector misses some
    p = np.array([q[:, 0, 0] for _, _, _, q in out1])
    assert 0.0 < p[truth].min() and p[truth].max() < 1.0
    # a missed animal reads "not visible": distance 1, angles 0
    miss = truth & ~det
    assert (obs1[1:, :, 0, lay.index("distance", animal=0)][miss] == 1.0).all()
    # off: the observation's visible flag is the truth
    vis0 = obs0[1:, :, 0, lay.index("visible", animal=0)] > 0.5
    assert np.array_equal(vis0, np.array([v[:, 0, 0] for _, v, _, _ in out0]))
    # deterministic
    _, obs2, _ = _run(on)
    assert np.array_equal(obs1, obs2)


def test_bad_perception_values_name_the_field():
    for key, value in (("perception.p_max", 0.0), ("perception.size_m", -1.0), ("perception.blur_ratio50", 0.0),
                       ("perception.image_width_px", 0)):
        with pytest.raises(wcfg.ConfigError, match=key.replace(".", r"\.")):
            wcfg.resolve("paper-single", **{key: value})


def test_the_documented_default_at_the_paper_camera():
    # the PerceptionConfig docstring: a 0.86 m animal 80 m from D2's 140-deg camera on a 3840-px image is 7.5 px
    cfg = wcfg.PerceptionConfig()
    f = perception.focal_px(cfg.image_width_px, np.radians(70.0))  # 1920 / tan 70 deg = 698.8 px
    size = float(perception.size_px(0.8614, 80.0, f))
    assert size == pytest.approx(7.52, abs=0.01)
    assert _p(size, 1.0, 0.0, cfg) == pytest.approx(0.98 / (1.0 + math.exp((8.0 - 7.524) / 2.0)), abs=1e-3)


def test_in_the_forest_the_visible_fraction_lowers_detection():
    cfg = wcfg.resolve("forest", **{"perception.enabled": True, "world.max_steps": 300})
    sim = Simulator(cfg, n_envs=16, seed=5)
    rng = np.random.default_rng(1)
    fr, ps, vs, obs_vis = [], [], [], []
    lay = ObsLayout(1, 1)
    for _ in range(150):
        o, *_ = sim.step(rng.uniform(-1, 1, (16, 1, 5)))
        fr.append(sim.visible_fraction.copy())
        ps.append(sim.detection_p.copy())
        vs.append(sim.visible.copy())
        obs_vis.append(o[:, :, lay.index("visible", animal=0)].copy())
    fr, ps, vs, obs_vis = (np.array(x) for x in (fr, ps, vs, obs_vis))
    seen = vs[..., 0]
    assert seen.any() and (fr[..., 0][seen] < 1.0).any()  # some animals partly hidden while seen
    # p never exceeds p_max * fraction ** visible_exponent
    bound = cfg.perception.p_max * fr[..., 0] ** cfg.perception.visible_exponent
    assert (ps[..., 0][seen] <= bound[seen] + 1e-12).all()
    # the observation's visible feature: the fraction where detected, 0 where missed
    det = np.array(obs_vis) > 0
    assert not (det & ~seen).any()
    assert np.allclose(obs_vis[det], fr[..., 0][det].astype(np.float32))


def test_the_episode_rows_carry_the_detection_rate_and_snapshots_keep_it():
    from wildsim.policies import baselines
    from wildsim.sim.evaluation import run_episodes

    cfg = wcfg.resolve("paper-single", **{"perception.enabled": True, "world.max_steps": 200})
    rows = run_episodes(cfg, baselines.policy(cfg), 6)
    assert "detection_rate" in rows and rows.detection_rate.between(0.0, 1.0).all()
    assert 0.0 < rows.detection_rate.mean() < 1.0
    assert "detection_rate" not in run_episodes(wcfg.resolve("paper-single", **{"world.max_steps": 50}),
                                                baselines.policy(cfg), 2)  # off: the paper's rows
    # a snapshot mid-episode continues to the same records
    sim = Simulator(cfg, n_envs=2, seed=0)
    act = np.zeros((2, 1, 5))
    for _ in range(30):
        sim.step(act)
    state = sim.get_state()
    twin = Simulator(cfg, n_envs=2, seed=9)
    twin.set_state(state)
    for _ in range(40):  # both continue identically: the detections' stream and counts were in the snapshot
        o1, *_ = sim.step(act)
        o2, *_ = twin.step(act)
        assert np.array_equal(o1, o2)
    assert np.array_equal(twin.episodes.detections, sim.episodes.detections) and sim.episodes.detections[:, 1].all()
