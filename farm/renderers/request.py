"""What one render task asks of a renderer."""
from __future__ import annotations

from dataclasses import dataclass

from projections.camera import Camera

__all__ = ["RenderRequest", "supports_rays"]


def supports_rays(renderer) -> bool:
    """Whether ``renderer`` traces per-pixel rays (a ``projections.rays.RayCamera``, the ODS rigs' direct
    route): a true ``RAYS`` attribute says so; the built-in renderer does (farm/renderers/builtin/rays.py)."""
    from .builtin.settings import BuiltinRenderer

    return bool(getattr(renderer, "RAYS", False)) or isinstance(renderer, BuiltinRenderer)


@dataclass(frozen=True)
class RenderRequest:
    """One view of one frame.

    ``terrain`` is the absolute path of the heightfield file, ``output`` the
    absolute path of the image to write (its extension picks the format:
    .exr, .png, .tif), ``log`` where the renderer's own output goes,
    ``timeout`` a limit in seconds, and ``sun`` an optional (heading,
    elevation) in degrees that overrides the renderer's settings (a script's
    SunDir); ``clouds`` an optional (x, y) in metres, the cloud deck's position
    this frame (a script's CloudPos + frame × CloudVel), for renderers with clouds.

    Example
    -------
    >>> r = RenderRequest("/t.exr", Camera(width=4, height=2), 0, "main", "/o.png")
    >>> r.view
    'main'
    """

    terrain: str
    camera: Camera
    frame: int
    view: str
    output: str
    log: str | None = None
    timeout: float | None = None
    sun: tuple[float, float] | None = None
    clouds: tuple[float, float] | None = None
