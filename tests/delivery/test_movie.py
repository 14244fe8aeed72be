"""Real encodes of small synthetic frames: every codec, chunk joins, seeking, audio, and verification failures."""
from __future__ import annotations

import glob
import json
import math
import os
import shutil
import subprocess
import warnings
import wave
from fractions import Fraction

import av
import numpy as np
import pytest

from delivery import (CODECS, MovieDeliverable, available, encode_chunk, encode_movie, join_chunks, plan_chunks,
                      verify_movie)
from delivery.errors import DeliveryInputError, DeliverySpecError, DeliveryWarning, EncodeError, VerificationError
from delivery.spec import Chunk
from projections.files import TEMP_MARK
from projections.imageio import read_image


def _movie(codec: str, **kw) -> MovieDeliverable:
    kw.setdefault("chunk", 10 if not CODECS[codec].intra_only else 7)
    if not CODECS[codec].intra_only:
        kw.setdefault("gop", 5)
    return MovieDeliverable(name=f"m_{codec}", codec=codec, **kw)


def _decoded(path: str) -> tuple[list[int], list[bool], Fraction]:
    """(pts of each decoded frame, key-frame flags of the packets, time base)."""
    with av.open(path) as c:
        s = c.streams.video[0]
        keys = [p.is_keyframe for p in c.demux(s) if p.size]
    with av.open(path) as c:
        s = c.streams.video[0]
        pts = [f.pts for f in c.decode(s)]
        return pts, keys, s.time_base


def _ffprobe(path: str) -> dict:
    out = subprocess.run(["ffprobe", "-v", "error", "-show_streams", "-of", "json", path], capture_output=True,
                         text=True, check=True).stdout
    return json.loads(out)["streams"]


def _temporaries(folder) -> list[str]:
    return [p for p in glob.glob(os.path.join(str(folder), "**", ".*"), recursive=True) if TEMP_MARK in p]


# ---------------------------------------------------------------- every codec

@pytest.mark.parametrize("codec", sorted(CODECS))
def test_each_codec_encodes_and_verifies(codec, png_frames, wide_frames, tmp_path):
    if codec not in available():
        pytest.skip(f"this FFmpeg build has no {CODECS[codec].encoder}")
    frames = wide_frames if CODECS[codec].min_width > 64 else png_frames
    movie = _movie(codec)
    out = tmp_path / movie.filename()
    result = encode_movie(frames, out, movie)
    report = result.report
    assert report.ok, report.problems
    assert result.frames == report.frames == len(frames)
    assert result.duration == Fraction(len(frames), 30)
    assert out.exists() and not _temporaries(tmp_path)
    floor = {"h264": 35, "hevc": 35, "av1": 35, "vp9": 35, "prores_4444": 45, "prores_422hq": 45}.get(codec, 40)
    scores = [v for _, v in report.psnr]
    assert len(scores) == len(range(0, len(frames), movie.check_every)) + (1 if (len(frames) - 1) % 10 else 0)
    if CODECS[codec].lossless:
        assert all(math.isinf(v) for v in scores)
    else:
        assert min(scores) >= floor
    pts, keys, tb = _decoded(str(out))
    assert len(pts) == len(frames)  # each frame at i/30 s, to the nearest tick (Matroska counts milliseconds)
    assert all(abs(Fraction(p) * tb - Fraction(i, 30)) <= tb / 2 for i, p in enumerate(pts))
    if shutil.which("ffprobe"):
        (video,) = [s for s in _ffprobe(str(out)) if s["codec_type"] == "video"]
        rgb = CODECS[codec].lossless
        assert video["color_primaries"] == "bt709" and video["color_transfer"] == "bt709"
        assert video["color_space"] == ("gbr" if rgb else "bt709")
        assert video["color_range"] == ("pc" if rgb else "tv")
        assert (video["width"], video["height"]) == (report.width, report.height)


def test_ffprobe_sees_the_range_and_transfer_asked(png_frames, tmp_path):
    if not shutil.which("ffprobe"):
        pytest.skip("no ffprobe to cross-check with")
    movie = _movie("h264", colour="srgb", range="full")
    out = tmp_path / movie.filename()
    assert encode_movie(png_frames[:10], out, movie).report.ok
    (video,) = _ffprobe(str(out))
    assert (video["color_range"], video["color_transfer"], video["color_space"], video["pix_fmt"]) == \
        ("pc", "iec61966-2-1", "bt709", "yuvj420p")  # ffprobe names full-range 4:2:0 yuvj420p


