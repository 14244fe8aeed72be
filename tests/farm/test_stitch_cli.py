"""``farm stitch`` end to end on a real local dask cluster, and its input errors (exit 2, file named)."""
from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from farm.cli import cli
from farm.errors import TaskInputError
from farm.stitch import expand_pattern, plan_faces, plan_stereo_sidecar
from projections import cube_to_fisheye, read_image, write_image
from tgs.interp import InterpOptions, tgs_interp


def _write_faces(d, frames, letters="frbltd", n=16):
    rng = np.random.default_rng(5)
    faces = {}
    for fr in frames:
        faces[fr] = {f: rng.random((n, n, 3), dtype=np.float32) for f in letters}
        for f, a in faces[fr].items():
            write_image(d / f"renders/x.{fr:04d}.{f}.exr", a)
    return faces


def _run(args, cwd):
    runner = CliRunner()
    with runner.isolated_filesystem(temp_dir=None):
        import os

        old = os.getcwd()
        os.chdir(cwd)
        try:
            return runner.invoke(cli, args, catch_exceptions=False)
        finally:
            os.chdir(old)


def test_stitch_fisheye_frames(tmp_path):
    faces = _write_faces(tmp_path, (0, 1, 2), letters="frblt")
    r = _run(["stitch", "--faces", "renders/x.%04d.{face}.exr", "--frames", "0-2", "--to", "fisheye", "--size", "48",
              "--tilt", "10", "--out", "out/dome.%04d.exr", "--workers", "1", "--threads", "1", "--no-progress"], tmp_path)
    assert r.exit_code == 0, r.output
    assert "3 of 3 frames stitched" in r.output
    for fr in (0, 1, 2):
        got = read_image(tmp_path / f"out/dome.{fr:04d}.exr").pixels
        np.testing.assert_array_equal(got, cube_to_fisheye(faces[fr], 48, 180.0, 10.0))
    assert (tmp_path / "renders/x.0002.f.exr").exists()  # faces kept unless --delete-inputs


def test_stitch_stereo_from_a_tgs_interp_sidecar(tmp_path):
    script = tmp_path / "flight.tgs"
    script.write_bytes(b'InitAnim "flight", 1\r\nCamPos 10 20 5\r\nCamH 90\r\nZoom 1\r\nFRend\r\n'
                       b'CamPos 30 20 5\r\nFRend\r\n')
    tgs_interp(script, tmp_path / "scripts", InterpOptions(tweens=0, eye_separation=1.0, split=2, width=40,
                                                            zero_parallax=10.0))
    side = tmp_path / "scripts/flight.views.json"
    import json

    images = json.loads(side.read_text())["images"]
    rng = np.random.default_rng(1)
    wide = {}
    for im in images:
        a = rng.random((12, im["render_width"], 3), dtype=np.float32)
        wide[(im["frame"], im["view"])] = (a, im["crop"])
        write_image(tmp_path / "renders" / (im["image"] + ".exr"), a)
    r = _run(["stitch", "--stereo", "--sidecar", str(side), "--images", "renders", "--out", "pairs/p.%04d.{eye}.exr",
              "--workers", "1", "--threads", "1", "--no-progress"], tmp_path)
    assert r.exit_code == 0, r.output
    for (frame, eye), (a, crop) in wide.items():
        got = read_image(tmp_path / f"pairs/p.{frame:04d}.{eye}.exr").pixels
        assert got.shape[1] == 40
        np.testing.assert_array_equal(got, a[:, crop[0]:a.shape[1] - crop[1]])


def test_missing_face_is_exit_2_naming_the_file_and_nothing_is_written(tmp_path):
    _write_faces(tmp_path, (0, 1))
    (tmp_path / "renders/x.0001.l.exr").unlink()
    r = _run(["stitch", "--faces", "renders/x.%04d.{face}.exr", "--frames", "0-1", "--to", "equirect", "--size", "64",
              "--out", "out/pano.%04d.exr", "--no-progress"], tmp_path)
    assert r.exit_code == 2
    assert "renders/x.0001.l.exr: no such file" in r.output and "Traceback" not in r.output
    assert not (tmp_path / "out").exists()


