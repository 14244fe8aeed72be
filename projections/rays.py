"""Per-pixel rays of an image: an origin and a direction for every pixel (docs/conventions.md).

The pinhole camera (``Camera``) has one origin for all its pixels. The
omni-directional stereo images (ODS) do not: each pixel's ray starts on a
circle of radius IPD/2 around the head. A :class:`RayImage` describes either:
a *lens* (``pinhole``, ``fisheye``, ``equirect``: pixel → rig-local direction,
the formulas of docs/conventions.md) and an *eye* (``mono``; ``L`` or ``R`` of
an ODS pair; or both packed into one image, ``top_bottom`` with the left eye
on top, ``side_by_side`` with the left eye on the left).

ODS (docs/conventions.md, "Omni-directional stereo"): for a pixel whose lens
direction d has azimuth λ = atan2(dx, dz) and elevation φ = asin(dy), the
left eye's origin is s(φ)·(e/2)·(−cos λ, 0, sin λ) and the right eye's the
negative: each eye sits on the direction's own right vector (cos λ, 0, −sin λ),
left at −e/2, as a parallel pair looking toward λ. s(φ) is 1 up to the
falloff's start elevation and falls smoothly (smoothstep) to 0 at the zenith,
and for the equirect lens also at the nadir, so the eyes merge overhead. With a
zero-parallax distance f the ray is turned toward the point f·d, so a point at
distance f along the head-centre ray has no disparity; without one the ray's
direction is d.

Everything here is plain numpy and in rig-local coordinates (x right, y up, z
forward); :meth:`RayImage.world_rays` places them with a camera's position and
basis. The built-in renderer's numba loop (farm/renderers/builtin/rays.py)
computes the same rays from :meth:`RayImage.packed`, and its tests compare the two.

Example
-------
>>> img = RayImage("equirect", 8, 4, eye="L", ipd=2.0, falloff=None)
>>> inside, o, d = img.rays(rows=2.0, cols=4.0)  # the image's centre point looks forward
>>> [round(float(v), 6) + 0.0 for v in o]  # so the left eye sits at x = -e/2
[-1.0, 0.0, 0.0]
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from .camera import Camera
from .errors import ProjectionParameterError

__all__ = ["RayImage", "RayCamera", "LENSES", "EYES", "falloff_scale", "ray_camera", "motion_camera", "shutter_times"]

LENSES: tuple[str, ...] = ("pinhole", "fisheye", "equirect")
EYES: tuple[str, ...] = ("mono", "L", "R", "top_bottom", "side_by_side")

# The layout of RayImage.packed(): indices the numba loop reads (farm/renderers/builtin/rays.py).
G_LENS, G_WIDTH, G_HEIGHT, G_EYE, G_HALF_IPD, G_INV_F, G_FALL0, G_POLES = 0, 1, 2, 3, 4, 5, 6, 7
G_TAN_HALF, G_SHIFT_X, G_SHIFT_Y, G_HALF_AP, G_COS_TILT, G_SIN_TILT = 8, 9, 10, 11, 12, 13
G_SIZE = 14
#: eye codes in packed(): mono 0, left -1, right +1, packed top-bottom 2, side-by-side 3
EYE_CODES = {"mono": 0.0, "L": -1.0, "R": 1.0, "top_bottom": 2.0, "side_by_side": 3.0}


def falloff_scale(elevation: np.ndarray, start: float | None, both_poles: bool) -> np.ndarray:
    """s(φ): 1 up to ``start`` degrees of elevation, smoothstep down to 0 at the zenith (and the nadir
    with ``both_poles``); ``start`` None: 1 everywhere."""
    phi = np.asarray(elevation, np.float64)
    if start is None:
        return np.ones_like(phi)
    p0 = math.radians(start)
    e = np.abs(phi) if both_poles else phi
    u = np.clip((e - p0) / (math.pi / 2 - p0), 0.0, 1.0)
    return 1.0 - u * u * (3.0 - 2.0 * u)


@dataclass(frozen=True)
class RayImage:
    """What every pixel of an image sees: its lens, its eye, and the ODS settings (see the module docstring).

    ``width`` × ``height`` is the whole image (for a packed pair: both eyes). ``fov`` and
    ``shift`` are the pinhole's (as :class:`Camera`), ``aperture`` and ``tilt`` the
    fisheye's (degrees). ``ipd`` is the eye separation in metres, ``zero_parallax`` the
    convergence distance in metres (None: parallel rays, zero parallax at infinity),
    ``falloff`` the elevation in degrees where the separation starts to fall toward the
    pole(s) (None: no falloff).
    """

    lens: Literal["pinhole", "fisheye", "equirect"]
    width: int
    height: int
    eye: Literal["mono", "L", "R", "top_bottom", "side_by_side"] = "mono"
    fov: float = 90.0
    shift: tuple[float, float] = (0.0, 0.0)
    aperture: float = 180.0
    tilt: float = 0.0
    ipd: float = 0.064
    zero_parallax: float | None = None
    falloff: float | None = 60.0

    def __post_init__(self) -> None:
        if self.lens not in LENSES:
            raise ProjectionParameterError("lens", f"unknown lens {self.lens!r} (known: {', '.join(LENSES)})")
        if self.eye not in EYES:
            raise ProjectionParameterError("eye", f"unknown eye {self.eye!r} (known: {', '.join(EYES)})")
        if self.width < 1 or self.height < 1:
            raise ProjectionParameterError("width", f"a ray image's size must be positive, got {self.width}x{self.height}")
        if self.eye == "top_bottom" and self.height % 2 or self.eye == "side_by_side" and self.width % 2:
            raise ProjectionParameterError("eye", f"a {self.eye} pair needs an even size, got {self.width}x{self.height}")
        if self.lens == "pinhole" and not 0.0 < self.fov < 180.0:
            raise ProjectionParameterError("fov", f"a pinhole's field of view must be in (0, 180) degrees, got {self.fov}")
        if self.lens == "fisheye" and not 0.0 < self.aperture <= 360.0:
            raise ProjectionParameterError("aperture", f"must be in (0, 360] degrees, got {self.aperture}")
        if not self.ipd >= 0.0:
            raise ProjectionParameterError("ipd", f"must be >= 0 m, got {self.ipd}")
        if self.zero_parallax is not None and not self.zero_parallax > 0.0:
            raise ProjectionParameterError("zero_parallax", f"must be > 0 m or null, got {self.zero_parallax}")
        if self.falloff is not None and not -90.0 <= self.falloff < 90.0:
            raise ProjectionParameterError("falloff", f"must be in [-90, 90) degrees or null, got {self.falloff}")

    # --- geometry ------------------------------------------------------------------------------

    @property
    def eye_shape(self) -> tuple[int, int]:
        """(height, width) of one eye's image (the whole image unless packed)."""
        if self.eye == "top_bottom":
            return self.height // 2, self.width
        if self.eye == "side_by_side":
            return self.height, self.width // 2
        return self.height, self.width

    @property
    def outside(self) -> bool:
        """Whether some pixels see nothing (a fisheye's corners outside its circle)."""
        return self.lens == "fisheye"

    def lens_directions(self, rows, cols, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
        """(inside, unit directions (..., 3)) of continuous pixel coordinates of one eye's
        ``height`` × ``width`` image; pixel (i, j)'s centre is (i + 0.5, j + 0.5)."""
        rows, cols = np.broadcast_arrays(np.asarray(rows, np.float64), np.asarray(cols, np.float64))
        d = np.empty(rows.shape + (3,))
        inside = np.ones(rows.shape, bool)
        if self.lens == "pinhole":
            t = math.tan(math.radians(self.fov) / 2.0)
            a = 2.0 * cols / width - 1.0
            b = 1.0 - 2.0 * rows / height
            d[..., 0] = t * (a + self.shift[0])
            d[..., 1] = t * (b * height / width + self.shift[1])
            d[..., 2] = 1.0
        elif self.lens == "fisheye":
            x = 2.0 * cols / width - 1.0
            y = 1.0 - 2.0 * rows / height
            r = np.hypot(x, y)
            inside = r <= 1.0
            th = r * math.radians(self.aperture) / 2.0
            with np.errstate(invalid="ignore", divide="ignore"):
                cp = np.where(r > 0.0, x / r, 1.0)
                sp = np.where(r > 0.0, y / r, 0.0)
            lx, ly, lz = np.sin(th) * cp, np.cos(th), -np.sin(th) * sp
            ct, st = math.cos(math.radians(self.tilt)), math.sin(math.radians(self.tilt))
            d[..., 0] = lx
            d[..., 1] = ly * ct - lz * st
            d[..., 2] = ly * st + lz * ct
        else:
            lam = 2.0 * math.pi * (cols / width - 0.5)
            phi = math.pi * (0.5 - rows / height)
            d[..., 0] = np.cos(phi) * np.sin(lam)
            d[..., 1] = np.sin(phi)
            d[..., 2] = np.cos(phi) * np.cos(lam)
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        d[~inside] = 0.0
        return inside, d

    def eye_rays(self, d: np.ndarray, sign: float) -> tuple[np.ndarray, np.ndarray]:
        """ODS (origins, directions) of lens directions ``d`` for the eye ``sign`` (-1 left, +1 right, 0 mono)."""
        o = np.zeros_like(d)
        if sign == 0.0 or self.ipd == 0.0:
            return o, d.copy()
        lam = np.arctan2(d[..., 0], d[..., 2])
        s = falloff_scale(np.arcsin(np.clip(d[..., 1], -1.0, 1.0)), self.falloff, self.lens == "equirect")
        k = sign * s * self.ipd / 2.0
        o[..., 0] = k * np.cos(lam)
        o[..., 2] = -k * np.sin(lam)
        if self.zero_parallax is None:
            return o, d.copy()
        u = d - o / self.zero_parallax  # toward the point at f along the head-centre ray (divided by f)
        n = np.linalg.norm(u, axis=-1, keepdims=True)
        return o, np.where(n > 0.0, u / np.where(n > 0.0, n, 1.0), 0.0)

    def rays(self, rows=None, cols=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(inside, origins, directions) in rig-local metres for continuous image coordinates
        (default: every pixel centre, shapes (H, W) and (H, W, 3)). Pixels outside see nothing
        (direction 0)."""
        if rows is None and cols is None:
            rows, cols = np.meshgrid(np.arange(self.height) + 0.5, np.arange(self.width) + 0.5, indexing="ij")
        rows, cols = np.broadcast_arrays(np.asarray(rows, np.float64), np.asarray(cols, np.float64))
        h, w = self.eye_shape
        sign = np.full(rows.shape, EYE_CODES[self.eye] if self.eye in ("L", "R") else 0.0)
        r, c = rows, cols
        if self.eye == "top_bottom":
            right = rows >= h
            sign = np.where(right, 1.0, -1.0)
            r = np.where(right, rows - h, rows)
        elif self.eye == "side_by_side":
            right = cols >= w
            sign = np.where(right, 1.0, -1.0)
            c = np.where(right, cols - w, cols)
        inside, d = self.lens_directions(r, c, h, w)
        o = np.zeros_like(d)
        dirs = d.copy()
        for s in np.unique(sign):
            m = sign == s
            o[m], dirs[m] = self.eye_rays(d[m], float(s))
        o[~inside] = 0.0
        dirs[~inside] = 0.0
        return inside, o, dirs

    def world_rays(self, camera: Camera, rows=None, cols=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`rays` placed by ``camera``'s position and basis: world (inside, origins, directions)."""
        inside, o, d = self.rays(rows, cols)
        R = camera.rotation()
        return inside, o @ R.T + np.asarray(camera.position, np.float64), d @ R.T

    def packed(self) -> np.ndarray:
        """The parameters as the numba loop reads them (the G_* indices), float64."""
        g = np.zeros(G_SIZE, np.float64)
        g[G_LENS] = float(LENSES.index(self.lens))
        g[G_WIDTH], g[G_HEIGHT] = self.width, self.height
        g[G_EYE] = EYE_CODES[self.eye]
        g[G_HALF_IPD] = self.ipd / 2.0
        g[G_INV_F] = 0.0 if self.zero_parallax is None else 1.0 / self.zero_parallax
        g[G_FALL0] = 10.0 if self.falloff is None else math.radians(self.falloff)  # 10 rad: never reached
        g[G_POLES] = 2.0 if self.lens == "equirect" else 1.0
        g[G_TAN_HALF] = math.tan(math.radians(self.fov) / 2.0) if self.lens == "pinhole" else 0.0
        g[G_SHIFT_X], g[G_SHIFT_Y] = self.shift
        g[G_HALF_AP] = math.radians(self.aperture) / 2.0
        g[G_COS_TILT], g[G_SIN_TILT] = math.cos(math.radians(self.tilt)), math.sin(math.radians(self.tilt))
        return g

    def replace(self, **changes) -> "RayImage":
        return replace(self, **changes)


@dataclass(frozen=True, slots=True)
class RayCamera(Camera):
    """A :class:`Camera` (position and angles of the rig) whose pixels' rays come from ``rays``.

    Renderers that trace per-pixel rays (the built-in one) render it through
    ``rays``; its ``width`` and ``height`` are the image's, ``fov`` only the
    camera path's (kept for the record). A pinhole-only renderer cannot render it.
    """

    rays: RayImage | None = field(default=None)
    #: Motion blur: the rig's poses (position, heading, pitch, bank) at its samples' times across the
    #: shutter, the first the camera's own (:func:`motion_camera`); () for a still camera.
    motion: tuple = ()

    def __post_init__(self) -> None:
        Camera.__post_init__(self)
        if self.rays is None:
            raise ProjectionParameterError("rays", "a ray camera needs its rays")
        if self.motion and (len(self.motion) < 2 or any(len(m) != 4 or len(m[0]) != 3 for m in self.motion)):
            raise ProjectionParameterError("motion", "motion is two or more (position, heading, pitch, bank) poses")
        if (self.rays.width, self.rays.height) != (self.width, self.height):
            raise ProjectionParameterError("width", f"a ray camera is {self.width}x{self.height}, its rays "
                                                    f"{self.rays.width}x{self.rays.height}")

    def world_rays(self, rows=None, cols=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World (inside, origins, directions) of its pixels (see :meth:`RayImage.world_rays`)."""
        return self.rays.world_rays(self, rows, cols)


def ray_camera(camera: Camera) -> RayCamera:
    """A pinhole :class:`Camera` as a :class:`RayCamera` with the same rays (a pinhole lens, its fov and shift)."""
    if isinstance(camera, RayCamera):
        return camera
    img = RayImage("pinhole", camera.width, camera.height, fov=camera.fov, shift=tuple(camera.shift))
    return RayCamera(position=camera.position, heading=camera.heading, pitch=camera.pitch, bank=camera.bank,
                     fov=camera.fov, width=camera.width, height=camera.height, shift=camera.shift, rays=img)


def shutter_times(samples: int, shutter: float) -> tuple[float, ...]:
    """Each sample's time in frames from the frame's own: the first (the pixel centre) at 0, the others evenly
    across [−shutter/2, shutter/2] (a shutter centred on the frame, ``shutter`` a fraction of the frame interval)."""
    if samples < 2 or shutter == 0.0:
        return (0.0,) * max(samples, 1)
    return (0.0,) + tuple(shutter * ((q - 0.5) / (samples - 1) - 0.5) for q in range(1, samples))


def motion_camera(camera: Camera, poses) -> RayCamera:
    """``camera`` (a pinhole or a ray camera) with motion blur across ``poses``: one (position, heading, pitch,
    bank) per sample time (:func:`shutter_times`, ``tgs.shutter_poses``), the first at the frame's own time and
    replaced by the camera's own pose. A camera that does not move (every pose within 1e-9 m and 1e-9 degrees
    of the first) comes back still, so it renders exactly as without blur."""
    cam = ray_camera(camera)
    first = (tuple(float(v) for v in cam.position), float(cam.heading), float(cam.pitch), float(cam.bank))
    poses = [(tuple(float(v) for v in p), float(h), float(pt), float(b)) for p, h, pt, b in poses]

    def same(a, b) -> bool:
        angle = max(abs((x - y + 180.0) % 360.0 - 180.0) for x, y in zip(a[1:], b[1:]))
        return max(abs(x - y) for x, y in zip(a[0], b[0])) <= 1e-9 and angle <= 1e-9

    if len(poses) < 2 or all(same(p, poses[0]) for p in poses[1:]):
        return cam.replace(motion=())
    return cam.replace(motion=(first, *poses[1:]))
