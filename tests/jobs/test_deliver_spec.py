"""The ``deliver:`` and ``qc:`` sections: what the spec accepts and refuses, and the tasks the planner makes.

Refusals are checked as ``farm validate`` prints them (YAML path, file and line, exit 2); the plan's
shape is checked against the frames and chunks worked out by hand; fingerprints are checked by
editing one keyframe of a linear path, which moves only the frames after the keyframe before it.
"""
from __future__ import annotations

import re

import pytest
from click.testing import CliRunner

from farm.cli import cli
from farm.renderers import RENDERERS
from jobs import parse_spec, plan
from jobs.graph import fingerprints

BASE = """\
name: dome
output: out
frames: 0-5
terrain:
  fbm: {seed: 1, size: 65, cell: 30, height: 500}
camera:
  keyframes:
    - {frame: 0, position: [100, 100, 900], heading: 0, pitch: 0}
    - {frame: 3, position: [130, 140, 900], heading: 30, pitch: 0}
    - {frame: 5, position: [160, 180, 900], heading: 60, pitch: 0}
  interpolation: linear
view:
  fisheye: {size: 128, face_size: 64, aperture: 180, tilt: 0}
"""

DELIVER = """\
deliver:
  - movie: {name: show, codec: hevc, fps: 30, gop: 2, chunk: 2}
  - movie: {name: master, codec: prores_4444, fps: 30, chunk: 3}
  - sequence: {name: seq, format: png}
"""


def load(tmp_path, text):
    path = tmp_path / "job.yaml"
    path.write_text(text)
    return parse_spec(text, str(path), RENDERERS)


def validate(tmp_path, text) -> tuple[int, str, list[str]]:
    path = tmp_path / "job.yaml"
    path.write_text(text)
    res = CliRunner().invoke(cli, ["validate", str(path)])
    return res.exit_code, res.output, text.splitlines()


def line_of(lines: list[str], needle: str) -> int:
    return next(i for i, t in enumerate(lines, 1) if needle in t)


def assert_problem(output: str, path: str, line: int, *words: str) -> None:
    match = re.search(rf"^{re.escape(path)}: (.*)\(\S*job\.yaml:{line}\)$", output, re.M)
    assert match, (path, line, output)
    for w in words:
        assert w in match.group(1), (w, match.group(1))


# -- accepted ------------------------------------------------------------------------------------
def test_deliverables_are_built_from_their_registry(tmp_path):
    from delivery import MovieDeliverable, SequenceDeliverable
    from delivery.qc import QcSettings

    spec = load(tmp_path, BASE + DELIVER + "qc: {flicker: 0.1}\n")
    assert [k for k, _ in spec.deliver] == ["movie", "movie", "sequence"]
    show, master, seq = (d for _, d in spec.deliver)
    assert isinstance(show, MovieDeliverable) and show.codec == "hevc" and show.gop == 2 and show.chunk == 2
    assert isinstance(master, MovieDeliverable) and master.codec == "prores_4444"
    assert isinstance(seq, SequenceDeliverable) and seq.format == "png"
    assert spec.qc == QcSettings(flicker=0.1)


def test_a_job_without_deliver_plans_as_before(tmp_path):
    spec = load(tmp_path, BASE)
    assert spec.deliver == () and spec.qc is None
    assert set(plan(spec).counts()) == {"terrain", "render", "assemble"}


