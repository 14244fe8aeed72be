"""A survey DEM as a terrain in metres: read → fill voids → reproject → crop → resample → units.

One ``rasterio.warp.reproject`` call takes the heights from the file's CRS to the
terrain's metric CRS (and does the crop and the resampling in the same pass), so
no copy of the DEM is made beyond the file's array and the output. The output
grid (:class:`Grid`) is planned from the files' headers alone:

- **CRS**: ``auto`` keeps a file already projected in metres (nothing is
  resampled) and takes any other to the UTM zone of its centre
  (:func:`~terrain.geo.georef.utm_crs_for`); a named CRS must be projected in metres.
- **Spacing**: the source cell's size at the centre (of the crop, with a bbox), measured in the output CRS
  (its ground size, within UTM's scale factor of 0.9996..1.001), the finer of
  east–west and north–south so no detail is lost; ``spacing`` or ``size`` override it.
- **Extent**: the largest north-up rectangle inside the data (a lon/lat grid is a
  curved quadrilateral in UTM), intersected with ``bbox``; grid points lie on
  multiples of the spacing.
- **Reading**: a crop of one file reads only the cells it needs (a GeoTIFF window,
  an ``.hgt`` through a memory map), with a margin for the resampling kernel and
  for filling voids from beyond the crop's edge; ``metadata["dem"]["read"]`` says which.
- **Voids** (−32768, the file's nodata, NaN) are filled before reprojection with
  ``rasterio.fill.fillnodata`` (GDAL's inverse-distance fill, ``max_fill_distance``
  cells at most); the filled points become ``metadata["filled"]``.

Example
-------
>>> hf = read_dem("N36W085.hgt", bbox=(-84.4, 36.4, -84.1, 36.7))   # doctest: +SKIP
>>> hf.metadata["georef"].crs, hf.spacing                         # doctest: +SKIP
('EPSG:32616', 24.9)
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace

import numpy as np

from ..errors import TerrainFormatError, TerrainParameterError
from ..heightfield import Heightfield
from .georef import LONLAT, GeoRef, parse_crs, utm_crs_for
from .readers import Raster, mosaic, read_raster, vertical_factor

__all__ = ["Grid", "DemInfo", "read_dem", "load_dem", "plan_grid", "read_headers", "dem_info"]

_EDGE_POINTS = 65  # samples along each edge of the data when its footprint is found in the output CRS
_EPS = 1e-9


@dataclass(frozen=True)
class Grid:
    """The output grid: ``crs``, ``spacing`` metres, south-west grid point (``x0``, ``y0``) in the CRS,
    ``nx`` × ``ny`` points; ``window`` (row0, row1, col0, col1) of the source when the source grid is
    taken as it is (same CRS, north-up, square cells, no resampling)."""

    crs: str
    spacing: float
    x0: float
    y0: float
    nx: int
    ny: int
    window: tuple[int, int, int, int] | None = None

    @property
    def georef(self) -> GeoRef:
        return GeoRef(self.crs, (self.x0, self.y0))

    @property
    def transform(self):
        """The GDAL transform (pixel corners, row 0 north) of the grid."""
        from rasterio.transform import from_origin

        s = self.spacing
        return from_origin(self.x0 - s / 2, self.y0 + (self.ny - 1) * s + s / 2, s, s)


def _horizontal(crs):
    return crs.sub_crs_list[0] if crs.is_compound and crs.sub_crs_list else crs


def _is_metric(crs) -> bool:
    h = _horizontal(crs)
    return bool(h.is_projected) and all((a.unit_name or "").lower() in ("metre", "meter") for a in h.axis_info[:2])


def _source_crs(header: Raster):
    """The file's CRS as pyproj reads it; refused, naming the file, unless it is geographic or projected
    (a local or engineering CRS has no place on the Earth, so nothing can reproject it)."""
    try:
        crs = parse_crs(header.crs, "source_crs")
    except TerrainParameterError as exc:
        raise TerrainFormatError(header.path, f"its CRS cannot be read: {exc.message}") from None
    h = _horizontal(crs)
    if not (h.is_geographic or h.is_projected):
        raise TerrainFormatError(header.path, f"its CRS {h.name!r} is not tied to the Earth (a local or engineering "
                                              "CRS, neither geographic nor projected), so it cannot be placed or "
                                              "reprojected; give the CRS its coordinates are in (--source-crs or "
                                              "source_crs:, e.g. EPSG:32617 or EPSG:4326)")
    _check_transform(header, LONLAT)
    return crs


def _check_transform(header: Raster, dst: str) -> None:
    """A pyproj transformer from the file's CRS to ``dst`` exists, or an error naming the file."""
    from .georef import _transformer

    try:
        _transformer(header.crs, dst)
    except TerrainParameterError as exc:
        raise TerrainFormatError(header.path, f"its CRS cannot be taken to {dst}: {exc.message} (give the right "
                                              "one: --source-crs or source_crs:)") from None


