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

__all__ = ["ContourSet", "ContourLabel", "contour_levels", "contour_lines", "label_contours", "cut_gaps",
           "write_contours_svg", "write_contours_geojson", "write_contour_map", "LABEL_CHOICES"]

#: which contours get elevation labels: none, the index contours, or every one
LABEL_CHOICES = ("none", "index", "all")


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


# -- elevation labels along the lines ---------------------------------------------------------
#: width of one character of the label font in text heights (digits of DejaVu Sans are 0.64 em wide)
CHAR_WIDTH = 0.64
#: how far (in text heights) a labelled stretch of line may stray from its chord: a circle takes a label
#: of length L only when its radius is at least about L² / (8 · STRAY · size)
STRAY = 0.15


@dataclass(frozen=True)
class ContourLabel:
    """An elevation label set in a contour line.

    ``x, y`` (metres) is a vertex of line ``line`` of level ``k``, so it lies exactly on the contour;
    ``angle`` is the direction of the line there in degrees counter-clockwise from east, in
    (−90, 90] so the text reads left to right; ``length`` is the stretch of line (metres) the label
    covers and :func:`cut_gaps` removes; ``size`` the text height in metres.
    """

    k: int
    level: float
    text: str
    x: float
    y: float
    angle: float
    length: float
    size: float
    line: int
    arc: float  # where along the line (metres from its first point) the label's centre is


def _arc(line: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(line, axis=0).T))])


def _at(line: np.ndarray, t: np.ndarray, s) -> np.ndarray:
    """Points at arc lengths ``s`` along ``line`` (arc lengths ``t`` at its vertices)."""
    return np.column_stack([np.interp(s, t, line[:, 0]), np.interp(s, t, line[:, 1])])


def _stretch(line: np.ndarray, t: np.ndarray, a: float, b: float) -> np.ndarray:
    """The part of the line between arc lengths a < b, ends interpolated."""
    inner = (t > a) & (t < b)
    return np.vstack([_at(line, t, a), line[inner], _at(line, t, b)])


def _straight_enough(piece: np.ndarray, size: float, max_turn: float) -> bool:
    """Whether a label may sit on ``piece``: its two halves' chords turn by at most ``max_turn`` degrees
    and no point strays more than ``STRAY`` text heights from the whole chord (no label on a tight
    curve; the small zigzag of marching squares' vertices does not count as bending)."""
    chord = piece[-1] - piece[0]
    n = math.hypot(*chord)
    if n <= 1e-12:
        return False
    rel = piece - piece[0]
    if (np.abs(chord[0] * rel[:, 1] - chord[1] * rel[:, 0]) / n).max() > STRAY * size:
        return False
    t = _arc(piece)
    mid = _at(piece, t, t[-1] / 2)[0]
    a, b = mid - piece[0], piece[-1] - mid
    turn = math.degrees(abs(math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1])))
    return turn <= max_turn