# ---------------------------------------------------------------- chunks

def test_plan_chunks_is_gop_aligned_and_covers_every_frame_once():
    chunks = plan_chunks(range(1, 101), 48, 24)
    assert [c.frames[0] for c in chunks] == [1, 49, 97] and [c.start for c in chunks] == [0, 48, 96]
    assert sum(len(c) for c in chunks) == 100 and all(c.start % 24 == 0 for c in chunks)
    assert [len(c) for c in plan_chunks(range(100), 50, 24)] == [72, 28]  # 50 rounds up to three GOPs of 24
    assert plan_chunks([], 10, 5) == () and chunks[1].name == "001"


@pytest.mark.parametrize("codec", ["hevc", "h264", "prores_422hq"])
def test_joined_chunks_equal_a_one_pass_encode(codec, png_frames, tmp_path):
    chunked = _movie(codec, chunk=10)
    one = _movie(codec, chunk=30 if not CODECS[codec].intra_only else 30)
    a = encode_movie(png_frames, tmp_path / f"chunked.{chunked.container()}", chunked)
    b = encode_movie(png_frames, tmp_path / f"one.{one.container()}", one)
    assert a.report.ok and b.report.ok
    pa, ka, ta = _decoded(a.path)
    pb, kb, tb = _decoded(b.path)
    assert [Fraction(p) * ta for p in pa] == [Fraction(p) * tb for p in pb]
    assert ka == kb  # the same closed GOPs: a key frame every 5 frames (every frame for ProRes)
    assert sum(ka) == (30 if CODECS[codec].intra_only else 6)
    with av.open(a.path) as ca, av.open(b.path) as cb:
        sa, sb = ca.streams.video[0], cb.streams.video[0]
        assert sa.duration * sa.time_base == sb.duration * sb.time_base == 1


def test_a_joined_movie_seeks_into_a_later_chunk(png_frames, tmp_path):
    movie = _movie("hevc", chunk=10)
    out = tmp_path / movie.filename()
    encode_movie(png_frames, out, movie)
    from delivery.verify import _frame_psnr

    with av.open(str(out)) as c:
        s = c.streams.video[0]
        target = 23  # in the third chunk (frames 20-29), after its key frame at 20
        c.seek(int(Fraction(target, 30) / s.time_base), stream=s, backward=True, any_frame=False)
        frames = c.decode(s)
        first = next(frames)
        assert first.key_frame and Fraction(first.pts) * s.time_base == Fraction(20, 30)
        for f in frames:
            if Fraction(f.pts) * s.time_base == Fraction(target, 30):
                assert _frame_psnr(f, png_frames[target], movie, movie.pixel_format(), (64, 64)) > 35
                break
        else:
            pytest.fail("frame 23 not found after seeking")


def test_ntsc_rate_timestamps_are_exact(png_frames, tmp_path):
    movie = _movie("h264", fps="30000/1001", gop=6, chunk=12)
    result = encode_movie(png_frames[:25], tmp_path / movie.filename(), movie)
    assert result.report.ok, result.report.problems
    pts, _, tb = _decoded(result.path)
    assert [Fraction(p) * tb for p in pts] == [Fraction(1001 * i, 30000) for i in range(25)]


def test_matroska_keeps_every_frame_at_29_97(png_frames, tmp_path):
    # FFV1 lives in Matroska (millisecond clock); its chunks are NUT, so timestamps round once, not twice.
    movie = _movie("ffv1", fps="30000/1001", chunk=7)
    result = encode_movie(png_frames, tmp_path / movie.filename(), movie)
    assert result.report.ok, result.report.problems


def test_chunks_with_other_settings_are_not_joined(png_frames, tmp_path):
    movie = _movie("h264")
    encode_chunk(png_frames[:10], tmp_path / "a.mp4", movie)
    encode_chunk(png_frames[:10], tmp_path / "b.mp4", _movie("h264", size=32))
    with pytest.raises(EncodeError, match="32×32"):
        join_chunks([tmp_path / "a.mp4", tmp_path / "b.mp4"], tmp_path / "m.mp4", movie)
    assert not (tmp_path / "m.mp4").exists() and not _temporaries(tmp_path)


