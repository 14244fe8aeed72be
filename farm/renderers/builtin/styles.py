"""Render styles of the built-in renderer (``render: {style: {...}}``): spec dataclasses and colour ramps.

Light on purpose (no numba, no OpenImageIO; matplotlib only when a ramp is
built), so ``farm validate`` checks a style cheaply.

- ``hypsometric``: colour by elevation from a named ramp (any matplotlib colour
  map, e.g. ``terrain``, ``gist_earth``, or ``bourke``: Bourke's blue → cyan →
  green → yellow → red ramp); :func:`legend_image` draws its legend.
- ``contours``: lines every ``interval`` metres, every ``index``-th heavier, or
  ``bands`` (the ground colour quantised per interval).
- ``terrace``: vertical contouring, the terrain stepped every N metres.
- ``mesh``: the terrain's mesh at a level of detail (``terrain.mesh.lod_meshes``)
  drawn as a wireframe over the shaded surface, or as flat-shaded triangles.

Example
-------
>>> s = Style(hypsometric=Hypsometric(ramp="gist_earth"), contours=Contours(interval=50.0))
>>> s.validate(), s.active
([], True)
>>> ramp_colours("bourke", 5).round(2).tolist()[0], Style().active
([0.0, 0.0, 1.0], False)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

__all__ = ["Style", "Hypsometric", "Contours", "MeshStyle", "ramp_colours", "ramp_names", "legend_image"]

#: Bourke's colour ramp ("Colour ramping for data visualisation"): low blue through cyan, green, yellow to red
BOURKE = ((0.0, 0.0, 1.0), (0.0, 1.0, 1.0), (0.0, 1.0, 0.0), (1.0, 1.0, 0.0), (1.0, 0.0, 0.0))


def _colour_problem(value) -> str | None:
    try:
        ok = len(value) == 3 and all(isinstance(v, (int, float)) and 0.0 <= v <= 1.0 for v in value)
    except TypeError:
        ok = False
    return None if ok else f"expected [r, g, b] with each 0..1 (sRGB), got {value!r}"


def ramp_names() -> list[str]:
    """Every ramp name a hypsometric tint accepts."""
    import matplotlib

    return sorted(["bourke", *matplotlib.colormaps])


def ramp_colours(name: str, n: int = 256) -> np.ndarray:
    """(n, 3) sRGB colours (0..1) of ramp ``name`` from its low end to its high end."""
    if name == "bourke":
        stops = np.asarray(BOURKE)
        u = np.linspace(0.0, len(stops) - 1.0, n)
        return np.stack([np.interp(u, np.arange(len(stops)), stops[:, c]) for c in range(3)], axis=1)
    import matplotlib

    return np.asarray(matplotlib.colormaps[name](np.linspace(0.0, 1.0, n)))[:, :3]


@dataclass(frozen=True)
class Hypsometric:
    """Colour by elevation."""

    ramp: str = field(default="terrain", metadata={"doc": "colour ramp: 'bourke' or any matplotlib colour map name (terrain, gist_earth, viridis, …)"})
    low: float | None = field(default=None, metadata={"doc": "elevation in metres of the ramp's first colour; null: the terrain's lowest point"})
    high: float | None = field(default=None, metadata={"doc": "elevation in metres of the ramp's last colour; null: the terrain's highest point"})
    brightness: float = field(default=0.5, metadata={"doc": "albedo of the ramp's white (the ramp's colours are scaled by this before lighting)"})
    legend: bool = field(default=False, metadata={"doc": "write the ramp's legend as legend.png beside the frames"})

    def validate(self) -> list[tuple[str, str]]:
        out = []
        if self.ramp != "bourke":
            try:
                import matplotlib

                known = self.ramp in matplotlib.colormaps
            except ImportError:  # pragma: no cover - matplotlib is a dependency
                known = False
            if not known:
                from projections.registry import UnknownName

                out.append(("ramp", str(UnknownName("colour ramp", self.ramp, tuple(ramp_names())))))
        if self.low is not None and self.high is not None and not self.high > self.low:
            out.append(("high", f"expected more than low ({self.low}), got {self.high}"))
        if not 0.0 < self.brightness <= 1.0:
            out.append(("brightness", f"expected an albedo above 0 and at most 1, got {self.brightness}"))
        return out


@dataclass(frozen=True)
class Contours:
    """Contour lines (or bands) painted on the terrain."""

    interval: float = field(default=100.0, metadata={"doc": "metres between contours"})
    index: int = field(default=5, metadata={"doc": "every index-th contour (heights that are multiples of index × interval) is an index contour, drawn heavier; 0 for none"})
    width: float = field(default=1.0, metadata={"doc": "line width in screen pixels"})
    index_width: float = field(default=2.5, metadata={"doc": "index contours are this many times as wide"})
    colour: tuple[float, float, float] = field(default=(0.28, 0.16, 0.06), metadata={"doc": "line colour [r, g, b], 0..1 sRGB"})
    opacity: float = field(default=0.9, metadata={"doc": "line opacity 0..1 (0 with bands: bands only)"})
    bands: bool = field(default=False, metadata={"doc": "also quantise the ground colour per interval: the tint of the band's middle height, or alternate light and dark bands without a tint"})

    def validate(self) -> list[tuple[str, str]]:
        out = []
        if not (math.isfinite(self.interval) and self.interval > 0):
            out.append(("interval", f"expected a positive number of metres, got {self.interval}"))
        if self.index < 0:
            out.append(("index", f"expected 0 (none) or a positive count, got {self.index}"))
        if not 0.0 < self.width <= 50.0:
            out.append(("width", f"expected 0 to 50 pixels, got {self.width}"))
        if not 1.0 <= self.index_width <= 10.0:
            out.append(("index_width", f"expected 1 to 10, got {self.index_width}"))
        problem = _colour_problem(self.colour)
        if problem:
            out.append(("colour", problem))
        if not 0.0 <= self.opacity <= 1.0:
            out.append(("opacity", f"expected 0..1, got {self.opacity}"))
        return out


@dataclass(frozen=True)
class MeshStyle:
    """The terrain mesh at a level of detail, as a wireframe or flat-shaded triangles."""

    draw: Literal["wireframe", "flat"] = field(default="wireframe", metadata={"doc": "'wireframe': the mesh's edges over the shaded surface; 'flat': the mesh's triangles, each one flat shade"})
    level: int = field(default=2, metadata={"doc": "level of detail: 0 the full grid, each level halves the resolution (terrain.mesh.lod_meshes)"})
    width: float = field(default=1.0, metadata={"doc": "wireframe line width in screen pixels"})
    colour: tuple[float, float, float] = field(default=(0.05, 0.05, 0.05), metadata={"doc": "wireframe colour [r, g, b], 0..1 sRGB"})
    opacity: float = field(default=0.8, metadata={"doc": "wireframe opacity 0..1"})

    def validate(self) -> list[tuple[str, str]]:
        out = []
        if not 0 <= self.level <= 12:
            out.append(("level", f"expected 0 to 12, got {self.level}"))
        if not 0.0 < self.width <= 20.0:
            out.append(("width", f"expected 0 to 20 pixels, got {self.width}"))
        problem = _colour_problem(self.colour)
        if problem:
            out.append(("colour", problem))
        if not 0.0 <= self.opacity <= 1.0:
            out.append(("opacity", f"expected 0..1, got {self.opacity}"))
        return out


@dataclass(frozen=True)
class Style:
    """How the terrain is drawn; every part is off by default (the natural materials)."""

    hypsometric: Hypsometric | None = field(default=None, metadata={"doc": "colour by elevation ({} for the defaults)"})
    contours: Contours | None = field(default=None, metadata={"doc": "contour lines or bands"})
    terrace: float | None = field(default=None, metadata={"doc": "vertical contouring: step the terrain every this many metres (flat terraces at multiples of it)"})
    mesh: MeshStyle | None = field(default=None, metadata={"doc": "the terrain mesh at a level of detail, as wireframe or flat triangles"})

    def __repr__(self) -> str:  # the spec reference shows the default as Style() rather than every None
        parts = ", ".join(f"{k}={v!r}" for k, v in self.__dict__.items() if v is not None)
        return f"Style({parts})"

    @property
    def active(self) -> bool:
        return any(v is not None for v in (self.hypsometric, self.contours, self.terrace, self.mesh))

    def validate(self) -> list[tuple[str, str]]:
        out = []
        for name in ("hypsometric", "contours", "mesh"):
            part = getattr(self, name)
            if part is not None:
                out += [(f"{name}.{k}", m) for k, m in part.validate()]
        if self.terrace is not None and not (math.isfinite(self.terrace) and self.terrace > 0):
            out.append(("terrace", f"expected a positive step in metres, got {self.terrace}"))
        return out


def legend_image(hyps: Hypsometric, low: float, high: float, *, contours: Contours | None = None,
                 size: tuple[int, int] = (160, 420)) -> np.ndarray:
    """The tint's legend: (h, w, 4) float sRGB RGBA in 0..1, the ramp as a vertical bar with its heights.

    ``low``/``high`` are the heights of the ramp's ends (the terrain's range where the
    style leaves them null); tick labels every contour interval when ``contours`` fits.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import ListedColormap, Normalize
    from matplotlib.figure import Figure

    w, h = size
    fig = Figure(figsize=(w / 100.0, h / 100.0), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.08, 0.05, 0.22, 0.9))
    cmap = ListedColormap(ramp_colours(hyps.ramp, 256))
    bar = matplotlib.colorbar.ColorbarBase(ax, cmap=cmap, norm=Normalize(low, high), orientation="vertical")
    if contours is not None and (high - low) / contours.interval <= 20:
        first = math.ceil(low / contours.interval) * contours.interval
        bar.set_ticks(np.arange(first, high + 1e-9, contours.interval))
    bar.set_label("elevation (m)")
    canvas.draw()
    return np.asarray(canvas.buffer_rgba(), np.float64) / 255.0
