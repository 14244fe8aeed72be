"""Gouge-free tool-tip heights of a ball-end cutter over a surface (grey dilation by a sphere).

:func:`tool_tip_surface` is the textbook version, exact at the samples only.
:func:`safe_tip` is what the planner uses: it bounds the continuous (bilinear)
surface over small cells and leaves the ball a slack of one step, so that every
point of every straight move between neighbouring tool positions clears the
surface too. Cells and steps may differ in x and y (the steps are fitted to the
model's width and to its depth, so both edges get a raster line).
"""
from __future__ import annotations

import math

import numba
import numpy as np
from scipy import ndimage

__all__ = ["tool_tip_surface", "safe_tip", "cell_max_1d"]


def _ball(radius: float, res: float, inflate: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Footprint and height offsets of a ball's underside, widened by ``inflate`` (a flat ring)."""
    reach = radius + inflate
    n = int(math.floor(reach / res + 1e-9))
    d = np.arange(-n, n + 1) * res
    dist = np.sqrt(d[None, :] ** 2 + d[:, None] ** 2)
    inside = dist <= reach + 1e-12
    flat = np.maximum(dist - inflate, 0.0)
    structure = np.where(inside, np.sqrt(np.maximum(radius * radius - flat * flat, 0.0)) - radius, 0.0)
    return inside, structure


def tool_tip_surface(surface: np.ndarray, radius: float, res: float, inflate: float = 0.0) -> np.ndarray:
    """Lowest gouge-free height of a ball-end tool's tip over each sample of ``surface``.

    ``max over q within r of surface(q) + √(r² − |p − q|²) − r`` on a grid ``res``
    apart (edges extended), i.e. a grey dilation by a sphere. ``inflate`` widens
    the sphere by a flat ring, so the result also holds for every tool position
    and surface point within ``inflate`` of the samples.

    Example
    -------
    >>> s = np.zeros((9, 9)); s[4, 4] = 1.0  # a 1 mm spike
    >>> t = tool_tip_surface(s, 2.0, 1.0)
    >>> float(t[4, 4]), round(float(t[4, 5]), 4)  # over it, and 1 mm aside: 1 + √3 − 2
    (1.0, 0.7321)
    """
    inside, structure = _ball(radius, res, inflate)
    return ndimage.grey_dilation(surface, footprint=inside, structure=structure, mode="nearest")


@numba.njit(cache=True, parallel=True)
def _dilate_cells(cell_max, structure, ny_reach, nx_reach, f, ny, nx):
    # tip at tool position (j, i) = cell-grid node (j·f, i·f): max over the cells near it of (the
    # cell's maximum + the ball's offset at the cell's nearest point); cells beyond the edge repeat
    # the edge ones
    nyq, nxq = cell_max.shape
    out = np.empty((ny, nx))
    for j in numba.prange(ny):
        for i in range(nx):
            best = -np.inf
            for dj in range(-ny_reach - 1, ny_reach + 1):
                cj = min(max(j * f + dj, 0), nyq - 1)
                for di in range(-nx_reach - 1, nx_reach + 1):
                    st = structure[dj + ny_reach + 1, di + nx_reach + 1]
                    if st == -np.inf:
                        continue
                    ci = min(max(i * f + di, 0), nxq - 1)
                    v = cell_max[cj, ci] + st
                    if v > best:
                        best = v
            out[j, i] = best
    return out


def safe_tip(cell_max: np.ndarray, radius: float, steps: tuple[float, float], f: int, shape: tuple[int, int]) -> np.ndarray:
    """Tool-tip heights at the tool positions (every ``f``-th node of the finer cell grid).

    ``cell_max`` is the surface's maximum over each cell (``steps[0] / f`` by ``steps[1] / f``
    mm, x by y). Every point c of a move from a tool position p to a neighbour along x or y is
    within ``slack = max(steps)`` of p, so the ball, clearing each cell at the cell's point
    nearest to p less the slack, clears it from c too: both ends of a move bound the whole
    move, and so does the straight line between them (+ 2 µm for the G-code's rounding of X
    and Y).
    """
    qx, qy = steps[0] / f, steps[1] / f
    slack = max(steps) + 0.002
    nx_reach = int(math.floor((radius + slack) / qx)) + 1
    ny_reach = int(math.floor((radius + slack) / qy)) + 1

    def gaps(n: int, q: float) -> np.ndarray:  # p to the nearest point of each cell, along one axis
        off = (np.arange(-n - 1, n + 1) + 0.5) * q  # cell centres relative to p
        return np.maximum(np.abs(off) - 0.5 * q, 0.0)

    dist = np.hypot(gaps(ny_reach, qy)[:, None], gaps(nx_reach, qx)[None, :])
    d = np.maximum(dist - slack, 0.0)
    structure = np.where(dist - slack <= radius, np.sqrt(np.maximum(radius * radius - d * d, 0.0)) - radius, -np.inf)
    return _dilate_cells(np.ascontiguousarray(cell_max), structure, ny_reach, nx_reach, f, shape[0], shape[1])


def cell_max_1d(u: np.ndarray, coords: np.ndarray, samples: np.ndarray, axis: int) -> np.ndarray:
    """Max of ``u`` (on ``coords``) over each closed interval between consecutive ``samples`` along ``axis``."""
    a = np.searchsorted(coords, samples - 1e-9)
    a = np.minimum(a, coords.size - 1)
    inner = np.maximum.reduceat(u, a[:-1], axis=axis) if a.size > 1 else u
    ends = np.take(u, a[1:], axis=axis)
    return np.maximum(inner, ends)
