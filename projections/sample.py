"""Apply a :class:`~projections.remap.Remap` to one frame's faces (numba, parallel over rows).

Data stays in its own type: float32 in, float32 out (float64 likewise), never
clamped; blends are computed in float64 and rounded once into the output, so
flat regions stay exactly flat; integer data is blended the same way and
rounded back to its type.
Infinities propagate (a sky's infinite depth stays infinite, and never turns
into NaN at its edge); NaN in a tap with weight > 0 gives NaN.

Example
-------
>>> import numpy as np
>>> from projections.remap import equirect_remap
>>> m = equirect_remap(16, 4)
>>> faces = [np.ones((4, 4, 3), np.float32)] * 6
>>> float(apply_remap(m, faces).max())
1.0
"""
from __future__ import annotations

from typing import Mapping, Sequence

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from .errors import ProjectionError
from .remap import OFFSET_MASK, SLOT_SHIFT, Remap

__all__ = ["apply_remap"]

# Face rows ahead to prefetch: the output walks over the faces a fraction of a row per output row,
# so a face row needed a few output rows from now is fetched while this one is blended (measured:
# the hardware prefetcher misses the curved walks; 2 to 6 rows all help, 4 is best). Both ways,
# as the walk goes up the top face's upper half and the dome's (-3% time on the dome, 0 on equirect).
_AHEAD = 4


@intrinsic
def _prefetch(typingctx, arr, i):
    """Hint the CPU to fetch ``arr[i, 0]`` of a 2-D array into cache (LLVM's prefetch; numba has no call for it)."""
    sig = types.void(arr, i)

    def codegen(context, builder, signature, args):
        aty = signature.args[0]
        ary = context.make_array(aty)(context, builder, args[0])
        zero = context.get_constant(types.intp, 0)
        ptr = cgutils.get_item_pointer(context, builder, aty, ary, [args[1], zero], wraparound=False)
        i8p = builder.bitcast(ptr, ir.IntType(8).as_pointer())
        i32 = ir.IntType(32)
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [i8p.type, i32, i32, i32]), "llvm.prefetch.p0i8")
        builder.call(fn, [i8p, i32(0), i32(3), i32(1)])  # read, keep in all cache levels, data
        return context.get_dummy_value()

    return sig, codegen

_FM = {"contract"}  # fused multiply-add only: no assumptions about NaN/inf, so float data passes untouched


@numba.njit(cache=True, inline="always", fastmath=_FM)
def _bilerp(face, p, n, c, w00, w01, w10, w11):
    # A weighted sum, not nested lerps: a + t·(b − a) turns inf next to inf (a sky's depth) into NaN.
    # The remap keeps every weight > 0, so 0·inf never happens either: inf taps give inf.
    return w00 * face[p, c] + w01 * face[p + 1, c] + w10 * face[p + n, c] + w11 * face[p + n + 1, c]


@numba.njit(cache=True, inline="always", fastmath=_FM)
def _taps(faces, t0, t1, ex_idx, ex_w, out, i, j, nc):
    for t in range(t0, t1):
        g = ex_idx[t]
        face = faces[g >> SLOT_SHIFT]
        o = g & OFFSET_MASK
        wt = ex_w[t]
        for c in range(nc):
            out[i, j, c] += wt * face[o, c]


@numba.njit(cache=True, inline="always", fastmath=_FM)
def _tap(faces, b, fx, fy, k, n, ahead, ahead_end, inv_q, one):
    """The face, top-left offset and bilinear weights of map entry ``k`` (base ``b`` ≥ 0), prefetching
    the face rows the next pixels will read (the hardware prefetcher does not follow these paths)."""
    face = faces[b >> SLOT_SHIFT]
    p = b & OFFSET_MASK
    if p < ahead_end:
        _prefetch(face, p + ahead)
    if p >= ahead:
        _prefetch(face, p - ahead)
    tx = fx[k] * inv_q
    ty = fy[k] * inv_q
    return face, p, (one - tx) * (one - ty), tx * (one - ty), (one - tx) * ty, tx * ty


@numba.njit(parallel=True, cache=True, fastmath=_FM)
def _sample1(faces, n, out_h, out_w, base, fx, fy, ex_ptr, ex_idx, ex_w, out, cov, chans, inv_q, one):
    # One sample per pixel: written straight through, no accumulation. ``chans`` is a tuple whose
    # length, part of its type, is the channel count: a constant trip count LLVM unrolls (25% faster).
    # ``inv_q`` (1/65536) and ``one`` are float64: every blend is computed in float64 and rounded once
    # into the output, so a flat region stays exactly flat (float32 weights: 16% less CPU, but a
    # constant 5 comes out as 5.0000005). ``cov`` is likewise () or (coverage channel,): whether to
    # write coverage is known at compile time, so the loop without it carries no test (-4% time).
    nc = len(chans)
    with_cov = len(cov) > 0
    cov_ch = cov[0] if with_cov else 0
    ahead = _AHEAD * n
    ahead_end = n * n - ahead
    for i in numba.prange(out_h):
        for j in range(out_w):
            k = i * out_w + j
            b = base[k]
            if b >= 0:
                face, p, w00, w01, w10, w11 = _tap(faces, b, fx, fy, k, n, ahead, ahead_end, inv_q, one)
                for c in range(nc):
                    out[i, j, c] = _bilerp(face, p, n, c, w00, w01, w10, w11)
                if with_cov:
                    out[i, j, cov_ch] = 1.0
            else:
                for c in range(out.shape[2]):
                    out[i, j, c] = 0.0
                if b <= -2:
                    e = -2 - b
                    _taps(faces, ex_ptr[e], ex_ptr[e + 1], ex_idx, ex_w, out, i, j, nc)
                    if with_cov and ex_ptr[e + 1] > ex_ptr[e]:
                        out[i, j, cov_ch] = 1.0


