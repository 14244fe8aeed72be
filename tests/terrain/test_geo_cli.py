"""``farm terrain info`` and ``farm terrain convert`` on real DEMs, and their bad input (exit 2, nothing written)."""
from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from farm.cli import cli
from terrain import read_exr
from terrain.geo import write_hgt

from ._geo_data import jacksboro, write_tif


def run(*args):
    return CliRunner().invoke(cli, ["terrain", *map(str, args)])


@pytest.fixture(scope="module")
def tif(tmp_path_factory):
    z, t = jacksboro()
    return write_tif(tmp_path_factory.mktemp("cli") / "jacksboro.tif", z, t)


def test_info_prints_crs_bounds_resolution_and_voids(tif, tmp_path):
    r = run("info", tif)
    assert r.exit_code == 0, r.output
    assert "crs         EPSG:4326 (WGS 84)" in r.output
    assert "longitude -84.413750 .. -84.077917, latitude 36.446250 .. 36.732917" in r.output
    ew, ns = map(float, re.search(r"resolution  ([\d.]+) m east-west, ([\d.]+) m north-south", r.output).groups())
    assert ew == pytest.approx(74.5, abs=0.6) and ns == pytest.approx(92.5, abs=0.6)
    assert "voids       0\n" in r.output and "terrain crs EPSG:32616" in r.output
    z = np.zeros((1201, 1201), np.int16)
    z[:3, :4] = -32768
    write_hgt(tmp_path / "N36W085.hgt", z)
    r = run("info", tmp_path / "N36W085.hgt")
    assert r.exit_code == 0 and "voids       12\n" in r.output and "latitude 35.999583 .. 37.000417" in r.output


def test_convert_reprojects_and_keeps_the_georef(tif, tmp_path):
    out = tmp_path / "jacksboro.exr"
    r = run("convert", tif, out, "--crs", "EPSG:32617", "--resampling", "cubic", "--bbox=-84.3,36.5,-84.2,36.6")
    assert r.exit_code == 0, r.output
    assert "in EPSG:32617" in r.output
    hf = read_exr(out)
    assert hf.metadata["georef"].crs == "EPSG:32617" and 74 < hf.spacing < 76
    info = run("info", out)  # the terrain EXR says where it lies
    lon = re.search(r"lon/lat   longitude (-[\d.]+) \.\. (-[\d.]+), latitude ([\d.]+) \.\. ([\d.]+)", info.output)
    assert info.exit_code == 0 and "crs       EPSG:32617" in info.output and lon, info.output
    w, e, s_, n = map(float, lon.groups())
    # the grid is the bbox's outline in UTM 17N, turned about 1.9° there: it covers the box, a little more
    assert -84.31 < w <= -84.3 + 0.001 and -84.2 - 0.001 <= e < -84.19 and 36.49 < s_ <= 36.501 and 36.599 <= n < 36.61
    r = run("convert", tif, tmp_path / "j.ter")
    assert r.exit_code == 0 and "not kept: the georef (EPSG:32616" in r.output


def test_convert_keeps_filled_voids_in_the_exr(tmp_path):
    z, t = jacksboro()
    z = z.copy()
    z[100:110, 100:110] = -32768
    src = write_tif(tmp_path / "holed.tif", z, t, nodata=-32768)
    out = tmp_path / "holed.exr"
    r = run("convert", src, out)
    assert r.exit_code == 0, r.output
    filled = int(read_exr(out).metadata["filled"].sum())
    assert filled > 100  # 100 cells of 74 × 93 m make about 124 points of 74.6 m
    assert f"{filled} voids in the output: {filled} points filled, 0 left without a height" in r.output
    r = run("convert", src, tmp_path / "kept.exr", "--no-fill-voids")
    holes = int(read_exr(tmp_path / "kept.exr").nodata.sum())
    assert r.exit_code == 0 and holes > 100
    assert f"{holes} voids in the output: 0 points filled, {holes} left without a height" in r.output


