"""Sun bounds for shadow rays: they may only end a walk with the answer the full walk gives."""
from __future__ import annotations

import math

import numpy as np
import pytest

from farm.renderers import BuiltinRenderer, render_heightfield
from farm.renderers.builtin import prepare, trace
from farm.renderers.builtin.materials import _height
from farm.renderers.builtin.sky import sun_direction
from farm.renderers.builtin.sunmap import NO_BOUNDS, build_sun_bounds, trace_shadow
from projections.camera import Camera
from terrain.heightfield import Heightfield

SUNS = [(135.0, 12.0), (90.0, 30.0), (0.0, 5.0), (203.0, 20.0), (315.0, 8.0)]


def _exact_blocked(acc, hf, o, d):
    x0, y0 = hf.origin
    return trace(acc.heights, acc.mip, acc.offsets, acc.widths, acc.top, x0, y0, 1 / hf.spacing, *o, *d, 1e30, True)[0] < np.inf


@pytest.mark.parametrize("sun", SUNS)
def test_bounds_only_decide_what_the_full_walk_decides(rough_hf, sun):
    # Points on both sides of each cell's bounds, at random places in the cell: whatever the
    # bounds claim (lit above the first, shadowed below the second) the full walk must agree.
    prep = prepare(rough_hf)
    acc = prep.accel
    d = sun_direction(*sun)
    sb = build_sun_bounds(acc.heights, rough_hf.spacing, d)
    rng = np.random.default_rng(int(sun[0]))
    x0, y0 = rough_hf.origin
    sp = rough_hf.spacing
    ncy, ncx = sb.shape[:2]
    decided = {"lit": 0, "dark": 0}
    for _ in range(600):
        cx, cy = int(rng.integers(ncx)), int(rng.integers(ncy))
        gx, gy = cx + rng.uniform(), cy + rng.uniform()
        for kind, z in (("lit", sb[cy, cx, 0] + rng.uniform(0.0, 0.5)), ("dark", sb[cy, cx, 1] - rng.uniform(0.0, 0.5))):
            if not np.isfinite(z):
                continue
            o = (x0 + gx * sp, y0 + gy * sp, float(z))
            decided[kind] += 1
            assert _exact_blocked(acc, rough_hf, o, d) == (kind == "dark"), (kind, cx, cy, o)
    assert decided["lit"] > 500 and decided["dark"] > 50  # the bounds decide something


@pytest.fixture(scope="module")
def narrow_hf() -> Heightfield:
    # not square, odd sizes, an origin away from zero: a sum of random ridges and bumps
    rng = np.random.default_rng(5)
    y, x = np.mgrid[0:97, 0:160].astype(np.float64)
    h = np.zeros_like(x)
    for _ in range(40):
        kx, ky = rng.normal(size=2) * 0.15
        h += rng.uniform(5.0, 40.0) * np.sin(kx * x + ky * y + rng.uniform(0.0, 6.3))
    return Heightfield((h - h.min()).astype(np.float32), spacing=25.0, origin=(-3000.0, 1234.5))


@pytest.mark.parametrize("sun", SUNS)
@pytest.mark.parametrize("terrain", ["rough_hf", "narrow_hf"])
def test_shadow_rays_with_bounds_agree_with_full_walks(request, terrain, sun):
    # The renderer's shadow rays: from ground points, nudged along the normal.
    rough_hf = request.getfixturevalue(terrain)
    prep = prepare(rough_hf)
    acc = prep.accel
    d = sun_direction(*sun)
    sb = build_sun_bounds(acc.heights, rough_hf.spacing, d)
    rng = np.random.default_rng(1)
    x0, y0 = rough_hf.origin
    sp = rough_hf.spacing
    ny, nx = acc.heights.shape
    steps_full = steps_bounds = 0
    n_blocked = 0
    n = 2000
    for _ in range(n):
        gx, gy = rng.uniform(0, nx - 1), rng.uniform(0, ny - 1)
        nrm = prep.normals[int(gy + 0.5), int(gx + 0.5)]
        o = np.array([x0 + gx * sp, y0 + gy * sp, _height(acc.heights, gx, gy)]) + 0.02 * sp * nrm
        args = (acc.heights, acc.mip, acc.offsets, acc.widths, acc.top)
        b_full, s_full = trace_shadow(*args, NO_BOUNDS, x0, y0, 1 / sp, *o, *d)
        b_fast, s_fast = trace_shadow(*args, sb, x0, y0, 1 / sp, *o, *d)
        assert b_full == _exact_blocked(acc, rough_hf, o, d)
        assert b_fast == b_full, o
        steps_full += s_full
        steps_bounds += s_fast
        n_blocked += b_full
    assert 5 < n_blocked < 0.98 * n  # both answers occur
    assert steps_bounds < 0.6 * steps_full  # and the bounds save walking


