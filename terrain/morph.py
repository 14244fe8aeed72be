"""Field morphing of terrains (Beier & Neely 1992, as Bourke applies it to terrain).

Directed line pairs say which feature of the start surface becomes which
feature of the stop surface. For a frame parameter ``mu`` in [0, 1] the lines
are interpolated, both surfaces are warped onto the intermediate lines, and the
result cross-fades: ``h = (1 − mu)·warped_start + mu·warped_stop``.

Lines are ``(n, 2, 2)`` arrays ``[[x0, y0], [x1, y1]]`` in grid coordinates:
x along columns, y along rows of ``heights[y, x]`` (so a point (x, y) is
``heights[y, x]``; row 0 is the southern edge, docs/conventions.md). Grids need not
be square.

Example
-------
>>> import numpy as np
>>> a = np.zeros((4, 6)); b = np.ones((4, 6))
>>> line = np.array([[[1.0, 1.0], [4.0, 1.0]]])
>>> float(morph(a, b, line, line, 0.25)[2, 3])
0.25
"""
from __future__ import annotations

import math

import numba
import numpy as np

from .errors import TerrainError
from .heightfield import Heightfield

__all__ = ["MorphError", "MorphLineError", "morph", "blend", "warp", "warp_coords", "interpolate_lines"]


class MorphError(TerrainError):
    """Inputs that cannot be morphed (shapes differ, mu outside [0, 1], malformed lines)."""

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message

    def __reduce__(self):
        return (type(self), (self.message,))


class MorphLineError(MorphError):
    """A control line has zero length (or is not finite); ``which`` is start, stop or intermediate."""

    def __init__(self, index: int, which: str, line: tuple):
        self.index = int(index)
        self.which = which
        self.line = tuple(tuple(float(v) for v in pt) for pt in line)
        (x0, y0), (x1, y1) = self.line
        super().__init__(
            f"{which} line {index} [[{x0:g}, {y0:g}], [{x1:g}, {y1:g}]] has zero length or is not finite; "
            "a directed line needs two distinct points")

    def __reduce__(self):
        return (type(self), (self.index, self.which, self.line))


def _as_lines(lines, name: str) -> np.ndarray:
    arr = np.asarray(lines, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 2, 2))
    if arr.ndim == 2 and arr.shape == (2, 2):
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1:] != (2, 2):
        raise MorphError(f"{name} must have shape (n, 2, 2) — n lines [[x0, y0], [x1, y1]] — got {arr.shape}")
    return arr


def _check_lengths(lines: np.ndarray, which: str) -> None:
    d = lines[:, 1] - lines[:, 0]
    length = np.hypot(d[:, 0], d[:, 1])
    bad = ~(np.isfinite(length) & (length > 1e-9))
    if bad.any():
        i = int(np.argmax(bad))
        raise MorphLineError(i, which, lines[i])


def interpolate_lines(lines_start, lines_stop, mu: float) -> np.ndarray:
    """The intermediate lines ``(1 − mu)·start + mu·stop`` (endpoints interpolated linearly).

    Example
    -------
    >>> interpolate_lines([[[0, 0], [1, 0]]], [[[2, 0], [3, 0]]], 0.5).tolist()
    [[[1.0, 0.0], [2.0, 0.0]]]
    """
    ls = _as_lines(lines_start, "lines_start")
    lt = _as_lines(lines_stop, "lines_stop")
    if ls.shape != lt.shape:
        raise MorphError(f"lines_start has {len(ls)} lines but lines_stop has {len(lt)}; they must pair up")
    return (1.0 - mu) * ls + mu * lt


@numba.njit(cache=True, inline="always")
def _bilinear(h, x, y):
    ny, nx = h.shape
    x = min(max(x, 0.0), nx - 1.0)
    y = min(max(y, 0.0), ny - 1.0)
    i0 = min(int(x), nx - 2)
    j0 = min(int(y), ny - 2)
    fx = x - i0
    fy = y - j0
    return ((1.0 - fy) * ((1.0 - fx) * h[j0, i0] + fx * h[j0, i0 + 1])
            + fy * ((1.0 - fx) * h[j0 + 1, i0] + fx * h[j0 + 1, i0 + 1]))


