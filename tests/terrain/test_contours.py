"""Contours: circles of known radius from a paraboloid, exact heights on real terrain, SVG/GeoJSON/PNG."""
from __future__ import annotations

from pathlib import Path

import json
import os
import xml.etree.ElementTree as ET

import matplotlib.cbook
import numpy as np
import pytest

from projections.imageio import read_image
from terrain import read_heightfield
from terrain.contours import (contour_levels, contour_lines, write_contour_map, write_contours_geojson,
                              write_contours_svg)
from terrain.errors import TerrainError
from terrain.heightfield import Heightfield

SUNSET = str(Path(__file__).resolve().parents[1] / "data" / "sunset.ter")  # a real Terragen file (castle-game data/skies/sunset)


def jacksboro() -> Heightfield:
    dem = np.load(matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False))
    return Heightfield(dem["elevation"][::-1].astype(np.float32), spacing=90.0)


def bilinear(hf: Heightfield, pts: np.ndarray) -> np.ndarray:
    u = (pts[:, 0] - hf.origin[0]) / hf.spacing
    v = (pts[:, 1] - hf.origin[1]) / hf.spacing
    i = np.clip(np.floor(u).astype(int), 0, hf.shape[1] - 2)
    j = np.clip(np.floor(v).astype(int), 0, hf.shape[0] - 2)
    fu, fv = u - i, v - j
    h = hf.heights.astype(np.float64)
    return ((1 - fu) * (1 - fv) * h[j, i] + fu * (1 - fv) * h[j, i + 1]
            + (1 - fu) * fv * h[j + 1, i] + fu * fv * h[j + 1, i + 1])


def paraboloid(spacing=2.0, n=101, centre=(500.0, -300.0)):
    c = (n - 1) / 2 * spacing
    y, x = np.mgrid[0:n, 0:n] * spacing - c
    return Heightfield((x ** 2 + y ** 2).astype(np.float32), spacing,
                       (centre[0] - c, centre[1] - c)), np.array(centre)


def test_paraboloid_gives_circles_of_known_radius():
    hf, centre = paraboloid()
    radii = np.array([10.0, 25.0, 40.0, 61.0, 90.0])
    cs = contour_lines(hf, levels=radii ** 2)
    for R, lines in zip(radii, cs.lines):
        assert len(lines) == 1
        line = lines[0]
        np.testing.assert_array_equal(line[0], line[-1])  # closed
        r = np.hypot(*(line - centre).T)
        # Linear interpolation of z = r² along a cell edge h long misplaces the crossing by < h²/(4R).
        assert np.abs(r - R).max() <= hf.spacing ** 2 / (4 * R)
        perimeter = np.hypot(*np.diff(line, axis=0).T).sum()
        assert perimeter == pytest.approx(2 * np.pi * R, rel=0.01)
    assert cs.length(0) == pytest.approx(2 * np.pi * 10.0, rel=0.01)


def test_plane_lines_lie_where_expected():
    # z = y − origin_y: contour z = L is the east–west line y = origin_y + L (row 0 is south).
    y, x = np.mgrid[0:11, 0:21]
    hf = Heightfield((y * 5.0).astype(np.float32), spacing=5.0, origin=(100.0, 200.0))
    cs = contour_lines(hf, interval=10.0)
    assert cs.levels.tolist() == [0.0, 10.0, 20.0, 30.0, 40.0, 50.0]
    line = cs.lines[2][0]
    np.testing.assert_allclose(line[:, 1], 220.0)
    assert (line[:, 0].min(), line[:, 0].max()) == (100.0, 200.0)


def test_real_dem_vertices_lie_on_their_level():
    hf = jacksboro()
    cs = contour_lines(hf, interval=20.0)
    assert cs.levels.tolist() == list(np.arange(240.0, 1061.0, 20.0))
    assert cs.n_lines > 1000
    for lev, lines in zip(cs.levels, cs.lines):
        pts = np.vstack(lines)
        # Marching-squares vertices sit on cell edges, where bilinear is linear interpolation.
        np.testing.assert_allclose(bilinear(hf, pts), lev, atol=1e-6 * 1076)


def test_sunset_interval_and_base():
    hf = read_heightfield(SUNSET)
    cs = contour_lines(hf, interval=100.0, base=50.0)
    lo, hi = hf.height_range()
    assert cs.levels[0] == 50.0 - 900.0 and cs.levels[-1] == 950.0
    assert cs.levels[0] >= lo and cs.levels[-1] <= hi
    assert cs.is_index(list(cs.levels).index(50.0)) and not cs.is_index(list(cs.levels).index(150.0))


def test_nodata_is_not_contoured():
    hf, centre = paraboloid()
    mask = np.zeros(hf.shape, bool)
    mask[:, :50] = True  # west of the centre column; cells touching a masked point are masked
    cut = Heightfield(np.where(mask, -1e6, hf.heights), hf.spacing, hf.origin, mask)
    cs = contour_lines(cut, levels=[900.0])  # radius 30: half a circle survives
    pts = np.vstack(cs.lines[0])
    assert pts[:, 0].min() >= hf.origin[0] + 50 * hf.spacing - 1e-9
    assert cs.length(0) == pytest.approx(np.pi * 30.0, rel=0.02)


