"""Engraving draped lines after finishing, checked by simulating the G-code as written: the groove is at the
asked depth below the terrain along each line, nothing is cut deeper anywhere, and away from the lines the
finished surface is exactly what finishing alone leaves."""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from terrain import Heightfield
from terrain.errors import TerrainError
from terrain.milling import MillSettings, plan_milling, simulate_cut

ROOT = Path(__file__).resolve().parents[2]
_WORD = re.compile(r"([GXYZFMS])(-?\d+(?:\.\d+)?)")
RES = 0.05  # simulation grid, mm


def parse_moves(text: str):
    """(pass name, (radius, (N, 3) polyline[, V-bit angle])) per continuous cut, from the G-code text alone."""
    moves, tool, name, pos, current = [], None, None, {"X": 0.0, "Y": 0.0, "Z": 0.0}, None
    for line in text.splitlines():
        m = re.match(r"\((\w+): (?:ball-end radius ([\d.]+) mm|V-bit ([\d.]+) degrees, radius ([\d.]+) mm)", line)
        if m:
            name = m.group(1)
            tool = (float(m.group(2)),) if m.group(2) else (float(m.group(4)), float(m.group(3)))
        code = line.split("(")[0].strip()
        if not code:
            continue
        words = dict((k, float(v)) for k, v in _WORD.findall(code))
        g = words.get("G")
        if g == 0:
            pos.update({k: words[k] for k in "XYZ" if k in words})
            if current is not None:
                moves.append((name, (tool[0], np.array(current), *tool[1:])))
                current = None
        elif g == 1:
            if current is None:
                current = [[pos["X"], pos["Y"], pos["Z"]]]
            pos.update({k: words[k] for k in "XYZ" if k in words})
            current.append([pos["X"], pos["Y"], pos["Z"]])
    return moves


def hill(n=41, spacing=10.0, height=100.0):
    y, x = np.mgrid[0:n, 0:n] * spacing
    c = (n - 1) * spacing / 2
    return Heightfield((height * np.exp(-((x - c) ** 2 + (y - c) ** 2) / (2 * 120.0 ** 2))).astype(np.float32), spacing)


def terrain_mm(hf: Heightfield, s: MillSettings, shape):
    """The terrain as model Z (mm) on the simulation grid, sampled independently of the planner (the model fills
    the block: a square terrain on a square stock)."""
    ny, nx = hf.shape
    scale = s.stock[0] / ((nx - 1) * hf.spacing)
    f = RegularGridInterpolator((np.arange(ny) * hf.spacing * scale, np.arange(nx) * hf.spacing * scale),
                                hf.heights.astype(np.float64), bounds_error=False, fill_value=np.nan)
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]] * RES
    h = f(np.column_stack([yy.ravel(), xx.ravel()])).reshape(shape)
    return s.base + (h - float(hf.heights.min())) * scale * s.exaggeration - s.stock[2], scale


def simulate(job, names=None, shape=None):
    """The material left by the G-code's moves; the engraving walked in 0.01 mm steps (a cone's flank rises
    1 mm per mm: between stamps ``step`` apart a grid point on the line is up to step/2 too high)."""
    moves = [(name, mv) for name, mv in parse_moves(job.gcode()) if names is None or name in names]
    raster = simulate_cut([mv for name, mv in moves if name != "engraving"], shape, RES, top=0.0, step=RES * 0.4)
    engraving = simulate_cut([mv for name, mv in moves if name == "engraving"], shape, RES, top=0.0, step=0.01)
    return np.minimum(raster, engraving)


def distance_to_lines(lines_mm, shape) -> np.ndarray:
    """Distance (mm) of every simulation grid point from the nearest line, by shapely."""
    import shapely

    yy, xx = np.mgrid[0:shape[0], 0:shape[1]] * RES
    union = shapely.union_all([shapely.LineString(l) for l in lines_mm])
    return shapely.distance(union, shapely.points(xx.ravel(), yy.ravel())).reshape(shape)


