"""Projections: each one module with a pixel → direction function, and one line in ``PROJECTIONS``.

A projection is a :class:`~projections.proj.base.Projection`: its name, its rig
(the dataclass of the job spec's ``view: {NAME: {...}}`` section), a plain
function from an output pixel (row, column, parameters) to a rig-local
direction (docs/conventions.md's camera-local frame) that ``projections.remap``
compiles with numba and passes to its one map builder, and ``geometry``, which
reads the output size and those parameters off an
:class:`~projections.rigs.Assembly`. Listing the names imports nothing.

Example
-------
>>> "cylindrical" in PROJECTIONS
True
>>> PROJECTIONS["equirect"].rig.__name__
'EquirectRig'
"""
from __future__ import annotations

from ..registry import Registry

__all__ = ["PROJECTIONS"]

#: name → "module:attribute" of its Projection; a new projection is one module and one line here.
PROJECTIONS = Registry("projection", {
    "fisheye": "projections.proj.fisheye:FISHEYE",
    "equirect": "projections.proj.equirect:EQUIRECT",
    "cylindrical": "projections.proj.cylindrical:CYLINDRICAL",
    "truncated_fisheye": "projections.proj.truncated_fisheye:TRUNCATED_FISHEYE",
})
