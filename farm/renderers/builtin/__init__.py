"""The built-in heightfield renderer (numba ray casting through a maximum mip-map)."""
from __future__ import annotations

from .accel import Accel, build_accel, trace
from .renderer import BuiltinRenderer, render_heightfield, sample_offsets, warm_up, write_passes
from .scene import Prepared, cached_terrain, load_terrain, prepare

__all__ = [
    "BuiltinRenderer", "render_heightfield", "write_passes", "sample_offsets", "warm_up",
    "Accel", "build_accel", "trace", "Prepared", "prepare", "load_terrain", "cached_terrain",
]
