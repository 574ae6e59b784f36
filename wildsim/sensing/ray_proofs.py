"""Line-of-sight segments proved clear of the terrain and the plants, or proved through them, so that MuJoCo need
not cast them (``wildsim.sensing.line_of_sight.LineOfSight``). Both proofs are numba kernels, one pass per segment;
each answers 1 (proved clear), -1 (proved blocked) or 0 (MuJoCo casts it). Every proof is checked against MuJoCo's rays
(``tests/test_ray_proofs.py``, ``tests/test_terrain.py``).

**Terrain** (``prove_terrain_segments``; a ``wildsim.world.terrain.Heightfield``). Along a segment's horizontal run rho
from its lower end, its gap above the ground g(rho) changes at a rate between s - G and s + G, s its climb per
metre of run and G the ground's steepest slope within that run of the lower end (``Heightfield.slope_within``: the
ground is continuous and piecewise linear, so no path over it climbs faster than its steepest triangle). First
stage: g(0) > 0 and s >= G prove it above (the gap never shrinks). Second stage, for the rest: the gap at points a
quarter grid cell of run apart (``PROOF_SPACING``; at most ``PROOF_SAMPLES`` intervals, farther apart on longer
runs); one below the ground proves the segment through it, and between two samples g_a, g_b a run D apart the gap
is at least the lowest point of max(g_a - (G - s) x, g_b - (G + s) (D - x)) over x in [0, D]. Margins:
``PROOF_GAP_M``, ``PROOF_SLOPE_MARGIN``.

**Plants** (``prove_plant_segments``; a ``wildsim.world.terrain.Vegetation``). MuJoCo's vegetation
(``wildsim.world.terrain.vegetation_mesh``) is convex polyhedra placed on the analytic shapes: each canopy's and shrub's
is inscribed in its ellipsoid (its vertices lie on it) and holds that ellipsoid scaled by the polyhedron's inradius
``INNER``; each trunk's hexagonal prism is inscribed in its cylinder. MuJoCo stores the vertices as float32, so
every shape is taken ``MARGIN_M`` larger (and smaller) than exact. A segment (the ray from a body point to the
camera):

* that misses every ellipsoid and cylinder, grown by the margin, misses the mesh (1);
* that enters an ellipsoid shrunk to ``INNER`` less the margin, with one of its ends outside that ellipsoid grown by
  the margin, crosses the polyhedron's surface, which MuJoCo's ray hits before the segment's end (-1);
* otherwise (it grazes a shape between the two, or meets a trunk): 0.

Shapes are looked up through ``Vegetation.buckets`` (each holds every shape whose footprint, grown by
``terrain.BUCKET_MARGIN``, reaches into it) at points of the segment's horizontal run ``SAMPLE_M`` apart, below the
highest plant (buckets whose plants all stand below the part of the segment nearest a sample are skipped): any
point of the segment is within half that of a sample, so every shape it meets is in a sampled bucket.

A ray exactly through a vertex or along an edge of the mesh can slip between MuJoCo's triangles by rounding, so
MuJoCo may call clear a segment the plant proof calls blocked; the simulator's rays meet such a point with
probability zero.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from wildsim.world.terrain import BUCKET_MARGIN, SLOPE_REACH, Heightfield, Vegetation, ellipsoid_inradius


def _kernel(fn):
    """``fn`` compiled by numba, cached beside this file (or in numba's user cache); compiled afresh in each process
    where no cache folder can be written (a read-only install)."""
    try:
        return numba.njit(cache=True, nogil=True)(fn)
    except RuntimeError:  # numba: "cannot cache function ...: no locator available"
        return numba.njit(nogil=True)(fn)


PROOF_GAP_M = 1e-3  # m: the terrain proof proves nothing from a point closer than this to the ground
PROOF_SLOPE_MARGIN = 1e-6  # relative: the ground's slope bound is taken this much steeper (float32 heightfield)
PROOF_SAMPLES = 128  # at most this many intervals per segment in the terrain proof's second stage
PROOF_SPACING = 0.25  # grid cells: the second stage's sample spacing (at most)
MARGIN_M = 1e-3  # m, how much larger (and smaller) than exact each shape is taken (float32 vertices: about 1e-4 m)
INNER = ellipsoid_inradius()  # the canopy polyhedron holds its ellipsoid scaled by this (0.863)
SAMPLE_M = BUCKET_MARGIN  # m of horizontal run between the bucket samples (half of it is within the margin)


def prove_terrain_segments(ground: Heightfield, start: np.ndarray, vec: np.ndarray,
                           spacing: float | None = None) -> np.ndarray:
    """(m,) int8 for the segments from ``start`` along ``vec`` (m, 3) world frame, m: 1 proved above ``ground``, -1
    a point of them proved below it, 0 neither. ``spacing``: m of run between the second stage's samples (default
    ``PROOF_SPACING`` cells)."""
    out = np.zeros(start.shape[0], np.int8)
    if start.shape[0] == 0:
        return out
    spacing = PROOF_SPACING * ground.cell if spacing is None else spacing
    _prove_terrain(np.ascontiguousarray(start, np.float64), np.ascontiguousarray(vec, np.float64), ground.heights,
                   ground.size, ground.cell, ground.slopes, np.asarray(SLOPE_REACH, np.float64), ground.max_slope,
                   spacing, PROOF_SAMPLES, PROOF_GAP_M, PROOF_SLOPE_MARGIN, out)
    return out


def prove_plant_segments(veg: Vegetation, start: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """(m,) int8 for the segments from ``start`` along ``vec`` (m, 3) world frame, m: 1 proved clear of every
    plant of ``veg``'s mesh, -1 proved through one, 0 neither (all 1 without plants)."""
    out = np.ones(start.shape[0], np.int8)
    if veg.n == 0 or start.shape[0] == 0:
        return out
    _prove_plants(np.ascontiguousarray(start, np.float64), np.ascontiguousarray(vec, np.float64), veg.centre, veg.radii,
                  veg.n_trees, veg.trunk_base, veg.trunk_top, veg.trunk_radius, veg.buckets, veg.bucket_top, veg.origin,
                  veg.cell, veg.top, INNER, MARGIN_M, SAMPLE_M, out)
    return out