@pytest.fixture(scope="module")
def engraved_hill():
    hf = hill()
    s = MillSettings(stock=(40.0, 40.0, 20.0), tool_radius=1.0, resolution=0.25, stepover=0.5, roughing=False,
                     engrave_tool="vbit", engrave_angle=90.0, engrave_radius=1.0, engrave_depth=0.4)
    # terrain metres; scale 0.1 mm/m: y = 200 m is Y = 20 mm (a simulation row), x = 100 m is X = 10 mm
    t = np.linspace(0, 2 * np.pi, 200)
    lines = [np.array([[30.0, 200.0], [370.0, 200.0]]), np.array([[100.0, 30.0], [100.0, 370.0]]),
             np.column_stack([250 + 70 * np.cos(t), 250 + 70 * np.sin(t)])]  # a ring road over the hill's flank
    job = plan_milling(hf, s, engrave=lines)
    shape = (int(round(s.stock[1] / RES)) + 1, int(round(s.stock[0] / RES)) + 1)
    surface, scale = terrain_mm(hf, s, shape)
    both = simulate(job, shape=shape)
    finish = simulate(job, names={"finishing"}, shape=shape)
    lines_mm = [l * scale for l in lines]
    return hf, s, job, surface, both, finish, lines_mm, distance_to_lines(lines_mm, shape)


def test_the_engraving_pass_comes_after_finishing_with_its_own_cutter(engraved_hill):
    _, s, job, *_ = engraved_hill
    assert [p.name for p in job.passes] == ["finishing", "engraving"]
    text = job.gcode()
    assert "M0 (change to a V-bit of 90 degrees included angle, radius 1 mm" in text
    assert text.index("(finishing:") < text.index("M0 (change to a V-bit") < text.index("(engraving: V-bit 90 degrees")
    assert len(job.passes[1].cuts) == 3


def test_the_groove_is_at_the_asked_depth_along_the_line(engraved_hill):
    _, s, _, surface, both, _, _, _ = engraved_hill
    d = s.engrave_depth
    # the straight lines run along simulation rows/columns: the groove's bottom is on the grid
    row = int(round(20.0 / RES))
    cols = slice(int(round(5.0 / RES)), int(round(35.0 / RES)))
    # within the walk's 0.005 mm, the G-code's 0.001 mm and the bilinear surface's chords between path points
    np.testing.assert_allclose(both[row, cols], surface[row, cols] - d, atol=0.008)
    col = int(round(10.0 / RES))
    rows = slice(int(round(5.0 / RES)), int(round(35.0 / RES)))
    np.testing.assert_allclose(both[rows, col], surface[rows, col] - d, atol=0.008)
    # across the line the V of a 90° bit: half as deep half way out (level-ish here: the hill's slope ≤ 0.25)
    half = int(round(0.5 * d / RES))
    depth_half = surface[row, cols] - both[row + half, cols]
    assert np.median(depth_half) == pytest.approx(d / 2, abs=0.04)


def test_the_ring_road_is_engraved_at_depth_all_round(engraved_hill):
    _, s, _, surface, both, _, _, dist = engraved_hill
    # the ring is not on the grid: its deepest point within a grid step of the line is the tip less ≤ RES/√2
    near_ring = (dist <= RES * 0.75)
    yy, xx = np.mgrid[0:dist.shape[0], 0:dist.shape[1]] * RES
    ring = near_ring & (np.hypot(xx - 25.0, yy - 25.0) > 5.0) & (np.hypot(xx - 25.0, yy - 25.0) < 9.0)
    depth = surface[ring] - both[ring]
    assert ring.sum() > 500
    assert depth.max() <= s.engrave_depth + 0.005
    # a grid point δ ≤ 0.75·RES off the line: the 90° cone is δ higher there, the ground up to slope·δ lower
    slope = np.nanmax(np.hypot(*np.gradient(surface, RES)))
    assert depth.min() >= s.engrave_depth - (1 + slope) * RES * 0.75 - 0.008


