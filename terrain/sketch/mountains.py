"""Mountain and valley strokes (Watanabe 2004, §4.2.1), as height changes over a footprint.

1. The stroke's first point is projected onto the ground (a ray against the terrain).
2. Every point is projected onto the vertical plane through that ground point that
   faces the camera (normal: the camera's horizontal forward). The stroke becomes
   a ridge line: an altitude a(s) above the terrain at horizontal position s along
   the plane (where the stroke doubles back, its upper envelope).
3. The ridge is split at its local maxima and minima. With none, a *bump*: the
   foot lies a(s) away from the ridge and the cross-section is the Hermite
   smoothstep. With one or more maxima, a *mountain* or a *range*: the foot of a
   peak lies half the summed length of the two slopes beside it away, the foot of
   a saddle its own height away, Hermite-interpolated in between; the
   cross-section of a slope is the stroke's own descent from its peak, averaged
   over the peak's two sides and blended half way at saddles — so round strokes
   make round mountains and sharp strokes sharp ones.
4. Beyond the stroke's ends the ridge's end height falls off over its foot width
   (the thesis' step 3, filling the gap between a raised end and the ground).

A valley is the same construction mirrored: the part of a stroke that dips
below the ground in the vertical plane — a concave stroke — is carved out.

Every height change is ``a(s) · F(u)`` with ``u`` the distance from the ridge
over the foot width, so the ridge reaches exactly the stroke's altitude (the
silhouette the user drew) and nothing changes outside the footprint. The crest is
flat for half a grid cell either side of the ridge line, so that bilinear
sampling between the grid points around the ridge does not lower it.
"""
from __future__ import annotations

import numba
import numpy as np

from ..heightfield import Heightfield
from .errors import SketchError
from .raycast import ground_points, pixel_rays
from .strokes import Stroke

__all__ = ["ridge_profile", "mountain_delta", "zigzag", "envelope"]

_NU = 33  # samples of a cross-section profile over u in [0, 1]


def _smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def zigzag(a: np.ndarray, eps: float) -> list[int]:
    """Indices of the ends and of the alternating local extrema that rise or fall by more than ``eps``.

    Example
    -------
    >>> zigzag(np.array([0, 2, 5, 3, 1, 4, 6, 2, 0.0]), 0.5)
    [0, 2, 4, 6, 8]
    """
    n = len(a)
    piv = [0]
    direction = 0
    cand = 0
    for k in range(1, n):
        if direction == 0:
            if a[k] - a[0] > eps:
                direction, cand = 1, k
            elif a[0] - a[k] > eps:
                direction, cand = -1, k
        elif direction == 1:
            if a[k] >= a[cand]:
                cand = k
            elif a[cand] - a[k] > eps:
                piv.append(cand)
                direction, cand = -1, k
        else:
            if a[k] <= a[cand]:
                cand = k
            elif a[k] - a[cand] > eps:
                piv.append(cand)
                direction, cand = 1, k
    if piv[-1] != n - 1:
        piv.append(n - 1)
    return piv


@numba.njit(cache=True)
def envelope(xs: np.ndarray, x: np.ndarray, y: np.ndarray, upper: bool) -> np.ndarray:
    """At each sample ``xs`` (sorted), the highest (``upper``) or lowest y of the polyline (x, y) above it.

    ±inf where no segment spans the sample. One pass over the segments, each
    touching only the samples it spans, so a scribble of many short segments
    costs what it draws.
    """
    n = xs.shape[0]
    out = np.full(n, -np.inf if upper else np.inf)
    for k in range(x.shape[0] - 1):
        xa, ya, xb, yb = x[k], y[k], x[k + 1], y[k + 1]
        if xa > xb:
            xa, ya, xb, yb = xb, yb, xa, ya
        j0 = np.searchsorted(xs, xa, side="left")
        j1 = np.searchsorted(xs, xb, side="right")
        flat = xb - xa < 1e-12
        for j in range(j0, j1):
            if flat:
                v = max(ya, yb) if upper else min(ya, yb)
            else:
                v = ya + (yb - ya) * ((xs[j] - xa) / (xb - xa))
            if upper:
                if v > out[j]:
                    out[j] = v
            elif v < out[j]:
                out[j] = v
    return out


