"""Motion blur through the per-pixel ray loop: samples spread over the shutter along the camera path.

Truth: a still camera renders bit for bit as without blur; a pure pan smears the sun (a point light
0.53 degrees wide) into a streak whose length (at half its height) is the pan's angle during the
shutter, computed here by hand from the pinhole's projection of the sun at the pan's two ends.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import tgs
from farm.renderers import BuiltinRenderer, render_heightfield
from projections.camera import Camera
from projections.rays import RayImage, motion_camera, ray_camera, shutter_times
from terrain.heightfield import Heightfield
from tgs import shutter_poses

SUN = BuiltinRenderer(sun_heading=180.0, sun_elevation=10.0, shadows=False, haze_distance=None, samples=64,
                      surroundings="sky")


def test_shutter_times_are_centred_on_the_frame():
    assert shutter_times(5, 0.5) == (0.0, -0.1875, -0.0625, 0.0625, 0.1875)
    assert shutter_times(4, 0.0) == (0.0,) * 4 and shutter_times(1, 0.5) == (0.0,)


def test_shutter_poses_lie_on_the_keyframe_path():
    a = tgs.CameraKey(frame=0, position=(0.0, 0.0, 100.0), heading=-40.0, fov=90.0)
    b = tgs.CameraKey(frame=10, position=(100.0, 0.0, 100.0), heading=40.0, fov=90.0)
    poses = shutter_poses([a, b], 5, 0.5, 5, method="linear")
    # linear: 10 m and 8 degrees per frame, so at t = 5 + τ: x = 50 + 10τ, heading 8τ
    for (pos, h, p, bank), t in zip(poses, shutter_times(5, 0.5)):
        assert pos == pytest.approx((50.0 + 10 * t, 0.0, 100.0)) and (h - 8 * t + 180) % 360 - 180 == pytest.approx(0)
    frames = tgs.interpolate_path([a, b], [5], method="spline")
    assert shutter_poses([a, b], 5, 0.5, 3)[0][0] == pytest.approx(frames[0].position)


def test_a_still_camera_renders_bit_for_bit_as_without_blur():
    hf = Heightfield(np.linspace(0, 300, 33 * 33, dtype=np.float32).reshape(33, 33), spacing=20.0)
    cam = Camera((300.0, 100.0, 500.0), heading=20.0, pitch=-30.0, fov=60.0, width=48, height=32)
    key = tgs.CameraKey(frame=0, position=cam.position, heading=20.0, pitch=-30.0, fov=60.0)
    key2 = tgs.CameraKey(frame=8, position=cam.position, heading=20.0, pitch=-30.0, fov=60.0)
    s = BuiltinRenderer(samples=8)
    still = motion_camera(cam, shutter_poses([key, key2], 4, 0.5, 8))
    assert still.motion == ()
    a = render_heightfield(hf, still, s)
    b = render_heightfield(hf, ray_camera(cam), s)
    assert all(np.array_equal(a[k], b[k]) for k in ("rgb", "alpha", "depth", "normal"))
    # and the pinhole loop's image, to rounding (the ray loop normalises before it rotates)
    c = render_heightfield(hf, cam, s)
    np.testing.assert_allclose(a["depth"], c["depth"], rtol=1e-5)
    np.testing.assert_allclose(a["rgb"], c["rgb"], rtol=1e-3, atol=1e-5)


def sun_column(heading: float, pitch: float, fov: float, width: int) -> float:
    """Continuous image column of the sun (heading 180, elevation 10 -> direction (0, -cos 10, sin 10))
    for a pinhole camera at (heading, pitch), from conventions.md's basis written out by hand."""
    h, p, e = (math.radians(v) for v in (heading, pitch, 10.0))
    s = (0.0, -math.cos(e), math.sin(e))
    right = (math.cos(h), -math.sin(h), 0.0)
    fwd = (math.sin(h) * math.cos(p), math.cos(h) * math.cos(p), math.sin(p))
    x = sum(a * b for a, b in zip(s, right)) / sum(a * b for a, b in zip(s, fwd))
    return (x / math.tan(math.radians(fov) / 2) + 1) * width / 2


def test_a_pan_blurs_the_sun_into_a_streak_of_the_pans_angle():
    hf = Heightfield(np.zeros((9, 9), np.float32), spacing=10.0)
    w, h, fov = 320, 48, 24.0
    # a pure pan: 8 degrees of heading per frame about the sun's direction (heading 180), shutter 0.75
    a = tgs.CameraKey(frame=0, position=(40.0, 40.0, 5000.0), heading=140.0, pitch=10.0, fov=fov)
    b = tgs.CameraKey(frame=10, position=(40.0, 40.0, 5000.0), heading=220.0, pitch=10.0, fov=fov)
    frame = tgs.interpolate_path([a, b], [5], method="linear")[0]
    cam = Camera(frame.position, heading=frame.heading, pitch=10.0, fov=fov, width=w, height=h)
    blur = motion_camera(cam, shutter_poses([a, b], 5, 0.75, SUN.samples, method="linear"))
    assert len(blur.motion) == SUN.samples
    still = render_heightfield(hf, ray_camera(cam), SUN)["rgb"].sum(axis=2)
    moved = render_heightfield(hf, blur, SUN)["rgb"].sum(axis=2)
    sky = np.median(moved, axis=0)  # each column's sky, the streak being a few rows
    profile = (moved - sky).max(axis=0)
    half = profile > profile.max() / 2
    cols = np.flatnonzero(half)
    assert np.all(np.diff(cols) == 1)  # one streak
    # the samples' times span the shutter at their slices' midpoints: ±0.75·(1/2 − 1/(2(S−1))) frames
    span = 0.75 * (0.5 - 0.5 / (SUN.samples - 1))
    want = sun_column(180.0 - 8 * span, 10.0, fov, w) - sun_column(180.0 + 8 * span, 10.0, fov, w)
    got = cols[-1] - cols[0] + 1
    assert abs(got - want) <= 1.5, (got, want)
    # unblurred: just the disc (0.53 degrees, about 7 px here)
    still_profile = (still - np.median(still, axis=0)).max(axis=0)
    assert (still_profile > still_profile.max() / 2).sum() < 10 < got
