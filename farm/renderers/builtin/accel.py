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

from .detail import (
    BLOCK, C_ALBEDO, C_COVER, C_DENS, C_HEIGHT, C_OCT, C_OX, C_OY, C_SCALE, C_SEED, C_SHADOWS, C_SOFT, D_AMP,
    D_GAIN, D_GRASS, D_OCT, D_REACH, D_ROCK, D_SEED, D_SNOW, D_WAVE, MAGIC,
)
from .layout import PIX_ANGLE
from .materials import _bilinear3, _hash, _smooth
from .params import AMB_B, AMB_G, AMB_R, ROCK_COS, SNOW_LINE, SUN_B, SUN_G, SUN_R, SUN_X, SUN_Y, SUN_Z

__all__ = ["Accel", "build_accel", "trace", "trace_primary", "trace_detail", "detail_height", "detail_normal",
           "cloud_cover", "cloud_shadow", "cloud_crossing"]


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


# ----------------------------------------------------------------------------- sub-cell detail (detail.py)

_GRAD = 3.0 * math.sqrt(2.0)  # |∇n| ≤ this for unit-wavelength value noise in [-1, 1] (smoothstep: 1.5 × 2)


@nb.njit(cache=True, inline="always", error_model="numpy")
def _vnoise(x, y, seed):
    """Value noise in [-1, 1] with unit lattice spacing, and its gradient (smoothstep-interpolated, C¹)."""
    fx0 = math.floor(x)
    fy0 = math.floor(y)
    ix = int(fx0)
    iy = int(fy0)
    fx = x - fx0
    fy = y - fy0
    sx = fx * fx * (3.0 - 2.0 * fx)
    sy = fy * fy * (3.0 - 2.0 * fy)
    a = 2.0 * _hash(ix, iy, seed) - 1.0
    b = 2.0 * _hash(ix + 1, iy, seed) - 1.0
    c = 2.0 * _hash(ix, iy + 1, seed) - 1.0
    d = 2.0 * _hash(ix + 1, iy + 1, seed) - 1.0
    k = a - b - c + d
    v = a + (b - a) * sx + (c - a) * sy + k * sx * sy
    return v, 6.0 * fx * (1.0 - fx) * ((b - a) + k * sy), 6.0 * fy * (1.0 - fy) * ((c - a) + k * sx)


@nb.njit(cache=True, inline="always", error_model="numpy")
def _fade(lam, fp):
    """An octave's weight at pixel footprint fp: 1 up to λ/8, 0 from λ/3 (no octave finer than three pixels)."""
    return _smooth(lam / 3.0, 0.125 * lam, fp)


@nb.njit(cache=True, error_model="numpy")
def _octaves(P, db, wx, wy, fp):
    """(D, ∂D/∂x, ∂D/∂y, Lipschitz bound of D, Σ|aₖwₖ|) of the faded fBm at world (wx, wy) metres."""
    lam = P[db + D_WAVE]
    amp = P[db + D_AMP]
    gain = P[db + D_GAIN]
    seed = int(P[db + D_SEED]) * 16 + 101
    D = 0.0
    Dx = 0.0
    Dy = 0.0
    lip = 0.0
    tot = 0.0
    for k in range(int(P[db + D_OCT])):
        w = _fade(lam, fp)
        if w <= 0.0:
            break
        aw = amp * w
        v, vx, vy = _vnoise(wx / lam + 0.37 * k, wy / lam - 0.61 * k, seed + k)
        D += aw * v
        Dx += aw * vx / lam
        Dy += aw * vy / lam
        lip += aw * _GRAD / lam
        tot += aw
        lam *= 0.5
        amp *= gain
    return D, Dx, Dy, lip, tot


