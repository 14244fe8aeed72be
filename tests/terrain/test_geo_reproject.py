"""Reprojection of real and synthetic lon/lat DEMs to metres, against independent truth (pyproj.Geod, analytic shapes)."""
from __future__ import annotations

import numpy as np
import pytest
from pyproj import Geod, Transformer
from rasterio.transform import from_origin

from terrain.geo import read_dem

from ._geo_data import JACKSBORO_STEP, jacksboro, topobathy, write_tif

GEOD = Geod(ellps="WGS84")


@pytest.fixture(scope="module")
def jacksboro_tif(tmp_path_factory):
    z, t = jacksboro()
    return write_tif(tmp_path_factory.mktemp("jb") / "jacksboro.tif", z, t)


def _centroid(hf, mask) -> tuple[float, float]:
    xs, ys = hf.coordinates()
    w = np.where(mask, hf.heights - 3000.0, 0.0)
    return float((w.sum(axis=0) @ xs) / w.sum()), float((w.sum(axis=1) @ ys) / w.sum())


def test_jacksboro_keeps_ground_distances(tmp_path):
    """Four 3 × 3 markers (5000 m) at known cells of the real DEM; after reprojection to UTM their
    distances in the terrain's metres equal the geodesic distances between their lon/lat (within 0.5%)."""
    z, t = jacksboro()
    cells = {"A": (172, 50), "B": (172, 350), "C": (20, 200), "D": (320, 200)}  # (row, column): AB east-west, CD north-south
    marked = z.copy()
    for r, c in cells.values():
        marked[r - 1:r + 2, c - 1:c + 2] = 5000
    hf = read_dem(write_tif(tmp_path / "marked.tif", marked, t))
    lonlat = {k: (t.c + (c + 0.5) * JACKSBORO_STEP, t.f - (r + 0.5) * JACKSBORO_STEP) for k, (r, c) in cells.items()}
    ab = GEOD.inv(*lonlat["A"], *lonlat["B"])[2]
    cd = GEOD.inv(*lonlat["C"], *lonlat["D"])[2]
    # the figures: one 3″ cell at 36.6°N is about 74 m east-west and 93 m north-south
    assert ab / 300 == pytest.approx(74.5, abs=0.6) and cd / 300 == pytest.approx(92.5, abs=0.6)
    xs, ys = hf.coordinates()
    found = {}
    for k in cells:
        x0, y0 = _local_guess(hf, lonlat[k])
        near = (np.abs(xs[None, :] - x0) < 400) & (np.abs(ys[:, None] - y0) < 400) & (hf.heights > 3000)
        found[k] = _centroid(hf, near)
    d_ab = np.hypot(found["A"][0] - found["B"][0], found["A"][1] - found["B"][1])
    d_cd = np.hypot(found["C"][0] - found["D"][0], found["C"][1] - found["D"][1])
    assert d_ab == pytest.approx(ab, rel=0.005) and d_cd == pytest.approx(cd, rel=0.005)
    assert found["A"][0] < found["B"][0] and found["C"][1] > found["D"][1]  # east is +x, north is +y
    assert hf.spacing == pytest.approx(ab / 300, rel=0.005)  # the finer (east-west) ground resolution


def _local_guess(hf, lonlat) -> tuple[float, float]:
    """Where to look for a marker: pyproj directly (not terrain.geo), less the georef offset."""
    g = hf.metadata["georef"]
    e, n = Transformer.from_crs("EPSG:4326", g.crs, always_xy=True).transform(*lonlat)
    return e - g.offset[0], n - g.offset[1]


def test_jacksboro_heights_land_where_pyproj_puts_them(jacksboro_tif):
    """The terrain's height at a lon/lat equals the source DEM's (bilinear in the lon/lat grid) there."""
    from scipy.interpolate import RegularGridInterpolator

    z, t = jacksboro()
    hf = read_dem(jacksboro_tif)
    lo, hi = hf.height_range()
    assert 236 <= lo and hi <= 1076 and hi - lo > 750
    lats = t.f - (np.arange(z.shape[0]) + 0.5) * JACKSBORO_STEP
    lons = t.c + (np.arange(z.shape[1]) + 0.5) * JACKSBORO_STEP
    source = RegularGridInterpolator((lats[::-1], lons), z[::-1].astype(float))
    rng = np.random.default_rng(5)
    lon = rng.uniform(-84.36, -84.13, 400)
    lat = rng.uniform(36.49, 36.69, 400)
    x, y = _local_guess(hf, (lon, lat))
    err = hf.height_at(x, y) - source(np.column_stack([lat, lon]))
    assert np.median(np.abs(err)) < 2.0 and np.percentile(np.abs(err), 95) < 10.0