def test_bounds_of_a_wall_follow_the_sun_angle():
    # A 100 m high block from x = 500 m to 600 m, sun from the east 30° high: ground west of it
    # is surely shadowed up to 100 / tan 30° ≈ 173 m away and surely lit beyond a cell or two more.
    h = np.zeros((101, 101), np.float32)
    h[:, 50:61] = 100.0
    sp = 10.0
    sb = build_sun_bounds(h, sp, sun_direction(90.0, 30.0))
    reach = 100.0 / math.tan(math.radians(30.0))
    row = sb[50]
    cells = np.arange(100) * sp
    near = (cells > 500.0 - reach + 2 * sp) & (cells < 490.0)
    far = cells + sp < 500.0 - reach - 2 * sp
    assert (row[near, 1] > 0.0).all()  # ground level is below the "surely dark" height
    assert (row[far, 0] <= 1e-2).all()  # ground level (a hair above) is surely lit
    assert (row[61:, 0] <= 1e-2).all()  # east of the block nothing blocks the sun


def test_flat_sun_or_overhead_sun_gives_no_bounds():
    h = np.zeros((5, 5), np.float32)
    assert build_sun_bounds(h, 1.0, (0.0, 0.0, 1.0)) is NO_BOUNDS
    assert build_sun_bounds(h, 1.0, (1.0, 0.0, 0.0)) is NO_BOUNDS


def test_renders_with_and_without_bounds_are_the_same(rough_hf):
    cam = Camera((1900.0, 300.0, 1500.0), heading=10.0, pitch=-40.0, fov=60.0, width=96, height=72)
    s = BuiltinRenderer(sun_heading=135.0, sun_elevation=12.0)
    a = render_heightfield(rough_hf, cam, s)
    b = render_heightfield(rough_hf, cam, BuiltinRenderer(sun_heading=135.0, sun_elevation=12.0, shadow_bounds=False))
    np.testing.assert_array_equal(a["depth"], b["depth"])
    same = np.all(a["rgb"] == b["rgb"], axis=-1)
    assert same.mean() >= 0.999
    dark = render_heightfield(rough_hf, cam, BuiltinRenderer(sun_heading=135.0, sun_elevation=12.0, shadows=False))
    assert (np.abs(dark["rgb"] - a["rgb"]).max(axis=-1) > 1e-3).mean() > 0.05  # shadows are really there


def test_a_ridge_shadow_is_the_same_with_the_bounds():
    # The renderer's own shadows on a wall scene, from the bounds and from full walks.
    h = np.zeros((101, 101), np.float32)
    h[:, 50:] = 100.0
    hf = Heightfield(h, spacing=10.0)
    cam = Camera((500.0, 500.0, 1200.0), pitch=-90.0, fov=70.0, width=80, height=80)
    a = render_heightfield(hf, cam, BuiltinRenderer(sun_heading=90.0, sun_elevation=30.0, haze_distance=None))
    b = render_heightfield(hf, cam, BuiltinRenderer(sun_heading=90.0, sun_elevation=30.0, haze_distance=None, shadow_bounds=False))
    np.testing.assert_array_equal(a["rgb"], b["rgb"])
