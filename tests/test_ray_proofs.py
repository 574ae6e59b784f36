"""Segments proved clear of the plants or the terrain, or through them (sensing.ray_proofs), against MuJoCo's rays.

Hand-placed trees with hand-worked verdicts (the terrain's: tests/test_terrain.py), then random segments in a forest
and over hills: every proof must be what MuJoCo's ray says when it casts the same segment against the same geometry.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from wildsim.config import TerrainConfig, VegetationConfig
from wildsim.core import names
from wildsim.sensing.line_of_sight import LineOfSight
from wildsim.sensing.ray_proofs import INNER, prove_plant_segments, prove_terrain_segments
from wildsim.world import terrain
from wildsim.world.scene import compile_scene


def _one_tree() -> terrain.Vegetation:
    """A canopy centred 8 m up at the origin (semi-axes 3, 3, 2: top at 10 m) on a 0.3 m trunk from -0.5 to 8 m."""
    veg = terrain.Vegetation(np.array([[0.0, 0.0, 8.0]]), np.array([[3.0, 3.0, 2.0]]), 1,
                             np.array([[0.0, 0.0, -0.5]]), np.array([8.0]), np.array([0.3]), ground_z=np.zeros(1))
    return terrain._bucketed(veg)


def _mujoco_clear(veg: terrain.Vegetation, start: np.ndarray, vec: np.ndarray, ground: terrain.Ground = terrain.FLAT,
                  group_name: int = names.GROUP_OCCLUDER) -> np.ndarray:
    """MuJoCo's answer: the segments cast against one geom group (the vegetation mesh's; the terrain's)."""
    model, ids = compile_scene([90.0], ["mammal"], ground=ground, vegetation=veg)
    los = LineOfSight(model, 1, ids.drone_body, ids.drone_mocap, ids.animal_body, ids.animal_mocap, points=5,
                      ground=ground, vegetation=veg)
    group = np.zeros(6, np.uint8)
    group[group_name] = 1
    return np.concatenate([los._static_rays(start[i:i + 1], vec[i:i + 1], group) for i in range(len(start))])


def test_the_canopy_polyhedron_holds_its_ellipsoid_scaled_by_the_inradius():
    # The 8 x 4 polyhedron's faces nearest the centre are the 16 of the two bands by the equator. The one from
    # longitude 0 to 45 degrees, latitude 0 to 45, holds (1, 0, 0), (c45, s45, 0) and (c45, 0, s45): its unit
    # normal is (c, s, s) / sqrt(1 + s^2) with c, s = cos, sin 22.5 degrees (n.(1, 0, 0) = n.(c45, 0, s45) gives
    # n_z = n_x (1 - c45) / s45 = n_x tan 22.5), so the plane lies c / sqrt(1 + s^2) = 0.8629 from the centre.
    c, s = np.cos(np.pi / 8), np.sin(np.pi / 8)
    assert INNER == pytest.approx(c / np.sqrt(1.0 + s * s), rel=1e-12)


def test_hand_placed_segments_get_the_hand_worked_verdicts_and_mujoco_agrees():
    veg = _one_tree()
    start = np.array([
        [10.0, 0.3, 8.4],  # near the canopy's centre, from outside: blocked (not through it: a ray through a
        #                   vertex of the mesh, as along y = 0, z = 8, can slip between MuJoCo's triangles)
        [10.0, 4.0, 8.0],  # 4 m beside the axis, past a 3 m canopy and a 0.3 m trunk: clear
        [10.0, 2.85, 8.0],  # 0.95 of the radius from the axis: between the polyhedron's inner ball and its
        #                     ellipsoid, left to MuJoCo
        [5.0, 0.0, 2.0],  # under the canopy, through the trunk: left to MuJoCo (trunks are never proved blocked)
        [0.5, 0.0, 8.0],  # both ends inside the canopy: no surface is crossed, left to MuJoCo
        [10.0, 0.0, 10.5],  # above the crown's top (10 m): clear
        [0.1, 0.2, 8.3],  # from near the centre out through the side: blocked (its far end is outside)
    ])
    vec = np.array([[-20.0, 0.0, 0.0]] * 4 + [[1.0, 0.0, 0.0], [-20.0, 0.0, 0.0], [20.0, 0.0, 0.0]])
    proofs = prove_plant_segments(veg, start, vec)
    assert proofs.tolist() == [-1, 1, 0, 0, 0, 1, -1]
    clear = _mujoco_clear(veg, start, vec)
    assert clear[proofs != 0].tolist() == (proofs[proofs != 0] > 0).tolist()
    assert clear[3] == False and clear[4] == True  # noqa: E712  MuJoCo's own answers where nothing is proved
    # No plants: every segment is clear.
    assert prove_plant_segments(terrain.NO_VEGETATION, start, vec).tolist() == [1] * len(start)