@nb.njit(cache=True, inline="always", error_model="numpy")
def _material(P, db, NRM, H, i, j):
    """The displacement's material and slope factor m at grid point (i, j) (its normal and height)."""
    nz_ = NRM[j, i, 2]
    rc = P[ROCK_COS]
    wr = _smooth(rc + 0.07, rc - 0.07, nz_)
    m = P[db + D_GRASS] + (P[db + D_ROCK] - P[db + D_GRASS]) * wr
    sl = P[SNOW_LINE]
    ws = _smooth(sl - 20.0, sl + 20.0, H[j, i]) * _smooth(0.55, 0.72, nz_)
    m += (P[db + D_SNOW] - m) * ws
    return m * (0.5 + 0.5 * min((1.0 - nz_) / max(1.0 - rc, 1e-3), 1.0))


@nb.njit(cache=True, inline="always", error_model="numpy")
def _bil(H, gx, gy):
    ny, nx = H.shape
    ix = min(max(int(gx), 0), nx - 2)
    iy = min(max(int(gy), 0), ny - 2)
    fx = gx - ix
    fy = gy - iy
    return ((H[iy, ix] * (1 - fx) + H[iy, ix + 1] * fx) * (1 - fy)
            + (H[iy + 1, ix] * (1 - fx) + H[iy + 1, ix + 1] * fx) * fy)


@nb.njit(cache=True, inline="always", error_model="numpy")
def _detail_base(P):
    """Where the detail/cloud block starts in P, or -1 when P has none."""
    db = P.shape[0] - BLOCK
    return db if db >= 0 and P[db] == MAGIC else -1


@nb.njit(cache=True, inline="always", error_model="numpy")
def _cell_of(H, gx, gy):
    ny, nx = H.shape
    return min(max(int(gx), 0), nx - 2), min(max(int(gy), 0), ny - 2)


@nb.njit(cache=True, error_model="numpy")
def _surface_at(H, NRM, P, db, x0, y0, inv_s, wx, wy, fp):
    """(S, m, D, ∂D/∂x, ∂D/∂y, ∂m/∂x, ∂m/∂y) of the displaced surface S = B + m·D at world (wx, wy):
    m is bilinear between the material factors of the cell's corners (continuous across cells)."""
    gx = (wx - x0) * inv_s
    gy = (wy - y0) * inv_s
    cx, cy = _cell_of(H, gx, gy)
    u = gx - cx
    v = gy - cy
    m00 = _material(P, db, NRM, H, cx, cy)
    m10 = _material(P, db, NRM, H, cx + 1, cy)
    m01 = _material(P, db, NRM, H, cx, cy + 1)
    m11 = _material(P, db, NRM, H, cx + 1, cy + 1)
    km = m00 - m10 - m01 + m11
    m = m00 + (m10 - m00) * u + (m01 - m00) * v + km * u * v
    D, Dx, Dy, _lip, _tot = _octaves(P, db, wx, wy, fp)
    return (_bil(H, gx, gy) + m * D, m, D, Dx, Dy, ((m10 - m00) + km * v) * inv_s, ((m01 - m00) + km * u) * inv_s)


def detail_height(H, NRM, P, x0, y0, spacing, wx, wy, fp=0.0):
    """The displaced surface's height at world (wx, wy) metres for pixel footprint ``fp`` (for tests)."""
    db = _detail_base(P)
    if db < 0 or P[db + D_AMP] <= 0.0:
        return float(_bil(H, (wx - x0) / spacing, (wy - y0) / spacing))
    return float(_surface_at(H, NRM, P, db, x0, y0, 1.0 / spacing, wx, wy, fp)[0])


@nb.njit(cache=True, error_model="numpy")
def _reach(P, db, fp):
    """The most the faded displacement can move the surface at footprint fp, per unit material factor
    (it only falls as fp grows)."""
    lam = P[db + D_WAVE]
    amp = P[db + D_AMP]
    tot = 0.0
    for k in range(int(P[db + D_OCT])):
        w = _fade(lam, fp)
        if w <= 0.0:
            break
        tot += amp * w
        lam *= 0.5
        amp *= P[db + D_GAIN]
    return tot * (1.0 + 1e-9) + 1e-12


