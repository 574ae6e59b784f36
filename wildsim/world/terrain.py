"""The ground and its vegetation: one height function that every part of the step asks, and the trees.

Animals stand on the ground; the drones' altitude limits (both flights), their spawn ceiling and the altitude
they observe are heights above it; line-of-sight rays are blocked where they pass below it. Off (the paper's
world), the ground is the flat plane z = 0 of ``assets/mjcf/scene.xml`` (``FLAT``). On (``cfg.terrain.enabled``),
it is a ``Heightfield``: OpenSimplex hills (``wildsim.world.resources.noise2``) sampled on a square grid that
``wildsim.world.scene`` gives MuJoCo as an ``hfield`` geom, so rays hit it; ``Heightfield.height`` interpolates on the
same two triangles per grid cell that MuJoCo's heightfield has, so animals stand exactly where rays find the
ground. Trees and shrubs (``Vegetation``) are ellipsoid canopies on cylinder trunks, placed by a seeded density
map; the scene draws them (and rays hit them) as meshes of those shapes, and ``Vegetation.inside`` tests points
against the analytic shapes (drone collisions).

Both are built once per config (``ground_of``, ``vegetation_of``, cached: a batched simulator shares one MuJoCo
model, so every env and episode of a simulator has the same terrain). ``docs/terrain.md`` has the formulas.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from wildsim.config import TerrainConfig, VegetationConfig
from wildsim.world import resources

GROUND_CLEARANCE = 1e-6  # m: a ray point this far below the ground still counts as above it (rounding)
RAY_SAMPLES = 8  # interior points tested per ray by ``sampled_above`` (a terrain's ray check)
HFIELD_BASE = 1.0  # m, thickness of MuJoCo's heightfield box below z = 0
BUCKET_MARGIN = 2.0  # m, the largest margin (a drone's radius) ``Vegetation.inside`` answers for
SLOPE_REACH = (2, 4, 8, 16, 32)  # cells: the windows ``Heightfield.slope_within`` keeps the steepest slope of
MIN_ELEVATION = 1e-3  # m, MuJoCo's elevation range of a heightfield that is flat everywhere (it needs one > 0)


def ground_height(xy: np.ndarray) -> np.ndarray:
    """Ground height (...) m at horizontal positions ``xy`` (..., 2) world frame, m (flat: 0)."""
    return np.zeros(np.shape(xy)[:-1])


def above_ground(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Whether the straight segments from ``start`` to ``end`` (..., 3) world frame, m stay above the ground;
    (...) bool. On the flat ground this is exact from the two ends (a segment's lowest point above a plane is one
    of its ends), and costs one comparison per ray in the step's hot path; a terrain replaces it, e.g. with
    ``sampled_above(start, end, its_height)``."""
    return np.minimum(start[..., 2], end[..., 2]) >= -GROUND_CLEARANCE


def sampled_above(start: np.ndarray, end: np.ndarray, height=ground_height, n_samples: int = RAY_SAMPLES
                  ) -> np.ndarray:
    """``above_ground`` for any ``height(xy) -> z``: the segments tested at ``n_samples`` evenly spaced interior
    points and both ends; (...) bool."""
    t = (np.arange(0, n_samples + 2) / (n_samples + 1))[:, None]  # (S + 2, 1) fractions along the segment
    pts = start[..., None, :] + t * (end - start)[..., None, :]  # (..., S + 2, 3)
    return np.all(pts[..., 2] >= height(pts[..., :2]) - GROUND_CLEARANCE, axis=-1)


class Ground:
    """The flat ground z = 0 (the paper's). ``height(xy)`` (..., 2) -> (...) m; ``max_height`` m; ``max_slope``, the
    steepest rise per metre of horizontal run anywhere (no straight path over the ground climbs faster)."""

    enabled = False
    max_height = 0.0
    max_slope = 0.0

    def height(self, xy: np.ndarray) -> np.ndarray:
        return ground_height(xy)


FLAT = Ground()