def test_convert_counts_the_voids_of_the_output_not_of_the_cells_read(tmp_path):
    z, t = jacksboro()
    z = z.copy()
    z[200:205, 200:210] = -32768  # 50 voids near 36.566°N 84.247°W, just outside the crop but within its margin
    src = write_tif(tmp_path / "holed.tif", z, t, nodata=-32768)
    r = run("convert", src, tmp_path / "crop.exr", "--bbox=-84.40,36.60,-84.26,36.72")
    assert r.exit_code == 0, r.output
    assert "0 voids in the output: 0 points filled, 0 left without a height" in r.output
    # a void wider than the fill may reach: some points filled, the rest left without a height (and said)
    z[150:250, 150:250] = -32768
    src = write_tif(tmp_path / "big.tif", z, t, nodata=-32768)
    r = run("convert", src, tmp_path / "big.exr", "--max-fill-distance", "10")
    assert r.exit_code == 0, r.output
    hf = read_exr(tmp_path / "big.exr")
    filled, holes = int(hf.metadata["filled"].sum()), int(hf.nodata.sum())
    assert filled > 0 and holes > 0
    assert f"{filled + holes} voids in the output: {filled} points filled, {holes} left without a height" in r.output


def _bad_inputs(tmp_path, tif):
    hgt = tmp_path / "N36W085.hgt"
    hgt.write_bytes(b"\0" * 4000)
    text = tmp_path / "readme.tif"
    text.write_text("not a raster\n")
    (tmp_path / "g.asc").write_text("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n3 4\n")
    (tmp_path / "g.prj").write_text("GEOGCS[broken")
    return [
        ([hgt], "N36W085.hgt: an SRTM .hgt tile is 25,934,402 bytes (3601 × 3601 samples, 1″) or 2,884,802 bytes"),
        ([text], "readme.tif: not a readable PNG/TIFF image"),  # not a DEM either: the plain reader says so
        ([text, "--crs", "auto"], "readme.tif: not a GeoTIFF or other raster GDAL can read"),
        ([tmp_path / "g.asc", "--crs", "utm"], "g.prj: the CRS cannot be read"),
        ([tif, "--bbox=10,50,11,51"], "jacksboro.tif: bbox [10, 50, 11, 51] (EPSG:4326) lies outside the data"),
        ([tif, "--crs", "EPSG:4326"], "--crs: 'EPSG:4326' is not a projected CRS in metres"),
        ([tif, "--crs", "nowhere"], "--crs: not a coordinate reference system pyproj knows: 'nowhere'"),
    ]


def test_bad_input_exits_2_naming_the_file_and_writes_nothing(tif, tmp_path):
    for args, message in _bad_inputs(tmp_path, tif):
        out = tmp_path / "out.exr"
        r = run("convert", args[0], out, *args[1:])
        assert r.exit_code == 2 and message in r.output, (args, r.output)
        assert "Traceback" not in r.output and not out.exists()
        if not str(args[0]).endswith(".tif") or "readme" in str(args[0]):
            info = run("info", args[0])
            assert info.exit_code == 2 and "Traceback" not in info.output
    kept = tmp_path / "kept.exr"
    kept.write_bytes(b"the old file")
    r = run("convert", tif, kept, "--bbox=10,50,11,51")
    assert r.exit_code == 2 and kept.read_bytes() == b"the old file"


