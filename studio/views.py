"""What the page shows: the sketch view (built-in renderer), the top-down map, the flight preview; camera moves.

The sketch view is the terrain rendered by :mod:`farm.renderers.builtin` through
the sketch camera — the same camera the strokes are resolved with, at the size
the strokes are drawn at. The map is a shaded relief of the grid, north up; the
map's pixel (u, v) from its top-left corner is world
``x = x0 − s/2 + u·(nx·s)/W``, ``y = y1 + s/2 − v·(ny·s)/H`` (each grid point at
a pixel centre when W = nx), see :class:`MapFrame`.

Example
-------
>>> import numpy as np
>>> from terrain import Heightfield
>>> hf = Heightfield(np.zeros((33, 33), np.float32), spacing=10.0)
>>> cam = default_camera(hf, 64, 36)
>>> render_view(hf, cam).shape
(36, 64, 3)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from terrain.heightfield import Heightfield
from terrain.morph_sources import SketchCamera

from .png import to_display

__all__ = ["MapFrame", "default_camera", "orbit", "pan", "dolly", "render_view", "shaded_relief", "preview",
           "PREVIEW_RIGS", "view_settings"]

PREVIEW_RIGS = ("mono", "stereo", "fisheye")


@dataclass(frozen=True)
class MapFrame:
    """The map picture's frame: its size in pixels and the world rectangle it covers (metres)."""

    width: int
    height: int
    x0: float
    y0: float
    x1: float
    y1: float

    @classmethod
    def of(cls, hf: Heightfield, max_side: int = 420) -> "MapFrame":
        ny, nx = hf.shape
        s = hf.spacing
        ox, oy = hf.origin
        k = max_side / max(nx, ny)
        return cls(max(1, round(nx * k)), max(1, round(ny * k)), ox - s / 2, oy - s / 2,
                   ox + (nx - 0.5) * s, oy + (ny - 0.5) * s)

    def to_world(self, u, v) -> tuple[np.ndarray, np.ndarray]:
        u, v = np.asarray(u, float), np.asarray(v, float)
        return self.x0 + u * (self.x1 - self.x0) / self.width, self.y1 - v * (self.y1 - self.y0) / self.height

    def to_map(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        x, y = np.asarray(x, float), np.asarray(y, float)
        return (x - self.x0) * self.width / (self.x1 - self.x0), (self.y1 - y) * self.height / (self.y1 - self.y0)

    def to_json(self) -> dict:
        return {"width": self.width, "height": self.height, "x0": self.x0, "y0": self.y0, "x1": self.x1,
                "y1": self.y1}


def view_settings(surroundings: str = "sky", samples: int = 1):
    """The built-in renderer's settings for the page's pictures (one sample, no haze beyond the scene)."""
    from farm.renderers.builtin import BuiltinRenderer

    return BuiltinRenderer(samples=samples, surroundings=surroundings)


def default_camera(hf: Heightfield, width: int = 960, height: int = 540) -> SketchCamera:
    """A camera south of the terrain looking north over it, a little above its highest point."""
    x0, y0, x1, y1 = hf.extent
    h = hf.heights[np.isfinite(hf.heights)]
    lo, hi = (float(h.min()), float(h.max())) if h.size else (0.0, 0.0)
    span = max(x1 - x0, y1 - y0)
    cx = 0.5 * (x0 + x1)
    pos = (_round(cx), _round(y0 - 0.12 * span), _round(hi + 0.03 * span + 0.2 * (hi - lo)))
    return SketchCamera(position=pos, heading=0.0, pitch=-4.0, fov=60.0, width=int(width), height=int(height))


def _round(v: float) -> float:
    """Camera numbers to a millimetre, so the saved camera file shows them as typed."""
    return float(round(float(v), 3))


def _pivot(hf: Heightfield, heights: np.ndarray, cam: SketchCamera) -> np.ndarray:
    """Where the centre of the view meets the terrain, else the terrain's centre at its mean height."""
    from terrain.sketch.raycast import ground_points

    pts, ok = ground_points(hf, cam.camera(), np.array([[cam.width / 2.0, cam.height / 2.0]]), heights)
    if ok[0]:
        return pts[0]
    x0, y0, x1, y1 = hf.extent
    return np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1), float(np.mean(heights))])


def _forward(heading: float, pitch: float) -> np.ndarray:
    h, p = math.radians(heading), math.radians(pitch)
    return np.array([math.sin(h) * math.cos(p), math.cos(h) * math.cos(p), math.sin(p)])


def _placed(cam: SketchCamera, position, heading: float, pitch: float) -> SketchCamera:
    return replace(cam, position=tuple(_round(v) for v in position), heading=_round(heading % 360.0),
                   pitch=_round(max(-89.0, min(89.0, pitch))))


def orbit(hf: Heightfield, heights: np.ndarray, cam: SketchCamera, d_heading: float, d_pitch: float) -> SketchCamera:
    """Turn the camera about the point it looks at: heading by ``d_heading``, pitch by ``d_pitch`` degrees."""
    pivot = _pivot(hf, heights, cam)
    dist = float(np.linalg.norm(np.asarray(cam.position) - pivot))
    heading, pitch = cam.heading + d_heading, max(-89.0, min(89.0, cam.pitch + d_pitch))
    return _placed(cam, pivot - dist * _forward(heading, pitch), heading, pitch)