def test_frames_of_another_size_are_refused(png_frames, wide_frames, tmp_path):
    with pytest.raises(DeliveryInputError, match="256×128, but the movie's first frame is 64×64"):
        encode_chunk([png_frames[0], wide_frames[0]], tmp_path / "c.mp4", _movie("h264"))
    assert not _temporaries(tmp_path)


# ---------------------------------------------------------------- sources

def test_ffv1_is_exact_from_16bit_png_tiff_exr_and_8bit(png16_frames, tiff16_frames, exr_frames, png_frames,
                                                        tmp_path):
    tiff16 = tiff16_frames
    for name, frames, pix in (("p16", png16_frames, None), ("t16", tiff16, None), ("exr", exr_frames[:8], None),
                              ("p8", png_frames[:8], "bgr0")):
        movie = MovieDeliverable(name=name, codec="ffv1", pix_fmt=pix, chunk=4)
        report = encode_movie(frames, tmp_path / movie.filename(), movie).report
        assert report.ok and all(math.isinf(v) for _, v in report.psnr), (name, report.problems)


def test_stereo_side_by_side_and_scaling(png_frames, exr_frames, tmp_path):
    pairs = list(zip(png_frames[:10], png_frames[10:20]))
    movie = _movie("h264", stereo="side_by_side", chunk=5)
    report = encode_movie(pairs, tmp_path / movie.filename(), movie).report
    assert report.ok and (report.width, report.height) == (128, 64)
    top = _movie("hevc", stereo="top_bottom", size=64, chunk=5)
    report = encode_movie(pairs, tmp_path / "tb.mp4", top).report
    assert report.ok and (report.width, report.height) == (64, 128)


# ---------------------------------------------------------------- audio

def _wav(path, seconds: float, rate: int = 48000, channels: int = 2) -> str:
    t = np.arange(int(round(seconds * rate))) / rate
    tone = (0.3 * np.sin(2 * np.pi * 440 * t) * 32767).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(channels)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(np.repeat(tone[:, None], channels, axis=1).tobytes())
    return str(path)


def _audio_seconds(path: str) -> float:
    with av.open(path) as c:
        s = c.streams.audio[0]
        return sum(f.samples for f in c.decode(s)) / s.codec_context.sample_rate


@pytest.mark.parametrize("seconds,note", [(0.6, "shorter"), (1.7, "longer")])
def test_audio_is_padded_or_trimmed_to_the_picture_with_a_warning(seconds, note, png_frames, tmp_path):
    track = _wav(tmp_path / "score.wav", seconds)
    movie = _movie("h264", audio=track)
    with pytest.warns(DeliveryWarning, match=note):
        result = encode_movie(png_frames, tmp_path / movie.filename(), movie)
    assert result.report.ok, result.report.problems
    assert len(result.warnings) == 1 and note in result.warnings[0]
    assert abs(_audio_seconds(result.path) - 1.0) <= 1 / 30
    if shutil.which("ffprobe"):
        audio = [s for s in _ffprobe(result.path) if s["codec_type"] == "audio"]
        assert audio and audio[0]["codec_name"] == "aac"


def test_flac_track_within_a_frame_is_muxed_silently(png_frames, tmp_path):
    wav = _wav(tmp_path / "s.wav", 1.01, rate=44100, channels=1)
    flac = str(tmp_path / "s.flac")
    with av.open(wav) as src, av.open(flac, "w") as dst:
        out = dst.add_stream("flac", rate=44100)
        out.layout = "mono"
        for frame in src.decode(audio=0):
            frame.pts = None
            for p in out.encode(frame):
                dst.mux(p)
        for p in out.encode(None):
            dst.mux(p)
    movie = _movie("prores_422hq", audio=flac)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeliveryWarning)
        result = encode_movie(png_frames, tmp_path / movie.filename(), movie)
    assert result.report.ok and result.warnings == ()
    with av.open(result.path) as c:
        assert c.streams.audio[0].codec_context.name == "pcm_s24le"  # masters carry PCM
    assert abs(_audio_seconds(result.path) - 1.0) <= 1 / 30


