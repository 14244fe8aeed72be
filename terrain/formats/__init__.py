"""Heightfield file formats, chosen by extension.

| extension | format | round trip |
|---|---|---|
| .ter | Terragen terrain | HeightScale/65536 · SCALz / 2 m (int16) |
| .exr | float32 EXR, one channel | exact |
| .png, .tif, .tiff | 16-bit greyscale, range in the description (a .tif of a georeferenced terrain: float32 GeoTIFF) | (max − min)/131070 m |
| .asc | ESRI ASCII grid | exact (9 significant digits) |
| .r16, .raw | raw little-endian uint16 + ``.json`` sidecar | (max − min)/131070 m |
| .xyz, .csv, .txt | x y z text points (a regular grid reads as a heightfield) | exact |
| .gtif, .geotiff | GeoTIFF through rasterio (optional extra) | exact |
| .hgt | SRTM tile, read through terrain.geo (reprojected to UTM); not written | int16 m |

Example
-------
>>> hf = read_heightfield("/work/shared/samples/ter/sunset.ter")  # doctest: +SKIP
>>> write_heightfield("sunset.exr", hf)  # doctest: +SKIP
"""
from __future__ import annotations

import importlib
import inspect
import os
from dataclasses import dataclass
from typing import Callable

import numpy as np

from projections.registry import Registry, UnknownName

from ..errors import TerrainFormatError
from ..heightfield import Heightfield
from ._checks import require_finite
from ._info import HeightfieldInfo

__all__ = [
    "FORMATS",
    "Format",
    "HeightfieldInfo",
    "Conversion",
    "format_for",
    "check_writable",
    "read_heightfield",
    "write_heightfield",
    "read_info",
    "probe_heightfield",
    "losses",
    "convert",
]


@dataclass(frozen=True)
class Format:
    """One file format: its name, extensions, where its reader, writer, optional cheap info and header check
    live (``"module:function"``, relative to this package or absolute, imported on first use; or the
    functions themselves), and what it can keep (a georeferenced origin, a no-data mask, a CRS;
    ``quantisation`` its precision)."""

    name: str
    extensions: tuple[str, ...]
    reader: str | Callable[..., Heightfield]
    writer: str | Callable[..., None]
    info_reader: str | Callable[[str], HeightfieldInfo] | None = None
    quantisation: str = "exact"
    prober: str | Callable[[str], None] | None = None
    keeps_origin: bool = True
    keeps_nodata: bool = True
    keeps_crs: bool = False
    writes: bool = True

    @property
    def read(self) -> Callable[..., Heightfield]:
        return _load(self.reader)

    @property
    def write(self) -> Callable[..., None]:
        return _load(self.writer)

    @property
    def info(self) -> Callable[[str], HeightfieldInfo] | None:
        return _load(self.info_reader) if self.info_reader else None

    @property
    def probe(self) -> Callable[[str], None] | None:
        return _load(self.prober) if self.prober else None


def _load(target: str | Callable) -> Callable:
    if callable(target):
        return target
    module, _, name = target.partition(":")
    return getattr(importlib.import_module(module, __name__), name)


def _formats() -> Registry:
    q16 = "16-bit: (max − min)/131070 m"
    table = [
        Format("ter", (".ter",), ".ter:read_ter", ".ter:write_ter", ".ter:read_ter_info",
               "int16: HeightScale/65536 · SCALz / 2 m", ".ter:probe_ter", keeps_origin=False, keeps_nodata=False),
        Format("exr", (".exr",), ".image:read_exr", ".image:write_exr", prober=".image:probe_image"),
        Format("png", (".png",), ".image:read_png16", ".image:write_png16", None, q16, ".image:probe_image"),
        Format("tiff", (".tif", ".tiff"), ".image:read_png16", ".image:write_tiff", None, q16, ".image:probe_image"),
        Format("asc", (".asc",), ".asc:read_asc", ".asc:write_asc", prober=".asc:probe_asc"),
        Format("r16", (".r16", ".raw"), ".r16:read_r16", ".r16:write_r16", None, q16, ".r16:probe_r16"),
        Format("xyz", (".xyz", ".csv", ".txt"), ".xyz:read_xyz_grid", ".xyz:write_xyz"),
        Format("geotiff", (".gtif", ".geotiff"), ".geotiff:read_geotiff", ".geotiff:write_geotiff"),
        Format("hgt", (".hgt",), ".hgt:read_hgt_dem", ".hgt:write_hgt_refused", None, "int16: 1 m", ".hgt:probe_hgt",
               keeps_crs=True, writes=False),
    ]
    return Registry("heightfield extension", {ext: f for f in table for ext in f.extensions})


#: Extension → :class:`Format`, a :class:`projections.registry.Registry`; a format's module (and what it
#: needs: OpenImageIO for images) is imported when a file of that format is first read or written.
FORMATS: Registry = _formats()


