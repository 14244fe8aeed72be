"""Every registered projection against its own analytic truth, typed in here; the registry's contract.

The analytic scene of test_stitch.py: each cube face pixel holds its own unit direction
(CONVENTIONS.md's face table, typed in again); stitched, every output pixel must hold the
direction of its own centre, which ``TRUTH`` computes from the projection's definition
(CONVENTIONS.md for fisheye and equirect; the module docstrings for cylindrical and the
truncated / off-axis fisheye) with numpy, independently of the numba direction functions.
A projection without a truth here fails ``test_every_projection_has_a_truth``.
"""
from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest

from projections import (PROJECTIONS, RIGS, Assembly, CylindricalRig, TruncatedFisheyeRig, cube_to_fisheye,
                         cube_to_projection)
from projections.errors import ProjectionParameterError
from projections.remap import MissingFaceError, build_remap, equirect_remap, fisheye_remap, remap_for
from projections.sample import apply_remap

TABLE = {
    "f": lambda a, b: (a, b, np.ones_like(a)),
    "r": lambda a, b: (np.ones_like(a), b, -a),
    "b": lambda a, b: (-a, b, -np.ones_like(a)),
    "l": lambda a, b: (-np.ones_like(a), b, a),
    "t": lambda a, b: (a, np.ones_like(a), -b),
    "d": lambda a, b: (a, -np.ones_like(a), b),
}


def scene(n, letters="frbltd"):
    j = np.arange(n)
    a, b = np.meshgrid(2 * (j + 0.5) / n - 1, 1 - 2 * (j + 0.5) / n)
    out = {}
    for f in letters:
        d = np.stack(TABLE[f](a, b), -1)
        out[f] = d / np.linalg.norm(d, axis=-1, keepdims=True)
    return out


def local_pixel_angle(d, n):
    """Angle (radians) a face pixel spans where direction d falls (the smaller side), as in test_stitch.py."""
    s = np.sort(np.abs(d), -1)
    a, b = s[..., 1] / s[..., 2], s[..., 0] / s[..., 2]
    return (2.0 / n) * np.minimum(np.sqrt(1 + a * a), np.sqrt(1 + b * b)) / (1 + a * a + b * b)


def error_px(img, want, n):
    d = img[..., :3] / np.linalg.norm(img[..., :3], axis=-1, keepdims=True)
    w = want / np.linalg.norm(want, axis=-1, keepdims=True)
    return np.arccos(np.clip((d * w).sum(-1), -1, 1)) / local_pixel_angle(w, n)


def _grid(w, h):
    return np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)  # (col, row) of pixel centres


def _dome(x, y, aperture, tilt):
    r = np.hypot(x, y)
    th, phi = r * math.radians(aperture) / 2, np.arctan2(y, x)
    d = np.stack([np.sin(th) * np.cos(phi), np.cos(th), -np.sin(th) * np.sin(phi)], -1)
    t = math.radians(tilt)
    rot = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])  # zenith → front
    return d @ rot.T, r <= 1


def truth_fisheye(a):
    s = a["size"]
    col, row = _grid(s, s)
    return _dome(2 * col / s - 1, 1 - 2 * row / s, a["aperture"], a["tilt"])