def _transform_points(src: str, dst: str, x, y):
    from .georef import _transformer

    return _transformer(src, dst).transform(np.asarray(x, np.float64), np.asarray(y, np.float64))


def _pixel_xy(header: Raster, cols, rows):
    t = header.transform
    cols, rows = np.asarray(cols, np.float64), np.asarray(rows, np.float64)
    return t.a * cols + t.b * rows + t.c, t.d * cols + t.e * rows + t.f


def _centre_and_steps(header: Raster, crs_out: str, centre: tuple[float, float] | None = None):
    """The centre pixel (or the pixel at ``centre``, (column, row)) and its east and south neighbours, in ``crs_out``."""
    ny, nx = header.shape
    c, r = centre if centre is not None else (nx / 2.0, ny / 2.0)
    x, y = _pixel_xy(header, [c, c + 1, c], [r, r, r + 1])
    return _transform_points(header.crs, crs_out, x, y)


def _to_source(header: Raster, crs: str, x, y) -> tuple[np.ndarray, np.ndarray]:
    """Points in ``crs`` as the source's (column, row); longitudes are taken within 180° of the source's
    centre, so a grid that runs 0..360° (as some ocean models do) is met where it is."""
    sx, sy = _transform_points(crs, header.crs, x, y)
    if _source_crs(header).is_geographic:
        ny, nx = header.shape
        cx, _ = _pixel_xy(header, [nx / 2.0], [ny / 2.0])
        sx = sx + 360.0 * np.round((cx[0] - sx) / 360.0)
    inv = ~header.transform
    return inv.a * sx + inv.b * sy + inv.c, inv.d * sx + inv.e * sy + inv.f


def _pixel_of(header: Raster, crs: str, x: float, y: float) -> tuple[float, float]:
    """The (column, row) of the source pixel at (x, y) in ``crs``."""
    cols, rows = _to_source(header, crs, [x], [y])
    return float(cols[0]), float(rows[0])


def _target_crs(header: Raster, src, crs_in) -> str:
    lon, lat = (float(v[0]) for v in _centre_and_steps(header, LONLAT))
    if src.bbox is not None and src.bbox_crs != "target":  # the UTM zone of the place asked for
        w, s, e, n = (float(v) for v in src.bbox)
        bx, by = _transform_points(src.bbox_crs, LONLAT, [(w + e) / 2], [(s + n) / 2])
        if np.isfinite(bx[0]) and np.isfinite(by[0]):
            lon, lat = float(bx[0]), float(by[0])
    if src.crs == "auto":
        return header.crs if _is_metric(crs_in) else utm_crs_for(lon, lat)
    if src.crs == "utm":
        return utm_crs_for(lon, lat)
    if not _is_metric(parse_crs(src.crs, "crs")):
        raise TerrainParameterError("crs", f"{src.crs!r} is not a projected CRS in metres; the terrain needs one "
                                           "(auto, utm, or e.g. EPSG:32617)")
    return src.crs


