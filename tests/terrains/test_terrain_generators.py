"""Every generator: pure, seeded, frozen, on the documented grid and range."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from coevo.terrains import CELL, SIZE_X, SIZE_Y, TERRAINS, TerrainData, make_terrain
from coevo.terrains import hills, rough
from coevo.terrains.common import NCOL, NROW, grid_x, grid_y

FIELDS = {
    "rough": dict(block_size=2, floor_height=0.4),
    "hills": dict(scale=10.0, floor_height=2.4),
}


@pytest.mark.parametrize("kind", sorted(FIELDS))
def test_same_seed_same_heights_bit_for_bit(kind):
    gen = TERRAINS.get(kind)
    a = gen(**FIELDS[kind], seed=5)
    b = gen(**FIELDS[kind], seed=5)
    assert a is not b
    assert a.heights.tobytes() == b.heights.tobytes()
    assert a.name == b.name


@pytest.mark.parametrize("kind", sorted(FIELDS))
def test_different_seed_different_heights(kind):
    gen = TERRAINS.get(kind)
    a = gen(**FIELDS[kind], seed=0).heights
    b = gen(**FIELDS[kind], seed=1).heights
    assert np.mean(a != b) > 0.9


@pytest.mark.parametrize("kind", sorted(FIELDS))
@pytest.mark.parametrize("floor_height", [0.1, 0.7, 3.8])
def test_shape_size_and_exact_range(kind, floor_height):
    data = TERRAINS.get(kind)(**{**FIELDS[kind], "floor_height": floor_height}, seed=2)
    assert data.heights.shape == (NROW, NCOL) == (801, 801)
    assert data.heights.dtype == np.float64
    assert data.heights.min() == 0.0
    assert data.heights.max() == floor_height  # exactly, not approximately
    assert data.elevation == floor_height
    assert (data.size_x, data.size_y) == (SIZE_X, SIZE_Y)
    assert not data.heights.flags.writeable
    assert data.kind == kind
    assert data.params == {**FIELDS[kind], "floor_height": floor_height, "seed": 2}


def test_grid_spacing_is_the_documented_cell():
    assert np.allclose(np.diff(grid_x()), CELL)
    assert np.allclose(np.diff(grid_y()), CELL)
    assert grid_x()[0] == -SIZE_X and grid_x()[-1] == SIZE_X
    assert grid_y()[0] == -SIZE_Y and grid_y()[-1] == SIZE_Y
    assert 0.0 in grid_x() and 0.0 in grid_y()  # a grid point under the spawn


@pytest.mark.parametrize("angle", np.linspace(0, 2 * np.pi, 16, endpoint=False))
def test_field_holds_a_three_metre_per_second_episode_in_any_direction(angle):
    """3 m/s x 1000 steps x 0.05 s = 150 m in any direction, plus room for the legs."""
    travel = 3.0 * 1000 * 5 * 0.01
    data = make_terrain("hills:scale=10,floor_height=2.4")
    reach = 0.25 + 0.2 + 1.5 + 1.5  # torso radius, hip segment, longest legs
    x, y = (travel + reach) * np.cos(angle), (travel + reach) * np.sin(angle)
    assert data.contains(x, y)
    assert not data.contains(SIZE_X + 0.01, 0.0)
    assert not data.contains(0.0, -SIZE_Y - 0.01)
    assert data.contains(np.array([0.0, 400.0]), np.array([0.0, 0.0])).tolist() == [True, False]


def test_flat_is_ant_v5_floor():
    data = make_terrain("flat")
    assert data.is_plane and data.heights is None
    assert (data.size_x, data.size_y) == (40.0, 40.0)
    assert data.name == "flat" and data.kind == "flat" and data.params == {}
    assert data.elevation == 0.0
    assert data.contains(1000.0, -1000.0)  # a MuJoCo plane is infinite for collision


@pytest.mark.parametrize("block_size", [1, 2, 3, 4, 7])
def test_rough_is_constant_on_blocks_and_changes_between_them(block_size):
    h = rough.rough_heights(block_size=block_size, floor_height=0.5, seed=3)
    i = np.arange(NROW) // block_size * block_size
    j = np.arange(NCOL) // block_size * block_size
    assert np.array_equal(h, h[np.ix_(i, j)])  # every point equals its block's corner
    corners = h[::block_size, ::block_size]
    # continuous uniform heights: neighbouring blocks (almost) never tie
    assert np.mean(np.diff(corners, axis=1) != 0) > 0.999
    # uniform: the block heights fill [0, floor_height] evenly
    counts, _ = np.histogram(corners, bins=5, range=(0, 0.5))
    assert counts.min() > 0.8 * corners.size / 5


def test_rough_same_seed_same_layout_at_every_floor_height():
    low = rough.rough_heights(block_size=2, floor_height=0.2, seed=0)
    high = rough.rough_heights(block_size=2, floor_height=0.8, seed=0)
    assert np.allclose(high, 4 * low)


def test_perlin_is_zero_on_the_lattice_and_bounded():
    perm = np.random.default_rng(0).permutation(hills.TABLE)
    lattice = np.arange(-5.0, 40.0)
    assert np.all(hills.perlin(lattice, lattice, perm) == 0.0)
    x = np.linspace(-3, 20, 701)
    values = hills.perlin(x, x, perm)
    assert np.abs(values).max() <= np.sqrt(0.5) + 1e-12
    assert values.std() > 0.1


def test_perlin_is_continuous_across_lattice_cells():
    perm = np.random.default_rng(1).permutation(hills.TABLE)
    eps = 1e-7
    x = np.array([3.0 - eps, 3.0 + eps, 7.0 - eps, 7.0 + eps])
    y = np.array([0.37, 5.5, 11.0 - eps, 11.0 + eps])
    v = hills.perlin(x, y, perm)
    assert np.abs(np.diff(v, axis=1)[:, ::2]).max() < 1e-5
    assert np.abs(np.diff(v, axis=0)[2]).max() < 1e-5


def test_fade_is_perlins_quintic():
    t = np.linspace(0, 1, 11)
    assert np.allclose(hills.fade(t), 6 * t**5 - 15 * t**4 + 10 * t**3)
    assert hills.fade(np.array(0.0)) == 0.0 and hills.fade(np.array(1.0)) == 1.0


def test_hills_larger_scale_is_smoother():
    """Mean slope between neighbouring points falls as scale grows (same range)."""
    slopes = []
    for scale in (5, 10, 15, 20):
        h = hills.hills_heights(scale=scale, floor_height=3.0, seed=0)
        slopes.append(np.abs(np.diff(h, axis=1)).mean() / CELL)
    assert all(a > b for a, b in zip(slopes, slopes[1:])), slopes
    assert slopes[0] > 1.8 * slopes[-1]


def _lag_correlation(h: np.ndarray, cells: int) -> float:
    return float(np.corrcoef(h[:, :-cells].ravel(), h[:, cells:].ravel())[0, 1])


@pytest.mark.parametrize("scale", [5, 10, 20])
def test_hills_scale_is_the_feature_size_in_metres(scale):
    """Heights correlate at a quarter of ``scale`` metres and not at twice it."""
    h = hills.hills_heights(scale=scale, floor_height=2.4, seed=0)
    assert _lag_correlation(h, round(scale / 4 / CELL)) > 0.5
    assert abs(_lag_correlation(h, round(2 * scale / CELL))) < 0.2
    assert np.abs(np.diff(h, axis=1)).max() < 0.2 * 2.4  # no cliffs


def test_rough_blocks_are_uncorrelated():
    h = rough.rough_heights(block_size=1, floor_height=0.4, seed=0)
    assert abs(_lag_correlation(h, 1)) < 0.05


def test_hills_octaves_stop_at_two_cells():
    assert hills.octave_periods(5) == [5.0, 2.5, 1.25]
    assert hills.octave_periods(20) == [20.0, 10.0, 5.0, 2.5, 1.25]
    assert hills.octave_periods(1) == [1.0]


def test_hills_same_seed_same_pattern_magnified():
    """Scale 20 is scale 10 magnified twice about the field's corner (octaves
    share their lattices), up to the one extra fine octave that scale 20 keeps."""
    h10 = hills.hills_heights(scale=10, floor_height=1.0, seed=4)
    h20 = hills.hills_heights(scale=20, floor_height=1.0, seed=4)
    a = h20[::2, ::2].ravel()
    b = h10[: (NROW + 1) // 2, : (NCOL + 1) // 2].ravel()
    assert np.corrcoef(a, b)[0, 1] > 0.95
    other = hills.hills_heights(scale=10, floor_height=1.0, seed=5)[: (NROW + 1) // 2, : (NCOL + 1) // 2]
    assert abs(np.corrcoef(a, other.ravel())[0, 1]) < 0.2


def test_terrain_data_is_frozen():
    data = make_terrain("rough:block_size=1,floor_height=0.3")
    with pytest.raises(ValueError):
        data.heights[0, 0] = 1.0
    with pytest.raises(AttributeError):
        data.size_x = 1.0  # type: ignore[misc]
    assert isinstance(data, TerrainData)


# The benchmark's environments must not drift: a change of generator code or of
# numpy's random streams changes these digests, and so every published score.
GOLDEN = {
    "rough:block_size=3,floor_height=0.7,seed=0": "591223c47b833184",
    "hills:floor_height=3.4,scale=15,seed=0": "7dbe71af4e9a99ed",
}


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_golden_heights(name):
    digest = hashlib.sha256(make_terrain(name).heights.tobytes()).hexdigest()[:16]
    assert digest == GOLDEN[name]
