"""The codecs a movie deliverable may use: encoder, pixel formats, container, size limits, defaults.

One table (``CODECS``) says everything the spec check, the encoder and the verifier need about a
codec, so adding one is one entry. ``available()`` asks the FFmpeg build that PyAV bundles which
encoders it has; ``codec_problems`` says before anything renders whether a size fits a codec's
level limits, with the limit in the message and the codecs that would work.

Example
-------
>>> codec_problems("h264", 8192, 8192)[0]
'h264 is limited to 4096 pixels wide (H.264 level 6.2 as players decode it), got 8192; hevc (up to 8192×8192), prores_422hq (up to 8192×8192) would work'
>>> CODECS["ffv1"].lossless
True
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field

__all__ = ["Codec", "CODECS", "available", "codec_problems", "chroma_subsampling", "is_rgb", "bit_depth", "PIX_FMTS"]


@dataclass(frozen=True)
class Codec:
    """One deliverable codec: what to ask PyAV for and what the result may be."""

    name: str
    encoder: str  # the FFmpeg encoder name (``av.codecs_available``)
    pix_fmts: tuple[str, ...]  # the first is the default
    container: str  # the file extension of the final movie (mp4, mov, mkv)
    max_width: int
    max_height: int
    limit_note: str  # why the limit (shown in the message)
    min_width: int = 1
    min_height: int = 1
    max_pixels: int | None = None  # a level's largest picture (luma samples), where it binds before the sides
    intra_only: bool = False  # every frame a key frame: any chunk length joins
    lossless: bool = False
    crf: int | None = None  # default quality (constant rate factor); None: the codec has no CRF
    preset: str | None = None
    options: tuple[tuple[str, str], ...] = ()  # fixed encoder options
    psnr_floor: float | None = None  # verification: decoded frames at least this PSNR (dB) at the default quality
    family: str = ""  # "delivery" / "master" / "archive": which alternatives a problem suggests first
    profile_name: str | None = None  # the profile a decoder reports, where the codec name alone does not tell
    decoded_as: tuple[tuple[str, str], ...] = ()  # (encoded pix_fmt, what FFmpeg's decoder returns) where they differ

    def default_pix_fmt(self) -> str:
        return self.pix_fmts[0]


#: Pixel formats the library knows: (chroma subsampling (x, y), bits, RGB?).
PIX_FMTS: dict[str, tuple[tuple[int, int], int, bool]] = {
    "yuv420p": ((2, 2), 8, False),
    "yuv422p": ((2, 1), 8, False),
    "yuv444p": ((1, 1), 8, False),
    "yuv420p10le": ((2, 2), 10, False),
    "yuv422p10le": ((2, 1), 10, False),
    "yuv444p10le": ((1, 1), 10, False),
    "yuva444p10le": ((1, 1), 10, False),
    "yuv444p12le": ((1, 1), 12, False),
    "yuva444p12le": ((1, 1), 12, False),
    "bgr0": ((1, 1), 8, True),  # FFV1's 8-bit RGB (packed, the fourth byte unused)
    "gbrp10le": ((1, 1), 10, True),
    "gbrp16le": ((1, 1), 16, True),
}


def chroma_subsampling(pix_fmt: str) -> tuple[int, int]:
    return PIX_FMTS[pix_fmt][0]


def bit_depth(pix_fmt: str) -> int:
    return PIX_FMTS[pix_fmt][1]


def is_rgb(pix_fmt: str) -> bool:
    return PIX_FMTS[pix_fmt][2]


_H264_NOTE = "H.264 level 6.2 as players decode it"
_LEVEL62 = 35_651_584  # HEVC/VP9 level 6.2, AV1 level 6.3: largest picture in luma samples (8192×4352)

CODECS: dict[str, Codec] = {c.name: c for c in (
    Codec("h264", "libx264", ("yuv420p", "yuv422p", "yuv444p"), "mp4", 4096, 4096, _H264_NOTE,
          crf=18, preset="medium", psnr_floor=35.0, family="delivery"),
    Codec("hevc", "libx265", ("yuv420p10le", "yuv420p", "yuv422p10le", "yuv444p10le"), "mp4", 8192, 8192,
          "HEVC Main10 as dome players decode it (above level 6.2's 8192×4320)",
          crf=20, preset="medium", psnr_floor=35.0, family="delivery"),
    Codec("prores_4444", "prores_ks", ("yuv444p10le", "yuva444p10le"), "mov", 8192, 8192, "ProRes up to 8K",
          intra_only=True, options=(("profile", "4444"),), psnr_floor=45.0, family="master", profile_name="4444",
          decoded_as=(("yuv444p10le", "yuv444p12le"), ("yuva444p10le", "yuva444p12le"))),
    Codec("prores_422hq", "prores_ks", ("yuv422p10le",), "mov", 8192, 8192, "ProRes up to 8K",
          intra_only=True, options=(("profile", "hq"),), psnr_floor=45.0, family="master", profile_name="HQ"),
    Codec("dnxhr_hq", "dnxhd", ("yuv422p",), "mov", 8192, 8192, "DNxHR up to 8K", min_width=256, min_height=120,
          intra_only=True, options=(("profile", "dnxhr_hq"),), psnr_floor=40.0, family="master",
          profile_name="DNXHR HQ"),
    Codec("dnxhr_hqx", "dnxhd", ("yuv422p10le",), "mov", 8192, 8192, "DNxHR up to 8K", min_width=256, min_height=120,
          intra_only=True, options=(("profile", "dnxhr_hqx"),), psnr_floor=40.0, family="master",
          profile_name="DNXHR HQX"),
    Codec("dnxhr_444", "dnxhd", ("yuv444p10le",), "mov", 8192, 8192, "DNxHR up to 8K", min_width=256, min_height=120,
          intra_only=True, options=(("profile", "dnxhr_444"),), psnr_floor=40.0, family="master",
          profile_name="DNXHR 444"),
    Codec("ffv1", "ffv1", ("gbrp16le", "bgr0"), "mkv", 32768, 32768,
          "the largest image the farm renders", intra_only=True, lossless=True,
          options=(("level", "3"), ("slicecrc", "1"), ("slices", "4")), family="archive"),
    Codec("av1", "libsvtav1", ("yuv420p10le", "yuv420p"), "mp4", 16384, 8704, "AV1 level 6.3 (SVT-AV1)",
          max_pixels=_LEVEL62, crf=30, preset="8", psnr_floor=35.0, family="delivery"),
    Codec("vp9", "libvpx-vp9", ("yuv420p", "yuv420p10le", "yuv444p"), "mp4", 16384, 16384, "VP9 level 6.2",
          max_pixels=_LEVEL62, crf=28, preset="4", psnr_floor=35.0, family="delivery"),
)}

#: What a problem suggests, nearest first, for a size that a codec cannot take.
_ALTERNATIVES = ("hevc", "prores_422hq", "prores_4444", "dnxhr_hqx", "av1", "vp9", "h264", "ffv1")


@functools.cache
def available() -> tuple[str, ...]:
    """The codec names of ``CODECS`` whose encoder this PyAV's FFmpeg build has."""
    import av

    have = av.codecs_available
    return tuple(name for name, c in CODECS.items() if c.encoder in have)


