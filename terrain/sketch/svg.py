"""Strokes from an SVG drawn over a rendered frame (any editor: Inkscape, Illustrator, a browser).

``<polyline>``, ``<polygon>``, ``<line>`` and ``<path>`` elements become
strokes (each subpath of a path its own stroke; curves are flattened).
``transform`` attributes on elements and their groups are honoured, and the
canvas is the ``viewBox`` (else ``width`` × ``height``), so strokes scale to
the camera's image size.

A stroke's mode comes from, in order: a ``data-mode`` attribute; a class, id
or Inkscape label (on the element or a group around it) containing
``mountain``, ``river``, ``valley`` or ``smooth``; a blue stroke colour
(river); else mountain. ``data-width``, ``data-depth``, ``data-radius`` and
``data-strength`` set the stroke's sizes.

No library parses SVG path data into polylines without pulling in a drawing
stack, so the path grammar is written here (SVG 1.1 §8.3 and F.6).

Example
-------
>>> svg = '<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 50">' \\
...       '<path class="river" d="M 0 40 L 50 45 h 50"/></svg>'
>>> s = parse_svg(svg)
>>> s.canvas, s.strokes[0].mode, s.strokes[0].points[-1]
((100.0, 50.0), 'river', (100.0, 45.0))
"""
from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import numpy as np

from .errors import SketchError
from .strokes import MAX_COORDINATE, MAX_STROKES, MODES, Stroke, StrokeSet

__all__ = ["parse_svg", "parse_path_data"]

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_TOKEN = re.compile(rf"([MmLlHhVvCcSsQqTtAaZz])|({_NUM})|([\s,]+)|(.)")
_INKSCAPE_LABEL = "{http://www.inkscape.org/namespaces/inkscape}label"
_CURVE_STEPS = 16


def _tokens(d: str):
    for m in _TOKEN.finditer(d):
        cmd, num, _ws, bad = m.groups()
        if bad is not None:
            raise ValueError(f"unexpected character {bad!r} in path data at position {m.start()}")
        if cmd is not None:
            yield cmd
        elif num is not None:
            yield float(num)


def _arc(p0, rx, ry, phi, large, sweep, p1):
    """Endpoint-parameterised elliptical arc → points (SVG 1.1 implementation notes F.6.5)."""
    if rx == 0 or ry == 0 or np.allclose(p0, p1):
        return [p1]
    rx, ry = abs(rx), abs(ry)
    c, s = math.cos(math.radians(phi)), math.sin(math.radians(phi))
    dx, dy = (p0[0] - p1[0]) / 2, (p0[1] - p1[1]) / 2
    x1, y1 = c * dx + s * dy, -s * dx + c * dy
    lam = (x1 / rx) ** 2 + (y1 / ry) ** 2
    if lam > 1:
        rx, ry = rx * math.sqrt(lam), ry * math.sqrt(lam)
    num = rx * rx * ry * ry - rx * rx * y1 * y1 - ry * ry * x1 * x1
    coef = math.sqrt(max(0.0, num / (rx * rx * y1 * y1 + ry * ry * x1 * x1)))
    if large == sweep:
        coef = -coef
    cx1, cy1 = coef * rx * y1 / ry, -coef * ry * x1 / rx
    cx = c * cx1 - s * cy1 + (p0[0] + p1[0]) / 2
    cy = s * cx1 + c * cy1 + (p0[1] + p1[1]) / 2
    a0 = math.atan2((y1 - cy1) / ry, (x1 - cx1) / rx)
    a1 = math.atan2((-y1 - cy1) / ry, (-x1 - cx1) / rx)
    da = a1 - a0
    if sweep and da < 0:
        da += 2 * math.pi
    elif not sweep and da > 0:
        da -= 2 * math.pi
    n = max(2, int(abs(da) / (math.pi / 16)) + 1)
    t = a0 + da * np.arange(1, n + 1) / n
    xs = cx + rx * np.cos(t) * c - ry * np.sin(t) * s
    ys = cy + rx * np.cos(t) * s + ry * np.sin(t) * c
    pts = [np.array([x, y]) for x, y in zip(xs, ys)]
    pts[-1] = np.asarray(p1, float)
    return pts


