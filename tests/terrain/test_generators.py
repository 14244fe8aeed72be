"""Generators against properties that follow from their definitions."""
from __future__ import annotations

import numpy as np
import pytest

from terrain import TerrainParameterError, diamond_square, fbm, perlin, ridged
from terrain.generators import _octave_offsets


def test_perlin_is_zero_on_the_lattice():
    i, j = np.meshgrid(np.arange(-5, 300, 7.0), np.arange(-3, 260, 11.0))
    assert np.all(perlin(i, j, seed=5) == 0.0)


def test_perlin_gradient_at_lattice_points_is_one_of_the_eight():
    # fade'(0) = 0, so at a lattice point only that corner's gradient counts
    eps = 1e-6
    i, j = np.meshgrid(np.arange(0, 40.0), np.arange(0, 40.0))
    gx = (perlin(i + eps, j, 3) - perlin(i - eps, j, 3)) / (2 * eps)
    gy = (perlin(i, j + eps, 3) - perlin(i, j - eps, 3)) / (2 * eps)
    allowed = {(1, 1), (-1, 1), (1, -1), (-1, -1), (1, 0), (-1, 0), (0, 1), (0, -1)}
    got = {(int(round(a)), int(round(b))) for a, b in zip(gx.ravel(), gy.ravel())}
    assert got <= allowed and len(got) == 8
    assert np.allclose(np.abs(gx), np.round(np.abs(gx)), atol=1e-4)


def test_perlin_is_continuous_across_cells_and_bounded():
    rng = np.random.default_rng(0)
    x = rng.integers(0, 255, 1000) + 0.0
    y = rng.uniform(0, 255, 1000)
    assert np.allclose(perlin(x - 1e-9, y, 1), perlin(x + 1e-9, y, 1), atol=1e-7)
    pts = rng.uniform(-100, 100, (2, 200_000))
    assert np.max(np.abs(perlin(pts[0], pts[1], 2))) <= 1.0


def test_fbm_deterministic_and_seed_dependent():
    a = fbm((40, 60), seed=7, octaves=5, scale=16.0)
    assert a.shape == (40, 60) and a.dtype == np.float32
    assert np.array_equal(a, fbm((40, 60), seed=7, octaves=5, scale=16.0))
    assert not np.allclose(a, fbm((40, 60), seed=8, octaves=5, scale=16.0))


def test_fbm_one_octave_is_perlin_at_scaled_coordinates():
    off = _octave_offsets(4, 1)[0]
    j, i = np.mgrid[0:20, 0:30]
    expect = perlin(i / 8.0 + off[0], j / 8.0 + off[1], seed=4)
    assert np.allclose(fbm((20, 30), seed=4, octaves=1, scale=8.0), expect, atol=1e-6)


def test_fbm_scale_is_feature_size_in_cells():
    # doubling scale stretches the pattern exactly by two
    a = fbm(33, seed=2, octaves=6, scale=10.0)
    b = fbm(65, seed=2, octaves=6, scale=20.0)
    assert np.allclose(b[::2, ::2], a, atol=1e-5)


def test_fbm_octave_sum_matches_definition():
    lac, gain, s, n = 2.5, 0.6, 12.0, 3
    off = _octave_offsets(9, n)
    j, i = np.mgrid[0:16, 0:16]
    total = sum(gain**o * perlin(i / s * lac**o + off[o, 0], j / s * lac**o + off[o, 1], seed=9) for o in range(n))
    total /= sum(gain**o for o in range(n))
    assert np.allclose(fbm(16, seed=9, octaves=n, lacunarity=lac, gain=gain, scale=s), total, atol=1e-5)


def test_gain_controls_roughness():
    rough = [np.mean(np.abs(np.diff(fbm(129, 1, gain=g, scale=32.0), axis=1))) / fbm(129, 1, gain=g, scale=32.0).std() for g in (0.3, 0.5, 0.7)]
    assert rough[0] < rough[1] < rough[2]


def test_ridged_range_and_ridges():
    r = ridged(129, seed=3, scale=32.0)
    assert r.min() >= 0.0 and r.max() <= 1.0
    assert np.array_equal(r, ridged(129, seed=3, scale=32.0))
    # one octave: (1 − |n|)² exactly
    off = _octave_offsets(3, 1)[0]
    j, i = np.mgrid[0:10, 0:10]
    n = perlin(i / 4.0 + off[0], j / 4.0 + off[1], seed=3)
    assert np.allclose(ridged(10, seed=3, octaves=1, scale=4.0), (1 - np.abs(n)) ** 2, atol=1e-6)


def test_diamond_square_structure():
    a = diamond_square(17, seed=4, gain=0.5)
    assert a.shape == (17, 17)
    assert np.array_equal(diamond_square((10, 17), seed=4), a[:10])  # a crop of the same 17×17 grid
    assert np.all(np.abs(a[::16, ::16]) <= 1.0)
    tiny = diamond_square(9, seed=1, gain=1e-9)
    corners = tiny[::8, ::8]
    assert tiny[4, 4] == pytest.approx(corners.mean(), abs=1e-6)  # first diamond step: mean of corners
    assert tiny[0, 4] == pytest.approx((tiny[0, 0] + tiny[0, 8] + tiny[4, 4]) / 3, abs=1e-6)  # edge: 3 neighbours
    assert np.array_equal(diamond_square(33, seed=4), diamond_square(33, seed=4))


@pytest.mark.parametrize(
    "kwargs, name",
    [({"octaves": 0}, "octaves"), ({"lacunarity": 1.0}, "lacunarity"), ({"gain": 0.0}, "gain"), ({"scale": -1}, "scale"), ({"seed": -1}, "seed")],
)
def test_bad_parameters_name_themselves(kwargs, name):
    seed = kwargs.pop("seed", 0)
    with pytest.raises(TerrainParameterError) as ei:
        fbm(16, seed, **kwargs)
    assert ei.value.name == name
    with pytest.raises(TerrainParameterError, match="shape"):
        fbm(1)
