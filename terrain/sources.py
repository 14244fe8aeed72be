"""Terrain sources for the job spec's ``terrain:`` section.

``terrain: {fbm: {seed: 3, size: 513}}`` picks ``SOURCES["fbm"]`` (listed in
:mod:`terrain.manifest`) and builds it with the loader in ``jobs.schema`` from
these frozen dataclasses (each field's
``metadata["doc"]`` is its reference text). A source's ``build(mu)`` returns a
:class:`~terrain.heightfield.Heightfield` in metres.

Generated terrains span ``size`` × ``rows`` grid points ``cell`` metres apart,
and are scaled so the lowest point is at ``base`` and the highest at
``base + height``. ``scale`` is the feature size in metres: the wavelength of
the first (largest) octave. The classes import no numba: the noise kernels
(:mod:`terrain.generators`) load when a terrain is built.

Example
-------
>>> hf = FbmSource(seed=1, size=65, cell=30.0, height=500.0).build()
>>> hf.shape, round(hf.height_range()[1] - hf.height_range()[0])
((65, 65), 500)
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from .heightfield import Heightfield
from .manifest import ERODERS, SOURCES  # the names live in the manifest; kept here for old imports

__all__ = ["SOURCES", "ERODERS", "FbmSource", "RidgedSource", "DiamondSquareSource", "FileSource"]


def _normalise(z: np.ndarray, height: float, base: float) -> np.ndarray:
    z = z.astype(np.float64)
    lo, hi = float(z.min()), float(z.max())
    span = hi - lo if hi > lo else 1.0
    return (base + (z - lo) * (height / span)).astype(np.float32)


def _grid_problems(src) -> list[tuple[str, str]]:
    out = []
    if getattr(src, "seed", 0) < 0:
        out.append(("seed", f"must be ≥ 0, got {src.seed}"))
    if src.size < 2 or src.size > 65536:
        out.append(("size", f"expected 2..65536 grid points, got {src.size}"))
    if src.rows is not None and (src.rows < 2 or src.rows > 65536):
        out.append(("rows", f"expected 2..65536 grid points, got {src.rows}"))
    if not src.cell > 0:
        out.append(("cell", f"must be positive (metres), got {src.cell}"))
    if not src.height >= 0:
        out.append(("height", f"must be ≥ 0 (metres), got {src.height}"))
    return out


def _octave_problems(src) -> list[tuple[str, str]]:
    out = []
    if not 1 <= src.octaves <= 32:
        out.append(("octaves", f"expected 1..32, got {src.octaves}"))
    if not src.lacunarity > 1:
        out.append(("lacunarity", f"must be > 1, got {src.lacunarity}"))
    if not 0 < src.gain < 1.5:
        out.append(("gain", f"must be in (0, 1.5), got {src.gain}"))
    if not src.scale > 0:
        out.append(("scale", f"must be a positive feature size in metres, got {src.scale}"))
    return out


_SEED = {"doc": "Random seed; the same seed and settings always give the same terrain."}
_SIZE = {"doc": "Grid points along x (columns); 257 = Terragen's default 256 cells."}
_ROWS = {"doc": "Grid points along y (rows); default: the same as size (square)."}
_CELL = {"doc": "Grid spacing in metres (Terragen's default terrain unit is 30 m)."}
_HEIGHT = {"doc": "Peak-to-trough relief in metres: the highest point is base + height."}
_BASE = {"doc": "Altitude of the lowest point in metres."}
_OCT = {"doc": "Number of noise octaves summed; each adds detail at a finer scale."}
_LAC = {"doc": "Frequency factor from one octave to the next."}
_GAIN = {"doc": "Amplitude factor from one octave to the next (persistence); lower is smoother."}
_SCALE = {"doc": "Feature size in metres: the wavelength of the first, largest octave."}


@dataclass(frozen=True)
class _GridSource:
    """The grid every generated terrain shares (not a source itself)."""

    per_frame: ClassVar[bool] = False
    seed: int = field(default=0, metadata=_SEED)
    size: int = field(default=257, metadata=_SIZE)
    rows: int | None = field(default=None, metadata=_ROWS)
    cell: float = field(default=30.0, metadata=_CELL)
    height: float = field(default=1000.0, metadata=_HEIGHT)
    base: float = field(default=0.0, metadata=_BASE)

    def shape(self) -> tuple[int, int]:
        return (self.rows or self.size, self.size)

    def _heightfield(self, z: np.ndarray, name: str) -> Heightfield:
        return Heightfield(_normalise(z, self.height, self.base), self.cell, metadata={"source": name})


@dataclass(frozen=True)
class _OctaveSource(_GridSource):
    """A grid plus the octave controls of the fractal noises (not a source itself)."""

    octaves: int = field(default=8, metadata=_OCT)
    lacunarity: float = field(default=2.0, metadata=_LAC)
    gain: float = field(default=0.5, metadata=_GAIN)
    scale: float = field(default=3000.0, metadata=_SCALE)

    def validate(self) -> list[tuple[str, str]]:
        return _grid_problems(self) + _octave_problems(self)


@dataclass(frozen=True)
class FbmSource(_OctaveSource):
    """Improved-Perlin fractional Brownian motion (rolling hills to rugged mountains)."""

    def build(self, mu: float | None = None) -> Heightfield:
        from . import generators

        z = generators.fbm(self.shape(), self.seed, octaves=self.octaves, lacunarity=self.lacunarity,
                           gain=self.gain, scale=self.scale / self.cell)
        return self._heightfield(z, "fbm")


@dataclass(frozen=True)
class RidgedSource(_OctaveSource):
    """Musgrave's ridged multifractal: sharp ridges and smooth valleys."""

    offset: float = field(default=1.0, metadata={"doc": "Ridge offset: the signal of an octave is (offset − |noise|)²."})
    ridge_gain: float = field(default=2.0, metadata={"doc": "How strongly a high ridge lets the next octave's detail through."})

    def validate(self) -> list[tuple[str, str]]:
        out = super().validate()
        if not self.ridge_gain >= 0:
            out.append(("ridge_gain", f"must be ≥ 0, got {self.ridge_gain}"))
        return out

    def build(self, mu: float | None = None) -> Heightfield:
        from . import generators

        z = generators.ridged(self.shape(), self.seed, octaves=self.octaves, lacunarity=self.lacunarity,
                              gain=self.gain, scale=self.scale / self.cell, offset=self.offset, ridge_gain=self.ridge_gain)
        return self._heightfield(z, "ridged")