def _plane_span(hf: Heightfield, s0: np.ndarray, along: np.ndarray) -> tuple[float, float]:
    """The positions s along the plane's horizontal axis within the grid, widened by the grid's diagonal.

    Beyond that nothing the stroke does can reach the terrain; bounding s keeps a
    stroke whose rays meet the plane far away from asking for billions of samples.
    """
    x0, y0, x1, y1 = hf.extent
    margin = float(np.hypot(x1 - x0, y1 - y0)) + 4.0 * hf.spacing
    lo, hi = -np.inf, np.inf
    for axis, (a, b) in enumerate(((x0 - margin, x1 + margin), (y0 - margin, y1 + margin))):
        d = along[axis]
        if abs(d) > 1e-12:
            ta, tb = sorted(((a - s0[axis]) / d, (b - s0[axis]) / d))
            lo, hi = max(lo, ta), min(hi, tb)
    return lo, hi


def _bilinear(heights: np.ndarray, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    ny, nx = heights.shape
    gx = np.clip(gx, 0, nx - 1)
    gy = np.clip(gy, 0, ny - 1)
    i = np.minimum(gx.astype(int), nx - 2)
    j = np.minimum(gy.astype(int), ny - 2)
    u, v = gx - i, gy - j
    return ((1 - v) * ((1 - u) * heights[j, i] + u * heights[j, i + 1])
            + v * ((1 - u) * heights[j + 1, i] + u * heights[j + 1, i + 1]))


def _descent(a: np.ndarray, hi: int, lo: int) -> np.ndarray:
    """The stroke's normalised descent from index ``hi`` to ``lo``, tabulated over t in [0, 1]."""
    vals = a[hi:lo + 1] if lo > hi else a[lo:hi + 1][::-1]
    span = vals[0] - vals[-1]
    if len(vals) < 2 or span <= 1e-12:
        return 1.0 - np.linspace(0.0, 1.0, _NU)
    f = np.minimum.accumulate(np.clip((vals - vals[-1]) / span, 0.0, 1.0))
    return np.interp(np.linspace(0.0, 1.0, _NU), np.linspace(0.0, 1.0, len(f)), f)


def ridge_profile(a: np.ndarray, s: np.ndarray, wmin: float):
    """Foot widths (n,) and cross-section profiles (n, 33) along a ridge of altitudes ``a`` at positions ``s``.

    Returns ``(width, profile, kind, pivots)`` with kind ``bump``, ``mountain`` or ``range``.
    """
    n = len(a)
    amax = float(a.max())
    piv = zigzag(a, max(0.05 * amax, 1e-9))
    interior = piv[1:-1]
    u = np.linspace(0.0, 1.0, _NU)
    if not interior:
        width = np.maximum(a, wmin)
        return width, np.tile(1.0 - _smoothstep(u), (n, 1)), "bump", piv
    is_max = {p: a[p] >= max(a[max(p - 1, 0)], a[min(p + 1, n - 1)]) for p in interior}
    peaks = [p for p in interior if is_max[p]]
    # foot widths at the breakpoints (§4.2.1 step 4), Hermite-interpolated between them
    wb = []
    for k, p in enumerate(piv):
        if p in peaks:
            wb.append(0.5 * (abs(s[p] - s[piv[k - 1]]) + abs(s[piv[k + 1]] - s[p])))
        else:
            wb.append(a[p])
    wb = np.maximum(np.array(wb, float), wmin)
    width = np.empty(n)
    profile = np.empty((n, _NU))
    # each segment's descent from its high end
    seg_high, seg_desc = [], []
    for b0, b1 in zip(piv[:-1], piv[1:]):
        hi, lo = (b0, b1) if a[b0] >= a[b1] else (b1, b0)
        seg_high.append(hi)
        seg_desc.append(_descent(a, hi, lo))
    peak_profile = {}
    for k, hi in enumerate(seg_high):
        sides = [seg_desc[m] for m in (k - 1, k, k + 1) if 0 <= m < len(seg_high) and seg_high[m] == hi]
        peak_profile[hi] = np.mean(sides, axis=0)
    for k, (b0, b1) in enumerate(zip(piv[:-1], piv[1:])):
        idx = np.arange(b0, b1 + 1)
        t = (s[idx] - s[b0]) / (s[b1] - s[b0]) if s[b1] != s[b0] else np.zeros(len(idx))
        width[idx] = wb[k] + (wb[k + 1] - wb[k]) * _smoothstep(t)
        hi = seg_high[k]
        lo = b1 if hi == b0 else b0
        own = peak_profile[hi]
        tt = t if hi == b0 else 1.0 - t  # 0 at the high end, 1 at the low end
        if lo in interior:  # a saddle: blend half way into the next peak's profile
            m = k + 1 if lo == b1 else k - 1
            other = peak_profile[seg_high[m]]
            beta = 0.5 * _smoothstep(tt)
        else:
            other, beta = own, np.zeros(len(idx))
        profile[idx] = (1.0 - beta)[:, None] * own[None, :] + beta[:, None] * other[None, :]
    return width, profile, ("mountain" if len(peaks) == 1 else "range"), piv


def mountain_delta(hf: Heightfield, heights: np.ndarray, camera, stroke: Stroke, index: int = 0,
                   valley: bool = False):
    """The height change one mountain (or valley) stroke makes: ``(bbox, delta, info)``.

    ``heights`` is the terrain as it stands when the stroke is drawn (same grid as
    ``hf``); ``bbox`` = (row0, row1, col0, col1) and ``delta`` its (row1 − row0,
    col1 − col0) float64 array, zero outside the footprint.
    """
    mode = "valley" if valley else "mountain"
    xy = stroke.xy
    first, ok = ground_points(hf, camera, xy[:1], heights)
    if not ok[0]:
        raise SketchError(f"{mode}: the first point ({xy[0, 0]:g}, {xy[0, 1]:g}) does not lie on the terrain",
                          stroke=index)
    s0 = first[0]
    fwd = camera.basis()[2]
    horiz = np.hypot(fwd[0], fwd[1])
    if horiz < 1e-3:
        raise SketchError(f"{mode} strokes need a camera that does not look straight down", stroke=index)
    normal = np.array([fwd[0] / horiz, fwd[1] / horiz, 0.0])
    along = np.array([normal[1], -normal[0], 0.0])  # the plane's horizontal axis, to the camera's right
    d = pixel_rays(camera, xy)
    o = np.asarray(camera.position, float)
    denom = d @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((s0 - o) @ normal) / denom
    good = (denom > 1e-9) & (t > 0)
    if good.sum() < 2:
        raise SketchError(f"{mode}: the stroke does not reach the vertical plane through its first point",
                          stroke=index)
    pts = o + t[good, None] * d[good]
    sp = (pts - s0) @ along
    zp = pts[:, 2]
    spacing = hf.spacing
    ds = spacing / 2.0
    smin, smax = float(sp.min()), float(sp.max())
    if smax - smin < spacing:
        raise SketchError(f"{mode}: the stroke spans less than one grid cell across the view", stroke=index)
    lo, hi = _plane_span(hf, s0, along)
    smin, smax = max(smin, lo), min(smax, hi)
    if smax - smin < spacing:
        raise SketchError(f"{mode}: the stroke passes beside the terrain, not over it", stroke=index)
    ns = int(np.ceil((smax - smin) / ds)) + 1
    s = np.linspace(smin, smax, ns)
    z = envelope(s, sp, zp, True)  # the upper envelope where the stroke doubles back
    covered = np.isfinite(z)
    if not covered.any():
        raise SketchError(f"{mode}: the stroke passes beside the terrain, not over it", stroke=index)
    z = np.where(covered, z, np.interp(s, s[covered], z[covered]))
    rx = (s0[0] + s * along[0] - hf.origin[0]) / spacing
    ry = (s0[1] + s * along[1] - hf.origin[1]) / spacing
    ny, nx = heights.shape
    inside = (rx >= 0) & (rx <= nx - 1) & (ry >= 0) & (ry <= ny - 1)
    g = _bilinear(heights, rx, ry)
    a = np.clip(g - z if valley else z - g, 0.0, None)
    a[~inside] = 0.0
    info = {"mode": mode, "start": s0.tolist(), "axis": along.tolist(), "s": (smin, smax)}
    if a.max() < 1e-3:
        return (0, 0, 0, 0), np.zeros((0, 0)), {**info, "kind": "none"}
    width, profile, kind, piv = ridge_profile(a, s, 2.0 * spacing)
    info.update(kind="valley" if valley else kind, shape=kind, peaks=[float(s[p]) for p in piv], height=float(a.max()))
    # the footprint's box in grid cells
    reach = float(width.max()) / spacing + 1.0
    i0 = max(int(np.floor(rx.min() - reach)), 0)
    i1 = min(int(np.ceil(rx.max() + reach)) + 1, nx)
    j0 = max(int(np.floor(ry.min() - reach)), 0)
    j1 = min(int(np.ceil(ry.max() + reach)) + 1, ny)
    if i1 <= i0 or j1 <= j0:
        return (0, 0, 0, 0), np.zeros((0, 0)), {**info, "kind": "none"}
    gy, gx = np.mgrid[j0:j1, i0:i1].astype(float)
    wx = hf.origin[0] + gx * spacing - s0[0]
    wy = hf.origin[1] + gy * spacing - s0[1]
    q = np.clip(wx * along[0] + wy * along[1], smin, smax)
    dist = np.hypot(wx - q * along[0], wy - q * along[1])
    kf = (q - smin) / ds
    k0 = np.minimum(kf.astype(int), ns - 2)
    f = kf - k0
    amp = (1 - f) * a[k0] + f * a[k0 + 1]
    w = (1 - f) * width[k0] + f * width[k0 + 1]
    # a crest half a cell wide each side, so the grid points bracketing the ridge line both carry the
    # ridge's full height and bilinear sampling between them does not shave the silhouette
    crest = 0.5 * spacing
    uf = np.clip((dist - crest) / np.maximum(w - crest, 1e-9), 0.0, 1.0) * (_NU - 1)
    u0 = np.minimum(uf.astype(int), _NU - 2)
    fu = uf - u0
    prof = ((1 - f) * ((1 - fu) * profile[k0, u0] + fu * profile[k0, u0 + 1])
            + f * ((1 - fu) * profile[k0 + 1, u0] + fu * profile[k0 + 1, u0 + 1]))
    delta = np.where(dist < w, amp * prof, 0.0)
    if valley:
        return (j0, j1, i0, i1), -delta, info
    base = heights[j0:j1, i0:i1].astype(np.float64)
    wx = hf.origin[0] + gx * spacing
    wy = hf.origin[1] + gy * spacing
    delta = _under_the_stroke(camera, xy, wx, wy, base, delta)
    return (j0, j1, i0, i1), delta, info


def _skyline(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The stroke's upper edge on screen: the smallest image y at each x (quarter-pixel samples).

    Samples outside the stroke's horizontal extent are +inf (no skyline there).
    """
    xs = np.arange(np.floor(xy[:, 0].min()), np.ceil(xy[:, 0].max()) + 0.25, 0.25)
    return xs, envelope(xs, np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]), False)


def _under_the_stroke(camera, xy, wx, wy, base, delta, passes: int = 3) -> np.ndarray:
    """Lower the new flanks wherever, seen from the camera, they would rise above the stroke.

    Seen from above a ridge, a gentle slope behind it shows above it (and seen from below, one in front
    does); the flanks are cut down to the ray through the stroke so the skyline stays what was drawn.
    """
    xs, ys = _skyline(xy)
    h = base + delta
    o = np.asarray(camera.position, float)
    live = delta > 0
    for _ in range(passes):
        pts = np.stack([wx[live], wy[live], h[live]], axis=-1)
        col, row, depth = camera.project(pts)
        x, y = col + 0.5, row + 0.5
        top = np.interp(x, xs, ys)
        # a point beyond either end of the stroke has no skyline over it (top is inf, or NaN from inf − inf)
        inside = (depth > 0) & (x >= xs[0]) & (x <= xs[-1]) & np.isfinite(top)
        above = inside & (y < top)
        if not above.any():
            break
        d = pixel_rays(camera, np.c_[x[above], top[above]])
        rel = pts[above, :2] - o[:2]
        t = (rel * d[:, :2]).sum(-1) / np.maximum((d[:, :2] ** 2).sum(-1), 1e-18)
        z = o[2] + t * d[:, 2]
        idx = np.flatnonzero(live)[above]
        flat = h.reshape(-1)
        flat[idx] = np.minimum(flat[idx], np.maximum(z, base.reshape(-1)[idx]))
    return h - base
