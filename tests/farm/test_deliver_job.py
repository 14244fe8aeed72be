"""A tiny dome job that ends with an HEVC movie (with audio), a ProRes master and a PNG sequence,
run with `farm run` on a real LocalCluster (2 workers); then resumed after an edit that moves the
frames of one chunk, given a deliverable that cannot pass its verification, and refused bad specs.

Every deliverable is decoded here with PyAV / read back with the project's image reader: frame
count, size, codec and pixel format are checked against what the spec asked, not against the
code's own report.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import struct
import subprocess
import sys
import wave
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

SPEC = """\
name: tiny
output: out
frames: 0-5
terrain:
  fbm: {seed: 3, size: 65, cell: 30, height: 600}
camera:
  keyframes:
    - {frame: 0, position: [200, 150, 900], heading: 40, pitch: 0}
    - {frame: 3, position: [500, 400, 880], heading: 50, pitch: 0}
    - {frame: 5, position: [700, 600, 860], heading: 60, pitch: 0}
  interpolation: linear
view:
  fisheye: {size: 128, face_size: 64, aperture: 180, tilt: 30}
render:
  engine: builtin
  format: exr
cluster:
  local: {workers: 2, threads: 1}
deliver:
  - movie: {name: show, codec: hevc, fps: 30, gop: 3, chunk: 3, audio: tone.wav}
  - movie: {name: master, codec: prores_4444, fps: 30, chunk: 2}
  - sequence: {name: dome, format: png}