# -- the plan ------------------------------------------------------------------------------------
def test_each_deliverable_depends_on_exactly_its_frames(tmp_path):
    g = plan(load(tmp_path, BASE + DELIVER))
    by = g.by_id()
    frames = tuple(f"assemble.{f:04d}" for f in range(6))
    assert g.counts() == {"terrain": 1, "render": 30, "assemble": 6, "qc": 3, "encode": 5, "deliver": 3}
    # qc over every frame of the deliverable; its report is a final output
    qc = by["qc.show"]
    assert qc.deps == frames and qc.inputs == tuple(f"dome.{f:04d}.exr" for f in range(6))
    assert qc.outputs == ("qc/show.json",)
    # hevc, gop 2, chunk 2: frames 0-1, 2-3, 4-5; each chunk waits for qc but is made of its own frames
    for n, pair in enumerate([(0, 1), (2, 3), (4, 5)]):
        enc = by[f"encode.show.{n:03d}"]
        assert enc.deps == ("qc.show", *(f"assemble.{f:04d}" for f in pair)) and enc.order_only == ("qc.show",)
        assert enc.inputs == tuple(f"dome.{f:04d}.exr" for f in pair)
        assert enc.outputs == (f"deliver/.chunks/show/show.{n:03d}.mp4",) and enc.intermediate
        assert enc.params["frames"] == pair and enc.params["first"] == 2 * n
    # prores is intra-only: chunks of 3 frames
    assert [by[f"encode.master.{n:03d}"].params["frames"] for n in range(2)] == [(0, 1, 2), (3, 4, 5)]
    assert by["encode.master.000"].outputs == ("deliver/.chunks/master/master.000.mov",)
    d = by["deliver.show"]
    assert d.deps[:3] == ("encode.show.000", "encode.show.001", "encode.show.002") and set(d.deps[3:]) == set(frames)
    assert d.outputs == ("deliver/show.mp4",) and not d.intermediate and d.params["chunks"] == 3
    assert d.inputs[:3] == tuple(f"deliver/.chunks/show/show.{n:03d}.mp4" for n in range(3))
    assert by["deliver.master"].outputs == ("deliver/master.mov",)
    seq = by["deliver.seq"]
    assert seq.outputs == tuple(f"deliver/seq/seq_{n:05d}.png" for n in range(6)) and seq.expect == (128, 128)
    assert seq.deps == ("qc.seq", *frames) and "encode" not in {by[x].kind for x in seq.deps}


def test_a_sequence_numbered_by_frame_and_a_mono_job(tmp_path):
    text = BASE.replace("frames: 0-5", "frames: 10-15").replace("{frame: 0,", "{frame: 10,") \
        .replace("{frame: 3,", "{frame: 13,").replace("{frame: 5,", "{frame: 15,") \
        .replace("fisheye: {size: 128, face_size: 64, aperture: 180, tilt: 0}", "mono: {width: 64, height: 48}")
    g = plan(load(tmp_path, text + "deliver:\n  - sequence: {name: s, number_from: frame, pattern: 'x.{frame:04d}'}\n"
                                   "  - movie: {name: m, codec: h264, gop: 3, chunk: 3}\n"))
    by = g.by_id()
    assert by["deliver.s"].outputs == tuple(f"deliver/s/x.{f:04d}.png" for f in range(10, 16))
    assert by["qc.s"].deps == tuple(f"render.{f:04d}.main" for f in range(10, 16))  # the render is the frame
    assert by["encode.m.001"].deps == ("qc.m", "render.0013.main", "render.0014.main", "render.0015.main")


def test_a_stereo_pair_packed_side_by_side_reads_both_eyes(tmp_path):
    text = BASE.replace("fisheye: {size: 128, face_size: 64, aperture: 180, tilt: 0}",
                        "stereo: {width: 64, height: 48, fov: 60}")
    g = plan(load(tmp_path, text + "deliver:\n  - movie: {name: sbs, codec: h264, stereo: side_by_side, gop: 2, chunk: 2}\n"))
    enc = g.by_id()["encode.sbs.000"]
    assert enc.params["views"] == ("L", "R")
    assert enc.inputs == ("dome.0000.L.exr", "dome.0000.R.exr", "dome.0001.L.exr", "dome.0001.R.exr")
    assert enc.deps == ("qc.sbs", "assemble.0000", "assemble.0001")


