"""A tiny real job on a real LocalCluster with 2 worker processes, run twice."""
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from farm import Journal, execute, load_spec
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
    records = Journal(spec.output).replay()
    assert {r.state for r in records.values()} == {"done"}
    assert all(r.runs == 1 and r.attempts == 1 for r in records.values())
    assert all(o.size > 0 and len(o.sha256) == 64 for r in records.values() for o in r.outputs)
    workers = {r.worker for r in records.values()}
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
