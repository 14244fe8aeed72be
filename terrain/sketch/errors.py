"""Errors of the sketch package (under :class:`terrain.errors.TerrainError`)."""
from __future__ import annotations

from ..errors import TerrainError

__all__ = ["SketchError"]


class SketchError(TerrainError):
    """A stroke file or a stroke cannot be used; ``path``, ``line`` and ``stroke`` say where.

    Example
    -------
    >>> str(SketchError("expected a list of points", path="s.yaml", line=4, stroke=1))
    's.yaml:4: stroke 1: expected a list of points'
    """

    def __init__(self, message: str, path: str | None = None, line: int | None = None, stroke: int | None = None):
        self.message = message
        self.path = None if path is None else str(path)
        self.line = line
        self.stroke = stroke
        where = ""
        if self.path is not None:
            where = f"{self.path}:{line}: " if line is not None else f"{self.path}: "
        if stroke is not None:
            where += f"stroke {stroke}: "
        super().__init__(where + message)

    def __reduce__(self):
        return (type(self), (self.message, self.path, self.line, self.stroke))
