"""``farm stitch`` end to end on a real local dask cluster, and its input errors (exit 2, file named)."""
from __future__ import annotations

import os
import re
import shlex
import time
from pathlib import Path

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
    old = os.getcwd()
    os.chdir(cwd)
    try:
        return CliRunner().invoke(cli, args, catch_exceptions=False)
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
    assert task.outputs == (".staged/o.0000.exr",) and p.root == str(tmp_path / "out") and task.expect == (32, 32)
    assert p.finals[task.id] == (str(tmp_path / "out/o.0000.exr"),)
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


# --- no tool harms its input ----------------------------------------------------------------------

def test_an_output_that_is_an_input_is_refused_before_anything_runs(tmp_path):
    _write_faces(tmp_path, (0,), letters="frblt")
    face = tmp_path / "renders/x.0000.f.exr"
    before = face.read_bytes()
    r = _run(["stitch", "--faces", "renders/x.%04d.{face}.exr", "--frames", "0", "--to", "fisheye", "--size", "32",
              "--out", "renders/x.0000.f.exr", "--workers", "1", "--no-progress"], tmp_path)
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert f"{face}: the output would overwrite the input {face}" in r.output
    assert face.read_bytes() == before and not (tmp_path / "renders/.farm").exists()
    # widened eyes cropped onto themselves
    for e in "LR":
        write_image(tmp_path / f"wide/x.0001.{e}.exr", np.random.default_rng(2).random((4, 12, 3), dtype=np.float32))
    r = _run(["stitch", "--stereo", "--eyes", "wide/x.%04d.{eye}.exr", "--frames", "1", "--crop", "2",
              "--out", "wide/x.%04d.{eye}.exr", "--no-progress"], tmp_path)
    assert r.exit_code == 2 and "would overwrite the input" in r.output
    assert read_image(tmp_path / "wide/x.0001.L.exr").pixels.shape == (4, 12, 3)


# --- a new output that fails verification never displaces a good one -----------------------------

_DOME = ["stitch", "--faces", "renders/x.%04d.{face}.exr", "--frames", "0", "--to", "fisheye", "--size", "32",
         "--out", "out/dome.%04d.exr", "--workers", "1", "--threads", "1", "--no-progress"]


def test_a_restitch_that_fails_its_check_keeps_the_good_dome(tmp_path):
    _write_faces(tmp_path, (0,), letters="frblt")
    assert _run(_DOME, tmp_path).exit_code == 0
    dome = tmp_path / "out/dome.0000.exr"
    good = dome.read_bytes()
    for f in "frblt":  # the faces rendered again, broken
        write_image(tmp_path / f"renders/x.0000.{f}.exr", np.full((16, 16, 3), np.nan, np.float32))
    r = _run(_DOME, tmp_path)
    assert r.exit_code == 1 and "Traceback" not in r.output
    assert ("failed: assemble.0000: OutputCheckError: dome.0000.exr: every pixel has the same value "
            "(kept as dome.0000.exr.bad; the earlier dome.0000.exr is left as it was)") in r.output
    assert dome.read_bytes() == good
    bad = read_image(tmp_path / "out/dome.0000.exr.bad").pixels
    assert np.isnan(bad[bad[..., 3] > 0, :3]).all()  # NaN wherever the dome looks into a face
    # the faces mended: the next run replaces the dome with the new one
    rng = np.random.default_rng(9)
    mended = {f: rng.random((16, 16, 3), dtype=np.float32) for f in "frblt"}
    for f, a in mended.items():
        write_image(tmp_path / f"renders/x.0000.{f}.exr", a)
    assert _run(_DOME, tmp_path).exit_code == 0
    np.testing.assert_array_equal(read_image(dome).pixels, cube_to_fisheye(mended, 32))


