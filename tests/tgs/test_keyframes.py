"""Keyframes: loading scripts as metres and interpolating, against hand-computed cases."""
from __future__ import annotations

import math
import pickle
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tgs import CameraKey, TgsError, interpolate_path, interpolate_subframes, load_camera_path, tween_frames
from tgs.errors import TgsParseError

SAMPLES = Path(__file__).resolve().parent / "data"  # copies of shared/samples/tgs


def write(tmp_path, text, name="s.tgs"):
    p = tmp_path / name
    p.write_bytes(text.replace("\n", "\r\n").encode())
    return p


def test_straight_flight_two_keys_spline_is_linear(tmp_path):
    # 1 tween per gap by hand: the midpoint of (10,20,5)→(30,20,5) terrain units is (20,20,5) = (600,600,150) m.
    p = write(tmp_path, 'InitAnim "fly", 1\nCamPos 10 20 5\nCamH 90\nZoom 1\nFRend\nCamPos 30 20 5\nFRend\n')
    keys = load_camera_path(p, spacing=30.0, tweens=1)
    assert [k.frame for k in keys] == [1, 3]
    assert keys[0].position == (300.0, 600.0, 150.0) and keys[1].position == (900.0, 600.0, 150.0)
    assert keys[0].fov == pytest.approx(90.0)
    frames = tween_frames(keys)
    assert frames == [1, 2, 3]
    for method in ("spline", "linear"):
        out = interpolate_path(keys, frames, method=method)
        assert out[0] == keys[0] and out[2] == keys[1]
        assert out[1].position == pytest.approx((600.0, 600.0, 150.0))
        assert out[1].heading == pytest.approx(90.0)
    # constant speed along a straight line at uniform keys changes nothing
    cs = interpolate_path(keys, frames, constant_speed=True)
    assert cs[1].position == pytest.approx((600.0, 600.0, 150.0), abs=1e-6)


def test_frame_count_K_keys_N_tweens(tmp_path):
    text = 'InitAnim "a", 10\n' + "".join(f"CamPos {i} 0 1\nFRend\n" for i in range(4))
    keys = load_camera_path(write(tmp_path, text), spacing=1.0, tweens=3)
    frames = tween_frames(keys)
    assert len(frames) == (4 - 1) * (3 + 1) + 1
    assert frames[0] == 10 and [k.frame for k in keys] == [10, 14, 18, 22]
    out = interpolate_path(keys, frames)
    for k in keys:
        assert out[frames.index(k.frame)] == k


def test_heading_wrap_shortest_arc():
    a = CameraKey(0, (0.0, 0.0, 0.0), heading=350.0, bank=170.0)
    b = CameraKey(4, (0.0, 0.0, 0.0), heading=10.0, bank=-170.0)
    out = interpolate_path([a, b], range(5), method="linear")
    hs = [k.heading for k in out]
    assert hs[0] == 350.0 and hs[4] == 10.0
    assert hs[1] == pytest.approx(355.0) and hs[2] == pytest.approx(0.0, abs=1e-9) and hs[3] == pytest.approx(5.0)
    assert abs(out[2].bank) == pytest.approx(180.0)
    spl = interpolate_path([a, b], range(5))
    assert all(h < 10.0 + 1e-9 or h > 350.0 - 1e-9 for h in (k.heading for k in spl))


def test_spline_is_c1_and_passes_keys():
    # keys 1000 frames apart so that one-frame differences approximate derivatives closely
    keys = [CameraKey(f, (x, y, 0.0)) for f, x, y in [(0, 0, 0), (1000, 100, 0), (2000, 100, 100), (3000, 0, 100)]]
    out = interpolate_path(keys, [0, 1000, 2000, 3000])
    assert out == keys
    p = np.array([k.position for k in interpolate_path(keys, [999, 1000, 1001])])
    v_left, v_right = p[1] - p[0], p[2] - p[1]
    # Catmull-Rom tangent at key 1000 is (p2000 - p0) / 2000 = (0.05, 0.05, 0) per frame
    assert (v_left + v_right) / 2 == pytest.approx([0.05, 0.05, 0.0], abs=1e-4)
    assert np.linalg.norm(v_left - v_right) < 1e-2 * np.linalg.norm(v_left)
    # linear has a corner there
    q = np.array([k.position for k in interpolate_path(keys, [999, 1000, 1001], method="linear")])
    assert np.linalg.norm((q[1] - q[0]) - (q[2] - q[1])) == pytest.approx(0.1 * math.sqrt(2))


