"""Strokes: polylines in image pixels, each with a mode, read from YAML or SVG.

Image coordinates are those of an SVG drawn over a rendered frame: x to the
right and y down from the image's top-left corner, one unit a pixel, so the
centre of pixel (row i, column j) is (j + 0.5, i + 0.5). (``Camera.project``
puts pixel centres at integers: x = column + 0.5, y = row + 0.5.)

A YAML stroke file::

    canvas: [640, 360]          # optional: the size the points were drawn at
    strokes:
      - mode: mountain           # mountain | river | valley | smooth
        points: [[100, 300], [200, 180], [320, 300]]
      - {mode: river, points: [[50, 340], [400, 330]], width: 60, depth: 8}

Example
-------
>>> s = Stroke("river", ((0, 0), (10, 5)))
>>> s.xy.shape
(2, 2)
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import yaml

from .errors import SketchError

__all__ = ["MODES", "Stroke", "StrokeSet", "load_strokes", "parse_strokes_yaml", "resample_polyline"]

MODES = ("mountain", "river", "valley", "smooth")


@dataclass(frozen=True)
class Stroke:
    """One stroke: its mode, its points in image pixels, and optional sizes in metres.

    ``width`` is a river's or valley's channel width (default 3 grid cells for a
    river), ``depth`` a river's depth below the terrain (default 1 grid cell),
    ``radius`` and ``strength`` the smoothing brush's reach and weight.
    Mountains and valleys take their size from the drawing itself.
    """

    mode: Literal["mountain", "river", "valley", "smooth"] = field(
        default="mountain", metadata={"doc": "mountain, river, valley (a concave stroke) or smooth (a brush)"})
    points: tuple[tuple[float, float], ...] = field(
        default=(), metadata={"doc": "the stroke's points [x, y] in image pixels, x right, y down from the top left"})
    width: float | None = field(default=None, metadata={"doc": "river channel width in metres"})
    depth: float | None = field(default=None, metadata={"doc": "river depth in metres"})
    radius: float | None = field(default=None, metadata={"doc": "smoothing brush radius in metres"})
    strength: float = field(default=0.5, metadata={"doc": "smoothing brush weight in (0, 1]"})

    def validate(self) -> list[tuple[str, str]]:
        out = []
        if self.mode not in MODES:
            out.append(("mode", f"expected one of {', '.join(MODES)}, got {self.mode!r}"))
        if len(self.points) < 2:
            out.append(("points", f"a stroke needs at least 2 points, got {len(self.points)}"))
        elif not np.isfinite(np.asarray(self.points, float)).all():
            out.append(("points", "points must be finite numbers"))
        for name in ("width", "depth", "radius"):
            v = getattr(self, name)
            if v is not None and not v > 0:
                out.append((name, f"must be positive (metres), got {v}"))
        if not 0 < self.strength <= 1:
            out.append(("strength", f"must be in (0, 1], got {self.strength}"))
        return out

    @property
    def xy(self) -> np.ndarray:
        """(n, 2) float64 image coordinates."""
        return np.asarray(self.points, dtype=np.float64).reshape(-1, 2)

    def scaled(self, sx: float, sy: float) -> "Stroke":
        return replace(self, points=tuple((float(x) * sx, float(y) * sy) for x, y in self.points))


@dataclass(frozen=True)
class StrokeSet:
    """Strokes in drawing order, with the canvas size they were drawn at (None: the camera's)."""

    strokes: tuple[Stroke, ...]
    canvas: tuple[float, float] | None = None
    path: str | None = None
    lines: tuple[int | None, ...] = ()

    def for_image(self, width: int, height: int) -> tuple[Stroke, ...]:
        """The strokes scaled from the canvas to a width × height image."""
        if self.canvas is None:
            return self.strokes
        sx, sy = width / self.canvas[0], height / self.canvas[1]
        return tuple(s.scaled(sx, sy) for s in self.strokes)

    def line_of(self, i: int) -> int | None:
        return self.lines[i] if i < len(self.lines) else None


def resample_polyline(xy: np.ndarray, step: float) -> np.ndarray:
    """Points along a polyline no more than ``step`` apart, keeping every vertex.

    Example
    -------
    >>> resample_polyline(np.array([[0.0, 0.0], [2.0, 0.0]]), 0.5)[:, 0].tolist()
    [0.0, 0.5, 1.0, 1.5, 2.0]
    """
    xy = np.asarray(xy, dtype=np.float64)
    out = [xy[:1]]
    for a, b in zip(xy[:-1], xy[1:]):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step - 1e-9)))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
    return np.concatenate(out)


