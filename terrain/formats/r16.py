"""Raw 16-bit heightmaps (.r16, .raw) as game engines (Unity, Unreal, World Machine) use them.

Little-endian unsigned 16-bit samples, no header, rows from the north edge
(image order, as those tools export and import by default). The file says
nothing about its size or heights, so the writer also writes a JSON sidecar
``<file>.json`` (``shape``, ``height_min``, ``height_max``, ``spacing``,
``origin``). Without a sidecar the reader assumes a square grid and 0..1000 m
unless given ``shape=`` and ``height_range=``. Quantisation as 16-bit PNG.

Example
-------
>>> import numpy as np, tempfile, os
>>> from terrain.heightfield import Heightfield
>>> p = os.path.join(tempfile.mkdtemp(), "h.r16")
>>> write_r16(p, Heightfield(np.array([[0, 65535], [1, 2]], np.float32)))
>>> read_r16(p).heights.tolist()
[[0.0, 65535.0], [1.0, 2.0]]
"""
from __future__ import annotations

import json
import math
import os

import numpy as np

from ..errors import TerrainFormatError
from ..heightfield import Heightfield
from ._atomic import atomic_write_bytes, atomic_write_text
from .image import DEFAULT_IMAGE_RANGE, read_sidecar

__all__ = ["read_r16", "write_r16"]


def read_r16(
    path: str | os.PathLike,
    *,
    shape: tuple[int, int] | None = None,
    height_range: tuple[float, float] | None = None,
) -> Heightfield:
    """Read a raw uint16 heightmap; ``shape`` is (rows, columns)."""
    path = os.fspath(path)
    meta = read_sidecar(path)
    size = os.path.getsize(path)
    if size % 2:
        raise TerrainFormatError(path, f"{size} bytes is not a whole number of 16-bit samples")
    n = size // 2
    if shape is None and "shape" in meta:
        shape = tuple(int(s) for s in meta["shape"])
    if shape is None:
        side = math.isqrt(n)
        if side * side != n:
            raise TerrainFormatError(path, f"{n} samples is not a square grid; give shape=(rows, columns) or a .json sidecar")
        shape = (side, side)
    ny, nx = shape
    if ny * nx != n:
        raise TerrainFormatError(path, f"shape {ny}×{nx} needs {2 * ny * nx} bytes, the file has {size} (truncated?)")
    v = np.fromfile(path, dtype="<u2").reshape(ny, nx)[::-1].astype(np.float64)
    out: dict = {"format": "r16"}
    if height_range is not None:
        lo, hi = map(float, height_range)
    elif "height_min" in meta and "height_max" in meta:
        lo, hi = float(meta["height_min"]), float(meta["height_max"])
    else:
        lo, hi = DEFAULT_IMAGE_RANGE
        out["height_range_assumed"] = True
    nodata = None
    if meta.get("nodata") == 0:
        nodata = v == 0
        z = np.where(nodata, np.nan, lo + (v - 1.0) / 65534.0 * (hi - lo))
        nodata = nodata if nodata.any() else None
    else:
        z = lo + v / 65535.0 * (hi - lo)
    spacing = float(meta.get("spacing", 30.0))
    origin = tuple(float(o) for o in meta.get("origin", (0.0, 0.0)))
    return Heightfield(z.astype(np.float32), spacing, origin, nodata, out)  # type: ignore[arg-type]


def write_r16(path: str | os.PathLike, hf: Heightfield) -> None:
    """Write ``hf`` as raw little-endian uint16 plus its ``.json`` sidecar (both atomically)."""
    path = os.fspath(path)
    z = hf.heights.astype(np.float64)
    mask = hf.nodata if hf.nodata is not None and hf.nodata.any() else None
    valid = z[~mask] if mask is not None else z.ravel()
    if valid.size == 0 or not np.all(np.isfinite(valid)):
        raise TerrainFormatError(path, "heights must be finite where there is data")
    lo, hi = float(valid.min()), float(valid.max())
    span = hi - lo if hi > lo else 1.0
    meta = {"shape": list(hf.shape), "height_min": lo, "height_max": hi, "spacing": float(hf.spacing), "origin": [float(o) for o in hf.origin]}
    if mask is not None:
        v = 1.0 + np.rint((z - lo) / span * 65534.0)
        v[mask] = 0
        meta["nodata"] = 0
    else:
        v = np.rint((z - lo) / span * 65535.0)
    data = np.clip(v, 0, 65535).astype("<u2")[::-1].tobytes()
    atomic_write_text(path + ".json", json.dumps(meta, indent=1) + "\n")
    atomic_write_bytes(path, data)
