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

from projections.registry import lazy_exports

# Names load with their module on first use: reading a stroke file (terrain.sketch.strokes, for
# `farm validate`) need not import the numba ray-march the resolvers use.
_EXPORTS = {
    "errors": ("SketchError",),
    "strokes": ("MODES", "Stroke", "StrokeSet", "load_strokes", "parse_strokes_yaml", "resample_polyline"),
    "svg": ("parse_svg", "parse_path_data"),
    "edits": ("Edit", "Sketch", "resolve_stroke", "sketch_terrain"),
    "noise": ("add_noise", "noise_map", "neighbour_average"),
    "raycast": ("pixel_rays", "raycast", "ground_points", "silhouette"),
}
__all__, __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
