"""Decode a delivered movie and check it against what was asked and what was rendered.

A file that exists proves nothing (a show once shipped "complete" without 326 of its frames), so
every deliverable is decoded with PyAV and checked: the frame count and every timestamp exactly
(frame i at i/fps, to within half a tick of the stream's time base), the duration, every Nth frame
(and the last) against its source picture (PSNR floor per codec; lossless codecs bit-exact), the
codec, size, pixel format and colour tags, and the audio's length.

Example
-------
>>> psnr(np.zeros((2, 2, 3), np.uint8), np.zeros((2, 2, 3), np.uint8))
inf
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Sequence

import numpy as np

from .codecs import bit_depth, is_rgb
from .colour import coded_frame, colour_tags, frame_planes, picture, resize
from .errors import DeliveryInputError
from .spec import MovieDeliverable

__all__ = ["VerifyReport", "verify_movie", "psnr", "STREAM_CODEC"]

#: The codec name a decoder reports for each encoder's stream.
STREAM_CODEC = {"libx264": "h264", "libx265": "hevc", "prores_ks": "prores", "dnxhd": "dnxhd", "ffv1": "ffv1",
                "libsvtav1": "av1", "libvpx-vp9": "vp9"}


@dataclass(frozen=True)
class VerifyReport:
    """What verification found; ``ok`` when ``problems`` is empty. ``psnr``: (movie frame index, dB) checked."""

    path: str
    problems: tuple[str, ...]
    frames: int
    expected_frames: int
    duration: float | None
    codec: str | None = None
    width: int | None = None
    height: int | None = None
    pix_fmt: str | None = None
    tags: dict = field(default_factory=dict)
    psnr: tuple[tuple[int, float], ...] = ()

    @property
    def ok(self) -> bool:
        return not self.problems

    def to_json(self) -> dict:
        return {"path": self.path, "ok": self.ok, "problems": list(self.problems), "frames": self.frames,
                "expected_frames": self.expected_frames, "duration": self.duration, "codec": self.codec,
                "width": self.width, "height": self.height, "pix_fmt": self.pix_fmt, "tags": dict(self.tags),
                "psnr": [[i, None if math.isinf(v) else round(v, 3)] for i, v in self.psnr]}


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio in dB of two integer images of one depth (inf when identical)."""
    peak = 255.0 if a.dtype == np.uint8 else 65535.0
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return math.inf if mse == 0 else 10.0 * math.log10(peak * peak / mse)


def _sample_indices(n: int, every: int) -> set[int]:
    return set(range(0, n, every)) | ({n - 1} if n else set())


def verify_movie(path: str | os.PathLike, frame_paths: Sequence, movie: MovieDeliverable, *,
                 audio: str | os.PathLike | None = None) -> VerifyReport:
    """Decode ``path`` and check it against ``frame_paths`` (each a path, or one per view) and ``movie``.

    A file that cannot be opened or decoded is a failed report, not an exception; a missing file raises
    ``DeliveryInputError``. ``audio`` (default ``movie.audio``): a track the movie must carry, as long as the picture.
    """
    import av

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise DeliveryInputError(path, "no such file")
    expected = len(frame_paths)
    audio = os.fspath(audio) if audio is not None else movie.audio
    rate = movie.rate()
    problems: list[str] = []
    try:
        container = av.open(path)
    except av.FFmpegError as exc:
        return VerifyReport(path, (f"cannot open: {exc}",), 0, expected, None)
    with container:
        if not container.streams.video:
            return VerifyReport(path, ("has no video stream",), 0, expected, None)
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        cc = stream.codec_context
        spec = movie.spec
        want_codec = STREAM_CODEC.get(spec.encoder, spec.encoder)
        codec_name = cc.codec.canonical_name
        if codec_name != want_codec:
            problems.append(f"codec is {codec_name}, expected {want_codec}")
        if spec.profile_name is not None and cc.profile != spec.profile_name:
            problems.append(f"profile is {cc.profile}, expected {spec.profile_name}")
        pix = movie.pixel_format()
        if _plain(cc.pix_fmt) not in (pix, dict(spec.decoded_as).get(pix)):
            problems.append(f"pixel format is {cc.pix_fmt}, expected {pix}")
        want_tags = colour_tags(movie.colour, movie.colour_range(), is_rgb(pix))
        tags = {k: int(getattr(cc, k)) for k in want_tags}
        for key, want in want_tags.items():
            if tags[key] != want:
                problems.append(f"{key} is {tags[key]}, expected {want}")
        tb = stream.time_base
        decoded_pix = dict(spec.decoded_as).get(pix, pix)
        check = _sample_indices(expected, movie.check_every)
        floor = movie.psnr_floor()
        size = _expected_size(frame_paths, movie) if expected else None
        if size is not None and (cc.width, cc.height) != size:
            problems.append(f"size is {cc.width}×{cc.height}, expected {size[0]}×{size[1]}")
            check = set()
        scores: list[tuple[int, float]] = []
        count = 0
        bad_times: list[int] = []
        try:
            for frame in container.decode(stream):
                i = count
                count += 1
                if frame.pts is None or abs(Fraction(frame.pts) * tb - Fraction(i) / rate) > tb / 2:
                    bad_times.append(i)
                if i not in check or i >= expected:
                    continue
                if _plain(frame.format.name) != decoded_pix:
                    problems.append(f"frame {i} decodes as {frame.format.name}, expected {decoded_pix}")
                    check = set()
                    continue
                score = _frame_psnr(frame, frame_paths[i], movie, pix, size)
                scores.append((i, score))
                if floor is None and score != math.inf:
                    problems.append(f"frame {i} differs from its source ({score:.1f} dB; {spec.name} is lossless)")
                elif floor is not None and score < floor:
                    problems.append(f"frame {i} is {score:.1f} dB from its source, below the floor of {floor:g} dB")
        except av.FFmpegError as exc:
            problems.append(f"cannot decode after frame {count}: {exc}")
        if count != expected:
            problems.append(f"has {count} frames, expected {expected}")
        if bad_times:
            shown = ", ".join(map(str, bad_times[:5])) + (" …" if len(bad_times) > 5 else "")
            problems.append(f"{len(bad_times)} frames are not at frame number / fps (frames {shown})")
        duration = _duration(container, stream)
        want_duration = Fraction(expected) / rate
        if duration is None:
            problems.append("has no duration")
        elif abs(duration - want_duration) > max(tb, Fraction(1, 1000)):
            problems.append(f"lasts {float(duration):.6f} s, expected {float(want_duration):.6f} s")
        if audio is not None:
            problems += _audio_problems(container, want_duration, rate)
    return VerifyReport(path, tuple(problems), count, expected, None if duration is None else float(duration),
                        codec_name, cc.width, cc.height, cc.pix_fmt, tags, tuple(scores))


