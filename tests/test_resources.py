"""The numpy OpenSimplex port against the ``opensimplex`` package, and the map and POI properties."""

from __future__ import annotations

import numpy as np
import opensimplex
import pytest

from wildsim.world.resources import (
    encounter_probability,
    extract_pois,
    filter_cells,
    grid_axis,
    noise2,
    raw_value,
    simplex_tables,
)

SEEDS = [0, 42, 2**63 - 1, -(2**63), -7, 123456789012345]
HALF_WIDTH = 300.0
GRID = 5.0


def _points(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(n,) x and y: small and negative coordinates, large ones (|c| up to 1e4), and lattice corners."""
    x = np.concatenate([rng.uniform(-3, 3, n), rng.uniform(-1e4, 1e4, n), [0.0, 1.0, -1.0, 0.5, 1e4]])
    y = np.concatenate([rng.uniform(-3, 3, n), rng.uniform(-1e4, 1e4, n), [0.0, 0.0, -1.0, 0.5, -1e4]])
    return x, y


def _reference(seed: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The package's noise at each point, (n,)."""
    gen = opensimplex.OpenSimplex(seed)
    return np.array([gen.noise2(float(a), float(b)) for a, b in zip(x, y, strict=True)])


def test_tables_match_package() -> None:
    tables = simplex_tables(SEEDS)
    assert tables.shape == (len(SEEDS), 256)
    for seed, row in zip(SEEDS, tables, strict=True):
        np.testing.assert_array_equal(row, opensimplex.OpenSimplex(seed)._perm)


def test_tables_accept_numpy_int64() -> None:
    seeds = np.array([0, 42, 2**63 - 1], dtype=np.int64)
    np.testing.assert_array_equal(simplex_tables(seeds), simplex_tables([0, 42, 2**63 - 1]))


def test_noise2_matches_package() -> None:
    rng = np.random.default_rng(1)
    x, y = _points(rng, 150)
    tables = simplex_tables(SEEDS)
    xb = np.tile(x, (len(SEEDS), 1))
    yb = np.tile(y, (len(SEEDS), 1))
    got = noise2(xb, yb, tables)
    assert got.shape == xb.shape
    for i, seed in enumerate(SEEDS):
        np.testing.assert_allclose(got[i], _reference(seed, x, y), rtol=0, atol=1e-12)


def test_noise2_rows_use_their_own_table() -> None:
    rng = np.random.default_rng(2)
    x, y = rng.uniform(-50, 50, (2, len(SEEDS), 64))
    batched = noise2(x, y, simplex_tables(SEEDS))
    for i, seed in enumerate(SEEDS):
        single = noise2(x[i : i + 1], y[i : i + 1], simplex_tables([seed]))
        np.testing.assert_array_equal(batched[i], single[0])
        np.testing.assert_allclose(batched[i], _reference(seed, x[i], y[i]), rtol=0, atol=1e-12)


def test_raw_value_is_two_octaves_of_package_noise() -> None:
    rng = np.random.default_rng(3)
    xy = rng.uniform(-2000, 2000, (1, 40, 2))
    wavelength, weight = 150.0, 0.3
    got = raw_value(xy, simplex_tables([42]), wavelength=wavelength, octave2_weight=weight)
    x, y = xy[0, :, 0], xy[0, :, 1]
    val = _reference(42, x / wavelength, y / wavelength)
    val = val + weight * _reference(42, 2 * x / wavelength, 2 * y / wavelength)
    np.testing.assert_allclose(got[0], (val + 1.5) / 3, rtol=0, atol=1e-12)


def test_encounter_probability_range_and_zero_fraction() -> None:
    """p in [0, 0.2]; over a 20 km square the zero fraction lies in [0.3, 0.7] for each seed."""
    rng = np.random.default_rng(4)
    xy = rng.uniform(-10_000, 10_000, (4, 20_000, 2))
    p = encounter_probability(xy, simplex_tables([0, 1, 42, 2**63 - 1]))
    assert p.shape == (4, 20_000)
    assert p.min() >= 0.0 and p.max() <= 0.2
    zero_fraction = (p == 0).mean(axis=1)
    assert np.all((zero_fraction > 0.3) & (zero_fraction < 0.7)), zero_fraction


def test_filter_cells_is_odd() -> None:
    assert filter_cells(250.0, 5.0) == 51
    assert filter_cells(245.0, 5.0) == 49
    assert filter_cells(10.0, 5.0) == 3


def test_grid_axis() -> None:
    axis = grid_axis(400.0, 5.0)
    assert axis.shape == (160,)
    assert axis[0] == -400.0 and axis[-1] == 395.0


@pytest.fixture(scope="module")
def batch() -> dict[str, np.ndarray]:
    seeds = [0, 42, 2**63 - 1]
    tables = simplex_tables(seeds)
    pois, values, count = extract_pois(tables, HALF_WIDTH, grid=GRID)
    axis = grid_axis(HALF_WIDTH, GRID)
    gx, gy = np.meshgrid(axis, axis, indexing="xy")
    xy = np.broadcast_to(np.stack([gx, gy], axis=-1), (len(seeds), *gx.shape, 2))
    p_grid = encounter_probability(xy, tables)
    return {"seeds": seeds, "tables": tables, "pois": pois, "values": values, "count": count, "p": p_grid}


def test_pois_shapes_and_padding(batch: dict[str, np.ndarray]) -> None:
    pois, values, count = batch["pois"], batch["values"], batch["count"]
    n_seeds, width = values.shape
    assert pois.shape == (n_seeds, width, 2) and count.shape == (n_seeds,)
    assert width == count.max() and np.all(count > 0)
    for i in range(n_seeds):
        assert np.all(np.isnan(pois[i, count[i] :])) and np.all(values[i, count[i] :] == 0)
        assert not np.any(np.isnan(pois[i, : count[i]]))


def test_pois_are_sorted_window_maxima(batch: dict[str, np.ndarray]) -> None:
    """Each POI's p is at least p at every grid point of its 51 x 51 cell window (checked directly)."""
    half = filter_cells(250.0, GRID) // 2
    for i in range(len(batch["seeds"])):
        n = batch["count"][i]
        pois, values, p = batch["pois"][i, :n], batch["values"][i, :n], batch["p"][i]
        assert np.all(np.diff(values) <= 0)
        assert np.all(values >= 0.01)
        assert np.all((pois >= -HALF_WIDTH) & (pois < HALF_WIDTH))
        cells = np.rint((pois + HALF_WIDTH) / GRID).astype(int)
        np.testing.assert_allclose(pois, -HALF_WIDTH + GRID * cells, rtol=0, atol=1e-9)
        for (ix, iy), value in zip(cells, values, strict=True):
            assert value == p[iy, ix]
            window = p[max(iy - half, 0) : iy + half + 1, max(ix - half, 0) : ix + half + 1]
            assert value >= window.max()


def test_every_window_maximum_is_found(batch: dict[str, np.ndarray]) -> None:
    """Conversely, every grid cell above min_p that is its window's maximum is a POI."""
    half = filter_cells(250.0, GRID) // 2
    p = batch["p"][0]
    expected = set()
    for iy in range(p.shape[0]):
        for ix in range(p.shape[1]):
            window = p[max(iy - half, 0) : iy + half + 1, max(ix - half, 0) : ix + half + 1]
            if p[iy, ix] >= 0.01 and p[iy, ix] == window.max():
                expected.add((ix, iy))
    n = batch["count"][0]
    cells = np.rint((batch["pois"][0, :n] + HALF_WIDTH) / GRID).astype(int)
    assert {(int(ix), int(iy)) for ix, iy in cells} == expected


def test_plateaus_are_kept() -> None:
    """With min_p = 0, the zero-valued POIs are exactly the cells whose whole window is 0 (ties kept)."""
    half_width = 150.0
    tables = simplex_tables([0])
    pois, values, count = extract_pois(tables, half_width, grid=GRID, min_p=0.0)
    axis = grid_axis(half_width, GRID)
    gx, gy = np.meshgrid(axis, axis, indexing="xy")
    p = encounter_probability(np.stack([gx, gy], axis=-1)[None], tables)[0]
    half = filter_cells(250.0, GRID) // 2
    expected = {
        (ix, iy)
        for iy in range(p.shape[0])
        for ix in range(p.shape[1])
        if p[max(iy - half, 0) : iy + half + 1, max(ix - half, 0) : ix + half + 1].max() == 0
    }
    n = count[0]
    zero_rows = values[0, :n] == 0
    cells = np.rint((pois[0, :n][zero_rows] + half_width) / GRID).astype(int)
    assert len(expected) > 1
    assert {(int(ix), int(iy)) for ix, iy in cells} == expected
    assert np.all(zero_rows[np.argmax(zero_rows) :])


def test_pois_batched_rows_equal_single_seed(batch: dict[str, np.ndarray]) -> None:
    for i, seed in enumerate(batch["seeds"]):
        pois, values, count = extract_pois(simplex_tables([seed]), HALF_WIDTH, grid=GRID)
        n = batch["count"][i]
        assert count[0] == n
        np.testing.assert_array_equal(pois[0], batch["pois"][i, :n])
        np.testing.assert_array_equal(values[0], batch["values"][i, :n])


def test_max_pois_truncates_to_the_highest(batch: dict[str, np.ndarray]) -> None:
    k = 3
    pois, values, count = extract_pois(batch["tables"], HALF_WIDTH, grid=GRID, max_pois=k)
    assert pois.shape == (len(batch["seeds"]), k, 2)
    np.testing.assert_array_equal(count, np.minimum(batch["count"], k))
    np.testing.assert_array_equal(values, batch["values"][:, :k])
    np.testing.assert_array_equal(pois, batch["pois"][:, :k])
    wide = batch["count"].max() + 5
    pois, values, count = extract_pois(batch["tables"], HALF_WIDTH, grid=GRID, max_pois=wide)
    assert values.shape[1] == wide and np.all(np.isnan(pois[:, -5:])) and np.all(values[:, -5:] == 0)


def test_pois_deterministic_and_seed_dependent(batch: dict[str, np.ndarray]) -> None:
    pois, values, count = extract_pois(batch["tables"], HALF_WIDTH, grid=GRID)
    np.testing.assert_array_equal(pois, batch["pois"])
    np.testing.assert_array_equal(values, batch["values"])
    np.testing.assert_array_equal(count, batch["count"])
    first = batch["pois"][:, 0]
    assert not np.allclose(first[0], first[1]) and not np.allclose(first[1], first[2])