def format_for(path: str | os.PathLike) -> Format:
    """The :class:`Format` for ``path``'s extension, or a clear error listing the known ones."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    try:
        return FORMATS[ext]
    except UnknownName as exc:  # said about the file, with every extension and a close match
        raise TerrainFormatError(path, str(UnknownName(exc.kind, ext or "(none)", tuple(sorted(FORMATS))))) from None


def check_writable(path: str | os.PathLike) -> Format:
    """The :class:`Format` for ``path``, or the format's own error when it is read-only (``.hgt``)."""
    fmt = format_for(path)
    if not fmt.writes:
        fmt.write(os.fspath(path), None)
    return fmt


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
    """Write ``hf`` in the format ``path``'s extension names, atomically (no partial file on error).

    NaN or infinite heights are refused unless the no-data mask marks them.
    """
    path = os.fspath(path)
    fmt = check_writable(path)
    if not isinstance(hf, Heightfield):
        raise TypeError(f"write_heightfield needs a Heightfield, got {type(hf).__name__}")
    require_finite(path, hf)
    fmt.write(path, hf, **options)


def probe_heightfield(path: str | os.PathLike) -> None:
    """Check that ``path`` is a heightfield its reader will accept, cheaply: the header and the file's size
    as the reader checks them, not the heights (what ``farm validate`` runs on a ``file:`` terrain)."""
    path = os.fspath(path)
    fmt = format_for(path)
    if os.path.isdir(path):
        raise TerrainFormatError(path, "is a directory, not a heightfield file")
    if not os.path.exists(path):
        raise TerrainFormatError(path, "no such file")
    if fmt.probe is not None:
        fmt.probe(path)


def losses(hf: Heightfield, path: str | os.PathLike) -> tuple[str, ...]:
    """What writing ``hf`` to ``path`` (by extension) cannot keep, one phrase each; () when nothing is lost."""
    fmt = format_for(path)
    out = []
    if not fmt.keeps_origin and tuple(hf.origin) != (0.0, 0.0):
        out.append(f"the georeferenced origin ({hf.origin[0]:g}, {hf.origin[1]:g}) m: {fmt.name} files start at (0, 0)")
    if hf.metadata.get("crs") and not fmt.keeps_crs:
        out.append(f"the coordinate reference system ({hf.metadata['crs']}): {fmt.name} files record none")
    if hf.nodata is not None and hf.nodata.any() and not fmt.keeps_nodata:
        out.append(f"no-data: {int(hf.nodata.sum()):,} points without a height, which {fmt.name} cannot mark")
    if hf.metadata.get("ter_curve_mode") and fmt.name != "ter":
        out.append(f"the .ter curve mode (CRVM {hf.metadata['ter_curve_mode']}: draped over a planet)")
    georeferenced_tiff = fmt.name == "tiff" and hf.metadata.get("georef") is not None  # float32 GeoTIFF: exact
    if fmt.quantisation != "exact" and not georeferenced_tiff:
        out.append(f"precision: heights are rounded ({fmt.quantisation})")
    return tuple(out)


@dataclass(frozen=True)
class Conversion:
    """What :func:`convert` did: sizes, the largest height change, and what the target could not keep."""

    src: str
    dst: str
    src_format: str
    dst_format: str
    shape: tuple[int, int]
    spacing: float
    height_range: tuple[float, float]
    largest_change: float
    losses: tuple[str, ...]


def convert(src: str | os.PathLike, dst: str | os.PathLike, *, nodata_fill: float | None = None,
            check: Callable[[Heightfield], None] | None = None, **options) -> Conversion:
    """Convert the heightfield file ``src`` to ``dst`` (formats by extension), saying what was lost.

    A terrain with no-data points is refused for a format that cannot mark them
    (.ter) unless ``nodata_fill`` gives the height to write there. ``options``
    go to the reader (``spacing=``, ``height_range=``); ``check`` sees the terrain read, before anything is
    written, and may refuse it by raising.
    """
    from projections.files import overlapping_paths

    src, dst = os.fspath(src), os.fspath(dst)
    fmt_in, fmt_out = format_for(src), format_for(dst)
    if overlapping_paths([dst], [src]):
        raise TerrainFormatError(dst, f"is the input file {src}; write the conversion to another file")
    hf = read_heightfield(src, **options)
    if check is not None:
        check(hf)
    holes = hf.nodata is not None and bool(hf.nodata.any())
    lost = losses(hf, dst)
    write_options = {}
    if holes and not fmt_out.keeps_nodata:
        if nodata_fill is None:
            raise TerrainFormatError(dst, f"{src} has {int(hf.nodata.sum()):,} no-data points and {fmt_out.name} "
                                          "cannot mark them; give a height to fill them with (--fill-nodata VALUE) "
                                          "or choose a format that keeps no-data (.exr, .tif, .asc)")
        write_options["nodata_fill"] = float(nodata_fill)
        lost = tuple(f"{x} (filled with {nodata_fill:g} m)" if x.startswith("no-data") else x for x in lost)
    write_heightfield(dst, hf, **write_options)
    back = read_heightfield(dst)
    ok = np.ones(hf.shape, bool) if hf.nodata is None else ~hf.nodata
    err = float(np.max(np.abs(back.heights[ok].astype(np.float64) - hf.heights[ok]))) if ok.any() else 0.0
    return Conversion(src, dst, fmt_in.name, fmt_out.name, hf.shape, hf.spacing, hf.height_range(), err, lost)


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
