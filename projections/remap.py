"""Remap tables from cube faces to fisheye and equirectangular images, apart from sampling.

A :class:`Remap` says, for every sample of every output pixel, which face
pixels to blend and with what weights. It depends only on the geometry (output
kind and size, aperture, tilt, supersampling, face size, which faces exist), is
built once per geometry by :func:`fisheye_remap` / :func:`equirect_remap`
(cached per process with ``functools.lru_cache``) and applied to every frame by
:func:`projections.sample.apply_remap`.

Layout: faces are numbered in CONVENTIONS.md's order (f r b l t d, absent faces
skipped) and a face pixel is addressed by ``slot << 28 | (row·N + column)``
(a shift, not a division, to decode; faces up to 16384²). A
sample whose four bilinear taps lie in one face is stored compactly as the
index of its top-left tap (``base ≥ 0``) and two 16-bit fractions. A sample
near a face edge (``base ≤ −2``) has a short list of (index, weight) taps: taps
that fall off the face are "ghost" pixels on the face's extended plane,
themselves sampled bilinearly from the neighbouring face, so filtering crosses
edges without a seam and without clamping. ``base == −1`` is outside the image
(beyond the fisheye circle): no taps.

Example
-------
>>> m = equirect_remap(64, 16)
>>> m.shape, m.samples_per_pixel
((32, 64), 1)
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from .errors import ProjectionError
from .rigs import FACES

__all__ = ["Remap", "fisheye_remap", "equirect_remap", "fisheye_directions", "equirect_directions", "MissingFaceError"]

KIND_FISHEYE = 0
KIND_EQUIRECT = 1
_Q = 65536.0  # fixed-point scale of the compact weights (error 1e-5 px)
_MAX_TAPS = 16  # 4 taps, each a ghost of up to 4 neighbour pixels
SLOT_SHIFT = 28
OFFSET_MASK = (1 << SLOT_SHIFT) - 1


class MissingFaceError(ProjectionError):
    """The output needs a face that was not given (e.g. 5 faces for a dome wider than 180°)."""

    def __init__(self, face: str, count: int, what: str):
        super().__init__(f"{what} needs cube face '{face}' ({count} output samples look into it) but it was not given")
        self.face, self.count, self.what = face, count, what

    def __reduce__(self):
        return (type(self), (self.face, self.count, self.what))


@dataclass(frozen=True, eq=False)
class Remap:
    """A precomputed cube → image map (see the module docstring for the encoding)."""

    shape: tuple[int, int]  # output (H, W)
    samples_per_pixel: int
    face_size: int
    faces: tuple[str, ...]  # slots, in order
    base: np.ndarray  # int32 (H·W·spp,)
    fx: np.ndarray  # uint16 (H·W·spp,)
    fy: np.ndarray  # uint16
    ex_ptr: np.ndarray  # int64 (E + 1,)
    ex_idx: np.ndarray  # int64 (taps,)
    ex_w: np.ndarray  # float64 (taps,)
    coverage: bool  # whether some samples are outside (fisheye)

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.base, self.fx, self.fy, self.ex_ptr, self.ex_idx, self.ex_w))


# --- directions ---------------------------------------------------------------------------------

@numba.njit(cache=True, inline="always")
def _fisheye_dir(i, j, size, half_ap, ct, st):
    # CONVENTIONS.md: x = 2(j+.5)/S - 1, y = 1 - 2(i+.5)/S (i, j continuous here), theta = r·aperture/2
    x = 2.0 * j / size - 1.0
    y = 1.0 - 2.0 * i / size
    r = math.sqrt(x * x + y * y)
    if r > 1.0:
        return False, 0.0, 0.0, 0.0
    th = r * half_ap
    s = math.sin(th)
    if r > 0.0:
        cp, sp = x / r, y / r
    else:
        cp, sp = 1.0, 0.0
    dx, dy, dz = s * cp, math.cos(th), -s * sp
    # tilt t rotates the view axis from the zenith (+y) toward the front (+z)
    return True, dx, dy * ct - dz * st, dy * st + dz * ct


@numba.njit(cache=True, inline="always")
def _equirect_dir(i, j, width, height):
    lam = 2.0 * math.pi * (j / width - 0.5)
    phi = math.pi * (0.5 - i / height)
    c = math.cos(phi)
    return True, c * math.sin(lam), math.sin(phi), c * math.cos(lam)


@numba.njit(cache=True, inline="always")
def _sample_dir(kind, i, j, p0, p1, p2, p3):
    if kind == KIND_FISHEYE:
        return _fisheye_dir(i, j, p0, p1, p2, p3)
    return _equirect_dir(i, j, p0, p1)


@numba.njit(cache=True, inline="always")
def _to_face(x, y, z):
    """(face index in FACES order, a, b) of a local direction: the inverse of CONVENTIONS.md's table."""
    ax, ay, az = abs(x), abs(y), abs(z)
    if az >= ax and az >= ay:
        if z > 0:
            return 0, x / az, y / az
        return 2, -x / az, y / az
    if ax >= ay:
        if x > 0:
            return 1, -z / ax, y / ax
        return 3, z / ax, y / ax
    if y > 0:
        return 4, x / ay, -z / ay
    return 5, x / ay, z / ay