def parse_path_data(d: str) -> list[np.ndarray]:
    """SVG path data → one (n, 2) polyline per subpath, curves flattened.

    Example
    -------
    >>> [p.tolist() for p in parse_path_data("M0,0 l10,0 v5 M 20 20 H 30")]
    [[[0.0, 0.0], [10.0, 0.0], [10.0, 5.0]], [[20.0, 20.0], [30.0, 20.0]]]
    """
    toks = list(_tokens(d))
    subpaths: list[list[np.ndarray]] = []
    cur = np.zeros(2)
    start = np.zeros(2)
    last_ctrl = None
    cmd = None
    i = 0

    def nums(k):
        nonlocal i
        vals = toks[i:i + k]
        if len(vals) < k or any(isinstance(v, str) for v in vals):
            raise ValueError(f"command {cmd!r} needs {k} numbers")
        i += k
        return vals

    def add(p):
        subpaths[-1].append(np.asarray(p, float))

    t = np.arange(1, _CURVE_STEPS + 1)[:, None] / _CURVE_STEPS
    while i < len(toks):
        if isinstance(toks[i], str):
            cmd = toks[i]
            i += 1
        elif cmd is None:
            raise ValueError("path data must start with a moveto (M or m)")
        rel = cmd.islower()
        base = cur if rel else np.zeros(2)
        c = cmd.upper()
        if c == "Z":
            if subpaths and not np.allclose(cur, start):
                add(start)
            cur = start.copy()
            last_ctrl = None
            continue
        if c == "M":
            cur = base + nums(2)
            start = cur.copy()
            subpaths.append([cur.copy()])
            cmd = "l" if rel else "L"  # further pairs are implicit linetos
            last_ctrl = None
            continue
        if not subpaths:
            subpaths.append([cur.copy()])
        if c == "L":
            cur = base + nums(2)
            add(cur)
            last_ctrl = None
        elif c == "H":
            (x,) = nums(1)
            cur = np.array([cur[0] + x if rel else x, cur[1]])
            add(cur)
            last_ctrl = None
        elif c == "V":
            (y,) = nums(1)
            cur = np.array([cur[0], cur[1] + y if rel else y])
            add(cur)
            last_ctrl = None
        elif c in "CS":
            if c == "C":
                v = nums(6)
                c1, c2, p = base + v[0:2], base + v[2:4], base + v[4:6]
            else:
                v = nums(4)
                c1 = 2 * cur - last_ctrl[0] if last_ctrl is not None and last_ctrl[1] == "C" else cur.copy()
                c2, p = base + v[0:2], base + v[2:4]
            pts = ((1 - t) ** 3 * cur + 3 * (1 - t) ** 2 * t * c1 + 3 * (1 - t) * t * t * c2 + t ** 3 * p)
            for q in pts:
                add(q)
            cur, last_ctrl = p, (c2, "C")
        elif c in "QT":
            if c == "Q":
                v = nums(4)
                c1, p = base + v[0:2], base + v[2:4]
            else:
                v = nums(2)
                c1 = 2 * cur - last_ctrl[0] if last_ctrl is not None and last_ctrl[1] == "Q" else cur.copy()
                p = base + v[0:2]
            pts = (1 - t) ** 2 * cur + 2 * (1 - t) * t * c1 + t * t * p
            for q in pts:
                add(q)
            cur, last_ctrl = p, (c1, "Q")
        elif c == "A":
            rx, ry, phi, large, sweep, x, y = nums(7)
            p = base + [x, y]
            for q in _arc(cur, rx, ry, phi, bool(large), bool(sweep), p):
                add(q)
            cur = p
            last_ctrl = None
    return [np.array(sp) for sp in subpaths if len(sp) >= 2]


_TRANSFORM = re.compile(r"(matrix|translate|scale|rotate|skewX|skewY)\s*\(([^)]*)\)")
_ARGS = {"matrix": (6,), "translate": (1, 2), "scale": (1, 2), "rotate": (1, 3), "skewX": (1,), "skewY": (1,)}
_MAX_SKEW = 1e6  # tan of the skew angle: 89.99994°; at 90° the plane collapses onto a line