def _line_table(li: np.ndarray, src0: np.ndarray, src1: np.ndarray, p: float) -> np.ndarray:
    """Everything per line that does not depend on the pixel, so the kernel only multiplies and adds."""
    q = li[:, 1] - li[:, 0]
    length = np.hypot(q[:, 0], q[:, 1])
    cols = [li[:, 0, 0], li[:, 0, 1], q[:, 0], q[:, 1], 1.0 / length**2, 1.0 / length, length**p,
            li[:, 1, 0], li[:, 1, 1]]
    for src in (src0, src1):
        sq = src[:, 1] - src[:, 0]
        slen = np.hypot(sq[:, 0], sq[:, 1])
        cols += [src[:, 0, 0], src[:, 0, 1], sq[:, 0], sq[:, 1], -sq[:, 1] / slen, sq[:, 0] / slen]
    return np.ascontiguousarray(np.stack(cols, axis=1))


@numba.njit(cache=True, inline="always")
def _source_points(x, y, t, a, b, bmode):
    """Beier–Neely: the points of the two source line sets that grid point (x, y) maps to."""
    wsum = 0.0
    dx0 = 0.0
    dy0 = 0.0
    dx1 = 0.0
    dy1 = 0.0
    for i in range(t.shape[0]):
        rx = x - t[i, 0]
        ry = y - t[i, 1]
        u = (rx * t[i, 2] + ry * t[i, 3]) * t[i, 4]
        v = (ry * t[i, 2] - rx * t[i, 3]) * t[i, 5]  # along the perpendicular (−qy, qx): a signed distance
        if u < 0.0:
            dist = math.sqrt(rx * rx + ry * ry)
        elif u > 1.0:
            ex = x - t[i, 7]
            ey = y - t[i, 8]
            dist = math.sqrt(ex * ex + ey * ey)
        else:
            dist = abs(v)
        r = t[i, 6] / (a + dist)
        if bmode == 2:
            w = r * r
        elif bmode == 1:
            w = r
        else:
            w = r ** b
        wsum += w
        dx0 += w * (t[i, 9] + u * t[i, 11] + v * t[i, 13] - x)
        dy0 += w * (t[i, 10] + u * t[i, 12] + v * t[i, 14] - y)
        dx1 += w * (t[i, 15] + u * t[i, 17] + v * t[i, 19] - x)
        dy1 += w * (t[i, 16] + u * t[i, 18] + v * t[i, 20] - y)
    return dx0 / wsum, dy0 / wsum, dx1 / wsum, dy1 / wsum


@numba.njit(cache=True, parallel=True)
def _morph_kernel(start, stop, t, mu, a, b, bmode, out):
    ny, nx = out.shape
    for j in numba.prange(ny):
        for i in range(nx):
            x = float(i)
            y = float(j)
            dx0, dy0, dx1, dy1 = _source_points(x, y, t, a, b, bmode)
            zs = _bilinear(start, x + dx0, y + dy0)
            zt = _bilinear(stop, x + dx1, y + dy1)
            out[j, i] = (1.0 - mu) * zs + mu * zt


@numba.njit(cache=True, parallel=True)
def _coords_kernel(t, a, b, bmode, out):
    ny, nx = out.shape[1:]
    for j in numba.prange(ny):
        for i in range(nx):
            dx0, dy0, _, _ = _source_points(float(i), float(j), t, a, b, bmode)
            out[0, j, i] = i + dx0
            out[1, j, i] = j + dy0


def _bmode(b: float) -> int:
    return 2 if b == 2.0 else (1 if b == 1.0 else 0)


def _unwrap(surface, name: str) -> tuple[np.ndarray, Heightfield | None]:
    if isinstance(surface, Heightfield):
        return surface.heights, surface
    arr = np.asarray(surface)
    if arr.ndim != 2 or min(arr.shape) < 2:
        raise MorphError(f"{name} must be a 2-D heightfield of at least 2×2, got shape {arr.shape}")
    return arr, None


def _check_weights(a: float, b: float, p: float) -> None:
    if not (a > 0 and math.isfinite(a)):
        raise MorphError(f"a must be a positive number (it keeps weights finite on a line), got {a}")
    if not (b >= 0 and math.isfinite(b)) or not math.isfinite(p):
        raise MorphError(f"b must be ≥ 0 and p finite, got b={b}, p={p}")