class Heightfield(Ground):
    """A ground of heights ``heights`` (n, n) m on the square grid ``x_c = -size + c cell``, ``y_r = -size + r cell``
    (row r, column c, MuJoCo's ``hfield`` layout), the flat plane z = 0 outside it.

    ``height`` interpolates on MuJoCo's two triangles per cell, split along the diagonal from (r, c) to
    (r + 1, c + 1): linear in each, so the surface is the one MuJoCo's rays hit (``tests/test_terrain.py``).
    """

    enabled = True

    def __init__(self, heights: np.ndarray, size: float):
        self.heights = np.ascontiguousarray(heights, dtype=np.float64)  # (n, n) m, [row (y), column (x)]
        self.heights.setflags(write=False)
        self.n = self.heights.shape[0]
        self.size = float(size)  # m, half-width
        self.cell = 2.0 * self.size / (self.n - 1)  # m
        self.max_height = float(self.heights.max())
        self._flat = self.heights.reshape(-1)
        h = self.heights
        # Each triangle's gradient (the surface is linear on it): dh/dx, dh/dy from its edges along the axes.
        lower = np.hypot(h[:-1, 1:] - h[:-1, :-1], h[1:, 1:] - h[:-1, 1:])  # (r, c), (r, c + 1), (r + 1, c + 1)
        upper = np.hypot(h[1:, 1:] - h[1:, :-1], h[1:, :-1] - h[:-1, :-1])  # (r, c), (r + 1, c), (r + 1, c + 1)
        # Piecewise linear, so no path climbs faster than the steepest triangle, unless the square's rim stands
        # above the flat plane outside (``edge_m`` 0): a cliff, infinitely steep.
        rim = np.concatenate([h[0], h[-1], h[:, 0], h[:, -1]])
        steepest = np.maximum(lower, upper) / self.cell  # (n - 1, n - 1) per cell
        self.max_slope = float(steepest.max()) if not rim.any() else float("inf")
        # The steepest cell within SLOPE_REACH[k] cells of each cell (a square window: it holds the disc);
        # (levels, n - 1, n - 1), read by ``slope_within`` and by the compiled proofs
        # (``wildsim/sensing/ray_proofs.py``).
        self.slopes = np.stack([ndimage.maximum_filter(steepest, size=2 * r + 1, mode="nearest")
                                for r in SLOPE_REACH])
        self.slopes.setflags(write=False)

    def slope_within(self, xy: np.ndarray, run: np.ndarray) -> np.ndarray:
        """(...) an upper bound on the ground's slope (rise per metre of horizontal run) anywhere within ``run`` (...)
        m of the horizontal positions ``xy`` (..., 2) m: the steepest cell within the smallest ``SLOPE_REACH`` window
        round ``xy``'s cell that holds that disc, else ``max_slope``. A point outside the square is taken at its
        nearest cell (no point of the square is farther from that cell than from the point)."""
        if not np.isfinite(self.max_slope):
            return np.full(np.shape(run), np.inf)
        top = self.n - 2
        c = np.clip(np.floor((xy[..., 0] + self.size) / self.cell), 0, top).astype(np.intp)
        r = np.clip(np.floor((xy[..., 1] + self.size) / self.cell), 0, top).astype(np.intp)
        # A point of the disc lies in a cell at most floor(run / cell) + 1 cells from xy's along either axis.
        need = np.floor(np.asarray(run) / self.cell) + 1.0
        level = np.searchsorted(np.asarray(SLOPE_REACH, float), need)  # the first window that reaches
        inside = level < len(SLOPE_REACH)
        out = self.slopes[np.minimum(level, len(SLOPE_REACH) - 1), r, c]
        return np.where(inside, out, self.max_slope)

    def height(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64)
        u = (xy[..., 0] + self.size) / self.cell  # (...) column coordinate
        v = (xy[..., 1] + self.size) / self.cell  # (...) row coordinate
        top = self.n - 1
        c = np.minimum(np.maximum(np.floor(u), 0.0), top - 1.0)
        r = np.minimum(np.maximum(np.floor(v), 0.0), top - 1.0)
        fu, fv = u - c, v - r  # in [0, 1] inside the grid
        k = (r * self.n + c).astype(np.intp)
        h00, h11 = self._flat[k], self._flat[k + (self.n + 1)]  # (r, c), (r + 1, c + 1)
        lower = fu >= fv  # the triangle (r, c), (r, c + 1), (r + 1, c + 1); else (r, c), (r + 1, c), (r + 1, c + 1)
        hm = self._flat[k + np.where(lower, 1, self.n)]  # its third corner: (r, c + 1) or (r + 1, c)
        big, small = np.maximum(fu, fv), np.minimum(fu, fv)  # along the cell's edge from (r, c), then to (r+1, c+1)
        h = h00 + big * (hm - h00) + small * (h11 - hm)
        inside = (u >= 0.0) & (u <= top) & (v >= 0.0) & (v <= top)
        return h if inside.all() else np.where(inside, h, 0.0)


