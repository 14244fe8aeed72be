"""Ground materials: deterministic value noise, grid lookups, albedo by height, slope and shore."""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from .params import (  # noqa: F401
    SUN_X, SUN_Y, SUN_Z, SUN_R, SUN_G, SUN_B, SHADOWS, WATER_LEVEL, HAS_WATER, HAZE_DENSITY,
    HAZE_HEIGHT, HAZE_REF, SNOW_LINE, ROCK_COS, BEACH, EXPOSURE, AMB_R, AMB_G, AMB_B, HMIN, HMAX,
    SUN_COS, SUN_DISC, HAS_CMAP, CMAP_SX, CMAP_SY, HAS_WMASK, WM_SX, WM_SY, SURROUND, NPARAMS,
)


@nb.njit(cache=True, inline="always", error_model="numpy")
def _smooth(e0, e1, x):
    if e1 == e0:
        return 1.0 if x >= e0 else 0.0
    t = min(max((x - e0) / (e1 - e0), 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


@nb.njit(cache=True, inline="always", error_model="numpy")
def _hash(ix, iy, seed):
    h = (ix * 374761393 + iy * 668265263 + seed * 2147483647) & 0xFFFFFFFF
    h = ((h ^ (h >> 13)) * 1274126177) & 0xFFFFFFFF
    h = h ^ (h >> 16)
    return (h & 0xFFFFFF) / 16777216.0


@nb.njit(cache=True, error_model="numpy")
def _noise(x, y, seed):
    """Bilinear value noise in [0, 1) with unit lattice spacing (deterministic)."""
    ix = int(math.floor(x))
    iy = int(math.floor(y))
    fx = x - ix
    fy = y - iy
    fx = fx * fx * (3.0 - 2.0 * fx)
    fy = fy * fy * (3.0 - 2.0 * fy)
    a = _hash(ix, iy, seed)
    b = _hash(ix + 1, iy, seed)
    c = _hash(ix, iy + 1, seed)
    d = _hash(ix + 1, iy + 1, seed)
    return (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy


@nb.njit(cache=True, error_model="numpy")
def _bilinear3(A, gx, gy):
    ny, nx = A.shape[0], A.shape[1]
    gx = min(max(gx, 0.0), nx - 1.0)
    gy = min(max(gy, 0.0), ny - 1.0)
    ix = min(int(gx), nx - 2)
    iy = min(int(gy), ny - 2)
    fx = gx - ix
    fy = gy - iy
    w00 = (1 - fx) * (1 - fy)
    w10 = fx * (1 - fy)
    w01 = (1 - fx) * fy
    w11 = fx * fy
    r0 = A[iy, ix, 0] * w00 + A[iy, ix + 1, 0] * w10 + A[iy + 1, ix, 0] * w01 + A[iy + 1, ix + 1, 0] * w11
    r1 = A[iy, ix, 1] * w00 + A[iy, ix + 1, 1] * w10 + A[iy + 1, ix, 1] * w01 + A[iy + 1, ix + 1, 1] * w11
    r2 = A[iy, ix, 2] * w00 + A[iy, ix + 1, 2] * w10 + A[iy + 1, ix, 2] * w01 + A[iy + 1, ix + 1, 2] * w11
    return r0, r1, r2


@nb.njit(cache=True, error_model="numpy")
def _bilinear1(A, gx, gy):
    ny, nx = A.shape
    gx = min(max(gx, 0.0), nx - 1.0)
    gy = min(max(gy, 0.0), ny - 1.0)
    ix = min(int(gx), nx - 2)
    iy = min(int(gy), ny - 2)
    fx = gx - ix
    fy = gy - iy
    return ((A[iy, ix] * (1 - fx) + A[iy, ix + 1] * fx) * (1 - fy)
            + (A[iy + 1, ix] * (1 - fx) + A[iy + 1, ix + 1] * fx) * fy)


@nb.njit(cache=True, error_model="numpy")
def _height(H, gx, gy):
    ny, nx = H.shape
    ix = min(max(int(gx), 0), nx - 2)
    iy = min(max(int(gy), 0), ny - 2)
    fx = gx - ix
    fy = gy - iy
    return ((H[iy, ix] * (1 - fx) + H[iy, ix + 1] * fx) * (1 - fy)
            + (H[iy + 1, ix] * (1 - fx) + H[iy + 1, ix + 1] * fx) * fy)


@nb.njit(cache=True, error_model="numpy")
def _albedo(P, CMAP, gx, gy, z, nz):
    """Linear albedo of the ground at grid point (gx, gy), height z, normal's z ``nz``."""
    if P[HAS_CMAP] > 0.5:
        return _bilinear3(CMAP, gx * P[CMAP_SX], gy * P[CMAP_SY])
    hmin = P[HMIN]
    rng = max(P[HMAX] - hmin, 1.0)
    n1 = _noise(gx * 0.5, gy * 0.5, 1)
    n2 = _noise(gx * 0.0625, gy * 0.0625, 2)
    f = (z - hmin) / rng + 0.08 * (n2 - 0.5)
    # grass → dry grass and earth with height
    wd = _smooth(0.25, 0.65, f + 0.15 * (n1 - 0.5))
    r = 0.055 * (1 - wd) + 0.15 * wd
    g = 0.090 * (1 - wd) + 0.12 * wd
    b = 0.030 * (1 - wd) + 0.07 * wd
    # rock on steep slopes
    rc = P[ROCK_COS]
    wr = _smooth(rc + 0.07, rc - 0.07, nz + 0.06 * (n1 - 0.5))
    rv = 0.85 + 0.3 * n1
    r = r * (1 - wr) + 0.23 * rv * wr
    g = g * (1 - wr) + 0.19 * rv * wr
    b = b * (1 - wr) + 0.15 * rv * wr
    # snow above the snow line where it can lie
    sl = (P[SNOW_LINE] - hmin) / rng
    ws = _smooth(sl - 0.03, sl + 0.03, f + 0.05 * (n1 - 0.5)) * _smooth(0.55, 0.72, nz)
    r = r * (1 - ws) + 0.78 * ws
    g = g * (1 - ws) + 0.80 * ws
    b = b * (1 - ws) + 0.85 * ws
    # sand along the shore
    if P[HAS_WATER] > 0.5:
        wb = 1.0 - _smooth(P[WATER_LEVEL] + 0.3 * P[BEACH], P[WATER_LEVEL] + P[BEACH], z + P[BEACH] * 0.5 * (n1 - 0.5))
        wb *= _smooth(0.6, 0.8, nz)
        r = r * (1 - wb) + 0.38 * wb
        g = g * (1 - wb) + 0.33 * wb
        b = b * (1 - wb) + 0.23 * wb
    return r, g, b


@nb.njit(cache=True, parallel=True, error_model="numpy")
def albedo_grid(H, NRM, P, CMAP):
    """(ny, nx, 3) material albedo at every grid point (height, slope, shore; no colour map)."""
    ny, nx = H.shape
    out = np.empty((ny, nx, 3), np.float32)
    for j in nb.prange(ny):
        for i in range(nx):
            r, g, b = _albedo(P, CMAP, float(i), float(j), H[j, i], NRM[j, i, 2])
            out[j, i, 0] = r
            out[j, i, 1] = g
            out[j, i, 2] = b
    return out



@nb.njit(cache=True, parallel=True, error_model="numpy")
def sky_visibility(H, spacing):
    """(ny, nx) share of the cosine-weighted sky each grid point sees past the terrain around it.

    Horizon-based: in 8 directions the highest elevation angle a of the ground
    within 64 cells (geometric steps); a vertical slice of sky above a is cos² a
    of the unoccluded slice. Valleys and gullies come out darker under skylight.
    """
    ny, nx = H.shape
    out = np.empty((ny, nx), np.float32)
    for j in nb.prange(ny):
        for i in range(nx):
            h0 = H[j, i]
            acc = 0.0
            for k in range(8):
                ang = k * (math.pi / 4.0)
                cx = math.cos(ang)
                cy = math.sin(ang)
                best = 0.0  # tan of the horizon's elevation
                r = 1.0
                while r <= 64.0:
                    x = i + cx * r
                    y = j + cy * r
                    if x < 0.0 or y < 0.0 or x > nx - 1 or y > ny - 1:
                        break
                    s = (_height(H, x, y) - h0) / (r * spacing)
                    if s > best:
                        best = s
                    r *= 1.5
                acc += 1.0 / (1.0 + best * best)
            out[j, i] = acc / 8.0
    return out
