"""Terrain, vegetation and partial visibility (wildsim.world.terrain, wildsim.sensing.line_of_sight; docs/terrain.md).

Real MuJoCo scenes, hand-placed geometry and hand-worked expected values.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from wildsim.config import LANDSCAPES, ConfigError, resolve
from wildsim.core import names
from wildsim.sensing import ray_proofs
from wildsim.sensing.line_of_sight import LineOfSight, body_points
from wildsim.sim.simulator import Simulator
from wildsim.task.episode import TERMINATION_REASONS
from wildsim.world import terrain
from wildsim.world.scene import Occluder, compile_scene, drone_radius

# A small world: hills on a 200 m square, a few trees; fast to build.
SMALL = {"terrain.enabled": True, "terrain.size_m": 200.0, "terrain.edge_m": 40.0, "terrain.grid_m": 10.0,
         "terrain.amplitude_m": 15.0, "terrain.wavelength_m": 120.0, "vegetation.tree_cover": 0.5,
         "vegetation.shrub_cover": 0.3, "vegetation.extent_m": 150.0, "visibility.points": 5}


def _los(model, ids, points: int) -> LineOfSight:
    return LineOfSight(model, 1, ids.drone_body, ids.drone_mocap, ids.animal_body, ids.animal_mocap, points=points)


def _fraction(model, ids, cam: np.ndarray, animal: np.ndarray, points: int = 5) -> float:
    """Visible fraction of one animal at ``animal`` (body origin, on the ground) from a camera at ``cam``."""
    h = float(model.site_pos[ids.animal_silhouette_site[0]][2])
    r = float(model.site_size[ids.animal_silhouette_site[0]][0])
    cam, apos = np.asarray(cam, float)[None, None], np.asarray(animal, float)[None, None]
    pts = body_points(cam, apos + [0.0, 0.0, h], r, points)
    return float(_los(model, ids, points).reaching(np.arange(1), cam, pts, np.ones((1, 1, 1), bool), apos).mean())


def test_ground_height_equals_mujoco_heightfield():
    # mj_ray straight down onto the compiled hfield at random points finds the height Heightfield.height gives
    # (MuJoCo stores the normalised data as float32: agreement to ~1e-6 m).
    cfg = resolve("paper-single", **SMALL)
    ground = terrain.ground_of(cfg.terrain)
    model, _ = compile_scene([90.0], ["mammal"], ground=ground)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    xy = np.random.default_rng(0).uniform(-199.0, 199.0, (500, 2))
    geom = np.zeros(1, np.int32)
    group = np.zeros(6, np.uint8)
    group[names.GROUP_GROUND] = 1  # the terrain's group (with the flat floor, which rays from above reach last)
    terrain_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, names.TERRAIN_GEOM)
    found = []
    for x, y in xy:
        d = mujoco.mj_ray(model, data, np.array([x, y, 100.0]), np.array([0.0, 0.0, -1.0]), group, 1, -1, geom)
        assert geom[0] == terrain_geom
        found.append(100.0 - d)
    np.testing.assert_allclose(found, ground.height(xy), atol=1e-4)
    assert ground.max_height > 5.0  # not trivially flat
    # Outside the square the ground is the flat plane; inside the window's edge it meets it continuously.
    assert ground.height(np.array([[500.0, 0.0], [-200.0, 30.0]])).tolist() == [0.0, 0.0]


def test_ridge_hides_an_animal():
    # A hand-built heightfield: a ridge 20 m high along x = 0 (grid column at x = 0; 10 m cells, so it falls
    # linearly to 0 at x = +-10). Drone at (-50, 0, z), animal centre at (50, 0, 0.36): the ray crosses x = 0 at
    # height (z + 0.36) / 2: z = 10 -> 5.2 m, below the ridge: hidden; z = 60 -> 30.2 m, above: seen.
    n, size = 21, 100.0
    h = np.zeros((n, n))
    h[:, 10] = 20.0  # column 10 is x = -100 + 10 * 10 = 0
    ground = terrain.Heightfield(h, size)
    assert ground.height(np.array([[0.0, 3.0], [5.0, 0.0], [10.0, 0.0]])).tolist() == [20.0, 10.0, 0.0]
    model, ids = compile_scene([90.0], ["mammal"], ground=ground)
    assert _fraction(model, ids, [-50.0, 0.0, 10.0], [50.0, 0.0, 0.0]) == 0.0
    assert _fraction(model, ids, [-50.0, 0.0, 60.0], [50.0, 0.0, 0.0]) == 1.0


def _bump() -> terrain.Heightfield:
    """41 x 41 samples 10 m apart on the square |x|, |y| <= 200 m, all 0 but the centre (x = y = 0) at 5 m."""
    h = np.zeros((41, 41))
    h[20, 20] = 5.0
    return terrain.Heightfield(h, 200.0)


def test_terrain_slopes_by_hand():
    # The bump's steepest triangles: in the cell with lower-left corner (19, 20) (row, column), the triangle (19, 20),
    # (20, 20), (20, 21) (split along (19, 20)-(20, 21)) rises 5 m over 10 m in y and falls 5 m over 10 m in x:
    # gradient (-0.5, 0.5), slope 0.5 sqrt 2. Cells touching no raised corner are flat.
    g = _bump()
    assert g.max_slope == pytest.approx(0.5 * np.sqrt(2.0), rel=1e-12)
    far = np.array([[150.0, 150.0]])  # cell (35, 35), 15 cells from the bump's cells (19 and 20)
    # run 5 m: the nearest window (2 cells) holds no raised corner; 195 m: the 32-cell window holds the bump;
    # 400 m: more than any window, so the steepest anywhere.
    assert g.slope_within(far, np.array([5.0])).tolist() == [0.0]
    assert g.slope_within(far, np.array([195.0]))[0] == pytest.approx(0.5 * np.sqrt(2.0))
    assert g.slope_within(far, np.array([400.0]))[0] == g.max_slope
    assert g.slope_within(np.array([[0.0, 0.0]]), np.array([1.0]))[0] == pytest.approx(0.5 * np.sqrt(2.0))
    assert terrain.FLAT.max_slope == 0.0
    # A rim above the flat plane outside the square is a cliff: no slope bounds it.
    h = np.zeros((5, 5))
    h[0, 2] = 1.0
    assert terrain.Heightfield(h, 20.0).max_slope == np.inf


def test_rays_proved_above_or_through_the_terrain_need_not_be_cast_against_it():
    # From (150, 150, 0.5), 0.5 m above the flat ground there, towards the bump: a ray climbing 1 m per metre of run
    # over 100 m passes cells within 11 of the start's, inside the 16-cell window that holds the bump's slope
    # 0.71: proved above at once. From 5 m up, climbing 0.5 per metre it is not, but the second stage samples it
    # every 10 m of run: gaps 5, 10, 15, ...; on the first interval the gap falls at most 0.71 - 0.5 = 0.21 per
    # metre from 5 and rises at most 1.21 per metre to 10, so it stays above 5 - 0.21 x 5 = 3.96 m: proved above.
    # From 0.5 mm above the ground: unproved (closer than the 1 mm margin). Each proof agrees with MuJoCo casting
    # the ray against the terrain.
    g = _bump()
    model, ids = compile_scene([90.0], ["mammal"], ground=g)
    los = LineOfSight(model, 1, ids.drone_body, ids.drone_mocap, ids.animal_body, ids.animal_mocap, points=5,
                      ground=g)
    start = np.array([[150.0, 150.0, 0.5], [150.0, 150.0, 5.0], [150.0, 150.0, 0.0005]])
    vec = np.array([[-100.0, 0.0, 100.0], [-100.0, 0.0, 50.0], [-100.0, 0.0, 100.0]])
    assert ray_proofs.prove_terrain_segments(g, start, vec).tolist() == [1, 1, 0]
    assert los.terrain_proof(start[:1] + vec[:1], -vec[:1]).tolist() == [1]  # reversed: the same segment
    assert los._static_rays(start[:2], vec[:2], los.geomgroup).tolist() == [True, True]
    # Along y = 0 over the bump (5 m at x = 0, falling to 0 at x = +-10), from (-15, 0, 0.5) rising 0.1 per metre:
    # at x = 0 the ray is 2 m up, under the top: the sample there is 3 m below the ground, proved through it.
    # Rising 0.35 per metre it passes x = 0 at 5.75 m, over the top: the samples 10 m apart (x = -15, -5, 5, 15;
    # gaps 0.5, 1.5, 5.5, 11) sit above the ground, but with the slope bound 0.71 the first interval's gap could
    # dip to 0.5 - 0.36 x 6.77 < 0 between them: unproved at that spacing; a quarter cell apart, proved above.
    # Rising 1 per metre (faster than any slope): proved above. MuJoCo agrees where it is cast.
    over = np.array([[-15.0, 0.0, 0.5]] * 3), np.array([[30.0, 0.0, 3.0], [30.0, 0.0, 10.5], [30.0, 0.0, 30.0]])
    assert ray_proofs.prove_terrain_segments(g, *over, spacing=10.0).tolist() == [-1, 0, 1]
    assert ray_proofs.prove_terrain_segments(g, *over).tolist() == [-1, 1, 1]
    assert los._static_rays(*over, los.geomgroup).tolist() == [False, True, True]
    # A cliff at the square's rim: no slope bounds it, only the first stage's gap test (here: unproved).
    h = np.zeros((5, 5))
    h[0, 2] = 1.0
    assert ray_proofs.prove_terrain_segments(terrain.Heightfield(h, 20.0), start[:1] / 10, vec[:1] / 10).tolist() == [0]


def test_proving_rays_above_the_terrain_and_past_the_plants_changes_no_answer():
    # The same envs, actions and seeds with and without the proofs: identical observations and visible fractions
    # at every step, while most rays were proved (so the proofs were exercised).
    cfg = resolve("paper-single", **SMALL)
    sims = [Simulator(cfg, n_envs=16, seed=3) for _ in range(2)]
    sims[1].los.certify = False
    before = [dict(sim.los.ray_counts) for sim in sims]  # the rays of the simulators' first reset
    plants, ground = [], []  # each call's plant proofs, and its terrain proofs of the rays no plant blocks
    los = sims[0].los
    plant_proof, terrain_proof = los.plant_proof, los.terrain_proof
    los.plant_proof = lambda s, v: plants.append(plant_proof(s, v)) or plants[-1]
    los.terrain_proof = lambda s, v: ground.append(terrain_proof(s, v)) or ground[-1]
    _same_in_lockstep(sims, seed=3, steps=150, rng=np.random.default_rng(0))
    assert len(plants) == len(ground)
    plant = np.concatenate(plants)
    terr = np.concatenate([_spread(g, p) for g, p in zip(ground, plants, strict=True)])
    assert plant.size > 1000 and np.mean(plant == 1) > 0.5 and np.mean(plant == -1) > 0.05
    assert np.mean(terr == 1) > 0.5
    # The counts the benchmark reports: what was not cast, cast without the terrain and with it (SMALL has no other
    # occluder: a ray proved clear of the plants and the terrain is not cast).
    counts = [{k: v - b[k] for k, v in sim.los.ray_counts.items()} for sim, b in zip(sims, before, strict=True)]
    with_terrain = int(np.sum((terr == 0) & (plant >= 0)))
    without = int(np.sum((terr == 1) & (plant == 0)))
    assert counts[0] == {"proved": plant.size - with_terrain - without, "cast_without_terrain": without,
                         "cast_with_terrain": with_terrain}
    assert counts[1] == {"proved": 0, "cast_without_terrain": 0, "cast_with_terrain": plant.size}


def test_proving_the_static_part_of_fleet_rays_changes_no_answer():
    # Two drones (paper-multi): each ray is cast against the drones and animals, and its static part (up to its
    # target's surface) proved or cast in the shared scene. The same observations and visible fractions as one
    # cast against everything, at every step, with most static parts proved.
    cfg = resolve("paper-multi", **SMALL)
    sims = [Simulator(cfg, n_envs=8, seed=5) for _ in range(2)]
    sims[1].los.certify = False
    before = dict(sims[1].los.ray_counts)  # the construction's reset, with the proofs
    assert not sims[0].los.static and sims[0].n_drones == 2
    _same_in_lockstep(sims, seed=5, steps=100, rng=np.random.default_rng(1))
    counts = sims[0].los.ray_counts
    assert counts["proved"] > 1000 and counts["proved"] > 5 * counts["cast_without_terrain"]
    assert sims[1].los.ray_counts == before  # proofs off: one cast against everything, no static parts


def _same_in_lockstep(sims: list[Simulator], seed: int, steps: int, rng: np.random.Generator) -> None:
    """Reset two simulators with ``seed`` and step them with the same random actions: identical observations and
    visible fractions at every step."""
    for obs in (sim.reset(seed=seed) for sim in sims):
        np.testing.assert_array_equal(obs, sims[0].obs)
    for _ in range(steps):
        act = rng.uniform(-1.0, 1.0, (sims[0].n_envs, sims[0].n_drones, 5))
        out = [sim.step(act) for sim in sims]
        np.testing.assert_array_equal(out[0][0], out[1][0])
        np.testing.assert_array_equal(out[0][4]["visible_fraction"], out[1][4]["visible_fraction"])


def _spread(terrain_proofs: np.ndarray, plant_proofs: np.ndarray) -> np.ndarray:
    """One call's terrain proofs (of the rays no plant blocks) spread over all its rays (-1 where a plant blocks)."""
    out = np.full(plant_proofs.shape, -1, np.int8)
    out[plant_proofs >= 0] = terrain_proofs
    return out