@nb.njit(cache=True, inline="always", error_model="numpy")
def _m_max(P, db):
    return max(P[db + D_ROCK], max(P[db + D_GRASS], P[db + D_SNOW]))


@nb.njit(cache=True, inline="always", error_model="numpy")
def _gap(P, db, h00, h10, h01, h11, k, m00, m10, m01, km, x0, y0, inv, cx, cy, ox, oy, oz, dx, dy, dz, pa, s):
    """(ray height − S, Lipschitz bound of D, Σ aₖwₖ) at distance s over cell (cx, cy): ``_surface_at``
    with the cell's corners at hand."""
    wx = ox + s * dx
    wy = oy + s * dy
    u = min(max((wx - x0) * inv - cx, 0.0), 1.0)
    v = min(max((wy - y0) * inv - cy, 0.0), 1.0)
    B = h00 + (h10 - h00) * u + (h01 - h00) * v + k * u * v
    m = m00 + (m10 - m00) * u + (m01 - m00) * v + km * u * v
    D, _dx, _dy, lip, tot = _octaves(P, db, wx, wy, s * pa)
    return oz + s * dz - (B + m * D), lip, tot


@nb.njit(cache=True, error_model="numpy")
def _refine(H, NRM, P, db, x0, y0, sp, cx, cy, ox, oy, oz, dx, dy, dz, t, tout):
    """The first t in [t, tout] where the ray meets the displaced surface over cell (cx, cy); -1 if none.

    A step is the gap to the surface over the surface's Lipschitz bound along the ray (it cannot step
    over a crossing), but at least a quarter of the finest octave drawn at t (horizontally): a dip of the
    surface narrower than that may be missed, which the footprint fade keeps sub-pixel far away and
    which close up is a sliver. The crossing is then bisected onto the surface.
    """
    inv = 1.0 / sp
    pa = P[PIX_ANGLE]
    h00 = H[cy, cx]
    h10 = H[cy, cx + 1]
    h01 = H[cy + 1, cx]
    h11 = H[cy + 1, cx + 1]
    k = h00 - h10 - h01 + h11
    m00 = _material(P, db, NRM, H, cx, cy)
    m10 = _material(P, db, NRM, H, cx + 1, cy)
    m01 = _material(P, db, NRM, H, cx, cy + 1)
    m11 = _material(P, db, NRM, H, cx + 1, cy + 1)
    km = m00 - m10 - m01 + m11
    mmax = max(max(m00, m10), max(m01, m11))
    gmx = max(abs(m10 - m00), abs(m10 - m00 + km)) * inv
    gmy = max(abs(m01 - m00), abs(m01 - m00 + km)) * inv
    gm = math.sqrt(gmx * gmx + gmy * gmy)
    gbx = max(abs(h10 - h00), abs(h10 - h00 + k)) * inv
    gby = max(abs(h01 - h00), abs(h01 - h00 + k)) * inv
    gb = math.sqrt(gbx * gbx + gby * gby)
    hl = math.sqrt(dx * dx + dy * dy)
    lam = P[db + D_WAVE]
    for _k in range(int(P[db + D_OCT]) - 1):  # the finest octave still drawn where the ray enters
        if _fade(0.5 * lam, t * pa) <= 0.0:
            break
        lam *= 0.5
    dmin = lam / (4.0 * max(hl, 1e-9))
    s = t
    s_prev = t
    f_prev = 0.0
    while True:
        f, lip, tot = _gap(P, db, h00, h10, h01, h11, k, m00, m10, m01, km, x0, y0, inv, cx, cy,
                           ox, oy, oz, dx, dy, dz, pa, s)
        if f <= 0.0:
            if s == t:
                return t
            # the crossing lies in (s_prev, s]: regula falsi, Illinois variant (a few evaluations)
            lo = s_prev
            hi = s
            flo = f_prev
            fhi = f
            side = 0
            for _ in range(60):
                mid = hi - fhi * (hi - lo) / (fhi - flo) if fhi != flo else 0.5 * (lo + hi)
                if not (lo < mid < hi):
                    mid = 0.5 * (lo + hi)
                fm = _gap(P, db, h00, h10, h01, h11, k, m00, m10, m01, km, x0, y0, inv, cx, cy,
                          ox, oy, oz, dx, dy, dz, pa, mid)[0]
                if fm > 0.0:
                    lo = mid
                    flo = fm
                    if side == -1:
                        fhi *= 0.5
                    side = -1
                else:
                    hi = mid
                    fhi = fm
                    if side == 1:
                        flo *= 0.5
                    side = 1
                if hi - lo <= 1e-9 * (1.0 + hi) or -fhi < 1e-7:
                    break
            return hi
        if s >= tout:
            return -1.0
        # |∇(m·D)| ≤ max m · |∇D| + max |D| · |∇m| over the cell
        L = abs(dz) + hl * (gb + mmax * lip + tot * gm) + 1e-12
        s_prev = s
        f_prev = f
        s = min(s + max(f / L, dmin), tout)