def test_never_deeper_than_asked_and_untouched_away_from_the_lines(engraved_hill):
    _, s, _, surface, both, finish, _, dist = engraved_hill
    inner = np.isfinite(surface)
    assert np.nanmin(both - (surface - s.engrave_depth)) >= -0.005  # nowhere deeper than the groove
    away = inner & (dist > s.engrave_radius + 2 * RES)
    np.testing.assert_array_equal(both[away], finish[away])  # engraving touched nothing there
    left = finish[away] - surface[away]
    assert left.min() >= -0.002 and left.max() < 0.3  # what finishing leaves: never below, its scallops and slack


def test_a_steep_bank_beside_the_line_lifts_the_cutter_instead_of_gouging():
    # a 1 m-wide valley with 60° banks (slope 1.7 > a 120° bit's flank, 0.58): the tip cannot go 0.4 mm below
    # the valley floor without its flank cutting the banks deeper than 0.4 mm
    n, spacing = 81, 0.5
    y, x = np.mgrid[0:n, 0:n] * spacing
    z = np.minimum(np.abs(y - 20.0) * 1.7, 3.0).astype(np.float32)
    hf = Heightfield(z, spacing)
    s = MillSettings(stock=(40.0, 40.0, 10.0), tool_radius=0.5, resolution=0.25, stepover=0.25, roughing=False,
                     base=2.0, engrave_tool="vbit", engrave_angle=120.0, engrave_radius=2.0, engrave_depth=0.4)
    lines = [np.array([[4.0, 20.5], [36.0, 20.5]])]  # just beside the valley floor (y = 20 m): on a bank
    job = plan_milling(hf, s, engrave=lines)
    shape = (int(round(s.stock[1] / RES)) + 1, int(round(s.stock[0] / RES)) + 1)
    surface, _ = terrain_mm(hf, s, shape)
    both = simulate(job, shape=shape)
    assert np.nanmin(both - (surface - s.engrave_depth)) >= -0.01
    # and still a groove: every cross-section along the line is cut as deep as asked somewhere
    cols = slice(int(round(10.0 / RES)), int(round(30.0 / RES)))
    np.testing.assert_allclose(np.nanmax(surface[:, cols] - both[:, cols], axis=0), s.engrave_depth, atol=0.01)
    # the check can fail: the tip put plainly at depth below the surface at the line cuts the opposite bank
    naive = [(name, (mv[0], np.column_stack([mv[1][:, :2], _surface_at(surface, mv[1]) - s.engrave_depth]), *mv[2:])
              if name == "engraving" else mv) for name, mv in parse_moves(job.gcode())]
    cut = simulate_cut([mv for _, mv in naive], shape, RES, top=0.0, step=RES * 0.4)
    assert np.nanmin(cut - (surface - s.engrave_depth)) < -0.1


def _surface_at(surface: np.ndarray, path: np.ndarray) -> np.ndarray:
    i = np.clip(np.round(path[:, 0] / RES).astype(int), 0, surface.shape[1] - 1)
    j = np.clip(np.round(path[:, 1] / RES).astype(int), 0, surface.shape[0] - 1)
    return surface[j, i]


def test_a_ball_engraves_a_plane_at_depth():
    hf = Heightfield(np.add.outer(np.arange(21) * 0.5, np.zeros(21)).astype(np.float32), 10.0)  # tilted plane
    s = MillSettings(stock=(40.0, 40.0, 20.0), tool_radius=1.0, resolution=0.25, stepover=0.5, roughing=False,
                     engrave_tool="ball", engrave_radius=0.5, engrave_depth=0.2)
    job = plan_milling(hf, s, engrave=[np.array([[20.0, 100.0], [180.0, 100.0]])])
    assert "(engraving: ball-end radius 0.5 mm" in job.gcode()
    shape = (int(round(s.stock[1] / RES)) + 1, int(round(s.stock[0] / RES)) + 1)
    surface, _ = terrain_mm(hf, s, shape)
    both = simulate(job, shape=shape)
    row = int(round(20.0 / RES))
    cols = slice(int(round(5.0 / RES)), int(round(35.0 / RES)))
    # across a slope the ball's deepest point is uphill of the line; the groove is as deep as asked there
    depth = (surface[row - 20:row + 21, cols] - both[row - 20:row + 21, cols]).max(axis=0)
    np.testing.assert_allclose(depth, s.engrave_depth, atol=0.01)
    assert np.nanmin(both - (surface - s.engrave_depth)) >= -0.005