def _stroke_from_mapping(item, path, line, index) -> Stroke:
    if not isinstance(item, dict):
        raise SketchError(f"expected a mapping with mode and points, got {type(item).__name__}", path, line, index)
    unknown = set(item) - {"mode", "points", "width", "depth", "radius", "strength"}
    if unknown:
        raise SketchError(f"unknown key {sorted(unknown)[0]!r} (expected mode, points, width, depth, radius, "
                          "strength)", path, line, index)
    pts = item.get("points")
    try:
        arr = np.asarray(pts, dtype=np.float64)
    except (TypeError, ValueError):
        arr = np.zeros((0, 3))
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise SketchError("points: expected a list of [x, y] pairs", path, line, index)
    try:
        stroke = Stroke(mode=str(item.get("mode", "mountain")), points=tuple(map(tuple, arr.tolist())),
                        **{k: float(item[k]) for k in ("width", "depth", "radius", "strength")
                           if item.get(k) is not None})
    except (TypeError, ValueError) as exc:
        raise SketchError(f"expected numbers: {exc}", path, line, index) from None
    problems = stroke.validate()
    if problems:
        raise SketchError(f"{problems[0][0]}: {problems[0][1]}", path, line, index)
    return stroke


def parse_strokes_yaml(text: str, path: str | None = None) -> StrokeSet:
    """Strokes from YAML text (a mapping with ``strokes`` and optional ``canvas``, or a bare list).

    Example
    -------
    >>> parse_strokes_yaml("- {mode: river, points: [[0, 0], [5, 5]]}").strokes[0].mode
    'river'
    """
    try:
        doc = yaml.safe_load(text)
        node = yaml.compose(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise SketchError(f"not valid YAML: {getattr(exc, 'problem', exc)}", path,
                          mark.line + 1 if mark else None) from None
    canvas = None
    items_node = node
    if isinstance(doc, dict):
        unknown = set(doc) - {"strokes", "canvas"}
        if unknown:
            raise SketchError(f"unknown key {sorted(unknown)[0]!r} (expected strokes, canvas)", path)
        if "canvas" in doc and doc["canvas"] is not None:
            c = doc["canvas"]
            if not (isinstance(c, list) and len(c) == 2 and all(isinstance(v, (int, float)) and v > 0 for v in c)):
                raise SketchError("canvas: expected [width, height] in pixels", path)
            canvas = (float(c[0]), float(c[1]))
        items = doc.get("strokes") or []
        items_node = next((v for k, v in node.value if k.value == "strokes"), None)
    elif isinstance(doc, list):
        items = doc
    elif doc is None:
        items = []
    else:
        raise SketchError("expected a mapping with 'strokes' or a list of strokes", path, 1)
    if not isinstance(items, list):
        raise SketchError("strokes: expected a list", path)
    lines = tuple(n.start_mark.line + 1 for n in items_node.value) if items_node is not None and items else ()
    strokes = tuple(_stroke_from_mapping(it, path, lines[i] if lines else None, i) for i, it in enumerate(items))
    return StrokeSet(strokes, canvas, path, lines)


def load_strokes(path: str | os.PathLike) -> StrokeSet:
    """Read strokes from a ``.yaml``/``.yml`` or ``.svg`` file (chosen by extension).

    Example
    -------
    >>> load_strokes("missing.svg")  # doctest: +IGNORE_EXCEPTION_DETAIL
    Traceback (most recent call last):
    terrain.sketch.errors.SketchError: missing.svg: no such file
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".yaml", ".yml", ".svg"):
        raise SketchError(f"unknown stroke file type {ext or '(none)'!r}: expected .yaml, .yml or .svg", path)
    try:
        with open(path, "r", encoding="utf-8") as fh:
            text = fh.read()
    except FileNotFoundError:
        raise SketchError("no such file", path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SketchError(f"cannot read: {exc}", path) from None
    if ext == ".svg":
        from .svg import parse_svg

        return parse_svg(text, path)
    return parse_strokes_yaml(text, path)
