"""terrain.geo's readers: SRTM .hgt, GeoTIFF, .asc + .prj, XYZ in lon/lat, mosaics; GeoRef; the terrain EXR's georef."""
from __future__ import annotations

import pickle

import numpy as np
import pytest
from pyproj import Transformer

from terrain import Heightfield, TerrainFormatError, TerrainParameterError, read_exr, write_exr
from terrain.geo import GeoRef, local_to_lonlat, lonlat_to_local, mosaic, read_dem, read_raster, utm_crs_for, write_hgt

from ._geo_data import jacksboro, write_tif  # noqa: E402  (tests/terrain/_geo_data.py)


def _ramp_tile(side: int, col_offset: int = 0) -> np.ndarray:
    """Heights 2·column + 3·row (int16, exact): linear in pixel coordinates, so bilinear resampling is exact."""
    rows, cols = np.mgrid[0:side, 0:side]
    return (2 * (cols + col_offset) + 3 * rows).astype(np.int16)


# --- SRTM .hgt ---------------------------------------------------------------------------------------

def test_hgt_reads_back_exactly_at_the_right_place(tmp_path):
    z = _ramp_tile(1201)
    z[17, 905] = 4321  # one marked sample: row 17 = 37° − 17·3″, column 905 = −85° + 905·3″
    p = tmp_path / "N36W085.hgt"
    write_hgt(p, z)
    assert p.stat().st_size == 1201 * 1201 * 2 and p.read_bytes()[:2] == np.int16(0).tobytes()[::-1]
    assert np.frombuffer(p.read_bytes(), ">i2")[1] == 2  # big-endian: the second sample is 2
    r = read_raster(p)
    assert r.crs == "EPSG:4326" and np.array_equal(r.data, z)
    # the sample (row j, column i) lies at lon −85 + i/1200, lat 37 − j/1200 (pixel centres on whole seconds)
    lon, lat = r.transform @ (905 + 0.5, 17 + 0.5)
    assert lon == pytest.approx(-85 + 905 / 1200, abs=1e-12) and lat == pytest.approx(37 - 17 / 1200, abs=1e-12)
    # through the whole pipeline (bilinear to UTM 16): the height at a lon/lat is the ramp there
    hf = read_dem(p, bbox=(-84.9, 36.1, -84.8, 36.2))
    g = hf.metadata["georef"]
    assert g.crs == "EPSG:32616"
    r0, r1, c0, c1 = hf.metadata["dem"]["read"]  # only the cells the crop needs (and the void fill's reach)
    # the bbox spans rows (37 − 36.2)·1200 = 960 .. 1080 and columns (−84.9 + 85)·1200 = 120 .. 240; the
    # window adds 4 cells for the kernel and 100 for filling voids from beyond its edge
    assert r0 <= 960 - 100 and r1 >= 1080 + 100 and c0 <= 120 - 100 and c1 >= 240 + 100
    assert (r1 - r0) * (c1 - c0) < 0.1 * 1201 ** 2
    lons = np.array([-84.88, -84.85, -84.81])
    lats = np.array([36.12, 36.15, 36.19])
    to_utm = Transformer.from_crs("EPSG:4326", "EPSG:32616", always_xy=True)
    e, n = to_utm.transform(lons, lats)
    expected = 2 * (lons + 85) * 1200 + 3 * (37 - lats) * 1200
    assert np.allclose(hf.height_at(e - g.offset[0], n - g.offset[1]), expected, atol=0.05)


def test_hgt_tiles_mosaic_into_one(tmp_path):
    write_hgt(tmp_path / "N36W085.hgt", _ramp_tile(1201))
    write_hgt(tmp_path / "N36W084.hgt", _ramp_tile(1201, col_offset=1200))  # shares column 1200 with the west tile
    tiles = [read_raster(tmp_path / "N36W085.hgt"), read_raster(tmp_path / "N36W084.hgt")]
    m = mosaic(tiles)
    assert m.shape == (1201, 2401)
    assert np.array_equal(m.data, _ramp_tile_wide())
    lon, lat = m.transform @ (0.5, 0.5)
    assert (round(lon, 9), round(lat, 9)) == (-85.0, 37.0)


def _ramp_tile_wide() -> np.ndarray:
    rows, cols = np.mgrid[0:1201, 0:2401]
    return (2 * cols + 3 * rows).astype(np.float32)


