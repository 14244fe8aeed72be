"""Per-pixel rays: the built-in renderer's loop for images whose pixels have their own origins (ODS).

``render_pixels`` (kernel.py) traces a pinhole camera: one origin, directions
through a window. Here every sample's ray comes from
:class:`projections.rays.RayImage` — the same formulas, computed per sample
from ``RayImage.packed()`` (``local_ray``; the tests compare it with the numpy
generator) — and is shaded by kernel.py's ``_shade``. Sampling is
``render_pixels``': the centre first, then, where a pixel differs from a
4-neighbour, the other sub-pixel samples, all averaged with a box filter.
Pixels are independent (``prange`` over rows), so the image does not depend on
the thread count. A fisheye's corners see nothing: colour and coverage 0,
depth inf, and the ``alpha`` pass is the share of each pixel's samples inside
the circle (colour is then premultiplied by it, as the fisheye assembly's is).
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from projections.rays import (
    G_COS_TILT, G_EYE, G_FALL0, G_HALF_AP, G_HALF_IPD, G_HEIGHT, G_INV_F, G_LENS, G_POLES, G_SHIFT_X, G_SHIFT_Y,
    G_SIN_TILT, G_TAN_HALF, G_WIDTH,
)

from .accel import spread_row
from .kernel import _shade, _tone
from .params import EXPOSURE

__all__ = ["local_ray", "ray_field", "render_rays", "render_ray_camera"]


@nb.njit(cache=True, inline="always", error_model="numpy")
def local_ray(G, row, col):
    """(inside, ox, oy, oz, dx, dy, dz) in rig-local coordinates at continuous image coordinates
    (row, col): ``RayImage.rays`` for one point."""
    w = G[G_WIDTH]
    h = G[G_HEIGHT]
    sign = G[G_EYE]
    if sign == 2.0:  # top-bottom: left eye on top
        h = h * 0.5
        if row >= h:
            sign = 1.0
            row -= h
        else:
            sign = -1.0
    elif sign == 3.0:  # side-by-side: left eye on the left
        w = w * 0.5
        if col >= w:
            sign = 1.0
            col -= w
        else:
            sign = -1.0
    lens = G[G_LENS]
    if lens == 0.0:
        t = G[G_TAN_HALF]
        dx = t * (2.0 * col / w - 1.0 + G[G_SHIFT_X])
        dy = t * ((1.0 - 2.0 * row / h) * h / w + G[G_SHIFT_Y])
        dz = 1.0
    elif lens == 1.0:
        x = 2.0 * col / w - 1.0
        y = 1.0 - 2.0 * row / h
        r = math.sqrt(x * x + y * y)
        if r > 1.0:
            return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        th = r * G[G_HALF_AP]
        s = math.sin(th)
        if r > 0.0:
            cp = x / r
            sp = y / r
        else:
            cp = 1.0
            sp = 0.0
        lx = s * cp
        ly = math.cos(th)
        lz = -s * sp
        ct = G[G_COS_TILT]
        st = G[G_SIN_TILT]
        dx = lx
        dy = ly * ct - lz * st
        dz = ly * st + lz * ct
    else:
        lam = 2.0 * math.pi * (col / w - 0.5)
        phi = math.pi * (0.5 - row / h)
        c = math.cos(phi)
        dx = c * math.sin(lam)
        dy = math.sin(phi)
        dz = c * math.cos(lam)
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    dx /= n
    dy /= n
    dz /= n
    ox = 0.0
    oz = 0.0
    half = G[G_HALF_IPD]
    if sign != 0.0 and half > 0.0:
        lam = math.atan2(dx, dz)
        s = 1.0
        p0 = G[G_FALL0]
        if p0 < 2.0:  # a falloff (10 rad: none)
            phi = math.asin(min(max(dy, -1.0), 1.0))
            e = abs(phi) if G[G_POLES] == 2.0 else phi
            u = min(max((e - p0) / (0.5 * math.pi - p0), 0.0), 1.0)
            s = 1.0 - u * u * (3.0 - 2.0 * u)
        k = sign * s * half
        ox = k * math.cos(lam)
        oz = -k * math.sin(lam)
        inv_f = G[G_INV_F]
        if inv_f > 0.0:  # turned toward the point at the zero-parallax distance on the head-centre ray
            dx -= ox * inv_f
            dz -= oz * inv_f
            n = math.sqrt(dx * dx + dy * dy + dz * dz)
            dx /= n
            dy /= n
            dz /= n
    return True, ox, 0.0, oz, dx, dy, dz


@nb.njit(cache=True, inline="always", error_model="numpy")
def _world(G, pos, R, row, col):
    inside, ox, oy, oz, dx, dy, dz = local_ray(G, row, col)
    wx = pos[0] + R[0, 0] * ox + R[0, 1] * oy + R[0, 2] * oz
    wy = pos[1] + R[1, 0] * ox + R[1, 1] * oy + R[1, 2] * oz
    wz = pos[2] + R[2, 0] * ox + R[2, 1] * oy + R[2, 2] * oz
    vx = R[0, 0] * dx + R[0, 1] * dy + R[0, 2] * dz
    vy = R[1, 0] * dx + R[1, 1] * dy + R[1, 2] * dz
    vz = R[2, 0] * dx + R[2, 1] * dy + R[2, 2] * dz
    return inside, wx, wy, wz, vx, vy, vz


@nb.njit(cache=True, error_model="numpy")
def ray_field(G, pos, R, rows, cols, inside, origins, directions):
    """World rays at the points (rows[k], cols[k]) into ``inside`` (n,), ``origins`` and ``directions`` (n, 3)."""
    for k in range(rows.shape[0]):
        ins, wx, wy, wz, vx, vy, vz = _world(G, pos, R, rows[k], cols[k])
        inside[k] = ins
        origins[k, 0] = wx
        origins[k, 1] = wy
        origins[k, 2] = wz
        directions[k, 0] = vx
        directions[k, 1] = vy
        directions[k, 2] = vz


@nb.njit(cache=True, inline="always", error_model="numpy")
def _sample(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT, G, pos, R, row, col):
    inside, ox, oy, oz, dx, dy, dz = _world(G, pos, R, row, col)
    if not inside:
        return False, 0.0, 0.0, 0.0, 0.0, np.inf, 0.0, 0.0, 0.0
    r, g, b, al, t, nx_, ny_, nz_ = _shade(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT,
                                           ox, oy, oz, dx, dy, dz)
    return True, r, g, b, al, t, nx_, ny_, nz_


@nb.njit(cache=True, parallel=True, error_model="numpy")
def render_rays(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp, P, SKY, SKYT,
                G, POS, ROT, offsets, contrast, rgb, coverage, inside, depth, normal):
    """Fill the passes of an (h, w) ray image (see the module docstring); ``offsets`` as ``render_pixels``'.

    ``POS`` (M, 3) and ``ROT`` (M, 3, 3) are the rig's poses: sample q is traced from pose q mod M
    (M = 1 for a still camera; for motion blur one pose per sample time, the centre sample's first).
    """
    h = rgb.shape[0]
    w = rgb.shape[1]
    ns = offsets.shape[0]
    npose = POS.shape[0]
    pos = POS[0]
    R = ROT[0]
    exposure = P[EXPOSURE]
    for k in nb.prange(h):
        i = spread_row(k, h)
        for j in range(w):
            ins, r, g, b, al, t, nx_, ny_, nz_ = _sample(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0, sp,
                                                         P, SKY, SKYT, G, pos, R,
                                                         i + 0.5 + offsets[0, 1], j + 0.5 + offsets[0, 0])
            rgb[i, j, 0] = r * exposure
            rgb[i, j, 1] = g * exposure
            rgb[i, j, 2] = b * exposure
            coverage[i, j] = al
            inside[i, j] = 1.0 if ins else 0.0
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
                    if (coverage[ii, jj] != coverage[i, j] or inside[ii, jj] != inside[i, j]
                            or abs(_tone(rgb, ii, jj) - c) > contrast):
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
            sa = coverage[i, j]
            si = inside[i, j]
            for q in range(1, ns):
                m = q % npose
                ins, r, g, b, al, t, nx_, ny_, nz_ = _sample(H, NRM, CMAP, ALB, WM, VIS, SB, mip, offs, wid, top, x0, y0,
                                                             sp, P, SKY, SKYT, G, POS[m], ROT[m],
                                                             i + 0.5 + offsets[q, 1], j + 0.5 + offsets[q, 0])
                sr += r
                sg += g
                sb += b
                sa += al
                si += 1.0 if ins else 0.0
            rgb[i, j, 0] = sr / ns * exposure
            rgb[i, j, 1] = sg / ns * exposure
            rgb[i, j, 2] = sb / ns * exposure
            coverage[i, j] = sa / ns
            inside[i, j] = si / ns


def world_ray_field(camera, rows, cols) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """This loop's world rays of a :class:`projections.rays.RayCamera` at continuous image points
    (for comparing with ``RayCamera.world_rays``)."""
    rows, cols = np.broadcast_arrays(np.asarray(rows, np.float64), np.asarray(cols, np.float64))
    shape = rows.shape
    n = rows.size
    inside = np.empty(n, np.bool_)
    o = np.empty((n, 3))
    d = np.empty((n, 3))
    ray_field(camera.rays.packed(), np.asarray(camera.position, np.float64), np.ascontiguousarray(camera.rotation()),
              np.ascontiguousarray(rows.ravel()), np.ascontiguousarray(cols.ravel()), inside, o, d)
    return inside.reshape(shape), o.reshape(shape + (3,)), d.reshape(shape + (3,))


def _pixel_angle(rays) -> float:
    """Radians per pixel at the image's centre (sizes drawn lines' footprints, as the pinhole loop's)."""
    w = rays.eye_shape[1]
    if rays.lens == "pinhole":
        return 2.0 * math.tan(math.radians(rays.fov) / 2.0) / w
    return (math.radians(rays.aperture) if rays.lens == "fisheye" else 2.0 * math.pi) / w


def render_ray_camera(prep, camera, settings, sun=None, offsets=None, clouds=None) -> dict[str, np.ndarray]:
    """``render_heightfield`` for a :class:`projections.rays.RayCamera`: its passes, plus ``inside``
    (the share of each pixel inside the image: a fisheye's circle; 1 elsewhere).

    A camera with ``motion`` (poses over the shutter, :func:`projections.rays.motion_camera`) traces
    sample q from pose q mod len(motion) — pose 0 is the camera's own, so depth and normals are the
    frame's — and every pixel takes every sample (motion blur). ``clouds``: the deck's position this frame,
    as ``render_heightfield``'s."""
    from . import renderer as RD
    from .renderer import sample_offsets

    P, sky, cmap, wmask = RD._params(settings, prep.hf, sun, pixel_angle=_pixel_angle(camera.rays), clouds=clouds)
    acc = prep.accel
    offs = sample_offsets(settings.samples) if offsets is None else np.ascontiguousarray(offsets, np.float64).reshape(-1, 2)
    w, h = camera.width, camera.height
    rgb = np.empty((h, w, 3), np.float32)
    coverage = np.empty((h, w), np.float32)
    inside = np.empty((h, w), np.float32)
    depth = np.empty((h, w), np.float32)
    normal = np.empty((h, w, 3), np.float32)
    poses = [camera] + [camera.replace(position=p, heading=hd, pitch=pt, bank=bk, motion=())
                        for p, hd, pt, bk in camera.motion[1:]]
    POS = np.array([c.position for c in poses], np.float64).reshape(-1, 3)
    ROT = np.ascontiguousarray(np.stack([c.rotation() for c in poses]), np.float64)
    # a moving camera: every pixel takes every sample time (the centre sample alone cannot tell where it blurs)
    contrast = settings.contrast if settings.adaptive and len(poses) == 1 else -1.0
    with RD._KERNEL_LOCK:
        sb = RD._sun_bounds(prep, settings, P, w * h)
        render_rays(
            acc.heights, prep.normals, cmap, RD._albedo_table(prep, P, cmap), wmask, prep.sky_vis, sb, acc.mip,
            acc.offsets, acc.widths, acc.top, float(prep.hf.origin[0]), float(prep.hf.origin[1]),
            float(prep.hf.spacing), P, sky, RD._sky_table(sky),
            camera.rays.packed(), POS, ROT, offs, contrast, rgb, coverage, inside, depth, normal,
        )
    return {"rgb": rgb, "alpha": coverage, "depth": depth, "normal": normal, "inside": inside}
