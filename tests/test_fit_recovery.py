"""The fit recovers tracks of an independent generator and ranks the generating model best.

The generator below shares no code with the simulator's animals (``wildsim.task.movement``, ``wildsim.task.animals``,
the resource map): a heading random walk at 0.1 s, at a constant speed per state; EE switches to exploit at Poisson
encounters of a fixed rate and back ``dwell`` s after the last one. Tracks are recorded at irregular 1-3 s fixes
with Gaussian position noise, written as a Movebank CSV and ingested through the real pipeline.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from wildsim.data import fit, synthetic
from wildsim.data import movebank as mb
from wildsim.task import animals

DT = 0.1  # s, generator step
GAPS = tuple(np.round(np.arange(1.0, 3.01, 0.1), 1))  # s, fix intervals (uniform)
SEEDS = (0, 1, 2, 3)
NOISE_M = {0: 1.0, 1: 1.5, 2: 2.0, 3: 3.0}  # m, per-coordinate GPS noise of each seed (the issue: 1-3 m)
N_ANIMALS, DURATION_S = 4, 3000.0
CFG = fit.FitConfig(split="all", sim_steps=4000, search_paths=400)


@dataclass(frozen=True)
class Truth:
    speed: float  # m/s, explore (CRW: the only state)
    turn: float  # rad / sqrt(s), heading diffusion
    exploit_speed: float = 0.0
    exploit_turn: float = 0.0
    rate: float = 0.0  # 1/s, encounters (0: one state)
    dwell_s: float = 0.0


CRW = Truth(speed=4.0, turn=0.3)
EE = Truth(speed=6.0, turn=0.2, exploit_speed=1.5, exploit_turn=1.5, rate=0.02, dwell_s=20.0)


def generate(truth: Truth, n: int, duration_s: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(P, T) positions (P, T, 2) m of ``n`` animals at every 0.1 s step, and their states (P, T)."""
    steps = int(duration_s / DT)
    heading = rng.uniform(-math.pi, math.pi, n)
    exploit = np.zeros(n, bool)
    timer = np.zeros(n)
    pos = np.zeros((n, 2))
    out, state = np.zeros((n, steps + 1, 2)), np.zeros((n, steps + 1), bool)
    p_enc = 1.0 - math.exp(-truth.rate * DT)
    for i in range(1, steps + 1):
        hit = rng.random(n) < p_enc
        timer = np.where(hit, truth.dwell_s, timer - DT)
        exploit = hit | (exploit & (timer > 1e-9))
        turn = np.where(exploit, truth.exploit_turn, truth.turn)
        speed = np.where(exploit, truth.exploit_speed, truth.speed)
        heading = heading + turn * math.sqrt(DT) * rng.standard_normal(n)
        pos = pos + DT * speed[:, None] * np.stack([np.cos(heading), np.sin(heading)], -1)
        out[:, i], state[:, i] = pos, exploit
    return out, state


def ingest(tmp_path, truth: Truth, seed: int, noise_m: float):
    rng = np.random.default_rng(seed)
    path, _ = generate(truth, N_ANIMALS, DURATION_S, rng)
    sample = synthetic.gps_sample(N_ANIMALS, DURATION_S, GAPS, rng)  # (P, F) steps of 0.1 s
    pos = np.take_along_axis(path, sample[..., None], axis=1)
    csv = tmp_path / "tracks.csv"
    synthetic.write_movebank(csv, sample, pos, noise_m, rng)
    folder = tmp_path / "processed"
    mb.process(csv, folder, mb.pipeline_config(test_fraction=0))
    return folder


def fit_and_score(folder):
    data = fit.empirical(folder, CFG)
    fitted = fit.fit_models(data, CFG)
    scores = {m: fit.score_model(data, fitted, m, CFG)[0]["mean"] for m in animals.synthetic()}
    return fitted, scores


