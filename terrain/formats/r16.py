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
from ._atomic import atomic_path
from .image import _geometry, read_sidecar
from .quant16 import dequantise16, quantise16

__all__ = ["read_r16", "write_r16", "probe_r16"]


def read_r16(
    path: str | os.PathLike,
    *,
    shape: tuple[int, int] | None = None,
    height_range: tuple[float, float] | None = None,
) -> Heightfield:
    """Read a raw uint16 heightmap; ``shape`` is (rows, columns)."""
    path = os.fspath(path)
    meta = read_sidecar(path)
    ny, nx = _shape(path, meta, shape)
    v = np.fromfile(path, dtype="<u2", count=ny * nx).reshape(ny, nx)[::-1].astype(np.float64)
    z, nodata, notes = dequantise16(v, meta, height_range, path)
    out: dict = {"format": "r16", **notes}
    spacing, origin = _geometry(meta, path)
    return Heightfield(z, spacing, origin, nodata, out)


def _shape(path: str, meta: dict, shape) -> tuple[int, int]:
    """(rows, columns) from ``shape``, else the sidecar, else a square; checked against the file's size."""
    size = os.path.getsize(path)
    if size % 2:
        raise TerrainFormatError(path, f"{size} bytes is not a whole number of 16-bit samples")
    n = size // 2
    if shape is None and "shape" in meta:
        shape = meta["shape"]
    if shape is None:
        side = math.isqrt(n)
        if side * side != n:
            raise TerrainFormatError(path, f"{n} samples is not a square grid; give shape=(rows, columns) or a .json sidecar")
        shape = (side, side)
    try:
        ny, nx = (int(v) for v in shape)
    except (TypeError, ValueError):
        raise TerrainFormatError(path, f"shape: expected [rows, columns], got {shape!r}") from None
    if ny < 2 or nx < 2:
        raise TerrainFormatError(path, f"shape {ny}×{nx}: a heightfield needs at least 2 × 2")
    if ny * nx != n:
        raise TerrainFormatError(path, f"shape {ny}×{nx} needs {2 * ny * nx} bytes, the file has {size} (truncated?)")
    return ny, nx


def probe_r16(path: str | os.PathLike) -> None:
    """Check a raw heightmap's size against its sidecar without reading it (for ``farm validate``)."""
    path = os.fspath(path)
    meta = read_sidecar(path)
    _shape(path, meta, None)
    _geometry(meta, path)


def write_r16(path: str | os.PathLike, hf: Heightfield) -> None:
    """Write ``hf`` as raw little-endian uint16 plus its ``.json`` sidecar (both atomically)."""
    path = os.fspath(path)
    v, quant = quantise16(hf, path)
    meta = {"shape": list(hf.shape), **quant}
    data = v.astype("<u2")[::-1].tobytes()
    # both files are complete before either replaces its old version, so a failed write never leaves a new
    # sidecar beside old samples
    with atomic_path(path) as tmp_data, atomic_path(path + ".json") as tmp_side:
        with open(tmp_data, "wb") as fh:
            fh.write(data)
        with open(tmp_side, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(json.dumps(meta, indent=1) + "\n")
