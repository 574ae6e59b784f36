"""Visibility and observations.

An animal is visible to a drone when, in the drone camera's frame (``wildsim.geometry``), it lies in
front (c_x > 0), within half the vertical and horizontal fields of view and within range (the paper's
geometric rule), and a MuJoCo line-of-sight ray from the camera reaches it (``LineOfSight``): the
ray's first hit, ignoring the drone's own body, is the animal itself or lies beyond it, and the ray stays
above the ground (``wildsim.terrain``). With no occluders in the scene the two agree exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import mujoco.batch
import numpy as np

from wildsim import names
from wildsim.terrain import above_ground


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
    """

    def __init__(self, model: mujoco.MjModel, n_envs: int, drone_body: np.ndarray, drone_mocap: np.ndarray,
                 animal_body: np.ndarray, animal_mocap: np.ndarray, n_threads: int | None = None,
                 share_static: bool = True):
        d, a = len(drone_body), len(animal_body)
        groups = [g for g in names.LOS_GROUPS
                  if not (g == names.GROUP_ANIMAL and a == 1) and not (g == names.GROUP_DRONE and d == 1)]
        self.geomgroup = np.zeros(mujoco.mjNGROUP, np.uint8)
        self.geomgroup[groups] = 1
        self.static = share_static and names.GROUP_ANIMAL not in groups and names.GROUP_DRONE not in groups
        self.n_envs = n_envs
        nsim = 1 if self.static else n_envs
        self.n_threads = 1 if n_threads is None else n_threads  # automatic (None): 1, the rays' batch is unmeasured
        self.batch = mujoco.batch.Batch(model, nsim=nsim, nthread=self.n_threads)
        self.mocap_pos = None if self.static else self.batch.bind("mocap_pos")  # (E, nmocap, 3), live
        self.drone_mocap = np.asarray(drone_mocap)
        self.animal_mocap = np.asarray(animal_mocap)
        self._geom_body = np.append(model.geom_bodyid, -2)  # index -1 (a miss) -> -2
        self.exclude = np.repeat(np.asarray(drone_body), a).reshape(1, d * a)  # ray (d, a) -> d * a + a
        self.target_body = np.tile(np.asarray(animal_body), d).reshape(1, d * a)
        rows, cols = (1, n_envs * d * a) if self.static else (n_envs, d * a)
        self._exclude = np.ascontiguousarray(np.broadcast_to(self.exclude.reshape(1, 1, -1), (n_envs, 1, d * a))
                                             .reshape(rows, cols), dtype=np.int32)
        self._dist = np.zeros((rows, cols))
        self._geom = np.zeros((rows, cols), np.int32)

    def clear(self, ids: np.ndarray, cam_pos: np.ndarray, animal_pos: np.ndarray, candidates: np.ndarray
              ) -> np.ndarray:
        """Which candidate pairs have a clear line of sight (rays are cast for every pair of ``ids``).

        Args:
          ids: (n,) sorted env indices. cam_pos: (n, D, 3) m. animal_pos: (n, A, 3) m.
          candidates: (n, D, A) bool, pairs to test (others come back False).

        Returns:
          (n, D, A) bool.
        """
        n, d, a = cam_pos.shape[0], cam_pos.shape[1], animal_pos.shape[1]
        vec = (animal_pos[:, None, :, :] - cam_pos[:, :, None, :]).reshape(n, d * a, 3)
        pnt = np.repeat(cam_pos, a, axis=1)  # (n, D * A, 3): ray k = d * A + a
        # Batch.ray without its per-call argument conversion (mujoco 4.0.1); the same C call.
        if self.static:  # one simulation holds every env's rays
            k = n * d * a
            dist, geom = self._dist[:, :k], self._geom[:, :k]
            self.batch._check(None, self.batch._b.ray(None, pnt.reshape(1, k, 3), vec.reshape(1, k, 3),
                                                      self.geomgroup, True, self._exclude[:, :k], dist, geom, None))
        elif n == self.n_envs:  # every env (the step): whole-array writes
            self.mocap_pos[:, self.drone_mocap] = cam_pos
            self.mocap_pos[:, self.animal_mocap] = animal_pos
            dist, geom = self._dist, self._geom
            self.batch._check(None, self.batch._b.ray(None, pnt, vec, self.geomgroup, True, self._exclude, dist,
                                                      geom, None))
        else:  # a few envs (resets)
            self.mocap_pos[ids[:, None], self.drone_mocap[None, :]] = cam_pos
            self.mocap_pos[ids[:, None], self.animal_mocap[None, :]] = animal_pos
            dist, geom = np.empty((n, d * a)), np.empty((n, d * a), np.int32)
            sims = np.ascontiguousarray(ids, dtype=np.int32)
            self.batch._check(sims, self.batch._b.ray(sims, pnt, vec, self.geomgroup, True, self._exclude[:n], dist,
                                                      geom, None))
        # A miss (geom -1) reads the sentinel -2, which is no body; dist is in units of |vec| (1 = the animal).
        dist, geom = dist.reshape(n, d * a), geom.reshape(n, d * a)
        reach = (geom < 0) | (dist >= 1.0 - 1e-9) | (self._geom_body[geom] == self.target_body)
        reach &= above_ground(pnt, pnt + vec)  # the terrain (not a MuJoCo geom) blocks rays that pass below it
        return reach.reshape(n, d, a) & candidates