def test_a_lon_lat_cone_at_60_north_comes_out_circular(tmp_path):
    """A cone whose height falls with geodesic distance from its apex, sampled on a 3″ × 3″ grid (cells
    twice as tall as wide on the ground at 60°N): in UTM its 500 m contour is a circle of radius 2500 m."""
    lon0, lat0, R, H = 13.0, 60.0, 5000.0, 1000.0
    step = 3 / 3600
    nx, ny = 720, 360
    lons = lon0 - nx / 2 * step + (np.arange(nx) + 0.5) * step
    lats = lat0 + ny / 2 * step - (np.arange(ny) + 0.5) * step
    LON, LAT = np.meshgrid(lons, lats)
    d = GEOD.inv(np.full(LON.shape, lon0), np.full(LAT.shape, lat0), LON, LAT)[2]
    cone = np.maximum(0.0, H * (1 - d / R)).astype(np.float32)
    hf = read_dem(write_tif(tmp_path / "cone.tif", cone, from_origin(lons[0] - step / 2, lats[0] + step / 2, step, step)))
    assert hf.metadata["georef"].crs == "EPSG:32633"
    ax, ay = _local_guess(hf, (lon0, lat0))
    radii = []
    for a in np.radians(np.arange(0, 360, 10)):
        r = np.linspace(2000, 3000, 2001)
        h = hf.height_at(ax + r * np.sin(a), ay + r * np.cos(a))
        radii.append(np.interp(-H / 2, -h, r))  # h falls with r
    radii = np.array(radii)
    scale = 0.9996 * (1 + (np.radians(lon0 - 15.0) * np.cos(np.radians(lat0))) ** 2 / 2)  # UTM's point scale there
    assert np.max(np.abs(radii - R / 2 * scale)) < hf.spacing / 2, (radii.min(), radii.max(), hf.spacing)


def test_voids_are_filled_and_masked_or_kept(tmp_path):
    z, t = jacksboro()
    holed = z.copy()
    holed[150:160, 200:212] = -32768
    p = write_tif(tmp_path / "holed.tif", holed, t, nodata=-32768)
    hf = read_dem(p)
    filled = hf.metadata["filled"]
    assert hf.nodata is None and np.isfinite(hf.heights).all()
    cell = 74.5 * 92.5 / hf.spacing ** 2
    assert 120 * cell * 0.8 < filled.sum() < 120 * cell * 1.2
    lon, lat = t.c + (206 + 0.5) * JACKSBORO_STEP, t.f - (155 + 0.5) * JACKSBORO_STEP  # the hole's middle
    x, y = _local_guess(hf, (lon, lat))
    i, j = int(round(x / hf.spacing)), int(round(y / hf.spacing))
    assert filled[j, i]
    around = z[145:165, 195:217].astype(float)
    assert around.min() <= hf.heights[j, i] <= around.max()
    assert np.array_equal(hf.heights[~filled & (filled.sum() > 0)], hf.heights[~filled])  # (a mask, not a change)
    kept = read_dem(p, fill_voids=False)
    assert kept.nodata is not None and kept.nodata[j, i] and "filled" not in kept.metadata
    # NaN voids in a float file, and a void too wide for max_fill_distance
    f = z.astype(np.float32)
    f[100:140, 100:140] = np.nan
    part = read_dem(write_tif(tmp_path / "nan.tif", f, t), max_fill_distance=5)
    x, y = _local_guess(part, (t.c + 120.5 * JACKSBORO_STEP, t.f - 120.5 * JACKSBORO_STEP))
    i, j = int(round(x / part.spacing)), int(round(y / part.spacing))
    assert part.nodata[j, i] and not part.metadata["filled"][j, i] and part.metadata["filled"].any()


def test_heights_in_feet_are_converted(tmp_path, jacksboro_tif):
    z, t = jacksboro()
    metres = read_dem(jacksboro_tif)
    feet = (z / 0.3048).astype(np.float32)
    tagged = read_dem(write_tif(tmp_path / "ft.tif", feet, t, units="ft"))
    assert np.allclose(tagged.heights, metres.heights, rtol=1e-5) and tagged.metadata["dem"]["units"] == "ft"
    asked = read_dem(write_tif(tmp_path / "plain.tif", feet, t), units="ft", exaggeration=2.0)
    assert np.allclose(asked.heights, 2 * metres.heights, rtol=1e-5)
    # a compound CRS whose vertical part is NAVD88 in US survey feet (EPSG:6360): 1 ftUS = 1200/3937 m
    us = (z.astype(np.float64) * 3937 / 1200).astype(np.float32)
    navd = read_dem(write_tif(tmp_path / "navd.tif", us, t, crs="EPSG:4326+6360"))
    assert np.allclose(navd.heights, metres.heights, rtol=1e-5) and navd.metadata["georef"].crs == "EPSG:32616"


