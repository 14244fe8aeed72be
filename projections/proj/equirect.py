"""Equirectangular panorama, docs/conventions.md's "Equirectangular panorama": W × W/2, the front at the centre.

Parameters: (width, height).
"""
from __future__ import annotations

import math

from ..errors import ProjectionParameterError
from ..rigs import EquirectRig
from .base import Geometry, Projection


def direction(row, col, p):
    lam = 2.0 * math.pi * (col / p[0] - 0.5)
    phi = math.pi * (0.5 - row / p[1])
    c = math.cos(phi)
    return 1.0, c * math.sin(lam), math.sin(phi), c * math.cos(lam)


def equirect_geometry(width: int) -> Geometry:
    if width < 2 or width % 2:
        raise ProjectionParameterError("width", f"equirect width must be even and >= 2, got {width}")
    return Geometry((width // 2, width), (float(width), float(width // 2)), "an equirect panorama")


def geometry(a) -> Geometry:
    return equirect_geometry(int(a["width"]))


EQUIRECT = Projection("equirect", EquirectRig, direction, geometry)