def _plain(pix_fmt: str | None) -> str | None:
    """FFmpeg's legacy full-range names (yuvj420p: what an H.264 decoder returns for full range) as the plain
    format they lay out like; the range itself is checked through the colour tags."""
    return pix_fmt.replace("yuvj", "yuv", 1) if pix_fmt and pix_fmt.startswith("yuvj") else pix_fmt


def _view_size(codes: np.ndarray, stereo: str | None) -> tuple[int, int]:
    return (codes.shape[1] // (2 if stereo == "side_by_side" else 1), codes.shape[0] // (2 if stereo == "top_bottom" else 1))


def _expected_size(frame_paths: Sequence, movie: MovieDeliverable) -> tuple[int, int]:
    first = picture(frame_paths[0], transfer=movie.colour, bits=movie.bits(), stereo=movie.stereo,
                    native=True)
    return movie.output_size(*_view_size(first, movie.stereo))


def _frame_psnr(frame, sources, movie: MovieDeliverable, pix: str, size: tuple[int, int]) -> float:
    """PSNR of a decoded frame against its source, both in the coded format's planes (as ffmpeg's psnr filter
    measures: the chosen chroma subsampling is the format's, not the encoder's loss; the BT.709 matrix
    itself is checked in tests/delivery/test_colour.py)."""
    source = resize(picture(sources, transfer=movie.colour, bits=movie.bits(), stereo=movie.stereo,
                    native=True), *size)
    if is_rgb(pix):  # RGB formats differ from the source's by a lossless shuffle only (bgr0's spare byte aside)
        want = [source]
        got = [frame.reformat(format="rgb24" if source.dtype == np.uint8 else "rgb48le").to_ndarray()]
        peak = 255.0 if source.dtype == np.uint8 else 65535.0
    else:
        want = frame_planes(coded_frame(source, pix, movie.colour_range()))
        if _plain(frame.format.name) != pix:
            frame = frame.reformat(format=pix)  # a decoder's deeper format (ProRes 4444 decodes at 12 bits)
        got = frame_planes(frame)
        peak = float(2 ** bit_depth(pix) - 1)
    squared = sum(float(np.sum((a.astype(np.float64) - b.astype(np.float64)) ** 2)) for a, b in zip(want, got))
    samples = sum(a.size for a in want)
    return math.inf if squared == 0 else 10.0 * math.log10(peak * peak * samples / squared)


def _duration(container, stream) -> Fraction | None:
    if stream.duration is not None and stream.duration > 0:
        return Fraction(stream.duration) * stream.time_base
    if container.duration is not None and container.duration > 0:
        return Fraction(container.duration, 1_000_000)
    return None


def _audio_problems(container, picture_seconds: Fraction, rate: Fraction) -> list[str]:
    if not container.streams.audio:
        return ["has no audio track, expected one"]
    stream = container.streams.audio[0]
    samples = 0
    container.seek(0)
    for frame in container.decode(stream):
        samples += frame.samples
    seconds = Fraction(samples, stream.codec_context.sample_rate)
    # AAC's encoder delay (priming) is trimmed on decode by an edit list; a frame of slack covers its rounding.
    if abs(seconds - picture_seconds) > 1 / rate:
        return [f"the audio lasts {float(seconds):.3f} s, the picture {float(picture_seconds):.3f} s"]
    return []