def test_bad_engraving_settings_and_lines():
    hf = hill(n=11)
    with pytest.raises(TerrainError, match="engrave_depth: 3 mm is deeper than the 1 mm ball's radius"):
        plan_milling(hf, MillSettings(stock=(20, 20, 20), roughing=False, engrave_tool="ball", engrave_radius=1.0,
                                      engrave_depth=3.0), engrave=[np.zeros((2, 2))])
    assert MillSettings(engrave_angle=180.0).validate()[0][0] == "engrave_angle"
    assert MillSettings(engrave_tool="laser").validate()[0][0] == "engrave_tool"
    with pytest.raises(TerrainError, match=r"engrave\[1\]: expected an \(N ≥ 2, 2\) array"):
        plan_milling(hf, MillSettings(stock=(20, 20, 20), roughing=False, resolution=0.5, stepover=0.5),
                     engrave=[np.array([[0.0, 0.0], [50.0, 50.0]]), np.array([1.0, 2.0])])
    # lines entirely off the model engrave nothing: no pass, no tool change
    job = plan_milling(hf, MillSettings(stock=(20, 20, 20), roughing=False, resolution=0.5, stepover=0.5),
                       engrave=[np.array([[-500.0, -500.0], [-400.0, -450.0]])])
    assert [p.name for p in job.passes] == ["finishing"] and "M0" not in job.gcode()


# --- the command line --------------------------------------------------------------------------------

def run_cli(*args):
    from click.testing import CliRunner

    from farm.cli import cli

    return CliRunner().invoke(cli, ["terrain", "mill", *map(str, args)])


FAST = ["--no-roughing", "--resolution", "0.5", "--stepover", "1", "--stock", "60,60,20", "--no-picture"]


def test_cli_engraves_the_jacksboro_river_and_road(tmp_path):
    out = tmp_path / "j.nc"
    res = run_cli(ROOT / "examples" / "data" / "jacksboro.tif", out, "--engrave",
                  ROOT / "examples" / "data" / "jacksboro_features.geojson", "--engrave-depth", "0.25", *FAST)
    assert res.exit_code == 0, res.output
    assert "engraving 2 cuts with a vbit 0.25 mm deep" in res.output
    moves = [mv for name, mv in parse_moves(out.read_text()) if name == "engraving"]
    assert len(moves) == 2 and all(len(m) == 3 and m[2] == 60.0 for m in moves)


