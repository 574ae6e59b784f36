"""Visibility and observations.

An animal is visible to a drone when, in the drone camera's frame (``wildsim.core.geometry``), it lies in
front (c_x > 0), within half the vertical and horizontal fields of view and within range (the paper's
geometric rule), and a MuJoCo line-of-sight ray from the camera reaches it (``LineOfSight``): the
ray's first hit, ignoring the drone's own body, is the animal itself or lies beyond it, and the ray stays
above the ground (``wildsim.world.terrain``). With no occluders in the scene the two agree exactly.

Partial visibility (``cfg.visibility.points`` K > 1, or terrain and vegetation on): rays go to K points of the
animal (``body_points``: its centre and K - 1 points round its silhouette, facing the drone); the visible fraction
is the share that reach their point (``LineOfSight.reaching``), the observation's ``visible`` feature, and the
animal counts as visible when it exceeds ``visibility.min_fraction``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import mujoco.batch
import numpy as np

from wildsim.config import AUTO_THREADS_MIN_SIMS, mujoco_threads
from wildsim.core import names
from wildsim.world.terrain import FLAT, NO_VEGETATION, Ground, Vegetation, above_ground

MIN_SHARE = 64  # static rays: fewest per scene copy worth a thread of their own
PAD_RAY = (np.array([0.0, 0.0, 1e6]), np.array([0.0, 0.0, 1.0]))  # (start, vec) m: a ray that meets nothing


@dataclass(frozen=True)
class View:
    """Every drone-animal pair seen through the drone's camera; arrays (E, D, A, ...)."""

    cam: np.ndarray  # (E, D, A, 3) animal - camera in camera axes (x view, y left, z up), m
    dist: np.ndarray  # (E, D, A) m
    v_angle: np.ndarray  # (E, D, A) rad
    h_angle: np.ndarray  # (E, D, A) rad
    in_fov: np.ndarray  # (E, D, A) bool, the paper's geometric rule


def view(cam_pos: np.ndarray, axes: np.ndarray, animal_pos: np.ndarray, half_hfov: np.ndarray,
         half_vfov: np.ndarray, view_range: np.ndarray) -> View:
    """Animals in every drone camera.

    Args:
      cam_pos: (E, D, 3) m. axes: (E, D, 3, 3) camera axes as rows. animal_pos: (E, A, 3) m.
      half_hfov, half_vfov: (D,) rad, or already broadcast to (E, D, A). view_range: likewise, m.
    """
    if np.ndim(view_range) == 1:
        half_hfov, half_vfov, view_range = (x[None, :, None] for x in (half_hfov, half_vfov, view_range))
    rel = animal_pos[:, None, :, :] - cam_pos[:, :, None, :]  # (E, D, A, 3)
    cam = np.einsum("edij,edaj->edai", axes, rel)
    dist = np.sqrt(np.einsum("...i,...i->...", cam, cam))
    v = np.arctan2(cam[..., 2], cam[..., 0])
    h = np.arctan2(cam[..., 1], cam[..., 0])
    ok = (cam[..., 0] > 0.0) & (np.abs(v) <= half_vfov) & (np.abs(h) <= half_hfov) & (dist <= view_range)
    return View(cam, dist, v, h, ok)


def body_points(cam_pos: np.ndarray, centre: np.ndarray, radius: float, k: int) -> np.ndarray:
    """The K points each drone's visibility rays aim at on each animal: its centre, then ``k - 1`` points evenly
    round a circle of ``radius`` m about it in the plane facing the drone (perpendicular to the line of sight),
    starting from the horizontal left of the view and turning up.

    Args:
      cam_pos: (n, D, 3) m. centre: (n, A, 3) animal centres, m, world frame. radius: m. k: points per animal.

    Returns:
      (n, D, A, K, 3) world frame, m.
    """
    n, d, a = cam_pos.shape[0], cam_pos.shape[1], centre.shape[1]
    if k == 1:
        return np.broadcast_to(centre[:, None, :, None, :], (n, d, a, 1, 3))
    v = centre[:, None, :, :] - cam_pos[:, :, None, :]  # (n, D, A, 3) camera -> animal
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    h = np.hypot(vx, vy)
    vertical = h <= 1e-9  # looking straight down: left is +y
    hs = np.where(vertical, 1.0, h)
    lx, ly = np.where(vertical, 0.0, -vy / hs), np.where(vertical, 1.0, vx / hs)  # left: horizontal, unit
    ux, uy, uz = -vz * ly, vz * lx, vx * ly - vy * lx  # up = v x left (left has no z)
    un = np.sqrt(ux * ux + uy * uy + uz * uz)
    un = np.where(un > 1e-12, un, 1.0)
    ang = 2.0 * np.pi * np.arange(k - 1) / (k - 1)  # (K - 1,)
    cos, sin = radius * np.cos(ang), radius * np.sin(ang)
    out = np.empty((n, d, a, k, 3))
    out[..., 0, :] = centre[:, None, :, :]
    for axis, lft, upc in ((0, lx, ux / un), (1, ly, uy / un), (2, None, uz / un)):
        ring = sin * upc[..., None] if lft is None else cos * lft[..., None] + sin * upc[..., None]
        out[..., 1:, axis] = centre[:, None, :, axis, None] + ring
    return out


