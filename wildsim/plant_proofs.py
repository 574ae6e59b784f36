"""Line-of-sight segments proved clear of every plant, or proved through one, so that MuJoCo need not cast them.

MuJoCo's vegetation (``wildsim.terrain.vegetation_mesh``) is convex polyhedra placed on the analytic shapes of
``wildsim.terrain.Vegetation``: each canopy's and shrub's is inscribed in its ellipsoid (its vertices lie on it) and
holds that ellipsoid scaled by the polyhedron's inradius ``INNER``; each trunk's hexagonal prism is inscribed in its
cylinder. MuJoCo stores the vertices as float32, so every shape is taken ``MARGIN_M`` larger (and smaller) than
exact. For a segment (the ray from a body point to the camera):

* it misses every ellipsoid and cylinder, grown by the margin: it misses the mesh (proved clear, 1);
* it enters an ellipsoid shrunk to ``INNER`` less the margin, and one of its ends lies outside that ellipsoid grown
  by the margin: it crosses the polyhedron's surface, which MuJoCo's ray hits before the segment's end (proved
  blocked, -1);
* otherwise (it grazes a shape between the two, or meets a trunk): 0, MuJoCo casts it.

Shapes are looked up through ``Vegetation.buckets`` (each holds every shape whose footprint, grown by
``terrain.BUCKET_MARGIN``, reaches into it) at points of the segment's horizontal run ``SAMPLE_M`` apart, below the
highest plant: any point of the segment is within half that of a sample, so every shape it meets is in a sampled
bucket. The walk is a numba kernel (one pass per segment); ``tests/test_plant_proofs.py`` checks every proof against
MuJoCo's rays.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from wildsim.terrain import BUCKET_MARGIN, Vegetation, ellipsoid_inradius

MARGIN_M = 1e-3  # m, how much larger (and smaller) than exact each shape is taken (float32 vertices: about 1e-4 m)
INNER = ellipsoid_inradius()  # the canopy polyhedron holds its ellipsoid scaled by this (0.863)
SAMPLE_M = BUCKET_MARGIN  # m of horizontal run between the bucket samples (half of it is within the margin)


def prove_plant_segments(veg: Vegetation, start: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """(m,) int8 for the segments from ``start`` along ``vec`` (m, 3) world frame, m: 1 proved clear of every
    plant of ``veg``'s mesh, -1 proved through one, 0 neither (all 1 without plants)."""
    out = np.ones(start.shape[0], np.int8)
    if veg.n == 0 or start.shape[0] == 0:
        return out
    _prove(np.ascontiguousarray(start, np.float64), np.ascontiguousarray(vec, np.float64), veg.centre, veg.radii,
           veg.n_trees, veg.trunk_base, veg.trunk_top, veg.trunk_radius, veg.buckets, veg.bucket_top, veg.origin,
           veg.cell, veg.top, INNER, MARGIN_M, SAMPLE_M, out)
    return out


@numba.njit(cache=True, nogil=True)
def _ellipsoid(p0, p1, p2, q0, q1, q2, cx, cy, cz, rx, ry, rz, inner, margin):
    """1 the segment p + [0, 1] q misses the ellipsoid (centre c, semi-axes r) grown by ``margin``; -1 it enters the
    one scaled by ``inner`` less the margin with an end outside the grown one; 0 otherwise."""
    a = min(rx, min(ry, rz))
    px, py, pz = (p0 - cx) / rx, (p1 - cy) / ry, (p2 - cz) / rz  # in the unit sphere's frame
    qx, qy, qz = q0 / rx, q1 / ry, q2 / rz
    qq = qx * qx + qy * qy + qz * qz
    pq = px * qx + py * qy + pz * qz
    pp = px * px + py * py + pz * pz
    t = 0.0 if qq <= 0.0 else min(1.0, max(0.0, -pq / qq))
    near = pp + t * (2.0 * pq + t * qq)  # the segment's least squared distance from the centre
    grown = 1.0 + margin / a  # the shape grown by the margin is within this sphere ...
    if near > grown * grown:
        return 1
    shrunk = inner - margin / a  # ... and everything within this one is the margin inside the polyhedron
    if shrunk > 0.0 and near < shrunk * shrunk:
        end = pp + 2.0 * pq + qq
        if pp > grown * grown or end > grown * grown:
            return -1
    return 0


