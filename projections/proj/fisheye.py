"""Angular fisheye (dome master), docs/conventions.md's "Angular fisheye": square, the zenith at the centre.

Parameters: (size, aperture / 2 in radians, cos tilt, sin tilt).
"""
from __future__ import annotations

import math

from ..errors import ProjectionParameterError
from ..rigs import FisheyeRig
from .base import Geometry, Projection


def direction(row, col, p):
    size, half_ap, ct, st = p[0], p[1], p[2], p[3]
    x = 2.0 * col / size - 1.0
    y = 1.0 - 2.0 * row / size
    r = math.sqrt(x * x + y * y)
    if r > 1.0:
        return 0.0, 0.0, 0.0, 0.0
    th = r * half_ap
    s = math.sin(th)
    cp, sp = (x / r, y / r) if r > 0.0 else (1.0, 0.0)
    dx, dy, dz = s * cp, math.cos(th), -s * sp
    # tilt t rotates the view axis from the zenith (+y) toward the front (+z)
    return 1.0, dx, dy * ct - dz * st, dy * st + dz * ct


def fisheye_geometry(size: int, aperture: float = 180.0, tilt: float = 0.0) -> Geometry:
    if not (0.0 < aperture <= 360.0):
        raise ProjectionParameterError("aperture", f"fisheye aperture must be in (0, 360] degrees, got {aperture}")
    if size < 1:
        raise ProjectionParameterError("size", f"fisheye size must be positive, got {size}")
    t = math.radians(tilt)
    return Geometry((size, size), (float(size), math.radians(aperture) / 2.0, math.cos(t), math.sin(t)),
                    f"a {aperture:g} degree fisheye tilted {tilt:g} degrees")


def geometry(a) -> Geometry:
    return fisheye_geometry(int(a["size"]), float(a.get("aperture", 180.0)), float(a.get("tilt", 0.0)))


FISHEYE = Projection("fisheye", FisheyeRig, direction, geometry, outside=True)
