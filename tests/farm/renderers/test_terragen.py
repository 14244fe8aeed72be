"""The Terragen adapter against a stand-in program run as a real subprocess (fake_terragen.py)."""
from __future__ import annotations

import json
import os
import pickle
import sys
import time

import numpy as np
import pytest

from farm.renderers import RenderError, RendererNotFound, RenderRequest, RenderTimeout, TerragenRenderer
from farm.renderers.terragen import TEMPLATES, widen_for_terragen
from projections.camera import Camera
from projections.imageio import read_image
from terrain import write_heightfield
from terrain.heightfield import Heightfield

FAKE = os.path.join(os.path.dirname(__file__), "fake_terragen.py")
COMMAND = (sys.executable, FAKE, "-hide", "-exit", "-w", "{world}", "-t", "{terrain}", "-s", "{tgs}", "{frame}")


@pytest.fixture
def job(tmp_path):
    d = tmp_path / "a job; with spaces"  # a shell would trip over this; an argument list does not
    d.mkdir()
    terrain = d / "terrain.exr"
    write_heightfield(str(terrain), Heightfield(np.linspace(0, 100, 33 * 33, dtype=np.float32).reshape(33, 33), spacing=30.0))

    def world(**kv):
        p = d / "world.tgw"
        p.write_text("".join(f"{k} = {v}\n" for k, v in kv.items()))
        return str(p)

    def request(camera=None, frame=7, out="frame.0007.png", timeout=None, sun=None):
        cam = camera or Camera((300.0, 600.0, 450.0), heading=30.0, pitch=-10.0, bank=5.0, fov=90.0, width=64, height=32)
        return RenderRequest(str(terrain), cam, frame, "main", str(d / "out" / out), log=str(d / "logs" / "task.log"),
                             timeout=timeout, sun=sun)

    return d, world, request


