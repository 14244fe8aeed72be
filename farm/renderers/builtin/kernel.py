"""The per-pixel render kernel: primary rays, water, sun and shadows, sky, aerial perspective (materials: materials.py).

Everything is linear light; ``render_pixels`` fills float32 passes that the
caller writes to EXR as they are or to PNG/TIFF through the sRGB transfer.
Pixels are independent (numba ``prange`` over rows), so the result does not
depend on the number of threads.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from .accel import spread_row, trace
from .accel import _detail_base, cloud_crossing, cloud_shadow, detail_normal, detail_reach, detail_shadow_z, trace_primary
from .materials import _albedo, _bilinear1, _bilinear3, _height, _noise, _smooth, albedo_grid  # noqa: F401
from .params import (  # noqa: F401
    SUN_X, SUN_Y, SUN_Z, SUN_R, SUN_G, SUN_B, SHADOWS, WATER_LEVEL, HAS_WATER, HAZE_DENSITY,
    HAZE_HEIGHT, HAZE_REF, SNOW_LINE, ROCK_COS, BEACH, EXPOSURE, AMB_R, AMB_G, AMB_B, HMIN, HMAX,
    SUN_COS, SUN_DISC, HAS_CMAP, CMAP_SX, CMAP_SY, HAS_WMASK, WM_SX, WM_SY, SURROUND, NPARAMS,
)
from .drape import bands_at, contour_at, ramp_at, segments_at
from .drape import _footprint as _footprint_of
from .layout import (
    CONT_BANDS, CONT_STEP, CURV, CURV_X, CURV_Y, FLAT, HAS_PAINT, PIX_ANGLE, RAMP_N, SEG_N, NSCALARS,
)
from .sky import sky_lookup
from .sunmap import trace_shadow


@nb.njit(cache=True, error_model="numpy")
def _sky(P, SKYT, dx, dy, dz, with_sun):
    """Sky radiance toward d (from the model's table), the sun disc when ``with_sun``; below the horizon it darkens."""
    r, g, b = sky_lookup(SKYT, dx, dy, dz)
    if dz < 0.0:
        k = 0.55 + 0.45 * math.exp(12.0 * dz)
        r *= k
        g *= k
        b *= k
    if with_sun:
        c = dx * P[SUN_X] + dy * P[SUN_Y] + dz * P[SUN_Z]
        if c > P[SUN_COS] and P[SUN_Z] > -0.01:
            # limb-darkened disc, edge softened over a tenth of its radius
            cs = P[SUN_COS]
            e = min((c - cs) / (max(1.0 - cs, 1e-12) * 0.2), 1.0)
            s = P[SUN_DISC] * e
            r += s * P[SUN_R]
            g += s * P[SUN_G]
            b += s * P[SUN_B]
    return r, g, b


@nb.njit(cache=True, error_model="numpy")
def _aerial(P, SKY, SKYT, r, g, b, oz, dx, dy, dz, t):
    """Attenuate a surface colour seen at distance t and add the haze's in-scattered light."""
    dens = P[HAZE_DENSITY]
    if dens <= 0.0:
        return r, g, b
    hs = P[HAZE_HEIGHT]
    base = dens * math.exp(-(oz - P[HAZE_REF]) / hs)
    k = dz * t / hs
    if abs(k) < 1e-6:
        tau = base * t
    else:
        tau = base * t * (1.0 - math.exp(-k)) / k
    hr, hg, hb = sky_lookup(SKYT, dx, dy, max(dz, 0.03))
    tr = math.exp(-tau * 0.75)
    tg = math.exp(-tau * 0.88)
    tb = math.exp(-tau)
    return r * tr + hr * (1 - tr), g * tg + hg * (1 - tg), b * tb + hb * (1 - tb)


@nb.njit(cache=True, inline="always", error_model="numpy")
def _true_height(P, px, py, pz):
    """The height of a ground point before the Earth's curvature lowered it."""
    c = P[CURV]
    if c <= 0.0:
        return pz
    return pz + c * ((px - P[CURV_X]) ** 2 + (py - P[CURV_Y]) ** 2)


@nb.njit(cache=True, error_model="numpy")
def _painted(CMAP, P, px, py, pz, gx, gy, fp, dx, dy, dz, nx_, ny_, nz_, ar, ag, ab):
    """The ground colour with what is painted on it: contour bands, the paint layer (polygon fills, filled
    voids), contour lines, then line segments (overlays, mesh wireframe)."""
    if P[CONT_STEP] > 0.0:
        z = _true_height(P, px, py, pz)
        Fz = _footprint_of(P, fp, 0.0, 0.0, 1.0, dx, dy, dz, nx_, ny_, nz_)
        if P[CONT_BANDS] > 0.5:
            ar, ag, ab = bands_at(P, z, Fz, ar, ag, ab)
    if P[HAS_PAINT] > 0.5:
        qr, qg, qb, qa = _bilinear4(CMAP, gx * P[CMAP_SX], gy * P[CMAP_SY], 3)
        ar = ar * (1.0 - qa) + qr
        ag = ag * (1.0 - qa) + qg
        ab = ab * (1.0 - qa) + qb
    if P[CONT_STEP] > 0.0:
        cr, cg, cb, k = contour_at(P, z, Fz)
        if k > 0.0:
            ar = ar * (1.0 - k) + cr * k
            ag = ag * (1.0 - k) + cg * k
            ab = ab * (1.0 - k) + cb * k
    if P[SEG_N] > 0.5:
        sr, sg, sb, k = segments_at(P, px, py, fp, dx, dy, dz, nx_, ny_, nz_)
        if k > 0.0:
            ar = ar * (1.0 - k) + sr * k
            ag = ag * (1.0 - k) + sg * k
            ab = ab * (1.0 - k) + sb * k
    return ar, ag, ab


@nb.njit(cache=True, error_model="numpy")
def _bilinear4(A, gx, gy, c0):
    """Channels c0 … c0+3 of A, bilinear at grid position (gx, gy)."""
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
    out0 = A[iy, ix, c0] * w00 + A[iy, ix + 1, c0] * w10 + A[iy + 1, ix, c0] * w01 + A[iy + 1, ix + 1, c0] * w11
    out1 = (A[iy, ix, c0 + 1] * w00 + A[iy, ix + 1, c0 + 1] * w10 + A[iy + 1, ix, c0 + 1] * w01
            + A[iy + 1, ix + 1, c0 + 1] * w11)
    out2 = (A[iy, ix, c0 + 2] * w00 + A[iy, ix + 1, c0 + 2] * w10 + A[iy + 1, ix, c0 + 2] * w01
            + A[iy + 1, ix + 1, c0 + 2] * w11)
    out3 = (A[iy, ix, c0 + 3] * w00 + A[iy, ix + 1, c0 + 3] * w10 + A[iy + 1, ix, c0 + 3] * w01
            + A[iy + 1, ix + 1, c0 + 3] * w11)
    return out0, out1, out2, out3


@nb.njit(cache=True, error_model="numpy")
def _ground(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT, px, py, pz, gx, gy,
            fp, dx, dy, dz):
    """Radiance leaving the ground at (px, py, pz) toward the viewer (along d, one pixel ``fp`` metres wide
    there); also its normal.

    The terrain is a solid: a hit below the surface's edge is on a side wall.
    """
    if pz < _height(H, gx, gy) - 1e-3 * sp - detail_reach(P):
        ny, nx = H.shape
        nx_ = -1.0 if gx < 1e-4 else (1.0 if gx > nx - 1 - 1e-4 else 0.0)
        ny_ = 0.0 if nx_ != 0.0 else (-1.0 if gy < 1e-4 else 1.0)
        nz_ = 0.0
        n1 = _noise(gx + gy, pz / sp, 5)
        ar = 0.16 * (0.8 + 0.4 * n1)
        ag = 0.13 * (0.8 + 0.4 * n1)
        ab = 0.10 * (0.8 + 0.4 * n1)
    else:
        nx_, ny_, nz_ = _bilinear3(NRM, gx, gy)
        ln = math.sqrt(nx_ * nx_ + ny_ * ny_ + nz_ * nz_)
        nx_ /= ln
        ny_ /= ln
        nz_ /= ln
        # sub-cell detail (detail.py): the displaced surface's normal; dsh in [-1, 1] darkens crevices
        dsh = 0.0
        if _detail_base(P) >= 0:  # calls only with a detail/cloud block: each call costs the plain path
            nx_, ny_, nz_, dsh = detail_normal(H, NRM, P, x0, y0, sp, px, py, fp, nx_, ny_, nz_)
        if P[HAS_CMAP] > 0.5:
            ar, ag, ab = _albedo(P, CMAP, gx, gy, pz, nz_)
        elif P[RAMP_N] > 1.5 and P[CONT_BANDS] < 0.5:
            ar, ag, ab = ramp_at(P, _true_height(P, px, py, pz))
        else:
            # materials come from the per-grid-point table; fine noise adds texture inside a cell
            ar, ag, ab = _bilinear3(ALB, gx, gy)
            if P[FLAT] < 0.5:
                v = 0.82 + 0.36 * _noise(gx * 2.0, gy * 2.0, 3)
                ar *= v
                ag *= v
                ab *= v
        if P[CONT_STEP] > 0.0 or P[HAS_PAINT] > 0.5 or P[SEG_N] > 0.5:
            ar, ag, ab = _painted(CMAP, P, px, py, pz, gx, gy, fp, dx, dy, dz, nx_, ny_, nz_, ar, ag, ab)
        if dsh != 0.0 and P[FLAT] < 0.5:
            v = 1.0 + 0.2 * dsh
            ar *= v
            ag *= v
            ab *= v
    sx = P[SUN_X]
    sy = P[SUN_Y]
    sz = P[SUN_Z]
    cos_i = nx_ * sx + ny_ * sy + nz_ * sz
    lit = 0.0
    if cos_i > 0.0 and sz > -0.02:
        lit = cos_i
        if P[SHADOWS] > 0.5:
            off = 0.02 * sp
            if trace_shadow(H, mip, offs, wid, top, SB, x0, y0, 1.0 / sp,
                            px + nx_ * off, py + ny_ * off, detail_shadow_z(H, P, gx, gy, pz) + nz_ * off,
                            sx, sy, sz)[0]:
                lit = 0.0
    if lit > 0.0 and _detail_base(P) >= 0:  # the cloud deck's shadow (clouds.py; exactly 1 without clouds)
        lit *= cloud_shadow(P, px, py, pz)
    if nz_ == 0.0:  # a side wall sees half the sky
        sky_w = 0.5
    else:  # the sky the ground around lets through (this includes the slope's own tilt)
        sky_w = _bilinear1(VIS, gx, gy)
    bounce = (1.0 - sky_w) * 0.25
    r = ar * (P[SUN_R] * lit + P[AMB_R] * sky_w + bounce * (P[SUN_R] * max(sz, 0.0) * 0.15 + P[AMB_R]) * 0.2)
    g = ag * (P[SUN_G] * lit + P[AMB_G] * sky_w + bounce * (P[SUN_G] * max(sz, 0.0) * 0.15 + P[AMB_G]) * 0.2)
    b = ab * (P[SUN_B] * lit + P[AMB_B] * sky_w + bounce * (P[SUN_B] * max(sz, 0.0) * 0.15 + P[AMB_B]) * 0.2)
    return r, g, b, nx_, ny_, nz_


@nb.njit(cache=True, error_model="numpy")
def _plain(H, ALB, SB, mip, offs, wid, top, x0, y0, sp, P, px, py, pz, gx, gy):
    """Level ground outside the terrain (grassland with the same noise), lit and shadowed by the sun."""
    wd = _smooth(0.3, 0.7, _noise(gx * 0.0625, gy * 0.0625, 2))
    ar = 0.055 * (1 - wd) + 0.12 * wd
    ag = 0.090 * (1 - wd) + 0.11 * wd
    ab = 0.030 * (1 - wd) + 0.06 * wd
    v = 0.82 + 0.36 * _noise(gx * 0.5, gy * 0.5, 3)
    sz = P[SUN_Z]
    lit = max(sz, 0.0)
    if lit > 0.0 and P[SHADOWS] > 0.5:
        if trace_shadow(H, mip, offs, wid, top, SB, x0, y0, 1.0 / sp, px, py, pz + 0.02 * sp, P[SUN_X], P[SUN_Y], sz)[0]:
            lit = 0.0
    if lit > 0.0 and _detail_base(P) >= 0:
        lit *= cloud_shadow(P, px, py, pz)
    return (ar * v * (P[SUN_R] * lit + P[AMB_R]), ag * v * (P[SUN_G] * lit + P[AMB_G]),
            ab * v * (P[SUN_B] * lit + P[AMB_B]))


@nb.njit(cache=True, error_model="numpy")
def _water(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT, wx, wy, wz, dx, dy, dz, br, bg, bb,
           tw):
    """A level water surface at (wx, wy, wz) seen along d, ``tw`` from the eye: Schlick Fresnel (n = 1.33)
    between the reflection (a traced ray: terrain or sky) and the water body's colour (br, bg, bb)."""
    c = min(max(-dz, 0.0), 1.0)
    F = 0.02 + 0.98 * (1.0 - c) ** 5
    rdz = abs(dz)
    tr_, rgx, rgy, _ = trace(H, mip, offs, wid, top, x0, y0, 1.0 / sp, wx, wy, wz + 1e-3 + 0.01 * sp, dx, dy, rdz, 1e30, False)
    if tr_ < np.inf:
        rr, rg, rb, _a, _b, _c = _ground(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT,
                                         wx + tr_ * dx, wy + tr_ * dy, wz + tr_ * rdz, rgx, rgy,
                                         (tw + tr_) * P[PIX_ANGLE], dx, dy, rdz)
        rr, rg, rb = _aerial(P, SKY, SKYT, rr, rg, rb, wz, dx, dy, rdz, tr_)
    else:
        rr, rg, rb = _sky(P, SKYT, dx, dy, rdz, True)
    return F * rr + (1 - F) * br, F * rg + (1 - F) * bg, F * rb + (1 - F) * bb


@nb.njit(cache=True, error_model="numpy")
def _shade(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT, ox, oy, oz, dx, dy, dz):
    """(r, g, b, alpha, distance, nx, ny, nz) for one ray: the ground, water or sky (``_shade_surface``) seen
    through the cloud deck where the ray crosses it first (clouds.py; nothing changes without clouds)."""
    r, g, b, al, t, nx_, ny_, nz_ = _shade_surface(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P,
                                                   SKY, SKYT, ox, oy, oz, dx, dy, dz)
    if _detail_base(P) < 0:
        return r, g, b, al, t, nx_, ny_, nz_
    s, cr, cg, cb, T = cloud_crossing(P, ox, oy, oz, dx, dy, dz, t)
    if s > 0.0:
        cr, cg, cb = _aerial(P, SKY, SKYT, cr, cg, cb, oz, dx, dy, dz, s)
        r = r * T + cr * (1.0 - T)
        g = g * T + cg * (1.0 - T)
        b = b * T + cb * (1.0 - T)
    return r, g, b, al, t, nx_, ny_, nz_


@nb.njit(cache=True, inline="always", error_model="numpy")
def _shade_surface(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT, ox, oy, oz, dx, dy, dz):
    """(r, g, b, alpha, distance, nx, ny, nz) for one ray, without the clouds."""
    inv = 1.0 / sp
    if detail_reach(P) > 0.0:
        t, gx, gy, _ = trace_primary(H, NRM, mip, offs, wid, top, x0, y0, sp, P, ox, oy, oz, dx, dy, dz, 1e30)
    else:  # the plain caster inlined here, as before detail existed: through trace_primary it cost 20% a ray
        t, gx, gy, _ = trace(H, mip, offs, wid, top, x0, y0, inv, ox, oy, oz, dx, dy, dz, 1e30, False)
    wl = P[WATER_LEVEL]
    if P[HAS_WATER] > 0.5 and dz < 0.0 and oz > wl:
        tw = (wl - oz) / dz
        if tw < t:
            wx = ox + tw * dx
            wy = oy + tw * dy
            wgx = (wx - x0) * inv
            wgy = (wy - y0) * inv
            if 0.0 <= wgx <= H.shape[1] - 1 and 0.0 <= wgy <= H.shape[0] - 1:
                # the water body: the bed seen through absorbing water, tending to deep water's colour
                depth_t = (t - tw) if t < np.inf else 1e9
                att = math.exp(-depth_t / 6.0)
                br = 0.004
                bg = 0.012
                bb = 0.016
                if att > 1e-4:
                    gr, gg, gb, _a, _b, _c = _ground(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT,
                                                     ox + t * dx, oy + t * dy, oz + t * dz, gx, gy,
                                                     t * P[PIX_ANGLE], dx, dy, dz)
                    br = gr * att + br * (1 - att)
                    bg = gg * att * 1.05 + bg * (1 - att)
                    bb = gb * att * 1.1 + bb * (1 - att)
                r, g, b = _water(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT,
                                 wx, wy, wl, dx, dy, dz, br, bg, bb, tw)
                r, g, b = _aerial(P, SKY, SKYT, r, g, b, oz, dx, dy, dz, tw)
                return r, g, b, 1.0, tw, 0.0, 0.0, 1.0
    if t == np.inf:
        if P[SURROUND] > 0.5 and dz < 0.0:
            # beyond the terrain: level ground at its lowest point (or the sea at the water level)
            zp = wl if P[HAS_WATER] > 0.5 else P[HMIN]
            if oz > zp:
                tp = (zp - oz) / dz
                px = ox + tp * dx
                py = oy + tp * dy
                gx = (px - x0) * inv
                gy = (py - y0) * inv
                if P[HAS_WATER] > 0.5:
                    r, g, b = _water(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT,
                                     px, py, zp, dx, dy, dz, 0.004, 0.012, 0.016, tp)
                else:
                    r, g, b = _plain(H, ALB, SB, mip, offs, wid, top, x0, y0, sp, P, px, py, zp, gx, gy)
                r, g, b = _aerial(P, SKY, SKYT, r, g, b, oz, dx, dy, dz, tp)
                return r, g, b, 1.0, tp, 0.0, 0.0, 1.0
        r, g, b = _sky(P, SKYT, dx, dy, dz, True)
        return r, g, b, 0.0, np.inf, 0.0, 0.0, 0.0
    px = ox + t * dx
    py = oy + t * dy
    pz = oz + t * dz
    r, g, b, nx_, ny_, nz_ = _ground(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT, px, py, pz, gx, gy,
                                     t * P[PIX_ANGLE], dx, dy, dz)
    if P[HAS_WMASK] > 0.5 and nz_ > 0.0:
        # a river or lake from the water mask: water lying on the ground where the mask says so
        m = _bilinear1(WM, gx * P[WM_SX], gy * P[WM_SY])
        wgt = _smooth(0.3, 0.7, m)
        if wgt > 0.0:
            wr, wg, wb = _water(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT, px, py, pz, dx, dy, dz,
                                0.3 * r + 0.7 * 0.006, 0.3 * g + 0.7 * 0.016, 0.3 * b + 0.7 * 0.02, t)
            r = r * (1 - wgt) + wr * wgt
            g = g * (1 - wgt) + wg * wgt
            b = b * (1 - wgt) + wb * wgt
    r, g, b = _aerial(P, SKY, SKYT, r, g, b, oz, dx, dy, dz, t)
    return r, g, b, 1.0, t, nx_, ny_, nz_


@nb.njit(cache=True, inline="always", error_model="numpy")
def _sample(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT,
            pos, R, tan_half, shift_x, shift_y, w, h, i, j, ox_, oy_):
    """Shade the ray through (column j + 0.5 + ox_, row i + 0.5 + oy_), exactly as Camera.ray_directions."""
    a = 2.0 * (j + 0.5 + ox_) / w - 1.0
    bb = 1.0 - 2.0 * (i + 0.5 + oy_) / h
    lx = tan_half * (a + shift_x)
    ly = tan_half * (bb * h / w + shift_y)
    dx = R[0, 0] * lx + R[0, 1] * ly + R[0, 2]
    dy = R[1, 0] * lx + R[1, 1] * ly + R[1, 2]
    dz = R[2, 0] * lx + R[2, 1] * ly + R[2, 2]
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    return _shade(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT,
                  pos[0], pos[1], pos[2], dx / n, dy / n, dz / n)


@nb.njit(cache=True, inline="always", error_model="numpy")
def _tone(rgb, i, j):
    # a cheap perceptual scale (≈ display encoding) for judging contrast
    return math.sqrt(max(rgb[i, j, 0] + rgb[i, j, 1] + rgb[i, j, 2], 0.0) / 3.0)


@nb.njit(cache=True, parallel=True, error_model="numpy")
def render_pixels(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT,
                  pos, R, tan_half, shift_x, shift_y, offsets, contrast, rgb, alpha, depth, normal):
    """Fill the passes for an (h, w) image; ``offsets`` (S, 2) sub-pixel sample positions, the first (0, 0).

    Every pixel traces its centre first; depth and normal are the centre
    ray's, so a depth value belongs to the pixel centre exactly. With S > 1
    the other samples are traced where the pixel differs from a 4-neighbour
    (coverage, or tone by more than ``contrast``; ``contrast`` < 0: every
    pixel), and colour and alpha average all of the pixel's samples (a box filter).
    The choice depends only on the centre samples, so it is deterministic.
    """
    h = rgb.shape[0]
    w = rgb.shape[1]
    ns = offsets.shape[0]
    exposure = P[EXPOSURE]
    for k in nb.prange(h):
        i = spread_row(k, h)
        for j in range(w):
            r, g, b, al, t, nx_, ny_, nz_ = _sample(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT,
                                                    pos, R, tan_half, shift_x, shift_y, w, h, i, j,
                                                    offsets[0, 0], offsets[0, 1])
            rgb[i, j, 0] = r * exposure
            rgb[i, j, 1] = g * exposure
            rgb[i, j, 2] = b * exposure
            alpha[i, j] = al
            depth[i, j] = t
            normal[i, j, 0] = nx_
            normal[i, j, 1] = ny_
            normal[i, j, 2] = nz_
    if ns == 1:
        return
    need = np.empty((h, w), np.bool_)
    for k in nb.prange(h):
        i = spread_row(k, h)
        for j in range(w):
            if contrast < 0.0:
                need[i, j] = True
                continue
            c = _tone(rgb, i, j)
            differs = False
            for di, dj in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                ii = i + di
                jj = j + dj
                if 0 <= ii < h and 0 <= jj < w:
                    if alpha[ii, jj] != alpha[i, j] or abs(_tone(rgb, ii, jj) - c) > contrast:
                        differs = True
            need[i, j] = differs
    for k in nb.prange(h):
        i = spread_row(k, h)
        for j in range(w):
            if not need[i, j]:
                continue
            sr = rgb[i, j, 0] / exposure if exposure > 0.0 else 0.0
            sg = rgb[i, j, 1] / exposure if exposure > 0.0 else 0.0
            sb = rgb[i, j, 2] / exposure if exposure > 0.0 else 0.0
            sa = alpha[i, j]
            for q in range(1, ns):
                r, g, b, al, t, nx_, ny_, nz_ = _sample(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY,
                                                        SKYT, pos, R, tan_half, shift_x, shift_y, w, h, i, j,
                                                        offsets[q, 0], offsets[q, 1])
                sr += r
                sg += g
                sb += b
                sa += al
            rgb[i, j, 0] = sr / ns * exposure
            rgb[i, j, 1] = sg / ns * exposure
            rgb[i, j, 2] = sb / ns * exposure
            alpha[i, j] = sa / ns