def test_clamping_and_unsorted_keys():
    a, b = CameraKey(5, (0.0, 0.0, 0.0)), CameraKey(1, (4.0, 0.0, 0.0))
    out = interpolate_path([a, b], [0, 3, 9])
    assert out[0] == CameraKey(0, (4.0, 0.0, 0.0))
    assert out[2] == CameraKey(9, (0.0, 0.0, 0.0))
    assert out[1].position[0] == pytest.approx(2.0)


def test_fov_log_tan():
    # zoom 1 → 4: log-zoom interpolation gives zoom 2 halfway
    a, b = CameraKey(0, (0.0, 0.0, 0.0), fov=90.0), CameraKey(2, (0.0, 0.0, 0.0), fov=2 * math.degrees(math.atan(0.25)))
    mid = interpolate_path([a, b], [1])[0]
    assert 1.0 / math.tan(math.radians(mid.fov) / 2) == pytest.approx(2.0)


def test_optional_channels():
    a = CameraKey(0, (0.0, 0.0, 0.0))
    b = CameraKey(2, (0.0, 0.0, 0.0), exposure=1.0, sun=(350.0, 10.0), cloud_vel=(1.0, 350.0))
    c = CameraKey(4, (0.0, 0.0, 0.0), exposure=3.0, sun=(10.0, 30.0), cloud_vel=(3.0, 10.0))
    out = interpolate_path([a, b, c], [1, 3], method="linear")
    assert out[0].exposure is None and out[0].sun is None
    assert out[1].exposure == pytest.approx(2.0)
    assert out[1].sun[0] == pytest.approx(0.0, abs=1e-9) and out[1].sun[1] == pytest.approx(20.0)
    assert out[1].cloud_vel == pytest.approx((2.0, 0.0), abs=1e-9)


def test_constant_speed_equal_steps():
    keys = [CameraKey(0, (0.0, 0.0, 0.0)), CameraKey(2, (10.0, 0.0, 0.0)), CameraKey(10, (110.0, 0.0, 0.0))]
    out = interpolate_path(keys, range(11), method="linear", constant_speed=True)
    steps = np.diff([k.position[0] for k in out])
    assert steps == pytest.approx([11.0] * 10, rel=1e-6)
    assert out[0] == keys[0] and out[10] == keys[2]


def test_subframes_lie_on_the_spline_between_frames():
    # x: 0, 10, 40 at frames 0, 2, 4; Catmull-Rom tangents 5, 10, 15 per frame. At t = 0.5 (s = 1/4 of the
    # first segment, h = 2) the Hermite basis by hand: h10 = 0.140625, h01 = 0.15625, h11 = -0.046875, so
    # x = 0.140625·2·5 + 0.15625·10 − 0.046875·2·10 = 2.03125
    keys = [CameraKey(0, (0.0, 0.0, 0.0)), CameraKey(2, (10.0, 0.0, 0.0)), CameraKey(4, (40.0, 0.0, 0.0))]
    out = interpolate_subframes(keys, 1, [-0.5, 0.0, 0.5])
    assert out[0].position[0] == pytest.approx(2.03125, abs=1e-12)
    assert all(k.frame == 1 for k in out)
    assert out[1] == interpolate_path(keys, [1])[0]  # offset 0 is the frame itself, exactly
    assert interpolate_subframes(keys, 2, [0.0])[0] == keys[1]  # on a keyframe: the key
    # clamped beyond the ends, as frames are
    assert interpolate_subframes(keys, 4, [0.25])[0].position == (40.0, 0.0, 0.0)