def _one_tree(centre=(0.0, 0.0, 8.0), radii=(3.0, 3.0, 2.0)) -> terrain.Vegetation:
    veg = terrain.Vegetation(np.array([centre]), np.array([radii]), 1, np.array([[centre[0], centre[1], -0.5]]),
                             np.array([centre[2]]), np.array([0.3]), ground_z=np.zeros(1))
    return terrain._bucketed(veg)


def test_a_canopy_blocks_a_ray():
    # One tree at the origin: canopy ellipsoid centred 8 m up (radii 3, 3, 2), trunk radius 0.3 from below the
    # ground to the canopy centre. A camera at (-40, 0, 8) looking at an animal at (40, 0, 0): its centre ray runs
    # from z = 8 to 0.36, crossing x = 0 at z = 4.18, through the trunk; from (-40, 0, 15.64) the ray crosses
    # x = 0 at z = 8: through the canopy; from (-40, 10, 8) to (40, 10, 0) it passes 10 m beside the tree.
    model, ids = compile_scene([90.0], ["mammal"], vegetation=_one_tree())
    assert _fraction(model, ids, [-40.0, 0.0, 8.0], [40.0, 0.0, 0.0], points=1) == 0.0  # trunk
    assert _fraction(model, ids, [-40.0, 0.0, 15.64], [40.0, 0.0, 0.0], points=1) == 0.0  # canopy
    assert _fraction(model, ids, [-40.0, 10.0, 8.0], [40.0, 10.0, 0.0], points=1) == 1.0  # beside
    assert _fraction(model, ids, [-40.0, 0.0, 40.0], [40.0, 0.0, 0.0], points=1) == 1.0  # over the crown:
    # crosses x = 0 at z = 20.18, above its top at 10