@pytest.fixture(scope="module", params=SEEDS)
def fits(request, tmp_path_factory):
    seed = request.param
    out = {}
    for name, truth in (("crw", CRW), ("ee", EE)):
        out[name] = fit_and_score(ingest(tmp_path_factory.mktemp(f"{name}{seed}"), truth, 100 * seed + len(name),
                                                NOISE_M[seed]))
    return out


def best(scores: dict) -> str:
    return min(scores, key=scores.get)


# ---------------------------------------------------------------------------------------------------
# Recovery and ranking over the generator seeds. Tolerances (the issue's): speeds 15 %, dwell 25 %.


@pytest.mark.slow
def test_ee_tracks_rank_ee_best_and_recover_the_state_process(fits):
    f, scores = fits["ee"]
    assert best(scores) == "ee", scores
    assert f.explore.target_speed == pytest.approx(EE.speed, rel=0.15)
    # The exploit state (1.5 m/s, winding) moves 1.5-4.5 m between fixes, as much as the noise: its chord speeds
    # are mostly noise (their AR(1) mean is 25-50 % high at 1.5-3 m), and the velocity model separates the two.
    assert f.exploit.target_speed == pytest.approx(EE.exploit_speed, rel=0.15)
    if f.details["gps_sigma_m"] > 1.4:
        assert f.details["exploit"]["ar1_target_speed"] > 1.15 * EE.exploit_speed
    assert f.ee_dwell_s == pytest.approx(EE.dwell_s, rel=0.25)
    assert f.encounter_rate == pytest.approx(EE.rate, rel=0.25)
    # exploit fraction of the process: 1 - exp(-rate dwell) = 0.33
    assert f.details["exploit_fraction"] == pytest.approx(1 - math.exp(-EE.rate * EE.dwell_s), abs=0.05)


@pytest.mark.slow
def test_crw_tracks_rank_crw_best_and_recover_the_speed(fits):
    f, scores = fits["crw"]
    others = {m: s for m, s in scores.items() if m != "crw"}
    # Without POIs in the data a POI variant moves like a CRW: it may tie within 0.01.
    assert all(scores["crw"] < s or (m in ("poi", "lpoi") and scores["crw"] < s + 0.01) for m, s in others.items()), \
        scores
    assert f.crw.target_speed == pytest.approx(CRW.speed, rel=0.15)


@pytest.mark.slow
def test_gps_noise_is_estimated_from_the_fixes(fits):
    for name in ("crw", "ee"):
        f, _ = fits[name]
        assert f.details["gps_sigma_source"] == "estimated"
    seeds = {NOISE_M[s] for s in SEEDS}
    assert any(fits["crw"][0].details["gps_sigma_m"] == pytest.approx(n, rel=0.1) for n in seeds)


@pytest.mark.slow
def test_the_fit_corrects_the_smoothers_speed_bias(tmp_path):
    # The pipeline's Kalman/RTS smoother (default accel 2 m/s^2, GPS 5 m) on a 4 m/s CRW fixed every 1-3 s with
    # 2 m noise: it removes noise and cuts corners. The fit smooths its simulated fixes the same way, with the
    # noise the ingest estimated on the raw fixes, so the fitted CRW speed is within 5 %.
    rng = np.random.default_rng(7)
    path, _ = generate(CRW, N_ANIMALS, DURATION_S, rng)
    sample = synthetic.gps_sample(N_ANIMALS, DURATION_S, GAPS, rng)
    csv = tmp_path / "tracks.csv"
    synthetic.write_movebank(csv, sample, np.take_along_axis(path, sample[..., None], axis=1), 2.0, rng)
    rec = mb.process(csv, tmp_path / "smooth", mb.pipeline_config(test_fraction=0, smooth=True))
    assert rec["report"]["gps_sigma_m"] == pytest.approx(2.0, rel=0.1)
    data = fit.empirical(tmp_path / "smooth", CFG)
    assert data.obs.source == "ingest" and data.obs.smooth == (2.0, 5.0)
    k, _ = fit.fit_kernel(data, np.ones(len(data.t), bool), CFG, 12.0)
    assert k.target_speed == pytest.approx(CRW.speed, rel=0.05)
