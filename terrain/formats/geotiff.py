"""GeoTIFF (.gtif, .geotiff) through rasterio, an optional extra (``pip install tgs-farm[geotiff]``).

Only north-up grids with square pixels are read; the origin is the centre of the
south-west pixel in the file's CRS units (assumed metres).
"""
from __future__ import annotations

import os

import numpy as np

from ..errors import TerrainFormatError
from ..heightfield import Heightfield

__all__ = ["read_geotiff", "write_geotiff"]


def _rasterio(path: str):
    try:
        import rasterio  # optional extra
    except ImportError:
        raise TerrainFormatError(
            path, "GeoTIFF needs rasterio, which is not installed (pip install 'tgs-farm[geotiff]'), or use .tif for a plain 16-bit TIFF"
        ) from None
    return rasterio


def read_geotiff(path: str | os.PathLike) -> Heightfield:
    path = os.fspath(path)
    rasterio = _rasterio(path)
    try:
        with rasterio.open(path) as ds:
            z = ds.read(1, masked=True)
            t = ds.transform
    except rasterio.errors.RasterioError as exc:
        raise TerrainFormatError(path, f"not a readable GeoTIFF ({exc})") from None
    if t.b != 0 or t.d != 0 or not np.isclose(abs(t.a), abs(t.e)):
        raise TerrainFormatError(path, "only north-up GeoTIFFs with square pixels are supported")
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
    transform = from_origin(hf.origin[0] - 0.5 * s, hf.origin[1] + (ny - 0.5) * s, s, s)
    z = hf.heights.astype(np.float32)
    if hf.nodata is not None:
        z = np.where(hf.nodata, np.float32(np.nan), z)
    with atomic_path(path) as tmp:
        with rasterio.open(tmp, "w", driver="GTiff", width=nx, height=ny, count=1, dtype="float32", transform=transform, nodata=np.nan) as ds:
            ds.write(z[::-1], 1)