@nb.njit(cache=True, error_model="numpy")
def trace_detail(H, NRM, mip, offsets, widths, top, x0, y0, sp, P, db, ox, oy, oz, dx, dy, dz, tmax):
    """``trace`` for the displaced surface (detail.py): every node's bound grows by the displacement's
    reach at the distance the ray enters it (the reach only falls with distance), and a cell the ray
    comes within reach of is refined on the displaced surface (``_refine``)."""
    inv_s = 1.0 / sp
    pa = P[PIX_ANGLE]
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
    mm = _m_max(P, db)
    hmax = mip[offsets[top]] + _reach(P, db, 0.0) * mm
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
    m = max(abs(a), abs(b))
    nudge = 1e-9 / m if m > 0.0 else 0.0
    cx = min(max(int(math.floor(gx0 + (t0 + nudge) * a)), 0), ncx - 1)
    cy = min(max(int(math.floor(gy0 + (t0 + nudge) * b)), 0), ncy - 1)
    t = t0
    level = top
    steps = 0
    R = _reach(P, db, t * pa) * mm
    t_R = max(t, 1e-3)  # R was taken here; it only falls with distance, so a stale R is a safe bound
    while True:
        steps += 1
        nxi = cx >> level
        nyi = cy >> level
        top_h = mip[offsets[level] + nyi * widths[level] + nxi] + R
        za = oz + t * dz
        if za <= top_h and level > 0:
            level -= 1
            continue
        size = 1 << level
        bx0 = nxi * size
        by0 = nyi * size
        bx1 = min(bx0 + size, ncx)
        by1 = min(by0 + size, ncy)
        tx = ((bx1 if pos_a else bx0) - gx0) * ia if a != 0.0 else inf
        ty = ((by1 if pos_b else by0) - gy0) * ib if b != 0.0 else inf
        tout = min(tx, ty, t1)
        if tout < t:
            tout = t
        zb = oz + tout * dz
        if min(za, zb) <= top_h:
            if level > 0:
                level -= 1
                continue
            # within reach of the patch somewhere in this cell? First with the largest material factor, then
            # with the cell's own (its corners' factors bound m over it)
            s = _cell_hit(H, cx, cy, gx0 + t * a, gy0 + t * b, a, b, za - R, dz, tout - t)
            Rc = R
            if s >= 0.0 and R >= 1e-6:
                Rc = R / mm * max(max(_material(P, db, NRM, H, cx, cy), _material(P, db, NRM, H, cx + 1, cy)),
                                  max(_material(P, db, NRM, H, cx, cy + 1), _material(P, db, NRM, H, cx + 1, cy + 1)))
                s = _cell_hit(H, cx, cy, gx0 + t * a, gy0 + t * b, a, b, za - Rc, dz, tout - t)
            if s >= 0.0:
                if Rc < 1e-6:  # every octave faded out here (R only falls farther on): the patch itself
                    th = t + s
                else:
                    th = _refine(H, NRM, P, db, x0, y0, sp, cx, cy, ox, oy, oz, dx, dy, dz, t + s, tout)
                if th >= 0.0:
                    return th, gx0 + th * a, gy0 + th * b, steps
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
        common = level + 1
        while common < top and ((cx ^ ncx_) >> common or (cy ^ ncy_) >> common):
            common += 1
        level = min(common - 1, top)
        cx = ncx_
        cy = ncy_
        t = tout
        if t > 1.25 * t_R:
            R = _reach(P, db, t * pa) * mm
            t_R = t
        if dz > 0.0:
            while level < top:
                up = level + 1
                if oz + t * dz > mip[offsets[up] + (cy >> up) * widths[up] + (cx >> up)] + R:
                    level = up
                else:
                    break


