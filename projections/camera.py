"""The camera model every package shares (docs/conventions.md).

World axes: x east, y north, z up, metres. Heading h is clockwise from +y seen
from above, pitch p positive looks up, bank b positive rolls the camera's right
side down. Camera-local coordinates: x right, y up, z forward.

Example
-------
>>> cam = Camera(position=(0.0, 0.0, 100.0), heading=90.0, fov=90.0, width=4, height=4)
>>> right, up, forward = cam.basis()
>>> [round(float(v), 6) for v in forward]
[1.0, 0.0, 0.0]
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .errors import ProjectionParameterError

__all__ = [
    "Camera",
    "camera_basis",
    "zoom_to_fov",
    "fov_to_zoom",
    "direction_to_angles",
    "basis_to_angles",
]


def zoom_to_fov(zoom: float) -> float:
    """Terragen zoom → horizontal field of view in degrees (zoom 1 is 90°)."""
    return math.degrees(2.0 * math.atan(1.0 / zoom))


def fov_to_zoom(fov: float) -> float:
    """Horizontal field of view in degrees → Terragen zoom."""
    return 1.0 / math.tan(math.radians(fov) / 2.0)


def camera_basis(heading: float, pitch: float, bank: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World-space (right, up, forward) unit vectors for the given angles in degrees."""
    return tuple(np.array(v) for v in _basis(heading, pitch, bank))


def _cross(a, b) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _basis(heading: float, pitch: float, bank: float = 0.0):
    # Plain floats: a planner builds a camera per view per frame (120,000 for a long cube job),
    # and numpy's per-call overhead on 3-vectors is ten times the arithmetic.
    h, p, b = math.radians(heading), math.radians(pitch), math.radians(bank)
    ch, sh, cp, sp = math.cos(h), math.sin(h), math.cos(p), math.sin(p)
    forward = (sh * cp, ch * cp, sp)
    right = (ch, -sh, 0.0)
    up = _cross(right, forward)
    if b != 0.0:
        cb, sb = math.cos(b), math.sin(b)
        right = tuple(cb * r - sb * u for r, u in zip(right, up))
        up = _cross(right, forward)
    return right, up, forward


def direction_to_angles(direction) -> tuple[float, float]:
    """(heading, pitch) in degrees of a world direction; heading in [0, 360)."""
    x, y, z = (float(v) for v in direction)
    heading = math.degrees(math.atan2(x, y)) % 360.0
    pitch = math.degrees(math.atan2(z, math.hypot(x, y)))
    return heading, pitch


def basis_to_angles(right, up, forward) -> tuple[float, float, float]:
    """(heading, pitch, bank) in degrees that reproduce an orthonormal camera basis.

    At pitch ±90° heading and bank are one rotation; the heading is then taken
    from the camera's up vector (bank 0) so that the basis is still exact.
    """
    right, up, forward = (v if type(v) is tuple else tuple(float(x) for x in v) for v in (right, up, forward))
    heading, pitch = direction_to_angles(forward)
    if abs(abs(pitch) - 90.0) < 1e-9 or math.hypot(forward[0], forward[1]) < 1e-12:
        pitch = 90.0 if forward[2] > 0 else -90.0
        # With bank 0 and pitch +90 the up vector is -(sin h, cos h, 0); with -90 it is +(sin h, cos h).
        sign = -1.0 if pitch > 0 else 1.0
        heading = math.degrees(math.atan2(sign * up[0], sign * up[1])) % 360.0
        return heading, pitch, 0.0
    r0, u0, _ = _basis(heading, pitch, 0.0)
    # right' = cos b · r0 − sin b · u0
    bank = math.degrees(math.atan2(-sum(a * b for a, b in zip(right, u0)), sum(a * b for a, b in zip(right, r0))))
    return heading, pitch, bank


@dataclass(frozen=True, slots=True)
class Camera:
    """A pinhole camera in world metres.

    ``fov`` is the horizontal field of view in degrees; pixels are square.
    ``shift`` moves the image window off axis, in units of the image
    half-width: local x = tan(fov/2)·(a + shift[0]) and local y =
    tan(fov/2)·((H/W)·b + shift[1]), where (a, b) are docs/conventions.md's pixel
    coordinates. A stereo eye rendered off axis has shift (±D/W, 0).
    """

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    heading: float = 0.0
    pitch: float = 0.0
    bank: float = 0.0
    fov: float = 90.0
    width: int = 640
    height: int = 480
    shift: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if not (0.0 < self.fov < 180.0):
            raise ProjectionParameterError("fov", f"a camera's field of view must be in (0, 180) degrees, got {self.fov}")
        if self.width < 1 or self.height < 1:
            raise ProjectionParameterError("width" if self.width < 1 else "height",
                                           f"a camera's size must be positive, got {self.width}x{self.height}")

    @property
    def zoom(self) -> float:
        return fov_to_zoom(self.fov)

    @property
    def vertical_fov(self) -> float:
        t = math.tan(math.radians(self.fov) / 2.0) * self.height / self.width
        return math.degrees(2.0 * math.atan(t))

    def replace(self, **changes) -> "Camera":
        return replace(self, **changes)

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World-space (right, up, forward)."""
        return camera_basis(self.heading, self.pitch, self.bank)

    def rotation(self) -> np.ndarray:
        """3×3 matrix whose columns are right, up, forward: world = R @ local."""
        return np.stack(self.basis(), axis=1)

    def local_directions(self, dtype=np.float64) -> np.ndarray:
        """(H, W, 3) camera-local directions of the pixel centres (not normalised, z = 1)."""
        t = math.tan(math.radians(self.fov) / 2.0)
        w, h = self.width, self.height
        a = 2.0 * (np.arange(w) + 0.5) / w - 1.0
        b = 1.0 - 2.0 * (np.arange(h) + 0.5) / h
        out = np.empty((h, w, 3), dtype=dtype)
        out[..., 0] = (t * (a + self.shift[0]))[None, :]
        out[..., 1] = (t * (b * h / w + self.shift[1]))[:, None]
        out[..., 2] = 1.0
        return out

    def ray_directions(self, dtype=np.float64) -> np.ndarray:
        """(H, W, 3) unit world-space directions through the pixel centres."""
        d = self.local_directions(np.float64) @ self.rotation().T
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        return d.astype(dtype, copy=False)

    def project(self, points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World points (..., 3) → (column, row, depth along forward).

        Column and row are continuous pixel coordinates where pixel centres
        sit at integers (column 0.0 is the centre of the left column).
        Points behind the camera get depth ≤ 0.
        """
        p = np.asarray(points, dtype=np.float64) - np.asarray(self.position, dtype=np.float64)
        local = p @ self.rotation()
        z = local[..., 2]
        t = math.tan(math.radians(self.fov) / 2.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            a = local[..., 0] / (z * t) - self.shift[0]
            b = (local[..., 1] / (z * t) - self.shift[1]) * self.width / self.height
        col = (a + 1.0) * self.width / 2.0 - 0.5
        row = (1.0 - b) * self.height / 2.0 - 0.5
        return col, row, z