def test_mis_sized_face_is_exit_2(tmp_path):
    _write_faces(tmp_path, (0, 1))
    write_image(tmp_path / "renders/x.0001.t.exr", np.zeros((8, 8, 3), np.float32))
    r = _run(["stitch", "--faces", "renders/x.%04d.{face}.exr", "--frames", "0-1", "--to", "fisheye", "--size", "32",
              "--out", "out/d.%04d.exr"], tmp_path)
    assert r.exit_code == 2 and "x.0001.t.exr: cube face is 8x8, but" in r.output
    assert not (tmp_path / "out").exists()


def test_usage_errors(tmp_path):
    r = _run(["stitch", "--faces", "x.%04d.{face}.exr", "--frames", "0-1", "--to", "fisheye", "--out", "o.%04d.exr"],
             tmp_path)
    assert r.exit_code == 2 and "--size" in r.output
    r = _run(["stitch", "--stereo", "--eyes", "e.%04d.{eye}.exr", "--frames", "0", "--out", "o.{eye}.exr"], tmp_path)
    assert r.exit_code == 2 and "--width or --crop" in r.output
    r = _run(["stitch", "--faces", "x.%04d.{face}.exr", "--frames", "zero", "--to", "fisheye", "--size", "8",
              "--out", "o.%04d.exr"], tmp_path)
    assert r.exit_code == 2 and "frame range" in r.output


def test_plans_check_geometry_and_patterns(tmp_path):
    _write_faces(tmp_path, (0,), letters="frblt")
    pattern = str(tmp_path / "renders/x.%04d.{face}.exr")
    with pytest.raises(TaskInputError, match=r"x\.0000\.d\.exr: missing: .*needs cube face 'd'"):
        plan_faces(pattern, (0,), "fisheye", 32, str(tmp_path / "o.exr"), aperture=300.0)
    with pytest.raises(TaskInputError, match="needs a frame number"):
        plan_faces(pattern, (0, 1), "fisheye", 32, str(tmp_path / "o.exr"))
    p = plan_faces(pattern, (0,), "fisheye", 32, str(tmp_path / "out/o.%04d.exr"))
    (task,) = p.graph.tasks
    assert task.outputs == ("o.0000.exr",) and p.root == str(tmp_path / "out") and task.expect == (32, 32)
    assert task.params["assembly"]["faces"] == tuple("frblt")
    with pytest.raises(TaskInputError, match="no such file"):
        plan_stereo_sidecar(str(tmp_path / "none.views.json"), "o.{eye}.exr")
    assert expand_pattern("a/####.{face}", 3, face="t") == "a/0003.t"
    with pytest.raises(TaskInputError, match="unknown field"):
        expand_pattern("a.{fce}.exr", 1, face="f")


def test_stereo_from_explicit_numbers(tmp_path):
    from projections import stereo_widen

    w = stereo_widen(40, 60.0, 0.5, 4.0)
    rng = np.random.default_rng(4)
    eyes = {e: rng.random((10, w.width, 3), dtype=np.float32) for e in "LR"}
    for e, a in eyes.items():
        write_image(tmp_path / f"wide/x.0001.{e}.exr", a)
    args = ["stitch", "--stereo", "--eyes", "wide/x.%04d.{eye}.exr", "--frames", "1", "--width", "40", "--fov", "60",
            "--eye-separation", "0.5", "--zero-parallax", "4", "--out", "p/x.%04d.{eye}.exr", "--workers", "1",
            "--no-progress"]
    r = _run(args, tmp_path)
    assert r.exit_code == 0, r.output
    np.testing.assert_array_equal(read_image(tmp_path / "p/x.0001.L.exr").pixels, eyes["L"][:, w.crop:])
    np.testing.assert_array_equal(read_image(tmp_path / "p/x.0001.R.exr").pixels, eyes["R"][:, :40])
    # numbers that do not match the files: the rendered width is named
    bad = [a if a != "0.5" else "0.9" for a in args]
    r = _run(bad, tmp_path)
    assert r.exit_code == 2 and "x.0001.L.exr: eye is" in r.output
