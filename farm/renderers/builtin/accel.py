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


@nb.njit(cache=True, inline="always", error_model="numpy")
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
    # f(s) = f0 + f1 s + f2 s², f0 > 0. Most cells are misses: rule them out without a
    # division or a square root. A root lies in [0, length] iff f(length) <= 0, or the
    # parabola dips below zero between two positive ends (convex, vertex inside, disc > 0).
    fl = f0 + (f1 + f2 * length) * length
    disc = f1 * f1 - 4.0 * f2 * f0
    if fl > 0.0 and not (f2 > 0.0 and 0.0 < -f1 < 2.0 * f2 * length and disc > 0.0):
        return -1.0
    if abs(f2) * length < 1e-9 * (abs(f1) + 1e-30):
        if f1 < 0.0:
            return min(max(-f0 / f1, 0.0), length)
        return -1.0 if fl > 0.0 else length
    if disc < 0.0:
        disc = 0.0
    q = -0.5 * (f1 + math.copysign(math.sqrt(disc), f1))
    r1 = q / f2
    r2 = f0 / q if q != 0.0 else r1
    lo = min(r1, r2)
    hi = max(r1, r2)
    if 0.0 <= lo <= length:
        return lo
    if 0.0 <= hi <= length:
        return hi
    # a root exists (f changes sign) but rounding put it a hair outside
    return length if fl <= 0.0 else -1.0


@nb.njit(cache=True, inline="always", error_model="numpy")
def spread_row(k, h):
    """Row for the k-th iteration of a parallel loop: consecutive k land far apart, so each
    thread's static share of rows mixes sky and ground (a horizon view is not split in halves)."""
    p = 7919 if h % 7919 != 0 else 7907
    return (k * p) % h


@nb.njit(cache=True, error_model="numpy", inline="always")
def trace(H, mip, offsets, widths, top, x0, y0, inv_s, ox, oy, oz, dx, dy, dz, tmax, any_hit):
    """First hit of the ray o + t·d (metres, d unit) with the surface, t ≤ tmax.

    Returns (t, gx, gy, steps): t = inf on a miss; (gx, gy) the hit in grid
    units; steps the number of nodes visited (for benchmarks). The terrain is a
    solid: a ray entering its box below the surface hits the side wall.
    ``any_hit`` marks a shadow ray: it starts on the ground, so the walk
    starts at the finest level and climbs.

    The walk keeps the current cell (cx, cy) and the distance t where the ray
    entered it; leaving a node moves to the neighbouring cell by integer steps
    (no floating-point re-location, so no gaps and no loops at node corners)
    and climbs to the lowest node that contains both cells.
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
    ia = 1.0 / a if a != 0.0 else big
    ib = 1.0 / b if b != 0.0 else big
    pos_a = a > 0.0
    pos_b = b > 0.0
    # the cell holding the ray just after t0 (nudged so that a start on a cell edge picks the cell ahead)
    m = max(abs(a), abs(b))
    nudge = 1e-9 / m if m > 0.0 else 0.0
    cx = min(max(int(math.floor(gx0 + (t0 + nudge) * a)), 0), ncx - 1)
    cy = min(max(int(math.floor(gy0 + (t0 + nudge) * b)), 0), ncy - 1)
    t = t0
    level = 0 if any_hit else top
    steps = 0
    while True:
        steps += 1
        nxi = cx >> level
        nyi = cy >> level
        top_h = mip[offsets[level] + nyi * widths[level] + nxi]
        za = oz + t * dz
        if za <= top_h and level > 0:
            # the ray is at or below the node's top where it enters: it may hit inside, look closer
            level -= 1
            continue
        size = 1 << level
        bx0 = nxi * size
        by0 = nyi * size
        bx1 = min(bx0 + size, ncx)
        by1 = min(by0 + size, ncy)
        if a != 0.0:
            tx = ((bx1 if pos_a else bx0) - gx0) * ia
        else:
            tx = inf
        if b != 0.0:
            ty = ((by1 if pos_b else by0) - gy0) * ib
        else:
            ty = inf
        tout = min(tx, ty, t1)
        if tout < t:
            tout = t
        zb = oz + tout * dz
        if min(za, zb) <= top_h:
            if level > 0:
                level -= 1
                continue
            s = _cell_hit(H, cx, cy, gx0 + t * a, gy0 + t * b, a, b, za, dz, tout - t)
            if s >= 0.0:
                th = t + s
                return th, gx0 + th * a, gy0 + th * b, steps
        # leave this node through its exit face
        if tout >= t1:
            return inf, 0.0, 0.0, steps
        if tx <= ty:
            ncx_ = bx1 if pos_a else bx0 - 1
            ncy_ = min(max(int(math.floor(gy0 + tout * b)), by0), by1 - 1)
        else:
            ncy_ = by1 if pos_b else by0 - 1
            ncx_ = min(max(int(math.floor(gx0 + tout * a)), bx0), bx1 - 1)
        if ncx_ < 0 or ncx_ >= ncx or ncy_ < 0 or ncy_ >= ncy:
            return inf, 0.0, 0.0, steps
        # climb to the lowest node holding both cells (usually the parent); a descending ray
        # cannot pass above it where it did not before, so it starts one below (the new sibling)
        common = level + 1
        while common < top and ((cx ^ ncx_) >> common or (cy ^ ncy_) >> common):
            common += 1
        level = min(common - 1, top)
        cx = ncx_
        cy = ncy_
        t = tout
        if dz > 0.0:
            # a rising ray (a shadow ray) climbs while it is above the next level's top
            while level < top:
                up = level + 1
                if oz + t * dz > mip[offsets[up] + (cy >> up) * widths[up] + (cx >> up)]:
                    level = up
                else:
                    break