@dataclass(frozen=True)
class DiamondSquareSource(_GridSource):
    """Diamond-square midpoint displacement (the classic plasma fractal)."""

    gain: float = field(default=0.5, metadata={"doc": "Displacement factor per halving of the step (2^−H for roughness H); lower is smoother."})

    def validate(self) -> list[tuple[str, str]]:
        out = _grid_problems(self)
        if not 0 < self.gain < 1.5:
            out.append(("gain", f"must be in (0, 1.5), got {self.gain}"))
        return out

    def build(self, mu: float | None = None) -> Heightfield:
        from . import generators

        return self._heightfield(generators.diamond_square(self.shape(), self.seed, gain=self.gain), "diamond_square")


@dataclass(frozen=True)
class FileSource:
    """A heightfield file: .ter, .exr, .png, .tif, .asc, .r16, .xyz (chosen by extension)."""

    per_frame: ClassVar[bool] = False
    path: str = field(metadata={"path": True, "doc": "The heightfield file, relative to the spec file; format by extension."})
    spacing: float | None = field(default=None, metadata={"doc": "Grid spacing in metres, overriding what the file says."})
    height_range: tuple[float, float] | None = field(
        default=None, metadata={"doc": "Lowest and highest height in metres for 16-bit images/.r16 that do not record it."}
    )

    def validate(self) -> list[tuple[str, str]]:
        from .errors import TerrainFormatError
        from .formats import format_for, probe_heightfield

        if not self.path:
            return [("path", "a heightfield file is required")]
        out = []
        try:
            format_for(self.path)
        except TerrainFormatError as exc:
            out.append(("path", exc.message))
        else:
            if not os.path.isfile(self.path):
                out.append(("path", f"no such file: {self.path}"))
            else:
                try:  # the header as every reader checks it (truncated, foreign, claims beyond the file's size)
                    probe_heightfield(self.path)
                except TerrainFormatError as exc:
                    out.append(("path", str(exc)))
        if self.spacing is not None and not self.spacing > 0:
            out.append(("spacing", f"must be positive (metres), got {self.spacing}"))
        if self.height_range is not None and not self.height_range[1] >= self.height_range[0]:
            out.append(("height_range", f"expected [lowest, highest], got {list(self.height_range)}"))
        return out

    def inputs(self) -> tuple[str, ...]:
        """The files the build reads (the planner makes them task inputs)."""
        side = self.path + ".json"
        return (self.path, side) if os.path.exists(side) else (self.path,)

    def spacing_hint(self) -> float | None:
        """The grid spacing in metres (from ``spacing`` or the file's header), or None if unreadable."""
        if self.spacing is not None:
            return float(self.spacing)
        from .errors import TerrainError
        from .formats import read_info

        try:
            return read_info(self.path).spacing
        except (TerrainError, OSError):
            return None

    def build(self, mu: float | None = None) -> Heightfield:
        import inspect

        from .formats import format_for, read_heightfield

        options: dict = {}
        if self.spacing is not None:
            options["spacing"] = self.spacing
        if self.height_range is not None and "height_range" in inspect.signature(format_for(self.path).read).parameters:
            options["height_range"] = tuple(self.height_range)
        hf = read_heightfield(self.path, **options)
        if hf.origin != (0.0, 0.0):
            # Job positions are metres from grid point (0, 0) (docs/conventions.md), also for georeferenced
            # files; the file's own origin is kept in the metadata.
            hf = Heightfield(hf.heights, hf.spacing, (0.0, 0.0), hf.nodata,
                             {**hf.metadata, "file_origin": list(hf.origin)})
        return hf