def test_an_animal_under_a_canopy_is_hidden_from_above_and_seen_from_the_side():
    # The animal stands under the canopy (at the trunk's side, 1.5 m from it): from straight above its rays pass
    # through the canopy; from 60 m away at 2 m height (under the canopy's bottom at 6 m) they reach it.
    model, ids = compile_scene([90.0], ["mammal"], vegetation=_one_tree())
    assert _fraction(model, ids, [1.5, 0.0, 60.0], [1.5, 0.0, 0.0]) == 0.0
    assert _fraction(model, ids, [61.5, 0.0, 2.0], [1.5, 0.0, 0.0]) == 1.0


def test_visible_fraction_of_a_half_hidden_animal():
    # Camera at (-50, 0, 0.36) looks along +x at the mammal's centre (0, 0, 0.36): body_points gives the centre and
    # the ring (radius r = 0.16, the silhouette site) at 0, 90, 180, 270 deg from the left (+y) turning up:
    # (0, r, .36), (0, 0, .36 + r), (0, -r, .36), (0, 0, .36 - r). A box at x = -10 (ray points there: 0.8 of the
    # way) over y >= 0.01 hides the left point only: 4 of 5 visible. Over y >= -0.01 it also hides the centre, top
    # and bottom: 1 of 5. A box over z >= 0.37 at x = -10 hides the top point (z = .36 + 0.8 r = .488) only: 4/5.
    cam, animal = [-50.0, 0.0, 0.36], [0.0, 0.0, 0.0]
    for box, expected in (((-10.0, 1.005, 0.0), (0.5, 0.995, 5.0)), 4 / 5), \
                         (((-10.0, 0.995, 0.0), (0.5, 1.005, 5.0)), 1 / 5), \
                         (((-10.0, 0.0, 5.37), (0.5, 5.0, 5.0)), 4 / 5):
        pos, size = box
        model, ids = compile_scene([90.0], ["mammal"], [Occluder("box", pos, size)])
        assert _fraction(model, ids, cam, animal) == pytest.approx(expected, abs=1e-12), box
    assert _fraction(compile_scene([90.0], ["mammal"])[0], compile_scene([90.0], ["mammal"])[1], cam, animal) == 1.0