@numba.njit(cache=True, inline="always")
def _face_dir(f, a, b):
    """Local direction of face f at (a, b), CONVENTIONS.md's table (also off the face, on its plane)."""
    if f == 0:
        return a, b, 1.0
    if f == 1:
        return 1.0, b, -a
    if f == 2:
        return -a, b, -1.0
    if f == 3:
        return -1.0, b, a
    if f == 4:
        return a, 1.0, -b
    return a, -1.0, b


# --- building ---------------------------------------------------------------------------------------

@numba.njit(parallel=True, cache=True)
def _build_fast(kind, out_h, out_w, ss, p0, p1, p2, p3, n, slot, base, fx, fy):
    for i in numba.prange(out_h):
        for j in range(out_w):
            for si in range(ss):
                for sj in range(ss):
                    k = ((i * out_w + j) * ss + si) * ss + sj
                    inside, x, y, z = _sample_dir(kind, i + (si + 0.5) / ss, j + (sj + 0.5) / ss, p0, p1, p2, p3)
                    fx[k] = 0
                    fy[k] = 0
                    if not inside:
                        base[k] = -1
                        continue
                    f, a, b = _to_face(x, y, z)
                    col = (a + 1.0) * n * 0.5 - 0.5
                    row = (1.0 - b) * n * 0.5 - 0.5
                    c0 = int(math.floor(col))
                    r0 = int(math.floor(row))
                    if slot[f] >= 0 and c0 >= 0 and r0 >= 0 and c0 + 1 < n and r0 + 1 < n:
                        base[k] = (slot[f] << SLOT_SHIFT) | (r0 * n + c0)
                        # in [1, 65535]/65536: no weight is exactly 0, so an infinite tap gives inf, not 0·inf = NaN
                        fx[k] = min(max(int(round((col - c0) * _Q)), 1), 65535)
                        fy[k] = min(max(int(round((row - r0) * _Q)), 1), 65535)
                    else:
                        base[k] = -2


@numba.njit(cache=True)
def _bilinear_taps(f, col, row, n, slot, idx, w, m, weight):
    """Append the (up to 4) taps of face f at (col, row), clamped into the face, scaled by weight."""
    col = min(max(col, 0.0), n - 1.0)
    row = min(max(row, 0.0), n - 1.0)
    c0 = min(int(math.floor(col)), n - 2)
    r0 = min(int(math.floor(row)), n - 2)
    tx, ty = col - c0, row - r0
    b = (slot[f] << SLOT_SHIFT) | (r0 * n + c0)
    for dr in range(2):
        for dc in range(2):
            wt = weight * (tx if dc else 1 - tx) * (ty if dr else 1 - ty)
            if wt > 0.0:  # zero-weight taps are left out (0·inf would be NaN)
                idx[m] = b + dr * n + dc
                w[m] = wt
                m += 1
    return m


