"""The terrain package's error tree."""
from __future__ import annotations


class TerrainError(Exception):
    """Root of every error raised by ``terrain``."""


class TerrainFormatError(TerrainError):
    """A terrain file is truncated, foreign or cannot be written; ``path`` names it."""

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}")
        self.path = str(path)
        self.message = message

    def __reduce__(self):
        return (type(self), (self.path, self.message))