@nb.njit(cache=True, inline="always", error_model="numpy")
def trace_primary(H, NRM, mip, offsets, widths, top, x0, y0, sp, P, ox, oy, oz, dx, dy, dz, tmax):
    """A view ray's first hit: on the displaced surface when P carries detail, else exactly ``trace``."""
    db = _detail_base(P)
    if db >= 0 and P[db + D_AMP] > 0.0:
        pa = P[PIX_ANGLE]
        # beyond t_far every octave has faded out: the bilinear patch, walked by the plain caster
        t_far = P[db + D_WAVE] / (3.0 * pa) if pa > 0.0 else np.inf
        t, gx, gy, st = trace_detail(H, NRM, mip, offsets, widths, top, x0, y0, sp, P, db, ox, oy, oz, dx, dy, dz,
                                     min(tmax, t_far))
        if t < np.inf or t_far >= tmax:
            return t, gx, gy, st
        t2, gx, gy, st2 = trace(H, mip, offsets, widths, top, x0, y0, 1.0 / sp, ox + t_far * dx, oy + t_far * dy,
                                oz + t_far * dz, dx, dy, dz, tmax - t_far, False)
        return t_far + t2, gx, gy, st + st2
    return trace(H, mip, offsets, widths, top, x0, y0, 1.0 / sp, ox, oy, oz, dx, dy, dz, tmax, False)


@nb.njit(cache=True, error_model="numpy")
def detail_normal(H, NRM, P, x0, y0, sp, wx, wy, fp, nx_, ny_, nz_):
    """(nx, ny, nz, shade) at a hit: the unit normal ``n`` tilted by the gradient of the displacement m·D,
    and D over its reach, in [-1, 1] (crevices darker than crests); ``n`` and 0 without detail."""
    db = _detail_base(P)
    if db < 0 or P[db + D_AMP] <= 0.0 or nz_ <= 1e-6:
        return nx_, ny_, nz_, 0.0
    _S, m, D, Dx, Dy, mx, my = _surface_at(H, NRM, P, db, x0, y0, 1.0 / sp, wx, wy, fp)
    hx = -nx_ / nz_ + m * Dx + D * mx
    hy = -ny_ / nz_ + m * Dy + D * my
    ln = math.sqrt(hx * hx + hy * hy + 1.0)
    tot = _reach(P, db, fp)
    return -hx / ln, -hy / ln, 1.0 / ln, (D / tot if tot > 1e-9 else 0.0)


# ----------------------------------------------------------------------------- the cloud deck (clouds.py)

