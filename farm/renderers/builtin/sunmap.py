"""Sun bounds: per-cell heights above which a sun ray is surely lit, and below which it is surely shadowed.

The sun is directional, so every shadow ray of a frame runs along the same
horizontal direction u at the same slope tan θ. For a point x on the ground
the ray from (x, z) is blocked iff z < S(x) = sup_s [h(x + s·u) − s·tan θ]
(s horizontal metres; nothing blocks beyond the grid). This module bounds S
per grid cell from above (``lit``) and from below (``dark``), once per
terrain and sun, by a sweep along u: the plane is cut into strips parallel to
u (a line from x never leaves its strip) and each strip into segments; a
segment's height range comes from the surface's exact range over the
half-cells it touches (a bilinear patch over part of a cell is bilinear, so
its range is that of its corners), and a running maximum along the strip turns
those into bounds of S, gathered per cell. The bounds only ever err on the safe side, so a shadow ray that
uses them (``trace_shadow``) stops early with the same answer the full walk
gives: it walks the exact mip-map, and leaves as soon as it is above ``lit``
at the cell it is in (sunlit) or starts below ``dark`` (in shadow).
Written by hand because no library computes sun-swept bounds of a heightfield.

Example
-------
>>> import numpy as np
>>> h = np.zeros((9, 9), np.float32)
>>> h[:, 6] = 50.0                       # a wall east of the middle
>>> sb = build_sun_bounds(h, 10.0, (1.0, 0.0, 0.2))
>>> float(sb[4, 2, 0]) > 40.0, float(sb[4, 7, 0]) < 1.0   # the wall shades the ground west of it only
(True, True)
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from .accel import _cell_hit, spread_row, trace

__all__ = ["build_sun_bounds", "trace_shadow", "trace_depth", "NO_BOUNDS"]

#: a 1×1 table that never decides anything (exact shadow rays)
NO_BOUNDS = np.array([[[np.inf, -np.inf]]], np.float32)


@nb.njit(cache=True, parallel=True, error_model="numpy")
def _segment_bounds(cmax, cmin, sub, ux, uy, qmin, pmin, w, nq, npp, drop):
    """Per strip j and segment k: an upper bound of S over the segment (``up``) and a height that a
    ray starting in it surely passes under (``dn``). ``cmax``/``cmin``: the surface's range over
    each of ``sub`` × ``sub`` parts of every cell."""
    nsy, nsx = cmax.shape
    ncy = nsy // sub
    ncx = nsx // sub
    up = np.empty((npp, nq), np.float32)
    dn = np.empty((npp, nq), np.float32)
    ninf = -np.inf
    for j in nb.prange(npp):
        mx = np.empty(nq, np.float64)
        mn = np.empty(nq, np.float64)
        p0 = pmin + j * w
        p1 = p0 + w
        for k in range(nq):
            q0 = qmin + k * w
            q1 = q0 + w
            # the segment's corners in grid units (x = q·ux − p·uy, y = q·uy + p·ux) and their box
            xa = q0 * ux - p0 * uy
            xb = q1 * ux - p0 * uy
            xc = q0 * ux - p1 * uy
            xd = q1 * ux - p1 * uy
            ya = q0 * uy + p0 * ux
            yb = q1 * uy + p0 * ux
            yc = q0 * uy + p1 * ux
            yd = q1 * uy + p1 * ux
            x_lo = min(min(xa, xb), min(xc, xd))
            x_hi = max(max(xa, xb), max(xc, xd))
            y_lo = min(min(ya, yb), min(yc, yd))
            y_hi = max(max(ya, yb), max(yc, yd))
            inside = x_lo >= 0.0 and y_lo >= 0.0 and x_hi <= ncx and y_hi <= ncy
            i0 = max(int(math.floor(x_lo * sub)), 0)
            i1 = min(int(math.floor(x_hi * sub)), nsx - 1)
            j0 = max(int(math.floor(y_lo * sub)), 0)
            j1 = min(int(math.floor(y_hi * sub)), nsy - 1)
            hi = ninf
            lo = np.inf
            for cy in range(j0, j1 + 1):
                for cx in range(i0, i1 + 1):
                    hi = max(hi, cmax[cy, cx])
                    lo = min(lo, cmin[cy, cx])
            mx[k] = hi
            # a line may leave the grid inside a segment that is not wholly inside: it proves nothing
            mn[k] = lo if (inside and i0 <= i1 and j0 <= j1) else ninf
        # backward along the strip: r = max over later segments of (height − drop per segment passed)
        r = ninf
        e = ninf
        for k in range(nq - 1, -1, -1):
            up[j, k] = max(mx[k], r)  # from anywhere in segment k the ray reaches k + 1 at once
            dn[j, k] = e - 2.0 * drop  # ... and is at most two segments' rise higher inside k + 1
            r = max(mx[k], r - drop)
            e = max(mn[k], e - drop)
    return up, dn


@nb.njit(cache=True, parallel=True, error_model="numpy")
def _gather(up, dn, ux, uy, qmin, pmin, w, look, out):
    """Per 1/look-cell square: the largest ``up`` and smallest ``dn`` over the segments it may touch."""
    npp, nq = up.shape
    ncy = out.shape[0]
    ncx = out.shape[1]
    f = 1.0 / look
    for cy in nb.prange(ncy):
        for cx in range(ncx):
            q_lo = np.inf
            q_hi = -np.inf
            p_lo = np.inf
            p_hi = -np.inf
            for ddx in range(2):
                for ddy in range(2):
                    x = (cx + ddx) * f
                    y = (cy + ddy) * f
                    q = x * ux + y * uy
                    p = -x * uy + y * ux
                    q_lo = min(q_lo, q)
                    q_hi = max(q_hi, q)
                    p_lo = min(p_lo, p)
                    p_hi = max(p_hi, p)
            k0 = max(int(math.floor((q_lo - qmin) / w)), 0)
            k1 = min(int(math.floor((q_hi - qmin) / w)), nq - 1)
            j0 = max(int(math.floor((p_lo - pmin) / w)), 0)
            j1 = min(int(math.floor((p_hi - pmin) / w)), npp - 1)
            hi = -np.inf
            lo = np.inf
            for j in range(j0, j1 + 1):
                for k in range(k0, k1 + 1):
                    hi = max(hi, up[j, k])
                    lo = min(lo, dn[j, k])
            out[cy, cx, 0] = hi
            out[cy, cx, 1] = lo


def build_sun_bounds(heights: np.ndarray, spacing: float, sun: tuple[float, float, float], width: float = 0.5, look: int = 1, sub: int = 2) -> np.ndarray:
    """(look·(ny − 1), look·(nx − 1), 2) float32 bounds for shadow rays toward the unit vector ``sun``.

    ``[cy, cx, 0]``: a ray toward the sun from any point of the square (a cell
    with ``look`` = 1, a 1/look part of one otherwise) higher than this is lit;
    ``[cy, cx, 1]``: one lower than this is in shadow (both in metres, with a
    small safety margin). ``width``: strip and segment size in cells; ``sub``:
    the surface's range is taken over 1/sub parts of cells. Smaller parts give
    tighter bounds and take longer to build (defaults: 0.45 CPU-s and 8 MB for
    a 1025² grid). A sun at or below the horizon, or overhead, gives
    ``NO_BOUNDS`` (every shadow ray walks in full).

    Example
    -------
    >>> b = build_sun_bounds(np.zeros((3, 3), np.float32), 1.0, (0.0, 0.6, 0.8))
    >>> b.shape, round(float(b[0, 0, 0]), 3)   # flat ground: lit from just above it
    ((2, 2, 2), 0.0)
    """
    h = np.ascontiguousarray(heights, dtype=np.float32)
    sx, sy, sz = (float(c) for c in sun)
    horiz = math.hypot(sx, sy)
    if sz <= 1e-6 or horiz <= 1e-6 or min(h.shape) < 2:
        return NO_BOUNDS
    ux, uy = sx / horiz, sy / horiz
    tan_e = sz / horiz
    # the surface at 1/sub-cell points (exact bilinear values): a bilinear patch over a part
    # of a cell is bilinear, so its range is that of the part's four corners
    hd = h.astype(np.float64)
    ny, nx = h.shape
    f = np.arange(sub) / sub
    r = np.empty((sub * (ny - 1) + 1, nx))
    r[:-1] = (hd[:-1, None, :] * (1 - f)[None, :, None] + hd[1:, None, :] * f[None, :, None]).reshape(-1, nx)
    r[-1] = hd[-1]
    r2 = np.empty((r.shape[0], sub * (nx - 1) + 1))
    r2[:, :-1] = (r[:, :-1, None] * (1 - f)[None, None, :] + r[:, 1:, None] * f[None, None, :]).reshape(r.shape[0], -1)
    r2[:, -1] = r[:, -1]
    r = r2
    cmax = np.maximum(np.maximum(r[:-1, :-1], r[:-1, 1:]), np.maximum(r[1:, :-1], r[1:, 1:]))
    cmin = np.minimum(np.minimum(r[:-1, :-1], r[:-1, 1:]), np.minimum(r[1:, :-1], r[1:, 1:]))
    ncy, ncx = ny - 1, nx - 1
    xs = np.array([0.0, ncx, 0.0, ncx])
    ys = np.array([0.0, 0.0, ncy, ncy])
    q = xs * ux + ys * uy
    p = -xs * uy + ys * ux
    qmin, pmin = float(q.min()) - width, float(p.min()) - width
    nq = int(math.ceil((q.max() - qmin) / width)) + 2
    npp = int(math.ceil((p.max() - pmin) / width)) + 2
    up, dn = _segment_bounds(cmax, cmin, sub, ux, uy, qmin, pmin, width, nq, npp, width * spacing * tan_e)
    out = np.empty((look * ncy, look * ncx, 2), np.float32)
    _gather(up, dn, ux, uy, qmin, pmin, width, look, out)
    # margins for rounding: float32 storage and the float64 arithmetic of the walk
    scale = 1e-5 * (float(np.abs(h).max()) + spacing) + 1e-4
    out[..., 0] = np.nextafter(out[..., 0] + np.float32(scale), np.float32(np.inf))
    out[..., 1] = np.nextafter(out[..., 1] - np.float32(scale), np.float32(-np.inf))
    return out


@nb.njit(cache=True, error_model="numpy", inline="always")
def trace_shadow(H, mip, offsets, widths, top, SB, x0, y0, inv_s, ox, oy, oz, dx, dy, dz):
    """Whether the ray o + t·d toward the sun meets the surface: the same answer as
    ``trace(..., any_hit=True)[0] < inf``, usually after a few nodes.

    ``SB`` from ``build_sun_bounds`` for this d (or ``NO_BOUNDS``: the full walk).
    Returns (blocked, steps).
    """
    ny, nx = H.shape
    ncx = nx - 1
    ncy = ny - 1
    gx0 = (ox - x0) * inv_s
    gy0 = (oy - y0) * inv_s
    res = SB.shape[0] // ncy
    use = res >= 1 and SB.shape[0] == res * ncy and SB.shape[1] == res * ncx and dz > 0.0
    lx = res * ncx - 1
    ly = res * ncy - 1
    if use and 0.0 <= gx0 <= ncx and 0.0 <= gy0 <= ncy:
        sx = min(int(gx0 * res), lx)
        sy = min(int(gy0 * res), ly)
        if oz < SB[sy, sx, 1]:
            return True, 0
        if oz > SB[sy, sx, 0]:
            return False, 0
    a = dx * inv_s
    b = dy * inv_s
    inf = np.inf
    t0 = 0.0
    t1 = 1e30
    if a != 0.0:
        ta = (0.0 - gx0) / a
        tb = (ncx - gx0) / a
        if ta > tb:
            ta, tb = tb, ta
        t0 = max(t0, ta)
        t1 = min(t1, tb)
    elif gx0 < 0.0 or gx0 > ncx:
        return False, 0
    if b != 0.0:
        ta = (0.0 - gy0) / b
        tb = (ncy - gy0) / b
        if ta > tb:
            ta, tb = tb, ta
        t0 = max(t0, ta)
        t1 = min(t1, tb)
    elif gy0 < 0.0 or gy0 > ncy:
        return False, 0
    hmax = mip[offsets[top]]
    if dz > 0.0:
        t1 = min(t1, (hmax - oz) / dz)
    elif dz < 0.0:
        t0 = max(t0, (hmax - oz) / dz)
    elif oz > hmax:
        return False, 0
    if t0 > t1:
        return False, 0
    big = 1e300
    ia = 1.0 / a if a != 0.0 else big
    ib = 1.0 / b if b != 0.0 else big
    pos_a = a > 0.0
    pos_b = b > 0.0
    m = max(abs(a), abs(b))
    nudge = 1e-9 / m if m > 0.0 else 0.0
    cx = min(max(int(math.floor(gx0 + (t0 + nudge) * a)), 0), ncx - 1)
    cy = min(max(int(math.floor(gy0 + (t0 + nudge) * b)), 0), ncy - 1)
    t = t0
    level = 0
    steps = 0
    while True:
        steps += 1
        nxi = cx >> level
        nyi = cy >> level
        top_h = mip[offsets[level] + nyi * widths[level] + nxi]
        za = oz + t * dz
        if za <= top_h and level > 0:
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
                return True, steps
        if tout >= t1:
            return False, steps
        if tx <= ty:
            ncx_ = bx1 if pos_a else bx0 - 1
            ncy_ = min(max(int(math.floor(gy0 + tout * b)), by0), by1 - 1)
        else:
            ncy_ = by1 if pos_b else by0 - 1
            ncx_ = min(max(int(math.floor(gx0 + tout * a)), bx0), bx1 - 1)
        if ncx_ < 0 or ncx_ >= ncx or ncy_ < 0 or ncy_ >= ncy:
            return False, steps
        if use:
            sx = min(max(int((gx0 + tout * a) * res), 0), lx)
            sy = min(max(int((gy0 + tout * b) * res), 0), ly)
            if zb > SB[sy, sx, 0]:
                return False, steps  # above everything the sun direction can still bring
            if zb < SB[sy, sx, 1]:
                return True, steps  # surely passes under something ahead
        common = level + 1
        while common < top and ((cx ^ ncx_) >> common or (cy ^ ncy_) >> common):
            common += 1
        level = min(common - 1, top)
        cx = ncx_
        cy = ncy_
        t = tout
        if dz > 0.0:
            while level < top:
                up = level + 1
                if oz + t * dz > mip[offsets[up] + (cy >> up) * widths[up] + (cx >> up)]:
                    level = up
                else:
                    break


@nb.njit(cache=True, parallel=True, error_model="numpy")
def trace_depth(H, mip, offsets, widths, top, SB, x0, y0, sp, dirs, pos, sun, normals_grid, shadows, depth, lit):
    """Depth and sun visibility for (h, w, 3) unit ray directions (the benchmark's bare ray-casting cost).

    ``SB``: ``build_sun_bounds`` for ``sun``, or ``NO_BOUNDS`` for full shadow walks.
    """
    h = dirs.shape[0]
    w = dirs.shape[1]
    inv = 1.0 / sp
    for k in nb.prange(h):
        i = spread_row(k, h)
        for j in range(w):
            t = trace(H, mip, offsets, widths, top, x0, y0, inv, pos[0], pos[1], pos[2],
                      dirs[i, j, 0], dirs[i, j, 1], dirs[i, j, 2], 1e30, False)[0]
            depth[i, j] = t
            lit[i, j] = False
            if shadows and t < np.inf:
                px = pos[0] + t * dirs[i, j, 0]
                py = pos[1] + t * dirs[i, j, 1]
                pz = pos[2] + t * dirs[i, j, 2]
                ix = min(max(int((px - x0) * inv + 0.5), 0), H.shape[1] - 1)
                iy = min(max(int((py - y0) * inv + 0.5), 0), H.shape[0] - 1)
                off = 0.02 * sp
                blocked = trace_shadow(H, mip, offsets, widths, top, SB, x0, y0, inv,
                                       px + normals_grid[iy, ix, 0] * off, py + normals_grid[iy, ix, 1] * off,
                                       pz + normals_grid[iy, ix, 2] * off, sun[0], sun[1], sun[2])[0]
                lit[i, j] = not blocked
