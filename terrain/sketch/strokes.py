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

__all__ = ["MODES", "Stroke", "StrokeSet", "load_strokes", "parse_strokes_yaml", "resample_polyline",
           "count_resampled", "MAX_COORDINATE", "MAX_SIZE_M", "MAX_POINTS", "MAX_STROKES"]

MODES = ("mountain", "river", "valley", "smooth")

#: Bounds on what a stroke file may ask for, so that nonsense fails as an error before anything is allocated.
MAX_COORDINATE = 1e6   # pixels either side of the image's corner: far beyond any real drawing
MAX_SIZE_M = 1e6       # metres for width, depth and radius (a thousand kilometres)
MAX_POINTS = 2_000_000  # points of one stroke
MAX_STROKES = 10_000    # strokes of one file
MAX_FILE_BYTES = 256 << 20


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
        elif len(self.points) > MAX_POINTS:
            out.append(("points", f"at most {MAX_POINTS:,} points per stroke, got {len(self.points):,}"))
        else:
            xy = np.asarray(self.points, float)
            if not np.isfinite(xy).all():
                out.append(("points", "points must be finite numbers"))
            elif np.abs(xy).max() > MAX_COORDINATE:
                k = int(np.argmax(np.abs(xy).max(axis=1) > MAX_COORDINATE))  # the first beyond
                out.append(("points", f"point {k} ({xy[k, 0]:g}, {xy[k, 1]:g}) is outside the expected range "
                                      f"of ±{MAX_COORDINATE:g} pixels"))
        for name in ("width", "depth", "radius"):
            v = getattr(self, name)
            if v is not None and not 0 < v <= MAX_SIZE_M:
                out.append((name, f"expected 0 < {name} ≤ {MAX_SIZE_M:g} metres, got {v:g}"))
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
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if len(xy) < 2:
        return xy.copy()
    seg = np.diff(xy, axis=0)
    n = np.maximum(1, np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / step - 1e-9)).astype(np.int64)
    # every segment k contributes the points a_k + (m / n_k)(b_k − a_k) for m = 1 … n_k
    owner = np.repeat(np.arange(len(seg)), n)
    m = np.arange(len(owner)) - np.repeat(np.cumsum(n) - n, n) + 1
    t = (m / n[owner])[:, None]
    return np.concatenate([xy[:1], xy[owner] + t * seg[owner]])


def count_resampled(xy: np.ndarray, step: float) -> int:
    """How many points :func:`resample_polyline` would make (to refuse a huge stroke before making them)."""
    seg = np.diff(np.asarray(xy, dtype=np.float64).reshape(-1, 2), axis=0)
    return 1 + int(np.maximum(1, np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / step - 1e-9)).sum())


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _points(pts, path, line, index) -> tuple[tuple[float, float], ...]:
    """``[[x, y], …]`` checked element by element, so an aliased or nested structure is never expanded."""
    if not isinstance(pts, list):
        raise SketchError("points: expected a list of [x, y] pairs", path, line, index)
    if len(pts) > MAX_POINTS:
        raise SketchError(f"points: at most {MAX_POINTS:,} points per stroke, got {len(pts):,}", path, line, index)
    out = []
    for k, p in enumerate(pts):
        if not (isinstance(p, list) and len(p) == 2 and _is_number(p[0]) and _is_number(p[1])):
            raise SketchError(f"points[{k}]: expected an [x, y] pair of numbers, got {_short(p)}", path, line, index)
        try:
            out.append((float(p[0]), float(p[1])))
        except OverflowError:  # an integer beyond float range
            raise SketchError(f"points[{k}]: {_short(p)} is outside the expected range of ±{MAX_COORDINATE:g} "
                              "pixels", path, line, index) from None
    return tuple(out)


def _short(v, n: int = 40) -> str:
    """A bounded repr (a value from a hostile file may be huge or self-referencing)."""
    try:
        text = repr(v)
    except RecursionError:
        text = f"<{type(v).__name__}>"
    return text if len(text) <= n else text[:n] + "…"


