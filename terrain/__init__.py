"""Terrain modules: heightfields, formats, generators, reduction, meshes, contours, milling, morph, sketch, erosion."""
from __future__ import annotations

from .errors import TerrainError, TerrainFormatError, TerrainParameterError
from .formats import FORMATS, HeightfieldInfo, read_heightfield, read_info, write_heightfield
from .generators import diamond_square, fbm, perlin, ridged
from .heightfield import Heightfield
from .sources import ERODERS, SOURCES, DiamondSquareSource, FbmSource, FileSource, RidgedSource

__all__ = [
    "Heightfield",
    "TerrainError",
    "TerrainFormatError",
    "TerrainParameterError",
    "FORMATS",
    "HeightfieldInfo",
    "read_heightfield",
    "write_heightfield",
    "read_info",
    "fbm",
    "ridged",
    "diamond_square",
    "perlin",
    "SOURCES",
    "ERODERS",
    "FbmSource",
    "RidgedSource",
    "DiamondSquareSource",
    "FileSource",
]

# Other terrain modules add their re-exports below (one block per module).

# Spot heights, Bourke's data reduction, gridding, TINs, grid meshes / LOD / export, contours.
from .contours import (ContourSet, contour_levels, contour_lines, write_contour_map, write_contours_geojson,
                       write_contours_svg)
from .gridding import GRIDDING_METHODS, SpotHeightsSource, grid_geometry, grid_spot_heights
from .mesh import MESH_WRITERS, Mesh, grid_mesh, pyramid, write_mesh, write_obj, write_ply, write_stl
from .points import SpotHeights, read_spot_heights, write_spot_heights
from .reduction import Reduction, thin, thin_adaptive
from .tin import DELAUNAY_ENGINES, Tin, delaunay_triangles, triangulate

__all__ += [
    "SpotHeights", "read_spot_heights", "write_spot_heights",
    "Reduction", "thin", "thin_adaptive",
    "GRIDDING_METHODS", "SpotHeightsSource", "grid_geometry", "grid_spot_heights",
    "DELAUNAY_ENGINES", "Tin", "delaunay_triangles", "triangulate",
    "MESH_WRITERS", "Mesh", "grid_mesh", "pyramid", "write_mesh", "write_obj", "write_ply", "write_stl",
    "ContourSet", "contour_levels", "contour_lines", "write_contour_map", "write_contours_geojson",
    "write_contours_svg",
]

# Morphing, sketch-to-terrain, noise addition, erosion and their job-spec sources. `terrain.morph` is the
# morph function (the module's other names: `from terrain.morph import warp, ...`).
from .erosion import (ErosionError, ErosionReport, HydraulicErosion, ThermalErosion, hydraulic_erosion,
                      thermal_erosion)
from .morph import MorphError, MorphLineError, blend, interpolate_lines, warp, warp_coords
from .morph_sources import MorphSource, SketchCamera, SketchNoise, SketchSource
from .sketch import Sketch, SketchError, Stroke, StrokeSet, add_noise, load_strokes, silhouette, sketch_terrain
from .morph import morph  # noqa: E402  (after the submodule imports, so the name is the function)

__all__ += [
    "morph", "blend", "warp", "warp_coords", "interpolate_lines", "MorphError", "MorphLineError",
    "Sketch", "SketchError", "Stroke", "StrokeSet", "sketch_terrain", "load_strokes", "add_noise", "silhouette",
    "thermal_erosion", "hydraulic_erosion", "ThermalErosion", "HydraulicErosion", "ErosionReport", "ErosionError",
    "MorphSource", "SketchSource", "SketchCamera", "SketchNoise",
]

# Virtual-pipe (shallow-water) hydraulic erosion.
from .pipe_erosion import PipeErosion, PipeErosionState, pipe_erosion, pipe_erosion_state  # noqa: E402

__all__ += ["PipeErosion", "PipeErosionState", "pipe_erosion", "pipe_erosion_state"]
