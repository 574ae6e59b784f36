"""The pairwise disturbance model and its aggregation over drones, against hand-worked values.

Spec (``shared/spec/parameters.md``, Disturbance): r = drone - animal; s = rho / 80 + |z| / 60;
gate = exp(-s); u0 = 1 - gate; u = u0 prod_i clip(1 - w_i g_i gate, 0, 1) with w = (1.0, 1.0, 0.2)
for (angle, head, axis); delta = clip(m (1 - clip(u, 0, 1)), 0, 1); D = 1 - prod(1 - delta_i).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wildsim.config import DisturbanceConfig
from wildsim.task import disturbance as dm

HOVER = np.zeros(3)  # drone direction of a hovering drone: g_head = 0
BESIDE = np.array([0.0, 1.0, 0.0])  # animal heading perpendicular to r_xy = (x, 0): g_axis = 0
AHEAD = np.array([1.0, 0.0, 0.0])  # animal heading along r_xy = (x, 0): g_axis = 1


def _delta(rel, drone_dir=HOVER, heading=BESIDE, **kw) -> float:
    return float(dm.pairwise(np.asarray(rel, float), np.asarray(drone_dir, float), np.asarray(heading, float), **kw))


# ---------------------------------------------------------------------------------------------------
# g_angle


@pytest.mark.parametrize("a, expected", [
    (-90.0, 0.5),  # straight below: 0.5 (1 - 0 / 110) = 0.5
    (-45.0, 0.5 * (1 - 45 / 110)),  # 0.5 * 65 / 110 = 0.295454..
    (0.0, 0.5 * (1 - 90 / 110)),  # 0.5 * 20 / 110 = 1 / 11 = 0.090909..
    (10.0, 0.5 * (1 - 100 / 110)),  # 0.5 * 10 / 110 = 0.045454..
    (20.0, 0.0),  # 0.5 (1 - 110 / 110) = 0; and [20, 60) is 0
    (45.0, 0.0),
    (59.999, 0.0),
    (60.0, 0.0),  # (60 - 60) / 30
    (75.0, 0.5),  # (75 - 60) / 30
    (90.0, 1.0),  # (90 - 60) / 30: directly overhead
])
def test_g_angle_breakpoints(a, expected):
    assert float(dm.g_angle(a)) == pytest.approx(expected, abs=1e-12)


def test_g_angle_value_at_horizontal_is_one_eleventh():
    assert float(dm.g_angle(0.0)) == pytest.approx(0.0909090909, abs=1e-9)


def test_g_angle_is_continuous_at_the_breakpoints():
    eps = 1e-7
    for a in (0.0, 20.0, 60.0):
        assert float(dm.g_angle(a - eps)) == pytest.approx(float(dm.g_angle(a + eps)), abs=1e-6)


# ---------------------------------------------------------------------------------------------------
# pairwise: hand-worked points


def test_hover_at_optimum_point_beside_animal():
    # rel = (46.9, 0, 62.5): rho = 46.9, z = 62.5
    # s = 46.9 / 80 + 62.5 / 60 = 0.58625 + 1.0416667 = 1.6279167
    # gate = exp(-1.6279167) = 0.1963382; u0 = 0.8036618
    # elevation = atan2(62.5, 46.9) = 53.115 deg -> g_angle = 0; hovering -> g_head = 0; beside -> g_axis = 0
    # u = u0 -> delta = 1 - u0 = gate = 0.1963382
    s = 46.9 / 80 + 62.5 / 60
    assert s == pytest.approx(1.6279167, abs=1e-7)
    assert math.exp(-s) == pytest.approx(0.1963382, abs=1e-7)
    assert _delta((46.9, 0.0, 62.5)) == pytest.approx(0.1963382, abs=1e-7)


def test_hover_at_optimum_point_ahead_of_animal():
    # same point, animal heading along r_xy: g_axis = 1
    # u = 0.8036618 * (1 - 0.2 * 1 * 0.1963382) = 0.8036618 * 0.9607324 = 0.7721039
    # delta = 1 - 0.7721039 = 0.2278961
    assert _delta((46.9, 0.0, 62.5), heading=AHEAD) == pytest.approx(0.2278961, abs=1e-7)


def test_hover_steep_point_uses_g_angle():
    # rel = (20, 0, 60): s = 20/80 + 60/60 = 1.25; gate = exp(-1.25) = 0.2865048; u0 = 0.7134952
    # elevation = atan2(60, 20) = 71.565 deg -> g_angle = (71.565 - 60) / 30 = 0.3855017
    # u = 0.7134952 * (1 - 0.3855017 * 0.2865048) = 0.7134952 * 0.8895482 = 0.6346910
    # delta = 0.3653090
    assert _delta((20.0, 0.0, 60.0)) == pytest.approx(0.3653090, abs=1e-6)


def test_hover_horizontal_point():
    # rel = (40, 0, 0): s = 0.5; gate = exp(-0.5) = 0.6065307; u0 = 0.3934693; g_angle(0) = 1/11
    # u = 0.3934693 * (1 - 0.6065307 / 11) = 0.3934693 * 0.9448608 = 0.3717738 -> delta = 0.6282262
    assert _delta((40.0, 0.0, 0.0)) == pytest.approx(0.6282262, abs=1e-6)


def test_s_is_l1_not_euclidean_and_z_sign_is_ignored_in_the_gate():
    # rel = (0, 48, -36) vs (0, 48, 36): same gate exp(-(48/80 + 36/60)) = exp(-1.2) = 0.3011942,
    # elevations -36.87 deg vs +36.87 deg: g_angle below = 0.5 (1 - 53.13/110) = 0.2585, above = 0
    # above: beside (heading x, r_xy along y): delta = gate = 0.3011942
    assert _delta((0.0, 48.0, 36.0), heading=AHEAD) == pytest.approx(0.3011942, abs=1e-6)
    # below: u = (1 - 0.3011942) (1 - 0.2585 * 0.3011942)
    ga = 0.5 * (1 - (-math.degrees(math.atan2(36, 48)) + 90) / 110)
    expected = 1 - (1 - 0.3011942) * (1 - ga * 0.3011942)
    assert _delta((0.0, 48.0, -36.0), heading=AHEAD) == pytest.approx(expected, abs=1e-6)


def test_flying_straight_at_animal_raises_delta():
    # g_head = max(0, -cos(u, r)) = 1 for u = -r / |r|
    # u = 0.8036618 * (1 - 0.1963382) = 0.8036618^2 = 0.6458723 -> delta = 0.3541277 (> 0.1963382 hovering)
    rel = np.array([46.9, 0.0, 62.5])
    toward = -rel / np.linalg.norm(rel)
    hover = _delta(rel)
    at = _delta(rel, drone_dir=toward)
    assert at == pytest.approx(0.3541277, abs=1e-6)
    assert at > hover + 0.15
    # flying away: -cos = -1 -> g_head = 0 -> same as hovering
    assert _delta(rel, drone_dir=-toward) == pytest.approx(hover, abs=1e-12)
    # flying sideways (perpendicular to r): g_head = 0
    assert _delta(rel, drone_dir=np.array([0.0, 1.0, 0.0])) == pytest.approx(hover, abs=1e-12)


def test_g_axis_ahead_vs_beside():
    rel = np.array([46.9, 0.0, 62.5])
    ahead = _delta(rel, heading=AHEAD)
    behind = _delta(rel, heading=-AHEAD)
    beside = _delta(rel, heading=BESIDE)
    assert ahead == pytest.approx(behind, abs=1e-12)  # |cos|: ahead and behind alike
    assert ahead > beside
    # diagonal heading at 60 deg: |cos 60| = 0.5 -> u = 0.8036618 (1 - 0.2 * 0.5 * 0.1963382) = 0.7878828
    diag = np.array([math.cos(math.radians(60)), math.sin(math.radians(60)), 0.0])
    assert _delta(rel, heading=diag) == pytest.approx(1 - 0.8036618 * (1 - 0.1 * 0.1963382), abs=1e-6)
    # only the horizontal part of the heading counts
    assert _delta(rel, heading=np.array([1.0, 0.0, 5.0])) == pytest.approx(ahead, abs=1e-12)


def test_multiplier_scales_and_clips():
    rel = np.array([46.9, 0.0, 62.5])
    base = _delta(rel)  # 0.1963382
    assert _delta(rel, multiplier=1.2) == pytest.approx(1.2 * 0.1963382, abs=1e-6)  # 0.2356058
    # overhead at 5 m: 0.9936071 * 1.2 = 1.19 -> clipped to 1
    assert _delta((0.0, 0.0, 5.0), multiplier=1.2) == 1.0
    assert _delta(rel, multiplier=0.0) == 0.0
    assert base < 1.0


def test_overhead_at_five_metres_makes_the_animal_flee():
    # rel = (0, 0, 5): s = 5/60 = 0.0833333; gate = 0.9200444; u0 = 0.0799556
    # g_angle(90) = 1: factor 1 - 0.9200444 = 0.0799556; g_axis: rho = 0 -> 0 (no horizontal offset)
    # u = 0.0799556^2 = 0.0063929 -> delta = 0.9936071 > 0.70 (tau_flee)
    d = _delta((0.0, 0.0, 5.0), heading=AHEAD)
    assert d == pytest.approx(0.9936071, abs=1e-6)
    assert d > 0.70


def test_far_drone_is_harmless_and_close_is_worse():
    assert _delta((5000.0, 0.0, 100.0)) < 1e-20
    ds = [_delta((x, 0.0, 60.0)) for x in (10.0, 40.0, 80.0, 160.0)]
    assert all(a > b for a, b in zip(ds, ds[1:], strict=False))


def test_pairwise_batched_shape_and_config():
    rel = np.array([[[46.9, 0.0, 62.5], [0.0, 0.0, 5.0]]])  # (1, 2, 3)
    out = dm.pairwise(rel, np.zeros((1, 2, 3)), np.tile(BESIDE, (1, 2, 1)), multiplier=np.array([1.0, 1.0]))
    assert out.shape == (1, 2)
    assert out[0, 0] == pytest.approx(0.1963382, abs=1e-6)
    # a custom config changes s: S_xy = 40 -> s = 46.9/40 + 62.5/60 = 2.2141667 -> delta = exp(-s) = 0.1092697
    cfg = DisturbanceConfig(s_xy=40.0)
    assert _delta((46.9, 0.0, 62.5), cfg=cfg) == pytest.approx(math.exp(-(46.9 / 40 + 62.5 / 60)), abs=1e-9)


# ---------------------------------------------------------------------------------------------------
# aggregate


def test_saturation_of_two_halves():
    # D = 0.5 + (1 - 0.5) 0.5 = 0.75
    total, _ = dm.aggregate(np.array([0.5, 0.5]), np.array([[10.0, 0, 0], [0, 10.0, 0]]), AHEAD)
    assert float(total) == pytest.approx(0.75, abs=1e-12)


def test_saturation_three_drones_and_single_max():
    # 1 - (1 - 0.2)(1 - 0.5)(1 - 0.1) = 1 - 0.8 * 0.5 * 0.9 = 1 - 0.36 = 0.64
    deltas = np.array([0.2, 0.5, 0.1])
    rels = np.array([[10.0, 0, 0], [0, 10.0, 0], [-10.0, 0, 0]])
    total, _ = dm.aggregate(deltas, rels, AHEAD)
    assert float(total) == pytest.approx(0.64, abs=1e-12)
    assert float(dm.single_max(deltas)) == 0.5


def test_escape_points_away_from_the_nearer_stronger_drone():
    # drone A at +x, 20 m (close), drone B at -x, 100 m (far); both at 0 height, beside heading
    rels = np.array([[20.0, 0.0, 0.0], [-100.0, 0.0, 0.0]])
    deltas = dm.pairwise(rels, np.zeros((2, 3)), np.tile(BESIDE, (2, 1)))
    assert deltas[0] > deltas[1]
    _, esc = dm.aggregate(deltas, rels, BESIDE)
    # inc_A = delta_A, inc_B = delta_B (1 - delta_A) < delta_A: e = (-inc_A + inc_B, 0, 0) -> (-1, 0, 0)
    np.testing.assert_allclose(esc, [-1.0, 0.0, 0.0], atol=1e-12)


def test_escape_weights_by_saturating_increment():
    # deltas 0.6 (drone at +x 10 m) and 0.2 (drone at -y 30 m)
    # inc = 0.6 and 0.2 (1 - 0.6) = 0.08; away directions (-1, 0, 0) and (0, +1, 0)
    # e = (-0.6, 0.08, 0); |e| = sqrt(0.36 + 0.0064) = 0.6053098 -> (-0.9912279, 0.1321637, 0)
    total, esc = dm.aggregate(np.array([0.6, 0.2]), np.array([[10.0, 0, 0], [0, -30.0, 0]]), AHEAD)
    assert float(total) == pytest.approx(0.68, abs=1e-12)  # 1 - 0.4 * 0.8
    np.testing.assert_allclose(esc, [-0.9912279, 0.1321637, 0.0], atol=1e-6)


def test_escape_is_three_dimensional():
    # one drone straight above: escape = (animal - drone) / |.| = (0, 0, -1)
    _, esc = dm.aggregate(np.array([0.9]), np.array([[0.0, 0.0, 5.0]]), AHEAD)
    np.testing.assert_allclose(esc, [0.0, 0.0, -1.0], atol=1e-12)


def test_zero_escape_falls_back_to_heading():
    heading = np.array([0.0, -1.0, 0.0])
    # no disturbance at all: every increment is 0 -> e = 0 -> keep the current heading
    total, esc = dm.aggregate(np.array([0.0, 0.0]), np.array([[10.0, 0, 0], [-10.0, 0, 0]]), heading)
    assert float(total) == 0.0
    np.testing.assert_array_equal(esc, heading)
    # a drone exactly at the animal has no away direction: e = 0 -> heading
    _, esc = dm.aggregate(np.array([0.9]), np.zeros((1, 3)), heading)
    np.testing.assert_array_equal(esc, heading)


def test_total_and_escape_independent_of_drone_order():
    rng = np.random.default_rng(3)
    deltas = rng.uniform(0.0, 0.9, 5)  # distinct values (no ties)
    rels = rng.normal(0.0, 50.0, (5, 3))
    t0, e0 = dm.aggregate(deltas, rels, AHEAD)
    for _ in range(5):
        p = rng.permutation(5)
        t1, e1 = dm.aggregate(deltas[p], rels[p], AHEAD)
        assert float(t1) == pytest.approx(float(t0), abs=1e-12)
        np.testing.assert_allclose(e1, e0, atol=1e-12)
    # the total equals 1 - prod(1 - delta)
    assert float(t0) == pytest.approx(1.0 - np.prod(1.0 - deltas), abs=1e-12)


def test_aggregate_batched():
    deltas = np.array([[0.5, 0.5], [0.6, 0.2], [0.0, 0.0]])  # (3, 2)
    rels = np.array([[[10.0, 0, 0], [0, 10.0, 0]], [[10.0, 0, 0], [0, -30.0, 0]], [[1.0, 0, 0], [0, 1.0, 0]]])
    heading = np.tile(AHEAD, (3, 1))
    total, esc = dm.aggregate(deltas, rels, heading)
    np.testing.assert_allclose(total, [0.75, 0.68, 0.0], atol=1e-12)
    np.testing.assert_allclose(esc[1], [-0.9912279, 0.1321637, 0.0], atol=1e-6)
    np.testing.assert_array_equal(esc[2], AHEAD)