def _footprint(header: Raster, crs_out: str) -> tuple[float, float, float, float]:
    """The largest north-up (W, S, E, N) box in ``crs_out`` inside the source's pixel centres."""
    ny, nx = header.shape
    k = np.linspace(0.0, 1.0, _EDGE_POINTS)
    cols = [0.5 + 0 * k, nx - 0.5 + 0 * k, 0.5 + (nx - 1) * k, 0.5 + (nx - 1) * k]
    rows = [0.5 + (ny - 1) * k, 0.5 + (ny - 1) * k, 0.5 + 0 * k, ny - 0.5 + 0 * k]
    cx, cy = _transform_points(header.crs, crs_out, *_pixel_xy(header, [nx / 2.0], [ny / 2.0]))
    sides: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for c, r in zip(cols, rows):
        x, y = _transform_points(header.crs, crs_out, *_pixel_xy(header, c, r))
        if not (np.isfinite(x).all() and np.isfinite(y).all()):
            raise TerrainFormatError(header.path, f"its area cannot be projected to {crs_out} (outside that CRS's area)")
        dx, dy = float(np.mean(x) - cx[0]), float(np.mean(y) - cy[0])
        side = ("E" if dx > 0 else "W") if abs(dx) > abs(dy) else ("N" if dy > 0 else "S")
        sides[side] = (x, y)
    if len(sides) != 4:
        raise TerrainFormatError(header.path, "its grid is rotated too far from north-up to crop a rectangle from")
    return (float(sides["W"][0].max()), float(sides["S"][1].max()), float(sides["E"][0].min()), float(sides["N"][1].min()))


def _bbox_in(src, crs_out: str, path: str) -> tuple[float, float, float, float]:
    w, s, e, n = (float(v) for v in src.bbox)
    if src.bbox_crs == "target":
        return w, s, e, n
    k = np.linspace(0.0, 1.0, _EDGE_POINTS)
    x = np.concatenate([w + (e - w) * k, w + (e - w) * k, w + 0 * k, e + 0 * k])
    y = np.concatenate([s + 0 * k, n + 0 * k, s + (n - s) * k, s + (n - s) * k])
    parse_crs(src.bbox_crs, "bbox_crs")
    bx, by = _transform_points(src.bbox_crs, crs_out, x, y)
    if not (np.isfinite(bx).all() and np.isfinite(by).all()):
        raise TerrainFormatError(path, f"bbox {_show_bbox(src.bbox)} ({src.bbox_crs}) cannot be projected to {crs_out}")
    return float(bx.min()), float(by.min()), float(bx.max()), float(by.max())


def _show_bbox(bbox) -> str:
    return "[" + ", ".join(f"{float(v):g}" for v in bbox) + "]"


def _lonlat_bounds(header: Raster) -> tuple[float, float, float, float]:
    from rasterio.warp import transform_bounds

    return tuple(float(v) for v in transform_bounds(header.crs, LONLAT, *header.bounds, densify_pts=21))


def _bbox_outside(header: Raster, src) -> TerrainFormatError:
    w, s, e, n = _lonlat_bounds(header)
    return TerrainFormatError(header.path, f"bbox {_show_bbox(src.bbox)} ({src.bbox_crs}) lies outside the data, which covers "
                                           f"longitudes {w:.6f}..{e:.6f} and latitudes {s:.6f}..{n:.6f}")


