"""Cube faces, off-axis frustums, lighting and materials of the built-in renderer."""
from __future__ import annotations

import math

import numpy as np
import pytest

from farm.renderers import BuiltinRenderer, render_heightfield
from farm.renderers.builtin import build_accel, prepare, trace
from farm.renderers.builtin.reference import march
from farm.renderers.terragen import widen_for_terragen
from projections.camera import Camera
from terrain.heightfield import Heightfield

FAST = BuiltinRenderer(shadows=False, haze_distance=None)

# CONVENTIONS.md: faces as camera turns from the rig's front (heading, pitch)
FACES = {"f": (0.0, 0.0), "r": (90.0, 0.0), "b": (180.0, 0.0), "l": (270.0, 0.0), "t": (0.0, 90.0), "d": (0.0, -90.0)}


def face_camera(face, pos, n=48):
    h, p = FACES[face]
    return Camera(pos, heading=h, pitch=p, fov=90.0, width=n, height=n)


@pytest.mark.parametrize("a, b, edge", [("f", "r", "lr"), ("l", "f", "lr"), ("r", "b", "lr"), ("t", "f", "tb"), ("f", "d", "tb")])
def test_cube_face_edges_trace_the_same_rays(rough_hf, a, b, edge):
    # A ray on the shared edge, traced from either face, must give the same depth and colour.
    pos = (1900.0, 1800.0, 950.0)
    n = 48
    s = BuiltinRenderer(water_level=150.0)
    if edge == "lr":  # a's right edge meets b's left edge
        pa = render_heightfield(rough_hf, face_camera(a, pos, n), s, offsets=np.array([[0.5, 0.0]]))
        pb = render_heightfield(rough_hf, face_camera(b, pos, n), s, offsets=np.array([[-0.5, 0.0]]))
        da, db = pa["depth"][:, -1], pb["depth"][:, 0]
        ca, cb = pa["rgb"][:, -1], pb["rgb"][:, 0]
    else:  # a's bottom edge meets b's top edge
        pa = render_heightfield(rough_hf, face_camera(a, pos, n), s, offsets=np.array([[0.0, 0.5]]))
        pb = render_heightfield(rough_hf, face_camera(b, pos, n), s, offsets=np.array([[0.0, -0.5]]))
        da, db = pa["depth"][-1, :], pb["depth"][0, :]
        ca, cb = pa["rgb"][-1, :], pb["rgb"][0, :]
    np.testing.assert_allclose(da, db, rtol=1e-5)
    np.testing.assert_allclose(ca, cb, rtol=1e-4, atol=1e-6)


def test_six_faces_see_every_direction_once(rough_hf):
    # Together the faces' centre rays cover the sphere with no direction seen by two faces.
    dirs = np.concatenate([face_camera(f, (0.0, 0.0, 0.0), 16).ray_directions().reshape(-1, 3) for f in FACES])
    closest = dirs @ dirs.T - 2 * np.eye(len(dirs))
    assert closest.max() < math.cos(math.radians(90.0 / 16 / 4))


def test_off_axis_frustum_equals_a_wider_render_cropped(rough_hf):
    cam = Camera((1500.0, 300.0, 1200.0), heading=15.0, pitch=-25.0, fov=60.0, width=64, height=36, shift=(10 / 64, 0.0))
    wide, left, right = widen_for_terragen(cam)
    a = render_heightfield(rough_hf, cam, FAST)
    b = render_heightfield(rough_hf, wide, FAST)
    np.testing.assert_allclose(a["depth"], b["depth"][:, left:wide.width - right], rtol=1e-5)
    np.testing.assert_allclose(a["rgb"], b["rgb"][:, left:wide.width - right], rtol=1e-4, atol=1e-6)


def test_trace_agrees_with_the_plain_march(rough_hf):
    acc = build_accel(rough_hf.heights)
    rng = np.random.default_rng(0)
    x0, y0 = rough_hf.origin
    ext = rough_hf.extent
    n_diff = 0
    n = 3000
    for _ in range(n):
        o = np.array([rng.uniform(ext[0], ext[2]), rng.uniform(ext[1], ext[3]), rng.uniform(850.0, 2000.0)])
        d = rng.normal(size=3)
        d[2] = -abs(d[2])
        d /= np.linalg.norm(d)
        t = trace(acc.heights, acc.mip, acc.offsets, acc.widths, acc.top, x0, y0, 1 / rough_hf.spacing, *o, *d, 1e30, False)[0]
        r = march(acc.heights, x0, y0, 1 / rough_hf.spacing, *o, *d, 1e30, acc.hmax)
        if np.isfinite(t) != np.isfinite(r) or (np.isfinite(t) and abs(t - r) > 0.01 * r):
            n_diff += 1
        elif np.isfinite(t):
            assert t <= r + 1e-6 * r  # the exact hit is never behind the marched one
    assert n_diff / n < 0.005


