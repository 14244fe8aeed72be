"""The per-pixel ray generator and ODS geometry against hand geometry (docs/conventions.md, not the code's formulas).

The disparity tests place a point at a known distance, find (by a root search on
the generator's rays) the continuous pixel where each eye sees it, and compare
with where hand geometry says it must be: the eye's ray is the tangent from the
point to the eyes' circle of radius r = IPD/2, so in the horizontal plane it
leaves at azimuth λ − σ·asin(r/ρ) (σ = −1 left, +1 right; ρ the point's
horizontal distance) and climbs at tan φ' = height / √(ρ² − r²).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from projections import RIGS, Camera
from projections.errors import ProjectionParameterError
from projections.ods import OdsFisheyeRig, OdsRig
from projections.rays import RayCamera, RayImage, falloff_scale


def where_seen(img: RayImage, point, start) -> np.ndarray:
    """Continuous (row, col) whose ray passes through ``point`` (rig-local), searched from ``start``."""
    p = np.asarray(point, float)

    def residual(rc):
        inside, o, d = img.rays(rows=rc[0], cols=rc[1])
        return np.cross(d, p - o) / np.linalg.norm(p - o)

    sol = least_squares(residual, np.asarray(start, float), xtol=1e-14, ftol=1e-14, gtol=1e-14, diff_step=1e-7)
    assert np.abs(sol.fun).max() < 1e-9
    return sol.x


def equirect_pixel(lam, phi, w, h):
    """docs/conventions.md's equirect formula inverted: (row, col) of azimuth λ and elevation φ."""
    return np.array([h * (0.5 - phi / math.pi), w * (lam / (2 * math.pi) + 0.5)])


def fisheye_pixel(v, size, aperture=180.0):
    """(row, col) of a rig-local unit direction in a tilt-0 dome master, by the conventions' formulas inverted."""
    th = math.acos(v[1])
    phi = math.atan2(-v[2], v[0])
    r = th / math.radians(aperture / 2)
    x, y = r * math.cos(phi), r * math.sin(phi)
    return np.array([(1 - y) * size / 2, (x + 1) * size / 2])


def sph(lam, phi, dist):
    return dist * np.array([math.cos(phi) * math.sin(lam), math.sin(phi), math.cos(phi) * math.cos(lam)])


DIRECTIONS = [(math.radians(a), math.radians(e)) for a in range(-170, 180, 25) for e in (-50, -20, 0, 15, 45)]


# --- the lenses, by hand -------------------------------------------------------------------------------

def test_pinhole_rays_are_the_cameras():
    cam = Camera((10.0, -4.0, 30.0), heading=33.0, pitch=-12.0, bank=7.0, fov=70.0, width=12, height=8, shift=(0.1, -0.05))
    img = RayImage("pinhole", 12, 8, fov=70.0, shift=(0.1, -0.05))
    inside, o, d = img.world_rays(cam)
    assert inside.all() and np.allclose(o, cam.position) and np.allclose(d, cam.ray_directions(), atol=1e-12)


def test_fisheye_lens_follows_the_dome_master_layout():
    img = RayImage("fisheye", 101, 101)
    _, _, d = img.rays(rows=[50.5, 101.0, 50.5, 50.5, 0.0], cols=[50.5, 50.5, 101.0, 0.0, 50.5])
    # centre: zenith; bottom edge: front; right edge: +x; left: -x; top: back
    assert np.allclose(d, [[0, 1, 0], [0, 0, 1], [1, 0, 0], [-1, 0, 0], [0, 0, -1]], atol=1e-12)
    inside, _, d = img.rays(rows=[0.5], cols=[0.5])
    assert not inside[0] and not d.any()  # a corner is outside the circle
    forward = RayImage("fisheye", 11, 11, tilt=90.0)
    assert np.allclose(forward.rays(rows=5.5, cols=5.5)[2], [0, 0, 1])  # tilt 90 looks forward
    tilted = RayImage("fisheye", 11, 11, tilt=30.0)
    assert np.allclose(tilted.rays(rows=5.5, cols=5.5)[2], [0, math.cos(math.radians(30)), math.sin(math.radians(30))])


def test_equirect_lens_follows_the_panorama_layout():
    img = RayImage("equirect", 16, 8)
    _, _, d = img.rays(rows=[4.0, 4.0, 4.0, 0.0, 8.0], cols=[8.0, 0.0, 12.0, 3.0, 3.0])
    assert np.allclose(d, [[0, 0, 1], [0, 0, -1], [1, 0, 0], [0, 1, 0], [0, -1, 0]], atol=1e-12)


