"""Every terrain extension the job spec can name, in one place: ``SOURCES`` and ``ERODERS``.

Each is a :class:`projections.registry.Registry` of ``"module:Class"``: the
name table is all that ``import terrain.manifest`` loads, so listing the names
(validation, docs, "did you mean") imports no kernels, and a class is imported
the first time a spec uses it. The modules that define the classes import
nothing from here: there is no registration step and no import circle.

A source is a frozen dataclass (its fields are the spec's keys, each with
``metadata={"doc": ...}``) with ``build(self, mu=None) -> Heightfield`` and
optional ``validate``, ``inputs``, ``spacing_hint`` and a ``per_frame`` class
flag; an eroder is a frozen dataclass with ``apply(self, hf) -> Heightfield``.
Adding one is its module plus one entry below — or, at run time,
``SOURCES.add("name", cls)`` (docs/extending.md).

Example
-------
>>> "fbm" in SOURCES and SOURCES.target("fbm")
'terrain.sources:FbmSource'
>>> list(ERODERS)
['thermal', 'hydraulic', 'pipe']
"""
from __future__ import annotations

from projections.registry import Registry

__all__ = ["SOURCES", "ERODERS"]

SOURCES = Registry("terrain source", {
    "fbm": "terrain.sources:FbmSource",
    "ridged": "terrain.sources:RidgedSource",
    "diamond_square": "terrain.sources:DiamondSquareSource",
    "file": "terrain.sources:FileSource",
    "morph": "terrain.morph_sources:MorphSource",
    "sketch": "terrain.morph_sources:SketchSource",
    "points": "terrain.gridding:SpotHeightsSource",
    "dem": "terrain.geo.source:DemSource",
})

ERODERS = Registry("erosion model", {
    "thermal": "terrain.erosion:ThermalErosion",
    "hydraulic": "terrain.erosion:HydraulicErosion",
    "pipe": "terrain.pipe_erosion:PipeErosion",
})