def label_contours(cs: ContourSet, *, size: float, spacing: float | None = None, which: str = "index",
                   index_every: int = 5, max_turn: float = 20.0, fmt: str = "{:g}") -> tuple[ContourLabel, ...]:
    """Elevation labels along the contour lines: one every ``spacing`` metres of line (default 25 text
    heights) on the index contours (``which="index"``, the default) or on all of them (``"all"``).

    ``size`` is the text height in metres (a label is about 0.64·size per character long plus a
    character's room either side). A label goes only where its stretch of line is nearly straight (its
    halves turn by at most ``max_turn`` degrees and it strays at most ``STRAY``·size from its chord), lies inside the
    map, and keeps clear of labels already placed and of the level's other lines (no vertex of another
    line of its level, or of its own beyond the label's stretch, within the text's box: lines of other
    levels may pass beneath it, as on printed maps); its centre is a vertex of the line, so it is on the
    contour at its elevation.

    Example
    -------
    >>> y, x = np.mgrid[-50:51, -50:51].astype(np.float32)
    >>> cs = contour_lines(Heightfield(np.hypot(x, y), spacing=1.0, origin=(-50.0, -50.0)), interval=8.0)
    >>> labels = label_contours(cs, size=3.0, which="all")
    >>> sorted({l.text for l in labels}), all(abs(np.hypot(l.x, l.y) - l.level) < 0.05 for l in labels)
    (['24', '32', '40', '48', '56'], True)
    """
    if which not in LABEL_CHOICES:
        raise TerrainParameterError("labels", f"expected one of {', '.join(LABEL_CHOICES)}, got {which!r}")
    if not (math.isfinite(size) and size > 0):
        raise TerrainParameterError("label_size", f"must be a positive text height in metres, got {size}")
    spacing = 25.0 * size if spacing is None else float(spacing)
    if not (math.isfinite(spacing) and spacing > 0):
        raise TerrainParameterError("label_spacing", f"must be a positive length in metres, got {spacing}")
    if which == "none":
        return ()
    from scipy.spatial import cKDTree

    xmin, ymin, xmax, ymax = cs.extent
    placed: list[ContourLabel] = []
    # every vertex of every line, to keep other lines of the same level (touching at a saddle, or the
    # line itself coming back) out from under a label's text; lines of other levels may pass beneath it
    flat = [(k, n, line) for k, lines in enumerate(cs.lines) for n, line in enumerate(lines)]
    if not flat:
        return ()
    vertices = np.concatenate([line for _, _, line in flat])
    owner = np.repeat(np.arange(len(flat)), [len(line) for _, _, line in flat])
    arcs = np.concatenate([_arc(line) for _, _, line in flat])
    gid = {(k, n): g for g, (k, n, _) in enumerate(flat)}
    level_of = np.array([k for k, _, _ in flat])[owner]
    tree = cKDTree(vertices)

    def text_box_is_clear(g: int, s: float, centre: np.ndarray, u: np.ndarray, half: float) -> bool:
        hits = np.asarray(tree.query_ball_point(centre, math.hypot(half, 0.6 * size)), np.int64)
        rel = vertices[hits] - centre
        own = (owner[hits] == g) & (np.abs(arcs[hits] - s) <= half * 1.05 + 1e-9) | (level_of[hits] != flat[g][0])
        along = rel[:, 0] * u[0] + rel[:, 1] * u[1]
        across = rel[:, 0] * u[1] - rel[:, 1] * u[0]
        return not np.any(~own & (np.abs(along) <= half) & (np.abs(across) <= 0.6 * size))

    for k, (level, lines) in enumerate(zip(cs.levels, cs.lines)):
        if which == "index" and not cs.is_index(k, index_every):
            continue
        text = fmt.format(float(level))
        length = CHAR_WIDTH * size * (len(text) + 2)
        half = length / 2
        for n, line in enumerate(lines):
            t = _arc(line)
            total = t[-1]
            if total < 2 * length:
                continue
            wanted = np.arange(min(spacing / 2, total / 2), total - half, spacing)
            for s0 in wanted:
                # the vertices near the wanted spot, nearest first: the first that takes a label gets it
                near = np.flatnonzero((t >= half) & (t <= total - half) & (np.abs(t - s0) <= spacing / 2))
                for v in near[np.argsort(np.abs(t[near] - s0), kind="stable")]:
                    s = float(t[v])
                    x, y = (float(c) for c in line[v])
                    if not (xmin + half <= x <= xmax - half and ymin + half <= y <= ymax - half):
                        continue
                    if any(math.hypot(x - o.x, y - o.y) < half + o.length / 2 + size for o in placed):
                        continue
                    piece = _stretch(line, t, s - half, s + half)
                    if not _straight_enough(piece, size, max_turn):
                        continue
                    chord = piece[-1] - piece[0]
                    if not text_box_is_clear(gid[(k, n)], s, line[v], chord / math.hypot(*chord), half):
                        continue
                    angle = math.degrees(math.atan2(chord[1], chord[0]))
                    if angle > 90:
                        angle -= 180
                    elif angle <= -90:
                        angle += 180
                    placed.append(ContourLabel(k, float(level), text, x, y, angle, length, float(size), n, s))
                    break
    return tuple(placed)