def test_body_points_face_the_drone():
    # From straight above (camera at (0, 0, 10), centre (0, 0, 0)): left is +y, up is view x left = (0,0,-10) x
    # (0, 1, 0) / 10 = (1, 0, 0): the ring lies in the horizontal plane, radius 0.5.
    pts = body_points(np.array([[[0.0, 0.0, 10.0]]]), np.zeros((1, 1, 3)), 0.5, 5)[0, 0, 0]
    np.testing.assert_allclose(pts, [[0, 0, 0], [0, 0.5, 0], [0.5, 0, 0], [0, -0.5, 0], [-0.5, 0, 0]], atol=1e-12)
    # Every ring point is at the radius and perpendicular to the line of sight.
    cam = np.array([[[30.0, -40.0, 25.0]]])
    c = np.array([[[3.0, 4.0, 0.36]]])
    ring = body_points(cam, c, 0.2, 7)[0, 0, 0, 1:] - c[0, 0]
    np.testing.assert_allclose(np.linalg.norm(ring, axis=1), 0.2)
    np.testing.assert_allclose(ring @ (c[0, 0] - cam[0, 0]), 0.0, atol=1e-12)


def test_vegetation_inside_uses_the_analytic_shapes():
    veg = _one_tree()
    pts = np.array([[0.0, 0.0, 8.0], [2.9, 0.0, 8.0], [3.1, 0.0, 8.0], [0.0, 0.0, 2.0], [0.4, 0.0, 2.0],
                    [0.0, 0.0, 10.2], [50.0, 50.0, 8.0]])
    assert veg.inside(pts).tolist() == [True, True, False, True, False, False, False]
    # Grown by a margin (a drone's radius): 3.1 m beside and 2.2 m above the canopy centre are within 3.3, 2.3.
    assert veg.inside(pts, 0.3).tolist() == [True, True, True, True, True, True, False]


