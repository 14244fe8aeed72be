"""A plain reference for the ray caster: fixed half-cell steps along the ray, then bisection.

No acceleration structure and no closed-form hit: the benchmark and the tests
compare ``trace`` with it. A step can jump over a sliver thinner than half a
cell, so agreement is expected on all but a few grazing pixels.

Example
-------
>>> import numpy as np
>>> H = np.zeros((5, 5), np.float32)
>>> round(march(H, 0.0, 0.0, 1.0, 2.0, 2.0, 3.0, 0.0, 0.0, -1.0, 1e9), 6)
3.0
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from .accel import spread_row
from .materials import _height

__all__ = ["march", "reference_depth"]


@nb.njit(cache=True)
def march(H, x0, y0, inv_s, ox, oy, oz, dx, dy, dz, tmax, hmax=np.inf):
    """Distance to the first point where the ray is at or below the bilinear surface (inf if none).

    ``hmax`` (the highest height; computed when not given) ends rays that rise above everything.
    """
    ny, nx = H.shape
    gx0 = (ox - x0) * inv_s
    gy0 = (oy - y0) * inv_s
    a = dx * inv_s
    b = dy * inv_s
    t0 = 0.0
    t1 = tmax
    for g0, v, hi in ((gx0, a, nx - 1.0), (gy0, b, ny - 1.0)):
        if v != 0.0:
            ta = (0.0 - g0) / v
            tb = (hi - g0) / v
            t0 = max(t0, min(ta, tb))
            t1 = min(t1, max(ta, tb))
        elif g0 < 0.0 or g0 > hi:
            return np.inf
    if hmax == np.inf:
        hmax = H.max()
    if dz > 0.0:
        t1 = min(t1, (hmax - oz) / dz)
    elif dz < 0.0:
        t0 = max(t0, (hmax - oz) / dz)
    if t0 > t1:
        return np.inf
    step = 0.5 / inv_s
    t_prev = t0
    t = t0
    while True:
        z = oz + t * dz
        if z - _height(H, gx0 + t * a, gy0 + t * b) <= 0.0:
            if t == t0:
                return t0
            lo = t_prev
            hi_ = t
            for _ in range(40):
                mid = 0.5 * (lo + hi_)
                if oz + mid * dz - _height(H, gx0 + mid * a, gy0 + mid * b) <= 0.0:
                    hi_ = mid
                else:
                    lo = mid
            return hi_
        if t >= t1:
            return np.inf
        t_prev = t
        t = min(t + step, t1)


@nb.njit(cache=True, parallel=True)
def reference_depth(H, x0, y0, sp, dirs, pos, sun, normals_grid, shadows, depth, lit):
    """Depth (and, with ``shadows``, whether the sun reaches the hit) for (h, w, 3) unit ray directions."""
    h = dirs.shape[0]
    w = dirs.shape[1]
    inv = 1.0 / sp
    hmax = H.max()
    for k in nb.prange(h):
        i = spread_row(k, h)
        for j in range(w):
            t = march(H, x0, y0, inv, pos[0], pos[1], pos[2], dirs[i, j, 0], dirs[i, j, 1], dirs[i, j, 2], 1e30, hmax)
            depth[i, j] = t
            lit[i, j] = False
            if shadows and t < np.inf:
                px = pos[0] + t * dirs[i, j, 0]
                py = pos[1] + t * dirs[i, j, 1]
                pz = pos[2] + t * dirs[i, j, 2]
                gx = (px - x0) * inv
                gy = (py - y0) * inv
                ix = min(max(int(gx + 0.5), 0), H.shape[1] - 1)
                iy = min(max(int(gy + 0.5), 0), H.shape[0] - 1)
                off = 0.02 * sp
                nx_ = normals_grid[iy, ix, 0]
                ny_ = normals_grid[iy, ix, 1]
                nz_ = normals_grid[iy, ix, 2]
                ts = march(H, x0, y0, inv, px + nx_ * off, py + ny_ * off, pz + nz_ * off, sun[0], sun[1], sun[2], 1e30, hmax)
                lit[i, j] = ts == np.inf
