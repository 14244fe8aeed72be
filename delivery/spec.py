"""The deliverables a job spec's ``deliver:`` list names: movies and image sequences.

Each is a frozen dataclass whose fields are the YAML keys (``deliver: [{movie: {name: dome, codec:
hevc}}]``), documented in ``metadata["doc"]`` for the generated spec reference, with ``validate()``
returning (field, message) problems that need nothing but the deliverable itself. What depends on
the job's frames (their size) is ``size_problems(width, height)``, which the planner asks with the
rig's output size before anything renders.

Example
-------
>>> MovieDeliverable(name="dome", codec="h264", fps=0).validate()
[('fps', 'must be a positive number of frames a second, got 0')]
>>> MovieDeliverable(name="dome", codec="h264").size_problems(8192, 8192)[0][0]
'codec'
"""
from __future__ import annotations

import os
import re
import string
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Literal

from .codecs import CODECS, Codec, available, codec_problems, is_rgb, bit_depth

__all__ = ["MovieDeliverable", "SequenceDeliverable", "Chunk", "parse_rate", "parse_bitrate", "STEREO_PACKINGS"]

STEREO_PACKINGS = ("side_by_side", "top_bottom")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")
_BITRATE = re.compile(r"^\s*(\d+(?:\.\d+)?)\s*([kKmMgG]?)\s*$")
#: Most frames a second a deliverable may ask for.
MAX_FPS = 1000


def _doc(text: str, *, path: bool = False, **kw: Any) -> dict:
    return {"metadata": {"doc": text, **({"path": True} if path else {})}, **kw}


def parse_rate(fps: float | int | str) -> Fraction:
    """Frames a second as an exact fraction: 30, 29.97, "30000/1001". Raises ValueError on anything else."""
    if isinstance(fps, bool):
        raise ValueError(f"expected a number or 'N/D', got {fps!r}")
    try:
        rate = Fraction(str(fps).strip()) if isinstance(fps, str) else Fraction(str(fps))
    except (ValueError, ZeroDivisionError):
        raise ValueError(f"expected a number or 'N/D' (30, 29.97, 30000/1001), got {fps!r}") from None
    return rate


def parse_bitrate(value: str | int | float) -> int:
    """Bits a second from 20000000, "20M", "800k". Raises ValueError on anything else."""
    m = _BITRATE.match(str(value))
    if m is None:
        raise ValueError(f"expected bits a second such as 20M or 800k, got {value!r}")
    return int(float(m[1]) * {"": 1, "k": 10**3, "m": 10**6, "g": 10**9}[m[2].lower()])


def _name_problems(name: object) -> list[tuple[str, str]]:
    if not isinstance(name, str) or not _NAME.match(name):
        return [("name", f"must be a file name (letters, digits, '.', '_', '-'; no folders), got {name!r}")]
    return []


def _views_problems(views, stereo) -> list[tuple[str, str]]:
    problems = []
    if stereo is not None and stereo not in STEREO_PACKINGS:
        problems.append(("stereo", f"must be one of {', '.join(STEREO_PACKINGS)} or null, got {stereo!r}"))
    if views is not None:
        if not views or not all(isinstance(v, str) and v for v in views):
            problems.append(("views", f"must be a list of view names, got {views!r}"))
        elif stereo is None and len(views) != 1:
            problems.append(("views", f"{len(views)} views need a stereo packing (stereo: side_by_side or "
                                      "top_bottom), or name one view"))
        elif stereo is not None and len(views) != 2:
            problems.append(("views", f"stereo packing needs 2 views (left, right), got {len(views)}"))
    return problems


def packed_size(width: int, height: int, stereo: str | None) -> tuple[int, int]:
    if stereo == "side_by_side":
        return 2 * width, height
    if stereo == "top_bottom":
        return width, 2 * height
    return width, height


