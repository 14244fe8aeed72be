"""Truncated and off-axis fisheye: a dome master for a rectangular projector, a tilted dome, an offset lens.

After Bourke's dome geometry notes. The frame is W × H; the fisheye circle (diameter D pixels,
the width by default) is centred ``offset_x`` pixels right of and ``offset_y`` above the frame's
centre, so it may be cut by the frame's edges ("truncated": a 16:9 projector filling the dome
with the circle's top and bottom cut off). Inside the circle the angular fisheye of
docs/conventions.md holds: x = (col − cx)/(D/2), y = (cy − row)/(D/2), θ = r · aperture/2, the view
axis the zenith tilted by ``tilt`` toward the front.

Off-axis: the projector's lens sits at P (rig-local x right, y up, z front, in dome radii,
|P| < 1) rather than at the dome's centre, where the audience's eye is. A pixel's ray leaves P
along the fisheye direction d and meets the dome (the unit sphere) at Q = P + t·d,
t = −P·d + √((P·d)² − |P|² + 1); the eye at the centre sees Q, so the pixel shows the scene
in direction Q. With P = 0, D = W = H and no offset it is the angular fisheye.

Parameters: (cx, cy, D/2, aperture/2 in radians, cos tilt, sin tilt, Px, Py, Pz).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..camera import Camera
from ..errors import ProjectionParameterError
from ..rigs import (FACES, MAX_FACE_SIZE, MAX_IMAGE_SIDE, MAX_SUPERSAMPLE, Assembly, View, _check_size,
                    _check_supersample, _doc, face_views, fisheye_faces)
from .base import Geometry, Projection


def direction(row, col, p):
    radius = p[2]
    x = (col - p[0]) / radius
    y = (p[1] - row) / radius
    r = math.sqrt(x * x + y * y)
    if r > 1.0:
        return 0.0, 0.0, 0.0, 0.0
    th = r * p[3]
    s = math.sin(th)
    cp, sp = (x / r, y / r) if r > 0.0 else (1.0, 0.0)
    dx, dy, dz = s * cp, math.cos(th), -s * sp
    ct, st = p[4], p[5]
    dy, dz = dy * ct - dz * st, dy * st + dz * ct
    px, py, pz = p[6], p[7], p[8]
    b = px * dx + py * dy + pz * dz
    t = -b + math.sqrt(b * b - (px * px + py * py + pz * pz) + 1.0)
    return 1.0, px + t * dx, py + t * dy, pz + t * dz


@dataclass(frozen=True)
class TruncatedFisheyeRig:
    """An angular fisheye in a rectangular frame, its circle larger than the frame or off its centre, for a projector
    that may sit off the dome's centre (Bourke's truncated and off-axis domes), assembled from cube faces."""

    width: int = field(default=1920, **_doc(f"frame width in pixels (1 to {MAX_IMAGE_SIDE})"))
    height: int = field(default=1080, **_doc(f"frame height in pixels (1 to {MAX_IMAGE_SIDE})"))
    circle: int | None = field(default=None, **_doc("diameter of the fisheye circle in pixels; default: the width"))
    offset_x: float = field(default=0.0, **_doc("pixels the circle's centre lies right of the frame's centre"))
    offset_y: float = field(default=0.0, **_doc("pixels the circle's centre lies above the frame's centre"))
    aperture: float = field(default=180.0, **_doc("field of view of the fisheye lens in degrees (up to 360)"))
    tilt: float = field(default=0.0, **_doc("degrees the lens axis leans from the zenith toward the front"))
    projector_x: float = field(default=0.0, **_doc("lens position right of the dome's centre, in dome radii"))
    projector_y: float = field(default=0.0, **_doc("lens position above the dome's centre, in dome radii"))
    projector_z: float = field(default=0.0, **_doc("lens position toward the front of the dome, in dome radii "
                                                   "(the lens inside the dome: distance below 1)"))
    face_size: int = field(default=1024, **_doc(f"side of each rendered cube face in pixels (1 to {MAX_FACE_SIZE})"))
    faces: int | None = field(default=None, **_doc("5 or 6 cube faces; default: the fisheye rule for a lens at the "
                                                   "centre, 6 for an off-axis lens"))
    keep_faces: bool = field(default=False, **_doc("keep the cube faces after assembly"))
    supersample: int = field(default=1, **_doc(f"samples per output pixel along each axis (1 to {MAX_SUPERSAMPLE})"))

    def _projector(self) -> tuple[float, float, float]:
        return (float(self.projector_x), float(self.projector_y), float(self.projector_z))

    def validate(self) -> list[tuple[str, str]]:
        problems: list[tuple[str, str]] = []
        _check_size(problems, "width", self.width)
        _check_size(problems, "height", self.height)
        sizes_ok = not problems  # the sampled grid is bounded only for sizes that are themselves in range
        if self.circle is not None:
            _check_size(problems, "circle", self.circle)
        _check_size(problems, "face_size", self.face_size, MAX_FACE_SIZE)
        _check_supersample(problems, max(self.width, self.height) if sizes_ok else 1, self.supersample)
        for name in ("offset_x", "offset_y"):
            v = getattr(self, name)
            if not (math.isfinite(v) and abs(v) <= MAX_IMAGE_SIDE):
                problems.append((name, f"must be at most {MAX_IMAGE_SIDE} pixels either way, got {v!r}"))
        if not (0.0 < self.aperture <= 360.0):
            problems.append(("aperture", f"must be in (0, 360] degrees, got {self.aperture!r}"))
        if not (-180.0 <= self.tilt <= 180.0):
            problems.append(("tilt", f"must be in [-180, 180] degrees, got {self.tilt!r}"))
        p = self._projector()
        if not all(math.isfinite(v) for v in p) or math.hypot(*p) >= 1.0:
            problems.append(("projector_x", f"the lens must be inside the dome (distance from its centre below 1 dome "
                                            f"radius), got ({', '.join(f'{v:g}' for v in p)})"))
        if self.faces is not None and self.faces not in (5, 6):
            problems.append(("faces", f"must be 5 or 6, got {self.faces!r}"))
        elif self.faces == 5 and not problems:
            try:
                self.face_letters()
            except ProjectionParameterError as exc:
                problems.append(("faces", exc.message))
        return problems

    def face_letters(self) -> tuple[str, ...]:
        if any(self._projector()):
            if self.faces == 5:
                raise ProjectionParameterError("faces", "an off-axis lens needs all 6 cube faces (faces: 6)")
            return FACES
        return fisheye_faces(self.aperture, self.tilt, self.faces)

    def views(self, camera: Camera) -> tuple[View, ...]:
        return face_views(camera, self.face_letters(), self.face_size)

    def assembly(self) -> Assembly:
        return Assembly.make(
            "truncated_fisheye", width=self.width, height=self.height,
            circle=int(self.width if self.circle is None else self.circle),
            offset_x=float(self.offset_x), offset_y=float(self.offset_y), aperture=float(self.aperture),
            tilt=float(self.tilt), projector=self._projector(), supersample=self.supersample,
            keep_faces=self.keep_faces, faces=self.face_letters(), face_size=self.face_size)


def geometry(a: Assembly) -> Geometry:
    width, height = int(a["width"]), int(a["height"])
    circle = float(a.get("circle") or width)
    aperture, tilt = float(a.get("aperture", 180.0)), float(a.get("tilt", 0.0))
    p = tuple(float(v) for v in a.get("projector", (0.0, 0.0, 0.0)))
    if width < 1 or height < 1 or circle <= 0:
        raise ProjectionParameterError("width", f"a truncated fisheye needs a frame and a circle of at least 1 pixel, "
                                                f"got {width}x{height}, circle {circle:g}")
    if not (0.0 < aperture <= 360.0):
        raise ProjectionParameterError("aperture", f"fisheye aperture must be in (0, 360] degrees, got {aperture}")
    if len(p) != 3 or not all(math.isfinite(v) for v in p) or math.hypot(*p) >= 1.0:
        raise ProjectionParameterError("projector", f"the lens must be inside the dome (below 1 dome radius from its "
                                                    f"centre), got {p}")
    t = math.radians(tilt)
    cx = width / 2 + float(a.get("offset_x", 0.0))
    cy = height / 2 - float(a.get("offset_y", 0.0))
    what = f"a {aperture:g} degree truncated fisheye tilted {tilt:g} degrees" + (
        f" with the lens at ({', '.join(f'{v:g}' for v in p)})" if any(p) else "")
    return Geometry((height, width), (cx, cy, circle / 2, math.radians(aperture) / 2, math.cos(t), math.sin(t), *p),
                    what)


TRUNCATED_FISHEYE = Projection("truncated_fisheye", TruncatedFisheyeRig, direction, geometry, outside=True)
