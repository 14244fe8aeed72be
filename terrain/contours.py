"""Contour lines (iso-lines) of a heightfield, exported as SVG and GeoJSON, and a contour-map picture.

Lines come from ``contourpy`` (marching squares with linear interpolation
along cell edges), in world metres: grid point (i, j) is at
(origin_x + i·spacing, origin_y + j·spacing). No-data cells are masked, so
lines stop at no-data instead of running into fill values. A closed line
repeats its first point at its end.

SVG is drawn north up (SVG's y runs down, so y is flipped) with every
``index_every``-th level of the interval drawn heavier, the cartographer's
index contour. GeoJSON holds one Feature per level, a MultiLineString with
``properties.level``; coordinates are the local metres of docs/conventions.md, not
longitude/latitude (RFC 7946's default), so tell GIS software the CRS.

Example
-------
>>> from terrain.heightfield import Heightfield
>>> y, x = np.mgrid[-10:11, -10:11].astype(np.float32)
>>> hf = Heightfield(np.hypot(x, y), spacing=1.0, origin=(-10.0, -10.0))
>>> cs = contour_lines(hf, levels=[3.0, 6.0])
>>> [len(lines) for lines in cs.lines], round(cs.length(1) / (2 * np.pi * 6.0), 2)
([1, 1], 1.0)
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass

import numpy as np

from .errors import TerrainError, TerrainParameterError
from .formats._atomic import atomic_path
from .heightfield import Heightfield

__all__ = ["ContourSet", "contour_levels", "contour_lines", "write_contours_svg", "write_contours_geojson",
           "write_contour_map"]


@dataclass(frozen=True, eq=False)
class ContourSet:
    """Contour lines per level: ``lines[k]`` is a tuple of (p, 2) arrays of x, y metres at ``levels[k]``.

    ``interval`` and ``base`` are set when the levels came from an interval
    (they decide which lines are index contours); ``extent`` is the
    heightfield's (xmin, ymin, xmax, ymax).
    """

    levels: np.ndarray
    lines: tuple[tuple[np.ndarray, ...], ...]
    extent: tuple[float, float, float, float]
    interval: float | None = None
    base: float = 0.0

    @property
    def n_lines(self) -> int:
        return sum(len(ls) for ls in self.lines)

    def is_index(self, k: int, every: int = 5) -> bool:
        """Whether level k is an index contour (a multiple of ``every`` intervals above ``base``)."""
        if self.interval is None or every <= 0:
            return False
        steps = (self.levels[k] - self.base) / self.interval
        return bool(round(steps) % every == 0)

    def length(self, k: int) -> float:
        """Total plan length of the lines at level k, in metres."""
        return float(sum(np.hypot(*np.diff(l, axis=0).T).sum() for l in self.lines[k]))


def contour_levels(lo: float, hi: float, interval: float, base: float = 0.0) -> np.ndarray:
    """The levels base + k·interval that lie within [lo, hi].

    Example
    -------
    >>> contour_levels(-12.0, 37.0, 10.0).tolist()
    [-10.0, 0.0, 10.0, 20.0, 30.0]
    """
    interval = float(interval)
    if not (math.isfinite(interval) and interval > 0):
        raise TerrainParameterError("interval", f"must be a positive number of metres, got {interval}")
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return np.zeros(0)
    k0, k1 = math.ceil((lo - base) / interval - 1e-9), math.floor((hi - base) / interval + 1e-9)
    if k1 - k0 > 100_000:
        raise TerrainParameterError("interval", f"{interval:g} m gives {k1 - k0 + 1} levels over {lo:g}..{hi:g} m; too many")
    return base + interval * np.arange(k0, k1 + 1, dtype=np.float64)


def contour_lines(hf: Heightfield, interval: float | None = None, levels=None, *, base: float = 0.0) -> ContourSet:
    """Iso-lines of ``hf`` at every ``interval`` metres (offset by ``base``) or at the given ``levels``.

    Example
    -------
    >>> hf = Heightfield(np.array([[0, 0, 0], [0, 10, 0], [0, 0, 0]], np.float32), spacing=1.0)
    >>> cs = contour_lines(hf, levels=[5.0])
    >>> np.round(cs.lines[0][0][:2], 3).tolist()
    [[0.5, 1.0], [1.0, 0.5]]
    """
    import contourpy

    if (interval is None) == (levels is None):
        raise TerrainError("give a contour interval or a list of levels (one of them)")
    if levels is None:
        lo, hi = hf.height_range()
        levs = contour_levels(lo, hi, interval, base)
    else:
        levs = np.asarray(sorted(float(v) for v in np.atleast_1d(levels)), dtype=np.float64)
        if not np.isfinite(levs).all():
            raise TerrainParameterError("levels", f"must be finite numbers, got {levels}")
    ny, nx = hf.shape
    x = hf.origin[0] + np.arange(nx) * hf.spacing
    y = hf.origin[1] + np.arange(ny) * hf.spacing
    z = hf.heights.astype(np.float64)
    if hf.nodata is not None:
        z = np.ma.array(z, mask=hf.nodata)
    gen = contourpy.contour_generator(x, y, z, name="serial", line_type=contourpy.LineType.Separate)
    lines = tuple(tuple(np.asarray(l, np.float64) for l in gen.lines(lev)) for lev in levs)
    return ContourSet(levs, lines, hf.extent, None if interval is None else float(interval), float(base))


# -- export ------------------------------------------------------------------------------------
def write_contours_svg(path: str | os.PathLike, cs: ContourSet, *, width: int = 1000,
                       index_every: int = 5, stroke: str = "#5a3a1a") -> None:
    """An SVG of the contour lines, north up, ``width`` pixels wide (height by the aspect ratio).

    Example
    -------
    >>> import tempfile
    >>> y, x = np.mgrid[-10:11, -10:11].astype(np.float32)
    >>> hf = Heightfield(np.hypot(x, y), spacing=1.0)
    >>> p = os.path.join(tempfile.mkdtemp(), "c.svg")
    >>> write_contours_svg(p, contour_lines(hf, levels=[2.0, 4.0, 6.0]))
    >>> open(p).read().count("<path")
    3
    """
    xmin, ymin, xmax, ymax = cs.extent
    k = width / (xmax - xmin)
    height = max(1, round((ymax - ymin) * k))
    out = [f'<?xml version="1.0" encoding="UTF-8"?>\n'
           f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'viewBox="0 0 {width} {height}">\n'
           f'<desc>contours every {cs.interval if cs.interval else "given level"} m; '
           f'extent {xmin:g} {ymin:g} {xmax:g} {ymax:g} m; 1 px = {1 / k:g} m</desc>\n'
           f'<g fill="none" stroke="{stroke}" stroke-linejoin="round" stroke-linecap="round">\n']
    for i, (lev, lines) in enumerate(zip(cs.levels, cs.lines)):
        if not lines:
            continue
        parts = []
        for l in lines:
            px = (l[:, 0] - xmin) * k
            py = (ymax - l[:, 1]) * k
            pts = " ".join(f"{a:.2f},{b:.2f}" for a, b in zip(px, py))
            parts.append(f"M{pts}" + ("Z" if len(l) > 2 and np.array_equal(l[0], l[-1]) else ""))
        w = 1.6 if cs.is_index(i, index_every) else 0.6
        out.append(f'<path data-level="{lev:g}" stroke-width="{w}" d="{" ".join(parts)}"/>\n')
    out.append("</g>\n</svg>\n")
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as fh:
        fh.write("".join(out))


def write_contours_geojson(path: str | os.PathLike, cs: ContourSet, *, index_every: int = 5) -> None:
    """A GeoJSON FeatureCollection: one MultiLineString Feature per level that has lines.

    Coordinates are metres on the project's local axes, rounded to the millimetre.

    Example
    -------
    >>> import tempfile
    >>> y, x = np.mgrid[-10:11, -10:11].astype(np.float32)
    >>> p = os.path.join(tempfile.mkdtemp(), "c.geojson")
    >>> write_contours_geojson(p, contour_lines(Heightfield(np.hypot(x, y), 1.0), levels=[4.0]))
    >>> json.load(open(p))["features"][0]["properties"]["level"]
    4.0
    """
    features = []
    for i, (lev, lines) in enumerate(zip(cs.levels, cs.lines)):
        if not lines:
            continue
        features.append({
            "type": "Feature",
            "properties": {"level": float(lev), "index": cs.is_index(i, index_every)},
            "geometry": {"type": "MultiLineString",
                         "coordinates": [np.round(l, 3).tolist() for l in lines]},
        })
    doc = {"type": "FeatureCollection",
           "properties": {"units": "m", "crs": "local (tgs-farm docs/conventions.md)",
                          "interval": cs.interval, "extent": list(cs.extent)},
           "features": features}
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as fh:
        json.dump(doc, fh, separators=(",", ":"))


def write_contour_map(path: str | os.PathLike, hf: Heightfield, cs: ContourSet, *, width: int = 1200,
                      cmap: str = "terrain", index_every: int = 5, title: str | None = None) -> None:
    """A contour-map picture: height-tinted heightfield, the contour lines, axes in metres.

    Drawn with matplotlib's Agg canvas (no pyplot state) and written through
    :func:`projections.imageio.write_image`, atomically; the format follows the
    extension (PNG normally).

    Example
    -------
    >>> import tempfile
    >>> y, x = np.mgrid[0:50, 0:60].astype(np.float32)
    >>> hf = Heightfield(np.hypot(x - 30, y - 25), spacing=10.0)
    >>> p = os.path.join(tempfile.mkdtemp(), "map.png")
    >>> write_contour_map(p, hf, contour_lines(hf, 5.0), width=400)
    >>> os.path.getsize(p) > 0
    True
    """
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection
        from matplotlib.figure import Figure
    except ImportError:
        raise TerrainError("the contour-map picture needs matplotlib (pip install matplotlib)") from None
    from projections.imageio import write_image

    xmin, ymin, xmax, ymax = hf.extent
    aspect = (ymax - ymin) / (xmax - xmin)
    dpi = 100
    fig = Figure(figsize=(width / dpi, max(2.0, width / dpi * aspect * 0.72 + 1.0)), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    z = np.ma.array(hf.heights, mask=hf.nodata if hf.nodata is not None else False)
    half = hf.spacing / 2
    im = ax.imshow(z, origin="lower", cmap=cmap, interpolation="nearest",
                   extent=(xmin - half, xmax + half, ymin - half, ymax + half))
    for heavy in (False, True):
        segs = [l for i, ls in enumerate(cs.lines) if cs.is_index(i, index_every) == heavy for l in ls]
        if segs:
            ax.add_collection(LineCollection(segs, colors="k", linewidths=1.2 if heavy else 0.5, alpha=0.8))
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")
    ax.set_aspect("equal")
    ax.set_title(title or (f"contours every {cs.interval:g} m" if cs.interval else "contours"))
    fig.colorbar(im, ax=ax, label="height (m)", shrink=0.8)
    fig.tight_layout()
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    write_image(path, np.ascontiguousarray(rgba[..., :3]))
