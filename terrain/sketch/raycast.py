"""Rays from a sketch camera against a heightfield: where strokes land, and the terrain's silhouette.

The real renderer lives in ``farm.renderers`` and terrain must not import farm,
so the sketch marches its own rays: half-cell steps inside the grid's box,
then bisection on the crossing. Heights between grid points are bilinear.

Image coordinates are as in :mod:`terrain.sketch.strokes` (x right, y down
from the top-left corner, pixel centres at +0.5).

Example
-------
>>> import numpy as np
>>> from projections.camera import Camera
>>> from terrain import Heightfield
>>> hf = Heightfield(np.zeros((65, 65), np.float32), spacing=10.0)
>>> cam = Camera(position=(320.0, 100.0, 50.0), heading=0.0, pitch=-20.0, width=64, height=48)
>>> hits, ok = ground_points(hf, cam, np.array([[32.0, 40.0]]))
>>> bool(ok[0]), abs(round(float(hits[0, 2]), 3))
(True, 0.0)
"""
from __future__ import annotations

import math

import numba
import numpy as np

from ..heightfield import Heightfield

__all__ = ["pixel_rays", "raycast", "ground_points", "silhouette"]


def pixel_rays(camera, xy: np.ndarray) -> np.ndarray:
    """(n, 3) unit world directions through image points ``xy`` (n, 2) (docs/conventions.md camera)."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    t = math.tan(math.radians(camera.fov) / 2.0)
    a = 2.0 * xy[:, 0] / camera.width - 1.0
    b = 1.0 - 2.0 * xy[:, 1] / camera.height
    local = np.stack([t * (a + camera.shift[0]), t * (b * camera.height / camera.width + camera.shift[1]),
                      np.ones(len(xy))], axis=1)
    d = local @ camera.rotation().T
    d /= np.sqrt(np.einsum("ij,ij->i", d, d))[:, None]
    return d


@numba.njit(cache=True, inline="always")
def _height(h, x, y):
    ny, nx = h.shape
    i = min(max(int(math.floor(x)), 0), nx - 2)
    j = min(max(int(math.floor(y)), 0), ny - 2)
    u = x - i
    v = y - j
    return ((1 - v) * ((1 - u) * h[j, i] + u * h[j, i + 1]) + v * ((1 - u) * h[j + 1, i] + u * h[j + 1, i + 1]))


@numba.njit(cache=True, parallel=True)
def _march(h, zmin, zmax, ox, oy, oz, dirs, out):
    """Rays in grid units horizontally (metres vertically); out[k] = distance along the ray, or NaN."""
    ny, nx = h.shape
    for k in numba.prange(dirs.shape[0]):
        dx = dirs[k, 0]
        dy = dirs[k, 1]
        dz = dirs[k, 2]
        t0 = 0.0
        t1 = 1e30
        ok = True
        for axis in range(3):
            o = ox if axis == 0 else (oy if axis == 1 else oz)
            d = dx if axis == 0 else (dy if axis == 1 else dz)
            lo = 0.0 if axis < 2 else zmin
            hi = (nx - 1.0) if axis == 0 else ((ny - 1.0) if axis == 1 else zmax)
            if abs(d) < 1e-15:
                if o < lo or o > hi:
                    ok = False
            else:
                ta = (lo - o) / d
                tb = (hi - o) / d
                if ta > tb:
                    ta, tb = tb, ta
                t0 = max(t0, ta)
                t1 = min(t1, tb)
        out[k] = np.nan
        if not ok or t0 > t1:
            continue
        horiz = math.sqrt(dx * dx + dy * dy)
        step = 0.5 / horiz if horiz > 1e-12 else (t1 - t0)
        step = min(step, max(t1 - t0, 1e-9))
        ta = t0
        fa = oz + ta * dz - _height(h, ox + ta * dx, oy + ta * dy)
        if fa <= 0.0:
            out[k] = ta  # starts at or below the surface (a camera inside the terrain sees it at once)
            continue
        while ta < t1:
            tb = min(ta + step, t1)
            fb = oz + tb * dz - _height(h, ox + tb * dx, oy + tb * dy)
            if fb <= 0.0:
                for _ in range(30):
                    tm = 0.5 * (ta + tb)
                    fm = oz + tm * dz - _height(h, ox + tm * dx, oy + tm * dy)
                    if fm > 0.0:
                        ta = tm
                    else:
                        tb = tm
                out[k] = tb
                break
            ta = tb


def raycast(hf: Heightfield, origin, dirs: np.ndarray, heights: np.ndarray | None = None) -> np.ndarray:
    """Distance in metres along each unit ray ``dirs`` (n, 3) from ``origin`` to the terrain; NaN for a miss.

    ``heights`` replaces ``hf.heights`` (same grid) when given.
    """
    h = np.ascontiguousarray(hf.heights if heights is None else heights, dtype=np.float64)
    o = np.asarray(origin, dtype=np.float64)
    s = float(hf.spacing)
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    # horizontal grid units per metre along the ray; vertical stays in metres
    dg = np.ascontiguousarray(np.c_[d[:, 0] / s, d[:, 1] / s, d[:, 2]])
    out = np.empty(len(d))
    # a millimetre of margin so that a flat grid still has a box to enter
    _march(h, float(h.min()) - 1e-3, float(h.max()) + 1e-3, (o[0] - hf.origin[0]) / s,
           (o[1] - hf.origin[1]) / s, float(o[2]), dg, out)
    return out


def ground_points(hf: Heightfield, camera, xy: np.ndarray, heights: np.ndarray | None = None):
    """World points (n, 3) where the rays through image points ``xy`` meet the terrain, and a hit mask."""
    d = pixel_rays(camera, xy)
    t = raycast(hf, camera.position, d, heights)
    ok = np.isfinite(t)
    pts = np.asarray(camera.position, float) + np.where(ok, t, 0.0)[:, None] * d
    return pts, ok


def silhouette(hf: Heightfield, camera, heights: np.ndarray | None = None, refine: int = 10) -> np.ndarray:
    """For each image column, the y (image coordinates, down from the top) of the terrain's upper edge.

    The top-most pixel of the column whose ray hits terrain, refined by bisection
    between it and the pixel above to a fraction of a pixel; NaN for a column
    that sees no terrain, 0 where the terrain fills the column's top pixel.
    """
    w, hgt = camera.width, camera.height
    xs = np.arange(w) + 0.5
    ys = np.arange(hgt) + 0.5
    gx, gy = np.meshgrid(xs, ys)
    t = raycast(hf, camera.position, pixel_rays(camera, np.c_[gx.ravel(), gy.ravel()]), heights).reshape(hgt, w)
    hit = np.isfinite(t)
    any_hit = hit.any(axis=0)
    first = np.argmax(hit, axis=0)
    out = np.full(w, np.nan)
    cols = np.nonzero(any_hit & (first > 0))[0]
    a, b = ys[first[cols] - 1], ys[first[cols]]
    for _ in range(int(refine)):
        m = 0.5 * (a + b)
        tm = raycast(hf, camera.position, pixel_rays(camera, np.c_[xs[cols], m]), heights)
        hitm = np.isfinite(tm)
        b = np.where(hitm, m, b)
        a = np.where(hitm, a, m)
    out[cols] = 0.5 * (a + b)
    out[any_hit & (first == 0)] = 0.0
    return out