def octave_noise(x: np.ndarray, y: np.ndarray, seed: int, wavelength: float, octaves: int) -> np.ndarray:
    """``sum_k 0.5^k n(2^k x / L, 2^k y / L) / sum_k 0.5^k`` of OpenSimplex ``n`` seeded by ``seed``; (...) like x."""
    tables = resources.simplex_tables([seed])
    xs, ys = np.ravel(x)[None, :], np.ravel(y)[None, :]
    total, norm = np.zeros(xs.shape[1]), 0.0
    for k in range(octaves):
        f = 2.0**k / wavelength
        total += 0.5**k * resources.noise2(xs * f, ys * f, tables)[0]
        norm += 0.5**k
    return (total / norm).reshape(np.shape(x))


def edge_window(x: np.ndarray, y: np.ndarray, size: float, edge: float) -> np.ndarray:
    """1 inside, falling by a smoothstep to 0 over the outer ``edge`` m of the square |x|, |y| <= ``size``."""
    if edge <= 0.0:
        return np.ones(np.broadcast_shapes(np.shape(x), np.shape(y)))
    t = np.clip((size - np.maximum(np.abs(x), np.abs(y))) / edge, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def heights_of(cfg: TerrainConfig) -> tuple[np.ndarray, float]:
    """The heightfield of ``cfg``: (n, n) heights m on the grid of half-width ``size`` (returned, m)."""
    n = int(round(2.0 * cfg.size_m / cfg.grid_m)) + 1
    axis = np.linspace(-cfg.size_m, cfg.size_m, n)
    x, y = np.meshgrid(axis, axis)  # [row (y), column (x)]
    v = octave_noise(x, y, cfg.seed, cfg.wavelength_m, cfg.octaves)
    h = cfg.amplitude_m * np.clip((v + 1.0) / 2.0, 0.0, 1.0) * edge_window(x, y, cfg.size_m, cfg.edge_m)
    return h, cfg.size_m


@functools.cache
def ground_of(cfg: TerrainConfig) -> Ground:
    """The ground of a terrain config: ``FLAT`` when off, else its ``Heightfield`` (built once per config)."""
    if not cfg.enabled:
        return FLAT
    return Heightfield(*heights_of(cfg))


# ---------------------------------------------------------------------------------------------
# Vegetation.

@dataclass(frozen=True, eq=False)
class Vegetation:
    """Trees and shrubs: ``n`` ellipsoids (canopies, then shrubs) and the trees' cylinder trunks.

    Points are tested against them through a grid of ``cell`` m buckets (``inside``), each holding every
    shape whose footprint reaches into it.
    """

    centre: np.ndarray  # (n, 3) ellipsoid centres, world frame, m
    radii: np.ndarray  # (n, 3) semi-axes (x, y, z), m
    n_trees: int  # the first n_trees ellipsoids are canopies; trunk k belongs to canopy k
    trunk_base: np.ndarray  # (n_trees, 3) bottom centre of each trunk (below the ground), m
    trunk_top: np.ndarray  # (n_trees,) z of each trunk's top (inside its canopy), m
    trunk_radius: np.ndarray  # (n_trees,) m
    cell: float = 20.0  # m, bucket side
    origin: float = 0.0  # m, the buckets cover [origin, origin + cell * n_cells)^2
    buckets: np.ndarray | None = None  # (n_cells, n_cells, m) shape indices, -1 padded
    ground_z: np.ndarray | None = None  # (n,) m, the ground height under each shape's centre

    @property
    def n(self) -> int:
        return self.centre.shape[0]

    @functools.cached_property
    def reach(self) -> float:
        """m, the most any shape rises above the ground under its centre (0 with none)."""
        return float(np.max(self.centre[:, 2] + self.radii[:, 2] - self.ground_z)) if self.n else 0.0

    @functools.cached_property
    def bucket_top(self) -> np.ndarray:
        """(n_cells, n_cells) m, the highest point of any shape in each bucket (-inf in an empty one)."""
        tops = np.append(self.centre[:, 2] + self.radii[:, 2], -np.inf)  # index -1 (padding) -> -inf
        return tops[self.buckets].max(axis=-1)

    @functools.cached_property
    def top(self) -> float:
        """m, the highest point of any shape (0 with none)."""
        return float((self.centre[:, 2] + self.radii[:, 2]).max()) if self.n else 0.0

    def inside(self, pos: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(...) bool: points ``pos`` (..., 3) m within ``margin`` m of a canopy, shrub or trunk (shapes grown by
        ``margin``: a drone's radius)."""
        pos = np.asarray(pos, dtype=np.float64)
        out = np.zeros(pos.shape[:-1], bool)
        if self.n == 0:
            return out
        if margin > BUCKET_MARGIN:
            raise ValueError(f"Vegetation.inside: margin {margin} m is larger than the buckets' {BUCKET_MARGIN} m")
        k = self.buckets.shape[0]
        ij = np.floor((pos[..., :2] - self.origin) / self.cell).astype(np.int64)
        ok = np.all((ij >= 0) & (ij < k), axis=-1)
        if not ok.any():
            return out
        p = pos[ok]  # (m, 3)
        cand = self.buckets[ij[ok][:, 0], ij[ok][:, 1]]  # (m, B)
        valid = cand >= 0
        c = np.maximum(cand, 0)
        q = (p[:, None, :] - self.centre[c]) / (self.radii[c] + margin)  # (m, B, 3)
        hit = valid & (np.einsum("mbi,mbi->mb", q, q) <= 1.0)
        tree = valid & (cand < self.n_trees)
        t = np.minimum(c, max(self.n_trees - 1, 0))
        if self.n_trees:
            dxy = p[:, None, :2] - self.trunk_base[t, :2]
            hit |= tree & (np.einsum("mbi,mbi->mb", dxy, dxy) <= (self.trunk_radius[t] + margin) ** 2) & (
                p[:, None, 2] >= self.trunk_base[t, 2] - margin) & (p[:, None, 2] <= self.trunk_top[t] + margin)
        out[ok] = hit.any(axis=1)
        return out


NO_VEGETATION = Vegetation(np.zeros((0, 3)), np.zeros((0, 3)), 0, np.zeros((0, 3)), np.zeros(0), np.zeros(0))


def _sites(spacing: float, extent: float, cover: float, cfg: VegetationConfig, seed: int, stream: int
           ) -> tuple[np.ndarray, np.ndarray]:
    """Kept sites (k, 2) m of a jittered grid, and (k,) uniform size factors in [1 - jitter, 1 + jitter]."""
    n = max(int(2.0 * extent / spacing), 1)
    axis = -extent + spacing * (np.arange(n) + 0.5)
    x, y = (a.ravel() for a in np.meshgrid(axis, axis))
    rng = np.random.default_rng([seed, stream])
    u = rng.random((4, x.size))
    x = x + (u[0] - 0.5) * spacing
    y = y + (u[1] - 0.5) * spacing
    density = np.clip(cover + cfg.contrast * octave_noise(x, y, (seed + 1) % 2**63, cfg.wavelength_m, 1), 0.0, 1.0)
    keep = u[2] < density
    size = 1.0 + cfg.size_jitter * (2.0 * u[3][keep] - 1.0)
    return np.stack([x[keep], y[keep]], -1), size


def place_vegetation(cfg: VegetationConfig, ground: Ground, seed: int) -> Vegetation:
    """Trees and shrubs of ``cfg`` on ``ground``, from the seed ``seed`` (``terrain.seed``): same seed, same plants."""
    if not cfg.enabled:
        return NO_VEGETATION
    parts_c, parts_r = [], []
    n_trees = 0
    base = np.zeros((0, 3))
    top = radius = np.zeros(0)
    if cfg.tree_cover > 0.0:
        xy, s = _sites(cfg.tree_spacing_m, cfg.extent_m, cfg.tree_cover, cfg, seed, 1)
        z = ground.height(xy)
        half = cfg.canopy_half_height_m * s
        rad = cfg.canopy_radius_m * s
        bottom = z + cfg.trunk_height_m * s
        parts_c.append(np.column_stack([xy, bottom + half]))
        parts_r.append(np.column_stack([rad, rad, half]))
        n_trees = len(xy)
        base = np.column_stack([xy, z - 0.5])  # the trunk starts below the ground: no gap on a slope
        top = bottom + half  # up to the canopy's centre
        radius = cfg.trunk_radius_m * s
    if cfg.shrub_cover > 0.0:
        xy, s = _sites(cfg.shrub_spacing_m, cfg.extent_m, cfg.shrub_cover, cfg, seed, 2)
        half = cfg.shrub_half_height_m * s
        rad = cfg.shrub_radius_m * s
        parts_c.append(np.column_stack([xy, ground.height(xy) + 0.6 * half]))  # sunk a little into the ground
        parts_r.append(np.column_stack([rad, rad, half]))
    centre = np.concatenate(parts_c) if parts_c else np.zeros((0, 3))
    radii = np.concatenate(parts_r) if parts_r else np.zeros((0, 3))
    return _bucketed(Vegetation(centre, radii, n_trees, base, top, radius, ground_z=ground.height(centre[:, :2])))


def _bucketed(veg: Vegetation, cell: float = 20.0, margin: float = BUCKET_MARGIN) -> Vegetation:
    """``veg`` with its buckets: each shape in every cell its footprint (grown by ``margin`` m, the largest drone
    radius tested) overlaps."""
    if veg.n == 0:
        return veg
    reach = np.max(veg.radii[:, :2], axis=1) + margin  # (n,) m
    lo = float(np.min(veg.centre[:, :2] - reach[:, None])) - cell
    hi = float(np.max(veg.centre[:, :2] + reach[:, None])) + cell
    k = int(np.ceil((hi - lo) / cell))
    i0 = np.floor((veg.centre[:, :2] - reach[:, None] - lo) / cell).astype(np.int64)
    i1 = np.floor((veg.centre[:, :2] + reach[:, None] - lo) / cell).astype(np.int64)
    lists: dict[tuple[int, int], list[int]] = {}
    for s in range(veg.n):
        for i in range(i0[s, 0], i1[s, 0] + 1):
            for j in range(i0[s, 1], i1[s, 1] + 1):
                lists.setdefault((i, j), []).append(s)
    depth = max(len(v) for v in lists.values())
    buckets = np.full((k, k, depth), -1, np.int64)
    for (i, j), v in lists.items():
        buckets[i, j, :len(v)] = v
    return Vegetation(veg.centre, veg.radii, veg.n_trees, veg.trunk_base, veg.trunk_top, veg.trunk_radius, cell, lo,
                      buckets, veg.ground_z)


@functools.cache
def vegetation_of(terrain: TerrainConfig, cfg: VegetationConfig) -> Vegetation:
    """The vegetation of a config on its ground (built once per config pair)."""
    return place_vegetation(cfg, ground_of(terrain), terrain.seed)


# ---------------------------------------------------------------------------------------------
# Meshes of the vegetation (what the scene draws and rays hit).

ELLIPSOID_AROUND = 8  # vertices round each ring of an ellipsoid mesh
ELLIPSOID_RINGS = 4  # latitude bands
TRUNK_SIDES = 6


def _ellipsoid_template() -> tuple[np.ndarray, np.ndarray]:
    """Unit-sphere vertices (v, 3) (poles and rings) and triangles (f, 3), outward-facing."""
    nu, nv = ELLIPSOID_AROUND, ELLIPSOID_RINGS
    verts = [[0.0, 0.0, 1.0]]
    for i in range(1, nv):
        th = np.pi * i / nv
        for j in range(nu):
            ph = 2.0 * np.pi * j / nu
            verts.append([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)])
    verts.append([0.0, 0.0, -1.0])
    bottom = len(verts) - 1

    def ring(i, j):
        return 1 + (i - 1) * nu + j % nu

    faces = []
    for j in range(nu):
        faces.append([0, ring(1, j), ring(1, j + 1)])
        faces.append([bottom, ring(nv - 1, j + 1), ring(nv - 1, j)])
    for i in range(1, nv - 1):
        for j in range(nu):
            faces.append([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)])
            faces.append([ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)])
    return np.array(verts), np.array(faces, np.int64)