def test_hgt_of_the_wrong_size_names_the_sizes(tmp_path):
    p = tmp_path / "N36W085.hgt"
    p.write_bytes(b"\0" * 1000)
    with pytest.raises(TerrainFormatError, match=r"N36W085.hgt: an SRTM .hgt tile is 25,934,402 bytes \(3601 × 3601 "
                                                 r"samples, 1″\) or 2,884,802 bytes \(1201 × 1201 samples, 3″\); this "
                                                 r"file is 1,000 bytes"):
        read_raster(p)
    q = tmp_path / "dem.hgt"
    q.write_bytes(b"\0" * (2 * 1201 * 1201))
    with pytest.raises(TerrainFormatError, match="dem.hgt: .*name must give its south-west corner, like N36W085.hgt"):
        read_raster(q)


def test_hgt_voids_are_filled_and_masked(tmp_path):
    z = _ramp_tile(1201)
    z[600:610, 300:310] = -32768
    p = tmp_path / "S12E130.hgt"
    write_hgt(p, z)
    hf = read_dem(p, bbox=(130.2, -11.6, 130.3, -11.45))
    filled = hf.metadata["filled"]
    assert filled.shape == hf.shape and 50 < filled.sum() < 400
    assert hf.nodata is None and np.isfinite(hf.heights).all()
    assert hf.metadata["georef"].crs == "EPSG:32752"  # 130°E, southern hemisphere
    # the filled heights continue the ramp (inverse distance from the edges of a linear field: close to it)
    lon, lat = local_to_lonlat(hf.metadata["georef"], *np.meshgrid(*hf.coordinates()))
    ramp = 2 * (lon - 130) * 1200 + 3 * (-11 - lat) * 1200
    assert np.max(np.abs(hf.heights[filled] - ramp[filled])) < 15
    from scipy.ndimage import binary_dilation

    away = ~binary_dilation(filled, iterations=2)  # bilinear weights reach one source cell past the mask
    assert np.max(np.abs(hf.heights[away] - ramp[away])) < 0.05


# --- GeoTIFF, .asc + .prj, XYZ ------------------------------------------------------------------------

def test_a_lon_lat_geotiff_is_never_read_as_metres(tmp_path):
    from terrain import read_heightfield

    z, t = jacksboro()
    p = write_tif(tmp_path / "jacksboro.tif", z, t)
    for hf in (read_heightfield(p), read_heightfield(write_tif(tmp_path / "j.gtif", z, t))):
        assert hf.metadata["georef"].crs == "EPSG:32616"
        assert 74 < hf.spacing < 75  # metres, not 1/1200 of a degree, nor 30 m for a plain TIFF
        ny, nx = hf.shape
        assert 28_000 < (nx - 1) * hf.spacing < 30_100 and 30_000 < (ny - 1) * hf.spacing < 31_900


def test_a_metric_geotiff_is_taken_as_it_is(tmp_path):
    rng = np.random.default_rng(2)
    z = rng.uniform(100, 900, (40, 50)).astype(np.float32)
    from rasterio.transform import from_origin

    p = write_tif(tmp_path / "utm.tif", z, from_origin(500_000.0, 4_100_000.0, 25.0, 25.0), "EPSG:32617")
    hf = read_dem(p)
    assert np.array_equal(hf.heights, z[::-1]) and hf.spacing == 25.0
    assert hf.metadata["georef"] == GeoRef("EPSG:32617", (500_012.5, 4_100_000.0 - 40 * 25.0 + 12.5))
    crop = read_dem(p, bbox=(500_100.0, 4_099_200.0, 500_400.0, 4_099_500.0), bbox_crs="target")
    # column centres 500012.5 + 25 i: 500112.5 (i = 4) .. 500387.5 (i = 15); row centres 4099987.5 − 25 j from
    # the north: 4099487.5 (j = 20) .. 4099212.5 (j = 31), i.e. rows 8..19 counted from the south
    assert np.array_equal(crop.heights, z[::-1][8:20, 4:16])
    assert crop.metadata["georef"].offset == (500_112.5, 4_099_212.5)


