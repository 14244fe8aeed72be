"""Renderers: the job spec's ``render.engine`` names one entry of ``RENDERERS``, a settings dataclass that renders.

A renderer is a frozen dataclass whose fields are its options in the spec;
``render(self, request: RenderRequest) -> None`` writes ``request.output``
atomically, and ``PASSES`` (a frozenset of ``projections.imageio.PASSES``
names) says which passes it can produce — a spec asking for another is a
problem before anything renders. ``RENDERERS`` is a
:class:`projections.registry.Registry`: listing or checking the names imports
nothing, and the settings class is imported the first time a spec uses it.
Adding a renderer is one module and one entry here (docs/extending.md).

Example
-------
>>> list(RENDERERS)
['builtin', 'terragen']
>>> RENDERERS.target("builtin")
'farm.renderers.builtin.settings:BuiltinRenderer'
"""
from __future__ import annotations

import importlib

from projections.registry import Registry, UnknownName

from .errors import RenderError, RendererNotFound, RenderTimeout
from .request import RenderRequest

RENDERERS = Registry("renderer", {
    "builtin": "farm.renderers.builtin.settings:BuiltinRenderer",
    "terragen": "farm.renderers.terragen:TerragenRenderer",
})


def get_renderer(name: str) -> type:
    """``RENDERERS[name]``: the renderer's settings class; an unknown name raises ``UnknownName`` listing the known ones."""
    return RENDERERS[name]


# Loaded on first use, so that importing this package loads no renderer.
_LAZY = {
    "BuiltinRenderer": ("farm.renderers.builtin.settings", "BuiltinRenderer"),
    "TerragenRenderer": ("farm.renderers.terragen", "TerragenRenderer"),
    "render_heightfield": ("farm.renderers.builtin.renderer", "render_heightfield"),
}


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module, attribute = _LAZY[name]
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value
    return value


__all__ = [
    "RENDERERS", "get_renderer", "RenderRequest", "BuiltinRenderer", "TerragenRenderer",
    "render_heightfield", "RenderError", "RenderTimeout", "RendererNotFound", "UnknownName",
]
