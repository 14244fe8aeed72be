"""Rigs against CONVENTIONS.md: face table, eye positions, the two stereo routes."""
from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest

from projections import (
    RIGS, Assembly, Camera, CubeRig, EquirectRig, FisheyeRig, MonoRig, StereoRig, View,
    exact_zero_parallax, stereo_crop, stereo_widen,
)
from projections.rigs import fisheye_faces

# CONVENTIONS.md's table, typed in independently of the code: local direction of face pixel (a, b).
TABLE = {
    "f": lambda a, b: (a, b, 1.0 + 0 * a),
    "r": lambda a, b: (1.0 + 0 * a, b, -a),
    "b": lambda a, b: (-a, b, -1.0 + 0 * a),
    "l": lambda a, b: (-1.0 + 0 * a, b, a),
    "t": lambda a, b: (a, 1.0 + 0 * a, -b),
    "d": lambda a, b: (a, -1.0 + 0 * a, b),
}

RIG_POSES = [(0.0, 0.0, 0.0), (30.0, 0.0, 0.0), (123.0, 20.0, 0.0), (200.0, -35.0, 12.0), (10.0, 89.0, -40.0),
             (75.0, 90.0, 0.0), (300.0, -90.0, 0.0)]


@pytest.mark.parametrize("pose", RIG_POSES)
def test_cube_faces_follow_the_table(pose):
    h, p, b = pose
    rig_cam = Camera(position=(1.0, 2.0, 3.0), heading=h, pitch=p, bank=b, fov=50.0, width=64, height=48)
    R, U, F = rig_cam.basis()
    n = 5
    views = CubeRig(face_size=n, faces=6).views(rig_cam)
    assert [v.name for v in views] == ["f", "r", "b", "l", "t", "d"]
    j = np.arange(n)
    a = (2 * (j + 0.5) / n - 1)[None, :].repeat(n, 0)
    bb = (1 - 2 * (j + 0.5) / n)[:, None].repeat(n, 1)
    for v in views:
        assert (v.camera.width, v.camera.height, v.camera.fov, v.camera.position) == (n, n, 90.0, (1.0, 2.0, 3.0))
        x, y, z = TABLE[v.name](a, bb)
        want = x[..., None] * R + y[..., None] * U + z[..., None] * F
        want /= np.linalg.norm(want, axis=-1, keepdims=True)
        np.testing.assert_allclose(v.camera.ray_directions(), want, atol=1e-9)


def test_five_face_rules():
    assert CubeRig(faces=5).face_letters() == ("f", "r", "b", "l", "t")
    assert FisheyeRig().face_letters() == ("f", "r", "b", "l", "t")
    assert FisheyeRig(tilt=45).face_letters() == ("f", "r", "b", "l", "t")
    assert FisheyeRig(tilt=60).face_letters() == ("f", "r", "l", "t", "d")
    assert FisheyeRig(aperture=220).face_letters() == ("f", "r", "b", "l", "t", "d")
    assert FisheyeRig(faces=6).face_letters() == ("f", "r", "b", "l", "t", "d")
    assert len(fisheye_faces(180, 150)) == 6
    assert FisheyeRig(aperture=220, faces=5).validate() == [
        ("faces", "5 faces cannot cover a 220 degree dome tilted 0 degrees (that needs faces: 6)")]
    assert FisheyeRig().validate() == []
    assert {p[0] for p in FisheyeRig(size=0, aperture=400).validate()} == {"size", "aperture"}
    assert EquirectRig(width=4095).validate()[0][0] == "width"
    assert StereoRig(zero_parallax=0).validate()[0][0] == "zero_parallax"
    assert StereoRig(fov=60.0).assembly() == Assembly.make("stereo_crop", width=1920, height=1080, keep_faces=False)
    assert StereoRig(method="offaxis").assembly() is None


def test_rig_registry_and_docs():
    assert set(RIGS) == {"mono", "stereo", "cube", "fisheye", "equirect", "cylindrical", "truncated_fisheye", "ods",
                         "ods_fisheye"}
    for cls in RIGS.values():
        assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen
        for f in dataclasses.fields(cls):
            assert f.metadata.get("doc"), (cls.__name__, f.name)
            assert f.default is not dataclasses.MISSING
        assert cls().validate() == []


def test_mono_keeps_camera_fov_unless_set():
    cam = Camera(heading=10.0, fov=40.0, width=10, height=10, shift=(0.3, 0.0))
    (v,) = MonoRig(width=320, height=200).views(cam)
    assert (v.name, v.camera.fov, v.camera.width, v.camera.height, v.camera.shift) == ("main", 40.0, 320, 200, (0.0, 0.0))
    assert MonoRig(fov=70.0).views(cam)[0].camera.fov == 70.0
    assert MonoRig().assembly() is None and CubeRig().assembly() is None