@numba.njit(parallel=True, cache=True, fastmath=_FM)
def _sample_ss(faces, n, out_h, out_w, spp, base, fx, fy, ex_ptr, ex_idx, ex_w, out, cov_ch, chans, inv_q, one):
    nc = len(chans)
    inv = 1.0 / spp
    ahead = _AHEAD * n
    ahead_end = n * n - ahead
    for i in numba.prange(out_h):
        for j in range(out_w):
            for c in range(out.shape[2]):
                out[i, j, c] = 0.0
            hits = 0
            for q in range((i * out_w + j) * spp, (i * out_w + j + 1) * spp):
                b = base[q]
                if b >= 0:
                    face, p, w00, w01, w10, w11 = _tap(faces, b, fx, fy, q, n, ahead, ahead_end, inv_q, one)
                    for c in range(nc):
                        out[i, j, c] += _bilerp(face, p, n, c, w00, w01, w10, w11)
                    hits += 1
                elif b <= -2:
                    e = -2 - b
                    _taps(faces, ex_ptr[e], ex_ptr[e + 1], ex_idx, ex_w, out, i, j, nc)
                    if ex_ptr[e + 1] > ex_ptr[e]:
                        hits += 1
            for c in range(nc):
                out[i, j, c] *= inv
            if cov_ch >= 0:
                out[i, j, cov_ch] = hits * inv


def apply_remap(remap: Remap, faces: Sequence[np.ndarray] | Mapping[str, np.ndarray], *, coverage: bool = False,
                out: np.ndarray | None = None) -> np.ndarray:
    """Sample one frame: ``faces`` are (N, N, C) arrays in ``remap.faces`` order (or a mapping by face letter).

    Returns (H, W, C) of the faces' dtype, or (H, W, C + 1) with the fraction of
    each pixel's samples that hit a face appended when ``coverage`` is true.
    ``out`` (float faces only) reuses a buffer of that shape and dtype across frames.

    Examples
    --------
    >>> import numpy as np
    >>> from projections.remap import fisheye_remap
    >>> m = fisheye_remap(8, 4, faces=("f", "r", "b", "l", "t"))
    >>> apply_remap(m, [np.ones((4, 4, 1), np.float32)] * 5, coverage=True).shape
    (8, 8, 2)
    """
    n = remap.face_size
    if isinstance(faces, Mapping):  # face letter → array, as cube_to_fisheye takes them
        missing = [f for f in remap.faces if f not in faces]
        if missing:
            given = " ".join(map(str, faces)) or "none"
            raise ProjectionError(f"the remap needs cube faces {' '.join(remap.faces)}; missing: {' '.join(missing)}"
                                  f" (given: {given})")
        faces = [faces[f] for f in remap.faces]
    elif not isinstance(faces, (Sequence, np.ndarray)):
        raise ProjectionError(f"faces must be a list in the order {' '.join(remap.faces)} or a mapping by face "
                              f"letter, got {type(faces).__name__}")
    if len(faces) != len(remap.faces):
        raise ProjectionError(f"expected {len(remap.faces)} faces ({' '.join(remap.faces)}), got {len(faces)}")
    first = np.asarray(faces[0])
    dtype = first.dtype
    if dtype.kind not in "fui":
        raise ProjectionError(f"face pixels must be numbers, got dtype {dtype}")
    if dtype in (np.float32, np.float64):
        work = dtype
    else:  # 8/16-bit integers and half floats fit float32 exactly; wider integers need float64
        work = np.dtype(np.float64 if dtype.kind in "ui" and dtype.itemsize >= 4 else np.float32)
    flat = []
    for letter, f in zip(remap.faces, faces):
        f = np.asarray(f)
        if f.ndim == 2:
            f = f[..., None]
        if f.shape[:2] != (n, n) or f.shape[2] != (first.shape[2] if first.ndim == 3 else 1):
            raise ProjectionError(f"face '{letter}' is {f.shape}, expected ({n}, {n}, C) like the others")
        if f.dtype != dtype:
            raise ProjectionError(f"face '{letter}' is {f.dtype}, the others {dtype}")
        flat.append(np.ascontiguousarray(f, dtype=work).reshape(n * n, f.shape[2]))
    nc = flat[0].shape[1]
    h, w = remap.shape
    shape = (h, w, nc + (1 if coverage else 0))
    if out is None or work != dtype:
        out = np.empty(shape, work)
    elif out.shape != shape or out.dtype != work or not out.flags.c_contiguous:
        raise ProjectionError(f"out must be a contiguous {shape} {work} array, got {out.shape} {out.dtype}")
    cov_ch = nc if coverage else -1
    maps = (remap.base, remap.fx, remap.fy, remap.ex_ptr, remap.ex_idx, remap.ex_w, out)
    if remap.samples_per_pixel == 1:
        _sample1(tuple(flat), n, h, w, *maps, (cov_ch,) if coverage else (), tuple(range(nc)), 1.0 / 65536.0, 1.0)
    else:
        _sample_ss(tuple(flat), n, h, w, remap.samples_per_pixel, *maps, cov_ch, tuple(range(nc)), 1.0 / 65536.0, 1.0)
    if work != dtype:
        info = np.iinfo(dtype) if dtype.kind in "ui" else None
        if info is not None:
            if coverage:
                out[..., cov_ch] *= info.max  # full coverage is the type's opaque value
            np.rint(out, out=out)
            np.clip(out, info.min, info.max, out=out)  # only the appended coverage can exceed the data's range
        out = out.astype(dtype)
    return out
