"""Engraving draped lines (roads, rivers, tracks) into the finished model: :func:`engrave_pass`.

After finishing, a V-bit (or a small ball end) follows each line on the model's
surface with its tip ``engrave_depth`` below it: the groove is that deep along
the line and ``engrave_width()`` wide either side on level ground.

Never gouging: at every point p of the path the tip is at

    max over q within the cutter's radius of  S(q) − depth − profile(|p − q|)

(``profile`` the height of the cutter's underside above its tip at distance |p − q|
from its axis; S the model surface, bilinear between the terrain's grid points).
The q = p term is S(p) − depth, so on ground that the cutter's flank clears (any
slope gentler than a V-bit's flank, or curving less than the ball) the tip is
exactly ``depth`` below the surface; where the surface rises faster than the flank
beside the line, the tip rises with it, so no point anywhere is cut deeper than
``depth`` below the surface. The maximum is taken over the surface sampled every
``res/2`` mm within the cutter's radius, the path every ``res`` mm (the planner passes
half its tool step), so the bound holds to about slope × res/3 between the
footprint's samples, and where the line crosses a ridge the straight move between
two path points dips below it by at most the surface's bend over one step (about
Δslope × res/4). Outside the cutter's reach of the lines nothing is touched.

Lines are given in the terrain's coordinates (metres, the Heightfield's
origin/spacing frame: :func:`terrain.geo.read_features` gives them so for a
georeferenced terrain), clipped to the model's footprint less the cutter's radius
(beyond the footprint stands stock the planner does not model).
"""
from __future__ import annotations

import math
from typing import Iterable

import numpy as np
from scipy import ndimage

from ..errors import TerrainParameterError
from ..heightfield import Heightfield
from .model import Model
from .settings import MillSettings

__all__ = ["engrave_lines", "engrave_pass", "cutter_profile"]


def cutter_profile(s: MillSettings, dist: np.ndarray) -> np.ndarray:
    """Height of the engraving cutter's underside above its tip at ``dist`` mm from its axis (inf beyond it)."""
    dist = np.asarray(dist, np.float64)
    r = s.engrave_radius
    if s.engrave_tool == "ball":
        prof = r - np.sqrt(np.maximum(r * r - dist * dist, 0.0))
    else:
        prof = dist / math.tan(math.radians(s.engrave_angle) / 2)
    return np.where(dist <= r + 1e-12, prof, np.inf)


def engrave_lines(lines) -> list[np.ndarray]:
    """The (N, 2) polylines of ``lines``: arrays, or a :class:`terrain.geo.Features` (its lines and polygon rings)."""
    if hasattr(lines, "lines") and hasattr(lines, "polygons"):
        out = [l.xy for l in lines.lines] + [ring for p in lines.polygons for ring in p.xy]
    else:
        out = list(lines)
    result = []
    for k, xy in enumerate(out):
        a = np.asarray(xy, np.float64)
        if a.ndim != 2 or a.shape[1] != 2 or len(a) < 2 or not np.isfinite(a).all():
            raise TerrainParameterError(f"engrave[{k}]", f"expected an (N ≥ 2, 2) array of finite x, y metres, got shape {a.shape}")
        result.append(a)
    return result


def _clip(line_mm: np.ndarray, box: tuple[float, float, float, float], step: float) -> list[np.ndarray]:
    """The parts of a polyline inside the footprint ``box`` (xmin, ymin, xmax, ymax), sampled ``step`` apart at most."""
    import shapely

    inside = shapely.LineString(line_mm).intersection(shapely.box(*box))
    parts = [g for g in getattr(inside, "geoms", [inside]) if g.geom_type == "LineString" and not g.is_empty]
    return [shapely.get_coordinates(shapely.segmentize(g, step)) for g in parts if g.length > 0]


def engrave_pass(hf: Heightfield, m: Model, s: MillSettings, lines: Iterable, res: float) -> list[np.ndarray]:
    """Cuts (each an (N, 3) array of X, Y, Z in mm from the model's SW corner) that engrave ``lines``.

    ``res`` is the sampling step along the path and of the surface under the cutter (mm).
    """
    if m.nodes is None:
        raise TerrainParameterError("engrave", "the model was sampled without its grid heights")
    nodes, cell = m.nodes, m.cell
    mx, my, _ = m.size
    # kept the cutter's radius inside the footprint: beyond it stands material the planner does not model
    # (the margin's stock top, the strips of a block wider than the model)
    r = s.engrave_radius
    box = (r, r, mx - r, my - r)
    if not (box[2] > box[0] and box[3] > box[1]):
        raise TerrainParameterError("engrave_radius", f"a {r:g} mm cutter kept inside the {mx:.1f} x {my:.1f} mm "
                                                      f"model leaves no room to engrave")

    def surface(x: np.ndarray, y: np.ndarray) -> np.ndarray:  # the model's bilinear surface, edges extended
        return ndimage.map_coordinates(nodes, [np.clip(y / cell, 0, nodes.shape[0] - 1),
                                               np.clip(x / cell, 0, nodes.shape[1] - 1)], order=1, mode="nearest")

    # the cutter's footprint sampled res/2 apart (its axis included), and the underside's height there
    h = res / 2
    n = int(math.floor(s.engrave_radius / h))
    oy, ox = np.mgrid[-n:n + 1, -n:n + 1] * h
    dist = np.hypot(ox, oy)
    within = dist <= s.engrave_radius + 1e-12
    ox, oy = ox[within], oy[within]
    prof = cutter_profile(s, dist[within])
    cuts = []
    x0, y0 = hf.origin
    for line in engrave_lines(lines):
        mm = np.column_stack([(line[:, 0] - x0) * m.scale, (line[:, 1] - y0) * m.scale])
        for part in _clip(mm, box, res):
            tip = np.empty(len(part))
            for a in range(0, len(part), 512):  # chunks: 512 path points × the footprint's samples
                p = part[a:a + 512]
                qx, qy = p[:, :1] + ox[None, :], p[:, 1:] + oy[None, :]
                tip[a:a + 512] = (surface(qx, qy) - prof[None, :]).max(axis=1) - s.engrave_depth
            cuts.append(np.column_stack([part, tip]))
    return _nearest_first(cuts)


def _nearest_first(cuts: list[np.ndarray]) -> list[np.ndarray]:
    """The cuts in a greedy nearest-neighbour order from X0 Y0, each run from whichever end is nearer
    (rapids between many short roads add up; the order changes no cut)."""
    if len(cuts) < 2:
        return cuts
    ends = np.array([[c[0, 0], c[0, 1], c[-1, 0], c[-1, 1]] for c in cuts])
    left = np.ones(len(cuts), bool)
    pos = np.zeros(2)
    out = []
    for _ in range(len(cuts)):
        d0 = np.where(left, np.hypot(ends[:, 0] - pos[0], ends[:, 1] - pos[1]), np.inf)
        d1 = np.where(left, np.hypot(ends[:, 2] - pos[0], ends[:, 3] - pos[1]), np.inf)
        k0, k1 = int(np.argmin(d0)), int(np.argmin(d1))
        k, backwards = (k1, True) if d1[k1] < d0[k0] else (k0, False)
        left[k] = False
        cut = cuts[k][::-1] if backwards else cuts[k]
        out.append(cut)
        pos = cut[-1, :2]
    return out