def test_assemblies_are_frozen_and_picklable():
    a = FisheyeRig(size=512, aperture=200, tilt=10).assembly()
    assert a.kind == "fisheye" and a["size"] == 512 and a["faces"] == ("f", "r", "b", "l", "t", "d")
    assert a.get("nope", 3) == 3
    assert pickle.loads(pickle.dumps(a)) == a and hash(a) == hash(Assembly.from_dict(a.to_dict()))
    e = EquirectRig(width=256, face_size=64).assembly()
    assert (e.kind, e["width"], e["face_size"], e["keep_faces"]) == ("equirect", 256, 64, False)
    with pytest.raises(ValueError, match="unknown assembly kind"):
        Assembly("dome")


def test_stereo_widen_hand_computed():
    # W = 1000, 90 degrees (t = 1), e = 1, f = 50: D = 1000/(2*50) = 10, aperture 2*atan(1.01).
    w = stereo_widen(1000, 90.0, 1.0, 50.0)
    assert w.width == 1010 and w.crop == 10
    assert w.aperture == pytest.approx(2 * math.degrees(math.atan(1.01)))
    assert exact_zero_parallax(1000, 90.0, 10, 1.0) == pytest.approx(50.0)
    assert stereo_widen(640, 60.0, 0.0, 5.0).crop == 0


def _project(view: View, points):
    col, row, depth = view.camera.project(points)
    if view.crop:
        col = col - view.crop[0]
    return col, row, depth


@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0), (40.0, 15.0, 0.0), (250.0, -20.0, 25.0)])
def test_stereo_zero_parallax_and_routes_agree(pose):
    h, p, b = pose
    cam = Camera(position=(100.0, 200.0, 50.0), heading=h, pitch=p, bank=b, fov=60.0)
    crop_rig = StereoRig(width=800, height=450, eye_separation=0.5, zero_parallax=12.0, method="crop")
    off_rig = dataclasses.replace(crop_rig, method="offaxis")
    lc, rc = crop_rig.views(cam)
    lo, ro = off_rig.views(cam)
    d = crop_rig.widen(60.0).crop
    assert (lc.crop, rc.crop, lc.camera.width) == ((d, 0), (0, d), 800 + d)
    assert lo.crop is None and lo.camera.shift == (d / 800, 0.0) and ro.camera.shift == (-d / 800, 0.0)
    R, U, F = cam.basis()
    # eyes at -e/2 and +e/2 along right
    np.testing.assert_allclose(np.subtract(lc.camera.position, cam.position), -0.25 * R, atol=1e-12)
    np.testing.assert_allclose(np.subtract(rc.camera.position, cam.position), 0.25 * R, atol=1e-12)
    f_exact = exact_zero_parallax(800, 60.0, d, 0.5)
    rng = np.random.default_rng(1)
    # points on the zero-parallax plane, inside the picture
    u = rng.uniform(-0.4, 0.4, (50, 2)) * f_exact
    plane = np.asarray(cam.position) + f_exact * F + u[:, :1] * R + u[:, 1:] * U
    cl, rl, _ = _project(lc, plane)
    cr, rr, _ = _project(rc, plane)
    np.testing.assert_allclose(cl, cr, atol=1e-6)
    np.testing.assert_allclose(rl, rr, atol=1e-6)
    # anywhere in front of the rig, the crop route and the off-axis route see the same pixel
    pts = np.asarray(cam.position) + rng.uniform(2, 200, (200, 1)) * F + rng.uniform(-30, 30, (200, 1)) * R \
        + rng.uniform(-20, 20, (200, 1)) * U
    for vc, vo in ((lc, lo), (rc, ro)):
        c1, r1, _ = _project(vc, pts)
        c2, r2, _ = _project(vo, pts)
        np.testing.assert_allclose(c1, c2, atol=1e-6)
        np.testing.assert_allclose(r1, r2, atol=1e-6)
    # a nearer point has crossed parallax (left eye sees it further right)
    near = np.asarray(cam.position) + 0.5 * f_exact * F
    assert _project(lc, near)[0] > _project(rc, near)[0] + 1


def test_stereo_crop_arrays():
    left = np.arange(2 * 7 * 3).reshape(2, 7, 3)
    right = left + 100
    l, r = stereo_crop(left, right, 2)
    assert l.shape == r.shape == (2, 5, 3)
    np.testing.assert_array_equal(l, left[:, 2:])
    np.testing.assert_array_equal(r, right[:, :5])
    with pytest.raises(Exception, match="differ in shape"):
        stereo_crop(left, right[:, 1:], 1)
