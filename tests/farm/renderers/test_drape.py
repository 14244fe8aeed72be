"""Features drawn on the terrain by the built-in renderer, against independent truth.

A line's coverage of a pixel is measured as ``1 - black/plain``: the same view
rendered with the line in opaque black and without it (the lighting and the
ground's texture cancel in the ratio). Positions are checked against the pinhole
camera math written out here, and occlusion against the depth pass.
"""
from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from farm.renderers import BuiltinRenderer, render_heightfield
from farm.renderers.builtin.drawings import Drawings
from projections.camera import Camera
from terrain.geo.features import FeatureStyle, Overlay, PointLabel, SegmentSet
from terrain.heightfield import Heightfield

FAST = BuiltinRenderer(shadows=False, haze_distance=None, surroundings="sky")
DATA = os.path.join(os.path.dirname(__file__), "data")


def one_segment(a, b, width, pixels=False, rgba=(0.0, 0.0, 0.0, 1.0)) -> Drawings:
    return Drawings(SegmentSet(np.array([a], np.float64), np.array([b], np.float64), np.array([rgba], np.float32),
                               np.array([width], np.float32), np.array([pixels])))


def coverage(hf, cam, drawings, settings=FAST) -> tuple[np.ndarray, dict]:
    plain = render_heightfield(hf, cam, settings)
    black = render_heightfield(hf, cam, settings, drawings=drawings)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = 1.0 - black["rgb"][..., 1] / plain["rgb"][..., 1]
    return np.where(plain["alpha"] > 0, c, 0.0), plain


def pinhole_row_col(cam: Camera, p) -> tuple[float, float]:
    """The pinhole projection written out (docs/conventions.md): continuous (row, col), centres at integers."""
    h, p_, b = (math.radians(v) for v in (cam.heading, cam.pitch, cam.bank))
    fwd = np.array([math.sin(h) * math.cos(p_), math.cos(h) * math.cos(p_), math.sin(p_)])
    right0 = np.array([math.cos(h), -math.sin(h), 0.0])
    up0 = np.cross(right0, fwd)
    right = right0 * math.cos(b) + up0 * math.sin(b)
    up = np.cross(right, fwd)
    v = np.asarray(p, np.float64) - np.asarray(cam.position)
    t = math.tan(math.radians(cam.fov) / 2)
    a = (v @ right) / (v @ fwd) / t
    bb = (v @ up) / (v @ fwd) / t * cam.width / cam.height
    return (1 - bb) * cam.height / 2 - 0.5, (a + 1) * cam.width / 2 - 0.5


def crossings(profile: np.ndarray) -> list[float]:
    """Where a coverage profile crosses 0.5, linearly interpolated between samples."""
    out = []
    for k in range(len(profile) - 1):
        a, b = profile[k], profile[k + 1]
        if (a - 0.5) * (b - 0.5) < 0:
            out.append(k + (0.5 - a) / (b - a))
    return out


@pytest.mark.parametrize("heading,pitch", [(0.0, -90.0), (0.0, -45.0), (25.0, -60.0)])
def test_straight_road_on_a_plane_lands_on_the_analytic_pixels(heading, pitch):
    # a road 24 m wide along y = 500 (east-west) on a level plane at 10 m
    hf = Heightfield(np.full((201, 201), 10.0, np.float32), spacing=10.0)
    fwd_h = np.array([math.sin(math.radians(heading)), math.cos(math.radians(heading))])
    eye = np.array([1000.0, 500.0]) - fwd_h * 400.0 * (0.0 if pitch == -90.0 else 1.0 / math.tan(math.radians(-pitch)))
    cam = Camera((eye[0], eye[1], 410.0), heading=heading, pitch=pitch, fov=50.0, width=96, height=72)
    half = 12.0
    c, _ = coverage(hf, cam, one_segment((0.0, 500.0), (2000.0, 500.0), 2 * half))
    checked = 0
    for col in range(0, cam.width, 4):
        got = crossings(c[:, col])
        # the analytic rows of the two edges y = 500 ± 12 in this column: the edge line's projection
        want = []
        for y in (500.0 - half, 500.0 + half):
            (r0, c0), (r1, c1) = pinhole_row_col(cam, (0.0, y, 10.0)), pinhole_row_col(cam, (2000.0, y, 10.0))
            want.append(r0 + (col - c0) * (r1 - r0) / (c1 - c0))
        want = sorted(r for r in want if 0 <= r <= cam.height - 1)
        if len(want) != 2 or len(got) != 2:
            continue
        np.testing.assert_allclose(sorted(got), want, atol=0.5)
        checked += 1
    assert checked >= 15


