"""Geo-referenced terrain: real survey DEMs in any CRS, reprojected to metres (docs/terrain-geo.md).

Public names are exported lazily (PEP 562, as in ``terrain/__init__.py``):
``import terrain.geo`` loads no rasterio/pyproj until a name is used.

- ``georef``: :class:`GeoRef` (the terrain's metric CRS + the offset of local
  (0, 0)), ``lonlat_to_local``, ``local_to_lonlat``, ``utm_crs_for``.
- ``readers``: one reader per survey format (GeoTIFF, SRTM ``.hgt``, ESRI
  ``.asc`` + ``.prj``, XYZ/CSV) and mosaics of several tiles.
- ``dem``: ``read_dem`` (read → fill voids → reproject → crop → resample) and
  ``dem_info``; ``source``: the job-spec source ``DemSource`` (``terrain: {dem: …}``).
"""
from __future__ import annotations

import importlib
import sys

# name → the module (relative to this package) that defines it. Other helpers add their own lines.
_EXPORTS: dict[str, tuple[str, ...]] = {
    "georef": ("GeoRef", "lonlat_to_local", "local_to_lonlat", "utm_crs_for"),
    "readers": ("Raster", "read_raster", "read_header", "read_hgt", "write_hgt", "hgt_tile_origin", "mosaic"),
    "dem": ("Grid", "DemInfo", "read_dem", "load_dem", "plan_grid", "dem_info"),
    "source": ("DemSource",),
    "vectors": ("Features", "Line", "Polygon", "Point", "read_features", "check_feature_file", "FEATURE_FORMATS",
                "off_terrain"),
    "features": ("FeatureStyle", "Overlay", "SegmentSet", "PointLabel", "segments", "polygon_mask", "point_labels"),
}
_HOME = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = sorted(_HOME)


def __getattr__(name: str):
    module = _HOME.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
        setattr(sys.modules[__name__], name, value)
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
