"""Spec validation: bad specs and the exact messages they get (path, message, line)."""
import textwrap

import pytest

from jobs import SpecValidationError, parse_spec
from farm.renderers import RENDERERS

GOOD = """\
name: demo
output: out
frames: 0-3
terrain:
  fbm: {seed: 1, size: 65, cell: 30, height: 500}
camera:
  keyframes:
    - {frame: 0, position: [100, 100, 900], heading: 45, pitch: -20}
    - {frame: 3, position: [900, 900, 800], heading: 50, pitch: -20}
view:
  mono: {width: 64, height: 36}
render:
  engine: builtin
  format: png
"""


def problems(text, tmp_path):
    with pytest.raises(SpecValidationError) as info:
        parse_spec(textwrap.dedent(text), str(tmp_path / "job.yaml"), RENDERERS)
    return [str(p) for p in info.value.problems]


def test_good_spec_loads(tmp_path):
    spec = parse_spec(GOOD, str(tmp_path / "job.yaml"), RENDERERS)
    assert spec.name == "demo"
    assert spec.output == str(tmp_path / "out")
    assert spec.frames == (0, 1, 2, 3)
    assert spec.terrain.kind == "fbm" and spec.terrain.source.size == 65
    assert spec.view.kind == "mono" and spec.view.rig.width == 64
    assert spec.render.engine == "builtin" and spec.render.extension == "png"
    assert spec.camera.keyframes[1].position == (900.0, 900.0, 800.0)


def test_every_problem_at_once_with_lines(tmp_path):
    bad = GOOD.replace("heading: 45", "heading: north").replace("frames: 0-3", "frames: 5-1") \
              .replace("mono: {width: 64", "mono: {widht: 64").replace("format: png", "format: jpg")
    got = problems(bad, tmp_path)
    f = str(tmp_path / "job.yaml")
    assert f"frames: expected a frame range such as '0-47', '0-100x4' or '1,5,9-12': '5-1' ends before it starts ({f}:3)" in got
    assert f"camera.keyframes[0].heading: expected a number, got 'north' ({f}:8)" in got
    assert f"view.mono.widht: unknown key; did you mean 'width'? ({f}:11)" in got
    assert f"render.format: unknown image format 'jpg' (known: exr, png, tiff); did you mean 'png'? ({f}:14)" in got
    assert len(got) == 4


def test_misspelt_section_and_missing_section(tmp_path):
    bad = GOOD.replace("camera:", "camara:")
    got = problems(bad, tmp_path)
    f = str(tmp_path / "job.yaml")
    assert f"camara: unknown section; did you mean 'camera'? ({f}:6)" in got
    assert "camera: missing required section" in got[1] or any(g.startswith("camera: missing required section") for g in got)


def test_unknown_terrain_source_lists_known(tmp_path):
    got = problems(GOOD.replace("fbm:", "fmb:"), tmp_path)
    assert any(g.startswith("terrain.fmb: unknown terrain source 'fmb' (known: fbm, ") and "did you mean 'fbm'?" in g for g in got)


def test_position_needs_three_numbers(tmp_path):
    got = problems(GOOD.replace("[100, 100, 900]", "[100, 100]"), tmp_path)
    assert got[0].startswith("camera.keyframes[0].position: expected a list of 3 numbers, got 2 items")


def test_unknown_renderer(tmp_path):
    got = problems(GOOD.replace("engine: builtin", "engine: bultin"), tmp_path)
    assert got[0].startswith("render.engine: unknown renderer 'bultin' (known: builtin, terragen); did you mean 'builtin'?")


def test_yaml_syntax_error_has_line(tmp_path):
    got = problems("name: x\nframes: [1, 2\n", tmp_path)
    assert "not valid YAML" in got[0] and "job.yaml:" in got[0]


def test_object_tags_are_refused(tmp_path):
    got = problems("name: !!python/object/apply:os.system ['echo hi']\n", tmp_path)
    assert "not valid YAML" in got[0]


def test_bad_name_cannot_escape_output(tmp_path):
    got = problems(GOOD.replace("name: demo", "name: ../../etc"), tmp_path)
    assert got[0].startswith("name: expected letters, digits")


def test_missing_tgs_file(tmp_path):
    text = GOOD.replace("  keyframes:\n", "  tgs: nowhere.tgs\n  old:\n")
    text = "\n".join(l for l in text.splitlines() if "frame:" not in l and "old:" not in l) + "\n"
    got = problems(text, tmp_path)
    assert any(g.startswith("camera.tgs: no such file: ") for g in got)


def test_duplicate_key(tmp_path):
    got = problems(GOOD + "frames: 1-2\n", tmp_path)
    assert got[0].startswith("frames: this key appears twice")


def test_frames_as_a_yaml_list(tmp_path):
    spec = parse_spec(GOOD.replace("frames: 0-3", "frames: [0, 2, 3]"), str(tmp_path / "job.yaml"), RENDERERS)
    assert spec.frames == (0, 2, 3)