def plan_grid(header: Raster, src) -> Grid:
    """The output grid of ``src`` (a :class:`~terrain.geo.source.DemSource`) from its files' header."""
    crs_in = _source_crs(header)
    target = _target_crs(header, src, crs_in)
    _check_transform(header, target)
    same = target == header.crs or parse_crs(target, "crs") == crs_in
    t = header.transform
    as_is = (same and t.b == 0 and t.d == 0 and t.a > 0 and t.e < 0 and math.isclose(t.a, -t.e, rel_tol=1e-9)
             and src.size is None and (src.spacing is None or math.isclose(src.spacing, t.a, rel_tol=1e-9)))
    box = _footprint(header, target)
    if src.bbox is not None:
        b = _bbox_in(src, target, header.path)
        box = (max(box[0], b[0]), max(box[1], b[1]), min(box[2], b[2]), min(box[3], b[3]))
        if not (box[0] < box[2] and box[1] < box[3]):
            raise _bbox_outside(header, src)
    W, S, E, N = box
    if as_is:
        s = float(t.a)
        i0 = math.ceil((W - t.c) / s - 0.5 - _EPS)
        i1 = math.floor((E - t.c) / s - 0.5 + _EPS)
        j0 = math.ceil((t.f - N) / s - 0.5 - _EPS)
        j1 = math.floor((t.f - S) / s - 0.5 + _EPS)
        grid = Grid(target, s, t.c + (i0 + 0.5) * s, t.f - (j1 + 0.5) * s, i1 - i0 + 1, j1 - j0 + 1,
                    (j0, j1 + 1, i0, i1 + 1))
    elif src.size is not None:
        s = (E - W) / (src.size - 1)
        grid = Grid(target, s, W, S, int(src.size), int(math.floor((N - S) / s + _EPS)) + 1)
    else:
        if src.spacing is not None:
            s = float(src.spacing)
        else:
            # the source's cell size where the terrain is: at the centre of the (cropped) extent
            x, y = _centre_and_steps(header, target, _pixel_of(header, target, (W + E) / 2, (S + N) / 2))
            s = min(math.hypot(x[1] - x[0], y[1] - y[0]), math.hypot(x[2] - x[0], y[2] - y[0]))
            s = float(f"{s:.4g}") if s < 1000 else round(s)  # a round number a little finer than the source
        x0, y0 = round(math.ceil(W / s - _EPS) * s, 6), round(math.ceil(S / s - _EPS) * s, 6)
        nx = int(math.floor((E - x0) / s + _EPS)) + 1
        ny = int(math.floor((N - y0) / s + _EPS)) + 1
        grid = Grid(target, s, x0, y0, nx, ny)
    if grid.nx < 2 or grid.ny < 2:
        if src.bbox is not None:
            raise TerrainFormatError(header.path, f"bbox {_show_bbox(src.bbox)} holds {max(grid.nx, 0)} × {max(grid.ny, 0)} "
                                                  f"grid points of {grid.spacing:g} m; a terrain needs at least 2 × 2")
        raise TerrainFormatError(header.path, f"the data spans fewer than 2 × 2 grid points of {grid.spacing:g} m")
    if grid.nx > 65536 or grid.ny > 65536:
        raise TerrainParameterError("spacing", f"{grid.spacing:g} m makes a {grid.nx} × {grid.ny} grid; at most "
                                               "65536 points a side")
    return grid


def read_headers(src) -> Raster:
    """The header of ``src``'s file, or of the mosaic of its tiles."""
    from .readers import read_header

    heads = [read_header(p, source_crs=src.source_crs) for p in src.paths]
    return mosaic(heads, header=True)


def _read_data(src) -> Raster:
    return mosaic([read_raster(p, source_crs=src.source_crs) for p in src.paths])


def _source_window(header: Raster, grid: Grid, src) -> tuple[int, int, int, int] | None:
    """The source cells (row0, row1, col0, col1) the output grid needs: its outline taken back to the source,
    with room for the resampling kernel and for filling voids from beyond the edge; None: all of them."""
    ny, nx = header.shape
    margin = 4 + (int(math.ceil(src.max_fill_distance)) if src.fill_voids else 0)
    if grid.window is not None:
        j0, j1, i0, i1 = grid.window
    else:
        s = grid.spacing
        W, S, E, N = grid.x0 - s, grid.y0 - s, grid.x0 + grid.nx * s, grid.y0 + grid.ny * s
        k = np.linspace(0.0, 1.0, _EDGE_POINTS)
        x = np.concatenate([W + (E - W) * k, W + (E - W) * k, W + 0 * k, E + 0 * k])
        y = np.concatenate([S + 0 * k, N + 0 * k, S + (N - S) * k, S + (N - S) * k])
        cols, rows = _to_source(header, grid.crs, x, y)
        if not (np.isfinite(cols).all() and np.isfinite(rows).all()):
            return None
        i0, i1 = int(math.floor(cols.min())), int(math.ceil(cols.max()))
        j0, j1 = int(math.floor(rows.min())), int(math.ceil(rows.max()))
    r0, r1 = max(0, j0 - margin), min(ny, j1 + margin)
    c0, c1 = max(0, i0 - margin), min(nx, i1 + margin)
    if (r1 - r0) * (c1 - c0) > 0.8 * nx * ny:
        return None  # most of it: read it whole
    return r0, r1, c0, c1