def test_a_changed_keyframe_changes_only_the_chunks_of_the_frames_it_moves(tmp_path):
    """Linear path, keys at 0, 3, 5: a new heading at 5 moves frames 4 and 5 only (frame 3 is a key)."""
    before = fingerprints(plan(load(tmp_path, BASE + DELIVER)))
    after = fingerprints(plan(load(tmp_path, BASE.replace("heading: 60", "heading: 90") + DELIVER)))
    changed = {t for t in before if before[t] != after[t]}
    assert {t for t in changed if t.startswith("encode.")} == {"encode.show.002", "encode.master.001"}
    assert {t for t in changed if t.startswith("assemble.")} == {"assemble.0004", "assemble.0005"}
    assert {"qc.show", "deliver.show", "deliver.master", "deliver.seq"} <= changed


def test_qc_settings_reach_the_frame_tasks_only_with_requeue(tmp_path):
    quiet = plan(load(tmp_path, BASE + DELIVER + "qc: {flicker: 0.2}\n"))
    assert "qc" not in quiet.by_id()["assemble.0000"].params
    assert fingerprints(quiet)["assemble.0000"] == fingerprints(plan(load(tmp_path, BASE + DELIVER)))["assemble.0000"]
    loud = plan(load(tmp_path, BASE + DELIVER + "qc: {requeue: true}\n"))
    assert loud.by_id()["assemble.0000"].params["qc"].requeue
    assert loud.by_id()["qc.show"].params["qc"].requeue


# -- refused at validate time ----------------------------------------------------------------------
def test_unknown_kind_and_duplicate_names(tmp_path):
    text = BASE + "deliver:\n  - movi: {name: a}\n  - movie: {name: b, codec: h264}\n  - movie: {name: b, codec: hevc}\n"
    code, out, lines = validate(tmp_path, text)
    assert code == 2 and "Traceback" not in out
    assert_problem(out, "deliver[0].movi", line_of(lines, "movi:"), "unknown deliverable 'movi'", "did you mean 'movie'")
    assert_problem(out, "deliver[2].movie.name", line_of(lines, "codec: hevc"), "deliver[1] is also named 'b'")


@pytest.mark.parametrize("item, path, needle, words", [
    ("movie: {name: m, codec: h265}", "deliver[0].movie.codec", "h265", ("unknown codec 'h265'", "hevc")),
    ("movie: {name: m, codec: hevc, fps: 0}", "deliver[0].movie.fps", "fps: 0", ("positive",)),
    ("movie: {name: m, audio: missing.wav}", "deliver[0].movie.audio", "missing.wav", ("no such file", "missing.wav")),
    ("movie: {name: m, codec: hevc, gop: 4, chunk: 6}", "deliver[0].movie.chunk", "chunk: 6", ("multiple of the GOP",)),
    ("movie: {name: m, views: [L]}", "deliver[0].movie.views", "views: [L]", ("no view 'L'", "fisheye")),
    ("movie: {name: m, stereo: side_by_side}", "deliver[0].movie.stereo", "side_by_side", ("needs a stereo job",)),
    ("sequence: {name: s, format: gif}", "deliver[0].sequence.format", "gif", ("'png'",)),
])
def test_each_problem_is_at_its_yaml_path_and_line(tmp_path, item, path, needle, words):
    code, out, lines = validate(tmp_path, BASE + f"deliver:\n  - {item}\n")
    assert code == 2 and "Traceback" not in out, out
    assert_problem(out, path, line_of(lines, needle), *words)


def test_codec_level_limits_name_the_limit_and_a_codec_that_works(tmp_path):
    text = BASE.replace("size: 128, face_size: 64", "size: 8192, face_size: 64") + "deliver:\n  - movie: {name: m, codec: h264}\n"
    code, out, lines = validate(tmp_path, text)
    assert code == 2
    assert_problem(out, "deliver[0].movie.codec", line_of(lines, "codec: h264"), "4096", "8192", "hevc")


