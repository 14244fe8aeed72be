"""Procedural heightfields: improved Perlin fBm, ridged multifractal, diamond-square.

All are seeded and deterministic (same arguments, same array, on any run).
Arrays are ``[y, x]`` with row 0 the southern edge. ``scale`` is the feature
size in grid cells: the wavelength of the first (largest) octave. Each further
octave multiplies the frequency by ``lacunarity`` and the amplitude by ``gain``.

The noise is Ken Perlin's *improved* noise (2002): a 256-entry permutation
from the seed, the quintic fade 6t⁵ − 15t⁴ + 10t³, and 8 gradient directions
(the 2-D analogue of his 12 edge gradients). It is 0 at every lattice point.
The kernels are numba (``parallel``, ``cache=True``).

Example
-------
>>> z = fbm(65, seed=1, octaves=4, scale=16.0)
>>> z.shape, z.dtype
((65, 65), dtype('float32'))
>>> bool((fbm(65, seed=1, octaves=4, scale=16.0) == z).all())
True
"""
from __future__ import annotations

import math

import numba
import numpy as np

from .errors import TerrainParameterError

__all__ = ["perlin", "fbm", "ridged", "diamond_square", "permutation"]

# 8 gradient directions: the 4 axes and the 4 diagonals
_GX = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 0.0, 0.0])
_GY = np.array([1.0, 1.0, -1.0, -1.0, 0.0, 0.0, 1.0, -1.0])


def permutation(seed: int) -> np.ndarray:
    """The doubled (512-entry) permutation table for ``seed``."""
    p = np.random.default_rng(_seed(seed)).permutation(256).astype(np.int64)
    return np.concatenate([p, p])


def _seed(seed) -> int:
    try:
        s = int(seed)
    except (TypeError, ValueError):
        raise TerrainParameterError("seed", f"expected an integer, got {seed!r}") from None
    if s < 0:
        raise TerrainParameterError("seed", f"must be ≥ 0, got {s}")
    return s


@numba.njit(cache=True, inline="always")
def _fade(t):
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


@numba.njit(cache=True, inline="always")
def _noise(x, y, perm, gx, gy):
    xf = math.floor(x)
    yf = math.floor(y)
    xi = int(xf) & 255
    yi = int(yf) & 255
    x -= xf
    y -= yf
    u = _fade(x)
    v = _fade(y)
    aa = perm[perm[xi] + yi] & 7
    ab = perm[perm[xi] + yi + 1] & 7
    ba = perm[perm[xi + 1] + yi] & 7
    bb = perm[perm[xi + 1] + yi + 1] & 7
    n00 = gx[aa] * x + gy[aa] * y
    n10 = gx[ba] * (x - 1.0) + gy[ba] * y
    n01 = gx[ab] * x + gy[ab] * (y - 1.0)
    n11 = gx[bb] * (x - 1.0) + gy[bb] * (y - 1.0)
    nx0 = n00 + u * (n10 - n00)
    nx1 = n01 + u * (n11 - n01)
    return nx0 + v * (nx1 - nx0)


@numba.njit(cache=True, parallel=True)
def _perlin_points(xs, ys, perm, gx, gy):
    out = np.empty(xs.size)
    for k in numba.prange(xs.size):
        out[k] = _noise(xs[k], ys[k], perm, gx, gy)
    return out


@numba.njit(cache=True, parallel=True)
def _octaves_kernel(ny, nx, perm, gx, gy, freq0, lacunarity, gain, offsets, ridged, offset, ridge_gain):
    out = np.empty((ny, nx), np.float32)
    octaves = offsets.shape[0]
    for j in numba.prange(ny):
        for i in range(nx):
            total = 0.0
            freq = freq0
            amp = 1.0
            weight = 1.0
            for o in range(octaves):
                n = _noise(i * freq + offsets[o, 0], j * freq + offsets[o, 1], perm, gx, gy)
                if ridged:
                    s = offset - abs(n)
                    s = s * s * weight
                    weight = min(max(s * ridge_gain, 0.0), 1.0)
                    total += s * amp
                else:
                    total += n * amp
                freq *= lacunarity
                amp *= gain
            out[j, i] = total
    return out


def _shape(shape) -> tuple[int, int]:
    if isinstance(shape, (int, np.integer)):
        shape = (int(shape), int(shape))
    try:
        ny, nx = (int(s) for s in shape)
    except (TypeError, ValueError):
        raise TerrainParameterError("shape", f"expected an int or (rows, columns), got {shape!r}") from None
    if ny < 2 or nx < 2:
        raise TerrainParameterError("shape", f"need at least 2×2 points, got {ny}×{nx}")
    return ny, nx


def _check(octaves: int, lacunarity: float, gain: float, scale: float) -> None:
    if int(octaves) != octaves or not 1 <= octaves <= 32:
        raise TerrainParameterError("octaves", f"expected an integer 1..32, got {octaves!r}")
    if not lacunarity > 1.0:
        raise TerrainParameterError("lacunarity", f"must be > 1, got {lacunarity!r}")
    if not 0.0 < gain < 1.5:
        raise TerrainParameterError("gain", f"must be in (0, 1.5), got {gain!r}")
    if not scale > 0:
        raise TerrainParameterError("scale", f"must be a positive feature size in cells, got {scale!r}")


