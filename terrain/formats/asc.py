"""ESRI ASCII grid (.asc): a six-line header, then rows from the north edge.

Header keys (case-insensitive): ``ncols``, ``nrows``, ``xllcorner``|``xllcenter``,
``yllcorner``|``yllcenter``, ``cellsize``, optional ``NODATA_value``. A corner
reference is half a cell outside the first grid point, so ``origin =
xllcorner + cellsize/2``. The writer uses corners (what most tools expect) and
9 significant digits, which round-trips float32 exactly.

A ``<name>.prj`` beside the grid (ESRI's WKT, as GIS tools write it) gives its
coordinate reference system: :func:`read_asc` keeps its text as
``metadata["crs"]`` (``terrain.geo`` reprojects such grids to metres) and
:func:`write_asc` writes one when the heightfield carries ``metadata["crs"]``.

Example
-------
>>> import numpy as np, tempfile, os
>>> from terrain.heightfield import Heightfield
>>> p = os.path.join(tempfile.mkdtemp(), "g.asc")
>>> write_asc(p, Heightfield(np.array([[1, 2], [3, 4]], np.float32), spacing=5.0))
>>> read_asc(p).heights.tolist()
[[1.0, 2.0], [3.0, 4.0]]
"""
from __future__ import annotations

import io
import math
import os

import numpy as np

from ..errors import TerrainFormatError
from ..heightfield import Heightfield
from ._atomic import atomic_write_text

__all__ = ["read_asc", "write_asc", "probe_asc", "prj_path", "read_prj"]

NODATA = -9999.0
_MAX_SIDE = 1 << 20
_KEYS = ("ncols", "nrows", "xllcorner", "xllcenter", "yllcorner", "yllcenter", "cellsize", "nodata_value")


def read_asc(path: str | os.PathLike) -> Heightfield:
    """Read an ESRI ASCII grid; ``NODATA_value`` points become the no-data mask (NaN heights)."""
    path = os.fspath(path)
    try:
        with open(path, encoding="ascii", errors="strict") as fh:
            text = fh.read()
    except UnicodeDecodeError:
        raise TerrainFormatError(path, "not an ESRI ASCII grid (binary data)") from None
    lines = text.splitlines()
    header, n = _header(path, lines)
    nx, ny, cell = int(header["ncols"]), int(header["nrows"]), header["cellsize"]
    half = 0.5 * cell
    x0 = header["xllcenter"] if "xllcenter" in header else header.get("xllcorner", -half) + half
    y0 = header["yllcenter"] if "yllcenter" in header else header.get("yllcorner", -half) + half
    # values may wrap over lines in any way; read them as one stream of numbers
    try:
        values = np.array(" ".join(lines[n:]).split(), dtype=np.float64)
    except ValueError:
        for k in range(n, len(lines)):
            for tok in lines[k].split():
                try:
                    float(tok)
                except ValueError:
                    raise TerrainFormatError(path, f"line {k + 1}: expected a number, got {tok!r}") from None
        raise
    if values.size != nx * ny:
        raise TerrainFormatError(path, f"expected {nx}×{ny} = {nx * ny} values, found {values.size} (truncated?)")
    z = values.reshape(ny, nx)[::-1]
    if not np.isfinite(values).all() or np.abs(values).max() > 3.4e38:  # float32 holds the heights
        raise TerrainFormatError(path, "values must be finite numbers within ±3.4e38 (use NODATA_value for holes)")
    mask = None
    if "nodata_value" in header:
        mask = z == header["nodata_value"]
        z = np.where(mask, np.nan, z)
        mask = mask if mask.any() else None
    meta = {"format": "asc"}
    crs = read_prj(path)
    if crs is not None:
        meta["crs"] = crs
    return Heightfield(z.astype(np.float32), float(cell), (float(x0), float(y0)), mask, meta)


def prj_path(path: str | os.PathLike) -> str:
    """The ``.prj`` beside ``path``: ``dem.asc`` → ``dem.prj``."""
    return os.path.splitext(os.fspath(path))[0] + ".prj"


