"""Bad numbers and absurd sizes are script or usage errors (file:line, the limit named, exit 2), found
before anything is allocated or written."""
from __future__ import annotations

import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tgs import InterpOptions, TgsError, TgsParseError, load_camera_path, parse_script, plan_interp, tween_frames
from tgs.cli import main
from tgs.keyframes import CameraKey, keys_from_states
from tgs.limits import MAX_FRAME_NUMBER, MAX_FRAMES, MAX_IMAGES
from tgs.state import FrameState

REPO = Path(__file__).resolve().parents[2]
TWO = 'InitAnim "f", 1\nCamPos 0 0 5\nFRend\nCamPos 4 0 5\nFRend\n'


def run(args, capsys):
    try:
        code = main([str(a) for a in args])
    except SystemExit as e:
        code = e.code
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("line, message", [
    ("CamPos 1e308 0 0", "CamPos argument 1: 1e308 is out of range"),
    ("CamPos 0 -1e10 0", "CamPos argument 2: -1e10 is out of range"),
    ("CamH 1e400", "CamH argument 1: expected a finite number, got '1e400'"),
    ("Zoom inf", "Zoom argument 1: expected a number, got 'inf'"),
    ("CamP nan", "CamP argument 1: expected a number, got 'nan'"),
    ("CloudVel 1e12, 0", "CloudVel argument 1: 1e12 is out of range"),
    ('InitAnim "f", 100000000000000000', "frame number 100000000000000000 is out of range"),
    ('InitAnim "f", 1e17', "frame number 1e17 is out of range"),
    ('InitAnim "f", -3', "frame number -3 is out of range"),
])
def test_absurd_numbers_are_parse_errors_with_file_and_line(line, message):
    with pytest.raises(TgsParseError) as e:
        parse_script(f"; first\n{line}\nFRend\n", "bad.tgs")
    assert e.value.line == 2 and e.value.file == "bad.tgs"
    assert str(e.value).startswith("bad.tgs:2: ") and message in str(e.value)


@pytest.mark.parametrize("line, message", [
    ("CamPos 1e308 0 0", "bad.tgs:2: CamPos argument 1: 1e308 is out of range: numbers in a script are limited to ±1e+09"),
    ('InitAnim "f", 99999999999999999', "bad.tgs:1: InitAnim argument 2: frame number 99999999999999999 is out of range: frame numbers go "
                                        "from 0 to 9999999"),
])
def test_cli_bad_numbers_exit_2_without_traceback_and_write_nothing(tmp_path, capsys, line, message):
    text = TWO.replace("CamPos 0 0 5", line, 1) if "CamPos" in line else TWO.replace('InitAnim "f", 1', line)
    p = tmp_path / "bad.tgs"
    p.write_text(text)
    code, _, se = run([p, "-o", tmp_path / "out"], capsys)
    assert code == 2 and se.strip() == str(tmp_path / message), se
    assert not (tmp_path / "out").exists()


def test_start_frame_near_the_limit_is_refused_when_the_frames_run_past_it(tmp_path, capsys):
    p = tmp_path / "late.tgs"
    p.write_text(TWO.replace('"f", 1', f'"f", {MAX_FRAME_NUMBER - 1}'))
    code, _, se = run([p, "-n", 5, "-o", tmp_path / "out"], capsys)
    assert code == 2 and f"end at frame {MAX_FRAME_NUMBER + 5}" in se and str(MAX_FRAME_NUMBER) in se
    code, _, se = run([p, "-n", 0, "-o", tmp_path / "out"], capsys)
    assert code == 0, se


def test_huge_tween_counts_are_refused_at_once_in_little_memory(tmp_path):
    p = tmp_path / "fly.tgs"
    p.write_text(TWO)
    # The peak is read from /proc (VmHWM, in kB), not ru_maxrss: Linux carries ru_maxrss across exec, so a
    # child of a large pytest process would report the parent's size.
    code = ("import sys, time; from tgs.cli import main; t = time.monotonic()\n"
            "try:\n    main(sys.argv[1:])\nexcept SystemExit as e:\n    code = e.code\n"
            "hwm = next(int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmHWM'))\n"
            "print(code, time.monotonic() - t, hwm)")
    r = subprocess.run([sys.executable, "-c", code, str(p), "-n", "1000000000", "-o", str(tmp_path / "o")],
                       cwd=REPO, capture_output=True, text=True, timeout=60)
    status, seconds, rss_kb = r.stdout.split()
    assert status == "2" and float(seconds) < 10.0 and int(rss_kb) < 400_000, r.stdout  # the old code took 8 GB
    assert f"-n: expected a whole number of tweens from 0 to {MAX_FRAMES - 1}, got 1000000000" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "o").exists()


def test_image_count_is_bounded_before_planning(tmp_path, capsys):
    p = tmp_path / "fly.tgs"
    p.write_text(TWO)
    n = MAX_IMAGES // 6  # 2 keyframes, n tweens: n + 2 frames, 6 faces each
    t = time.monotonic()
    code, _, se = run([p, "-n", n, "-c", 6, "-o", tmp_path / "o"], capsys)
    assert code == 2 and f"limited to {MAX_IMAGES} images" in se and f"{(n + 2) * 6} images" in se
    assert time.monotonic() - t < 5.0 and not (tmp_path / "o").exists()  # bounded before planning, not a timing test