def _octave_offsets(seed: int, octaves: int) -> np.ndarray:
    # decorrelate octaves (their lattices would otherwise line up at the origin)
    rng = np.random.default_rng([_seed(seed), 1])
    return rng.uniform(0.0, 256.0, size=(int(octaves), 2))


def perlin(x: np.ndarray, y: np.ndarray, seed: int = 0) -> np.ndarray:
    """One octave of improved Perlin noise at points (x, y) in lattice units; about −1..1.

    Example
    -------
    >>> float(perlin(np.array([3.0]), np.array([7.0]), seed=2)[0])  # 0 on the lattice
    0.0
    """
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    x, y = np.broadcast_arrays(x, y)
    out = _perlin_points(np.ascontiguousarray(x).ravel(), np.ascontiguousarray(y).ravel(), permutation(seed), _GX, _GY)
    return out.reshape(x.shape)


def fbm(shape, seed: int = 0, *, octaves: int = 8, lacunarity: float = 2.0, gain: float = 0.5, scale: float = 64.0) -> np.ndarray:
    """Fractional Brownian motion: a sum of ``octaves`` improved-Perlin octaves.

    Returns float32 ``[y, x]`` of ``shape`` (an int means square), divided by the
    sum of the amplitudes so it stays within about −1..1. Grid point (i, j) samples
    the noise at (i, j)/scale.

    Example
    -------
    >>> fbm((33, 65), seed=3, scale=8.0).shape
    (33, 65)
    """
    ny, nx = _shape(shape)
    _check(octaves, lacunarity, gain, scale)
    norm = sum(gain**o for o in range(int(octaves)))
    out = _octaves_kernel(ny, nx, permutation(seed), _GX, _GY, 1.0 / scale, float(lacunarity), float(gain),
                          _octave_offsets(seed, octaves), False, 0.0, 0.0)
    out /= np.float32(norm)
    return out


def ridged(
    shape,
    seed: int = 0,
    *,
    octaves: int = 8,
    lacunarity: float = 2.0,
    gain: float = 0.5,
    scale: float = 64.0,
    offset: float = 1.0,
    ridge_gain: float = 2.0,
) -> np.ndarray:
    """Musgrave's ridged multifractal: octaves of (offset − |noise|)², each weighted by the last.

    ``gain`` is the amplitude factor per octave (Musgrave's lacunarity^−H);
    ``ridge_gain`` how strongly a high ridge lets the next octave through. Returns
    float32, ≥ 0, divided by the sum of the amplitudes (about 0..1 for offset 1).

    Example
    -------
    >>> bool(ridged(33, seed=1, scale=8.0).min() >= 0)
    True
    """
    ny, nx = _shape(shape)
    _check(octaves, lacunarity, gain, scale)
    norm = sum(gain**o for o in range(int(octaves)))
    out = _octaves_kernel(ny, nx, permutation(seed), _GX, _GY, 1.0 / scale, float(lacunarity), float(gain),
                          _octave_offsets(seed, octaves), True, float(offset), float(ridge_gain))
    out /= np.float32(norm)
    return out


def diamond_square(shape, seed: int = 0, *, gain: float = 0.5) -> np.ndarray:
    """Diamond-square midpoint displacement (Fournier, Fussell & Carpenter 1982).

    Works on the smallest 2ⁿ + 1 square grid that holds ``shape`` and returns its
    south-west corner. Corners start uniform in −1..1; each halving of the step
    displaces new points by uniform noise whose amplitude is multiplied by ``gain``
    (2^−H for roughness H). Edge points average the 3 neighbours they have.
    Vectorised per level with numpy. Returns float32.

    Example
    -------
    >>> diamond_square(17, seed=4).shape
    (17, 17)
    """
    ny, nx = _shape(shape)
    if not 0.0 < gain < 1.5:
        raise TerrainParameterError("gain", f"must be in (0, 1.5), got {gain!r}")
    n = 1
    while n + 1 < max(ny, nx):
        n *= 2
    size = n + 1
    rng = np.random.default_rng([_seed(seed), 2])
    h = np.zeros((size, size))
    h[::n, ::n] = rng.uniform(-1.0, 1.0, (2, 2))
    step, amp = n, 1.0
    while step > 1:
        half = step // 2
        amp *= gain
        c = h[::step, ::step]
        # diamond: centre of each square = mean of its 4 corners
        m = c.shape[0] - 1
        h[half::step, half::step] = 0.25 * (c[:-1, :-1] + c[1:, :-1] + c[:-1, 1:] + c[1:, 1:]) + rng.uniform(-amp, amp, (m, m))
        # square: edge midpoints = mean of the up-to-4 points half a step away
        g = h[::half, ::half]
        k = g.shape[0]
        pad = np.full((k + 2, k + 2), np.nan)
        pad[1:-1, 1:-1] = g
        nb = np.stack([pad[:-2, 1:-1], pad[2:, 1:-1], pad[1:-1, :-2], pad[1:-1, 2:]])
        count = np.sum(~np.isnan(nb), axis=0)
        mean = np.nansum(nb, axis=0) / np.maximum(count, 1)
        rr, cc = np.indices((k, k))
        sel = (rr + cc) % 2 == 1
        g[sel] = mean[sel] + rng.uniform(-amp, amp, int(sel.sum()))
        h[::half, ::half] = g
        step = half
    return h[:ny, :nx].astype(np.float32)
