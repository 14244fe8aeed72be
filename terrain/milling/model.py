"""The model in the block: scale, placement, no-data, and the surface sampled for the planner.

The terrain keeps its aspect and is scaled to the largest footprint that fits the
block (less ``margin`` and the widest ball's reach on every side when a margin is
asked for), centred on it. X0 Y0 is the block's south-west corner.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ..errors import TerrainParameterError
from ..heightfield import Heightfield
from .compensation import cell_max_1d
from .settings import MillSettings

__all__ = ["fill_nodata", "Model", "sample_model"]

REFINE = 2  # terrain cells per tool step: finer cells, tighter bound, 4× the work per step


def fill_nodata(heights: np.ndarray, holes: np.ndarray) -> np.ndarray:
    """Heights with every hole filled by a membrane: each filled height the mean of its four neighbours.

    The discrete Laplace equation over the holes, the known heights around them the
    boundary (grid edges reflect). It reproduces a plane exactly and never rises
    above or sinks below the heights around a hole (the maximum principle).

    Example
    -------
    >>> h = np.add.outer(np.arange(4.0), 2 * np.arange(5.0)); holes = np.zeros(h.shape, bool); holes[1:3, 1:4] = True
    >>> bool(np.allclose(fill_nodata(np.where(holes, np.nan, h), holes), h))
    True
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.linalg import spsolve

    h = np.asarray(heights, np.float64)
    holes = np.asarray(holes, bool)
    n = int(holes.sum())
    if n == 0:
        return h.copy()
    if n == h.size:
        raise TerrainParameterError("nodata", "every cell of the terrain is no-data: nothing to fill from")
    ny, nx = h.shape
    index = np.full(h.shape, -1, np.int64)
    index[holes] = np.arange(n)
    rows, cols, vals = [], [], []
    diag = np.zeros(n)
    rhs = np.zeros(n)
    jj, ii = np.nonzero(holes)
    me = index[jj, ii]
    for dj, di in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        qj, qi = jj + dj, ii + di
        inside = (qj >= 0) & (qj < ny) & (qi >= 0) & (qi < nx)
        p, qj, qi = me[inside], qj[inside], qi[inside]
        np.add.at(diag, p, 1.0)
        other = index[qj, qi]
        unknown = other >= 0
        rows.append(p[unknown])
        cols.append(other[unknown])
        vals.append(np.full(int(unknown.sum()), -1.0))
        np.add.at(rhs, p[~unknown], h[qj[~unknown], qi[~unknown]])
    rows.append(np.arange(n))
    cols.append(np.arange(n))
    vals.append(diag)
    a = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsc()
    out = h.copy()
    out[holes] = spsolve(a, rhs)
    return out


@dataclass(frozen=True, eq=False)
class Model:
    """The sampled model: surface at the tool positions, its exact maximum over each cell, placement."""

    surface: np.ndarray  # G-code Z at the tool positions, [y, x], positions steps apart from the model's SW corner
    cell_max: np.ndarray  # maximum of the (bilinear) surface over each cell, REFINE cells per step
    steps: tuple[float, float]  # x, y distance between tool positions, mm
    offset: tuple[float, float]  # X, Y of the model's south-west corner on the block
    size: tuple[float, float, float]  # model x, y, relief (mm)
    scale: float  # mm of model per metre of terrain
    holes: int  # no-data cells
    warnings: tuple[str, ...]
    nodes: np.ndarray | None = None  # G-code Z at the terrain's grid points (holes filled or at the stock top), [y, x]
    cell: float = 0.0  # mm between the terrain's grid points on the model


def _heights(hf: Heightfield, s: MillSettings) -> tuple[np.ndarray, np.ndarray]:
    """float64 heights and the no-data mask (NaN or infinite heights count as no-data)."""
    z = hf.heights.astype(np.float64)
    holes = ~np.isfinite(z)
    if hf.nodata is not None:
        holes |= hf.nodata
    n = int(holes.sum())
    if n == holes.size:
        raise TerrainParameterError("nodata", f"all {n} cells of the terrain are no-data: nothing to mill")
    if n and s.nodata == "refuse":
        raise TerrainParameterError(
            "nodata", f"{n} of the terrain's {holes.size} cells have no height; milled as they are they would be "
            f"pits down to the lowest point. Choose nodata='fill' (a smooth surface over each hole) or "
            f"nodata='skip' (leave the stock standing over them)")
    return z, holes


