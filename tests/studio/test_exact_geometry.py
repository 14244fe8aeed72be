"""Spacing and origin survive the terrain EXR exactly, so a sketch over a DEM-spec start replays to the bit.

A DEM's spacing is whatever its reprojection gives (74.66 m here), not a float32 number; the EXR's
float attributes alone would bring it back as 74.66000366…, and a replay over that base differs.
"""
from __future__ import annotations

import os
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from studio import exports
from terrain.errors import TerrainFormatError
from terrain.formats import read_heightfield, write_heightfield
from terrain.heightfield import Heightfield
from terrain.sketch import Stroke

ROOT = Path(__file__).resolve().parents[2]


def test_spacing_and_origin_round_trip_through_exr_exactly(tmp_path):
    z = np.arange(12, dtype=np.float32).reshape(3, 4)
    write_heightfield(str(tmp_path / "t.exr"), Heightfield(z, 74.6, (0.1, 0.3)))
    back = read_heightfield(str(tmp_path / "t.exr"))
    assert back.spacing == 74.6 and back.origin == (0.1, 0.3)  # not 74.5999984741211, 0.10000000149…
    np.testing.assert_array_equal(back.heights, z)


def test_an_exr_without_the_exact_geometry_still_reads(tmp_path):
    """Files written before ``tgsfarm:geometry`` existed: the float attributes, as float32 kept them."""
    from projections.imageio import write_image

    z = np.zeros((2, 3), np.float32)
    write_image(str(tmp_path / "old.exr"), z, channels=("Y",),
                metadata={"tgsfarm:spacing": 74.6, "tgsfarm:origin_x": 0.1, "tgsfarm:origin_y": 0.3})
    old = read_heightfield(str(tmp_path / "old.exr"))
    assert old.spacing == float(np.float32(74.6)) and old.origin == (float(np.float32(0.1)), float(np.float32(0.3)))


@pytest.mark.parametrize("text", ["{not json", '{"spacing": 5}', '{"spacing": -1, "origin": [0, 0]}',
                                  '{"spacing": 5, "origin": 3}'])
def test_a_bad_geometry_attribute_names_the_file(tmp_path, text):
    from projections.imageio import write_image

    path = str(tmp_path / "bad.exr")
    write_image(path, np.zeros((2, 3), np.float32), channels=("Y",), metadata={"tgsfarm:geometry": text})
    with pytest.raises(TerrainFormatError, match=r"bad\.exr"):
        read_heightfield(path)


def _lonlat_dem(path: Path) -> None:
    """A 60 × 50 lon/lat GeoTIFF (EPSG:4326) of smooth hills near Jacksboro, TN."""
    import rasterio
    from rasterio.transform import from_origin

    lon, lat = np.linspace(-84.3, -84.25, 60), np.linspace(36.55, 36.51, 50)
    lo, la = np.meshgrid(lon, lat)
    z = (400 + 150 * np.sin(lo * 200) * np.cos(la * 170)).astype(np.float32)
    with rasterio.open(path, "w", driver="GTiff", width=60, height=50, count=1, dtype="float32", crs="EPSG:4326",
                       transform=from_origin(-84.3, 36.55, 0.05 / 60, 0.04 / 50)) as ds:
        ds.write(z, 1)


def test_a_stroke_over_a_dem_spec_replays_bit_for_bit(tmp_path):
    import farm
    from studio.start import open_session

    _lonlat_dem(tmp_path / "d.tif")
    (tmp_path / "s.yaml").write_text("name: s\nframes: 0\nterrain: {dem: {path: d.tif}}\n"
                                     "camera: {keyframes: [{frame: 0, position: [100, 100, 900]}]}\n"
                                     "view: {mono: {width: 32, height: 18}}\n")
    s = open_session(str(tmp_path / "s.yaml"))
    assert s.base.kind == "built" and float(np.float32(s.base_hf.spacing)) != s.base_hf.spacing  # not a float32 spacing
    before = s.heightfield().heights.copy()
    s.draw(Stroke("mountain", ((300.0, 420.0), (420.0, 250.0), (480.0, 200.0), (560.0, 260.0), (660.0, 420.0))))
    assert (s.heightfield().heights > before).sum() > 10
    out = tmp_path / "out"
    out.mkdir()
    exports.save(s, str(out), "spec", "j")
    [command] = exports.replay_commands(s, str(out), "j", out="r.exr")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.run([sys.executable, "-m", "farm.cli", *shlex.split(command)[1:]], cwd=out, capture_output=True,
                         text=True, env=env, timeout=300)
    assert run.returncode == 0, run.stderr
    replayed = read_heightfield(str(out / "r.exr"))
    assert replayed.spacing == s.base_hf.spacing
    np.testing.assert_array_equal(replayed.heights, s.heightfield().heights)
    np.testing.assert_array_equal(farm.load_spec(out / "j.yaml").terrain.source.build().heights,
                                  s.heightfield().heights)