def test_missing_audio_file_is_an_input_error(png_frames, tmp_path):
    movie = _movie("h264", audio=str(tmp_path / "gone.wav"))
    encode_chunk(png_frames[:10], tmp_path / "c.mp4", movie)  # a chunk needs no audio
    with pytest.raises(DeliveryInputError, match="no such file") as info:
        join_chunks([tmp_path / "c.mp4"], tmp_path / "m.mp4", _movie("h264"), audio=tmp_path / "gone.wav")
    assert info.value.path.endswith("gone.wav")
    with pytest.raises(DeliverySpecError, match="no such file"):
        join_chunks([tmp_path / "c.mp4"], tmp_path / "m.mp4", movie)
    assert not (tmp_path / "m.mp4").exists()


# ---------------------------------------------------------------- verification catches

@pytest.fixture(scope="module")
def good_movie(png_frames, tmp_path_factory):
    movie = _movie("h264")
    path = tmp_path_factory.mktemp("good") / movie.filename()
    encode_movie(png_frames, path, movie)
    return str(path), movie


def test_verification_catches_a_dropped_frame(good_movie, png_frames, tmp_path):
    path, movie = good_movie
    extra = png_frames + [png_frames[-1]]
    report = verify_movie(path, extra, movie)
    assert not report.ok and "has 30 frames, expected 31" in report.problems
    assert any("lasts 1.000000 s, expected 1.033333 s" in p for p in report.problems)
    short = tmp_path / "short.mp4"
    encode_movie(png_frames[:29], short, movie, verify=False)
    assert "has 29 frames, expected 30" in verify_movie(short, png_frames, movie).problems


def test_verification_catches_a_wrong_size(png_frames, tmp_path):
    small = _movie("h264", size=32)
    path = tmp_path / "small.mp4"
    encode_movie(png_frames[:10], path, small)
    report = verify_movie(path, png_frames[:10], _movie("h264"))
    assert any("size is 32×32, expected 64×64" in p for p in report.problems)


def test_verification_catches_wrong_pictures_codec_and_tags(good_movie, png_frames):
    path, movie = good_movie
    report = verify_movie(path, png_frames[::-1], movie)
    assert any("below the floor of 35 dB" in p for p in report.problems)
    report = verify_movie(path, png_frames, _movie("h264", colour="srgb", range="full"))
    assert any("color_trc is 1, expected 13" in p for p in report.problems)
    assert any("color_range is 1, expected 2" in p for p in report.problems)
    report = verify_movie(path, png_frames, MovieDeliverable(name="m_h264", codec="hevc", gop=5, chunk=10))
    assert any("codec is h264, expected hevc" in p for p in report.problems)


