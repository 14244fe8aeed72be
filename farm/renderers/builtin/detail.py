"""Render-time sub-cell detail (``render: {detail: {...}}``): the settings and their packed parameters.

Light on purpose (no numba), so ``farm validate`` checks them cheaply; the
kernels are in :mod:`.accel` (``trace_detail``, ``detail_height``,
``detail_normal``).

The displaced surface is S(x, y) = B(x, y) + m(x, y) · Σₖ aₖ wₖ nₖ(x, y):

- B the bilinear patch of the grid (what the renderer shows without detail);
- nₖ value noise in [-1, 1] (smoothstep-interpolated, hashed lattice) of
  wavelength λₖ = λ₀ / 2ᵏ at world position (x, y) in metres — fixed to the
  ground, so the same on every cube face and in every frame (no swimming);
  λ₀ defaults to half the grid spacing, so every octave lies below it;
- aₖ = amplitude · roughnessᵏ;
- m the material factor, bilinear between its values at the cell's corners (so
  continuous): ``grass`` on gentle ground, ``rock`` on slopes above the
  renderer's ``rock_slope``, ``snow`` above its snow line, times a slope factor
  (½ on flat ground, 1 at the rock slope), from each grid point's normal and height;
- wₖ the distance fade: an octave fades out as the pixel footprint f (distance ×
  radians per pixel) grows from λₖ/8 to λₖ/3 (no octave finer than three pixels
  is drawn, so distant views do not alias; beyond the distance where the first
  octave is gone the plain caster walks the bilinear patch). A camera without a
  pixel angle (0) keeps every octave.

The maximum mip-map stays exact: every node's bound grows by the most the
displacement can add at the distance the ray enters it (``reach``), a cell is
refined only where the ray comes within its own reach (its corners' m) of the
patch, and there by steps no longer than the surface's Lipschitz bound allows
— but at least a quarter of the finest octave drawn, so a dip narrower than
that can be stepped over — and the crossing is then found on S by regula falsi.

Shadow rays see the undisplaced (bilinear) surface, from the point on or above
it under the hit: the detail casts no shadows of its own; it shades through its
normal (a facet turned from the sun is dark) and darkens its crevices a little.

Example
-------
>>> d = Detail(amplitude=2.0)
>>> d.validate()
[]
>>> round(d.reach(), 3)       # 2 m · (1 + ½ + ¼) · the largest material factor
3.5
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Detail", "MAGIC", "BLOCK", "detail_block"]

#: the packed block's first value: a P without it (built by hand) has no detail and no clouds
MAGIC = 17371.5
# indices into the block (the last BLOCK values of P)
D_AMP, D_WAVE, D_OCT, D_GAIN, D_ROCK, D_GRASS, D_SNOW, D_REACH, D_SEED = 1, 2, 3, 4, 5, 6, 7, 8, 9
C_COVER, C_HEIGHT, C_DENS, C_SCALE, C_OX, C_OY, C_SHADOWS, C_OCT, C_SEED, C_SOFT, C_ALBEDO = (
    11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21)
BLOCK = 24


@dataclass(frozen=True)
class Detail:
    """Fractal displacement added to the terrain at render time, below the grid spacing."""

    amplitude: float = field(default=2.0, metadata={"doc": "metres of displacement of the largest octave on rock (each finer octave is roughness times as high)"})
    wavelength: float | None = field(default=None, metadata={"doc": "wavelength in metres of the largest octave; null: half the grid spacing"})
    octaves: int = field(default=3, metadata={"doc": "number of octaves (each half the wavelength of the one before)"})
    roughness: float = field(default=0.5, metadata={"doc": "amplitude ratio of one octave to the one before (0 to 1)"})
    rock: float = field(default=1.0, metadata={"doc": "amplitude factor on rock (slopes steeper than rock_slope)"})
    grass: float = field(default=0.35, metadata={"doc": "amplitude factor on gentle ground"})
    snow: float = field(default=0.15, metadata={"doc": "amplitude factor on snow (above the snow line)"})
    seed: int = field(default=0, metadata={"doc": "selects another noise pattern"})

    def validate(self) -> list[tuple[str, str]]:
        problems = []
        if not (isinstance(self.amplitude, (int, float)) and 0.0 <= self.amplitude <= 1e4):
            problems.append(("amplitude", f"expected 0 to 10000 metres, got {self.amplitude!r}"))
        if self.wavelength is not None and not (isinstance(self.wavelength, (int, float)) and self.wavelength > 0):
            problems.append(("wavelength", f"expected a positive length in metres or null, got {self.wavelength!r}"))
        if not (isinstance(self.octaves, int) and 1 <= self.octaves <= 8):
            problems.append(("octaves", f"expected 1 to 8 octaves, got {self.octaves!r}"))
        if not (isinstance(self.roughness, (int, float)) and 0.0 < self.roughness <= 1.0):
            problems.append(("roughness", f"expected a ratio above 0 and at most 1, got {self.roughness!r}"))
        for name in ("rock", "grass", "snow"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v <= 10.0):
                problems.append((name, f"expected a factor 0 to 10, got {v!r}"))
        if not isinstance(self.seed, int):
            problems.append(("seed", f"expected a whole number, got {self.seed!r}"))
        return problems

    def reach(self) -> float:
        """The most the displacement can raise or lower the bilinear surface (metres)."""
        octaves = sum(self.roughness ** k for k in range(self.octaves))
        return float(self.amplitude * octaves * max(self.rock, self.grass, self.snow))


def detail_block(detail: Detail | None, clouds, spacing: float, offset: tuple[float, float]) -> np.ndarray:
    """The packed detail and cloud parameters appended to the renderer's P (BLOCK float64 values).

    ``clouds`` a :class:`.clouds.Clouds` or None; ``offset`` the cloud deck's position this frame (metres).
    """
    b = np.zeros(BLOCK, np.float64)
    b[0] = MAGIC
    if detail is not None and detail.amplitude > 0.0:
        b[D_AMP] = detail.amplitude
        b[D_WAVE] = detail.wavelength if detail.wavelength is not None else 0.5 * spacing
        b[D_OCT] = detail.octaves
        b[D_GAIN] = detail.roughness
        b[D_ROCK], b[D_GRASS], b[D_SNOW] = detail.rock, detail.grass, detail.snow
        b[D_REACH] = detail.reach()
        b[D_SEED] = detail.seed
    if clouds is not None and clouds.coverage > 0.0:
        b[C_COVER] = clouds.coverage
        b[C_HEIGHT] = clouds.height
        b[C_DENS] = clouds.density
        b[C_SCALE] = clouds.scale
        b[C_OX], b[C_OY] = offset
        b[C_SHADOWS] = float(clouds.shadows)
        b[C_OCT] = clouds.octaves
        b[C_SEED] = clouds.seed
        b[C_SOFT] = clouds.softness
        b[C_ALBEDO] = clouds.albedo
    return b