@pytest.mark.parametrize("args, message", [
    (["-s", "inf"], "-s: expected an eye separation: a positive distance"),
    (["-s", "nan"], "-s: expected an eye separation: a positive distance"),
    (["-s", "1e300"], "-s: expected an eye separation: a positive distance up to 1e+09"),
    (["-z", "inf"], "-z: expected a height offset"),
    (["-z=-1e300"], "-z: expected a height offset"),
    (["-p", "nan"], "-p: expected a pitch offset"),
    (["-p", "1e9"], "-p: expected a pitch offset"),
    (["--spacing", "inf"], "--spacing"),
    (["--spacing", "nan"], "--spacing"),
    (["-s", "1", "--width", "100", "--zero-parallax", "inf"], "--zero-parallax: expected a positive distance"),
    (["-s", "1", "--width", "1000000000", "--zero-parallax", "5"], "--width: expected a number of pixels from 1 to"),
    (["-s", "1", "--width", "100", "--zero-parallax", "1e-320"], "over the 65536-pixel limit"),  # was OverflowError
    (["-s", "1", "--width", "60000", "--zero-parallax", "0.01"], "would render each eye"),
    (["-n", "-1"], "-n: expected a whole number of tweens"),
    (["--image-prefix", "a\tb"], "--image-prefix"),
])
def test_absurd_options_are_usage_errors(tmp_path, capsys, args, message):
    p = tmp_path / "fly.tgs"
    p.write_text(TWO)
    code, _, se = run([p, *args, "-o", tmp_path / "o"], capsys)
    assert code == 2 and message in se and "Traceback" not in se, se
    assert not (tmp_path / "o").exists()


def test_options_validate_types_without_bare_errors():
    for bad in (dict(tweens=float("nan")), dict(tweens=2.5), dict(tweens=True), dict(width=1.5),
                dict(spacing="30"), dict(height=None), dict(pitch_offset=float("inf"))):
        with pytest.raises(TgsError):
            InterpOptions(**bad).validate()


def test_zoom_out_of_range_is_a_script_error():
    s = parse_script("CamPos 0 0 0\nZoom 0.0000000001\nFRend\nCamPos 1 0 0\nFRend\n", "z.tgs")
    with pytest.raises(TgsError) as e:
        plan_interp(s, InterpOptions(tweens=1))
    assert e.value.line == 3 and "zoom 1e-10 at this FRend is out of range" in str(e.value)


def test_keyframe_span_is_bounded_for_every_caller(tmp_path):
    # jobs take camera paths through load_camera_path: tweens: 1000000000 must not become a huge path
    p = tmp_path / "fly.tgs"
    p.write_text(TWO)
    with pytest.raises(TgsError, match=f"frame numbers go up to {MAX_FRAME_NUMBER}"):
        load_camera_path(p, tweens=1_000_000_000)
    with pytest.raises(TgsError, match=f"limited to {MAX_FRAMES} frames"):
        load_camera_path(p, tweens=MAX_FRAMES)
    with pytest.raises(TgsError, match=f"limited to {MAX_FRAMES} frames"):
        tween_frames([CameraKey(0, (0.0, 0.0, 0.0)), CameraKey(5 * MAX_FRAMES, (0.0, 0.0, 0.0))])
    states = [FrameState(frame=1, position=(0.0, 0.0, 0.0))] * 3
    assert [k.frame for k in keys_from_states(states, 30.0, 4)] == [1, 6, 11]


def test_a_huge_script_file_is_refused_unread(tmp_path):
    from tgs import read_script
    from tgs.limits import MAX_SCRIPT_BYTES

    p = tmp_path / "big.tgs"
    with open(p, "wb") as fh:
        fh.truncate(MAX_SCRIPT_BYTES + 1)  # sparse: costs no disk
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(TgsError, match="larger than 64 MiB"):
        read_script(p)
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 200_000


def test_an_offset_that_pushes_the_camera_out_of_range_is_refused_before_writing(tmp_path, capsys):
    p = tmp_path / "edge.tgs"
    p.write_text("CamPos 0 0 999999999\nFRend\nCamPos 1 0 999999999\nFRend\n")
    code, _, se = run([p, "-n", 0, "-z", "1000", "-o", tmp_path / "o"], capsys)
    assert code == 2 and se.startswith("edge.interp.tgs: CamPos: 1000000999") and "out of range" in se, se
    assert not (tmp_path / "o").exists()


def test_errors_put_their_fields_first_and_pickle():
    import pickle

    from tgs.errors import TgsOptionError, TgsWriteError

    for err, text in [(TgsParseError("a.tgs", 3, "bad"), "a.tgs:3: bad"), (TgsWriteError("o.tgs", None, "no"), "o.tgs: no"),
                      (TgsError(None, None, "plain"), "plain"), (TgsOptionError("-n", "expected 0"), "-n: expected 0")]:
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err) and str(back) == str(err) == text
        assert (back.file, back.line, back.message) == (err.file, err.line, err.message)
        assert isinstance(back, TgsError) and back.retryable is False
    assert pickle.loads(pickle.dumps(TgsOptionError("-s", "x"))).option == "-s"


def test_one_script_of_views_cannot_number_its_images_past_the_limit(tmp_path, capsys):
    p = tmp_path / "late.tgs"
    p.write_text(TWO.replace('"f", 1', f'"f", {MAX_FRAME_NUMBER - 5}'))
    code, _, se = run([p, "-n", 0, "-c", 6, "-o", tmp_path / "o"], capsys)  # 2 frames × 6 faces = 12 images
    assert code == 2 and f"up to frame {MAX_FRAME_NUMBER + 6} is out of range" in se, se
    code, _, se = run([p, "-n", 0, "-c", 6, "-f", 6, "-o", tmp_path / "o"], capsys)  # one script per face: fine
    assert code == 0, se