@numba.njit(cache=True)
def _build_edges(kind, out_w, ss, p0, p1, p2, p3, n, slot, base, todo, missing):
    """Tap lists of the samples marked −2 (edge or missing face), in CSR form."""
    ne = todo.shape[0]
    ptr = np.zeros(ne + 1, np.int64)
    idx = np.empty(ne * _MAX_TAPS, np.int64)
    w = np.empty(ne * _MAX_TAPS, np.float64)
    m = 0
    for e in range(ne):
        k = todo[e]
        sj = k % ss
        si = (k // ss) % ss
        pix = k // (ss * ss)
        i, j = pix // out_w, pix % out_w
        inside, x, y, z = _sample_dir(kind, i + (si + 0.5) / ss, j + (sj + 0.5) / ss, p0, p1, p2, p3)
        f, a, b = _to_face(x, y, z)
        start = m
        if slot[f] < 0:
            missing[f] += 1
        else:
            col = (a + 1.0) * n * 0.5 - 0.5
            row = (1.0 - b) * n * 0.5 - 0.5
            c0 = int(math.floor(col))
            r0 = int(math.floor(row))
            tx, ty = col - c0, row - r0
            for dr in range(2):
                for dc in range(2):
                    wt = (tx if dc else 1 - tx) * (ty if dr else 1 - ty)
                    if wt == 0.0:
                        continue
                    c, r = c0 + dc, r0 + dr
                    if 0 <= c < n and 0 <= r < n:
                        idx[m] = (slot[f] << SLOT_SHIFT) | (r * n + c)
                        w[m] = wt
                        m += 1
                        continue
                    # ghost pixel: the face's plane extended past its edge, seen on the neighbour face
                    ga = 2.0 * (c + 0.5) / n - 1.0
                    gb = 1.0 - 2.0 * (r + 0.5) / n
                    gx, gy, gz = _face_dir(f, ga, gb)
                    g, a2, b2 = _to_face(gx, gy, gz)
                    if g == f or slot[g] < 0:
                        continue  # a face that is not there: drop the tap, renormalise below
                    m = _bilinear_taps(g, (a2 + 1.0) * n * 0.5 - 0.5, (1.0 - b2) * n * 0.5 - 0.5, n, slot, idx, w, m, wt)
        total = 0.0
        for t in range(start, m):
            total += w[t]
        if total > 0.0:
            for t in range(start, m):
                w[t] /= total
        else:
            m = start
        base[k] = -2 - e
        ptr[e + 1] = m
    return ptr, idx[:m].copy(), w[:m].copy()


def _build(kind: int, shape: tuple[int, int], ss: int, params: tuple[float, float, float, float],
           n: int, faces: tuple[str, ...], what: str) -> Remap:
    if n < 2:
        raise ProjectionError(f"cube faces must be at least 2x2 pixels, got {n}x{n}")
    if ss < 1:
        raise ProjectionError(f"supersample must be >= 1, got {ss}")
    slot = np.full(6, -1, np.int64)
    present = tuple(f for f in FACES if f in faces)
    for s, f in enumerate(present):
        slot[FACES.index(f)] = s
    h, w = shape
    total = h * w * ss * ss
    if n * n > OFFSET_MASK:
        raise ProjectionError(f"cube faces of {n}x{n} are too large for the remap (at most 16384x16384)")
    base = np.empty(total, np.int32)
    fx = np.empty(total, np.uint16)
    fy = np.empty(total, np.uint16)
    missing = np.zeros(6, np.int64)
    p = tuple(float(v) for v in params)
    _build_fast(kind, h, w, ss, p[0], p[1], p[2], p[3], n, slot, base, fx, fy)
    todo = np.flatnonzero(base == -2).astype(np.int64)
    ptr, idx, wts = _build_edges(kind, w, ss, p[0], p[1], p[2], p[3], n, slot, base, todo, missing)
    for f in range(6):
        if missing[f]:
            raise MissingFaceError(FACES[f], int(missing[f]), what)
    return Remap((h, w), ss * ss, n, present, base, fx, fy, ptr, idx, wts, kind == KIND_FISHEYE)


@functools.lru_cache(maxsize=4)
def fisheye_remap(size: int, face_size: int, aperture: float = 180.0, tilt: float = 0.0, supersample: int = 1,
                  faces: tuple[str, ...] = FACES) -> Remap:
    """The map of a ``size``² angular fisheye (CONVENTIONS.md) from cube faces of ``face_size``.

    Examples
    --------
    >>> fisheye_remap(32, 16, faces=("f", "r", "b", "l", "t")).shape
    (32, 32)
    """
    if not (0.0 < aperture <= 360.0):
        raise ProjectionError(f"fisheye aperture must be in (0, 360] degrees, got {aperture}")
    if size < 1:
        raise ProjectionError(f"fisheye size must be positive, got {size}")
    t = math.radians(tilt)
    params = (float(size), math.radians(aperture) / 2.0, math.cos(t), math.sin(t))
    what = f"a {aperture:g} degree fisheye tilted {tilt:g} degrees"
    return _build(KIND_FISHEYE, (size, size), supersample, params, face_size, tuple(faces), what)


@functools.lru_cache(maxsize=4)
def equirect_remap(width: int, face_size: int, supersample: int = 1, faces: tuple[str, ...] = FACES) -> Remap:
    """The map of a ``width`` × ``width/2`` equirectangular panorama (CONVENTIONS.md) from cube faces.

    Examples
    --------
    >>> equirect_remap(16, 4).base.shape
    (128,)
    """
    if width < 2 or width % 2:
        raise ProjectionError(f"equirect width must be even and >= 2, got {width}")
    params = (float(width), float(width // 2), 0.0, 0.0)
    return _build(KIND_EQUIRECT, (width // 2, width), supersample, params, face_size, tuple(faces), "an equirect panorama")


def _directions(kind: int, shape, params) -> tuple[np.ndarray, np.ndarray]:
    h, w = shape
    out = np.zeros((h, w, 3))
    ok = np.zeros((h, w), bool)
    _fill_dirs(kind, h, w, *params, out, ok)
    return out, ok


@numba.njit(cache=True)
def _fill_dirs(kind, h, w, p0, p1, p2, p3, out, ok):
    for i in range(h):
        for j in range(w):
            inside, x, y, z = _sample_dir(kind, i + 0.5, j + 0.5, p0, p1, p2, p3)
            ok[i, j] = inside
            out[i, j, 0], out[i, j, 1], out[i, j, 2] = x, y, z


def fisheye_directions(size: int, aperture: float = 180.0, tilt: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(size, size, 3) rig-local unit directions of the fisheye's pixel centres, and the inside mask."""
    t = math.radians(tilt)
    return _directions(KIND_FISHEYE, (size, size), (float(size), math.radians(aperture) / 2, math.cos(t), math.sin(t)))


def equirect_directions(width: int) -> np.ndarray:
    """(width/2, width, 3) rig-local unit directions of the panorama's pixel centres."""
    return _directions(KIND_EQUIRECT, (width // 2, width), (float(width), float(width // 2), 0.0, 0.0))[0]