def _transform(text: str | None) -> np.ndarray:
    """The 3 × 3 matrix of an SVG ``transform`` attribute; ValueError naming the bad part."""
    m = np.eye(3)
    if not text:
        return m
    rest = _TRANSFORM.sub("", text).replace(",", " ").strip()
    if rest:
        raise ValueError(f"transform: unexpected {rest[:40]!r} (expected matrix, translate, scale, rotate, "
                         "skewX or skewY with arguments in parentheses)")
    for name, args in _TRANSFORM.findall(text):
        v = [float(a) for a in re.findall(_NUM, args)]
        if len(v) not in _ARGS[name]:
            raise ValueError(f"transform: {name}({args.strip()}) takes "
                             f"{' or '.join(map(str, _ARGS[name]))} numbers, got {len(v)}")
        if not all(math.isfinite(x) and abs(x) <= 1e12 for x in v):
            raise ValueError(f"transform: {name}({args.strip()}) has a number outside ±1e12")
        if name == "matrix":
            t = np.array([[v[0], v[2], v[4]], [v[1], v[3], v[5]], [0, 0, 1]])
        elif name == "translate":
            t = np.array([[1, 0, v[0]], [0, 1, v[1] if len(v) > 1 else 0.0], [0, 0, 1]])
        elif name == "scale":
            t = np.diag([v[0], v[1] if len(v) > 1 else v[0], 1.0])
        elif name == "rotate":
            a = math.radians(v[0])
            r = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
            if len(v) == 3:
                r = _transform(f"translate({v[1]},{v[2]})") @ r @ _transform(f"translate({-v[1]},{-v[2]})")
            t = r
        else:
            k = math.tan(math.radians(v[0]))
            if not abs(k) <= _MAX_SKEW:
                raise ValueError(f"transform: {name}({args.strip()}): the angle must lie strictly between -90 and "
                                 "90 degrees (modulo 180); at ±90 the skew is infinite")
            t = np.eye(3)
            t[(0, 1) if name == "skewX" else (1, 0)] = k
        m = m @ t
    return m


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _chain(node):
    """The element of a chain node, then its groups outwards (a chain node is ``(element, parent node)``)."""
    while node is not None:
        yield node[0]
        node = node[1]


def _mode_of(chain) -> str | None:
    for el in _chain(chain):  # the element itself first, then its groups outwards
        explicit = el.get("data-mode")
        if explicit:
            return explicit.strip().lower()
        words = " ".join(filter(None, (el.get("class"), el.get("id"), el.get(_INKSCAPE_LABEL)))).lower()
        for mode in MODES:
            if mode in words:
                return mode
    return None


def _is_blue(chain) -> bool:
    for el in _chain(chain):
        style = el.get("style") or ""
        colour = el.get("stroke") or dict(
            kv.split(":", 1) for kv in (s.strip() for s in style.split(";")) if ":" in kv).get("stroke")
        if colour:
            colour = colour.strip().lower()
            if colour in ("blue", "navy", "royalblue", "dodgerblue", "deepskyblue", "steelblue", "cyan", "aqua"):
                return True
            m = re.fullmatch(r"#([0-9a-f]{3}|[0-9a-f]{6})", colour)
            if m:
                h = m.group(1)
                r, g, b = (int(h[k] * 2, 16) for k in range(3)) if len(h) == 3 else (
                    int(h[k:k + 2], 16) for k in (0, 2, 4))
                return b > 1.5 * max(r, 1) and b >= g
            return False
    return False


def _length(v: str | None) -> float | None:
    if not v:
        return None
    m = re.match(rf"\s*({_NUM})\s*(px)?\s*$", v)
    return float(m.group(1)) if m else None


def _qname(name: str) -> str:
    """expat's ``namespace}local`` as ElementTree's ``{namespace}local``."""
    return "{" + name if "}" in name else name


def _parse_xml(text: str, path: str | None):
    """The element tree and each element's line (ElementTree keeps no line numbers)."""
    from xml.parsers import expat

    builder = ET.TreeBuilder()
    lines: dict = {}
    parser = expat.ParserCreate(namespace_separator="}")

    def start(tag, attrs):
        el = builder.start(_qname(tag), {_qname(k): v for k, v in attrs.items()})
        lines[el] = parser.CurrentLineNumber

    parser.StartElementHandler = start
    parser.EndElementHandler = lambda tag: builder.end(_qname(tag))
    try:
        parser.Parse(text, True)
        root = builder.close()
    except expat.ExpatError as exc:
        raise SketchError(f"not valid SVG/XML: {expat.ErrorString(exc.code)} (column {exc.offset + 1})",
                          path, exc.lineno) from None
    except (AssertionError, RecursionError):  # TreeBuilder on a document without a root element
        raise SketchError("not valid SVG/XML: no root element", path) from None
    return root, lines


_SKIPPED = ("defs", "clipPath", "mask", "symbol", "metadata", "title", "desc")