def test_odd_size_with_420_chroma_is_refused(tmp_path):
    text = BASE.replace("size: 128, face_size: 64", "size: 127, face_size: 64") + "deliver:\n  - movie: {name: m, codec: h264}\n"
    code, out, lines = validate(tmp_path, text)
    assert code == 2 and re.search(r"^deliver\[0\]\.movie\.codec: .*127", out, re.M), out


def test_a_stereo_job_needs_a_packing_or_one_eye(tmp_path):
    text = BASE.replace("fisheye: {size: 128, face_size: 64, aperture: 180, tilt: 0}", "stereo: {width: 64, height: 48}")
    code, out, lines = validate(tmp_path, text + "deliver:\n  - movie: {name: m, codec: h264}\n")
    assert code == 2
    assert_problem(out, "deliver[0].movie.views", line_of(lines, "name: m"), "stereo pair", "side_by_side")
    code, out, _ = validate(tmp_path, text + "deliver:\n  - movie: {name: m, codec: h264, views: [L]}\n")
    assert code == 0, out


def test_a_codec_this_build_lacks_is_named_with_what_it_has(tmp_path, monkeypatch):
    """The bundled FFmpeg has every encoder the table names, so one is taken out of PyAV's list here."""
    import av

    from delivery.codecs import available

    monkeypatch.setattr(av, "codecs_available", set(av.codecs_available) - {"libsvtav1"})
    available.cache_clear()  # it asks PyAV once per process
    try:
        code, out, lines = validate(tmp_path, BASE + "deliver:\n  - movie: {name: m, codec: av1}\n")
    finally:
        monkeypatch.undo()
        available.cache_clear()
    assert code == 2
    assert_problem(out, "deliver[0].movie.codec", line_of(lines, "codec: av1"), "no libsvtav1 encoder", "hevc")


def test_valid_spec_lists_its_deliverables(tmp_path):
    code, out, _ = validate(tmp_path, BASE + DELIVER)
    assert code == 0, out
    assert "delivers show: hevc movie" in out and "delivers seq: png sequence" in out


def test_a_bad_qc_section_is_a_problem(tmp_path):
    code, out, lines = validate(tmp_path, BASE + DELIVER + "qc: {flicker: -1, requeu: true}\n")
    assert code == 2
    assert re.search(r"^qc\.flicker: .*>= 0", out, re.M) and re.search(r"^qc\.requeu: .*did you mean 'requeue'", out, re.M), out


def test_frames_without_colour_cannot_be_delivered(tmp_path):
    text = BASE + "render:\n  format: exr\n  passes: [depth]\n" + "deliver:\n  - movie: {name: m, codec: hevc}\n"
    code, out, lines = validate(tmp_path, text)
    assert code == 2
    assert_problem(out, "deliver[0].movie", line_of(lines, "name: m"), "no colour", "rgb pass")


def test_every_problem_of_several_deliverables_is_reported_at_once(tmp_path):
    """A duplicate name does not hide the size check of the others (each item is checked on its own)."""
    text = BASE.replace("size: 128, face_size: 64", "size: 8192, face_size: 64") + (
        "deliver:\n  - movie: {name: a, codec: h264}\n  - movie: {name: b, fps: 0}\n  - sequence: {name: a}\n")
    code, out, lines = validate(tmp_path, text)
    assert code == 2
    assert_problem(out, "deliver[0].movie.codec", line_of(lines, "name: a, codec"), "4096")
    assert_problem(out, "deliver[1].movie.fps", line_of(lines, "fps: 0"), "positive")
    assert_problem(out, "deliver[2].sequence.name", line_of(lines, "sequence:"), "also named 'a'")


# -- docs/delivery.md ------------------------------------------------------------------------------
def _doc_blocks(lang: str) -> list[str]:
    from pathlib import Path

    out, current, inside = [], [], None
    for line in (Path(__file__).resolve().parents[2] / "docs" / "delivery.md").read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            if inside is None:
                inside, current = line[3:].strip(), []
            else:
                if inside == lang:
                    out.append("\n".join(current) + "\n")
                inside = None
        elif inside is not None:
            current.append(line)
    return out


