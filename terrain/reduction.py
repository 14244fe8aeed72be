"""Data reduction of spot heights, after Bourke, "Data reduction in terrain modelling" (1994).

:func:`thin` is Bourke's filter: walk the points in order and keep a point only
if no point kept so far lies closer than ``distance``. The result is evenly
spread: no two kept points are closer than ``distance``, and every dropped point
lies within ``distance`` of a kept one.

:func:`thin_adaptive` is the improvement the paper proposes, keeping more points
where the height varies more. A point is dropped only if a kept point is near
it *in plan and in height*: closer than ``distance`` horizontally and within
``height_tolerance`` vertically (or closer than ``min_distance`` whatever the
heights). On flat ground it is Bourke's filter; on a slope g the kept spacing
shrinks to about ``height_tolerance / g``, so steep, detailed ground keeps its
points and flat ground (lakes, plains) keeps few.

Both report the number of triangles of the kept points' Delaunay TIN, the
figure Bourke quotes ("3 km radius, 316 polygons").

The walk is a numba kernel over a hashed grid of cell size ``distance``, so a
point is compared only with the kept points of its 3×3 cells: 600,000 points
take well under a second.

Example
-------
>>> from terrain.points import SpotHeights
>>> pts = SpotHeights.from_arrays([0, 0.5, 3, 3.2], [0, 0, 0, 1], [0, 0, 0, 0])
>>> r = thin(pts, 1.0)
>>> r.index.tolist(), r.n_triangles
([0, 2, 3], 1)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from .errors import TerrainParameterError
from .points import SpotHeights
from .tin import delaunay_triangles

__all__ = ["Reduction", "thin", "thin_adaptive"]


@dataclass(frozen=True, eq=False)
class Reduction:
    """The result of a thinning: the kept points and the figures that describe them.

    ``index`` holds the kept points' positions in the input, ascending.
    ``n_triangles`` is the number of triangles of their Delaunay TIN.
    """

    points: SpotHeights
    index: np.ndarray
    n_input: int
    n_triangles: int
    distance: float
    height_tolerance: float | None = None
    min_distance: float = 0.0

    @property
    def n_kept(self) -> int:
        return len(self.points)

    @property
    def fraction_kept(self) -> float:
        return self.n_kept / self.n_input if self.n_input else 0.0

    def summary(self) -> str:
        """One line: ``600000 → 2312 points (0.39 %), 4500 triangles, d = 1000 m``."""
        rule = f"d = {self.distance:g} m"
        if self.height_tolerance is not None:
            rule += f", dz = {self.height_tolerance:g} m, d_min = {self.min_distance:g} m"
        return (f"{self.n_input} → {self.n_kept} points ({100 * self.fraction_kept:.2f} %), "
                f"{self.n_triangles} triangles, {rule}")


@numba.njit(cache=True)
def _find(keys, k):
    # Binary search in the sorted unique cell keys; -1 when the cell holds no point.
    lo, hi = 0, keys.size
    while lo < hi:
        mid = (lo + hi) >> 1
        if keys[mid] < k:
            lo = mid + 1
        else:
            hi = mid
    if lo < keys.size and keys[lo] == k:
        return lo
    return -1


@numba.njit(cache=True)
def _thin_kernel(x, y, z, order, point_key, cell_keys, width, d2, dz, dmin2):
    # Greedy walk: a point survives unless a kept point in the 3×3 neighbouring cells
    # is within dmin, or within d in plan and dz in height. Kept points of a cell form
    # a linked list (head per cell, nxt per point).
    n = x.size
    head = np.full(cell_keys.size, -1, np.int64)
    nxt = np.full(n, -1, np.int64)
    kept = np.zeros(n, np.bool_)
    for t in range(order.size):
        p = order[t]
        key = point_key[p]
        redundant = False
        for dcx in range(-1, 2):
            for dcy in range(-1, 2):
                c = _find(cell_keys, key + dcx * width + dcy)
                if c < 0:
                    continue
                q = head[c]
                while q >= 0:
                    ex = x[q] - x[p]
                    ey = y[q] - y[p]
                    r2 = ex * ex + ey * ey
                    if r2 < dmin2 or (r2 < d2 and abs(z[q] - z[p]) < dz):
                        redundant = True
                        break
                    q = nxt[q]
                if redundant:
                    break
            if redundant:
                break
        if not redundant:
            c = _find(cell_keys, key)
            nxt[p] = head[c]
            head[c] = p
            kept[p] = True
    return kept


def _check_positive(name: str, value: float, allow_zero: bool = False) -> float:
    value = float(value)
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        raise TerrainParameterError(name, f"must be a finite number {'>= 0' if allow_zero else '> 0'} (metres), got {value}")
    return value


def _order(order, n: int) -> np.ndarray:
    if order is None:
        return np.arange(n, dtype=np.int64)
    order = np.asarray(order, dtype=np.int64)
    if order.shape != (n,) or not np.array_equal(np.sort(order), np.arange(n)):
        raise TerrainParameterError("order", f"must be a permutation of the {n} point indices")
    return order


def _reduce(points: SpotHeights, d: float, dz: float, dmin: float, order) -> np.ndarray:
    n = len(points)
    if n == 0:
        return np.zeros(0, bool)
    x = np.ascontiguousarray(points.x)
    y = np.ascontiguousarray(points.y)
    z = np.ascontiguousarray(points.z)
    # A cell a hair wider than d, so rounding in the division can never put two
    # points closer than d more than one cell apart.
    cell = d * (1.0 + 1e-9)
    cx = np.floor((x - x.min()) / cell).astype(np.int64)
    cy = np.floor((y - y.min()) / cell).astype(np.int64)
    width = int(cy.max()) + 3  # keys (cx, cy ± 1) never alias another occupied cell
    if (int(cx.max()) + 2) * width >= 2**62:
        raise TerrainParameterError("distance", f"{d:g} m is too small for the extent of the points")
    key = cx * width + cy
    cell_keys = np.unique(key)
    return _thin_kernel(x, y, z, _order(order, n), key, cell_keys, width, d * d, dz, dmin * dmin)


def _result(points, kept, d, dz, dmin, engine) -> Reduction:
    index = np.flatnonzero(kept)
    out = points.take(index)
    n_tri = int(delaunay_triangles(out.xy, engine).shape[0])
    return Reduction(out, index, len(points), n_tri, d, dz, dmin)


def thin(points: SpotHeights, distance: float, *, order=None, engine: str = "triangle") -> Reduction:
    """Bourke's filter: keep points so that no two are closer than ``distance`` (metres, in plan).

    Points are visited in input order (or ``order``, a permutation of the
    indices); a point is kept if no already-kept point is closer than
    ``distance``. Afterwards every dropped point lies closer than ``distance``
    to a kept one.

    Parameters
    ----------
    points : the spot heights.
    distance : the filter distance d in metres (> 0).
    order : optional visiting order (a permutation of ``range(len(points))``).
    engine : Delaunay engine used to count the triangles (see :mod:`terrain.tin`).

    Example
    -------
    >>> pts = SpotHeights.from_arrays(np.arange(10.0), np.zeros(10), np.zeros(10))
    >>> thin(pts, 2.5).index.tolist()
    [0, 3, 6, 9]
    """
    d = _check_positive("distance", distance)
    kept = _reduce(points, d, math.inf, 0.0, order)
    return _result(points, kept, d, None, 0.0, engine)


def thin_adaptive(points: SpotHeights, distance: float, height_tolerance: float, *,
                  min_distance: float = 0.0, order=None, engine: str = "triangle") -> Reduction:
    """Thin, keeping more points where the height varies more.

    A point is dropped when a kept point lies closer than ``min_distance``, or
    closer than ``distance`` in plan *and* within ``height_tolerance`` in height.
    So no two kept points p, q have ``r < min_distance`` or
    ``(r < distance and |zp − zq| < height_tolerance)``, with r their plan distance,
    and every dropped point has a kept point that meets one of those.

    Parameters
    ----------
    distance : plan distance within which similar heights are redundant (metres, > 0).
    height_tolerance : height difference below which two near points are redundant (metres, > 0).
    min_distance : points closer than this are always redundant (metres, 0 ≤ min_distance ≤ distance).

    Example
    -------
    >>> x = np.arange(10.0)
    >>> flat = SpotHeights.from_arrays(x, np.zeros(10), np.zeros(10))
    >>> steep = SpotHeights.from_arrays(x, np.zeros(10), 10 * x)
    >>> thin_adaptive(flat, 5.0, 5.0).n_kept, thin_adaptive(steep, 5.0, 5.0).n_kept
    (2, 10)
    """
    d = _check_positive("distance", distance)
    dz = _check_positive("height_tolerance", height_tolerance)
    dmin = _check_positive("min_distance", min_distance, allow_zero=True)
    if dmin > d:
        raise TerrainParameterError("min_distance", f"{dmin:g} m must not exceed distance ({d:g} m)")
    kept = _reduce(points, d, dz, dmin, order)
    return _result(points, kept, d, dz, dmin, engine)
