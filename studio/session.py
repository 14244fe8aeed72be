"""One studio session: the base terrain, the strokes drawn over it, the noise, the view camera, the flight keys.

The sketch is a replayable stroke list over :class:`terrain.sketch.Sketch`. Strokes
drawn through one camera form a *step*; moving the view and drawing again starts a
new step whose base is the terrain the previous step left (float32, as a file holds
it). A one-camera sketch is therefore exactly ``farm terrain sketch STROKES --camera
CAM`` (or the job spec's ``sketch`` source), and a sketch drawn from several views is
that command once per step, each over the last one's terrain (a lossless EXR).
Noise (Watanabe §4.3) is added after the last step, as ``SketchSource`` adds it.

Example
-------
>>> s = Session.flat(size=65, cell=10.0, view=(160, 90))
>>> e = s.draw(Stroke("mountain", ((50.0, 60.0), (80.0, 20.0), (110.0, 60.0))))
>>> bool(s.heightfield().heights.max() > 0), s.undo(), float(s.heightfield().heights.max())
(True, True, 0.0)
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Literal

import numpy as np

from terrain.heightfield import Heightfield
from terrain.morph_sources import SketchCamera, SketchNoise, SketchSource
from terrain.sketch import Sketch, Stroke

from . import views
from .errors import StudioInputError

__all__ = ["BaseTerrain", "Step", "Session", "FlightPlan", "MAX_KEYS", "MAX_PATH_FRAMES"]

MAX_KEYS = 1000
MAX_PATH_FRAMES = 100_000
_MAX_STROKE_POINTS = 20_000
_MAX_DRAWN = 4000  # path points sent to the page


@dataclass(frozen=True)
class BaseTerrain:
    """Where the sketch's base comes from, as the exported spec's ``sketch`` source names it.

    ``flat`` (``altitude``), ``fbm`` (``seed``: SketchSource's generated base of size × rows
    points, ``cell`` apart, ``height`` of relief), ``file`` (``path``), or ``built``: a terrain
    made some other way (a spec's source), written beside the spec when one is exported.
    """

    kind: Literal["flat", "fbm", "file", "built"] = "flat"
    seed: int | None = None
    path: str | None = None
    size: int = 257
    rows: int | None = None
    cell: float = 30.0
    height: float = 200.0
    altitude: float = 0.0

    def source(self, camera: SketchCamera, strokes=(), noise: SketchNoise | None = None,
               base_path: str | None = None) -> SketchSource:
        """The SketchSource that draws ``strokes`` over this base (``base_path`` overrides a file's path)."""
        base = {"flat": None, "fbm": self.seed}.get(self.kind, base_path or self.path)
        return SketchSource(camera=camera, strokes=strokes, base=base, altitude=self.altitude, size=self.size,
                            rows=self.rows, cell=self.cell, height=self.height, noise=noise)

    def describe(self) -> str:
        if self.kind == "flat":
            return f"flat at {self.altitude:g} m, {self.size}×{self.rows or self.size} points {self.cell:g} m apart"
        if self.kind == "fbm":
            return f"fBm seed {self.seed}, {self.size}×{self.rows or self.size} points, {self.height:g} m relief"
        return self.path or "a terrain built from a job spec"


@dataclass
class Step:
    """Strokes drawn through one camera, over the terrain the previous step left."""

    camera: SketchCamera
    sketch: Sketch


@dataclass(frozen=True)
class FlightPlan:
    """The camera keys placed on the map and how the farm interpolates them (a job spec's camera section)."""

    keys: tuple = ()  # tgs.CameraKey, sorted by frame
    interpolation: Literal["spline", "linear"] = "spline"
    constant_speed: bool = False

    def span(self) -> tuple[int, int] | None:
        return (self.keys[0].frame, self.keys[-1].frame) if self.keys else None

    def path(self) -> list:
        """One ``tgs.CameraKey`` per frame from the first key to the last: the farm's own interpolation."""
        import tgs

        if not self.keys:
            return []
        first, last = self.span()
        return tgs.interpolate_path(list(self.keys), range(first, last + 1), method=self.interpolation,
                                    constant_speed=self.constant_speed)

    def at(self, frame: int):
        import tgs

        return tgs.interpolate_path(list(self.keys), [int(frame)], method=self.interpolation,
                                    constant_speed=self.constant_speed)[0]


def _number(value, where: str, lo: float = -1e9, hi: float = 1e9) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise StudioInputError(where, f"expected a number, got {_short(value)}")
    v = float(value)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise StudioInputError(where, f"expected a number from {lo:g} to {hi:g}, got {_short(value)}")
    return v


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 40 else text[:40] + "…"


def parse_keys(items, default_fov: float = 60.0) -> tuple:
    """``[{frame, position: [x, y, z], heading, pitch, bank, fov}, …]`` (a request) as sorted ``tgs.CameraKey``."""
    import tgs

    if not isinstance(items, list):
        raise StudioInputError("keys", f"expected a list of keyframes, got {_short(items)}")
    if len(items) > MAX_KEYS:
        raise StudioInputError("keys", f"at most {MAX_KEYS} keyframes, got {len(items)}")
    out, seen = [], {}
    for i, k in enumerate(items):
        where = f"keys[{i}]"
        if not isinstance(k, dict):
            raise StudioInputError(where, "expected a mapping {frame, position, heading, pitch, bank, fov}")
        unknown = sorted(set(k) - {"frame", "position", "heading", "pitch", "bank", "fov"})
        if unknown:
            raise StudioInputError(f"{where}.{unknown[0]}", "unknown field (expected frame, position, heading, "
                                                            "pitch, bank, fov)")
        frame = k.get("frame")
        if isinstance(frame, bool) or not isinstance(frame, int) or not 0 <= frame <= MAX_PATH_FRAMES:
            raise StudioInputError(f"{where}.frame", f"expected a whole frame number 0..{MAX_PATH_FRAMES}, "
                                                     f"got {_short(frame)}")
        if frame in seen:
            raise StudioInputError(f"{where}.frame", f"keyframes {seen[frame]} and {i} share frame {frame}")
        seen[frame] = i
        pos = k.get("position")
        if not isinstance(pos, list) or len(pos) != 3:
            raise StudioInputError(f"{where}.position", f"expected [x, y, z] in metres, got {_short(pos)}")
        xyz = tuple(_number(v, f"{where}.position[{j}]") for j, v in enumerate(pos))
        out.append(tgs.CameraKey(
            frame=frame, position=xyz,
            heading=_number(k.get("heading", 0.0), f"{where}.heading", -3600, 3600),
            pitch=_number(k.get("pitch", 0.0), f"{where}.pitch", -90, 90),
            bank=_number(k.get("bank", 0.0), f"{where}.bank", -3600, 3600),
            fov=_number(k.get("fov", default_fov), f"{where}.fov", 1e-3, 179.999)))
    first_last = [k.frame for k in out]
    if out and max(first_last) - min(first_last) + 1 > MAX_PATH_FRAMES:
        raise StudioInputError("keys", f"the keyframes span more than {MAX_PATH_FRAMES} frames")
    return tuple(sorted(out, key=lambda k: k.frame))


def key_json(k) -> dict:
    return {"frame": int(k.frame), "position": [float(v) for v in k.position], "heading": float(k.heading),
            "pitch": float(k.pitch), "bank": float(k.bank), "fov": float(k.fov)}


def parse_stroke(item) -> Stroke:
    """A stroke from a request ``{mode, points: [[x, y], …], width?, depth?, radius?, strength?}``.

    Points are kept to a hundredth of a pixel, so the saved stroke files (YAML and SVG
    text) read back as exactly the points the terrain was made with.
    """
    if not isinstance(item, dict):
        raise StudioInputError("stroke", "expected a mapping {mode, points}")
    unknown = sorted(set(item) - {"mode", "points", "width", "depth", "radius", "strength"})
    if unknown:
        raise StudioInputError(f"stroke.{unknown[0]}", "unknown field (expected mode, points, width, depth, "
                                                       "radius, strength)")
    pts = item.get("points")
    if not isinstance(pts, list) or not 2 <= len(pts) <= _MAX_STROKE_POINTS:
        raise StudioInputError("stroke.points", f"expected 2 to {_MAX_STROKE_POINTS} [x, y] points")
    xy = []
    for j, p in enumerate(pts):
        if not (isinstance(p, list) and len(p) == 2):
            raise StudioInputError(f"stroke.points[{j}]", f"expected [x, y], got {_short(p)}")
        xy.append(tuple(round(_number(v, f"stroke.points[{j}]", -1e5, 1e5), 2) for v in p))
    sizes = {}
    for name in ("width", "depth", "radius"):
        if item.get(name) is not None:
            sizes[name] = _number(item[name], f"stroke.{name}", 1e-6, 1e6)
    if item.get("strength") is not None:
        sizes["strength"] = _number(item["strength"], "stroke.strength", 1e-6, 1.0)
    stroke = Stroke(mode=item.get("mode", "mountain"), points=tuple(xy), **sizes)
    problems = stroke.validate()
    if problems:
        raise StudioInputError(f"stroke.{problems[0][0]}", problems[0][1])
    return stroke


class Session:
    """The studio's state; every method takes the session's lock (the server calls it from a worker thread)."""

    def __init__(self, base_hf: Heightfield, base: BaseTerrain, camera: SketchCamera,
                 plan: FlightPlan = FlightPlan(), noise: SketchNoise | None = None, name: str = "studio"):
        self.lock = threading.RLock()
        self.base_hf = base_hf
        self.base = base
        self.camera = camera
        self.name = name
        self.inputs: tuple[str, ...] = ()  # the files the session was opened from: never saved over
        self.spec_settings = None  # studio.start.SpecSettings: the render/view/cluster of the spec opened
        self.noise = noise or SketchNoise()
        self.noise_on = noise is not None
        self.plan = plan
        self.steps: list[Step] = [Step(camera, Sketch(base_hf, camera.camera()))]
        self._history: list[tuple] = []
        self._redo: list[tuple] = []
        self.revision = 0
        self._final: tuple[int, Heightfield] | None = None
        self.frame = views.MapFrame.of(base_hf)

    # --- starting points ---------------------------------------------------------------------------
    @classmethod
    def flat(cls, size: int = 257, rows: int | None = None, cell: float = 30.0, altitude: float = 0.0,
             view: tuple[int, int] = (960, 540)) -> "Session":
        base = BaseTerrain("flat", size=size, rows=rows, cell=cell, altitude=altitude)
        return cls._over(base, view)

    @classmethod
    def fbm(cls, seed: int, size: int = 257, rows: int | None = None, cell: float = 30.0, height: float = 200.0,
            view: tuple[int, int] = (960, 540)) -> "Session":
        base = BaseTerrain("fbm", seed=int(seed), size=size, rows=rows, cell=cell, height=height)
        return cls._over(base, view)

    @classmethod
    def from_file(cls, path: str, view: tuple[int, int] = (960, 540)) -> "Session":
        import os

        from terrain.formats import read_heightfield

        hf = read_heightfield(path)
        s = cls(hf, BaseTerrain("file", path=os.path.abspath(path)), views.default_camera(hf, *view))
        s.inputs = (os.path.abspath(path),)
        return s

    @classmethod
    def _over(cls, base: BaseTerrain, view) -> "Session":
        dummy = SketchCamera(position=(0.0, 0.0, 0.0))
        src = base.source(dummy)
        bad = [p for p in src.validate() if not p[0].startswith("camera")]
        if bad:
            raise StudioInputError(bad[0][0], bad[0][1])
        hf = src.base_terrain()
        return cls(hf, base, views.default_camera(hf, *view))

    # --- the sketch ------------------------------------------------------------------------------
    def strokes(self) -> list[tuple[int, Stroke]]:
        """(step, stroke) in drawing order."""
        return [(i, e.stroke) for i, st in enumerate(self.steps) for e in st.sketch.edits]

    def draw(self, stroke: Stroke):
        """Resolve ``stroke`` through the current camera over the terrain as it stands; the Edit."""
        with self.lock:
            edit = self._draw(self.camera, stroke)
            self._redo.clear()
            return edit

    def _draw(self, camera: SketchCamera, stroke: Stroke):
        last = self.steps[-1]
        new_step = False
        if camera != last.camera:
            if last.sketch.edits:
                step = Step(camera, Sketch(last.sketch.heightfield(), camera.camera()))
                new_step = True
            else:  # an empty step only changes its camera
                step = Step(camera, Sketch(last.sketch.base, camera.camera()))
                self.steps[-1] = step
        else:
            step = last
        edit = step.sketch.draw(stroke)  # a SketchError leaves everything as it was
        if new_step:
            self.steps.append(step)
        self._history.append(("stroke", new_step))
        self._changed()
        return edit

    def undo(self) -> bool:
        with self.lock:
            if not self._history:
                return False
            kind, detail = self._history.pop()
            if kind == "stroke":
                step = self.steps[-1]
                edit = step.sketch.undo()
                if detail:
                    self.steps.pop()
                self._redo.append(("stroke", (step.camera, edit.stroke)))
            else:  # a clear or a removal: the steps as they were
                old, redo = detail
                self.steps = old
                self._redo.append(redo)
            self._changed()
            return True

    def redo(self) -> bool:
        with self.lock:
            if not self._redo:
                return False
            kind, detail = self._redo.pop()
            if kind == "stroke":
                self._draw(*detail)
            elif kind == "remove":
                self._remove(detail)
            else:
                self._clear()
            return True

    def clear(self) -> None:
        with self.lock:
            self._clear()
            self._redo.clear()

    def _clear(self) -> None:
        self._history.append(("steps", (self.steps, ("clear", None))))
        self.steps = [Step(self.camera, Sketch(self.base_hf, self.camera.camera()))]
        self._changed()

    def remove(self, index: int) -> None:
        """Take one stroke out of the list; the others are replayed (so the saved strokes still rebuild the terrain).

        Later strokes are resolved afresh over the terrain without it, as a replay of the saved list would
        resolve them; when one of them no longer lands on the terrain the removal is refused.
        """
        with self.lock:
            self._remove(index)
            self._redo.clear()

    def _remove(self, index: int) -> None:
        from terrain.sketch import SketchError

        where = [(i, j) for i, st in enumerate(self.steps) for j in range(len(st.sketch.edits))]
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(where):
            raise StudioInputError("index", f"expected a stroke number 0..{len(where) - 1}, got {_short(index)}")
        si, ej = where[index]
        kept = [(st.camera, [e.stroke for k, e in enumerate(st.sketch.edits) if (i, k) != (si, ej)])
                for i, st in enumerate(self.steps)]
        kept = [(cam, strokes) for n, (cam, strokes) in enumerate(kept) if strokes or n == 0]
        steps, base, done = [], self.base_hf, 0
        try:
            for cam, strokes in kept:
                sketch = Sketch(base, cam.camera())
                for stroke in strokes:
                    sketch.draw(stroke)
                    done += 1
                steps.append(Step(cam, sketch))
                base = sketch.heightfield()
        except SketchError as exc:
            later = done + (1 if done >= index else 0)
            raise StudioInputError("index", f"without stroke {index}, stroke {later} no longer works "
                                            f"({exc.message}); keeping it") from None
        self._history.append(("steps", (self.steps, ("remove", index))))
        self.steps = steps
        self._changed()

    def set_noise(self, enabled: bool, noise_strength: float, terrain_strength: float, seed: int) -> None:
        with self.lock:
            noise = SketchNoise(noise_strength=float(noise_strength), terrain_strength=float(terrain_strength),
                                seed=int(seed))
            bad = noise.validate()
            if bad:
                raise StudioInputError(f"noise.{bad[0][0]}", bad[0][1])
            self.noise, self.noise_on = noise, bool(enabled)
            self._changed()

    def _changed(self) -> None:
        self.revision += 1
        self._final = None

    def sketched(self) -> Heightfield:
        """The terrain after the strokes, before noise."""
        return self.steps[-1].sketch.heightfield()

    def heightfield(self) -> Heightfield:
        """The terrain the page shows: the strokes, then the noise when it is on (as ``SketchSource.build``)."""
        with self.lock:
            if self._final is not None and self._final[0] == self.revision:
                return self._final[1]
            hf = self.sketched()
            if self.noise_on:
                from terrain.sketch import add_noise

                n = self.noise
                hf = add_noise(hf, n.noise_strength, n.terrain_strength, n.seed, n.scale, n.octaves)
            hf = Heightfield(hf.heights, hf.spacing, hf.origin, hf.nodata, {**hf.metadata, "source": "sketch"})
            self._final = (self.revision, hf)
            return hf

    # --- the view camera -------------------------------------------------------------------------
    def move(self, op: str, a: float = 0.0, b: float = 0.0) -> SketchCamera:
        """``orbit`` (degrees of heading, pitch), ``pan`` (pixels dx, dy) or ``dolly`` (distance factor)."""
        with self.lock:
            hf = self.heightfield()
            h = hf.heights.astype(np.float64)
            if op == "orbit":
                cam = views.orbit(hf, h, self.camera, _number(a, "orbit[0]", -360, 360),
                                  _number(b, "orbit[1]", -180, 180))
            elif op == "pan":
                cam = views.pan(hf, h, self.camera, _number(a, "pan[0]", -1e4, 1e4), _number(b, "pan[1]", -1e4, 1e4))
            elif op == "dolly":
                cam = views.dolly(hf, h, self.camera, _number(a, "dolly", 0.05, 20.0))
            else:
                raise StudioInputError("op", f"expected orbit, pan or dolly, got {_short(op)}")
            self.set_camera(cam)
            return cam

    def set_camera(self, cam: SketchCamera) -> None:
        with self.lock:
            bad = cam.validate()
            if bad:
                raise StudioInputError(f"camera.{bad[0][0]}", bad[0][1])
            if (cam.width, cam.height) != (self.camera.width, self.camera.height):
                raise StudioInputError("camera.width", f"the view is {self.camera.width}×{self.camera.height} "
                                                       "pixels for the whole session")
            self.camera = cam
            self.revision += 1

    # --- the flight ------------------------------------------------------------------------------
    def set_plan(self, keys, interpolation: str = "spline", constant_speed: bool = False) -> FlightPlan:
        with self.lock:
            if interpolation not in ("spline", "linear"):
                raise StudioInputError("interpolation", f"expected spline or linear, got {_short(interpolation)}")
            self.plan = FlightPlan(parse_keys(keys) if isinstance(keys, list) else tuple(keys), interpolation,
                                   bool(constant_speed))
            return self.plan

    def ground(self, x: float, y: float) -> float:
        """The terrain's height at world (x, y) (bilinear; clamped to the grid)."""
        from terrain.sketch.mountains import _bilinear

        hf = self.heightfield()
        gx = (np.array([x]) - hf.origin[0]) / hf.spacing
        gy = (np.array([y]) - hf.origin[1]) / hf.spacing
        return float(_bilinear(hf.heights.astype(np.float64), gx, gy)[0])

    def preview(self, frame: int, rig: str = "mono", **kw) -> np.ndarray:
        with self.lock:
            if not self.plan.keys:
                raise StudioInputError("keys", "place a keyframe on the map first")
            hf = self.heightfield()
            key = self.plan.at(frame)
        return views.preview(hf, key, rig, **kw)

    # --- what the page reads ---------------------------------------------------------------------
    def state(self) -> dict:
        with self.lock:
            hf = self.heightfield()
            lo, hi = hf.height_range()
            path = self.plan.path()
            if len(path) > _MAX_DRAWN:  # a long flight is drawn from every k-th frame (and the last)
                k = math.ceil(len(path) / _MAX_DRAWN)
                path = path[::k] + ([path[-1]] if (len(path) - 1) % k else [])
            cam = self.camera
            return {
                "revision": self.revision,
                "camera": {"position": list(cam.position), "heading": cam.heading, "pitch": cam.pitch,
                           "bank": cam.bank, "fov": cam.fov, "width": cam.width, "height": cam.height},
                "strokes": [{"step": i, "mode": s.mode, "points": [list(p) for p in s.points]}
                            for i, s in self.strokes()],
                "steps": len(self.steps),
                "can_undo": bool(self._history), "can_redo": bool(self._redo),
                "noise": {"enabled": self.noise_on, "noise_strength": self.noise.noise_strength,
                          "terrain_strength": self.noise.terrain_strength, "seed": self.noise.seed},
                "terrain": {"shape": list(hf.shape), "spacing": hf.spacing, "origin": list(hf.origin),
                            "range": [lo, hi], "base": self.base.describe()},
                "map": self.frame.to_json(),
                "keys": [key_json(k) for k in self.plan.keys],
                "interpolation": self.plan.interpolation, "constant_speed": self.plan.constant_speed,
                "path": {"frames": [int(k.frame) for k in path],
                         "xy": [[round(float(k.position[0]), 3), round(float(k.position[1]), 3)] for k in path]},
                "name": self.name,
                "view": self._view_json(),
            }

    def _view_json(self) -> dict | None:
        """The rig of the spec this session was opened from (the page's preview starts with it), or None."""
        spec = self.spec_settings
        kind = spec.view_kind if spec is not None else None
        if kind is None:
            return None
        fields = spec.sections["view"][kind] or {}
        return {"rig": kind, **{k: v for k, v in fields.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}}
