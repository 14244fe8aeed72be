"""Job-spec sources for morph sequences and sketches, and the erosion steps, with their registration.

``terrain: {morph: {from: a.ter, to: b.ter, lines: [...]}}`` is a per-frame
source: the planner builds one terrain per frame with ``mu`` running from 0 to
1 over the frame range. ``terrain: {sketch: {camera: {...}, strokes: s.svg}}``
draws strokes over a base terrain. ``erode: {thermal: {...}}`` or
``{hydraulic: {...}}`` follows any source.

``from``, ``to`` and a sketch's ``base`` are each a heightfield file (any
format :func:`terrain.read_heightfield` reads) or an integer: the seed of an
fBm terrain of ``size`` × ``rows`` points, ``cell`` metres apart, ``height``
metres of relief.

Example
-------
>>> src = MorphSource(from_=1, to=2, size=33, lines=(((( 4, 4), (20, 4)), ((8, 6), (24, 6))),))
>>> src.build(0.5).shape
(33, 33)
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numpy as np

from .heightfield import Heightfield
from .sketch.strokes import Stroke

__all__ = ["MorphSource", "SketchSource", "SketchCamera", "SketchNoise", "register"]

Point = tuple[float, float]
Line = tuple[Point, Point]
LinePair = tuple[Line, Line]

_MAX_SIDE = 65536      # grid points each way, as the generated sources
_MAX_WORLD_M = 1e9     # metres: camera positions and cell sizes
_MAX_IMAGE = 65536     # pixels each way of the image strokes refer to
_TERRAIN_DOC = ("a heightfield file (any supported format), or an integer: the seed of an fBm terrain "
                "of size × rows points")


def _generated(seed: int, size: int, rows: int | None, cell: float, height: float) -> Heightfield:
    from .sources import FbmSource

    return FbmSource(seed=int(seed), size=size, rows=rows, cell=cell, height=height).build()


_CACHE: dict[tuple, Heightfield] = {}
_STROKE_CACHE: dict[tuple, object] = {}


def _load_strokes(path: str):
    """Read a stroke file once per process while it is unchanged (validate and build both need it)."""
    from .sketch.strokes import load_strokes

    try:
        st = os.stat(path)
    except OSError:
        return load_strokes(path)  # its own clear error
    key = (os.path.abspath(path), st.st_mtime_ns, st.st_size)
    if key not in _STROKE_CACHE:
        if len(_STROKE_CACHE) > 4:
            _STROKE_CACHE.clear()
        _STROKE_CACHE[key] = load_strokes(path)
    return _STROKE_CACHE[key]


def _read(path: str) -> Heightfield:
    """Read a heightfield once per process (a morph reads the same two files for every frame)."""
    from .formats import read_heightfield

    st = os.stat(path)
    key = (os.path.abspath(path), st.st_mtime_ns, st.st_size)
    if key not in _CACHE:
        if len(_CACHE) > 8:
            _CACHE.clear()
        _CACHE[key] = read_heightfield(path)
    return _CACHE[key]


def _terrain(value: str | int, size: int, rows: int | None, cell: float, height: float) -> Heightfield:
    if isinstance(value, int) and not isinstance(value, bool):
        return _generated(value, size, rows, cell, height)
    return _read(str(value))


def _generated_grid_problems(src) -> list[tuple[str, str]]:
    """The grid of a flat or generated terrain (``size``, ``rows``, ``cell``, ``height``), bounded before allocating."""
    out = []
    if src.size < 2 or (src.rows is not None and src.rows < 2):
        out.append(("size", "a grid needs at least 2 × 2 points"))
    elif src.size > _MAX_SIDE or (src.rows is not None and src.rows > _MAX_SIDE):
        out.append(("size", f"expected 2..{_MAX_SIDE} grid points each way, got {src.size} × {src.rows or src.size}"))
    if not 0 < src.cell <= _MAX_WORLD_M:
        out.append(("cell", f"expected 0 < cell ≤ {_MAX_WORLD_M:g} metres, got {src.cell}"))
    if not (np.isfinite(src.height) and abs(src.height) <= 1e6):
        out.append(("height", f"expected metres within ±1e6, got {src.height}"))
    return out


def _terrain_problems(name: str, value) -> list[tuple[str, str]]:
    from .errors import TerrainFormatError
    from .formats import probe_heightfield

    if value is None or value == "":
        return [(name, f"required: {_TERRAIN_DOC}")]
    if isinstance(value, str):
        if not os.path.isfile(value):
            return [(name, f"no such file: {value}")]
        try:  # the header as every reader checks it, without reading the heights
            probe_heightfield(value)
        except TerrainFormatError as exc:
            return [(name, str(exc))]
    return []


@dataclass(frozen=True)
class MorphSource:
    """A morph sequence (Beier–Neely field morphing, Bourke's terrain morphing): one terrain per frame."""

    per_frame: ClassVar[bool] = True
    from_: str | int = field(metadata={"key": "from", "path": True, "doc": "start terrain: " + _TERRAIN_DOC})
    to: str | int = field(metadata={"path": True, "doc": "stop terrain: " + _TERRAIN_DOC})
    lines: tuple[LinePair, ...] = field(default=(), metadata={
        "doc": "line pairs [[[x0, y0], [x1, y1]], [[x0, y0], [x1, y1]]] (start line, stop line) in grid "
               "coordinates: x along columns, y along rows"})
    method: Literal["morph", "blend"] = field(default="morph", metadata={"doc": "morph, or a plain cross-fade"})
    a: float = field(default=1.0, metadata={"doc": "Beier–Neely weight (length^p / (a + dist))^b: a > 0"})
    b: float = field(default=2.0, metadata={"doc": "Beier–Neely weight exponent b ≥ 0"})
    p: float = field(default=0.5, metadata={"doc": "Beier–Neely length exponent p"})
    size: int = field(default=257, metadata={"doc": "grid points along x for generated terrains"})
    rows: int | None = field(default=None, metadata={"doc": "grid points along y for generated terrains "
                                                            "(default size)"})
    cell: float = field(default=30.0, metadata={"doc": "grid spacing in metres for generated terrains"})
    height: float = field(default=1000.0, metadata={"doc": "relief in metres of generated terrains"})

    def validate(self) -> list[tuple[str, str]]:
        out = _terrain_problems("from_", self.from_) + _terrain_problems("to", self.to)
        try:
            arr = np.asarray(self.lines, float).reshape(-1, 2, 2, 2) if self.lines else np.zeros((0, 2, 2, 2))
        except (TypeError, ValueError):
            arr = np.zeros((0, 2, 2, 2))
            out.append(("lines", "expected line pairs [[[x0, y0], [x1, y1]], [[x0, y0], [x1, y1]]] of numbers"))
        for i, pair in enumerate(arr):
            for which, line in zip(("start", "stop"), pair):
                if not np.isfinite(line).all() or np.abs(line).max() > _MAX_WORLD_M:
                    out.append(("lines", f"pair {i}: the {which} line needs finite coordinates within ±{_MAX_WORLD_M:g}"))
                elif np.hypot(*(line[1] - line[0])) <= 1e-9:
                    out.append(("lines", f"pair {i}: the {which} line has zero length"))
        if not 0 < self.a < np.inf:
            out.append(("a", f"must be positive, got {self.a}"))
        if not 0 <= self.b < np.inf:
            out.append(("b", f"must be ≥ 0, got {self.b}"))
        if not np.isfinite(self.p):
            out.append(("p", f"must be a finite number, got {self.p}"))
        out += _generated_grid_problems(self)
        return out

    def endpoints(self) -> tuple[Heightfield, Heightfield]:
        return (_terrain(self.from_, self.size, self.rows, self.cell, self.height),
                _terrain(self.to, self.size, self.rows, self.cell, self.height))

    def build(self, mu: float | None = None) -> Heightfield:
        from .morph import MorphError, blend, morph  # the warp kernels (numba), when a frame is built

        start, stop = self.endpoints()
        if start.shape != stop.shape:
            raise MorphError(f"from and to must have the same grid, got {start.shape} and {stop.shape}")
        mu = 0.0 if mu is None else float(mu)
        arr = np.asarray(self.lines, float).reshape(-1, 2, 2, 2) if self.lines else np.zeros((0, 2, 2, 2))
        if self.method == "blend":
            out = blend(start, stop, mu)
        else:
            out = morph(start, stop, arr[:, 0], arr[:, 1], mu, self.a, self.b, self.p)
        return Heightfield(out.heights, start.spacing, start.origin, None,
                           {**start.metadata, "source": "morph", "mu": mu})


@dataclass(frozen=True)
class SketchCamera:
    """The camera the strokes were drawn through (docs/conventions.md: metres, heading clockwise from north)."""

    position: tuple[float, float, float] = field(metadata={"doc": "x, y, z in metres"})
    heading: float = field(default=0.0, metadata={"doc": "degrees clockwise from +y (north)"})
    pitch: float = field(default=0.0, metadata={"doc": "degrees, positive looks up"})
    bank: float = field(default=0.0, metadata={"doc": "degrees, positive rolls the right side down"})
    fov: float = field(default=60.0, metadata={"doc": "horizontal field of view in degrees"})
    width: int = field(default=640, metadata={"doc": "image width in pixels the strokes refer to"})
    height: int = field(default=360, metadata={"doc": "image height in pixels"})

    def validate(self) -> list[tuple[str, str]]:
        out = []
        pos = np.asarray(self.position, float)
        if pos.shape != (3,) or not (np.isfinite(pos).all() and np.abs(pos).max() <= _MAX_WORLD_M):
            out.append(("position", f"expected [x, y, z], each finite within ±{_MAX_WORLD_M:g} m, got {pos.tolist()}"))
        for name in ("heading", "pitch", "bank"):
            v = getattr(self, name)
            if not (np.isfinite(v) and abs(v) <= 3600):
                out.append((name, f"expected degrees within ±3600, got {v}"))
        if not 0 < self.fov < 180:
            out.append(("fov", f"must be in (0, 180) degrees, got {self.fov}"))
        if not (1 <= self.width <= _MAX_IMAGE and 1 <= self.height <= _MAX_IMAGE):
            out.append(("width", f"image size must be 1..{_MAX_IMAGE} pixels each way, got {self.width}x{self.height}"))
        return out

    def camera(self):
        from projections.camera import Camera

        return Camera(position=tuple(float(v) for v in self.position), heading=self.heading, pitch=self.pitch,
                      bank=self.bank, fov=self.fov, width=self.width, height=self.height)


@dataclass(frozen=True)
class SketchNoise:
    """Noise addition after the strokes (Watanabe §4.3)."""

    noise_strength: float = field(default=10.0, metadata={"doc": "metres: the full swing of the added noise"})
    terrain_strength: float = field(default=1.0, metadata={
        "doc": "how strongly the existing terrain counts; smaller is flatter"})
    seed: int = field(default=0, metadata={"doc": "noise seed"})
    scale: float = field(default=16.0, metadata={"doc": "largest noise feature in grid cells"})
    octaves: int = field(default=6, metadata={"doc": "noise octaves"})

    def validate(self) -> list[tuple[str, str]]:
        out = []
        if not 0 <= self.noise_strength <= 1e6:
            out.append(("noise_strength", f"expected 0 ≤ noise_strength ≤ 1e6 metres, got {self.noise_strength}"))
        if not 0 <= self.terrain_strength <= 1e3:
            out.append(("terrain_strength", f"expected 0 ≤ terrain_strength ≤ 1000, got {self.terrain_strength}"))
        if not 0 < self.scale <= 1e6:
            out.append(("scale", f"expected 0 < scale ≤ 1e6 grid cells, got {self.scale}"))
        if not 1 <= self.octaves <= 32:
            out.append(("octaves", f"expected 1..32, got {self.octaves}"))
        return out


@dataclass(frozen=True)
class SketchSource:
    """Strokes drawn over a view become mountains, rivers, valleys (Watanabe 2004), then optional noise."""

    per_frame: ClassVar[bool] = False
    camera: SketchCamera = field(metadata={"doc": "the camera the strokes were drawn through"})
    strokes: str | tuple[Stroke, ...] = field(default=(), metadata={
        "path": True, "doc": "a stroke file (.svg or .yaml), or a list of strokes {mode, points, …}"})
    base: str | int | None = field(default=None, metadata={
        "path": True, "doc": "the terrain drawn over: " + _TERRAIN_DOC + "; default flat at altitude"})
    altitude: float = field(default=0.0, metadata={"doc": "height in metres of the flat default base"})
    size: int = field(default=257, metadata={"doc": "grid points along x of a flat or generated base"})
    rows: int | None = field(default=None, metadata={"doc": "grid points along y (default size)"})
    cell: float = field(default=30.0, metadata={"doc": "grid spacing in metres of a flat or generated base"})
    height: float = field(default=200.0, metadata={"doc": "relief in metres of a generated base"})
    noise: SketchNoise | None = field(default=None, metadata={"doc": "noise added after the strokes"})

    def validate(self) -> list[tuple[str, str]]:
        from .sketch.errors import SketchError

        out = []
        if self.base is not None:
            out += _terrain_problems("base", self.base)
        if isinstance(self.strokes, str):
            try:
                _load_strokes(self.strokes)
            except SketchError as exc:
                out.append(("strokes", str(exc)))
        else:
            for i, st in enumerate(self.strokes):
                out += [("strokes", f"[{i}].{k}: {m}") for k, m in st.validate()]
        out += _generated_grid_problems(self)
        if not (np.isfinite(self.altitude) and abs(self.altitude) <= 1e6):
            out.append(("altitude", f"expected metres within ±1e6, got {self.altitude}"))
        if isinstance(self.camera, SketchCamera):
            out += [(f"camera.{k}", m) for k, m in self.camera.validate()]
        if self.noise is not None:
            out += [(f"noise.{k}", m) for k, m in self.noise.validate()]
        return out

    def base_terrain(self) -> Heightfield:
        if self.base is None:
            shape = (self.rows or self.size, self.size)
            return Heightfield(np.full(shape, self.altitude, np.float32), self.cell, metadata={"source": "flat"})
        return _terrain(self.base, self.size, self.rows, self.cell, self.height)

    def stroke_set(self):
        from .sketch.strokes import StrokeSet

        if isinstance(self.strokes, str):
            return _load_strokes(self.strokes)
        return StrokeSet(tuple(self.strokes))

    def build(self, mu: float | None = None) -> Heightfield:
        from .sketch import SketchError, add_noise, sketch_terrain

        cam = self.camera.camera()
        strokes = self.stroke_set()
        try:
            hf = sketch_terrain(self.base_terrain(), cam, strokes.for_image(cam.width, cam.height))
        except SketchError as exc:
            if exc.path is None and strokes.path is not None:  # say which file and line the stroke came from
                line = strokes.line_of(exc.stroke) if exc.stroke is not None else None
                raise SketchError(exc.message, strokes.path, line, exc.stroke) from None
            raise
        if self.noise is not None:
            n = self.noise
            hf = add_noise(hf, n.noise_strength, n.terrain_strength, n.seed, n.scale, n.octaves)
        return Heightfield(hf.heights, hf.spacing, hf.origin, hf.nodata, {**hf.metadata, "source": "sketch"})


def register(sources: dict, eroders: dict) -> None:
    """Add ``morph``, ``sketch`` and the eroders to the mappings given (``terrain.manifest`` lists them for
    the spec; nothing calls this on import)."""
    from .erosion import HydraulicErosion, ThermalErosion

    sources.setdefault("morph", MorphSource)
    sources.setdefault("sketch", SketchSource)
    eroders.setdefault("thermal", ThermalErosion)
    eroders.setdefault("hydraulic", HydraulicErosion)
    from .pipe_erosion import PipeErosion  # the virtual-pipe model
    eroders.setdefault("pipe", PipeErosion)