def test_asc_with_prj_and_xyz_in_lon_lat(tmp_path):
    z, t = jacksboro()
    ref = read_dem(write_tif(tmp_path / "j.tif", z, t))
    # the same grid as .asc + .prj (ESRI WKT) and as lon/lat XYZ points
    hf = Heightfield(z[::-1].astype(np.float32), 1 / 1200, (t.c + t.a / 2, t.f + (z.shape[0] - 0.5) * t.e),
                     metadata={"crs": "EPSG:4326"})
    from terrain.formats.asc import write_asc

    write_asc(tmp_path / "j.asc", hf)
    assert "GEOGCS" in (tmp_path / "j.prj").read_text()
    assert np.allclose(read_dem(tmp_path / "j.asc").heights, ref.heights, atol=1e-3)
    rows, cols = np.mgrid[0:z.shape[0], 0:z.shape[1]]
    lon, lat = t @ (cols + 0.5, rows + 0.5)
    pts = np.column_stack([lon.ravel(), lat.ravel(), z.ravel().astype(float)])
    np.savetxt(tmp_path / "pts.csv", pts, fmt="%.10f", delimiter=",", header="lon,lat,z", comments="")
    with pytest.raises(TerrainFormatError, match=r"pts.csv: an XYZ file records no CRS.*source_crs: EPSG:4326"):
        read_dem(tmp_path / "pts.csv")
    back = read_dem(tmp_path / "pts.csv", source_crs="EPSG:4326")
    assert back.metadata["georef"] == ref.metadata["georef"] and np.allclose(back.heights, ref.heights, atol=1e-3)


def test_geotiff_tiles_mosaic_equals_the_single_file(tmp_path):
    z, t = jacksboro()
    from rasterio.transform import from_origin

    single = read_dem(write_tif(tmp_path / "all.tif", z, t))
    west = write_tif(tmp_path / "w.tif", np.ascontiguousarray(z[:, :201]), t)
    east = write_tif(tmp_path / "e.tif", np.ascontiguousarray(z[:, 200:]),
                               from_origin(t.c + 200 * t.a, t.f, t.a, -t.e))
    both = read_dem([west, east])
    assert both.metadata["georef"] == single.metadata["georef"]
    assert np.array_equal(both.heights, single.heights)


