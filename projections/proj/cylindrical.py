"""Cylindrical panorama: columns evenly spaced in azimuth, rows evenly spaced in the tangent of elevation.

The image of a cylinder around the rig's up axis. W × H pixels covering ``hfov`` degrees of
azimuth, centred on the front; pixels are square at the horizon, so the height sets the
vertical extent. Column j: λ = hfov · ((j + 0.5)/W − 0.5) (the centre column looks forward,
positive λ to the right); row i: v = (H/2 − (i + 0.5)) · hfov/W (radians per pixel), the
height on the unit cylinder (v = tan elevation). Local direction (sin λ, v, cos λ).

This module is the worked example of docs/projections.md, "Adding a projection".
Parameters: (width, height, hfov in radians).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..camera import Camera
from ..errors import ProjectionParameterError
from ..rigs import FACES, MAX_FACE_SIZE, MAX_SUPERSAMPLE, Assembly, View, _check_size, _check_supersample, _doc, face_views
from .base import Geometry, Projection


def direction(row, col, p):
    width, height, hfov = p[0], p[1], p[2]
    lam = hfov * (col / width - 0.5)
    v = (0.5 * height - row) * hfov / width
    return 1.0, math.sin(lam), v, math.cos(lam)


def cylindrical_faces(width: int, height: int, hfov: float) -> tuple[str, ...]:
    """The cube faces a cylindrical panorama looks into (the outer pixel edges decide, to be safe)."""
    half = math.radians(hfov) / 2
    v = height / 2 * math.radians(hfov) / width  # top edge, tan of its elevation
    # t and d: where |v| beats both |sin λ| and |cos λ|; the side faces least tall at λ = 45°
    low = math.cos(half) if half < math.pi / 4 else math.sqrt(0.5)
    need = {"f"}
    if half > math.pi / 4:
        need |= {"r", "l"}
    if half > 3 * math.pi / 4:
        need.add("b")
    if v > low:
        need |= {"t", "d"}
    return tuple(f for f in FACES if f in need)


@dataclass(frozen=True)
class CylindricalRig:
    """A cylindrical panorama (azimuth across, tangent of elevation up) assembled from the cube faces it needs."""

    width: int = field(default=4096, **_doc("panorama width in pixels"))
    height: int = field(default=1024, **_doc("panorama height in pixels (square pixels at the horizon: the height "
                                             "sets how far up and down it sees)"))
    hfov: float = field(default=360.0, **_doc("degrees of azimuth across the width, centred on the front (up to 360)"))
    face_size: int = field(default=1024, **_doc(f"side of each rendered cube face in pixels (1 to {MAX_FACE_SIZE})"))
    keep_faces: bool = field(default=False, **_doc("keep the cube faces after assembly"))
    supersample: int = field(default=1, **_doc(f"samples per output pixel along each axis (1 to {MAX_SUPERSAMPLE})"))

    def validate(self) -> list[tuple[str, str]]:
        problems: list[tuple[str, str]] = []
        _check_size(problems, "width", self.width)
        _check_size(problems, "height", self.height)
        sizes_ok = not problems  # the sampled grid is bounded only for sizes that are themselves in range
        _check_size(problems, "face_size", self.face_size, MAX_FACE_SIZE)
        _check_supersample(problems, max(self.width, self.height) if sizes_ok else 1, self.supersample)
        if not (0.0 < self.hfov <= 360.0):
            problems.append(("hfov", f"must be in (0, 360] degrees, got {self.hfov!r}"))
        return problems

    def face_letters(self) -> tuple[str, ...]:
        return cylindrical_faces(self.width, self.height, self.hfov)

    def views(self, camera: Camera) -> tuple[View, ...]:
        return face_views(camera, self.face_letters(), self.face_size)

    def assembly(self) -> Assembly:
        return Assembly.make("cylindrical", width=self.width, height=self.height, hfov=float(self.hfov),
                             supersample=self.supersample, keep_faces=self.keep_faces, faces=self.face_letters(),
                             face_size=self.face_size)


def geometry(a: Assembly) -> Geometry:
    width, height, hfov = int(a["width"]), int(a["height"]), float(a.get("hfov", 360.0))
    if width < 1 or height < 1:
        raise ProjectionParameterError("width", f"a cylindrical panorama must be at least 1x1, got {width}x{height}")
    if not (0.0 < hfov <= 360.0):
        raise ProjectionParameterError("hfov", f"must be in (0, 360] degrees, got {hfov}")
    return Geometry((height, width), (float(width), float(height), math.radians(hfov)),
                    f"a {hfov:g} degree cylindrical panorama")


CYLINDRICAL = Projection("cylindrical", CylindricalRig, direction, geometry)
