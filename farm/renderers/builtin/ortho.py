"""An orthophoto (a georeferenced RGB GeoTIFF) reprojected onto a terrain's grid as its ground colour.

The image is warped once per terrain with rasterio (bilinear) to a north-up
raster whose pixel centres sit on the terrain's grid points, ``k`` times finer
(k the photo's own resolution over the grid spacing, 1 to 4), so that the
renderer samples it exactly as a ``colormap``: corner-aligned with the grid,
rows from the south. A terrain without a georeference takes the image's CRS
coordinates as its local metres.
"""
from __future__ import annotations

import os
import weakref

import numpy as np

from terrain.heightfield import Heightfield

from ..errors import RenderError

__all__ = ["orthophoto_on_grid"]

MAX_SIDE = 8192  # texels a side at most

_CACHE: "weakref.WeakKeyDictionary[Heightfield, tuple[tuple, np.ndarray]]" = weakref.WeakKeyDictionary()


def orthophoto_on_grid(path: str, hf: Heightfield) -> np.ndarray:
    """(rows from south, cols, 3) float32 linear colour covering ``hf``'s grid, corners on its corner points."""
    key = (path, os.stat(path).st_mtime_ns)
    got = _CACHE.get(hf)
    if got is not None and got[0] == key:
        return got[1]
    out = _warp(path, hf)
    _CACHE[hf] = (key, out)
    return out


def _warp(path: str, hf: Heightfield) -> np.ndarray:
    import rasterio
    from rasterio.errors import RasterioError
    from rasterio.transform import Affine
    from rasterio.warp import Resampling, reproject

    georef = hf.metadata.get("georef")
    try:
        with rasterio.open(path) as src:
            if src.crs is None:
                raise RenderError("the orthophoto has no CRS; expected a georeferenced GeoTIFF", path=path)
            if src.count < 3 and src.count != 1:
                raise RenderError(f"the orthophoto has {src.count} bands; expected RGB (3 or 4) or grey (1)", path=path)
            bands = [1, 2, 3] if src.count >= 3 else [1, 1, 1]
            data = src.read(bands)
            scale = _scale(src.dtypes[0], data)
            src_crs, src_transform = src.crs, src.transform
            res = min(abs(src.res[0]), abs(src.res[1]))
            src_linear_units = src.crs.linear_units_factor[1] if src.crs.is_projected else None
    except RenderError:
        raise
    except (RasterioError, OSError) as exc:
        raise RenderError(f"cannot read the orthophoto: {exc}", path=path) from exc
    dst_crs = georef.crs if georef is not None else src_crs
    ex, ny_ = (georef.offset if georef is not None else (0.0, 0.0))
    sp = float(hf.spacing)
    ny, nx = hf.shape
    # texels per grid cell: the photo's resolution in metres where it is projected, else 1 … 4 from its size
    ground_res = res * (src_linear_units or 111320.0)
    k = int(min(max(round(sp / max(ground_res, 1e-9)), 1), 4))
    while ((nx - 1) * k + 1 > MAX_SIDE or (ny - 1) * k + 1 > MAX_SIDE) and k > 1:
        k -= 1
    w, h = (nx - 1) * k + 1, (ny - 1) * k + 1
    step = sp / k
    west = hf.origin[0] + ex - step / 2.0
    north = hf.origin[1] + (ny - 1) * sp + ny_ + step / 2.0
    dst_transform = Affine(step, 0.0, west, 0.0, -step, north)
    out = np.full((3, h, w), np.nan, np.float32)
    try:
        reproject(source=data.astype(np.float32) * np.float32(scale), destination=out, src_transform=src_transform,
                  src_crs=src_crs, dst_transform=dst_transform, dst_crs=dst_crs, resampling=Resampling.bilinear,
                  src_nodata=None, dst_nodata=np.nan)
    except Exception as exc:  # noqa: BLE001 - rasterio/PROJ raise several kinds
        raise RenderError(f"cannot reproject the orthophoto to the terrain's CRS {dst_crs}: {exc}", path=path) from exc
    if np.isnan(out).all():
        raise RenderError("the orthophoto does not overlap the terrain", path=path)
    from projections.imageio import srgb_to_linear

    rgb = np.nan_to_num(np.moveaxis(out, 0, -1)[::-1], nan=0.0)  # rows from the south; outside the photo: black
    return np.ascontiguousarray(srgb_to_linear(np.clip(rgb, 0.0, 1.0)), dtype=np.float32)


def _scale(dtype: str, data: np.ndarray) -> float:
    """What maps the photo's values to 0..1: by its integer type, or 1 for floats."""
    if np.issubdtype(np.dtype(dtype), np.integer):
        return 1.0 / float(np.iinfo(np.dtype(dtype)).max)
    return 1.0 if float(np.nanmax(data)) <= 1.0 + 1e-6 else 1.0 / 255.0