def cut_gaps(cs: ContourSet, labels) -> ContourSet:
    """The contour set with each label's stretch of line removed (the gap the text sits in).

    A closed line cut once becomes one open line running from the gap's end round to its start.
    """
    by_line: dict[tuple[int, int], list[ContourLabel]] = {}
    for lab in labels:
        by_line.setdefault((lab.k, lab.line), []).append(lab)
    out = []
    for k, lines in enumerate(cs.lines):
        pieces = []
        for n, line in enumerate(lines):
            cuts = sorted(by_line.get((k, n), ()), key=lambda l: l.arc)
            if not cuts:
                pieces.append(line)
                continue
            t = _arc(line)
            total = t[-1]
            gaps = [(max(0.0, l.arc - l.length / 2), min(total, l.arc + l.length / 2)) for l in cuts]
            keep = [(b0, a1) for (_, b0), (a1, _) in zip(gaps[:-1], gaps[1:]) if a1 > b0]
            closed = len(line) > 2 and np.array_equal(line[0], line[-1])
            if closed:  # the piece from the last gap round past the first point to the first gap
                wrap = [_stretch(line, t, gaps[-1][1], total)[:-1], _stretch(line, t, 0.0, gaps[0][0])]
                pieces.append(np.vstack(wrap))
            else:
                keep = [(0.0, gaps[0][0])] + keep + [(gaps[-1][1], total)]
            pieces += [_stretch(line, t, a, b) for a, b in keep if b - a > 1e-9]
        out.append(tuple(p for p in pieces if len(p) >= 2))
    return ContourSet(cs.levels, tuple(out), cs.extent, cs.interval, cs.base)


# -- export ------------------------------------------------------------------------------------
def write_contours_svg(path: str | os.PathLike, cs: ContourSet, *, width: int = 1000,
                       index_every: int = 5, stroke: str = "#5a3a1a", labels: str = "none",
                       label_size: float = 11.0, label_spacing: float | None = None) -> tuple[ContourLabel, ...]:
    """An SVG of the contour lines, north up, ``width`` pixels wide (height by the aspect ratio).

    ``labels`` (none, index, all): elevation labels ``label_size`` px high set in the lines
    (:func:`label_contours`, every ``label_spacing`` px of line), the lines cut under them; each is a
    ``<text data-level=…>`` centred on its point of the line and rotated to it. Returns the labels.

    Example
    -------
    >>> import tempfile
    >>> y, x = np.mgrid[-10:11, -10:11].astype(np.float32)
    >>> hf = Heightfield(np.hypot(x, y), spacing=1.0)
    >>> p = os.path.join(tempfile.mkdtemp(), "c.svg")
    >>> write_contours_svg(p, contour_lines(hf, levels=[2.0, 4.0, 6.0]))
    ()
    >>> open(p).read().count("<path")
    3
    """
    xmin, ymin, xmax, ymax = cs.extent
    k = width / (xmax - xmin)
    height = max(1, round((ymax - ymin) * k))
    placed = label_contours(cs, size=label_size / k, spacing=None if label_spacing is None else label_spacing / k,
                            which=labels, index_every=index_every)
    drawn = cut_gaps(cs, placed) if placed else cs
    out = [f'<?xml version="1.0" encoding="UTF-8"?>\n'
           f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'viewBox="0 0 {width} {height}">\n'
           f'<desc>contours every {cs.interval if cs.interval else "given level"} m; '
           f'extent {xmin:g} {ymin:g} {xmax:g} {ymax:g} m; 1 px = {1 / k:g} m</desc>\n'
           f'<g fill="none" stroke="{stroke}" stroke-linejoin="round" stroke-linecap="round">\n']
    for i, (lev, lines) in enumerate(zip(drawn.levels, drawn.lines)):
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
    out.append("</g>\n")
    if placed:
        out.append(f'<g fill="{stroke}" font-family="DejaVu Sans, sans-serif" font-size="{label_size:g}" '
                   f'text-anchor="middle" dominant-baseline="central">\n')
        for lab in placed:
            px, py = (lab.x - xmin) * k, (ymax - lab.y) * k
            out.append(f'<text data-level="{lab.level:g}" x="{px:.2f}" y="{py:.2f}" '
                       f'transform="rotate({-lab.angle:.2f} {px:.2f} {py:.2f})">{lab.text}</text>\n')
        out.append("</g>\n")
    out.append("</svg>\n")
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as fh:
        fh.write("".join(out))
    return placed