def test_subframes_of_a_linear_pan_and_at_constant_speed():
    a = CameraKey(0, (0.0, 0.0, 100.0), heading=350.0)
    b = CameraKey(10, (100.0, 0.0, 100.0), heading=30.0)
    for k, t in zip(interpolate_subframes([a, b], 5, [-0.25, 0.125, 0.375], method="linear"), (4.75, 5.125, 5.375)):
        assert k.position[0] == pytest.approx(10.0 * t) and (k.heading - (350.0 + 4.0 * t) + 180) % 360 - 180 == pytest.approx(0)
    keys = [CameraKey(0, (0.0, 0.0, 0.0)), CameraKey(2, (10.0, 0.0, 0.0)), CameraKey(10, (110.0, 0.0, 0.0))]
    out = interpolate_subframes(keys, 3, [-0.5, 0.5], method="linear", constant_speed=True)
    assert [k.position[0] for k in out] == pytest.approx([27.5, 38.5], rel=1e-6)  # 11 m per frame
    with pytest.raises(TgsError):
        interpolate_subframes(keys, 3, [float("nan")])


def test_errors():
    with pytest.raises(TgsError):
        interpolate_path([], [1])
    with pytest.raises(TgsError, match="share frame 1"):
        interpolate_path([CameraKey(1, (0.0, 0.0, 0.0))] * 2, [1])
    with pytest.raises(TgsError, match="method"):
        interpolate_path([CameraKey(1, (0.0, 0.0, 0.0))], [1], method="cubic")


def test_load_errors_carry_file_and_line(tmp_path):
    p = write(tmp_path, "CamPos 1 2\nFRend\n")
    with pytest.raises(TgsParseError) as e:
        load_camera_path(p)
    assert e.value.line == 1 and e.value.file == str(p)
    assert str(e.value).startswith(f"{p}:1: CamPos expects 3")
    err = pickle.loads(pickle.dumps(e.value))
    assert str(err) == str(e.value) and type(err) is TgsParseError
    with pytest.raises(TgsError, match="no FRend"):
        load_camera_path(SAMPLES / "studylib_c4_skybox_fragment.tgs")
    with pytest.raises(TgsError, match="cannot read"):
        load_camera_path(tmp_path / "missing.tgs")


def test_load_real_samples():
    keys = load_camera_path(SAMPLES / "castle-game_sunset_background_render_script.tgs", spacing=30.0)
    assert len(keys) == 6 and [k.frame for k in keys] == list(range(1, 7))
    assert all(k.position == (3840.0, 3840.0, 0.0) for k in keys)
    assert [k.heading for k in keys[:4]] == [0.0, 270.0, 180.0, 90.0]
    assert keys[4].pitch == -90.0 and keys[5].pitch == 90.0
    assert all(k.fov == pytest.approx(90.0) for k in keys)
    assert keys[0].cloud_vel == (0.0, 0.0)
    with pytest.warns(UserWarning) as caught:
        sky = load_camera_path(SAMPLES / "quadropolis_2339_skybox_render.tgs", tweens=2)
    messages = [str(w.message) for w in caught]
    assert any("origin" in m for m in messages)
    # a job that tweens a skybox script hears that its in-between frames look between two faces
    assert any("cube views of one camera position" in m for m in messages)
    assert [k.frame for k in sky] == [1, 4, 7, 10, 13, 16]
    assert [(k.heading, k.pitch) for k in sky] == [(0, 0), (180, 0), (90, 0), (270, 0), (270, -90), (270, 90)]


def test_a_skybox_loaded_without_tweens_gives_no_skybox_warning():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        keys = load_camera_path(SAMPLES / "castle-game_sunset_background_render_script.tgs", tweens=0)
    assert len(keys) == 6


def test_camera_convenience():
    cam = CameraKey(1, (1.0, 2.0, 3.0), heading=90.0, pitch=-10.0, fov=70.0).camera(64, 32)
    assert (cam.width, cam.height, cam.fov, cam.position, cam.heading, cam.pitch) == (64, 32, 70.0, (1.0, 2.0, 3.0), 90.0, -10.0)


@pytest.mark.parametrize("bad", [dict(position=(math.inf, 0.0, 0.0)), dict(heading=math.nan), dict(fov=180.0),
                                 dict(fov=0.0), dict(sun=(math.inf, 10.0)), dict(position=(1.0, 2.0))])
def test_interpolate_path_refuses_keys_it_cannot_use(bad):
    good = CameraKey(1, (0.0, 0.0, 0.0))
    with pytest.raises(TgsError, match="keyframe at frame 5"):
        interpolate_path([good, replace(CameraKey(5, (1.0, 0.0, 0.0)), **bad)], [1, 2, 3])
