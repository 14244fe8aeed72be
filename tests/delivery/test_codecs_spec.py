"""The codec table's limits and the deliverables' spec checks: each problem names its field, the limit and a way out."""
from __future__ import annotations

import dataclasses
import pickle
import wave
from fractions import Fraction

import pytest

import delivery
from delivery import DELIVERABLES, MovieDeliverable, SequenceDeliverable
from delivery.codecs import CODECS, Codec, available, codec_problems
from delivery.errors import DeliveryInputError, DeliverySpecError, EncodeError, VerificationError
from delivery.movie import plan_chunks
from delivery.spec import parse_bitrate, parse_rate


def test_the_bundled_ffmpeg_has_every_codec_of_the_issue():
    # PyAV's wheels bundle libx264, libx265, prores_ks, SVT-AV1, VP9, DNxHD and FFV1.
    assert set(available()) == set(CODECS)


def test_h264_above_4096_wide_names_the_limit_and_codecs_that_work():
    (problem,) = codec_problems("h264", 4098, 2048)
    assert "limited to 4096 pixels wide" in problem and "got 4098" in problem
    assert "hevc (up to 8192×8192)" in problem and "would work" in problem


def test_h264_4097_wide_is_too_wide_and_odd():
    problems = codec_problems("h264", 4097, 2048)
    assert any("4096 pixels wide" in p for p in problems)
    assert any("4:2:0" in p and "even" in p and "4097×2048" in p for p in problems)
    # An odd width rules out every 4:2:0 codec too: only 4:4:4 ones are offered.
    assert "hevc" not in problems[0].split(";")[1] and "prores_4444" in problems[0]


def test_8k_dome_master_with_h264_suggests_hevc():
    (problem,) = codec_problems("h264", 8192, 8192)
    assert "4096" in problem and "hevc" in problem
    assert codec_problems("hevc", 8192, 8192) == []
    assert "8192" in codec_problems("hevc", 8194, 8194)[0]


def test_av1_and_vp9_stop_at_their_levels_picture_size():
    (problem,) = codec_problems("av1", 8192, 8192)
    assert "35,651,584 pixels a picture" in problem and "hevc" in problem
    assert codec_problems("av1", 8192, 4320) == []


def test_odd_size_with_420_is_refused_and_444_accepted():
    (problem,) = codec_problems("hevc", 1023, 1024)
    assert "needs an even width and height" in problem and "yuv444p10le" in problem
    assert codec_problems("hevc", 1023, 1023, pix_fmt="yuv444p10le") == []
    assert codec_problems("ffv1", 1023, 1023) == []
    # 4:2:2 needs only an even width.
    assert codec_problems("prores_422hq", 1024, 1023) == []
    assert "even width" in codec_problems("prores_422hq", 1023, 1024)[0]


def test_dnxhr_minimum_size():
    assert "at least 256×120" in codec_problems("dnxhr_hqx", 64, 64)[0]


def test_unknown_codec_lists_known_and_available():
    (problem,) = codec_problems("h265", 64, 64)
    assert "unknown codec 'h265'" in problem and "hevc" in problem and "this FFmpeg build has" in problem
    field, message = MovieDeliverable(name="m", codec="h265").validate()[0]
    assert field == "codec" and "hevc" in message


def test_codec_missing_from_this_build_says_which_it_has(monkeypatch):
    monkeypatch.setitem(CODECS, "rare", Codec("rare", "librare-not-in-ffmpeg", ("yuv420p",), "mp4", 64, 64, "n/a"))
    available.cache_clear()
    try:
        (problem,) = codec_problems("rare", 16, 16)
        assert "has no librare-not-in-ffmpeg encoder" in problem and "it has: h264, hevc" in problem
        assert MovieDeliverable(name="m", codec="rare").validate()[0][0] == "codec"
    finally:
        available.cache_clear()


@pytest.mark.parametrize("fps", [0, -30, "0/1", "abc", "30/0"])
def test_bad_frame_rates(fps):
    problems = dict(MovieDeliverable(name="m", codec="h264", fps=fps).validate())
    assert "fps" in problems


def test_rates_are_exact_fractions():
    assert parse_rate("30000/1001") == Fraction(30000, 1001) and parse_rate(24) == 24
    assert parse_rate(29.97) == parse_rate("2997/100")
    assert MovieDeliverable(name="m", fps="30000/1001").rate().denominator == 1001
    assert MovieDeliverable(name="m", fps=30).gop_frames() == 30
    assert MovieDeliverable(name="m", fps=60, codec="prores_4444").gop_frames() == 1


def test_bitrates():
    assert parse_bitrate("40M") == 40_000_000 and parse_bitrate("800k") == 800_000 and parse_bitrate(5000) == 5000
    assert "bitrate" in dict(MovieDeliverable(name="m", bitrate="fast").validate())
    assert "bitrate" in dict(MovieDeliverable(name="m", bitrate="4M", crf=20).validate())