@pytest.mark.parametrize("bad,message", [
    ("frames: -2-3", "frames: expected frame numbers of 0 or more, got -2"),
    ("frames: {a: 1}", "frames: expected a frame range such as '0-47', '0-100x4' or '1,5,9-12', got {'a': 1}"),
])
def test_bad_frames(tmp_path, bad, message):
    assert problems(GOOD.replace("frames: 0-3", bad), tmp_path)[0].startswith(message)


def test_pitch_and_finite_numbers(tmp_path):
    got = problems(GOOD.replace("pitch: -20}", "pitch: -120}", 1).replace("heading: 50", "heading: .nan"), tmp_path)
    assert any(g.startswith("camera.keyframes[0].pitch: expected a pitch between -90 and 90 degrees, got -120") for g in got)
    assert any(g.startswith("camera.keyframes[1].heading: expected a finite number, got nan") for g in got)


def test_output_that_is_a_file(tmp_path):
    (tmp_path / "out").write_text("not a directory")
    got = problems(GOOD, tmp_path)
    assert got[0].startswith(f"output: expected a directory, but {tmp_path / 'out'} is a file")


MANY = """\
name: demo
output: out
frames: 5-1
terrain:
  fbm: {seed: 1, size: -3, cell: 30, height: 500}
  erode:
    - thermal: {iterations: -1}
camera:
  keyframes:
    - {frame: 0, position: [100, 100], heading: north, pitch: -20}
    - {frame: 3, position: [900, 900, 800], heading: 50, pitch: -200}
  tweens: -1
view:
  fisheye: {size: 0, aperture: 400, widht: 3}
render:
  engine: builtin
  format: jpg
  samples: 0
  sun_elevaton: 30
execution: {retries: -1, bogus: 1}
"""


def test_every_problem_in_every_section_in_one_go(tmp_path):
    # Each section is checked on its own: a bad key beside a bad value, a bad format beside bad
    # engine settings, a bad source beside a bad eroder all report both (they came in 3 rounds).
    got = problems(MANY, tmp_path)
    f = str(tmp_path / "job.yaml")
    expected = [
        ("frames", 3), ("terrain.fbm.size", 5), ("terrain.erode[0].thermal.iterations", 7),
        ("camera.keyframes[0].position", 10), ("camera.keyframes[0].heading", 10), ("camera.keyframes[1].pitch", 11),
        ("camera.tweens", 12), ("view.fisheye.size", 14), ("view.fisheye.aperture", 14), ("view.fisheye.widht", 14),
        ("render.format", 17), ("render.samples", 18), ("render.sun_elevaton", 19),
        ("execution.retries", 20), ("execution.bogus", 20),
    ]
    assert sorted((g.split(":")[0], int(g.rsplit(":", 1)[1].rstrip(")"))) for g in got) == sorted(expected)
    assert all(g.endswith(")") and f in g for g in got)
    assert [int(g.rsplit(":", 1)[1].rstrip(")")) for g in got] == sorted(int(g.rsplit(":", 1)[1].rstrip(")")) for g in got)


def test_cross_field_checks_run_beside_a_bad_field(tmp_path):
    # The keyframe's own check (pitch) runs although its position is bad; the rig's although a key is unknown.
    bad = GOOD.replace("[100, 100, 900], heading: 45, pitch: -20", "[100, 100], heading: 45, pitch: -120") \
              .replace("mono: {width: 64", "mono: {widht: 1, width: 0")
    got = [g.split(" (")[0] for g in problems(bad, tmp_path)]
    assert "camera.keyframes[0].pitch: expected a pitch between -90 and 90 degrees, got -120.0" in got
    assert "view.mono.width: must be a positive integer, got 0" in got
    assert len(got) == 4


def test_unknown_engine_and_format_together(tmp_path):
    got = problems(GOOD.replace("engine: builtin", "engine: bultin").replace("format: png", "format: jpg"), tmp_path)
    assert [g.split(":")[0] for g in got] == ["render.engine", "render.format"]


def test_a_bad_name_is_not_also_a_missing_output(tmp_path):
    got = problems(GOOD.replace("name: demo", "name: ../x").replace("output: out\n", ""), tmp_path)
    assert len(got) == 1 and got[0].startswith("name: expected letters, digits")


@pytest.mark.parametrize("old,new,message", [
    ("engine: builtin", "engine: bultin", "render.engine: unknown renderer 'bultin' (known: builtin, terragen); did you mean 'builtin'?"),
    ("format: png", "format: jpg", "render.format: unknown image format 'jpg' (known: exr, png, tiff); did you mean 'png'?"),
    ("fbm:", "fmb:", "terrain.fmb: unknown terrain source 'fmb' (known: fbm, "),
    ("mono:", "mnoo:", "view.mnoo: unknown view 'mnoo' (known: mono, stereo, cube, fisheye, equirect"),
    ("  fbm: {seed: 1, size: 65, cell: 30, height: 500}", "  fbm: {seed: 1, size: 65, cell: 30, height: 500}\n  erode: {thermall: {}}",
     "terrain.erode.thermall: unknown erosion model 'thermall' (known: thermal, "),
])
def test_unknown_names_in_every_registry_read_alike(tmp_path, old, new, message):
    # One form for every registry: the close match, then every option.
    got = problems(GOOD.replace(old, new), tmp_path)
    assert any(g.startswith(message) and "did you mean '" in g for g in got), got
