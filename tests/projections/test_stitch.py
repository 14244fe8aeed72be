"""Cube → fisheye / equirect against CONVENTIONS.md, with an analytic scene as independent truth.

Each face pixel holds its own unit direction (CONVENTIONS.md's face table, typed in here);
stitched, every output pixel must hold the direction of its own centre (the fisheye and
equirect formulas, also typed in here).
"""
from __future__ import annotations

import pickle

import numpy as np
import pytest

from projections import ProjectionError, cube_to_equirect, cube_to_fisheye
from projections.remap import MissingFaceError, fisheye_remap

TABLE = {
    "f": lambda a, b: (a, b, np.ones_like(a)),
    "r": lambda a, b: (np.ones_like(a), b, -a),
    "b": lambda a, b: (-a, b, -np.ones_like(a)),
    "l": lambda a, b: (-np.ones_like(a), b, a),
    "t": lambda a, b: (a, np.ones_like(a), -b),
    "d": lambda a, b: (a, -np.ones_like(a), b),
}


def _ab(n):
    j = np.arange(n)
    return np.meshgrid(2 * (j + 0.5) / n - 1, 1 - 2 * (j + 0.5) / n)


def scene(n, letters="frbltd", dtype=np.float64):
    a, b = _ab(n)
    out = {}
    for f in letters:
        d = np.stack(TABLE[f](a, b), -1)
        out[f] = (d / np.linalg.norm(d, axis=-1, keepdims=True)).astype(dtype)
    return out


def fisheye_truth(size, aperture, tilt):
    j = np.arange(size)
    x, y = np.meshgrid(2 * (j + 0.5) / size - 1, 1 - 2 * (j + 0.5) / size)
    r = np.hypot(x, y)
    th = r * np.radians(aperture) / 2
    phi = np.arctan2(y, x)
    d = np.stack([np.sin(th) * np.cos(phi), np.cos(th), -np.sin(th) * np.sin(phi)], -1)
    t = np.radians(tilt)
    rot = np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])  # zenith → toward front
    return d @ rot.T, r <= 1


def equirect_truth(width):
    h = width // 2
    lam = 2 * np.pi * ((np.arange(width) + 0.5) / width - 0.5)
    phi = np.pi * (0.5 - (np.arange(h) + 0.5) / h)
    lam, phi = np.meshgrid(lam, phi)
    return np.stack([np.cos(phi) * np.sin(lam), np.sin(phi), np.cos(phi) * np.cos(lam)], -1)


def near_face_edge(d, n, within=2.0):
    """Output pixels whose direction falls within ``within`` face pixels of a face edge."""
    ad = np.abs(d)
    m = ad.max(-1)
    # the two face-plane coordinates in [-1, 1] are the other components over the largest
    srt = np.sort(ad, -1)
    a_edge = (1 - srt[..., 1] / m) * n / 2  # distance to the nearest edge, in face pixels
    return a_edge < within


def local_pixel_angle(d, n):
    """Angle (radians) subtended by the face pixel a direction falls in, the smaller of its two sides.

    A face pixel spans 2/N in the face-plane coordinates (a, b); the direction moves by
    sqrt(1 + b²)/(1 + a² + b²) per unit of a (and likewise for b), so pixels near edges and
    corners are about half as wide in angle as at the face centre.
    """
    ad = np.abs(d)
    m = ad.max(-1)
    srt = np.sort(ad, -1)
    a, b = srt[..., 1] / m, srt[..., 0] / m
    q = 1 + a * a + b * b
    return (2.0 / n) * np.minimum(np.sqrt(1 + a * a), np.sqrt(1 + b * b)) / q


def angular_error_px(img, want, n):
    """Angle between the stitched and the true direction, in local face pixels."""
    d = img[..., :3] / np.linalg.norm(img[..., :3], axis=-1, keepdims=True)
    w = want / np.linalg.norm(want, axis=-1, keepdims=True)
    cos = np.clip((d * w).sum(-1), -1, 1)
    return np.arccos(cos) / local_pixel_angle(w, n)