class LineOfSight:
    """Batched MuJoCo line-of-sight rays from drone cameras to animals.

    ``clear(ids, cam_pos, animal_pos, candidates)`` casts a ray from each drone camera of envs ``ids``
    to each animal (``mujoco.batch.Batch.ray``: geom groups ``names.LOS_GROUPS``, the drone's own body
    excluded) and returns which rays reach their animal: the first hit is that animal or lies beyond it.

    Groups that cannot block are left out of the rays: a lone animal is every ray's target (reaching
    it is the point) and a lone drone is every ray's excluded origin. When what is left is static (the
    world's occluders: terrain, boxes), every env sees the same geometry, so all rays go to one
    simulation in one call (``share_static=False`` turns that off); otherwise each env is its own
    simulation with its mocap poses written first.

    ``points`` K: rays per drone-animal pair of ``reaching`` (points of each animal's body, ``body_points``).

    A model with a terrain (the ``names.TERRAIN_GEOM`` heightfield, in ``names.GROUP_GROUND``) has it in the rays.
    ``ground``: that terrain (``wildsim.world.terrain.Heightfield``); ``vegetation``: the plants of the model's
    ``names.VEGETATION_MESH`` (``wildsim.world.terrain.Vegetation``). On the static path each ray is first put to the
    proofs of ``wildsim.sensing.ray_proofs`` (``plant_proof``, ``terrain_proof``): one proved through a plant or the
    ground is blocked and one proved clear of both is clear, neither cast; the rest are cast with only the groups they
    still need (the plants' group stays in while it holds other geoms, such as boxes). With several drones or
    animals each env's rays are cast against the drones and animals alone, and the static part of each ray that
    reaches its target (up to the target's surface) goes the same way in the shared scene. The same answers at a
    fraction of the cost: MuJoCo tests every heightfield cell in the rectangle a ray spans until it leaves the
    heightfield's box, and walks the vegetation mesh's bounding-volume tree along the ray's whole extension.
    Static rays are shared equally among one copy of the scene per MuJoCo thread. ``certify=False`` (or setting
    the attribute) turns the proofs off: every ray is cast with every group.
    """

    def __init__(self, model: mujoco.MjModel, n_envs: int, drone_body: np.ndarray, drone_mocap: np.ndarray,
                 animal_body: np.ndarray, animal_mocap: np.ndarray, n_threads: int | None = None,
                 share_static: bool = True, points: int = 1, ground: Ground = FLAT,
                 vegetation: Vegetation = NO_VEGETATION, certify: bool = True):
        d, a = len(drone_body), len(animal_body)
        self.points = k = points
        groups = [g for g in names.LOS_GROUPS
                  if not (g == names.GROUP_ANIMAL and a == 1) and not (g == names.GROUP_DRONE and d == 1)]
        self.ground = ground
        self.geomgroup = np.zeros(mujoco.mjNGROUP, np.uint8)
        self.geomgroup[groups] = 1
        has_terrain = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, names.TERRAIN_GEOM) >= 0
        self.certify = certify  # the proofs are on (off: every ray is cast with every group)
        self._terrain_provable = has_terrain and ground.enabled and np.isfinite(ground.max_slope)
        self.vegetation = vegetation
        plants = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, names.VEGETATION_MESH)
        self.has_terrain, self.has_plants = has_terrain, plants >= 0
        self._plants_provable = self.has_plants and vegetation.n > 0
        # The groups a static ray (or a ray's static part) is cast with, by whether it still needs the terrain and
        # the plants (proofs): None where nothing is left to hit. The plants leave their group only when no other
        # geom is in it.
        others = [g for g in range(model.ngeom) if model.geom_group[g] == names.GROUP_OCCLUDER and g != plants]
        self._groups = {}
        for terrain_left in (False, True):
            for plants_left in (False, True):
                mask = self.geomgroup.copy()
                mask[[names.GROUP_DRONE, names.GROUP_ANIMAL]] = 0
                mask[names.GROUP_GROUND] = has_terrain and terrain_left
                mask[names.GROUP_OCCLUDER] &= plants_left or bool(others) or plants < 0
                self._groups[terrain_left, plants_left] = mask if mask.any() else None
        self.geomgroup_moving = np.zeros(mujoco.mjNGROUP, np.uint8)  # the drones' and animals' groups of the rays
        self.geomgroup_moving[[g for g in groups if g in (names.GROUP_DRONE, names.GROUP_ANIMAL)]] = 1
        if has_terrain:
            self.geomgroup[names.GROUP_GROUND] = 1
        # Static rays of ``reaching`` so far: not cast (proved clear or blocked), cast without the terrain, with it.
        self.ray_counts = {"proved": 0, "cast_without_terrain": 0, "cast_with_terrain": 0}
        self.static = share_static and names.GROUP_ANIMAL not in groups and names.GROUP_DRONE not in groups
        self.n_envs = n_envs
        self.n_threads = 1 if n_threads is None else n_threads  # automatic (None): 1, the rays' batch is unmeasured
        # Static rays share one scene: one copy per thread, each casting an equal share (``_static_rays``).
        nsim = (self.n_threads or mujoco_threads(None, AUTO_THREADS_MIN_SIMS)) if self.static else n_envs
        self.batch = mujoco.batch.Batch(model, nsim=nsim, nthread=self.n_threads)
        self.mocap_pos = None if self.static else self.batch.bind("mocap_pos")  # (E, nmocap, 3), live
        self.drone_mocap = np.asarray(drone_mocap)
        self.animal_mocap = np.asarray(animal_mocap)
        self._geom_body = np.append(model.geom_bodyid, -2)  # index -1 (a miss) -> -2
        # ray (d, a, k) -> (d * A + a) * K + k
        self.exclude = np.repeat(np.asarray(drone_body), a * k).reshape(1, d * a * k)
        self.target_body = np.tile(np.repeat(np.asarray(animal_body), k), d).reshape(1, d * a * k)
        self._sims = np.arange(nsim, dtype=np.int32)
        # Static rays: flat buffers for every env's rays shared among the copies, with room for the padding (no
        # drone geoms in their groups, so none to exclude).
        size = n_envs * d * a * k + nsim
        self._static_buffers = (np.zeros(size), np.zeros(size, np.int32), np.full(size, -1, np.int32))
        if not self.static:  # one row per env
            size = (n_envs, d * a * k)
            self._exclude = np.ascontiguousarray(np.broadcast_to(self.exclude, size), dtype=np.int32)
            self._dist = np.zeros(size)
            self._geom = np.zeros(size, np.int32)

    def clear(self, ids: np.ndarray, cam_pos: np.ndarray, animal_pos: np.ndarray, candidates: np.ndarray
              ) -> np.ndarray:
        """Which candidate pairs have a clear line of sight (rays are cast for every pair of ``ids``).

        Args:
          ids: (n,) sorted env indices. cam_pos: (n, D, 3) m. animal_pos: (n, A, 3) m.
          candidates: (n, D, A) bool, pairs to test (others come back False).

        Returns:
          (n, D, A) bool.
        """
        if self.points != 1:
            raise ValueError(f"clear: this LineOfSight casts {self.points} rays per pair; use reaching")
        return self._cast(ids, cam_pos, animal_pos[:, None, :, :] - cam_pos[:, :, None, :], candidates, animal_pos)

    def reaching(self, ids: np.ndarray, cam_pos: np.ndarray, targets: np.ndarray, candidates: np.ndarray,
                 animal_pos: np.ndarray) -> np.ndarray:
        """Which of the K rays of every candidate pair reach their point (rays are cast for every pair of ``ids``).

        Args:
          ids: (n,) sorted env indices. cam_pos: (n, D, 3) m. targets: (n, D, A, K, 3) m (``body_points``).
          candidates: (n, D, A) bool, pairs to test (others come back False). animal_pos: (n, A, 3) m, the animal
          bodies' origins (where their geometry is, when other animals can block a ray).

        Returns:
          (n, D, A, K) bool; the visible fraction is its mean over K.
        """
        if not self.static:
            return self._cast(ids, cam_pos, targets - cam_pos[:, :, None, None, :], candidates[..., None],
                              animal_pos)
        # Static occluders only: cast just the candidates' rays, each from its point back to the camera (the same
        # segment; MuJoCo's heightfield test costs less from the low end), and read a hit before the camera as
        # blocked.
        n, d, a, k = targets.shape[:4]
        pairs = np.flatnonzero(candidates)  # (p,) candidate pairs, flat over (n, D, A)
        reach = np.zeros((n * d * a, k), bool)
        m = pairs.size * k
        if m:
            start = targets.reshape(n * d * a, k, 3)[pairs].reshape(m, 3)  # (m, 3) the candidates' points
            cam = cam_pos.reshape(n * d, 3)[pairs // a]  # (p, 3) their cameras
            vec = (cam[:, None, :] - start.reshape(-1, k, 3)).reshape(m, 3)
            clear = self._proved_static_rays(start, vec)
            clear &= above_ground(start, start + vec)
            reach[pairs] = clear.reshape(-1, k)
        return reach.reshape(n, d, a, k)

    def _proved_static_rays(self, start: np.ndarray, vec: np.ndarray) -> np.ndarray:
        """(m,) whether the segments ``start`` + [0, 1) ``vec`` (m, 3) m are clear of the static scene: the proofs
        first (``plant_proof``, ``terrain_proof``), then each ray left is cast with only the groups it still needs
        (none: proved clear)."""
        plants = self.plant_proof(start, vec)
        terrain = np.full(start.shape[0], -1, np.int8)  # not asked where a plant blocks the ray
        open_ = np.flatnonzero(plants >= 0)
        terrain[open_] = self.terrain_proof(start[open_], vec[open_])
        clear = (plants > 0) & (terrain > 0)
        cast = 0
        for (terrain_left, plants_left), group in self._groups.items():
            j = np.flatnonzero((terrain == (0 if terrain_left else 1)) & (plants == (0 if plants_left else 1)))
            if group is None or not j.size:
                continue
            self.ray_counts["cast_with_terrain" if terrain_left else "cast_without_terrain"] += j.size
            cast += j.size
            clear[j] = self._static_rays(start, vec, group) if j.size == clear.size else self._static_rays(
                start[j], vec[j], group)
        self.ray_counts["proved"] += clear.size - cast
        return clear

    def _static_rays(self, start: np.ndarray, vec: np.ndarray, group: np.ndarray) -> np.ndarray:
        """(m,) whether the segments ``start`` + [0, 1) ``vec`` (m, 3) m hit nothing of geom groups ``group``.

        With several copies of the scene (threads), each casts an equal share, the last padded with ``PAD_RAY``
        (far above everything: nearly free); fewer than ``MIN_SHARE`` rays per copy go to the first alone."""
        m, s = start.shape[0], self.batch.nsim
        s = max(1, min(s, m // MIN_SHARE))
        per = -(-m // s)  # rays per copy
        if per * s != m:
            start = np.concatenate([start, np.broadcast_to(PAD_RAY[0], (per * s - m, 3))])
            vec = np.concatenate([vec, np.broadcast_to(PAD_RAY[1], (per * s - m, 3))])
        dist, geom, exclude = (b[:s * per].reshape(s, per) for b in self._static_buffers)
        sims = None if s == self.batch.nsim else self._sims[:s]
        self.batch._check(sims, self.batch._b.ray(sims, np.ascontiguousarray(start).reshape(s, per, 3),
                                                  np.ascontiguousarray(vec).reshape(s, per, 3), group, True,
                                                  exclude, dist, geom, None))
        return ((geom < 0) | (dist >= 1.0 - 1e-9)).reshape(-1)[:m]

    def plant_proof(self, start: np.ndarray, vec: np.ndarray) -> np.ndarray:
        """(m,) int8 for the segments from ``start`` along ``vec`` (m, 3) m: 1 proved clear of the plants' mesh, -1
        proved through it, 0 neither (``ray_proofs``; all 1 without plants, all 0 with ``certify`` off)."""
        if not (self.certify and self._plants_provable):
            return np.full(start.shape[0], 0 if self.has_plants else 1, np.int8)
        from wildsim.sensing.ray_proofs import (
            prove_plant_segments,  # numba: imported only where there is something to prove
        )

        return prove_plant_segments(self.vegetation, start, vec)

    def terrain_proof(self, start: np.ndarray, vec: np.ndarray) -> np.ndarray:
        """(m,) int8 for the segments from ``start`` along ``vec`` (m, 3) m: 1 proved above the terrain, -1 proved
        through it, 0 neither (``wildsim.sensing.ray_proofs``; all 1 without a terrain, all 0 with ``certify`` off or a
        ground no slope bounds)."""
        if not (self.certify and self._terrain_provable):
            return np.full(start.shape[0], 0 if self.has_terrain else 1, np.int8)
        from wildsim.sensing.ray_proofs import prove_terrain_segments

        return prove_terrain_segments(self.ground, start, vec)

    def _cast_envs(self, ids: np.ndarray, cam_pos: np.ndarray, animal_pos: np.ndarray, pnt: np.ndarray,
                   vec: np.ndarray, group: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each env's rays ``pnt`` + t ``vec`` (n, R, 3) m in its own simulation (mocap poses written first), geom
        groups ``group``, the drones' own bodies excluded: (n, R) first-hit distances (units of |vec|) and geoms."""
        n = pnt.shape[0]
        # Batch.ray without its per-call argument conversion (mujoco 4.0.1); the same C call.
        if n == self.n_envs:  # every env (the step): whole-array writes
            self.mocap_pos[:, self.drone_mocap] = cam_pos
            self.mocap_pos[:, self.animal_mocap] = animal_pos
            dist, geom = self._dist, self._geom
            self.batch._check(None, self.batch._b.ray(None, pnt, vec, group, True, self._exclude, dist, geom, None))
        else:  # a few envs (resets)
            self.mocap_pos[ids[:, None], self.drone_mocap[None, :]] = cam_pos
            self.mocap_pos[ids[:, None], self.animal_mocap[None, :]] = animal_pos
            dist, geom = np.empty(pnt.shape[:2]), np.empty(pnt.shape[:2], np.int32)
            sims = np.ascontiguousarray(ids, dtype=np.int32)
            self.batch._check(sims, self.batch._b.ray(sims, pnt, vec, group, True, self._exclude[:n], dist, geom,
                                                      None))
        return dist, geom

    def _cast(self, ids: np.ndarray, cam_pos: np.ndarray, rel: np.ndarray, candidates: np.ndarray,
              animal_pos: np.ndarray) -> np.ndarray:
        """Rays from the cameras (n, D, 3) along ``rel`` (n, D, ..., 3) m; (n, D, ...) reach and ``candidates``."""
        n, d = cam_pos.shape[0], cam_pos.shape[1]
        a = int(np.prod(rel.shape[2:-1]))  # rays per drone
        vec = rel.reshape(n, d * a, 3)
        pnt = np.repeat(cam_pos, a, axis=1)  # (n, D * A * K, 3): ray (d, j) = d * A * K + j
        if self.static:  # every env's rays in the shared scene (no drone or animal geoms in them)
            reach = self._static_rays(pnt.reshape(-1, 3), vec.reshape(-1, 3), self.geomgroup).reshape(n, d * a)
            reach &= above_ground(pnt, pnt + vec)
            return reach.reshape(rel.shape[:-1]) & candidates
        # With the static geometry provable, the rays are cast against the drones and animals alone, and the static
        # part of each that reaches its target (up to the target's surface) is proved or cast in the shared scene:
        # the first hit of all is a moving geom's when it comes before every static one, so the same answers.
        split = self.certify and (self._terrain_provable or self._plants_provable)
        dist, geom = self._cast_envs(ids, cam_pos, animal_pos, pnt, vec,
                                     self.geomgroup_moving if split else self.geomgroup)
        # A miss (geom -1) reads the sentinel -2, which is no body; dist is in units of |vec| (1 = the animal).
        target = self._geom_body[geom] == self.target_body
        reach = (geom < 0) | (dist >= 1.0 - 1e-9) | target
        if split:
            j = np.flatnonzero(reach & np.broadcast_to(candidates, rel.shape[:-1]).reshape(n, d * a))
            seg = vec.reshape(-1, 3)[j] * np.where(target, np.minimum(dist, 1.0), 1.0).reshape(-1)[j, None]
            reach.reshape(-1)[j] = self._proved_static_rays(pnt.reshape(-1, 3)[j] + seg, -seg)  # from the far end
        reach &= above_ground(pnt, pnt + vec)  # the flat ground (not a geom the rays see) blocks rays below it
        return reach.reshape(rel.shape[:-1]) & candidates

