"""The terrain package's error tree.

Every error carries the fields a user needs and pickles cleanly (``__reduce__``),
so it survives the trip back from a dask worker.
"""
from __future__ import annotations

__all__ = ["TerrainError", "TerrainFormatError", "TerrainParameterError", "FeatureFileError"]


class TerrainError(Exception):
    """Root of every error raised by ``terrain``."""

    #: Bad input: a farm task that raises it fails at once instead of being retried.
    retryable = False


class TerrainFormatError(TerrainError):
    """A terrain file is truncated, foreign or cannot be written; ``path`` names it."""

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}")
        self.path = str(path)
        self.message = message

    def __reduce__(self):
        return (type(self), (self.path, self.message))


class TerrainParameterError(TerrainError, ValueError):
    """A parameter of a terrain operation is out of range; ``name`` names it."""

    def __init__(self, name: str, message: str):
        super().__init__(f"{name}: {message}")
        self.name = str(name)
        self.message = message

    def __reduce__(self):
        return (type(self), (self.name, self.message))


class FeatureFileError(TerrainFormatError):
    """A vector feature file (GeoJSON, GeoPackage, Shapefile, GPX) is foreign, has no usable CRS or
    holds a geometry that cannot be drawn; ``path`` names it, the message says what was expected."""