def _size_problem(codec: Codec, width: int, height: int) -> str | None:
    if width > codec.max_width:
        return (f"{codec.name} is limited to {codec.max_width} pixels wide ({codec.limit_note}), got {width}")
    if height > codec.max_height:
        return (f"{codec.name} is limited to {codec.max_height} pixels high ({codec.limit_note}), got {height}")
    if codec.max_pixels is not None and width * height > codec.max_pixels:
        return (f"{codec.name} is limited to {codec.max_pixels:,} pixels a picture ({codec.limit_note}), "
                f"got {width}×{height} = {width * height:,}")
    if width < codec.min_width or height < codec.min_height:
        return (f"{codec.name} needs at least {codec.min_width}×{codec.min_height} pixels, got {width}×{height}")
    return None


def _fits(codec: Codec, width: int, height: int) -> bool:
    return _size_problem(codec, width, height) is None and all(
        _subsampling_problem(codec.name, p, width, height) is None for p in codec.pix_fmts[:1])


def _subsampling_problem(name: str, pix_fmt: str, width: int, height: int) -> str | None:
    sx, sy = chroma_subsampling(pix_fmt)
    if width % sx or height % sy:
        scheme = {(2, 2): "4:2:0", (2, 1): "4:2:2"}[(sx, sy)]
        even = "width and height" if sy == 2 else "width"
        return (f"{name} with {pix_fmt} ({scheme}) needs an even {even}, got {width}×{height}; "
                f"use an even size or a 4:4:4 format (pix_fmt yuv444p10le, or codec prores_4444 or ffv1)")
    return None


def codec_problems(codec: str, width: int, height: int, *, pix_fmt: str | None = None) -> list[str]:
    """Why ``codec`` cannot encode ``width``×``height`` pictures in ``pix_fmt`` (default: the codec's), or [].

    A codec this FFmpeg build lacks, or a name not in the table, is a problem listing those it has.
    Each size problem names the limit and the available codecs that would take the size.
    """
    spec = CODECS.get(codec)
    if spec is None:
        return [f"unknown codec {codec!r} (known: {', '.join(CODECS)}; this FFmpeg build has: {', '.join(available())})"]
    if codec not in available():
        return [f"this FFmpeg build has no {spec.encoder} encoder for {codec} (it has: {', '.join(available())})"]
    problems = []
    pix = pix_fmt or spec.default_pix_fmt()
    if pix not in spec.pix_fmts:
        problems.append(f"{codec} cannot use pix_fmt {pix!r} (it takes: {', '.join(spec.pix_fmts)})")
        pix = spec.default_pix_fmt()
    size = _size_problem(spec, width, height)
    if size is not None:
        fit = [c for c in _ALTERNATIVES if c != codec and c in available() and _fits(CODECS[c], width, height)]
        shown = [f"{c} (up to {CODECS[c].max_width}×{CODECS[c].max_height})" for c in fit[:2]]
        problems.append(size + ("; " + ", ".join(shown) + " would work" if shown else
                                "; no codec here takes that size: deliver a smaller size"))
    sub = _subsampling_problem(codec, pix, width, height)
    if sub is not None:
        problems.append(sub)
    return problems