def sample_model(hf: Heightfield, s: MillSettings) -> Model:
    """The model surface in G-code Z at the tool positions, and its exact maximum over each cell.

    The terrain is bilinear between its nodes. Evaluated on the union of the terrain's grid lines and
    the cell lines, it is bilinear on every small rectangle, so each cell's maximum is the maximum over
    the union points in it.
    """
    ny, nx = hf.shape
    width_m, depth_m = (nx - 1) * hf.spacing, (ny - 1) * hf.spacing
    sx, sy, sz = s.stock
    frame = s.margin + s.widest_radius if s.margin > 0 else 0.0
    room_x, room_y = sx - 2 * frame, sy - 2 * frame
    scale = min(room_x / width_m, room_y / depth_m)
    z, holes = _heights(hf, s)
    valid = ~holes
    lo, hi = float(z[valid].min()), float(z[valid].max())
    relief = (hi - lo) * scale * s.exaggeration
    if s.base + relief > sz + 1e-9:
        most = (sz - s.base) / ((hi - lo) * scale) if hi > lo and sz > s.base else 0.0
        raise TerrainParameterError(
            "exaggeration", f"the model is {s.base + relief:.1f} mm tall (base {s.base:g} + relief {relief:.1f}) but the stock is {sz:g} mm; "
            f"use exaggeration ≤ {most:.3g} or a thicker stock"
        )
    n_holes = int(holes.sum())
    node_z = s.base + (z - lo) * scale * s.exaggeration - sz  # G-code Z (stock top = 0) at the terrain nodes
    warnings = []
    if n_holes and s.nodata == "fill":
        node_z = fill_nodata(np.where(holes, 0.0, node_z), holes)
        warnings.append(f"{n_holes} no-data cells filled with a smooth surface over each hole: they are not real heights")
    elif n_holes:  # skip: the stock top stands over the holes; the ball keeps clear of it
        node_z = np.where(holes, 0.0, node_z)
        warnings.append(f"{n_holes} no-data cells skipped: the stock stays at its full height over them")
    cell = hf.spacing * scale  # mm between terrain nodes
    mx, my = width_m * scale, depth_m * scale
    cols = math.ceil(mx / s.resolution - 1e-9)
    rows = math.ceil(my / s.resolution - 1e-9)
    rx, ry = mx / cols, my / rows  # tool positions on all four edges of the model
    ox, oy = 0.5 * (sx - mx), 0.5 * (sy - my)
    strip_x, strip_y = ox - frame, oy - frame  # stock beyond the fitted footprint on each side
    for gap, sides, fill in ((strip_x, "west and east", f"{mx + 2 * frame:.1f} x {sy:g}"),
                             (strip_y, "south and north", f"{sx:g} x {my + 2 * frame:.1f}")):
        if gap > 0.01:
            warnings.append(f"the {mx:.1f} x {my:.1f} mm model is centred on the {sx:g} x {sy:g} mm block: "
                            f"strips {gap:.2f} mm wide at the {sides} stay at the full stock height; "
                            f"a {fill} mm block would be filled")
    f = REFINE
    xq = np.arange(cols * f + 1) * (rx / f)
    yq = np.arange(rows * f + 1) * (ry / f)
    xq[-1], yq[-1] = mx, my

    def interp(yc: np.ndarray, xc: np.ndarray) -> np.ndarray:
        yy, xx = np.meshgrid(yc / cell, xc / cell, indexing="ij")
        return ndimage.map_coordinates(node_z, [yy, xx], order=1, mode="nearest")

    ux = np.unique(np.concatenate([xq, np.arange(nx) * cell]))
    uy = np.unique(np.concatenate([yq, np.arange(ny) * cell]))
    ux, uy = ux[ux <= mx + 1e-9], uy[uy <= my + 1e-9]
    cell_max = cell_max_1d(cell_max_1d(interp(uy, ux), ux, xq, 1), uy, yq, 0)
    return Model(interp(yq[::f], xq[::f]), cell_max, (rx, ry), (ox, oy), (mx, my, relief), scale, n_holes, tuple(warnings),
                 node_z, cell)