def test_a_recropped_pair_that_fails_its_check_keeps_the_good_pair(tmp_path):
    rng = np.random.default_rng(8)
    for e in "LR":
        write_image(tmp_path / f"wide/x.0001.{e}.exr", rng.random((4, 12, 3), dtype=np.float32))
    args = ["stitch", "--stereo", "--eyes", "wide/x.%04d.{eye}.exr", "--frames", "1", "--crop", "2",
            "--out", "pairs/x.%04d.{eye}.exr", "--workers", "1", "--no-progress"]
    assert _run(args, tmp_path).exit_code == 0
    good = {e: (tmp_path / f"pairs/x.0001.{e}.exr").read_bytes() for e in "LR"}
    write_image(tmp_path / "wide/x.0001.R.exr", np.full((4, 12, 3), np.nan, np.float32))  # one eye re-rendered broken
    r = _run(args, tmp_path)
    assert r.exit_code == 1 and ("x.0001.R.exr: every pixel has the same value (kept as x.0001.L.exr.bad, "
                                 "x.0001.R.exr.bad; the earlier x.0001.L.exr, x.0001.R.exr are left as they were)"
                                 ) in r.output
    assert {e: (tmp_path / f"pairs/x.0001.{e}.exr").read_bytes() for e in "LR"} == good  # the pair stays whole
    assert (tmp_path / "pairs/x.0001.R.exr.bad").exists()


def test_a_second_run_does_only_what_is_missing_and_puts_back_a_deleted_output(tmp_path):
    _write_faces(tmp_path, (0,), letters="frblt")
    assert _run(_DOME, tmp_path).exit_code == 0
    dome = tmp_path / "out/dome.0000.exr"
    good = dome.read_bytes()
    r = _run(_DOME, tmp_path)
    assert r.exit_code == 0 and "0 of 1 frames stitched (1 already done)" in r.output
    dome.unlink()
    r = _run(_DOME, tmp_path)
    assert r.exit_code == 0 and "(1 already done)" in r.output and dome.read_bytes() == good
    # a dome the user replaced by hand is not overwritten by a run that has nothing to do
    write_image(dome, np.ones((32, 32, 4), np.float32))
    hand = dome.read_bytes()
    assert _run(_DOME, tmp_path).exit_code == 0 and dome.read_bytes() == hand


def test_an_output_that_cannot_be_put_in_place_fails_the_frame_and_says_where_it_is(tmp_path):
    _write_faces(tmp_path, (0, 1), letters="frblt")
    (tmp_path / "out/dome.0001.exr").mkdir(parents=True)  # a directory where frame 1 goes
    args = [a if a != "0" else "0-1" for a in _DOME]
    r = _run(args, tmp_path)
    assert r.exit_code == 1 and "Traceback" not in r.output
    assert ("failed: assemble.0001: dome.0001.exr: cannot put the verified output in place (Is a directory); "
            "it is in .staged/dome.0001.exr") in r.output
    assert "1 of 2 frames stitched" in r.output and read_image(tmp_path / "out/dome.0000.exr").pixels.shape[0] == 32


# --- sizes from the user are bounded before anything is allocated ---------------------------------

