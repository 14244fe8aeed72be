"""The heightfield every terrain module passes around."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Heightfield"]


@dataclass(frozen=True, eq=False)
class Heightfield:
    """Heights in metres, ``heights[y, x]`` with row 0 the southern edge (CONVENTIONS.md).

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
            raise ValueError(f"heights must be a 2-D array of at least 2×2, got shape {h.shape}")
        if h.dtype != np.float32:
            h = h.astype(np.float32)
        object.__setattr__(self, "heights", h)
        if not (self.spacing > 0):
            raise ValueError(f"spacing must be positive, got {self.spacing}")
        if self.nodata is not None:
            m = np.asarray(self.nodata, dtype=bool)
            if m.shape != h.shape:
                raise ValueError(f"nodata mask shape {m.shape} differs from heights {h.shape}")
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