def truth_equirect(a):
    w = a["width"]
    col, row = _grid(w, w // 2)
    lam, phi = 2 * np.pi * (col / w - 0.5), np.pi * (0.5 - row / (w // 2))
    return np.stack([np.cos(phi) * np.sin(lam), np.sin(phi), np.cos(phi) * np.cos(lam)], -1), np.ones(lam.shape, bool)


def truth_cylindrical(a):
    w, h, hfov = a["width"], a["height"], math.radians(a["hfov"])
    col, row = _grid(w, h)
    lam = hfov * (col / w - 0.5)
    v = (h / 2 - row) * hfov / w
    return np.stack([np.sin(lam), v, np.cos(lam)], -1), np.ones(lam.shape, bool)


def truth_truncated_fisheye(a):
    w, h, circle = a["width"], a["height"], a["circle"]
    col, row = _grid(w, h)
    x = (col - (w / 2 + a["offset_x"])) / (circle / 2)
    y = ((h / 2 - a["offset_y"]) - row) / (circle / 2)
    d, inside = _dome(x, y, a["aperture"], a["tilt"])
    p = np.asarray(a["projector"], float)
    # the lens ray p + t·d meets the unit dome: t² + 2(p·d)t + |p|² − 1 = 0, the positive root
    b = d @ p
    t = -b + np.sqrt(b * b - p @ p + 1)
    return p + t[..., None] * d, inside


TRUTH = {"fisheye": truth_fisheye, "equirect": truth_equirect, "cylindrical": truth_cylindrical,
         "truncated_fisheye": truth_truncated_fisheye}

CASES = [
    ("fisheye", dict(size=150, aperture=180.0, tilt=0.0), 48),
    ("fisheye", dict(size=131, aperture=230.0, tilt=40.0), 41),
    ("equirect", dict(width=200), 48),
    ("cylindrical", dict(width=256, height=96, hfov=360.0), 48),
    ("cylindrical", dict(width=180, height=40, hfov=360.0), 45),  # 4 faces: f r b l
    ("cylindrical", dict(width=150, height=110, hfov=100.0), 40),
    ("truncated_fisheye", dict(width=192, height=108, circle=192, offset_x=0.0, offset_y=-20.0, aperture=180.0,
                               tilt=0.0, projector=(0.0, 0.0, 0.0)), 48),
    ("truncated_fisheye", dict(width=160, height=90, circle=210, offset_x=7.5, offset_y=30.0, aperture=200.0,
                               tilt=25.0, projector=(0.0, 0.0, 0.0)), 40),
    ("truncated_fisheye", dict(width=160, height=120, circle=150, offset_x=0.0, offset_y=0.0, aperture=180.0,
                               tilt=20.0, projector=(0.1, -0.3, -0.45)), 44),  # lens behind and below the centre
]


def _assembly(name, params, n):
    rig = RIGS[name]
    fields = {f.name for f in dataclasses.fields(rig)}
    kw = {k: v for k, v in params.items() if k in fields}
    if "projector" in params and "projector_x" in fields:
        kw.update(zip(("projector_x", "projector_y", "projector_z"), params["projector"]))
    return rig(face_size=n, **kw).assembly()


def test_every_projection_has_a_truth_and_a_case():
    assert set(TRUTH) == set(PROJECTIONS)
    assert {c[0] for c in CASES} == set(PROJECTIONS)


@pytest.mark.parametrize("name,params,n", CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_analytic_directions(name, params, n):
    a = _assembly(name, params, n)
    for k, v in params.items():  # the rig carried every setting into its assembly
        assert a[k] == (tuple(v) if isinstance(v, tuple) else v), k
    img = cube_to_projection(scene(n, a["faces"]), a, alpha=None)
    want, inside = TRUTH[name](a)
    assert img.shape[:2] == want.shape[:2] == (PROJECTIONS[name].geometry(a).shape)
    assert img.shape[:2][::-1] == PROJECTIONS[name].geometry(a).size
    err = error_px(img[inside], want[inside], n)
    assert inside.sum() > 1000
    assert err.mean() < 0.05 and err.max() < 0.5, (err.mean(), err.max())
    assert err.max() < 0.05, err.max()  # what the implementation reaches
    assert not img[~inside].any()
    if PROJECTIONS[name].outside:
        alpha = cube_to_projection(scene(n, a["faces"]), a)[..., 3]
        assert np.array_equal(alpha > 0, inside)


def test_cylindrical_needs_four_faces_until_it_sees_past_35_degrees():
    # the side faces reach up to atan(1/sqrt 2) = 35.26 degrees at their corners
    assert CylindricalRig(width=360, height=80).face_letters() == ("f", "r", "b", "l")  # tan 40° = 0.70 < 0.707
    assert CylindricalRig(width=360, height=82).face_letters() == tuple("frbltd")
    assert CylindricalRig(width=100, height=20, hfov=60.0).face_letters() == ("f",)
    a = CylindricalRig(width=360, height=80, face_size=24).assembly()
    with pytest.raises(MissingFaceError, match="'t'"):
        remap_for(Assembly.make("cylindrical", **{**dict(a.params), "height": 120}))


def test_truncated_fisheye_with_a_centred_circle_is_the_angular_fisheye():
    a = TruncatedFisheyeRig(width=90, height=90, aperture=210.0, tilt=35.0, face_size=20, faces=6).assembly()
    m, f = remap_for(a), fisheye_remap(90, 20, 210.0, 35.0, 1, tuple("frbltd"))
    for k in ("base", "fx", "fy", "ex_ptr", "ex_idx"):
        np.testing.assert_array_equal(getattr(m, k), getattr(f, k))
    np.testing.assert_allclose(m.ex_w, f.ex_w, rtol=1e-12)


def test_off_axis_lens_needs_six_faces_and_stays_inside_the_dome():
    assert TruncatedFisheyeRig(projector_z=-0.3).face_letters() == tuple("frbltd")
    assert TruncatedFisheyeRig().face_letters() == tuple("frblt")
    assert [p[0] for p in TruncatedFisheyeRig(projector_z=-0.3, faces=5).validate()] == ["faces"]
    assert [p[0] for p in TruncatedFisheyeRig(projector_y=-1.0).validate()] == ["projector_x"]
    assert [p[0] for p in TruncatedFisheyeRig(offset_y=float("nan")).validate()] == ["offset_y"]
    with pytest.raises(ProjectionParameterError, match="inside the dome"):
        remap_for(Assembly.make("truncated_fisheye", width=8, height=8, projector=(0.0, 1.5, 0.0), face_size=4))


def test_registry_entries_are_whole():
    for name in PROJECTIONS:
        proj = PROJECTIONS[name]
        assert proj.name == name and RIGS[name] is proj.rig
        rig = proj.rig
        assert dataclasses.is_dataclass(rig) and rig.__dataclass_params__.frozen
        for f in dataclasses.fields(rig):
            assert f.metadata.get("doc") and f.default is not dataclasses.MISSING, (name, f.name)
        assert rig().validate() == []
        a = rig().assembly()
        assert a.kind == name and set(a["faces"]) <= set("frbltd") and a["face_size"] == rig().face_size
        assert pickle.loads(pickle.dumps(a)) == a
        g = proj.geometry(a)
        assert len(g.shape) == 2 and all(isinstance(v, float) for v in g.params)
    with pytest.raises(ProjectionParameterError, match="known: fisheye, equirect, cylindrical, truncated_fisheye, "
                                                      "stereo_crop"):
        Assembly("cylindrcal")


def test_cached_maps_are_read_only():
    m = equirect_remap(48, 12)
    for arr in (m.base, m.fx, m.fy, m.ex_ptr, m.ex_idx, m.ex_w):
        assert not arr.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0
    with pytest.raises(ValueError):
        np.copyto(m.base, 0)
    assert equirect_remap(48, 12) is m
    faces = [np.ones((12, 12, 1), np.float32)] * 6
    np.testing.assert_allclose(apply_remap(m, faces), 1.0, rtol=1e-6)  # the sampler reads read-only maps


def _corner_pixels(want, n, within=1.0):
    """Output pixels whose direction is within ``within`` face pixels of a cube corner (3 faces meet)."""
    s = np.sort(np.abs(want), -1)
    gap1 = (1 - s[..., 1] / s[..., 2]) * n / 2
    gap0 = (1 - s[..., 0] / s[..., 2]) * n / 2
    return (gap1 < within) & (gap0 < within)


@pytest.mark.parametrize("n,size,aperture,tilt,faces", [(64, 200, 180.0, 30.0, "frblt"), (40, 301, 360.0, 0.0, "frbltd"),
                                                        (33, 257, 250.0, 50.0, "frbltd")])
def test_cube_corners_are_sampled_from_the_third_face(n, size, aperture, tilt, faces):
    """Where three faces meet, a ghost tap lands beyond the neighbour's edge too: it is sampled from the
    third face (clamping it into the neighbour gave errors up to 0.1 local px)."""
    img = cube_to_fisheye(scene(n, faces), size, aperture, tilt, alpha=None)
    want, inside = truth_fisheye({"size": size, "aperture": aperture, "tilt": tilt})
    corner = _corner_pixels(want, n) & inside
    assert corner.sum() >= 4
    err = error_px(img[corner], want[corner], n)
    assert err.max() < 0.01, err.max()


def test_a_new_projection_is_one_registration():
    """A projection added at run time (a mirrored equirect) is a rig, an assembly kind and a map at once."""
    from projections.proj.base import Projection
    from projections.proj import equirect

    def mirrored(row, col, p):
        ok, x, y, z = 1.0, 0.0, 0.0, 0.0
        lam = 2.0 * math.pi * (col / p[0] - 0.5)
        phi = math.pi * (0.5 - row / p[1])
        return ok, -math.cos(phi) * math.sin(lam), math.sin(phi), math.cos(phi) * math.cos(lam)

    proj = Projection("mirrored_test", equirect.EquirectRig, mirrored, equirect.geometry)
    PROJECTIONS.add("mirrored_test", proj)
    try:
        a = Assembly.make("mirrored_test", width=64, face_size=16, faces=tuple("frbltd"))
        img = cube_to_projection(scene(16), a)
        want, _ = truth_equirect({"width": 64})
        want[..., 0] *= -1
        assert error_px(img, want, 16).max() < 0.05
    finally:
        PROJECTIONS._targets.pop("mirrored_test")
        PROJECTIONS._loaded.pop("mirrored_test")
    build_remap.cache_clear()


@pytest.mark.parametrize("channels", [1, 2, 3, 4, 5, 8])
def test_float32_vector_blend_matches_float64_for_any_channel_count(channels):
    """The float32 sampler blends 4 channels at a time and reads past a pixel's last channel: any channel count
    must give the float64 result (to float32 rounding), up to the faces' last pixels."""
    rng = np.random.default_rng(channels)
    n = 12
    faces64 = {f: rng.uniform(-3, 7, (n, n, channels)) for f in "frbltd"}
    faces32 = {f: a.astype(np.float32) for f, a in faces64.items()}
    for a in (Assembly.make("equirect", width=96, face_size=n, faces=tuple("frbltd")),
              Assembly.make("fisheye", size=70, aperture=250.0, tilt=20.0, face_size=n, faces=tuple("frbltd"))):
        got = cube_to_projection(faces32, a, alpha="add")
        want = cube_to_projection({f: v.astype(np.float32).astype(np.float64) for f, v in faces64.items()}, a,
                                  alpha="add")
        assert got.dtype == np.float32 and got.shape == want.shape
        np.testing.assert_allclose(got, want, rtol=2e-6, atol=2e-6)


def test_flat_float32_stays_exactly_flat_across_face_edges():
    """A constant stays that constant everywhere, at face edges (tap lists) and cube corners too."""
    for value in (5.0, 0.1, -3.7e5):
        faces = {f: np.full((16, 16, 3), value, np.float32) for f in "frbltd"}
        assert np.all(cube_to_projection(faces, Assembly.make("equirect", width=128)) == np.float32(value))
        dome = cube_to_fisheye(faces, 90, 300.0, 30.0, alpha=None)
        assert set(np.unique(dome)) <= {np.float32(value), np.float32(0.0)}


def test_infinities_and_nan_in_the_vector_blend():
    n = 8
    faces = {f: np.full((n, n, 3), 2.0, np.float32) for f in "frbltd"}
    faces["f"][2:6, 2:6, 0] = np.inf   # a sky's depth, next to finite values
    faces["f"][3, 3, 1] = np.nan
    faces["f"][2:6, 2:6, 2] = -np.inf
    out = cube_to_projection(faces, Assembly.make("equirect", width=64))
    r, g, b = out[..., 0], out[..., 1], out[..., 2]
    assert np.isinf(r).any() and np.all(np.isinf(r) == np.isinf(b)) and np.all(r[np.isinf(r)] > 0)
    assert np.all(b[np.isinf(b)] < 0) and not np.isnan(r).any() and not np.isnan(b).any()
    assert np.isnan(g).sum() >= 1 and np.all(np.isfinite(g) | np.isnan(g))


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.int16, np.int8])
@pytest.mark.parametrize("channels", [1, 3, 4])
def test_small_integers_match_their_float_blend(dtype, channels):
    """8/16-bit faces are blended in float32 (lerps) and rounded back: the float64 blend, rounded (16-bit: to
    within 1, float32 carrying 24 bits)."""
    info = np.iinfo(dtype)
    rng = np.random.default_rng(channels)
    n = 10
    faces = {f: rng.integers(info.min, info.max, (n, n, channels), endpoint=True).astype(dtype) for f in "frbltd"}
    a = Assembly.make("truncated_fisheye", width=60, height=40, circle=70, aperture=230.0, projector=(0.0, 0.2, -0.3),
                      face_size=n, faces=tuple("frbltd"))
    got = cube_to_projection(faces, a, alpha="add")
    ref = cube_to_projection({f: v.astype(np.float64) for f, v in faces.items()}, a, alpha="add")
    assert got.dtype == dtype
    diff = got[..., :channels].astype(np.int64) - np.clip(np.rint(ref[..., :channels]), info.min, info.max)
    assert np.abs(diff).max() <= (0 if info.bits == 8 else 1) and (diff != 0).mean() < 0.01
    assert set(np.unique(got[..., -1])) <= {0, info.max} or dtype in (np.int8, np.int16)


def test_bad_geometries_name_their_field():
    assert [p[0] for p in CylindricalRig(hfov=0.0).validate()] == ["hfov"]
    assert [p[0] for p in CylindricalRig(width=0, height=40000).validate()] == ["width", "height"]
    assert [p[0] for p in CylindricalRig(width=4000, supersample=9).validate()] == ["supersample"]
    with pytest.raises(ProjectionParameterError, match="hfov: must be in"):
        remap_for(Assembly.make("cylindrical", width=8, height=8, hfov=400.0, face_size=4))
    with pytest.raises(ProjectionParameterError, match="aperture"):
        remap_for(Assembly.make("truncated_fisheye", width=8, height=8, aperture=0.0, face_size=4))
    with pytest.raises(ProjectionParameterError, match="width: equirect width must be even"):
        equirect_remap(33, 8)
    err = pickle.loads(pickle.dumps(ProjectionParameterError("hfov", "x")))
    assert err.name == "hfov" and not err.retryable
