"""Noise addition (Watanabe 2004, §4.3): two strengths, one for the existing terrain and one for the noise.

The thesis computes, for grid point (i, j), ``h'(i, j) = noise(i, j)·noise_strength + a(i, j)``
where ``a`` averages the neighbours with weights 1/6 (edge neighbours) and
1/12 (corner neighbours), and the noise map is Perlin noise in −0.5 … 0.5.
Its text says that the smaller the strength of the existing terrain, the
flatter the terrain becomes, so here that strength scales the averaged terrain
about a datum (its lowest point unless given):

    h' = datum + terrain_strength · (a − datum) + noise_strength · noise

``terrain_strength = 1, noise_strength = 0`` is one pass of the 1/6–1/12
smoothing; ``noise_strength`` is in metres (the noise's full swing).

Example
-------
>>> import numpy as np
>>> h = np.full((33, 33), 100.0)
>>> out = add_noise(h, noise_strength=10.0, seed=4)
>>> bool(np.ptp(out) <= 10.0 + 1e-9), bool(np.ptp(out) > 1.0)
(True, True)
"""
from __future__ import annotations

import numpy as np

from ..errors import TerrainParameterError
from ..heightfield import Heightfield

__all__ = ["add_noise", "noise_map", "neighbour_average"]


def noise_map(shape: tuple[int, int], seed: int = 0, scale: float = 16.0, octaves: int = 6) -> np.ndarray:
    """Perlin fBm over the grid, normalised to −0.5 … 0.5 (the thesis' noise map)."""
    from ..generators import fbm  # the project's improved-Perlin fBm

    n = fbm(tuple(int(v) for v in shape), int(seed), octaves=int(octaves), scale=float(scale)).astype(np.float64)
    peak = float(np.abs(n).max())
    return n / (2.0 * peak) if peak > 0 else n


def neighbour_average(h: np.ndarray) -> np.ndarray:
    """a(i, j) = 1/6 · (edge neighbours) + 1/12 · (corner neighbours), edges replicated."""
    p = np.pad(np.asarray(h, np.float64), 1, mode="edge")
    edges = p[:-2, 1:-1] + p[2:, 1:-1] + p[1:-1, :-2] + p[1:-1, 2:]
    corners = p[:-2, :-2] + p[:-2, 2:] + p[2:, :-2] + p[2:, 2:]
    return edges / 6.0 + corners / 12.0


def add_noise(surface, noise_strength: float, terrain_strength: float = 1.0, seed: int = 0,
              scale: float = 16.0, octaves: int = 6, datum: float | None = None):
    """Add Perlin noise to a terrain with the thesis' two strengths.

    Parameters
    ----------
    surface : ndarray or Heightfield
    noise_strength : float
        Metres: the noise map (−0.5 … 0.5) is multiplied by this.
    terrain_strength : float
        How strongly the existing terrain counts (≥ 0); smaller is flatter.
    seed, scale, octaves
        The noise: its seed, its largest feature size in grid cells, its octaves.
    datum : float, optional
        Height that ``terrain_strength`` scales about; default the lowest point.
    """
    if not noise_strength >= 0:
        raise TerrainParameterError("noise_strength", f"must be ≥ 0 metres, got {noise_strength}")
    if not terrain_strength >= 0:
        raise TerrainParameterError("terrain_strength", f"must be ≥ 0, got {terrain_strength}")
    if not scale > 0:
        raise TerrainParameterError("scale", f"must be a positive size in grid cells, got {scale}")
    hf = surface if isinstance(surface, Heightfield) else None
    h = np.asarray(hf.heights if hf is not None else surface, np.float64)
    base = float(h.min()) if datum is None else float(datum)
    noise = noise_map(h.shape, seed, scale, octaves)
    out = base + terrain_strength * (neighbour_average(h) - base) + noise_strength * noise
    if hf is not None:
        return hf.with_heights(out.astype(np.float32))
    return out.astype(np.result_type(np.asarray(surface).dtype, np.float32), copy=False)
