"""Spot heights: scattered (x, y, z) samples of a surface, in metres.

Survey data, digitised contours and XYZ point files all arrive as spot
heights; :mod:`terrain.reduction` thins them, :mod:`terrain.tin` triangulates
them and :mod:`terrain.gridding` turns them into a :class:`~terrain.Heightfield`.

Example
-------
>>> pts = SpotHeights.from_arrays([0, 10, 0], [0, 0, 10], [1.0, 2.0, 3.0])
>>> len(pts), pts.bounds
(3, (0.0, 0.0, 10.0, 10.0))
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import TerrainError
from .heightfield import Heightfield

__all__ = ["SpotHeights", "read_spot_heights", "write_spot_heights"]


@dataclass(frozen=True, eq=False)
class SpotHeights:
    """An (n, 3) float64 array of x, y, z in metres (z the altitude, docs/conventions.md).

    Every coordinate must be finite. ``metadata`` carries free-form provenance
    (file name, survey, …) and is not used by the algorithms.

    Example
    -------
    >>> SpotHeights(np.array([[0.0, 0.0, 5.0], [1.0, 2.0, 6.0]])).z
    array([5., 6.])
    """

    xyz: np.ndarray
    metadata: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        a = np.asarray(self.xyz, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != 3:
            raise TerrainError(f"spot heights must be an (n, 3) array of x, y, z; got shape {a.shape}")
        if a.size and not np.isfinite(a).all():
            bad = int(np.flatnonzero(~np.isfinite(a).all(axis=1))[0])
            raise TerrainError(f"spot height {bad} is not finite: {a[bad].tolist()}")
        a = np.ascontiguousarray(a)
        a.setflags(write=False)
        object.__setattr__(self, "xyz", a)

    # -- construction -------------------------------------------------------------
    @classmethod
    def from_arrays(cls, x, y, z, metadata: dict | None = None) -> "SpotHeights":
        """Build from three equal-length 1-D sequences.

        Example
        -------
        >>> len(SpotHeights.from_arrays([0, 1], [0, 1], [3, 4]))
        2
        """
        x, y, z = (np.asarray(v, dtype=np.float64).ravel() for v in (x, y, z))
        if not (x.shape == y.shape == z.shape):
            raise TerrainError(f"x, y, z lengths differ: {x.size}, {y.size}, {z.size}")
        return cls(np.column_stack([x, y, z]), dict(metadata or {}))

    @classmethod
    def from_heightfield(cls, hf: Heightfield) -> "SpotHeights":
        """Every grid point of ``hf`` that has a height, at its world position.

        Example
        -------
        >>> hf = Heightfield(np.arange(6, dtype=np.float32).reshape(2, 3), spacing=10.0)
        >>> SpotHeights.from_heightfield(hf).xyz[-1].tolist()
        [20.0, 10.0, 5.0]
        """
        ny, nx = hf.shape
        jj, ii = np.mgrid[0:ny, 0:nx]
        keep = np.ones(hf.shape, bool) if hf.nodata is None else ~hf.nodata
        x = hf.origin[0] + ii[keep] * hf.spacing
        y = hf.origin[1] + jj[keep] * hf.spacing
        return cls.from_arrays(x, y, hf.heights[keep].astype(np.float64), {"source": "heightfield"})

    @classmethod
    def sample(cls, hf: Heightfield, n: int, seed: int = 0) -> "SpotHeights":
        """``n`` uniformly random spot heights of ``hf`` (bilinear between grid points).

        A stand-in for a survey: the points lie exactly on the bilinear surface of
        ``hf``, so gridding and thinning can be checked against it. Points whose
        cell touches no-data are dropped, so fewer than ``n`` may come back.

        Example
        -------
        >>> hf = Heightfield(np.zeros((5, 5), np.float32), spacing=1.0)
        >>> len(SpotHeights.sample(hf, 100, seed=1))
        100
        """
        if n < 0:
            raise TerrainError(f"number of spot heights must be >= 0, got {n}")
        rng = np.random.default_rng(seed)
        ny, nx = hf.shape
        u = rng.uniform(0.0, nx - 1, n)
        v = rng.uniform(0.0, ny - 1, n)
        i0 = np.minimum(u.astype(np.int64), nx - 2)
        j0 = np.minimum(v.astype(np.int64), ny - 2)
        fu, fv = u - i0, v - j0
        h = hf.heights.astype(np.float64)
        z = ((1 - fu) * (1 - fv) * h[j0, i0] + fu * (1 - fv) * h[j0, i0 + 1]
             + (1 - fu) * fv * h[j0 + 1, i0] + fu * fv * h[j0 + 1, i0 + 1])
        keep = np.ones(n, bool)
        if hf.nodata is not None:
            m = hf.nodata
            keep = ~(m[j0, i0] | m[j0, i0 + 1] | m[j0 + 1, i0] | m[j0 + 1, i0 + 1])
        x = hf.origin[0] + u * hf.spacing
        y = hf.origin[1] + v * hf.spacing
        return cls.from_arrays(x[keep], y[keep], z[keep], {"source": "sample", "seed": seed})

    # -- access ---------------------------------------------------------------------
    def __len__(self) -> int:
        return self.xyz.shape[0]

    @property
    def x(self) -> np.ndarray:
        return self.xyz[:, 0]

    @property
    def y(self) -> np.ndarray:
        return self.xyz[:, 1]

    @property
    def z(self) -> np.ndarray:
        return self.xyz[:, 2]

    @property
    def xy(self) -> np.ndarray:
        return self.xyz[:, :2]

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) in metres; NaNs when empty."""
        if not len(self):
            return (float("nan"),) * 4
        lo, hi = self.xyz[:, :2].min(axis=0), self.xyz[:, :2].max(axis=0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    def height_range(self) -> tuple[float, float]:
        if not len(self):
            return (float("nan"), float("nan"))
        return (float(self.z.min()), float(self.z.max()))

    def take(self, index) -> "SpotHeights":
        """The points at ``index`` (integer indices or a boolean mask), same metadata."""
        return SpotHeights(self.xyz[np.asarray(index)], dict(self.metadata))


def read_spot_heights(path) -> SpotHeights:
    """Spot heights from an XYZ text file (``x y z`` per line; see :mod:`terrain.formats.xyz`).

    Example
    -------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "s.xyz")
    >>> write_spot_heights(p, SpotHeights.from_arrays([0, 5], [0, 0], [1, 2]))
    >>> read_spot_heights(p).z.tolist()
    [1.0, 2.0]
    """
    import os

    from .errors import TerrainFormatError
    from .formats.xyz import read_points

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise TerrainFormatError(path, "no such file" if not os.path.exists(path) else "not a file")
    xyz = read_points(path)
    bad = ~np.isfinite(xyz).all(axis=1)
    if bad.any():
        raise TerrainFormatError(path, f"point {int(np.flatnonzero(bad)[0]) + 1} is not finite")
    return SpotHeights(xyz, {"path": path})


def write_spot_heights(path, points: SpotHeights) -> None:
    """Write spot heights as an XYZ text file, atomically (17 significant digits: exact)."""
    from .formats.xyz import write_points

    write_points(path, points.xyz)
