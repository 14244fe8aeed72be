"""The built-in heightfield renderer (numba ray casting through a maximum mip-map).

``BuiltinRenderer`` (the settings, :mod:`.settings`) imports no numba; the
other names load the kernels on first use (module ``__getattr__``, PEP 562),
so a spec can name and check this renderer without compiling anything.
"""
from __future__ import annotations

import importlib

from .kernel_cache import drop_stale_caches
from .settings import BuiltinRenderer

drop_stale_caches()  # before any kernel loads its cache: numba's own check misses changes in the modules it calls

# name → the submodule that defines it
_EXPORTS = {
    "renderer": ("render_heightfield", "render_layers", "write_passes", "sample_offsets", "warm_up"),
    "accel": ("Accel", "build_accel", "trace"),
    "scene": ("Prepared", "prepare", "load_terrain", "cached_terrain"),
}
_HOME = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = ["BuiltinRenderer", *_HOME]


def __getattr__(name: str):
    module = _HOME.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
