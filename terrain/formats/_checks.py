"""Checks every writer makes before it writes: heights are finite unless they are marked no-data."""
from __future__ import annotations

import numpy as np

from ..errors import TerrainFormatError
from ..heightfield import Heightfield

__all__ = ["require_finite"]


def require_finite(path: str, hf: Heightfield) -> None:
    """Refuse NaN or infinite heights that the no-data mask does not mark (a writer would keep them as holes).

    Example
    -------
    >>> require_finite("t.exr", Heightfield(np.array([[0, 1], [np.nan, 2]], np.float32)))
    Traceback (most recent call last):
    terrain.errors.TerrainFormatError: t.exr: 1 height is NaN or infinite without being marked no-data (first at row 1, column 0); mark such points as no-data or fix them
    """
    bad = ~np.isfinite(hf.heights)
    if hf.nodata is not None:
        bad &= ~hf.nodata
    if bad.any():
        j, i = np.argwhere(bad)[0]
        n = int(bad.sum())
        raise TerrainFormatError(path, f"{n:,} height{'s are' if n > 1 else ' is'} NaN or infinite without being marked "
                                       f"no-data (first at row {j}, column {i}); mark such points as no-data or fix them")