@_kernel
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


@_kernel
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


@_kernel
def _prove_plants(start, vec, centre, radii, n_trees, trunk_base, trunk_top, trunk_radius, buckets, bucket_top, origin,
                  cell, top, inner, margin, spacing, out):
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


@_kernel
def _height(heights, size, cell, x, y):
    """``Heightfield.height`` at one point: MuJoCo's two triangles per cell, 0 outside the square."""
    n = heights.shape[0]
    u, v = (x + size) / cell, (y + size) / cell
    top = n - 1
    if u < 0.0 or u > top or v < 0.0 or v > top:
        return 0.0
    c, r = min(max(math.floor(u), 0.0), top - 1.0), min(max(math.floor(v), 0.0), top - 1.0)
    fu, fv = u - c, v - r
    ci, ri = int(c), int(r)
    h00, h11 = heights[ri, ci], heights[ri + 1, ci + 1]
    hm = heights[ri, ci + 1] if fu >= fv else heights[ri + 1, ci]
    return h00 + max(fu, fv) * (hm - h00) + min(fu, fv) * (h11 - hm)


@_kernel
def _slope_within(slopes, reach, max_slope, size, cell, x, y, run):
    """``Heightfield.slope_within`` at one point."""
    if not math.isfinite(max_slope):
        return math.inf
    top = slopes.shape[1] - 1
    c = int(min(max(math.floor((x + size) / cell), 0.0), top))
    r = int(min(max(math.floor((y + size) / cell), 0.0), top))
    need = math.floor(run / cell) + 1.0
    for level in range(reach.shape[0]):
        if reach[level] >= need:
            return slopes[level, r, c]
    return max_slope


@_kernel
def _prove_terrain(start, vec, heights, size, cell, slopes, reach, max_slope, spacing, max_samples, gap_m,
                   slope_margin, out):
    for i in range(start.shape[0]):
        if vec[i, 2] >= 0.0:  # from the lower end
            l0, l1, l2, d0, d1, d2 = start[i, 0], start[i, 1], start[i, 2], vec[i, 0], vec[i, 1], vec[i, 2]
        else:
            l0, l1, l2 = start[i, 0] + vec[i, 0], start[i, 1] + vec[i, 1], start[i, 2] + vec[i, 2]
            d0, d1, d2 = -vec[i, 0], -vec[i, 1], -vec[i, 2]
        gap = l2 - _height(heights, size, cell, l0, l1)
        run = math.sqrt(d0 * d0 + d1 * d1)
        slope = _slope_within(slopes, reach, max_slope, size, cell, l0, l1, run) * (1.0 + slope_margin)
        if gap < -gap_m:
            out[i] = -1
            continue
        if gap >= gap_m and d2 >= slope * run:
            out[i] = 1
            continue
        if not math.isfinite(max_slope):
            out[i] = 0
            continue
        # Second stage: samples along the run, and the least gap the slope bound allows between them.
        n = int(min(max(math.ceil(run / spacing), 1.0), max_samples))
        s = d2 / max(run, 1e-12)  # climb per metre of run
        fall, rise = max(slope - s, 0.0), slope + s
        span = run / n
        lowest, least = gap, math.inf
        ga = gap
        for k in range(1, n + 1):
            t = k / n
            gb = l2 + t * d2 - _height(heights, size, cell, l0 + t * d0, l1 + t * d1)
            lowest = min(lowest, gb)
            x = min(max((ga - gb + rise * span) / max(fall + rise, 1e-12), 0.0), span)
            least = min(least, max(ga - fall * x, gb - rise * (span - x)))
            ga = gb
        out[i] = -1 if lowest < -gap_m else (1 if lowest >= gap_m and least >= gap_m else 0)
