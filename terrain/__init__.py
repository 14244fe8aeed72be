"""Terrain modules: heightfields, formats, generators, reduction, meshes, contours, milling, morph, sketch, erosion.

Every public name of the modules listed in docs/terrain.md and
docs/terrain-meshes.md is re-exported here (``from terrain import read_ter,
plan_milling``), lazily: ``import terrain`` loads only the heightfield and the
error tree, and a name's module is imported the first time the name is used
(module ``__getattr__``, PEP 562). So ``farm validate`` and other light users do
not pay for numba's kernels, OpenImageIO or SciPy until they use them.

``terrain.morph`` and ``terrain.pipe_erosion`` are the functions of those names
(the modules' other names: ``from terrain.morph import warp``; the modules
themselves: ``importlib.import_module("terrain.morph")``).
"""
from __future__ import annotations

import importlib
import importlib.util
import sys
import types

from .errors import TerrainError, TerrainFormatError, TerrainParameterError
from .heightfield import Heightfield

# name → the module (relative to this package) that defines it
_EXPORTS: dict[str, tuple[str, ...]] = {
    "formats": ("FORMATS", "HeightfieldInfo", "read_heightfield", "write_heightfield", "read_info", "format_for"),
    "formats.ter": ("read_ter", "write_ter", "read_ter_info", "ter_quantisation", "TerHeader"),
    "formats.image": ("read_exr", "write_exr", "read_png16", "write_png16"),
    "formats.asc": ("read_asc", "write_asc"),
    "formats.r16": ("read_r16", "write_r16"),
    "formats.xyz": ("read_points", "write_points", "read_xyz_grid", "write_xyz"),
    "formats.geotiff": ("read_geotiff", "write_geotiff"),
    "generators": ("perlin", "fbm", "ridged", "diamond_square", "permutation"),
    "manifest": ("SOURCES", "ERODERS"),
    "sources": ("FbmSource", "RidgedSource", "DiamondSquareSource", "FileSource"),
    "milling": ("MillSettings", "MillPass", "MillJob", "plan_milling", "tool_tip_surface", "simulate_cut",
                "write_gcode", "render_toolpath", "fill_nodata"),
    # spot heights, Bourke's data reduction, gridding, TINs, grid meshes / LOD / export, contours
    "points": ("SpotHeights", "read_spot_heights", "write_spot_heights"),
    "reduction": ("Reduction", "thin", "thin_adaptive"),
    "gridding": ("GRIDDING_METHODS", "SpotHeightsSource", "grid_geometry", "grid_spot_heights"),
    "tin": ("DELAUNAY_ENGINES", "Tin", "delaunay_triangles", "triangulate"),
    "mesh": ("MESH_WRITERS", "Mesh", "grid_mesh", "pyramid", "lod_meshes", "close_mesh", "write_mesh", "write_obj",
             "write_ply", "write_stl"),
    "contours": ("ContourSet", "contour_levels", "contour_lines", "write_contour_map", "write_contours_geojson",
                 "write_contours_svg"),
    # morphing, sketch-to-terrain, noise, erosion and their job-spec sources
    "morph": ("morph", "blend", "warp", "warp_coords", "interpolate_lines", "MorphError", "MorphLineError"),
    "sketch": ("Sketch", "SketchError", "Stroke", "StrokeSet", "sketch_terrain", "load_strokes", "add_noise",
               "silhouette"),
    "erosion": ("thermal_erosion", "hydraulic_erosion", "ThermalErosion", "HydraulicErosion", "ErosionReport",
                "ErosionError"),
    "morph_sources": ("MorphSource", "SketchSource", "SketchCamera", "SketchNoise"),
    "pipe_erosion": ("PipeErosion", "PipeErosionState", "pipe_erosion", "pipe_erosion_state"),
}
_HOME = {name: module for module, names in _EXPORTS.items() for name in names}
#: Functions named like their own module: the package attribute stays the function.
_FUNCTION_OVER_MODULE = frozenset({"morph", "pipe_erosion"})

__all__ = ["Heightfield", "TerrainError", "TerrainFormatError", "TerrainParameterError", *_HOME]


def __getattr__(name: str):
    module = _HOME.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
        setattr(sys.modules[__name__], name, value)  # later lookups skip this function
        return value
    if not name.startswith("_") and importlib.util.find_spec(f"{__name__}.{name}") is not None:
        return importlib.import_module(f"{__name__}.{name}")  # a submodule: terrain.formats, terrain.milling …
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


class _Package(types.ModuleType):
    """Importing the submodule ``terrain.morph`` would set the package's ``morph`` to the module; keep the
    function there, as ``terrain.morph(...)`` has always meant."""

    def __setattr__(self, name: str, value) -> None:
        if name in _FUNCTION_OVER_MODULE and isinstance(value, types.ModuleType):
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