def test_pixel_width_is_constant_on_screen():
    # a 3 px road across the view (east-west) seen obliquely: 3 px tall near and far, on and off axis
    # (the footprint is first order: at 64 px a grazing 3 px road spans enough angle to be off by 30%)
    hf = Heightfield(np.zeros((401, 401), np.float32), spacing=10.0)
    cam = Camera((2000.0, 0.0, 300.0), heading=0.0, pitch=-20.0, fov=60.0, width=256, height=256)
    for y in (900.0, 1800.0, 3500.0):
        c, _ = coverage(hf, cam, one_segment((0.0, y), (4000.0, y), 3.0, pixels=True))
        for j in (128, 40):
            assert c[:, j].max() > 0.9
            assert c[:, j].sum() == pytest.approx(3.0, abs=0.1), (y, j, c[:, j].sum())


def test_metre_width_narrows_with_distance():
    hf = Heightfield(np.zeros((401, 401), np.float32), spacing=10.0)
    cam = Camera((2000.0, 0.0, 300.0), heading=0.0, pitch=-20.0, fov=60.0, width=64, height=64)
    sums = []
    for y in (900.0, 1800.0):
        c, _ = coverage(hf, cam, one_segment((0.0, y), (4000.0, y), 20.0))
        sums.append(c[:, 32].sum())
        # the analytic screen height of the road's two edges in the centre column
        r0, _ = pinhole_row_col(cam, (2000.0, y - 10.0, 0.0))
        r1, _ = pinhole_row_col(cam, (2000.0, y + 10.0, 0.0))
        assert c[:, 32].sum() == pytest.approx(abs(r0 - r1), abs=0.25)
    assert sums[0] > 1.8 * sums[1]


def hill_and_road():
    n = 161
    xs = np.arange(n) * 10.0
    X, Y = np.meshgrid(xs, xs)
    h = 140.0 * np.exp(-((X - 800.0) ** 2 + (Y - 700.0) ** 2) / (2 * 120.0**2))
    hf = Heightfield(h.astype(np.float32), spacing=10.0)
    cam = Camera((800.0, 100.0, 200.0), heading=0.0, pitch=-12.0, fov=70.0, width=120, height=60)
    road = ((-100.0, 1000.0), (1700.0, 1000.0))  # behind the hill, seen around its flanks; its ends off the terrain
    return hf, cam, road


def test_a_line_behind_a_hill_is_hidden_exactly_where_the_terrain_occludes_it():
    hf, cam, (a, b) = hill_and_road()
    half = 15.0
    c, plain = coverage(hf, cam, one_segment(a, b, 2 * half))
    # the depth pass's hit points and their ground distance to the road
    d = cam.ray_directions()
    hit = np.asarray(cam.position) + plain["depth"][..., None].astype(np.float64) * d
    on_terrain = np.isfinite(plain["depth"])
    dist = np.abs(hit[..., 1] - 1000.0)
    on_road = on_terrain & (dist < half)
    sure = np.abs(dist - half) > 1e-2  # one sample per pixel: the 0.5 level is the edge itself
    drawn = c > 0.5
    assert on_road.sum() > 50
    np.testing.assert_array_equal(drawn[sure & on_terrain], on_road[sure & on_terrain])
    # and the hill does hide part of it: road points whose pixel sees the nearer hill
    xs = np.linspace(0.0, 1600.0, 400)
    hidden = 0
    for x in xs:
        r, col = pinhole_row_col(cam, (x, 1000.0, 0.0))
        i, j = int(round(r)), int(round(col))
        if 0 <= i < cam.height and 0 <= j < cam.width:
            true_dist = float(np.linalg.norm(np.array([x, 1000.0, 0.0]) - cam.position))
            if plain["depth"][i, j] < 0.9 * true_dist:
                hidden += 1
                assert c[i, j] < 0.01
    assert hidden > 40


