"""An exact-enough material simulation of ball-end and V-bit moves, to check toolpaths against (the tests use it)."""
from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["simulate_cut"]


@numba.njit(cache=True)
def _stamp(cut, xs_n, ys_n, res, radius, out):
    # lower surface of the ball at every grid point it passes over
    r2 = radius * radius
    n = int(radius / res) + 1
    for k in range(cut.shape[0]):
        cx, cy, cz = cut[k, 0], cut[k, 1], cut[k, 2]
        i0 = int(round(cx / res))
        j0 = int(round(cy / res))
        for j in range(max(0, j0 - n), min(ys_n, j0 + n + 1)):
            dy = j * res - cy
            for i in range(max(0, i0 - n), min(xs_n, i0 + n + 1)):
                dx = i * res - cx
                d2 = dx * dx + dy * dy
                if d2 <= r2:
                    z = cz + radius - math.sqrt(r2 - d2)
                    if z < out[j, i]:
                        out[j, i] = z


@numba.njit(cache=True)
def _stamp_cone(cut, xs_n, ys_n, res, radius, slope, out):
    # lower surface of a V-bit (a cone rising ``slope`` per unit from its tip, ``radius`` wide at the top)
    r2 = radius * radius
    n = int(radius / res) + 1
    for k in range(cut.shape[0]):
        cx, cy, cz = cut[k, 0], cut[k, 1], cut[k, 2]
        i0 = int(round(cx / res))
        j0 = int(round(cy / res))
        for j in range(max(0, j0 - n), min(ys_n, j0 + n + 1)):
            dy = j * res - cy
            for i in range(max(0, i0 - n), min(xs_n, i0 + n + 1)):
                dx = i * res - cx
                d2 = dx * dx + dy * dy
                if d2 <= r2:
                    z = cz + slope * math.sqrt(d2)
                    if z < out[j, i]:
                        out[j, i] = z


def simulate_cut(moves: list[tuple], shape: tuple[int, int], res: float, top: float = 0.0, step: float | None = None) -> np.ndarray:
    """Material surface left by cutter moves: ``moves`` = [(radius, (N, 3) polyline), ...] for a ball end,
    or (radius, polyline, angle) for a V-bit of that included angle (degrees) and top radius.

    Each polyline (X, Y, Z of the tool tip) is walked in steps of ``step`` (default res/2) and the
    cutter's lower surface stamped on the grid (point (i, j) at X = i·res, Y = j·res); the result
    starts at the stock top ``top``.
    """
    out = np.full(shape, float(top))
    step = step or res / 2
    for move in moves:
        radius, path = move[0], move[1]
        angle = move[2] if len(move) > 2 else None
        path = np.asarray(path, np.float64)
        if len(path) > 1:
            seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
            t = np.concatenate([[0.0], np.cumsum(seg)])
            fine = np.arange(0.0, t[-1] + step, step)
            fine = np.minimum(fine, t[-1])
            path = np.column_stack([np.interp(fine, t, path[:, k]) for k in range(3)])
        if angle is None:
            _stamp(path, shape[1], shape[0], res, float(radius), out)
        else:
            _stamp_cone(path, shape[1], shape[0], res, float(radius), 1.0 / math.tan(math.radians(angle) / 2), out)
    return out