def write_contours_geojson(path: str | os.PathLike, cs: ContourSet, *, index_every: int = 5, georef=None) -> None:
    """A GeoJSON FeatureCollection: one MultiLineString Feature per level that has lines.

    Coordinates are metres on the project's local axes, rounded to the millimetre; with the terrain's
    ``georef`` (:class:`terrain.geo.GeoRef`) they are its CRS's (local + offset) and the file names the
    CRS in a ``crs`` member (an OGC URN for an EPSG code), so GIS software places the lines.

    Example
    -------
    >>> import tempfile
    >>> y, x = np.mgrid[-10:11, -10:11].astype(np.float32)
    >>> p = os.path.join(tempfile.mkdtemp(), "c.geojson")
    >>> write_contours_geojson(p, contour_lines(Heightfield(np.hypot(x, y), 1.0), levels=[4.0]))
    >>> json.load(open(p))["features"][0]["properties"]["level"]
    4.0
    """
    shift = np.zeros(2) if georef is None else np.asarray(georef.offset, np.float64)
    features = []
    for i, (lev, lines) in enumerate(zip(cs.levels, cs.lines)):
        if not lines:
            continue
        features.append({
            "type": "Feature",
            "properties": {"level": float(lev), "index": cs.is_index(i, index_every)},
            "geometry": {"type": "MultiLineString",
                         "coordinates": [np.round(l + shift, 3).tolist() for l in lines]},
        })
    doc: dict = {"type": "FeatureCollection"}
    if georef is not None:  # before the features, where readers look for it
        doc["crs"] = {"type": "name", "properties": {"name": _crs_name(georef.crs)}}
    doc["properties"] = {"units": "m", "crs": "local (tgs-farm docs/conventions.md)" if georef is None else georef.crs,
                         "interval": cs.interval, "extent": list(cs.extent)}
    doc["features"] = features
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as fh:
        json.dump(doc, fh, separators=(",", ":"))


def _crs_name(crs: str) -> str:
    """A CRS as GeoJSON's (2008) ``crs`` member names it: an OGC URN for an EPSG code, else as given."""
    from pyproj import CRS

    code = CRS.from_user_input(crs).to_epsg()
    return f"urn:ogc:def:crs:EPSG::{code}" if code else crs


def write_contour_map(path: str | os.PathLike, hf: Heightfield, cs: ContourSet, *, width: int = 1200,
                      cmap: str = "terrain", index_every: int = 5, title: str | None = None, labels: str = "none",
                      label_size: float = 11.0, label_spacing: float | None = None) -> tuple[ContourLabel, ...]:
    """A contour-map picture: height-tinted heightfield, the contour lines, axes in metres.

    ``labels``, ``label_size`` (px) and ``label_spacing`` (px of line) as for :func:`write_contours_svg`;
    the labels are placed once the map's scale is known (after layout). Returns them.

    Drawn with matplotlib's Agg canvas (no pyplot state) and written through
    :func:`projections.imageio.write_image`, atomically; the format follows the
    extension (PNG normally).

    Example
    -------
    >>> import tempfile
    >>> y, x = np.mgrid[0:50, 0:60].astype(np.float32)
    >>> hf = Heightfield(np.hypot(x - 30, y - 25), spacing=10.0)
    >>> p = os.path.join(tempfile.mkdtemp(), "map.png")
    >>> len(write_contour_map(p, hf, contour_lines(hf, 5.0), width=400, labels="all")) > 0
    True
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
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")
    ax.set_aspect("equal")
    ax.set_title(title or (f"contours every {cs.interval:g} m" if cs.interval else "contours"))
    fig.colorbar(im, ax=ax, label="height (m)", shrink=0.8)
    fig.tight_layout()
    canvas.draw()  # the layout is fixed now: the map's pixels per metre place the labels
    (x0, y0), (x1, _) = ax.transData.transform([[0.0, 0.0], [1.0, 0.0]])
    per_metre = abs(x1 - x0)
    placed = label_contours(cs, size=label_size / per_metre, which=labels, index_every=index_every,
                            spacing=None if label_spacing is None else label_spacing / per_metre)
    drawn = cut_gaps(cs, placed) if placed else cs
    for heavy in (False, True):
        segs = [l for i, ls in enumerate(drawn.lines) if drawn.is_index(i, index_every) == heavy for l in ls]
        if segs:
            ax.add_collection(LineCollection(segs, colors="k", linewidths=1.2 if heavy else 0.5, alpha=0.8))
    if placed:
        from matplotlib import patheffects

        halo = [patheffects.withStroke(linewidth=2.5, foreground="white")]
        for lab in placed:
            ax.text(lab.x, lab.y, lab.text, rotation=lab.angle, rotation_mode="anchor", ha="center", va="center",
                    fontsize=label_size * 72.0 / dpi, color="k", path_effects=halo, clip_on=True)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    write_image(path, np.ascontiguousarray(rgba[..., :3]))
    return placed