def test_no_drawings_render_bit_identical_to_before():
    # the reference was rendered by the renderer before drawings and styles existed (commit ed2788e)
    from farm.renderers.builtin.styles import Style

    ref = np.load(os.path.join(DATA, "plain_reference.npz"))
    hf = Heightfield(ref["heights"], spacing=30.0, origin=(0.0, 0.0))
    cam = Camera((960.0, -300.0, 900.0), heading=5.0, pitch=-35.0, fov=70.0, width=64, height=48)
    for name, s in {"plain": BuiltinRenderer(),
                    "aa_water": BuiltinRenderer(samples=4, water_level=150.0, sun_elevation=12.0)}.items():
        for settings in (s, BuiltinRenderer(**{**s.__dict__, "style": Style(), "overlays": (), "orthophoto": None,
                                               "earth_curvature": False, "show_filled": False})):
            p = render_heightfield(hf, cam, settings)
            for k in ("rgb", "alpha", "depth", "normal"):
                np.testing.assert_array_equal(p[k], ref[f"{name}_{k}"], err_msg=f"{name} {k}")
        p = render_heightfield(hf, cam, s, drawings=Drawings())
        np.testing.assert_array_equal(p["rgb"], ref[f"{name}_rgb"])


def test_overlay_file_is_reprojected_with_the_terrains_georeference(tmp_path):
    from pyproj import Transformer

    from terrain.geo import GeoRef

    georef = GeoRef("EPSG:32617", (600000.0, 4000000.0))
    hf = Heightfield(np.zeros((101, 101), np.float32), spacing=10.0, metadata={"georef": georef})
    to_lonlat = Transformer.from_crs("EPSG:32617", "EPSG:4326", always_xy=True)
    # a north-south road at local x = 430 m, written in lon/lat
    lon, lat = to_lonlat.transform([600430.0, 600430.0], [4000000.0, 4001000.0])
    path = tmp_path / "road.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [{
        "type": "Feature", "properties": {}, "geometry": {"type": "LineString",
                                                          "coordinates": [[lon[0], lat[0]], [lon[1], lat[1]]]}}]}))
    cam = Camera((500.0, 500.0, 400.0), pitch=-90.0, fov=60.0, width=64, height=64)
    settings = BuiltinRenderer(**{**FAST.__dict__, "overlays": (
        Overlay(str(path), FeatureStyle(colour=(0.0, 0.0, 0.0), width=20.0, units="m")),)})
    assert settings.validate() == []
    plain = render_heightfield(hf, cam, FAST)["rgb"][..., 1]
    got = render_heightfield(hf, cam, settings)["rgb"][..., 1]
    c = 1 - got / plain
    edges = crossings(c[32])
    # analytic columns of x = 420 and 440 (a great-circle line in lon/lat is straight enough over 1 km)
    want = [pinhole_row_col(cam, (x, 500.0, 0.0))[1] for x in (420.0, 440.0)]
    np.testing.assert_allclose(edges, want, atol=0.5)


def test_polygon_fill_is_painted_on_the_ground_with_antialiased_edges(tmp_path):
    from pyproj import Transformer

    from terrain.geo import GeoRef

    georef = GeoRef("EPSG:32617", (600000.0, 4000000.0))
    hf = Heightfield(np.zeros((101, 101), np.float32), spacing=10.0, metadata={"georef": georef})
    to_lonlat = Transformer.from_crs("EPSG:32617", "EPSG:4326", always_xy=True)
    ring = [(300.0, 300.0), (700.0, 300.0), (700.0, 650.0), (300.0, 650.0), (300.0, 300.0)]
    lon, lat = to_lonlat.transform([600000.0 + x for x, _ in ring], [4000000.0 + y for _, y in ring])
    path = tmp_path / "lake.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [{
        "type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [list(zip(lon, lat))]}}]}))
    cam = Camera((500.0, 500.0, 400.0), pitch=-90.0, fov=60.0, width=64, height=64)
    settings = BuiltinRenderer(**{**FAST.__dict__, "overlays": (Overlay(str(path), FeatureStyle(colour=(0.0, 0.0, 0.0))),)})
    plain = render_heightfield(hf, cam, FAST)["rgb"][..., 1]
    c = 1 - render_heightfield(hf, cam, settings)["rgb"][..., 1] / plain
    row = int(round(pinhole_row_col(cam, (500.0, 475.0, 0.0))[0]))
    edges = crossings(c[row])
    want = [pinhole_row_col(cam, (x, 475.0, 0.0))[1] for x in (300.0, 700.0)]
    # the fill is a grid-resolution texture (10 m = 1.4 px here), bilinear between texel centres
    np.testing.assert_allclose(edges, want, atol=0.6)
    inside = pinhole_row_col(cam, (500.0, 475.0, 0.0))
    assert c[int(round(inside[0])), int(round(inside[1]))] > 0.99


