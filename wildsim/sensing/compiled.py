"""The compiled engine's sensing stages: numba kernels that mirror ``wildsim.sensing.line_of_sight.view`` (every
animal in every camera), ``wildsim.sensing.observation.remember`` and ``write_changing`` (the memory and the
observation's changing features) and, where the rays' scene holds nothing they could hit, the line of sight itself
(``FlatRay``, the flat ground's test of ``OneRay``). Each floating-point operation is the reference's, in its order
(``wildsim.task.compiled.dot3``: numpy's ``einsum`` sums), so the results are the numpy path's bit for bit on one CPU
(``tests/test_compiled.py``). Chosen by ``Simulator(..., engine="numba")`` (docs/speed.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wildsim.core.jit import kernel
from wildsim.sensing.line_of_sight import LineOfSight, View
from wildsim.sensing.observation import ANIMAL_FEATURES, ObsLayout
from wildsim.sensing.observation import write_changing as write_changing_reference
from wildsim.task.compiled import dot3
from wildsim.world.terrain import GROUND_CLEARANCE


@kernel
def _view(cam_pos, axes, animal_pos, half_hfov, half_vfov, view_range):
    n_e, n_d, n_a = cam_pos.shape[0], cam_pos.shape[1], animal_pos.shape[1]
    cam = np.empty((n_e, n_d, n_a, 3))
    dist = np.empty((n_e, n_d, n_a))
    v = np.empty((n_e, n_d, n_a))
    h = np.empty((n_e, n_d, n_a))
    ok = np.empty((n_e, n_d, n_a), np.bool_)
    for e in range(n_e):
        for d in range(n_d):
            for a in range(n_a):
                rx = animal_pos[e, a, 0] - cam_pos[e, d, 0]
                ry = animal_pos[e, a, 1] - cam_pos[e, d, 1]
                rz = animal_pos[e, a, 2] - cam_pos[e, d, 2]
                for i in range(3):
                    cam[e, d, a, i] = dot3(axes[e, d, i, 0], axes[e, d, i, 1], axes[e, d, i, 2], rx, ry, rz)
                c0, c1, c2 = cam[e, d, a, 0], cam[e, d, a, 1], cam[e, d, a, 2]
                dist[e, d, a] = np.sqrt(dot3(c0, c1, c2, c0, c1, c2))
                v[e, d, a] = np.arctan2(c2, c0)
                h[e, d, a] = np.arctan2(c1, c0)
                ok[e, d, a] = ((c0 > 0.0) & (np.abs(v[e, d, a]) <= half_vfov[e, d, a])
                               & (np.abs(h[e, d, a]) <= half_hfov[e, d, a]) & (dist[e, d, a] <= view_range[e, d, a]))
    return cam, dist, v, h, ok


def view(cam_pos: np.ndarray, axes: np.ndarray, animal_pos: np.ndarray, half_hfov: np.ndarray,
         half_vfov: np.ndarray, view_range: np.ndarray) -> View:
    """``wildsim.sensing.line_of_sight.view``, compiled: the same arguments and result."""
    shape = (cam_pos.shape[0], cam_pos.shape[1], animal_pos.shape[1])
    if np.ndim(view_range) == 1:
        half_hfov, half_vfov, view_range = (x[None, :, None] for x in (half_hfov, half_vfov, view_range))
    if view_range.shape != shape:  # the step's are at full shape already
        half_hfov, half_vfov, view_range = (np.broadcast_to(x, shape) for x in (half_hfov, half_vfov, view_range))
    return View(*_view(cam_pos, axes, animal_pos, half_hfov, half_vfov, view_range))


def hits_nothing(los: LineOfSight, geom_group: np.ndarray) -> bool:
    """Whether ``los`` casts its rays into one shared scene (``LineOfSight.static``) that holds no geom of the
    groups they test (``geom_group``: the model's (ngeom,) geom groups): every ray misses, and what is left of the line
    of sight is the flat ground's test (``FlatRay``). The paper's world: no occluders, one drone, one animal."""
    return bool(los.static and los.points == 1 and not los.geomgroup[np.asarray(geom_group)].any())


@kernel
def _flat_clear(cam_pos, animal_pos, candidates, clearance):
    n_e, n_d, n_a = candidates.shape
    out = np.empty(candidates.shape, np.bool_)
    for e in range(n_e):
        for d in range(n_d):
            for a in range(n_a):
                start = cam_pos[e, d, 2]
                end = start + (animal_pos[e, a, 2] - start)  # the ray's far end, as ``pnt + vec`` rounds it
                out[e, d, a] = (min(start, end) >= -clearance) & candidates[e, d, a]
    return out


@dataclass(frozen=True)
class FlatRay:
    """``wildsim.sensing.pipeline.OneRay`` where no ray can hit a geom (``hits_nothing``): a ray is clear when it
    stays above the flat ground (``wildsim.world.terrain.above_ground``); no MuJoCo call."""

    def __call__(self, s) -> None:
        s.visible = _flat_clear(s.pos, s.apos, s.visible, GROUND_CLEARANCE)


@kernel
def _remember(dist, v_angle, h_angle, vis, half_hfov, half_vfov, view_range, seen, since, step):
    n_e, n_d, n_a = dist.shape
    dnorm, v_norm, h_norm = np.empty(dist.shape), np.empty(dist.shape), np.empty(dist.shape)
    new_seen, new_since = np.empty(seen.shape), np.empty(since.shape)
    for e in range(n_e):
        for d in range(n_d):
            for a in range(n_a):
                v = v_angle[e, d, a] / half_vfov[e, d, a]
                h = h_angle[e, d, a] / half_hfov[e, d, a]
                r = dist[e, d, a] / view_range[e, d, a]
                v_norm[e, d, a], h_norm[e, d, a], dnorm[e, d, a] = v, h, r
                if vis[e, d, a]:
                    new_seen[e, d, a, 0], new_seen[e, d, a, 1], new_seen[e, d, a, 2] = r, v, h
                    new_since[e, d, a] = 0.0
                else:
                    new_seen[e, d, a, 0] = seen[e, d, a, 0]
                    new_seen[e, d, a, 1] = seen[e, d, a, 1]
                    new_seen[e, d, a, 2] = seen[e, d, a, 2]
                    new_since[e, d, a] = min(since[e, d, a] + step, 1.0)
    return dnorm, v_norm, h_norm, new_seen, new_since


def remember(vw: View, vis: np.ndarray, half_hfov: np.ndarray, half_vfov: np.ndarray, view_range: np.ndarray,
             seen: np.ndarray, since: np.ndarray, memory_steps: int):
    """``wildsim.sensing.observation.remember``, compiled: the same arguments and results."""
    return _remember(vw.dist, vw.v_angle, vw.h_angle, vis, half_hfov, half_vfov, view_range, seen, since,
                     1.0 / memory_steps)


@kernel
def _write_changing(out, pos, axes, avel, vis, dnorm, v_norm, h_norm, seen, since, z_max, ground_z, has_ground,
                    fraction, has_fraction, speed_scale, view_at, altitude_at, animals_at, block, visible_at,
                    distance_at, v_angle_at, h_angle_at, vel_at, seen_at, since_at):
    n_e, n_d, n_a = vis.shape
    for e in range(n_e):
        for d in range(n_d):
            o = out[e, d]
            o[view_at], o[view_at + 1], o[view_at + 2] = axes[e, d, 0, 0], axes[e, d, 0, 1], axes[e, d, 0, 2]
            z = pos[e, d, 2] - ground_z[e, d] if has_ground else pos[e, d, 2]
            o[altitude_at] = z / z_max[e, d]
            for a in range(n_a):
                b = animals_at + a * block
                seen_it = vis[e, d, a]
                o[b + visible_at] = fraction[e, d, a] if has_fraction else (1.0 if seen_it else 0.0)
                o[b + distance_at] = dnorm[e, d, a] if seen_it else 1.0
                o[b + v_angle_at] = v_norm[e, d, a] if seen_it else 0.0
                o[b + h_angle_at] = h_norm[e, d, a] if seen_it else 0.0
                for i in range(3):
                    vc = dot3(axes[e, d, i, 0], axes[e, d, i, 1], axes[e, d, i, 2], avel[e, a, 0], avel[e, a, 1],
                              avel[e, a, 2]) / speed_scale
                    o[b + vel_at + i] = vc if seen_it else 0.0
                    o[b + seen_at + i] = seen[e, d, a, i]
                o[b + since_at] = since[e, d, a]


def write_changing(out: np.ndarray, lay: ObsLayout, pos: np.ndarray, axes: np.ndarray, avel: np.ndarray,
                   vis: np.ndarray, dnorm: np.ndarray, v_norm: np.ndarray, h_norm: np.ndarray, seen: np.ndarray,
                   since: np.ndarray, z_max: np.ndarray, scales, ground_z: np.ndarray | None = None,
                   fraction: np.ndarray | None = None) -> None:
    """``wildsim.sensing.observation.write_changing``, compiled: the same arguments and result (with several drones
    the other drones' block is the reference's)."""
    if lay.n_drones > 1:  # the other drones' features (the reference's; the kernel rewrites the rest as it did)
        write_changing_reference(out, lay, pos, axes, avel, vis, dnorm, v_norm, h_norm, seen, since, z_max, scales,
                                 ground_z, fraction)
        return
    _write_changing(out, pos, axes, avel, vis, dnorm, v_norm, h_norm, seen, since, z_max,
                    z_max if ground_z is None else ground_z, ground_z is not None,
                    dnorm if fraction is None else fraction, fraction is not None, scales.animal_speed_scale,
                    lay.VIEW.start, lay.ALTITUDE, lay.animals.start, len(ANIMAL_FEATURES), lay.VISIBLE, lay.DISTANCE,
                    lay.V_ANGLE, lay.H_ANGLE, lay.VEL.start, lay.SEEN.start, lay.SINCE)