def read_prj(path: str | os.PathLike) -> str | None:
    """The CRS text of the ``.prj`` beside ``path`` (None when there is none); one pyproj cannot read is an
    error naming the ``.prj``."""
    prj = prj_path(path)
    if not os.path.isfile(prj):
        return None
    try:
        with open(prj, encoding="utf-8", errors="strict") as fh:
            text = fh.read().strip()
    except UnicodeDecodeError:
        raise TerrainFormatError(prj, "not a .prj file (binary data); expected the grid's CRS as WKT") from None
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    try:
        CRS.from_user_input(text)
    except CRSError as exc:
        raise TerrainFormatError(prj, f"the CRS cannot be read (expected WKT such as GIS tools write; {exc})") from None
    return text


def _header(path: str, lines: list[str]) -> tuple[dict[str, float], int]:
    """The header's keys and values, and the index of the first data line."""
    header: dict[str, float] = {}
    n = 0
    while n < len(lines):
        parts = lines[n].split()
        if not parts:
            n += 1
            continue
        key = parts[0].lower()
        if key not in _KEYS:
            break
        if len(parts) != 2:
            raise TerrainFormatError(path, f"line {n + 1}: expected '{parts[0]} <number>', got {lines[n]!r}")
        try:
            header[key] = float(parts[1])
        except ValueError:
            raise TerrainFormatError(path, f"line {n + 1}: {parts[0]} expects a number, got {parts[1]!r}") from None
        if not math.isfinite(header[key]):
            raise TerrainFormatError(path, f"line {n + 1}: {parts[0]} must be a finite number, got {parts[1]!r}")
        n += 1
    for key in ("ncols", "nrows", "cellsize"):
        if key not in header:
            raise TerrainFormatError(path, f"not an ESRI ASCII grid: header has no '{key}' (line {n + 1})")
    nx, ny, cell = header["ncols"], header["nrows"], header["cellsize"]
    if not (2 <= nx <= _MAX_SIDE and 2 <= ny <= _MAX_SIDE and nx == int(nx) and ny == int(ny)) or not cell > 0:
        raise TerrainFormatError(path, f"bad header: ncols {nx:g}, nrows {ny:g}, cellsize {cell:g} (expected whole "
                                       f"numbers of 2..{_MAX_SIDE} points and a positive cell size)")
    return header, n


def probe_asc(path: str | os.PathLike) -> None:
    """Check an ESRI ASCII grid's header without reading its values (for ``farm validate``)."""
    path = os.fspath(path)
    try:
        with open(path, encoding="ascii", errors="strict") as fh:
            head = [fh.readline(4096) for _ in range(8)]
    except UnicodeDecodeError:
        raise TerrainFormatError(path, "not an ESRI ASCII grid (binary data)") from None
    _header(path, head)


def write_asc(path: str | os.PathLike, hf: Heightfield) -> None:
    """Write ``hf`` as an ESRI ASCII grid (atomically), no-data as -9999."""
    path = os.fspath(path)
    ny, nx = hf.shape
    z = hf.heights.astype(np.float64)
    nodata = NODATA
    if hf.nodata is not None and hf.nodata.any():
        valid = z[~hf.nodata]
        while np.any(valid == nodata):
            nodata *= 10
        z = np.where(hf.nodata, nodata, z)
    if not np.all(np.isfinite(z)):
        raise TerrainFormatError(path, "heights contain NaN or infinity (mark such points as no-data)")
    half = 0.5 * hf.spacing
    georef = hf.metadata.get("georef")  # a geo-referenced terrain is written at its place in its CRS
    e0, n0 = georef.offset if georef is not None else (0.0, 0.0)
    buf = io.StringIO()
    buf.write(f"ncols {nx}\nnrows {ny}\nxllcorner {e0 + hf.origin[0] - half!r}\nyllcorner {n0 + hf.origin[1] - half!r}\n")
    buf.write(f"cellsize {float(hf.spacing)!r}\nNODATA_value {nodata:g}\n")
    np.savetxt(buf, z[::-1], fmt="%.9g")
    crs = georef.crs if georef is not None else hf.metadata.get("crs")
    if crs:  # the .prj first: a grid never stands beside a stale .prj of another CRS
        from pyproj import CRS

        parsed = CRS.from_user_input(crs)
        atomic_write_text(prj_path(path), parsed.to_wkt("WKT1_ESRI") or parsed.to_wkt())
    atomic_write_text(path, buf.getvalue())