def parse_svg(text: str, path: str | None = None) -> StrokeSet:
    """Strokes from SVG text. See the module docstring for what is read."""
    root, lines = _parse_xml(text, path)
    if _local(root.tag) != "svg":
        raise SketchError(f"expected an <svg> root element, got <{_local(root.tag)}>", path, lines.get(root))
    canvas = None
    vb = root.get("viewBox")
    origin = np.zeros(2)
    if vb:
        v = [float(a) for a in re.findall(_NUM, vb)]
        if (len(v) != 4 or not all(math.isfinite(x) and abs(x) <= MAX_COORDINATE for x in v)
                or v[2] <= 0 or v[3] <= 0):
            raise SketchError(f"<svg viewBox={vb!r}>: expected four numbers 'x y width height', width and height "
                              f"positive, each within ±{MAX_COORDINATE:g}", path, lines.get(root))
        origin, canvas = np.array(v[:2]), (v[2], v[3])
    elif _length(root.get("width")) and _length(root.get("height")):
        canvas = (_length(root.get("width")), _length(root.get("height")))
        if not all(0 < c <= MAX_COORDINATE for c in canvas):
            raise SketchError(f"<svg width={root.get('width')!r} height={root.get('height')!r}>: expected sizes in "
                              f"(0, {MAX_COORDINATE:g}] pixels", path, lines.get(root))
    strokes: list[Stroke] = []
    stroke_lines: list[int | None] = []
    stack = [(root, None, np.eye(3))]  # iterative: a deeply nested drawing must not exhaust Python's stack
    while stack:
        el, parent, m = stack.pop()
        tag = _local(el.tag)
        line = lines.get(el)
        what = f"<{tag}" + (f" id={el.get('id')!r}" if el.get("id") else "") + ">"
        try:
            m = m @ _transform(el.get("transform"))
        except ValueError as exc:
            raise SketchError(f"{what}: {exc}", path, line) from None
        if not (np.isfinite(m).all() and np.abs(m).max() <= 1e12):
            raise SketchError(f"{what}: transform: the transforms of this element and its groups together scale "
                              "beyond ±1e12", path, line)
        chain = (el, parent)
        for pts in _polylines(el, tag, what, path, line):
            if len(pts) < 2:
                continue
            coords = {"polyline": "points", "polygon": "points", "path": "d"}.get(tag, "x1/y1/x2/y2")
            if not np.isfinite(pts).all():
                raise SketchError(f"{what}: {coords}: coordinates must be finite numbers", path, line,
                                  stroke=len(strokes))
            with np.errstate(all="ignore"):  # beyond range: reported by the stroke's own check below
                xy = (np.c_[pts, np.ones(len(pts))] @ m.T)[:, :2] - origin
            mode = _mode_of(chain) or ("river" if _is_blue(chain) else "mountain")
            extra = {}
            for key in ("width", "depth", "radius", "strength"):
                raw = el.get(f"data-{key}")
                if raw is not None:
                    try:
                        extra[key] = float(raw)
                    except ValueError:
                        raise SketchError(f"{what}: data-{key}={raw!r} is not a number",
                                          path, line, stroke=len(strokes)) from None
            stroke = Stroke(mode, tuple(map(tuple, xy.tolist())), **extra)
            problems = stroke.validate()
            if problems:
                field_, message = problems[0]
                attr = f"data-{field_}" if field_ in extra else ("data-mode" if field_ == "mode" else
                                                                  f"{coords} (after transforms)")
                raise SketchError(f"{what}: {attr}: {message}", path, line, stroke=len(strokes))
            if len(strokes) >= MAX_STROKES:
                raise SketchError(f"more than {MAX_STROKES:,} strokes in one file", path, line)
            strokes.append(stroke)
            stroke_lines.append(line)
        children = [c for c in el if isinstance(c.tag, str) and _local(c.tag) not in _SKIPPED]
        stack.extend((c, chain, m) for c in reversed(children))  # document order
    return StrokeSet(tuple(strokes), canvas, path, tuple(stroke_lines))


def _numbers(text: str) -> np.ndarray:
    """The numbers of a ``points`` list (the common "x,y x,y" spelling parsed by numpy at once)."""
    try:
        return np.array(text.replace(",", " ").split(), dtype=np.float64)
    except ValueError:  # "10-5" or other compact spellings the SVG grammar allows
        return np.array([float(a) for a in re.findall(_NUM, text)], dtype=np.float64)


def _polylines(el, tag: str, what: str, path, line) -> list[np.ndarray]:
    """The polylines an element draws (none for elements that draw no stroke)."""
    try:
        if tag in ("polyline", "polygon"):
            v = _numbers(el.get("points", ""))
            if len(v) % 2:
                raise ValueError("points has an odd number of coordinates")
            pts = np.array(v).reshape(-1, 2)
            if tag == "polygon" and len(pts):
                pts = np.vstack([pts, pts[:1]])
            return [pts]
        if tag == "line":
            return [np.array([[float(el.get(k, 0)) for k in ("x1", "y1")],
                              [float(el.get(k, 0)) for k in ("x2", "y2")]])]
        if tag == "path":
            with np.errstate(all="ignore"):  # huge arcs: checked for finite numbers below
                return parse_path_data(el.get("d", ""))
    except (ValueError, OverflowError, ZeroDivisionError) as exc:
        attr = {"polyline": "points", "polygon": "points", "path": "d"}.get(tag, "x1/y1/x2/y2")
        raise SketchError(f"{what}: {attr}: {exc}", path, line) from None
    return []