def load_dem(src) -> Heightfield:
    """Build ``src`` (a :class:`~terrain.geo.source.DemSource`): see the module's text."""
    from rasterio.enums import Resampling
    from rasterio.errors import RasterioError
    from rasterio.fill import fillnodata
    from rasterio.warp import reproject

    header = read_headers(src)
    grid = plan_grid(header, src)
    window = _source_window(header, grid, src) if len(src.paths) == 1 else None
    if window is not None:  # a crop of one big file: read only what it needs
        raster = read_raster(src.paths[0], source_crs=src.source_crs, window=window)
        if grid.window is not None:
            j0, j1, i0, i1 = grid.window
            grid = replace(grid, window=(j0 - window[0], j1 - window[0], i0 - window[2], i1 - window[2]))
    else:
        raster = _read_data(src)
    path = raster.path
    z = raster.data
    voids = raster.void_count(src.nodata)  # counted in bands: no full-size mask when there are none
    filled_src = None
    src_nodata = raster.nodata if raster.nodata is not None and np.issubdtype(z.dtype, np.floating) else None
    if voids:
        void = raster.void_mask(src.nodata)
        z = z.astype(np.float32)  # a copy: the file's array is not changed
        z[void] = np.nan
        src_nodata = float("nan")
        if src.fill_voids:
            z = fillnodata(z, mask=(~void).view(np.uint8), max_search_distance=float(src.max_fill_distance))
            filled_src = void & ~np.isnan(z)
    if grid.window is not None:
        j0, j1, i0, i1 = grid.window
        out = np.array(z[j0:j1, i0:i1], dtype=np.float32)
        filled = filled_src[j0:j1, i0:i1] if filled_src is not None else None
    else:
        out = np.empty((grid.ny, grid.nx), np.float32)
        common = dict(src_transform=raster.transform, src_crs=raster.crs, dst_transform=grid.transform,
                      dst_crs=grid.crs)
        try:
            reproject(z, out, src_nodata=src_nodata, dst_nodata=float("nan"), resampling=Resampling[src.resampling],
                      **common)
        except RasterioError as exc:  # not expected on a grid planned above; said about the file, not as a traceback
            raise TerrainFormatError(path, f"cannot be reprojected to {grid.crs} ({exc})") from None
        filled = None
        if filled_src is not None and filled_src.any():
            f = np.zeros((grid.ny, grid.nx), np.uint8)
            reproject(filled_src.view(np.uint8), f, resampling=Resampling.nearest, **common)
            filled = f.view(bool)
    unit = raster.units if src.units == "auto" else src.units
    scale = vertical_factor(unit, path) * float(src.exaggeration)
    if scale != 1.0:
        out *= np.float32(scale)
    holes = np.isnan(out) if _any_nan(out) else None
    n_filled = int(np.count_nonzero(filled)) if filled is not None else 0
    n_unfilled = int(np.count_nonzero(holes)) if holes is not None else 0
    # voids are counted in the output grid (what the terrain holds), not in the cells read (crop + margin, tiles)
    meta: dict = {"source": "dem", "georef": grid.georef,
                  "dem": {"paths": list(src.paths), "crs": grid.crs, "voids": n_filled + n_unfilled,
                          "filled": n_filled, "unfilled": n_unfilled, "voids_read": voids, "units": unit or "m",
                          "exaggeration": float(src.exaggeration),
                          "read": list(window) if window is not None else [0, header.shape[0], 0, header.shape[1]]}}
    if n_filled:
        meta["filled"] = np.ascontiguousarray(filled[::-1])
    return Heightfield(out[::-1], grid.spacing, (0.0, 0.0), None if holes is None else holes[::-1], meta)