def test_verification_catches_a_corrupted_file(good_movie, png_frames, tmp_path):
    path, movie = good_movie
    data = bytearray(open(path, "rb").read())
    damaged = tmp_path / "damaged.mp4"
    cut = tmp_path / "cut.mp4"
    rng = np.random.default_rng(1)
    start = len(data) // 3
    data[start:start + 2000] = rng.integers(0, 256, 2000, dtype=np.uint8).tobytes()
    damaged.write_bytes(bytes(data))
    cut.write_bytes(open(path, "rb").read()[: len(data) // 2])
    for bad in (damaged, cut):
        report = verify_movie(bad, png_frames, movie)
        assert not report.ok, bad
    garbage = tmp_path / "garbage.mp4"
    garbage.write_bytes(b"not a movie" * 100)
    assert verify_movie(garbage, png_frames, movie).problems[0].startswith("cannot open")
    with pytest.raises(DeliveryInputError):
        verify_movie(tmp_path / "absent.mp4", png_frames, movie)


def test_a_movie_failing_verification_is_not_left_under_its_name(png_frames, tmp_path):
    movie = _movie("h264")
    encode_chunk(png_frames[:10], tmp_path / "c0.mp4", movie)
    out = tmp_path / "show.mp4"
    out.write_bytes(b"the earlier delivery")
    with pytest.raises(VerificationError, match="expected 11"):
        join_chunks([tmp_path / "c0.mp4"], out, movie, verify=png_frames[:11])
    assert out.read_bytes() == b"the earlier delivery" and not _temporaries(tmp_path)
    fresh = tmp_path / "fresh.mp4"
    with pytest.raises(VerificationError):
        join_chunks([tmp_path / "c0.mp4"], fresh, movie, verify=png_frames[10:20])
    assert not fresh.exists() and not _temporaries(tmp_path)
    result = join_chunks([tmp_path / "c0.mp4"], out, movie, verify=png_frames[:10])
    assert result.report.ok and out.stat().st_size > 100


def test_chunk_record():
    assert Chunk(3, 30, (31, 32)).name == "003" and len(Chunk(0, 0, (1, 2, 3))) == 3


def test_resume_re_encodes_one_changed_chunk_and_joins(png_frames, tmp_path):
    """Chunks are independent files: after frames 10-19 change, encoding only that chunk again and joining
    gives a movie that verifies against the new frames; the other chunks' files are not touched."""
    from projections.imageio import write_image

    movie = _movie("hevc", chunk=10)
    chunks = plan_chunks(range(30), movie.chunk, movie.gop_frames())
    paths = [str(tmp_path / movie.chunk_filename(c)) for c in chunks]
    for c, p in zip(chunks, paths):
        encode_chunk([png_frames[i] for i in c.frames], p, movie, c.start)
    before = [os.stat(p).st_mtime_ns for p in paths]
    changed = list(png_frames)
    for i in range(10, 20):  # new renders of the middle chunk's frames: darker
        changed[i] = str(tmp_path / f"new{i:04d}.png")
        write_image(changed[i], read_image(png_frames[i]).pixels[..., :3] * 0.5, bits=8)
    old = join_chunks(paths, tmp_path / "old.mp4", movie)
    assert not verify_movie(old.path, changed, movie).ok  # the stale chunk shows
    encode_chunk(changed[10:20], paths[1], movie, 10)
    result = join_chunks(paths, tmp_path / "show.mp4", movie, verify=changed)
    assert result.report.ok and result.frames == 30
    after = [os.stat(p).st_mtime_ns for p in paths]
    assert after[0] == before[0] and after[2] == before[2] and after[1] != before[1]


def test_verification_checks_the_profile_of_a_master(png_frames, tmp_path):
    hq = _movie("prores_422hq")
    path = tmp_path / hq.filename()
    encode_movie(png_frames[:7], path, _movie("prores_4444"), verify=False)  # a 4444 file where HQ was asked
    assert "profile is 4444, expected HQ" in verify_movie(path, png_frames[:7], hq).problems


def test_an_output_that_is_an_input_is_refused(png_frames, tmp_path):
    movie = _movie("h264")
    chunk = tmp_path / "c.mp4"
    encode_chunk(png_frames[:10], chunk, movie)
    before = chunk.read_bytes()
    with pytest.raises(DeliveryInputError, match="is also an input"):
        join_chunks([chunk], chunk, movie)
    assert chunk.read_bytes() == before
    with pytest.raises(DeliveryInputError, match="is also an input"):
        encode_chunk(png_frames[:10], png_frames[3], movie)


@pytest.mark.parametrize("codec", ["hevc", "h264"])
def test_short_last_chunks_keep_sane_decode_times_and_join(codec, png_frames, tmp_path):
    # libx265 flushing 1 or 2 frames handed out uninitialised dts (e.g. -171798691880): the mux then failed
    # ("Not yet implemented in FFmpeg") or wrote a file whose decode times were garbage. 12 frames in chunks
    # of 5 end with a 2-frame chunk; 11 end with a 1-frame chunk. Several tries, as the garbage came at random.
    for attempt in range(4):
        for n in (11, 12):
            movie = _movie(codec, chunk=5, gop=5)
            got = encode_movie(png_frames[:n], tmp_path / f"{attempt}_{n}.{movie.container()}", movie)
            assert got.report.ok, got.report
            with av.open(got.path) as c:
                s = c.streams.video[0]
                packets = [p for p in c.demux(s) if p.size]
            dts = [p.dts for p in packets]
            assert len(packets) == n and dts == sorted(set(dts))
            tick = min(np.diff(sorted(p.pts for p in packets)))  # one frame in the stream's time base
            assert all(p.dts <= p.pts and p.pts - p.dts <= 16 * tick for p in packets), [(p.pts, p.dts) for p in packets]
