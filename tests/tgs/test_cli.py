"""tgs_interp end to end: output names, scripts, sidecar, error exit codes."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from projections.camera import camera_basis, fov_to_zoom
from tgs import read_script
from tgs.cli import main

SAMPLES = Path(__file__).resolve().parent / "data"  # copies of shared/samples/tgs
REPO = Path(__file__).resolve().parents[2]
FLIGHT = 'InitAnim "flight", 1\nCamPos 10 20 5\nCamH 90\nZoom 1\nFRend\nCamPos 30 20 5\nFRend\n'


@pytest.fixture
def flight(tmp_path):
    p = tmp_path / "flight.tgs"
    p.write_bytes(FLIGHT.replace("\n", "\r\n").encode())
    return p


def run(args, capsys):
    code = None
    try:
        code = main([str(a) for a in args])
    except SystemExit as e:
        code = e.code
    out = capsys.readouterr()
    return code, out.out, out.err


def sidecar(d, stem="flight"):
    return json.loads((d / f"{stem}.views.json").read_text())


def test_mode0_tweens(flight, tmp_path, capsys):
    out = tmp_path / "out"
    code, so, se = run([flight, "-n", 3, "-o", out, "--spacing", 10], capsys)
    assert code == 0, se
    assert sorted(p.name for p in out.iterdir()) == ["flight.interp.tgs", "flight.views.json"]
    raw = (out / "flight.interp.tgs").read_bytes()
    assert b"\r\n" in raw and b"\n" not in raw.replace(b"\r\n", b"")
    s = read_script(out / "flight.interp.tgs")
    states = s.states()
    assert len(states) == (2 - 1) * (3 + 1) + 1
    # InitAnim "flight", 1 is kept: Terragen writes flight0001 ... as the original script would
    assert [x.frame for x in states] == [1, 2, 3, 4, 5] and states[0].base == "flight"
    assert [x.position[0] for x in states] == pytest.approx([10, 15, 20, 25, 30])
    assert all(x.heading == 90.0 and x.zoom == 1.0 for x in states)
    side = sidecar(out)
    assert [im["image"] for im in side["images"]] == [f"flight{i:04d}" for i in range(1, 6)]
    cam = side["images"][1]["camera"]
    assert cam["position_tu"] == pytest.approx([15, 20, 5]) and cam["position_m"] == pytest.approx([150, 200, 50])
    assert cam["fov"] == pytest.approx(90.0) and side["images"][1]["view"] is None and side["images"][1]["crop"] is None


def test_mode1_stereo_per_frame_and_eye(flight, tmp_path, capsys):
    out = tmp_path / "o"
    code, _, se = run([flight, "-n", 1, "-s", 0.5, "-f", 1, "-o", out], capsys)
    assert code == 0, se
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted([f"flight.{f:04d}.{e}.tgs" for f in (1, 2, 3) for e in "LR"] + ["flight.views.json"])
    s = read_script(out / "flight.0002.R.tgs").states()
    assert len(s) == 1 and (s[0].frame, s[0].base) == (2, "flight.R.")
    # heading 90 (east): right is −y, so the right eye is at y − e/2
    assert s[0].position == pytest.approx((20.0, 19.75, 5.0))
    left = read_script(out / "flight.0002.L.tgs").states()[0]
    assert left.position == pytest.approx((20.0, 20.25, 5.0))


def test_mode2_stereo_widened(flight, tmp_path, capsys):
    code, so, se = run([flight, "-n", 0, "-s", 1, "-f", 2, "--width", 1000, "--zero-parallax", 50, "-o", tmp_path / "w"],
                       capsys)
    assert code == 0, se
    assert "1010 pixels wide" in so
    d = tmp_path / "w"
    assert sorted(p.name for p in d.iterdir()) == ["flight.L.tgs", "flight.R.tgs", "flight.views.json"]
    side = sidecar(d)
    crops = {im["view"]: im["crop"] for im in side["images"]}
    assert crops == {"L": [10, 0], "R": [0, 10]}
    assert all(im["render_width"] == 1010 and im["final_width"] == 1000 for im in side["images"])
    assert side["images"][0]["zero_parallax_tu"] == pytest.approx(50.0)
    st = read_script(d / "flight.L.tgs").states()
    assert st[0].zoom == pytest.approx(1 / 1.01)


def test_mode6_cube5_pitched(flight, tmp_path, capsys):
    out = tmp_path / "c"
    code, _, se = run([flight, "-n", 1, "-c", 5, "-p", 60, "-f", 6, "-o", out], capsys)
    assert code == 0, se
    # the rig itself is pitched, so its own up is the dome's axis: the down face is the one not needed
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [f"flight.{f}.tgs" for f in "frblt"] + ["flight.views.json"])
    rig_up = camera_basis(90.0, -60.0, 0.0)[1]
    top = read_script(out / "flight.t.tgs").states()
    assert [x.frame for x in top] == [1, 2, 3] and top[0].base == "flight.t."
    assert all(x.zoom == 1.0 for x in top)
    fwd = camera_basis(top[0].heading, top[0].pitch, top[0].bank)[2]
    assert np.allclose(fwd, rig_up) and top[0].pitch == pytest.approx(30.0)
    front = read_script(out / "flight.f.tgs").states()[0]
    assert (front.heading, front.pitch) == pytest.approx((90.0, -60.0))
    side = sidecar(out)
    assert [im["view"] for im in side["images"][:5]] == ["f", "r", "b", "l", "t"]
    assert side["images"][4]["image"] == "flight.t.0001"


def test_mode0_cube_numbers_images(flight, tmp_path, capsys):
    out = tmp_path / "out"
    code, _, se = run([flight, "-n", 0, "-c", 6, "-z", 2, "-o", out], capsys)
    assert code == 0, se
    s = read_script(out / "flight.interp.tgs")
    states = s.states()
    assert [x.frame for x in states] == list(range(1, 13))
    assert sum(1 for c in s.commands if c.name == "InitAnim") == 1
    assert all(x.position[2] == 7.0 for x in states)
    side = sidecar(out)
    assert [(im["frame"], im["view"], im["script_frame"]) for im in side["images"][5:7]] == [(1, "d", 6), (2, "f", 7)]


def test_skybox_sample_keeps_world_position(tmp_path, capsys):
    code, _, se = run([SAMPLES / "quadropolis_2339_skybox_render.tgs", "-n", 0, "-o", tmp_path], capsys)
    assert code == 0, se
    s = read_script(tmp_path / "quadropolis_2339_skybox_render.interp.tgs")
    assert not any(c.name == "CamPos" for c in s.commands)
    assert [(x.heading, x.pitch) for x in s.states()] == [(0, 0), (180, 0), (90, 0), (270, 0), (270, -90), (270, 90)]
    code, _, se = run([SAMPLES / "quadropolis_2339_skybox_render.tgs", "-n", 0, "-s", 1, "-o", tmp_path], capsys)
    assert code == 2 and "never sets the camera position" in se


def test_skybox_scripts_are_not_tweened_unless_forced(tmp_path, capsys):
    for name in ("castle-game_sunset_background_render_script.tgs", "quadropolis_2339_skybox_render.tgs"):
        code, _, se = run([SAMPLES / name, "-o", tmp_path / "x"], capsys)  # default -n 1
        assert code == 2 and "cube views of one camera position" in se and "--force-tween" in se, se
        assert se.startswith(f"{SAMPLES / name}: ") and "Traceback" not in se
        assert not (tmp_path / "x").exists()
    code, _, se = run([SAMPLES / "castle-game_sunset_background_render_script.tgs", "-n", 1, "--force-tween",
                       "-o", tmp_path], capsys)
    assert code == 0, se
    states = read_script(tmp_path / "castle-game_sunset_background_render_script.interp.tgs").states()
    assert len(states) == 11
    # keyframe headings 0 → 270 go the short way (through 315)
    assert states[1].heading == pytest.approx(315.0, abs=20) and states[2].heading == 270.0
    # a cube around each of the six views is allowed, with a warning
    code, _, se = run([SAMPLES / "castle-game_sunset_background_render_script.tgs", "-n", 0, "-c", 6,
                       "-o", tmp_path / "c"], capsys)
    assert code == 0 and "a whole cube around each" in se and "(warning)" in se


def test_a_flight_with_right_angle_turns_is_not_a_skybox(tmp_path, capsys):
    p = tmp_path / "pan.tgs"
    # a tripod pan in 90° steps (no up/down views): tweening it is a pan, not a skybox
    p.write_text("CamPos 1 2 3\nZoom 1\n" + "".join(f"CamH {h}\nFRend\n" for h in (0, 90, 180, 270, 0)))
    code, _, se = run([p, "-n", 4, "-o", tmp_path / "o"], capsys)
    assert code == 0 and "warning" not in se, se
    p.write_text("CamPos 1 2 3\nZoom 2\n" + "".join(f"CamH {h}\nCamP {q}\nFRend\n" for h, q in
                                                 ((0, 0), (90, 0), (180, 0), (270, 0), (0, 90), (0, -90))))
    code, _, se = run([p, "-n", 4, "-o", tmp_path / "o"], capsys)
    assert code == 0, se  # zoom 2 (53°) views are not cube faces


@pytest.mark.parametrize("args, message", [
    (["-n", 1, SAMPLES / "studylib_c4_skybox_fragment.tgs"], "no FRend"),
    (["-f", 2], "needs stereo pairs"),
    (["-f", 6, "-s", 1], "needs cube views"),
    (["-s", 1, "--width", 100], "go together"),
    (["-c", 6, "-s", 1], "cannot be combined"),
    (["-s", -1], "positive"),
])
def test_usage_errors(flight, tmp_path, capsys, args, message):
    argv = [a for a in args] + ([] if any(isinstance(a, Path) for a in args) else [flight])
    code, _, se = run(argv + ["-o", tmp_path / "x"], capsys)
    assert code == 2 and message in se and "Traceback" not in se
    assert not (tmp_path / "x").exists() or not any((tmp_path / "x").iterdir())


def test_single_keyframe(tmp_path, capsys):
    p = tmp_path / "one.tgs"
    p.write_text("CamPos 1 2 3\nFRend\n")
    code, _, se = run([p, "-o", tmp_path], capsys)
    assert code == 2 and "at least 2 keyframes" in se and se.startswith(f"{p}: ")
    code, _, se = run([p, "-n", 0, "-c", 6, "-f", 1, "-o", tmp_path], capsys)
    assert code == 0 and (tmp_path / "one.0001.t.tgs").exists()


def test_bad_line_and_unwritable_output(tmp_path, capsys):
    p = tmp_path / "bad.tgs"
    p.write_text("CamPos 1 2 3\nCamH north\nFRend\n")
    code, _, se = run([p, "-o", tmp_path], capsys)
    assert code == 2 and se.strip() == f"{p}:2: CamH argument 1: expected a number, got 'north'"
    good = tmp_path / "g.tgs"
    good.write_text("CamPos 1 2 3\nFoo 1\nFRend\nCamPos 2 2 3\nFRend\n")
    blocker = tmp_path / "file"
    blocker.write_text("")
    code, _, se = run([good, "-o", blocker], capsys)
    assert code == 2 and "output" in se and str(blocker) in se
    code, _, se = run([good, "-o", tmp_path / "ok"], capsys)
    assert code == 0 and f"{good}:2: unknown command 'Foo' kept verbatim" in se
    code, _, se = run([good, "-c", 4], capsys)
    assert code == 2 and "invalid choice" in se


def test_subprocess_error_has_no_traceback(tmp_path):
    p = tmp_path / "bad.tgs"
    p.write_text('InitAnim "x\nFRend\n')
    r = subprocess.run([sys.executable, "-m", "tgs.cli", str(p), "-o", str(tmp_path)], cwd=REPO,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip() == f"{p}:1: unterminated string: expected a closing double quote"
    r = subprocess.run([sys.executable, "-m", "tgs.cli", "--help"], cwd=REPO, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0 and "-z DZ" in r.stdout and "--zero-parallax" in r.stdout


def test_sidecar_matches_scripts(flight, tmp_path, capsys):
    code, _, se = run([flight, "-n", 2, "-c", 6, "-p", 20, "-f", 1, "-o", tmp_path], capsys)
    assert code == 0, se
    side = sidecar(tmp_path)
    assert len(side["images"]) == 4 * 6
    for im in side["images"]:
        st = read_script(tmp_path / im["script"]).states()
        assert len(st) == 1
        cam = im["camera"]
        assert st[0].frame == im["script_frame"] == im["frame"]
        assert (st[0].heading, st[0].pitch, st[0].bank) == pytest.approx((cam["heading"], cam["pitch"], cam["bank"]))
        assert st[0].zoom == pytest.approx(fov_to_zoom(cam["fov"])) and math.isclose(cam["fov"], 90.0)


def test_default_names_never_collide_with_the_input(flight, tmp_path, capsys):
    before = flight.read_bytes()
    for mode in (["-f", 0], ["-f", 1], ["-s", 1, "-f", 2], ["-c", 6, "-f", 6]):
        code, _, se = run([flight, "-n", 2, "-o", flight.parent, *mode], capsys)
        assert code == 0, se
        assert flight.read_bytes() == before
    assert (tmp_path / "flight.interp.tgs").exists() and (tmp_path / "flight.0001.tgs").exists()


def test_never_overwrites_the_input_script(flight, tmp_path, capsys):
    # an output name that is a link to the input is still the input
    out = tmp_path / "o"
    out.mkdir()
    (out / "flight.interp.tgs").symlink_to(flight)
    before = flight.read_bytes()
    code, _, se = run([flight, "-n", 2, "-o", out], capsys)
    assert code == 2 and "would overwrite the input script" in se
    assert flight.read_bytes() == before and sorted(p.name for p in out.iterdir()) == ["flight.interp.tgs"]
