"""Omni-directional stereo rigs: ``view: {ods: {...}}`` panoramas and ``view: {ods_fisheye: {...}}`` dome masters.

docs/conventions.md, "Omni-directional stereo (ODS)": every pixel's ray starts
on a circle of radius IPD/2 around the head, in the rig's horizontal plane
(local x–z), on the side of the pixel's own right vector (left eye at −IPD/2,
as a parallel pair looking toward the pixel's azimuth); the separation falls to
zero toward the zenith (and the nadir, for the panorama) from ``falloff``
degrees of elevation; with ``zero_parallax`` each ray is turned toward the
point at that distance on the head-centre ray. The rig is the frame's camera
(position, heading, pitch and bank, as the fisheye and equirect rigs use it):
keep pitch and bank 0 for a level stereo horizon.

Two routes (``method``):

- ``direct``: renderers that trace per-pixel rays (the built-in one) render
  each image at once from a :class:`projections.rays.RayCamera`: the panorama as
  one packed image (``top_bottom``, left eye on top, or ``side_by_side``, left
  eye on the left), the dome master as one image per eye (``{eye}`` = L, R,
  each with the fisheye assembly's orientation and circle).
- ``slit``: pinhole-only renderers (Terragen) render narrow tiles, ``strips``
  around the head per eye in elevation bands, each a pinhole camera at its eye
  position; projections/slit.py joins them into the same image.

Example
-------
>>> from projections.camera import Camera
>>> [(v.name, v.camera.width, v.camera.height) for v in OdsRig(width=64).views(Camera())]
[('main', 64, 64)]
>>> [v.name for v in OdsFisheyeRig(size=32).views(Camera())]
['L', 'R']
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar, Literal

from .camera import Camera
from .rays import RayCamera, RayImage
from .rigs import MAX_IMAGE_SIDE, Assembly, View, _check_size

__all__ = ["OdsRig", "OdsFisheyeRig", "DEFAULT_IPD", "default_slits", "slit_assembly_rays"]

#: docs/conventions.md's default eye separation, in metres.
DEFAULT_IPD = 0.064
#: Most slit strips around the head per eye, and elevation bands per polar cap.
MAX_STRIPS = 4096
MAX_BANDS = 64


def _doc(text: str, **kw) -> dict:
    return {"metadata": {"doc": text}, **kw}


def _check_stereo(problems: list, ipd, zero_parallax, falloff) -> None:
    if not isinstance(ipd, (int, float)) or not ipd >= 0:
        problems.append(("ipd", f"must be >= 0 m, got {ipd!r}"))
    if zero_parallax is not None and not (isinstance(zero_parallax, (int, float)) and zero_parallax > 0):
        problems.append(("zero_parallax", f"must be > 0 m or null (parallel rays), got {zero_parallax!r}"))
    if falloff is not None and not (isinstance(falloff, (int, float)) and -90.0 <= falloff < 90.0):
        problems.append(("falloff", f"must be an elevation in [-90, 90) degrees or null (no falloff), got {falloff!r}"))


def _check_method(problems: list, method, strips, bands) -> None:
    if method not in ("direct", "slit"):
        problems.append(("method", f"must be 'direct' or 'slit', got {method!r}"))
    if strips is not None and (not isinstance(strips, int) or not 8 <= strips <= MAX_STRIPS):
        problems.append(("strips", f"must be an integer from 8 to {MAX_STRIPS} or null (width/40), got {strips!r}"))
    if bands is not None and (not isinstance(bands, int) or not 1 <= bands <= MAX_BANDS):
        problems.append(("bands", f"must be an integer from 1 to {MAX_BANDS} or null (width/200), got {bands!r}"))


def default_slits(width: int) -> tuple[int, int]:
    """(strips, bands) for an eye ``width`` pixels wide: under half a pixel off the direct route when nothing is
    nearer than 30 IPDs (the measured table in docs/projections.md)."""
    return max(8, min(MAX_STRIPS, math.ceil(width / 40))), max(1, min(MAX_BANDS, math.ceil(width / 200)))


def _ray_camera(camera: Camera, rays: RayImage) -> RayCamera:
    return RayCamera(position=camera.position, heading=camera.heading, pitch=camera.pitch, bank=camera.bank,
                     fov=camera.fov, width=rays.width, height=rays.height, rays=rays)


@dataclass(frozen=True)
class OdsRig:
    """An omni-directional stereo equirect panorama: both eyes packed into one image."""

    width: int = field(default=4096, **_doc(f"each eye's panorama width in pixels (height is half; even, 2 to "
                                            f"{MAX_IMAGE_SIDE})"))
    layout: Literal["top_bottom", "side_by_side"] = field(
        default="top_bottom", **_doc("'top_bottom' (left eye on top; the image is width x width) or 'side_by_side' "
                                     "(left eye on the left; 2 width x width/2)"))
    ipd: float = field(default=DEFAULT_IPD, **_doc("eye separation in metres (the diameter of the eyes' circle)"))
    zero_parallax: float | None = field(default=None, **_doc("distance in metres with no disparity (each ray turned "
                                                             "toward it); null: parallel rays (zero parallax at infinity)"))
    falloff: float | None = field(default=60.0, **_doc("elevation in degrees above (and, mirrored, below) which the eye "
                                                       "separation falls smoothly to 0 at the zenith and the nadir; "
                                                       "null: full separation everywhere"))
    method: Literal["direct", "slit"] = field(
        default="direct", **_doc("'direct': per-pixel rays (the builtin renderer); 'slit': narrow pinhole tiles "
                                 "joined by the assembly (any renderer, Terragen)"))
    strips: int | None = field(default=None, **_doc("slit method: strips around the head per eye; default width/40 "
                                                    "(at least 8): under half a pixel off the direct render when nothing "
                                                    "is nearer than 30 IPDs (docs/projections.md)"))
    bands: int | None = field(default=None, **_doc("slit method: elevation bands in each polar cap (from the falloff's "
                                                   "start, at most 60 degrees, to the pole; each band of each strip is "
                                                   "one pinhole tile); default width/200 (at least 1)"))
    keep_faces: bool = field(default=False, **_doc("slit method: keep the tiles after assembly"))

    def validate(self) -> list[tuple[str, str]]:
        problems: list[tuple[str, str]] = []
        _check_size(problems, "width", self.width)
        if isinstance(self.width, int) and self.width % 2:
            problems.append(("width", f"must be even (height = width / 2), got {self.width}"))
        if self.layout not in ("top_bottom", "side_by_side"):
            problems.append(("layout", f"must be 'top_bottom' or 'side_by_side', got {self.layout!r}"))
        elif self.layout == "side_by_side" and isinstance(self.width, int) and 2 * self.width > MAX_IMAGE_SIDE:
            problems.append(("width", f"side by side, the image is {2 * self.width} pixels wide, more than the limit "
                                      f"of {MAX_IMAGE_SIDE}"))
        _check_stereo(problems, self.ipd, self.zero_parallax, self.falloff)
        _check_method(problems, self.method, self.strips, self.bands)
        return problems

    def ray_image(self) -> RayImage:
        w, h = (self.width, self.width) if self.layout == "top_bottom" else (2 * self.width, self.width // 2)
        return RayImage("equirect", w, h, eye=self.layout, ipd=float(self.ipd),
                        zero_parallax=None if self.zero_parallax is None else float(self.zero_parallax),
                        falloff=None if self.falloff is None else float(self.falloff))

    def slits(self) -> tuple[int, int]:
        """(strips, bands) of the slit method: the fields, or :func:`default_slits`."""
        strips, bands = default_slits(self.width)
        return (strips if self.strips is None else self.strips), (bands if self.bands is None else self.bands)

    def views(self, camera: Camera) -> tuple[View, ...]:
        if self.method == "slit":
            from .slit import slit_views

            return slit_views(camera, self.ray_image(), *self.slits())
        return (View("main", _ray_camera(camera, self.ray_image())),)

    def assembly(self) -> Assembly | None:
        if self.method != "slit":
            return None
        return Assembly.make("ods_slit", **_slit_params(self.ray_image(), *self.slits()), keep_faces=self.keep_faces)


@dataclass(frozen=True)
class OdsFisheyeRig:
    """An omni-directional stereo dome master: one angular fisheye per eye (files named with ``{eye}``)."""

    #: Its images have pixels outside the picture (beyond the dome's circle: alpha 0), as a fisheye projection's.
    outside: ClassVar[bool] = True

    size: int = field(default=2048, **_doc(f"side of each eye's square dome master in pixels (1 to {MAX_IMAGE_SIDE})"))
    aperture: float = field(default=180.0, **_doc("field of view of the fisheye in degrees (up to 360)"))
    tilt: float = field(default=0.0, **_doc("degrees the dome's zenith leans toward the front (90: forward-looking)"))
    ipd: float = field(default=DEFAULT_IPD, **_doc("eye separation in metres (the diameter of the eyes' circle)"))
    zero_parallax: float | None = field(default=None, **_doc("distance in metres with no disparity (each ray turned "
                                                             "toward it); null: parallel rays (zero parallax at infinity)"))
    falloff: float | None = field(default=60.0, **_doc("elevation in degrees above which the eye separation falls "
                                                       "smoothly to 0 at the zenith; null: full separation everywhere"))

    def validate(self) -> list[tuple[str, str]]:
        problems: list[tuple[str, str]] = []
        _check_size(problems, "size", self.size)
        if not (isinstance(self.aperture, (int, float)) and 0.0 < self.aperture <= 360.0):
            problems.append(("aperture", f"must be in (0, 360] degrees, got {self.aperture!r}"))
        if not (isinstance(self.tilt, (int, float)) and -180.0 <= self.tilt <= 180.0):
            problems.append(("tilt", f"must be in [-180, 180] degrees, got {self.tilt!r}"))
        _check_stereo(problems, self.ipd, self.zero_parallax, self.falloff)
        return problems

    def ray_image(self, eye: str) -> RayImage:
        return RayImage("fisheye", self.size, self.size, eye=eye, aperture=float(self.aperture), tilt=float(self.tilt),
                        ipd=float(self.ipd), zero_parallax=None if self.zero_parallax is None else float(self.zero_parallax),
                        falloff=None if self.falloff is None else float(self.falloff))

    def views(self, camera: Camera) -> tuple[View, ...]:
        return tuple(View(eye, _ray_camera(camera, self.ray_image(eye))) for eye in ("L", "R"))

    def assembly(self) -> Assembly | None:
        return None


def _slit_params(rays: RayImage, strips: int, bands: int) -> dict:
    return {"width": rays.width, "height": rays.height, "layout": rays.eye, "ipd": rays.ipd,
            "zero_parallax": rays.zero_parallax if rays.zero_parallax is not None else 0.0,
            "falloff": rays.falloff if rays.falloff is not None else 90.0, "strips": strips, "bands": bands}


def slit_assembly_rays(assembly: Assembly) -> tuple[RayImage, int, int]:
    """(the ODS image, strips, bands) of an ``ods_slit`` assembly (``OdsRig(method="slit").assembly()``)."""
    a = assembly
    zp, fall = float(a["zero_parallax"]), float(a["falloff"])
    rays = RayImage("equirect", int(a["width"]), int(a["height"]), eye=a["layout"], ipd=float(a["ipd"]),
                    zero_parallax=zp if zp > 0 else None, falloff=fall if fall < 90.0 else None)
    return rays, int(a["strips"]), int(a["bands"])
