"""Track statistics and scores (hand-worked values), and parameter recovery of the movement-model fit."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import wildsim
from wildsim.config import ConfigError, Kernel, MovementConfig, resolve
from wildsim.data import fit, synthetic
from wildsim.data import movebank as mb
from wildsim.data import tracks as tr
from wildsim.sim.simulator import Simulator
from wildsim.task import animals
from wildsim.task import movement as mv
from wildsim.world import resources

# ---------------------------------------------------------------------------------------------------
# Statistics and scores, worked by hand.


def test_circular_w1_by_hand():
    bins = tr.TURN_BINS
    e = np.eye(bins)
    assert tr.circular_w1(e[0], e[36]) == pytest.approx(math.pi)  # half a circle apart: pi
    assert tr.circular_w1(e[0], e[1]) == pytest.approx(2 * math.pi / 72)  # neighbours: one 5 deg bin
    assert tr.circular_w1(e[0], e[71]) == pytest.approx(2 * math.pi / 72)  # across -pi / pi: also one bin
    half = (e[0] + e[36]) / 2
    assert tr.circular_w1(half, e[18]) == pytest.approx(math.pi / 2)  # both halves are a quarter circle away
    assert tr.circular_turn_distance(np.array([0.01, 0.03, np.nan]), np.array([0.02])) == 0.0  # one bin [0, 5 deg)
    # 0.01 and -0.01 straddle the bin edge at 0: half the mass one bin off.
    assert tr.circular_turn_distance(np.array([0.01, -0.01]), np.array([0.02])) == pytest.approx(math.pi / 72)


def test_speed_turn_and_tortuosity_by_hand():
    # A unit square walked anticlockwise at 1 m/s: every turn is +pi/2.
    t = np.arange(4.0)
    x, y = np.array([0.0, 1, 1, 0]), np.array([0.0, 0, 1, 1])
    st = tr.steps(t, x, y, np.zeros(4, int))
    np.testing.assert_allclose(st.speed, [1, 1, 1, np.nan])
    np.testing.assert_allclose(st.turn, [np.nan, math.pi / 2, math.pi / 2, np.nan])
    # A zigzag of 7 fixes: six steps of sqrt(2) over a displacement of 6 -> tortuosity sqrt(2) at the middle fix.
    zx, zy = np.arange(7.0), np.array([0.0, 1, 0, 1, 0, 1, 0])
    st = tr.steps(np.arange(7.0), zx, zy, np.zeros(7, int))
    assert st.tortuosity[3] == pytest.approx(math.sqrt(2)) and np.isnan(st.tortuosity[[0, 1, 2, 4, 5, 6]]).all()
    # Statistics never cross segments: two straight segments give no turn at the junction.
    st = tr.steps(np.arange(6.0), np.arange(6.0), np.r_[0, 0, 0, 5, 5, 5.0], np.r_[0, 0, 0, 1, 1, 1])
    assert np.isnan(st.speed[2]) and np.isnan(st.turn[3]) and st.turn[1] == 0.0


def test_zone_entries_with_exit_hysteresis():
    # POI at the origin, radius 10 m: in (0 m), 15 m (edge band: still visiting), out (25 m > 2 x 10), in again.
    x = np.array([0.0, 15.0, 25.0, 5.0, 30.0])
    seg = np.zeros(5, int)
    entries, repeats, per = tr.zone_entries(x, np.zeros(5), seg, np.zeros(5), {0: np.zeros((1, 2))}, 10.0)
    assert (entries, repeats, list(per)) == (2, 1, [2])
    assert tr.revisit_fraction(entries, repeats) == 0.5 and tr.revisit_fraction(0, 0) == 0.0
    # A new segment starting inside counts as an entry.
    e2, r2, _ = tr.zone_entries(np.array([0.0, 0.0]), np.zeros(2), np.array([0, 1]), np.zeros(2),
                                {0: np.zeros((1, 2))}, 10.0)
    assert (e2, r2) == (2, 1)


def test_rolling_median_and_runs_stay_within_segments():
    state = np.array([0, 1, 0, 0, 0, 1, 1, 0, 1, 1], np.int8)
    seg = np.r_[np.zeros(5, int), np.ones(5, int)]
    np.testing.assert_array_equal(fit.rolling_median(state, seg, 5), [0, 0, 0, 0, 0, 1, 1, 1, 1, 1])
    starts, stops = tr.runs(np.array([1, 1, 0, 1, 1, 1, 0, 1], bool), np.r_[0, 0, 0, 0, 1, 1, 1, 1])
    assert list(zip(starts, stops, strict=True)) == [(0, 2), (3, 4), (4, 6), (7, 8)]


def test_ar1_gives_the_mean_and_the_smoothing_rescaled_to_the_step():
    # An AR(1) speed observed every 1 s with phi = 0.8, mean 6, innovation sigma 0.6: at 0.1 s steps it keeps
    # 0.8^0.1 of its deviation per step.
    rng = np.random.default_rng(0)
    v = np.empty(200_000)
    v[0] = 6.0
    for i in range(1, v.size):
        v[i] = 6.0 + 0.8 * (v[i - 1] - 6.0) + 0.6 * rng.standard_normal()
    target, smooth, dt_obs = fit.ar1(v, np.ones(v.size), np.zeros(v.size, int), np.ones(v.size, bool), 0.1)
    assert dt_obs == 1.0 and target == pytest.approx(6.0, abs=0.02)
    assert smooth == pytest.approx(1 - 0.8**0.1, rel=0.02)


def test_simulated_exploit_fraction_of_the_ee_process():
    # Poisson encounters at 0.02 /s, exploit for 20 s after the last one: in exploit 1 - exp(-0.02 * 20) = 0.330
    # of the time (fit.state_process); 40 paths of 1,000 s, so the fraction is within about 0.02.
    env = fit.fitted_config(MovementConfig(behaviour="ee", encounter_rate=0.02, ee_dwell_s=20.0), 0.1, 12.0)
    n = 40
    world = fit.World(np.zeros((n, 2)), np.zeros((n, 0, 2)), np.zeros((n, 1)), np.zeros(n), np.array([3.0]))
    sample = np.tile(np.array([0, 5000, 10000]), (n, 1))
    pos, frac = fit.simulate_paths("ee", env, world, sample, seed=3)
    assert frac == pytest.approx(1 - math.exp(-0.4), abs=0.03)
    np.testing.assert_array_equal(pos, fit.simulate("ee", env, world, sample, seed=3))
    assert fit.simulate_paths("crw", env, world, sample[:, :2], seed=3)[1] == 0.0  # one state


def test_fit_config_errors_name_the_field():
    with pytest.raises(ConfigError, match="fit.median_window"):
        fit.FitConfig(median_window=4).validate()
    with pytest.raises(ConfigError, match="did you mean 'sim_steps'"):
        fit.override(fit.FitConfig(), {"sim_step": 10}, "fit.")


# ---------------------------------------------------------------------------------------------------
# Parameter recovery on synthetic GPS tracks (generated at 0.1 s, sampled every 0.8-1.2 s, 0.2 m noise).

GAPS = (0.8, 0.9, 1.0, 1.1, 1.2)
CRW = Kernel(persistence=0.9, turn_sigma=0.09, target_speed=6.0, speed_sigma=0.3, smooth=0.02)
EXPLORE = Kernel(persistence=0.9, turn_sigma=0.045, target_speed=8.0, speed_sigma=0.3, smooth=0.02)
EXPLOIT = Kernel(persistence=0.9, turn_sigma=0.45, target_speed=1.5, speed_sigma=0.1, smooth=0.05)
EE_DWELL_S = 5.0
SMALL = fit.FitConfig(split="all", sim_steps=5000, search_paths=500, gps_sigma_m=0.2)  # the noise added below


def _crw_paths(steps: np.ndarray, k: Kernel, seed: int) -> np.ndarray:
    """CRW positions at the sample steps, stepping ``movement.kernel_step`` directly (independent of the fit)."""
    rng = np.random.default_rng(seed)
    n = steps.shape[0]
    h = np.zeros((n, 1, 3))
    ang = rng.uniform(-np.pi, np.pi, n)
    h[:, 0, 0], h[:, 0, 1] = np.cos(ang), np.sin(ang)
    s = np.full((n, 1), k.target_speed)
    pos = np.zeros((n, 2))
    out = np.zeros(steps.shape + (2,))
    row = np.tile(mv.kernel_row(k), (n, 1, 1))
    for i in range(1, int(steps.max()) + 1):
        h, s = mv.kernel_step(h, s, row, np.zeros((n, 1, 2)), rng.standard_normal((n, 1, 2)),
                              rng.standard_normal((n, 1)), 12.0)
        pos = pos + 0.1 * s * h[:, :, :2].reshape(n, 2)
        out[steps == i] = pos[np.nonzero(steps == i)[0]]
    return out


def _ee_paths(steps: np.ndarray, explore: Kernel, exploit: Kernel, dwell: int, seed: int) -> np.ndarray:
    """Explore-exploit positions at the sample steps: encounters on a resource map, ``movement.update_ee`` and
    ``movement.kernel_step`` stepped directly (independent of the fit and of the animal models)."""
    rng = np.random.default_rng(seed)
    n = steps.shape[0]
    r = wildsim.config.ResourceConfig()
    tables = resources.simplex_tables(rng.integers(0, 2**62, n))
    h = np.zeros((n, 1, 3))
    ang = rng.uniform(-np.pi, np.pi, n)
    h[:, 0, 0], h[:, 0, 1] = np.cos(ang), np.sin(ang)
    s = np.full((n, 1), explore.target_speed)
    mode, timer = np.zeros((n, 1), np.int8), np.zeros((n, 1), np.int32)
    rows = np.stack([mv.kernel_row(explore), mv.kernel_row(exploit)])
    pos = np.zeros((n, 1, 2))
    out = np.zeros(steps.shape + (2,))
    for i in range(1, int(steps.max()) + 1):
        p = resources.encounter_probability(pos, tables, r.wavelength, r.octave2_weight, r.scale, r.offset)
        mode, timer = mv.update_ee(mode, timer, rng.random((n, 1)) < p, np.zeros((n, 1), bool), dwell)
        h, s = mv.kernel_step(h, s, rows[mode], np.zeros((n, 1, 2)), rng.standard_normal((n, 1, 2)),
                              rng.standard_normal((n, 1)), 12.0)
        pos = pos + 0.1 * s[..., None] * h[..., :2]
        out[steps == i] = pos[np.nonzero(steps == i)[0], 0]
    return out


def _ingest_and_fit(tmp_path, name: str, steps: np.ndarray, pos: np.ndarray, seed: int):
    rng = np.random.default_rng(seed)
    csv = tmp_path / f"{name}.csv"
    synthetic.write_movebank(csv, steps, pos, noise_m=0.2, rng=rng)
    folder = tmp_path / name
    mb.process(csv, folder, mb.pipeline_config(min_extent_m=100, test_fraction=0))
    data = fit.empirical(folder, SMALL)
    fitted = fit.fit_models(data, SMALL)
    scores = {m: fit.score_model(data, fitted, m, SMALL)[0] for m in animals.synthetic()}
    return folder, fitted, scores


@pytest.fixture(scope="module")
def crw_fit(tmp_path_factory):
    steps = synthetic.gps_sample(6, 2000.0, GAPS, np.random.default_rng(1))
    return _ingest_and_fit(tmp_path_factory.mktemp("crw"), "crw", steps, _crw_paths(steps, CRW, 2), 3)


@pytest.fixture(scope="module")
def ee_fit(tmp_path_factory):
    steps = synthetic.gps_sample(6, 2000.0, GAPS, np.random.default_rng(4))
    pos = _ee_paths(steps, EXPLORE, EXPLOIT, int(EE_DWELL_S / 0.1), 5)
    return _ingest_and_fit(tmp_path_factory.mktemp("ee"), "ee", steps, pos, 6)


def _ratio(k: Kernel) -> float:
    return k.turn_sigma / k.persistence


@pytest.mark.slow
def test_crw_parameters_are_recovered(crw_fit):
    # Tolerances: speed 5 %, AR(1) smoothing and noise 15 %, turning ratio 15 % (GPS noise adds a little turning).
    _, f, _ = crw_fit
    assert f.crw.target_speed == pytest.approx(CRW.target_speed, rel=0.05)
    assert f.crw.smooth == pytest.approx(CRW.smooth, rel=0.15)
    assert f.crw.speed_sigma == pytest.approx(CRW.speed_sigma, rel=0.15)
    assert _ratio(f.crw) == pytest.approx(_ratio(CRW), rel=0.15)  # only sigma / lambda is identifiable


@pytest.mark.slow
def test_ee_parameters_are_recovered(ee_fit):
    # Tolerances: target speeds 15 %, turning ratios 25 % (k-means mislabels some fixes near the switches).
    _, f, _ = ee_fit
    assert f.explore.target_speed == pytest.approx(EXPLORE.target_speed, rel=0.15)
    assert f.exploit.target_speed == pytest.approx(EXPLOIT.target_speed, rel=0.15)
    assert _ratio(f.explore) == pytest.approx(_ratio(EXPLORE), rel=0.25)
    assert _ratio(f.exploit) == pytest.approx(_ratio(EXPLOIT), rel=0.25)
    # The median exploit run includes re-encounters (each restarts the dwell), so it can only overestimate.
    assert f.dwell_s >= EE_DWELL_S


@pytest.mark.slow
def test_the_right_family_scores_better(crw_fit, ee_fit):
    _, _, crw_scores = crw_fit
    _, _, ee_scores = ee_fit
    assert crw_scores["crw"]["mean"] < min(crw_scores[m]["mean"] for m in ("ee", "poi", "lpoi"))
    assert ee_scores["ee"]["mean"] < ee_scores["crw"]["mean"]
    assert all(0 <= s[k] for s in crw_scores.values() for k in fit.SCORES)


@pytest.mark.slow
def test_fit_cli_writes_a_preset_the_simulator_accepts(crw_fit, tmp_path, capsys):
    folder, _, _ = crw_fit
    out = tmp_path / "fox.json"
    fit.main([str(folder), "--out", str(out), "--split", "all", "--compare", "jackal", "--set", "sim_steps=2000",
              "search_paths=200"])
    preset = json.loads(out.read_text())
    assert set(preset["fit"]["scores"]) == set(animals.synthetic()) and preset["animal_kind"] == "bird"
    simulated = preset["fit"]["details"]["simulated_exploit_fraction"]
    assert set(simulated) == set(animals.synthetic()) and simulated["crw"] == 0.0 and 0 < simulated["ee"] < 1
    report = out.with_suffix(".md").read_text()
    assert "of the simulated steps of each fitted model" in report and f"EE {simulated['ee']:.3f}" in report
    assert "| CRW |" in report and "crw (jackal)" in report and out.with_suffix(".png").stat().st_size > 10_000
    assert "Preset: `fox.json`." in report  # the preset beside the report, by name (no temporary folder's path)
    assert "| LPOI |" in capsys.readouterr().out
    cfg = resolve("paper-single", behaviour="lpoi", species=str(out))
    assert cfg.movement.crw.target_speed == preset["crw"]["target_speed"]
    assert cfg.world.animal_speed_max == preset["animal_speed_max"]
    assert cfg.movement.lpoi_initial_value == preset["lpoi_initial_value"]
    sim = Simulator(cfg, n_envs=2, seed=0)
    assert sim.animals.value[0, 0, 0] == preset["lpoi_initial_value"]
    env = wildsim.make("paper-single", behaviour="ee", species=str(out))
    env.reset(seed=0)
    env.step(env.action_space.sample())
    with pytest.raises(SystemExit, match="not a processed track folder"):
        fit.main([str(tmp_path), "--out", str(out)])


@pytest.mark.slow
def test_data_bench_writes_timings(crw_fit, tmp_path):
    from wildsim.data import bench

    folder, _, _ = crw_fit
    out = tmp_path / "b.json"
    r = bench.main([str(folder.parent / "crw.csv"), "--repeats", "2", "--set", "min_extent_m=100",
                    "--fit-set", "sim_steps=1000", "search_paths=100", "split=all", "--out", str(out)])
    assert json.loads(out.read_text())["ingest_s"]["median"] == r["ingest_s"]["median"] > 0
    assert len(r["ingest_s"]["runs"]) == 2 and r["fit_all_models_s"]["median"] > 0


def test_track_statistics_of_segments_shorter_than_their_lags():
    # Two segments of two fixes and one of one: no fix has a partner 3 fixes away (the GPS-noise lags), so the
    # noise estimate has nothing to regress and is 0; speeds exist only for the first fix of each 2-fix segment.
    seg = np.array([0, 0, 1, 1, 2])
    t = np.array([0.0, 2.0, 0.0, 1.0, 0.0])
    x = np.array([0.0, 6.0, 0.0, 3.0, 0.0])
    y = np.zeros(5)
    assert tr.gps_noise(t, x, y, seg, lags=3) == 0.0
    assert tr.gps_noise(t[:2], x[:2], y[:2], seg[:2], lags=3) == 0.0  # a whole track shorter than the lags
    st = tr.steps(t, x, y, seg)
    np.testing.assert_array_equal(st.speed, [3.0, np.nan, 3.0, np.nan, np.nan])
    assert not np.isfinite(st.turn).any() and not np.isfinite(st.tortuosity).any()
    assert not tr._shift_ok(np.zeros(2, int), 3).any() and np.isnan(tr._shift(np.ones(2), -5)).all()