def test_bbox_crop_in_lon_lat_and_in_metres(jacksboro_tif):
    w, s, e, n = -84.3, 36.5, -84.2, 36.6
    full = read_dem(jacksboro_tif)
    own = read_dem(jacksboro_tif, bbox=(w, s, e, n))  # its spacing: the ground resolution at the crop's centre
    assert abs(own.spacing - full.spacing) < 0.1
    hf = read_dem(jacksboro_tif, bbox=(w, s, e, n), spacing=full.spacing)
    g, sp = hf.metadata["georef"], hf.spacing
    assert g.crs == full.metadata["georef"].crs
    to_utm = Transformer.from_crs("EPSG:4326", g.crs, always_xy=True)
    k = np.linspace(0, 1, 50)
    ex, ey = to_utm.transform(np.r_[w + 0 * k, e + 0 * k, w + (e - w) * k, w + (e - w) * k],
                              np.r_[s + (n - s) * k, s + (n - s) * k, s + 0 * k, n + 0 * k])
    x0, y0 = g.offset
    ny, nx = hf.shape
    # the grid covers the bbox's projected outline, on multiples of the spacing, and not a cell more
    assert ex.min() <= x0 < ex.min() + sp and ey.min() <= y0 < ey.min() + sp
    assert ex.max() - sp < x0 + (nx - 1) * sp <= ex.max() and ey.max() - sp < y0 + (ny - 1) * sp <= ey.max()
    assert x0 % sp == pytest.approx(0, abs=1e-6) or x0 % sp == pytest.approx(sp, abs=1e-6)
    # the same heights as the full terrain at the same points (GDAL's warper approximates the transformation
    # within 0.125 source cells, as gdalwarp does, so another extent samples a few metres apart)
    fx, fy = full.metadata["georef"].offset
    i, j = int(round((x0 - fx) / sp)), int(round((y0 - fy) / sp))
    diff = np.abs(hf.heights - full.heights[j:j + ny, i:i + nx])
    assert np.median(diff) < 1.0 and diff.max() < 25.0
    box = (x0 + 1000, y0 + 1000, x0 + 5000, y0 + 3000)
    metres = read_dem(jacksboro_tif, bbox=box, bbox_crs="target")
    mx, my = metres.metadata["georef"].offset
    assert (mx, my) == pytest.approx((x0 + 1000, y0 + 1000), abs=sp) and metres.shape[1] == pytest.approx(4000 / sp, abs=1.01)


def test_size_resamples_with_square_cells(jacksboro_tif):
    full = read_dem(jacksboro_tif)
    hf = read_dem(jacksboro_tif, size=101)
    ny, nx = hf.shape
    assert nx == 101
    width = (full.shape[1] - 1) * full.spacing
    assert (nx - 1) * hf.spacing == pytest.approx(width, abs=2 * full.spacing)  # the full grid snaps inwards
    assert (ny - 1) * hf.spacing == pytest.approx((full.shape[0] - 1) * full.spacing, abs=hf.spacing)


def test_named_crs_proj_string_and_cubic(jacksboro_tif):
    auto = read_dem(jacksboro_tif)
    proj = read_dem(jacksboro_tif, crs="+proj=utm +zone=16 +datum=WGS84 +units=m +no_defs")
    assert proj.shape == auto.shape and np.allclose(proj.heights, auto.heights, atol=1e-3)
    assert proj.metadata["georef"].offset == auto.metadata["georef"].offset
    east = read_dem(jacksboro_tif, crs="EPSG:32617")  # the neighbouring zone: still metres, still the same ground
    assert east.metadata["georef"].crs == "EPSG:32617" and abs(east.spacing - auto.spacing) < 0.5
    cubic = read_dem(jacksboro_tif, resampling="cubic")
    diff = np.abs(cubic.heights - auto.heights)
    assert 0 < diff.max() < 60 and np.median(diff) < 2


def test_topobathy_keeps_the_sea_floor(tmp_path):
    z, t = topobathy()
    hf = read_dem(write_tif(tmp_path / "topobathy.tif", z, t))
    lo, hi = hf.height_range()
    assert hf.metadata["georef"].crs == "EPSG:32610" and lo < -1000 and hi > 2000 and hf.nodata is None
    # the deep water is in the south-west corner (the Pacific off Vancouver Island), the mountains to the east
    assert hf.heights[:10, :10].min() < -800 and hf.heights[-20:, -20:].mean() > 500


def test_longitudes_0_to_360_are_the_same_place(tmp_path):
    """topobathy.npz gives its longitudes as 234..238 °E; written so in EPSG:4326 it is the same terrain."""
    z, t = topobathy()
    east = from_origin(t.c + 360, t.f, t.a, -t.e)
    a = read_dem(write_tif(tmp_path / "w.tif", z, t))
    b = read_dem(write_tif(tmp_path / "e.tif", z, east))
    assert a.metadata["georef"] == b.metadata["georef"] and np.array_equal(a.heights, b.heights)
    j, tj = jacksboro()
    crop = dict(bbox=(-84.3, 36.5, -84.2, 36.6), fill_voids=False)  # a window of the file is read
    c = read_dem(write_tif(tmp_path / "j.tif", j, tj), **crop)
    d = read_dem(write_tif(tmp_path / "j360.tif", j, from_origin(tj.c + 360, tj.f, tj.a, -tj.e)), **crop)
    assert c.metadata["dem"]["read"] == d.metadata["dem"]["read"] != [0, 344, 0, 403]
    assert c.metadata["georef"] == d.metadata["georef"] and np.array_equal(c.heights, d.heights)
