"""Resource map and points of interest, as pure functions over batched arrays.

Each environment (one row of every batched array) has its own seed. The map is two octaves of
OpenSimplex 2-D noise: ``noise2`` below is a numpy port of ``opensimplex`` 0.4.5.1 (Kurt Spencer's
original OpenSimplex, not OpenSimplex2) and equals ``opensimplex.OpenSimplex(seed).noise2(x, y)``
to rounding (``tests/test_resources.py`` holds it so), evaluated for all rows and points at once.

From the noise value ``val = n(x / L, y / L) + w * n(2 x / L, 2 y / L)`` the raw map value is
``p_raw = (val + 1.5) / 3`` and the encounter probability ``p = clip(scale * p_raw + offset, 0, 1)``;
with the defaults ``p`` lies in [0, 0.2] and is 0 on about half of the map. Points of interest are
the local maxima of ``p`` sampled on a regular grid.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.ndimage import maximum_filter

# Constants of opensimplex 0.4.5.1 (opensimplex/constants.py), as the package spells them.
STRETCH_CONSTANT2 = -0.211324865405187  # (1 / sqrt(2 + 1) - 1) / 2
SQUISH_CONSTANT2 = 0.366025403784439  # (sqrt(2 + 1) - 1) / 2
NORM_CONSTANT2 = 47.0
GRADIENTS2 = np.array([5, 2, 2, 5, -5, 2, -2, 5, 5, -2, 2, -5, -5, -2, -2, -5], dtype=np.int64)

# The package's seeding: a 64-bit linear congruential generator (Knuth's MMIX constants).
LCG_MULTIPLIER = 6364136223846793005
LCG_INCREMENT = 1442695040888963407
TABLE_SIZE = 256


def _lcg_step(state: np.ndarray) -> np.ndarray:
    """One step of the seeding generator, (n_seeds,) uint64 -> (n_seeds,) uint64, wrapping mod 2**64."""
    return state * np.uint64(LCG_MULTIPLIER) + np.uint64(LCG_INCREMENT)


def _table_one(seed: int) -> list[int]:
    """``simplex_tables`` for one seed with Python integers (same arithmetic, mod 2**64)."""
    mask = 2**64 - 1
    state = seed & mask
    for _ in range(3):
        state = (state * LCG_MULTIPLIER + LCG_INCREMENT) & mask
    source = list(range(TABLE_SIZE))
    perm = [0] * TABLE_SIZE
    for i in range(TABLE_SIZE - 1, -1, -1):
        state = (state * LCG_MULTIPLIER + LCG_INCREMENT) & mask
        signed = state - 2**64 if state >= 2**63 else state
        r = (signed + 31) % (i + 1)
        perm[i] = source[r]
        source[r] = source[i]
    return perm


def simplex_tables(seeds: npt.ArrayLike) -> np.ndarray:
    """Permutation tables of ``opensimplex.OpenSimplex(seed)``, one row per seed.

    Replicates ``opensimplex.internals._init``: its ``c_int64`` overflow is the same as uint64
    wraparound, and its ``(seed + 31) % (i + 1)`` (a Python int on the signed 64-bit state) is
    computed as ``((state mod (i + 1)) + 31) mod (i + 1)`` so that nothing overflows. The package's
    second table, ``perm_grad_index3``, serves 3-D noise only and is not built.

    Args:
      seeds: (n_seeds,) integers, any Python int (reduced mod 2**64 as the package's overflow does).

    Returns:
      (n_seeds, 256) int64, a permutation of 0..255 in each row.
    """
    seeds = np.atleast_1d(np.asarray(seeds, dtype=object))
    if seeds.size <= 4:  # a reset seeds one env: plain integers beat 256 small numpy calls
        return np.array([_table_one(int(s)) for s in seeds], dtype=np.int64).reshape(seeds.size, TABLE_SIZE)
    state = np.array([int(s) % 2**64 for s in seeds], dtype=np.uint64)
    for _ in range(3):
        state = _lcg_step(state)
    rows = np.arange(state.size)
    source = np.tile(np.arange(TABLE_SIZE, dtype=np.int64), (state.size, 1))
    perm = np.zeros((state.size, TABLE_SIZE), dtype=np.int64)
    for i in range(TABLE_SIZE - 1, -1, -1):
        state = _lcg_step(state)
        signed = state.view(np.int64)
        r = (signed % (i + 1) + 31) % (i + 1)
        perm[:, i] = source[rows, r]
        source[rows, r] = source[:, i]
    return perm


def _extrapolate(
    perm: np.ndarray, xsv: np.ndarray, ysv: np.ndarray, dx: np.ndarray, dy: np.ndarray
) -> np.ndarray:
    """Gradient dot offset at lattice vertices, every array (n_seeds, n); ``perm`` (n_seeds, 256)."""
    inner = np.take_along_axis(perm, xsv & 0xFF, axis=1)
    index = np.take_along_axis(perm, (inner + ysv) & 0xFF, axis=1) & 0x0E
    return GRADIENTS2[index] * dx + GRADIENTS2[index + 1] * dy


def _contribution(
    perm: np.ndarray, xsv: np.ndarray, ysv: np.ndarray, dx: np.ndarray, dy: np.ndarray
) -> np.ndarray:
    """One vertex's attenuated contribution (0 outside its radius), every array (n_seeds, n)."""
    attn = 2 - dx * dx - dy * dy
    attn2 = attn * attn
    return np.where(attn > 0, attn2 * attn2 * _extrapolate(perm, xsv, ysv, dx, dy), 0.0)


def noise2(x: np.ndarray, y: np.ndarray, tables: np.ndarray) -> np.ndarray:
    """OpenSimplex 2-D noise, row ``i`` evaluated with ``tables[i]``.

    Same operations in the same order as ``opensimplex.internals._noise2``, with the branches on
    the point's position in its rhombus taken by ``np.where``.

    Args:
      x, y: (n_seeds, ...) noise coordinates (world coordinates divided by a wavelength).
      tables: (n_seeds, 256) from ``simplex_tables``.

    Returns:
      (n_seeds, ...) noise in about [-1, 1].
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    shape = np.broadcast_shapes(x.shape, y.shape)
    x = np.broadcast_to(x, shape).reshape(shape[0], -1)
    y = np.broadcast_to(y, shape).reshape(shape[0], -1)
    sq = SQUISH_CONSTANT2

    stretch_offset = (x + y) * STRETCH_CONSTANT2
    xs = x + stretch_offset
    ys = y + stretch_offset
    xsb_f = np.floor(xs)
    ysb_f = np.floor(ys)
    squish_offset = (xsb_f + ysb_f) * sq
    xins = xs - xsb_f
    yins = ys - ysb_f
    in_sum = xins + yins
    dx0 = x - (xsb_f + squish_offset)
    dy0 = y - (ysb_f + squish_offset)
    xsb = xsb_f.astype(np.int64)
    ysb = ysb_f.astype(np.int64)

    value = _contribution(tables, xsb + 1, ysb, dx0 - 1 - sq, dy0 - 0 - sq)
    value = value + _contribution(tables, xsb, ysb + 1, dx0 - 0 - sq, dy0 - 1 - sq)

    lower = in_sum <= 1  # inside the triangle at (0, 0); else the one at (1, 1)
    x_gt_y = xins > yins
    z_low = 1 - in_sum
    z_high = 2 - in_sum
    far_low = (z_low > xins) | (z_low > yins)
    far_high = (z_high < xins) | (z_high < yins)

    low_ext = (
        np.where(far_low, np.where(x_gt_y, xsb + 1, xsb - 1), xsb + 1),
        np.where(far_low, np.where(x_gt_y, ysb - 1, ysb + 1), ysb + 1),
        np.where(far_low, np.where(x_gt_y, dx0 - 1, dx0 + 1), dx0 - 1 - 2 * sq),
        np.where(far_low, np.where(x_gt_y, dy0 + 1, dy0 - 1), dy0 - 1 - 2 * sq),
    )
    high_ext = (
        np.where(far_high, np.where(x_gt_y, xsb + 2, xsb + 0), xsb),
        np.where(far_high, np.where(x_gt_y, ysb + 0, ysb + 2), ysb),
        np.where(far_high, np.where(x_gt_y, dx0 - 2 - 2 * sq, dx0 + 0 - 2 * sq), dx0),
        np.where(far_high, np.where(x_gt_y, dy0 + 0 - 2 * sq, dy0 - 2 - 2 * sq), dy0),
    )
    ext = [np.where(lower, lo, hi) for lo, hi in zip(low_ext, high_ext, strict=True)]
    base = (
        np.where(lower, xsb, xsb + 1),
        np.where(lower, ysb, ysb + 1),
        np.where(lower, dx0, dx0 - 1 - 2 * sq),
        np.where(lower, dy0, dy0 - 1 - 2 * sq),
    )
    value = value + _contribution(tables, *base)
    value = value + _contribution(tables, *ext)
    return (value / NORM_CONSTANT2).reshape(shape)


def raw_value(
    xy: np.ndarray, tables: np.ndarray, wavelength: float = 200.0, octave2_weight: float = 0.5
) -> np.ndarray:
    """Raw map value ``(n(x/L, y/L) + w n(2x/L, 2y/L) + 1.5) / 3``, roughly in [0, 1].

    Args:
      xy: (n_seeds, ..., 2) world frame, m.
      tables: (n_seeds, 256) from ``simplex_tables``.
      wavelength: L, m, of the first octave.
      octave2_weight: w, weight of the second octave (half the wavelength).

    Returns:
      (n_seeds, ...) raw value.
    """
    xy = np.asarray(xy, dtype=np.float64)
    x, y = xy[..., 0], xy[..., 1]
    val = noise2(x / wavelength, y / wavelength, tables)
    val = val + octave2_weight * noise2(2 * x / wavelength, 2 * y / wavelength, tables)
    return (val + 1.5) / 3


def encounter_probability(
    xy: np.ndarray,
    tables: np.ndarray,
    wavelength: float = 200.0,
    octave2_weight: float = 0.5,
    scale: float = 0.4,
    offset: float = -0.2,
) -> np.ndarray:
    """Encounter probability ``clip(scale * p_raw + offset, 0, 1)``; in [0, 0.2] with the defaults.

    Args:
      xy: (n_seeds, ..., 2) world frame, m.
      tables: (n_seeds, 256) from ``simplex_tables``.
      wavelength, octave2_weight: as in ``raw_value``.
      scale, offset: affine map from the raw value to the probability.

    Returns:
      (n_seeds, ...) probability.
    """
    p_raw = raw_value(xy, tables, wavelength, octave2_weight)
    return np.clip(scale * p_raw + offset, 0.0, 1.0)


def grid_axis(half_width: float, grid: float = 5.0) -> np.ndarray:
    """Grid coordinates ``-half_width + grid * k``, k in range(int(2 half_width / grid)); (n_cells,) m."""
    return -half_width + grid * np.arange(int(2 * half_width / grid))


def filter_cells(filter_size_m: float = 250.0, grid: float = 5.0) -> int:
    """Side of the local-maximum window in cells: ``int(filter_size_m / grid)``, made odd by adding one."""
    size = int(filter_size_m / grid)
    return size + 1 if size % 2 == 0 else size


def probability_grid(
    tables: np.ndarray,
    half_width: float,
    grid: float = 5.0,
    wavelength: float = 200.0,
    octave2_weight: float = 0.5,
    scale: float = 0.4,
    offset: float = -0.2,
) -> tuple[np.ndarray, np.ndarray]:
    """Encounter probability on the regular grid over [-half_width, half_width)^2.

    Returns:
      p: (n_seeds, n_cells, n_cells), indexed ``[seed, iy, ix]``.
      xy: (n_cells, n_cells, 2) world frame, m, the sample points, indexed ``[iy, ix]``.
    """
    axis = grid_axis(half_width, grid)
    gx, gy = np.meshgrid(axis, axis, indexing="xy")
    xy = np.stack([gx, gy], axis=-1)
    batched = np.broadcast_to(xy, (tables.shape[0], *xy.shape))
    p = encounter_probability(batched, tables, wavelength, octave2_weight, scale, offset)
    return p, xy


def extract_pois(
    tables: np.ndarray,
    half_width: float,
    grid: float = 5.0,
    filter_size_m: float = 250.0,
    min_p: float = 0.01,
    max_pois: int | None = None,
    wavelength: float = 200.0,
    octave2_weight: float = 0.5,
    scale: float = 0.4,
    offset: float = -0.2,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points of interest: local maxima of the encounter probability on a grid, best first.

    A cell is a POI when its ``p`` equals the maximum over the ``filter_cells`` square window
    centred on it and ``p >= min_p``. The window is cut at the map border
    (``maximum_filter(mode="constant", cval=-inf)``; ``mode="nearest"`` would give the same maxima,
    since the replicated border cells already lie in the window). Plateaus are kept: neighbouring
    cells whose ``p`` ties the window maximum exactly are all POIs. POIs are sorted by ``p``
    descending; exact ties keep row-major cell order (y, then x).

    Args:
      tables: (n_seeds, 256) from ``simplex_tables``.
      half_width: m, the map is [-half_width, half_width)^2.
      grid: m, sample spacing.
      filter_size_m: m, side of the local-maximum window (``filter_cells`` cells).
      min_p: smallest probability of a POI.
      max_pois: if given, the number of rows P kept per seed (highest first, padded to it).
      wavelength, octave2_weight, scale, offset: map parameters, as in ``encounter_probability``.

    Returns:
      pois: (n_seeds, P, 2) world frame, m; NaN in padding rows.
      values: (n_seeds, P) probability at each POI; 0 in padding rows.
      count: (n_seeds,) int64, valid rows per seed (at most P).
      P is the largest count over seeds, or ``max_pois`` if given.
    """
    p, xy = probability_grid(tables, half_width, grid, wavelength, octave2_weight, scale, offset)
    size = filter_cells(filter_size_m, grid)
    local_max = maximum_filter(p, size=(1, size, size), mode="constant", cval=-np.inf)
    is_poi = (p == local_max) & (p >= min_p)
    n_seeds = p.shape[0]
    flat_p = p.reshape(n_seeds, -1)
    flat_poi = is_poi.reshape(n_seeds, -1)
    total = flat_poi.sum(axis=1)
    width = int(total.max(initial=0)) if max_pois is None else max_pois
    order = np.argsort(np.where(flat_poi, -flat_p, np.inf), axis=1, kind="stable")[:, :width]
    count = np.minimum(total, width).astype(np.int64)
    valid = np.arange(width)[None, :] < count[:, None]
    values = np.where(valid, np.take_along_axis(flat_p, order, axis=1), 0.0)
    pois = np.where(valid[..., None], xy.reshape(-1, 2)[order], np.nan)
    return pois, values, count
