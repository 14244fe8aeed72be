"""Ray casting through a heightfield: a maximum mip-map and exact hits on the cells' bilinear patches.

The surface is the bilinear interpolation of the grid (each cell a bilinear
patch through its four corners), so along a ray the height difference is a
quadratic in the distance and a hit is one root, found in closed form.

The maximum mip-map (Tevs, Ihrke and Seidel 2008) stores, for every level L,
the highest corner over each block of 2^L × 2^L cells. A ray walks the
pyramid: a node the ray passes above is skipped whole; a node it may enter is
split; a cell at level 0 is tested exactly. Written by hand because no library
casts rays through a height grid (embree and friends take triangle meshes,
which would cost two triangles and a BVH node per cell).

Example
-------
>>> import numpy as np
>>> acc = build_accel(np.zeros((3, 3), np.float32))
>>> float(trace(acc.heights, acc.mip, acc.offsets, acc.widths, acc.top,
...             0.0, 0.0, 1.0, 1.0, 1.0, 5.0, 0.0, 0.0, -1.0, 1e9, False)[0])
5.0
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

__all__ = ["Accel", "build_accel", "trace"]


@dataclass(frozen=True, eq=False)
class Accel:
    """A heightfield in grid units with its maximum mip-map.

    ``heights`` (ny, nx) metres; ``mip`` all levels flattened, level L of
    shape (rows, widths[L]) starting at ``offsets[L]``; ``top`` the index of
    the 1×1 level.
    """

    heights: np.ndarray
    mip: np.ndarray
    offsets: np.ndarray
    widths: np.ndarray
    top: int
    hmin: float
    hmax: float


def build_accel(heights: np.ndarray) -> Accel:
    """Build the maximum mip-map of ``heights[y, x]`` (metres)."""
    h = np.ascontiguousarray(heights, dtype=np.float32)
    cells = np.maximum(np.maximum(h[:-1, :-1], h[:-1, 1:]), np.maximum(h[1:, :-1], h[1:, 1:]))
    levels = [cells]
    while levels[-1].shape != (1, 1):
        c = levels[-1]
        ny, nx = c.shape
        pad = np.full((ny + ny % 2, nx + nx % 2), -np.inf, np.float32)
        pad[:ny, :nx] = c
        levels.append(pad.reshape(pad.shape[0] // 2, 2, pad.shape[1] // 2, 2).max(axis=(1, 3)))
    offsets = np.cumsum([0] + [lv.size for lv in levels[:-1]]).astype(np.int64)
    widths = np.array([lv.shape[1] for lv in levels], np.int64)
    mip = np.concatenate([lv.ravel() for lv in levels]).astype(np.float32)
    return Accel(h, mip, offsets, widths, len(levels) - 1, float(h.min()), float(h.max()))


@nb.njit(cache=True, inline="always")
def _cell_hit(H, cx, cy, gxa, gya, a, b, za, dz, length):
    """Smallest s in [0, length] where the ray (gxa + a·s, gya + b·s, za + dz·s) meets cell (cx, cy); -1 if none."""
    h00 = H[cy, cx]
    h10 = H[cy, cx + 1]
    h01 = H[cy + 1, cx]
    h11 = H[cy + 1, cx + 1]
    ua = gxa - cx
    va = gya - cy
    hu = h10 - h00
    hv = h01 - h00
    k = h00 - h10 - h01 + h11
    f0 = za - (h00 + hu * ua + hv * va + k * ua * va)
    if f0 <= 0.0:
        return 0.0
    f1 = dz - (hu * a + hv * b + k * (ua * b + va * a))
    f2 = -k * a * b
    if abs(f2) * length < 1e-9 * (abs(f1) + 1e-30):
        if f1 < 0.0:
            s = -f0 / f1
            if s <= length:
                return s
        return -1.0
    disc = f1 * f1 - 4.0 * f2 * f0
    if disc < 0.0:
        return -1.0
    q = -0.5 * (f1 + math.copysign(math.sqrt(disc), f1))
    r1 = q / f2
    r2 = f0 / q if q != 0.0 else -1.0
    lo = min(r1, r2)
    hi = max(r1, r2)
    if 0.0 <= lo <= length:
        return lo
    if 0.0 <= hi <= length:
        return hi
    return -1.0


@nb.njit(cache=True)
def trace(H, mip, offsets, widths, top, x0, y0, inv_s, ox, oy, oz, dx, dy, dz, tmax, any_hit):
    """First hit of the ray o + t·d (metres, d unit) with the surface, t ≤ tmax.

    Returns (t, gx, gy, steps): t = inf on a miss; (gx, gy) the hit in grid
    units; steps the number of nodes visited (for benchmarks). ``any_hit``
    is accepted for symmetry with shadow rays (the first hit is found either way).
    """
    ny, nx = H.shape
    ncx = nx - 1
    ncy = ny - 1
    gx0 = (ox - x0) * inv_s
    gy0 = (oy - y0) * inv_s
    a = dx * inv_s
    b = dy * inv_s
    inf = np.inf
    t0 = 0.0
    t1 = tmax
    if a != 0.0:
        ta = (0.0 - gx0) / a
        tb = (ncx - gx0) / a
        if ta > tb:
            ta, tb = tb, ta
        t0 = max(t0, ta)
        t1 = min(t1, tb)
    elif gx0 < 0.0 or gx0 > ncx:
        return inf, 0.0, 0.0, 0
    if b != 0.0:
        ta = (0.0 - gy0) / b
        tb = (ncy - gy0) / b
        if ta > tb:
            ta, tb = tb, ta
        t0 = max(t0, ta)
        t1 = min(t1, tb)
    elif gy0 < 0.0 or gy0 > ncy:
        return inf, 0.0, 0.0, 0
    hmax = mip[offsets[top]]
    if dz > 0.0:
        t1 = min(t1, (hmax - oz) / dz)
    elif dz < 0.0:
        t0 = max(t0, (hmax - oz) / dz)
    elif oz > hmax:
        return inf, 0.0, 0.0, 0
    if t0 > t1:
        return inf, 0.0, 0.0, 0
    big = 1e300
    ia = 1.0 / a if a != 0.0 else (big if a >= 0.0 else -big)
    ib = 1.0 / b if b != 0.0 else (big if b >= 0.0 else -big)
    m = max(abs(a), abs(b))
    eps = 1e-7 / m if m > 0.0 else 0.0
    t = t0
    level = top
    steps = 0
    while t <= t1:
        steps += 1
        px = gx0 + t * a
        py = gy0 + t * b
        cx = int(math.floor(px))
        cy = int(math.floor(py))
        cx = min(max(cx, 0), ncx - 1)
        cy = min(max(cy, 0), ncy - 1)
        nxi = cx >> level
        nyi = cy >> level
        size = 1 << level
        bx0 = nxi * size
        by0 = nyi * size
        bx1 = min(bx0 + size, ncx)
        by1 = min(by0 + size, ncy)
        txa = (bx0 - gx0) * ia
        txb = (bx1 - gx0) * ia
        tya = (by0 - gy0) * ib
        tyb = (by1 - gy0) * ib
        tin = max(min(txa, txb), min(tya, tyb), t0)
        tout = min(max(txa, txb), max(tya, tyb), t1)
        if tout < t:
            tout = t
        za = oz + tin * dz
        zb = oz + tout * dz
        if min(za, zb) > mip[offsets[level] + nyi * widths[level] + nxi]:
            t = tout + eps
            if level < top:
                level += 1
        elif level > 0:
            level -= 1
        else:
            s = _cell_hit(H, cx, cy, gx0 + tin * a, gy0 + tin * b, a, b, za, dz, tout - tin)
            if s >= 0.0:
                th = tin + s
                return th, gx0 + th * a, gy0 + th * b, steps
            t = tout + eps
            if level < top:
                level += 1
    return inf, 0.0, 0.0, steps
