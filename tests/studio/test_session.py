"""The studio's library: strokes replay to the same bits through `farm terrain sketch` and the job spec,
undo is exact, the exports read back, save names stay in their folder."""
from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from studio import exports
from studio.errors import SaveNameError, StudioInputError
from studio.session import Session, parse_keys, parse_stroke
from terrain.formats import read_heightfield
from terrain.sketch import Stroke, load_strokes

VIEW = (320, 180)
RIDGE = Stroke("mountain", ((100.0, 110.0), (140.0, 70.0), (160.0, 45.0), (190.0, 75.0), (230.0, 110.0)))
VALLEY = Stroke("valley", ((60.0, 120.0), (160.0, 165.0), (260.0, 120.0)))
RIVER = Stroke("river", ((40.0, 170.0), (160.0, 150.0), (300.0, 172.0)))


def _farm(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run([sys.executable, "-m", "farm.cli", *args], cwd=cwd, capture_output=True, text=True,
                          env=env, timeout=300)


def _replay(session: Session, folder: Path, name: str) -> np.ndarray:
    """Run the replay commands the studio prints, as a user would, and read the terrain they write."""
    import shlex

    for command in exports.replay_commands(session, str(folder), name, out=f"{name}-replayed.exr"):
        words = shlex.split(command)
        assert words[0] == "farm"
        out = _farm(words[1:], folder)
        assert out.returncode == 0, out.stderr
    return read_heightfield(str(folder / f"{name}-replayed.exr")).heights


@pytest.fixture(scope="module")
def sketched():
    s = Session.fbm(3, size=129, cell=20.0, height=60.0, view=VIEW)
    s.draw(RIDGE)
    s.draw(VALLEY)
    s.draw(RIVER)
    return s


def test_the_saved_strokes_replay_bit_for_bit_with_farm_terrain_sketch(sketched, tmp_path):
    written = exports.save(sketched, str(tmp_path), "strokes", "valley")
    assert {Path(p).name for p in written} >= {"valley-strokes.yaml", "valley-strokes.svg", "valley-cam.yaml"}
    np.testing.assert_array_equal(_replay(sketched, tmp_path, "valley"), sketched.heightfield().heights)
    # the SVG holds the very same strokes (and so the same terrain)
    yaml_set, svg_set = load_strokes(tmp_path / "valley-strokes.yaml"), load_strokes(tmp_path / "valley-strokes.svg")
    assert svg_set.for_image(*VIEW) == yaml_set.for_image(*VIEW) == (RIDGE, VALLEY, RIVER)


def test_the_svg_replays_too_with_noise_on(tmp_path):
    s = Session.flat(size=97, cell=25.0, altitude=12.0, view=VIEW)
    s.draw(RIDGE)
    s.set_noise(True, noise_strength=6.0, terrain_strength=0.8, seed=5)
    exports.save(s, str(tmp_path), "strokes", "n")
    [command] = exports.replay_commands(s, str(tmp_path), "n", out="n.exr")
    assert "--noise 6.0" in command and "--altitude 12.0" in command
    out = _farm(command.split()[1:], tmp_path)
    assert out.returncode == 0, out.stderr
    np.testing.assert_array_equal(read_heightfield(str(tmp_path / "n.exr")).heights, s.heightfield().heights)
    out = _farm(command.replace("n-strokes.yaml", "n-strokes.svg").replace("n.exr", "m.exr").split()[1:], tmp_path)
    assert out.returncode == 0, out.stderr
    np.testing.assert_array_equal(read_heightfield(str(tmp_path / "m.exr")).heights, s.heightfield().heights)


def test_the_exported_spec_rebuilds_the_terrain_and_loads(sketched, tmp_path):
    import farm

    sketched.set_plan([{"frame": 0, "position": [300.0, 200.0, 150.0], "heading": 20.0},
                       {"frame": 12, "position": [1500.0, 1800.0, 160.0], "heading": 40.0, "fov": 50.0}])
    exports.save(sketched, str(tmp_path), "spec", "job", view={"rig": "fisheye", "tilt": 30.0})
    spec = farm.load_spec(tmp_path / "job.yaml")
    np.testing.assert_array_equal(spec.terrain.source.build().heights, sketched.heightfield().heights)
    assert spec.frames == tuple(range(13))
    assert [k.frame for k in spec.camera.keyframes] == [0, 12]
    assert spec.camera.keyframes[1].position == (1500.0, 1800.0, 160.0) and spec.camera.fovs() == (60.0, 50.0)
    assert spec.view.kind == "fisheye" and spec.view.rig.tilt == 30.0


def test_a_sketch_from_two_views_replays_step_by_step(tmp_path):
    import farm

    s = Session.fbm(4, size=97, cell=25.0, height=40.0, view=VIEW)
    s.draw(RIDGE)
    s.move("orbit", 25.0, -2.0)
    s.draw(VALLEY)
    assert len(s.steps) == 2
    exports.save(s, str(tmp_path), "spec", "two")
    np.testing.assert_array_equal(_replay(s, tmp_path, "two"), s.heightfield().heights)
    np.testing.assert_array_equal(farm.load_spec(tmp_path / "two.yaml").terrain.source.build().heights,
                                  s.heightfield().heights)
    # undoing the second view's only stroke drops that view; redo brings it back, to the bit
    after = s.heightfield().heights.copy()
    assert s.undo() and len(s.steps) == 1
    assert s.redo() and len(s.steps) == 2
    np.testing.assert_array_equal(s.heightfield().heights, after)


def test_undo_redo_and_clear_restore_heights_bit_for_bit():
    s = Session.fbm(5, size=97, cell=25.0, height=40.0, view=VIEW)
    h0 = s.heightfield().heights.copy()
    s.draw(RIDGE)
    h1 = s.heightfield().heights.copy()
    s.draw(VALLEY)
    h2 = s.heightfield().heights.copy()
    assert not np.array_equal(h1, h0) and not np.array_equal(h2, h1)
    assert s.undo()
    np.testing.assert_array_equal(s.heightfield().heights, h1)
    assert s.undo()
    np.testing.assert_array_equal(s.heightfield().heights, h0)
    assert not s.undo()
    assert s.redo() and s.redo() and not s.redo()
    np.testing.assert_array_equal(s.heightfield().heights, h2)
    s.clear()
    np.testing.assert_array_equal(s.heightfield().heights, h0)
    assert s.undo()  # the clear itself is undone
    np.testing.assert_array_equal(s.heightfield().heights, h2)


def test_a_stroke_that_misses_the_terrain_changes_nothing():
    from terrain.sketch import SketchError

    s = Session.flat(size=65, cell=10.0, view=VIEW)
    with pytest.raises(SketchError, match="does not lie on the terrain"):
        s.draw(Stroke("mountain", ((10.0, 5.0), (40.0, 2.0), (70.0, 5.0))))  # starts in the sky
    assert s.strokes() == [] and not s.undo()


def test_the_tgs_export_reads_back_with_the_same_keys(tmp_path):
    import tgs

    s = Session.flat(size=65, cell=30.0, view=VIEW)
    s.set_plan([{"frame": 0, "position": [100.0, 200.0, 300.0], "heading": 10.0, "pitch": -5.0},
                {"frame": 30, "position": [900.0, 1200.0, 250.0], "heading": 80.0, "bank": -7.5, "fov": 45.0},
                {"frame": 48, "position": [1800.0, 1500.0, 400.0], "heading": 120.0, "pitch": -20.0}])
    [path] = exports.save(s, str(tmp_path), "tgs", "flight")
    text = Path(path).read_bytes().decode()
    assert "\r\n" in text and "InitAnim" in text and text.count("FRend") == 3
    read = tgs.load_camera_path(path, spacing=30.0)  # the farm's reader: positions and angles
    for a, b in zip(read, s.plan.keys):
        assert a.position == pytest.approx(b.position, abs=1e-9)
        assert (a.heading, a.pitch, a.bank) == pytest.approx((b.heading, b.pitch, b.bank), abs=1e-9)
        assert a.fov == pytest.approx(b.fov, abs=1e-9)
    back = exports.import_tgs(text, "flight.tgs", 30.0)  # the studio's import keeps each key's frame
    assert [k.frame for k in back] == [0, 30, 48]
    np.testing.assert_allclose([k.position for k in back], [k.position for k in s.plan.keys], atol=1e-9)


def test_a_spec_camera_section_imports(tmp_path):
    text = ("camera:\n  interpolation: linear\n  constant_speed: true\n  keyframes:\n"
            "    - {frame: 2, position: [1, 2, 3], zoom: 1}\n    - {frame: 9, position: [4, 5, 6], heading: 90}\n")
    keys, interp, const = exports.import_spec(text, "x.yaml", str(tmp_path), 30.0)
    assert interp == "linear" and const is True
    assert [(k.frame, k.position, round(k.fov, 6)) for k in keys] == [(2, (1.0, 2.0, 3.0), 90.0),
                                                                      (9, (4.0, 5.0, 6.0), 60.0)]
    with pytest.raises(StudioInputError, match="camera.keyframes"):
        exports.import_spec("camera:\n  keyframes: 3\n", "bad.yaml", str(tmp_path), 30.0)


def test_the_flight_path_is_the_farms_interpolation():
    import tgs

    s = Session.flat(size=65, cell=30.0, view=VIEW)
    keys = [{"frame": 0, "position": [0.0, 0.0, 100.0]}, {"frame": 5, "position": [100.0, 0.0, 100.0]},
            {"frame": 20, "position": [100.0, 900.0, 100.0]}]
    for const in (False, True):
        s.set_plan(keys, "spline", const)
        want = tgs.interpolate_path(list(parse_keys(keys)), range(21), method="spline", constant_speed=const)
        assert s.state()["path"]["xy"] == [[round(k.position[0], 3), round(k.position[1], 3)] for k in want]
    steps = np.hypot(*np.diff(np.array(s.state()["path"]["xy"]), axis=0).T)
    assert np.ptp(steps[3:]) < 0.5  # constant speed: equal steps (chords only shorten at the turn)
    s.set_plan(keys, "spline", False)
    free = np.hypot(*np.diff(np.array(s.state()["path"]["xy"]), axis=0).T)
    assert np.ptp(free[3:]) > 20  # keyed speed: 20 m a frame to the first key, 60 after it


def test_previews_in_every_rig():
    s = Session.fbm(1, size=65, cell=30.0, height=300.0, view=VIEW)
    s.set_plan([{"frame": 0, "position": [900.0, -200.0, 500.0], "pitch": -10.0}])
    mono = s.preview(0, "mono", width=64, height=36)
    stereo = s.preview(0, "stereo", width=64, height=36)
    dome = s.preview(0, "fisheye", size=64, tilt=60.0)
    assert mono.shape == (36, 64, 3) and stereo.shape == (36, 128, 3) and dome.shape == (64, 64, 3)
    assert dome[0, 0].max() == 0 and dome[32, 32].max() > 0  # black outside the dome's circle
    assert not np.array_equal(stereo[:, :64], stereo[:, 64:])  # two eyes, two pictures
    with pytest.raises(StudioInputError, match="rig"):
        s.preview(0, "cube")


@pytest.mark.parametrize("name", ["../x", "a/b", "..", ".hidden", "x.yaml", "", "a" * 81, "ok\n", "/abs"])
def test_save_names_cannot_leave_the_folder(tmp_path, name):
    with pytest.raises(SaveNameError):
        exports.safe_path(str(tmp_path), name, ".yaml")


def test_a_link_in_the_folder_is_not_followed(tmp_path):
    outside = tmp_path / "outside.yaml"
    (tmp_path / "in").mkdir()
    os.symlink(outside, tmp_path / "in" / "x.yaml")
    with pytest.raises(SaveNameError, match="outside the folder"):
        exports.safe_path(str(tmp_path / "in"), "x", ".yaml")


def test_bad_requests_name_their_field_and_errors_pickle():
    with pytest.raises(StudioInputError, match=r"stroke.points\[1\]"):
        parse_stroke({"mode": "mountain", "points": [[0, 0], [1, "a"]]})
    with pytest.raises(StudioInputError, match="stroke.mode"):
        parse_stroke({"mode": "volcano", "points": [[0, 0], [1, 1]]})
    with pytest.raises(StudioInputError, match=r"keys\[1\].frame: keyframes 0 and 1 share frame 3"):
        parse_keys([{"frame": 3, "position": [0, 0, 0]}, {"frame": 3, "position": [1, 0, 0]}])
    with pytest.raises(StudioInputError, match=r"keys\[0\].fov"):
        parse_keys([{"frame": 0, "position": [0, 0, 0], "fov": 200}])
    err = SaveNameError("../x", "nope")
    back = pickle.loads(pickle.dumps(err))
    assert str(back) == str(err) and back.retryable is False


def test_stroke_points_are_kept_to_a_hundredth_of_a_pixel():
    s = parse_stroke({"mode": "river", "points": [[1.23456, 2.0], [3.0, 4.56789]], "width": 40})
    assert s.points == ((1.23, 2.0), (3.0, 4.57)) and s.width == 40.0


def test_a_sketch_spec_reopens_with_its_strokes_and_flight(tmp_path):
    """`farm studio SPEC`: the spec's sketch (base, camera, strokes, noise) and camera keys come back."""
    from studio.start import open_session

    s = Session.fbm(3, size=97, cell=20.0, height=60.0, view=VIEW)
    s.draw(RIDGE)
    s.draw(RIVER)
    s.set_noise(True, 4.0, 0.9, 2)
    s.set_plan([{"frame": 0, "position": [100.0, 100.0, 200.0]}, {"frame": 9, "position": [900.0, 800.0, 210.0]}],
               "linear", True)
    exports.save(s, str(tmp_path), "spec", "job")
    again = open_session(str(tmp_path / "job.yaml"))
    assert [st for _, st in again.strokes()] == [RIDGE, RIVER] and again.noise_on and again.noise.seed == 2
    np.testing.assert_array_equal(again.heightfield().heights, s.heightfield().heights)
    assert again.plan.interpolation == "linear" and again.plan.constant_speed
    assert [k.position for k in again.plan.keys] == [k.position for k in s.plan.keys]
    assert again.undo()  # the reopened strokes are the page's own, undoable
    assert [st for _, st in again.strokes()] == [RIDGE]
    # what it was opened from is never saved over (and nothing is written when refused)
    before = sorted(os.listdir(tmp_path))
    for what in ("spec", "strokes"):
        with pytest.raises(StudioInputError, match="which this session was opened from"):
            exports.save(again, str(tmp_path), what, "job")
    assert sorted(os.listdir(tmp_path)) == before
    exports.save(again, str(tmp_path), "spec", "job2")


def test_a_terrain_file_and_a_plain_spec_are_bases(tmp_path):
    from studio.start import open_session
    from terrain.formats import write_heightfield

    hf = Session.fbm(8, size=65, cell=15.0, height=90.0).base_hf
    write_heightfield(str(tmp_path / "t.exr"), hf)
    s = open_session(str(tmp_path / "t.exr"))
    assert s.base.kind == "file" and s.name == "t"
    np.testing.assert_array_equal(s.heightfield().heights, hf.heights)
    (tmp_path / "plain.yaml").write_text(
        "name: plain\nframes: 0-4\nterrain: {fbm: {seed: 2, size: 65, cell: 30, height: 300, octaves: 5}}\n"
        "camera: {keyframes: [{frame: 0, position: [100, 100, 500]}, {frame: 4, position: [900, 900, 500]}]}\n"
        "view: {mono: {width: 32, height: 18}}\n")
    p = open_session(str(tmp_path / "plain.yaml"))
    assert p.base.kind == "built" and [k.frame for k in p.plan.keys] == [0, 4]
    import farm

    np.testing.assert_array_equal(p.base_hf.heights, farm.load_spec(tmp_path / "plain.yaml").terrain.source.build().heights)
    exports.save(p, str(tmp_path), "spec", "again")  # the built base is written beside the spec
    np.testing.assert_array_equal(farm.load_spec(tmp_path / "again.yaml").terrain.source.build().heights,
                                  p.heightfield().heights)


def test_removing_one_stroke_replays_the_others_and_undoes(tmp_path):
    import farm
    from terrain.sketch import Sketch

    s = Session.fbm(5, size=97, cell=25.0, height=40.0, view=VIEW)
    for st in (RIDGE, VALLEY, RIVER):
        s.draw(st)
    h3 = s.heightfield().heights.copy()
    s.remove(1)
    assert [st for _, st in s.strokes()] == [RIDGE, RIVER]
    want = Sketch.replay(s.base_hf, s.camera.camera(), [RIDGE, RIVER]).heightfield().heights
    np.testing.assert_array_equal(s.heightfield().heights, want)
    exports.save(s, str(tmp_path), "spec", "r")  # what is saved rebuilds what is shown
    np.testing.assert_array_equal(farm.load_spec(tmp_path / "r.yaml").terrain.source.build().heights, want)
    assert s.undo()
    np.testing.assert_array_equal(s.heightfield().heights, h3)
    assert s.redo() and [st for _, st in s.strokes()] == [RIDGE, RIVER]
    with pytest.raises(StudioInputError, match="index: expected a stroke number 0..1"):
        s.remove(2)


def test_a_removal_that_would_strand_a_later_stroke_is_refused():
    s = Session.flat(size=129, cell=10.0, view=VIEW)
    s.draw(RIDGE)
    s.draw(Stroke("smooth", ((150.0, 60.0), (170.0, 60.0))))  # brushed on the new mountain, above the horizon
    before = s.heightfield().heights.copy()
    with pytest.raises(StudioInputError, match="without stroke 0, stroke 1 no longer works"):
        s.remove(0)
    np.testing.assert_array_equal(s.heightfield().heights, before)
    assert len(s.strokes()) == 2


@pytest.mark.parametrize("module", ["studio.errors", "studio.png", "studio.views", "studio.session",
                                    "studio.exports", "studio.server"])
def test_docstring_examples(module):
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