@pytest.mark.parametrize("options, message", [
    (["--frames", "0-100000000", "--to", "fisheye", "--size", "32"],
     "Invalid value for --frames: frame range '0-100000000': names 100000001 frames, more than the limit of 1000000"),
    (["--frames", "0-99,0-999999999x7", "--to", "fisheye", "--size", "32"],
     "names at least 142857243 frames, more than the limit of 1000000"),
    (["--frames", "0", "--to", "fisheye", "--size", "32", "--supersample", "1000"],
     "--supersample: 1000: expected 1 to 8 samples per pixel along each axis"),
    (["--frames", "0", "--to", "fisheye", "--size", "100000"],
     "--size: 100000: a 100000x100000 dome master is 10,000,000,000 pixels, more than the limit of 268,435,456"),
    (["--frames", "0", "--to", "equirect", "--size", "40000"],
     "--size: 40000: a 40000x20000 panorama is 800,000,000 pixels, more than the limit of 268,435,456"),
    (["--frames", "0", "--to", "fisheye", "--size", "16384", "--supersample", "2"],
     "--supersample: 2 at --size 16384: 1,073,741,824 samples, more than the limit of 268,435,456"),
    (["--frames", "0-1" + "9" * 5000, "--to", "fisheye", "--size", "32"], "(numbers of up to 18 digits)"),
    (["--frames", "0", "--to", "fisheye", "--size", "32", "--workers", "100000"], "--workers: 100000: expected 1 to 1024"),
    (["--frames", "0", "--to", "fisheye", "--size", "32", "--threads", "5000"], "--threads: 5000: expected 1 to 256"),
])
def test_sizes_are_bounded_before_anything_is_allocated(tmp_path, options, message):
    import resource

    _write_faces(tmp_path, (0,), letters="frblt", n=4)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    r = _run(["stitch", "--faces", "renders/x.%04d.{face}.exr", *options, "--out", "out/d.%04d.exr",
              "--no-progress"], tmp_path)
    assert r.exit_code == 2 and message in r.output and "Traceback" not in r.output, r.output
    assert time.perf_counter() - t0 < 5
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - peak < 200_000  # KiB: nothing big was allocated
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("options, message", [
    (["--faces", "renders/x.%04d.{face}.exr", "--frames", "0", "--to", "fisheye", "--size", "32", "--aperture", "nan"],
     "Invalid value for --aperture: expected a finite number, got nan"),
    (["--faces", "renders/x.%04d.{face}.exr", "--frames", "0", "--to", "fisheye", "--size", "32", "--tilt", "nan"],
     "Invalid value for --tilt: expected a finite number, got nan"),
    (["--stereo", "--eyes", "w/x.%04d.{eye}.exr", "--frames", "1", "--width", "10", "--fov", "60",
      "--eye-separation", "nan", "--zero-parallax", "1"], "Invalid value for --eye-separation: expected a finite"),
    (["--stereo", "--eyes", "w/x.%04d.{eye}.exr", "--frames", "1", "--width", "1000000000", "--fov", "179.999",
      "--eye-separation", "1e300", "--zero-parallax", "1e-300"], "the crop these give is too large to render"),
])
def test_absurd_numbers_are_usage_errors(tmp_path, options, message):
    _write_faces(tmp_path, (0,), letters="frblt", n=4)
    r = _run(["stitch", *options, "--out", "o.%04d.{eye}.exr", "--no-progress"], tmp_path)
    assert r.exit_code == 2 and message in r.output and "Traceback" not in r.output, r.output


def test_plan_faces_checks_its_numbers(tmp_path):
    _write_faces(tmp_path, (0,), letters="frblt", n=4)
    pattern = str(tmp_path / "renders/x.%04d.{face}.exr")
    with pytest.raises(TaskInputError, match=r"--aperture: nan: expected degrees in \(0, 360\]"):
        plan_faces(pattern, (0,), "fisheye", 32, str(tmp_path / "o.exr"), aperture=float("nan"))
    with pytest.raises(TaskInputError, match=r"--tilt: inf: expected degrees"):
        plan_faces(pattern, (0,), "fisheye", 32, str(tmp_path / "o.exr"), tilt=float("inf"))
    with pytest.raises(TaskInputError, match=r"--frames: 1,000,001 frames, more than the limit of 1,000,000"):
        plan_faces(pattern, range(1_000_001), "fisheye", 32, str(tmp_path / "o.%04d.exr"))


# --- the projections library's input checks -------------------------------------------------------

def test_apply_remap_takes_faces_by_letter_and_names_the_missing_ones():
    from projections import ProjectionError, apply_remap
    from projections.remap import fisheye_remap

    m = fisheye_remap(8, 4, faces=tuple("frblt"))
    rng = np.random.default_rng(3)
    faces = {f: rng.random((4, 4, 3), dtype=np.float32) for f in "frblt"}
    np.testing.assert_array_equal(apply_remap(m, faces), apply_remap(m, [faces[f] for f in m.faces]))
    with pytest.raises(ProjectionError, match=r"needs cube faces f r b l t; missing: l t \(given: f r b\)"):
        apply_remap(m, {f: faces[f] for f in "frb"})
    with pytest.raises(ProjectionError, match="missing: f r b l t"):
        apply_remap(m, {0: faces["f"], 1: faces["r"]})
    with pytest.raises(ProjectionError, match="got int"):
        apply_remap(m, 5)


