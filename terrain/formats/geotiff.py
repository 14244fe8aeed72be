"""GeoTIFF (.gtif, .geotiff) through rasterio.

A GeoTIFF with a CRS is read as a DEM (terrain.geo): one already projected in
metres as it is (exact heights, no resampling), any other — longitudes and
latitudes above all — reprojected to the UTM zone of its centre, never taken as
metres. The heightfield's origin is (0, 0) and ``metadata["georef"]`` says where
that lies. A GeoTIFF without a CRS (as this writer makes for a terrain with no
georef) is read as a north-up grid of square metre cells, its origin the centre
of the south-west pixel.

The writer keeps a terrain's georef: the CRS and the absolute position
(``georef.offset`` + ``origin``).
"""
from __future__ import annotations

import os

import numpy as np

from ..errors import TerrainFormatError
from ..heightfield import Heightfield

__all__ = ["read_geotiff", "write_geotiff"]


def _rasterio(path: str):
    try:
        import rasterio
    except ImportError:
        raise TerrainFormatError(
            path, "GeoTIFF needs rasterio, which is not installed (pip install rasterio), or use .tif for a plain 16-bit TIFF"
        ) from None
    return rasterio


def read_geotiff(path: str | os.PathLike) -> Heightfield:
    path = os.fspath(path)
    rasterio = _rasterio(path)
    try:
        with rasterio.open(path) as ds:
            has_crs = ds.crs is not None
            t = ds.transform
            z = None if has_crs else ds.read(1, masked=True)
    except rasterio.errors.RasterioError as exc:
        raise TerrainFormatError(path, f"not a readable GeoTIFF ({exc})") from None
    if has_crs:
        from ..geo.dem import read_dem

        hf = read_dem(path, fill_voids=False)
        return Heightfield(hf.heights, hf.spacing, hf.origin, hf.nodata, {**hf.metadata, "format": "geotiff"})
    if t.b != 0 or t.d != 0 or not np.isclose(abs(t.a), abs(t.e)):
        raise TerrainFormatError(path, "records no CRS, and its grid is not north-up with square cells: give the "
                                       "DEM's CRS (terrain.geo.read_dem(path, source_crs=...))")
    ny = z.shape[0]
    spacing = abs(t.a)
    x0 = t.c + 0.5 * t.a
    y0 = t.f + (ny - 0.5) * t.e
    mask = np.ma.getmaskarray(z)[::-1]
    heights = np.ma.filled(z.astype(np.float32), np.nan)[::-1]
    return Heightfield(heights, float(spacing), (float(x0), float(y0)), mask if mask.any() else None, {"format": "geotiff"})


def write_geotiff(path: str | os.PathLike, hf: Heightfield) -> None:
    from ._checks import require_finite

    path = os.fspath(path)
    require_finite(path, hf)
    rasterio = _rasterio(path)
    from rasterio.transform import from_origin

    from ._atomic import atomic_path

    ny, nx = hf.shape
    s = hf.spacing
    georef = hf.metadata.get("georef")
    e0, n0 = georef.offset if georef is not None else (0.0, 0.0)
    crs = georef.crs if georef is not None else hf.metadata.get("crs")
    transform = from_origin(e0 + hf.origin[0] - 0.5 * s, n0 + hf.origin[1] + (ny - 0.5) * s, s, s)
    z = hf.heights.astype(np.float32)
    if hf.nodata is not None:
        z = np.where(hf.nodata, np.float32(np.nan), z)
    with atomic_path(path) as tmp:
        with rasterio.open(tmp, "w", driver="GTiff", width=nx, height=ny, count=1, dtype="float32", transform=transform,
                           nodata=np.nan, crs=crs) as ds:
            ds.write(z[::-1], 1)
