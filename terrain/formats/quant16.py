"""16-bit height quantisation shared by the integer formats (16-bit PNG/TIFF and raw .r16).

Heights map linearly onto 0..65535 over [height_min, height_max]; with a
no-data mask, 0 marks no data and heights use 1..65535. The error is at
most half a step: (max − min) / 65535 / 2.
"""
from __future__ import annotations

import numpy as np

from ..errors import TerrainFormatError
from ..heightfield import Heightfield

__all__ = ["quantise16", "dequantise16", "DEFAULT_IMAGE_RANGE"]

#: The range assumed for an integer height file that records none (reported as assumed).
DEFAULT_IMAGE_RANGE = (0.0, 1000.0)


def quantise16(hf: Heightfield, path: str) -> tuple[np.ndarray, dict]:
    """(uint16 codes, rows as ``hf`` — south first, metadata with the range and no-data code)."""
    z = hf.heights.astype(np.float64)
    mask = hf.nodata if hf.nodata is not None and hf.nodata.any() else None
    valid = z[~mask] if mask is not None else z.ravel()
    if valid.size == 0:
        raise TerrainFormatError(path, "every point is no-data; nothing to write")
    if not np.all(np.isfinite(valid)):
        raise TerrainFormatError(path, "heights contain NaN or infinity (mark such points as no-data)")
    lo, hi = float(valid.min()), float(valid.max())
    span = hi - lo if hi > lo else 1.0
    meta: dict = {"height_min": lo, "height_max": hi, "spacing": float(hf.spacing),
                  "origin": [float(o) for o in hf.origin]}
    if mask is not None:
        v = 1.0 + np.rint((z - lo) / span * 65534.0)
        v[mask] = 0
        meta["nodata"] = 0
    else:
        v = np.rint((z - lo) / span * 65535.0)
    return np.clip(v, 0, 65535).astype(np.uint16), meta


def dequantise16(v: np.ndarray, meta: dict, height_range=None,
                 path: str = "<heightfield>") -> tuple[np.ndarray, np.ndarray | None, dict]:
    """(heights float32, no-data mask or None, notes) from codes ``v`` (0..65535 as floats) and ``meta``."""
    notes: dict = {}
    if height_range is not None:
        lo, hi, where = height_range[0], height_range[1], "the height range given"
    elif "height_min" in meta and "height_max" in meta:
        lo, hi, where = meta["height_min"], meta["height_max"], "height_min/height_max in its description or sidecar"
    else:
        lo, hi, where = *DEFAULT_IMAGE_RANGE, ""
        notes["height_range_assumed"] = True
    try:
        lo, hi = float(lo), float(hi)
    except (TypeError, ValueError):
        raise TerrainFormatError(path, f"{where}: expected two numbers, got {lo!r}, {hi!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and hi >= lo and max(abs(lo), abs(hi)) <= 3e38):
        raise TerrainFormatError(path, f"{where}: expected finite heights with min ≤ max, got {lo:g}, {hi:g}")
    nodata = None
    if meta.get("nodata") == 0:
        nodata = v == 0
        z = np.where(nodata, np.nan, lo + (v - 1.0) / 65534.0 * (hi - lo))
        nodata = nodata if nodata.any() else None
    else:
        z = lo + v / 65535.0 * (hi - lo)
    return z.astype(np.float32), nodata, notes
