"""What a projection is: a name, a rig, a pixel → direction function and the geometry of an assembly."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable


@dataclass(frozen=True)
class Geometry:
    """One output's geometry, as the map builder needs it.

    ``shape`` is (height, width); ``params`` the floats the direction function reads
    (as a float64 array, in this order); ``what`` names the output in messages
    ("a 180 degree fisheye tilted 0 degrees").
    """

    shape: tuple[int, int]
    params: tuple[float, ...]
    what: str

    @property
    def size(self) -> tuple[int, int]:
        """(width, height), as tasks' ``expect`` says it."""
        return (self.shape[1], self.shape[0])


@dataclass(frozen=True)
class Projection:
    """One registered projection (see ``projections.proj``).

    ``direction(row, col, params) -> (inside, x, y, z)``: a plain Python function of
    ``math`` only (numba compiles it): ``row``, ``col`` are continuous output coordinates
    (pixel (i, j)'s centre is (i + 0.5, j + 0.5)), ``params`` a float64 array,
    ``inside`` 1.0 for a pixel that sees the scene or 0.0 for one outside the image (beyond a
    dome's circle); (x, y, z) a rig-local direction (x right, y up, z forward), any length.
    ``geometry(assembly)`` raises ``ProjectionParameterError`` for a bad one.
    ``outside`` says whether some pixels may be outside: such outputs get a coverage alpha
    (a dome's circle) and are written premultiplied.
    """

    name: str
    rig: type
    direction: Callable[[float, float, Any], tuple[float, float, float, float]]
    geometry: Callable[[Any], Geometry]
    outside: bool = False