def test_same_seed_same_world_and_another_seed_another():
    a = resolve("paper-single", **SMALL)
    b = resolve("paper-single", **SMALL, **{"terrain.seed": 1})
    ga, gb = terrain.heights_of(a.terrain)[0], terrain.heights_of(b.terrain)[0]
    np.testing.assert_array_equal(ga, terrain.heights_of(a.terrain)[0])
    assert not np.array_equal(ga, gb)
    va = terrain.place_vegetation(a.vegetation, terrain.Heightfield(*terrain.heights_of(a.terrain)), 0)
    va2 = terrain.place_vegetation(a.vegetation, terrain.Heightfield(*terrain.heights_of(a.terrain)), 0)
    vb = terrain.place_vegetation(b.vegetation, terrain.Heightfield(*terrain.heights_of(b.terrain)), 1)
    np.testing.assert_array_equal(va.centre, va2.centre)
    assert va.n > 10 and va.n_trees > 5
    assert va.centre.shape != vb.centre.shape or not np.array_equal(va.centre, vb.centre)
    # Trees stand on the ground: trunks start 0.5 m below it, canopies' bottoms trunk_height (+-jitter) above.
    z = terrain.ground_of(a.terrain).height(va.trunk_base[:, :2])
    np.testing.assert_allclose(va.trunk_base[:, 2], z - 0.5)


