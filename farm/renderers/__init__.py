"""Renderers: a registry from the job spec's ``render.engine`` to a settings dataclass that renders.

A renderer is a frozen dataclass whose fields are its options in the spec;
``render(self, request: RenderRequest) -> None`` writes ``request.output``
atomically. Adding one is a module and a line in ``RENDERERS``.

Example
-------
>>> sorted(RENDERERS)
['builtin', 'terragen']
"""
from __future__ import annotations

from .builtin import BuiltinRenderer, render_heightfield
from .errors import RenderError, RendererNotFound, RenderTimeout
from .request import RenderRequest
from .terragen import TerragenRenderer

RENDERERS: dict[str, type] = {"builtin": BuiltinRenderer, "terragen": TerragenRenderer}


def get_renderer(name: str) -> type:
    """The renderer class registered as ``name``; an unknown name lists the known ones."""
    try:
        return RENDERERS[name]
    except KeyError:
        raise RenderError(f"unknown renderer '{name}' (known: {', '.join(sorted(RENDERERS))})") from None


__all__ = [
    "RENDERERS", "get_renderer", "RenderRequest", "BuiltinRenderer", "TerragenRenderer",
    "render_heightfield", "RenderError", "RenderTimeout", "RendererNotFound",
]