"""


def _tone(path: Path, seconds: float, rate: int = 48000) -> None:
    """A 440 Hz stereo WAV (stdlib wave)."""
    n = int(seconds * rate)
    with wave.open(str(path), "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(b"".join(struct.pack("<hh", v, v) for v in
                               (int(8000 * math.sin(2 * math.pi * 440 * i / rate)) for i in range(n))))


def farm_run(work: Path, spec: str = "job.yaml") -> subprocess.CompletedProcess:
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    return subprocess.run(["farm", "run", spec, "--no-progress"], cwd=work, capture_output=True, text=True,
                          timeout=600, env=env)


def last_run(out: Path, job: str = "tiny") -> tuple[set[str], dict]:
    """(ids done in the latest run, every task's last Done or Failed event) from the job's journal."""
    from farm import Journal
    from farm.events import Done, Failed, RunStarted
    from farm.layout import state_dir

    events = list(Journal(state_dir(str(out), job)).events())
    start = max(i for i, e in enumerate(events) if isinstance(e, RunStarted))
    done = {e.task for e in events[start:] if isinstance(e, Done)}
    last = {e.task: e for e in events if isinstance(e, (Done, Failed))}
    return done, last


def probe(path: Path) -> dict:
    import av

    with av.open(str(path)) as c:
        v = c.streams.video[0]
        frames = [f for f in c.decode(v)]
        info = {"codec": v.codec_context.name, "size": (v.codec_context.width, v.codec_context.height),
                "pix_fmt": v.codec_context.pix_fmt, "frames": len(frames), "rate": v.average_rate,
                "audio": None}
    with av.open(str(path)) as c:
        if c.streams.audio:
            a = c.streams.audio[0]
            info["audio"] = sum(f.samples for f in c.decode(a)) / a.rate
    return info


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    work = tmp_path_factory.mktemp("deliver")
    (work / "job.yaml").write_text(SPEC)
    _tone(work / "tone.wav", 0.25)  # longer than the 6-frame picture (0.2 s): trimmed, with a warning
    run = farm_run(work)
    assert run.returncode == 0, run.stdout + run.stderr
    return work, run


def test_the_job_ends_with_three_verified_deliverables(job):
    work, run = job
    out = work / "out"
    for where in ("deliver/show.mp4", "deliver/master.mov", "deliver/dome/"):
        assert f"delivered: {out / where}" in run.stdout, run.stdout
    show = probe(out / "deliver" / "show.mp4")
    assert show["codec"] == "hevc" and show["size"] == (128, 128) and show["frames"] == 6
    assert show["pix_fmt"] == "yuv420p10le" and show["rate"] == 30
    assert show["audio"] == pytest.approx(0.2, abs=0.03)  # trimmed to the picture
    master = probe(out / "deliver" / "master.mov")
    assert master["codec"] == "prores" and master["size"] == (128, 128) and master["frames"] == 6
    assert master["pix_fmt"].startswith("yuv444p1") and master["audio"] is None
    from projections import read_image

    files = sorted((out / "deliver" / "dome").iterdir())
    assert [f.name for f in files] == [f"dome_{n:05d}.png" for n in range(6)]
    for f in files:
        img = read_image(str(f), dtype=np.uint8)
        assert img.pixels.shape == (128, 128, 3) and img.pixels.dtype == np.uint8 and img.pixels.max() > img.pixels.min()
    done, last = last_run(out)
    assert {"qc.show", "qc.master", "qc.dome", "deliver.show", "deliver.master", "deliver.dome"} <= done
    assert {t for t in done if t.startswith("encode.")} == {"encode.show.000", "encode.show.001",
                                                          "encode.master.000", "encode.master.001", "encode.master.002"}
    for name in ("show", "master"):
        report = last[f"deliver.{name}"].meta["verify"]
        assert report["ok"] and report["frames"] == report["expected_frames"] == 6, report
    assert any("audio" in w for w in last["deliver.show"].meta.get("warnings", ())), last["deliver.show"].meta
    assert last["qc.show"].meta["qc"]["passed"]


def test_farm_verify_checks_the_deliverables_too(job):
    from farm.cli import cli

    work, _ = job
    res = CliRunner().invoke(cli, ["verify", str(work / "out")])
    assert res.exit_code == 0 and re.search(r"all \d+ outputs verify", res.output), res.output
    n = int(re.search(r"all (\d+) outputs", res.output).group(1))
    assert n == 6 + 3 + 2 + 6  # frames, qc reports, two movies, the sequence's files


def test_a_resume_re_encodes_only_the_chunk_whose_frames_changed(job, tmp_path):
    work, _ = job
    again = tmp_path / "again"
    shutil.copytree(work, again, symlinks=True)
    chunks = again / "out" / "deliver" / ".chunks"
    kept = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in chunks.rglob("*.m*")}
    spec = again / "job.yaml"
    spec.write_text(spec.read_text().replace("heading: 60", "heading: 75"))  # frames 4 and 5 turn
    run = farm_run(again)
    assert run.returncode == 0, run.stdout + run.stderr
    done, _ = last_run(again / "out")
    assert {t for t in done if t.startswith(("encode.", "assemble."))} == {
        "encode.show.001", "encode.master.002", "assemble.0004", "assemble.0005"}
    assert {"deliver.show", "deliver.master", "deliver.dome"} <= done
    for p, (mtime, data) in kept.items():
        if p.name in ("show.001.mp4", "master.002.mov"):
            assert p.read_bytes() != data
        else:
            assert p.stat().st_mtime_ns == mtime and p.read_bytes() == data, p
    assert probe(again / "out" / "deliver" / "show.mp4")["frames"] == 6
    assert probe(again / "out" / "deliver" / "master.mov")["frames"] == 6


def test_a_movie_failing_verification_is_not_left_under_its_name(job, tmp_path):
    """A PSNR floor no lossy encode reaches: the joined movie decodes, but fails its check."""
    from projections.files import stale_temporaries

    work, _ = job
    again = tmp_path / "bad"
    shutil.copytree(work, again, symlinks=True)
    spec = again / "job.yaml"
    spec.write_text(spec.read_text() + "  - movie: {name: strict, codec: h264, gop: 2, chunk: 2, min_psnr: 99}\n")
    run = farm_run(again)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "not delivered: strict (failed" in run.stdout, run.stdout
    assert re.search(r"failed: deliver\.strict: .*failed verification.*below the floor of 99 dB", run.stderr), run.stderr
    out = again / "out"
    assert not (out / "deliver" / "strict.mp4").exists()
    assert not any(p.name.startswith(".strict.mp4") for p in (out / "deliver").iterdir())
    assert not stale_temporaries(out, older_than=0)
    done, last = last_run(out)
    assert {t for t in done if t.startswith("encode.")} == {"encode.strict.000", "encode.strict.001", "encode.strict.002"}
    assert last["deliver.strict"].final and not last["deliver.strict"].retryable
    assert probe(out / "deliver" / "show.mp4")["frames"] == 6  # the others are still there


@pytest.mark.parametrize("item, path, words", [
    ("movie: {name: m, codec: hevc, audio: nowhere.wav}", "deliver[3].movie.audio", ("no such file", "nowhere.wav")),
    ("movie: {name: m, codec: x266}", "deliver[3].movie.codec", ("unknown codec 'x266'", "hevc")),
    ("movie: {name: m, codec: hevc, fps: 0}", "deliver[3].movie.fps", ("positive",)),
    ("movie: {name: m, codec: h264, views: [L]}", "deliver[3].movie.views", ("no view 'L'",)),
])
def test_bad_deliverables_stop_farm_run_before_anything_renders(tmp_path, item, path, words):
    from farm.cli import cli

    text = SPEC + f"  - {item}\n"
    (tmp_path / "job.yaml").write_text(text)
    line = len(text.splitlines())
    res = CliRunner().invoke(cli, ["run", str(tmp_path / "job.yaml"), "--no-progress"])
    assert res.exit_code == 2 and "Traceback" not in res.output, res.output
    match = re.search(rf"^\s*{re.escape(path)}: (.*)\(\S*job\.yaml:{line}\)$", res.output, re.M)
    assert match and all(w in match.group(1) for w in words), res.output
    assert not (tmp_path / "out").exists()  # nothing rendered, nothing written


STEREO = """\
name: pair
output: out
frames: 0-3
terrain:
  fbm: {seed: 3, size: 65, cell: 30, height: 600}
camera:
  keyframes:
    - {frame: 0, position: [200, 150, 1100], heading: 40, pitch: -25, fov: 70}
    - {frame: 3, position: [1200, 900, 1000], heading: 60, pitch: -20, fov: 70}
view:
  stereo: {width: 64, height: 48, eye_separation: 80, zero_parallax: 1500}
render:
  format: png
cluster:
  local: {workers: 2, threads: 1}
deliver:
  - movie: {name: sbs, codec: h264, stereo: side_by_side, gop: 4, chunk: 4, colour: srgb}
  - sequence: {name: tb, stereo: top_bottom, format: tiff, bits: 16}
qc: {flicker: 1.0}   # four frames of a turning camera: their light changes for real
"""


def test_a_stereo_pair_is_packed_left_eye_left_and_on_top(tmp_path):
    from delivery.verify import psnr
    from projections import read_image

    (tmp_path / "job.yaml").write_text(STEREO)
    run = farm_run(tmp_path)
    assert run.returncode == 0, run.stdout + run.stderr
    out = tmp_path / "out"
    eyes = {e: read_image(str(out / f"pair.0002.{e}.png"), dtype=np.uint8).pixels[..., :3] for e in "LR"}
    assert psnr(eyes["L"], eyes["R"]) < 30  # the eyes differ, so a swap would show
    tb = read_image(str(out / "deliver" / "tb" / "tb_00002.tif"), dtype=np.uint16).pixels
    assert tb.shape == (96, 64, 3) and tb.dtype == np.uint16
    assert np.array_equal(tb[:48], eyes["L"].astype(np.uint16) * 257)  # 8-bit sources, exactly, left on top
    assert np.array_equal(tb[48:], eyes["R"].astype(np.uint16) * 257)
    import av

    with av.open(str(out / "deliver" / "sbs.mp4")) as c:
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(c.streams.video[0])]
    assert len(frames) == 4 and frames[2].shape == (48, 128, 3)
    left, right = frames[2][:, :64], frames[2][:, 64:]
    # the decoder's own YUV → RGB is not the encoder's inverse to the code value: compare which eye is nearer
    assert psnr(left, eyes["L"]) > psnr(left, eyes["R"]) + 3
    assert psnr(right, eyes["R"]) > psnr(right, eyes["L"]) + 3


def test_qc_requeue_from_the_spec_renders_a_failing_frame_twice_then_blocks_its_deliverable(tmp_path):
    """qc: {requeue: true} reaches the assembly tasks through the plan: a dome master whose every pixel
    counts as clipped fails its frame check, is assembled once more, then fails for good."""
    from farm.events import Failed

    text = SPEC.replace("frames: 0-5", "frames: 0-1")
    text = text[:text.index("deliver:")] + ("deliver:\n  - sequence: {name: dome, format: png}\n"
                                           "qc: {requeue: true, clip_level: 0.0, clipped_share: 0.0}\n")
    (tmp_path / "job.yaml").write_text(text)
    run = farm_run(tmp_path)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "not delivered: dome (blocked" in run.stdout, run.stdout
    from farm import Journal
    from farm.layout import state_dir

    failures = [e for e in Journal(state_dir(str(tmp_path / "out"), "tiny")).events()
                if isinstance(e, Failed) and e.task == "assemble.0000"]
    assert [(e.attempt, e.retryable, e.final) for e in failures] == [(1, True, False), (2, False, True)], failures
    assert "clipped" in failures[0].error
    assert not (tmp_path / "out" / "deliver" / "dome").exists()