def test_the_docs_example_section_is_the_dome_examples():
    from pathlib import Path

    example = (Path(__file__).resolve().parents[2] / "examples" / "dome.yaml").read_text(encoding="utf-8")
    assert _doc_blocks("yaml")[0] == example[example.index("deliver:"):]


def test_the_docs_refusals_are_what_farm_validate_prints(tmp_path, monkeypatch):
    """docs/delivery.md: examples/dome.yaml with size 8192 and the doc's bad deliver: section."""
    from pathlib import Path

    example = (Path(__file__).resolve().parents[2] / "examples" / "dome.yaml").read_text(encoding="utf-8")
    bad = next(b for b in _doc_blocks("yaml") if "score.wav" in b)
    (tmp_path / "examples").mkdir()
    spec = tmp_path / "examples" / "dome.yaml"
    spec.write_text(example[:example.index("deliver:")].replace("size: 1024,", "size: 8192,") + bad)
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, ["validate", "examples/dome.yaml"])
    assert res.exit_code == 2
    shown = next(b for b in _doc_blocks("") if "problems in" in b)
    assert res.output.replace(f"{tmp_path}/", "") == shown, res.output


def test_audio_and_verification_settings_re_join_without_re_encoding(tmp_path):
    (tmp_path / "a.wav").write_bytes(b"RIFF")  # exists; its content is the join's business
    (tmp_path / "b.wav").write_bytes(b"RIFF")
    item = "deliver:\n  - movie: {name: m, codec: hevc, gop: 3, chunk: 3, audio: %s, min_psnr: %s}\n"
    one = plan(load(tmp_path, BASE + item % ("a.wav", 30)))
    two = plan(load(tmp_path, BASE + item % ("b.wav", 40)))
    f1, f2 = fingerprints(one), fingerprints(two)
    assert f1["encode.m.000"] == f2["encode.m.000"] and f1["encode.m.001"] == f2["encode.m.001"]
    assert f1["deliver.m"] != f2["deliver.m"]
    assert one.by_id()["encode.m.000"].params["deliverable"].audio is None
    deliver = one.by_id()["deliver.m"]
    assert deliver.params["deliverable"].audio == str(tmp_path / "a.wav") and deliver.inputs[-1] == str(tmp_path / "a.wav")


def test_default_chunks_are_whole_gops_and_ffv1_chunks_wait_in_nut(tmp_path):
    text = BASE.replace("frames: 0-5", "frames: 0-99").replace("{frame: 5,", "{frame: 99,")
    g = plan(load(tmp_path, text + "deliver:\n  - movie: {name: m, codec: hevc, fps: 25}\n"
                                   "  - movie: {name: a, codec: ffv1, chunk: 40}\n"))
    chunks = [t for t in g if t.id.startswith("encode.m.")]
    assert [len(t.params["frames"]) for t in chunks] == [100]  # 8 GOPs of 25 frames hold all 100
    archive = [t for t in g if t.id.startswith("encode.a.")]
    assert [t.params["frames"][0] for t in archive] == [0, 40, 80]
    assert archive[0].outputs == ("deliver/.chunks/a/a.000.nut",) and g.by_id()["deliver.a"].outputs == ("deliver/a.mkv",)


def test_a_spec_built_in_code_with_a_view_the_job_lacks_is_refused_by_the_planner(tmp_path):
    import dataclasses

    from jobs import SpecValidationError

    spec = load(tmp_path, BASE + DELIVER)
    kind, movie = spec.deliver[0]
    bad = dataclasses.replace(spec, deliver=((kind, dataclasses.replace(movie, views=("L",))),))
    with pytest.raises(SpecValidationError, match=r"deliver\[0\]\.movie\.views: the job makes no view 'L'"):
        plan(bad)