def pan(hf: Heightfield, heights: np.ndarray, cam: SketchCamera, dx: float, dy: float) -> SketchCamera:
    """Slide the camera level with the ground so the scene follows a drag of (dx, dy) pixels."""
    pivot = _pivot(hf, heights, cam)
    dist = float(np.linalg.norm(np.asarray(cam.position) - pivot))
    metres = 2.0 * dist * math.tan(math.radians(cam.fov) / 2.0) / cam.width
    h = math.radians(cam.heading)
    right, ahead = np.array([math.cos(h), -math.sin(h), 0.0]), np.array([math.sin(h), math.cos(h), 0.0])
    pos = np.asarray(cam.position) - metres * dx * right + metres * dy * ahead
    return _placed(cam, pos, cam.heading, cam.pitch)


def dolly(hf: Heightfield, heights: np.ndarray, cam: SketchCamera, factor: float) -> SketchCamera:
    """Move toward (factor < 1) or away from (factor > 1) the point the camera looks at."""
    pivot = _pivot(hf, heights, cam)
    off = np.asarray(cam.position) - pivot
    dist = float(np.linalg.norm(off))
    new = max(dist * float(factor), 2.0 * hf.spacing)
    return _placed(cam, pivot + off * (new / max(dist, 1e-9)), cam.heading, cam.pitch)


def render_view(hf: Heightfield, cam: SketchCamera, settings=None) -> np.ndarray:
    """(H, W, 3) uint8 sRGB: the terrain through the sketch camera (built-in renderer)."""
    from farm.renderers.builtin import render_heightfield

    passes = render_heightfield(hf, cam.camera(), settings or view_settings())
    return to_display(passes["rgb"])


_RAMP = np.array([[0.16, 0.36, 0.20], [0.45, 0.55, 0.30], [0.62, 0.55, 0.40], [0.55, 0.48, 0.42],
                  [0.95, 0.95, 0.97]])


def shaded_relief(hf: Heightfield, frame: MapFrame | None = None) -> np.ndarray:
    """(H, W, 3) uint8: hypsometric tint times hill shading (light from the north-west), north up."""
    frame = frame or MapFrame.of(hf)
    h = np.asarray(hf.heights, np.float64)
    finite = np.isfinite(h)
    if not finite.all():
        h = np.where(finite, h, h[finite].min() if finite.any() else 0.0)
    gy, gx = np.gradient(h, hf.spacing)
    n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    light = np.array([-1.0, 1.0, 1.4]) / math.sqrt(1 + 1 + 1.96)
    shade = np.clip(n @ light, 0.0, 1.0) * 0.8 + 0.25
    lo, hi = float(h.min()), float(h.max())
    t = (h - lo) / (hi - lo) if hi - lo > 1e-6 else np.zeros_like(h)
    pos = t * (len(_RAMP) - 1)
    k = np.minimum(pos.astype(int), len(_RAMP) - 2)
    f = (pos - k)[..., None]
    colour = (1 - f) * _RAMP[k] + f * _RAMP[k + 1]
    rgb = np.clip(colour * shade[..., None], 0.0, 1.0)[::-1]  # row 0 is south; the picture has north up
    rgb[~finite[::-1]] = (0.8, 0.2, 0.6)
    ny, nx = h.shape  # nearest grid point for each map pixel
    cols = np.minimum(((np.arange(frame.width) + 0.5) * nx / frame.width).astype(int), nx - 1)
    rows = np.minimum(((np.arange(frame.height) + 0.5) * ny / frame.height).astype(int), ny - 1)
    return (rgb[rows][:, cols] * 255.0 + 0.5).astype(np.uint8)


def preview(hf: Heightfield, key, rig: str = "mono", *, width: int = 320, height: int = 180, size: int = 256,
            tilt: float = 0.0, aperture: float = 180.0, eye_separation: float = 30.0,
            zero_parallax: float = 2000.0) -> np.ndarray:
    """(H, W, 3) uint8: a low-resolution frame from the camera ``key`` (a ``tgs.CameraKey``) through a rig.

    ``mono``: one view; ``stereo``: the rig's two eyes (cropped as the farm assembles them) side by side,
    left eye first; ``fisheye``: the dome master assembled from the rig's cube faces (``tilt`` leans the
    zenith toward the front), with its outside black.
    """
    from farm.renderers.builtin import render_heightfield
    from farm.renderers.builtin.scene import prepare
    from projections import cube_to_projection, stereo_crop
    from projections.rigs import FisheyeRig, MonoRig, StereoRig

    settings = view_settings("ground")
    prep = prepare(hf)
    cam = key.camera(1, 1)
    if rig == "mono":
        (view,) = MonoRig(width=width, height=height).views(cam)
        return to_display(render_heightfield(prep, view.camera, settings)["rgb"])
    if rig == "stereo":
        r = StereoRig(width=width, height=height, eye_separation=eye_separation, zero_parallax=zero_parallax)
        eyes = {v.name: render_heightfield(prep, v.camera, settings)["rgb"] for v in r.views(cam)}
        crop = r.widen(cam.fov).crop
        left, right = stereo_crop(eyes["L"], eyes["R"], crop)
        return to_display(np.concatenate([left, right], axis=1))
    if rig == "fisheye":
        r = FisheyeRig(size=size, face_size=max(16, size // 2), aperture=aperture, tilt=tilt)
        faces = {v.name: render_heightfield(prep, v.camera, settings)["rgb"] for v in r.views(cam)}
        dome = cube_to_projection(faces, r.assembly(), alpha=None)
        return to_display(dome[..., :3])
    from .errors import StudioInputError

    raise StudioInputError("rig", f"expected one of {', '.join(PREVIEW_RIGS)}, got {rig!r}")
