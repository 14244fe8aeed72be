"""The built-in renderer's geometry against independent truth: planes, the camera model's projection."""
from __future__ import annotations

import math

import numpy as np
import pytest

from farm.renderers import BuiltinRenderer, render_heightfield
from projections.camera import Camera
from terrain.heightfield import Heightfield

FAST = BuiltinRenderer(shadows=False, haze_distance=None, surroundings="sky")


def test_flat_ground_straight_down_depth_is_height_over_cosine():
    hf = Heightfield(np.full((65, 65), 12.0, np.float32), spacing=10.0)
    cam = Camera((320.0, 320.0, 112.0), pitch=-90.0, fov=60.0, width=32, height=24)
    p = render_heightfield(hf, cam, FAST)
    d = cam.ray_directions()
    # every centre ray meets z = 12: t · d_z = −100
    np.testing.assert_allclose(p["depth"] * d[..., 2], -100.0, rtol=1e-5)
    assert np.all(p["alpha"] == 1.0)
    np.testing.assert_allclose(p["normal"][..., 2], 1.0, atol=1e-6)


@pytest.mark.parametrize("slope", [(0.3, -0.2), (-0.7, 0.5)])
def test_inclined_plane_hits_match_the_analytic_plane(slope):
    # A plane is exactly bilinear, so every hit must lie on z = c + sx·x + sy·y.
    sx, sy = slope
    n = 41
    x = np.arange(n) * 25.0
    heights = (50.0 + sx * x[None, :] + sy * x[:, None]).astype(np.float64)
    hf = Heightfield(heights.astype(np.float32), spacing=25.0)
    cam = Camera((500.0, -300.0, 900.0), heading=10.0, pitch=-40.0, bank=7.0, fov=70.0, width=40, height=30)
    p = render_heightfield(hf, cam, FAST)
    d = cam.ray_directions()
    o = np.array(cam.position)
    # analytic: o_z + t d_z = 50 + sx (o_x + t d_x) + sy (o_y + t d_y)
    t_true = (50.0 + sx * o[0] + sy * o[1] - o[2]) / (d[..., 2] - sx * d[..., 0] - sy * d[..., 1])
    hit = p["alpha"] > 0
    pts = o + t_true[..., None] * d
    inside = (pts[..., 0] >= 0) & (pts[..., 0] <= 1000) & (pts[..., 1] >= 0) & (pts[..., 1] <= 1000) & (t_true > 0)
    assert inside.sum() > 200
    assert np.all(hit[inside])
    np.testing.assert_allclose(p["depth"][inside], t_true[inside], rtol=1e-5)
    # The terrain is a solid: other hits are on its side walls, below the surface's edge.
    wall = hit & ~inside
    q = o + p["depth"][wall][:, None].astype(np.float64) * d[wall]
    on_edge = np.min(np.abs(np.stack([q[:, 0], q[:, 0] - 1000, q[:, 1], q[:, 1] - 1000])), axis=0)
    np.testing.assert_allclose(on_edge, 0.0, atol=1e-3)
    assert np.all(q[:, 2] <= 50.0 + sx * q[:, 0] + sy * q[:, 1] + 1e-3)


def test_projected_hit_points_land_on_their_pixels(rough_hf):
    # The test that matters: a terrain point seen at pixel (i, j) projects back onto (i, j).
    for cam in (
        Camera((1500.0, 200.0, 1400.0), heading=20.0, pitch=-30.0, bank=-12.0, fov=75.0, width=64, height=48),
        Camera((2000.0, 2000.0, 3000.0), heading=200.0, pitch=-89.0, fov=40.0, width=50, height=50, shift=(0.3, -0.1)),
    ):
        p = render_heightfield(rough_hf, cam, FAST)
        hit = p["alpha"] > 0
        assert hit.mean() > 0.3
        pts = np.asarray(cam.position) + p["depth"][..., None].astype(np.float64) * cam.ray_directions()
        col, row, z = cam.project(pts[hit])
        ii, jj = np.nonzero(hit)
        np.testing.assert_allclose(col, jj, atol=2e-3)
        np.testing.assert_allclose(row, ii, atol=2e-3)
        # and the point is on the surface: its height is the bilinear height of the grid there
        hf = rough_hf
        gx = (pts[hit][:, 0] - hf.origin[0]) / hf.spacing
        gy = (pts[hit][:, 1] - hf.origin[1]) / hf.spacing
        i0 = np.clip(np.floor(gx).astype(int), 0, hf.shape[1] - 2)
        j0 = np.clip(np.floor(gy).astype(int), 0, hf.shape[0] - 2)
        fx, fy = gx - i0, gy - j0
        H = hf.heights.astype(np.float64)
        hb = (H[j0, i0] * (1 - fx) * (1 - fy) + H[j0, i0 + 1] * fx * (1 - fy)
              + H[j0 + 1, i0] * (1 - fx) * fy + H[j0 + 1, i0 + 1] * fx * fy)
        np.testing.assert_allclose(pts[hit][:, 2], hb, atol=0.05)


def test_sky_pixels_have_no_depth_and_no_alpha():
    hf = Heightfield(np.zeros((9, 9), np.float32), spacing=10.0)
    cam = Camera((40.0, 40.0, 10.0), pitch=45.0, fov=60.0, width=16, height=16)
    p = render_heightfield(hf, cam, FAST)
    assert np.all(p["alpha"] == 0.0)
    assert np.all(np.isinf(p["depth"]))
    assert np.all(p["rgb"] > 0.0)  # the sky is not black


def test_same_pixels_with_any_thread_count(rough_hf):
    import numba

    cam = Camera((1500.0, 200.0, 1400.0), heading=20.0, pitch=-30.0, fov=75.0, width=48, height=32)
    s = BuiltinRenderer(samples=4, water_level=200.0)
    a = render_heightfield(rough_hf, cam, s)
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        b = render_heightfield(rough_hf, cam, s)
    finally:
        numba.set_num_threads(before)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
