"""The built-in renderer through files: RenderRequest in, EXR passes or sRGB PNG/TIFF out."""
from __future__ import annotations

import os
import pickle

import numpy as np
import pytest

from farm.renderers import RENDERERS, BuiltinRenderer, RenderError, RenderRequest, get_renderer, render_heightfield
from farm.renderers.builtin import cached_terrain
from projections.camera import Camera
from projections.imageio import linear_to_srgb, read_image
from terrain import read_heightfield, write_heightfield

CAM = Camera((1500.0, 200.0, 1400.0), heading=20.0, pitch=-30.0, fov=75.0, width=48, height=32)


@pytest.fixture
def terrain_file(tmp_path, rough_hf):
    path = str(tmp_path / "terrain.exr")
    write_heightfield(path, rough_hf)
    return path


def test_exr_has_colour_alpha_depth_and_normals(tmp_path, terrain_file, rough_hf):
    out = str(tmp_path / "f" / "frame.0003.exr")
    r = BuiltinRenderer(samples=2)
    log = str(tmp_path / "logs" / "t.log")
    r.render(RenderRequest(terrain_file, CAM, 3, "main", out, log=log))
    assert "builtin: frame 3 view main 48x32 2 spp" in open(log).read()
    img = read_image(out)
    assert img.channels == ("R", "G", "B", "A", "Z", "N.X", "N.Y", "N.Z")
    expect = render_heightfield(read_heightfield(terrain_file), CAM, r)
    np.testing.assert_allclose(img.pixels[..., :3], expect["rgb"], rtol=1e-6)
    np.testing.assert_array_equal(img.channel("A"), expect["alpha"])
    np.testing.assert_allclose(img.channel("Z"), expect["depth"], rtol=1e-6)
    assert img.metadata.get("frame") == 3 or str(img.metadata.get("frame")) == "3"
    assert not [p for p in os.listdir(tmp_path / "f") if p != "frame.0003.exr"]  # no temporary left behind


@pytest.mark.parametrize("ext", [".png", ".tif"])
def test_integer_formats_get_the_srgb_transfer(tmp_path, terrain_file, ext):
    out = str(tmp_path / ("frame" + ext))
    r = BuiltinRenderer()
    r.render(RenderRequest(terrain_file, CAM, 0, "main", out))
    img = read_image(out)
    assert img.channels == ("R", "G", "B")
    lin = render_heightfield(cached_terrain(terrain_file), CAM, r)["rgb"]
    bits = 255 if ext == ".png" else 65535
    np.testing.assert_allclose(img.pixels, np.round(linear_to_srgb(lin) * bits) / bits, atol=1.5 / bits)
    assert img.pixels.std() > 0.02  # a picture, not one colour


def test_sun_in_the_request_overrides_the_settings(terrain_file, rough_hf):
    r = BuiltinRenderer(sun_heading=0.0, sun_elevation=60.0)
    a = render_heightfield(rough_hf, CAM, r, sun=(200.0, 10.0))
    b = render_heightfield(rough_hf, CAM, BuiltinRenderer(sun_heading=200.0, sun_elevation=10.0))
    np.testing.assert_array_equal(a["rgb"], b["rgb"])


def test_terrain_cache_follows_the_file(tmp_path, rough_hf):
    path = str(tmp_path / "t.exr")
    write_heightfield(path, rough_hf)
    a = cached_terrain(path)
    assert cached_terrain(path) is a
    write_heightfield(path, rough_hf.with_heights(rough_hf.heights + 1.0))
    os.utime(path, ns=(1, os.stat(path).st_mtime_ns + 10**9))
    b = cached_terrain(path)
    assert b is not a and b.accel.hmax == pytest.approx(a.accel.hmax + 1.0)


def test_missing_terrain_is_a_render_error(tmp_path):
    with pytest.raises(RenderError, match="cannot read terrain") as ei:
        BuiltinRenderer().render(RenderRequest(str(tmp_path / "none.exr"), CAM, 0, "main", str(tmp_path / "o.png")))
    assert not ei.value.retryable
    e = pickle.loads(pickle.dumps(ei.value))
    assert e.path == str(tmp_path / "none.exr") and str(e) == str(ei.value)


def test_registry():
    assert RENDERERS["builtin"] is BuiltinRenderer
    assert get_renderer("terragen").__name__ == "TerragenRenderer"
    from projections.registry import UnknownName

    with pytest.raises(UnknownName, match="known: builtin, terragen"):
        get_renderer("povray")


def test_every_setting_is_documented():
    import dataclasses

    from farm.renderers import TerragenRenderer

    for cls in (BuiltinRenderer, TerragenRenderer):
        for f in dataclasses.fields(cls):
            assert f.metadata.get("doc"), f"{cls.__name__}.{f.name} has no doc"