# --- every farm stitch command the docs show runs as written --------------------------------------

_ROOT = Path(__file__).resolve().parents[2]
_DOCS = ("docs/projections.md", "README.md", "docs/farm.md")
#: Face commands name 100 frames of 2048² domes (6 GB): they are planned as written and run on two frames at 64 pixels.
_SCALED = {"--frames": "0-1", "--size": "64"}


def _doc_commands() -> list[tuple[str, str]]:
    from farm.cli.stitch import command

    texts = [(doc, block) for doc in _DOCS
             for block in re.findall(r"```[^\n]*\n(.*?)```", (_ROOT / doc).read_text(encoding="utf-8"), re.S)]
    texts.append(("farm stitch --help", command.help))
    found: dict[str, tuple[str, str]] = {}
    for where, text in texts:
        for line in re.sub(r"\\\n\s*", " ", text).splitlines():
            line = line.strip()
            if line.startswith("farm stitch "):
                # "[--tilt 0]" is an optional part: run with it, once for the command with and without it
                bare = " ".join(re.sub(r"\[[^\]]*\]", " ", line).split())
                full = " ".join(re.sub(r"\[([^\]]*)\]", r"\1", line).split())
                if bare not in found or len(full) > len(found[bare][1]):
                    found[bare] = (where, full)
    return list(found.values())


def _option(args: list[str], name: str) -> str | None:
    return args[args.index(name) + 1] if name in args else None


def _make_inputs(tmp_path: Path, args: list[str]) -> list[str]:
    """Write the files a documented command reads; returns the output files it should make."""
    from jobs.frames import parse_frames
    from projections import stereo_widen

    rng = np.random.default_rng(11)
    out = _option(args, "--out")
    if _option(args, "--faces"):
        frames = parse_frames(_option(args, "--frames"))
        for f in "frbltd":  # two frames of faces; the others are links to them (100 frames in milliseconds)
            paths = [tmp_path / expand_pattern(_option(args, "--faces"), fr, face=f) for fr in frames]
            for p in paths[:2]:
                write_image(p, rng.random((4, 4, 3), dtype=np.float32))
            for p in paths[2:]:
                os.link(paths[0], p)
        return [expand_pattern(out, fr) for fr in frames]
    if _option(args, "--eyes"):
        width = int(_option(args, "--width"))
        if _option(args, "--fov"):
            crop = stereo_widen(width, float(_option(args, "--fov")), float(_option(args, "--eye-separation")),
                                float(_option(args, "--zero-parallax"))).crop
        else:
            crop = int(_option(args, "--crop") or 6)
        frames = parse_frames(_option(args, "--frames"))
        for fr in frames:
            for e in "LR":
                write_image(tmp_path / expand_pattern(_option(args, "--eyes"), fr, eye=e),
                            rng.random((2, width + crop, 3), dtype=np.float32))
        return [expand_pattern(out, fr, eye=e) for fr in frames for e in "LR"]
    sidecar = tmp_path / _option(args, "--sidecar")
    stem = sidecar.name.removesuffix(".views.json")
    script = tmp_path / f"{stem}.tgs"
    script.write_bytes(b'InitAnim "%s", 1\r\nCamPos 10 20 5\r\nFRend\r\nCamPos 30 20 5\r\nFRend\r\n' % stem.encode())
    result = tgs_interp(script, sidecar.parent, InterpOptions(tweens=0, eye_separation=1.0, split=2, width=40,
                                                               zero_parallax=10.0))
    for im in result.images:
        write_image(tmp_path / _option(args, "--images") / (im.name + ".exr"),
                    rng.random((2, im.render_width, 3), dtype=np.float32))
    return [expand_pattern(out, im.frame, eye=im.view) for im in result.images]