def _stroke_from_mapping(item, path, line, index) -> Stroke:
    if not isinstance(item, dict):
        raise SketchError(f"expected a mapping with mode and points, got {type(item).__name__}", path, line, index)
    known = ("mode", "points", "width", "depth", "radius", "strength")
    unknown = [k for k in item if k not in known]
    if unknown:
        raise SketchError(f"unknown key {_short(unknown[0])} (expected {', '.join(known)})", path, line, index)
    mode = item.get("mode", "mountain")
    if not isinstance(mode, str):
        raise SketchError(f"mode: expected one of {', '.join(MODES)}, got {_short(mode)}", path, line, index)
    sizes = {}
    for k in known[2:]:
        v = item.get(k)
        if v is None:
            continue
        try:
            if not (_is_number(v) or isinstance(v, str)):  # YAML 1.1 reads 1e3 (no dot) as a string
                raise ValueError
            sizes[k] = float(v)
        except ValueError:
            raise SketchError(f"{k}: expected a number, got {_short(v)}", path, line, index) from None
        except OverflowError:
            raise SketchError(f"{k}: {_short(v)} is out of range", path, line, index) from None
    stroke = Stroke(mode=mode, points=_points(item.get("points"), path, line, index), **sizes)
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
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml: a 200,000-point stroke in a second
    try:
        node = yaml.compose(text, Loader=loader)
        doc = _construct(node, loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise SketchError(f"not valid YAML: {getattr(exc, 'problem', None) or exc}", path,
                          mark.line + 1 if mark else None) from None
    except RecursionError:
        raise SketchError("not valid YAML: nested too deeply", path) from None
    canvas = None
    items_node = node
    if isinstance(doc, dict):
        unknown = [k for k in doc if k not in ("strokes", "canvas")]
        if unknown:
            raise SketchError(f"unknown key {_short(unknown[0])} (expected strokes, canvas)", path)
        if "canvas" in doc and doc["canvas"] is not None:
            c = doc["canvas"]
            if not (isinstance(c, list) and len(c) == 2
                    and all(_is_number(v) and 0 < v <= MAX_COORDINATE for v in c)):
                raise SketchError(f"canvas: expected [width, height] in pixels, each in (0, {MAX_COORDINATE:g}], "
                                  f"got {_short(c)}", path)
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
    if len(items) > MAX_STROKES:
        raise SketchError(f"strokes: at most {MAX_STROKES:,} strokes per file, got {len(items):,}", path)
    lines = tuple(n.start_mark.line + 1 for n in items_node.value) if items_node is not None and items else ()
    strokes = tuple(_stroke_from_mapping(it, path, lines[i] if lines else None, i) for i, it in enumerate(items))
    return StrokeSet(strokes, canvas, path, lines)


def _construct(node, loader_cls):
    """The Python value of a composed YAML node (composing once gives both the value and the line numbers).

    Aliases stay shared references (an alias "bomb" is never expanded here); a
    self-referencing alias is refused.
    """
    if node is None:
        return None
    if _recursive(node):
        raise yaml.YAMLError("an alias refers to a node that contains it (a recursive structure)")
    loader = loader_cls("")
    try:
        return loader.construct_document(node)
    finally:
        loader.dispose()


def _recursive(node) -> bool:
    """Whether a composed YAML graph has a cycle (iteratively: the graph may be deep)."""
    state: dict[int, int] = {}  # 1 on the current path, 2 done
    stack = [(node, False)]
    while stack:
        n, leaving = stack.pop()
        if leaving:
            state[id(n)] = 2
            continue
        if state.get(id(n)) == 2:
            continue
        state[id(n)] = 1
        stack.append((n, True))
        children = []
        if isinstance(n, yaml.SequenceNode):
            children = n.value
        elif isinstance(n, yaml.MappingNode):
            children = [c for kv in n.value for c in kv]
        for c in children:
            if state.get(id(c)) == 1:
                return True
            if state.get(id(c)) is None:
                stack.append((c, False))
    return False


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
        if os.path.getsize(path) > MAX_FILE_BYTES:
            raise SketchError(f"{os.path.getsize(path):,} bytes is larger than the limit of {MAX_FILE_BYTES:,} for a "
                              "stroke file", path)
        with open(path, "r", encoding="utf-8") as fh:
            text = fh.read()
    except FileNotFoundError:
        raise SketchError("no such file", path) from None
    except UnicodeDecodeError as exc:
        raise SketchError(f"not UTF-8 text (byte {exc.start}: {exc.reason})", path) from None
    except OSError as exc:
        raise SketchError(f"cannot read: {exc.strerror or exc}", path) from None
    if ext == ".svg":
        from .svg import parse_svg

        return parse_svg(text, path)
    return parse_strokes_yaml(text, path)