def ellipsoid_inradius() -> float:
    """The radius of the largest sphere about the centre inside the unit sphere's polyhedron (``_ellipsoid_template``,
    convex: its vertices lie on the sphere): each canopy's and shrub's mesh holds its ellipsoid scaled by this."""
    v, f = _ellipsoid_template()
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    normal = np.cross(b - a, c - a)
    return float(np.min(np.abs(np.einsum("fi,fi->f", normal, a)) / np.linalg.norm(normal, axis=1)))


def _cylinder_template() -> tuple[np.ndarray, np.ndarray]:
    """Unit cylinder (radius 1, z in [0, 1]) vertices and triangles, capped."""
    n = TRUNK_SIDES
    ang = 2.0 * np.pi * np.arange(n) / n
    ring = np.column_stack([np.cos(ang), np.sin(ang)])
    verts = np.vstack([np.column_stack([ring, np.zeros(n)]), np.column_stack([ring, np.ones(n)]),
                       [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]])
    faces = []
    for j in range(n):
        a, b = j, (j + 1) % n
        faces += [[a, b, n + b], [a, n + b, n + a], [2 * n, b, a], [2 * n + 1, n + a, n + b]]
    return verts, np.array(faces, np.int64)


def _instances(template: tuple[np.ndarray, np.ndarray], scale: np.ndarray, offset: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """The template mesh scaled (k, 3) and moved (k, 3): vertices (k v, 3), triangles (k f, 3)."""
    v, f = template
    verts = (v[None] * scale[:, None, :] + offset[:, None, :]).reshape(-1, 3)
    faces = (f[None] + v.shape[0] * np.arange(len(scale))[:, None, None]).reshape(-1, 3)
    return verts, faces


FOLIAGE_U, BARK_U = 0.25, 0.75  # texture u of foliage and bark vertices (the vegetation texture's two texels)


def vegetation_mesh(veg: Vegetation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One mesh of every canopy and shrub ellipsoid and every trunk (one traversal of MuJoCo's bounding-volume tree
    per ray): vertices (v, 3) m world frame, triangles (f, 3), and per-vertex texture u (v,) (``FOLIAGE_U``,
    ``BARK_U``) that colours foliage and bark."""
    verts, faces = _instances(_ellipsoid_template(), veg.radii, veg.centre)
    u = np.full(len(verts), FOLIAGE_U)
    if veg.n_trees:
        height = veg.trunk_top - veg.trunk_base[:, 2]
        scale = np.column_stack([veg.trunk_radius, veg.trunk_radius, height])
        tv, tf = _instances(_cylinder_template(), scale, veg.trunk_base)
        verts, faces = np.vstack([verts, tv]), np.vstack([faces, tf + len(verts)])
        u = np.concatenate([u, np.full(len(tv), BARK_U)])
    return verts, faces, u


def collided(pos: np.ndarray, ground: Ground, vegetation: Vegetation, radius: float,
             ground_z: np.ndarray | None = None) -> np.ndarray:
    """(...) bool: drones at ``pos`` (..., 3) world frame, m, of collision radius ``radius`` m touch the ground
    (their height above it is below ``radius``) or a tree or shrub (``Vegetation.inside`` grown by ``radius``).
    ``ground_z``: (...) the ground's height under them, m, if already known."""
    height = pos[..., 2] - (ground.height(pos[..., :2]) if ground_z is None else ground_z)  # (...) m above it
    hit = height < radius
    near = height < vegetation.reach + radius  # only these can touch a plant
    if near.any():
        hit[near] |= vegetation.inside(pos[near], radius)
    return hit