def _sim(extra=None, **kw) -> Simulator:
    return Simulator(resolve("paper-single", **SMALL, **(extra or {})), **kw)


def test_animals_stay_on_the_surface_and_drones_above_it():
    sim = _sim({"world.animal_spawn_radius": 100.0}, n_envs=8, seed=3)
    rng = np.random.default_rng(0)
    for _ in range(150):
        np.testing.assert_array_equal(sim.animals.pos[..., 2], sim.ground.height(sim.animals.pos[..., :2]))
        above = sim.drones.pos[..., 2] - sim.ground.height(sim.drones.pos[..., :2])
        assert (above >= 0.0).all()
        sim.step(rng.uniform(-1.0, 1.0, (8, 1, 5)))
    assert np.ptp(sim.animals.pos[..., 2]) > 0.0  # they did walk on hills


def _teleport(sim: Simulator, pos: np.ndarray) -> None:
    sim.drones.pos[0, 0] = pos
    sim.flight.reset(np.array([0]), sim.drones.pos[:1], sim.drones.yaw[:1])


HOVER = np.array([[[1.0, 0.0, 0.0, -1.0, 0.0]]])  # speed a_v = -1: v_min = 0, no motion; no yaw command


@pytest.mark.parametrize("fidelity", ["kinematic", "dynamic"])
def test_a_drone_hitting_the_ground_or_a_tree_ends_its_episode(fidelity):
    sim = _sim({"fidelity": fidelity}, n_envs=1, seed=0, autoreset=False)
    assert sim.drone_radius == pytest.approx(drone_radius(sim.model, sim.ids)) and sim.drone_radius > 0.1
    xy = sim.drones.pos[0, 0, :2].copy()
    ground = float(sim.ground.height(xy))
    _teleport(sim, np.array([xy[0], xy[1], ground + 0.05]))  # 5 cm above the ground: within the drone's radius
    _, _, terminated, truncated, info = sim.step(HOVER)
    assert terminated[0] and not truncated[0]
    assert TERMINATION_REASONS[int(info["episode"]["reason"][0])] == "collision"
    assert info["collided"][0, 0]
    # Inside a canopy, high above the ground.
    sim.reset(seed=0)
    veg = sim.vegetation
    _teleport(sim, veg.centre[0].copy())
    _, _, terminated, _, info = sim.step(HOVER)
    assert terminated[0] and TERMINATION_REASONS[int(info["episode"]["reason"][0])] == "collision"
    # In the open, 30 m up: flies on.
    sim.reset(seed=0)
    free = np.array([180.0, 180.0])  # outside the vegetation's 150 m square
    _teleport(sim, np.array([free[0], free[1], float(sim.ground.height(free)) + 30.0]))
    _, _, terminated, _, info = sim.step(HOVER)
    assert not info["collided"].any()


def test_spawns_are_clear_of_ground_and_vegetation():
    sim = _sim(n_envs=64, seed=1)
    for _ in range(3):
        pos = sim.drones.pos
        assert (pos[..., 2] - sim.ground.height(pos[..., :2]) >= sim.drone_radius).all()
        assert not sim.vegetation.inside(pos, sim.drone_radius).any()
        sim.reset()


