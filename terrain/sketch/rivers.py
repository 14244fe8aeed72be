"""River strokes and the smoothing brush: strokes laid onto the terrain itself (Watanabe 2004, §4.2.2).

Every point of the stroke is projected onto the terrain. Where the stroke
passes behind a silhouette its projection jumps from the last point A on the
near slope to the first point B beyond; A and B are bridged by a straight line
seen from above, and points that see only sky are dropped.

A river then runs downhill all the way — the thesis' test users asked for
physically possible rivers: its bed follows the terrain ``depth`` below the
surface, from the higher end of the stroke to the lower, and never rises
(where the stroke crosses a rise the bed cuts through it). The channel has a
flat floor, smooth banks up to the surface at half its width, and, where it
cuts deeper, side slopes of 40° that fade out at a bounded distance.
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter
from scipy.spatial import cKDTree

from ..heightfield import Heightfield
from .errors import SketchError
from .mountains import _bilinear, _smoothstep
from .raycast import ground_points
from .strokes import Stroke, count_resampled, resample_polyline

__all__ = ["terrain_path", "river_delta", "smooth_delta", "MIN_RIVER_SLOPE"]

MIN_RIVER_SLOPE = 1e-3  # the bed drops at least 1 m per km
_BANK = np.tan(np.radians(40.0))
#: A stroke is followed pixel by pixel, then along the ground every spacing/4; beyond these counts a
#: stroke is refused rather than left to run for minutes (20 million pixels is a 20,000-segment zigzag
#: across a 1,000-pixel view; the ground path of a 256² terrain seldom needs a tenth of its limit).
MAX_STROKE_PIXELS = 20_000_000
MAX_PATH_POINTS = 50_000_000


def terrain_path(hf: Heightfield, heights: np.ndarray, camera, stroke: Stroke, index: int = 0) -> np.ndarray:
    """The stroke projected onto the terrain, seen from above: (n, 2) world x, y about spacing/4 apart."""
    n = count_resampled(stroke.xy, 1.0)
    if n > MAX_STROKE_PIXELS:
        raise SketchError(f"{stroke.mode}: the stroke is {n:,} pixels long; at most {MAX_STROKE_PIXELS:,} are "
                          "followed (simplify it)", stroke=index)
    xy = resample_polyline(stroke.xy, 1.0)
    # rays a million at a time: the ray arrays of a long scribble would otherwise be its size several times over
    hits = [ground_points(hf, camera, xy[k:k + 1_000_000], heights) for k in range(0, len(xy), 1_000_000)]
    pts, ok = np.concatenate([h[0][:, :2] for h in hits]), np.concatenate([h[1] for h in hits])
    if ok.sum() < 2:
        raise SketchError(f"{stroke.mode}: fewer than two points of the stroke lie on the terrain", stroke=index)
    ground = pts[ok, :2]
    keep = np.r_[True, np.hypot(*np.diff(ground, axis=0).T) > 1e-9]
    ground = ground[keep]
    if len(ground) < 2:
        raise SketchError(f"{stroke.mode}: the stroke lands on a single point of the terrain", stroke=index)
    n = count_resampled(ground, hf.spacing / 4.0)
    if n > MAX_PATH_POINTS:
        raise SketchError(f"{stroke.mode}: the stroke runs {n:,} quarter cells over the ground; at most "
                          f"{MAX_PATH_POINTS:,} are followed (simplify it)", stroke=index)
    return resample_polyline(ground, hf.spacing / 4.0)


def _grid_box(hf: Heightfield, path: np.ndarray, reach: float):
    ny, nx = hf.shape
    gx = (path[:, 0] - hf.origin[0]) / hf.spacing
    gy = (path[:, 1] - hf.origin[1]) / hf.spacing
    r = reach / hf.spacing + 1.0
    i0, i1 = max(int(np.floor(gx.min() - r)), 0), min(int(np.ceil(gx.max() + r)) + 1, nx)
    j0, j1 = max(int(np.floor(gy.min() - r)), 0), min(int(np.ceil(gy.max() + r)) + 1, ny)
    return j0, j1, i0, i1


def _distinct(path: np.ndarray, cell: float) -> np.ndarray:
    """Indices (ascending) of the last path point in each ``cell``-sized square the path visits.

    A scribble that passes the same ground again and again is, for the nearest-point
    search, the set of places it visits: keeping one point per tiny square bounds the
    search by the area drawn over, not by the length drawn. The last visit is kept
    (a river's bed only falls along its path, so that is the deepest).
    """
    key = np.floor((path - path.min(axis=0)) / cell).astype(np.int64)
    flat = key[:, 0] * (int(key[:, 1].max()) + 1) + key[:, 1]
    _, last = np.unique(flat[::-1], return_index=True)
    return np.sort(len(path) - 1 - last)


def _nearest(hf: Heightfield, path: np.ndarray, box, reach: float = np.inf):
    """Distance from each grid point of ``box`` to the nearest path point, and that point's index.

    Grid points farther than ``reach`` get distance inf (and index 0): nothing there changes.
    """
    j0, j1, i0, i1 = box
    gy, gx = np.mgrid[j0:j1, i0:i1].astype(float)
    wx = hf.origin[0] + gx * hf.spacing
    wy = hf.origin[1] + gy * hf.spacing
    keep = _distinct(path, hf.spacing / 16.0)
    dist, j = cKDTree(path[keep]).query(np.c_[wx.ravel(), wy.ravel()], distance_upper_bound=reach)
    found = np.isfinite(dist)
    k = np.where(found, keep[np.minimum(j, len(keep) - 1)], 0)
    return dist.reshape(gx.shape), k.reshape(gx.shape)


def river_delta(hf: Heightfield, heights: np.ndarray, camera, stroke: Stroke, index: int = 0):
    """The height change of a river stroke: ``(bbox, delta, info)``, delta ≤ 0.

    ``info["bed"]`` is the bed's altitude along ``info["path"]``, from source to mouth.
    """
    path = terrain_path(hf, heights, camera, stroke, index)
    s = hf.spacing
    g = _bilinear(heights, (path[:, 0] - hf.origin[0]) / s, (path[:, 1] - hf.origin[1]) / s)
    if g[0] < g[-1]:  # flow from the higher end
        path, g = path[::-1], g[::-1]
    depth = stroke.depth if stroke.depth is not None else s
    half = max((stroke.width if stroke.width is not None else 3.0 * s) / 2.0, s)
    flat = max(0.5 * half, 0.75 * s)
    step = np.r_[0.0, np.hypot(*np.diff(path, axis=0).T)]
    # never rises: cut through whatever the stroke crosses. bed[k] = min(g[k] − depth, bed[k−1] − slope·step[k])
    # is, with drop[k] the summed slope·step up to k, bed + drop = the running minimum of g − depth + drop
    drop = np.cumsum(MIN_RIVER_SLOPE * step)
    bed = np.minimum.accumulate(g - depth + drop) - drop
    r0 = half + 4.0 * max(depth, half)
    r1 = r0 + 2.0 * s
    box = _grid_box(hf, path, r1)
    j0, j1, i0, i1 = box
    dist, k = _nearest(hf, path, box, r1)
    b = bed[k]
    bank = np.where(dist <= flat, 0.0, depth * np.clip((dist - flat) / (half - flat), 0.0, 1.0) ** 2)
    target = b + bank + np.where(dist > half, (dist - half) * _BANK, 0.0)
    h = heights[j0:j1, i0:i1].astype(np.float64)
    fade = 1.0 - _smoothstep((dist - r0) / (r1 - r0))
    delta = fade * (np.minimum(h, target) - h)
    delta[~(dist < r1)] = 0.0
    info = {"mode": "river", "path": path, "bed": bed, "depth": depth, "width": 2 * half}
    return box, delta, info


def smooth_delta(hf: Heightfield, heights: np.ndarray, camera, stroke: Stroke, index: int = 0):
    """The smoothing brush: within ``radius`` of the stroke, blend toward a Gaussian-smoothed terrain."""
    path = terrain_path(hf, heights, camera, stroke, index)
    s = hf.spacing
    radius = stroke.radius if stroke.radius is not None else 4.0 * s
    x0, y0, x1, y1 = hf.extent
    across = float(np.hypot(x1 - x0, y1 - y0))
    if radius > across:  # a wider brush would blur with a kernel larger than the terrain, for nothing
        raise SketchError(f"smooth: radius {radius:g} m is larger than the terrain ({across:.6g} m corner to "
                          f"corner); expected 0 < radius ≤ {across:.6g} m", stroke=index)
    sigma = max(1.0, radius / (2.0 * s))
    pad = int(np.ceil(3 * sigma)) + 1
    box = _grid_box(hf, path, radius)
    j0, j1, i0, i1 = box
    ny, nx = heights.shape
    pj0, pj1, pi0, pi1 = max(j0 - pad, 0), min(j1 + pad, ny), max(i0 - pad, 0), min(i1 + pad, nx)
    blurred = gaussian_filter(heights[pj0:pj1, pi0:pi1].astype(np.float64), sigma, mode="nearest")
    blurred = blurred[j0 - pj0:j1 - pj0, i0 - pi0:i1 - pi0]
    dist, _ = _nearest(hf, path, box, radius)
    h = heights[j0:j1, i0:i1].astype(np.float64)
    near = dist < radius
    weight = stroke.strength * (1.0 - _smoothstep(np.where(near, dist, radius) / radius))
    delta = np.where(near, weight * (blurred - h), 0.0)
    return box, delta, {"mode": "smooth", "path": path, "radius": radius}
