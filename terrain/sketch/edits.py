"""The edit list: each stroke's effect kept apart, so strokes can be undone, redone or replayed.

A stroke is resolved once, against the terrain as it stands when it is drawn
(where its first point lands, what lies under it), into an :class:`Edit`: a
box of the grid and the height change inside it, zero outside the stroke's
footprint. The terrain is the base plus the sum of the edits in order, so
undoing one stroke removes exactly its change and leaves everyone else's
(what the thesis keeps as each stroke's own height maps). :meth:`Sketch.replay`
resolves the strokes afresh, e.g. over a different base terrain.

Example
-------
>>> import numpy as np
>>> from projections.camera import Camera
>>> from terrain import Heightfield
>>> base = Heightfield(np.zeros((129, 129), np.float32), spacing=10.0)
>>> cam = Camera(position=(640.0, -300.0, 60.0), heading=0.0, pitch=-5.0, fov=60.0, width=320, height=180)
>>> sk = Sketch(base, cam)
>>> edit = sk.draw(Stroke("mountain", ((100, 120), (160, 60), (220, 120))))
>>> edit.kind, round(float(sk.heightfield().heights.max())) > 50
('mountain', True)
>>> _ = sk.undo(); float(sk.heightfield().heights.max())
0.0
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..heightfield import Heightfield
from .errors import SketchError
from .mountains import mountain_delta
from .rivers import river_delta, smooth_delta
from .strokes import Stroke

__all__ = ["Edit", "Sketch", "resolve_stroke", "sketch_terrain"]


@dataclass(frozen=True, eq=False)
class Edit:
    """One resolved stroke: ``heights[r0:r1, c0:c1] += delta`` (bbox = (r0, r1, c0, c1))."""

    stroke: Stroke
    bbox: tuple[int, int, int, int]
    delta: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def kind(self) -> str:
        return self.info.get("kind", self.stroke.mode)

    def footprint(self, shape: tuple[int, int]) -> np.ndarray:
        """Boolean mask of the grid points this stroke changes."""
        mask = np.zeros(shape, bool)
        r0, r1, c0, c1 = self.bbox
        mask[r0:r1, c0:c1] = self.delta != 0
        return mask

    def apply(self, heights: np.ndarray) -> None:
        r0, r1, c0, c1 = self.bbox
        if r1 > r0 and c1 > c0:
            heights[r0:r1, c0:c1] += self.delta


_RESOLVERS = {
    "mountain": lambda hf, h, cam, st, i: mountain_delta(hf, h, cam, st, i),
    "valley": lambda hf, h, cam, st, i: mountain_delta(hf, h, cam, st, i, valley=True),
    "river": river_delta,
    "smooth": smooth_delta,
}


def resolve_stroke(hf: Heightfield, heights: np.ndarray, camera, stroke: Stroke, index: int = 0) -> Edit:
    """Turn one stroke into its :class:`Edit` against the terrain ``heights`` (same grid as ``hf``)."""
    problems = stroke.validate()
    if problems:
        raise SketchError(f"{problems[0][0]}: {problems[0][1]}", stroke=index)
    resolver = _RESOLVERS.get(stroke.mode)
    if resolver is None:
        raise SketchError(f"unknown mode {stroke.mode!r} (expected one of: {', '.join(_RESOLVERS)})", stroke=index)
    bbox, delta, info = resolver(hf, heights, camera, stroke, index)
    delta = np.asarray(delta, np.float64)
    if not np.isfinite(delta).all():  # never hand on a NaN height: a writer would keep it as a hole
        raise SketchError(f"{stroke.mode}: the stroke makes non-finite heights (an internal error; please report "
                          "the stroke file)", stroke=index)
    return Edit(stroke, tuple(int(v) for v in bbox), delta, info)


class Sketch:
    """An interactive sketch over a base terrain seen through one camera: draw, undo, redo, replay."""

    def __init__(self, base: Heightfield, camera, edits: tuple[Edit, ...] = ()):
        self.base = base
        self.camera = camera
        self._edits: list[Edit] = list(edits)
        self._undone: list[Edit] = []
        self._heights = self._compose(self._edits)

    def _compose(self, edits) -> np.ndarray:
        h = self.base.heights.astype(np.float64)
        holes = self.base.nodata if self.base.nodata is not None else ~np.isfinite(h)
        if holes.any():  # strokes see no-data as the lowest ground; the holes stay no-data in the result
            h[holes] = np.min(h[~holes]) if (~holes).any() else 0.0
        for e in edits:
            e.apply(h)
        return h

    @property
    def edits(self) -> tuple[Edit, ...]:
        return tuple(self._edits)

    def draw(self, stroke: Stroke) -> Edit:
        """Resolve ``stroke`` against the terrain as it now stands and add its edit."""
        edit = resolve_stroke(self.base, self._heights, self.camera, stroke, len(self._edits))
        self._edits.append(edit)
        self._undone.clear()
        edit.apply(self._heights)
        return edit

    def undo(self) -> Edit | None:
        """Take back the last stroke (its exact change); None when there is nothing to undo."""
        if not self._edits:
            return None
        edit = self._edits.pop()
        self._undone.append(edit)
        self._heights = self._compose(self._edits)  # recomposed, so no rounding residue remains
        return edit

    def redo(self) -> Edit | None:
        if not self._undone:
            return None
        edit = self._undone.pop()
        self._edits.append(edit)
        edit.apply(self._heights)
        return edit

    def remove(self, index: int) -> Edit:
        """Drop one stroke's effect from anywhere in the list, keeping every other stroke's."""
        edit = self._edits.pop(index)
        self._heights = self._compose(self._edits)
        return edit

    def heights(self) -> np.ndarray:
        """The current terrain, float64 (a copy)."""
        return self._heights.copy()

    def heightfield(self) -> Heightfield:
        hf = self.base
        meta = dict(hf.metadata)
        meta["sketch"] = [{"mode": e.stroke.mode, "kind": e.kind, "bbox": list(e.bbox)} for e in self._edits]
        nodata = hf.nodata
        if nodata is None and not np.isfinite(hf.heights).all():
            nodata = ~np.isfinite(hf.heights)
        return Heightfield(self._heights.astype(np.float32), hf.spacing, hf.origin, nodata, meta)

    @classmethod
    def replay(cls, base: Heightfield, camera, strokes) -> "Sketch":
        """A new sketch with ``strokes`` drawn in order over ``base`` (each resolved afresh)."""
        sk = cls(base, camera)
        for st in strokes:
            sk.draw(st)
        return sk


def sketch_terrain(base: Heightfield, camera, strokes) -> Heightfield:
    """Draw ``strokes`` over ``base`` as seen by ``camera``; the resulting terrain.

    Example
    -------
    >>> import numpy as np
    >>> from projections.camera import Camera
    >>> base = Heightfield(np.zeros((65, 65), np.float32), spacing=10.0)
    >>> cam = Camera(position=(320.0, -150.0, 40.0), pitch=-5.0, fov=60.0, width=160, height=90)
    >>> out = sketch_terrain(base, cam, [Stroke("mountain", ((50, 60), (80, 30), (110, 60)))])
    >>> out.shape, bool(out.heights.max() > 0)
    ((65, 65), True)
    """
    return Sketch.replay(base, camera, strokes).heightfield()