def test_visible_fraction_in_observation_info_and_episode_records():
    sim = _sim(n_envs=16, seed=2)
    lay = sim.layout
    rng = np.random.default_rng(1)
    seen_partial = False
    records = []
    for _ in range(200):
        obs, _, _, _, info = sim.step(rng.uniform(-1.0, 1.0, (16, 1, 5)))
        frac = info["visible_fraction"]
        assert ((frac >= 0.0) & (frac <= 1.0)).all()
        np.testing.assert_allclose(np.round(frac * 5), frac * 5, atol=1e-12)  # k / 5
        assert (info["visible"] == (frac > 0.0)).all()
        live = ~np.isin(np.arange(16), info.get("episode_ids", []))
        np.testing.assert_allclose(obs[live, :, lay.index("visible", animal=0)], frac[live, :, 0], rtol=1e-6)
        seen_partial |= bool(((frac > 0.0) & (frac < 1.0)).any())
        if "episode" in info:
            records += list(info["episode"]["visible_fraction"])
    assert seen_partial and records
    assert all(0.0 <= r <= 1.0 for r in records)


def test_fraction_score_scales_the_distance_reward():
    # Same episode seeds and actions; visibility.score = fraction multiplies (1 - d / R) by the visible fraction
    # in the distance metric: never above the 0/1 score's, equal where every ray reaches.
    a, b = _sim(n_envs=8, seed=4), _sim({"visibility.score": "fraction"}, n_envs=8, seed=4)
    rng = np.random.default_rng(2)
    for _ in range(40):
        act = rng.uniform(-1.0, 1.0, (8, 1, 5))
        _, _, _, _, ia = a.step(act)
        _, _, _, _, ib = b.step(act)
        f = ia["visible_fraction"][:, 0, 0]
        np.testing.assert_allclose(ib["distance_reward"], f * ia["distance_reward"], atol=1e-12)
        assert (ib["distance_reward"] <= ia["distance_reward"] + 1e-12).all()


def test_flat_world_is_unchanged():
    # Reward sums and observation sums of 300 (dynamic: 60) random steps of 4 envs, terrain off, noted from the commit
    # before the terrain (2383105): the paper's code paths give what they gave then. Recorded floats are exact only on
    # the CPU that recorded them (numpy and torch pick SIMD kernels per CPU, which round the last bit differently), so
    # they are compared within tolerances: rel 1e-12 for the float64 reward sums (300 terms of order 1: a few ulps
    # each), rel 1e-6 for the sums over the float32 observations (24,000 values, one float32 ulp is 6e-8 of a value).
    # A change of the model moves either by far more (1e-3 and up). Noted on an AVX2 CPU (AMD EPYC), where the commit
    # before the terrain and this one agree bit for bit; the reward sums were first noted on an AVX-512 CPU and differ
    # from these in the last bit.
    expected = {
        ("paper-single", "kinematic"): (
            [164.2057786923205, 181.0949005994948, 105.40718298315615, 146.40160675706642],
            [2920.2439887221262, 2846.133038707223, 2913.095423232575, 2935.0987635567435],
            [15716.476756525983, 16646.330081170192, 16556.00920870932, 14674.251356188732]),
        ("paper-multi", "kinematic"): (
            [20.446744248360492, 79.08816182871176, 83.0417602364397, 90.47708949642107],
            [7012.684406241664, 7434.712344919826, 7294.318534692939, 7158.895426182894],
            [102365.13418306824, 119841.27867305037, 117278.03903504752, 101348.56915802864]),
        ("paper-single", "dynamic"): (
            [20.43076909988412, 42.13287035233846, 19.753155891253314, 39.90682140747517],
            [584.0788836076099, 556.3545850409428, 569.5374842425808, 609.85331156537],
            [2091.589687671425, 3874.998206698685, 4094.8777244230732, 2948.462328802896]),
    }
    for (preset, fidelity), (rewards, abs_sums, weighted_sums) in expected.items():
        sim = Simulator(resolve(preset, fidelity=fidelity), n_envs=4, seed=7)
        assert not sim.collides and not sim.partial
        rng = np.random.default_rng(3)
        total, s_abs, s_weighted = np.zeros(4), np.zeros(4), np.zeros(4)
        for _ in range(300 if fidelity == "kinematic" else 60):
            obs, rew, _, _, _ = sim.step(rng.uniform(-1.0, 1.0, (4, sim.n_drones, 5)))
            total += rew
            o = obs.reshape(4, -1).astype(np.float64)
            s_abs += np.abs(o).sum(1)
            s_weighted += (o * np.arange(1, o.shape[1] + 1)).sum(1)  # weighted: a permuted observation shows
        np.testing.assert_allclose(total, rewards, rtol=1e-12, atol=0, err_msg=f"{preset} {fidelity}")
        np.testing.assert_allclose(s_abs, abs_sums, rtol=1e-6, atol=0, err_msg=f"{preset} {fidelity}")
        np.testing.assert_allclose(s_weighted, weighted_sums, rtol=1e-6, atol=0, err_msg=f"{preset} {fidelity}")