def test_renders_a_frame_and_converts_the_bmp(job):
    d, world, request = job
    r = TerragenRenderer(command=COMMAND, world=world(size="64 32"))
    assert r.validate() == []
    req = request(sun=(120.0, 25.0))
    r.render(req)
    img = read_image(req.output)
    assert img.pixels.shape == (32, 64, 3)
    # the stand-in's picture: red ramps left→right, green top→bottom, blue is the frame number
    np.testing.assert_allclose(img.pixels[0, :, 0], np.arange(64) * 255 // 63 / 255, atol=1e-6)
    np.testing.assert_allclose(img.pixels[:, 0, 1], np.arange(32) * 255 // 31 / 255, atol=1e-6)
    np.testing.assert_allclose(img.pixels[..., 2], 7 / 255, atol=1e-6)
    log = open(req.log).read()
    assert "fake terragen: wrote" in log and "-hide -exit" in log and "exit status 0" in log
    assert not [p for p in os.listdir(d / "out") if p.startswith(".tg-")]  # working folder removed


def test_script_carries_the_camera_in_terrain_units(job):
    d, world, request = job
    r = TerragenRenderer(command=COMMAND, world=world(size="64 32"), keep_files=True)
    req = request(sun=(120.0, 25.0))
    r.render(req)
    work = [p for p in os.listdir(d / "out") if p.startswith(".tg-")]
    assert len(work) == 1
    cam = json.load(open(d / "out" / work[0] / "frame0007.bmp.json"))
    assert cam["frame"] == 7
    np.testing.assert_allclose(cam["pos"], [10.0, 20.0, 15.0])  # metres / 30 m per unit
    assert (cam["h"], cam["p"], cam["b"]) == (30.0, -10.0, 5.0)
    assert cam["zoom"] == pytest.approx(1.0)  # 90° fov
    assert cam["sun"] == [120.0, 25.0]


def test_exr_output_is_linear_light(job):
    d, world, request = job
    r = TerragenRenderer(command=COMMAND, world=world(size="64 32"))
    req = request(out="frame.0007.exr")
    r.render(req)
    px = read_image(req.output).pixels
    srgb = np.arange(64) * 255 // 63 / 255
    linear = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
    np.testing.assert_allclose(px[0, :, 0], linear, atol=1e-5)


def test_nonzero_exit_is_a_clear_failure_with_the_log(job):
    d, world, request = job
    r = TerragenRenderer(command=COMMAND, world=world(mode="fail"))
    req = request()
    with pytest.raises(RenderError) as ei:
        r.render(req)
    e = ei.value
    assert e.returncode == 3 and e.log == req.log and not e.retryable
    assert "exit status 3" in str(e)
    assert "something went wrong" in open(req.log).read()
    assert not os.path.exists(req.output)
    e2 = pickle.loads(pickle.dumps(e))
    assert (type(e2), e2.returncode, e2.log, str(e2)) == (type(e), 3, req.log, str(e))


@pytest.mark.parametrize("mode, message", [("nothing", "wrote no image"), ("garbage", "cannot be read")])
def test_no_usable_image_is_a_clear_failure(job, mode, message):
    d, world, request = job
    r = TerragenRenderer(command=COMMAND, world=world(mode=mode, size="64 32"))
    with pytest.raises(RenderError, match=message):
        r.render(request())


def test_timeout_kills_the_whole_process_tree(job):
    d, world, request = job
    pidfile = d / "pids.json"
    r = TerragenRenderer(command=COMMAND, world=world(mode="hang", spawn=1, pidfile=pidfile))
    t = time.monotonic()
    with pytest.raises(RenderTimeout) as ei:
        r.render(request(timeout=2.0))
    assert time.monotonic() - t < 15
    assert ei.value.retryable
    pids = json.load(open(pidfile))
    assert len(pids) == 2
    for pid in pids:  # the renderer and the child it started are both gone
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            try:  # reap if it is our zombie
                os.waitpid(pid, os.WNOHANG)
            except ChildProcessError:
                pass
            time.sleep(0.05)
        else:
            pytest.fail(f"process {pid} survived the timeout")
    assert "killed after 2 s" in open(request().log).read()


def test_missing_program(job):
    d, world, request = job
    r = TerragenRenderer(program=str(d / "no-such-terragen"), world=world())
    with pytest.raises(RendererNotFound, match="cannot start"):
        r.render(request())


def test_wrong_image_size_is_reported(job):
    d, world, request = job
    r = TerragenRenderer(command=COMMAND, world=world(size="50 20"))
    with pytest.raises(RenderError, match="wrote 50x20 but the view needs 64x32"):
        r.render(request())


def test_off_axis_eye_is_rendered_wider_and_cropped(job):
    d, world, request = job
    # left eye: shift +D/W with D = 8 → render 72 wide, drop 8 columns on the left
    cam = Camera((300.0, 600.0, 450.0), fov=60.0, width=64, height=32, shift=(8 / 64, 0.0))
    wide, left, right = widen_for_terragen(cam)
    assert (wide.width, left, right) == (72, 8, 0)
    # the wide camera's columns 8..71 look exactly where the off-axis camera's 0..63 do
    np.testing.assert_allclose(wide.ray_directions()[:, 8:], cam.ray_directions(), atol=1e-12)
    r = TerragenRenderer(command=COMMAND, world=world(size="72 32"))
    req = request(camera=cam)
    r.render(req)
    px = read_image(req.output).pixels
    assert px.shape == (32, 64, 3)
    np.testing.assert_allclose(px[0, :, 0], (np.arange(8, 72) * 255 // 71) / 255, atol=1e-6)
    right_eye = cam.replace(shift=(-8 / 64, 0.0))
    wide, left, right = widen_for_terragen(right_eye)
    assert (left, right) == (0, 8)
    np.testing.assert_allclose(wide.ray_directions()[:, :64], right_eye.ray_directions(), atol=1e-12)


def test_validate_reports_bad_settings(tmp_path):
    assert ("world", "the command uses {world} but no world file is given") in TerragenRenderer().validate()
    probs = TerragenRenderer(command=("x", "{scene}"), world=None).validate()
    assert any(f == "command" and "{scene}" in m or "scene" in m for f, m in probs)
    assert TerragenRenderer(world=str(tmp_path / "nope.tgw")).validate()[0][0] == "world"
    assert TEMPLATES["classic"][:3] == ("Terragen.exe", "-hide", "-exit")
    assert "tgdcli" in TEMPLATES["tg4"][0]
