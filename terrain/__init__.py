"""Terrain modules: heightfields, formats, generators, reduction, meshes, contours, milling, morph, sketch, erosion."""
from __future__ import annotations

from .errors import TerrainError, TerrainFormatError, TerrainParameterError
from .formats import FORMATS, HeightfieldInfo, read_heightfield, read_info, write_heightfield
from .generators import diamond_square, fbm, perlin, ridged
from .heightfield import Heightfield
from .sources import ERODERS, SOURCES, DiamondSquareSource, FbmSource, FileSource, RidgedSource

__all__ = [
    "Heightfield",
    "TerrainError",
    "TerrainFormatError",
    "TerrainParameterError",
    "FORMATS",
    "HeightfieldInfo",
    "read_heightfield",
    "write_heightfield",
    "read_info",
    "fbm",
    "ridged",
    "diamond_square",
    "perlin",
    "SOURCES",
    "ERODERS",
    "FbmSource",
    "RidgedSource",
    "DiamondSquareSource",
    "FileSource",
]

# Other terrain modules add their re-exports below (one block per module).