def test_the_docs_show_stitch_commands():
    commands = _doc_commands()
    assert len([c for c in commands if c[0] != "farm stitch --help"]) >= 4, commands


@pytest.mark.parametrize("where, line", _doc_commands(), ids=lambda v: v if v.startswith("farm ") else "")
def test_every_documented_stitch_command_runs(tmp_path, where, line):
    from farm.stitch import plan_faces
    from jobs.frames import parse_frames

    args = shlex.split(line)[1:]
    outputs = _make_inputs(tmp_path, args)
    if _option(args, "--faces"):
        old = os.getcwd()
        os.chdir(tmp_path)
        try:  # as written: planned in full (every face checked, the full-size geometry built)
            plan = plan_faces(_option(args, "--faces"), parse_frames(_option(args, "--frames")), _option(args, "--to"),
                              int(_option(args, "--size")), _option(args, "--out"),
                              aperture=float(_option(args, "--aperture") or 180),
                              tilt=float(_option(args, "--tilt") or 0),
                              supersample=int(_option(args, "--supersample") or 1))
        finally:
            os.chdir(old)
        assert len(plan.graph) == len(outputs)
        for name, value in _SCALED.items():
            args[args.index(name) + 1] = value
        outputs = outputs[:2]
    r = _run(args, tmp_path)
    assert r.exit_code == 0, f"{where}: {line}\n{r.output}"
    for o in outputs:
        assert read_image(tmp_path / o).pixels.size, o


def test_stitch_to_any_registered_projection(tmp_path):
    """A projection added by one module and one registry line is also a `farm stitch --to` target."""
    from projections import Assembly, cube_to_projection

    faces = _write_faces(tmp_path, (0, 1), letters="frbl")
    r = _run(["stitch", "--faces", "renders/x.%04d.{face}.exr", "--frames", "0-1", "--to", "cylindrical",
              "--size", "64", "--set", "height=16", "--set", "hfov=270", "--out", "out/pano.%04d.exr",
              "--workers", "1", "--threads", "1", "--no-progress"], tmp_path)
    assert r.exit_code == 0, r.output
    assert "2 of 2 frames stitched" in r.output
    for fr in (0, 1):
        got = read_image(tmp_path / f"out/pano.{fr:04d}.exr").pixels
        want = cube_to_projection(faces[fr], Assembly.make("cylindrical", width=64, height=16, hfov=270.0,
                                                            faces=tuple("frbl"), face_size=16))
        assert got.shape == (16, 64, want.shape[2])
        np.testing.assert_array_equal(got[..., :3], want[..., :3])


@pytest.mark.parametrize("options, message", [
    (["--to", "mercator", "--size", "64"], "unknown projection 'mercator'"),
    (["--to", "cylindrical", "--size", "64", "--set", "colour=red"], "has no setting 'colour'"),
    (["--to", "cylindrical", "--size", "64", "--set", "height=tall"], "expected int, got 'tall'"),
    (["--to", "cylindrical", "--size", "64", "--set", "hfov=400"], "hfov"),
    (["--to", "cylindrical", "--size", "64", "--set", "height"], "expected KEY=VALUE"),
    (["--to", "fisheye", "--size", "64", "--set", "tilt=3"], "takes its settings from --size"),
])
def test_stitch_projection_settings_are_checked(tmp_path, options, message):
    _write_faces(tmp_path, (0,), letters="frbl")
    r = _run(["stitch", "--faces", "renders/x.%04d.{face}.exr", "--frames", "0", *options, "--out", "o.%04d.exr",
              "--no-progress"], tmp_path)
    assert r.exit_code == 2 and message in r.output and "Traceback" not in r.output, r.output
    assert not (tmp_path / "o.0000.exr").exists()
