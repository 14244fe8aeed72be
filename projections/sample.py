"""Apply a :class:`~projections.remap.Remap` to one frame's faces (numba, parallel over rows).

Data stays in its own type: float32 in, float32 out (float64 likewise), never
clamped. Float32 frames (and 8/16-bit integers, converted to float32 first) are
blended as two lerps ``a + t·(b − a)`` on 4-channel vectors: exact for flat
data (b − a = 0), so flat regions stay exactly flat without float64; float64
frames as a float64 weighted sum. Samples whose taps cross face edges (tap
lists) are summed in float64 and rounded once. Integer data is rounded back to
its type (16-bit: within 1 of the exactly rounded blend).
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


@intrinsic
def _lerp_px(typingctx, face, p, n, tx, ty, out, o, chans):
    """``out.flat[o : o + C]`` = the bilinear blend of face pixels p, p + 1, p + n, p + n + 1 (float32, C =
    ``len(chans)`` channels), as two lerps ``a + t·(b − a)`` on 4-channel vectors: exact for flat data (b − a = 0)
    and 4 channels to an instruction (numba alone emits scalar code: this is 35 % less CPU for RGB).
    Reads up to 3 floats past the last channel of pixel p + n + 1 (the caller keeps p off the face's end).
    Returns whether a result is NaN, which an infinity among the taps gives (inf − inf): the caller then
    blends those taps as a weighted sum, which keeps the infinity."""
    nc = len(chans)
    sig = types.boolean(face, p, n, tx, ty, out, o, chans)

    def codegen(context, builder, signature, args):
        fa = context.make_array(signature.args[0])(context, builder, args[0])
        oa = context.make_array(signature.args[5])(context, builder, args[5])
        a = signature.args
        p_, n_, o_ = (context.cast(builder, args[k], a[k], types.int64) for k in (1, 2, 6))
        tx_, ty_ = (context.cast(builder, args[k], a[k], types.float32) for k in (3, 4))
        i32, i64 = ir.IntType(32), ir.IntType(64)
        v4 = ir.VectorType(ir.FloatType(), 4)
        fl = ("contract",)

        def splat(x):
            v = builder.insert_element(ir.Constant(v4, ir.Undefined), x, i32(0))
            return builder.shuffle_vector(v, ir.Constant(v4, ir.Undefined), ir.Constant(ir.VectorType(i32, 4), [0] * 4))

        def load(pixel, c0):
            ptr = builder.gep(fa.data, [builder.add(builder.mul(pixel, i64(nc)), i64(c0))])
            return builder.load(builder.bitcast(ptr, v4.as_pointer()), align=4)

        def lerp(a, b, t):
            return builder.fadd(a, builder.fmul(t, builder.fsub(b, a, flags=fl), flags=fl), flags=fl)

        vx, vy = splat(tx_), splat(ty_)
        p1, pn = builder.add(p_, i64(1)), builder.add(p_, n_)
        pn1 = builder.add(pn, i64(1))
        nan = ir.Constant(ir.IntType(1), 0)
        for c0 in range(0, nc, 4):
            r = lerp(lerp(load(p_, c0), load(p1, c0), vx), lerp(load(pn, c0), load(pn1, c0), vx), vy)
            for k in range(min(4, nc - c0)):
                e = builder.extract_element(r, i32(k))
                builder.store(e, builder.gep(oa.data, [builder.add(o_, i64(c0 + k))]), align=4)
                nan = builder.or_(nan, builder.fcmp_unordered("uno", e, e))
        return nan

    return sig, codegen


@numba.njit(cache=True, inline="always", fastmath=_FM)
def _bilerp(face, p, n, c, w00, w01, w10, w11):
    # The weighted sum, for infinities (inf next to inf or to a finite value stays inf; a lerp gives NaN).
    # The remap keeps every weight > 0, so 0·inf never happens either.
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
def _taps_set(faces, t0, t1, ex_idx, ex_w, out, i, j, nc):
    """``out[i, j]`` = the tap list's blend, summed in float64 and rounded once (flat data stays flat)."""
    for c in range(nc):
        acc = 0.0
        for t in range(t0, t1):
            g = ex_idx[t]
            acc += ex_w[t] * faces[g >> SLOT_SHIFT][g & OFFSET_MASK, c]
        out[i, j, c] = acc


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
def _sample1_f32(faces, n, out_h, out_w, base, fx, fy, ex_ptr, ex_idx, ex_w, out, cov, chans, inv_q, last):
    # One sample per pixel, float32: each pixel's channels blended as vectors by _lerp_px, written straight
    # through. ``chans`` is a tuple whose length, part of its type, is the channel count, and ``cov`` () or
    # (coverage channel,): both known at compile time, so the loop carries no test for them. ``last``: the
    # last top-left offset _lerp_px may read from (beyond it, the weighted sum).
    nc = len(chans)
    with_cov = len(cov) > 0
    cov_ch = cov[0] if with_cov else 0
    nout = out.shape[2]
    ahead = _AHEAD * n
    ahead_end = n * n - ahead
    for i in numba.prange(out_h):
        for j in range(out_w):
            k = i * out_w + j
            b = base[k]
            if b >= 0:
                face = faces[b >> SLOT_SHIFT]
                p = b & OFFSET_MASK
                if p < ahead_end:
                    _prefetch(face, p + ahead)
                if p >= ahead:
                    _prefetch(face, p - ahead)
                tx = np.float32(fx[k]) * inv_q
                ty = np.float32(fy[k]) * inv_q
                if p > last or _lerp_px(face, p, n, tx, ty, out, k * nout, chans):
                    w00, w01 = (1.0 - tx) * (1.0 - ty), tx * (1.0 - ty)
                    w10, w11 = (1.0 - tx) * ty, tx * ty
                    for c in range(nc):
                        out[i, j, c] = _bilerp(face, p, n, c, w00, w01, w10, w11)
                if with_cov:
                    out[i, j, cov_ch] = 1.0
            else:
                for c in range(nout):
                    out[i, j, c] = 0.0
                if b <= -2:
                    e = -2 - b
                    _taps_set(faces, ex_ptr[e], ex_ptr[e + 1], ex_idx, ex_w, out, i, j, nc)
                    if with_cov and ex_ptr[e + 1] > ex_ptr[e]:
                        out[i, j, cov_ch] = 1.0


@numba.njit(parallel=True, cache=True, fastmath=_FM)
def _sample1(faces, n, out_h, out_w, base, fx, fy, ex_ptr, ex_idx, ex_w, out, cov, chans, inv_q, one):
    # One sample per pixel, float64 data: the weighted sum, rounded once into the output.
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
                    _taps_set(faces, ex_ptr[e], ex_ptr[e + 1], ex_idx, ex_w, out, i, j, nc)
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
        # (reading 8/16-bit faces directly, converting in registers, was measured 10 % slower than this copy)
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
    if remap.samples_per_pixel == 1 and work == np.float32:
        # _lerp_px reads up to 3 floats past pixel p + n + 1: top-left offsets beyond ``last`` take the scalar path
        last = n * n - n - 2 - (-(-3 // nc))
        _sample1_f32(tuple(flat), n, h, w, *maps, (cov_ch,) if coverage else (), tuple(range(nc)),
                     np.float32(1.0 / 65536.0), last)
    elif remap.samples_per_pixel == 1:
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