def test_every_proof_in_a_forest_is_what_mujoco_casts():
    # A dense patch of trees and shrubs on flat ground, and segments like the visibility rays: from a point up to
    # 1 m above the ground to a camera 0-60 m up and up to 80 m away, plus some starting high or going down.
    cfg = dataclasses.replace(VegetationConfig(), tree_cover=0.6, shrub_cover=0.4, extent_m=60.0)
    veg = terrain.place_vegetation(cfg, terrain.FLAT, seed=4)
    rng = np.random.default_rng(1)
    m = 3000
    start = np.column_stack([rng.uniform(-50.0, 50.0, (m, 2)), rng.uniform(0.0, 1.0, m)])
    start[: m // 5, 2] = rng.uniform(0.0, 15.0, m // 5)  # some start among the canopies
    ang = rng.uniform(0.0, 2.0 * np.pi, m)
    run = rng.uniform(0.0, 80.0, m)
    vec = np.column_stack([run * np.cos(ang), run * np.sin(ang), rng.uniform(0.0, 60.0, m)])
    vec[: m // 10, 2] *= -0.2  # some go down
    proofs = prove_plant_segments(veg, start, vec)
    assert np.mean(proofs == 1) > 0.5 and np.mean(proofs == -1) > 0.1 and np.mean(proofs == 0) < 0.2
    clear = _mujoco_clear(veg, start, vec)
    proved = proofs != 0
    np.testing.assert_array_equal(clear[proved], proofs[proved] > 0)


def test_every_terrain_proof_over_hills_is_what_mujoco_casts():
    # Steep hills (35 m on a 150 m wavelength, 10 m grid) and segments from -0.5 to 3 m above the ground to a camera
    # 0-60 m above the ground up to 150 m away: most are proved in the first stage, shallow ones in the second or not
    # at all. (Cameras are never below the ground: a segment with both ends below it crosses no surface, and MuJoCo
    # calls it clear where the proof calls it blocked.)
    ground = terrain.ground_of(TerrainConfig(enabled=True, amplitude_m=35.0, wavelength_m=150.0, size_m=300.0,
                                             edge_m=60.0, seed=2))
    rng = np.random.default_rng(2)
    m = 3000
    xy = rng.uniform(-250.0, 250.0, (m, 2))
    start = np.column_stack([xy, ground.height(xy) + rng.uniform(-0.5, 3.0, m)])
    ang = rng.uniform(0.0, 2.0 * np.pi, m)
    run = rng.uniform(0.0, 150.0, m)
    end = xy + run[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    vec = np.column_stack([end, ground.height(end) + rng.uniform(0.0, 60.0, m)]) - start
    proofs = prove_terrain_segments(ground, start, vec)
    assert np.mean(proofs == 1) > 0.5 and np.mean(proofs == -1) > 0.1 and np.mean(proofs == 0) < 0.1
    clear = _mujoco_clear(terrain.NO_VEGETATION, start, vec, ground, names.GROUP_GROUND)
    clear &= terrain.above_ground(start, start + vec)  # the flat plane outside the square (z = 0)
    proved = proofs != 0
    np.testing.assert_array_equal(clear[proved], proofs[proved] > 0)


def test_the_kernels_compile_where_no_cache_folder_can_be_written(monkeypatch):
    # numba refuses cache=True when none of its cache locators can write (a read-only install): the kernel is then
    # compiled without a cache, and gives the same answers.
    from numba.core import caching

    from wildsim.sensing import ray_proofs

    monkeypatch.setattr(caching.CacheImpl, "_locator_classes", [])
    fn = ray_proofs._kernel(ray_proofs._ellipsoid.py_func)
    assert fn._cache.__class__.__name__ == "NullCache"
    args = (10.0, 0.3, 8.4, -20.0, 0.0, 0.0, 0.0, 0.0, 8.0, 3.0, 3.0, 2.0, INNER, 1e-3)
    assert fn(*args) == ray_proofs._ellipsoid(*args) == -1
