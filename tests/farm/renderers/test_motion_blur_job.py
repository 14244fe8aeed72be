"""Motion blur from a job spec (``render.shutter``), end to end through ``farm run``.

Truth: the streak a pure pan makes of the sun is computed here by hand — the pinhole projection of the
sun's direction (docs/conventions.md's camera basis, written out) at the first and last sample times of
the shutter (``shutter_times``: the extreme samples sit half a sample slice inside the shutter's ends;
with many samples the streak tends to the pan's angle over the shutter, pan rate × shutter). A still
camera and shutter 0 must give the unblurred image bit for bit; the same job twice, the same pixels.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from farm.cli import cli
from farm.renderers import RENDERERS
from jobs import plan
from jobs.errors import SpecValidationError
from jobs.spec import parse_spec
from projections.imageio import read_image
from projections.rays import shutter_times

W, H, FOV, SAMPLES, PAN = 320, 48, 24.0, 32, 8.0  # PAN: degrees of heading per frame over frames 0-10
A = [40.0, 40.0, 5000.0]  # high above the terrain, looking 10 degrees up: only sky and the sun
B = [480.0, -1600.0, 1200.0]  # looking down at the terrain


def job(tmp_path, name: str, shutter=None, *, frames="5,25", keyframes=None, view=None) -> str:
    render = {"engine": "builtin", "format": "exr", "passes": ["rgb", "alpha"], "samples": SAMPLES,
              "sun_heading": 180.0, "sun_elevation": 10.0, "shadows": False, "haze_distance": None,
              "surroundings": "sky"}
    if shutter is not None:
        render["shutter"] = shutter
    doc = {
        "name": "blur", "output": str(tmp_path / name), "frames": frames,
        "terrain": {"fbm": {"seed": 3, "size": 33, "cell": 30.0, "height": 400.0}},
        # frames 0-10: a pure pan through the sun's heading (180) at PAN degrees a frame; 20-30: still
        "camera": {"interpolation": "linear", "keyframes": keyframes or [
            {"frame": 0, "position": A, "heading": 180.0 - 5 * PAN, "pitch": 10.0, "fov": FOV},
            {"frame": 10, "position": A, "heading": 180.0 + 5 * PAN, "pitch": 10.0, "fov": FOV},
            {"frame": 20, "position": B, "heading": 0.0, "pitch": -30.0, "fov": FOV},
            {"frame": 30, "position": B, "heading": 0.0, "pitch": -30.0, "fov": FOV}]},
        "view": view or {"mono": {"width": W, "height": H}},
        "render": render,
        "cluster": {"local": {"workers": 1, "threads": 2}},
    }
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return str(path)


def run(tmp_path, name: str, shutter=None) -> dict[int, np.ndarray]:
    res = CliRunner().invoke(cli, ["run", job(tmp_path, name, shutter), "--no-progress"])
    assert res.exit_code == 0, res.output
    return {f: read_image(str(tmp_path / name / f"blur.{f:04d}.exr")).pixels for f in (5, 25)}


def sun_column(heading: float) -> float:
    """Continuous image column of the sun (coming from heading 180, elevation 10: direction
    (0, -cos 10°, sin 10°)) for the pinhole at ``heading``, pitch 10, by hand."""
    h, p, e = (math.radians(v) for v in (heading, 10.0, 10.0))
    s = (0.0, -math.cos(e), math.sin(e))
    right = (math.cos(h), -math.sin(h), 0.0)
    fwd = (math.sin(h) * math.cos(p), math.cos(h) * math.cos(p), math.sin(p))
    x = sum(a * b for a, b in zip(s, right)) / sum(a * b for a, b in zip(s, fwd))
    return (x / math.tan(math.radians(FOV) / 2) + 1) * W / 2


def streak_columns(rgb: np.ndarray) -> np.ndarray:
    lum = rgb[..., :3].sum(axis=2)
    profile = (lum - np.median(lum, axis=0)).max(axis=0)  # each column's sky is its median: the sun is a few rows
    cols = np.flatnonzero(profile > profile.max() / 2)
    assert np.all(np.diff(cols) == 1), cols  # one streak
    return cols


@pytest.mark.slow  # four farm runs (about a minute); the matrix runs blurred jobs end to end by default
def test_farm_run_blurs_a_pan_into_the_shutters_streak_and_leaves_the_rest_bit_for_bit(tmp_path):
    plain = run(tmp_path, "plain")  # no shutter key
    off = run(tmp_path, "off", 0.0)
    blur = run(tmp_path, "blur", 0.5)
    again = run(tmp_path, "again", 0.5)
    for f in (5, 25):
        assert np.array_equal(off[f], plain[f]), f"shutter 0 changed frame {f}"
        assert np.array_equal(again[f], blur[f]), f"frame {f} differs between two runs"
    assert np.array_equal(blur[25], plain[25])  # the camera is still over frames 20-30: no blur at all
    assert plain[25][..., 3].min() < 1.0 or plain[25][..., :3].std() > 0.01  # and it saw something

    assert not np.array_equal(blur[5], plain[5])
    cols = streak_columns(blur[5])
    t = shutter_times(SAMPLES, 0.5)  # heading at frame 5 + t is 180 + PAN·t
    want = sun_column(180.0 + PAN * min(t)) - sun_column(180.0 + PAN * max(t))
    got = cols[-1] - cols[0] + 1
    assert abs(got - want) <= 1.5, (got, want)
    # the continuous limit, the pan's angle over the shutter (4 degrees), is within one sample slice of it
    full = sun_column(180.0 - PAN * 0.25) - sun_column(180.0 + PAN * 0.25)
    assert 0 < full - want <= full / (SAMPLES - 1) + 0.5
    still = streak_columns(plain[5])
    assert len(still) < 10 < got  # unblurred, only the sun's disc (0.53 degrees, about 7 px)
    assert abs((cols[0] + cols[-1]) / 2 - (still[0] + still[-1]) / 2) <= 1.0  # centred on the frame


@pytest.mark.parametrize("view", [
    {"stereo": {"width": 24, "height": 16, "eye_separation": 2.0}},
    {"cube": {"face_size": 8}},
    {"fisheye": {"size": 16, "face_size": 8}},
    {"equirect": {"width": 32, "face_size": 8}},
    {"ods": {"width": 32, "ipd": 2.0}},
    {"ods": {"width": 32, "ipd": 2.0, "method": "slit", "strips": 8, "bands": 1}},
    {"ods_fisheye": {"size": 16, "ipd": 2.0}},
], ids=lambda v: next(iter(v)) + ("-slit" if "method" in next(iter(v.values())) else ""))
def test_every_eye_and_face_moves_with_the_rig_at_the_same_shutter_times(tmp_path, view):
    # a straight flight east at 10 m a frame, heading held: each view's poses are its frame pose + 10·t m in x
    keys = [{"frame": 0, "position": [0.0, 0.0, 500.0], "heading": 30.0, "pitch": -20.0, "fov": 60.0},
            {"frame": 10, "position": [100.0, 0.0, 500.0], "heading": 30.0, "pitch": -20.0, "fov": 60.0}]
    spec = parse_spec(open(job(tmp_path, "rig", 0.5, frames="4", keyframes=keys, view=view)).read(),
                      str(tmp_path / "rig.yaml"), RENDERERS)
    renders = [t for t in plan(spec).tasks if t.kind == "render"]
    assert renders
    times = shutter_times(SAMPLES, 0.5)
    for task in renders:
        cam = task.params["camera"]
        assert len(cam.motion) == SAMPLES, task.id
        for (pos, heading, pitch, bank), t in zip(cam.motion, times):
            assert pos == pytest.approx((cam.position[0] + 10.0 * t, cam.position[1], cam.position[2]), abs=1e-9)
            assert (heading, pitch, bank) == pytest.approx((cam.heading, cam.pitch, cam.bank), abs=1e-9)


def test_a_pan_turns_every_cube_face_by_the_pan(tmp_path):
    keys = [{"frame": 0, "position": [0.0, 0.0, 500.0], "heading": 0.0, "fov": 60.0},
            {"frame": 10, "position": [0.0, 0.0, 500.0], "heading": 80.0, "fov": 60.0}]
    spec = parse_spec(open(job(tmp_path, "cube", 0.5, frames="4", keyframes=keys, view={"cube": {"face_size": 8}})).read(),
                      str(tmp_path / "cube.yaml"), RENDERERS)
    faces = {t.params["view"]: t.params["camera"] for t in plan(spec).tasks if t.kind == "render"}
    times = shutter_times(SAMPLES, 0.5)
    for name in ("f", "r", "b", "l"):  # the level faces: heading turns by 8 degrees a frame
        cam = faces[name]
        for (_pos, heading, _p, _b), t in zip(cam.motion, times):
            assert (heading - cam.heading - 8.0 * t + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-9), name


@pytest.mark.parametrize("render,problem", [
    ({"shutter": 1.5}, "from 0 to 1"),
    ({"shutter": -0.1}, "from 0 to 1"),
    ({"shutter": 0.5, "samples": 1}, "samples >= 3"),
    ({"shutter": 0.5, "samples": 2}, "samples >= 3"),  # the one sample besides the centre's is at the frame's time
    ({"shutter": 0.5, "earth_curvature": True}, "earth_curvature"),
])
def test_a_bad_shutter_is_a_spec_problem_at_render_shutter(tmp_path, render, problem):
    text = yaml.safe_load(open(job(tmp_path, "bad", None)).read())
    text["render"].update(render)
    with pytest.raises(SpecValidationError) as e:
        parse_spec(yaml.safe_dump(text), str(tmp_path / "bad.yaml"), RENDERERS)
    assert any(p.path == "render.shutter" and problem in p.message for p in e.value.problems), e.value.problems


def test_warm_up_compiles_the_ray_loop_too():
    # in a fresh process: after warm_up the per-pixel ray loop (ODS, motion blur) has its compiled signature,
    # so the farm's workers load it from numba's cache instead of each compiling it on its first ODS task
    import subprocess
    import sys

    code = ("from farm.renderers.builtin.renderer import warm_up; warm_up(); "
            "from farm.renderers.builtin import rays; print(len(rays.render_rays.signatures))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert int(out.stdout.split()[-1]) >= 1