def warp_coords(shape: tuple[int, int], lines_dst, lines_src, a: float = 1.0, b: float = 2.0,
                p: float = 0.5) -> np.ndarray:
    """For each grid point of the destination, the source point (x', y') Beier–Neely maps it to.

    The map is kept apart from sampling (as skimage's ``warp_coords``) so one
    map serves many surfaces. Returns a ``(2, ny, nx)`` float64 array: ``[0]``
    is x' (columns), ``[1]`` is y' (rows).

    Example
    -------
    >>> c = warp_coords((3, 4), [[[0, 0], [1, 0]]], [[[1, 0], [2, 0]]])
    >>> c[:, 0, 0].tolist()
    [1.0, 0.0]
    """
    _check_weights(a, b, p)
    ld = _as_lines(lines_dst, "lines_dst")
    ls = _as_lines(lines_src, "lines_src")
    if ld.shape != ls.shape:
        raise MorphError(f"lines_dst has {len(ld)} lines but lines_src has {len(ls)}; they must pair up")
    _check_lengths(ld, "destination")
    _check_lengths(ls, "source")
    ny, nx = (int(v) for v in shape)
    out = np.empty((2, ny, nx))
    if len(ld) == 0:
        out[0], out[1] = np.meshgrid(np.arange(nx, dtype=float), np.arange(ny, dtype=float))
        return out
    _coords_kernel(_line_table(ld, ls, ls, float(p)), float(a), float(b), _bmode(b), out)
    return out


def warp(surface, lines_from, lines_to, a: float = 1.0, b: float = 2.0, p: float = 0.5):
    """Warp one surface so that what lies on ``lines_from`` moves onto ``lines_to``.

    Sampling is bilinear, clamped at the edges. Arrays in give an array out,
    a Heightfield gives a Heightfield.

    Example
    -------
    >>> h = np.tile(np.arange(5.0), (3, 1))          # h = x
    >>> w = warp(h, [[[1, 1], [2, 1]]], [[[2, 1], [3, 1]]])   # move right by one
    >>> w[1].tolist()
    [0.0, 0.0, 1.0, 2.0, 3.0]
    """
    h, hf = _unwrap(surface, "surface")
    coords = warp_coords(h.shape, lines_to, lines_from, a, b, p)
    out = _sample(np.ascontiguousarray(h, dtype=np.float64), coords)
    out = out.astype(np.result_type(h.dtype, np.float32), copy=False)
    return hf.with_heights(out) if hf is not None else out


@numba.njit(cache=True, parallel=True)
def _sample_kernel(h, coords, out):
    ny, nx = out.shape
    for j in numba.prange(ny):
        for i in range(nx):
            out[j, i] = _bilinear(h, coords[0, j, i], coords[1, j, i])


def _sample(h: np.ndarray, coords: np.ndarray) -> np.ndarray:
    out = np.empty(coords.shape[1:])
    _sample_kernel(h, coords, out)
    return out


def _prepare(start, stop, mu):
    hs, hf = _unwrap(start, "start")
    ht, _ = _unwrap(stop, "stop")
    if hs.shape != ht.shape:
        raise MorphError(f"start and stop must have the same shape, got {hs.shape} and {ht.shape}")
    mu = float(mu)
    if not (0.0 <= mu <= 1.0):
        raise MorphError(f"mu must be in [0, 1], got {mu}")
    return hs, ht, hf, mu


def blend(start, stop, mu: float):
    """Plain cross-fade ``(1 − mu)·start + mu·stop``, the comparison for :func:`morph`.

    Example
    -------
    >>> float(blend(np.zeros((2, 2)), np.full((2, 2), 4.0), 0.25)[0, 0])
    1.0
    """
    hs, ht, hf, mu = _prepare(start, stop, mu)
    out = ((1.0 - mu) * hs.astype(np.float64) + mu * ht.astype(np.float64))
    out = out.astype(np.result_type(hs.dtype, ht.dtype, np.float32), copy=False)
    return hf.with_heights(out) if hf is not None else out


