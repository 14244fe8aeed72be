"""The frames a job writes: the passes a frame can carry and the image formats that hold them.

One table, ``OUTPUT_FORMATS`` (a :class:`projections.registry.Registry` of
:class:`OutputFormat`), names the formats ``render.format`` accepts; the spec,
its generated reference and the test matrix all read it, and
:func:`pass_problems` says which passes a format cannot hold. This module
imports neither OpenImageIO nor numba, so validating a spec stays light;
:mod:`projections.imageio` writes the files (and re-exports these names).

Adding a format is one entry (``OUTPUT_FORMATS.add("name", OutputFormat(...))``)
for an extension OpenImageIO writes (docs/extending.md).

Example
-------
>>> list(OUTPUT_FORMATS)
['exr', 'png', 'tiff']
>>> OUTPUT_FORMATS["tiff"].extension
'.tif'
"""
from __future__ import annotations

import difflib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from .errors import ImageIOError
from .registry import Registry

__all__ = ["PASSES", "PASS_DOCS", "DEFAULT_PASSES", "OutputFormat", "OUTPUT_FORMATS", "output_format", "pass_problems",
           "frame_channels"]

#: The passes a frame can carry, and their channel names in an EXR. ``alpha`` is the picture's own
#: matte (a dome master's circle; 1 where a projection fills its whole frame); ``coverage`` is the
#: terrain matte (the fraction of a pixel that shows terrain, 0 for sky).
PASSES: dict[str, tuple[str, ...]] = {
    "rgb": ("R", "G", "B"),
    "alpha": ("A",),
    "depth": ("Z",),
    "coverage": ("coverage",),
    "normal": ("N.X", "N.Y", "N.Z"),
}  # in the order OpenImageIO reads an EXR's channels back
DEFAULT_PASSES: tuple[str, ...] = ("rgb", "alpha")
#: What each pass holds (the spec reference, docs/spec.md, lists these).
PASS_DOCS: dict[str, str] = {
    "rgb": "the picture: linear colour in EXR, sRGB in PNG and TIFF",
    "alpha": "the frame's own matte: a dome master's circle, 1 where a projection fills its whole frame",
    "depth": "distance along the view ray in metres (inf for sky)",
    "coverage": "the terrain matte: the fraction of a pixel that shows terrain (0 for sky)",
    "normal": "world-space unit normal of the surface (0 for sky)",
}
_MATTES = ("alpha", "coverage")


@dataclass(frozen=True)
class OutputFormat:
    """An image format a job writes: its extension, integer depth (None: float) and the passes it holds.

    ``mattes`` is how many of alpha and coverage it holds at once: PNG and TIFF
    have one alpha channel (RGBA, as every reader expects), an EXR names its channels.
    """

    name: str
    extension: str
    bits: int | None
    passes: tuple[str, ...]
    mattes: int
    needs_rgb: bool

    def describe(self) -> str:
        if self.bits is None:
            return f"{self.name} holds float channels for any of the passes {', '.join(self.passes)}"
        return (f"{self.name} holds {self.bits}-bit sRGB colour (rgb) and at most one alpha channel "
                f"(alpha or coverage)")


#: The formats a job's ``render.format`` names (the spec, its reference and the test matrix read this table).
OUTPUT_FORMATS = Registry("image format", {
    "exr": OutputFormat("exr", ".exr", None, tuple(PASSES), 2, False),
    "png": OutputFormat("png", ".png", 8, ("rgb", "alpha", "coverage"), 1, True),
    "tiff": OutputFormat("tiff", ".tif", 16, ("rgb", "alpha", "coverage"), 1, True),
})


# Further 8-bit formats ``farm stitch`` may write (a job writes those of OUTPUT_FORMATS).
_OTHER_FORMATS = {
    ".jpg": OutputFormat("jpeg", ".jpg", 8, ("rgb",), 0, True),
    ".jpeg": OutputFormat("jpeg", ".jpeg", 8, ("rgb",), 0, True),
    ".ppm": OutputFormat("ppm", ".ppm", 8, ("rgb",), 0, True),
    ".bmp": OutputFormat("bmp", ".bmp", 8, ("rgb", "alpha", "coverage"), 1, True),
    ".tga": OutputFormat("tga", ".tga", 8, ("rgb", "alpha", "coverage"), 1, True),
}


def output_format(path_or_name: str | os.PathLike) -> OutputFormat:
    """The :class:`OutputFormat` named ``exr``/``png``/``tiff``, or of a path by its extension."""
    key = os.fspath(path_or_name)
    if key in OUTPUT_FORMATS:
        return OUTPUT_FORMATS[key]
    ext = Path(key).suffix.lower()
    for fmt in OUTPUT_FORMATS.values():
        if ext == fmt.extension or (fmt.name == "tiff" and ext == ".tiff"):
            return fmt
    if ext in _OTHER_FORMATS:
        return _OTHER_FORMATS[ext]
    known = [f.extension for f in OUTPUT_FORMATS.values()] + [".tiff", *_OTHER_FORMATS]
    raise ImageIOError(key, f"a frame is written as {', '.join(known)}, not {ext or 'a file without extension'}")


def pass_problems(fmt: str | OutputFormat, passes: Sequence[str]) -> list[str]:
    """Why ``passes`` cannot be written as format ``fmt`` (empty when they can).

    Examples
    --------
    >>> pass_problems("exr", ["rgb", "depth"])
    []
    >>> pass_problems("png", ["rgb", "depth"])
    ['png cannot hold the depth pass (png holds 8-bit sRGB colour (rgb) and at most one alpha channel (alpha or coverage)); write exr for depth']
    """
    out: list[str] = []
    f = fmt if isinstance(fmt, OutputFormat) else OUTPUT_FORMATS[fmt]
    fmt = f.name
    passes = list(passes)
    if not passes:
        return ["expected at least one pass, e.g. [rgb, alpha]"]
    for p in passes:
        if p not in PASSES:
            close = difflib.get_close_matches(str(p), PASSES, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            out.append(f"unknown pass {p!r}{hint}; known: {', '.join(PASSES)}")
    for p in sorted({p for p in passes if passes.count(p) > 1}):
        out.append(f"pass {p!r} is given twice")
    for p in passes:
        if p in PASSES and p not in f.passes:
            out.append(f"{fmt} cannot hold the {p} pass ({f.describe()}); write exr for {p}")
    mattes = [p for p in _MATTES if p in passes]
    if len(mattes) > f.mattes:
        out.append(f"{fmt} has one alpha channel: choose alpha or coverage (or write exr for both)")
    if f.needs_rgb and "rgb" not in passes:
        out.append(f"{fmt} needs the rgb pass ({f.describe()})")
    return out


def frame_channels(fmt: str | OutputFormat, passes: Sequence[str]) -> tuple[str, ...]:
    """The channel names a frame with ``passes`` has in format ``fmt`` (in the file's order).

    Examples
    --------
    >>> frame_channels("png", ["coverage", "rgb"])
    ('R', 'G', 'B', 'A')
    >>> frame_channels("exr", ["normal", "rgb", "coverage", "alpha", "depth"])
    ('R', 'G', 'B', 'A', 'Z', 'coverage', 'N.X', 'N.Y', 'N.Z')
    """
    f = fmt if isinstance(fmt, OutputFormat) else OUTPUT_FORMATS[fmt]
    ordered = [p for p in PASSES if p in passes]
    if f.bits is not None:  # R G B, then the one matte as A
        return PASSES["rgb"] + (("A",) if f.mattes and any(p in passes for p in _MATTES) else ())
    return tuple(c for p in ordered for c in PASSES[p])