def test_a_ridge_casts_the_shadow_the_sun_angle_gives():
    # Flat ground at 0 with a 100 m wall along x ∈ [500, 520]; sun from the east at 30°:
    # the shadow reaches 100 / tan 30° ≈ 173 m west of the wall's top edge (x = 500).
    n = 101
    h = np.zeros((n, n), np.float32)
    x = np.arange(n) * 10.0
    h[:, (x >= 500) & (x <= 520)] = 100.0
    hf = Heightfield(h, spacing=10.0)
    s = BuiltinRenderer(sun_heading=90.0, sun_elevation=30.0, haze_distance=None, surroundings="sky")
    cam = Camera((500.0, 500.0, 3000.0), pitch=-90.0, fov=30.0, width=200, height=200)
    p = render_heightfield(hf, cam, s)
    pts = np.asarray(cam.position) + p["depth"][..., None] * cam.ray_directions()
    on_ground = (np.abs(pts[..., 2]) < 1e-3) & (pts[..., 0] < 475)  # clear of the wall's smoothed normals
    lum = p["rgb"].mean(axis=-1)
    reach = 500.0 - 100.0 / math.tan(math.radians(30.0))
    deep_shadow = on_ground & (pts[..., 0] > reach + 15)
    sunlit = on_ground & (pts[..., 0] < reach - 15)
    assert deep_shadow.sum() > 200 and sunlit.sum() > 200
    assert lum[sunlit].min() > 2.0 * lum[deep_shadow].max()
    s_off = BuiltinRenderer(sun_heading=90.0, sun_elevation=30.0, haze_distance=None, shadows=False, surroundings="sky")
    q = render_heightfield(hf, cam, s_off)["rgb"].mean(axis=-1)
    np.testing.assert_allclose(q[deep_shadow].mean(), lum[sunlit].mean(), rtol=0.1)


def test_colormap_is_draped_north_up(tmp_path):
    from projections.imageio import write_image

    img = np.zeros((20, 30, 3), np.float32)
    img[:10] = (0.0, 1.0, 0.0)  # top of the image: north
    img[10:] = (1.0, 0.0, 0.0)
    path = str(tmp_path / "map.png")
    write_image(path, img)
    hf = Heightfield(np.zeros((31, 31), np.float32), spacing=10.0)
    s = BuiltinRenderer(colormap=path, haze_distance=None)
    cam = Camera((150.0, 150.0, 400.0), pitch=-90.0, fov=40.0, width=20, height=20)
    rgb = render_heightfield(hf, cam, s)["rgb"]
    # looking straight down with heading 0, the image top is north
    assert rgb[2, 10, 1] > 5 * rgb[2, 10, 0]
    assert rgb[17, 10, 0] > 5 * rgb[17, 10, 1]


def test_sun_disc_is_where_the_sun_is():
    hf = Heightfield(np.zeros((9, 9), np.float32), spacing=10.0)
    s = BuiltinRenderer(sun_heading=60.0, sun_elevation=20.0)
    cam = Camera((40.0, 40.0, 10.0), heading=60.0, pitch=20.0, fov=10.0, width=41, height=41)
    rgb = render_heightfield(hf, cam, s)["rgb"].mean(axis=-1)
    assert rgb[20, 20] > 5.0
    assert rgb[20, 20] == rgb.max()
    assert np.median(rgb) < 2.0


def test_water_plane_depth_and_normal():
    hf = Heightfield(np.full((21, 21), -60.0, np.float32), spacing=10.0)  # deep: the bed does not show
    s = BuiltinRenderer(water_level=0.0, haze_distance=None)
    cam = Camera((100.0, 100.0, 50.0), pitch=-60.0, fov=40.0, width=16, height=16)
    p = render_heightfield(hf, cam, s)
    d = cam.ray_directions()
    np.testing.assert_allclose(p["depth"] * d[..., 2], -50.0, rtol=1e-5)
    np.testing.assert_allclose(p["normal"][..., 2], 1.0)
    # grazing views reflect more sky than steep ones (Fresnel)
    steep = render_heightfield(hf, cam.replace(pitch=-89.0), s)["rgb"].mean()
    grazing = render_heightfield(hf, Camera((100.0, 0.0, 3.0), pitch=-8.0, fov=10.0, width=16, height=16), s)["rgb"].mean()
    assert grazing > 2 * steep


