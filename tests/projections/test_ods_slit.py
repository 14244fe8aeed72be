"""The slit route (projections/slit.py) against the direct per-pixel rays and against the error hand geometry predicts.

A strip of azimuth width 2π/N puts the eye up to half a strip (π/N) away from
a pixel's own azimuth on the circle of radius e/2, i.e. the tile's eye is
(e/2)·(π/N) from the pixel's, across the ray; a point at distance D then
appears (e/2)(π/N)/D radians off, which is e·W/(4·N·D) pixels of a W-wide
panorama (2π/W radians each).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from projections import Camera
from projections.ods import OdsRig, slit_assembly_rays
from projections.rays import RayCamera, RayImage
from projections.slit import assemble_slits, ground, slit_error, slit_rays, slit_tiles, sphere, tile_camera

PANORAMA = RayImage("equirect", 256, 256, eye="top_bottom", ipd=0.4)


@pytest.mark.parametrize("img", [
    PANORAMA,
    RayImage("equirect", 128, 32, eye="side_by_side", ipd=0.4, falloff=None, zero_parallax=3.0),
    RayImage("fisheye", 96, 96, eye="L", ipd=0.4, tilt=35.0, zero_parallax=3.0),
    RayImage("fisheye", 96, 96, eye="R", ipd=0.4, aperture=220.0, falloff=20.0),
], ids=lambda i: f"{i.lens}-{i.eye}")
def test_every_pixel_has_a_tile_whose_frustum_holds_it(img):
    tiles = slit_tiles(img, 24, 3)
    inside, index, origin, direction = slit_rays(img, 24, 3)
    assert (index[inside] >= 0).all() and (index[~inside] == -1).all()
    for i in np.unique(index[inside]):
        t = tiles[i]
        s = direction[index == i]
        z = s @ np.asarray(t.forward)
        tan = math.tan(math.radians(t.fov) / 2)
        a = s @ np.asarray(t.right) / (z * tan)
        b = s @ np.asarray(t.up) / (z * tan) * t.width / t.height
        margin = 1.0 / t.width  # at least half a pixel inside the edge for the bilinear sample
        assert (z > 0).all() and np.abs(a).max() < 1 - margin and np.abs(b).max() < 1 - margin * t.width / t.height
        assert np.allclose(origin[index == i], t.origin)


def test_strip_error_is_the_hand_estimate():
    img = RayImage("equirect", 512, 512, eye="top_bottom", ipd=0.5, falloff=None)
    for strips, dist in ((16, 2.0), (64, 2.0), (64, 8.0)):
        err = slit_error(img, strips, 2, sphere(dist))
        want = img.ipd * 512 / (4 * strips * dist)
        assert 0.8 * want < np.nanmax(err) < 1.05 * want, (strips, dist, np.nanmax(err), want)


def test_points_at_the_zero_parallax_distance_are_exact():
    img = RayImage("equirect", 256, 256, eye="top_bottom", ipd=0.5, zero_parallax=4.0)
    assert np.nanmax(slit_error(img, 16, 2, sphere(4.0))) < 1e-6
    assert np.nanmax(slit_error(img, 16, 2, sphere(1.0))) > 0.1


def test_more_strips_and_bands_bring_the_error_under_half_a_pixel():
    # a viewer 1.7 m above level ground, real eyes: the table in docs/projections.md at a quarter of its width
    img = RayImage("equirect", 1024, 1024, eye="top_bottom", ipd=0.064)
    scene = ground(1.7, 1000.0)
    coarse = np.nanmax(slit_error(img, 32, 2, scene))
    fine = np.nanmax(slit_error(img, 64, 8, scene))
    assert coarse > 0.5 > fine


def test_the_rigs_slit_views_and_assembly_agree():
    rig = OdsRig(width=64, ipd=0.5, zero_parallax=10.0, falloff=50.0, method="slit", strips=16, bands=2)
    views = rig.views(Camera((1.0, 2.0, 3.0), heading=45.0))
    rays, strips, bands = slit_assembly_rays(rig.assembly())
    assert rays == rig.ray_image() and (strips, bands) == (16, 2)
    assert [v.name for v in views] == [t.name for t in slit_tiles(rays, 16, 2)]
    assert rig.assembly().kind == "ods_slit"
    assert OdsRig(width=64, method="slit").validate() == [] and OdsRig(width=64, method="slit").slits() == (8, 1)
    assert OdsRig(width=4096, method="slit").slits() == (103, 21)