def morph(start, stop, lines_start, lines_stop, mu: float, a: float = 1.0, b: float = 2.0, p: float = 0.5):
    """Beier–Neely field morph of two terrains at frame parameter ``mu``.

    Parameters
    ----------
    start, stop : ndarray or Heightfield
        Surfaces of the same shape (any ny × nx). Arrays in give an array out;
        a Heightfield ``start`` gives a Heightfield with its spacing and origin.
    lines_start, lines_stop : array_like, shape (n, 2, 2)
        Paired directed lines ``[[x0, y0], [x1, y1]]`` in grid coordinates
        (x along columns, y along rows). n may be 0 (then this is :func:`blend`).
    mu : float
        0 gives ``start``, 1 gives ``stop``.
    a, b, p : float
        Weight of a line at distance ``dist`` (grid units) from a point:
        ``(length**p / (a + dist))**b`` with the intermediate line's length.

    Raises
    ------
    MorphLineError
        A start, stop or intermediate line has zero length.
    MorphError
        Shapes differ, mu is outside [0, 1], or the lines are malformed.

    Example
    -------
    >>> h = np.tile(np.arange(8.0), (5, 1))
    >>> ls = [[[2, 1], [2, 3]]]; lt = [[[4, 1], [4, 3]]]   # a line moved right by 2
    >>> float(morph(h, h, ls, lt, 0.5)[2, 4])   # start sampled at x = 3, stop at x = 5
    4.0
    """
    hs, ht, hf, mu = _prepare(start, stop, mu)
    _check_weights(a, b, p)
    ls = _as_lines(lines_start, "lines_start")
    lt = _as_lines(lines_stop, "lines_stop")
    if ls.shape != lt.shape:
        raise MorphError(f"lines_start has {len(ls)} lines but lines_stop has {len(lt)}; they must pair up")
    _check_lengths(ls, "start")
    _check_lengths(lt, "stop")
    if len(ls) == 0:
        return blend(start, stop, mu)
    li = (1.0 - mu) * ls + mu * lt
    _check_lengths(li, f"intermediate (mu={mu:g})")
    out = np.empty(hs.shape)
    _morph_kernel(np.ascontiguousarray(hs, dtype=np.float64), np.ascontiguousarray(ht, dtype=np.float64),
                  _line_table(li, ls, lt, float(p)), mu, float(a), float(b), _bmode(b), out)
    out = out.astype(np.result_type(hs.dtype, ht.dtype, np.float32), copy=False)
    return hf.with_heights(out) if hf is not None else out


def _morph_numpy(start, stop, lines_start, lines_stop, mu, a=1.0, b=2.0, p=0.5) -> np.ndarray:
    """A straightforward vectorised numpy Beier–Neely morph: the reference the tests and benchmark use."""
    hs = np.asarray(start, dtype=np.float64)
    ht = np.asarray(stop, dtype=np.float64)
    ls = np.asarray(lines_start, dtype=np.float64).reshape(-1, 2, 2)
    lt = np.asarray(lines_stop, dtype=np.float64).reshape(-1, 2, 2)
    li = (1 - mu) * ls + mu * lt
    ny, nx = hs.shape
    y, x = np.mgrid[0:ny, 0:nx].astype(np.float64)
    wsum = np.zeros_like(x)
    disp = {k: [np.zeros_like(x), np.zeros_like(x)] for k in ("s", "t")}
    for i in range(len(li)):
        p0, q = li[i, 0], li[i, 1] - li[i, 0]
        length = np.hypot(*q)
        rx, ry = x - p0[0], y - p0[1]
        u = (rx * q[0] + ry * q[1]) / length**2
        v = (-rx * q[1] + ry * q[0]) / length
        dist = np.where(u < 0, np.hypot(rx, ry),
                        np.where(u > 1, np.hypot(x - li[i, 1, 0], y - li[i, 1, 1]), np.abs(v)))
        w = (length**p / (a + dist)) ** b
        wsum += w
        for key, src in (("s", ls[i]), ("t", lt[i])):
            sq = src[1] - src[0]
            slen = np.hypot(*sq)
            sx = src[0, 0] + u * sq[0] - v * sq[1] / slen
            sy = src[0, 1] + u * sq[1] + v * sq[0] / slen
            disp[key][0] += w * (sx - x)
            disp[key][1] += w * (sy - y)

    def sample(h, key):
        if len(li) == 0:
            return h
        px = np.clip(x + disp[key][0] / wsum, 0, nx - 1)
        py = np.clip(y + disp[key][1] / wsum, 0, ny - 1)
        i0 = np.minimum(px.astype(int), nx - 2)
        j0 = np.minimum(py.astype(int), ny - 2)
        fx, fy = px - i0, py - j0
        return ((1 - fy) * ((1 - fx) * h[j0, i0] + fx * h[j0, i0 + 1])
                + fy * ((1 - fx) * h[j0 + 1, i0] + fx * h[j0 + 1, i0 + 1]))

    return (1 - mu) * sample(hs, "s") + mu * sample(ht, "t")