@nb.njit(cache=True, error_model="numpy")
def _cover(P, db, wx, wy, fp):
    sc = P[db + C_SCALE]
    u = (wx - P[db + C_OX]) / sc
    v = (wy - P[db + C_OY]) / sc
    seed = int(P[db + C_SEED]) * 16 + 7
    amp = 1.0
    lam = sc
    F = 0.0
    norm = 0.0
    for k in range(int(P[db + C_OCT])):
        w = _fade(lam, fp)  # a faded octave contributes its mean (0)
        F += amp * w * _vnoise(u + 0.19 * k, v - 0.53 * k, seed + k)[0]
        norm += amp
        amp *= 0.5
        u *= 2.0
        v *= 2.0
        lam *= 0.5
    F = 0.5 + 0.5 * F / norm * 2.2  # about [0, 1] (fBm rarely leaves ±0.45)
    c = P[db + C_COVER]
    s = P[db + C_SOFT]
    return _smooth(1.0 - c - s, 1.0 - c + s, F)


def cloud_cover(P, wx, wy, fp=0.0):
    """The deck's cloud amount q in [0, 1] at world (wx, wy) metres (0 without clouds)."""
    db = _detail_base(P)
    if db < 0 or P[db + C_COVER] <= 0.0:
        return 0.0
    return float(_cover(P, db, float(wx), float(wy), float(fp)))


@nb.njit(cache=True, error_model="numpy")
def cloud_shadow(P, px, py, pz):
    """The share of sunlight the deck lets through to the ground point (px, py, pz); exactly 1 without it."""
    db = _detail_base(P)
    if db < 0 or P[db + C_COVER] <= 0.0 or P[db + C_SHADOWS] < 0.5:
        return 1.0
    sz = P[SUN_Z]
    zc = P[db + C_HEIGHT]
    if sz <= 0.0 or pz >= zc:
        return 1.0
    s = (zc - pz) / sz
    q = _cover(P, db, px + s * P[SUN_X], py + s * P[SUN_Y], 0.0)
    return math.exp(-P[db + C_DENS] * q / max(sz, 0.02))


@nb.njit(cache=True, error_model="numpy")
def cloud_crossing(P, ox, oy, oz, dx, dy, dz, t):
    """Where the ray o + s·d crosses the deck before distance t: (s, r, g, b, T) with the cloud's lit
    colour and the deck's transmittance there; s = -1 when it does not (or there are no clouds)."""
    db = _detail_base(P)
    if db < 0 or P[db + C_COVER] <= 0.0 or dz == 0.0:
        return -1.0, 0.0, 0.0, 0.0, 1.0
    s = (P[db + C_HEIGHT] - oz) / dz
    if not (0.0 < s < t):
        return -1.0, 0.0, 0.0, 0.0, 1.0
    q = _cover(P, db, ox + s * dx, oy + s * dy, s * P[PIX_ANGLE])
    if q <= 0.0:
        return -1.0, 0.0, 0.0, 0.0, 1.0
    T = math.exp(-P[db + C_DENS] * q / max(abs(dz), 0.02))
    # lit from above: the sun through thin cloud, the sky light; a thick cloud's underside is darker
    sz = max(P[SUN_Z], 0.0)
    al = P[db + C_ALBEDO]
    under = 0.45 + 0.55 * T if dz > 0.0 else 1.0
    sun = 0.6 * sz * under
    return (s, al * (P[SUN_R] * sun + P[AMB_R] * 1.4), al * (P[SUN_G] * sun + P[AMB_G] * 1.4),
            al * (P[SUN_B] * sun + P[AMB_B] * 1.4), T)


@nb.njit(cache=True, inline="always", error_model="numpy")
def detail_reach(P):
    """The most the detail moves the surface (metres); 0.0 without detail."""
    db = _detail_base(P)
    return P[db + D_REACH] if db >= 0 and P[db + D_AMP] > 0.0 else 0.0


@nb.njit(cache=True, inline="always", error_model="numpy")
def detail_shadow_z(H, P, gx, gy, pz):
    """Where a shadow ray starts: the hit itself, or with detail no lower than the bilinear surface under it
    (shadow rays are traced against the undisplaced surface; the detail shades through its normal)."""
    db = _detail_base(P)
    if db >= 0 and P[db + D_AMP] > 0.0:
        return max(pz, _bil(H, gx, gy))
    return pz
