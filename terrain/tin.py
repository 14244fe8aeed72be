"""Delaunay triangulated irregular networks (TINs) of spot heights.

Two engines triangulate: Shewchuk's Triangle (the ``triangle`` package) and
Qhull (``scipy.spatial.Delaunay``). Triangle is the default because it is the
faster by a wide margin on terrain-sized inputs (measured with
``python benchmarks/bench_terrain_geometry.py``: 600,000 uniform points,
Triangle 0.71 s, Qhull 4.8 s on a quiet 2-CPU machine, 5.5–7× across loaded
runs, both 1,199,960 triangles); Qhull stays
available as ``engine="qhull"`` for cross-checks.

Triangles are returned counter-clockwise seen from above (+z), so the faces of
the mesh a TIN becomes face up.

Example
-------
>>> from terrain.points import SpotHeights
>>> pts = SpotHeights.from_arrays([0, 1, 0, 1], [0, 0, 1, 1], [0, 1, 1, 2])
>>> triangulate(pts).n_triangles
2
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import TerrainError, TerrainParameterError
from .points import SpotHeights

__all__ = ["Tin", "triangulate", "delaunay_triangles", "DELAUNAY_ENGINES"]


def _triangle_engine(xy: np.ndarray) -> np.ndarray:
    import triangle

    out = triangle.triangulate({"vertices": xy}, "Q")  # Q: quiet; no switches = plain Delaunay
    tris = out.get("triangles")
    if tris is None:  # all points collinear
        return np.empty((0, 3), np.int64)
    if out["vertices"].shape[0] != xy.shape[0]:
        raise TerrainError("triangle renumbered the vertices; cannot map triangles to spot heights")
    return np.asarray(tris, dtype=np.int64)


def _qhull_engine(xy: np.ndarray) -> np.ndarray:
    from scipy.spatial import Delaunay, QhullError

    try:
        tris = Delaunay(xy).simplices.astype(np.int64)
    except QhullError:  # collinear or otherwise flat input: no triangles
        return np.empty((0, 3), np.int64)
    a, b, c = xy[tris[:, 0]], xy[tris[:, 1]], xy[tris[:, 2]]
    cw = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]) < 0
    tris[cw] = tris[cw][:, [0, 2, 1]]
    return tris


DELAUNAY_ENGINES: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "triangle": _triangle_engine,
    "qhull": _qhull_engine,
}


def delaunay_triangles(xy: np.ndarray, engine: str = "triangle") -> np.ndarray:
    """Delaunay triangles of 2-D points as an (m, 3) int64 array of point indices.

    Fewer than three points, or points all on one line, give no triangles.
    Duplicate points are triangulated once; their twins appear in no triangle.

    Parameters
    ----------
    xy : (n, 2) array of x, y in metres.
    engine : ``"triangle"`` (default, the faster) or ``"qhull"``.

    Example
    -------
    >>> delaunay_triangles(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])).tolist()
    [[0, 1, 2]]
    """
    try:
        fn = DELAUNAY_ENGINES[engine]
    except KeyError:
        raise TerrainParameterError(
            "engine", f"unknown Delaunay engine {engine!r}; known: {', '.join(sorted(DELAUNAY_ENGINES))}"
        ) from None
    xy = np.ascontiguousarray(np.asarray(xy, dtype=np.float64))
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise TerrainError(f"expected (n, 2) points, got shape {xy.shape}")
    if xy.shape[0] < 3:
        return np.empty((0, 3), np.int64)
    tris = fn(xy)
    if engine == "triangle" and tris.shape[0]:
        # Triangle orients counter-clockwise; keep that promise even if a build differs.
        a, b, c = xy[tris[:, 0]], xy[tris[:, 1]], xy[tris[:, 2]]
        cw = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]) < 0
        if cw.any():
            tris[cw] = tris[cw][:, [0, 2, 1]]
    return tris


@dataclass(frozen=True, eq=False)
class Tin:
    """Spot heights and their Delaunay triangles (indices into ``points``, CCW from above)."""

    points: SpotHeights
    triangles: np.ndarray

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.shape[0])

    def area(self) -> float:
        """Plan (horizontal) area covered, in m² — the convex hull's area."""
        xy = self.points.xy
        a, b, c = (xy[self.triangles[:, k]] for k in range(3))
        cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        return float(0.5 * cross.sum())

    def to_mesh(self):
        """The TIN as a :class:`terrain.mesh.Mesh` (vertices are the spot heights, metres)."""
        from .mesh import Mesh

        return Mesh(self.points.xyz.copy(), self.triangles.copy())


def triangulate(points: SpotHeights, engine: str = "triangle") -> Tin:
    """The Delaunay TIN of ``points`` (triangulated in plan, x and y).

    Example
    -------
    >>> pts = SpotHeights.from_arrays([0, 2, 1, 1], [0, 0, 2, 0.5], [0, 0, 0, 1])
    >>> triangulate(pts).n_triangles
    3
    """
    return Tin(points, delaunay_triangles(points.xy, engine))