@dataclass(frozen=True)
class MovieDeliverable:
    """A movie encoded from the job's frames with PyAV: chunked, joined by stream copy, verified."""

    name: str = field(**_doc("file name of the movie without extension; the task is deliver.<name>"))
    codec: str = field(default="hevc", **_doc(f"one of {', '.join(CODECS)} (those this FFmpeg build lacks are refused)"))
    fps: float | str = field(default=30, **_doc("frames a second: a number (24, 29.97, 60) or a ratio ('30000/1001')"))
    crf: int | None = field(default=None, **_doc("constant rate factor (lower is better); default: the codec's "
                                                 "(h264 18, hevc 20, av1 30, vp9 28); not for intra masters"))
    bitrate: str | None = field(default=None, **_doc("target bits a second instead of crf ('40M', '800k')"))
    gop: int | None = field(default=None, **_doc("frames from one key frame to the next (closed GOPs); default: one "
                                                 "second; intra-only codecs use 1"))
    preset: str | None = field(default=None, **_doc("encoder speed preset (x264/x265 'medium', SVT-AV1 '8', VP9 "
                                                    "cpu-used '4'); default: the codec's"))
    pix_fmt: str | None = field(default=None, **_doc("pixel format; default: the codec's first (h264 yuv420p, hevc "
                                                     "yuv420p10le, prores_4444 yuv444p10le, ffv1 gbrp16le; bgr0 for 8-bit RGB)"))
    colour: Literal["bt709", "srgb"] = field(default="bt709", **_doc(
        "output transfer of linear frames and the tag players read: 'bt709' (the BT.709 OETF) or 'srgb'; "
        "primaries and matrix are BT.709"))
    range: Literal["limited", "full"] | None = field(default=None, **_doc(
        "code value range: 'limited' (16-235, the video default) or 'full'; RGB formats are always full"))
    audio: str | None = field(default=None, **_doc("a WAV or FLAC track muxed in, trimmed or padded to the "
                                                   "picture's length", path=True))
    chunk: int | None = field(default=None, **_doc("frames per encode task (a multiple of gop): chunks encode in "
                                                   "parallel and join by stream copy; default: 8 GOPs (8 s)"))
    views: tuple[str, ...] | None = field(default=None, **_doc(
        "which images of each frame: default the assembled frame (stereo rigs: ['L', 'R'])"))
    stereo: Literal["side_by_side", "top_bottom"] | None = field(default=None, **_doc(
        "pack a stereo pair into one picture: 'side_by_side' (left eye left) or 'top_bottom' (left eye on top)"))
    size: int | None = field(default=None, **_doc("scale to this width in pixels (height keeps the aspect, even); "
                                                  "default: the frames' size"))
    threads: int = field(default=0, **_doc("encoder threads per task (0: the encoder's choice)"))
    check_every: int = field(default=10, **_doc("verification compares every Nth decoded frame with its source"))
    min_psnr: float | None = field(default=None, **_doc(
        "verification floor in dB; default: the codec's (35 h264/hevc/av1/vp9, 45 ProRes, 40 DNxHR, exact FFV1)"))

    # -- the settings resolved ----------------------------------------------------------------------
    @property
    def spec(self) -> Codec:
        return CODECS[self.codec]

    def rate(self) -> Fraction:
        return parse_rate(self.fps)

    def gop_frames(self) -> int:
        if self.spec.intra_only:
            return 1
        return self.gop if self.gop is not None else max(1, round(self.rate()))

    def chunk_frames(self) -> int:
        """Frames per chunk: ``chunk``, or 8 GOPs (whole GOPs at any frame rate)."""
        return self.chunk if self.chunk is not None else 8 * self.gop_frames()

    def pixel_format(self) -> str:
        return self.pix_fmt or self.spec.default_pix_fmt()

    def colour_range(self) -> str:
        if is_rgb(self.pixel_format()):
            return "full"
        return self.range or "limited"

    def container(self) -> str:
        return self.spec.container

    def filename(self) -> str:
        return f"{self.name}.{self.container()}"

    def chunk_extension(self) -> str:
        """The chunk files' container: the movie's, but NUT for Matroska (whose millisecond clock cannot
        hold 1/30 s exactly, so shifted chunk timestamps would round twice)."""
        return "nut" if self.container() == "mkv" else self.container()

    def chunk_filename(self, chunk: "Chunk") -> str:
        return f"{self.name}.{chunk.name}.{self.chunk_extension()}"

    def bits(self) -> int:
        """Depth of the code values fed to the encoder (8 or 16)."""
        return 8 if bit_depth(self.pixel_format()) <= 8 else 16

    def psnr_floor(self) -> float | None:
        """Verification floor in dB; None: frames must match exactly (lossless)."""
        if self.min_psnr is not None:
            return self.min_psnr
        return None if self.spec.lossless else self.spec.psnr_floor

    def output_size(self, width: int, height: int) -> tuple[int, int]:
        """The movie's picture size from one view's ``width``×``height`` (stereo packing, then ``size``)."""
        w, h = packed_size(width, height, self.stereo)
        if self.size is None:
            return w, h
        scaled_h = max(2, 2 * round(h * self.size / w / 2))
        return self.size, scaled_h

    def view_names(self) -> tuple[str, ...] | None:
        if self.views is not None:
            return tuple(self.views)
        return ("L", "R") if self.stereo is not None else None

    # -- checks -------------------------------------------------------------------------------------
    def validate(self) -> list[tuple[str, str]]:
        problems = _name_problems(self.name)
        codec_ok = isinstance(self.codec, str) and self.codec in CODECS
        if not codec_ok:
            problems.append(("codec", f"unknown codec {self.codec!r} (known: {', '.join(CODECS)}; this FFmpeg "
                                      f"build has: {', '.join(available())})"))
        elif self.codec not in available():
            problems.append(("codec", f"this FFmpeg build has no {self.spec.encoder} encoder for {self.codec} "
                                      f"(it has: {', '.join(available())})"))
        try:
            rate = parse_rate(self.fps)
        except ValueError as exc:
            problems.append(("fps", str(exc)))
            rate = None
        if rate is not None and not (0 < rate <= MAX_FPS):
            problems.append(("fps", f"must be a positive number of frames a second, got {self.fps}"
                             if rate <= 0 else f"must be at most {MAX_FPS}, got {self.fps}"))
        if self.crf is not None and self.bitrate is not None:
            problems.append(("bitrate", "give crf or bitrate, not both"))
        if self.bitrate is not None:
            try:
                if parse_bitrate(self.bitrate) <= 0:
                    problems.append(("bitrate", f"must be positive, got {self.bitrate!r}"))
            except ValueError as exc:
                problems.append(("bitrate", str(exc)))
        if codec_ok and self.crf is not None:
            if self.spec.crf is None:
                problems.append(("crf", f"{self.codec} has no crf (its quality is fixed by its profile)"))
            elif not 0 <= self.crf <= (51 if self.spec.encoder in ("libx264", "libx265") else 63):
                top = 51 if self.spec.encoder in ("libx264", "libx265") else 63
                problems.append(("crf", f"must be 0 to {top} for {self.codec}, got {self.crf}"))
        if self.gop is not None and (not isinstance(self.gop, int) or self.gop < 1):
            problems.append(("gop", f"must be a positive number of frames, got {self.gop!r}"))
        if self.chunk is None:
            pass
        elif not isinstance(self.chunk, int) or self.chunk < 1:
            problems.append(("chunk", f"must be a positive number of frames, got {self.chunk!r}"))
        elif codec_ok and rate is not None and rate > 0 and (self.gop is None or self.gop >= 1):
            gop = self.gop_frames()
            if self.chunk % gop:
                lower, upper = (self.chunk // gop) * gop, (self.chunk // gop + 1) * gop
                near = f"{lower} or {upper}" if lower else f"{upper}"
                problems.append(("chunk", f"must be a multiple of the GOP ({gop} frames) so chunks join at key "
                                          f"frames, got {self.chunk}; use {near}"))
        if codec_ok and self.pix_fmt is not None and self.pix_fmt not in self.spec.pix_fmts:
            problems.append(("pix_fmt", f"{self.codec} cannot use pix_fmt {self.pix_fmt!r} (it takes: "
                                        f"{', '.join(self.spec.pix_fmts)})"))
        elif codec_ok and self.range == "limited" and is_rgb(self.pixel_format()):
            problems.append(("range", f"{self.pixel_format()} is RGB, always full range"))
        if self.audio is not None and not os.path.isfile(self.audio):
            problems.append(("audio", f"no such file: {self.audio}"))
        problems += _views_problems(self.views, self.stereo)
        if self.size is not None and (not isinstance(self.size, int) or self.size < 2 or self.size % 2):
            problems.append(("size", f"must be an even width of 2 or more pixels, got {self.size!r}"))
        if not isinstance(self.threads, int) or self.threads < 0:
            problems.append(("threads", f"must be 0 (the encoder's choice) or more, got {self.threads!r}"))
        if not isinstance(self.check_every, int) or self.check_every < 1:
            problems.append(("check_every", f"must be a positive number of frames, got {self.check_every!r}"))
        if self.min_psnr is not None and not self.min_psnr > 0:
            problems.append(("min_psnr", f"must be a positive number of dB, got {self.min_psnr!r}"))
        return problems

    def size_problems(self, width: int, height: int) -> list[tuple[str, str]]:
        """Whether frames of one view ``width``×``height`` fit this codec once packed and scaled: (field, message)."""
        if self.codec not in CODECS:
            return []
        w, h = self.output_size(width, height)
        field_name = "size" if self.size is not None else "codec"
        return [(field_name, p) for p in codec_problems(self.codec, w, h, pix_fmt=self.pixel_format())
                if self.pix_fmt is None or not p.startswith(f"{self.codec} cannot use pix_fmt")]


_PATTERN_FIELDS = {"name", "frame"}


@dataclass(frozen=True)
class SequenceDeliverable:
    """A numbered image sequence in fulldome show-file form: square 1K–8K masters, 8/16-bit PNG or TIFF, a folder per show."""

    name: str = field(**_doc("the show's folder name (and the files' prefix)"))
    format: Literal["png", "tiff"] = field(default="png", **_doc("'png' or 'tiff'"))
    bits: Literal[8, 16] = field(default=8, **_doc("bits per channel: 8 or 16 (sRGB code values)"))
    size: int | None = field(default=None, **_doc("side of the square dome master in pixels (1024 to 8192); "
                                                  "default: the frames' size"))
    pattern: str = field(default="{name}_{frame:05d}", **_doc(
        "file name without extension; {name} is the show's, {frame} the number (from 0, or the job's frame with "
        "number_from: frame)"))
    number_from: Literal["zero", "frame"] = field(default="zero", **_doc(
        "'zero': files numbered 0, 1, 2 … in order; 'frame': by the job's frame numbers"))
    stereo: Literal["side_by_side", "top_bottom"] | None = field(default=None, **_doc(
        "pack a stereo pair into one image: 'side_by_side' or 'top_bottom'"))
    views: tuple[str, ...] | None = field(default=None, **_doc(
        "which images of each frame: default the assembled frame (stereo rigs: ['L', 'R'])"))

    def extension(self) -> str:
        return {"png": ".png", "tiff": ".tif"}[self.format]

    def filename(self, number: int) -> str:
        return self.pattern.format(name=self.name, frame=number) + self.extension()

    def view_names(self) -> tuple[str, ...] | None:
        if self.views is not None:
            return tuple(self.views)
        return ("L", "R") if self.stereo is not None else None

    def output_size(self, width: int, height: int) -> tuple[int, int]:
        side_w, side_h = (self.size, self.size) if self.size is not None else (width, height)
        return packed_size(side_w, side_h, self.stereo)

    def validate(self) -> list[tuple[str, str]]:
        problems = _name_problems(self.name)
        if self.format not in ("png", "tiff"):
            problems.append(("format", f"must be 'png' or 'tiff', got {self.format!r}"))
        if self.bits not in (8, 16):
            problems.append(("bits", f"must be 8 or 16, got {self.bits!r}"))
        if self.size is not None and (not isinstance(self.size, int) or not 1024 <= self.size <= 8192):
            problems.append(("size", f"a dome master is 1024 to 8192 pixels square (1K–8K), got {self.size!r}"))
        problems += _pattern_problems(self.pattern)
        problems += _views_problems(self.views, self.stereo)
        return problems

    def size_problems(self, width: int, height: int) -> list[tuple[str, str]]:
        """Whether frames of one view ``width``×``height`` make this sequence: (field, message)."""
        if self.size is not None and width != height:
            return [("size", f"the frames are {width}×{height}, not square: a dome master sequence needs square "
                             "frames (leave size unset to keep their size)")]
        return []


def _pattern_problems(pattern: object) -> list[tuple[str, str]]:
    if not isinstance(pattern, str):
        return [("pattern", f"must be a string, got {pattern!r}")]
    try:
        names = {f for _, f, _, _ in string.Formatter().parse(pattern) if f is not None}
        sample = pattern.format(name="show", frame=1)
    except (ValueError, KeyError, IndexError) as exc:
        return [("pattern", f"cannot be formatted with {{name}} and {{frame}}: {exc}")]
    if "frame" not in names:
        return [("pattern", f"must contain {{frame}} (e.g. {{frame:05d}}) so files are numbered, got {pattern!r}")]
    if names - _PATTERN_FIELDS:
        return [("pattern", f"only {{name}} and {{frame}} can be used, got {', '.join(sorted(names - _PATTERN_FIELDS))}")]
    if "/" in sample or "\\" in sample:
        return [("pattern", "must be a file name (the show's folder is made for it), not a path")]
    return []


@dataclass(frozen=True)
class Chunk:
    """One encode task's share of a movie: ``frames`` (the job's frame numbers) from movie position ``start``."""

    index: int
    start: int
    frames: tuple[int, ...]

    @property
    def name(self) -> str:
        return f"{self.index:03d}"

    def __len__(self) -> int:
        return len(self.frames)