def test_levels():
    assert contour_levels(-12.0, 37.0, 10.0).tolist() == [-10.0, 0.0, 10.0, 20.0, 30.0]
    assert contour_levels(0.0, 30.0, 10.0, base=5.0).tolist() == [5.0, 15.0, 25.0]
    assert contour_levels(10.0, 30.0, 10.0).tolist() == [10.0, 20.0, 30.0]
    hf, _ = paraboloid()
    with pytest.raises(TerrainError, match="one of them"):
        contour_lines(hf)
    with pytest.raises(TerrainError, match="one of them"):
        contour_lines(hf, 10.0, [5.0])
    with pytest.raises(TerrainError, match="positive"):
        contour_lines(hf, interval=0.0)
    with pytest.raises(TerrainError, match="too many"):
        contour_lines(hf, interval=1e-3)


def test_svg_export(tmp_path):
    hf, centre = paraboloid()
    cs = contour_lines(hf, interval=500.0)
    path = tmp_path / "c.svg"
    write_contours_svg(path, cs, width=500)
    root = ET.parse(path).getroot()
    ns = {"s": "http://www.w3.org/2000/svg"}
    assert root.get("width") == "500" and root.get("height") == "500"
    paths = root.findall(".//s:path", ns)
    assert len(paths) == sum(1 for ls in cs.lines if ls)
    heavy = [p for p in paths if p.get("stroke-width") == "1.6"]
    expect = {f"{v:g}" for v, ls in zip(cs.levels, cs.lines) if ls and v % 2500 == 0}
    assert {p.get("data-level") for p in heavy} == expect and {"2500", "17500"} <= expect
    # The level-900 circle's northernmost point (largest y) must be nearest the top (smallest SVG y).
    cs9 = contour_lines(hf, levels=[900.0])
    write_contours_svg(tmp_path / "n.svg", cs9, width=500)
    d = ET.parse(tmp_path / "n.svg").getroot().find(".//s:path", ns).get("d")
    xy = np.array([[float(v) for v in p.split(",")] for p in d.strip("MZ").split()])
    line = cs9.lines[0][0]
    k = 500 / 200.0
    np.testing.assert_allclose(xy[:, 1], np.round((hf.extent[3] - line[:, 1]) * k, 2), atol=0.006)
    np.testing.assert_allclose(xy[:, 0], np.round((line[:, 0] - hf.extent[0]) * k, 2), atol=0.006)


def test_geojson_export(tmp_path):
    hf = jacksboro()
    cs = contour_lines(hf, interval=100.0)
    path = tmp_path / "c.geojson"
    write_contours_geojson(path, cs)
    doc = json.loads(path.read_text())
    assert doc["type"] == "FeatureCollection"
    feats = doc["features"]
    assert [f["properties"]["level"] for f in feats] == cs.levels.tolist()
    for f, lines in zip(feats, cs.lines):
        assert f["geometry"]["type"] == "MultiLineString"
        assert len(f["geometry"]["coordinates"]) == len(lines)
        np.testing.assert_allclose(np.array(f["geometry"]["coordinates"][0]), lines[0], atol=5e-4)


def test_contour_map_png(tmp_path):
    hf = read_heightfield(SUNSET)
    cs = contour_lines(hf, interval=100.0)
    path = tmp_path / "map.png"
    write_contour_map(path, hf, cs, width=800)
    img = read_image(path)
    assert img.pixels.shape[1] == 800 and img.pixels.shape[2] == 3
    assert img.pixels.std() > 0.05  # a picture, not a blank
    assert [n for n in os.listdir(tmp_path)] == ["map.png"]  # no temporary left behind


def test_cli_contours(tmp_path):
    from click.testing import CliRunner

    from farm.cli.terrain_contours import command

    runner = CliRunner()
    outs = [str(tmp_path / n) for n in ("c.svg", "c.geojson", "c.png")]
    res = runner.invoke(command, [SUNSET, *outs, "-i", "100", "--width", "600"])
    assert res.exit_code == 0, res.output
    n_levels = len(contour_lines(read_heightfield(SUNSET), 100.0).levels)
    assert res.output.count(f"{n_levels} levels") == 3
    assert read_image(outs[2]).pixels.shape[1] == 600
    assert len(json.load(open(outs[1]))["features"]) == n_levels
    res = runner.invoke(command, [SUNSET, str(tmp_path / "x.svg")])
    assert res.exit_code == 2 and "--interval or --levels" in res.output
    res = runner.invoke(command, [SUNSET, str(tmp_path / "x.svg"), str(tmp_path / "x.dxf"), "--levels", "0,100"])
    assert res.exit_code == 2 and "'.dxf'" in res.output
    assert not (tmp_path / "x.svg").exists()  # nothing written when any output is refused