def test_a_real_process_exits_2_without_a_traceback(tmp_path):
    (tmp_path / "N36W085.hgt").write_bytes(b"\0" * 10)
    out = subprocess.run([sys.executable, "-m", "farm.cli", "terrain", "convert", str(tmp_path / "N36W085.hgt"),
                          str(tmp_path / "o.exr")], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "Traceback" not in out.stderr and "expected" not in out.stdout
    assert out.stderr.startswith("error: ") and "N36W085.hgt" in out.stderr and "1201 × 1201" in out.stderr
    assert not (tmp_path / "o.exr").exists()


LOCAL_WKT = ('ENGCRS["Local site grid",EDATUM["Site datum"],CS[Cartesian,2],AXIS["easting (X)",east,'
             'LENGTHUNIT["metre",1]],AXIS["northing (Y)",north,LENGTHUNIT["metre",1]]]')


def test_a_dem_in_a_local_engineering_crs_is_refused_naming_the_file(tmp_path):
    from rasterio.transform import from_origin

    from terrain.geo import DemSource

    tif = write_tif(tmp_path / "site.tif", np.arange(100, dtype=np.float32).reshape(10, 10),
                    from_origin(0, 100, 10, 10), crs=LOCAL_WKT)
    out = tmp_path / "out.exr"
    for args in (("info", tif), ("convert", tif, out)):
        r = run(*args)
        assert r.exit_code == 2, r.output
        assert "site.tif" in r.output and "not tied to the Earth" in r.output and "--source-crs" in r.output
        assert "Traceback" not in r.output and not out.exists()
    problems = DemSource(path=str(tif)).validate()
    assert problems and problems[0][0] == "path" and "not tied to the Earth" in problems[0][1]
    assert DemSource(path=str(tif), source_crs=LOCAL_WKT).settings_problems()[0][0] == "source_crs"
    r = run("convert", tif, out, "--source-crs", "EPSG:32617")  # the user names the real CRS: it converts
    assert r.exit_code == 0, r.output
    assert read_exr(out).metadata["georef"].crs == "EPSG:32617"


def test_convert_refuses_a_degree_grid_without_a_crs_instead_of_calling_it_metres(tmp_path):
    z = np.arange(20, dtype=float).reshape(4, 5)
    asc = tmp_path / "deg.asc"  # 3″ cells at 36.5°N 84.4°W, and no .prj
    asc.write_text("ncols 5\nnrows 4\nxllcorner -84.4\nyllcorner 36.5\ncellsize 0.000833333\nNODATA_value -9999\n"
                   + "".join(" ".join(map(str, row)) + "\n" for row in z))
    xyz = tmp_path / "deg.xyz"
    xyz.write_text("".join(f"{-84.4 + i * 0.001} {36.5 + j * 0.001} {i + j}\n" for j in range(4) for i in range(5)))
    out = tmp_path / "out.exr"
    for path in (asc, xyz):
        r = run("convert", path, out)
        assert r.exit_code == 2, r.output
        assert f"{path.name}: its x" in r.output and "look like longitudes and latitudes" in r.output
        assert "give --source-crs EPSG:4326" in r.output and "Traceback" not in r.output and not out.exists()
    r = run("convert", asc, out, "--source-crs", "EPSG:4326")
    assert r.exit_code == 0 and "m apart in EPSG:32616" in r.output, r.output
    spacing = float(re.search(r"([\d.]+) m apart", r.output).group(1))
    assert spacing == pytest.approx(74.5, abs=0.6)  # 3″ east-west at 36.5°N, not 0.00083 m
    metres = tmp_path / "site.asc"  # a grid in metres near (0, 0) converts as it is
    metres.write_text(asc.read_text().replace("-84.4", "1000").replace("0.000833333", "2"))
    r = run("convert", metres, tmp_path / "site.exr")
    assert r.exit_code == 0 and "2 m apart" in r.output, r.output


def test_a_tif_of_a_georeferenced_terrain_is_a_float32_geotiff_with_its_crs(tif, tmp_path):
    import rasterio

    from terrain import Heightfield, read_heightfield, write_heightfield

    out = tmp_path / "j.tif"
    r = run("convert", tif, out)
    assert r.exit_code == 0 and "warning" not in r.output, r.output
    exr = tmp_path / "j.exr"
    assert run("convert", tif, exr).exit_code == 0
    want = read_exr(exr)
    with rasterio.open(out) as ds:
        assert ds.dtypes == ("float32",) and ds.crs.to_epsg() == 32616
        g = want.metadata["georef"]  # the south-west grid point's centre at the georef's offset
        assert ds.transform.c + ds.transform.a / 2 == pytest.approx(g.offset[0], abs=1e-6)
        assert ds.transform.f + ds.transform.e * (ds.height - 0.5) == pytest.approx(g.offset[1], abs=1e-6)
    back = read_heightfield(out)
    assert back.metadata["georef"] == want.metadata["georef"] and back.spacing == want.spacing
    np.testing.assert_array_equal(back.heights, want.heights)  # float32 exact, not 16-bit
    r = run("convert", exr, tmp_path / "again.tif")  # the plain path keeps it too and says nothing is lost
    assert r.exit_code == 0 and "warning" not in r.output and "(exact)" in r.output, r.output
    # a terrain without a georef stays a plain 16-bit TIFF
    plain = tmp_path / "plain.tif"
    write_heightfield(plain, Heightfield(np.arange(12, dtype=np.float32).reshape(3, 4), 5.0))
    with rasterio.open(plain) as ds:
        assert ds.dtypes == ("uint16",) and ds.crs is None
