"""XYZ text point files: one ``x y z`` per line in metres (spaces, tabs or commas).

``#`` starts a comment; one header line of names (``x,y,z``) is skipped. Spot
heights read with :func:`read_points` as an (N, 3) array. :func:`read_xyz_grid`
reads a file whose points lie on a regular grid (as DEM exports do) as a
heightfield, missing grid points becoming no-data; scattered points need
gridding first (``terrain.gridding``). Values are written with 17 significant
digits, so round trips are exact.

Example
-------
>>> import numpy as np, tempfile, os
>>> p = os.path.join(tempfile.mkdtemp(), "p.xyz")
>>> write_points(p, np.array([[0.0, 0.0, 1.5], [10.0, 0.0, 2.5]]))
>>> read_points(p).tolist()
[[0.0, 0.0, 1.5], [10.0, 0.0, 2.5]]
"""
from __future__ import annotations

import io
import os

import numpy as np

from ..errors import TerrainFormatError
from ..heightfield import Heightfield
from ._atomic import atomic_write_text
from ._checks import require_finite

_MAX_SIDE = 65536

__all__ = ["read_points", "write_points", "read_xyz_grid", "write_xyz", "points_to_grid", "points_to_raster"]


def read_points(path: str | os.PathLike) -> np.ndarray:
    """Read x y z points as a float64 (N, 3) array."""
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except UnicodeDecodeError:
        raise TerrainFormatError(path, "not an XYZ text file (binary data)") from None
    text = text.replace(",", " ").replace(";", " ")
    lines = text.splitlines()
    skip = 0
    for i, line in enumerate(lines):
        s = line.split("#", 1)[0].strip()
        if not s:
            continue
        try:
            [float(t) for t in s.split()]
        except ValueError:
            skip = i + 1  # a header line of column names
        break
    try:
        pts = np.loadtxt(io.StringIO("\n".join(lines[skip:])), comments="#", dtype=np.float64, ndmin=2)
    except ValueError as exc:
        raise TerrainFormatError(path, f"expected three numbers per line (x y z): {exc}") from None
    if pts.size == 0:
        raise TerrainFormatError(path, "no points in the file")
    if pts.shape[1] < 3:
        raise TerrainFormatError(path, f"expected three numbers per line (x y z), found {pts.shape[1]}")
    finite = np.isfinite(pts[:, :3]).all(axis=1)
    if not finite.all():
        k = int(np.argmin(finite))
        raise TerrainFormatError(path, f"point {k + 1} ({' '.join(f'{v:g}' for v in pts[k, :3])}) is not three finite "
                                       "numbers")
    return np.ascontiguousarray(pts[:, :3])


def write_points(path: str | os.PathLike, points: np.ndarray) -> None:
    """Write an (N, 3) array as ``x y z`` lines (atomically)."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise TerrainFormatError(os.fspath(path), f"points must be (N, 3), got {pts.shape}")
    buf = io.StringIO()
    np.savetxt(buf, pts, fmt="%.17g")
    atomic_write_text(path, buf.getvalue())


def points_to_raster(points: np.ndarray, path: str = "<points>") -> tuple[np.ndarray, tuple[float, float], tuple[float, float]]:
    """Arrange points on a regular grid (the steps along x and y may differ, as in lon/lat files):
    heights (ny, nx) float64 with row 0 the lowest y and NaN for missing points, the first point
    (x0, y0) and the steps (dx, dy)."""
    pts = np.asarray(points, dtype=np.float64)
    x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
    steps, index = [], []
    for c in (x, y):
        u = np.unique(c)
        if u.size < 2:
            raise TerrainFormatError(path, "points do not span a 2-D grid (one row or column only)")
        step = float(np.min(np.diff(u)))
        step = float(u[-1] - u[0]) / round(float(u[-1] - u[0]) / step)  # the mean step: printed digits round each one
        f = (c - u[0]) / step
        if not f.max() < _MAX_SIDE:  # refuse before asking for a grid of that size
            raise TerrainFormatError(path, f"the points span {f.max() + 1:.6g} grid steps of {step:g}; at most "
                                           f"{_MAX_SIDE} points each way")
        k = np.rint(f).astype(np.int64)
        if np.max(np.abs(f - k)) > 1e-4:
            raise TerrainFormatError(path, "points are scattered, not on a regular grid; grid them first (terrain.gridding)")
        steps.append(step)
        index.append(k)
    if np.abs(z).max() > 3.4e38:
        raise TerrainFormatError(path, "heights beyond ±3.4e38 m do not fit a float32 heightfield")
    i, j = index
    nx, ny = int(i.max()) + 1, int(j.max()) + 1
    heights = np.full((ny, nx), np.nan, np.float64)
    heights[j, i] = z
    if np.count_nonzero(~np.isnan(heights)) != len(z):
        raise TerrainFormatError(path, "two points share one grid position")
    return heights, (float(x.min()), float(y.min())), (steps[0], steps[1])


def points_to_grid(points: np.ndarray, path: str = "<points>") -> Heightfield:
    """Arrange points that lie on a regular square grid as a :class:`Heightfield` (missing = no-data)."""
    heights, origin, (dx, dy) = points_to_raster(points, path)
    if not np.isclose(dx, dy, rtol=1e-6):
        raise TerrainFormatError(path, f"grid steps differ in x ({dx:g}) and y ({dy:g}); only square cells are supported "
                                       "(for lon/lat points read the file as a DEM: terrain.geo.read_dem with source_crs)")
    mask = np.isnan(heights)
    return Heightfield(heights.astype(np.float32), dx, origin, mask if mask.any() else None, {"format": "xyz"})


def read_xyz_grid(path: str | os.PathLike) -> Heightfield:
    """Read an XYZ file whose points lie on a regular grid as a heightfield."""
    path = os.fspath(path)
    return points_to_grid(read_points(path), path)


def write_xyz(path: str | os.PathLike, hf: Heightfield) -> None:
    """Write every grid point that has data as ``x y z`` (row by row from the south)."""
    require_finite(os.fspath(path), hf)
    ny, nx = hf.shape
    jj, ii = np.mgrid[0:ny, 0:nx]
    pts = np.column_stack([hf.origin[0] + ii.ravel() * hf.spacing, hf.origin[1] + jj.ravel() * hf.spacing, hf.heights.ravel().astype(np.float64)])
    if hf.nodata is not None:
        pts = pts[~hf.nodata.ravel()]
    write_points(path, pts)