@pytest.mark.parametrize(
    "n,size,aperture,tilt,faces",
    [
        (64, 256, 180.0, 0.0, "frblt"),
        (63, 201, 220.0, 0.0, "frbltd"),
        (64, 200, 180.0, 30.0, "frblt"),
        (47, 151, 180.0, 70.0, "frltd"),
        (32, 127, 360.0, 15.0, "frbltd"),
    ],
)
def test_fisheye_analytic_directions(n, size, aperture, tilt, faces):
    img = cube_to_fisheye(scene(n, faces), size, aperture, tilt, alpha=None)
    want, inside = fisheye_truth(size, aperture, tilt)
    err = angular_error_px(img[inside], want[inside], n)
    edge = near_face_edge(want, n)[inside]
    assert edge.sum() > 100
    assert err.mean() < 0.05 and err.max() < 0.5, (err.mean(), err.max())
    assert err[edge].mean() < 0.05 and err[edge].max() < 0.5, (err[edge].mean(), err[edge].max())
    # what the implementation reaches (clamping at face edges instead of sampling the neighbour gives 0.5;
    # clamping only where three faces meet gave 0.10)
    assert err.max() < 0.01
    assert not img[~inside].any()


@pytest.mark.parametrize("n,width", [(64, 256), (63, 250), (31, 130)])
def test_equirect_analytic_directions(n, width):
    img = cube_to_equirect(scene(n), width)
    assert img.shape == (width // 2, width, 3)
    want = equirect_truth(width)
    err = angular_error_px(img, want, n)
    edge = near_face_edge(want, n)
    assert err.mean() < 0.05 and err.max() < 0.5, (err.mean(), err.max())
    assert err[edge].mean() < 0.05 and err[edge].max() < 0.5
    assert err.max() < 0.02


def test_supersampled_directions_and_rim_coverage():
    n, size = 40, 121
    img = cube_to_fisheye(scene(n, "frblt"), size, 180.0, 0.0, supersample=3)
    want, inside = fisheye_truth(size, 180.0, 0.0)
    assert img.shape == (size, size, 4)
    deep = inside & (np.hypot(*np.meshgrid(np.arange(size) - size / 2 + 0.5, np.arange(size) - size / 2 + 0.5)) < size / 2 - 1)
    err = angular_error_px(img[deep], want[deep], n)
    assert err.mean() < 0.05 and err.max() < 0.5
    a = img[..., 3]
    rim = (a > 0) & (a < 1)
    assert rim.sum() > 0 and np.all(a[deep] == 1) and a[0, 0] == 0
    eq = cube_to_equirect(scene(n), 160, supersample=2)
    assert angular_error_px(eq, equirect_truth(160), n).max() < 0.5


def _constant_faces(n, letters="frbltd", channels=1, dtype=np.float32):
    return {f: np.full((n, n, channels), i + 1, dtype) for i, f in enumerate("frbltd") if f in letters}


def test_dome_orientation_by_face_colours():
    out = cube_to_fisheye(_constant_faces(16, "frblt"), 64, alpha=None)[..., 0]
    # values 1 f, 2 r, 3 b, 4 l, 5 t: centre = zenith (t), bottom = front, right = right, top = back
    assert out[32, 32] == 5
    assert out[60, 32] == 1 and out[32, 60] == 2 and out[3, 32] == 3 and out[32, 3] == 4
    fwd = cube_to_fisheye(_constant_faces(16, "frltd"), 64, tilt=90.0, alpha=None)[..., 0]
    assert fwd[32, 32] == 1 and fwd[3, 32] == 5 and fwd[60, 32] == 6 and fwd[32, 60] == 2


def test_equirect_orientation_by_face_colours():
    out = cube_to_equirect(_constant_faces(16), 64)[..., 0]
    assert out[16, 32] == 1 and out[16, 48] == 2 and out[16, 0] == 3 and out[16, 16] == 4
    assert out[0, 10] == 5 and out[31, 50] == 6


def test_alpha_and_dtypes():
    n = 16
    rgba = {f: np.concatenate([np.full((n, n, 3), 1e6, np.float32), np.full((n, n, 1), 0.25, np.float32)], -1)
            for f in "frblt"}
    out = cube_to_fisheye(rgba, 48)
    assert out.shape == (48, 48, 4) and out.dtype == np.float32
    assert out[24, 24, 0] == 1e6 and out[24, 24, 3] == 0.25  # never clamped
    inside = out[..., 3] > 0
    np.testing.assert_allclose(out[inside], np.broadcast_to([1e6, 1e6, 1e6, 0.25], (inside.sum(), 4)), rtol=1e-6)
    assert not out[0, 0].any()
    neg = {f: np.full((n, n), -3.5, np.float64) for f in "frbltd"}
    e = cube_to_equirect(neg, 32)
    assert e.dtype == np.float64
    np.testing.assert_allclose(e, -3.5, rtol=1e-14)  # edge pixels blend several taps: equal to an ulp
    u16 = {f: np.full((n, n, 3), 40000, np.uint16) for f in "frblt"}
    o = cube_to_fisheye(u16, 32)
    assert o.dtype == np.uint16 and o[16, 16].tolist() == [40000, 40000, 40000, 65535] and o[0, 0, 3] == 0
    u8 = {f: (np.arange(n * n).reshape(n, n) % 256).astype(np.uint8) for f in "frbltd"}
    assert cube_to_equirect(u8, 40).dtype == np.uint8
    five = cube_to_fisheye({f: np.ones((n, n, 5), np.float32) for f in "frblt"}, 20)
    assert five.shape == (20, 20, 6)


def test_output_buffer_reuse_equals_fresh():
    from projections.remap import equirect_remap
    from projections.sample import apply_remap

    faces = scene(16, dtype=np.float32)
    m = equirect_remap(64, 16)
    buf = np.full((32, 64, 3), np.nan, np.float32)
    got = apply_remap(m, [faces[f] for f in m.faces], out=buf)
    assert got is buf
    np.testing.assert_array_equal(buf, cube_to_equirect(faces, 64))


def test_missing_and_bad_faces():
    with pytest.raises(MissingFaceError, match="needs cube face 'd'") as info:
        cube_to_fisheye(scene(16, "frblt"), 40, aperture=300.0)  # 5 faces without d reach 270°
    assert pickle.loads(pickle.dumps(info.value)).face == "d"
    with pytest.raises(MissingFaceError, match="'d'"):
        cube_to_fisheye(scene(16, "frblt"), 40, tilt=60.0)
    with pytest.raises(MissingFaceError):
        cube_to_equirect(scene(16, "frblt"), 64)
    faces = scene(16)
    faces["r"] = faces["r"][:8, :8]
    with pytest.raises(ProjectionError, match="face 'r'"):
        cube_to_equirect(faces, 64)
    with pytest.raises(ProjectionError, match="unknown cube face"):
        cube_to_equirect({**scene(8), "x": scene(8)["f"]}, 32)
    with pytest.raises(ProjectionError, match="even"):
        cube_to_equirect(scene(8), 33)


def test_remap_is_cached_per_geometry():
    a = fisheye_remap(33, 8, 180.0, 0.0, 1, ("f", "r", "b", "l", "t"))
    assert fisheye_remap(33, 8, 180.0, 0.0, 1, ("f", "r", "b", "l", "t")) is a
    assert fisheye_remap(33, 8, 181.0, 0.0, 1, tuple("frbltd")) is not a


@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0), (130.0, 35.0, -20.0)])
def test_rig_views_and_stitcher_agree(pose):
    """Faces rendered by the rig's own cameras (world ray directions) stitch into world directions."""
    from projections import Camera, EquirectRig, FisheyeRig

    h, p, b = pose
    cam = Camera(heading=h, pitch=p, bank=b)
    R = cam.rotation()  # world = R @ local
    n = 24
    rig = EquirectRig(width=96, face_size=n)
    faces = {v.name: v.camera.ray_directions() for v in rig.views(cam)}
    got = cube_to_equirect(faces, 96)
    want = equirect_truth(96) @ R.T
    assert angular_error_px(got, want, n).max() < 0.05
    dome = FisheyeRig(size=61, aperture=200.0, tilt=25.0, face_size=n)
    faces = {v.name: v.camera.ray_directions() for v in dome.views(cam)}
    got = cube_to_fisheye(faces, 61, 200.0, 25.0, alpha=None)
    want, inside = fisheye_truth(61, 200.0, 25.0)
    assert angular_error_px(got[inside], (want @ R.T)[inside], n).max() < 0.15