def test_labels_face_the_camera_and_hide_behind_hills():
    hf, cam, _ = hill_and_road()
    seen = PointLabel(300.0, 1000.0, "Seen", (1.0, 1.0, 0.0, 1.0))
    hidden = PointLabel(800.0, 1000.0, "Hidden", (1.0, 1.0, 0.0, 1.0))  # straight behind the hill's top
    plain = render_heightfield(hf, cam, FAST)
    for label, expect in ((seen, True), (hidden, False)):
        got = render_heightfield(hf, cam, FAST, drawings=Drawings(labels=(label,)))
        changed = np.any(np.abs(got["rgb"] - plain["rgb"]) > 1e-4, axis=-1)
        assert changed.any() == expect, label.text
        if expect:
            r, col = pinhole_row_col(cam, (label.x, label.y, 2.0))
            rows, cols = np.nonzero(changed)
            # the text sits above its anchor, centred on its column
            assert rows.max() <= r + 4 and abs(cols.mean() - col) < 3
            np.testing.assert_array_equal(got["depth"], plain["depth"])


def test_show_filled_tints_only_the_filled_cells():
    filled = np.zeros((101, 101), bool)
    filled[40:60, 20:40] = True  # rows from the south: y 400…590, x 200…390
    hf = Heightfield(np.zeros((101, 101), np.float32), spacing=10.0, metadata={"filled": filled})
    cam = Camera((500.0, 500.0, 400.0), pitch=-90.0, fov=60.0, width=64, height=64)
    plain = render_heightfield(hf, cam, FAST)["rgb"]
    got = render_heightfield(hf, cam, BuiltinRenderer(**{**FAST.__dict__, "show_filled": True}))["rgb"]
    diff = np.abs(got - plain).max(axis=-1) > 1e-5
    r_in, c_in = (int(round(v)) for v in pinhole_row_col(cam, (300.0, 500.0, 0.0)))
    r_out, c_out = (int(round(v)) for v in pinhole_row_col(cam, (700.0, 500.0, 0.0)))
    assert diff[r_in, c_in] and not diff[r_out, c_out]
    # within one cell (1.4 px) of the filled block's bounds: nothing beyond
    rows, cols = np.nonzero(diff)
    x = 500.0 + ((cols + 0.5) / 32 - 1) * 400 * math.tan(math.radians(30))
    y = 500.0 - ((rows + 0.5) / 32 - 1) * 400 * math.tan(math.radians(30))
    assert x.min() > 190.0 - 10 and x.max() < 390.0 + 10 and y.min() > 390.0 - 10 and y.max() < 590.0 + 10


def test_settings_name_their_problems(tmp_path):
    from farm.renderers.builtin.styles import Contours, Hypsometric, Style

    bad = BuiltinRenderer(orthophoto=str(tmp_path / "none.tif"),
                          style=Style(hypsometric=Hypsometric(ramp="no-such-ramp"), contours=Contours(interval=-5.0),
                                      terrace=0.0),
                          overlays=(Overlay(str(tmp_path / "roads.geojson")),))
    fields = dict(bad.validate())
    assert fields["orthophoto"].startswith("no such file")
    assert "no-such-ramp" in fields["style.hypsometric.ramp"] and "terrain" in fields["style.hypsometric.ramp"]
    assert "positive" in fields["style.contours.interval"]
    assert "positive" in fields["style.terrace"]
    assert "no such file" in fields["overlays[0].path"]
    assert "give one" in fields["style.hypsometric"]


def test_a_feature_file_that_is_not_what_it_says_fails_the_render_naming_it(tmp_path):
    from farm.renderers.errors import RenderError

    path = tmp_path / "roads.geojson"
    path.write_text("this is not GeoJSON")
    hf = Heightfield(np.zeros((9, 9), np.float32), spacing=10.0)
    cam = Camera((40.0, 40.0, 100.0), pitch=-90.0, fov=60.0, width=8, height=8)
    settings = BuiltinRenderer(**{**FAST.__dict__, "overlays": (Overlay(str(path)),)})
    with pytest.raises(RenderError) as info:
        render_heightfield(hf, cam, settings)
    assert info.value.path == str(path) and not info.value.retryable
    assert "cannot draw the overlay" in str(info.value)