def test_presets_and_landscapes():
    forest, savanna = resolve("forest"), resolve("savanna")
    assert forest.landscape == "forest" and forest.terrain.enabled and forest.vegetation.tree_cover > 0.3
    assert savanna.vegetation.tree_cover < forest.vegetation.tree_cover
    assert savanna.terrain.amplitude_m < forest.terrain.amplitude_m
    # On top of paper-single: everything else is the paper's.
    paper = resolve("paper-single")
    same = {f.name for f in dataclasses.fields(paper)} - {"terrain", "vegetation", "visibility", "landscape"}
    assert all(getattr(forest, k) == getattr(paper, k) for k in same)
    # paper-multi with a landscape: its fleet and reward, the landscape's world; it builds and steps.
    multi = resolve("paper-multi", landscape="forest", **{"vegetation.extent_m": 200.0, "terrain.size_m": 400.0,
                                                         "terrain.edge_m": 100.0})
    assert multi.n_drones == 2 and multi.reward == resolve("paper-multi").reward
    assert multi.terrain.amplitude_m == LANDSCAPES["forest"]["terrain.amplitude_m"]
    sim = Simulator(multi, n_envs=4, seed=0)
    for _ in range(5):
        sim.step(np.zeros((4, 2, 5)))
    assert sim.los.points == 5 and not sim.los.static  # two drones: per-env rays
    with pytest.raises(ConfigError, match="landscape: unknown landscape 'jungle'"):
        resolve("paper-single", landscape="jungle")


@pytest.mark.parametrize("key, value, field", [
    ("terrain.amplitude_m", -1.0, "terrain.amplitude_m"), ("terrain.grid_m", 0.0, "terrain.grid_m"),
    ("terrain.octaves", 0, "terrain.octaves"), ("vegetation.tree_cover", 1.5, "vegetation.tree_cover"),
    ("vegetation.canopy_radius_m", 0.0, "vegetation.canopy_radius_m"), ("visibility.points", 0, "visibility.points"),
    ("visibility.score", "area", "visibility.score"), ("visibility.min_fraction", 1.0, "visibility.min_fraction"),
])
def test_bad_values_name_their_field(key, value, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        resolve("paper-single", **{key: value})


def test_both_views_draw_the_terrain_and_trees_and_the_overlay_the_visible_fraction():
    # The same recorded state drawn from a scene with hills and trees and from the bare scene (raw MuJoCo images, no
    # overlay): both panels (chase view, drone camera) differ; the snapshot carries what the overlay prints.
    from wildsim.view.render import EpisodeRenderer, record_episode

    cfg = resolve("paper-single", **SMALL, **{"world.animal_spawn_radius": 60.0})
    sim, snaps = record_episode(cfg, lambda obs: np.zeros(obs.shape[:-1] + (5,)), seed=1, max_steps=3)
    snap = snaps[-1]
    assert snap["partial"] and snap["visible_fraction"].shape == (1, 1)
    np.testing.assert_allclose(snap["drone_ground"], sim.ground.height(snap["drone_pos"][:, :2]))
    bare, bare_ids = compile_scene([90.0], ["mammal"])
    try:
        with EpisodeRenderer(sim.model, sim.ids, 160, 90, overlay=False) as r:
            world = r.render(snap).astype(int)
        with EpisodeRenderer(bare, bare_ids, 160, 90, overlay=False) as r:
            flat = r.render(snap).astype(int)
    except RuntimeError as e:
        pytest.skip(f"offscreen GL unavailable: {e}")
    for panel in (slice(0, 160), slice(160, 320)):
        assert np.abs(world[:, panel] - flat[:, panel]).mean() > 2.0, panel