def _any_nan(z: np.ndarray, band: int = 256) -> bool:
    return any(np.isnan(z[r:r + band]).any() for r in range(0, z.shape[0], band))


def read_dem(path: str | os.PathLike | list | tuple, **options) -> Heightfield:
    """Read a survey DEM (a file, or a list of tiles) as a terrain in metres; ``options`` are
    :class:`~terrain.geo.source.DemSource`'s fields (crs, spacing, size, bbox, fill_voids, units, …).

    Example
    -------
    >>> hf = read_dem("N36W085.hgt", crs="EPSG:32616", resampling="cubic")   # doctest: +SKIP
    """
    from .source import DemSource

    paths = os.fspath(path) if isinstance(path, (str, os.PathLike)) else tuple(os.fspath(p) for p in path)
    try:
        src = DemSource(path=paths, **options)
    except TypeError as exc:
        raise TerrainParameterError("options", str(exc)) from None
    problems = src.settings_problems()  # the files' own problems come from the readers, naming the file
    if problems:
        name, message = problems[0]
        raise TerrainParameterError(name, message)
    return src.build()


@dataclass(frozen=True)
class DemInfo:
    """What ``farm terrain info`` prints for a DEM: its CRS, where it lies, its resolution and voids."""

    path: str
    crs: str
    crs_name: str
    shape: tuple[int, int]
    bounds_lonlat: tuple[float, float, float, float]
    resolution_m: tuple[float, float]
    voids: int
    height_range: tuple[float, float]
    units: str
    terrain_crs: str

    def describe(self) -> str:
        ny, nx = self.shape
        w, s, e, n = self.bounds_lonlat
        lo, hi = self.height_range
        return "\n".join([
            f"file        {self.path}",
            f"crs         {self.crs} ({self.crs_name})",
            f"size        {nx} x {ny} cells (columns x rows)",
            f"bounds      longitude {w:.6f} .. {e:.6f}, latitude {s:.6f} .. {n:.6f}",
            f"resolution  {self.resolution_m[0]:.2f} m east-west, {self.resolution_m[1]:.2f} m north-south (at the centre)",
            f"voids       {self.voids}",
            f"heights     {lo:.3f} .. {hi:.3f} {self.units}",
            f"terrain crs {self.terrain_crs} (crs: auto)",
        ])


def dem_info(path: str | os.PathLike | list | tuple, *, source_crs: str | None = None) -> DemInfo:
    """Summary of a DEM file (or mosaic): CRS, lon/lat bounds, ground resolution at the centre, voids."""
    from pyproj import Geod

    from .source import DemSource

    paths = os.fspath(path) if isinstance(path, (str, os.PathLike)) else tuple(os.fspath(p) for p in path)
    src = DemSource(path=paths, source_crs=source_crs)
    raster = _read_data(src)
    crs = _source_crs(raster)
    lon, lat = _centre_and_steps(raster, LONLAT)
    geod = Geod(ellps="WGS84")
    ew = geod.inv(lon[0], lat[0], lon[1], lat[1])[2]
    ns = geod.inv(lon[0], lat[0], lon[2], lat[2])[2]
    void = raster.void_mask()
    valid = raster.data[~void]
    rng = (float(valid.min()), float(valid.max())) if valid.size else (float("nan"), float("nan"))
    auth = crs.to_authority()
    return DemInfo(raster.path, f"{auth[0]}:{auth[1]}" if auth else crs.to_string(), crs.name, raster.shape,
                   _lonlat_bounds(raster), (float(ew), float(ns)), int(np.count_nonzero(void)), rng,
                   raster.units or "m", plan_grid(raster, src).crs)
