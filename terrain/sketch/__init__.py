"""Sketch-to-terrain (Watanabe 2004): strokes drawn over a view become mountains, rivers, valleys.

Draw strokes in image pixels over a frame seen by a :class:`projections.camera.Camera`
(YAML or SVG, see :mod:`terrain.sketch.strokes`), then resolve them over a base
terrain. Each stroke's change is kept apart (:class:`Sketch`) for undo and replay.

Example
-------
>>> import numpy as np
>>> from projections.camera import Camera
>>> from terrain import Heightfield
>>> from terrain.sketch import Stroke, sketch_terrain
>>> base = Heightfield(np.zeros((65, 65), np.float32), spacing=10.0)
>>> cam = Camera(position=(320.0, -150.0, 40.0), pitch=-5.0, fov=60.0, width=160, height=90)
>>> hf = sketch_terrain(base, cam, [Stroke("mountain", ((50, 60), (80, 30), (110, 60)))])
>>> bool(hf.heights.max() > 0)
True
"""
from __future__ import annotations

import importlib

# Names load with their module on first use: reading a stroke file (terrain.sketch.strokes, for
# `farm validate`) need not import the numba ray-march the resolvers use.
_WHERE = {
    "SketchError": "errors", "MODES": "strokes", "Stroke": "strokes", "StrokeSet": "strokes",
    "load_strokes": "strokes", "parse_strokes_yaml": "strokes", "resample_polyline": "strokes",
    "parse_svg": "svg", "parse_path_data": "svg", "Edit": "edits", "Sketch": "edits",
    "resolve_stroke": "edits", "sketch_terrain": "edits", "add_noise": "noise", "noise_map": "noise",
    "neighbour_average": "noise", "pixel_rays": "raycast", "raycast": "raycast",
    "ground_points": "raycast", "silhouette": "raycast",
}

__all__ = list(_WHERE)


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_WHERE))
