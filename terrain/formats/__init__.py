"""Heightfield file formats, chosen by extension.

| extension | format | round trip |
|---|---|---|
| .ter | Terragen terrain | HeightScale/65536 · SCALz / 2 m (int16) |
| .exr | float32 EXR, one channel | exact |
| .png, .tif, .tiff | 16-bit greyscale, range in the description | (max − min)/131070 m |
| .asc | ESRI ASCII grid | exact (9 significant digits) |
| .r16, .raw | raw little-endian uint16 + ``.json`` sidecar | (max − min)/131070 m |
| .xyz, .csv, .txt | x y z text points (a regular grid reads as a heightfield) | exact |
| .gtif, .geotiff | GeoTIFF through rasterio (optional extra) | exact |

Example
-------
>>> hf = read_heightfield("/work/shared/samples/ter/sunset.ter")  # doctest: +SKIP
>>> write_heightfield("sunset.exr", hf)  # doctest: +SKIP
"""
from __future__ import annotations

import inspect
import os
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import TerrainFormatError
from ..heightfield import Heightfield
from ._info import HeightfieldInfo

__all__ = [
    "FORMATS",
    "Format",
    "HeightfieldInfo",
    "format_for",
    "read_heightfield",
    "write_heightfield",
    "read_info",
]


@dataclass(frozen=True)
class Format:
    """One file format: its name, extensions, reader, writer and optional cheap info reader."""

    name: str
    extensions: tuple[str, ...]
    read: Callable[..., Heightfield]
    write: Callable[..., None]
    info: Callable[[str], HeightfieldInfo] | None = None
    quantisation: str = "exact"


def _formats() -> dict[str, Format]:
    from . import asc, geotiff, image, r16, ter, xyz

    table = [
        Format("ter", (".ter",), ter.read_ter, ter.write_ter, ter.read_ter_info, "int16: HeightScale/65536 · SCALz / 2 m"),
        Format("exr", (".exr",), image.read_exr, image.write_exr),
        Format("png", (".png",), image.read_png16, image.write_png16, None, "16-bit: (max − min)/131070 m"),
        Format("tiff", (".tif", ".tiff"), image.read_png16, image.write_png16, None, "16-bit: (max − min)/131070 m"),
        Format("asc", (".asc",), asc.read_asc, asc.write_asc),
        Format("r16", (".r16", ".raw"), r16.read_r16, r16.write_r16, None, "16-bit: (max − min)/131070 m"),
        Format("xyz", (".xyz", ".csv", ".txt"), xyz.read_xyz_grid, xyz.write_xyz),
        Format("geotiff", (".gtif", ".geotiff"), geotiff.read_geotiff, geotiff.write_geotiff),
    ]
    return {ext: f for f in table for ext in f.extensions}


FORMATS: dict[str, Format] = _formats()


def format_for(path: str | os.PathLike) -> Format:
    """The :class:`Format` for ``path``'s extension, or a clear error listing the known ones."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    try:
        return FORMATS[ext]
    except KeyError:
        known = ", ".join(sorted(FORMATS))
        raise TerrainFormatError(path, f"unknown heightfield extension {ext or '(none)'!r}; known: {known}") from None


def read_heightfield(path: str | os.PathLike, **options) -> Heightfield:
    """Read any supported heightfield file (by extension) as metres, row 0 south.

    ``options`` go to the format's reader (e.g. ``spacing=`` for every format,
    ``height_range=`` for 16-bit images and .r16).

    Example
    -------
    >>> read_heightfield("/work/shared/samples/ter/sunset.ter").shape  # doctest: +SKIP
    (257, 257)
    """
    path = os.fspath(path)
    fmt = format_for(path)
    if os.path.isdir(path):
        raise TerrainFormatError(path, "is a directory, not a heightfield file")
    if not os.path.exists(path):
        raise TerrainFormatError(path, "no such file")
    spacing = options.pop("spacing", None)
    accepted = inspect.signature(fmt.read).parameters
    unknown = [k for k in options if k not in accepted]
    if unknown:
        raise TerrainFormatError(path, f"the {fmt.name} reader takes no option {', '.join(unknown)}")
    hf = fmt.read(path, **options)
    if spacing is not None:
        if not spacing > 0:
            raise TerrainFormatError(path, f"spacing must be positive, got {spacing}")
        hf = Heightfield(hf.heights, float(spacing), hf.origin, hf.nodata, dict(hf.metadata))
    return hf


def write_heightfield(path: str | os.PathLike, hf: Heightfield, **options) -> None:
    """Write ``hf`` in the format ``path``'s extension names, atomically (no partial file on error)."""
    path = os.fspath(path)
    fmt = format_for(path)
    if not isinstance(hf, Heightfield):
        raise TypeError(f"write_heightfield needs a Heightfield, got {type(hf).__name__}")
    fmt.write(path, hf, **options)


def read_info(path: str | os.PathLike) -> HeightfieldInfo:
    """Size, spacing and height range of a heightfield file (cheap for .ter: header + one pass over int16)."""
    path = os.fspath(path)
    fmt = format_for(path)
    if not os.path.exists(path):
        raise TerrainFormatError(path, "no such file")
    if fmt.info is not None:
        return fmt.info(path)
    hf = fmt.read(path)
    extra = {"precision": fmt.quantisation}
    if hf.nodata is not None:
        extra["no-data"] = f"{int(np.count_nonzero(hf.nodata))} points"
    if hf.metadata.get("height_range_assumed"):
        extra["note"] = "no height range recorded in the file; read as 0..1000 m"
    return HeightfieldInfo(path, fmt.name, hf.shape, hf.spacing, tuple(hf.origin), hf.height_range(), extra)
