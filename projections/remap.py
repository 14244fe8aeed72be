"""Remap tables from cube faces to any registered projection, apart from sampling.

A :class:`Remap` says, for every sample of every output pixel, which face
pixels to blend and with what weights. It depends only on the geometry (the
projection and its parameters, supersampling, face size, which faces exist), is
built once per geometry by :func:`build_remap` (:func:`remap_for` for an
assembly; :func:`fisheye_remap` / :func:`equirect_remap` for those two; cached
per process with ``functools.lru_cache``, its arrays read-only) and applied to
every frame by :func:`projections.sample.apply_remap`.

One builder serves every projection: a projection's ``direction`` function
(``projections.proj``) is compiled to the one first-class function type
:data:`DIRECTION` and passed in, so the builders are compiled (and cached on
disk) once, whatever projections exist.

Layout: faces are numbered in docs/conventions.md's order (f r b l t d, absent faces
skipped) and a face pixel is addressed by ``slot << 28 | (row·N + column)``
(a shift, not a division, to decode; faces up to 16384²). A
sample whose four bilinear taps lie in one face is stored compactly as the
index of its top-left tap (``base ≥ 0``) and two 16-bit fractions. A sample
near a face edge (``base ≤ −2``) has a short list of (index, weight) taps: taps
that fall off the face are "ghost" pixels on the face's extended plane,
themselves sampled bilinearly from the neighbouring face, so filtering crosses
edges without a seam and without clamping (at a cube corner, from the third face too).
``base == −1`` is outside the image (beyond the fisheye circle): no taps.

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
from numba import types

from .errors import ProjectionError
from .rigs import FACES

__all__ = ["Remap", "build_remap", "remap_for", "fisheye_remap", "equirect_remap", "compile_direction", "DIRECTION",
           "MissingFaceError"]

_Q = 65536.0  # fixed-point scale of the compact weights (error 1e-5 px)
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

#: The type of every projection's direction function once compiled: (row, col, params) → (inside, x, y, z).
#: Passed to the builders as a first-class function of this one type, so each builder is compiled (and
#: cached on disk) once for every projection, and a new projection compiles only its own small function.
DIRECTION = types.FunctionType(types.UniTuple(types.float64, 4)(types.float64, types.float64, types.float64[::1]))


@functools.lru_cache(maxsize=None)
def compile_direction(fn):
    """``fn`` (a projection's plain ``direction`` function) compiled by numba to :data:`DIRECTION`'s signature,
    cached on disk beside its module (not for one typed at a prompt, which has no file)."""
    try:
        return numba.njit(DIRECTION.signature, cache=True)(fn)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        return numba.njit(DIRECTION.signature)(fn)


@numba.njit(cache=True, inline="always")
def _to_face(x, y, z):
    """(face index in FACES order, a, b) of a local direction: the inverse of docs/conventions.md's table."""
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
    """Local direction of face f at (a, b), docs/conventions.md's table (also off the face, on its plane)."""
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

_i8, _f8, _u2 = types.int64, types.float64, types.uint16
_A = lambda t: t[::1]  # noqa: E731  a contiguous 1-D array type


@numba.njit(types.void(DIRECTION, _i8, _i8, _i8, _A(_f8), _i8, _A(_i8), _A(types.int32), _A(_u2), _A(_u2)),
            parallel=True, cache=True)
def _build_fast(direction, out_h, out_w, ss, params, n, slot, base, fx, fy):
    for i in numba.prange(out_h):
        for j in range(out_w):
            for si in range(ss):
                for sj in range(ss):
                    k = ((i * out_w + j) * ss + si) * ss + sj
                    inside, x, y, z = direction(i + (si + 0.5) / ss, j + (sj + 0.5) / ss, params)
                    fx[k] = 0
                    fy[k] = 0
                    if not inside > 0.0:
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
def _push(idx, w, m, i, wt):
    """Append tap (i, wt) at m, growing the arrays when full; returns (idx, w, m + 1)."""
    if m == idx.shape[0]:
        idx2 = np.empty(2 * m, np.int64)
        w2 = np.empty(2 * m, np.float64)
        idx2[:m] = idx
        w2[:m] = w
        idx, w = idx2, w2
    idx[m] = i
    w[m] = wt
    return idx, w, m + 1


@numba.njit(cache=True, inline="always")
def _ghost(f, c, r, n):
    """The face a pixel (c, r) off face f's edge (a ghost pixel, on f's plane extended) falls on, and its
    position there in face pixel units."""
    gx, gy, gz = _face_dir(f, 2.0 * (c + 0.5) / n - 1.0, 1.0 - 2.0 * (r + 0.5) / n)
    g, a, b = _to_face(gx, gy, gz)
    return g, (a + 1.0) * n * 0.5 - 0.5, (1.0 - b) * n * 0.5 - 0.5


@numba.njit(cache=True)
def _taps_clamped(f, col, row, n, slot, idx, w, m, weight):
    """Append the 4 bilinear taps of face f at (col, row) clamped into the face, scaled by ``weight``."""
    col = min(max(col, 0.0), n - 1.0)
    row = min(max(row, 0.0), n - 1.0)
    c0 = min(int(math.floor(col)), n - 2)
    r0 = min(int(math.floor(row)), n - 2)
    tx, ty = col - c0, row - r0
    for dr in range(2):
        for dc in range(2):
            wt = weight * (tx if dc else 1.0 - tx) * (ty if dr else 1.0 - ty)
            if wt > 0.0:  # zero-weight taps are left out (0·inf would be NaN)
                idx, w, m = _push(idx, w, m, (slot[f] << SLOT_SHIFT) | ((r0 + dr) * n + c0 + dc), wt)
    return idx, w, m


# Taps off a face are ghost pixels, sampled from the face their direction falls on: one level reaches the
# neighbour across an edge, a second the third face at a cube corner (whose ghosts fall beyond the
# neighbour's edge too); only there, a fraction of a pixel from the corner, is a position clamped.
# Taps into an absent face are dropped (the caller renormalises). Two functions, as numba does not recurse.

@numba.njit(cache=True)
def _taps_ghost1(f, col, row, n, slot, idx, w, m, weight):
    c0, r0 = int(math.floor(col)), int(math.floor(row))
    tx, ty = col - c0, row - r0
    for dr in range(2):
        for dc in range(2):
            wt = weight * (tx if dc else 1.0 - tx) * (ty if dr else 1.0 - ty)
            if not wt > 0.0:
                continue
            c, r = c0 + dc, r0 + dr
            if 0 <= c < n and 0 <= r < n:
                idx, w, m = _push(idx, w, m, (slot[f] << SLOT_SHIFT) | (r * n + c), wt)
            else:
                g, gc, gr = _ghost(f, c, r, n)
                if g != f and slot[g] >= 0:
                    idx, w, m = _taps_clamped(g, gc, gr, n, slot, idx, w, m, wt)
    return idx, w, m


@numba.njit(cache=True)
def _taps_ghost2(f, col, row, n, slot, idx, w, m, weight):
    c0, r0 = int(math.floor(col)), int(math.floor(row))
    tx, ty = col - c0, row - r0
    for dr in range(2):
        for dc in range(2):
            wt = weight * (tx if dc else 1.0 - tx) * (ty if dr else 1.0 - ty)
            if not wt > 0.0:
                continue
            c, r = c0 + dc, r0 + dr
            if 0 <= c < n and 0 <= r < n:
                idx, w, m = _push(idx, w, m, (slot[f] << SLOT_SHIFT) | (r * n + c), wt)
            else:
                g, gc, gr = _ghost(f, c, r, n)
                if g != f and slot[g] >= 0:
                    idx, w, m = _taps_ghost1(g, gc, gr, n, slot, idx, w, m, wt)
    return idx, w, m


@numba.njit(types.Tuple((_A(_i8), _A(_i8), _A(_f8)))(DIRECTION, _i8, _i8, _A(_f8), _i8, _A(_i8), _A(types.int32),
                                                       _A(_i8), _A(_i8)), cache=True)
def _build_edges(direction, out_w, ss, params, n, slot, base, todo, missing):
    """Tap lists of the samples marked −2 (edge or missing face), in CSR form."""
    ne = todo.shape[0]
    ptr = np.zeros(ne + 1, np.int64)
    idx = np.empty(max(ne * 8, 16), np.int64)
    w = np.empty(idx.shape[0], np.float64)
    m = 0
    for e in range(ne):
        k = todo[e]
        sj = k % ss
        si = (k // ss) % ss
        pix = k // (ss * ss)
        i, j = pix // out_w, pix % out_w
        inside, x, y, z = direction(i + (si + 0.5) / ss, j + (sj + 0.5) / ss, params)
        f, a, b = _to_face(x, y, z)
        start = m
        if slot[f] < 0:
            missing[f] += 1
        else:
            idx, w, m = _taps_ghost2(f, (a + 1.0) * n * 0.5 - 0.5, (1.0 - b) * n * 0.5 - 0.5, n, slot, idx, w, m, 1.0)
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


def _readonly(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.flags.writeable = False


@functools.lru_cache(maxsize=8)
def build_remap(projection: str, shape: tuple[int, int], params: tuple[float, ...], face_size: int,
                supersample: int = 1, faces: tuple[str, ...] = FACES, what: str = "the output") -> Remap:
    """The map of ``PROJECTIONS[projection]`` at ``shape`` (H, W) with direction parameters ``params``.

    Built once per geometry and process (cached); the arrays are read-only, so no caller can
    change the map another frame will use. :func:`remap_for` takes an :class:`~projections.rigs.Assembly`.
    """
    from .proj import PROJECTIONS

    n, ss = int(face_size), int(supersample)
    if n < 2:
        raise ProjectionError(f"cube faces must be at least 2x2 pixels, got {n}x{n}")
    if ss < 1:
        raise ProjectionError(f"supersample must be >= 1, got {ss}")
    if n * n > OFFSET_MASK:
        raise ProjectionError(f"cube faces of {n}x{n} are too large for the remap (at most 16384x16384)")
    proj = PROJECTIONS[projection]
    direction = compile_direction(proj.direction)
    slot = np.full(6, -1, np.int64)
    present = tuple(f for f in FACES if f in faces)
    for s, f in enumerate(present):
        slot[FACES.index(f)] = s
    h, w = (int(v) for v in shape)
    total = h * w * ss * ss
    base = np.empty(total, np.int32)
    fx = np.empty(total, np.uint16)
    fy = np.empty(total, np.uint16)
    missing = np.zeros(6, np.int64)
    p = np.asarray(params, np.float64)
    _build_fast(direction, h, w, ss, p, n, slot, base, fx, fy)
    todo = np.flatnonzero(base == -2).astype(np.int64)
    ptr, idx, wts = _build_edges(direction, w, ss, p, n, slot, base, todo, missing)
    for f in range(6):
        if missing[f]:
            raise MissingFaceError(FACES[f], int(missing[f]), what)
    _readonly(base, fx, fy, ptr, idx, wts)
    return Remap((h, w), ss * ss, n, present, base, fx, fy, ptr, idx, wts, proj.outside)


def remap_for(assembly, face_size: int | None = None, faces: tuple[str, ...] | None = None) -> Remap:
    """The map of a projection assembly (``assembly.kind`` one of ``PROJECTIONS``), from its own
    ``face_size`` and ``faces`` unless given (the sizes and letters of the faces at hand).

    Examples
    --------
    >>> from projections.rigs import Assembly
    >>> remap_for(Assembly.make("cylindrical", width=64, height=16, face_size=8, faces=tuple("frbl"))).shape
    (16, 64)
    """
    from .proj import PROJECTIONS

    g = PROJECTIONS[assembly.kind].geometry(assembly)
    return build_remap(assembly.kind, g.shape, g.params, int(assembly["face_size"] if face_size is None else face_size),
                       int(assembly.get("supersample", 1)), tuple(assembly.get("faces", FACES) if faces is None else faces),
                       g.what)


def fisheye_remap(size: int, face_size: int, aperture: float = 180.0, tilt: float = 0.0, supersample: int = 1,
                  faces: tuple[str, ...] = FACES) -> Remap:
    """The map of a ``size``² angular fisheye (docs/conventions.md) from cube faces of ``face_size``.

    Examples
    --------
    >>> fisheye_remap(32, 16, faces=("f", "r", "b", "l", "t")).shape
    (32, 32)
    """
    from .proj.fisheye import fisheye_geometry

    g = fisheye_geometry(int(size), float(aperture), float(tilt))
    return build_remap("fisheye", g.shape, g.params, face_size, supersample, tuple(faces), g.what)


def equirect_remap(width: int, face_size: int, supersample: int = 1, faces: tuple[str, ...] = FACES) -> Remap:
    """The map of a ``width`` × ``width/2`` equirectangular panorama (docs/conventions.md) from cube faces.

    Examples
    --------
    >>> equirect_remap(16, 4).base.shape
    (128,)
    """
    from .proj.equirect import equirect_geometry

    g = equirect_geometry(int(width))
    return build_remap("equirect", g.shape, g.params, face_size, supersample, tuple(faces), g.what)
