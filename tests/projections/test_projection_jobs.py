"""The new projections end to end: a job spec's ``view: {cylindrical: ...}`` through ``farm run``, for real.

Validated, planned (the assembly's size from the registry), rendered by the builtin renderer
on a real LocalCluster in a ``farm run`` process, assembled and written; the frames are
checked against what the projection promises.
"""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from farm import load_spec
from jobs import plan
from projections import PROJECTIONS, read_image

SPEC = """\
name: {name}
output: out
frames: 0
terrain:
  fbm: {{seed: 3, size: 65, cell: 30, height: 600}}
camera:
  keyframes:
    - {{frame: 0, position: [900, 700, 1100], heading: 40, pitch: -10, fov: 70}}
view:
  {view}
render:
  engine: builtin
  format: exr
cluster:
  local: {{workers: 1, threads: 2}}
"""

VIEWS = {
    "cylindrical": ("cylindrical: {width: 64, height: 24, face_size: 16}", (24, 64)),
    "truncated_fisheye": ("truncated_fisheye: {width: 48, height: 27, offset_y: -4, tilt: 20, projector_z: -0.3, "
                          "face_size: 16}", (27, 48)),
}


@pytest.mark.parametrize("name", sorted(VIEWS))
def test_farm_run_delivers_the_projection(tmp_path, name):
    view, (h, w) = VIEWS[name]
    path = tmp_path / "job.yaml"
    path.write_text(SPEC.format(name=name, view=view))
    spec = load_spec(path)
    graph = plan(spec)
    (assemble,) = [t for t in graph.tasks if t.kind == "assemble"]
    assert assemble.expect == (w, h) and assemble.params["assembly"].kind == name
    faces = assemble.params["assembly"]["faces"]
    assert len([t for t in graph.tasks if t.kind == "render"]) == len(faces)
    run = subprocess.run([sys.executable, "-m", "farm.cli", "run", str(path)], capture_output=True, text=True,
                         cwd=tmp_path, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    image = read_image(os.path.join(spec.output, f"{name}.0000.exr"))
    assert image.pixels.shape[:2] == (h, w)
    rgb = image.pixels[..., :3]
    assert np.isfinite(rgb).all()
    alpha = image.channel("A")
    if PROJECTIONS[name].outside:  # a truncated dome: the frame's corners are outside the circle
        assert alpha[0, 0] == 0 and alpha[-1, -1] == 0 and alpha[h // 2, w // 2] == 1
        assert not rgb[alpha == 0].any()
    else:
        assert np.all(alpha == 1)
    inside = rgb[alpha == 1]
    assert inside.max() > inside.min()  # a picture, not a fill
    assert not os.listdir(os.path.join(spec.output, "views"))  # the faces go once the frame is written
