"""Recorded drone positions (``wildsim.sim.rollout.PositionRecords``, ``positions.parquet``) and the paper's figures
drawn from them: the heading frame against hand-worked positions, recording leaving the episode rows unchanged,
``eval.evaluate`` writing the file, the density figures from a tiny table and the reward stills of re-run
episodes."""

from __future__ import annotations

import io
import json

import numpy as np
import pandas as pd
import pytest

from wildsim import config as wcfg
from wildsim.config import parse_overrides, resolve
from wildsim.eval import evaluate as ev
from wildsim.eval.paper import figures
from wildsim.policies import baselines
from wildsim.sim import evaluation
from wildsim.sim.rollout import HEADING_FRAME, heading_frame

COLUMNS = ["episode", "seed", "drone", "step", *HEADING_FRAME, "visible"]


def _frame(drone, animal, heading, target=(0,), ground=0.0):
    d, a, h = (np.asarray(x, float)[None] for x in (drone, animal, heading))
    return heading_frame(d, a, h, np.asarray(target), np.full(d.shape[:2], ground))[0]


def test_heading_frame_against_hand_worked_positions():
    # an animal at (10, 5, 0) heading +y: a drone 30 m ahead and 40 m up is forward 30, left 0
    f = _frame([[10.0, 35.0, 40.0]], [[10.0, 5.0, 0.0]], [[0.0, 1.0, 0.0]])
    np.testing.assert_allclose(f[0], [30.0, 0.0, 40.0, 30.0, 40.0], atol=1e-12)
    # a drone at +x of it is on its right: left = -distance; the heading need not be unit, its z is ignored
    f = _frame([[35.0, 5.0, 20.0]], [[10.0, 5.0, 0.0]], [[0.0, 2.0, 0.5]], ground=-3.0)
    np.testing.assert_allclose(f[0], [0.0, -25.0, 20.0, 25.0, 23.0], atol=1e-12)  # altitude = z - ground
    # heading +x, drone behind-left; each drone against its own target (animals 0 and 1)
    f = _frame([[-3.0, 4.0, 10.0], [100.0, 100.0, 50.0]], [[0.0, 0.0, 0.0], [100.0, 90.0, 2.0]],
               [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]], target=(0, 1))
    np.testing.assert_allclose(f, [[-3.0, 4.0, 10.0, 5.0, 10.0], [0.0, -10.0, 48.0, 10.0, 50.0]], atol=1e-12)


@pytest.fixture(scope="module")
def short():
    return resolve("paper-single", behaviour="crw", **parse_overrides(["world.max_steps=64"]))


def test_recording_positions_leaves_the_episode_rows_unchanged(short):
    pol = baselines.policy(short)
    plain = evaluation.run_episodes(short, pol, 3, batch=2)
    rows, pos = evaluation.run_episodes_recorded(short, pol, 3, batch=2, every=10)
    pd.testing.assert_frame_equal(plain, rows)
    assert evaluation.run_episodes_recorded(short, pol, 3, batch=2, every=None)[1] is None
    assert list(pos.columns) == COLUMNS
    assert sorted(pos.seed.unique()) == [42, 43, 44] and sorted(pos.episode.unique()) == [0, 1, 2]
    # steps 10, 20, .. of each episode, not its last (64: the state is already the next episode's)
    for seed, part in pos.groupby("seed"):
        length = int(plain.set_index("seed").loc[seed, "length"])
        assert list(part.step) == list(range(10, length, 10))
    np.testing.assert_allclose(pos.radial_m, np.hypot(pos.forward_m, pos.left_m), rtol=1e-5)
    np.testing.assert_allclose(pos.altitude_m, pos.up_m, atol=1e-4)  # the animals stand on the flat ground


def test_evaluate_writes_positions_parquet(tmp_path):
    ev.evaluate("baseline", "paper-single", ["crw"], 2, 42, tmp_path, parse_overrides(["world.max_steps=32"]),
                quiet=True)
    pos = pd.read_parquet(tmp_path / "positions.parquet")
    assert list(pos.columns) == ["policy", "behaviour", *COLUMNS]
    assert set(pos.seed) == {42, 43} and set(pos.step) == {10, 20, 30} and (pos.behaviour == "crw").all()