@numba.njit(cache=True, nogil=True)
def _misses_trunk(p0, p1, p2, q0, q1, q2, bx, by, bz, top, radius, margin):
    """Whether the segment p + [0, 1] q misses the vertical cylinder (axis through (bx, by), z in [bz, top]) grown
    by ``margin``."""
    lo, hi = 0.0, 1.0
    zlo, zhi = bz - margin, top + margin
    if q2 == 0.0:
        if p2 < zlo or p2 > zhi:
            return True
    else:
        ta, tb = (zlo - p2) / q2, (zhi - p2) / q2
        lo, hi = max(lo, min(ta, tb)), min(hi, max(ta, tb))
        if lo > hi:
            return True
    ax, ay = p0 + lo * q0 - bx, p1 + lo * q1 - by  # the part of the segment within the cylinder's height
    ux, uy = (hi - lo) * q0, (hi - lo) * q1
    uu = ux * ux + uy * uy
    s = 0.0 if uu <= 0.0 else min(1.0, max(0.0, -(ax * ux + ay * uy) / uu))
    dx, dy = ax + s * ux, ay + s * uy
    r = radius + margin
    return dx * dx + dy * dy > r * r


@numba.njit(cache=True, nogil=True)
def _prove(start, vec, centre, radii, n_trees, trunk_base, trunk_top, trunk_radius, buckets, bucket_top, origin, cell,
           top, inner, margin, spacing, out):
    k, depth = buckets.shape[0], buckets.shape[2]
    for i in range(start.shape[0]):
        p0, p1, p2 = start[i, 0], start[i, 1], start[i, 2]
        q0, q1, q2 = vec[i, 0], vec[i, 1], vec[i, 2]
        lo, hi = 0.0, 1.0  # the part of the segment below the highest plant
        ceiling = top + margin
        if q2 > 0.0:
            hi = min(hi, (ceiling - p2) / q2)
        elif q2 < 0.0:
            lo = max(lo, (ceiling - p2) / q2)
        elif p2 > ceiling:
            hi = -1.0
        verdict = 1
        if hi >= lo:
            run = math.sqrt(q0 * q0 + q1 * q1) * (hi - lo)
            n = int(math.ceil(run / spacing)) + 1  # samples, both ends included
            half = 0.0 if n == 1 else 0.5 * (hi - lo) / (n - 1)  # of t: the part of the segment nearest a sample
            last_i, last_j = -1, -1
            for s in range(n):
                t = lo if n == 1 else lo + (hi - lo) * s / (n - 1)
                bi = int(math.floor((p0 + t * q0 - origin) / cell))
                bj = int(math.floor((p1 + t * q1 - origin) / cell))
                if (bi == last_i and bj == last_j) or bi < 0 or bj < 0 or bi >= k or bj >= k:
                    continue
                # A shape the segment meets at a point nearest this sample reaches above that part's lowest point.
                if bucket_top[bi, bj] + margin < p2 + t * q2 - abs(q2) * half:
                    continue
                last_i, last_j = bi, bj
                for b in range(depth):
                    j = buckets[bi, bj, b]
                    if j < 0:
                        break
                    v = _ellipsoid(p0, p1, p2, q0, q1, q2, centre[j, 0], centre[j, 1], centre[j, 2], radii[j, 0],
                                   radii[j, 1], radii[j, 2], inner, margin)
                    if v < 0:
                        verdict = -1
                        break
                    if v == 0:
                        verdict = 0
                    if j < n_trees and verdict == 1 and not _misses_trunk(
                            p0, p1, p2, q0, q1, q2, trunk_base[j, 0], trunk_base[j, 1], trunk_base[j, 2],
                            trunk_top[j], trunk_radius[j], margin):
                        verdict = 0
                if verdict < 0:
                    break
        out[i] = verdict
