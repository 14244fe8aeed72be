"""A job over a real DEM with keyframes in lon/lat, end to end with ``farm run``; its spec problems."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner
from pyproj import Transformer

from farm.cli import cli

from ._geo_data import jacksboro, write_tif

SPEC = """\
name: fly
output: out
frames: 0-1
terrain:
  dem: {path: jacksboro.tif, exaggeration: 1.5, bbox: [-84.35, 36.5, -84.15, 36.7]}
camera:
  geo: true
  keyframes:
    - {frame: 0, position: [-84.30, 36.52, 2200], heading: 30, pitch: -20, fov: 70}
    - {frame: 1, position: [-84.28, 36.54, 2100], heading: 35, pitch: -20, fov: 70}
view:
  mono: {width: 64, height: 36}
render:
  engine: builtin
  format: exr
cluster:
  local: {workers: 1, threads: 1}
"""


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    d = tmp_path_factory.mktemp("fly")
    z, t = jacksboro()
    write_tif(d / "jacksboro.tif", z, t)
    (d / "fly.yaml").write_text(SPEC)
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    out = subprocess.run([sys.executable, "-m", "farm.cli", "run", "fly.yaml"], cwd=d, capture_output=True, text=True,
                         timeout=600, env=env)
    assert out.returncode == 0, out.stdout + out.stderr
    return d


def test_the_job_renders_frames_over_the_dem(job):
    from projections import read_image

    for f in (0, 1):
        image = read_image(str(job / "out" / f"fly.{f:04d}.exr"))
        assert image.pixels.shape[:2] == (36, 64)
        rgb = image.pixels[..., :3]
        assert np.isfinite(rgb).all() and rgb.max() > rgb.min()
    from terrain import read_exr

    hf = read_exr(job / "out" / "terrain" / "fly.exr")
    assert hf.metadata["georef"].crs == "EPSG:32616" and 74 < hf.spacing < 75
    assert 1.5 * 236 <= hf.height_range()[0] and hf.height_range()[1] <= 1.5 * 1076


def test_geo_keyframes_are_placed_with_the_terrains_georef(job):
    from farm import load_spec
    from jobs.plan import camera_path

    spec = load_spec(job / "fly.yaml")
    g = spec.terrain.source.georef()
    to_utm = Transformer.from_crs("EPSG:4326", "EPSG:32616", always_xy=True)
    for key, (lon, lat, alt) in zip(camera_path(spec), [(-84.30, 36.52, 2200), (-84.28, 36.54, 2100)]):
        e, n = to_utm.transform(lon, lat)
        assert key.position == pytest.approx((e - g.offset[0], n - g.offset[1], alt), abs=1e-6)
    # the first camera is inside the terrain, near its south-west corner (bbox starts at -84.35, 36.5)
    x, y, _ = camera_path(spec)[0].position
    assert 3000 < x < 6000 and 1000 < y < 4000


def _validate(tmp_path, text):
    spec = tmp_path / "s.yaml"
    spec.write_text(text)
    return CliRunner().invoke(cli, ["validate", str(spec)])


def test_geo_keyframes_need_a_georeferenced_terrain(tmp_path):
    text = SPEC.replace("dem: {path: jacksboro.tif, exaggeration: 1.5, bbox: [-84.35, 36.5, -84.15, 36.7]}",
                        "fbm: {seed: 1, size: 65}")
    r = _validate(tmp_path, text)
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert "camera.geo: geo keyframes give [longitude, latitude, altitude], which needs a geo-referenced terrain" in r.output
    assert "s.yaml:7)" in r.output, r.output  # the line of `geo: true`
    r = _validate(tmp_path, text.replace("  geo: true\n", "").replace("heading: 35,", "heading: 35, geo: true,"))
    assert r.exit_code == 2 and "camera.keyframes[1].geo: geo keyframes" in r.output, r.output


def test_a_bad_dem_is_a_spec_problem_at_its_path(tmp_path):
    z, t = jacksboro()
    write_tif(tmp_path / "jacksboro.tif", z, t)
    r = _validate(tmp_path, SPEC.replace("bbox: [-84.35, 36.5, -84.15, 36.7]", "bbox: [10, 50, 11, 51]"))
    assert r.exit_code == 2 and "terrain.dem.bbox:" in r.output and "lies outside the data" in r.output, r.output
    r = _validate(tmp_path, SPEC.replace("exaggeration: 1.5", "crs: EPSG:4326"))
    assert r.exit_code == 2 and "terrain.dem.crs: 'EPSG:4326' is not a projected CRS in metres" in r.output, r.output
    r = _validate(tmp_path, SPEC.replace("[-84.30, 36.52, 2200]", "[-284.30, 36.52, 2200]"))
    assert r.exit_code == 2 and "camera.keyframes[0].position: expected [longitude, latitude, altitude]" in r.output
    (tmp_path / "N36W085.hgt").write_bytes(b"\0" * 99)
    r = _validate(tmp_path, SPEC.replace("path: jacksboro.tif", "path: N36W085.hgt"))
    assert r.exit_code == 2 and "terrain.dem.path:" in r.output and "2,884,802 bytes" in r.output, r.output


def test_a_mosaic_of_tiles_in_the_spec(tmp_path):
    from rasterio.transform import from_origin

    from farm import load_spec

    z, t = jacksboro()
    write_tif(tmp_path / "west.tif", np.ascontiguousarray(z[:, :201]), t)
    write_tif(tmp_path / "east.tif", np.ascontiguousarray(z[:, 200:]), from_origin(t.c + 200 * t.a, t.f, t.a, -t.e))
    text = SPEC.replace("path: jacksboro.tif", "path: [west.tif, east.tif]")
    r = _validate(tmp_path, text)
    assert r.exit_code == 0, r.output
    spec = load_spec(tmp_path / "s.yaml")
    assert spec.terrain.source.paths == (str(tmp_path / "west.tif"), str(tmp_path / "east.tif"))
    from jobs import plan

    terrain_task = next(task for task in plan(spec).tasks if task.kind == "terrain")
    assert terrain_task.inputs == spec.terrain.source.paths


def test_a_geo_keyframe_far_off_the_terrain_is_a_problem_at_its_position(tmp_path):
    z, t = jacksboro()
    write_tif(tmp_path / "jacksboro.tif", z, t)
    r = _validate(tmp_path, SPEC.replace("[-84.28, 36.54, 2100]", "[36.54, -84.28, 2100]"))  # lat/lon swapped
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert "camera.keyframes[1].position: [36.54, -84.28] lies" in r.output and "km outside the terrain" in r.output
    assert "s.yaml:10)" in r.output, r.output  # the keyframe's line
    # 0.87° east of the bbox's east edge (-84.15): 0.87 × 111.32 km × cos 36.54° = 77.8 km, four terrain sizes
    r = _validate(tmp_path, SPEC.replace("[-84.28, 36.54, 2100]", "[-83.28, 36.54, 2100]"))
    assert r.exit_code == 2 and "camera.keyframes[1].position: [-83.28, 36.54] lies 78 km outside" in r.output, r.output
    r = _validate(tmp_path, SPEC.replace("[-84.28, 36.54, 2100]", "[-84.10, 36.54, 2100]"))  # just east of it: a view
    assert r.exit_code == 0, r.output


def test_an_overlay_off_the_terrain_is_a_problem_at_its_path(tmp_path):
    import json

    z, t = jacksboro()
    write_tif(tmp_path / "jacksboro.tif", z, t)
    road = [[-84.30, 36.52], [-84.25, 36.55]]
    for name, coords in (("road.geojson", road), ("swapped.geojson", [c[::-1] for c in road])):
        (tmp_path / name).write_text(json.dumps({"type": "FeatureCollection", "features": [
            {"type": "Feature", "properties": {}, "geometry": {"type": "LineString", "coordinates": coords}}]}))
    text = SPEC.replace("  format: exr\n", "  format: exr\n  overlays:\n    - {path: road.geojson}\n")
    r = _validate(tmp_path, text)
    assert r.exit_code == 0, r.output
    r = _validate(tmp_path, text.replace("road.geojson", "swapped.geojson"))
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert "render.overlays[0].path:" in r.output and "swapped.geojson: none of its features lies on the terrain" in r.output
    assert "with longitude and latitude swapped they would lie on it" in r.output and "s.yaml:17)" in r.output, r.output