def _positions_blob(rng, n_episodes=3, steps=20) -> bytes:
    n = n_episodes * steps
    f, left, up = rng.normal(0.0, 60.0, n), rng.normal(0.0, 60.0, n), rng.uniform(20.0, 80.0, n)
    df = pd.DataFrame({"episode": np.repeat(np.arange(n_episodes), steps), "seed": 42 + np.repeat(
        np.arange(n_episodes), steps), "drone": 0, "step": np.tile(10 * np.arange(1, steps + 1), n_episodes),
        "forward_m": f, "left_m": left, "up_m": up, "radial_m": np.hypot(f, left), "altitude_m": up,
        "visible": True})
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    return buf.getvalue()


@pytest.mark.parametrize("kind", ["positions_side", "positions_top"])
def test_the_position_figures_draw_a_grid_from_a_tiny_table(kind):
    rng = np.random.default_rng(0)
    inputs = {f"e{i}": {"data": {}, "files": {"positions.parquet": _positions_blob(rng)}} for i in range(3)}
    inputs["old"] = {"data": {}, "files": {}}  # evaluated before positions were recorded: an empty panel
    panels = [["e0", "baseline", "CRW"], ["e1", "PPO", "CRW"], ["e2", "PPO", "CRW"], ["old", "PPO", "EE"]]
    cfg = resolve("paper-single")
    params = {"kind": kind, "panels": panels, "setting": "test", "every": 10,
              "disturbance": wcfg.to_dict(cfg)["disturbance"], "drone": "D2-single", "multiplier": 1.0,
              "standoff_m": 100.0}
    png, table = getattr(figures, kind)(params, inputs)
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    table = pd.DataFrame(table)
    assert set(table.row) == {"baseline", "PPO"} and set(table.column) == {"CRW"}
    assert table[table.row == "PPO"]["count"].sum() == 120 and table[table.row == "baseline"]["count"].sum() <= 60


def test_nearest_episodes_picks_the_closest_total_reward():
    df = pd.DataFrame({"seed": [1, 2, 3, 4], "total_reward": [0.1, 0.45, 0.9, 0.52]})
    picks = figures.nearest_episodes(df, [0.06, 0.5, 0.75])
    assert list(picks.seed) == [1, 4, 3]
    np.testing.assert_allclose(picks.gap, [0.04, 0.02, 0.15])
    assert figures._still_step(np.array([0.0, 1.0, 0.5, 0.5, 0.2])) in (2, 3)


def test_reward_stills_re_runs_the_chosen_episodes(short):
    from wildsim.view.render import EpisodeRenderer, record_episode

    try:  # skipped without offscreen GL, as the video tests
        sim, _ = record_episode(short, baselines.policy(short), seed=42, max_steps=1)
        EpisodeRenderer(sim.model, sim.ids, 32, 32).close()
    except RuntimeError as e:
        pytest.skip(f"offscreen GL unavailable: {e}")
    over = parse_overrides(["world.max_steps=64"])
    df, _ = ev.run_policy("baseline", "paper-single", ["crw"], 3, 42, over, quiet=True, label="baseline")
    inputs = {"ev": {"data": {}, "files": {"episodes.parquet": df.to_parquet(index=False)}}}
    params = json.loads(json.dumps({"kind": "reward_stills", "targets": [0.06, 0.9], "width": 160, "height": 90,
                                    "candidates": [["ev", "baseline", "paper-single", "crw", over]],
                                    "close": 0.05, "setting": "test"}))
    png, table = figures.reward_stills(params, inputs)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    # the re-run episodes score what the evaluation did (episodes are deterministic per seed)
    np.testing.assert_allclose(table["rerun_total_reward"], table["total_reward"], rtol=1e-9)
    best = df.total_reward.to_numpy()
    assert table["total_reward"][1] == best[np.argmin(np.abs(best - 0.9))]
