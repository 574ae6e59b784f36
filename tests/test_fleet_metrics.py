"""The fleet metrics of Tables 3-5 (``wildsim.task.fleet_metrics``), their per-episode records (``EpisodeStats``) and
their columns in ``eval.evaluate``: hand-computed values."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from wildsim.config import resolve
from wildsim.eval import evaluate as ev
from wildsim.sim.simulator import Simulator
from wildsim.task import fleet_metrics as fm
from wildsim.task import movement as mv
from wildsim.task.episode import EpisodeStats


def _score(*deg):
    return float(fm.angular_uniformity(np.radians([deg]))[0])


def test_angular_uniformity_by_hand():
    assert _score(0.0, 180.0) == pytest.approx(1.0)  # opposite: gaps 180, 180
    assert _score(30.0, 30.0) == pytest.approx(0.0)  # one bearing: gaps 0, 360 -> sum 360 = 4 pi (1 - 1/2)
    assert _score(0.0, 120.0, 240.0) == pytest.approx(1.0)
    # 0, 90, 180 deg: gaps 90, 90, 180; |g - 120| sums to 30 + 30 + 60 = 120 deg; 4 pi (1 - 1/3) = 480 deg;
    # 1 - 120 / 480 = 0.75.
    assert _score(0.0, 90.0, 180.0) == pytest.approx(0.75)
    assert _score(180.0, 0.0, 90.0) == pytest.approx(0.75)  # order does not matter
    # 170 and -170 deg are 20 deg apart across the wrap: gaps 20, 340 -> 160 + 160 = 320 of 360: 1/9.
    assert _score(170.0, -170.0) == pytest.approx(1.0 / 9.0)
    assert math.isnan(_score(45.0))  # undefined for one drone


def test_bearings_around_the_closest_animal():
    # Animal 0 at the origin, animal 1 at (100, 0). Drone 0 at (0, 10) -> animal 0, bearing 90 deg; drone 1 at
    # (90, 0, 30) -> animal 1 (3-D distance 31.6 m against 94.9 m), bearing 180 deg.
    dpos = np.array([[[0.0, 10.0, 40.0], [90.0, 0.0, 30.0]]])
    apos = np.array([[[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]]])
    dist = np.linalg.norm(dpos[:, :, None] - apos[:, None], axis=-1)
    np.testing.assert_allclose(np.degrees(fm.bearings_around_closest(dpos, apos, dist)), [[90.0, 180.0]])
    # One animal: every drone's bearing is around it.
    np.testing.assert_allclose(np.degrees(fm.bearings_around_closest(dpos, apos[:, :1], dist[..., :1])),
                               [[90.0, 0.0]], atol=1e-12)


def test_episode_records_of_the_fleet_metrics_by_hand():
    # Two drones (D1, D2) on one animal at the origin, two steps. Distances to the target: drone 0 30 then 50 m
    # (mean 40), drone 1 100 then 100 m: distance_m = 70, per type 40 and 100. Step 1 the drones are on opposite
    # sides (score 1), step 2 on the same side (score 0): angular_separation 0.5. The animal is calm, then avoids.
    st = EpisodeStats(1, 1, max_steps=10, target=np.array([0, 0]), drone_types=["D1", "D2"])
    apos = np.zeros((1, 1, 3))
    for d0, d1, pos, resp in ((30.0, 100.0, [[10.0, 0.0, 5.0], [-10.0, 0.0, 5.0]], mv.CALM),
                              (50.0, 100.0, [[10.0, 0.0, 5.0], [20.0, 0.0, 5.0]], mv.AVOID)):
        st.add(np.zeros(1), np.zeros(1), np.zeros(1), np.array([[resp]]), np.array([[[d0], [d1]]]), np.array([pos]),
               apos)
    rec = st.records(np.array([0]), np.array([3]))
    assert rec["distance_m"][0] == pytest.approx(70.0)
    assert rec["distance_m_D1"][0] == pytest.approx(40.0) and rec["distance_m_D2"][0] == pytest.approx(100.0)
    assert rec["angular_separation"][0] == pytest.approx(0.5)
    assert (rec["calm_a0"][0], rec["avoid_a0"][0], rec["flee_a0"][0]) == (0.5, 0.5, 0.0)
    st.reset(np.array([0]))
    assert not st.fleet.any()


@pytest.mark.parametrize("drones", ["D1,D2,D2", "random:D1,D2,D2"])
def test_simulator_records_the_mean_target_distance_and_uniformity_of_its_steps(drones):
    cfg = resolve("paper-multi", drones=drones, n_animals=2, **{"world.max_steps": 6})
    sim = Simulator(cfg, n_envs=4, seed=11, autoreset=False)
    act = np.zeros((4, 3, 5))
    act[..., 0], act[..., 3] = 1.0, 0.0  # fly forward at half speed
    dist, score = [], []
    for _ in range(6):
        _, _, _, _, info = sim.step(act)
        d = np.linalg.norm(sim.drones.pos - sim.animals.pos[:, sim.target], axis=-1)  # (E, D)
        dist.append(d)
        all_d = np.linalg.norm(sim.drones.pos[:, :, None] - sim.animals.pos[:, None], axis=-1)
        near = sim.animals.pos[np.arange(4)[:, None], all_d.argmin(-1)]  # (E, D, 3)
        q = sim.drones.pos - near
        score.append(fm.angular_uniformity(np.arctan2(q[..., 1], q[..., 0])))
    rec = info["episode"]
    np.testing.assert_array_equal(info["episode_ids"], [0, 1, 2, 3])
    per_drone = np.mean(dist, axis=0)  # (E, D)
    np.testing.assert_allclose(rec["distance_m"], per_drone.mean(axis=1))
    is_d1 = sim.drone_types == "D1"  # (E, D): one D1 per env, wherever the deal put it
    np.testing.assert_allclose(rec["distance_m_D1"], per_drone[is_d1])
    np.testing.assert_allclose(rec["distance_m_D2"], per_drone[~is_d1].reshape(4, 2).mean(axis=1))
    np.testing.assert_allclose(rec["angular_separation"], np.mean(score, axis=0))
    if drones.startswith("random"):
        assert len({tuple(r) for r in sim.drone_types}) > 1  # the deals differ between envs


def test_evaluate_cli_writes_the_fleet_columns(tmp_path, capsys):
    ev.main(["--policy", "baseline", "--preset", "paper-multi", "--episodes", "2", "--out", str(tmp_path),
             "--set", "world.max_steps=50", "drones=D1,D2", "n_animals=2"])
    df = pd.read_parquet(tmp_path / "episodes.parquet")
    cols = ["distance_m", "distance_m_D1", "distance_m_D2", "angular_separation"] + [
        f"{s}_a{j}" for j in range(2) for s in ("calm", "avoid", "flee")]
    assert set(cols) <= set(df.columns)
    assert np.isfinite(df[cols].to_numpy()).all()
    assert ((df.angular_separation >= 0) & (df.angular_separation <= 1)).all()
    np.testing.assert_allclose(df.calm_a0 + df.avoid_a0 + df.flee_a0, 1.0)
    out = capsys.readouterr().out
    for row in ("Total reward", "Mean distance (m)", "Mean distance D1 (m)", "Mean angular sep.",
                "Calm fraction, animal 1"):
        assert row in out and row in (tmp_path / "summary.md").read_text()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["crw"]["mean"]["distance_m"] == pytest.approx(df.distance_m.mean())
    # endings by reason: 50-step episodes all hit the time limit unless lost or stopped earlier
    ends = summary["crw"]["endings"]
    assert set(ends) == {"lost", "hard", "time_limit", "physics_failure", "collision"} and sum(ends.values()) == 2
    assert ends["time_limit"] == int((df.reason == "time_limit").sum())
    assert f"CRW: {ends['lost']} lost, {ends['hard']} hard, {ends['time_limit']} time limit" in out


def test_one_drone_has_no_angular_separation(tmp_path, capsys):
    ev.main(["--policy", "baseline", "--episodes", "2", "--out", str(tmp_path), "--set", "world.max_steps=20"])
    df = pd.read_parquet(tmp_path / "episodes.parquet")
    assert df.angular_separation.isna().all() and np.isfinite(df.distance_m).all()
    assert "Mean angular sep." not in capsys.readouterr().out  # the single-drone table is the paper's
    text = (tmp_path / "summary.json").read_text()
    assert "NaN" not in text and json.loads(text)["crw"]["mean"]["angular_separation"] is None
    assert ev._cell(float("nan"), float("nan"), "angular_separation") == "-"


def test_a_snapshot_from_before_the_fleet_metrics_still_restores():
    cfg = resolve("paper-multi", **{"world.max_steps": 30})
    a = Simulator(cfg, n_envs=2, seed=3)
    for _ in range(5):
        a.step(np.zeros((2, 2, 5)))
    old = a.get_state()
    del old["_fleet_stats"]
    b = Simulator(cfg, n_envs=2, seed=9)
    b.set_state(old)
    assert not b.episodes.fleet.any()  # the fleet sums restart at zero; everything else continues
    np.testing.assert_array_equal(b.episodes.sums, a.episodes.sums)
