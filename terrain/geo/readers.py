"""Survey DEM files as rasters in their own CRS: GeoTIFF (any CRS, through rasterio), SRTM ``.hgt``,
ESRI ``.asc`` with its ``.prj``, XYZ/CSV points on a grid, and mosaics of several tiles.

A :class:`Raster` keeps the file's own layout — row 0 the northern edge, ``transform`` the affine
map from pixel corners to CRS coordinates, as GDAL and rasterio have it — so it goes to
``rasterio.warp.reproject`` without a copy. :func:`read_header` gives the same minus the heights,
cheaply (the planner asks a DEM terrain where it lies before anything is built).

SRTM ``.hgt`` tiles (https://www2.jpl.nasa.gov/srtm/faq.html): big-endian int16 metres, 3601 × 3601
samples (1″) or 1201 × 1201 (3″), the first row the northern edge; the name gives the south-west
corner (N36W085.hgt: 36°N 85°W) and the samples lie on whole seconds including both edges, so
neighbouring tiles share a row or column; −32768 marks a void.

Example
-------
>>> import numpy as np, tempfile, os
>>> p = os.path.join(tempfile.mkdtemp(), "N36W085.hgt")
>>> write_hgt(p, np.zeros((1201, 1201), np.int16))
>>> r = read_hgt(p)
>>> r.shape, r.crs, round(r.transform.c + r.transform.a / 2, 9), round(r.transform.f + r.transform.e / 2, 9)
((1201, 1201), 'EPSG:4326', -85.0, 37.0)
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, replace

import numpy as np

from ..errors import TerrainFormatError

__all__ = ["Raster", "is_dem", "lonlat_problem", "read_raster", "read_header", "read_hgt", "write_hgt", "hgt_tile_origin", "mosaic",
           "GDAL_EXTENSIONS", "HGT_SIZES", "vertical_factor"]

#: Extensions read through GDAL (rasterio).
GDAL_EXTENSIONS = (".tif", ".tiff", ".gtif", ".geotiff", ".vrt", ".img", ".dt1", ".dt2", ".bil")
#: Samples per side of an SRTM tile: 1″ and 3″.
HGT_SIZES = {3601: 1.0 / 3600.0, 1201: 3.0 / 3600.0}
HGT_VOID = -32768
_HGT_NAME = re.compile(r"^([NS])(\d{1,2})([EW])(\d{1,3})", re.IGNORECASE)
#: Vertical unit names (as GDAL, PROJ and users write them) → metres per unit.
_UNITS = {"m": 1.0, "metre": 1.0, "meter": 1.0, "metres": 1.0, "meters": 1.0,
          "ft": 0.3048, "foot": 0.3048, "feet": 0.3048, "international foot": 0.3048, "foot (international)": 0.3048,
          "us-ft": 1200.0 / 3937.0, "us survey foot": 1200.0 / 3937.0, "us_survey_foot": 1200.0 / 3937.0,
          "ftus": 1200.0 / 3937.0, "foot_us": 1200.0 / 3937.0, "us foot": 1200.0 / 3937.0}


@dataclass(frozen=True, eq=False)
class Raster:
    """Heights in a file's own grid and CRS.

    ``data`` (ny, nx), row 0 north (None for a header), any numeric dtype as stored; ``transform`` an
    ``affine.Affine`` from (column, row) pixel corners to CRS coordinates; ``crs`` a string pyproj and
    rasterio accept; ``nodata`` the file's void value (None if it names none); ``units`` the vertical
    unit the file records ("m", "ft", "us-ft") or None; ``path`` the file(s), for messages.
    """

    path: str
    shape: tuple[int, int]
    transform: object
    crs: str
    data: np.ndarray | None = None
    nodata: float | None = None
    units: str | None = None

    def void_mask(self, nodata: float | None = None, rows: slice = slice(None)) -> np.ndarray:
        """True where there is no height: the file's nodata (or ``nodata``), NaN, and −32768 in int16 data."""
        z = self.data[rows]
        void = np.zeros(z.shape, bool) if not np.issubdtype(z.dtype, np.floating) else np.isnan(z)
        for value in {v for v in (self.nodata, nodata) if v is not None and not np.isnan(v)}:
            void |= z == value
        if z.dtype == np.int16:
            void |= z == HGT_VOID
        return void

    def void_count(self, nodata: float | None = None, band: int = 256) -> int:
        """How many cells :meth:`void_mask` marks, a band of rows at a time (no full-size mask)."""
        return sum(int(np.count_nonzero(self.void_mask(nodata, slice(r, r + band))))
                   for r in range(0, self.data.shape[0], band))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(left, bottom, right, top) of the pixel corners, in the CRS (for a north-up grid)."""
        from rasterio.transform import array_bounds

        ny, nx = self.shape
        return array_bounds(ny, nx, self.transform)


def vertical_factor(units: str | None, path: str = "<dem>") -> float:
    """Metres per vertical unit for a unit name ("m", "ft", "US survey foot" …); None or "" is metres."""
    if not units:
        return 1.0
    factor = _UNITS.get(units.strip().lower())
    if factor is None:
        raise TerrainFormatError(path, f"unknown vertical unit {units!r} (expected m, ft or us-ft)")
    return factor


def short_crs(text: str | None) -> str | None:
    """A CRS as ``EPSG:code`` when it has one (a .prj's WKT often does), else as given."""
    if not text:
        return text
    from pyproj import CRS

    auth = CRS.from_user_input(text).to_authority(min_confidence=90)
    return f"{auth[0]}:{auth[1]}" if auth else text


def _kind(path: str) -> str:
    ext = os.path.splitext(path)[1].lower()
    if ext == ".hgt":
        return "hgt"
    if ext == ".asc":
        return "asc"
    if ext in (".xyz", ".csv", ".txt"):
        return "xyz"
    if ext in GDAL_EXTENSIONS:
        return "gdal"
    known = ", ".join((".hgt", ".asc", ".xyz", ".csv", ".txt") + GDAL_EXTENSIONS)
    raise TerrainFormatError(path, f"not a DEM format this reader knows (extension {ext or '(none)'}; expected one of {known})")


def _exists(path: str) -> None:
    if os.path.isdir(path):
        raise TerrainFormatError(path, "is a directory, not a DEM file")
    if not os.path.exists(path):
        raise TerrainFormatError(path, "no such file")


def is_dem(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a geo-referenced DEM (read through terrain.geo rather than as a plain heightfield):
    an .hgt tile, a GeoTIFF or other GDAL raster with a CRS or geotransform, an .asc or XYZ file with a .prj."""
    from ..formats.asc import prj_path

    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext == ".hgt":
        return True
    if ext in (".tif", ".tiff"):
        from ..formats.image import _is_geotiff

        return os.path.isfile(path) and _is_geotiff(path)
    if ext in GDAL_EXTENSIONS:
        return True
    return ext in (".asc", ".xyz", ".csv", ".txt") and os.path.isfile(prj_path(path))


def lonlat_problem(path: str, hf) -> str | None:
    """Why a plain heightfield read from ``path`` (an .asc without .prj, an XYZ file) looks like a grid in
    longitudes and latitudes rather than metres — every x within ±180, every y within ±90 and cells under
    0.1 apart, which no survey in metres near (0, 0) at that spacing is likely to be — or None."""
    x0, y0, x1, y1 = hf.extent
    if not (max(abs(x0), abs(x1)) <= 180.0 and max(abs(y0), abs(y1)) <= 90.0 and 0.0 < hf.spacing < 0.1):
        return None
    return (f"its x {x0:g}..{x1:g} and y {y0:g}..{y1:g}, {hf.spacing:g} apart, look like longitudes and latitudes "
            "in degrees, not metres, and it records no CRS (no .prj beside it); give --source-crs EPSG:4326 "
            "(source_crs:) to reproject it to metres, or --spacing if they really are metres")


def read_raster(path: str | os.PathLike, *, source_crs: str | None = None, header: bool = False,
                window: tuple[int, int, int, int] | None = None) -> Raster:
    """Read one DEM file (by extension) as a :class:`Raster`; ``source_crs`` names the CRS of a file that
    records none (XYZ, an .asc without .prj) or overrides the file's; ``header``: no heights, cheaply;
    ``window`` (row0, row1, col0, col1): only those cells (GeoTIFFs and .hgt read no more from the file)."""
    path = os.fspath(path)
    kind = _kind(path)
    _exists(path)
    if kind == "hgt":
        r = read_hgt(path, header=header, window=window)
        return replace(r, crs=source_crs) if source_crs else r
    if kind == "gdal":
        return _read_gdal(path, source_crs, header, window)
    r = _read_asc(path, source_crs) if kind == "asc" else _read_xyz(path, source_crs)
    return _window(r, window) if window is not None else r


def _window(r: Raster, window: tuple[int, int, int, int]) -> Raster:
    from affine import Affine

    r0, r1, c0, c1 = window
    data = None if r.data is None else np.ascontiguousarray(r.data[r0:r1, c0:c1])
    return replace(r, shape=(r1 - r0, c1 - c0), transform=r.transform * Affine.translation(c0, r0), data=data)


def read_header(path: str | os.PathLike, *, source_crs: str | None = None) -> Raster:
    """:func:`read_raster` without the heights (a :class:`Raster` whose ``data`` is None)."""
    return read_raster(path, source_crs=source_crs, header=True)


# --- SRTM .hgt -------------------------------------------------------------------------------------

def hgt_tile_origin(path: str | os.PathLike) -> tuple[int, int]:
    """(longitude, latitude) in whole degrees of the south-west corner an SRTM tile's name gives."""
    path = os.fspath(path)
    m = _HGT_NAME.match(os.path.basename(path))
    if not m:
        raise TerrainFormatError(path, "an SRTM .hgt tile's name must give its south-west corner, like N36W085.hgt")
    lat = int(m.group(2)) * (1 if m.group(1).upper() == "N" else -1)
    lon = int(m.group(4)) * (1 if m.group(3).upper() == "E" else -1)
    if not (-90 <= lat < 90 and -180 <= lon < 180):
        raise TerrainFormatError(path, f"the name gives a corner at {lat}°, {lon}°, outside the Earth's latitudes "
                                       "(S90..N89) or longitudes (W180..E179)")
    return lon, lat


def _hgt_side(path: str, size: int) -> int:
    for side in HGT_SIZES:
        if size == 2 * side * side:
            return side
    sizes = " or ".join(f"{2 * s * s:,} bytes ({s} × {s} samples, {round(HGT_SIZES[s] * 3600)}″)" for s in HGT_SIZES)
    raise TerrainFormatError(path, f"an SRTM .hgt tile is {sizes}; this file is {size:,} bytes")


def read_hgt(path: str | os.PathLike, *, header: bool = False, window: tuple[int, int, int, int] | None = None) -> Raster:
    """An SRTM tile: int16 metres, row 0 its northern edge, voids −32768, in EPSG:4326 (``window``: those
    rows and columns only, read through a memory map)."""
    from rasterio.transform import from_origin

    path = os.fspath(path)
    _exists(path)
    lon, lat = hgt_tile_origin(path)
    side = _hgt_side(path, os.path.getsize(path))
    step = HGT_SIZES[side]
    transform = from_origin(lon - step / 2, lat + 1 + step / 2, step, step)  # samples on whole seconds, both edges
    full = Raster(path, (side, side), transform, "EPSG:4326", None, float(HGT_VOID), "m")
    if header:
        return full if window is None else _window(full, window)
    r0, r1, c0, c1 = window if window is not None else (0, side, 0, side)
    tile = np.memmap(path, dtype=">i2", mode="r", shape=(side, side))
    out = replace(full, data=tile[r0:r1, c0:c1].astype(np.int16))
    del tile
    return out if window is None else replace(_window(replace(full, data=None), window), data=out.data)


def write_hgt(path: str | os.PathLike, heights: np.ndarray) -> None:
    """Write int16 metres (row 0 north, 1201² or 3601²) as an SRTM tile, atomically; the name gives its place."""
    from ..formats._atomic import atomic_write_bytes

    path = os.fspath(path)
    hgt_tile_origin(path)
    z = np.asarray(heights)
    if z.ndim != 2 or z.shape[0] != z.shape[1] or z.shape[0] not in HGT_SIZES:
        raise TerrainFormatError(path, f"an SRTM tile holds 3601 × 3601 or 1201 × 1201 samples, got {z.shape}")
    if not np.issubdtype(z.dtype, np.integer):
        if not np.isfinite(z).all():
            raise TerrainFormatError(path, "heights must be finite (write voids as -32768)")
        z = np.rint(z)
    if z.min() < -32768 or z.max() > 32767:
        raise TerrainFormatError(path, "heights beyond the int16 range −32768..32767 m")
    atomic_write_bytes(path, z.astype(">i2").tobytes())


# --- GDAL ------------------------------------------------------------------------------------------

def _units_of(ds, crs_text: str | None) -> str | None:
    unit = (ds.units[0] or "").strip() if ds.units else ""
    if unit:
        return unit
    if crs_text:
        from pyproj import CRS

        try:
            for sub in CRS.from_user_input(crs_text).sub_crs_list:
                if sub.is_vertical and sub.axis_info:
                    return sub.axis_info[0].unit_name
        except Exception:  # noqa: BLE001 — a CRS pyproj half-reads: no vertical unit from it
            return None
    return None


def _read_gdal(path: str, source_crs: str | None, header: bool, window=None) -> Raster:
    import rasterio
    from rasterio.errors import CRSError, RasterioIOError

    try:
        ds = rasterio.open(path)
    except RasterioIOError as exc:
        raise TerrainFormatError(path, f"not a GeoTIFF or other raster GDAL can read ({exc})") from None
    with ds:
        if ds.count < 1:
            raise TerrainFormatError(path, "holds no raster band")
        try:
            crs = ds.crs
        except CRSError as exc:
            crs = None
            if not source_crs:
                raise TerrainFormatError(path, f"its CRS cannot be read ({exc}); give the right one (source_crs)") from None
        crs_text = source_crs or (crs.to_string() if crs else None)  # "EPSG:…" when it has a code, else WKT
        if not crs_text:
            raise TerrainFormatError(path, "records no coordinate reference system; give it (source_crs: "
                                           "EPSG:4326 for longitudes and latitudes)")
        if ds.transform.is_identity and not ds.gcps[0]:
            raise TerrainFormatError(path, "records no geotransform (where its pixels lie); expected a georeferenced raster")
        data = None
        rows_cols = ((window[0], window[1]), (window[2], window[3])) if window is not None else None
        if not header:
            try:
                data = ds.read(1, window=rows_cols)
            except RasterioIOError as exc:
                why = exc.__cause__ or exc.__context__ or exc  # GDAL's own message is the cause
                raise TerrainFormatError(path, f"cannot read its heights: truncated or corrupt? ({why})") from None
        r = Raster(path, (ds.height, ds.width), ds.transform, crs_text, None, ds.nodata, _units_of(ds, crs_text))
        return replace(_window(r, window) if window is not None else r, data=data)


# --- ESRI ASCII grid and XYZ points ----------------------------------------------------------------

def _corner_transform(x0: float, y0: float, dx: float, dy: float, ny: int):
    """The GDAL transform of a grid whose south-west point is (x0, y0) with steps dx, dy and ny rows."""
    from rasterio.transform import from_origin

    return from_origin(x0 - dx / 2, y0 + (ny - 1) * dy + dy / 2, dx, dy)


def _read_asc(path: str, source_crs: str | None) -> Raster:
    from ..formats.asc import prj_path, read_asc

    hf = read_asc(path)
    crs = source_crs or short_crs(hf.metadata.get("crs"))
    if not crs:
        raise TerrainFormatError(path, f"records no CRS: put its .prj beside it ({os.path.basename(prj_path(path))}) "
                                       "or give source_crs")
    data = hf.heights[::-1]
    if hf.nodata is not None:
        data = np.where(hf.nodata[::-1], np.float32(np.nan), data)
    ny = data.shape[0]
    return Raster(path, data.shape, _corner_transform(*hf.origin, hf.spacing, hf.spacing, ny), crs,
                  np.ascontiguousarray(data), None, None)


def _read_xyz(path: str, source_crs: str | None) -> Raster:
    from ..formats.asc import read_prj
    from ..formats.xyz import points_to_raster, read_points

    crs = source_crs or short_crs(read_prj(path))
    pts = read_points(path)
    if not crs:
        x, y = pts[:, 0], pts[:, 1]
        hint = (" (its x and y look like longitudes and latitudes: source_crs: EPSG:4326)"
                if np.abs(x).max() <= 180 and np.abs(y).max() <= 90 else "")
        raise TerrainFormatError(path, f"an XYZ file records no CRS: give source_crs or a .prj beside it{hint}")
    z, (x0, y0), (dx, dy) = points_to_raster(pts, path)
    data = np.ascontiguousarray(z[::-1].astype(np.float32))
    return Raster(path, data.shape, _corner_transform(x0, y0, dx, dy, data.shape[0]), crs, data, None, None)


# --- mosaics ---------------------------------------------------------------------------------------

def _same_crs(a: str, b: str) -> bool:
    from pyproj import CRS

    return a == b or CRS.from_user_input(a) == CRS.from_user_input(b)


def _check_tiles(tiles: list[Raster]) -> None:
    first = tiles[0]
    for t in tiles[1:]:
        if not _same_crs(t.crs, first.crs):
            raise TerrainFormatError(t.path, f"a mosaic's tiles must share one CRS; {first.path} is in another")
        ta, fa = t.transform, first.transform
        if not (np.isclose(ta.a, fa.a, rtol=1e-9) and np.isclose(ta.e, fa.e, rtol=1e-9) and ta.b == fa.b == 0
                and ta.d == fa.d == 0):
            raise TerrainFormatError(t.path, f"a mosaic's tiles must be north-up with one cell size; "
                                             f"{abs(ta.a):.9g} × {abs(ta.e):.9g} here, {abs(fa.a):.9g} × "
                                             f"{abs(fa.e):.9g} in {first.path}")


def mosaic(tiles: list[Raster], *, header: bool = False) -> Raster:
    """One raster from tiles sharing a CRS and cell size (rasterio.merge; where tiles overlap, the first
    wins). Voids stay NaN; the result is float32 (or a header: its shape and transform)."""
    if len(tiles) == 1:
        return tiles[0]
    _check_tiles(tiles)
    first = tiles[0]
    path = ", ".join(t.path for t in tiles)
    units = {t.units for t in tiles}
    unit = units.pop() if len(units) == 1 else None
    res = (abs(first.transform.a), abs(first.transform.e))
    if header:
        from rasterio.transform import from_origin

        bounds = [t.bounds for t in tiles]
        west, south = min(b[0] for b in bounds), min(b[1] for b in bounds)
        east, north = max(b[2] for b in bounds), max(b[3] for b in bounds)
        shape = (int(round((north - south) / res[1])), int(round((east - west) / res[0])))
        return Raster(path, shape, from_origin(west, north, *res), first.crs, None, float("nan"), unit)
    from rasterio.io import MemoryFile
    from rasterio.merge import merge

    files, datasets = [], []
    try:
        for t in tiles:
            z = t.data.astype(np.float32)
            z[t.void_mask()] = np.nan
            f = MemoryFile()
            ds = f.open(driver="GTiff", width=t.shape[1], height=t.shape[0], count=1, dtype="float32",
                        crs=first.crs, transform=t.transform, nodata=float("nan"))
            ds.write(z, 1)
            files.append(f)
            datasets.append(ds)
        data, transform = merge(datasets, nodata=float("nan"), res=res)
    finally:
        for ds in datasets:
            ds.close()
        for f in files:
            f.close()
    return Raster(path, data.shape[1:], transform, first.crs, data[0], float("nan"), unit)
