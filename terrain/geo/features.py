"""Styles for vector features and what a renderer draws from them: line segments and polygon fills.

:class:`FeatureStyle` and :class:`Overlay` are spec dataclasses (``render: {overlays: [{path: roads.gpkg,
style: {colour: [1, 0.8, 0], width: 3, units: px, by: kind, colours: {river: [0.1, 0.3, 1]}}}]}``).
:func:`segments` turns :class:`~terrain.geo.vectors.Features` into a :class:`SegmentSet` (one row per
straight piece of every line, coloured and sized by the style), :func:`polygon_mask` fills the
polygons into an RGBA ground texture on the terrain's grid, and :func:`point_labels` lists the
points' labels. Colours are given in sRGB (0..1, as a colour picker shows them) and come out linear,
the renderer's working space.

Polygon fills are rasterised with matplotlib's Agg renderer: it computes each pixel's exact
covered area (true antialiasing, holes by the non-zero rule on oriented rings) in C, where point
sampling with shapely + numpy needs many samples per pixel to reach the same edge quality.

Example
-------
>>> from terrain.geo.vectors import Features, Line
>>> f = Features(lines=(Line(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 5.0]]), {"kind": "road"}),))
>>> s = segments(f, FeatureStyle(colour=(1.0, 1.0, 1.0), width=4.0, units="m"))
>>> s.xy0.tolist(), s.xy1.tolist(), s.width.tolist(), s.pixels.tolist(), s.rgba[0].tolist()
([[0.0, 0.0], [10.0, 0.0]], [[10.0, 0.0], [10.0, 5.0]], [4.0, 4.0], [False, False], [1.0, 1.0, 1.0, 1.0])
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ..errors import TerrainParameterError
from .vectors import Features

__all__ = ["FeatureStyle", "Overlay", "SegmentSet", "PointLabel", "segments", "polygon_mask", "point_labels",
           "srgb_to_linear"]


def srgb_to_linear(c) -> np.ndarray:
    """sRGB-encoded values (0..1) to linear light (IEC 61966-2-1)."""
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _colour_problem(value) -> str | None:
    try:
        ok = len(value) == 3 and all(isinstance(v, (int, float)) and 0.0 <= v <= 1.0 for v in value)
    except TypeError:
        ok = False
    return None if ok else f"expected [r, g, b] with each 0..1 (sRGB), got {value!r}"


@dataclass(frozen=True)
class FeatureStyle:
    """How the features of one file are drawn."""

    colour: tuple[float, float, float] = field(default=(0.85, 0.1, 0.1), metadata={
        "doc": "Colour [r, g, b], each 0..1, sRGB as a colour picker shows it (converted to linear for rendering)."})
    width: float = field(default=2.0, metadata={"doc": "Line width, in metres on the ground or in screen pixels (units)."})
    units: Literal["m", "px"] = field(default="px", metadata={
        "doc": "Units of width: m (metres on the ground, thinner with distance) or px (screen pixels at any distance)."})
    by: str | None = field(default=None, metadata={
        "doc": "A property name: each feature's colour is colours[its value] (colour when the value is not listed)."})
    colours: dict = field(default_factory=dict, hash=False, metadata={  # hash=False: styles stay hashable
        "doc": "Property value → [r, g, b] (sRGB 0..1), used with by, e.g. {river: [0.1, 0.3, 1], road: [1, 0.8, 0]}."})
    label: str | None = field(default=None, metadata={"doc": "A property name whose value labels each point feature."})
    opacity: float = field(default=1.0, metadata={"doc": "Opacity 0..1 of lines, fills and labels."})
    fill: bool = field(default=True, metadata={"doc": "Fill polygons (lakes, parks) on the ground."})
    outline: bool = field(default=False, metadata={"doc": "Also draw polygon rings as lines, width as for lines."})

    def validate(self) -> list[tuple[str, str]]:
        out = []
        problem = _colour_problem(self.colour)
        if problem:
            out.append(("colour", problem))
        if not (isinstance(self.width, (int, float)) and math.isfinite(self.width) and self.width > 0):
            out.append(("width", f"must be a positive number, got {self.width!r}"))
        if self.units not in ("m", "px"):
            out.append(("units", f"expected m or px, got {self.units!r}"))
        if not (isinstance(self.opacity, (int, float)) and 0.0 <= self.opacity <= 1.0):
            out.append(("opacity", f"expected a number 0..1, got {self.opacity!r}"))
        if not isinstance(self.colours, dict):
            out.append(("colours", f"expected a mapping of property value → [r, g, b], got {self.colours!r}"))
        else:
            for key, value in self.colours.items():
                problem = _colour_problem(value)
                if problem:
                    out.append(("colours", f"{key}: {problem}"))
            if self.colours and self.by is None:
                out.append(("colours", "colours are looked up by a property: name it with by"))
        return out

    def colour_of(self, properties: dict) -> tuple[float, float, float]:
        """The sRGB colour of a feature with these properties."""
        if self.by is None or not self.colours:
            return tuple(self.colour)
        value = properties.get(self.by)
        if value in self.colours:
            return tuple(self.colours[value])
        by_text = {str(k): v for k, v in self.colours.items()}  # YAML keys are strings, properties may be numbers
        return tuple(by_text.get(str(value), self.colour))

    def rgba_of(self, properties: dict) -> np.ndarray:
        """Linear RGBA (float32) of a feature: its colour in linear light, alpha the opacity."""
        return np.append(srgb_to_linear(self.colour_of(properties)), self.opacity).astype(np.float32)


@dataclass(frozen=True)
class Overlay:
    """A vector file drawn over the terrain."""

    path: str = field(default="", metadata={"path": True, "doc": "GeoJSON, GeoPackage, Shapefile or GPX file (any CRS it names; GeoJSON and GPX are lon/lat)."})
    style: FeatureStyle = field(default_factory=FeatureStyle, metadata={"doc": "How its features are drawn."})
    layer: str | None = field(default=None, metadata={"doc": "Which layer of the file (default: all of them)."})

    def validate(self) -> list[tuple[str, str]]:
        import os

        from .vectors import FEATURE_FORMATS

        out = []
        if not self.path:
            out.append(("path", "a feature file is required"))
        elif os.path.splitext(self.path)[1].lower() not in FEATURE_FORMATS:
            out.append(("path", f"{self.path}: expected a feature file ({', '.join(sorted(FEATURE_FORMATS))})"))
        elif not os.path.isfile(self.path):
            out.append(("path", f"no such file: {self.path}"))
        else:  # the headers as the reader checks them: format, layer, CRS
            from ..errors import FeatureFileError
            from .vectors import check_feature_file

            try:
                check_feature_file(self.path, layer=self.layer)
            except FeatureFileError as exc:
                out.append(("layer" if "no layer" in exc.message else "path", str(exc)))
        style = self.style if isinstance(self.style, FeatureStyle) else None
        if style is not None:
            out += [(f"style.{name}", message) for name, message in style.validate()]
        return out

    def inputs(self) -> tuple[str, ...]:
        """The files reading it opens (a Shapefile's sidecars too), for a planner's task inputs."""
        import os

        base, ext = os.path.splitext(self.path)
        if ext.lower() != ".shp":
            return (self.path,)
        return (self.path, *(base + e for e in (".shx", ".dbf", ".prj", ".cpg") if os.path.exists(base + e)))

    def read(self, georef) -> Features:
        """The file's features in the terrain's local metres (:func:`terrain.geo.vectors.read_features`)."""
        from .vectors import read_features

        return read_features(self.path, georef, layer=self.layer)


@dataclass(frozen=True, eq=False)
class SegmentSet:
    """Straight pieces of lines to draw: row k runs from ``xy0[k]`` to ``xy1[k]`` (local metres, float64),
    in linear ``rgba[k]`` (float32), ``width[k]`` wide (float32) in screen pixels where ``pixels[k]``,
    else in metres."""

    xy0: np.ndarray
    xy1: np.ndarray
    rgba: np.ndarray
    width: np.ndarray
    pixels: np.ndarray

    def __len__(self) -> int:
        return len(self.xy0)

    @classmethod
    def empty(cls) -> "SegmentSet":
        return cls(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 4), np.float32), np.zeros(0, np.float32),
                   np.zeros(0, bool))

    @classmethod
    def concat(cls, sets) -> "SegmentSet":
        """One set holding every row of ``sets`` in order (several overlays drawn together)."""
        sets = [s for s in sets if len(s)]
        if not sets:
            return cls.empty()
        return cls(*(np.concatenate([getattr(s, n) for s in sets]) for n in ("xy0", "xy1", "rgba", "width", "pixels")))


def _check_style(style: FeatureStyle) -> None:
    problems = style.validate()
    if problems:
        name, message = problems[0]
        raise TerrainParameterError(f"style.{name}", message)


def segments(features: Features, style: FeatureStyle) -> SegmentSet:
    """Every straight piece of ``features``' lines (and polygon rings when ``style.outline``), styled."""
    _check_style(style)
    polylines = [(l.xy, l.properties) for l in features.lines]
    if style.outline:
        polylines += [(ring, p.properties) for p in features.polygons for ring in p.xy]
    polylines = [(xy, props) for xy, props in polylines if len(xy) >= 2]
    if not polylines:
        return SegmentSet.empty()
    counts = np.array([len(xy) - 1 for xy, _ in polylines])
    xy0 = np.concatenate([xy[:-1] for xy, _ in polylines]).astype(np.float64)
    xy1 = np.concatenate([xy[1:] for xy, _ in polylines]).astype(np.float64)
    cache: dict = {}  # one sRGB → linear conversion per distinct colour, not per feature
    for _, props in polylines:
        key = style.colour_of(props)
        if key not in cache:
            cache[key] = style.rgba_of(props)
    colours = np.stack([cache[style.colour_of(props)] for _, props in polylines])
    rgba = np.repeat(colours, counts, axis=0).astype(np.float32)
    keep = np.any(xy0 != xy1, axis=1)  # repeated vertices draw nothing
    m = int(keep.sum())
    return SegmentSet(xy0[keep], xy1[keep], rgba[keep], np.full(m, style.width, np.float32),
                      np.full(m, style.units == "px", bool))


def _rings_path(polygons) -> "Path | None":
    """One matplotlib Path of every ring of ``polygons``: exteriors counter-clockwise, holes clockwise, so
    the non-zero rule fills their union and keeps each hole open (a hole overlapped by another polygon
    is filled by it)."""
    from matplotlib.path import Path

    rings = [(np.asarray(r, np.float64), k == 0) for p in polygons for k, r in enumerate(p.xy) if len(r) >= 3]
    if not rings:
        return None
    # every ring closed by repeating its first point (a zero-length edge where it was already closed)
    xy = np.concatenate([np.vstack([r, r[:1]]) for r, _ in rings])
    lengths = np.array([len(r) + 1 for r, _ in rings])
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    x, y = xy[:, 0], xy[:, 1]
    nxt = np.arange(1, len(xy) + 1)
    nxt[starts + lengths - 1] = starts  # the last point's successor is its ring's first
    area2 = np.add.reduceat(x * y[nxt] - x[nxt] * y, starts)
    exterior = np.array([e for _, e in rings])
    flip = np.repeat((area2 < 0) == exterior, lengths)  # exteriors must be CCW (positive area), holes CW
    first = np.repeat(starts, lengths)
    index = np.arange(len(xy))
    index = np.where(flip, first + np.repeat(lengths, lengths) - 1 - (index - first), index)
    codes = np.full(len(xy), Path.LINETO, Path.code_type)
    codes[starts] = Path.MOVETO
    codes[starts + lengths - 1] = Path.CLOSEPOLY
    return Path(xy[index], codes)


def polygon_mask(features: Features, style: FeatureStyle, shape: tuple[int, int], spacing: float,
                 origin: tuple[float, float] = (0.0, 0.0), supersample: int = 1) -> np.ndarray:
    """The polygons filled into an RGBA ground texture, (ny, nx, 4) float32, row 0 south.

    Texel (j, i) is the ``spacing``-wide square centred on grid point (origin[0] + i·spacing,
    origin[1] + j·spacing), as a Heightfield's grid. RGB is linear and premultiplied by alpha; alpha
    is each texel's covered area times the opacity. Polygons of one colour are filled as their union;
    the colours are composited over each other in the order they first appear.
    ``supersample`` renders that many times finer and averages (Agg's coverage is exact already; more
    only refines its 8-bit steps).
    """
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.transforms import Affine2D

    _check_style(style)
    ny, nx = (int(v) for v in shape)
    k = int(supersample)
    if ny < 1 or nx < 1 or k < 1 or not spacing > 0:
        raise TerrainParameterError("shape", f"expected a positive shape, spacing and supersample, got {shape}, "
                                             f"{spacing}, {supersample}")
    planes = np.zeros((4, ny, nx), np.float32)  # R, G, B, A, each contiguous
    if not style.fill or not features.polygons:
        return np.stack(planes, axis=-1)
    # world → Agg pixels: texel i spans x_i ± spacing/2; Agg's y runs up from the bottom row
    to_px = Affine2D().translate(-(origin[0] - spacing / 2), -(origin[1] - spacing / 2)).scale(k / spacing)
    groups: dict[tuple, list] = {}  # one Agg pass per colour: overlaps within a colour are one fill
    for p in features.polygons:
        groups.setdefault(style.colour_of(p.properties), []).append(p)
    for colour, polys in groups.items():
        rgba = style.rgba_of(polys[0].properties)
        path = _rings_path(polys)
        if path is None:
            continue
        renderer = RendererAgg(nx * k, ny * k, 72)
        gc = renderer.new_gc()
        gc.set_linewidth(0)
        gc.set_antialiased(True)
        gc.set_snap(False)
        renderer.draw_path(gc, path, to_px, (1.0, 1.0, 1.0, 1.0))
        cover = np.asarray(renderer.buffer_rgba())[::-1, :, 3].astype(np.float32) / 255.0
        if k > 1:
            cover = cover.reshape(ny, k, nx, k).mean(axis=(1, 3))
        at = np.flatnonzero(cover)  # composite only where this colour covers anything
        a = cover.ravel()[at] * np.float32(rgba[3])
        for c in range(4):
            plane = planes[c].reshape(-1)
            plane[at] = (np.float32(rgba[c]) if c < 3 else np.float32(1.0)) * a + plane[at] * (1 - a)
    return np.stack(planes, axis=-1)


@dataclass(frozen=True)
class PointLabel:
    """A point feature's label: where (local metres), the text, and its linear RGBA."""

    x: float
    y: float
    text: str
    rgba: tuple[float, float, float, float]


def point_labels(features: Features, style: FeatureStyle) -> tuple[PointLabel, ...]:
    """A label per point feature that has ``style.label``'s property (none when the style names none)."""
    _check_style(style)
    if style.label is None:
        return ()
    out = []
    for p in features.points:
        value: Any = p.properties.get(style.label)
        if value is None or value == "":
            continue
        x, y = (float(v) for v in np.asarray(p.xy, np.float64).reshape(-1, 2)[0])
        out.append(PointLabel(x, y, str(value), tuple(float(v) for v in style.rgba_of(p.properties))))
    return tuple(out)