def test_the_left_eye_sits_left_of_each_direction():
    # conventions: left origin (e/2)(-cos λ, 0, sin λ): looking forward it is at -x, looking right (+x) it is at +z
    img = RayImage("equirect", 16, 8, eye="L", ipd=2.0, falloff=None)
    _, o, _ = img.rays(rows=[4.0, 4.0, 4.0], cols=[8.0, 12.0, 0.0])
    assert np.allclose(o, [[-1, 0, 0], [0, 0, 1], [1, 0, 0]], atol=1e-12)
    _, o_r, _ = img.replace(eye="R").rays(rows=[4.0, 4.0, 4.0], cols=[8.0, 12.0, 0.0])
    assert np.allclose(o_r, -o)


def test_packed_layouts_put_the_left_eye_on_top_and_on_the_left():
    tb = RayImage("equirect", 16, 16, eye="top_bottom", ipd=2.0, falloff=None)
    _, o, d = tb.rays(rows=[4.0, 12.0], cols=[8.0, 8.0])
    assert np.allclose(o, [[-1, 0, 0], [1, 0, 0]]) and np.allclose(d, [[0, 0, 1], [0, 0, 1]])
    sbs = RayImage("equirect", 32, 8, eye="side_by_side", ipd=2.0, falloff=None)
    _, o, d = sbs.rays(rows=[4.0, 4.0], cols=[8.0, 24.0])
    assert np.allclose(o, [[-1, 0, 0], [1, 0, 0]]) and np.allclose(d, [[0, 0, 1], [0, 0, 1]])


def test_world_rays_follow_the_camera():
    cam = Camera((5.0, 6.0, 7.0), heading=90.0)  # the rig's front is east, its right is south
    img = RayImage("equirect", 16, 8, eye="L", ipd=2.0, falloff=None)
    _, o, d = img.world_rays(cam, rows=4.0, cols=8.0)
    assert np.allclose(d, [1, 0, 0]) and np.allclose(o, [5.0, 7.0, 7.0])  # left of east is north


# --- disparity against hand geometry -------------------------------------------------------------------

@pytest.mark.parametrize("dist", [3.0, 40.0])
def test_equirect_disparity_is_the_analytic_ods_disparity(dist):
    w, h, ipd = 2048, 1024, 0.8
    r = ipd / 2
    left = RayImage("equirect", w, h, eye="L", ipd=ipd, falloff=None)
    right = left.replace(eye="R")
    for lam, phi in DIRECTIONS:
        p = sph(lam, phi, dist)
        rho, height = math.hypot(p[0], p[2]), p[1]
        start = equirect_pixel(lam, phi, w, h)
        got = {eye: where_seen(img, p, start) for eye, img in (("L", left), ("R", right))}
        for eye, sigma in (("L", -1.0), ("R", 1.0)):
            want = equirect_pixel(lam - sigma * math.asin(r / rho), math.atan2(height, math.sqrt(rho**2 - r**2)), w, h)
            assert np.abs(got[eye] - want).max() < 0.05, (eye, lam, phi, got[eye], want)
        disparity = got["L"][1] - got["R"][1]
        assert abs(disparity - 2 * math.asin(r / rho) * w / (2 * math.pi)) < 0.05
        assert abs(got["L"][0] - got["R"][0]) < 0.05  # no vertical disparity


def test_zero_parallax_turns_the_rays_toward_the_convergence_distance():
    # In the horizontal plane, with f: ρ sin δ + σ (rρ/f) cos δ = σ r (the ray from the eye through the point f·d),
    # so δ = σ [asin(r / (ρ √(1 + r²/f²))) − atan(r/f)]; the point is seen at azimuth λ − δ.
    w, h, ipd, f = 2048, 1024, 0.5, 6.0
    r = ipd / 2
    left = RayImage("equirect", w, h, eye="L", ipd=ipd, zero_parallax=f, falloff=None)
    right = left.replace(eye="R")
    for dist in (2.0, 6.0, 50.0):
        for lam in np.radians([-150.0, -30.0, 0.0, 70.0, 179.0]):
            p = sph(lam, 0.0, dist)
            start = equirect_pixel(lam, 0.0, w, h)
            got = {eye: where_seen(img, p, start) for eye, img in (("L", left), ("R", right))}
            delta = math.asin(r / (dist * math.sqrt(1 + r * r / f / f))) - math.atan(r / f)
            want = 2 * delta * w / (2 * math.pi)
            assert abs((got["L"][1] - got["R"][1]) - want) < 0.05
            assert abs(got["L"][0] - got["R"][0]) < 0.05
            if dist == f:
                assert abs(got["L"][1] - got["R"][1]) < 1e-6  # on the screen