def test_bad_dem_files_name_the_file_and_what_was_expected(tmp_path):
    z, t = jacksboro()
    no_crs = write_tif(tmp_path / "nocrs.tif", z, t, crs=None)
    with pytest.raises(TerrainFormatError, match="nocrs.tif: records no coordinate reference system.*source_crs"):
        read_dem(no_crs)
    assert read_dem(no_crs, source_crs="EPSG:4326").metadata["georef"].crs == "EPSG:32616"
    text = tmp_path / "notes.tif"
    text.write_text("these are not heights\n")
    with pytest.raises(TerrainFormatError, match="notes.tif: not a GeoTIFF or other raster GDAL can read"):
        read_dem(text)
    (tmp_path / "g.asc").write_text("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n3 4\n")
    (tmp_path / "g.prj").write_text("PROJCS[nonsense")
    with pytest.raises(TerrainFormatError, match=r"g.prj: the CRS cannot be read \(expected WKT"):
        read_dem(tmp_path / "g.asc")
    good = write_tif(tmp_path / "j.tif", z, t)
    with pytest.raises(TerrainFormatError, match=r"j.tif: bbox \[10, 50, 11, 51\] \(EPSG:4326\) lies outside the data, "
                                                 r"which covers longitudes -84.413750..-84.077917 and latitudes "
                                                 r"36.446250..36.732917"):
        read_dem(good, bbox=(10, 50, 11, 51))
    with pytest.raises(TerrainParameterError, match="crs: not a coordinate reference system pyproj knows: 'EPSG:999999'"):
        read_dem(good, crs="EPSG:999999")
    with pytest.raises(TerrainParameterError, match="crs: 'EPSG:4326' is not a projected CRS in metres"):
        read_dem(good, crs="EPSG:4326")
    with pytest.raises(TerrainFormatError, match="dem.bmp: not a DEM format"):
        read_raster(tmp_path / "dem.bmp")
    data = open(good, "rb").read()
    cut = tmp_path / "cut.tif"
    cut.write_bytes(data[:len(data) // 2])
    with pytest.raises(TerrainFormatError, match=r"cut.tif: cannot read its heights: truncated or corrupt\? \(.*band 1"):
        read_dem(cut)


# --- GeoRef and the terrain EXR -------------------------------------------------------------------------

def test_georef_json_pickle_and_transforms():
    g = GeoRef("EPSG:32616", (731_900.0, 4_037_500.0))
    assert GeoRef.from_json(g.to_json()) == g and pickle.loads(pickle.dumps(g)) == g
    x, y = lonlat_to_local(g, -84.25, 36.6)
    lon, lat = local_to_lonlat(g, x, y)
    assert (float(lon), float(lat)) == pytest.approx((-84.25, 36.6), abs=1e-9)
    e, n = Transformer.from_crs("EPSG:4326", "EPSG:32616", always_xy=True).transform(-84.25, 36.6)
    assert (float(x), float(y)) == pytest.approx((e - 731_900.0, n - 4_037_500.0), abs=1e-6)
    with pytest.raises(TerrainParameterError, match="georef.offset"):
        GeoRef.from_json({"crs": "EPSG:32616", "offset": [1.0]})


@pytest.mark.parametrize("lonlat, crs", [((-84.25, 36.6), "EPSG:32616"), ((151.2, -33.9), "EPSG:32756"),
                                         ((5.3, 60.4), "EPSG:32632"), ((15.0, 78.2), "EPSG:32633"),
                                         ((-180.0, 10.0), "EPSG:32601"), ((179.99, 10.0), "EPSG:32660"),
                                         ((3.0, 0.0), "EPSG:32631")])
def test_utm_zone_of_a_place(lonlat, crs):
    """Zones from the UTM definition: 6° wide from 180°W; Bergen (5.3°E 60.4°N) is in 32V, Svalbard's 15°E in 33X."""
    assert utm_crs_for(*lonlat) == crs


def test_the_terrain_exr_keeps_georef_and_filled(tmp_path):
    z = np.arange(12, dtype=np.float32).reshape(3, 4)
    filled = np.zeros((3, 4), bool)
    filled[0, 1] = filled[2, 3] = True
    g = GeoRef("EPSG:32616", (731_900.5, 4_037_500.25))
    write_exr(tmp_path / "t.exr", Heightfield(z, 74.6, metadata={"georef": g, "filled": filled}))
    back = read_exr(tmp_path / "t.exr")
    assert back.metadata["georef"] == g and np.array_equal(back.metadata["filled"], filled)
    assert np.array_equal(back.heights, z) and back.spacing == pytest.approx(74.6)
    write_exr(tmp_path / "plain.exr", Heightfield(z))
    assert "georef" not in read_exr(tmp_path / "plain.exr").metadata


@pytest.mark.parametrize("options, field", [({"resampling": "bicubic"}, "resampling"), ({"units": "yards"}, "units"),
                                            ({"bbox": (1, 2, 3)}, "bbox"), ({"bbox": (3, 2, 1, 4)}, "bbox"),
                                            ({"size": 1}, "size"), ({"exaggeration": 0}, "exaggeration"),
                                            ({"spacing": -5.0}, "spacing"), ({"colour": "red"}, "options")])
def test_bad_settings_are_parameter_errors_naming_the_setting(tmp_path, options, field):
    z, t = jacksboro()
    p = write_tif(tmp_path / "j.tif", z, t)
    with pytest.raises(TerrainParameterError) as err:
        read_dem(p, **options)
    assert err.value.name == field


def test_a_dem_terrain_round_trips_through_gtif_and_asc_at_its_place(tmp_path):
    from terrain import read_heightfield, write_heightfield

    z, t = jacksboro()
    hf = read_dem(write_tif(tmp_path / "j.tif", z, t), bbox=(-84.3, 36.5, -84.2, 36.6))
    g = hf.metadata["georef"]
    for name in ("back.gtif", "back.asc"):
        write_heightfield(tmp_path / name, hf)
        back = read_dem(tmp_path / name)  # a metric CRS: taken as it is, nothing resampled
        assert back.metadata["georef"].crs == g.crs
        assert back.metadata["georef"].offset == pytest.approx(g.offset, abs=1e-6)
        assert np.allclose(back.heights, hf.heights, atol=1e-4) and back.spacing == pytest.approx(hf.spacing)
    assert read_heightfield(tmp_path / "back.gtif").metadata["georef"].crs == g.crs


def test_a_south_up_geotiff_is_the_same_terrain(tmp_path):
    from affine import Affine

    z, t = jacksboro()
    north = read_dem(write_tif(tmp_path / "n.tif", z, t))
    south_up = Affine(t.a, 0, t.c, 0, -t.e, t.f + z.shape[0] * t.e)  # row 0 the southern edge, e > 0
    south = read_dem(write_tif(tmp_path / "s.tif", np.ascontiguousarray(z[::-1]), south_up))
    assert south.metadata["georef"] == north.metadata["georef"]
    assert np.allclose(south.heights, north.heights, atol=1e-3)