def test_cli_bad_engraving_input_exits_2_and_writes_nothing(tmp_path):
    out = tmp_path / "x.nc"
    tif = ROOT / "examples" / "data" / "jacksboro.tif"
    geo = ROOT / "examples" / "data" / "jacksboro_features.geojson"
    fake = tmp_path / "roads.geojson"
    fake.write_text("<kml>not geojson</kml>")
    nocrs = tmp_path / "roads.shp"
    import pyogrio.raw
    import shapely

    pyogrio.raw.write(str(nocrs), np.array(shapely.to_wkb([shapely.LineString([(0, 0), (1, 1)])]), dtype=object), [],
                      [], driver="ESRI Shapefile", geometry_type="LineString")
    badprj = tmp_path / "rivers.shp"
    pyogrio.raw.write(str(badprj), np.array(shapely.to_wkb([shapely.LineString([(0, 0), (1, 1)])]), dtype=object), [],
                      [], driver="ESRI Shapefile", geometry_type="LineString", crs="EPSG:4326")
    (tmp_path / "rivers.prj").write_text("GEOGCS[")  # truncated: GDAL cannot parse it
    swapped = tmp_path / "swapped.geojson"  # [lat, lon]: the commonest GeoJSON mistake
    swapped.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "LineString",
                                                           "coordinates": [[36.6, -84.3], [36.62, -84.2]]}}]}))
    points = tmp_path / "peaks.geojson"
    points.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": [-84.2, 36.6]}}]}))
    cases = [
        ((ROOT / "tests" / "data" / "sunset.ter", out, "--engrave", geo), "sunset.ter has no georeference"),
        ((tif, out, "--engrave", fake), "roads.geojson: not a GeoJSON file"),
        ((tif, out, "--engrave", nocrs), "roads.shp: the Shapefile file has no CRS"),
        ((tif, out, "--engrave", badprj), "rivers.shp: its .prj names a CRS GDAL cannot read"),
        ((tif, out, "--engrave", swapped), "swapped.geojson: none of its features lies on the terrain"),
        ((tif, out, "--engrave", points), "peaks.geojson: no lines or polygons to engrave"),
        ((tif, out, "--engrave", tmp_path / "roads.kml"), "roads.kml: unknown feature file extension"),
        ((tif, out, "--engrave", geo, "--engrave-depth", "9"), "engrave-depth: 9 mm is deeper than the V-bit's"),
        ((tif, geo, "--engrave", geo), "is also an input"),
    ]
    for args, message in cases:
        res = run_cli(*args, *FAST)
        assert res.exit_code == 2, (args, res.output)
        assert message in " ".join(res.output.split()), (message, res.output)
        assert "Traceback" not in res.output
        assert not out.exists()
    assert json.loads(geo.read_text())["type"] == "FeatureCollection"  # the input it refused to overwrite


def test_many_short_lines_are_engraved_nearest_first():
    from terrain.milling.engrave import _nearest_first

    rng = np.random.default_rng(3)
    cuts = [np.column_stack([rng.uniform(0, 100, 2), rng.uniform(0, 100, 2), [-1.0, -1.0]]) for _ in range(200)]
    ordered = _nearest_first(cuts)
    assert sorted(map(lambda c: tuple(np.sort(c[:, 0])), ordered)) == sorted(map(lambda c: tuple(np.sort(c[:, 0])), cuts))

    def rapids(cs):
        pos, total = np.zeros(2), 0.0
        for c in cs:
            total += float(np.hypot(*(c[0, :2] - pos)))
            pos = c[-1, :2]
        return total

    assert rapids(ordered) < 0.5 * rapids(cuts)


@pytest.mark.parametrize("tool", ["vbit", "ball"])
def test_a_line_over_a_sharp_ridge_is_never_cut_deeper_than_asked(tool):
    n, spacing = 81, 0.5
    x = np.mgrid[0:n, 0:n][1] * spacing
    hf = Heightfield((8.0 - np.abs(x - 20.13) * 0.8).astype(np.float32), spacing)  # a roof ridge between grid lines
    s = MillSettings(stock=(40.0, 40.0, 20.0), tool_radius=0.5, resolution=0.25, stepover=0.25, roughing=False,
                     base=2.0, engrave_tool=tool, engrave_angle=90.0, engrave_radius=1.0, engrave_depth=0.4)
    job = plan_milling(hf, s, engrave=[np.array([[4.0, 20.0], [36.0, 20.0]])])
    shape = (int(round(s.stock[1] / RES)) + 1, int(round(s.stock[0] / RES)) + 1)
    surface, _ = terrain_mm(hf, s, shape)
    both = simulate(job, shape=shape)
    assert np.nanmin(both - (surface - s.engrave_depth)) >= -0.005
    row = int(round(20.0 / RES))
    xs = np.arange(shape[1]) * RES
    away = (np.abs(xs - 20.13) > 2.0) & (xs > 6.0) & (xs < 34.0)  # along the line, off the ridge: at depth
    depth = (surface[row - 20:row + 21] - both[row - 20:row + 21]).max(axis=0)[away]
    np.testing.assert_allclose(depth, s.engrave_depth, atol=0.01)