def test_validate_names_the_bad_field():
    assert BuiltinRenderer().validate() == []
    probs = dict(BuiltinRenderer(samples=0, turbidity=40.0, haze_distance=-1.0).validate())
    assert set(probs) == {"samples", "turbidity", "haze_distance"}


def test_adaptive_antialiasing_matches_full_supersampling(rough_hf):
    cam = Camera((1500.0, 200.0, 900.0), heading=20.0, pitch=-5.0, fov=75.0, width=96, height=64)
    full = render_heightfield(rough_hf, cam, BuiltinRenderer(samples=8, adaptive=False))
    fast = render_heightfield(rough_hf, cam, BuiltinRenderer(samples=8))
    one = render_heightfield(rough_hf, cam, BuiltinRenderer(samples=1))
    err_fast = np.abs(np.sqrt(fast["rgb"]) - np.sqrt(full["rgb"]))
    err_one = np.abs(np.sqrt(one["rgb"]) - np.sqrt(full["rgb"]))
    assert err_fast.mean() < 0.25 * err_one.mean()
    assert err_fast.max() < 0.08  # a pixel whose neighbours all match may keep its centre sample
    # silhouettes get fractional coverage, as with full supersampling
    partial = (full["alpha"] > 0) & (full["alpha"] < 1)
    assert partial.sum() > 20
    np.testing.assert_array_equal(fast["alpha"][partial], full["alpha"][partial])
    np.testing.assert_array_equal(fast["depth"], one["depth"])  # depth stays the centre ray's


def test_water_mask_makes_reflective_rivers(tmp_path):
    from projections.imageio import write_image

    # a sloping valley; the mask marks a band running north–south down the middle
    n = 41
    x = np.arange(n) * 10.0
    h = np.tile(np.abs(x - 200.0) * 0.3, (n, 1)).astype(np.float32)
    hf = Heightfield(h, spacing=10.0)
    mask = np.zeros((n, n), np.float32)
    mask[:, 18:23] = 1.0
    path = str(tmp_path / "rivers.png")
    write_image(path, mask)
    cam = Camera((200.0, -150.0, 40.0), pitch=-10.0, fov=50.0, width=64, height=48)
    plain = render_heightfield(hf, cam, BuiltinRenderer(haze_distance=None, shadows=False))
    wet = render_heightfield(hf, cam, BuiltinRenderer(haze_distance=None, shadows=False, water_mask=path))
    pts = np.asarray(cam.position) + wet["depth"][..., None] * cam.ray_directions()
    top = (wet["alpha"] > 0) & (pts[..., 1] > 1.0)  # not the terrain's south wall, which faces the camera
    river = top & (np.abs(pts[..., 0] - 200.0) < 15.0)
    dry = top & (np.abs(pts[..., 0] - 200.0) > 40.0)
    assert river.sum() > 30 and dry.sum() > 30
    np.testing.assert_array_equal(wet["rgb"][dry], plain["rgb"][dry])
    # at a grazing angle the water mirrors the bright sky: brighter and bluer than the ground was
    assert wet["rgb"][river].mean() > 1.5 * plain["rgb"][river].mean()
    assert (wet["rgb"][river][:, 2] > wet["rgb"][river][:, 0]).mean() > 0.9
    assert BuiltinRenderer(water_mask=str(tmp_path / "none.png")).validate()[0][0] == "water_mask"


def test_ground_beyond_the_edges_is_level_at_the_lowest_point(rough_hf):
    # looking outward from above the terrain's edge: below the horizon, level ground at the lowest height
    x0, y0, x1, y1 = rough_hf.extent
    cam = Camera((x1 - 10.0, (y0 + y1) / 2, 2000.0), heading=90.0, pitch=-20.0, fov=40.0, width=40, height=30)
    p = render_heightfield(rough_hf, cam, BuiltinRenderer(haze_distance=None))
    pts = np.asarray(cam.position) + p["depth"][..., None] * cam.ray_directions()
    beyond = (p["alpha"] > 0) & (pts[..., 0] > x1 + 1.0)
    assert beyond.sum() > 100
    np.testing.assert_allclose(pts[beyond][:, 2], rough_hf.height_range()[0], atol=1e-3)
    np.testing.assert_allclose(p["normal"][beyond][:, 2], 1.0)
    q = render_heightfield(rough_hf, cam, BuiltinRenderer(haze_distance=None, surroundings="sky"))
    assert np.all(q["alpha"][beyond] == 0.0)
