"""Point labels facing the camera: the anchor projected, tested against the depth pass, text composited on screen.

A label is drawn where its anchor (the point on the ground, lifted a little) is
in view and not behind the terrain: the distance to the anchor is compared with
the depth pass around the anchor's pixel. The text is rendered once per label by
matplotlib's Agg (antialiased, any font matplotlib has) into a small RGBA sprite
and composited (premultiplied, linear light) above a dot at the anchor.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from projections.camera import Camera
from terrain.geo.features import PointLabel

__all__ = ["draw_labels", "text_sprite", "visible_anchors"]

FONT_PX = 13  # text height in pixels (at any distance: labels face the camera)
LIFT = 2.0  # metres above the ground the anchor sits, so that it is not hidden by its own hill


@functools.lru_cache(maxsize=512)
def text_sprite(text: str, size: float = FONT_PX) -> np.ndarray:
    """(2, h, w) float32 coverage 0..1 of ``text`` ``size`` pixels high: the glyphs, then their outline (a halo
    drawn dark under the text so that it reads on any ground)."""
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextPath
    from matplotlib.transforms import Affine2D

    prop = FontProperties(family="DejaVu Sans", size=size)
    path = TextPath((0, 0), text, prop=prop)
    ext = path.get_extents()
    pad = 3
    w = int(math.ceil(ext.width)) + 2 * pad
    h = int(math.ceil(size * 1.4)) + 2 * pad
    out = np.zeros((2, h, w), np.float32)
    for k, line in enumerate((0.0, 2.5)):  # the text, then its outline (a halo that keeps it readable)
        r = RendererAgg(w, h, 72)
        gc = r.new_gc()
        gc.set_antialiased(True)
        gc.set_linewidth(line)
        gc.set_foreground((1, 1, 1, 1))
        t = Affine2D().translate(pad - ext.x0, pad + size * 0.3)
        r.draw_path(gc, path, t, (1.0, 1.0, 1.0, 1.0))
        out[k] = np.asarray(r.buffer_rgba())[:, :, 3] / 255.0
    return out


def visible_anchors(labels: tuple[PointLabel, ...], heights_at, camera: Camera,
                    depth: np.ndarray) -> list[tuple[PointLabel, float, float]]:
    """(label, column, row) of each label whose anchor is in the image and in front of the terrain."""
    if not labels:
        return []
    xy = np.array([(lb.x, lb.y) for lb in labels], np.float64)
    z = heights_at(xy[:, 0], xy[:, 1]) + LIFT
    pts = np.column_stack([xy, z])
    col, row, fwd = camera.project(pts)
    dist = np.linalg.norm(pts - np.asarray(camera.position, np.float64), axis=1)
    h, w = depth.shape
    out = []
    for k, lb in enumerate(labels):
        if not (fwd[k] > 0 and -0.5 <= col[k] < w - 0.5 and -0.5 <= row[k] < h - 0.5):
            continue
        i, j = int(round(row[k])), int(round(col[k]))
        # the terrain at and around the anchor's pixel: hidden only if every neighbour is nearer
        near = depth[max(i - 1, 0):i + 2, max(j - 1, 0):j + 2]
        if np.all(near < dist[k] * (1.0 - 1e-3) - LIFT):
            continue
        out.append((lb, float(col[k]), float(row[k])))
    return out


def draw_labels(rgb: np.ndarray, anchors: list[tuple[PointLabel, float, float]], exposure: float = 1.0) -> None:
    """Composite each label's text (its colour) and dark halo above a dot at its anchor, in place."""
    h, w = rgb.shape[:2]
    for lb, col, row in anchors:
        colour = np.asarray(lb.rgba[:3], np.float32) * exposure
        opacity = float(lb.rgba[3])
        sprite = text_sprite(lb.text)
        sh, sw = sprite.shape[1:]
        top = int(round(row)) - sh - 3
        left = int(round(col)) - sw // 2
        _blend(rgb, sprite[1] * opacity, np.zeros(3, np.float32), top, left)
        _blend(rgb, sprite[0] * opacity, colour, top, left)
        dot = _dot()
        _blend(rgb, dot[1] * opacity, np.zeros(3, np.float32), int(round(row)) - 3, int(round(col)) - 3)
        _blend(rgb, dot[0] * opacity, colour, int(round(row)) - 3, int(round(col)) - 3)


@functools.lru_cache(maxsize=1)
def _dot() -> np.ndarray:
    yy, xx = np.mgrid[0:7, 0:7] - 3.0
    r = np.hypot(yy, xx)
    return np.stack([np.clip(2.5 - r, 0, 1), np.clip(3.5 - r, 0, 1)]).astype(np.float32)


def _blend(rgb: np.ndarray, a: np.ndarray, colour: np.ndarray, top: int, left: int) -> None:
    h, w = rgb.shape[:2]
    sh, sw = a.shape
    y0, x0 = max(top, 0), max(left, 0)
    y1, x1 = min(top + sh, h), min(left + sw, w)
    if y0 >= y1 or x0 >= x1:
        return
    k = a[y0 - top:y1 - top, x0 - left:x1 - left, None]
    rgb[y0:y1, x0:x1] = rgb[y0:y1, x0:x1] * (1.0 - k) + colour * k