def test_same_layout_as_py360convert():
    """py360convert's c2e (F R B L U D dict) is an independent reading of the same face layout."""
    py360convert = pytest.importorskip("py360convert")
    n, width = 32, 128
    faces = scene(n, dtype=np.float32)
    cube = {"F": faces["f"], "R": faces["r"], "B": faces["b"], "L": faces["l"], "U": faces["t"], "D": faces["d"]}
    theirs = py360convert.c2e(cube, width // 2, width, mode="bilinear", cube_format="dict").astype(np.float64)
    ours = cube_to_equirect(faces, width).astype(np.float64)
    diff = angular_error_px(ours, theirs, n)
    # they sample about half a pixel off (their error against the truth is ~0.8 local px); a face
    # turned or flipped would be tens of pixels off
    assert diff.mean() < 1.0 and diff.max() < 2.0
    assert angular_error_px(theirs, equirect_truth(width), n).mean() > 10 * angular_error_px(
        ours, equirect_truth(width), n).mean()


def test_infinite_depth_stays_infinite_and_never_nan():
    """A sky's depth is inf: it must stay inf, next to finite depth too, never become NaN."""
    n = 16
    rng = np.random.default_rng(3)
    faces = {}
    for f in "frbltd":
        z = rng.uniform(10, 20, (n, n)).astype(np.float32)
        if f in "tb":
            z[:] = np.inf  # sky
        z[rng.random((n, n)) < 0.2] = np.inf
        faces[f] = z[..., None]
    for img in (cube_to_equirect(faces, 64), cube_to_fisheye(faces, 48, 220.0, 10.0, alpha=None),
                cube_to_fisheye(faces, 40, supersample=2, alpha=None)):
        assert not np.isnan(img).any()
        assert np.isinf(img).sum() > 0 and np.isfinite(img).sum() > 0
    zen = cube_to_equirect(faces, 64)
    assert np.all(np.isinf(zen[0]))  # the zenith row sees only the sky face


def test_accuracy_over_random_geometries():
    """Any size, aperture, tilt and face size: the direction error stays far below the limits."""
    hypothesis = pytest.importorskip("hypothesis")
    from hypothesis import strategies as st

    @hypothesis.settings(max_examples=12, deadline=None, derandomize=True)
    @hypothesis.given(n=st.integers(3, 40), size=st.integers(5, 90), aperture=st.floats(10.0, 360.0),
                      tilt=st.floats(-180.0, 180.0), ss=st.integers(1, 2))
    def check(n, size, aperture, tilt, ss):
        img = cube_to_fisheye(scene(n), size, aperture, tilt, ss, alpha=None)
        want, inside = fisheye_truth(size, aperture, tilt)
        if ss == 1:
            err = angular_error_px(img[inside], want[inside], n)
            assert err.mean() < 0.05 and err.max() < 0.5
        else:  # averaged directions: compare away from the rim, where every sample is inside
            r = np.hypot(*np.meshgrid(np.arange(size) + 0.5 - size / 2, np.arange(size) + 0.5 - size / 2))
            deep = r < size / 2 - 1
            if deep.any():
                err = angular_error_px(img[deep], want[deep], n)
                assert err.max() < 0.5
    check()
