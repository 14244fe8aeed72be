"""Features painted on the ground per pixel: line segments (overlays, mesh wireframe), contours, colour ramps.

Everything here is part of the surface colour that ``kernel._ground`` computes at
a ray's hit point, so hills hide a road exactly where the ray cast says they do.
A line's coverage of a pixel is the overlap of the pixel's footprint with the
line's width, measured along the quantity that defines the line (the ground
distance to a segment, the height for a contour): the change of that quantity
across one pixel is ``fp·|w|`` (see :func:`_footprint`), ``fp`` the pixel's size at
the hit distance. The same footprint makes a width given in pixels constant on
screen.

Segments are found through a uniform grid of cells (CSR lists in ``P``, see
:mod:`.layout`); a pixel looks only at the cells within its search radius.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from .layout import (
    CAM_FX, CAM_FY, CAM_FZ, CAM_RX, CAM_RY, CAM_RZ, CAM_UX, CAM_UY, CAM_UZ, CONT_A, CONT_B, CONT_G, CONT_INDEX, CONT_INDEX_W, CONT_R, CONT_STEP, CONT_WIDTH, GRID_LEVEL,
    GRID_LEVELS, GRID_OFF, GRID_X0, GRID_Y0, RAMP_HI, RAMP_LO, RAMP_N, RAMP_OFF, SEG_HW_M, SEG_HW_PX, SEG_N, SEG_OFF,
    SEG_REC,
)

__all__ = ["segment_block", "ramp_block"]

#: no grid larger than this many cells per side (memory), nor more cell entries per segment than this
MAX_CELLS = 1024
MAX_DN = 0.05  # |cos| of the view to the surface below which footprints stop growing (grazing views)


# -------------------------------------------------------------------------------- building (numpy)

def segment_block(xy0: np.ndarray, xy1: np.ndarray, rgba: np.ndarray, width: np.ndarray,
                  pixels: np.ndarray) -> tuple[dict[int, float], np.ndarray]:
    """(scalars by P index, the block to append to P) for M segments: records, then the cell grid.

    ``width`` is the full width (metres, or pixels where ``pixels``); ``rgba``
    linear colour with opacity. The block's offsets in the scalars are relative
    to the block's start (the caller adds where it puts the block).
    """
    xy0 = np.asarray(xy0, np.float64).reshape(-1, 2)
    xy1 = np.asarray(xy1, np.float64).reshape(-1, 2)
    m = xy0.shape[0]
    if m == 0:
        return {SEG_N: 0.0}, np.zeros(0)
    rgba = np.asarray(rgba, np.float64).reshape(m, 4)
    half = np.asarray(width, np.float64).reshape(m) / 2.0
    pixels = np.asarray(pixels, bool).reshape(m)
    hw_m = float(half[~pixels].max()) if (~pixels).any() else 0.0
    hw_px = float(half[pixels].max()) if pixels.any() else 0.0
    lo = np.minimum(xy0, xy1).min(axis=0) - hw_m
    hi = np.maximum(xy0, xy1).max(axis=0) + hw_m
    ext = np.maximum(hi - lo, 1e-6)
    # the finest level: small cells (a pixel's search box is a few metres across; most cells then hold no
    # segment or one), about 16 per segment where they are few, at most MAX_CELLS a side; each coarser
    # level 4 times as wide, for the wide search boxes of far, grazing pixels
    cs = max(math.sqrt(ext[0] * ext[1] / m) / 4.0, float(ext.max()) / MAX_CELLS, 1e-6)
    mid = (xy0 + xy1) / 2.0
    nx = min(int(ext[0] // cs) + 1, MAX_CELLS)
    ny = min(int(ext[1] // cs) + 1, MAX_CELLS)
    # records in the order of their finest cells (rows of cells, by the segment's middle), so that a
    # pixel's neighbours read neighbouring memory; each keeps its place in the input for the drawing order
    cell = (np.clip(((mid[:, 1] - lo[1]) // cs), 0, ny - 1) * nx + np.clip(((mid[:, 0] - lo[0]) // cs), 0, nx - 1))
    order = np.argsort(cell, kind="stable")
    rec = np.empty((m, SEG_REC))
    v = xy1[order] - xy0[order]
    ll = (v * v).sum(axis=1)
    rec[:, 0:2], rec[:, 2:4], rec[:, 4:8], rec[:, 8], rec[:, 9] = xy0[order], v, rgba[order], half[order], pixels[order]
    rec[:, 10] = order
    rec[:, 11] = np.divide(1.0, ll, out=np.zeros_like(ll), where=ll > 0)
    levels = []
    while True:
        nx = min(int(ext[0] // cs) + 1, MAX_CELLS)
        ny = min(int(ext[1] // cs) + 1, MAX_CELLS)
        levels.append((nx, ny, cs, *_fill_grid(xy0[order], xy1[order], lo[0], lo[1], cs, nx, ny)))
        if max(nx, ny) <= 4 or len(levels) == 6:
            break
        cs *= 4.0
    table = np.zeros(len(levels) * GRID_LEVEL)
    parts, at = [], table.size
    for k, (nx, ny, cs_k, starts, items) in enumerate(levels):
        table[k * GRID_LEVEL:(k + 1) * GRID_LEVEL] = (at, nx, ny, cs_k)
        parts += [starts.astype(np.float64), items.astype(np.float64) * SEG_REC]  # items: record offsets
        at += starts.size + items.size
    block = np.concatenate([rec.ravel(), table, *parts])
    scalars = {SEG_N: float(m), SEG_OFF: 0.0, GRID_OFF: float(rec.size), GRID_LEVELS: float(len(levels)),
               GRID_X0: float(lo[0]), GRID_Y0: float(lo[1]), SEG_HW_M: hw_m, SEG_HW_PX: hw_px}
    return scalars, block


@nb.njit(cache=True)
def _cells_of(ax, ay, bx, by, x0, y0, cs, nx, ny):
    ix0 = min(max(int(math.floor((min(ax, bx) - x0) / cs)), 0), nx - 1)
    ix1 = min(max(int(math.floor((max(ax, bx) - x0) / cs)), 0), nx - 1)
    iy0 = min(max(int(math.floor((min(ay, by) - y0) / cs)), 0), ny - 1)
    iy1 = min(max(int(math.floor((max(ay, by) - y0) / cs)), 0), ny - 1)
    return ix0, ix1, iy0, iy1


@nb.njit(cache=True)
def _crosses(ax, ay, bx, by, cx0, cy0, cs):
    """Whether the segment a-b meets the square cell [cx0, cx0+cs] × [cy0, cy0+cs] (Liang–Barsky clipping,
    the cell grown by a hair so that a segment along an edge belongs to both cells)."""
    e = 1e-9 * cs
    t0 = 0.0
    t1 = 1.0
    for k in range(4):
        if k == 0:
            p, q = -(bx - ax), ax - (cx0 - e)
        elif k == 1:
            p, q = bx - ax, (cx0 + cs + e) - ax
        elif k == 2:
            p, q = -(by - ay), ay - (cy0 - e)
        else:
            p, q = by - ay, (cy0 + cs + e) - ay
        if p == 0.0:
            if q < 0.0:
                return False
        else:
            r = q / p
            if p < 0.0:
                t0 = max(t0, r)
            else:
                t1 = min(t1, r)
            if t0 > t1:
                return False
    return True


@nb.njit(cache=True)
def _fill_grid(xy0, xy1, x0, y0, cs, nx, ny):
    """CSR cell lists: each segment in every cell it passes through (a point's nearest segments are then
    in the cells its search box covers)."""
    m = xy0.shape[0]
    counts = np.zeros(nx * ny + 1, np.int64)
    for pass_ in range(2):
        if pass_ == 1:
            for c in range(nx * ny):
                counts[c + 1] += counts[c]
            items = np.empty(counts[nx * ny], np.int64)
            fill = counts[:-1].copy()
        for i in range(m):
            ax, ay, bx, by = xy0[i, 0], xy0[i, 1], xy1[i, 0], xy1[i, 1]
            ix0, ix1, iy0, iy1 = _cells_of(ax, ay, bx, by, x0, y0, cs, nx, ny)
            for cy in range(iy0, iy1 + 1):
                for cx in range(ix0, ix1 + 1):
                    if (ix1 > ix0 or iy1 > iy0) and not _crosses(ax, ay, bx, by, x0 + cx * cs, y0 + cy * cs, cs):
                        continue
                    c = cy * nx + cx
                    if pass_ == 0:
                        counts[c + 1] += 1
                    else:
                        items[fill[c]] = i
                        fill[c] += 1
    return counts, items


def ramp_block(colours: np.ndarray, lo: float, hi: float) -> tuple[dict[int, float], np.ndarray]:
    """(scalars, block) for a colour ramp: ``colours`` (N, 3) linear, spread evenly from ``lo`` to ``hi`` metres."""
    colours = np.asarray(colours, np.float64).reshape(-1, 3)
    return ({RAMP_N: float(colours.shape[0]), RAMP_OFF: 0.0, RAMP_LO: float(lo), RAMP_HI: float(max(hi, lo + 1e-6))},
            colours.ravel())


# -------------------------------------------------------------------------------- per pixel (numba)

@nb.njit(cache=True, inline="always", error_model="numpy")
def _footprint(P, fp, gx, gy, gz, dx, dy, dz, nx, ny, nz):
    """How much a field with world gradient g changes across one pixel on the surface (normal n) seen along d.

    A small turn e of the ray (⊥ d) moves the hit point by t·(e - d (e·n)/(d·n)),
    so the field changes by t·w·e with w = g - n (g·d)/(d·n) (w ⊥ d). For a
    pinhole camera (its axes in P) a pixel step is s·(right or up) on the image
    plane, a turn of s·cosθ·(right or up) off the ray's own axis, θ the ray's angle
    to the forward axis: the change per pixel is fp·cosθ·|(w·right, w·up)|, fp =
    t·s. Without the axes (a ray camera) it is fp·|w|, the most over directions.
    """
    dn = dx * nx + dy * ny + dz * nz
    if abs(dn) < MAX_DN:
        dn = MAX_DN if dn >= 0.0 else -MAX_DN
    k = (gx * dx + gy * dy + gz * dz) / dn
    wx = gx - nx * k
    wy = gy - ny * k
    wz = gz - nz * k
    c = dx * P[CAM_FX] + dy * P[CAM_FY] + dz * P[CAM_FZ]
    if c > 0.0:
        a = wx * P[CAM_RX] + wy * P[CAM_RY] + wz * P[CAM_RZ]
        b = wx * P[CAM_UX] + wy * P[CAM_UY] + wz * P[CAM_UZ]
        return fp * c * math.sqrt(a * a + b * b)
    return fp * math.sqrt(wx * wx + wy * wy + wz * wz)


@nb.njit(cache=True, inline="always", error_model="numpy")
def _cover(d, hw, F):
    """Share of a pixel (a box of width F in the field's units, centred at distance d ≥ 0) within [-hw, hw]."""
    if F <= 1e-12:
        return 1.0 if d <= hw else 0.0
    lo = max(d - 0.5 * F, -hw)
    hi = min(d + 0.5 * F, hw)
    return max(hi - lo, 0.0) / F


@nb.njit(cache=True, error_model="numpy")
def segments_at(P, px, py, fp, dx, dy, dz, nx, ny, nz):
    """(r, g, b, weight) of the segment covering the most of this pixel at ground point (px, py); weight 0: none."""
    x0 = P[GRID_X0]
    y0 = P[GRID_Y0]
    # the most a ground distance can change across this pixel, over all directions u (see below):
    # |w|² = 1 - 2 s (u·n) + s², s = (u·d)/(d·n), |s| ≤ |d_h|/|d·n|, |u·n| ≤ |n_h|; a pinhole's cos θ ≤ 1 on top
    dns = dx * nx + dy * ny + dz * nz
    if abs(dns) < MAX_DN:
        dns = MAX_DN if dns >= 0.0 else -MAX_DN
    cf = dx * P[CAM_FX] + dy * P[CAM_FY] + dz * P[CAM_FZ]
    q = math.sqrt(dx * dx + dy * dy) / abs(dns)
    fmax = fp * (cf if cf > 0.0 else 1.0) * math.sqrt(1.0 + 2.0 * q * math.sqrt(nx * nx + ny * ny) + q * q)
    rad = max(P[SEG_HW_M], P[SEG_HW_PX] * fmax) + 0.5 * fmax  # beyond it no segment reaches the pixel's box
    # the finest grid level whose cells are as wide as the search radius (at most 2×2 cells to read)
    tab = int(P[GRID_OFF])
    lv = tab
    for k in range(int(P[GRID_LEVELS])):
        lv = tab + k * GRID_LEVEL
        if P[lv + 3] >= rad:
            break
    go = tab + int(P[lv])
    gnx = int(P[lv + 1])
    gny = int(P[lv + 2])
    cs = P[lv + 3]
    ic = 1.0 / cs
    ix0 = int(math.floor((px - rad - x0) * ic))
    ix1 = int(math.floor((px + rad - x0) * ic))
    iy0 = int(math.floor((py - rad - y0) * ic))
    iy1 = int(math.floor((py + rad - y0) * ic))
    if ix1 < 0 or iy1 < 0 or ix0 >= gnx or iy0 >= gny:
        return 0.0, 0.0, 0.0, 0.0
    ix0 = max(ix0, 0)
    iy0 = max(iy0, 0)
    ix1 = min(ix1, gnx - 1)
    iy1 = min(iy1, gny - 1)
    so = int(P[SEG_OFF])
    it = go + gnx * gny + 1
    # per pixel, for the footprint of a ground distance in direction u (see _footprint): w = u - n (u·d)/(d·n)
    nr = nx * P[CAM_RX] + ny * P[CAM_RY] + nz * P[CAM_RZ]
    nu = nx * P[CAM_UX] + ny * P[CAM_UY] + nz * P[CAM_UZ]
    best = 0.0
    bi = -1
    bo = -1.0
    for cy in range(iy0, iy1 + 1):
        for cx in range(ix0, ix1 + 1):
            c = cy * gnx + cx
            for k in range(int(P[go + c]), int(P[go + c + 1])):
                r = so + int(P[it + k])
                ax = P[r]
                ay = P[r + 1]
                vx = P[r + 2]
                vy = P[r + 3]
                t = min(max(((px - ax) * vx + (py - ay) * vy) * P[r + 11], 0.0), 1.0)
                ux = px - (ax + t * vx)
                uy = py - (ay + t * vy)
                pix = P[r + 9] > 0.5
                reach = P[r + 8] * (fmax if pix else 1.0) + fmax * 0.5
                d2 = ux * ux + uy * uy
                if d2 > reach * reach:
                    continue
                d = math.sqrt(d2)
                if d > 0.0:
                    ux /= d
                    uy /= d
                elif P[r + 11] > 0.0:  # on the centre line: across it
                    s = math.sqrt(P[r + 11])
                    ux = -vy * s
                    uy = vx * s
                else:
                    ux = 1.0
                    uy = 0.0
                kk = (ux * dx + uy * dy) / dns
                if cf > 0.0:  # a pinhole camera: the footprint along its image axes
                    wa = ux * P[CAM_RX] + uy * P[CAM_RY] - kk * nr
                    wb = ux * P[CAM_UX] + uy * P[CAM_UY] - kk * nu
                    F = fp * cf * math.sqrt(wa * wa + wb * wb)
                else:
                    wx = ux - nx * kk
                    wy = uy - ny * kk
                    wz = -nz * kk
                    F = fp * math.sqrt(wx * wx + wy * wy + wz * wz)
                hw = P[r + 8] * (F if pix else 1.0)
                cov = _cover(d, hw, F) * P[r + 7]
                if cov > best or (cov == best and cov > 0.0 and P[r + 10] > bo):
                    best = cov
                    bi = r
                    bo = P[r + 10]
    if bi < 0:
        return 0.0, 0.0, 0.0, 0.0
    return P[bi + 4], P[bi + 5], P[bi + 6], best


@nb.njit(cache=True, error_model="numpy")
def ramp_at(P, z):
    """The colour ramp's linear colour at height z (clamped at its ends)."""
    n = int(P[RAMP_N])
    o = int(P[RAMP_OFF])
    f = (z - P[RAMP_LO]) / (P[RAMP_HI] - P[RAMP_LO]) * (n - 1)
    f = min(max(f, 0.0), n - 1.0)
    i = min(int(f), n - 2)
    u = f - i
    a = o + 3 * i
    return (P[a] * (1 - u) + P[a + 3] * u, P[a + 1] * (1 - u) + P[a + 4] * u, P[a + 2] * (1 - u) + P[a + 5] * u)


@nb.njit(cache=True, error_model="numpy")
def bands_at(P, z, Fz, r, g, b):
    """The ground colour quantised to the contour step: the ramp at the band's middle (or r, g, b darkened on
    odd bands), blended with the neighbour band across its edge over one pixel."""
    step = P[CONT_STEP]
    q = z / step
    k = math.floor(q)
    f = q - k
    # the nearer edge and the band beyond it
    if f < 0.5:
        de = f * step
        kn = k - 1.0
    else:
        de = (1.0 - f) * step
        kn = k + 1.0
    wn = max(0.5 - de / Fz, 0.0) if Fz > 1e-12 else 0.0
    r0, g0, b0 = _band_colour(P, k, r, g, b)
    if wn <= 0.0:
        return r0, g0, b0
    r1, g1, b1 = _band_colour(P, kn, r, g, b)
    return r0 * (1 - wn) + r1 * wn, g0 * (1 - wn) + g1 * wn, b0 * (1 - wn) + b1 * wn


@nb.njit(cache=True, inline="always", error_model="numpy")
def _band_colour(P, k, r, g, b):
    if P[RAMP_N] > 1.5:
        return ramp_at(P, (k + 0.5) * P[CONT_STEP])
    s = 0.8 if (int(k) & 1) else 1.0
    return r * s, g * s, b * s


@nb.njit(cache=True, error_model="numpy")
def contour_at(P, z, Fz):
    """(r, g, b, weight) of the contour line nearest height z; Fz the height change across the pixel."""
    step = P[CONT_STEP]
    k = math.floor(z / step + 0.5)
    d = abs(z - k * step)
    ix = P[CONT_INDEX]
    heavy = ix > 0.5 and (int(k) % int(ix)) == 0
    hw = 0.5 * P[CONT_WIDTH] * (P[CONT_INDEX_W] if heavy else 1.0) * Fz
    return P[CONT_R], P[CONT_G], P[CONT_B], _cover(d, hw, Fz) * P[CONT_A]

