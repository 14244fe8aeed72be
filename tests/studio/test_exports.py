"""What an export keeps of the spec the studio was opened from, the replay command it prints, the import's errors."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from studio import exports
from studio.errors import StudioInputError
from studio.session import Session
from studio.start import open_session

SOURCE = """\
name: src
frames: 0-4
terrain: {fbm: {seed: 2, size: 65, cell: 30, height: 300, octaves: 5}}
camera: {keyframes: [{frame: 0, position: [100, 100, 500]}, {frame: 4, position: [900, 900, 500]}]}
view:
  stereo: {width: 640, height: 360, eye_separation: 12.5, zero_parallax: 900}
render:
  engine: builtin
  format: exr
  sun_heading: 210
  sun_elevation: 12
  style: {contours: {interval: 25}}
  overlays:
    - {path: data/roads.geojson, style: {colour: [0.1, 0.2, 0.9], width: 3}}
cluster:
  local: {workers: 1, threads: 1}
"""


@pytest.fixture()
def opened(tmp_path):
    src = tmp_path / "src"
    (src / "data").mkdir(parents=True)
    (src / "data" / "roads.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "LineString",
                                                           "coordinates": [[100, 100], [1500, 1500]]}}]}))
    (src / "src.yaml").write_text(SOURCE)
    return open_session(str(src / "src.yaml"))


def test_an_export_keeps_the_opened_specs_render_view_and_cluster(opened, tmp_path):
    import farm

    out = tmp_path / "out"
    out.mkdir()
    exports.save(opened, str(out), "spec", "again", view={"rig": "stereo"})
    doc = yaml.safe_load((out / "again.yaml").read_text())
    assert doc["view"] == {"stereo": {"width": 640, "height": 360, "eye_separation": 12.5, "zero_parallax": 900}}
    assert doc["render"]["sun_heading"] == 210 and doc["render"]["style"] == {"contours": {"interval": 25}}
    assert doc["render"]["format"] == "exr" and doc["cluster"] == {"local": {"workers": 1, "threads": 1}}
    # the overlay's path, relative to the source spec, works from the new folder (outside it: absolute)
    assert doc["render"]["overlays"][0]["path"] == str(tmp_path / "src" / "data" / "roads.geojson")
    spec = farm.load_spec(out / "again.yaml")
    assert spec.render.renderer.sun_elevation == 12 and spec.view.rig.eye_separation == 12.5
    assert spec.render.renderer.overlays[0].path == str(tmp_path / "src" / "data" / "roads.geojson")


def test_paths_inside_the_new_folder_stay_relative(opened, tmp_path):
    exports.save(opened, str(tmp_path / "src"), "spec", "beside")
    doc = yaml.safe_load((tmp_path / "src" / "beside.yaml").read_text())
    assert doc["render"]["overlays"][0]["path"] == "data/roads.geojson"


def test_the_pages_view_numbers_override_and_another_rig_gets_defaults(opened, tmp_path):
    exports.save(opened, str(tmp_path), "spec", "a", view={"rig": "stereo", "eye_separation": 40})
    assert yaml.safe_load((tmp_path / "a.yaml").read_text())["view"]["stereo"] == {
        "width": 640, "height": 360, "eye_separation": 40.0, "zero_parallax": 900}
    exports.save(opened, str(tmp_path), "spec", "b", view={"rig": "fisheye", "tilt": 20})
    assert yaml.safe_load((tmp_path / "b.yaml").read_text())["view"] == {
        "fisheye": {"size": 512, "face_size": 256, "tilt": 20.0, "aperture": 180.0}}
    with pytest.raises(StudioInputError, match="view.eye_separation: expected a number"):
        exports.save(opened, str(tmp_path), "spec", "c", view={"rig": "stereo", "eye_separation": "wide"})
    assert opened.state()["view"] == {"rig": "stereo", "width": 640, "height": 360, "eye_separation": 12.5,
                                      "zero_parallax": 900}


def test_without_a_source_spec_the_defaults(tmp_path):
    s = Session.flat(size=33, cell=10.0, view=(64, 36))
    exports.save(s, str(tmp_path), "spec", "d")
    doc = yaml.safe_load((tmp_path / "d.yaml").read_text())
    assert doc["view"] == {"mono": {"width": 480, "height": 270}} and "cluster" not in doc
    assert doc["render"] == {"engine": "builtin", "format": "png", "samples": 2}
    assert s.state()["view"] is None


def test_the_printed_replay_writes_an_exact_exr(tmp_path):
    s = Session.flat(size=33, cell=10.0, view=(64, 36))
    [command] = exports.replay_commands(s, str(tmp_path), "v")
    assert "-o v.exr" in command  # a .ter would round the heights to 16 bits


def test_a_bad_imported_spec_names_the_uploaded_file(tmp_path):
    with pytest.raises(StudioInputError) as err:
        exports.import_spec("camera: [unclosed\n", "flight.yaml", str(tmp_path), 30.0)
    text = str(err.value)
    assert "flight.yaml:" in text and str(tmp_path) not in text
    with pytest.raises(StudioInputError) as err:
        exports.import_spec("camera: {keyframes: 3}\n", "", str(tmp_path), 30.0)
    assert "the imported spec" in str(err.value) and str(tmp_path) not in str(err.value)
    assert not list(Path(tmp_path).iterdir())


def test_a_view_the_page_cannot_preview_is_kept(tmp_path):
    (tmp_path / "pano.yaml").write_text(SOURCE.split("view:")[0] + "view: {equirect: {width: 128, face_size: 32}}\n")
    s = open_session(str(tmp_path / "pano.yaml"))
    exports.save(s, str(tmp_path), "spec", "p", view={"rig": "mono"})  # the page's preview is mono
    assert yaml.safe_load((tmp_path / "p.yaml").read_text())["view"] == {"equirect": {"width": 128, "face_size": 32}}