def test_fisheye_disparity_is_the_analytic_ods_disparity():
    size, ipd, dist = 2048, 0.8, 5.0
    r = ipd / 2
    left = RayImage("fisheye", size, size, eye="L", ipd=ipd, falloff=None)
    right = left.replace(eye="R")
    for lam, phi in DIRECTIONS:
        if phi < math.radians(10):
            continue  # a 180 degree dome sees the upper hemisphere
        p = sph(lam, phi, dist)
        rho, height = math.hypot(p[0], p[2]), p[1]
        start = fisheye_pixel(p / dist, size)
        seen = {}
        for eye, sigma, img in (("L", -1.0, left), ("R", 1.0, right)):
            got = where_seen(img, p, start)
            want = fisheye_pixel(sph(lam - sigma * math.asin(r / rho), math.atan2(height, math.sqrt(rho**2 - r**2)), 1.0),
                                 size)
            assert np.abs(got - want).max() < 0.05, (eye, lam, phi, got, want)
            seen[eye] = got
        # the disparity is along the circle of elevation: its length is the azimuth difference at that radius
        radius = (math.pi / 2 - math.atan2(height, math.sqrt(rho**2 - r**2))) / (math.pi / 2) * size / 2
        assert abs(np.linalg.norm(seen["L"] - seen["R"]) - 2 * radius * math.sin(math.asin(r / rho))) < 0.05


def test_falloff_merges_the_eyes_at_the_zenith():
    size, ipd = 512, 2.0
    left = RayImage("fisheye", size, size, eye="L", ipd=ipd, falloff=60.0)
    right = left.replace(eye="R")
    p = np.array([0.0, 7.0, 0.0])  # straight overhead
    a = where_seen(left, p, (size / 2 + 3, size / 2 - 2))
    b = where_seen(right, p, (size / 2 - 3, size / 2 + 2))
    assert np.allclose(a, (size / 2, size / 2), atol=0.05) and np.allclose(b, a, atol=0.05)
    # s(φ): 1 up to the start, ½ halfway to the zenith (smoothstep), 0 at it; the panorama's also at the nadir
    assert falloff_scale(np.radians([0, 60, 75, 90]), 60.0, False).tolist() == pytest.approx([1, 1, 0.5, 0])
    assert falloff_scale(np.radians([-60, -75, -90]), 60.0, True).tolist() == pytest.approx([1, 0.5, 0])
    assert falloff_scale(np.radians([-90]), 60.0, False).tolist() == [1.0]
    _, o, _ = RayImage("equirect", 64, 32, eye="L", ipd=ipd).rays(rows=[0.0, 32.0, 16.0], cols=[10.0, 10.0, 32.0])
    assert np.allclose(o[:2], 0.0) and np.allclose(o[2], [-1, 0, 0])


def test_zero_ipd_gives_the_mono_rays():
    for lens, w, h in (("equirect", 32, 16), ("fisheye", 24, 24)):
        mono = RayImage(lens, w, h)
        _, o0, d0 = mono.rays()
        for eye in ("L", "R"):
            _, o, d = mono.replace(eye=eye, ipd=0.0, zero_parallax=3.0).rays()
            assert not o.any() and np.array_equal(d, d0)


# --- rigs ----------------------------------------------------------------------------------------------

def test_rigs_are_registered_and_plan_their_views():
    assert RIGS["ods"] is OdsRig and RIGS["ods_fisheye"] is OdsFisheyeRig
    cam = Camera((1.0, 2.0, 3.0), heading=20.0, fov=60.0)
    (main,) = OdsRig(width=64).views(cam)
    assert isinstance(main.camera, RayCamera) and (main.camera.width, main.camera.height) == (64, 64)
    assert main.camera.rays.eye == "top_bottom" and main.camera.position == cam.position
    (sbs,) = OdsRig(width=64, layout="side_by_side").views(cam)
    assert (sbs.camera.width, sbs.camera.height) == (128, 32)
    eyes = OdsFisheyeRig(size=32, tilt=20.0, ipd=1.0).views(cam)
    assert [(v.name, v.camera.rays.eye, v.camera.rays.tilt) for v in eyes] == [("L", "L", 20.0), ("R", "R", 20.0)]
    assert OdsRig().assembly() is None and OdsFisheyeRig().assembly() is None


def test_rigs_name_their_bad_fields():
    assert {f for f, _ in OdsRig(width=63, ipd=-1, zero_parallax=0, falloff=95, layout="x").validate()} == {
        "width", "ipd", "zero_parallax", "falloff", "layout"}
    assert {f for f, _ in OdsFisheyeRig(size=0, aperture=400, tilt=200).validate()} == {"size", "aperture", "tilt"}
    assert [f for f, _ in OdsRig(method="slit", strips=4, bands=0).validate()] == ["strips", "bands"]
    with pytest.raises(ProjectionParameterError):
        RayImage("cylinder", 4, 4)
    with pytest.raises(ProjectionParameterError):
        RayCamera(width=4, height=4, rays=RayImage("equirect", 8, 4))
