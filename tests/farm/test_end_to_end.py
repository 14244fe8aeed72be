"""A tiny real job on a real LocalCluster with 2 worker processes, run twice."""
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from farm import Journal, execute, load_spec
from farm.layout import state_dir
from farm.state import fold
from jobs import plan
from projections import read_image

SPEC = """\
name: tiny
output: out
frames: 0-5
terrain:
  fbm: {seed: 3, size: 65, cell: 30, height: 600}
camera:
  keyframes:
    - {frame: 0, position: [200, 150, 1100], heading: 40, pitch: -25, fov: 70}
    - {frame: 5, position: [1200, 900, 1000], heading: 60, pitch: -20, fov: 70}
view:
  mono: {width: 48, height: 32}
render:
  engine: builtin
  format: exr
cluster:
  local: {workers: 2, threads: 1}
"""


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    d = tmp_path_factory.mktemp("job")
    path = d / "tiny.yaml"
    path.write_text(SPEC)
    spec = load_spec(path)
    first = execute(plan(spec), spec.output, spec.cluster, progress=False)
    return spec, first


def test_every_frame_is_a_real_image(job):
    spec, first = job
    assert first.ok and first.skipped == 0 and len(first.done) == 7
    for f in spec.frames:
        image = read_image(os.path.join(spec.output, f"tiny.{f:04d}.exr"))
        assert image.pixels.shape[:2] == (32, 48)
        rgb = image.pixels[..., :3]
        assert np.isfinite(rgb).all() and rgb.max() > rgb.min()


def test_second_run_renders_nothing(job):
    spec, _ = job
    mtimes = {f: os.path.getmtime(os.path.join(spec.output, f"tiny.{f:04d}.exr")) for f in spec.frames}
    again = execute(plan(spec), spec.output, spec.cluster, progress=False)
    assert again.ok and again.done == () and again.skipped == again.total
    assert mtimes == {f: os.path.getmtime(os.path.join(spec.output, f"tiny.{f:04d}.exr")) for f in spec.frames}


def test_journal_records_each_task_once(job):
    spec, _ = job
    tasks = fold(Journal(state_dir(spec.output, "tiny")).events()).tasks
    assert {t.state for t in tasks.values()} == {"done"}
    assert all(t.executions == 1 and t.attempts == 1 for t in tasks.values())
    assert all(o.size > 0 and len(o.sha256) == 64 for t in tasks.values() for o in t.last_done.outputs)
    workers = {t.worker for t in tasks.values()}
    assert all(w and w.startswith("tcp://") for w in workers)


def test_cli_validate_and_plan(tmp_path):
    spec = tmp_path / "bad.yaml"
    spec.write_text(SPEC.replace("heading: 40", "heading: north"))
    run = subprocess.run([sys.executable, "-m", "farm.cli", "validate", str(spec)], capture_output=True, text=True)
    assert run.returncode == 2
    assert f"camera.keyframes[0].heading: expected a number, got 'north' ({spec}:8)" in run.stderr
    assert "Traceback" not in run.stderr
    run = subprocess.run([sys.executable, "-m", "farm.cli", "run", str(spec)], capture_output=True, text=True)
    assert run.returncode == 2 and "Traceback" not in run.stderr and not (tmp_path / "out").exists()


DOME = SPEC.replace("name: tiny", "name: dome").replace("frames: 0-5", "frames: 0-1").replace(
    "mono: {width: 48, height: 32}", "fisheye: {size: 40, face_size: 16, tilt: 30}")
STEREO = SPEC.replace("name: tiny", "name: pair").replace("frames: 0-5", "frames: 0-1").replace(
    "mono: {width: 48, height: 32}", "stereo: {width: 40, height: 30, eye_separation: 30, zero_parallax: 900, method: crop}")


def test_dome_frames_assemble_from_faces_that_are_then_deleted(tmp_path):
    path = tmp_path / "dome.yaml"
    path.write_text(DOME)
    spec = load_spec(path)
    result = execute(plan(spec), spec.output, spec.cluster, progress=False)
    assert result.ok and len(result.done) == 1 + 2 * 5 + 2
    for f in (0, 1):
        image = read_image(os.path.join(spec.output, f"dome.{f:04d}.exr"))
        assert image.pixels.shape[:2] == (40, 40) and "A" in image.channels
        rgb = image.pixels[..., :3]
        assert image.channel("A")[0, 0] == 0 and not rgb[0, 0].any()  # outside the circle: black, transparent
        assert (rgb[20, 20] > 0).all()  # the zenith: sky
    assert not os.listdir(os.path.join(spec.output, "views"))
    again = execute(plan(spec), spec.output, spec.cluster, progress=False)
    assert again.done == ()  # faces gone but their frames are done: nothing is re-rendered


def test_stereo_crop_route_writes_cropped_pairs(tmp_path):
    path = tmp_path / "pair.yaml"
    path.write_text(STEREO)
    spec = load_spec(path)
    result = execute(plan(spec), spec.output, spec.cluster, progress=False)
    assert result.ok, result.errors
    for f in (0, 1):
        for eye in "LR":
            image = read_image(os.path.join(spec.output, f"pair.{f:04d}.{eye}.exr"))
            assert image.pixels.shape[:2] == (30, 40)