def test_chunk_must_be_whole_gops():
    problems = dict(MovieDeliverable(name="m", codec="h264", gop=24, chunk=100).validate())
    assert "multiple of the GOP (24 frames)" in problems["chunk"] and "96 or 120" in problems["chunk"]
    assert MovieDeliverable(name="m", codec="h264", gop=24, chunk=96).validate() == []
    assert MovieDeliverable(name="m", codec="ffv1", chunk=7).validate() == []  # intra-only: any length


@pytest.mark.parametrize("fps,gop", [(24, 24), (25, 25), (50, 50), ("30000/1001", 30), (60, 60)])
def test_the_default_chunk_is_whole_gops_at_any_rate(fps, gop):
    movie = MovieDeliverable(name="m", fps=fps)
    assert movie.validate() == [] and movie.gop_frames() == gop and movie.chunk_frames() == 8 * gop
    assert [len(c) for c in plan_chunks(range(20 * gop), movie.chunk, movie.gop_frames())] == [8 * gop, 8 * gop, 4 * gop]


def test_missing_audio_file(tmp_path):
    problems = dict(MovieDeliverable(name="m", audio=str(tmp_path / "score.wav")).validate())
    assert "no such file" in problems["audio"] and "score.wav" in problems["audio"]
    path = tmp_path / "score.wav"
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1), w.setsampwidth(2), w.setframerate(8000), w.writeframes(b"\0\0" * 80)
    assert MovieDeliverable(name="m", audio=str(path)).validate() == []


def test_other_field_checks():
    problems = dict(MovieDeliverable(name="a/b", codec="prores_4444", crf=10, pix_fmt="yuv420p", threads=-1,
                                     check_every=0, views=("L", "R")).validate())
    assert set(problems) == {"name", "crf", "pix_fmt", "threads", "check_every", "views"}
    assert "yuv444p10le" in problems["pix_fmt"] and "stereo" in problems["views"]
    assert "range" in dict(MovieDeliverable(name="m", codec="ffv1", range="limited").validate())
    assert "crf" in dict(MovieDeliverable(name="m", codec="h264", crf=60).validate())


def test_size_problems_use_the_packed_and_scaled_size():
    sbs = MovieDeliverable(name="m", codec="h264", stereo="side_by_side")
    assert sbs.output_size(2048, 2048) == (4096, 2048) and sbs.size_problems(2048, 2048) == []
    assert "4096 pixels wide" in sbs.size_problems(4096, 4096)[0][1]
    scaled = MovieDeliverable(name="m", codec="h264", size=4096)
    assert scaled.output_size(8192, 8192) == (4096, 4096) and scaled.size_problems(8192, 8192) == []
    field, message = MovieDeliverable(name="m", codec="h264").size_problems(8192, 8192)[0]
    assert field == "codec" and "hevc" in message


def test_sequence_checks():
    assert SequenceDeliverable(name="show").validate() == []
    problems = dict(SequenceDeliverable(name="show", size=512, bits=12, pattern="{name}").validate())
    assert "1024 to 8192" in problems["size"] and "bits" in problems and "{frame}" in problems["pattern"]
    assert "pattern" in dict(SequenceDeliverable(name="s", pattern="{name}/{frame}").validate())
    assert "pattern" in dict(SequenceDeliverable(name="s", pattern="{name}_{frame:05d}_{eye}").validate())
    assert "not square" in SequenceDeliverable(name="s", size=2048).size_problems(1920, 1080)[0][1]
    assert SequenceDeliverable(name="s").size_problems(1920, 1080) == []
    assert SequenceDeliverable(name="aurora", format="tiff").filename(12) == "aurora_00012.tif"
    assert SequenceDeliverable(name="s", size=1024, stereo="top_bottom").output_size(4096, 4096) == (1024, 2048)


def test_registry_and_documented_fields():
    assert DELIVERABLES.names() == ("movie", "sequence")
    assert DELIVERABLES["movie"] is MovieDeliverable and DELIVERABLES["sequence"] is SequenceDeliverable
    for cls in (MovieDeliverable, SequenceDeliverable):
        assert cls.__dataclass_params__.frozen
        for f in dataclasses.fields(cls):
            assert f.metadata.get("doc"), f"{cls.__name__}.{f.name} has no doc"
    assert dataclasses.fields(MovieDeliverable)[[f.name for f in dataclasses.fields(MovieDeliverable)].index("audio")] \
        .metadata.get("path") is True


def test_errors_pickle_and_are_not_retryable():
    for exc in (DeliveryInputError("a.wav", "no such file"), DeliverySpecError("fps", "bad"),
                EncodeError("m.mp4", "x"), VerificationError("m.mp4", ["has 29 frames, expected 30"])):
        back = pickle.loads(pickle.dumps(exc))
        assert type(back) is type(exc) and str(back) == str(exc) and back.retryable is False
    assert isinstance(DeliverySpecError("f", "m"), ValueError)


def test_importing_delivery_loads_no_media_library():
    import subprocess
    import sys

    code = ("import sys, delivery; d = delivery.DELIVERABLES['movie'](name='m', codec='h264'); "
            "print('av' in sys.modules, 'OpenImageIO' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]
    assert "plan_chunks" in dir(delivery)


def test_every_public_name_resolves():
    for name in delivery.__all__:
        assert getattr(delivery, name) is not None, name
