"""Terrain modules: heightfields, formats, generators, reduction, meshes, contours, milling, morph, sketch, erosion."""
from __future__ import annotations

from .errors import TerrainError, TerrainFormatError
from .heightfield import Heightfield

__all__ = ["Heightfield", "TerrainError", "TerrainFormatError"]
