"""The heightfield every terrain module passes around."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import TerrainParameterError

__all__ = ["Heightfield"]


@dataclass(frozen=True, eq=False)
class Heightfield:
    """Heights in metres, ``heights[y, x]`` with row 0 the southern edge (docs/conventions.md).

    Grid point (i, j) — column i, row j — sits at world
    ``(origin[0] + i·spacing, origin[1] + j·spacing)``. ``nodata`` is an
    optional boolean mask, True where there is no height.

    Example
    -------
    >>> hf = Heightfield(np.zeros((3, 4), np.float32), spacing=10.0)
    >>> hf.extent
    (0.0, 0.0, 30.0, 20.0)
    """

    heights: np.ndarray
    spacing: float = 30.0
    origin: tuple[float, float] = (0.0, 0.0)
    nodata: np.ndarray | None = None
    metadata: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        h = np.asarray(self.heights)
        if h.ndim != 2 or min(h.shape) < 2:
            raise TerrainParameterError("heights", f"expected a 2-D array of at least 2×2, got shape {h.shape}")
        if h.dtype != np.float32:
            h = h.astype(np.float32)
        object.__setattr__(self, "heights", h)
        if not (self.spacing > 0):
            raise TerrainParameterError("spacing", f"must be a positive number of metres, got {self.spacing}")
        if self.nodata is not None:
            m = np.asarray(self.nodata, dtype=bool)
            if m.shape != h.shape:
                raise TerrainParameterError("nodata", f"the mask's shape {m.shape} differs from the heights' {h.shape}")
            object.__setattr__(self, "nodata", m)

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape  # (ny, nx)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) in metres."""
        ny, nx = self.heights.shape
        x0, y0 = self.origin
        return (x0, y0, x0 + (nx - 1) * self.spacing, y0 + (ny - 1) * self.spacing)

    def height_range(self) -> tuple[float, float]:
        h = self.heights if self.nodata is None else self.heights[~self.nodata]
        return (float(np.min(h)), float(np.max(h))) if h.size else (float("nan"), float("nan"))

    def with_heights(self, heights: np.ndarray) -> "Heightfield":
        return Heightfield(heights, self.spacing, self.origin, self.nodata, dict(self.metadata))

    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """World x of each column and y of each row, in metres (float64).

        Example
        -------
        >>> xs, ys = Heightfield(np.zeros((2, 3)), spacing=5.0, origin=(10.0, 0.0)).coordinates()
        >>> xs.tolist(), ys.tolist()
        ([10.0, 15.0, 20.0], [0.0, 5.0])
        """
        ny, nx = self.heights.shape
        return (self.origin[0] + np.arange(nx) * self.spacing, self.origin[1] + np.arange(ny) * self.spacing)

    def height_at(self, x, y) -> np.ndarray:
        """Bilinear height at world (x, y) in metres; NaN outside the grid or next to no-data.

        Example
        -------
        >>> hf = Heightfield(np.array([[0.0, 10.0], [20.0, 30.0]]), spacing=2.0)
        >>> float(hf.height_at(1.0, 1.0)), bool(np.isnan(hf.height_at(5.0, 0.0)))
        (15.0, True)
        """
        ny, nx = self.heights.shape
        gx = (np.asarray(x, np.float64) - self.origin[0]) / self.spacing
        gy = (np.asarray(y, np.float64) - self.origin[1]) / self.spacing
        gx, gy = np.broadcast_arrays(gx, gy)
        inside = (gx >= 0) & (gx <= nx - 1) & (gy >= 0) & (gy <= ny - 1)
        i = np.clip(np.floor(gx), 0, nx - 2).astype(np.int64)
        j = np.clip(np.floor(gy), 0, ny - 2).astype(np.int64)
        fx, fy = gx - i, gy - j
        h = self.heights.astype(np.float64)
        if self.nodata is not None:
            h = np.where(self.nodata, np.nan, h)
        out = (h[j, i] * (1 - fx) * (1 - fy) + h[j, i + 1] * fx * (1 - fy)
               + h[j + 1, i] * (1 - fx) * fy + h[j + 1, i + 1] * fx * fy)
        return np.where(inside, out, np.nan)

    def __repr__(self) -> str:
        ny, nx = self.heights.shape
        lo, hi = self.height_range()
        holes = f", {int(self.nodata.sum())} no-data" if self.nodata is not None else ""
        return f"Heightfield({nx}x{ny} points, {self.spacing:g} m, origin {self.origin}, heights {lo:.6g}..{hi:.6g} m{holes})"
