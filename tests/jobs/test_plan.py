"""Planning: pure, deterministic, and the graph of a small spec matches a checked-in golden file.

Regenerate the golden file after an intended change with
``TGS_FARM_REGOLD=1 pytest tests/jobs/test_plan.py`` and review its diff.
"""
import json
import os
from pathlib import Path

import pytest

from farm.renderers import RENDERERS
from jobs import parse_spec, plan
from jobs.graph import to_jsonable

HERE = Path(__file__).parent
GOLDEN = HERE / "golden" / "plan_fisheye.json"

SPEC = """\
name: dome
output: out
frames: 0-1
terrain:
  fbm: {seed: 1, size: 65, cell: 30, height: 500}
camera:
  keyframes:
    - {frame: 0, position: [100, 100, 900], heading: 0, pitch: 0}
    - {frame: 1, position: [130, 140, 900], heading: 90, pitch: 0}
  interpolation: linear
view:
  fisheye: {size: 64, face_size: 32, aperture: 180, tilt: 0}
render:
  engine: builtin
  format: exr
"""


def make(tmp_path, text=SPEC):
    return plan(parse_spec(text, str(tmp_path / "job.yaml"), RENDERERS))


def test_matches_golden(tmp_path):
    got = json.loads(json.dumps(to_jsonable(make(tmp_path).tasks)))
    if os.environ.get("TGS_FARM_REGOLD"):
        GOLDEN.write_text(json.dumps(got, indent=1) + "\n")
    assert got == json.loads(GOLDEN.read_text())


def test_same_spec_same_graph(tmp_path):
    assert make(tmp_path) == make(tmp_path)


def test_fisheye_frame_is_faces_plus_one_assembly(tmp_path):
    g = make(tmp_path)
    assert g.counts() == {"terrain": 1, "render": 10, "assemble": 2}
    by = g.by_id()
    a = by["assemble.0001"]
    assert set(a.deps) == {f"render.0001.{c}" for c in "frblt"}  # only its own frame's faces
    assert a.outputs == ("dome.0001.exr",) and a.expect == (64, 64)
    face = by["render.0001.r"]
    assert face.intermediate and face.deps == ("terrain",) and face.expect == (32, 32)
    # Frame 1 looks east; its right face looks south (heading 180), level.
    cam = face.params["camera"]
    assert cam.heading == pytest.approx(180.0) and cam.pitch == pytest.approx(0.0, abs=1e-9) and cam.fov == 90.0


def test_mono_frames_are_final_outputs(tmp_path):
    g = make(tmp_path, SPEC.replace("fisheye: {size: 64, face_size: 32, aperture: 180, tilt: 0}", "mono: {width: 40, height: 30}"))
    assert [t.outputs for t in g if t.kind == "render"] == [("dome.0000.exr",), ("dome.0001.exr",)]
    assert not any(t.intermediate for t in g if t.kind == "render")


def test_spec_reference_is_generated_from_the_code():
    from jobs.docs import spec_reference

    committed = (HERE.parent.parent / "docs" / "spec.md").read_text()
    assert committed == spec_reference(RENDERERS), "docs/spec.md is stale: run python -m farm.docs docs/spec.md"


MORPH = """\
name: drift
output: out
frames: 10-14
terrain:
  morph:
    from: 1
    to: 2
    size: 33
    lines:
      - [[[5, 5], [20, 5]], [[8, 9], [23, 9]]]
camera:
  keyframes:
    - {frame: 10, position: [100, 100, 900], heading: 45, pitch: -30}
view:
  mono: {width: 16, height: 12}
"""


def test_morph_plans_one_terrain_per_frame(tmp_path):
    g = make(tmp_path, MORPH)
    terrain = [t for t in g if t.kind == "terrain"]
    assert [t.id for t in terrain] == [f"terrain.{f:04d}" for f in range(10, 15)]
    assert [t.params["mu"] for t in terrain] == [0.0, 0.25, 0.5, 0.75, 1.0]
    for t in g:
        if t.kind == "render":
            assert t.deps == (f"terrain.{t.frame:04d}",)  # each frame's render needs only its own terrain
            assert t.inputs == (f"terrain/drift.{t.frame:04d}.exr",)


def test_a_changed_overlay_file_changes_the_render_fingerprints(tmp_path):
    # the renderer reads the overlay beside the terrain: editing the roads must render again on resume
    import json

    from farm import load_spec
    from jobs.graph import fingerprints

    roads = tmp_path / "roads.geojson"
    line = {"type": "Feature", "properties": {}, "geometry": {"type": "LineString", "coordinates": [[0, 0], [100, 100]]}}
    roads.write_text(json.dumps({"type": "FeatureCollection", "features": [line]}))
    (tmp_path / "job.yaml").write_text(
        "name: t\noutput: out\nframes: 0\nterrain: {fbm: {seed: 1, size: 33, cell: 30, height: 300}}\n"
        "camera: {keyframes: [{frame: 0, position: [400, 400, 900], pitch: -30}]}\n"
        "view: {mono: {width: 16, height: 8}}\nrender: {overlays: [{path: roads.geojson}]}\n")
    graph = plan(load_spec(str(tmp_path / "job.yaml")))
    (render,) = [t for t in graph.tasks if t.kind == "render"]
    assert str(roads) in render.inputs
    before = fingerprints(graph)[render.id]
    roads.write_text(json.dumps({"type": "FeatureCollection", "features": [line, line]}))
    after = fingerprints(plan(load_spec(str(tmp_path / "job.yaml"))))[render.id]
    assert before != after
